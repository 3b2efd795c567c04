"""A knee design search as asked for (:class:`DesignConfig`: the arguments of
:func:`~bipedknee.study.design.design_knee`, checked before anything is written) and what it
produced (:class:`DesignResult`), with the search's defaults and bounds.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._validation import speed_key
from ..exceptions import InvalidInput
from ..gait.options import GaitOptions
from .design_space import DesignSpace
from .executors import check_scheduler

#: Default objective speeds [m/s]: the main range's low end, middle and high end.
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

#: Most Sobol points and refinement designs of a search (a design costs about a second).
MAX_DESIGNS = 65536


@dataclass(frozen=True)
class DesignResult:
    """What a design search produced.

    Attributes:
        out: The design folder.
        rows: One row per design (see :func:`~.design_space.design_columns`), exploration then refinement.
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


@dataclass(frozen=True)
class DesignConfig:
    """A design search as asked for: one field per argument of
    :func:`~bipedknee.study.design.design_knee`, of the same name and meaning (a test keeps the
    two equal), checked and completed by :meth:`check` (the knee's default budgets, the default
    space, the reference study's defaults). :meth:`record` is what the folder's digest covers.
    """

    out: Path
    speeds: tuple[float, ...]
    designs: int
    refine: int
    refine_evaluations: int
    seed: int
    space: Any
    family_separation: float
    simplex: float
    workers: int | None
    scheduler: Any
    study: bool
    progress: Any
    figures: bool
    max_designs: int | None
    reference_study: Mapping[str, Any]
    knee: str
    options: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def check(cls, **arguments: Any) -> DesignConfig:
        """The configuration of :func:`~bipedknee.study.design.design_knee`'s arguments, each
        checked before anything is written.

        Raises:
            InvalidInput, UnknownParameter: A bad argument or gait option.
        """
        from . import axis_design
        from .config import speed_range

        a = dict(arguments)
        try:
            speeds = tuple(float(v) for v in a["speeds"])
        except (TypeError, ValueError):
            raise InvalidInput("speeds", a["speeds"], "objective speeds [m/s]") from None
        if (
            not speeds
            or list(speeds) != sorted(set(speeds))
            or not all(math.isfinite(v) and v > 0 for v in speeds)
        ):
            raise InvalidInput("speeds", speeds, "increasing, distinct speeds > 0 [m/s]")
        a["speeds"] = speeds
        knee = a["knee"]
        if knee not in ("fourbar", "revolute"):
            raise InvalidInput("knee", knee, "'fourbar' or 'revolute'")
        defaults = (
            {
                "designs": DEFAULT_DESIGNS,
                "refine": DEFAULT_REFINE,
                "refine_evaluations": DEFAULT_REFINE_EVALUATIONS,
            }
            if knee == "fourbar"
            else {
                "designs": axis_design.DEFAULT_AXIS_DESIGNS,
                "refine": axis_design.DEFAULT_AXIS_REFINE,
                "refine_evaluations": axis_design.DEFAULT_AXIS_REFINE_EVALUATIONS,
            }
        )
        for name, low, high in (
            ("designs", 1, MAX_DESIGNS),
            ("refine", 0, 64),
            ("refine_evaluations", 1, MAX_DESIGNS),
        ):
            a[name] = _int(defaults[name] if a[name] is None else a[name], name, low, high)
        a["seed"] = _int(a["seed"], "seed", 0, 2**32 - 1)
        a["family_separation"] = _fraction(a["family_separation"], "family_separation", 0.0, 3.0)
        a["simplex"] = _fraction(a["simplex"], "simplex", 1e-6, 0.5)
        if a["max_designs"] is not None:
            a["max_designs"] = _int(a["max_designs"], "max_designs", 0, MAX_DESIGNS)
        kind = DesignSpace if knee == "fourbar" else axis_design.AxisDesignSpace
        a["space"] = kind() if a["space"] is None else a["space"]
        if not isinstance(a["space"], kind):
            raise InvalidInput("space", a["space"], f"a {kind.__name__} (knee={knee!r})")
        a["options"] = dict(a["options"])
        GaitOptions.from_kwargs(**a["options"])
        check_scheduler(a["scheduler"])
        reference = {"probe": True, "restarts": 2, "sweeps": True}
        requested = a["reference_study"]
        if requested is not None:
            if not isinstance(requested, Mapping) or not set(requested) <= {*reference, "speeds"}:
                raise InvalidInput(
                    "reference_study", requested, "a mapping of speeds, probe, restarts, sweeps"
                )
            reference.update(requested)
        study_speeds = sorted({*(reference.pop("speeds", None) or speed_range()), *speeds})
        reference["speeds"] = [speed_key(v) for v in study_speeds]
        a["reference_study"] = reference
        if not isinstance(a["out"], (str, os.PathLike)):
            raise InvalidInput(
                "out", a["out"], "the path of the design folder (str or os.PathLike)"
            )
        a["out"] = Path(a["out"])
        return cls(**a)

    def record(self) -> dict[str, Any]:
        """What the search computes, as ``design.json`` records it and its digest covers (not
        where or how it runs: workers, progress, the budget of this run)."""
        return {
            "speeds": list(self.speeds),
            "designs": self.designs,
            "refine": self.refine,
            "refine_evaluations": self.refine_evaluations,
            "seed": self.seed,
            "space": self.space.to_dict(),
            "family_separation": self.family_separation,
            "simplex": self.simplex,
            "options": dict(self.options),
            "reference_study": self.reference_study,
        }


def _int(value: Any, name: str, low: int, high: int) -> int:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, np.integer))
        or not low <= value <= high
    ):
        raise InvalidInput(name, value, f"an integer in [{low}, {high}]")
    return int(value)


def _fraction(value: Any, name: str, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
        raise InvalidInput(name, value, f"a number in [{low:g}, {high:g}]")
    return float(value)
