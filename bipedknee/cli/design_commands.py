"""The commands of the knee design: ``design`` (the search), ``compare`` (best against best) and
``allowance`` (both searches against the size of the box).

Each command is a :class:`~bipedknee.cli.parsing.Command`: its options (defaults read from the
library: the search's constants, :class:`~bipedknee.model.knee_admissibility.AdmissibilityCriteria`,
the mass laws, the signatures of ``design_knee``, ``compare_designs`` and ``allowance_curve``) and the function that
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
    add_no_sweeps,
    add_out,
    add_quiet,
    add_restarts,
    add_speed_range,
    executor_arguments,
    gait_options,
    library_default,
    print_reports,
    speeds_of,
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

    design_knee = design_module.design_knee
    criteria = AdmissibilityCriteria()
    add_out(p, design_knee, "design folder")
    _add_objective_speeds(p)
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
    _add_sobol_seed(p, "sequence")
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
    for name, text, degrees in _CRITERIA:
        value = getattr(criteria, name)
        _add_field(p, name, math.degrees(value) if degrees else value, text)
    for name, text in _MASS_LAW:
        _add_field(p, name, getattr(DEFAULT_MASS_LAW, name), text)
    p.add_argument(
        "--seed-masses",
        action="store_true",
        help=f"the seed's fixed masses ({SEED_BAR_B_MASS:g}, {SEED_BAR_D_MASS:g}, "
        f"{SEED_THIGH_MASS:g} kg) whatever the lengths",
    )
    add_executor_options(p)
    p.add_argument("--no-study", action="store_true", help="skip the full study of the best design")
    add_reference_options(p)
    add_gait_options(p)
    add_quiet(p)


#: The admissibility criteria ``design`` takes as options: the field of
#: :class:`~bipedknee.model.knee_admissibility.AdmissibilityCriteria` (the option's name, its
#: underscores as dashes), the help, and whether the option is in degrees (the field in radians).
_CRITERIA = (
    ("box_width", "pivot box width (x) [m]", False),
    ("box_height", "pivot box height (z) [m]", False),
    ("min_bar_angle", "least angle between the bars [deg]", True),
    (
        "min_dead_point_angle",
        "least angle between bar b and the shin segment (motor dead point) [deg]",
        True,
    ),
    ("min_link_length", "shortest link [m]", False),
)

#: The four-bar's mass law as options of ``design``: the field of
#: :class:`~bipedknee.model.knee_geometry.MassLaw` (the option's name) and the help.
_MASS_LAW = (
    ("bar_b_density", "bar b mass per length [kg/m] (the seed's m_b / l_b)"),
    ("bar_d_density", "bar d mass per length [kg/m] (the seed's m_d / l_d)"),
    ("thigh_and_bars", "thigh plus bars of one leg [kg] (the thigh takes what the bars do not)"),
)


def _add_field(p: argparse.ArgumentParser, name: str, default: float, text: str) -> None:
    """A number option named after a dataclass field (``min_bar_angle``: ``--min-bar-angle``)."""
    p.add_argument("--" + name.replace("_", "-"), type=float, default=default, help=text)


def _criteria(args: argparse.Namespace) -> Any:
    """The :class:`~bipedknee.model.knee_admissibility.AdmissibilityCriteria` of the options of
    :data:`_CRITERIA` (degrees converted to radians)."""
    from ..model.knee_admissibility import AdmissibilityCriteria

    values = {name: getattr(args, name) for name, _, _ in _CRITERIA}
    return AdmissibilityCriteria(
        **{name: math.radians(values[name]) if deg else values[name] for name, _, deg in _CRITERIA}
    )


def _mass_law(args: argparse.Namespace) -> Any:
    """The :class:`~bipedknee.model.knee_geometry.MassLaw` of the options of :data:`_MASS_LAW`
    (``--seed-masses``: none of them, the seed's fixed masses)."""
    from ..model.knee_geometry import MassLaw

    return MassLaw(
        **{name: None if args.seed_masses else getattr(args, name) for name, _ in _MASS_LAW}
    )


def _add_objective_speeds(p: argparse.ArgumentParser) -> None:
    """``--speeds``: the objective speeds of a design search (its default's)."""
    from ..study.design import DEFAULT_SPEEDS

    p.add_argument(
        "--speeds",
        type=float,
        nargs="+",
        default=list(DEFAULT_SPEEDS),
        help="objective speeds [m/s]",
    )


def _add_sobol_seed(p: argparse.ArgumentParser, sequences: str) -> None:
    """``--seed``: the seed of a design search's Sobol ``sequences`` (the search's default)."""
    from ..study.design import design_knee

    p.add_argument(
        "--seed",
        type=int,
        default=library_default(design_knee, "seed"),
        help=f"seed of the scrambled Sobol {sequences}",
    )


def add_reference_options(p: argparse.ArgumentParser) -> None:
    """The reference study's options of a design search (:func:`_reference_study` reads them)."""
    from ..study.runner import run_study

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
    from ..model.knee_axis import DEFAULT_AXIS_BOX, AxisMassLaw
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
        space = DesignSpace(_criteria(args), _mass_law(args))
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
        study=not args.no_study,
        progress=not args.quiet,
        reference_study=_reference_study(args),
        **executor_arguments(args),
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
    print_reports(result)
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
    add_out(p, compare_designs, "comparison folder")
    add_speed_range(p)
    add_restarts(p, compare_designs)
    add_no_sweeps(p)
    p.add_argument(
        "--beside",
        nargs="+",
        default=[],
        metavar="COMPARE_DIR",
        help="finished comparison folders whose answers the report sets beside this one's",
    )
    add_gait_options(p)
    add_executor_options(p)
    add_quiet(p)


def _run_compare(args: argparse.Namespace) -> int:
    from ..study.compare import compare_designs

    result = compare_designs(
        fourbar=args.fourbar,
        revolute=args.revolute,
        out=args.out,
        speeds=speeds_of(args),
        restarts=args.restarts,
        sweeps=not args.no_sweeps,
        progress=not args.quiet,
        options=gait_options(args.option),
        beside=args.beside,
        **executor_arguments(args),
    )
    print(f"{len(result.rows)} speeds compared in {result.out} ({result.computed} points now)")
    print(f"  {result.verdict}")
    if result.families is not None:
        print(f"  across gait families: {result.families.text}")
    print_reports(result)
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
    "axes, and the verdict in numbers (report.md, report.html) in the output folder. "
    "--option re-evaluates the designs in another gait family (e.g. family=free, the limit; "
    "the report says they were searched at the searches' family); --beside sets the answer "
    "beside other comparisons' (e.g. at other families) and says whether the four-bar's "
    "advantage exists only inside one family.",
    _compare_arguments,
    _run_compare,
    options_epilog,
    resumable=True,
)


