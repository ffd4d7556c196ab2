"""Checks of constructor arguments, one wording for the whole package: the name, the allowed values, the value."""

from __future__ import annotations

from typing import Any

import numpy as np


def check_int(name: str, value: Any, minimum: int = 1, meaning: str = "") -> None:
    """Raise a ``ValueError`` unless ``value`` is an integer (not a bool) ``>= minimum``.

    :param name: the parameter's name, as the caller spells it
    :param value: the value given
    :param minimum: the smallest allowed value
    :param meaning: optional unit or meaning shown in brackets, e.g. ``"windows per gradient step"``
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        note = f" ({meaning})" if meaning else ""
        raise ValueError(f"{name} must be an integer >= {minimum}{note}, got {value!r}")


def check_fraction(name: str, value: Any) -> None:
    """Raise a ``ValueError`` unless ``value`` is a number in [0, 1]."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) or not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must be in [0, 1], got {value!r}")


def check_non_negative(name: str, value: Any) -> None:
    """Raise a ``ValueError`` unless ``value`` is a finite number ``>= 0``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) or not 0.0 <= value < np.inf:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
