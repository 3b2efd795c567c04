"""The knee design search: which four-bar knee, if any, walks on less energy than the single axis
(issue 14).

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
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_text, inside, read_json
from .._validation import is_finite_number
from ..exceptions import BipedKneeError, GaitNotFound, InvalidInput, StudyError
from ..gait.options import GaitOptions
from ..gait.warm_start import warm_parameters
from ..model.knee_admissibility import AdmissibilityCriteria, check_admissible
from ..model.knee_geometry import DEFAULT_MASS_LAW, PIVOT_NAMES, SEED_LENGTHS, KneeGeometry, MassLaw
from .folder_lock import check_results_folder
from .runner import _BadRow, check_gait_file, point_name

#: Default objective speeds [m/s] (issue 14): the main range's low end, middle and high end.
DEFAULT_SPEEDS = (0.6, 1.0, 1.4)

#: Default exploration budget: Sobol points drawn (a power of two keeps Sobol's balance); with
#: the default box and criteria about one in six is admissible (87 of 512, seed 1).
DEFAULT_DESIGNS = 512

#: Default number of refined families and designs per refinement.
DEFAULT_REFINE, DEFAULT_REFINE_EVALUATIONS = 3, 60

#: Default least distance between the starts of two refinements, in the unit cube [-]: 0.3 is
#: 2.4 cm of one pivot across the 8 cm box, or about 1 cm of every pivot at once.
DEFAULT_FAMILY_SEPARATION = 0.3

#: Default initial simplex of a refinement: each edge this fraction of the box [-] (8 mm across,
#: 12 mm along the shin), large enough to leave a family's basin floor, small enough to stay in it.
DEFAULT_SIMPLEX = 0.1

#: The objective Nelder-Mead sees for a design without a score (inadmissible, infeasible at a
#: speed, failed) [-]: far above any walking design (the worst admissible designs reach about
#: 1.4), so the simplex moves away from it and never keeps it.
PENALTY = 10.0

#: Name of the lock file of a design folder.
LOCK_FILE = "design.lock"

#: File of the best design's xacro arguments.
BEST_FILE = "best_design.json"

#: Most Sobol points and refinement designs of a search (a design costs about a second).
MAX_DESIGNS = 65536

COORDINATES = tuple(f"{p}_{c}" for p in PIVOT_NAMES for c in ("x", "z"))


# ------------------------------------------------------------------------------- design space
@dataclass(frozen=True)
class DesignSpace:
    """The admissible space the search explores: pivots in a box, checked by criteria.

    Attributes:
        criteria: Admissibility thresholds; their box (``box_width`` x ``box_height``, centred
            on the knee point) is also the box the pivots are drawn in.
        mass_law: Bar and thigh masses of a design (default: bars by length at the seed's
            densities, thigh + bars 8.1 kg, so every design weighs 66.51 kg).
        l_e: Height of the thigh's reference point above the shin's at extension [m]: the
            seed's 4 mm, fixed so that the extended leg stays 0.998 m long.
    """

    criteria: AdmissibilityCriteria = field(default_factory=AdmissibilityCriteria)
    mass_law: MassLaw = DEFAULT_MASS_LAW
    l_e: float = SEED_LENGTHS["l_e"]

    def __post_init__(self) -> None:
        if not isinstance(self.criteria, AdmissibilityCriteria):
            raise InvalidInput("criteria", self.criteria, "an AdmissibilityCriteria")
        if not isinstance(self.mass_law, MassLaw):
            raise InvalidInput("mass_law", self.mass_law, "a MassLaw")
        if not (isinstance(self.l_e, (int, float)) and math.isfinite(self.l_e) and self.l_e > 0):
            raise InvalidInput("l_e", self.l_e, "a finite positive length [m]")

    #: The robot whose knee the space designs: its designs are arguments of its xacro file.
    knee = "fourbar"

    #: Coordinates of a design in the unit cube: P1..P4, x then z each.
    dimension = 8

    #: Columns of a row that hold integers.
    integer_columns = ("index", "knee_assembly")

    @property
    def half_box(self) -> np.ndarray:
        """Half the box, (x, z) [m]."""
        return np.array([self.criteria.box_width, self.criteria.box_height]) / 2

    def geometry(self, unit: Sequence[float]) -> KneeGeometry:
        """The knee of a point of the unit cube (P1..P4, x then z each); its branch is the one
        its pivots are on (+1 where the bars are parallel, which the check then rejects)."""
        u = np.asarray(unit, dtype=float).reshape(4, 2)
        points = (2 * u - 1) * self.half_box
        branch = KneeGeometry(*points, l_e=self.l_e).branch
        return KneeGeometry(*points, l_e=self.l_e, assembly=branch or 1)

    def unit(self, geometry: KneeGeometry) -> np.ndarray:
        """The point of the unit cube of a knee (outside [0, 1] when outside the box)."""
        points = np.array([geometry.pivot(n) for n in PIVOT_NAMES])
        return ((points / self.half_box + 1) / 2).reshape(8)

    # the design-space interface the search runs on (:class:`~.axis_design.AxisDesignSpace` is
    # the single axis's): a design of a point of the unit cube and back, its id, its row, its
    # robot's xacro arguments, the worker that walks it, the report of a search
    def design(self, unit: Sequence[float]) -> KneeGeometry:
        """The design of a point of the unit cube (:meth:`geometry`)."""
        return self.geometry(unit)

    def design_id(self, design: KneeGeometry) -> str:
        """The id of a design (:func:`design_id`)."""
        return design_id(design)

    def columns(self, speeds: Sequence[float]) -> tuple[str, ...]:
        """The table's columns (:func:`design_columns`)."""
        return design_columns(speeds)

    def design_row(self, design: KneeGeometry, phase: str, index: int):
        """A design's row before any gait and whether it is admissible (status ``pending`` or
        ``inadmissible``, its reasons, lengths, masses and angles)."""
        return _geometry_row(self, design, phase, index)

    def design_of(self, row: Mapping[str, Any]) -> KneeGeometry:
        """The design a row describes (its pivots, l_e and branch).

        Raises:
            BipedKneeError, KeyError, TypeError, ValueError: The row holds no four-bar.
        """
        points = [(row[f"{n}_x"], row[f"{n}_z"]) for n in PIVOT_NAMES]
        return KneeGeometry(*points, l_e=self.l_e, assembly=int(row["knee_assembly"]))

    def xacro_arguments(self, design: KneeGeometry) -> dict[str, Any]:
        """The xacro arguments of a design's robot (``best_design.json``)."""
        return {
            k: (float(v) if k != "knee_assembly" else int(v))
            for k, v in design.xacro_arguments(self.mass_law).items()
        }

    def evaluation(self, design: KneeGeometry) -> tuple[Any, tuple[Any, ...]]:
        """The worker function that walks a design and its design arguments (picklable; the
        search appends the speeds, gait options and warm starts)."""
        pivots = [
            design.pivot(n).tolist()
            for n in ("shin_pivot_d", "shin_pivot_b", "thigh_pivot_b", "thigh_pivot_d")
        ]
        law = {
            "bar_b_density": self.mass_law.bar_b_density,
            "bar_d_density": self.mass_law.bar_d_density,
            "thigh_and_bars": self.mass_law.thigh_and_bars,
        }
        return evaluate_design, (pivots, design.l_e, design.assembly, law)

    def write_report(self, out: Path, rows, best, config, refs, families, reference_rows,
                     best_rows, best_study=None, unbacked=None):  # fmt: skip
        """The search's figures and report (:func:`~.design_report.write_design_report`)."""
        from .design_report import write_design_report

        return write_design_report(out, rows, best, config, self, refs, families, reference_rows,
                                   best_rows, best_study=best_study, unbacked=unbacked)  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        c = self.criteria
        return {
            "box_width": c.box_width,
            "box_height": c.box_height,
            "knee_range": list(c.knee_range),
            "min_bar_angle": c.min_bar_angle,
            "min_dead_point_angle": c.min_dead_point_angle,
            "min_link_length": c.min_link_length,
            "samples": c.samples,
            "bar_b_density": self.mass_law.bar_b_density,
            "bar_d_density": self.mass_law.bar_d_density,
            "thigh_and_bars": self.mass_law.thigh_and_bars,
            "l_e": self.l_e,
        }


