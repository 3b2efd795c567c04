"""Numba options shared by the kernels, and a small dense solver."""

from __future__ import annotations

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
