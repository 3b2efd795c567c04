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


def _cmd_study(args: argparse.Namespace) -> int:
    from .study import run_study, speed_range

    speeds = speed_range(args.speed_min, args.speed_max, args.speed_step)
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
        **_parse_options(args.option),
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


def _cmd_replay(args: argparse.Namespace) -> int:
    from .gait import Gait
    from .model import load_biped

    try:
        from .replay import close_viewer, export_html, replay
    except ImportError as exc:  # pragma: no cover - meshcat is a dependency
        print(f"bipedknee: error: {exc}", file=sys.stderr)
        return 2
    gait = Gait.load(args.gait)
    arguments = {**gait.robot_parameters, **_parse_xacro_args(args.robot_arg)}
    biped = load_biped(gait.robot, **arguments)
    if args.html:
        path = export_html(
            gait, args.html, robot=biped, steps=args.steps, fps=args.fps, rate=args.rate
        )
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

    p = sub.add_parser("study", help="both robots over walking speed: table, figures, report")
    p.add_argument("--robots", nargs="+", default=["revolute", "fourbar"])
    p.add_argument("--speed-min", type=float, default=0.4, help="[m/s]")
    p.add_argument("--speed-max", type=float, default=1.4, help="[m/s]")
    p.add_argument("--speed-step", type=float, default=0.1, help="[m/s]")
    p.add_argument("--out", default="results", help="output folder (resumable)")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: all)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address tcp://HOST:PORT")
    p.add_argument("--restarts", type=int, default=2, help="deterministic restarts per point")
    p.add_argument("--no-probe", action="store_true", help="skip probing beyond the range")
    p.add_argument(
        "--no-sweeps", action="store_true", help="skip the return sweeps along the speed axis"
    )
    p.add_argument("--option", nargs="*", help="gait options name=value (see GaitOptions)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_study)

    p = sub.add_parser("urdf", help="generate the URDF of a robot from its xacro description")
    p.add_argument("--robot", default="fourbar")
    p.add_argument("--arg", nargs="*", help="xacro arguments name=value")
    p.add_argument("--out", help="output file (stdout by default)")
    p.set_defaults(func=_cmd_urdf)

    p = sub.add_parser(
        "replay", help="replay a gait in Meshcat (live, or a self-contained HTML page)"
    )
    p.add_argument("gait", help="gait file (JSON, bipedknee-gait/1)")
    p.add_argument(
        "--robot-arg",
        nargs="+",
        action="extend",
        default=[],
        help="xacro arguments name=value over the gait's robot parameters",
    )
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
    p.set_defaults(func=_cmd_replay)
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