def design_id(geometry: KneeGeometry) -> str:
    """The id of a design: a hash of its exact pivots, l_e and branch (12 hex digits)."""
    text = json.dumps(
        [[repr(float(v)) for v in geometry.pivot(n)] for n in PIVOT_NAMES]
        + [repr(geometry.l_e), geometry.assembly]
    )
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _speed_key(speed: float) -> str:
    return f"{speed:g}"


# ------------------------------------------------------------------------------------- worker
def evaluate_design(
    pivots: Sequence[Sequence[float]],
    l_e: float,
    assembly: int,
    mass_law: Mapping[str, Any],
    speeds: Sequence[float],
    options: Mapping[str, Any],
    starts: Sequence[Sequence[tuple[str, Sequence[float]]]],
) -> dict[str, Any]:
    """Descriptors and gaits of one admissible design (runs in a worker). Never raises for a
    design without a gait.

    Args:
        pivots: P1..P4 at extension [m].
        l_e: See :class:`DesignSpace` [m].
        assembly: Branch, +1 or -1.
        mass_law: :class:`MassLaw` fields.
        speeds: Objective speeds [m/s].
        options: Gait options.
        starts: Per speed, the warm starts (label, gait parameters) to optimise from.

    Returns:
        ``{"descriptors": {...}, "speeds": {speed: {...}}, "reason": str}``; each speed holds
        ``cost``, ``delta``, ``step_length``, ``max_violation``, ``start``, ``parameters``
        and ``gait`` (its dictionary, the file the row records) of its cheapest feasible gait,
        or ``reason`` without one.
    """
    import time

    from ..model.knee_descriptors import knee_descriptors

    tic = time.perf_counter()
    geometry = KneeGeometry(*pivots, l_e=l_e, assembly=assembly)
    law = MassLaw(**mass_law)
    out: dict[str, Any] = {"descriptors": {}, "speeds": {}, "reason": ""}
    try:
        biped = geometry.load_biped(law)
        out["descriptors"] = knee_descriptors(geometry, law).as_row()
    except BipedKneeError as exc:
        out["reason"] = f"{type(exc).__name__}: {exc}"
        out["wall_time"] = time.perf_counter() - tic
        return out
    solve_speeds(biped, speeds, options, starts, out)
    out["wall_time"] = time.perf_counter() - tic
    return out


