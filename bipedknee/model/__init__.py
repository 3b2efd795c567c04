"""The robot model: descriptions, Pinocchio dynamics in the seed's coordinates, knees, impact.

The bottom layer: it imports nothing from :mod:`bipedknee.gait`, :mod:`bipedknee.study` or
:mod:`bipedknee.viz`.

* :mod:`.description`: xacro/URDF robot descriptions and their bipedknee semantics;
* :mod:`.urdf_check`: physical descriptions only, every URDF checked before urdfdom reads it;
* :mod:`.biped`: :class:`Biped`, the dynamics in the seed's coordinates (eqs. 1-3, 6-10);
* :mod:`.reduction`: holonomic constraints reduced to independent coordinates (Newton);
* :mod:`.knee_maps`: the tree joints of a knee as explicit functions of its knee angle;
* :mod:`.knee_geometry`: four-bar knees by their pivots, and their mass law;
* :mod:`.knee_admissibility`: whether a four-bar design is admissible, without dynamics;
* :mod:`.knee_axis`: single-axis knees moved in the sagittal plane, their mass law and box;
* :mod:`.knee_descriptors`: kinematic descriptors of a design, without gaits;
* :mod:`.fourbar`: the four-bar knee's closure and instantaneous centre of rotation;
* :mod:`.impact`: the impulsive impact (eqs. 4-5);
* :mod:`.derivatives`: analytical derivatives of the single-support dynamics and the impact;
* :mod:`.tree_kinematics`: point Jacobians, their variations and accelerations, stacked.
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "Biped": ".biped",
    "GRAVITY": ".biped",
    "ImpactResult": ".impact",
    "JointLimits": ".biped",
    "Admissibility": ".knee_admissibility",
    "AxisBox": ".knee_axis",
    "AxisMassLaw": ".knee_axis",
    "AdmissibilityCriteria": ".knee_admissibility",
    "KneeAxis": ".knee_axis",
    "KneeDescriptors": ".knee_descriptors",
    "KneeGeometry": ".knee_geometry",
    "KneeMap": ".knee_maps",
    "MassLaw": ".knee_geometry",
    "LEG_EXCHANGE": ".biped",
    "LegSpec": ".description",
    "LoopClosure": ".description",
    "Reduction": ".reduction",
    "RobotDescription": ".description",
    "SupportState": ".reduction",
    "THETA_NAMES": ".biped",
    "DerivativeEvaluator": ".derivatives",
    "DynamicsDerivatives": ".derivatives",
    "describe": ".biped",
    "generate_urdf": ".description",
    "check_admissible": ".knee_admissibility",
    "impact": ".impact",
    "knee_descriptors": ".knee_descriptors",
    "load_biped": ".biped",
    "load_description": ".description",
    "robot_names": ".description",
    "urdf_path": ".description",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
