"""Exception hierarchy of bipedknee.

Every exception carries the data that explains it as attributes, so that calling code (and tests)
can react to the values rather than parse messages.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


class BipedKneeError(Exception):
    """Base class of every error raised by bipedknee."""


class RobotNotFound(BipedKneeError, KeyError):
    """A robot name that bipedknee does not know.

    Attributes:
        name: The requested name.
        valid: The names that exist.
    """

    def __init__(self, name: str, valid: Sequence[str]):
        self.name = name
        self.valid = tuple(valid)
        super().__init__(f"unknown robot {name!r}; valid robots are {', '.join(self.valid)}")

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class UnknownParameter(BipedKneeError, KeyError):
    """A robot parameter (xacro argument) or option that does not exist.

    Attributes:
        name: The offending parameter name.
        valid: The parameter names that exist.
        context: What the parameter was given to (a robot, a function).
    """

    def __init__(self, name: str, valid: Sequence[str], context: str = ""):
        self.name = name
        self.valid = tuple(sorted(valid))
        self.context = context
        where = f" of {context}" if context else ""
        super().__init__(
            f"unknown parameter {name!r}{where}; valid parameters are {', '.join(self.valid)}"
        )

    def __str__(self) -> str:
        return str(self.args[0])


class FrameNotFound(BipedKneeError, KeyError):
    """A frame, link or joint name that the model does not contain.

    Attributes:
        name: The requested name.
        valid: The names that exist.
    """

    def __init__(self, name: str, valid: Sequence[str]):
        self.name = name
        self.valid = tuple(valid)
        super().__init__(
            f"no frame {name!r} in the model; valid frames are {', '.join(self.valid)}"
        )

    def __str__(self) -> str:
        return str(self.args[0])


class DescriptionError(BipedKneeError):
    """A robot description (xacro or URDF) that cannot be processed.

    Attributes:
        path: The file concerned, if any.
        reason: What is wrong.
    """

    def __init__(self, reason: str, path: Any = None):
        self.path = path
        self.reason = reason
        where = f"{path}: " if path is not None else ""
        super().__init__(f"{where}{reason}")


class UnphysicalDescription(DescriptionError):
    """A URDF value that no physical robot has, or that its parser would not read: a mass that is
    not finite and positive, an inertia that is not positive definite or breaks the triangle
    inequality of its principal moments, a joint origin, axis or limit that is not finite, or a
    number, vector or element the URDF parser (urdfdom) would refuse (see
    :func:`bipedknee.model.urdf_check.check_urdf`).

    Attributes:
        path: The file concerned, if any.
        reason: What is wrong.
        element: The URDF element kind, ``"link"``, ``"joint"``, ``"material"`` or ``"robot"``.
        name: Its name (``""`` when it has none).
        field: The value concerned, e.g. ``"inertial/mass value"`` or ``"origin xyz"``.
        value: The value found (the text, or the numbers read from it).
        expected: What was expected instead.
    """

    def __init__(self, element: str, name: str, field: str, value: Any, expected: str, path=None):
        self.element = element
        self.name = name
        self.field = field
        self.value = value
        self.expected = expected
        where = f"{element} {name!r}" if name else element
        super().__init__(f"{where}: {field} is {_short_repr(value)}, expected {expected}", path)


class RobotMismatch(BipedKneeError):
    """A gait shown, simulated, resumed or loaded on a robot it does not belong to (see
    :meth:`bipedknee.Gait.check_fit`).

    Attributes:
        check: The check that failed: ``"description"`` (the gait's recorded robot is not this
            one) or ``"dynamics"`` (its samples do not satisfy this robot's equations of motion).
        reason: What differs.
        robot: The name of the robot it was checked against.
        gait_robot: The robot the gait records.
        disagreement: The largest normalised difference between the samples and the oracle's
            on this robot (NaN for the description check, or when the oracle cannot run).
    """

    def __init__(
        self,
        check: str,
        reason: str,
        robot: str,
        gait_robot: str,
        disagreement: float = float("nan"),
    ):
        self.check = check
        self.reason = reason
        self.robot = robot
        self.gait_robot = gait_robot
        self.disagreement = disagreement
        super().__init__(
            f"the gait of {gait_robot!r} does not fit robot {robot!r} ({check} check): {reason}; "
            "pass check_robot=False (command line: --any-robot) to use it on this robot anyway"
        )


class InvalidInput(BipedKneeError, ValueError):
    """An argument with a wrong shape, type or value (NaN, infinite, out of range).

    Attributes:
        name: The argument name.
        value: The value received.
        expected: A description of what was expected.
    """

    def __init__(self, name: str, value: Any, expected: str):
        self.name = name
        self.value = value
        self.expected = expected
        shown = _short_repr(value)
        super().__init__(f"invalid {name}: got {shown}, expected {expected}")


class AssemblyError(BipedKneeError):
    """A closed-loop mechanism that cannot be assembled at the requested configuration.

    Attributes:
        theta: The requested generalised coordinates.
        residual: The loop-closure residual norm reached [m].
        reason: Why the assembly failed.
    """

    def __init__(self, reason: str, theta: Any = None, residual: float = float("nan")):
        self.reason = reason
        self.theta = theta
        self.residual = residual
        super().__init__(f"cannot assemble the loop closures: {reason} (residual {residual:.3g} m)")


class SingularConfiguration(BipedKneeError):
    """The constraint Jacobian is singular (a four-bar at a toggle position, or a pinned chain).

    Attributes:
        theta: The configuration.
        condition_number: Condition number of the matrix that could not be inverted.
    """

    def __init__(self, theta: Any, condition_number: float):
        self.theta = theta
        self.condition_number = condition_number
        super().__init__(
            f"singular constraint Jacobian at theta={_short_repr(theta)} "
            f"(condition number {condition_number:.3g})"
        )


def _short_repr(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 200 else text[:197] + "..."


class GaitNotFound(BipedKneeError):
    """No cyclic gait satisfies the constraints at the requested speed.

    Attributes:
        robot: Robot name.
        speed: Requested walking speed [m/s].
        reason: Why (the optimiser's message and the most violated constraint).
        best: The least-violating gait found (its constraints are violated), or ``None``.
        result: SciPy's ``OptimizeResult`` of the last attempt, or ``None``.
    """

    def __init__(self, robot: str, speed: float, reason: str, best: Any = None, result: Any = None):
        self.robot = robot
        self.speed = speed
        self.reason = reason
        self.best = best
        self.result = result
        super().__init__(f"no gait for robot {robot!r} at {speed:g} m/s: {reason}")


class GaitFileError(BipedKneeError):
    """A gait file that cannot be read: missing, corrupt, or of another format version.

    Attributes:
        path: The file.
        reason: What is wrong.
    """

    def __init__(self, path: Any, reason: str):
        self.path = path
        self.reason = reason
        super().__init__(f"{path}: {reason}")


class StudyError(BipedKneeError):
    """A study that cannot run as asked (bad output folder, results of another configuration).

    Attributes:
        path: The output folder concerned.
        reason: What is wrong.
    """

    def __init__(self, reason: str, path: Any = None):
        self.path = path
        self.reason = reason
        where = f"{path}: " if path is not None else ""
        super().__init__(f"{where}{reason}")


class ReplayError(BipedKneeError):
    """A replay that cannot run: its viewer port is in use, or the Meshcat server does not answer.

    Attributes:
        reason: What is wrong.
        port: The HTTP port concerned, if any.
        url: The ZMQ or web address concerned, if any.
    """

    def __init__(self, reason: str, port: int | None = None, url: str | None = None):
        self.reason = reason
        self.port = port
        self.url = url
        super().__init__(reason)


class OutputError(BipedKneeError):
    """An output that cannot be written (a folder where a file should be, a full or read-only
    disk, a missing permission), found before the work or when its result is written.

    Attributes:
        path: The destination.
        reason: What is wrong (and, after the work, where the result went instead).
        saved_to: Where the result was written instead, or ``None`` (nothing was computed yet,
            or nowhere could take it).
    """

    def __init__(self, path: Any, reason: str, saved_to: Any = None):
        self.path = path
        self.reason = reason
        self.saved_to = saved_to
        super().__init__(f"{path}: {reason}")


class InadmissibleKnee(BipedKneeError, ValueError):
    """A four-bar knee geometry that fails the admissibility check (see
    :func:`bipedknee.model.knee_admissibility.check_admissible`), or a single-axis knee
    (:func:`bipedknee.model.knee_axis.check_admissible`).

    Attributes:
        geometry: The :class:`~bipedknee.model.knee_geometry.KneeGeometry` or
            :class:`~bipedknee.model.knee_axis.KneeAxis` checked.
        violations: Every failed criterion, as
            :class:`~bipedknee.model.knee_admissibility.Violation` records (check, value, limit, message).
    """

    def __init__(self, geometry: Any, violations: Sequence[Any]):
        self.geometry = geometry
        self.violations = tuple(violations)
        reasons = "; ".join(str(getattr(v, "message", v)) for v in self.violations)
        structure = getattr(geometry, "structure", "four-bar")
        super().__init__(f"inadmissible {structure} knee: {reasons}")
