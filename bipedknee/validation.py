"""Input checks shared by the public entry points."""

from __future__ import annotations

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


def as_positive(value: Any, name: str, allow_zero: bool = False) -> float:
    """A finite positive float.

    Raises:
        InvalidInput: Not a number, NaN, infinite, or not positive.
    """
    if isinstance(value, bool):
        raise InvalidInput(name, value, "a positive number")
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(name, value, "a positive number") from exc
    if not np.isfinite(number) or number < 0 or (number == 0 and not allow_zero):
        raise InvalidInput(name, value, "a finite number " + (">= 0" if allow_zero else "> 0"))
    return number
