"""Kernel of a step's zero dynamics, torques, integrals and constraint margins.

:func:`step_margins` runs, for every step of a batch, :func:`zero_dynamics_of_step`,
:func:`node_quantities` and :func:`energies_of_step`, then writes the margins of each constraint
group (:func:`boundary_margins` for the groups of the boundary, :func:`path_margins` for those
checked along the path) where the problem's ``offsets`` put them. Every column is named in
:mod:`.layout`; a new constraint group is one declaration in the registry
(:mod:`bipedknee.gait.constraints`) plus its formula in one of these two functions, and a new
quantity at the check points its columns in :func:`node_quantities` (see the checklist in
``docs/architecture.md``). The guards of the formulas are the registry's.
"""

from __future__ import annotations

import numpy as np

from ..constraints import F_FLOOR, RATE_GUARD, SURROGATE_F_FLOOR, SURROGATE_SIGMA2_FLOOR
from ._jit import kernel, solve_in_place
from .layout import (
    Dense,
    End,
    Flag,
    Group,
    ImpactRow,
    NodeScalar,
    NodeVector,
    PathColumn,
    Setting,
)
from .layout import StepValue as SV

#: Numerical guards (not modelling choices): |f(q1_end)| below which delta is undefined
#: [kg m^2]; |1 - delta^2| below which the orbit's sigma-^2 is undefined; the sigma-^2 that
#: stands for it then (a large negative value: no orbit).
F_END_GUARD = 1e-9
ONE_MINUS_DELTA2_GUARD = 1e-12
NO_ORBIT_SIGMA2 = -1e9

# widths as plain integers (array shapes)
_NODE_SCALARS, _NODE_VECTORS = int(NodeScalar.WIDTH), int(NodeVector.WIDTH)
_STEP_VALUES, _FLAGS, _DENSE = int(SV.WIDTH), int(Flag.WIDTH), int(Dense.WIDTH)


@kernel(inline=True)
def zero_dynamics_of_step(b, o, Q1, Q2, G, com, w, theta_start, theta_end, W, mass, gravity, sc,
                          st, flags, integrand):  # fmt: skip
    """The periodic zero dynamics of step b (its nodes from row o of the profile): the node
    scalars ``sc[b]``, delta, sigma-^2 and the periods in ``st[b]``, and its flags of delta and
    of the orbit (see :mod:`bipedknee.gait.zero_dynamics` for the formulas, eqs. 14-29)."""
    n = W.shape[0]
    half = 0.5 * (theta_start[b, 4] - theta_end[b, 4])
    for i in range(n):
        sc[b, i, NodeScalar.F] = Q1[o + i, 4]
        integrand[i] = -2.0 * mass * gravity * com[o + i, 0] * Q1[o + i, 4]
    for i in range(n):
        acc = 0.0
        for k in range(n):
            acc += W[i, k] * integrand[k]
        sc[b, i, NodeScalar.PHI] = half * acc
    f_end = sc[b, n - 1, NodeScalar.F]
    defined = abs(f_end) > F_END_GUARD
    flags[b, Flag.DELTA_DEFINED] = defined
    delta = sc[b, 0, NodeScalar.F] * -w[b, 4] / f_end if defined else np.inf
    dz = delta if defined else 0.0
    one_minus = 1.0 - dz * dz
    if abs(one_minus) > ONE_MINUS_DELTA2_GUARD:
        sms = sc[b, n - 1, NodeScalar.PHI] / one_minus
    else:
        sms = NO_ORBIT_SIGMA2
    st[b, SV.DELTA], st[b, SV.DELTA_ORBIT], st[b, SV.SIGMA_MINUS_SQUARED] = delta, dz, sms
    exists = True
    for i in range(n):
        fi = sc[b, i, NodeScalar.F]
        s2 = dz * dz * sms + sc[b, i, NodeScalar.PHI]
        sc[b, i, NodeScalar.SIGMA_SQUARED] = s2
        if not (s2 > 0.0 and fi > 0.0):
            exists = False
        rate = -np.sqrt(s2) / fi if s2 > 0.0 else np.nan
        sc[b, i, NodeScalar.DQ1_ORBIT] = rate
        sc[b, i, NodeScalar.DDQ1_ORBIT] = -(Q2[o + i, 4] * rate * rate + G[o + i, 4]) / fi
        integrand[i] = 1.0 / rate
        # finite surrogates where the orbit does not exist, so that margins stay finite
        f_safe = fi if fi > SURROGATE_F_FLOOR else SURROGATE_F_FLOOR
        rate = -np.sqrt(max(s2, SURROGATE_SIGMA2_FLOOR)) / f_safe
        sc[b, i, NodeScalar.DQ1] = rate
        sc[b, i, NodeScalar.DDQ1] = -(Q2[o + i, 4] * rate * rate + G[o + i, 4]) / f_safe
    flags[b, Flag.ORBIT_EXISTS] = exists
    for i in range(n):
        acc = 0.0
        for k in range(n):
            acc += W[i, k] * integrand[k]
        sc[b, i, NodeScalar.T] = half * acc
    st[b, SV.PERIOD_ORBIT] = sc[b, n - 1, NodeScalar.T]
    total = 0.0
    for k in range(n):
        total += W[n - 1, k] / abs(sc[b, k, NodeScalar.DQ1])
    st[b, SV.PERIOD] = -half * total


