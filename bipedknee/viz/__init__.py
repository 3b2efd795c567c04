"""Replay of robots and gaits in the browser with Meshcat, live and as an offline HTML page.

Imports :mod:`bipedknee.model` and :mod:`bipedknee.gait`, nothing from :mod:`bipedknee.study`.
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "export_html": ".replay",
    "replay": ".replay",
    "show": ".replay",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
