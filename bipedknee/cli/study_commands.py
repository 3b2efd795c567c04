"""The commands of speed studies: ``study``, ``robustness`` and ``convergence``.

Each command is a :class:`~bipedknee.cli.parsing.Command`: its options (defaults read from the
library function it calls) and the function that runs it.
"""

from __future__ import annotations

import argparse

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
    read_arguments,
    speeds_of,
)
from .tables import options_epilog


# ---------------------------------------------------------------------------- study
def _study_arguments(p: argparse.ArgumentParser) -> None:
    from ..study.limit import LIMIT_SPEEDS
    from ..study.runner import run_study

    p.add_argument(
        "--robots",
        nargs="+",
        default=list(library_default(run_study, "robots")),
        help="robot names",
    )
    add_speed_range(p)
    add_out(p, run_study, "output folder")
    add_executor_options(p)
    add_restarts(p, run_study)
    p.add_argument(
        "--fourbar-args",
        metavar="FILE",
        default=None,
        help="JSON object of xacro arguments of the four-bar robot, e.g. a design folder's "
        "best_design.json (default: the reconstruction)",
    )
    p.add_argument(
        "--revolute-args",
        metavar="FILE",
        default=None,
        help="JSON object of xacro arguments of the single-axis robot, e.g. the best_design.json "
        "of design --knee revolute (default: the axis at the knee point)",
    )
    probes = (library_default(run_study, "probe_min"), library_default(run_study, "probe_max"))
    p.add_argument(
        "--no-probe",
        action="store_true",
        help=f"do not probe beyond the range ({probes[0]:.1f}-{probes[1]:.1f} m/s)",
    )
    add_no_sweeps(p)
    speeds = " ".join(f"{v:g}" for v in LIMIT_SPEEDS)
    p.add_argument(
        "--free-limit",
        nargs="*",
        type=float,
        metavar="SPEED",
        default=None,
        help=f"the speeds of the free-trajectory limit (none given: {speeds} m/s): the default "
        "study also finds the free-trajectory gaits of its robots and of the best design at "
        f"{speeds} m/s, into limit/, and reports the claims on them beside the study's (the "
        "free extra, cyipopt; without it the default study skips the limit and says so; minutes: "
        "a free gait is slow); given, the limit is required",
    )
    p.add_argument(
        "--limit-design",
        metavar="FOLDER",
        default=None,
        help="the limit's best design: a design folder's best_design.json (default: the best "
        "four-bar of the default design search, shipped with bipedknee)",
    )
    p.add_argument(
        "--no-free-limit",
        action="store_true",
        help="leave the free-trajectory limit out (the seed's cubic study alone: seconds, not minutes)",
    )
    add_gait_options(p)
    add_quiet(p)


def _run_study(args: argparse.Namespace) -> int:
    from ..study.runner import run_study

    robot_arguments = {}
    if args.fourbar_args:
        robot_arguments["fourbar"] = read_arguments(args.fourbar_args, "--fourbar-args")
    if args.revolute_args:
        robot_arguments["revolute"] = read_arguments(args.revolute_args, "--revolute-args")
    result = run_study(
        robots=args.robots,
        speeds=speeds_of(args),
        out=args.out,
        probe=not args.no_probe,
        restarts=args.restarts,
        sweeps=not args.no_sweeps,
        progress=not args.quiet,
        robot_arguments=robot_arguments or None,
        free_limit=not args.no_free_limit,
        limit_speeds=args.free_limit,
        limit_design=args.limit_design,
        **executor_arguments(args),
        **gait_options(args.option),
    )
    failed = [r for r in result.rows if r["status"] != "ok"]
    print(
        f"{len(result.rows)} points in {result.out} ({result.computed} computed now, "
        f"{result.revisited} re-solved by the sweeps, {len(failed)} without a gait) "
        f"in {result.wall_time:.1f} s"
    )
    for robot, span in result.feasible_range.items():
        text = "none" if span is None else f"{span[0]:.2f}-{span[1]:.2f} m/s"
        print(f"  feasible speeds of {robot}: {text}")
    print_reports(result)
    return 0


STUDY = Command(
    "study",
    "both robots over walking speed: table, figures, report",
    "Run (or resume) the knee study: every robot at every speed of the range, each point "
    "warm-started from its neighbour, probes beyond the range for where gaits stop "
    "existing, return sweeps along the speed axis, the free-trajectory limit at three speeds "
    "(the robots and the best design; --no-free-limit leaves it out), then the table "
    "(table.csv), figures and report (report.md, report.html) in the output folder. A rerun "
    "resumes the folder.",
    _study_arguments,
    _run_study,
    options_epilog,
    resumable=True,
)


# ---------------------------------------------------------------------------- robustness
def _robustness_arguments(p: argparse.ArgumentParser) -> None:
    from ..gait.options import GaitOptions
    from ..study.design import design_knee
    from ..study.robustness import run_robustness

    add_out(p, run_robustness, "output folder")
    p.add_argument(
        "--variants",
        nargs="+",
        default=None,
        metavar="NAME",
        help="run only these variants, besides the defaults (default: every declared one)",
    )
    p.add_argument(
        "--exclude",
        nargs="+",
        default=None,
        metavar="NAME",
        help="leave these variants out, e.g. search_global "
        f"({GaitOptions().global_starts} starts a point: the slowest)",
    )
    p.add_argument("--list", action="store_true", help="list the declared variants and exit")
    p.add_argument(
        "--design",
        default=library_default(design_knee, "out"),
        help="knee design folder (bipedknee design --out) or JSON file of xacro arguments: its "
        "best four-bar becomes a variant (skipped while the folder has no best_design.json)",
    )
    add_speed_range(p)
    add_executor_options(p)
    add_restarts(p, run_robustness)
    p.add_argument("--probe", action="store_true", help="also probe beyond the range (slower)")
    add_no_sweeps(p)
    p.add_argument(
        "--variant-reports",
        action="store_true",
        help="also write each variant's figures and study report (slower)",
    )
    add_gait_options(p)
    add_quiet(p)