@kernel(inline=True)
def node_quantities(b, o, profile, th, d1, d2, mass, gravity, sc, vec, flags, V, P):
    """Torques (actuated rows of eq. 1), actuated rates, ground reaction (eq. 2), Theta's rates at
    the nodes of step b (``vec[b]``), the integrands of its actuator energies (columns
    ``4b..4b+3`` of P) and its columns of V (``Dense.WIDTH`` per step: the registry's path
    quantities) to interpolate to the check points. Theta's rates are those of eqs. 12-13;
    ``profile`` is that of :func:`step_margins`."""
    Q1, Q2, G, D, slope, com, com1, com2, swing = profile
    n = th.shape[1]
    A4 = np.empty((4, 4))
    x4 = np.empty((4, 1))
    c0 = _DENSE * b
    for i in range(n):
        rate, acc_q1 = sc[b, i, NodeScalar.DQ1], sc[b, i, NodeScalar.DDQ1]
        for r in range(4):
            for c in range(4):
                A4[r, c] = D[o + i, r, c]
            x4[r, 0] = Q1[o + i, r] * acc_q1 + Q2[o + i, r] * rate * rate + G[o + i, r]
        if not solve_in_place(A4, x4):
            flags[b, Flag.TORQUE_MAP_SINGULAR] = 1
        for j in range(4):
            vec[b, i, NodeVector.TORQUES + j] = x4[j, 0]
            vec[b, i, NodeVector.ACTUATED_VELOCITY + j] = slope[o + i, j] * rate
            P[i, 4 * b + j] = x4[j, 0] * slope[o + i, j]
        for k in range(2):
            vec[b, i, NodeVector.GROUND_REACTION + k] = mass * (
                com1[o + i, k] * acc_q1 + com2[o + i, k] * rate * rate
            )
        vec[b, i, NodeVector.GROUND_REACTION + 1] += mass * gravity
        for j in range(5):
            vec[b, i, NodeVector.DTHETA + j] = d1[b, i, j] * rate
            vec[b, i, NodeVector.DDTHETA + j] = d1[b, i, j] * acc_q1 + d2[b, i, j] * rate * rate
        for j in range(4):
            V[i, c0 + Dense.TORQUES + j] = vec[b, i, NodeVector.TORQUES + j]
            V[i, c0 + Dense.ACTUATED_VELOCITY + j] = vec[b, i, NodeVector.ACTUATED_VELOCITY + j]
            V[i, c0 + Dense.THETA + j] = th[b, i, j]
        for k in range(2):
            V[i, c0 + Dense.GROUND_REACTION + k] = vec[b, i, NodeVector.GROUND_REACTION + k]
            V[i, c0 + Dense.SWING_FOOT + k] = swing[o + i, k]
        V[i, c0 + Dense.F] = sc[b, i, NodeScalar.F]
        V[i, c0 + Dense.SIGMA_SQUARED] = sc[b, i, NodeScalar.SIGMA_SQUARED]


@kernel(inline=True)
def energies_of_step(b, fine, q1_span, d, st):
    """Actuator energies of step b (trapezoids of ``|Gamma alpha'|`` on the fine grid, exact where
    it changes sign), the cost C_W of eq. 30 (their sum over the step length) and the mean speed."""
    mf = fine.shape[0]
    h = abs(q1_span) / (mf - 1)
    e = 0.0
    for j in range(4):
        c = 4 * b + j
        acc = 0.0
        for i in range(mf - 1):
            u, v = fine[i, c], fine[i + 1, c]
            a, z = abs(u), abs(v)
            acc += (a * a + z * z) / (a + z) if u * v < 0.0 else a + z
        st[b, SV.ENERGIES + j] = 0.5 * h * acc
        e += st[b, SV.ENERGIES + j]
    st[b, SV.COST] = e / d
    st[b, SV.SPEED] = d / st[b, SV.PERIOD]


