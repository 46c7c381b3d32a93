"""Checks shared by the typed configs: each raises ValueError naming the field and quoting the value."""

from __future__ import annotations

import math
from typing import Any


def check_int(name: str, value: Any, minimum: int = 1) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")


def check_number(name: str, value: Any, minimum: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < minimum:
        raise ValueError(f"{name} must be a finite number >= {minimum}, got {value!r}")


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
