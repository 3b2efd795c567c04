"""Lazy re-exports of a package's public names (PEP 562 module ``__getattr__``).

A package lists where each public name lives; the module that defines it is imported on the
first access only. So ``import bipedknee`` followed by ``bipedknee.load_biped`` imports the robot
model (Pinocchio) and nothing of the optimiser (Numba, SciPy's optimisers).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(
    package: str, exports: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` of a package that re-exports names lazily.

    Args:
        package: The package's ``__name__``.
        exports: Public name -> module (relative to the package, e.g. ``".model.biped"``).

    Returns:
        The package's ``__getattr__`` and ``__dir__``.
    """

    def __getattr__(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module, package), name)
        globals_ = importlib.import_module(package).__dict__
        globals_[name] = value  # later accesses are plain attribute reads
        return value

    def __dir__() -> list[str]:
        return sorted(set(importlib.import_module(package).__dict__) | set(exports))

    return __getattr__, __dir__
