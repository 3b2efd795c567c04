"""What a knee design is: a four-bar knee by its pivots in a box around the knee point, a point of
the unit cube [0, 1]^8 (:class:`DesignSpace`), its id, its row before any gait, the columns of a
design search's table, and the worker that walks a design at the objective speeds
(:func:`evaluate_design`, whose loop over the speeds, :func:`solve_speeds`, the single axis's
worker runs too).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import BipedKneeError, GaitNotFound, InvalidInput
from ..gait.options import GaitOptions
from ..gait.warm_start import warm_parameters
from ..model.knee_admissibility import AdmissibilityCriteria, check_admissible
from ..model.knee_geometry import DEFAULT_MASS_LAW, PIVOT_NAMES, SEED_LENGTHS, KneeGeometry, MassLaw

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
        return geometry_row(self, design, phase, index)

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


def speed_column(speed: float) -> str:
    """The key of an objective speed in a design table's column names (``cost_1``,
    ``ratio_0.6``) and in a worker's result: ``f"{speed:g}"``."""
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
    return solve_design(
        lambda: (geometry.load_biped(law), knee_descriptors(geometry, law).as_row()),
        speeds,
        options,
        starts,
        tic,
    )


def solve_design(
    build: Callable[[], tuple[Any, dict[str, Any]]],
    speeds: Sequence[float],
    options: Mapping[str, Any],
    starts: Sequence[Sequence[tuple[str, Sequence[float]]]],
    tic: float,
) -> dict[str, Any]:
    """A design worker's result (see :func:`evaluate_design`; the single axis's worker returns
    it too): the robot and descriptors ``build()`` makes, a ``BipedKneeError`` there the
    design's reason (no gait is sought), then :func:`solve_speeds`, and the wall time since
    ``tic`` (:func:`time.perf_counter`) [s]."""
    import time

    out: dict[str, Any] = {"descriptors": {}, "speeds": {}, "reason": ""}
    try:
        biped, out["descriptors"] = build()
    except BipedKneeError as exc:
        out["reason"] = f"{type(exc).__name__}: {exc}"
    else:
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
            out["speeds"][speed_column(speed)] = {"reason": "; ".join(reasons) or "no start"}
            continue
        gait, label = best
        out["speeds"][speed_column(speed)] = {
            "cost": gait.cost,
            "delta": gait.delta,
            "step_length": gait.step_length,
            "max_violation": gait.max_violation(),
            "start": label,
            "parameters": warm_parameters(gait),
            "gait": gait.to_dict(),
        }


def score_columns(speeds: Sequence[float]) -> tuple[str, ...]:
    """The first columns of every design search's table, whatever the knee: the design's id,
    phase and status, its objective, and its C_W, ratio, delta, winning start and gait file at
    each objective speed."""
    per_speed = []
    for v in speeds:
        k = speed_column(v)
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


#: Columns of a design row that hold text.
TEXT_COLUMNS = ("id", "phase", "status", "reason", "checks")


def admission_row(design: str, phase: str, index: int, admissibility: Any) -> dict[str, Any]:
    """The head of a design's row before any gait: its id, phase and index, and its status
    (pending or inadmissible), reasons and failed checks from ``admissibility`` (what
    ``check_admissible`` found of the four-bar or the single axis)."""
    return {
        "id": design,
        "phase": phase,
        "index": index,
        "status": "pending" if admissibility.admissible else "inadmissible",
        "reason": "; ".join(admissibility.reasons),
        "checks": " ".join(admissibility.checks),
    }


def geometry_row(space: DesignSpace, geometry: KneeGeometry, phase: str, index: int):
    admissibility = check_admissible(geometry, space.criteria)
    row: dict[str, Any] = {
        **admission_row(design_id(geometry), phase, index, admissibility),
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
