"""The commands of one robot or one gait: ``describe``, ``optimize``, ``replay`` and ``urdf``.

Each command is a :class:`~bipedknee.cli.parsing.Command`: its options (defaults read from the
library where it has one) and the function that runs it.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from .parsing import (
    Command,
    add_gait_options,
    add_xacro_args,
    gait_options,
    library_default,
    version,
)
from .tables import options_epilog, robot_epilog

#: The robot ``optimize`` optimises by default: the seed's single-axis knee, the reference every
#: four-bar is compared with.
OPTIMIZE_ROBOT = "revolute"

#: The speed ``optimize`` optimises at by default [m/s]: inside the study's range, where both
#: robots walk, and the speed of the seed's figures of one gait.
OPTIMIZE_SPEED = 1.0

#: The robot ``urdf`` renders by default: the four-bar, whose description (the loop closures of
#: the knees) is the one worth reading.
URDF_ROBOT = "fourbar"


# ---------------------------------------------------------------------------- describe
def _describe_arguments(p: argparse.ArgumentParser) -> None:
    from ..study.runner import run_study

    p.add_argument(
        "--robot",
        nargs="+",
        default=list(library_default(run_study, "robots")),
        help="robot names or xacro/URDF paths",
    )
    add_xacro_args(p)
    p.add_argument(
        "--json", action="store_true", help="print one JSON document {bipedknee, robots: [...]}"
    )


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


def _run_describe(args: argparse.Namespace) -> int:
    import numpy as np

    from ..model.biped import describe, load_biped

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
        print(json.dumps({"bipedknee": version(), "robots": summaries}, indent=2))
    else:
        print("\n\n".join(_describe_text(s) for s in summaries))
    return 0


DESCRIBE = Command(
    "describe",
    "print the properties and dynamics summary of robots",
    "Print each robot's mass, heights, coordinates, loop closures, and its mass matrix and "
    "gravity vector standing straight: a readable summary, or one JSON document (--json).",
    _describe_arguments,
    _run_describe,
    robot_epilog,
)


# ---------------------------------------------------------------------------- optimize
def _optimize_arguments(p: argparse.ArgumentParser) -> None:
    from ..gait.gait_file import GAIT_FORMAT

    p.add_argument("--robot", default=OPTIMIZE_ROBOT, help="revolute, fourbar or a xacro/URDF path")
    p.add_argument("--speed", type=float, default=OPTIMIZE_SPEED, help="walking speed [m/s]")
    p.add_argument(
        "--step-length",
        type=float,
        default=None,
        help="fix the step length [m] (default: free, chosen by the optimiser)",
    )
    add_gait_options(p)
    add_xacro_args(p)
    p.add_argument("--out", help=f"write the gait file (JSON, {GAIT_FORMAT}) here")


def _run_optimize(args: argparse.Namespace) -> int:
    from .._io import check_output_file, write_or_rescue
    from ..exceptions import GaitNotFound
    from ..gait.solve import optimize_gait
    from ..model.biped import load_biped

    if args.out:  # before the work, not after it
        check_output_file(args.out)
    biped = load_biped(args.robot, **dict(args.arg))
    options = gait_options(args.option)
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


def _optimize_epilog() -> str:
    return options_epilog() + "\n\n" + robot_epilog()


OPTIMIZE = Command(
    "optimize",
    "optimise the energy-optimal cyclic gait at one speed",
    "Find the energy-optimal cyclic gait of a robot at one walking speed (SLSQP on the "
    "seed's virtual constraints), print its summary and optionally write its gait file. "
    "Exit code 3 when no feasible gait exists.",
    _optimize_arguments,
    _run_optimize,
    _optimize_epilog,
)


# ---------------------------------------------------------------------------- replay
def _replay_arguments(p: argparse.ArgumentParser) -> None:
    from ..gait.gait_file import GAIT_FORMATS_READ
    from ..viz.meshcat_server import FIRST_PORT
    from ..viz.playback import DEFAULT_FPS, DEFAULT_RATE, DEFAULT_STEPS

    newest, *older = sorted(GAIT_FORMATS_READ, reverse=True)
    versions = " or ".join("/" + f.rpartition("/")[2] for f in older)
    p.add_argument("gait", help=f"gait file (JSON, {newest}, {versions})")
    add_xacro_args(p, "--robot-arg", over=" over the gait's own robot parameters")
    p.add_argument("--steps", type=int, default=DEFAULT_STEPS, help="number of steps shown")
    p.add_argument(
        "--rate", type=float, default=DEFAULT_RATE, help="playback speed (1 = real time)"
    )
    p.add_argument(
        "--fps", type=float, default=DEFAULT_FPS, help="keyframes per second of gait time"
    )
    p.add_argument("--html", help="write a self-contained HTML page here and exit")
    p.add_argument(
        "--port",
        type=int,
        default=None,
        help="HTTP port of the live viewer on 127.0.0.1 (default: the first free one from "
        f"{FIRST_PORT}; a port in use is an error)",
    )
    p.add_argument("--open", action="store_true", help="open the live viewer in a browser")
    p.add_argument(
        "--any-robot",
        action="store_true",
        help="show the gait even if it does not belong to the robot (by default its recorded "
        "description and its samples are checked against the robot's dynamics)",
    )


def _run_replay(args: argparse.Namespace) -> int:
    from ..gait.result import Gait

    try:
        from ..viz.replay import close_viewer, export_html, replay
    except ImportError as exc:  # pragma: no cover - meshcat is a dependency
        print(f"bipedknee: error: {exc}", file=sys.stderr)
        return 2
    if args.html:  # before the work, not after it
        from .._io import check_output_file
        from ..viz.replay import PAGE_BYTES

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


def _replay_epilog() -> str:
    return robot_epilog("--robot-arg")


REPLAY = Command(
    "replay",
    "replay a gait in Meshcat (live, or a self-contained HTML page)",
    "Replay a gait file: live in a Meshcat scene served on 127.0.0.1 until Ctrl-C, or "
    "written as one self-contained HTML page (--html) that replays offline.",
    _replay_arguments,
    _run_replay,
    _replay_epilog,
)


# ---------------------------------------------------------------------------- urdf
def _urdf_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", default=URDF_ROBOT, help="revolute, fourbar or a xacro path")
    add_xacro_args(p)
    p.add_argument("--out", help="output file (default: stdout)")


def _run_urdf(args: argparse.Namespace) -> int:
    from .._io import atomic_write_text, check_output_file, write_or_rescue
    from ..model.biped import Biped
    from ..model.description import generate_urdf

    if args.out:
        check_output_file(args.out)
    text = generate_urdf(args.robot, **dict(args.arg))
    Biped.from_urdf(text)  # a URDF bipedknee cannot use (a loop that does not close): error
    if args.out:
        write_or_rescue(args.out, lambda path: atomic_write_text(path, text), "URDF")
    else:
        sys.stdout.write(text)
    return 0


URDF = Command(
    "urdf",
    "generate the URDF of a robot from its xacro description",
    "Render a robot's xacro description with its arguments into a URDF file (or stdout).",
    _urdf_arguments,
    _run_urdf,
    robot_epilog,
)