def solve_speeds(
    biped: Any,
    speeds: Sequence[float],
    options: Mapping[str, Any],
    starts: Sequence[Sequence[tuple[str, Sequence[float]]]],
    out: dict[str, Any],
) -> None:
    """The cheapest feasible gait of a design's robot at each objective speed from its warm
    starts, into ``out["speeds"]`` (see :func:`evaluate_design`, whose loop it is; the single
    axis's worker runs it too). Never raises for a robot without a gait."""
    from ..gait.solve import optimize_gait

    tolerance = GaitOptions.from_kwargs(**options).feasibility_tolerance
    for speed, speed_starts in zip(speeds, starts, strict=True):
        best, reasons = None, []
        for label, x0 in speed_starts:
            try:
                start = np.asarray(x0) if len(x0) else None  # (a free gait without its start)
                gait = optimize_gait(biped, speed, x0=start, **options)
            except GaitNotFound as exc:
                reasons.append(f"from {label}: {exc.reason}")
                continue
            except BipedKneeError as exc:
                reasons.append(f"from {label}: {type(exc).__name__}: {exc}")
                continue
            if gait.is_feasible(tolerance) and (best is None or gait.cost < best[0].cost):
                best = (gait, label)
        if best is None:
            out["speeds"][_speed_key(speed)] = {"reason": "; ".join(reasons) or "no start"}
            continue
        gait, label = best
        out["speeds"][_speed_key(speed)] = {
            "cost": gait.cost,
            "delta": gait.delta,
            "step_length": gait.step_length,
            "max_violation": gait.max_violation(),
            "start": label,
            "parameters": warm_parameters(gait),
            "gait": gait.to_dict(),
        }


