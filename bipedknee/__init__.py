"""bipedknee: knee designs of planar walking robots (revolute vs four-bar knees)."""

from .description import (
    LegSpec,
    LoopClosure,
    RobotDescription,
    generate_urdf,
    load_description,
    robot_names,
    urdf_path,
)
from .exceptions import (
    AssemblyError,
    BipedKneeError,
    DescriptionError,
    FrameNotFound,
    GaitFileError,
    GaitNotFound,
    InvalidInput,
    OutputError,
    ReplayError,
    RobotNotFound,
    SingularConfiguration,
    StudyError,
    UnknownParameter,
)
from .gait import ACTUATORS, GAIT_FORMAT, Gait, GaitSamples
from .impact import ImpactResult, impact
from .model import GRAVITY, LEG_EXCHANGE, THETA_NAMES, Biped, JointLimits, describe, load_biped
from .optimize import GaitProblem
from .options import GaitOptions, MotorTemplate
from .replay import export_html, replay, show
from .simulate import SimulationResult, simulate
from .solve import optimize_gait
from .study import run_study
from .trajectory import VirtualConstraints


def _installed_version() -> str:
    """The version of the installed distribution (pyproject.toml is its one source)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("bipedknee")
    except PackageNotFoundError:  # imported from a source tree that was never installed
        return "0+unknown"


#: Version of the package, from its installed metadata.
__version__ = _installed_version()

__all__ = [
    "ACTUATORS",
    "AssemblyError",
    "Biped",
    "BipedKneeError",
    "DescriptionError",
    "FrameNotFound",
    "GAIT_FORMAT",
    "GRAVITY",
    "Gait",
    "GaitFileError",
    "GaitNotFound",
    "GaitOptions",
    "GaitProblem",
    "GaitSamples",
    "ImpactResult",
    "InvalidInput",
    "JointLimits",
    "LEG_EXCHANGE",
    "LegSpec",
    "LoopClosure",
    "MotorTemplate",
    "OutputError",
    "ReplayError",
    "RobotDescription",
    "RobotNotFound",
    "SimulationResult",
    "SingularConfiguration",
    "StudyError",
    "THETA_NAMES",
    "UnknownParameter",
    "VirtualConstraints",
    "describe",
    "export_html",
    "generate_urdf",
    "impact",
    "load_biped",
    "load_description",
    "optimize_gait",
    "replay",
    "robot_names",
    "run_study",
    "show",
    "simulate",
    "urdf_path",
]
