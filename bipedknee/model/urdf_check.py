"""Physical robots only: a URDF is read and checked here before Pinocchio (urdfdom) sees it.

urdfdom reads numbers its own way and, on a value it cannot read, prints C++ messages to the
process's standard error and goes on: a ``<mass value="nan"/>`` drops the link's inertial
without an error, a negative mass is taken as given. :func:`check_urdf` therefore reads the
XML with the standard library (bounded size, no document type or entities), reads every number
urdfdom would read with urdfdom's grammar, and refuses, with an
:class:`~bipedknee.exceptions.UnphysicalDescription` naming the link or joint and the value:

* a mass that is not finite and positive (at most :data:`MAX_LINK_MASS`);
* an inertia that is not positive definite, or whose principal moments break the triangle
  inequality (each at most the sum of the other two, within :data:`TRIANGLE_TOLERANCE`), or
  exceed :data:`MAX_INERTIA`;
* an origin, axis, joint limit or geometry size that is not finite (or, for a size, positive),
  a length beyond :data:`MAX_LENGTH`, limits out of order, a negative effort or velocity bound;
* anything urdfdom would refuse or skip with a message: a number it cannot read, a vector of
  another length, a missing required element or attribute, an unknown joint type or geometry,
  duplicate names, a joint between links that do not exist, a link with two parents (Pinocchio
  would drop the second joint silently), several roots.

So a description that passes reaches urdfdom with nothing left for it to complain about
(``tests/model/test_urdf_check.py`` holds the standard error empty at the file-descriptor level).
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from typing import Any

import numpy as np

from ..exceptions import DescriptionError, UnphysicalDescription

#: Largest URDF text read [characters]. The built-in descriptions are 7 and 16 kB; a description
#: of a hundred links with primitives stays far below 1 MB.
MAX_URDF_CHARS = 4_000_000

#: Most links and joints a description may declare (the built-in four-bar robot has 35 links).
MAX_URDF_ELEMENTS = 2_000

#: Largest mass of one link [kg]: a walking robot of this study weighs tens of kilograms; ten
#: tonnes is far above any biped and far below where the dynamics would lose their precision.
MAX_LINK_MASS = 1.0e4

#: Largest length accepted in an origin, a geometry or a prismatic limit [m]: a biped measures
#: metres; beyond a kilometre the number is a typo, not a robot.
MAX_LENGTH = 1.0e3

#: Largest principal moment of inertia [kg m^2]: MAX_LINK_MASS at MAX_LENGTH / 10.
MAX_INERTIA = MAX_LINK_MASS * (MAX_LENGTH / 10.0) ** 2

#: Relative slack of the triangle inequality of the principal moments (of their sum): a plane
#: lamina has I3 = I1 + I2 exactly, which a file writes with rounded digits; 1e-6 admits that
#: rounding (6 significant digits) and refuses any moment that is not physical.
TRIANGLE_TOLERANCE = 1e-6

#: Joint types urdfdom knows.
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")

#: URDF versions urdfdom reads (the ``version`` attribute of ``<robot>``).
URDF_VERSIONS = ("1.0", "1.1", "1.2")

#: A number as urdfdom reads it (``std::stod`` on the whole text): an optional sign, digits with
#: an optional point, an optional exponent; no blanks, no hexadecimal, no ``nan``/``inf``.
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")


class _Reader:
    """Reads the numbers of one element with urdfdom's grammar, or raises naming the element."""

    def __init__(self, kind: str, name: str, path: Any):
        self.kind, self.name, self.path = kind, name, path

    def fail(self, field: str, value: Any, expected: str) -> UnphysicalDescription:
        return UnphysicalDescription(self.kind, self.name, field, value, expected, self.path)

    def number(self, element: ET.Element, attribute: str, field: str, default: str | None = None):
        text = element.get(attribute, default)
        if text is None:
            raise self.fail(field, None, "a number (the attribute is required)")
        value = float(text) if _NUMBER.match(text) else math.nan
        if not math.isfinite(value):
            raise self.fail(field, text, "a finite number written as URDF reads it (e.g. 0.25)")
        return value

    def vector(self, element, attribute: str, field: str, size: int, default: str | None = None):
        text = element.get(attribute, default)
        if text is None:
            raise self.fail(field, None, f"{size} numbers (the attribute is required)")
        parts = [p for p in text.split(" ") if p]  # urdfdom splits on spaces only
        values = [float(p) if _NUMBER.match(p) else math.nan for p in parts]
        if len(values) != size or not all(math.isfinite(v) for v in values):
            raise self.fail(field, text, f"{size} finite numbers separated by spaces")
        return values

    def length(self, element, attribute: str, field: str, positive: bool = True) -> float:
        value = self.number(element, attribute, field)
        if (positive and not value > 0) or abs(value) > MAX_LENGTH:
            low = "a positive" if positive else "a"
            raise self.fail(field, value, f"{low} length of at most {MAX_LENGTH:g} m")
        return value

    def origin(self, parent: ET.Element, prefix: str = "") -> None:
        element = parent.find("origin")
        if element is None:
            return
        xyz = self.vector(element, "xyz", f"{prefix}origin xyz", 3, "0 0 0")
        if max(map(abs, xyz)) > MAX_LENGTH:
            raise self.fail(f"{prefix}origin xyz", xyz, f"at most {MAX_LENGTH:g} m")
        self.vector(element, "rpy", f"{prefix}origin rpy", 3, "0 0 0")


