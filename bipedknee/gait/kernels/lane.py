"""Fused kernels of the optimiser's fast lane (:mod:`bipedknee.gait.lane`).

Each one runs, in one compiled call, the kernels of the other modules that an evaluation calls
between two loops of Pinocchio calls, and returns only what the next step reads: a batch of
steps costs three kernel calls instead of eight, and only the arrays that cross into Python are
boxed. They compute nothing of their own beyond unpacking the parameters and the status checks,
so the values are those of the separate kernels, bit for bit (``tests/test_fastlane.py``).

Each returns a status first: 0 when every step of the batch is clean, else the first of
:data:`LANE_STATUS` that applies, and the caller then evaluates the batch by the general route
(:mod:`bipedknee.gait.evaluation`), which reports each step's own failure.
"""

from __future__ import annotations

import numpy as np

from ._jit import kernel
from .boundary import boundary, impact_operators, inverse_geometry
from .path import angles, chebyshev_series, path_points, profile_post
from .step import STEP_VALUES, step_margins

#: Meaning of a nonzero status of the lane kernels.
LANE_STATUS = {
    1: "a parameter is not finite",
    2: "a knee angle lies outside the leg-shape interpolant",
    3: "the legs cannot reach both feet",
    4: "a knee angle lies outside its knee map",
    5: "the impact system is singular",
    6: "q1 does not decrease over a step",
}

_COST = STEP_VALUES.index("cost")


@kernel
def lane_start(P, columns, fixed_step, leg, leg_lower, leg_upper, A_y, cheb, counts, bounds, cols,
               A_k):  # fmt: skip
    """Parameters to final configurations and the tree angles of the distinct ones.

    Args:
        P: Parameter vectors, (B, size).
        columns: Columns of (step length (-1: fixed), theta1, theta4, q5, slope1..4) in P, (8,).
        fixed_step: The fixed step length [m] (read when ``columns[0] < 0``).
        leg, leg_lower, leg_upper: The leg-shape interpolant (``FastSingleSupport.leg_hips``).
        A_y, cheb, counts, bounds, cols, A_k: The tree angles (:func:`angles`).

    Returns:
        ``(status, steps (B, 10), index (B,), X (U, nx), J (U, nx, 5))``: ``steps`` holds the
        step length d, theta_end and slope_end of each step (packed, see :func:`lane_path`), X
        and J the tree angles and Jacobians of the U distinct final configurations, and
        ``index`` the one of each step.
    """
    nb = P.shape[0]
    status = 0
    d = np.empty(nb)
    knees = np.empty((nb, 2))
    flat = np.empty(2 * nb)  # (stance, swing) knee of each step in turn
    q5 = np.empty(nb)
    for b in range(nb):
        for j in range(P.shape[1]):
            if not np.isfinite(P[b, j]):
                status = 1
        d[b] = P[b, columns[0]] if columns[0] >= 0 else fixed_step
        knees[b, 0], knees[b, 1], q5[b] = P[b, columns[1]], P[b, columns[2]], P[b, columns[3]]
        flat[2 * b], flat[2 * b + 1] = knees[b, 0], knees[b, 1]
    hips, bad = chebyshev_series(flat, leg, leg_lower, leg_upper)
    if status == 0 and bad >= 0:
        status = 2
    theta_end, reach, _, _ = inverse_geometry(hips, d, knees, q5)
    for b in range(nb):
        if status == 0 and not reach[b]:
            status = 3
    index = np.empty(nb, dtype=np.int64)
    firsts = np.empty(nb, dtype=np.int64)
    nu = 0
    for b in range(nb):
        index[b] = -1
        for u in range(nu):
            same = True
            for j in range(5):
                if theta_end[b, j] != theta_end[firsts[u], j]:
                    same = False
            if same:
                index[b] = u
                break
        if index[b] < 0:
            index[b] = nu
            firsts[nu] = b
            nu += 1
    unique = np.empty((nu, 5))
    for u in range(nu):
        for j in range(5):
            unique[u, j] = theta_end[firsts[u], j]
    zeros = np.zeros((nu, 5))
    X, J, _, _, bad = angles(unique, zeros, zeros, A_y, cheb, counts, bounds, cols, A_k)
    if status == 0 and bad >= 0:
        status = 4
    steps = np.empty((nb, 10))
    for b in range(nb):
        steps[b, 0] = d[b]
        for j in range(5):
            steps[b, 1 + j] = theta_end[b, j]
        for j in range(4):
            steps[b, 6 + j] = P[b, columns[4 + j]]
    return status, steps, index, X, J