# ---------------------------------------------------------------------------- allowance
def _allowance_arguments(p: argparse.ArgumentParser) -> None:
    from ..model.knee_admissibility import AdmissibilityCriteria
    from ..study import allowance

    curve = allowance.allowance_curve
    criteria = AdmissibilityCriteria()
    add_out(p, curve, "output folder")
    p.add_argument(
        "--heights",
        type=float,
        nargs="+",
        default=list(library_default(curve, "heights")),
        metavar="H",
        help="pivot box heights [m], increasing",
    )
    p.add_argument(
        "--aspect",
        type=float,
        default=library_default(curve, "aspect"),
        help="pivot box width / height [-] (the four-bar search's box: "
        f"{100 * criteria.box_width:g} x {100 * criteria.box_height:g} cm)",
    )
    for knee, name in (("fourbar", "four-bar"), ("revolute", "single-axis")):
        p.add_argument(
            f"--{knee}-budget",
            type=int,
            nargs=3,
            default=list(library_default(curve, f"{knee}_budget")),
            metavar=("DESIGNS", "REFINE", "EVALUATIONS"),
            help=f"Sobol points, refinements and designs per refinement of each {name} search",
        )
    p.add_argument(
        "--icr-designs",
        type=int,
        default=library_default(curve, "icr_designs"),
        help="Sobol points of the four-bar sample that makes each single-axis box",
    )
    _add_objective_speeds(p)
    _add_sobol_seed(p, "sequences")
    add_reference_options(p)
    add_executor_options(p)
    add_gait_options(p)
    add_quiet(p)


def _run_allowance(args: argparse.Namespace) -> int:
    from ..study.allowance import allowance_curve

    result = allowance_curve(
        out=args.out,
        heights=args.heights,
        aspect=args.aspect,
        fourbar_budget=args.fourbar_budget,
        revolute_budget=args.revolute_budget,
        icr_designs=args.icr_designs,
        progress=not args.quiet,
        speeds=args.speeds,
        seed=args.seed,
        reference_study=_reference_study(args),
        **executor_arguments(args),
        **gait_options(args.option),
    )
    print(f"allowance curve in {result.out} ({result.computed} designs computed now)")
    by = {(r["knee"], r["height"]): r for r in result.rows}
    for height in sorted({r["height"] for r in result.rows}):
        cells = []
        for knee, name in (("fourbar", "best four-bar"), ("revolute", "best single axis")):
            value = by[knee, height]["objective"]
            cells.append(f"{name} " + ("-" if value != value else f"{100 * (value - 1):+.2f} %"))
        width = by["fourbar", height]["width"]
        print(f"  pivot box {100 * width:.3g} x {100 * height:.3g} cm: " + ", ".join(cells))
    print_reports(result)
    return 0


ALLOWANCE = Command(
    "allowance",
    "the best objective of each knee structure against the size of its box",
    "Run (or resume) the four-bar search in a pivot box of each height (--heights, the width "
    "in proportion, --aspect) and the single-axis search in the box of that pivot box's "
    "four-bars' centres of rotation at extension (with a 1 cm margin), each its own design "
    "folder (OUT/fourbar_H, OUT/revolute_H for H in mm) sharing one reference study, then the "
    "curve (allowance.json), its figure and report (report.md, report.html): whether the box "
    "bounds the answer and whether any allowance lets the linkage beat the best single axis. "
    "A rerun resumes every search.",
    _allowance_arguments,
    _run_allowance,
    options_epilog,
    resumable=True,
)
