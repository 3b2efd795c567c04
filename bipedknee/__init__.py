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
    InvalidInput,
    RobotNotFound,
    SingularConfiguration,
    UnknownParameter,
)
from .model import GRAVITY, LEG_EXCHANGE, THETA_NAMES, Biped, JointLimits, describe, load_biped

__version__ = "0.1.0"

__all__ = [
    "GRAVITY",
    "LEG_EXCHANGE",
    "THETA_NAMES",
    "AssemblyError",
    "Biped",
    "BipedKneeError",
    "DescriptionError",
    "FrameNotFound",
    "InvalidInput",
    "JointLimits",
    "LegSpec",
    "LoopClosure",
    "RobotDescription",
    "RobotNotFound",
    "SingularConfiguration",
    "UnknownParameter",
    "describe",
    "generate_urdf",
    "load_biped",
    "load_description",
    "robot_names",
    "urdf_path",
]