@kernel(inline=True)
def boundary_margins(row, st_b, q1_span, w4, settings, offsets):
    """The margins of the groups of the step's boundary (one value each, two for the impulse
    cone of eq. 34) into ``row`` at ``offsets`` (a group at -1 is absent)."""
    o = offsets[Group.STEP_ANGLE]
    if o >= 0:
        row[o] = q1_span - settings[Setting.MIN_STEP_ANGLE]
    o = offsets[Group.POST_IMPACT_RATE]
    if o >= 0:
        rate = -w4 if abs(w4) > RATE_GUARD else RATE_GUARD
        row[o] = rate - settings[Setting.MIN_POST_IMPACT_RATE]
    o = offsets[Group.IMPULSE_FRICTION]
    if o >= 0:
        mu = settings[Setting.FRICTION_COEFFICIENT]
        impulse_x, impulse_z = st_b[SV.IMPULSE], st_b[SV.IMPULSE + 1]
        row[o] = mu * impulse_z - impulse_x
        row[o + 1] = mu * impulse_z + impulse_x
    o = offsets[Group.REAR_FOOT_LIFTOFF]
    if o >= 0:
        row[o] = st_b[SV.REAR + 1] - settings[Setting.MIN_LIFTOFF_SPEED]
    o = offsets[Group.LANDING_VELOCITY]
    if o >= 0:
        row[o] = -st_b[SV.LANDING + 1] - settings[Setting.MIN_LANDING_SPEED]
    o = offsets[Group.MAX_DELTA]
    if o >= 0:
        delta = st_b[SV.DELTA]
        row[o] = settings[Setting.MAX_DELTA] - abs(delta) if np.isfinite(delta) else -1.0
    o = offsets[Group.SPEED]
    if o >= 0:
        row[o] = st_b[SV.SPEED] - settings[Setting.SPEED]


@kernel(inline=True)
def path_margins(row, dense, c0, d, limits, settings, offsets):
    """The margins of the groups checked along the path, from the step's columns ``c0 +
    Dense.*`` of ``dense`` (its quantities at the check points), into ``row`` at ``offsets``
    (the seed's eqs. 31-33 and 35 among them)."""
    mc = dense.shape[0]
    mu = settings[Setting.FRICTION_COEFFICIENT]
    o = offsets[Group.F_POSITIVE]
    if o >= 0:
        for i in range(mc):
            row[o + i] = dense[i, c0 + Dense.F] - settings[Setting.MIN_F_Q1]
    o = offsets[Group.Q1_RATE]
    if o >= 0:
        for i in range(mc):
            floor = settings[Setting.MIN_Q1_RATE] * max(dense[i, c0 + Dense.F], F_FLOOR)
            row[o + i] = dense[i, c0 + Dense.SIGMA_SQUARED] - floor * floor
    o = offsets[Group.FRICTION]
    if o >= 0:
        for i in range(mc):
            fx = dense[i, c0 + Dense.GROUND_REACTION]
            fz = dense[i, c0 + Dense.GROUND_REACTION + 1]
            row[o + i] = mu * fz - abs(fx)
    o = offsets[Group.CLEARANCE]
    if o >= 0:  # the quartic of eq. (35) over [start d, d], zero outside (interior points)
        h_clear, start = settings[Setting.CLEARANCE], settings[Setting.CLEARANCE_START]
        for i in range(1, mc - 1):  # start -1 (the default span -d..d): u = (x + d) / (2 d)
            u = (dense[i, c0 + Dense.SWING_FOOT] - start * d) / ((1.0 - start) * d)
            zf = 16.0 * h_clear * u * u * (1.0 - u) * (1.0 - u) if 0.0 < u < 1.0 else 0.0
            row[o + i - 1] = dense[i, c0 + Dense.SWING_FOOT + 1] - zf
    o = offsets[Group.JOINT_LIMITS]
    if o >= 0:
        for i in range(mc):
            for j in range(4):
                row[o + 4 * i + j] = limits[1, j] - abs(
                    dense[i, c0 + Dense.THETA + j] - limits[0, j]
                )
    o = offsets[Group.MOTOR_TEMPLATE]
    if o >= 0:
        stall, kslope = settings[Setting.STALL_TORQUE], settings[Setting.TORQUE_SPEED_SLOPE]
        for i in range(mc):
            for j in range(4):
                torque = abs(dense[i, c0 + Dense.TORQUES + j])
                rate = abs(dense[i, c0 + Dense.ACTUATED_VELOCITY + j])
                row[o + 4 * i + j] = stall - torque - kslope * rate


