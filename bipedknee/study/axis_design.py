"""The single-axis knee's design search: where the axis of a single-axis knee
walks on least energy.

A design is a :class:`~bipedknee.model.knee_axis.KneeAxis`, the knee's axis relative to the knee
point K_s of the straight leg, inside an :class:`~bipedknee.model.knee_axis.AxisBox` (default
:data:`~bipedknee.model.knee_axis.DEFAULT_AXIS_BOX`, which covers every centre of rotation at
extension of the four-bar search's admissible four-bars), a point of the unit square [0, 1]^2
(:class:`AxisDesignSpace`). The search is the four-bar's (:mod:`.design`, :mod:`.design_run`),
run on this space: the same objective (C_W averaged over the objective speeds, each relative to
the default single-axis robot's), the same reference study, warm starts, gait options, rows
backed by gait files with their SHA-256, checks on every run, resumption and report of numbers
whose gaits pass :meth:`Gait.check <bipedknee.gait.result.Gait.check>`. The space has two
coordinates, so a dense exploration (:data:`DEFAULT_AXIS_DESIGNS` Sobol points) and a short
Nelder-Mead refinement are enough. ``best_design.json`` holds the best axis's xacro arguments:
``load_biped("revolute", **json.load(f))``, ``bipedknee study --revolute-args FILE``.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import InvalidInput
from ..model.knee_axis import (
    DEFAULT_AXIS_BOX,
    KEEP_SEGMENTS,
    AxisBox,
    AxisMassLaw,
    KneeAxis,
    check_admissible,
)
from .design_space import admission_row, score_columns

#: Default exploration of the single axis: Sobol points of the box (a power of two keeps Sobol's
#: balance; 32 points are about 6 cm apart across the default 34.6 x 32.8 cm box, every one of
#: them admissible).
DEFAULT_AXIS_DESIGNS = 32

#: Default refinements of the single axis and their designs: one family, 12 designs (a
#: two-coordinate simplex converges to the search's 1e-4 of C_W in a dozen steps).
DEFAULT_AXIS_REFINE, DEFAULT_AXIS_REFINE_EVALUATIONS = 1, 12


@dataclass(frozen=True)
class AxisDesignSpace:
    """The single-axis knees the search explores: an axis in a box, and its mass law.

    Attributes:
        box: Where the axis may sit relative to K_s (default
            :data:`~bipedknee.model.knee_axis.DEFAULT_AXIS_BOX`); a design outside it, or one
            that leaves a thigh or shin shorter than its ``min_segment_length``, is inadmissible
            (:func:`~bipedknee.model.knee_axis.check_admissible`).
        mass_law: The segments' masses, centres of mass and inertias (default ``"keep"``: the
            seed's, only the joint moves).
    """

    box: AxisBox = DEFAULT_AXIS_BOX
    mass_law: AxisMassLaw = field(default=KEEP_SEGMENTS)

    #: The robot whose knee the space designs.
    knee = "revolute"

    #: Coordinates of a design in the unit square: the axis's x, then z.
    dimension = 2

    #: Columns of a row that hold integers.
    integer_columns = ("index",)

    def __post_init__(self) -> None:
        if not isinstance(self.box, AxisBox):
            raise InvalidInput("box", self.box, "an AxisBox")
        if not isinstance(self.mass_law, AxisMassLaw):
            raise InvalidInput("mass_law", self.mass_law, "an AxisMassLaw")

    def design(self, unit: Sequence[float]) -> KneeAxis:
        """The axis of a point (u_x, u_z) of the unit square."""
        return self.box.axis(unit)

    def unit(self, design: KneeAxis) -> np.ndarray:
        """The point of the unit square of an axis."""
        return self.box.unit(design)

    def design_id(self, design: KneeAxis) -> str:
        """The id of an axis: a hash of its exact offsets (12 hex digits)."""
        return axis_id(design)

    def columns(self, speeds: Sequence[float]) -> tuple[str, ...]:
        """The table's columns (:func:`axis_columns`)."""
        return axis_columns(speeds)

    def design_row(self, design: KneeAxis, phase: str, index: int):
        """An axis's row before any gait and whether it is admissible."""
        admissibility = check_admissible(design, self.box)
        row: dict[str, Any] = {
            **admission_row(axis_id(design), phase, index, admissibility),
            "knee_axis_x": design.x,
            "knee_axis_z": design.z,
            "thigh_length": design.thigh_length,
            "shin_length": design.shin_length,
        }
        try:
            thigh, shin = self.mass_law.segments(design)
            row.update(thigh_mass=thigh.mass, shin_mass=shin.mass)
        except InvalidInput:
            pass
        return row, admissibility.admissible

    def design_of(self, row: Mapping[str, Any]) -> KneeAxis:
        """The axis a row describes.

        Raises:
            BipedKneeError, KeyError: The row holds no axis.
        """
        return KneeAxis(row["knee_axis_x"], row["knee_axis_z"])

    def xacro_arguments(self, design: KneeAxis) -> dict[str, Any]:
        """The xacro arguments of the axis's robot (``best_design.json``)."""
        return {k: float(v) for k, v in design.xacro_arguments(self.mass_law).items()}

    def evaluation(self, design: KneeAxis) -> tuple[Any, tuple[Any, ...]]:
        """The worker function that walks an axis and its design arguments (picklable)."""
        return evaluate_axis, (design.x, design.z, self.mass_law.rule)

    def write_report(self, out: Path, rows, best, config, refs, families, reference_rows,
                     best_rows, best_study=None, unbacked=None):  # fmt: skip
        """The search's figures and report (:func:`~.axis_report.write_axis_report`)."""
        from .axis_report import write_axis_report

        return write_axis_report(out, rows, best, config, self, refs, families, reference_rows,
                                 best_rows, best_study=best_study, unbacked=unbacked)  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        return {
            "knee": self.knee,
            "x_range": list(self.box.x_range),
            "z_range": list(self.box.z_range),
            "min_segment_length": self.box.min_segment_length,
            "mass_law": self.mass_law.rule,
        }


