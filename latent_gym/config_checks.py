"""Checks shared by the typed configs: each raises ValueError naming the field and quoting the value."""

from __future__ import annotations

import math
from typing import Any


def is_int(value: Any, minimum: int | None = None) -> bool:
    """An int (a bool is not one) of at least ``minimum``: for checks whose message says more."""
    return isinstance(value, int) and not isinstance(value, bool) and (minimum is None or value >= minimum)


def check_int(name: str, value: Any, minimum: int = 1) -> None:
    if not is_int(value, minimum):
        raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")


def is_number(value: Any, minimum: float) -> bool:
    """A finite int or float (a bool is not one) of at least ``minimum``."""
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value) and value >= minimum


def check_number(name: str, value: Any, minimum: float) -> None:
    if not is_number(value, minimum):
        raise ValueError(f"{name} must be a finite number >= {minimum}, got {value!r}")


def check_path(name: str, value: Any) -> None:
    """A path given as a non-empty string (a field such as ``out`` or ``data``)."""
    if not isinstance(value, str) or not value:
        raise ValueError(f"{name} must be a non-empty path, got {value!r}")


def check_choice(name: str, value: Any, options) -> None:
    if value not in options:
        raise ValueError(f"{name} must be one of {list(options)}, got {value!r}")


def json_object(name: str, text: str) -> dict:
    """``text`` parsed as a JSON object (a flag such as ``--env-kwargs '{"image_size": 64}'``)."""
    import json

    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"{name} must be a JSON object, got {text!r} ({error})") from None
    if not isinstance(value, dict):
        raise ValueError(f"{name} must be a JSON object, got {text!r}")
    return value


def config_from_dict(cls, data: Any, what: str):
    """``cls(**data)`` for a dict of a config dataclass's fields; unknown fields are listed."""
    import dataclasses

    if not isinstance(data, dict):
        raise ValueError(f"{what} needs a JSON object, got {type(data).__name__}")
    known = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ValueError(f"unknown {what} field(s) {unknown}; known fields: {known or 'none'}")
    return cls(**data)