def _run_robustness(args: argparse.Namespace) -> int:
    from ..exceptions import InvalidInput, UnknownParameter
    from ..study.robustness import default_variants, run_robustness

    declared = default_variants(args.design)
    if args.list:
        for v in declared:
            why = v.unavailable()
            status = f"skipped: {why}" if why else "runs"
            print(f"{v.name:<22} {v.factor:<20} {v.changes()}  [{status}]")
        return 0
    chosen = declared
    known = {v.name: v for v in declared}
    for flag, names in (("--variants", args.variants), ("--exclude", args.exclude)):
        for name in names or ():
            if name not in known:
                raise UnknownParameter(name, known, flag)
    if args.variants:
        baseline = [declared[0]] if declared[0].name not in args.variants else []
        chosen = tuple(baseline + [known[n] for n in args.variants])
    if args.exclude:
        if declared[0].name in args.exclude:
            raise InvalidInput("--exclude", declared[0].name, "a variant other than the baseline")
        chosen = tuple(v for v in chosen if v.name not in args.exclude)
    result = run_robustness(
        out=args.out,
        variants=chosen,
        speeds=speeds_of(args),
        restarts=args.restarts,
        sweeps=not args.no_sweeps,
        probe=args.probe,
        progress=not args.quiet,
        variant_reports=args.variant_reports,
        **executor_arguments(args),
        **gait_options(args.option),
    )
    print(
        f"{len(result.studies)} variants in {result.out} ({result.computed} points computed now, "
        f"{len(result.skipped)} variants skipped) in {result.wall_time:.1f} s"
    )
    for name, why in result.skipped.items():
        print(f"  skipped {name}: {why}")
    if result.matrix is not None:
        print(result.matrix.paragraph())
    print_reports(result)
    return 0


ROBUSTNESS = Command(
    "robustness",
    "the study under every variant of the open choices: the verdict matrix",
    "Run (or resume) the knee study under each declared variant of the choices the seed "
    "leaves open (friction, clearance and its span, motor template, landing speed, virtual "
    "constraints, search, the knee design's best four-bar), one factor at a time around "
    "the defaults, each into its own study folder (OUT/variants/NAME), then the verdict "
    "matrix (matrix.json) and its report (report.md, report.html): the seed's claims as "
    "rows, the variants as columns. A rerun resumes the folder; --list shows the variants.",
    _robustness_arguments,
    _run_robustness,
    options_epilog,
    resumable=True,
)


# ---------------------------------------------------------------------------- convergence
def _convergence_description() -> str:
    from ..study.convergence import CONVERGED

    return (
        "Find each robot's energy-optimal gait at each speed in every family: the seed's cubic "
        "(Bezier degree 3), the Bezier degrees above it (each started from the degree below, "
        "elevated exactly) and the free-trajectory gait of direct collocation (IPOPT; the free "
        "extra), then the table, the figure and the report (report.md, report.html): the degree "
        f"at which each robot comes within {_percent(CONVERGED)} of its free-trajectory optimum. "
        "A rerun resumes the folder."
    )


def _percent(fraction: float) -> str:
    return f"{100 * fraction:g} %"


def _convergence_arguments(p: argparse.ArgumentParser) -> None:
    from ..study import convergence

    p.add_argument(
        "--robots", nargs="+", default=list(convergence.DEFAULT_ROBOTS), help="robot names"
    )
    p.add_argument(
        "--speeds",
        nargs="+",
        type=float,
        default=list(convergence.DEFAULT_SPEEDS),
        help="walking speeds [m/s]",
    )
    p.add_argument(
        "--degrees",
        nargs="+",
        type=int,
        default=list(convergence.DEFAULT_DEGREES),
        help="Bezier degrees (3: the seed's cubic)",
    )
    p.add_argument("--no-free", action="store_true", help="leave out the free-trajectory gait")
    add_out(p, convergence.run_convergence, "output folder")
    add_executor_options(p)
    add_gait_options(p)


def _run_convergence(args: argparse.Namespace) -> int:
    from ..study.convergence import CONVERGED, run_convergence

    result = run_convergence(
        robots=args.robots,
        speeds=args.speeds,
        degrees=args.degrees,
        free=not args.no_free,
        out=args.out,
        **executor_arguments(args),
        **gait_options(args.option),
    )
    print(
        f"{len(result.rows)} gaits in {result.out} ({result.computed} points computed now) in "
        f"{result.wall_time:.1f} s"
    )
    for robot, degree in result.converged_degree.items():
        if not any(r.robot == robot and r.family == "free" and r.ok for r in result.rows):
            print(f"  {robot}: no checked free-trajectory gait to compare with")
            continue
        within = f"Bezier degree {degree}" if degree is not None else "no degree of the run"
        print(
            f"  {robot}: {within} within {_percent(CONVERGED)} of the free-trajectory optimum at "
            "every speed"
        )
    print_reports(result)
    return 0


CONVERGENCE = Command(
    "convergence",
    "C_W against the gait family: cubic, Bezier degrees, the free-trajectory limit",
    _convergence_description,
    _convergence_arguments,
    _run_convergence,
    options_epilog,
    resumable=True,
)
