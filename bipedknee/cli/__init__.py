"""The ``bipedknee`` command line (argparse).

Every subcommand documents its options and their defaults in ``--help``; the defaults are the
library's own (its constants, dataclasses and function signatures, never a copy), and the gait
options that ``--option NAME=VALUE`` accepts are listed, with their defaults and units, from
:class:`~bipedknee.gait.options.GaitOptions` itself. Errors are one line on stderr with exit code 2
(argparse's usage errors included); ``optimize`` exits with 3 when no gait exists.

The package:

* :mod:`.parsing`: the parser, its help format, ``NAME=VALUE`` items, the shared options and
  :class:`~.parsing.Command`, one subcommand;
* :mod:`.tables`: the help tables of the gait options and of the robots' xacro arguments;
* :mod:`.study_commands`: ``study``, ``robustness``, ``convergence``;
* :mod:`.design_commands`: ``design``, ``compare``;
* :mod:`.robot_commands`: ``describe``, ``optimize``, ``replay``, ``urdf``.

Adding a subcommand is one :class:`~.parsing.Command` (its options, the function that runs it)
in a command module and one line in :data:`COMMANDS`.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Sequence

from ..exceptions import BipedKneeError
from . import design_commands, robot_commands, study_commands
from .parsing import HELP_WIDTH, Command, Formatter, Parser, library_default, version

#: The subcommands, in the order ``bipedknee --help`` lists them.
COMMANDS: tuple[Command, ...] = (
    study_commands.STUDY,
    design_commands.DESIGN,
    design_commands.COMPARE,
    design_commands.ALLOWANCE,
    study_commands.ROBUSTNESS,
    study_commands.CONVERGENCE,
    robot_commands.DESCRIBE,
    robot_commands.OPTIMIZE,
    robot_commands.REPLAY,
    robot_commands.URDF,
)

#: Exit codes of a command ended by a signal: 128 + the signal number, as a shell reports it.
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143

_DESCRIPTION = (
    "Knee designs of planar walking robots: single-axis (revolute) against four-bar knees, "
    "energy-optimal cyclic gaits and their comparison over walking speed."
)


def _epilog() -> str:
    """The examples of ``bipedknee --help``, with the folders and speeds the commands default to."""
    from ..study.design import design_knee
    from ..study.robustness import run_robustness
    from ..study.runner import run_study, speed_range

    low, high = library_default(speed_range, "start"), library_default(speed_range, "stop")
    study = f"# both robots, {low:g}-{high:g} m/s, into {library_default(run_study, 'out')}/"
    robustness = f"# the study under every variant: {library_default(run_robustness, 'out')}/"
    design = f"# the best four-bar knee, into {library_default(design_knee, 'out')}/"
    return f"""\
examples:
  bipedknee study                                      {study}
  bipedknee robustness                                 {robustness}
  bipedknee design                                     {design}
  bipedknee describe --json                            # both robots' properties as JSON
  bipedknee optimize --robot fourbar --speed 1.0 --out gait.json
  bipedknee replay gait.json --html walk.html          # or without --html: live, until Ctrl-C
  bipedknee urdf --robot fourbar --arg beta_c=2.9 --out my.urdf

'bipedknee COMMAND --help' describes a command and its defaults."""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``bipedknee`` command."""
    parser = Parser(
        prog="bipedknee",
        description=textwrap.fill(_DESCRIPTION, HELP_WIDTH),
        epilog=_epilog(),
        formatter_class=Formatter,
    )
    parser.add_argument(
        "--version", action="version", version=f"%(prog)s {version()}", help="print the version"
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:
        description = command.description
        p = sub.add_parser(
            command.name,
            help=command.summary,
            description=textwrap.fill(
                description if isinstance(description, str) else description(), HELP_WIDTH
            ),
            epilog=command.epilog() if command.epilog is not None else None,
            formatter_class=Formatter,
        )
        command.add_arguments(p)
        p.set_defaults(func=command.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``bipedknee`` command.

    Errors are one line on stderr with exit code 2. Ctrl-C (SIGINT) and SIGTERM end the command
    cleanly (worker processes and Meshcat servers are stopped) with one line and exit codes 130
    and 143; a study resumes where it stopped when the same command is run again.
    """
    import signal
    import threading

    from .._lifetime import Terminated, raise_for_signal

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version (0) and usage errors (2, one line on stderr)
        return exc.code if isinstance(exc.code, int) else 2
    resumable = {c.name for c in COMMANDS if c.resumable}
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
