"""Kernels of the path: virtual constraints, tree angles of the knee maps, and the reduction of
Pinocchio's tree quantities to a path profile in the seed's coordinates."""

from __future__ import annotations

import numpy as np

from ._jit import kernel

#: How far (in the mapped variable on [-1, 1]) a point may lie outside an interpolant's interval
#: and still count as inside: rounding of the mapping, not a modelling choice.
EDGE_TOLERANCE = 1e-12


@kernel
def hermite_path(q1s, q1e, y0, m0, y1, m1, s):
    """Cubics (eq. 11) of B steps and Theta(q1) with two q1-derivatives (for eqs. 12-13).

    Args:
        q1s, q1e: q1 at the start and end of each step, (B,) [rad].
        y0, m0, y1, m1: theta1..4 and slopes at the start and end, (B, 4).
        s: Chebyshev-Lobatto nodes on [-1, 1] from +1 down to -1, (n,).

    Returns:
        ``(coefficients (B, 4, 4), q1 (B, n), theta (B, n, 5), d1 (B, n, 5), d2 (B, n, 5))``.
    """
    nb, n = q1s.shape[0], s.shape[0]
    coef = np.empty((nb, 4, 4))
    q1 = np.empty((nb, n))
    th = np.empty((nb, n, 5))
    d1 = np.empty((nb, n, 5))
    d2 = np.empty((nb, n, 5))
    for b in range(nb):
        q0 = q1s[b]
        h = q1e[b] - q0
        for j in range(4):
            secant = (y1[b, j] - y0[b, j]) / h
            c2 = (3.0 * secant - 2.0 * m0[b, j] - m1[b, j]) / h
            c3 = (m0[b, j] + m1[b, j] - 2.0 * secant) / (h * h)
            coef[b, j, 0] = y0[b, j] - q0 * (m0[b, j] - q0 * (c2 - q0 * c3))
            coef[b, j, 1] = m0[b, j] - q0 * (2.0 * c2 - 3.0 * q0 * c3)
            coef[b, j, 2] = c2 - 3.0 * q0 * c3
            coef[b, j, 3] = c3
        for i in range(n):
            q = q1e[b] + 0.5 * (s[i] + 1.0) * (q0 - q1e[b])
            q1[b, i] = q
            for j in range(4):
                a0, a1, a2, a3 = coef[b, j, 0], coef[b, j, 1], coef[b, j, 2], coef[b, j, 3]
                th[b, i, j] = a0 + q * (a1 + q * (a2 + q * a3))
                d1[b, i, j] = a1 + q * (2.0 * a2 + q * 3.0 * a3)
                d2[b, i, j] = 2.0 * a2 + 6.0 * q * a3
            th[b, i, 4] = q
            d1[b, i, 4] = 1.0
            d2[b, i, 4] = 0.0
    return coef, q1, th, d1, d2


@kernel
def bezier_offsets(q1s, q1e, offsets, basis, th, d1, d2):
    """Add the interior control points' offsets of Bezier virtual constraints to B paths (the
    Bezier family of the virtual constraints of eq. (11), with their q1-derivatives of eqs. 12-13).

    A Bezier polynomial of degree M whose interior control points lie ``offsets`` away from the
    cubic's is the cubic plus ``sum_k offset_jk B_k^M(s)`` over the interior k = 2..M-2, with the
    normalised ``s = (q1_start - q1) / (q1_start - q1_end)`` (``ds/dq1 = 1 / (q1_end -
    q1_start)``); the cubic's part is :func:`hermite_path`'s.

    Args:
        q1s, q1e: q1 at the start and end of each step, (B,) [rad].
        offsets: Offsets of the interior control points, (B, 4, M - 3) [rad].
        basis: The interior Bernstein polynomials at the nodes and their first two s-derivatives,
            (3, n, M - 3) (``bernstein(M, s)[:, :, 2:M-1]``).
        th, d1, d2: The paths of :func:`hermite_path`, (B, n, 5), completed in place.
    """
    nb, nk, n = offsets.shape[0], offsets.shape[2], basis.shape[1]
    for b in range(nb):
        ds = 1.0 / (q1e[b] - q1s[b])
        for i in range(n):
            for j in range(4):
                v = 0.0
                dv = 0.0
                d2v = 0.0
                for c in range(nk):
                    a = offsets[b, j, c]
                    v += a * basis[0, i, c]
                    dv += a * basis[1, i, c]
                    d2v += a * basis[2, i, c]
                th[b, i, j] += v
                d1[b, i, j] += dv * ds
                d2[b, i, j] += d2v * ds * ds


@kernel
def chebyshev_basis(s, basis):
    """Fill ``basis`` (n,) with T_0(s) .. T_{n-1}(s) by the three-term recurrence."""
    basis[0] = 1.0
    if basis.shape[0] > 1:
        basis[1] = s
    for c in range(2, basis.shape[0]):
        basis[c] = 2.0 * s * basis[c - 1] - basis[c - 2]


