"""bipedknee: knee designs of planar walking robots (revolute vs four-bar knees).

The package is in layers that import downward only: :mod:`bipedknee.model` (robot descriptions,
dynamics, knees, impact) < :mod:`bipedknee.gait` (virtual constraints, zero dynamics, the gait
problem, its solution and gait files) < :mod:`bipedknee.study` (speed studies, reports, figures)
and :mod:`bipedknee.viz` (Meshcat replay), with the command line (:mod:`bipedknee.cli`) on top.
The names below are re-exported lazily: each is imported on first use, so reading a
robot does not load the optimiser.
"""

from ._lazy import lazy_exports
from ._version import __version__  # noqa: F401 - the package version, bipedknee.__version__

_EXPORTS = {
    "ACTUATORS": ".gait.result",
    "AssemblyError": ".exceptions",
    "Biped": ".model.biped",
    "BipedKneeError": ".exceptions",
    "DescriptionError": ".exceptions",
    "FrameNotFound": ".exceptions",
    "GAIT_FORMAT": ".gait.gait_file",
    "GRAVITY": ".model.biped",
    "Gait": ".gait.result",
    "GaitFileError": ".exceptions",
    "FloquetResult": ".gait.floquet",
    "GaitNotFound": ".exceptions",
    "GaitOptions": ".gait.options",
    "GaitProblem": ".gait.problem",
    "GaitSamples": ".gait.result",
    "ImpactResult": ".model.impact",
    "InadmissibleKnee": ".exceptions",
    "InvalidInput": ".exceptions",
    "JointLimits": ".model.biped",
    "KneeAxis": ".model.knee_axis",
    "KneeGeometry": ".model.knee_geometry",
    "LEG_EXCHANGE": ".model.biped",
    "LegSpec": ".model.description",
    "LoopClosure": ".model.description",
    "MotorTemplate": ".gait.options",
    "OutputError": ".exceptions",
    "ReplayError": ".exceptions",
    "RobotDescription": ".model.description",
    "RobotMismatch": ".exceptions",
    "RobotNotFound": ".exceptions",
    "SimulationResult": ".gait.simulate",
    "SingularConfiguration": ".exceptions",
    "StudyError": ".exceptions",
    "THETA_NAMES": ".model.biped",
    "UnknownParameter": ".exceptions",
    "UnphysicalDescription": ".exceptions",
    "Variant": ".study.variants",
    "VirtualConstraints": ".gait.virtual_constraints",
    "compare_designs": ".study.compare",
    "describe": ".model.biped",
    "design_knee": ".study.design",
    "export_html": ".viz.page",
    "floquet_multipliers": ".gait.floquet",
    "generate_urdf": ".model.description",
    "impact": ".model.impact",
    "load_biped": ".model.biped",
    "load_description": ".model.description",
    "optimize_gait": ".gait.solve",
    "replay": ".viz.replay",
    "robot_names": ".model.description",
    "run_robustness": ".study.robustness",
    "run_study": ".study.runner",
    "show": ".viz.replay",
    "simulate": ".gait.simulate",
    "urdf_path": ".model.description",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
