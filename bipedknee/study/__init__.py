"""Studies over walking speed and the knee designs: the top analysis layer, which imports
:mod:`bipedknee.model` and :mod:`bipedknee.gait`.

What it holds:

- **The knee study** (:func:`run_study`): :mod:`.runner` schedules the (robot, speed) points on
  the workers; :mod:`.config` (what a study computes, its manifest), :mod:`.rows` (the table's
  rows and the checks of a row file), :mod:`.worker` (one point), :mod:`.progress` (the bars)
  and :mod:`.sweeps` (the return sweeps along the speed axis).
- **Results folders**, shared by the study, the design search and the robustness run:
  :mod:`.folder` (the manifest, rows, gait files, tables and JSON), :mod:`.folder_lock` (one
  writer at a time) and :mod:`.executors` (local processes, this process or a Dask cluster).
- **Reports**: :mod:`.claims` (the seed's section V claims), :mod:`.report`, :mod:`.figures`,
  :mod:`.backing` (every number printed is backed by a gait that passes the oracle) and
  :mod:`.limit` (the claims at the free-trajectory limit, in the study's report) with
  :mod:`.shipped_design` (its default best design, package data).
- **The knee design search** (:func:`design_knee`): :mod:`.design` (its entry point),
  :mod:`.design_config`, :mod:`.design_space`, :mod:`.design_folder`, :mod:`.design_run`,
  :mod:`.design_phases`, :mod:`.design_report`; the single axis's search :mod:`.axis_design` and
  :mod:`.axis_report`; the fair verdict :mod:`.compare` and the allowance curve
  :mod:`.allowance`.
- **The robustness run** (:func:`run_robustness`): :mod:`.variants` (the open choices, declared
  once), :mod:`.robustness` and :mod:`.verdict_matrix`.
- **The convergence run** over the gait family: :mod:`.convergence` and
  :mod:`.convergence_report`.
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
    "VARIANTS": ".variants",
    "Variant": ".variants",
    "allowance_curve": ".allowance",
    "compare_designs": ".compare",
    "design_knee": ".design",
    "read_best_design": ".design",
    "read_design_table": ".design",
    "read_table": ".runner",
    "run_robustness": ".robustness",
    "run_study": ".runner",
    "speed_range": ".config",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
