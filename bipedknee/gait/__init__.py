"""Gaits: virtual constraints, zero dynamics, the gait problem of the seed's section IV, its
solution, gait files and simulation.

Imports :mod:`bipedknee.model` only (nothing from :mod:`bipedknee.study` or
:mod:`bipedknee.viz`). The layer holds:

* :mod:`.virtual_constraints`: the virtual constraints Theta(q1) (eqs. 11-13), the seed's
  cubics or Bezier polynomials of degree 4-8;
* :mod:`.profile`: the dynamics along a path (Newton reduction);
* :mod:`.fast_profile`: the same through explicit kinematics (the optimiser's);
* :mod:`.zero_dynamics`: the periodic zero dynamics (eqs. 14-29);
* :mod:`.options`: the documented options of the problem;
* :mod:`.constraints`: the registry of the constraint groups (eqs. 29, 31-35 and the project's),
  which the kernels, the problem and the oracle read;
* :mod:`.problem`, :mod:`.evaluation`, :mod:`.kernels`: the gait problem and its one compiled
  evaluation route; :mod:`.compilation`: the kernels' compilation ahead of their first use;
* :mod:`.reference`: the oracle, a plain NumPy evaluation of a step, and ``Gait.check``;
* :mod:`.solve`: :func:`solve_problem` (a :class:`Solution`: local or global multi-start SLSQP) and
  :func:`optimize_gait`; :mod:`.search_record`: the global search's starts kept and reused;
* :mod:`.result`: :class:`Gait`, its metrics, summary and checks; :mod:`.gait_file`: its file
  format (``bipedknee-gait/3``), written and read; :mod:`.fit`: a gait on the robot it belongs to;
* :mod:`.collocation` and :mod:`.free`: the free-trajectory gait (direct collocation, IPOPT);
* :mod:`.closed_loop`: a gait's controllers (the virtual constraints' ``"hzd"``, the
  ``"tracking"`` of any gait) and one step of the hybrid map; :mod:`.simulate`: simulation of a
  gait under a controller; :mod:`.floquet`: the Floquet multipliers of its return map (a free
  gait's stability measure).
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "ACTUATORS": ".result",
    "FloquetResult": ".floquet",
    "GAIT_FORMAT": ".gait_file",
    "Gait": ".result",
    "GaitOptions": ".options",
    "GaitProblem": ".problem",
    "GaitSamples": ".result",
    "MotorTemplate": ".options",
    "PathProfile": ".profile",
    "SimulationResult": ".simulate",
    "Solution": ".solve",
    "VirtualConstraints": ".virtual_constraints",
    "ZeroDynamics": ".zero_dynamics",
    "floquet_multipliers": ".floquet",
    "optimize_gait": ".solve",
    "simulate": ".simulate",
    "solve_problem": ".solve",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
