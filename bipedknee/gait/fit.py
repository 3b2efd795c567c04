"""A gait on the robot it belongs to: its recorded description, and the oracle's dynamics.

:func:`check_fit` is what :func:`~bipedknee.viz.replay.replay`,
:func:`~bipedknee.viz.replay.export_html`, :func:`~bipedknee.gait.simulate.simulate`,
:meth:`Gait.load(path, robot=...) <bipedknee.gait.result.Gait.load>` and a study's resume run
before they use a gait on a robot. Two checks, the cheap one first:

* **description**: the gait's recorded robot (a built-in name with its xacro arguments, or URDF
  text) is this robot (the same name and arguments, defaults filled in; or the same URDF
  elements and values, whatever their layout);
* **dynamics**: the oracle (:func:`bipedknee.gait.reference.check_gait`, the one that
  :meth:`Gait.check <bipedknee.gait.result.Gait.check>` runs) recomputes the step on this robot
  from the gait's parameters, and the samples (times, configurations, rates, accelerations,
  torques, actuated rates, ground reaction) must be its samples within :data:`FIT_TOLERANCE`:
  they satisfy this robot's equations of motion.

A mismatch is a :class:`~bipedknee.exceptions.RobotMismatch` that names the check; every caller
takes ``check_robot=False`` (command line ``--any-robot``) to show a gait on another robot on
purpose. Whether the gait is feasible and its stored margins true is :meth:`Gait.check
<bipedknee.gait.result.Gait.check>`'s question, not this one's.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import as_positive
from ..exceptions import BipedKneeError, InvalidInput, RobotMismatch

if TYPE_CHECKING:  # pragma: no cover
    from ..model.biped import Biped
    from .reference import GaitCheck
    from .result import Gait

#: Largest normalised difference between a gait's samples and the oracle's on the robot [1]:
#: the default tolerance of :meth:`Gait.check <bipedknee.gait.result.Gait.check>`. A gait file
#: keeps every digit, so on its own robot the samples agree to 1e-12 (1e-10 between processors);
#: on the other built-in robot they differ by more than 0.5, on the same robot with a thigh 1 %
#: heavier by 5e-3 to 7e-3 (measured at 1.0 m/s, both robots).
FIT_TOLERANCE = 1e-6


def check_fit(
    gait: Gait, biped: Biped, tolerance: float = FIT_TOLERANCE, description: bool = True
) -> GaitCheck:
    """Check that a gait belongs to a robot: its recorded description, then its dynamics.

    Args:
        gait: The gait.
        biped: The robot it is to be shown or simulated on.
        tolerance: Largest normalised difference between the samples and the oracle's [1].
        description: Also compare the gait's recorded robot with ``biped`` (False when the
            record was just taken from ``biped``, as ``Gait.load(path, robot=biped)`` does).

    Returns:
        The oracle's :class:`~bipedknee.gait.reference.GaitCheck` (its ``ok`` also asks for
        feasibility and the stored margins, which this check does not).

    Raises:
        InvalidInput: ``biped`` is not a Biped, or ``tolerance`` is not positive.
        RobotMismatch: The description or the dynamics check failed (``check`` says which).
    """
    from ..model.biped import Biped

    if not isinstance(biped, Biped):
        raise InvalidInput("robot", biped, "a Biped (see bipedknee.load_biped)")
    tolerance = as_positive(tolerance, "tolerance")
    label = str(gait.robot)
    if description:
        reason = description_mismatch(gait.robot, gait.robot_parameters, gait.robot_urdf, biped)
        if reason:
            raise RobotMismatch("description", reason, biped.name, label)
    try:
        check = gait.check(biped, tolerance)  # the oracle; a free gait's own check
    except (BipedKneeError, KeyError, np.linalg.LinAlgError) as exc:
        # the step cannot be built on this robot (the legs do not reach, a parameter it does
        # not have, a singular configuration)
        raise RobotMismatch(
            "dynamics",
            f"the oracle cannot evaluate its step on this robot ({type(exc).__name__}: {exc})",
            biped.name,
            label,
        ) from exc
    if not check.sample_disagreement <= tolerance:
        raise RobotMismatch(
            "dynamics",
            f"its samples ({check.worst_samples}) differ from this robot's equations of motion "
            f"(the oracle's step) by {check.sample_disagreement:.3g} of their largest value, "
            f"more than {tolerance:g}",
            biped.name,
            label,
            check.sample_disagreement,
        )
    return check


def description_mismatch(robot: Any, parameters: Any, urdf: Any, biped: Biped) -> str:
    """What differs between a gait's robot record and a robot, or ``""`` when nothing does.

    Args:
        robot: The recorded robot name (a built-in name, or a label when ``urdf`` is text).
        parameters: The recorded xacro arguments.
        urdf: The recorded URDF text, or None for a built-in robot.
        biped: The robot.

    Returns:
        One sentence naming the first difference, or ``""``.
    """
    from ..model.description import ROBOT_FILES, load_description
    from .result import robot_record

    name, own_parameters, own_urdf = robot_record(biped)
    if urdf is None:
        if not isinstance(robot, str) or robot not in ROBOT_FILES:
            return f"the gait records robot {robot!r}, which is not a built-in robot, and no URDF"
        if not isinstance(parameters, Mapping):
            return f"its robot_parameters are {parameters!r}, not a mapping of xacro arguments"
        if own_urdf is None:
            if robot != name:
                return f"the gait records robot {robot!r}, this robot is {name!r}"
            ours, theirs = _arguments(name, own_parameters), _arguments(robot, parameters)
            for key in sorted(ours.keys() | theirs.keys()):
                if ours.get(key) != theirs.get(key):
                    return (
                        f"xacro argument {key} is {theirs.get(key)!r} in the gait, "
                        f"{ours.get(key)!r} on this robot"
                    )
            return ""
        try:
            urdf = load_description(robot, **parameters).urdf
        except BipedKneeError as exc:
            return f"the gait's robot record cannot be rebuilt ({exc})"
    if not isinstance(urdf, str):
        return f"its robot_urdf is {type(urdf).__name__}, not URDF text"
    return _urdf_difference(urdf, biped.description.urdf)


def _arguments(name: str, parameters: Mapping[str, Any]) -> dict[str, Any]:
    """A built-in robot's xacro arguments, defaults filled in, finite numbers read as numbers."""
    from ..model.description import (
        ROBOT_FILES,
        _format_argument,
        _number_or_none,
        robots_directory,
        xacro_arguments,
    )

    merged = xacro_arguments(robots_directory() / ROBOT_FILES[name])
    merged.update({str(k): _format_argument(v) for k, v in parameters.items()})
    out = {}
    for key, text in merged.items():
        number = _number_or_none(text)  # "nan" (an unset pivot) stays text: nan != nan
        out[key] = float(number) if number is not None and np.isfinite(number) else text
    return out


