"""The ``bipedknee`` command line."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from .exceptions import BipedKneeError


def _parse_xacro_args(items: Sequence[str]) -> dict[str, str]:
    out = {}
    for item in items or ():
        if "=" not in item:
            raise SystemExit(f"bipedknee: robot argument {item!r} must look like name=value")
        key, value = item.split("=", 1)
        out[key] = value
    return out


def _cmd_describe(args: argparse.Namespace) -> int:
    import numpy as np

    from .model import describe, load_biped

    for robot in args.robot:
        biped = load_biped(robot, **_parse_xacro_args(args.arg))
        summary = dict(describe(biped))
        st = biped.state(np.zeros(5))
        summary["mass_matrix_at_standing"] = np.round(st.mass_matrix, 4).tolist()
        summary["gravity_at_standing"] = np.round(st.gravity, 6).tolist()
        print(json.dumps(summary, indent=2))
    return 0


def _cmd_urdf(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .description import atomic_write_text, generate_urdf

    text = generate_urdf(args.robot, **_parse_xacro_args(args.arg))
    if args.out:
        atomic_write_text(Path(args.out), text)
    else:
        sys.stdout.write(text)
    return 0


def _parse_options(items: Sequence[str]) -> dict:
    """Gait options from ``name=value`` items (values parsed as JSON when possible)."""
    out = {}
    for item in items or ():
        if "=" not in item:
            raise SystemExit(f"bipedknee: option {item!r} must look like name=value")
        key, value = item.split("=", 1)
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def _cmd_optimize(args: argparse.Namespace) -> int:
    from .exceptions import GaitNotFound
    from .model import load_biped
    from .solve import optimize_gait

    biped = load_biped(args.robot, **_parse_xacro_args(args.arg))
    options = _parse_options(args.option)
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
        path = gait.save(args.out)
        print(f"gait written to {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``bipedknee`` command."""
    parser = argparse.ArgumentParser(prog="bipedknee", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("describe", help="print the properties and dynamics summary of robots")
    p.add_argument("--robot", nargs="+", default=["revolute", "fourbar"])
    p.add_argument("--arg", nargs="*", help="xacro arguments name=value")
    p.set_defaults(func=_cmd_describe)

    p = sub.add_parser("optimize", help="optimise the energy-optimal cyclic gait at one speed")
    p.add_argument("--robot", default="revolute", help="revolute, fourbar or a xacro/URDF path")
    p.add_argument("--speed", type=float, default=1.0, help="walking speed [m/s]")
    p.add_argument("--step-length", type=float, default=None, help="fix the step length [m]")
    p.add_argument("--option", nargs="*", help="gait options name=value (see GaitOptions)")
    p.add_argument("--arg", nargs="*", help="xacro arguments name=value")
    p.add_argument("--out", help="write the gait file (JSON) here")
    p.set_defaults(func=_cmd_optimize)

    p = sub.add_parser("urdf", help="generate the URDF of a robot from its xacro description")
    p.add_argument("--robot", default="fourbar")
    p.add_argument("--arg", nargs="*", help="xacro arguments name=value")
    p.add_argument("--out", help="output file (stdout by default)")
    p.set_defaults(func=_cmd_urdf)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``bipedknee`` command."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except BipedKneeError as exc:
        print(f"bipedknee: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
