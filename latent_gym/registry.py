"""Registries: each choosable component (a paradigm, a regularizer, a delta, a feature encoder,
a decoder head) registers itself under a name, with what the rest of the library needs to know
about it, in the module that defines it:

    @regularizers.REGISTRY.register("vq", config=VQConfig, recommended_weight=1.0)
    class VQRegularizer(Regularizer): ...

Configs then only name the choice (``LAMConfig(regularizer="vq")``); validation, building and
the CLI's choices all read the registry, so adding a component is one module and one decorator.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Generic, TypeVar

Entry = TypeVar("Entry")


class Registry(Generic[Entry]):
    """Named entries of one kind. ``entry_type`` is a frozen dataclass whose ``name`` and
    ``target`` (the registered class or function) fields the registry fills; the decorator's
    keyword arguments fill the others, so a missing or misspelled one fails at import time."""

    def __init__(self, field: str, entry_type: Callable[..., Entry]) -> None:
        self.field = field
        """The config field that names an entry (used in error messages)."""
        self.entry_type = entry_type
        self._entries: dict[str, Entry] = {}

    def register(self, name: str, **metadata: Any) -> Callable:
        """Decorator registering a class or function under ``name``; returns it unchanged."""
        if not isinstance(name, str) or not name:
            raise ValueError(f"a {self.field} name must be a non-empty string, got {name!r}")

        def decorate(target):
            if name in self._entries and self._entries[name].target is not target:
                raise ValueError(f"{self.field} {name!r} is already registered (by {self._entries[name].target.__qualname__})")
            self._entries[name] = self.entry_type(name=name, target=target, **metadata)
            return target

        return decorate

    def add(self, name: str, entry: Entry) -> None:
        """Register an entry that is data rather than code (a named recipe, not a class)."""
        if name in self._entries:
            raise ValueError(f"{self.field} {name!r} is already registered")
        self._entries[name] = entry

    def unregister(self, name: str) -> None:
        """Remove an entry (for tests that register a temporary one)."""
        self._entries.pop(name, None)

    def names(self) -> tuple[str, ...]:
        """Registered names, in registration order."""
        return tuple(self._entries)

    def check(self, value: Any) -> None:
        """Raise ValueError quoting ``value`` and listing the registered names if it is not one."""
        if not isinstance(value, str) or value not in self._entries:
            raise ValueError(f"{self.field} must be one of {list(self._entries)}, got {value!r}")

    def __getitem__(self, name: str) -> Entry:
        self.check(name)
        return self._entries[name]

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self):
        return iter(self._entries.values())

    def __repr__(self) -> str:
        return f"Registry({self.field!r}, {list(self._entries)})"
