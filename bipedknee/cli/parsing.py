"""The command line's parser plumbing: the parser and its help format, ``NAME=VALUE`` items, the
options several commands share, and the library's defaults read from its own signatures.

A default the command line shows is never a copy: :func:`library_default` reads it from the
function the command calls (``run_study``'s ``restarts``, ``speed_range``'s ``start``...), and
the other defaults are the library's constants and dataclasses, imported where the option is
declared.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import json
import math
import re
import types as types_module
import typing
from collections.abc import Callable, Sequence
from typing import Any

#: Width of the help text [characters].
HELP_WIDTH = 100


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (no usage block), exit code 2."""

    def error(self, message: str) -> typing.NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


class Formatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the epilog's table as written and appends each option's default to its help.

    A default that means "not given" (None, False, an empty list) is left out: the help text says
    what happens then.
    """

    def __init__(self, prog: str) -> None:
        super().__init__(prog, max_help_position=30, width=HELP_WIDTH)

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


def library_default(function: Callable[..., Any], parameter: str) -> Any:
    """The default of a library function's parameter, as the function itself declares it.

    Raises:
        KeyError: The function has no such parameter, or it has no default.
    """
    default = inspect.signature(function).parameters[parameter].default
    if default is inspect.Parameter.empty:
        raise KeyError(f"{function.__qualname__}({parameter}) has no default")
    return default


def version() -> str:
    from .._version import __version__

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


def xacro_item(item: str) -> tuple[str, str]:
    """A ``--arg`` item: a xacro argument ``NAME=VALUE`` (the value stays literal text)."""
    return _split_item(item, "robot argument", "shin_length=0.52")


def option_fields() -> dict[str, dataclasses.Field]:
    """The fields of :class:`~bipedknee.gait.options.GaitOptions`, by name."""
    from ..gait.options import GaitOptions

    return {f.name: f for f in dataclasses.fields(GaitOptions)}


def _option_types() -> dict[str, Any]:
    from ..gait.options import GaitOptions

    return typing.get_type_hints(GaitOptions)


def option_item(item: str) -> tuple[str, Any]:
    """A ``--option`` item ``NAME=VALUE`` with its value converted to the field's type.

    A field that is itself a dataclass (``motor``) takes a JSON object of its fields, or one of
    them as ``motor.stall_torque=200``.
    """
    from ..exceptions import UnknownParameter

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


def gait_options(items: Sequence[tuple[str, Any]]) -> dict[str, Any]:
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
    default = option_fields()[head].default
    return format_default(getattr(default, sub) if sub else default)


def format_default(value: Any) -> str:
    """A gait option's default as ``--option`` takes it (``none``, a JSON object, a number)."""
    if dataclasses.is_dataclass(value):
        return json.dumps(dataclasses.asdict(value), separators=(",", ":"))
    if value is None:
        return "none"
    return str(value)


def read_arguments(path: str, option: str = "--fourbar-args") -> dict[str, Any]:
    """Xacro arguments from a JSON file (an object NAME: VALUE, e.g. a design folder's
    ``best_design.json``): data, read and never executed.

    Raises:
        InvalidInput: The file is not JSON, or not an object of numbers.
    """
    from .._io import read_json
    from ..exceptions import InvalidInput
    from ..study.design import is_xacro_arguments

    try:
        data = read_json(path)
    except ValueError as exc:  # not UTF-8, not JSON, too big or too deep (OSError: one line)
        raise InvalidInput(option, path, f"a JSON file ({exc})") from None
    if not is_xacro_arguments(data):
        raise InvalidInput(option, path, "a JSON object of xacro arguments NAME: number")
    return data


# ---------------------------------------------------------------------------- shared options
def add_xacro_args(p: argparse.ArgumentParser, flag: str = "--arg", over: str = "") -> None:
    """``--arg NAME=VALUE``: xacro arguments of the robot description."""
    p.add_argument(
        flag,
        type=xacro_item,
        nargs="+",
        action="extend",
        default=[],
        metavar="NAME=VALUE",
        help=f"xacro argument of the robot description{over}, e.g. shin_length=0.52 "
        "(repeatable; the table below lists the built-in robots' arguments)",
    )