@kernel
def chebyshev_series(x, coefficients, lower, upper):
    """Chebyshev series on [lower, upper] at the points x (N,): ``(values (N, k), bad (N,))``.

    Args:
        x: Points, (N,).
        coefficients: Series of k functions, (degree + 1, k) (``numpy.polynomial.chebyshev``'s
            layout, in the variable mapped from [lower, upper] to [-1, 1]).
        lower, upper: Interval of the series.

    Returns:
        The values, and True at the points outside the interval or not finite (their rows are
        clamped to the nearest end).
    """
    n, k = x.shape[0], coefficients.shape[1]
    out = np.empty((n, k))
    basis = np.empty(coefficients.shape[0])
    bad = np.zeros(n, dtype=np.bool_)
    for p in range(n):
        s = (2.0 * x[p] - lower - upper) / (upper - lower)
        if not abs(s) <= 1.0 + EDGE_TOLERANCE:
            bad[p] = True
            s = 1.0 if s > 0 else -1.0
        chebyshev_basis(s, basis)
        for r in range(k):
            v = 0.0
            for c in range(basis.shape[0]):
                v += basis[c] * coefficients[c, r]
            out[p, r] = v
    return out, bad


@kernel
def angles(ys, dys, ddys, A_y, cheb, counts, bounds, cols, A_k):
    """Tree angles X (eq. 6; base left at 0), Jacobians J = dX/dTheta, and path velocities.

    ``X = Theta A_y + sum_k k(theta_k) A_k`` with the knee joints ``k`` of every nonlinear knee
    interpolated by its Chebyshev series (``KneeMap``); ``DX = J y'``, ``DDX = J y'' + b`` with
    the knee drift ``b = k''(theta) theta'^2 A_k``.

    Args:
        ys, dys, ddys: Path points and their first two path derivatives, (N, 5).
        A_y: Linear part, (5, nx).
        cheb: Stacked Chebyshev coefficients of each knee map (values, first and second
            derivatives), (K, degree + 1, 3 kmax).
        counts: Number of tree joints of each knee map, (K,).
        bounds: Interpolated knee range of each map, (K, 2) [rad].
        cols: Theta column of each knee angle, (K,).
        A_k: Rows of each map's joints in X, (K, kmax, nx).

    Returns:
        ``(X (N, nx), J (N, nx, 5), DX (N, nx), DDX (N, nx), bad (N,))`` where ``bad`` is True at
        the points whose knee angle lies outside its map (their angle is clamped to the map).
    """
    npt, nx = ys.shape[0], A_y.shape[1]
    X = np.zeros((npt, nx))
    J = np.empty((npt, nx, 5))
    DX = np.zeros((npt, nx))
    DDX = np.zeros((npt, nx))
    bad = np.zeros(npt, dtype=np.bool_)
    ncoef = cheb.shape[1]
    basis = np.empty(ncoef)
    for p in range(npt):
        for i in range(nx):
            x = 0.0
            for j in range(5):
                x += ys[p, j] * A_y[j, i]
                J[p, i, j] = A_y[j, i]
            X[p, i] = x
        for k in range(cheb.shape[0]):
            lo, hi = bounds[k, 0], bounds[k, 1]
            col = cols[k]
            s = (2.0 * ys[p, col] - lo - hi) / (hi - lo)
            if not abs(s) <= 1.0 + EDGE_TOLERANCE:
                bad[p] = True
                s = 1.0 if s > 0 else -1.0
            chebyshev_basis(s, basis)
            nk = counts[k]
            slope = dys[p, col]
            for r in range(nk):
                v = 0.0
                dv = 0.0
                d2v = 0.0
                for c in range(ncoef):
                    v += basis[c] * cheb[k, c, r]
                    dv += basis[c] * cheb[k, c, nk + r]
                    d2v += basis[c] * cheb[k, c, 2 * nk + r]
                drift = d2v * slope * slope
                for i in range(nx):
                    a = A_k[k, r, i]
                    X[p, i] += v * a
                    J[p, i, col] += dv * a
                    DDX[p, i] += drift * a
        for i in range(2, nx):
            dx = 0.0
            ddx = 0.0
            for j in range(5):
                dx += J[p, i, j] * dys[p, j]
                ddx += J[p, i, j] * ddys[p, j]
            DX[p, i] = dx
            DDX[p, i] += ddx
        DX[p, 0] = DX[p, 1] = DDX[p, 0] = DDX[p, 1] = 0.0
    return X, J, DX, DDX, bad


