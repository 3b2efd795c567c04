"""The fused kernels of the evaluation (:mod:`bipedknee.gait.evaluation`).

Each one runs, in one compiled call, the kernels of the other modules that an evaluation calls
between two loops of Pinocchio calls, and returns only what the next one reads: a batch of steps
costs three kernel calls, and only the arrays that cross into Python are boxed.

Every step reports its own :class:`~.layout.Status`: a step that stops (a parameter that is not
finite, legs that cannot reach, a knee outside its map, a singular impact, q1 not decreasing)
is left out of the later stages, and the others of its batch go on.
"""

from __future__ import annotations

import numpy as np

from ._jit import kernel
from .boundary import boundary, impact_operators, inverse_geometry
from .layout import MIN_Q1_SPAN, End, PathColumn, Status
from .layout import StepValue as SV
from .path import angles, bezier_offsets, chebyshev_series, hermite_path, profile_post
from .step import step_margins

_END = int(End.WIDTH)
_PATH = int(PathColumn.WIDTH)


@kernel
def lane_start(P, columns, fixed_step, leg, leg_lower, leg_upper, exact_hips, A_y, cheb, counts,
               bounds, cols, A_k):  # fmt: skip
    """Parameters to final configurations, and the tree angles of the distinct ones.

    Args:
        P: Parameter vectors, (B, size).
        columns: Columns of (step length (-1: fixed), theta1, theta4, q5, slope1..4, then the
            offsets of the Bezier interior control points, joint by joint) in P, (8 + 4 K,).
        fixed_step: The fixed step length [m] (read when ``columns[0] < 0``).
        leg, leg_lower, leg_upper: The leg-shape interpolant (``FastSingleSupport.leg_hips``).
        exact_hips: Hips of the knees (stance and swing of each step in turn, (2B, 2)) to use
            instead of the interpolant where they are finite, or an empty (0, 2) array.
        A_y, cheb, counts, bounds, cols, A_k: The tree angles (:func:`angles`).

    Returns:
        ``(status (B,), ends (B, End.WIDTH), index (B,), X (U, nx), J (U, nx, 5))``: the status
        of each step (``Status.LEG_TABLE`` where a knee lies outside the leg-shape interpolant
        and no exact hip was given), its step length, final configuration, slopes and reachable
        step lengths in ``ends``, X and J the tree angles and Jacobians of the U distinct final
        configurations of the steps still OK, and ``index`` the one of each step (-1: none).
    """
    nb = P.shape[0]
    status = np.zeros(nb, dtype=np.int64)
    d = np.empty(nb)
    knees = np.empty((nb, 2))
    flat = np.empty(2 * nb)  # (stance, swing) knee of each step in turn
    q5 = np.empty(nb)
    for b in range(nb):
        for j in range(P.shape[1]):
            if not np.isfinite(P[b, j]):
                status[b] = Status.NOT_FINITE
        d[b] = P[b, columns[0]] if columns[0] >= 0 else fixed_step
        knees[b, 0], knees[b, 1], q5[b] = P[b, columns[1]], P[b, columns[2]], P[b, columns[3]]
        flat[2 * b], flat[2 * b + 1] = knees[b, 0], knees[b, 1]
    hips, outside = chebyshev_series(flat, leg, leg_lower, leg_upper)
    given = exact_hips.shape[0] > 0
    for b in range(nb):
        for k in range(2):
            r = 2 * b + k
            if given and np.isfinite(exact_hips[r, 0]):
                hips[r, 0], hips[r, 1] = exact_hips[r, 0], exact_hips[r, 1]
            elif status[b] == Status.OK and outside[r]:
                status[b] = Status.LEG_TABLE
    theta_end, reach, lower, upper = inverse_geometry(hips, d, knees, q5)
    for b in range(nb):
        if status[b] == Status.OK and not reach[b]:
            status[b] = Status.UNREACHABLE
    index = np.empty(nb, dtype=np.int64)
    firsts = np.empty(nb, dtype=np.int64)
    nu = 0
    for b in range(nb):
        index[b] = -1
        if status[b] != Status.OK:
            continue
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
    ends = np.empty((nb, _END))
    for b in range(nb):
        for j in range(_END):  # (a loop: a 2-D fill compiles an implementation of its own)
            ends[b, j] = np.nan
        if index[b] >= 0 and bad[index[b]]:
            status[b] = Status.KNEE_MAP_END
        ends[b, End.D] = d[b]
        ends[b, End.REACH_LOWER], ends[b, End.REACH_UPPER] = lower[b], upper[b]
        for j in range(5):
            ends[b, End.THETA_END + j] = theta_end[b, j]
        for j in range(4):
            ends[b, End.SLOPE_END + j] = P[b, columns[4 + j]]
        for j in range(columns.shape[0] - 8):
            ends[b, End.OFFSETS + j] = P[b, columns[8 + j]]
    return status, ends, index, X, J