# -------------------------------------------------------------------------------- the result
@dataclass(frozen=True)
class DesignResult:
    """What a design search produced.

    Attributes:
        out: The design folder.
        rows: One row per design (see :data:`design_columns`), exploration then refinement.
        best: The best design's row (None when no design is ``ok``).
        best_arguments: Its xacro arguments (as in ``best_design.json``), or None.
        references: Per objective speed, the single-axis and reconstruction C_W [J/m].
        families: Per refinement: its start's id, its best design's id and objectives.
        report: Paths of report.md and report.html (empty if not written).
        wall_time: Duration of this run [s].
        computed: Designs whose gaits this run computed (others were resumed).
        notes: What this run found and repaired in the folder, one line each.
        timings: Seconds of this run by phase (``reference``, ``search``: exploration and
            refinement, ``best_study``, ``report``).
    """

    out: Path
    rows: list[dict[str, Any]]
    best: dict[str, Any] | None
    best_arguments: dict[str, Any] | None
    references: dict[str, dict[str, float]]
    families: list[dict[str, Any]]
    report: tuple[Path, ...]
    wall_time: float
    computed: int
    notes: tuple[str, ...] = ()
    timings: Mapping[str, float] = field(default_factory=dict)

    @property
    def counts(self) -> dict[str, int]:
        """Designs by status (``ok``, ``infeasible``, ``inadmissible``, ``failed``)."""
        out: dict[str, int] = {}
        for row in self.rows:
            out[row["status"]] = out.get(row["status"], 0) + 1
        return out


def score_columns(speeds: Sequence[float]) -> tuple[str, ...]:
    """The first columns of every design search's table, whatever the knee: the design's id,
    phase and status, its objective, and its C_W, ratio, delta, winning start and gait file at
    each objective speed."""
    per_speed = []
    for v in speeds:
        k = _speed_key(v)
        per_speed += [f"cost_{k}", f"ratio_{k}", f"delta_{k}", f"start_{k}", f"gait_{k}"]
    return ("id", "phase", "index", "status", "reason", "checks", "objective", *per_speed)


def design_columns(speeds: Sequence[float]) -> tuple[str, ...]:
    """Columns of ``table.csv`` for these objective speeds."""
    from ..model.knee_descriptors import SHORTENING_FLEXIONS

    descriptors = []
    for phi in SHORTENING_FLEXIONS:
        descriptors += [f"shortening_{phi:g}", f"shortening_deficit_{phi:g}"]
    return (
        *score_columns(speeds),
        *COORDINATES,
        "knee_assembly",
        "l_a",
        "l_b",
        "l_c",
        "l_d",
        "beta_a",
        "beta_c",
        "bar_b_mass",
        "bar_d_mass",
        "thigh_mass",
        "min_bar_angle",
        "min_dead_point_angle",
        *descriptors,
        "max_lengthening",
        "flexion_for_target",
        "icr_x",
        "icr_z",
        "icr_path_length",
        "transmission_ratio_min",
        "transmission_ratio_max",
        "hip_inertia",
        "hip_inertia_change",
        "wall_time",
    )


_TEXT = ("id", "phase", "status", "reason", "checks")


def _geometry_row(space: DesignSpace, geometry: KneeGeometry, phase: str, index: int):
    admissibility = check_admissible(geometry, space.criteria)
    row: dict[str, Any] = {
        "id": design_id(geometry),
        "phase": phase,
        "index": index,
        "status": "pending" if admissibility.admissible else "inadmissible",
        "reason": "; ".join(admissibility.reasons),
        "checks": " ".join(admissibility.checks),
        "knee_assembly": geometry.assembly,
        "min_bar_angle": admissibility.min_angles.get("bar_angle", math.nan),
        "min_dead_point_angle": admissibility.min_angles.get("shin_b_angle", math.nan),
    }
    for name in PIVOT_NAMES:
        row[f"{name}_x"], row[f"{name}_z"] = geometry.pivot(name)
    row.update({k: v for k, v in geometry.lengths.items() if k != "l_e"})
    try:
        row.update(space.mass_law.masses(geometry))
    except InvalidInput:
        pass
    return row, admissibility.admissible


def _score(row: dict[str, Any], result: Mapping[str, Any], speeds, references) -> None:
    """Fill a row from a worker's result: per-speed numbers, status, objective."""
    row.update(result["descriptors"])
    missing = []
    ratios = []
    for v in speeds:
        k = _speed_key(v)
        entry = result["speeds"].get(k)
        if entry is None or "cost" not in entry:
            missing.append(f"{k} m/s: {entry['reason'] if entry else 'not solved'}")
            continue
        row[f"cost_{k}"] = entry["cost"]
        row[f"delta_{k}"] = entry["delta"]
        row[f"start_{k}"] = entry["start"]
        row[f"ratio_{k}"] = entry["cost"] / references[k]["revolute"]
        row[f"gait_{k}"] = entry.get("gait_file")
        ratios.append(row[f"ratio_{k}"])
    row["parameters"] = {
        k: e["parameters"] for k, e in result["speeds"].items() if "parameters" in e
    }
    row["gait_sha256"] = {
        k: e["gait_sha256"] for k, e in result["speeds"].items() if "gait_sha256" in e
    }
    if result["reason"]:
        row["status"], row["reason"] = "failed", result["reason"]
    elif missing:
        row["status"] = "infeasible"
        row["reason"] = "no feasible gait at " + "; ".join(missing)
    else:
        row["status"] = "ok"
        row["objective"] = float(np.mean(ratios))


