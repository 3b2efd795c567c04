"""The choices the seed leaves open, declared once: a :class:`Variant` is one such choice (a
name, the factor it belongs to, the gait options and/or robot arguments it changes from the
defaults, and why it is a defensible alternative); :data:`VARIANTS` are those of the default
robustness run (:mod:`.robustness`), one factor at a time around the defaults, and
:func:`design_variant` adds a knee design folder's best four-bar.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from .._io import read_json
from ..exceptions import InvalidInput
from ..gait.options import GaitOptions

#: Name of the baseline variant (the defaults); the verdict flips are relative to it.
BASELINE = "defaults"


@dataclass(frozen=True)
class Variant:
    """One open choice of the study, as a change from the defaults.

    Attributes:
        name: Short identifier, also the name of its study folder (letters, digits, ``_.-``).
        factor: The choice it varies (``"friction"``, ``"clearance"``, ...); the report groups
            variants by factor.
        options: Gait options it changes (fields of :class:`~bipedknee.gait.options.GaitOptions`).
        robot_arguments: Robot name -> xacro arguments it changes (e.g. another four-bar).
        reason: Why it is a defensible alternative.
        requires: What it needs that may not exist yet, in words (shown when it is skipped).
    """

    name: str
    factor: str
    options: Mapping[str, Any] = field(default_factory=dict)
    robot_arguments: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    reason: str = ""
    requires: str = ""

    def __post_init__(self):
        if (
            not isinstance(self.name, str)
            or not self.name
            or not all(c.isalnum() or c in "_.-" for c in self.name)
        ):
            raise InvalidInput("variant name", self.name, "letters, digits, '_', '.' or '-'")
        if self.name in (".", ".."):
            raise InvalidInput("variant name", self.name, "a name other than . and ..")
        for name in ("options", "robot_arguments"):
            if not isinstance(getattr(self, name), Mapping):
                raise InvalidInput(f"variant {self.name}: {name}", getattr(self, name), "a mapping")
        for name, value in self.robot_arguments.items():
            if not isinstance(value, Mapping):
                raise InvalidInput(
                    f"variant {self.name}: robot_arguments[{name!r}]", value, "a mapping"
                )
        # read-only views: a declared variant cannot be changed in place
        object.__setattr__(self, "options", MappingProxyType(dict(self.options)))
        arguments = {k: MappingProxyType(dict(v)) for k, v in self.robot_arguments.items()}
        object.__setattr__(self, "robot_arguments", MappingProxyType(arguments))

    def unavailable(self) -> str | None:
        """Why this variant cannot run in this version (None: it can)."""
        known = {f.name for f in dataclasses.fields(GaitOptions)}
        missing = [k for k in self.options if k not in known]
        if missing:
            needs = f" ({self.requires})" if self.requires else ""
            return f"GaitOptions has no field {', '.join(missing)} in this version{needs}"
        if self.requires and not self.options and not self.robot_arguments:
            return self.requires
        return None

    def changes(self, short: bool = False) -> str:
        """What it changes, in words: ``friction_coefficient=0.5``.

        Args:
            short: Name a robot's xacro arguments by their count when there are more than three
                (a knee design has a dozen), as the report's paragraph does.
        """
        items = [f"{k}={_text(v)}" for k, v in self.options.items()]
        for robot, arguments in self.robot_arguments.items():
            if short and len(arguments) > 3:
                items.append(f"another {robot} robot ({len(arguments)} xacro arguments)")
            else:
                listed = ", ".join(f"{k}={_text(v)}" for k, v in arguments.items())
                items.append(f"{robot}: {listed}")
        return "; ".join(items) or "none (the defaults)"


def _text(value: Any) -> str:
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k}: {_text(v)}" for k, v in value.items()) + "}"
    return repr(value) if isinstance(value, float) else str(value)


#: The declared variants of the default robustness run, one factor at a time around the defaults
#: (the baseline first). Options named here that this version lacks skip their variant.
VARIANTS: tuple[Variant, ...] = (
    Variant(BASELINE, "defaults", reason="the documented defaults of GaitOptions"),
    Variant(
        "friction_0.5",
        "friction",
        {"friction_coefficient": 0.5},
        reason="rubber on a wet or dusty floor: a stricter friction cone",
    ),
    Variant(
        "friction_1.0",
        "friction",
        {"friction_coefficient": 1.0},
        reason="a high-grip sole: the friction cone hardly binds",
    ),
    Variant(
        "clearance_1cm",
        "clearance",
        {"clearance": 0.01},
        reason="1 cm, human toe clearance: a flat floor",
    ),
    Variant(
        "clearance_5cm",
        "clearance",
        {"clearance": 0.05},
        reason="5 cm: a margin for uneven ground",
    ),
    Variant(
        "clearance_span_0..d",
        "clearance span",
        {"clearance_span": "0..d"},
        reason="the seed's eq. (35) literally: the quartic from the stance foot (x = 0) to the "
        "landing point (x = d); the defaults span the swing foot's whole travel from -d",
    ),
    Variant(
        "motor_150_10",
        "motor template",
        {"motor": {"stall_torque": 150.0, "no_load_speed": 10.0}},
        reason="a smaller drive, about human peak knee torque and speed",
    ),
    Variant(
        "motor_none",
        "motor template",
        {"motor_constraint": False},
        reason="no torque-speed limit: the seed calls the template an 'unnecessary' constraint",
    ),
    Variant(
        "landing_0.02",
        "landing speed",
        {"min_landing_speed": 0.02},
        reason="2 cm/s: closer to the grazing impact the seed does not exclude",
    ),
    Variant(
        "landing_0.1",
        "landing speed",
        {"min_landing_speed": 0.1},
        reason="10 cm/s: a firmer strike",
    ),
    *(
        Variant(
            f"bezier_{degree}",
            "virtual constraints",
            {"bezier_degree": degree},
            reason=f"Bezier polynomials of degree {degree} in the normalised q1, the family of "
            "the HZD literature (interior control points free)"
            + (" (degree 3: the seed's cubic as a Bezier)" if degree == 3 else ""),
        )
        for degree in (3, 4, 5, 6)
    ),
    Variant(
        "search_global",
        "search",
        {"search": "global"},
        reason="quasi-random starts over the whole parameter box: does any verdict depend on the "
        "search?",
        requires="the global multi-start search (search='global')",
    ),
)

#: Name of the variant made from a knee design folder (its best four-bar).
DESIGN_VARIANT = "design_best"

#: The file of a design folder that holds its best design's xacro arguments.
DESIGN_FILE = "best_design.json"


def design_variant(design: str | os.PathLike | None) -> Variant:
    """The variant of a knee design folder's best four-bar, beside the reconstruction.

    Args:
        design: A design folder (``bipedknee design`` writes the best design's xacro arguments
            to its ``best_design.json``), or a JSON file of xacro arguments (an object of
            numbers, as ``best_design.json`` holds them); None, a folder that does not
            exist or one without ``best_design.json``: no design yet (the variant is declared and
            skipped, with the reason).

    Returns:
        The variant (skipped, with the reason, when there is no design).

    Raises:
        StudyError: A design folder whose ``best_design.json`` is unreadable, leads out of the
            folder or is not an object of numbers.
        InvalidInput: A design file that cannot be read or holds no numeric xacro arguments.
    """
    reason = "the best four-bar of the knee design search in place of the reconstruction"
    if design is None:
        requires = "a knee design folder (bipedknee design writes one; pass --design FOLDER)"
        return Variant(DESIGN_VARIANT, "four-bar geometry", reason=reason, requires=requires)
    path = Path(design)
    if path.is_dir() or not path.exists():
        if not os.path.lexists(path / DESIGN_FILE):
            requires = f"{path / DESIGN_FILE} (bipedknee design --out {path} writes it)"
            return Variant(DESIGN_VARIANT, "four-bar geometry", reason=reason, requires=requires)
        from .design_folder import read_best_design  # the folder's file, kept inside the folder

        return Variant(
            DESIGN_VARIANT,
            "four-bar geometry",
            robot_arguments={"fourbar": read_best_design(path)},
            reason=f"{reason} ({path / DESIGN_FILE})",
        )
    from .design_folder import is_xacro_arguments

    try:
        data = read_json(path)
    except (OSError, ValueError) as exc:
        raise InvalidInput("design", str(path), f"a readable JSON file ({exc})") from None
    if not data or not is_xacro_arguments(data):
        raise InvalidInput("design", str(path), "a JSON object of numeric xacro arguments")
    return Variant(
        DESIGN_VARIANT,
        "four-bar geometry",
        robot_arguments={"fourbar": dict(data)},
        reason=f"{reason} ({path})",
    )


def default_variants(design: str | os.PathLike | None = None) -> tuple[Variant, ...]:
    """:data:`VARIANTS` and the knee design's variant (:func:`design_variant`)."""
    return (*VARIANTS, design_variant(design))


__all__ = [
    "BASELINE",
    "DESIGN_VARIANT",
    "VARIANTS",
    "Variant",
    "default_variants",
    "design_variant",
]