@kernel
def lane_path(status, ends, index, J_end, M, J1, J2, leg, s, basis, A_y, cheb, counts, bounds,
              cols, A_k):  # fmt: skip
    """Impact operators, the boundary of every step and the tree angles along the path of the
    steps still OK.

    Args:
        status, ends, index: From :func:`lane_start`; ``status`` and ``ends`` are completed in
            place (the impact, theta_start and w of :func:`boundary`).
        J_end: Tree Jacobians of the distinct final configurations, (U, nx, 5).
        M, J1, J2: Their mass matrices and foot Jacobians (``FastSingleSupport.impact_calls``).
        leg: The leg exchange, (5, 5).
        s: Chebyshev-Lobatto nodes, (n,).
        basis: The interior Bernstein polynomials of Bezier virtual constraints of degree M at the
            nodes, (3, n, M - 3) (:func:`bezier_offsets`; (3, n, 0) for the seed's cubic).
        A_y, cheb, counts, bounds, cols, A_k: The tree angles (:func:`angles`).

    Returns:
        ``(rows (R,), bad_node (B,), path (R, n, PathColumn.WIDTH), X, J, DX, DDX (R n, ...))``:
        the steps whose path was built (still OK after the impact and the check of q1), their
        theta, d1 and d2 of :func:`hermite_path` (and :func:`bezier_offsets`) and their tree angles (:func:`angles`); ``bad_node`` is the first node
        outside a knee map of a step whose status became ``Status.KNEE_MAP_PATH`` (else -1).
    """
    nb = ends.shape[0]
    theta_end = ends[:, End.THETA_END : End.THETA_END + 5].copy()
    slope_end = ends[:, End.SLOPE_END : End.SLOPE_END + 4].copy()
    operators, ok = impact_operators(J_end, M, J1, J2)
    for b in range(nb):
        if index[b] >= 0 and not ok[index[b]]:
            status[b] = Status.SINGULAR_IMPACT
            index[b] = -1
    impact, theta_start, w, slope_start = boundary(theta_end, slope_end, operators, index, leg)
    count = 0
    for b in range(nb):
        for j in range(impact.shape[1]):
            ends[b, End.IMPACT + j] = impact[b, j]
        for j in range(5):
            ends[b, End.THETA_START + j] = theta_start[b, j]
            ends[b, End.W + j] = w[b, j]
        if status[b] == Status.OK and not theta_start[b, 4] - theta_end[b, 4] > MIN_Q1_SPAN:
            status[b] = Status.Q1_NOT_DECREASING
        if status[b] == Status.OK:
            count += 1
    rows = np.empty(count, dtype=np.int64)
    k = 0
    for b in range(nb):
        if status[b] == Status.OK:
            rows[k] = b
            k += 1
    q1s, q1e = np.empty(count), np.empty(count)
    y0, m0 = np.empty((count, 4)), np.empty((count, 4))
    y1, m1 = np.empty((count, 4)), np.empty((count, 4))
    for k in range(count):
        b = rows[k]
        q1s[k], q1e[k] = theta_start[b, 4], theta_end[b, 4]
        for j in range(4):
            y0[k, j], m0[k, j] = theta_start[b, j], slope_start[b, j]
            y1[k, j], m1[k, j] = theta_end[b, j], slope_end[b, j]
    coef, _, th, d1, d2 = hermite_path(q1s, q1e, y0, m0, y1, m1, s)
    nk = basis.shape[2]
    if nk > 0:  # Bezier: the cubic plus the interior control points' offsets
        offsets = np.empty((count, 4, nk))
        for k in range(count):
            for j in range(4):
                for c in range(nk):
                    offsets[k, j, c] = ends[rows[k], End.OFFSETS + nk * j + c]
        bezier_offsets(q1s, q1e, offsets, basis, th, d1, d2)
    n = s.shape[0]
    path = np.empty((count, n, _PATH))
    # the nodes of all steps in one axis for the tree angles (copies, not reshapes: a reshape
    # compiles Numba's string formatting of its error message)
    ys, dys, ddys = np.empty((count * n, 5)), np.empty((count * n, 5)), np.empty((count * n, 5))
    for k in range(count):
        for i in range(n):
            for j in range(5):
                path[k, i, PathColumn.THETA + j] = ys[k * n + i, j] = th[k, i, j]
                path[k, i, PathColumn.D1 + j] = dys[k * n + i, j] = d1[k, i, j]
                path[k, i, PathColumn.D2 + j] = ddys[k * n + i, j] = d2[k, i, j]
    X, J, DX, DDX, bad = angles(ys, dys, ddys, A_y, cheb, counts, bounds, cols, A_k)
    bad_node = np.empty(nb, dtype=np.int64)
    bad_node[:] = -1  # (np.full would compile an implementation of its own)
    for k in range(count):
        b = rows[k]
        for j in range(4):
            for i in range(4):
                ends[b, End.COEFFICIENTS + 4 * j + i] = coef[k, j, i]
        for i in range(n):
            if bad[k * n + i] and bad_node[b] < 0:
                bad_node[b] = i
                status[b] = Status.KNEE_MAP_PATH
    return rows, bad_node, path, X, J, DX, DDX


@kernel
def lane_margins(X, J, DX, DDX, tau, mdx, frames, mass, gravity, S, rows, ends, path, W, L, Lf,
                 limits, settings, offsets, inverse_scales):  # fmt: skip
    """:func:`profile_post` and :func:`step_margins` of the steps ``rows`` (from
    :func:`lane_path`) in one call: ``(cost (R,) [J/m], scaled margins (R, M), flags (R,
    Flag.WIDTH))`` (see :func:`step_margins` for the other arguments and the flags)."""
    profile = profile_post(X, J, DX, DDX, tau, mdx, frames, mass, gravity, S)
    picked = np.empty((rows.shape[0], _END))  # the rows evaluated, C-contiguous
    for k in range(rows.shape[0]):
        for j in range(_END):
            picked[k, j] = ends[rows[k], j]
    _, _, st, _, scaled, flags = step_margins(profile, path, picked, mass, gravity,
                                              (W, L, Lf), limits, settings, offsets,
                                              inverse_scales)  # fmt: skip
    return st[:, SV.COST].copy(), scaled, flags
