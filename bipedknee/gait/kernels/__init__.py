"""Compiled array kernels of the optimiser's evaluation (Numba).

One evaluation of a step makes 86 Pinocchio calls of 0.3-1 us each. The array work around
them (virtual constraints, the reduction to the seed's coordinates, the zero dynamics, torques
and some two thousand constraint margins) took ten times as long when written as NumPy
operations on arrays of 16 nodes, each paying its own dispatch. These kernels do that work in
compiled loops, for all the steps of a batch in one call each.

Every kernel has a readable NumPy reference, which stays the public API, and the tests hold each
pair together (tests/test_kernels.py):

* boundary (:mod:`.boundary`): :func:`inverse_geometry` (checked by putting the swing foot on
  the ground at the step length), :func:`impact_operators` (against
  :func:`~bipedknee.model.impact.impulsive_response`) and :func:`boundary` (impact, leg exchange);
* path (:mod:`.path`): :func:`hermite_path` (against
  :func:`~bipedknee.gait.virtual_constraints.hermite_coefficients` and
  :func:`~bipedknee.gait.virtual_constraints.polynomial_path`), :func:`bezier_offsets` (against
  :func:`~bipedknee.gait.virtual_constraints.bezier_path`), :func:`angles` (against ``KneeMap.evaluate``
  and finite differences) and :func:`profile_post`
  (the fast profile against the Newton-based :func:`~bipedknee.gait.profile.path_profile`), with
  :func:`chebyshev_series` (against ``numpy.polynomial.chebyshev.chebval``), which also
  interpolates the leg shapes of the inverse geometric model;
* step (:mod:`.step`): :func:`step_margins` (against
  :func:`~bipedknee.gait.zero_dynamics.zero_dynamics`, ``numpy.linalg.solve`` and
  :func:`~bipedknee.gait.zero_dynamics.integrate_abs`), with the small dense solver
  :func:`solve_in_place`.

The fused kernels of the one evaluation route (:mod:`.lane`: :func:`lane_start`,
:func:`lane_path` and :func:`lane_margins`) call the others. Every column they
exchange is named in :mod:`.layout`.

Compiled code is cached on disk, in the package's cache folder under a key that hashes every
kernel source (:mod:`._jit`), so only the first run on a machine pays the compilation, and an
edit to any kernel recompiles them all; the kernels release the GIL.
"""

from . import layout
from ._jit import solve_in_place
from .boundary import boundary, impact_operators, inverse_geometry
from .lane import lane_margins, lane_path, lane_start
from .path import (
    angles,
    bezier_offsets,
    chebyshev_basis,
    chebyshev_series,
    hermite_path,
    profile_post,
)
from .step import step_margins

__all__ = [
    "angles",
    "bezier_offsets",
    "boundary",
    "chebyshev_basis",
    "chebyshev_series",
    "hermite_path",
    "impact_operators",
    "inverse_geometry",
    "lane_margins",
    "lane_path",
    "lane_start",
    "layout",
    "profile_post",
    "solve_in_place",
    "step_margins",
]
