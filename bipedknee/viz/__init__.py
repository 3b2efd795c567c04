"""Showing robots and gaits in the browser with Meshcat, live and as an offline HTML page.

Imports :mod:`bipedknee.model` and :mod:`bipedknee.gait`, nothing from :mod:`bipedknee.study`.

* :mod:`.playback`: the motion a replay shows, sampled at its keyframes (NumPy and Pinocchio, no
  Meshcat): :class:`~.playback.Playback`, :func:`~.playback.playback`;
* :mod:`.scene`: the Meshcat scene (the robot, its centre of mass, the ground reaction, the knee
  centres, the ground and the camera) and :class:`~.scene.BipedVisualizer`;
* :mod:`.page`: the self-contained offline HTML page (:func:`export_html`) and its readers
  (:func:`~.page.page_info`, :func:`~.page.scene_commands`);
* :mod:`.replay`: the live scene, :func:`replay` (a gait) and :func:`show` (one configuration);
* :mod:`.meshcat_server`: Meshcat servers on 127.0.0.1 only, started, checked and stopped.
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "export_html": ".page",
    "replay": ".replay",
    "show": ".replay",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
