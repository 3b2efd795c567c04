"""The knee design search: which four-bar knee, if any, walks on less energy than the single
axis.

A design is a four-bar knee given by its four pivots (:class:`~bipedknee.model.KneeGeometry`), each
inside a box around the knee point: a point of the unit cube [0, 1]^8 (:class:`DesignSpace`). Its
objective is the four-bar robot's energy per metre C_W averaged over a set of speeds, each
relative to the single-axis robot's at the same speed and gait options::

    objective = mean over v of C_W(design, v) / C_W(single axis, v)

(1 is the single axis; 0.95 saves 5 %). The search has two phases:

1. **Exploration**: ``designs`` quasi-random points (``scipy.stats.qmc.Sobol``, scrambled,
   ``seed``). Each is checked by :func:`~bipedknee.model.check_admissible` first; an
   inadmissible design is recorded with its reasons and never reaches a gait.
2. **Refinement**: from the best ``refine`` admissible designs of distinct families (each at least
   ``family_separation`` away from the others in the unit cube), Nelder-Mead (SciPy,
   derivative-free, bounded to the cube) with at most ``refine_evaluations`` designs each. The
   objective of a design is the result of gait optimisations (SLSQP, one per start and speed):
   it is piecewise smooth in the geometry at best and steps where the optimiser changes family,
   so its derivative is neither available nor reliable, and a simplex method that only compares
   values is the defensible choice (COBYLA would build linear models from those steps). A
   design that is inadmissible or has no feasible gait at some speed scores :data:`PENALTY`.

Every gait is warm-started, at each objective speed, from the reference gaits: the
reconstruction's and the single-axis robot's, found by a full study of both robots
(``reference/``, the default ``bipedknee study``), and in the refinement also from the gait of
the family's start; the cheapest feasible gait of the starts is kept. A design is ``ok`` only
with a feasible gait at every objective speed (``infeasible`` otherwise, never scored).

The folder (``out``) is data and resumes like a study's: each design's gaits are written at
once and atomically (``gaits/ID_vSPEED.json``), then its row (``rows/ID.json``, its id a hash of
its geometry, with each gait file's SHA-256, as a study's rows), the tables (``table.csv``,
``table.json``) at most every few seconds and at the end of each phase; a rerun checks every row
(schema, id against its geometry, digest of the search, its gait files' hashes, its C_W and delta
against its gait files', its robot against its geometry, its objective and ratios recomputed from
its own C_W and the reference study's, :func:`check_objective`) and computes a corrupt, missing or
tampered one again, with one line saying so. Before the best design is stated, its gaits pass
:meth:`Gait.check <bipedknee.gait.result.Gait.check>` (a design whose gaits fail is computed
again, and never reported while they fail). The refinement replays
from the rows it finds (Nelder-Mead is deterministic), so an interrupted search goes on where
it stopped. ``design.lock`` keeps a second search out. Then ``best_design.json`` (the best
design's xacro arguments: ``load_biped("fourbar", **json.load(f))``,
``bipedknee study --fourbar-args FILE``), a full study of it (``best_study/``), the figures and
the report (:mod:`.design_report`).

The search is in modules of one concept each, imported in one direction: what a design is and
the worker that walks it (:mod:`.design_space`), the folder's rows and files
(:mod:`.design_folder`), the arguments checked and the result (:mod:`.design_config`), the run
(:mod:`.design_run`) and its two phases (:mod:`.design_phases`); this module is the entry point,
:func:`design_knee`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from typing import Any

from .design_config import (
    DEFAULT_DESIGNS,
    DEFAULT_FAMILY_SEPARATION,
    DEFAULT_REFINE,
    DEFAULT_REFINE_EVALUATIONS,
    DEFAULT_SIMPLEX,
    DEFAULT_SPEEDS,
    MAX_DESIGNS,
    PENALTY,
    DesignConfig,
    DesignResult,
)
from .design_folder import (
    BEST_FILE,
    LOCK_FILE,
    check_objective,
    check_row,
    is_xacro_arguments,
    read_best_design,
    read_design_table,
)
from .design_run import run_design
from .design_space import (
    DesignSpace,
    design_columns,
    design_id,
    evaluate_design,
    score_columns,
    solve_speeds,
)


def design_knee(
    out: str | os.PathLike = "design",
    speeds: Sequence[float] = DEFAULT_SPEEDS,
    designs: int | None = None,
    refine: int | None = None,
    refine_evaluations: int | None = None,
    seed: int = 1,
    space: Any | None = None,
    family_separation: float = DEFAULT_FAMILY_SEPARATION,
    simplex: float = DEFAULT_SIMPLEX,
    workers: int | None = None,
    scheduler: str | Executor | Any | None = None,
    study: bool = True,
    progress: bool = True,
    figures: bool = True,
    max_designs: int | None = None,
    reference_study: Mapping[str, Any] | None = None,
    knee: str = "fourbar",
    **options: Any,
) -> DesignResult:
    """Search the admissible four-bar knees (or, ``knee="revolute"``, the single-axis knees'
    axis positions) for the one that walks on the least energy relative to the default
    single-axis knee (or resume a search), see :mod:`bipedknee.study.design` and
    :mod:`bipedknee.study.axis_design`.

    Args:
        out: The design folder (created; a rerun resumes it).
        speeds: Objective speeds [m/s] (default 0.6, 1.0, 1.4).
        designs: Sobol points of the exploration (inadmissible ones included; default
            :data:`DEFAULT_DESIGNS` for the four-bar, ``axis_design.DEFAULT_AXIS_DESIGNS`` for
            the single axis).
        refine: Refinements (families), each from one of the best exploration designs (default
            :data:`DEFAULT_REFINE`, ``axis_design.DEFAULT_AXIS_REFINE``).
        refine_evaluations: Most designs of one refinement (Nelder-Mead's ``maxfev``; default
            :data:`DEFAULT_REFINE_EVALUATIONS`, ``axis_design.DEFAULT_AXIS_REFINE_EVALUATIONS``).
        seed: Seed of the scrambled Sobol sequence.
        space: The box, admissibility criteria, mass law and l_e (default :class:`DesignSpace`;
            for the single axis an :class:`~.axis_design.AxisDesignSpace`, default its
            ``DEFAULT_AXIS_BOX`` and the ``"keep"`` mass law).
        family_separation: Least distance between refinement starts in the unit cube [-].
        simplex: Edge of a refinement's initial simplex, a fraction of the box [-].
        workers: Local worker processes (default: all cores); 1 runs in this process.
        scheduler: As in :func:`~bipedknee.study.runner.run_study`: a Dask scheduler address,
            a ``distributed.Client`` or a ``concurrent.futures.Executor`` (the caller's: not
            shut down).
        study: Run the full study of the best design (``best_study/``) for the report.
        progress: Show the progress on stderr.
        figures: Write the figures (matplotlib) and the report at the end.
        max_designs: Stop after computing this many designs (for tests of interruption).
        reference_study: Arguments of the reference and best-design studies
            (:func:`~bipedknee.study.runner.run_study`: ``speeds``, ``probe``, ``restarts``,
            ``sweeps``); default the study's defaults (the objective speeds added to its range).
        knee: ``"fourbar"`` (the pivots of a four-bar) or ``"revolute"`` (the axis of a single
            axis, :class:`~bipedknee.model.knee_axis.KneeAxis`).
        options: Gait options shared by every gait (fields of
            :class:`~bipedknee.gait.options.GaitOptions`).

    Returns:
        The result.

    Raises:
        InvalidInput, UnknownParameter, StudyError: before anything is computed.
    """
    config = DesignConfig.check(**locals())  # every argument by its name, checked
    return run_design(config)


__all__ = [
    "BEST_FILE",
    "DEFAULT_DESIGNS",
    "DEFAULT_FAMILY_SEPARATION",
    "DEFAULT_REFINE",
    "DEFAULT_REFINE_EVALUATIONS",
    "DEFAULT_SIMPLEX",
    "DEFAULT_SPEEDS",
    "LOCK_FILE",
    "MAX_DESIGNS",
    "PENALTY",
    "DesignConfig",
    "DesignResult",
    "DesignSpace",
    "check_objective",
    "check_row",
    "design_columns",
    "design_id",
    "design_knee",
    "evaluate_design",
    "is_xacro_arguments",
    "read_best_design",
    "read_design_table",
    "score_columns",
    "solve_speeds",
]