@kernel
def lane_path(steps, index, J_end, M, J1, J2, leg, s, A_y, cheb, counts, bounds, cols, A_k):
    """Impact operators, the boundary of every step and the tree angles along its path.

    Args:
        steps, index: From :func:`lane_start`.
        J_end: Tree Jacobians of the distinct final configurations, (U, nx, 5).
        M, J1, J2: Their mass matrices and foot Jacobians (``FastSingleSupport.impact_calls``).
        leg: The leg exchange, (5, 5).
        s: Chebyshev-Lobatto nodes, (n,).
        A_y, cheb, counts, bounds, cols, A_k: The tree angles (:func:`angles`).

    Returns:
        ``(status, ends (B, 33), path (B, n, 15), X, J, DX, DDX (B n, ...))``: ``ends`` holds the
        columns of ``steps``, then the impact (13 columns), theta_start and w of
        :func:`boundary`, ``path`` theta, d1 and d2 of :func:`path_points` (packed: every array
        that crosses into Python costs its boxing, and these only pass on to
        :func:`lane_margins`).
    """
    # every array handed on is C-contiguous: the other kernels then run the one compiled version
    # the general route also runs (a strided slice would compile them all a second time)
    theta_end, slope_end = steps[:, 1:6].copy(), steps[:, 6:].copy()
    operators, ok = impact_operators(J_end, M, J1, J2)
    status = 0
    for u in range(ok.shape[0]):
        if not ok[u]:
            status = 5
    impact, theta_start, w, slope_start = boundary(theta_end, slope_end, operators, index, leg)
    for b in range(theta_end.shape[0]):
        if status == 0 and not theta_start[b, 4] - theta_end[b, 4] > 1e-3:
            status = 6
    _, _, th, d1, d2, X, J, DX, DDX, bad = path_points(
        theta_start[:, 4].copy(), theta_end[:, 4].copy(), theta_start[:, :4].copy(), slope_start,
        theta_end[:, :4].copy(), slope_end, s, A_y, cheb, counts, bounds, cols, A_k,
    )  # fmt: skip
    if status == 0 and bad >= 0:
        status = 4
    nb, n = th.shape[0], th.shape[1]
    ends = np.empty((nb, 33))
    path = np.empty((nb, n, 15))
    for b in range(nb):
        for j in range(10):
            ends[b, j] = steps[b, j]
        for j in range(13):
            ends[b, 10 + j] = impact[b, j]
        for j in range(5):
            ends[b, 23 + j] = theta_start[b, j]
            ends[b, 28 + j] = w[b, j]
        for i in range(n):
            for j in range(5):
                path[b, i, j] = th[b, i, j]
                path[b, i, 5 + j] = d1[b, i, j]
                path[b, i, 10 + j] = d2[b, i, j]
    return status, ends, path, X, J, DX, DDX


@kernel
def lane_margins(
    X, J, DX, DDX, tau, mdx, frames, mass, gravity, S,
    ends, path,
    W, L, Lf, limits, motor, settings, offsets, inverse_scales,
):  # fmt: skip
    """:func:`profile_post` and :func:`step_margins` in one call: ``(cost (B,) [J/m], scaled
    margins (B, M), flags (B, 4))`` (``ends`` and ``path`` from :func:`lane_path`; see
    :func:`step_margins` for the other arguments and the flags)."""
    Q1, Q2, G, D, slope, com, com1, com2, swing = profile_post(
        X, J, DX, DDX, tau, mdx, frames, mass, gravity, S
    )
    d, theta_end, impact, theta_start, w = (
        ends[:, 0].copy(),
        ends[:, 1:6].copy(),
        ends[:, 10:23].copy(),
        ends[:, 23:28].copy(),
        ends[:, 28:].copy(),
    )  # C-contiguous, as in the general route (one compiled step_margins, see lane_path)
    th, d1, d2 = path[:, :, :5].copy(), path[:, :, 5:10].copy(), path[:, :, 10:].copy()
    _, _, st, _, scaled, flags = step_margins(
        Q1, Q2, G, D, slope, com, com1, com2, swing, th, d1, d2, theta_start, theta_end, w, d,
        impact, mass, gravity, W, L, Lf, limits, motor, settings, offsets, inverse_scales,
    )  # fmt: skip
    return st[:, _COST].copy(), scaled, flags
