"""Four-bar knee: the seed's closure equations, its torque map (eq. 10) and the polycentric centre.

The loop closure itself is solved generically by :class:`~bipedknee.model.reduction.Reduction` on the
Pinocchio tree; this module holds what is specific to the four-bar knee of the seed (section
III-B): the closed-form closure equations with the reconstruction's offset angles, the constant
torque map of eq. (10) in the 9 tree coordinates, and the knee's instantaneous centre of rotation.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .._validation import as_vector
from ..exceptions import InvalidInput
from .biped import Biped

#: The seed's eq. (10): D_Gamma in the tree coordinates (theta1..4, q1, q_g11, q_g12, q_g21, q_g22).
SEED_TORQUE_MAP = np.array(
    [
        [1, 0, 0, 1],
        [0, 1, 0, -1],
        [0, 0, 1, 1],
        [0, 0, 0, 0],
        [-1, 0, 0, -1],
        [0, 0, 0, 0],
        [1, 0, 0, 0],
        [0, 0, 0, 0],
        [0, 0, 0, 1],
    ],
    dtype=float,
)


#: Most flexion angles :func:`center_over_flexion` evaluates: each takes a loop-closure solve
#: (about 0.1 ms), and a figure needs a few hundred; 100 000 bounds a call to seconds.
MAX_FLEXION_SAMPLES = 100_000


def _require_four_bar(biped: Biped) -> None:
    if not isinstance(biped, Biped):
        raise InvalidInput("biped", biped, "a Biped (see bipedknee.load_biped)")
    if not biped.is_closed_loop or not all(c.four_bar for c in biped.description.closures):
        raise InvalidInput("biped", biped.name, "a robot with four-bar knees")


def seed_closure_residual(biped: Biped, theta, stance: str = "left") -> np.ndarray:
    """Residual of the seed's four closure equations (section III-B-3) at a configuration [m].

    The seed writes them with the pivot segments l_a, l_c normal to the shin and thigh; the
    reconstruction adds the fixed offsets beta_a, beta_c (robots/README.md):

        -l_a cos(q1 + beta_a) - l_b sin q_g11 + l_c cos(q2 + beta_c) + l_d sin q_g12 = 0
        -l_a sin(q1 + beta_a) + l_b cos q_g11 + l_c sin(q2 + beta_c) - l_d cos q_g12 = 0

    and the same for the swing leg with (q4, q3, q_g21, q_g22).
    """
    _require_four_bar(biped)
    full, _, _ = biped.tree_coordinates(theta, stance=stance)
    t1, t2, t3, t4, q1, qg11, qg12, qg21, qg22 = full
    q2 = q1 - t1
    q5 = t2 + q2
    q3 = q5 - t3
    q4 = t4 + q3
    fb = biped.description.closures[0].four_bar
    la, lb, lc, ld = fb["l_a"], fb["l_b"], fb["l_c"], fb["l_d"]
    ba, bc = fb["beta_a"], fb["beta_c"]

    def equations(qs, qt, qgb, qgd):
        return [
            -la * np.cos(qs + ba) - lb * np.sin(qgb) + lc * np.cos(qt + bc) + ld * np.sin(qgd),
            -la * np.sin(qs + ba) + lb * np.cos(qgb) + lc * np.sin(qt + bc) - ld * np.cos(qgd),
        ]

    return np.array(equations(q1, q2, qg11, qg12) + equations(q4, q3, qg21, qg22))


def tree_torque_map(biped: Biped, theta, stance: str = "left") -> np.ndarray:
    """D_Gamma of eq. (10) in the 9 tree coordinates of eq. (6), from the model (9 x 4)."""
    _require_four_bar(biped)
    full, _, _ = biped.tree_coordinates(theta, stance=stance)
    return biped.reduction("tree", stance).state(full).torque_map


def instantaneous_center(biped: Biped, theta, side: str = "left", stance: str = "left"):
    """Instantaneous centre of rotation of the thigh relative to the shin of one leg.

    It is the point where the relative velocity of the two links vanishes; for a revolute knee it
    is the knee axis, for a four-bar knee the intersection of the bar lines.

    Args:
        biped: The biped.
        theta: Configuration [rad].
        side: Leg whose knee is wanted.
        stance: Stance leg of the coordinates.

    Returns:
        ``(world, shin)``: the centre (x, z) in the world [m], and in the shin frame relative to the
        knee point K_s (x forward, z along the shin) [m].
    """
    if not isinstance(biped, Biped):
        raise InvalidInput("biped", biped, "a Biped (see bipedknee.load_biped)")
    if side not in ("left", "right"):
        raise InvalidInput("side", side, "'left' or 'right'")
    st = biped.state(theta, stance=stance)
    legs = biped.description.legs
    model, data = biped.model, st.data
    which = 0 if side == stance else 3
    dtheta = np.zeros(5)
    dtheta[which] = 1.0
    dx = st.jacobian @ dtheta
    pin.forwardKinematics(model, data, st.x, dx)
    pin.updateFramePlacements(model, data)
    twists = {}
    for link in (legs[side].thigh, legs[side].shin):
        fid = biped.frame_id(link)
        v = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        origin = data.oMf[fid].translation
        twists[link] = (v.linear[[0, 2]], -v.angular[1], origin[[0, 2]])
    (vt, wt, ot), (vs, ws, os_) = twists[legs[side].thigh], twists[legs[side].shin]
    # v_i(p) = v_i + w_i * perp(p - o_i), perp(r) = (-r_z, r_x); solve v_t(p) = v_s(p)
    w = wt - ws
    rhs = vs - vt + wt * _perp(ot) - ws * _perp(os_)
    # w * perp(p) = rhs  ->  p = (rhs_z, -rhs_x) / w
    p = np.array([rhs[1], -rhs[0]]) / w
    knee = data.oMf[biped.frame_id(f"{side}_knee_point")]
    rel = knee.rotation.T @ (np.array([p[0], 0.0, p[1]]) - knee.translation)
    return p, rel[[0, 2]]


def _perp(r: np.ndarray) -> np.ndarray:
    return np.array([-r[1], r[0]])


def center_over_flexion(biped: Biped, flexion) -> np.ndarray:
    """Knee centre of rotation in the shin frame (relative to K_s) over knee flexion angles.

    Args:
        biped: The biped.
        flexion: Knee flexion angles -theta1 [rad] (positive flexes the knee).

    Returns:
        Array (n, 2) of (x, z) positions [m].
    """
    if not isinstance(biped, Biped):
        raise InvalidInput("biped", biped, "a Biped (see bipedknee.load_biped)")
    try:
        size = np.atleast_1d(np.asarray(flexion, dtype=float)).size
    except (TypeError, ValueError):
        raise InvalidInput("flexion", flexion, "knee flexion angles [rad]") from None
    if size > MAX_FLEXION_SAMPLES:
        raise InvalidInput(
            "flexion", flexion, f"at most {MAX_FLEXION_SAMPLES} angles (MAX_FLEXION_SAMPLES)"
        )
    flexion = as_vector(np.atleast_1d(np.asarray(flexion, dtype=float)), size, "flexion")
    out = []
    for phi in flexion:
        out.append(instantaneous_center(biped, np.array([-phi, 0.0, 0.0, 0.0, 0.0]))[1])
    return np.array(out)