def check_urdf(urdf: str | ET.Element, path: Any = None) -> ET.Element:
    """Read a URDF and check that it describes a physical robot urdfdom reads without a message.

    Args:
        urdf: The URDF text, or its parsed root element.
        path: The file it came from, for the messages.

    Returns:
        The root element (``<robot>``).

    Raises:
        DescriptionError: The text is too large, declares a document type or entities, is not
            XML (with the parser's reason), or is not a ``<robot>``.
        UnphysicalDescription: A value no physical robot has or urdfdom would not read (see the
            module docstring), naming the link or joint and the value.
    """
    root = urdf if isinstance(urdf, ET.Element) else parse_urdf(urdf, path)
    top = _Reader("robot", root.get("name", ""), path)
    if root.tag != "robot":
        raise top.fail("root element", f"<{root.tag}>", "<robot>")
    if not root.get("name"):
        raise top.fail("name", root.get("name"), "a robot name")
    version = root.get("version")
    if version is not None and version not in URDF_VERSIONS:
        raise top.fail("version", version, " or ".join(URDF_VERSIONS))
    links, joints = root.findall("link"), root.findall("joint")
    if len(links) + len(joints) > MAX_URDF_ELEMENTS:
        raise top.fail(
            "number of links and joints", len(links) + len(joints), f"at most {MAX_URDF_ELEMENTS}"
        )
    for material in root.findall("material"):
        _check_material(material, path, top=True)
    names = _unique(links, "link", path)
    for link in links:
        _check_link(link, path)
    _unique(joints, "joint", path)
    parents: dict[str, str] = {}
    for joint in joints:
        parent, child = _check_joint(joint, names, path)
        if child in parents:
            raise _Reader("link", child, path).fail(
                "parent joint",
                [parents[child], joint.get("name")],
                "one parent joint (a URDF holds a tree; declare loops in <bipedknee>)",
            )
        parents[child] = joint.get("name")
    roots = [n for n in names if n not in parents]
    if len(roots) != 1:
        raise top.fail("root links", roots, "exactly one link without a parent joint")
    _check_connected(root, roots[0], names, path)
    return root


def parse_urdf(text: str, path: Any = None) -> ET.Element:
    """The root element of a URDF text, read by the standard library within bounds.

    Raises:
        DescriptionError: Not text, too large, with a document type or entity declarations
            (whose expansion has no bound), or not XML (with the parser's reason).
    """
    if not isinstance(text, str):
        raise DescriptionError(f"a URDF is text, got {type(text).__name__}", path)
    if len(text) > MAX_URDF_CHARS:
        raise DescriptionError(
            f"URDF of {len(text)} characters, more than MAX_URDF_CHARS ({MAX_URDF_CHARS})", path
        )
    if "<!DOCTYPE" in text or "<!ENTITY" in text:
        raise DescriptionError(
            "a URDF declares no document type or entities (<!DOCTYPE>, <!ENTITY>)", path
        )
    try:
        return ET.fromstring(text)
    except ET.ParseError as exc:
        raise DescriptionError(f"invalid URDF XML: {exc}", path) from None