def gait_file(design: str, speed_key: str) -> str:
    """The gait file of a design at an objective speed, relative to the design folder."""
    return f"gaits/{point_name(design, float(speed_key))}.json"


#: Largest relative difference between a row's ratio or objective and the same number recomputed
#: from its C_W and the reference study's [-]: recomputed the way it was computed, it is equal to
#: the bit; 1e-9 leaves room for round-off in another order of summation and is far below the
#: 1e-4 that separates two designs (``design_run.FATOL``).
OBJECTIVE_TOLERANCE = 1e-9


def check_objective(
    row: Mapping[str, Any], keys: Sequence[str], references: Mapping[str, Mapping[str, Any]]
) -> str:
    """Why a row's ratios and objective are not those of its own C_W and the reference costs
    (empty when they are): ``ratio_K = cost_K / C_W(single axis, K)`` at each objective speed K
    with a C_W, and for an ``ok`` row ``objective`` their mean.

    Args:
        row: A row (as :func:`check_row` returns it).
        keys: The objective speeds' keys (``"1"``, ``"0.6"``).
        references: Per key, ``{"revolute": C_W [J/m], ...}`` of the reference study.
    """

    def close(a: float, b: float) -> bool:
        return math.isclose(a, b, rel_tol=OBJECTIVE_TOLERANCE)

    ratios = []
    for k in keys:
        cost, ratio = row.get(f"cost_{k}", math.nan), row.get(f"ratio_{k}", math.nan)
        if not math.isfinite(cost):
            if math.isfinite(ratio):
                return f"a ratio at {k} m/s without a C_W ({ratio!r})"
            continue
        expected = cost / references[k]["revolute"]
        if not close(ratio, expected):
            return (
                f"its ratio at {k} m/s ({ratio!r}) is not its C_W over the single axis's "
                f"({expected!r})"
            )
        ratios.append(expected)
    objective = row.get("objective", math.nan)
    if row.get("status") == "ok":
        expected = float(np.mean(ratios)) if len(ratios) == len(keys) else math.nan
        if not (math.isfinite(expected) and close(objective, expected)):
            return f"its objective ({objective!r}) is not the mean of its ratios ({expected!r})"
    elif math.isfinite(objective):
        return f"a {row.get('status')} row with an objective ({objective!r})"
    return ""


# ------------------------------------------------------------------------------- the search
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
    from .design_run import run_design

    return run_design(
        out=out,
        speeds=speeds,
        designs=designs,
        refine=refine,
        refine_evaluations=refine_evaluations,
        seed=seed,
        space=space,
        family_separation=family_separation,
        simplex=simplex,
        workers=workers,
        scheduler=scheduler,
        study=study,
        progress=progress,
        figures=figures,
        max_designs=max_designs,
        reference_study=reference_study,
        knee=knee,
        options=options,
    )


