"""Studies over walking speed: the resumable runner, warm-start sweeps, the report of the seed's
section V claims and its figures.

The top analysis layer: imports :mod:`bipedknee.model` and :mod:`bipedknee.gait`.
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "AllowanceCurve": ".allowance",
    "AxisDesignSpace": ".axis_design",
    "Comparison": ".compare",
    "DesignResult": ".design",
    "DesignSpace": ".design",
    "RobustnessResult": ".robustness",
    "StudyResult": ".runner",
    "VARIANTS": ".robustness",
    "Variant": ".robustness",
    "allowance_curve": ".allowance",
    "compare_designs": ".compare",
    "design_knee": ".design",
    "read_best_design": ".design",
    "read_design_table": ".design",
    "read_table": ".runner",
    "run_robustness": ".robustness",
    "run_study": ".runner",
    "speed_range": ".runner",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