def _unique(elements: list[ET.Element], kind: str, path: Any) -> set[str]:
    names: set[str] = set()
    for element in elements:
        name = element.get("name")
        if not name:
            raise _Reader(kind, "", path).fail("name", name, f"a {kind} name")
        if name in names:
            raise _Reader(kind, name, path).fail("name", name, f"a {kind} name used once")
        names.add(name)
    return names


def _check_link(link: ET.Element, path: Any) -> None:
    read = _Reader("link", link.get("name"), path)
    inertial = link.find("inertial")
    if inertial is not None:
        read.origin(inertial, "inertial/")
        mass = inertial.find("mass")
        if mass is None:
            raise read.fail("inertial/mass", None, "a <mass value=...> element")
        value = read.number(mass, "value", "inertial/mass value")
        if not 0 < value <= MAX_LINK_MASS:
            raise read.fail(
                "inertial/mass value", value, f"a mass > 0 and at most {MAX_LINK_MASS:g} kg"
            )
        _check_inertia(read, inertial)
    for kind in ("visual", "collision"):
        for element in link.findall(kind):
            read.origin(element, f"{kind}/")
            _check_geometry(read, element, kind)
            material = element.find("material") if kind == "visual" else None
            if material is not None:
                _check_material(material, path, top=False, owner=read)


def _check_inertia(read: _Reader, inertial: ET.Element) -> None:
    element = inertial.find("inertia")
    if element is None:
        raise read.fail("inertial/inertia", None, "an <inertia ixx=... izz=...> element")
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    v = {k: read.number(element, k, f"inertial/inertia {k}") for k in keys}
    matrix = np.array(
        [
            [v["ixx"], v["ixy"], v["ixz"]],
            [v["ixy"], v["iyy"], v["iyz"]],
            [v["ixz"], v["iyz"], v["izz"]],
        ]
    )
    moments = np.linalg.eigvalsh(matrix)  # the principal moments, ascending
    shown = {k: v[k] for k in keys}
    if not moments[0] > 0:
        raise read.fail(
            "inertial/inertia",
            shown,
            f"a positive definite inertia [kg m^2] (its smallest principal moment is "
            f"{moments[0]:.6g})",
        )
    if moments[2] > MAX_INERTIA:
        raise read.fail("inertial/inertia", shown, f"principal moments of at most {MAX_INERTIA:g}")
    excess = moments[2] - moments[0] - moments[1]
    if excess > TRIANGLE_TOLERANCE * moments.sum():
        raise read.fail(
            "inertial/inertia",
            shown,
            f"principal moments {', '.join(f'{m:.6g}' for m in moments)} of which each is at "
            f"most the sum of the other two (the largest exceeds it by {excess:.3g} kg m^2)",
        )


def _check_geometry(read: _Reader, element: ET.Element, kind: str) -> None:
    geometry = element.find("geometry")
    shapes = [] if geometry is None else list(geometry)
    if len(shapes) != 1 or shapes[0].tag not in ("box", "cylinder", "sphere", "mesh"):
        found = [s.tag for s in shapes]
        raise read.fail(
            f"{kind}/geometry", found, "one <box>, <cylinder>, <sphere> or <mesh> element"
        )
    shape = shapes[0]
    field = f"{kind}/geometry/{shape.tag}"
    if shape.tag == "box":
        size = read.vector(shape, "size", f"{field} size", 3)
        if not all(0 < v <= MAX_LENGTH for v in size):
            raise read.fail(f"{field} size", size, f"lengths in (0, {MAX_LENGTH:g}] m")
    elif shape.tag == "cylinder":
        read.length(shape, "radius", f"{field} radius")
        read.length(shape, "length", f"{field} length")
    elif shape.tag == "sphere":
        read.length(shape, "radius", f"{field} radius")
    else:
        if not shape.get("filename"):
            raise read.fail(f"{field} filename", shape.get("filename"), "a mesh file name")
        scale = read.vector(shape, "scale", f"{field} scale", 3, "1 1 1")
        if not all(v > 0 for v in scale):
            raise read.fail(f"{field} scale", scale, "positive scale factors")


