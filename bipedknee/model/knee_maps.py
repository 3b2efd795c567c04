"""Knee maps: the tree joints inside a knee as explicit functions of its knee angle.

A knee (revolute or four-bar) is a one-degree-of-freedom mechanism, so the tree joints inside a
knee are functions of its knee angle ``theta = q_shin - q_thigh`` alone. :class:`KneeMap` samples
the loop-closure solution (Newton, :class:`~bipedknee.model.reduction.Reduction`) at Chebyshev
nodes of the knee range once per robot and interpolates it with its first two derivatives
(spectral accuracy, checked against Newton in the tests). The gait layer's explicit kinematics
(:mod:`bipedknee.gait.fast_profile`) evaluate these series in compiled code.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.polynomial import chebyshev as cheb

from ..exceptions import AssemblyError

if TYPE_CHECKING:  # pragma: no cover
    from .biped import Biped


class KneeMap:
    """Tree joints of one knee as functions of its knee angle theta [rad].

    Args:
        biped: The biped.
        side: Leg.
        degree: Chebyshev degree of the interpolation.
        margin: Extension of the sampled range beyond the knee stops [rad].
    """

    def __init__(self, biped: Biped, side: str, degree: int = 48, margin: float = 0.15):
        legs = biped.description.legs
        leg = legs[side]
        model = biped.model
        thigh_joint = model.frames[model.getBodyId(leg.thigh)].parentJoint
        shin_joint = model.frames[model.getBodyId(leg.shin)].parentJoint
        # joints strictly inside the knee: subtree of the thigh joint, minus the thigh joint
        subtree = [j for j in model.subtrees[thigh_joint] if j != thigh_joint]
        self.joints = [model.joints[j].idx_q for j in subtree]
        self.side = side
        self.lower = leg.knee_lower - margin
        self.upper = leg.knee_upper + margin
        self.linear = not biped.is_closed_loop
        if self.linear:
            # revolute knee: the only knee joint is theta itself (sign from the joint axis)
            self.sign = biped._joint_sign(shin_joint)
            self.coefficients = None
            return
        stance = side
        reduction = biped.reduction("single_support", stance)
        nodes = np.cos(np.pi * (np.arange(degree + 1) + 0.5) / (degree + 1))  # Chebyshev-Gauss
        knees = self.lower + 0.5 * (nodes + 1.0) * (self.upper - self.lower)
        order = np.argsort(-knees)  # from extension towards flexion, for warm starts
        values = np.empty((knees.size, len(self.joints)))
        for i in order:
            x = reduction.solve(np.array([knees[i], 0.0, 0.0, 0.0, 0.0]))
            values[i] = x[self.joints]
        self.coefficients = cheb.chebfit(nodes, values, degree)
        scale = 2.0 / (self.upper - self.lower)
        d1 = cheb.chebder(self.coefficients, 1) * scale
        d2 = cheb.chebder(self.coefficients, 2) * scale**2
        pad = np.zeros_like(self.coefficients)
        # columns: values, first and second derivatives of every knee joint, in one matrix so that
        # one evaluation of the Chebyshev basis T_k(s) = cos(k arccos s) serves all of them
        self._stacked = np.hstack([self.coefficients, _padded(d1, pad), _padded(d2, pad)])
        self._orders = np.arange(degree + 1)

    def evaluate(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Knee joint values and their first and second theta-derivatives, each (n, joints)."""
        theta = np.atleast_1d(np.asarray(theta, dtype=float))
        if self.linear:
            ones = np.ones((theta.size, 1))
            return self.sign * theta[:, None], self.sign * ones, 0.0 * ones
        s = (2.0 * theta - self.lower - self.upper) / (self.upper - self.lower)
        if np.any(np.abs(s) > 1.0 + 1e-12) or not np.all(np.isfinite(s)):
            bad = theta[~(np.abs(s) <= 1.0 + 1e-12)]
            raise AssemblyError(
                f"knee angle {bad[0]:.4f} rad of the {self.side} leg is outside the interpolated "
                f"range [{self.lower:.3f}, {self.upper:.3f}] rad (the knee stops plus a margin)",
                theta=bad,
            )
        basis = np.cos(np.arccos(np.clip(s, -1.0, 1.0))[:, None] * self._orders[None, :])
        out = basis @ self._stacked
        k = len(self.joints)
        return out[:, :k], out[:, k : 2 * k], out[:, 2 * k :]


def _padded(coefficients: np.ndarray, like: np.ndarray) -> np.ndarray:
    out = np.zeros_like(like)
    out[: coefficients.shape[0]] = coefficients
    return out
