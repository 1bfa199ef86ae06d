"""Checks of user-given values, whose errors name the field, what was expected and what came.

Every number given to the package (a keyword argument, a field of a mapping, a value of a
scenario file) passes one of these checks, so that the same input is refused the same way
everywhere:

* a bool is not a number (``robot={"mass": True}`` is not a 1 kg robot), and a string is not one
  even when it spells one. A string that does spell one gets a hint, because that is what
  PyYAML makes of YAML 1.1's numbers without a dot: ``1e-7`` is read as the string ``'1e-7'``,
  ``1.0e-7`` as the number;
* where a bool is expected, nothing but a bool (``"false"`` is a non-empty string, hence true);
* an integer is an integer: ``1.7`` is not truncated to 1.

The errors are ``ValueError``, the package's error for a bad value of any kind, except
:func:`real_array`'s ``TypeError`` (the error its callers raised before it).
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from numpy.typing import NDArray


def string_hint(value: Any) -> str:
    """Why a string that spells a number was refused (empty for any other value)."""
    if not isinstance(value, str):
        return ""
    try:
        float(value)
    except ValueError:
        return ""
    return (
        f" (the string {value!r}, not a number: YAML 1.1 reads a number with an exponent but no "
        "dot, such as 1e-7 or 1e400, as a string; write 1.0e-7)"
    )


def is_real(value: Any) -> bool:
    """Whether ``value`` is a real number (numpy scalars too), not a bool or a string."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def real_number(name: str, value: Any, condition: str = "", unit: str = "") -> float:
    """``value`` as a float, refusing anything but a finite real number.

    Args:
        name: the field, as the message should call it (``"robot.mass"``).
        value: what was given.
        condition: ``"> 0"``, ``">= 0"`` or ``""`` (any finite number).
        unit: appended to the message, e.g. ``" [m]"``.

    Raises:
        ValueError: naming ``name``, the condition, the unit and ``value``.
    """
    ok = is_real(value) and math.isfinite(value)
    if ok and condition == "> 0":
        ok = value > 0
    elif ok and condition == ">= 0":
        ok = value >= 0
    if not ok:
        expected = f"a finite number {condition}".rstrip()
        raise ValueError(f"{name} must be {expected}{unit}, got {value!r}{string_hint(value)}")
    return float(value)


def real_numbers(name: str, value: Any, count: int, what: str) -> tuple[float, ...]:
    """``value`` as ``count`` finite floats (a list, tuple or array of real numbers).

    Args:
        name: the field, for the message.
        value: what was given.
        count: how many numbers.
        what: what they are, e.g. ``"x [m], y [m]"``.

    Raises:
        ValueError: not a sequence of ``count`` finite real numbers (the message names
            ``name``).
    """
    items = _items(value)
    if (
        items is None
        or len(items) != count
        or not all(is_real(v) and math.isfinite(v) for v in items)
    ):
        strings = [v for v in items or () if isinstance(v, str)]
        hint = string_hint(strings[0]) if strings else ""
        raise ValueError(f"{name} must be {count} finite numbers ({what}), got {value!r}{hint}")
    return tuple(float(v) for v in items)


def real_array(name: str, value: Any, what: str) -> NDArray[np.float64]:
    """``value`` as a new float64 array, refusing strings, bools and other non-numbers.

    ``np.array(value, dtype=float)`` would read ``["1", "2"]`` as numbers and ``[True]`` as 1.

    Args:
        name: the field, for the message.
        value: what was given: nested lists or an array of real numbers.
        what: what it must be, e.g. ``"an (N, 2) array of numbers"``.

    Raises:
        TypeError: ``value`` is ragged or holds anything but real numbers.
    """
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as error:
        raise TypeError(f"{name} must be {what}, got {value!r}") from error
    # A bool among numbers is coerced by numpy ([[True, 0.5]] is a float array).
    if raw.dtype.kind not in "fiu" or _holds_bool(value):
        raise TypeError(f"{name} must be {what}, got {value!r}")
    return np.array(raw, dtype=np.float64)


def _holds_bool(value: Any) -> bool:
    """Whether nested lists/tuples hold a bool anywhere."""
    if isinstance(value, (list, tuple)):
        return any(_holds_bool(v) for v in value)
    return isinstance(value, (bool, np.bool_))


def integer(name: str, value: Any, minimum: int, maximum: int | None = None) -> int:
    """``value`` as an int in [minimum, maximum]; a float (even 2.0) or a bool is refused.

    Raises:
        ValueError: naming ``name``, the range and ``value``.
    """
    ok = isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))
    number = int(value) if ok else 0
    if not ok or number < minimum or (maximum is not None and number > maximum):
        expected = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
        raise ValueError(f"{name} must be an integer {expected}, got {value!r}")
    return number


def flag(name: str, value: Any) -> bool:
    """``value`` as a bool, refusing anything else (a string such as ``"false"`` included).

    Raises:
        ValueError: naming ``name`` and ``value``.
    """
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def _items(value: Any) -> list[Any] | None:
    """The items of a list, tuple or 1-D array; None for anything else."""
    if isinstance(value, np.ndarray):
        return value.tolist() if value.ndim == 1 else None
    if isinstance(value, (list, tuple)):
        return list(value)
    return None