@kernel
def step_margins(profile, path, ends, mass, gravity, grids, limits, settings, offsets,
                 inverse_scales):  # fmt: skip
    """Periodic zero dynamics, torques, integrals and every margin of B steps.

    Args:
        profile: Path profile at the B n nodes (step-major): ``(Q1, Q2, G, D, slope, com, com1,
            com2, swing)`` of :func:`~bipedknee.gait.kernels.profile_post`.
        path: Theta(q1) and its q1-derivatives, (B, n, ``PathColumn.WIDTH``).
        ends: The boundary of each step, (B, ``End.WIDTH``) (:mod:`.layout`).
        mass, gravity: [kg], [m/s^2].
        grids: ``(W, L, Lf)``: the cumulative integration matrix on the nodes (n, n), the
            interpolation to the check points (mc, n) and to the fine grid of the energies
            (mf, n).
        limits: Centre and half-range of the joint stops, (2, 4) [rad].
        settings: The scalar settings, (``len(Setting)``,), by :class:`~.layout.Setting`.
        offsets: Where each group's margins start in the problem's row of margins, by
            :class:`~.layout.Group` (-1: a group the problem does not have).
        inverse_scales: One over the scale of each margin of the row, (M,).

    Returns:
        ``(node_scalars (B, n, NodeScalar.WIDTH), node_vectors (B, n, NodeVector.WIDTH),
        step_values (B, StepValue.WIDTH), margins (B, M), scaled margins (B, M), flags (B,
        Flag.WIDTH))``, columns named in :mod:`.layout`; ``flags[:, Flag.BAD_MARGIN]`` is the
        first non-finite margin of the step (-1: none), which is then set to -1 (scaled).
    """
    Q1, Q2, G, D, slope, com, com1, com2, swing = profile
    W, L, Lf = grids
    nb, n = path.shape[0], path.shape[1]
    th = path[:, :, PathColumn.THETA : PathColumn.THETA + 5]
    d1 = path[:, :, PathColumn.D1 : PathColumn.D1 + 5]
    d2 = path[:, :, PathColumn.D2 : PathColumn.D2 + 5]
    theta_start = ends[:, End.THETA_START : End.THETA_START + 5]
    theta_end = ends[:, End.THETA_END : End.THETA_END + 5]
    w = ends[:, End.W : End.W + 5]
    sc = np.empty((nb, n, _NODE_SCALARS))
    vec = np.empty((nb, n, _NODE_VECTORS))
    st = np.empty((nb, _STEP_VALUES))
    flags = np.zeros((nb, _FLAGS), dtype=np.int64)
    V = np.empty((n, nb * _DENSE))  # columns interpolated to the check points
    P = np.empty((n, nb * 4))  # integrands of the actuator energies
    integrand = np.empty(n)
    for b in range(nb):
        o = b * n  # first node of the step in the profile
        zero_dynamics_of_step(b, o, Q1, Q2, G, com, w, theta_start, theta_end, W, mass, gravity,
                              sc, st, flags, integrand)  # fmt: skip
        node_quantities(b, o, profile, th, d1, d2, mass, gravity, sc, vec, flags, V, P)
        rate_end = abs(sc[b, n - 1, NodeScalar.DQ1])
        for k in range(2):  # impulse, rear-foot and landing-foot velocities
            impact = End.IMPACT
            st[b, SV.IMPULSE + k] = ends[b, impact + ImpactRow.IMPULSE + k] * rate_end
            st[b, SV.REAR + k] = ends[b, impact + ImpactRow.REAR_VELOCITY + k] * rate_end
            st[b, SV.LANDING + k] = ends[b, impact + ImpactRow.LANDING_VELOCITY + k] * rate_end
    fine = np.dot(Lf, P)
    for b in range(nb):
        energies_of_step(b, fine, theta_start[b, 4] - theta_end[b, 4], ends[b, End.D], st)
    dense = np.dot(L, V)
    M = inverse_scales.shape[0]
    stacked = np.empty((nb, M))
    scaled = np.empty((nb, M))
    for b in range(nb):
        row = stacked[b]
        q1_span = theta_start[b, 4] - theta_end[b, 4]
        boundary_margins(row, st[b], q1_span, w[b, 4], settings, offsets)
        path_margins(row, dense, _DENSE * b, ends[b, End.D], limits, settings, offsets)
        flags[b, Flag.BAD_MARGIN] = -1
        for j in range(M):
            value = row[j]
            if not np.isfinite(value):
                if flags[b, Flag.BAD_MARGIN] < 0:
                    flags[b, Flag.BAD_MARGIN] = j
                value = -1.0 / inverse_scales[j]  # never hand NaN to the optimiser
                row[j] = value
            scaled[b, j] = value * inverse_scales[j]
    return sc, vec, st, stacked, scaled, flags