# ------------------------------------------------------------------------------- folder files
def _jsonable(value: Any) -> Any:
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_tables(out: Path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> None:
    """Write ``table.csv`` and ``table.json`` atomically (every column, None for missing)."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(columns), lineterminator="\n")
    writer.writeheader()
    records = []
    for row in rows:
        record = {c: _jsonable(row.get(c)) for c in columns}
        records.append(record)
        writer.writerow({c: "" if v is None else v for c, v in record.items()})
    atomic_write_text(out / "table.csv", buffer.getvalue())
    atomic_write_text(out / "table.json", json.dumps(records, indent=1))


def read_design_table(out: str | os.PathLike) -> list[dict[str, Any]]:
    """The rows of a design folder's ``table.json`` (None for missing numbers); reads nothing
    else and never executes anything.

    Raises:
        InvalidInput: ``table.json`` leads out of the folder (a link).
        StudyError: It is missing, unreadable, or not a JSON array of rows.
    """
    from .runner import read_rows_file

    return read_rows_file(Path(out), "table.json")


def read_best_design(out: str | os.PathLike) -> dict[str, Any]:
    """The best design's xacro arguments from a design folder (``best_design.json``):
    ``load_biped("fourbar", **read_best_design(folder))``.

    Raises:
        StudyError: The file is missing or not an object of numbers.
    """
    folder = Path(out)
    try:
        data = read_json(inside(folder, BEST_FILE, BEST_FILE))
    except (OSError, ValueError, InvalidInput) as exc:
        raise StudyError(f"{BEST_FILE} is unreadable ({exc})", folder) from None
    if not is_xacro_arguments(data):
        raise StudyError(f"{BEST_FILE} is not an object of xacro arguments", folder)
    return data


def is_xacro_arguments(data: Any) -> bool:
    """Whether a document read from a file is an object of xacro arguments NAME: finite number
    (``best_design.json``, ``--fourbar-args``): NaN, infinities and integers no float holds are
    refused where the file is read."""
    return isinstance(data, dict) and all(is_finite_number(v) for v in data.values())


def _text_or_none(column: str) -> bool:
    return column.startswith(("start_", "gait_"))


def check_row(
    path: Path, space: Any, digest: str, columns, out: Path | None = None
) -> dict[str, Any]:
    """A row file of the folder, validated: a JSON object with every column of the right type,
    its id that of its own geometry (recomputed from its pivots), its status, failed checks,
    lengths and masses those :func:`~bipedknee.model.check_admissible` and the mass law give its
    geometry now, the search's digest, and each
    of its gait files inside the folder's ``gaits/``, of the SHA-256 it records, a gait of its
    own four-bar (the xacro arguments of its geometry) whose C_W and delta are the row's. The
    objective is checked once the reference costs are known (:func:`check_objective`).

    Args:
        path: The row file.
        space: The search's design space (:class:`DesignSpace`, or the single axis's
            :class:`~.axis_design.AxisDesignSpace`).
        digest: The search's digest.
        columns: The table's columns (:func:`design_columns`).
        out: The design folder (default: the folder of ``path``'s folder).

    Raises:
        StudyError: Its reason says what is wrong (the rows reader raises nothing else).
    """
    from ..gait.result import Gait
    from .backing import ROW_TOLERANCE

    out = path.parent.parent if out is None else out
    try:
        data = read_json(path)
    except (OSError, ValueError) as exc:
        raise _BadRow(f"unreadable ({type(exc).__name__})") from None
    if not isinstance(data, dict) or data.get("digest") != digest:
        raise _BadRow("not a row of this search (another digest)")
    row: dict[str, Any] = {}
    for c in columns:
        v = data.get(c)
        if c in _TEXT or _text_or_none(c):
            if not isinstance(v, str) and not (v is None and _text_or_none(c)):
                raise _BadRow(f"column {c} holds {_short(v)}")
        elif v is not None and not is_finite_number(v):  # NaN, inf, an int no float holds
            raise _BadRow(f"column {c} holds {_short(v)}")
        elif v is not None and c not in space.integer_columns:
            v = float(v)
        row[c] = math.nan if v is None and c not in _TEXT and not _text_or_none(c) else v
    if row["status"] not in ("ok", "infeasible", "inadmissible", "failed"):
        raise _BadRow(f"status {_short(row['status'])}")
    try:
        geometry = space.design_of(row)
    except (BipedKneeError, KeyError, TypeError, ValueError, OverflowError):
        raise _BadRow("its pivots are not a knee") from None
    if space.design_id(geometry) != row["id"] or path.name != f"{row['id']}.json":
        raise _BadRow("its id is not that of its geometry")
    try:  # what check_admissible finds now, and the numbers of the geometry
        fresh, admissible = space.design_row(geometry, row["phase"], 0)
    except (BipedKneeError, ArithmeticError, ValueError):
        raise _BadRow("its geometry cannot be checked") from None
    inadmissible = row["status"] == "inadmissible"
    if (
        inadmissible == admissible
        or row["checks"] != fresh["checks"]
        or (inadmissible and row["reason"] != fresh["reason"])
    ):
        raise _BadRow(
            f"its status {row['status']} ({row['checks'] or 'no check'}) is not what "
            f"check_admissible finds ({fresh['checks'] or 'admissible'})"
        )
    for column, value in fresh.items():
        if column not in _TEXT and column != "index" and not _same(row.get(column), value):
            raise _BadRow(f"its {column} ({_short(row.get(column))}) is not its geometry's")
    if row["status"] == "ok" and not math.isfinite(row["objective"]):
        raise _BadRow("an ok row without an objective")
    parameters = data.get("parameters", {})
    if not isinstance(parameters, dict) or not all(
        isinstance(p, list) and all(is_finite_number(x) for x in p) for p in parameters.values()
    ):
        raise _BadRow("its gait parameters are not lists of numbers")
    row["parameters"] = parameters
    hashes = data.get("gait_sha256", {})
    if not isinstance(hashes, dict):
        raise _BadRow("its gait files' hashes are not an object")
    row["gait_sha256"] = {}
    expected = None
    for c in columns:
        if not c.startswith("gait_"):
            continue
        k = c.removeprefix("gait_")
        name, cost = row[c], row[f"cost_{k}"]
        if name is None:
            if math.isfinite(cost) or row["status"] == "ok":
                raise _BadRow(f"its C_W at {k} m/s is backed by no gait file (an older row)")
            continue
        if name != gait_file(row["id"], k):
            raise _BadRow(f"its gait file at {k} m/s is {_short(name)}, not its own")
        if not isinstance(hashes.get(k), str):
            raise _BadRow(f"its gait file {name} has no recorded hash")
        try:
            gait = Gait.load(check_gait_file(out, name, hashes[k]))
        except BipedKneeError as exc:
            if isinstance(exc, _BadRow):
                raise
            raise _BadRow(f"its gait file {name} is not a gait ({type(exc).__name__})") from None
        if expected is None:
            try:
                expected = space.xacro_arguments(geometry)
            except BipedKneeError:
                raise _BadRow("its geometry has no masses") from None
        held = dict(gait.robot_parameters)
        try:
            same = set(held) == set(expected) and all(
                math.isclose(float(held[a]), expected[a], rel_tol=ROW_TOLERANCE, abs_tol=1e-15)
                for a in expected
            )
        except (TypeError, ValueError, OverflowError):  # an argument that is not a number
            same = False
        if gait.robot != space.knee or not same:
            raise _BadRow(f"its gait file {name} is a gait of another robot")
        for column, value in ((f"cost_{k}", gait.cost), (f"delta_{k}", gait.delta)):
            if not _same(row[column], math.nan if value is None else value):  # (free: None)
                raise _BadRow(f"its {column} ({row[column]!r}) is not its gait file's ({value!r})")
        row["gait_sha256"][k] = hashes[k]
    return row


def _same(a: Any, b: Any) -> bool:
    """Two numbers of a row equal to :data:`~bipedknee.study.backing.ROW_TOLERANCE` (NaN equals
    NaN: a number the geometry does not have)."""
    from .backing import ROW_TOLERANCE

    try:
        a, b = float(a), float(b)
    except (TypeError, ValueError, OverflowError):
        return False
    return (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=ROW_TOLERANCE)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def load_rows(out: Path, space: Any, digest: str, columns, notes: list[str]):
    """The trustworthy rows of the folder by id (:func:`check_row`); a bad one is left out
    (computed again), with a line in ``notes``."""
    done = {}
    for path in sorted((out / "rows").glob("*.json")):
        try:
            path = inside(out, f"rows/{path.name}", "row file")
            row = check_row(path, space, digest, columns, out)
        except (_BadRow, InvalidInput) as exc:
            notes.append(f"rows/{path.name}: {exc}; the design is computed again")
            continue
        done[row["id"]] = row
    return done


def row_record(row: Mapping[str, Any], columns, digest: str) -> dict[str, Any]:
    record = {c: _jsonable(row.get(c)) for c in columns}
    record["parameters"] = row.get("parameters", {})
    record["gait_sha256"] = row.get("gait_sha256", {})
    record["digest"] = digest
    return record


#: Sub-folders a design search writes into.
DESIGN_SUBFOLDERS = ("rows", "gaits", "figures", "reference", "best_study")


def check_design_output(out: Path) -> None:
    """Create the design folder and check it takes files, before anything is computed."""
    check_results_folder(out, DESIGN_SUBFOLDERS, "design")


__all__ = [
    "BEST_FILE",
    "DEFAULT_SPEEDS",
    "DesignResult",
    "DesignSpace",
    "PENALTY",
    "check_objective",
    "design_columns",
    "design_id",
    "design_knee",
    "evaluate_design",
    "read_best_design",
    "read_design_table",
    "solve_speeds",
]