def _urdf_difference(recorded: str, own: str) -> str:
    """The first element or value in which two URDF texts differ, or ``""``."""
    from ..exceptions import DescriptionError
    from ..model.urdf_check import parse_urdf

    try:
        theirs = _elements(parse_urdf(recorded))
    except DescriptionError as exc:
        return f"its recorded URDF cannot be read ({exc.reason})"
    ours = _elements(parse_urdf(own))
    for key in [*theirs, *(k for k in ours if k not in theirs)]:
        where = f"<{key[0]} name={key[1]!r}>" if key[1] else f"<{key[0]}>"
        if key not in ours:
            return f"its recorded URDF has {where}, this robot's has not"
        if key not in theirs:
            return f"this robot's URDF has {where}, the gait's has not"
        for a, b in zip(theirs[key], ours[key]):
            if a != b:
                return (
                    f"its recorded URDF differs in {where} at <{a[0]}>: {dict(a[1])} in the "
                    f"gait, {dict(b[1])} on this robot"
                )
        if len(theirs[key]) != len(ours[key]):
            return f"its recorded URDF has another number of elements in {where}"
    return ""


def _elements(root) -> dict[tuple[str, str], list[tuple[str, tuple]]]:
    """The top-level elements of a URDF by (tag, name), each as its flattened elements (path,
    attributes), numbers compared as numbers (so the layout and number formatting do not
    count)."""
    out: dict[tuple[str, str], list[tuple[str, tuple]]] = {}
    for child in root:
        if not isinstance(child.tag, str):  # comments and processing instructions
            continue
        out.setdefault((child.tag, child.get("name", "")), []).extend(_flatten(child, ""))
    return out


def _flatten(element, prefix: str):
    path = f"{prefix}{element.tag}"
    yield path, tuple(sorted((k, _value(v)) for k, v in element.attrib.items()))
    for sub in element:
        if isinstance(sub.tag, str):
            yield from _flatten(sub, path + "/")


def _value(text: str) -> Any:
    """An attribute as numbers when it is numbers, else as text."""
    parts = text.split()
    try:
        return tuple(float(p) for p in parts) if parts else text
    except ValueError:
        return text
