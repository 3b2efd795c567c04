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


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``bipedknee`` command."""
    parser = argparse.ArgumentParser(prog="bipedknee", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("describe", help="print the properties and dynamics summary of robots")
    p.add_argument("--robot", nargs="+", default=["revolute", "fourbar"])
    p.add_argument("--arg", nargs="*", help="xacro arguments name=value")
    p.set_defaults(func=_cmd_describe)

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
