"""The ``bipedknee`` command line (argparse).

Every subcommand documents its options and their defaults in ``--help``; the gait options that
``--option NAME=VALUE`` accepts are listed, with their defaults and units, from
:class:`~bipedknee.gait.options.GaitOptions` itself. Errors are one line on stderr with exit code 2
(argparse's usage errors included); ``optimize`` exits with 3 when no gait exists.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
import sys
import textwrap
import types as types_module
import typing
from collections.abc import Sequence
from typing import Any

from .exceptions import BipedKneeError

_DESCRIPTION = (
    "Knee designs of planar walking robots: single-axis (revolute) against four-bar knees, "
    "energy-optimal cyclic gaits and their comparison over walking speed."
)

_EPILOG = """\
examples:
  bipedknee study                                      # both robots, 0.4-1.4 m/s, into results/
  bipedknee robustness                                 # the study under every variant: robustness/
  bipedknee design                                     # the best four-bar knee, into design/
  bipedknee describe --json                            # both robots' properties as JSON
  bipedknee optimize --robot fourbar --speed 1.0 --out gait.json
  bipedknee replay gait.json --html walk.html          # or without --html: live, until Ctrl-C
  bipedknee urdf --robot fourbar --arg beta_c=2.9 --out my.urdf

'bipedknee COMMAND --help' describes a command and its defaults."""


# ---------------------------------------------------------------------------- parser plumbing
class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (no usage block), exit code 2."""

    def error(self, message: str) -> typing.NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the epilog's table as written and appends each option's default to its help.

    A default that means "not given" (None, False, an empty list) is left out: the help text says
    what happens then.
    """

    def __init__(self, prog: str) -> None:
        super().__init__(prog, max_help_position=30, width=100)

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if "%(default)" in text or default is argparse.SUPPRESS:
            return text
        if default is None or default is False or default == []:
            return text
        if not action.option_strings and action.nargs not in ("?", "*"):
            return text
        shown = " ".join(map(str, default)) if isinstance(default, (list, tuple)) else default
        return f"{text} (default: {str(shown).replace('%', '%%')})"


def _version() -> str:
    from ._version import __version__

    return __version__


# ---------------------------------------------------------------------------- NAME=VALUE items
_NAME = r"[A-Za-z_][A-Za-z0-9_]*"


def _split_item(item: str, what: str, example: str, dotted: bool = False) -> tuple[str, str]:
    name, sep, value = item.partition("=")
    pattern = rf"{_NAME}(\.{_NAME})?" if dotted else _NAME
    if not sep or not re.fullmatch(pattern, name):
        raise argparse.ArgumentTypeError(
            f"{what} {item!r} is not of the form NAME=VALUE (e.g. {example})"
        )
    return name, value


def _xacro_item(item: str) -> tuple[str, str]:
    """A ``--arg`` item: a xacro argument ``NAME=VALUE`` (the value stays literal text)."""
    return _split_item(item, "robot argument", "shin_length=0.52")


def _option_fields() -> dict[str, dataclasses.Field]:
    from .gait.options import GaitOptions

    return {f.name: f for f in dataclasses.fields(GaitOptions)}


def _option_types() -> dict[str, Any]:
    from .gait.options import GaitOptions

    return typing.get_type_hints(GaitOptions)


def _option_item(item: str) -> tuple[str, Any]:
    """A ``--option`` item ``NAME=VALUE`` with its value converted to the field's type.

    A field that is itself a dataclass (``motor``) takes a JSON object of its fields, or one of
    them as ``motor.stall_torque=200``.
    """
    from .exceptions import UnknownParameter

    name, text = _split_item(item, "option", "clearance=0.04", dotted=True)
    types = _option_types()
    head, _, sub = name.partition(".")
    if head not in types:
        raise argparse.ArgumentTypeError(str(UnknownParameter(head, types, "--option")))
    kind = types[head]
    if sub:
        if not dataclasses.is_dataclass(kind):
            raise argparse.ArgumentTypeError(f"option {head} has no fields (got {name!r})")
        inner = typing.get_type_hints(kind)
        if sub not in inner:
            raise argparse.ArgumentTypeError(str(UnknownParameter(sub, inner, f"--option {head}")))
        kind = inner[sub]
    optional = typing.get_origin(kind) in (typing.Union, types_module.UnionType)
    base = next(a for a in typing.get_args(kind) if a is not type(None)) if optional else kind
    if optional and text.strip().lower() in ("none", "null"):
        return name, None
    try:
        if base is float:
            value: Any = float(text)
            if not math.isfinite(value):
                raise ValueError
        elif base is int:
            value = int(text)
        elif base is str:
            value = text
        elif base is bool:
            words = {"true": True, "yes": True, "1": True, "false": False, "no": False, "0": False}
            value = words[text.strip().lower()] if text.strip().lower() in words else None
            if value is None:
                raise ValueError
        else:  # a nested dataclass (the motor template): a JSON object of its fields
            value = json.loads(text)
            if not isinstance(value, dict):
                raise ValueError
            allowed = {f.name for f in dataclasses.fields(base)}
            if not set(value) <= allowed:
                raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"option {name}={text!r}: expected {_expected(base, optional)} "
            f"(e.g. --option {name}={_example(name)})"
        ) from None
    return name, value


def _gait_options(items: Sequence[tuple[str, Any]]) -> dict[str, Any]:
    """The keyword arguments of ``--option`` items, later items overriding earlier ones;
    ``motor.stall_torque=...`` items are merged into one ``motor`` mapping."""
    out: dict[str, Any] = {}
    for name, value in items:
        head, _, sub = name.partition(".")
        if sub:
            current = out.get(head)
            out[head] = {**(current if isinstance(current, dict) else {}), sub: value}
        else:
            out[head] = value
    return out


def _expected(base: Any, optional: bool) -> str:
    if base is float:
        kind = "a finite number"
    elif base is int:
        kind = "an integer"
    elif base is str:
        kind = "a text"
    elif base is bool:
        kind = "true or false"
    else:
        kind = "a JSON object with fields " + ", ".join(f.name for f in dataclasses.fields(base))
    return kind + (" or none" if optional else "")


def _example(name: str) -> str:
    head, _, sub = name.partition(".")
    default = _option_fields()[head].default
    return _format_default(getattr(default, sub) if sub else default)


def _format_default(value: Any) -> str:
    if dataclasses.is_dataclass(value):
        return json.dumps(dataclasses.asdict(value), separators=(",", ":"))
    if value is None:
        return "none"
    return str(value)


def _docstring_attributes(cls: type) -> dict[str, str]:
    """The ``Attributes:`` section of a Google-style class docstring, by name (one line each)."""
    doc = textwrap.dedent("\n".join((cls.__doc__ or "").splitlines()[1:]))
    section = re.search(r"^Attributes:\n((?:[ \t]+.*\n?|\n)*)", doc, re.M)
    out: dict[str, str] = {}
    if not section:
        return out
    names: list[str] = []
    for line in textwrap.dedent(section.group(1)).splitlines():
        entry = re.match(r"^([A-Za-z_][\w, ]*):\s*(.*)$", line)
        if entry and not line.startswith(" "):
            names = [n.strip() for n in entry.group(1).split(",")]
            for n in names:
                out[n] = entry.group(2).strip()
        elif line.strip():
            for n in names:
                out[n] += " " + line.strip()
    return out


def _first_sentence(text: str) -> str:
    """The first sentence of a description (up to the first '.', ';' or ':' outside brackets)."""
    depth = 0
    for i, char in enumerate(text):
        depth += char in "([{"
        depth -= char in ")]}"
        if depth == 0 and char in ".;:" and (i + 1 == len(text) or text[i + 1] == " "):
            if char == "." and re.search(r"\b(eq|eqs|e\.g|i\.e)$", text[:i]):
                continue
            return text[:i]
    return text


def option_table() -> str:
    """The ``GaitOptions`` fields as a text table: name, default, unit and meaning.

    Generated from the dataclass (names, defaults, types) and its docstring (units in brackets
    and meaning), so it cannot drift from the code.
    """
    from .gait.options import GaitOptions

    docs = _docstring_attributes(GaitOptions)
    entries = []
    for name, field in _option_fields().items():
        if dataclasses.is_dataclass(field.default):  # one row per field of the nested dataclass
            inner = _docstring_attributes(type(field.default))
            for sub in dataclasses.fields(field.default):
                value = getattr(field.default, sub.name)
                entries.append((f"{name}.{sub.name}", value, inner.get(sub.name, "")))
        else:
            entries.append((name, field.default, docs.get(name, "")))
    rows = []
    for name, default, text in entries:
        text = text.replace("``", "")
        unit = re.search(r"\[([^\]]+)\]", text)
        meaning = re.sub(r"\s*\[[^\]]+\]", "", _first_sentence(text)).strip()
        rows.append((name, _format_default(default), unit.group(1) if unit else "-", meaning))
    widths = [max(len(r[i]) for r in rows + [("name", "default", "unit", "")]) for i in range(3)]
    head = f"  {'name':<{widths[0]}}  {'default':<{widths[1]}}  {'unit':<{widths[2]}}  meaning"
    indent = 2 + sum(widths) + 6
    lines = [head]
    for name, default, unit, meaning in rows:
        first = f"  {name:<{widths[0]}}  {default:<{widths[1]}}  {unit:<{widths[2]}}  "
        wrapped = textwrap.wrap(meaning, width=max(30, 100 - indent)) or [""]
        lines.append(first + wrapped[0])
        lines += [" " * indent + more for more in wrapped[1:]]
    return "\n".join(lines)


def _options_epilog() -> str:
    return (
        "gait options (--option NAME=VALUE, repeatable; 'none' for an optional value):\n"
        + option_table()
        + "\n\nEach option's reason is in the docstring of bipedknee.GaitOptions."
    )


def robot_argument_table() -> str:
    """The xacro arguments of the built-in robots as a text table: name, default, meaning.

    Names and defaults come from the xacro files (``description.xacro_arguments``), the meaning
    from the comment that follows each ``<xacro:arg>`` on its line.
    """
    from .model.description import resolve_source, robot_names, xacro_arguments

    lines = []
    for robot in robot_names():
        path = resolve_source(robot)[1]
        comments = {}
        for match in re.finditer(
            r'<xacro:arg\s+name="([^"]+)"[^>]*/>[ \t]*<!--[ \t]*([^\n]*?)[ \t;]*(?:-->|\n)',
            path.read_text(),
        ):
            comments[match.group(1)] = match.group(2)
        arguments = xacro_arguments(path)
        width = max(map(len, arguments))
        values = {name: default.replace("${pi}", "pi") for name, default in arguments.items()}
        dwidth = max(map(len, values.values()))
        lines.append(f"  {robot}:")
        for name in arguments:
            lines.append(f"    {name:<{width}}  {values[name]:<{dwidth}}  {comments.get(name, '')}")
    return "\n".join(line.rstrip() for line in lines)


def _robot_epilog(flag: str = "--arg") -> str:
    try:
        table = robot_argument_table()
    except (OSError, BipedKneeError):  # pragma: no cover - a broken install: no table
        return ""
    return (
        f"robot arguments ({flag} NAME=VALUE, repeatable; a description file has its own):\n"
        + table
    )


# ---------------------------------------------------------------------------- commands
def _describe_text(summary: dict[str, Any]) -> str:
    """A readable summary of one robot (the ``describe`` command without ``--json``)."""
    lines = [f"{summary['name']} ({summary['knees']} knees)"]
    rows = [
        ("mass", f"{summary['mass_kg']:.2f} kg"),
        ("standing height", f"{summary['standing_height_m']:.3f} m"),
        ("hip height", f"{summary['hip_height_m']:.3f} m"),
        ("CoM height", f"{summary['com_height_m']:.3f} m (standing)"),
        ("tree coordinates", str(summary["tree_coordinates"])),
        ("loop closures", ", ".join(summary["loop_closures"]) or "none"),
    ]
    if summary.get("arguments"):
        rows.append(("arguments", " ".join(f"{k}={v}" for k, v in summary["arguments"].items())))
    lines += [f"  {key:<18}{value}" for key, value in rows]
    lines.append("  mass matrix A at standing [kg m^2] (theta1 theta2 theta3 theta4 q1):")
    lines += [
        "    " + " ".join(f"{v:9.4f}" for v in row) for row in summary["mass_matrix_at_standing"]
    ]
    gravity = " ".join(f"{v:.3f}" for v in summary["gravity_at_standing"])
    lines.append(f"  gravity vector G at standing [N m]: {gravity}")
    return "\n".join(lines)


def _cmd_describe(args: argparse.Namespace) -> int:
    import numpy as np

    from .model.biped import describe, load_biped

    summaries = []
    for robot in args.robot:
        biped = load_biped(robot, **dict(args.arg))
        summary = dict(describe(biped))
        summary["arguments"] = dict(args.arg)
        st = biped.state(np.zeros(5))
        summary["mass_matrix_at_standing"] = np.round(st.mass_matrix, 4).tolist()
        summary["gravity_at_standing"] = np.round(st.gravity, 6).tolist()
        summaries.append(summary)
    if args.json:
        print(json.dumps({"bipedknee": _version(), "robots": summaries}, indent=2))
    else:
        print("\n\n".join(_describe_text(s) for s in summaries))
    return 0


def _cmd_urdf(args: argparse.Namespace) -> int:
    from ._io import atomic_write_text, check_output_file, write_or_rescue
    from .model.biped import Biped
    from .model.description import generate_urdf

    if args.out:
        check_output_file(args.out)
    text = generate_urdf(args.robot, **dict(args.arg))
    Biped.from_urdf(text)  # a URDF bipedknee cannot use (a loop that does not close): error
    if args.out:
        write_or_rescue(args.out, lambda path: atomic_write_text(path, text), "URDF")
    else:
        sys.stdout.write(text)
    return 0


def _cmd_optimize(args: argparse.Namespace) -> int:
    from ._io import check_output_file, write_or_rescue
    from .exceptions import GaitNotFound
    from .gait.solve import optimize_gait
    from .model.biped import load_biped

    if args.out:  # before the work, not after it
        check_output_file(args.out)
    biped = load_biped(args.robot, **dict(args.arg))
    options = _gait_options(args.option)
    if args.step_length is not None:
        options["step_length"] = args.step_length
    try:
        gait = optimize_gait(biped, args.speed, **options)
    except GaitNotFound as exc:
        print(f"bipedknee: no gait: {exc.reason}", file=sys.stderr)
        if exc.best is not None:
            print(exc.best.summary(), file=sys.stderr)
        return 3
    print(gait.summary())
    if args.out:
        path = write_or_rescue(args.out, gait.save, "gait")
        print(f"gait written to {path}")
    return 0


def _cmd_study(args: argparse.Namespace) -> int:
    from .study.runner import run_study, speed_range

    speeds = speed_range(args.speed_min, args.speed_max, args.speed_step)
    robot_arguments = {}
    if args.fourbar_args:
        robot_arguments["fourbar"] = _read_arguments(args.fourbar_args, "--fourbar-args")
    if args.revolute_args:
        robot_arguments["revolute"] = _read_arguments(args.revolute_args, "--revolute-args")
    result = run_study(
        robots=args.robots,
        speeds=speeds,
        out=args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        probe=not args.no_probe,
        restarts=args.restarts,
        sweeps=not args.no_sweeps,
        progress=not args.quiet,
        robot_arguments=robot_arguments or None,
        **_gait_options(args.option),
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
    for path in result.report:
        print(f"  report: {path}")
    return 0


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


def _cmd_design(args: argparse.Namespace) -> int:
    import math

    from .exceptions import InvalidInput
    from .model.knee_admissibility import AdmissibilityCriteria
    from .model.knee_axis import DEFAULT_AXIS_BOX, AxisMassLaw
    from .model.knee_geometry import MassLaw
    from .study.axis_design import AxisDesignSpace, read_box
    from .study.design import DesignSpace, design_knee

    if args.knee == "revolute":
        space = AxisDesignSpace(
            DEFAULT_AXIS_BOX if args.box is None else read_box(args.box),
            AxisMassLaw(args.mass_law),
        )
    else:
        if args.box is not None or args.mass_law != "keep":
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
        **_gait_options(args.option),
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


def _cmd_compare(args: argparse.Namespace) -> int:
    from .study.compare import compare_designs
    from .study.runner import speed_range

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


def _read_arguments(path: str, option: str = "--fourbar-args") -> dict[str, Any]:
    """Xacro arguments from a JSON file (an object NAME: VALUE, e.g. a design folder's
    ``best_design.json``): data, read and never executed.

    Raises:
        InvalidInput: The file is not JSON, or not an object of numbers.
    """
    from ._io import read_json
    from .exceptions import InvalidInput
    from .study.design import is_xacro_arguments

    try:
        data = read_json(path)
    except ValueError as exc:  # not UTF-8, not JSON, too big or too deep (OSError: one line)
        raise InvalidInput(option, path, f"a JSON file ({exc})") from None
    if not is_xacro_arguments(data):
        raise InvalidInput(option, path, "a JSON object of xacro arguments NAME: number")
    return data


def _cmd_robustness(args: argparse.Namespace) -> int:
    from .study.robustness import default_variants, run_robustness
    from .study.runner import speed_range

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
                from .exceptions import UnknownParameter

                raise UnknownParameter(name, known, flag)
    if args.variants:
        baseline = [declared[0]] if declared[0].name not in args.variants else []
        chosen = tuple(baseline + [known[n] for n in args.variants])
    if args.exclude:
        if declared[0].name in args.exclude:
            from .exceptions import InvalidInput

            raise InvalidInput("--exclude", declared[0].name, "a variant other than the baseline")
        chosen = tuple(v for v in chosen if v.name not in args.exclude)
    speeds = speed_range(args.speed_min, args.speed_max, args.speed_step)
    result = run_robustness(
        out=args.out,
        variants=chosen,
        speeds=speeds,
        workers=args.workers,
        scheduler=args.scheduler,
        restarts=args.restarts,
        sweeps=not args.no_sweeps,
        probe=args.probe,
        progress=not args.quiet,
        variant_reports=args.variant_reports,
        **_gait_options(args.option),
    )
    print(
        f"{len(result.studies)} variants in {result.out} ({result.computed} points computed now, "
        f"{len(result.skipped)} variants skipped) in {result.wall_time:.1f} s"
    )
    for name, why in result.skipped.items():
        print(f"  skipped {name}: {why}")
    if result.matrix is not None:
        print(result.matrix.paragraph())
    for path in result.report:
        print(f"  report: {path}")
    return 0


def _cmd_convergence(args: argparse.Namespace) -> int:
    from .study.convergence import run_convergence

    result = run_convergence(
        robots=args.robots,
        speeds=args.speeds,
        degrees=args.degrees,
        free=not args.no_free,
        out=args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        **_gait_options(args.option),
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
        print(f"  {robot}: {within} within 1 % of the free-trajectory optimum at every speed")
    for path in result.report:
        print(f"  report: {path}")
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    from .gait.result import Gait

    try:
        from .viz.replay import close_viewer, export_html, replay
    except ImportError as exc:  # pragma: no cover - meshcat is a dependency
        print(f"bipedknee: error: {exc}", file=sys.stderr)
        return 2
    if args.html:  # before the work, not after it
        from ._io import check_output_file
        from .viz.replay import PAGE_BYTES

        check_output_file(args.html, size=PAGE_BYTES)
    gait = Gait.load(args.gait)
    biped = gait.load_robot(**dict(args.robot_arg))  # never a file the gait names
    check = not args.any_robot
    if check:  # before any server starts or any page is written
        gait.check_fit(biped)
    if args.html:
        path = export_html(
            gait, args.html, robot=biped, steps=args.steps, fps=args.fps, rate=args.rate,
            check_robot=False,
        )  # fmt: skip
        print(f"replay written to {path}")
        return 0
    vis = replay(
        gait,
        robot=biped,
        steps=args.steps,
        rate=args.rate,
        fps=args.fps,
        port=args.port,
        open=args.open,
        check_robot=False,
    )
    try:
        print("serving the replay until Ctrl-C", flush=True)
        _serve_until_interrupted()
    except KeyboardInterrupt:  # a Ctrl-C that arrives before the wait has begun
        pass
    finally:
        close_viewer(vis)
    return 0


def _serve_until_interrupted() -> None:
    """Sleep until Ctrl-C (SIGINT) or SIGTERM, so that the caller can stop its server."""
    import signal
    import time

    def stop(signum, frame):
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, stop)
    except ValueError:  # not the main thread: Ctrl-C only
        previous = None
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


# ---------------------------------------------------------------------------- the parser
def _add_xacro_args(p: argparse.ArgumentParser, flag: str = "--arg", over: str = "") -> None:
    p.add_argument(
        flag,
        type=_xacro_item,
        nargs="+",
        action="extend",
        default=[],
        metavar="NAME=VALUE",
        help=f"xacro argument of the robot description{over}, e.g. shin_length=0.52 "
        "(repeatable; the table below lists the built-in robots' arguments)",
    )


def _add_gait_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--option",
        type=_option_item,
        nargs="+",
        action="extend",
        default=[],
        metavar="NAME=VALUE",
        help="gait option, e.g. clearance=0.04 (repeatable; the table below lists them all)",
    )


def _add_executor_options(p: argparse.ArgumentParser) -> None:
    """``--workers`` and ``--scheduler``: where a command's tasks run."""
    p.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: one per core)"
    )
    p.add_argument(
        "--scheduler",
        default=None,
        help="address tcp://HOST:PORT of a Dask scheduler to run on instead of local processes",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``bipedknee`` command."""
    parser = _Parser(
        prog="bipedknee",
        description=textwrap.fill(_DESCRIPTION, 100),
        epilog=_EPILOG,
        formatter_class=_Formatter,
    )
    parser.add_argument(
        "--version", action="version", version=f"%(prog)s {_version()}", help="print the version"
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, summary: str, description: str, epilog: str | None = None):
        return sub.add_parser(
            name,
            help=summary,
            description=textwrap.fill(description, 100),
            epilog=epilog,
            formatter_class=_Formatter,
        )

    p = command(
        "study",
        "both robots over walking speed: table, figures, report",
        "Run (or resume) the knee study: every robot at every speed of the range, each point "
        "warm-started from its neighbour, probes beyond the range for where gaits stop "
        "existing, return sweeps along the speed axis, then the table (table.csv), figures and "
        "report (report.md, report.html) in the output folder. A rerun resumes the folder.",
        _options_epilog(),
    )
    p.add_argument("--robots", nargs="+", default=["revolute", "fourbar"], help="robot names")
    p.add_argument("--speed-min", type=float, default=0.4, help="lowest speed of the range [m/s]")
    p.add_argument("--speed-max", type=float, default=1.4, help="highest speed of the range [m/s]")
    p.add_argument("--speed-step", type=float, default=0.1, help="speed step [m/s]")
    p.add_argument("--out", default="results", help="output folder (resumable)")
    _add_executor_options(p)
    p.add_argument("--restarts", type=int, default=2, help="deterministic restarts per point")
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
    p.add_argument(
        "--no-probe", action="store_true", help="do not probe beyond the range (0.2-2.0 m/s)"
    )
    p.add_argument(
        "--no-sweeps", action="store_true", help="skip the return sweeps along the speed axis"
    )
    _add_gait_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_study)

    from .model.knee_axis import DEFAULT_AXIS_BOX, MASS_RULES
    from .model.knee_geometry import DEFAULT_MASS_LAW
    from .study import axis_design as axis_module
    from .study import design as design_module

    p = command(
        "design",
        "search the admissible four-bar knees (or single-axis knees) for the least energy",
        "Search (or resume) the four-bar knee designs (--knee revolute: where the axis of a "
        "single-axis knee sits, in --box, the rest alike): a reference study of both robots, Sobol "
        "exploration of the pivots in a box around the knee point (inadmissible designs are "
        "rejected before any gait), Nelder-Mead refinement of the best families, every gait "
        "warm-started from the reference gaits and feasible at every objective speed; the "
        "objective is C_W averaged over the speeds relative to the single-axis robot. Writes "
        "table.csv, best_design.json (xacro arguments: study --fourbar-args or --revolute-args), "
        "a full study of "
        "the best design, figures and report (report.md, report.html) into the folder.",
        _options_epilog(),
    )
    p.add_argument("--out", default="design", help="design folder (resumable)")
    p.add_argument(
        "--speeds",
        type=float,
        nargs="+",
        default=list(design_module.DEFAULT_SPEEDS),
        help="objective speeds [m/s]",
    )
    p.add_argument(
        "--knee",
        choices=("fourbar", "revolute"),
        default="fourbar",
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
    p.add_argument("--seed", type=int, default=1, help="seed of the scrambled Sobol sequence")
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
        default="keep",
        help="--knee revolute: keep each segment's mass, centre of mass and inertia, or scale "
        "them with the segment lengths",
    )
    p.add_argument("--box-width", type=float, default=0.08, help="pivot box width (x) [m]")
    p.add_argument("--box-height", type=float, default=0.12, help="pivot box height (z) [m]")
    p.add_argument(
        "--min-bar-angle", type=float, default=20.0, help="least angle between the bars [deg]"
    )
    p.add_argument(
        "--min-dead-point-angle",
        type=float,
        default=20.0,
        help="least angle between bar b and the shin segment (motor dead point) [deg]",
    )
    p.add_argument("--min-link-length", type=float, default=0.01, help="shortest link [m]")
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
        help="the seed's fixed masses (0.25, 0.35, 7.5 kg) whatever the lengths",
    )
    _add_executor_options(p)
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
        help="restarts per point of those studies (default: the study's, 2)",
    )
    p.add_argument(
        "--no-reference-probe", action="store_true", help="no probes beyond their speeds"
    )
    p.add_argument(
        "--no-reference-sweeps", action="store_true", help="no return sweeps in those studies"
    )
    _add_gait_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_design)

    p = command(
        "compare",
        "the best four-bar against the best single axis, and a single axis at its ICR",
        "Compare (or resume) the best four-bar of a design folder (bipedknee design) with the "
        "best single-axis knee of another (bipedknee design --knee revolute) and with a single "
        "axis placed at the best four-bar's centre of rotation at extension (the single-axis "
        "search's mass law): a study of each robot over the speeds with the searches' gait "
        "options, the linkage's gain C_W(four-bar) / C_W(single axis) per speed, the seed's "
        "section V claims best against best, a figure of the four-bar's ICR path beside the "
        "axes, and the verdict in numbers (report.md, report.html) in the output folder.",
    )
    p.add_argument("--fourbar", required=True, metavar="DESIGN_DIR", help="four-bar design folder")
    p.add_argument(
        "--revolute", required=True, metavar="DESIGN_DIR", help="single-axis design folder"
    )
    p.add_argument("--out", default="compare", help="comparison folder (resumable)")
    p.add_argument("--speed-min", type=float, default=0.4, help="lowest speed of the range [m/s]")
    p.add_argument("--speed-max", type=float, default=1.4, help="highest speed of the range [m/s]")
    p.add_argument("--speed-step", type=float, default=0.1, help="speed step [m/s]")
    p.add_argument("--restarts", type=int, default=2, help="deterministic restarts per point")
    p.add_argument(
        "--no-sweeps", action="store_true", help="skip the return sweeps along the speed axis"
    )
    _add_executor_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_compare)

    p = command(
        "robustness",
        "the study under every variant of the open choices: the verdict matrix",
        "Run (or resume) the knee study under each declared variant of the choices the seed "
        "leaves open (friction, clearance and its span, motor template, landing speed, virtual "
        "constraints, search, the knee design's best four-bar), one factor at a time around "
        "the defaults, each into its own study folder (OUT/variants/NAME), then the verdict "
        "matrix (matrix.json) and its report (report.md, report.html): the seed's claims as "
        "rows, the variants as columns. A rerun resumes the folder; --list shows the variants.",
        _options_epilog(),
    )
    p.add_argument("--out", default="robustness", help="output folder (resumable)")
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
        help="leave these variants out, e.g. search_global (64 starts a point: the slowest)",
    )
    p.add_argument("--list", action="store_true", help="list the declared variants and exit")
    p.add_argument(
        "--design",
        default="design",
        help="knee design folder (bipedknee design --out) or JSON file of xacro arguments: its "
        "best four-bar becomes a variant (skipped while the folder has no best_design.json)",
    )
    p.add_argument("--speed-min", type=float, default=0.4, help="lowest speed of the range [m/s]")
    p.add_argument("--speed-max", type=float, default=1.4, help="highest speed of the range [m/s]")
    p.add_argument("--speed-step", type=float, default=0.1, help="speed step [m/s]")
    _add_executor_options(p)
    p.add_argument("--restarts", type=int, default=2, help="deterministic restarts per point")
    p.add_argument("--probe", action="store_true", help="also probe beyond the range (slower)")
    p.add_argument(
        "--no-sweeps", action="store_true", help="skip the return sweeps along the speed axis"
    )
    p.add_argument(
        "--variant-reports",
        action="store_true",
        help="also write each variant's figures and study report (slower)",
    )
    _add_gait_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_robustness)

    p = command(
        "convergence",
        "C_W against the gait family: cubic, Bezier degrees, the free-trajectory limit",
        "Find each robot's energy-optimal gait at each speed in every family: the seed's cubic "
        "(Bezier degree 3), the Bezier degrees above it (each started from the degree below, "
        "elevated exactly) and the free-trajectory gait of direct collocation (IPOPT; the free "
        "extra), then the table, the figure and the report (report.md, report.html): the degree "
        "at which each robot comes within 1 % of its free-trajectory optimum. A rerun resumes "
        "the folder.",
        _options_epilog(),
    )
    from .study import convergence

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
    p.add_argument("--out", default=convergence.DEFAULT_OUT, help="output folder (resumable)")
    _add_executor_options(p)
    _add_gait_options(p)
    p.set_defaults(func=_cmd_convergence)

    p = command(
        "describe",
        "print the properties and dynamics summary of robots",
        "Print each robot's mass, heights, coordinates, loop closures, and its mass matrix and "
        "gravity vector standing straight: a readable summary, or one JSON document (--json).",
        _robot_epilog(),
    )
    p.add_argument(
        "--robot",
        nargs="+",
        default=["revolute", "fourbar"],
        help="robot names or xacro/URDF paths",
    )
    _add_xacro_args(p)
    p.add_argument(
        "--json", action="store_true", help="print one JSON document {bipedknee, robots: [...]}"
    )
    p.set_defaults(func=_cmd_describe)

    p = command(
        "optimize",
        "optimise the energy-optimal cyclic gait at one speed",
        "Find the energy-optimal cyclic gait of a robot at one walking speed (SLSQP on the "
        "seed's virtual constraints), print its summary and optionally write its gait file. "
        "Exit code 3 when no feasible gait exists.",
        _options_epilog() + "\n\n" + _robot_epilog(),
    )
    p.add_argument("--robot", default="revolute", help="revolute, fourbar or a xacro/URDF path")
    p.add_argument("--speed", type=float, default=1.0, help="walking speed [m/s]")
    p.add_argument(
        "--step-length",
        type=float,
        default=None,
        help="fix the step length [m] (default: free, chosen by the optimiser)",
    )
    _add_gait_options(p)
    _add_xacro_args(p)
    p.add_argument("--out", help="write the gait file (JSON, bipedknee-gait/3) here")
    p.set_defaults(func=_cmd_optimize)

    p = command(
        "replay",
        "replay a gait in Meshcat (live, or a self-contained HTML page)",
        "Replay a gait file: live in a Meshcat scene served on 127.0.0.1 until Ctrl-C, or "
        "written as one self-contained HTML page (--html) that replays offline.",
        _robot_epilog("--robot-arg"),
    )
    p.add_argument("gait", help="gait file (JSON, bipedknee-gait/3, /2 or /1)")
    _add_xacro_args(p, "--robot-arg", over=" over the gait's own robot parameters")
    p.add_argument("--steps", type=int, default=6, help="number of steps shown")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed (1 = real time)")
    p.add_argument("--fps", type=float, default=30.0, help="keyframes per second of gait time")
    p.add_argument("--html", help="write a self-contained HTML page here and exit")
    p.add_argument(
        "--port",
        type=int,
        default=None,
        help="HTTP port of the live viewer on 127.0.0.1 (default: the first free one from 7000; "
        "a port in use is an error)",
    )
    p.add_argument("--open", action="store_true", help="open the live viewer in a browser")
    p.add_argument(
        "--any-robot",
        action="store_true",
        help="show the gait even if it does not belong to the robot (by default its recorded "
        "description and its samples are checked against the robot's dynamics)",
    )
    p.set_defaults(func=_cmd_replay)

    p = command(
        "urdf",
        "generate the URDF of a robot from its xacro description",
        "Render a robot's xacro description with its arguments into a URDF file (or stdout).",
        _robot_epilog(),
    )
    p.add_argument("--robot", default="fourbar", help="revolute, fourbar or a xacro path")
    _add_xacro_args(p)
    p.add_argument("--out", help="output file (default: stdout)")
    p.set_defaults(func=_cmd_urdf)
    return parser


#: Exit codes of a command ended by a signal: 128 + the signal number, as a shell reports it.
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``bipedknee`` command.

    Errors are one line on stderr with exit code 2. Ctrl-C (SIGINT) and SIGTERM end the command
    cleanly (worker processes and Meshcat servers are stopped) with one line and exit codes 130
    and 143; a study resumes where it stopped when the same command is run again.
    """
    import signal
    import threading

    from ._lifetime import Terminated, raise_for_signal

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version (0) and usage errors (2, one line on stderr)
        return exc.code if isinstance(exc.code, int) else 2
    resumable = ("study", "robustness", "design", "compare", "convergence")
    resume = "; rerun the same command to resume" if args.command in resumable else ""
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for signum in (signal.SIGINT, signal.SIGTERM):
            if signal.getsignal(signum) is not signal.SIG_IGN:  # keep a shell's "ignore"
                previous[signum] = signal.signal(signum, raise_for_signal)
    try:
        return int(args.func(args) or 0)
    except (BipedKneeError, OSError, ImportError) as exc:
        # one line: a file that cannot be read or written, a missing optional dependency (its
        # message names the extra to install), or bipedknee's own errors with their data
        message = " ".join(str(exc).split())
        print(f"bipedknee: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"bipedknee: interrupted{resume}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Terminated:
        print(f"bipedknee: terminated{resume}", file=sys.stderr)
        return EXIT_TERMINATED
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
