"""The best four-bar of the default knee design search, shipped with the package as data.

The default study's report (:mod:`.limit`) shows the seed's claims at the free-trajectory limit
for the reconstruction and for "the best design". A study has no design folder of its own, and a
design search takes minutes, so the best four-bar of ``bipedknee design`` on its defaults (the
seed's cubic, the default speeds, box, criteria and mass law) is shipped as a small JSON file,
:data:`SHIPPED_FILE`, read as data (never executed) and checked like any design folder's
``best_design.json``: an object of finite xacro arguments that ``load_biped("fourbar", **args)``
takes. The file records where it comes from (``provenance``: the command, the search's options,
its objective, the date and the software); ``bipedknee design`` regenerates it (its folder's
``best_design.json`` holds the ``arguments``, its ``design.json`` the options, its table the
objective). A study's ``limit_design`` (``bipedknee study --limit-design FOLDER``) replaces it.
"""

from __future__ import annotations

import importlib.resources
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .._io import MAX_JSON_BYTES
from ..exceptions import StudyError
from .design_folder import is_xacro_arguments

#: The shipped design, inside the package ``bipedknee.study``.
SHIPPED_FILE = "data/default_best_fourbar.json"

#: The format the file declares.
FORMAT = "bipedknee-shipped-design/1"

#: The knees a shipped design may have (the robots a design search designs).
KNEES = ("fourbar", "revolute")


@dataclass(frozen=True)
class ShippedDesign:
    """A best design shipped with the package.

    Attributes:
        knee: The robot whose knee was designed (``"fourbar"``).
        arguments: Its xacro arguments (``load_biped(knee, **arguments)``) [m, kg, kg m^2].
        provenance: Where it comes from: the command, the search's options, the objective, the
            date and the software that found it.
        path: The file, for messages (inside the installed package).
    """

    knee: str
    arguments: Mapping[str, float]
    provenance: Mapping[str, Any] = field(default_factory=dict)
    path: str = SHIPPED_FILE


def shipped_design() -> ShippedDesign:
    """The shipped best four-bar of the default design search (:data:`SHIPPED_FILE`).

    Returns:
        The design, checked: its format, knee and xacro arguments.

    Raises:
        StudyError: The file is missing, unreadable, or not a shipped design.
    """
    resource = importlib.resources.files("bipedknee.study").joinpath(SHIPPED_FILE)
    try:
        raw = resource.read_bytes()
        if len(raw) > MAX_JSON_BYTES:
            raise ValueError(f"bigger than {MAX_JSON_BYTES} bytes")
        data = json.loads(raw.decode("utf-8"))
    except (OSError, ValueError, RecursionError) as exc:
        raise StudyError(f"the shipped design is unreadable ({exc})", str(resource)) from None
    return design_of(data, str(resource))


def design_of(data: Any, path: str = SHIPPED_FILE) -> ShippedDesign:
    """A shipped design's document, checked (see :func:`shipped_design`).

    Raises:
        StudyError: Not an object of the format :data:`FORMAT` with a knee of :data:`KNEES`,
            an object of finite xacro arguments and an object of provenance.
    """
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise StudyError(f"not a shipped design (format {FORMAT!r})", path)
    knee, arguments, provenance = (data.get(k) for k in ("knee", "arguments", "provenance"))
    if knee not in KNEES:
        raise StudyError(f"the shipped design's knee {knee!r} is not one of {KNEES}", path)
    if not is_xacro_arguments(arguments) or not arguments:
        raise StudyError("the shipped design's arguments are not xacro arguments", path)
    if not isinstance(provenance, dict):
        raise StudyError("the shipped design has no provenance", path)
    return ShippedDesign(knee, dict(arguments), dict(provenance), path)


__all__ = ["FORMAT", "SHIPPED_FILE", "ShippedDesign", "design_of", "shipped_design"]
