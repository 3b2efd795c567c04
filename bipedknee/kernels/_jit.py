"""Numba options shared by the kernels, and a small dense solver."""

from __future__ import annotations

import os
from pathlib import Path

from numba import njit

#: Compiled code is cached on disk; the kernels release the GIL; division by zero gives inf/NaN
#: as in NumPy (the callers check finiteness).
JIT = {"cache": True, "nogil": True, "error_model": "numpy"}


@njit(**JIT)
def solve_in_place(A, B):
    """Solve ``A X = B`` in place (Gaussian elimination with partial pivoting): B (n, k) becomes
    X; returns False for a singular matrix. A is overwritten."""
    n, k = B.shape
    for c in range(n):
        piv = c
        for r in range(c + 1, n):
            if abs(A[r, c]) > abs(A[piv, c]):
                piv = r
        if A[piv, c] == 0.0:
            return False
        if piv != c:
            for j in range(n):
                A[c, j], A[piv, j] = A[piv, j], A[c, j]
            for j in range(k):
                B[c, j], B[piv, j] = B[piv, j], B[c, j]
        for r in range(c + 1, n):
            factor = A[r, c] / A[c, c]
            for j in range(c, n):
                A[r, j] -= factor * A[c, j]
            for j in range(k):
                B[r, j] -= factor * B[c, j]
    for c in range(n - 1, -1, -1):
        for j in range(k):
            acc = B[c, j]
            for i in range(c + 1, n):
                acc -= A[c, i] * B[i, j]
            B[c, j] = acc / A[c, c]
    return True


def align_source_times(directory: Path) -> list[Path]:
    """Give every ``*.py`` file of ``directory`` the time of the newest one; returns those touched.

    Numba's on-disk cache checks only the source file of each cached function, but the kernels
    call one another across files (:mod:`.lane` calls all the others): after an edit to one file,
    a kernel of another file that compiled it in would load stale code from its cache. With the
    times aligned, an edit to any kernel file makes every kernel recompile once. A read-only
    installation is left alone (its sources do not change).
    """
    files = sorted(directory.glob("*.py"))
    try:
        times = [f.stat().st_mtime_ns for f in files]
        newest = max(times, default=0)
        touched = [f for f, t in zip(files, times) if t != newest]
        for f in touched:
            os.utime(f, ns=(newest, newest))
    except OSError:
        return []
    return touched