def add_gait_options(p: argparse.ArgumentParser) -> None:
    """``--option NAME=VALUE``: gait options (:class:`~bipedknee.gait.options.GaitOptions`)."""
    p.add_argument(
        "--option",
        type=option_item,
        nargs="+",
        action="extend",
        default=[],
        metavar="NAME=VALUE",
        help="gait option, e.g. clearance=0.04 (repeatable; the table below lists them all)",
    )


def add_executor_options(p: argparse.ArgumentParser) -> None:
    """``--workers`` and ``--scheduler``: where a command's tasks run."""
    p.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: one per core)"
    )
    p.add_argument(
        "--scheduler",
        default=None,
        help="address tcp://HOST:PORT of a Dask scheduler to run on instead of local processes",
    )


def executor_arguments(args: argparse.Namespace) -> dict[str, Any]:
    """The keywords ``workers`` and ``scheduler`` of :func:`add_executor_options`' options."""
    return {"workers": args.workers, "scheduler": args.scheduler}


def add_out(p: argparse.ArgumentParser, function: Callable[..., Any], what: str) -> None:
    """``--out``: the folder a command writes and a rerun resumes, with ``function``'s default."""
    p.add_argument("--out", default=library_default(function, "out"), help=f"{what} (resumable)")


def add_restarts(p: argparse.ArgumentParser, function: Callable[..., Any]) -> None:
    """``--restarts``: the restarts per point of a study, with ``function``'s default."""
    p.add_argument(
        "--restarts",
        type=int,
        default=library_default(function, "restarts"),
        help="deterministic restarts per point",
    )


def add_no_sweeps(p: argparse.ArgumentParser) -> None:
    """``--no-sweeps``: a study without its return sweeps (``sweeps=False``)."""
    p.add_argument(
        "--no-sweeps", action="store_true", help="skip the return sweeps along the speed axis"
    )


def add_quiet(p: argparse.ArgumentParser) -> None:
    """``--quiet``: no progress bar (``progress=False``)."""
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def print_reports(result: Any) -> None:
    """One line per report file of a command's result (its ``report`` paths)."""
    for path in result.report:
        print(f"  report: {path}")


def add_speed_range(p: argparse.ArgumentParser) -> None:
    """``--speed-min``, ``--speed-max``, ``--speed-step``: the study's speed range, with the
    defaults of :func:`~bipedknee.study.runner.speed_range`."""
    from ..study.runner import speed_range

    p.add_argument(
        "--speed-min",
        type=float,
        default=library_default(speed_range, "start"),
        help="lowest speed of the range [m/s]",
    )
    p.add_argument(
        "--speed-max",
        type=float,
        default=library_default(speed_range, "stop"),
        help="highest speed of the range [m/s]",
    )
    p.add_argument(
        "--speed-step",
        type=float,
        default=library_default(speed_range, "step"),
        help="speed step [m/s]",
    )


def speeds_of(args: argparse.Namespace) -> tuple[float, ...]:
    """The speeds of :func:`add_speed_range`'s options
    (:func:`~bipedknee.study.runner.speed_range`)."""
    from ..study.runner import speed_range

    return speed_range(args.speed_min, args.speed_max, args.speed_step)


# ---------------------------------------------------------------------------- commands
@dataclasses.dataclass(frozen=True)
class Command:
    """One subcommand of ``bipedknee``: its help, its options and what it runs.

    Attributes:
        name: The subcommand's name.
        summary: One line for ``bipedknee --help``.
        description: The paragraph of ``bipedknee NAME --help`` (wrapped to the help width),
            or a function that builds it from the library's constants.
        add_arguments: Declares the subcommand's options on its parser.
        run: Runs the subcommand on the parsed arguments; returns the exit code.
        epilog: Builds the text after the options (the help tables), or ``None``.
        resumable: Whether a rerun of the same command resumes its output folder (said when
            the command is interrupted).
    """

    name: str
    summary: str
    description: str | Callable[[], str]
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    epilog: Callable[[], str] | None = None
    resumable: bool = False
