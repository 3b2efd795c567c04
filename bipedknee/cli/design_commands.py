"""The commands of the knee design: ``design`` (the search) and ``compare`` (best against best).

Each command is a :class:`~bipedknee.cli.parsing.Command`: its options (defaults read from the
library: the search's constants, :class:`~bipedknee.model.knee_admissibility.AdmissibilityCriteria`,
the mass laws, the signatures of ``design_knee`` and ``compare_designs``) and the function that
runs it.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from .parsing import (
    Command,
    add_executor_options,
    add_gait_options,
    add_speed_range,
    gait_options,
    library_default,
)
from .tables import options_epilog


# ---------------------------------------------------------------------------- design
def _design_arguments(p: argparse.ArgumentParser) -> None:
    from ..model.description import robot_names
    from ..model.knee_admissibility import AdmissibilityCriteria
    from ..model.knee_axis import DEFAULT_AXIS_BOX, MASS_RULES, AxisMassLaw
    from ..model.knee_geometry import (
        DEFAULT_MASS_LAW,
        SEED_BAR_B_MASS,
        SEED_BAR_D_MASS,
        SEED_THIGH_MASS,
    )
    from ..study import axis_design as axis_module
    from ..study import design as design_module
    from ..study.runner import run_study

    design_knee = design_module.design_knee
    criteria = AdmissibilityCriteria()
    p.add_argument(
        "--out", default=library_default(design_knee, "out"), help="design folder (resumable)"
    )
    p.add_argument(
        "--speeds",
        type=float,
        nargs="+",
        default=list(design_module.DEFAULT_SPEEDS),
        help="objective speeds [m/s]",
    )
    p.add_argument(
        "--knee",
        choices=robot_names(),
        default=library_default(design_knee, "knee"),
        help="the structure designed: the four-bar's pivots or the single axis's position",
    )
    p.add_argument(
        "--designs",
        type=int,
        default=None,
        help="Sobol points of the exploration (inadmissible ones included; default "
        f"{design_module.DEFAULT_DESIGNS} four-bars, {axis_module.DEFAULT_AXIS_DESIGNS} single "
        "axes)",
    )
    p.add_argument(
        "--refine",
        type=int,
        default=None,
        help="families refined (Nelder-Mead), each from one of the best designs (default "
        f"{design_module.DEFAULT_REFINE} four-bar, {axis_module.DEFAULT_AXIS_REFINE} single-axis)",
    )
    p.add_argument(
        "--refine-evaluations",
        type=int,
        default=None,
        help="most designs of one refinement (default "
        f"{design_module.DEFAULT_REFINE_EVALUATIONS} four-bar, "
        f"{axis_module.DEFAULT_AXIS_REFINE_EVALUATIONS} single-axis)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=library_default(design_knee, "seed"),
        help="seed of the scrambled Sobol sequence",
    )
    p.add_argument(
        "--family-separation",
        type=float,
        default=design_module.DEFAULT_FAMILY_SEPARATION,
        help="least distance between refinement starts in the unit cube of the pivots",
    )
    p.add_argument(
        "--simplex",
        type=float,
        default=design_module.DEFAULT_SIMPLEX,
        help="edge of a refinement's initial simplex, a fraction of the box",
    )
    p.add_argument(
        "--box",
        type=float,
        nargs=4,
        metavar=("X0", "X1", "Z0", "Z1"),
        default=None,
        help="--knee revolute: the box of the axis relative to the knee point [m] (default "
        "the four-bars' centres of rotation at extension with a margin: "
        + " ".join(f"{v:.4f}" for v in (*DEFAULT_AXIS_BOX.x_range, *DEFAULT_AXIS_BOX.z_range))
        + ")",
    )
    p.add_argument(
        "--mass-law",
        choices=MASS_RULES,
        default=AxisMassLaw().rule,
        help="--knee revolute: keep each segment's mass, centre of mass and inertia, or scale "
        "them with the segment lengths",
    )
    p.add_argument(
        "--box-width", type=float, default=criteria.box_width, help="pivot box width (x) [m]"
    )
    p.add_argument(
        "--box-height", type=float, default=criteria.box_height, help="pivot box height (z) [m]"
    )
    p.add_argument(
        "--min-bar-angle",
        type=float,
        default=math.degrees(criteria.min_bar_angle),
        help="least angle between the bars [deg]",
    )
    p.add_argument(
        "--min-dead-point-angle",
        type=float,
        default=math.degrees(criteria.min_dead_point_angle),
        help="least angle between bar b and the shin segment (motor dead point) [deg]",
    )
    p.add_argument(
        "--min-link-length", type=float, default=criteria.min_link_length, help="shortest link [m]"
    )
    p.add_argument(
        "--bar-b-density",
        type=float,
        default=DEFAULT_MASS_LAW.bar_b_density,
        help="bar b mass per length [kg/m] (the seed's m_b / l_b)",
    )
    p.add_argument(
        "--bar-d-density",
        type=float,
        default=DEFAULT_MASS_LAW.bar_d_density,
        help="bar d mass per length [kg/m] (the seed's m_d / l_d)",
    )
    p.add_argument(
        "--thigh-and-bars",
        type=float,
        default=DEFAULT_MASS_LAW.thigh_and_bars,
        help="thigh plus bars of one leg [kg] (the thigh takes what the bars do not)",
    )
    p.add_argument(
        "--seed-masses",
        action="store_true",
        help=f"the seed's fixed masses ({SEED_BAR_B_MASS:g}, {SEED_BAR_D_MASS:g}, "
        f"{SEED_THIGH_MASS:g} kg) whatever the lengths",
    )
    add_executor_options(p)
    p.add_argument("--no-study", action="store_true", help="skip the full study of the best design")
    p.add_argument(
        "--reference-speeds",
        nargs="+",
        type=float,
        default=None,
        metavar="V",
        help="speeds of the reference and best-design studies [m/s] (default: the study's range)",
    )
    p.add_argument(
        "--reference-restarts",
        type=int,
        default=None,
        help="restarts per point of those studies (default: the study's, "
        f"{library_default(run_study, 'restarts')})",
    )
    p.add_argument(
        "--no-reference-probe", action="store_true", help="no probes beyond their speeds"
    )
    p.add_argument(
        "--no-reference-sweeps", action="store_true", help="no return sweeps in those studies"
    )
    add_gait_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _reference_study(args: argparse.Namespace) -> dict[str, Any] | None:
    """The reference and best-design studies' arguments the design command was given (None: the
    library's defaults, the default study's)."""
    reference: dict[str, Any] = {}
    if args.reference_speeds is not None:
        reference["speeds"] = tuple(args.reference_speeds)
    if args.reference_restarts is not None:
        reference["restarts"] = args.reference_restarts
    if args.no_reference_probe:
        reference["probe"] = False
    if args.no_reference_sweeps:
        reference["sweeps"] = False
    return reference or None


def _run_design(args: argparse.Namespace) -> int:
    from ..exceptions import InvalidInput
    from ..model.knee_admissibility import AdmissibilityCriteria
    from ..model.knee_axis import DEFAULT_AXIS_BOX, AxisMassLaw
    from ..model.knee_geometry import MassLaw
    from ..study.axis_design import AxisDesignSpace, read_box
    from ..study.design import DesignSpace, design_knee

    if args.knee == "revolute":
        space = AxisDesignSpace(
            DEFAULT_AXIS_BOX if args.box is None else read_box(args.box),
            AxisMassLaw(args.mass_law),
        )
    else:
        if args.box is not None or args.mass_law != AxisMassLaw().rule:
            raise InvalidInput(
                "--box/--mass-law", args.box or args.mass_law, "options of --knee revolute only"
            )
        criteria = AdmissibilityCriteria(
            box_width=args.box_width,
            box_height=args.box_height,
            min_bar_angle=math.radians(args.min_bar_angle),
            min_dead_point_angle=math.radians(args.min_dead_point_angle),
            min_link_length=args.min_link_length,
        )
        law = MassLaw(
            bar_b_density=None if args.seed_masses else args.bar_b_density,
            bar_d_density=None if args.seed_masses else args.bar_d_density,
            thigh_and_bars=None if args.seed_masses else args.thigh_and_bars,
        )
        space = DesignSpace(criteria, law)
    result = design_knee(
        out=args.out,
        speeds=args.speeds,
        designs=args.designs,
        refine=args.refine,
        refine_evaluations=args.refine_evaluations,
        seed=args.seed,
        space=space,
        knee=args.knee,
        family_separation=args.family_separation,
        simplex=args.simplex,
        workers=args.workers,
        scheduler=args.scheduler,
        study=not args.no_study,
        progress=not args.quiet,
        reference_study=_reference_study(args),
        **gait_options(args.option),
    )
    counts = ", ".join(f"{v} {k}" for k, v in sorted(result.counts.items()))
    print(
        f"{len(result.rows)} designs in {result.out} ({result.computed} computed now; {counts}) "
        f"in {result.wall_time:.1f} s"
    )
    if result.best is None:
        print("  no admissible design walks at every objective speed")
        return 0
    best = result.best
    ratios = ", ".join(f"{v:g} m/s {100 * (best[f'ratio_{v:g}'] - 1):+.2f} %" for v in args.speeds)
    where = (
        f" (axis {1000 * best['knee_axis_x']:+.1f} mm forward, {1000 * best['knee_axis_z']:+.1f} "
        "mm up from the knee point)"
        if args.knee == "revolute"
        else ""
    )
    print(
        f"  best design {best['id']}{where}: C_W {100 * (best['objective'] - 1):+.2f} % against "
        f"the single-axis knee on average ({ratios})"
    )
    print(f"  xacro arguments: {result.out / 'best_design.json'}")
    for path in result.report:
        print(f"  report: {path}")
    return 0


DESIGN = Command(
    "design",
    "search the admissible four-bar knees (or single-axis knees) for the least energy",
    "Search (or resume) the four-bar knee designs (--knee revolute: where the axis of a "
    "single-axis knee sits, in --box, the rest alike): a reference study of both robots, Sobol "
    "exploration of the pivots in a box around the knee point (inadmissible designs are "
    "rejected before any gait), Nelder-Mead refinement of the best families, every gait "
    "warm-started from the reference gaits and feasible at every objective speed; the "
    "objective is C_W averaged over the speeds relative to the single-axis robot. Writes "
    "table.csv, best_design.json (xacro arguments: study --fourbar-args or --revolute-args), "
    "a full study of the best design, figures and report (report.md, report.html) into the "
    "folder.",
    _design_arguments,
    _run_design,
    options_epilog,
    resumable=True,
)


# ---------------------------------------------------------------------------- compare
def _compare_arguments(p: argparse.ArgumentParser) -> None:
    from ..study.compare import compare_designs

    p.add_argument("--fourbar", required=True, metavar="DESIGN_DIR", help="four-bar design folder")
    p.add_argument(
        "--revolute", required=True, metavar="DESIGN_DIR", help="single-axis design folder"
    )
    p.add_argument(
        "--out",
        default=library_default(compare_designs, "out"),
        help="comparison folder (resumable)",
    )
    add_speed_range(p)
    p.add_argument(
        "--restarts",
        type=int,
        default=library_default(compare_designs, "restarts"),
        help="deterministic restarts per point",
    )
    p.add_argument(
        "--no-sweeps", action="store_true", help="skip the return sweeps along the speed axis"
    )
    add_executor_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _run_compare(args: argparse.Namespace) -> int:
    from ..study.compare import compare_designs
    from ..study.runner import speed_range

    result = compare_designs(
        fourbar=args.fourbar,
        revolute=args.revolute,
        out=args.out,
        speeds=speed_range(args.speed_min, args.speed_max, args.speed_step),
        restarts=args.restarts,
        sweeps=not args.no_sweeps,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=not args.quiet,
    )
    print(f"{len(result.rows)} speeds compared in {result.out} ({result.computed} points now)")
    print(f"  {result.verdict}")
    for path in result.report:
        print(f"  report: {path}")
    return 0


COMPARE = Command(
    "compare",
    "the best four-bar against the best single axis, and a single axis at its ICR",
    "Compare (or resume) the best four-bar of a design folder (bipedknee design) with the "
    "best single-axis knee of another (bipedknee design --knee revolute) and with a single "
    "axis placed at the best four-bar's centre of rotation at extension (the single-axis "
    "search's mass law): a study of each robot over the speeds with the searches' gait "
    "options, the linkage's gain C_W(four-bar) / C_W(single axis) per speed, the seed's "
    "section V claims best against best, a figure of the four-bar's ICR path beside the "
    "axes, and the verdict in numbers (report.md, report.html) in the output folder.",
    _compare_arguments,
    _run_compare,
    resumable=True,
)