@kernel
def profile_post(X, J, DX, DDX, tau, mdx, frames, mass, gravity, S):
    """Reduce Pinocchio's tree quantities (base at rest) to a path profile in Theta.

    Eq. (1) by powers of the path rate: f of eq. (15) and df/dq1 of eq. (16) are the q1 rows of
    Q1 and Q2; D_Gamma (eq. 10) and the slopes of the actuated angles (eqs. 7-9) come from S.

    The compiled body of ``FastSingleSupport.profile`` after its Pinocchio calls (see there for
    the Galilean argument). X, J and DX are completed in place with the base rows.

    Positions need no Pinocchio call: q1 at fixed (theta1..theta4) turns the whole robot about
    the stance foot, at the origin, so every point P of the robot has ``(x_P, z_P) = (dz_P/dq1,
    -dx_P/dq1)``: the base position from the q1 column of J, the CoM and the swing foot from
    those of ``J_com J`` and ``J_swing J``. The classical acceleration of the stance foot with
    the base at rest is ``J_foot DDX + dJ_foot DX`` (the LOCAL_WORLD_ALIGNED Jacobian and its
    time derivative along DX, which is the classical acceleration's drift).

    Args:
        X, J, DX, DDX: From :func:`angles`, (N, nx), (N, nx, 5), (N, nx), (N, nx).
        tau, mdx: ``rnea(X, DX, DDX)`` and ``rnea(X, 0, DX)`` with the base at rest, (N, nx).
        frames: Per point, stacked by rows (N, 21, nx): the CoM Jacobian (rows 0-2), the stance-
            and swing-foot Jacobians (LOCAL_WORLD_ALIGNED, rows 3-8 and 9-14) and the time
            derivative of the stance-foot Jacobian along DX (rows 15-20).
        mass: Total mass [kg]. gravity: [m/s^2]. S: Actuator rows, (4, nx).

    Returns:
        ``(Q1, Q2, G (N, 5), D (N, 5, 4), slope (N, 4), com (N, 2), com1, com2, swing (N, 2))``.
    """
    npt, nx = X.shape
    Q1 = np.empty((npt, 5))
    Q2 = np.empty((npt, 5))
    G = np.empty((npt, 5))
    D = np.empty((npt, 5, 4))
    slope = np.empty((npt, 4))
    com_out = np.empty((npt, 2))
    com1 = np.empty((npt, 2))
    com2 = np.empty((npt, 2))
    swing = np.empty((npt, 2))
    grav = np.empty(nx)
    t = np.empty(nx)
    md = np.empty(nx)
    foot = np.empty(2)
    jcom, jfoot, jswing, dfoot = frames[:, :3], frames[:, 3:9], frames[:, 9:15], frames[:, 15:]
    for p in range(npt):
        for k in range(2):
            acc = 0.0  # the base rows of DX and DDX are still zero here
            for i in range(2, nx):
                acc += jfoot[p, 2 * k, i] * DDX[p, i] + dfoot[p, 2 * k, i] * DX[p, i]
            foot[k] = acc
        for k in range(2):
            r = 2 * k  # x and z rows of the 3D quantities
            vb = 0.0
            for i in range(2, nx):
                vb -= jfoot[p, r, i] * DX[p, i]
            DX[p, k] = vb
            for j in range(5):
                a = 0.0
                for i in range(2, nx):
                    a -= jfoot[p, r, i] * J[p, i, j]
                J[p, k, j] = a
        X[p, 0], X[p, 1] = J[p, 1, 4], -J[p, 0, 4]  # the base turns about the stance foot
        ab_x, ab_z = -foot[0], -foot[1]
        vb_x, vb_z = DX[p, 0], DX[p, 1]
        for i in range(nx):
            jx, jz = jcom[p, 0, i], jcom[p, 2, i]
            grav[i] = mass * gravity * jz
            t[i] = tau[p, i] + mass * (jx * ab_x + jz * ab_z)
            md[i] = mdx[p, i] - grav[i] + mass * (jx * vb_x + jz * vb_z)
        for j in range(5):
            g_j = 0.0
            q1_j = 0.0
            q2_j = 0.0
            for i in range(nx):
                g_j += J[p, i, j] * grav[i]
                q1_j += J[p, i, j] * md[i]
                q2_j += J[p, i, j] * t[i]
            G[p, j] = g_j
            Q1[p, j] = q1_j
            Q2[p, j] = q2_j - g_j
            for a in range(4):
                acc = 0.0
                for i in range(nx):
                    acc += J[p, i, j] * S[a, i]
                D[p, j, a] = acc
        for a in range(4):
            acc = 0.0
            for i in range(nx):
                acc += DX[p, i] * S[a, i]
            slope[p, a] = acc
        for k in range(2):
            r = 2 * k
            acc = 0.0
            turn = 0.0  # dG/dq1
            turn_swing = 0.0
            for i in range(nx):
                acc += jcom[p, r, i] * DX[p, i]
                turn += jcom[p, r, i] * J[p, i, 4]
                turn_swing += jswing[p, r, i] * J[p, i, 4]
            com1[p, k] = acc
            com2[p, k] = (t[k] - grav[k]) / mass
            if k == 0:
                com_out[p, 1], swing[p, 1] = -turn, -turn_swing
            else:
                com_out[p, 0], swing[p, 0] = turn, turn_swing
    return Q1, Q2, G, D, slope, com_out, com1, com2, swing