def axis_id(axis: KneeAxis) -> str:
    """The id of a single-axis design: a hash of its exact offsets (12 hex digits, never that of
    a four-bar: the text hashed names the structure)."""
    if not isinstance(axis, KneeAxis):
        raise InvalidInput("axis", axis, "a KneeAxis")
    text = json.dumps(["single-axis", repr(float(axis.x)), repr(float(axis.z))])
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def axis_columns(speeds: Sequence[float]) -> tuple[str, ...]:
    """Columns of a single-axis search's ``table.csv`` for these objective speeds."""
    return (
        *score_columns(speeds),
        "knee_axis_x",
        "knee_axis_z",
        "thigh_length",
        "shin_length",
        "thigh_mass",
        "shin_mass",
        "wall_time",
    )


def evaluate_axis(
    x: float,
    z: float,
    rule: str,
    speeds: Sequence[float],
    options: Mapping[str, Any],
    starts: Sequence[Sequence[tuple[str, Sequence[float]]]],
) -> dict[str, Any]:
    """Gaits of one admissible single-axis design (runs in a worker), as
    :func:`~.design.evaluate_design` for a four-bar. Never raises for a design without a gait.

    Args:
        x: Forward offset of the axis from K_s [m].
        z: Upward offset of the axis from K_s [m].
        rule: The :class:`~bipedknee.model.knee_axis.AxisMassLaw` rule.
        speeds: Objective speeds [m/s].
        options: Gait options.
        starts: Per speed, the warm starts (label, gait parameters) to optimise from.

    Returns:
        ``{"descriptors": {}, "speeds": {speed: {...}}, "reason": str, "wall_time": s}`` (see
        :func:`~.design.evaluate_design`).
    """
    import time

    from .design_space import solve_design

    tic = time.perf_counter()
    return solve_design(
        lambda: (KneeAxis(x, z).load_biped(AxisMassLaw(rule)), {}), speeds, options, starts, tic
    )


def read_box(values: Sequence[float]) -> AxisBox:
    """The box of ``--box X0 X1 Z0 Z1`` [m].

    Raises:
        InvalidInput: Not four numbers, or not two increasing ranges.
    """
    try:
        x0, x1, z0, z1 = (float(v) for v in values)
    except (TypeError, ValueError):
        raise InvalidInput("box", values, "four numbers X0 X1 Z0 Z1 [m]") from None
    if not all(math.isfinite(v) for v in (x0, x1, z0, z1)):
        raise InvalidInput("box", values, "four finite numbers X0 X1 Z0 Z1 [m]")
    return AxisBox((x0, x1), (z0, z1))


__all__ = [
    "DEFAULT_AXIS_DESIGNS",
    "DEFAULT_AXIS_REFINE",
    "DEFAULT_AXIS_REFINE_EVALUATIONS",
    "AxisDesignSpace",
    "axis_columns",
    "axis_id",
    "evaluate_axis",
    "read_box",
]