def _check_material(material: ET.Element, path: Any, top: bool, owner=None) -> None:
    read = owner or _Reader("material", material.get("name", ""), path)
    prefix = "" if owner is None else "visual/material "
    if not material.get("name"):
        raise read.fail(f"{prefix}name", material.get("name"), "a material name")
    color, texture = material.find("color"), material.find("texture")
    if top and color is None and texture is None:
        raise read.fail(f"{prefix}color", None, "a <color rgba=...> or a <texture> element")
    if color is not None:
        rgba = read.vector(color, "rgba", f"{prefix}color rgba", 4)
        if not all(0 <= v <= 1 for v in rgba):
            raise read.fail(f"{prefix}color rgba", rgba, "4 numbers in [0, 1]")
    if texture is not None and not texture.get("filename"):
        raise read.fail(f"{prefix}texture filename", None, "a texture file name")


def _check_joint(joint: ET.Element, links: set[str], path: Any) -> tuple[str, str]:
    read = _Reader("joint", joint.get("name"), path)
    kind = joint.get("type")
    if kind not in JOINT_TYPES:
        raise read.fail("type", kind, " or ".join(JOINT_TYPES))
    ends = []
    for end in ("parent", "child"):
        element = joint.find(end)
        name = None if element is None else element.get("link")
        if not name or name not in links:
            raise read.fail(f"{end} link", name, "a link the description declares")
        ends.append(name)
    if ends[0] == ends[1]:
        raise read.fail("child link", ends[1], "another link than the parent")
    read.origin(joint)
    if kind in ("revolute", "continuous", "prismatic", "planar"):
        axis = joint.find("axis")
        if axis is not None:
            direction = read.vector(axis, "xyz", "axis xyz", 3, "1 0 0")
            if not any(direction):
                raise read.fail("axis xyz", direction, "a non-zero direction")
    limit = joint.find("limit")
    if limit is None and kind in ("revolute", "prismatic"):
        raise read.fail("limit", None, f"a <limit> element (a {kind} joint needs one)")
    if limit is not None:
        lower = read.number(limit, "lower", "limit lower", "0")
        upper = read.number(limit, "upper", "limit upper", "0")
        for key in ("effort", "velocity"):
            bound = read.number(limit, key, f"limit {key}")
            if bound < 0:
                raise read.fail(f"limit {key}", bound, "a bound >= 0")
        if lower > upper:
            raise read.fail("limit", {"lower": lower, "upper": upper}, "lower <= upper")
        if kind == "prismatic" and max(abs(lower), abs(upper)) > MAX_LENGTH:
            raise read.fail("limit", {"lower": lower, "upper": upper}, f"at most {MAX_LENGTH:g} m")
    for tag, keys, required in (
        ("dynamics", ("damping", "friction"), ()),
        ("calibration", ("rising", "falling"), ()),
        (
            "safety_controller",
            ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity"),
            ("k_velocity",),
        ),
        ("mimic", ("multiplier", "offset"), ()),
    ):
        element = joint.find(tag)
        if element is None:
            continue
        for key in keys:
            if key in required or element.get(key) is not None:
                read.number(element, key, f"{tag} {key}")
    mimic = joint.find("mimic")
    if mimic is not None and not mimic.get("joint"):
        raise read.fail("mimic joint", mimic.get("joint"), "the name of the joint it mimics")
    return ends[0], ends[1]


def _check_connected(root: ET.Element, base: str, links: set[str], path: Any) -> None:
    """Every link hangs from the root link (a loop of joints would leave links unreachable)."""
    children: dict[str, list[str]] = {}
    for joint in root.findall("joint"):
        children.setdefault(joint.find("parent").get("link"), []).append(
            joint.find("child").get("link")
        )
    seen, todo = {base}, [base]
    while todo:
        for child in children.get(todo.pop(), []):
            if child not in seen:
                seen.add(child)
                todo.append(child)
    lost = sorted(links - seen)
    if lost:
        raise _Reader("link", lost[0], path).fail(
            "parent joint", "a loop of joints", f"a chain of joints from the root link {base!r}"
        )
