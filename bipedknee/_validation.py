"""Input checks shared by the public entry points.

Every helper converts once, at the entry point: Python and NumPy numbers (and 0-d arrays) alike
become plain Python ``float``/``int``, so nothing further down sees a NumPy scalar (NumPy 2 writes
``np.float64(0.04)`` where a string is needed, which xacro cannot read).
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from .exceptions import InvalidInput


def as_vector(value: Any, size: int, name: str) -> np.ndarray:
    """A finite float vector of the given size.

    Args:
        value: Anything NumPy can turn into a float array.
        size: Expected length.
        name: Argument name, for the error message.

    Raises:
        InvalidInput: Wrong shape, non-numeric content, NaN or infinite entries.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(name, value, f"{size} numbers") from exc
    if array.shape != (size,):
        raise InvalidInput(name, value, f"an array of shape ({size},), got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise InvalidInput(name, value, "finite numbers (no NaN or infinity)")
    return array


def scalar(value: Any) -> Any:
    """A 0-d NumPy array or NumPy scalar as the Python number it holds; anything else unchanged."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, np.generic):
        return value.item()
    return value


def is_number(value: Any) -> bool:
    """Whether ``value`` is a real number (Python or NumPy, a 0-d array included), not a bool."""
    value = scalar(value)
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def is_finite_number(value: Any) -> bool:
    """Whether ``value`` is a real number (see :func:`is_number`) that a float holds finitely (an
    integer too large for a float, as JSON can write, is not)."""
    if not is_number(value):
        return False
    try:
        return math.isfinite(float(scalar(value)))
    except OverflowError:
        return False


def as_finite(value: Any, name: str, expected: str = "a finite number") -> float:
    """A finite real number as a Python float (Python or NumPy numbers, 0-d arrays).

    Strings are refused: a number written as text is parsed where text is read (the command line,
    a file), not here.

    Raises:
        InvalidInput: Not a real number (a bool, a string, an array), NaN or infinite.
    """
    if not is_finite_number(value):
        raise InvalidInput(name, value, expected)
    return float(scalar(value))


def as_positive(value: Any, name: str, allow_zero: bool = False) -> float:
    """A finite positive float.

    Raises:
        InvalidInput: Not a number, NaN, infinite, or not positive.
    """
    expected = "a finite number " + (">= 0" if allow_zero else "> 0")
    number = as_finite(value, name, expected)
    if number < 0 or (number == 0 and not allow_zero):
        raise InvalidInput(name, value, expected)
    return number


def as_count(value: Any, name: str, low: int, high: int, reason: str = "") -> int:
    """An integer in ``[low, high]`` (Python or NumPy integers, 0-d arrays; not a bool or float).

    Args:
        value: The value.
        name: Argument name, for the error message.
        low: Smallest value accepted.
        high: Largest value accepted (a bound on a size: see the constant that gives it).
        reason: Why the upper bound exists, added to the message.

    Raises:
        InvalidInput: Not an integer, or outside the bounds.
    """
    value_ = scalar(value)
    if isinstance(value_, bool) or not isinstance(value_, numbers.Integral):
        raise InvalidInput(name, value, f"an integer from {low} to {high}")
    if not low <= int(value_) <= high:
        why = f" ({reason})" if reason else ""
        raise InvalidInput(name, value, f"an integer from {low} to {high}{why}")
    return int(value_)


#: Decimals of a walking speed as a key [m/s]: 1e-9 m/s lies far below any speed step of a study
#: (1 mm/s at the finest, :data:`bipedknee.study.config.MAX_SPEEDS`) and far above the round-off
#: of ``start + k * step`` (about 1e-16 m/s), so the speeds of one grid computed in two ways,
#: written to a file and read back, are one key.
SPEED_DIGITS = 9


def speed_key(speed: Any) -> float:
    """A walking speed as the float that identifies it in a grid of speeds (a study's, a design
    search's): ``round(float(speed), SPEED_DIGITS)`` [m/s]."""
    return round(float(speed), SPEED_DIGITS)
