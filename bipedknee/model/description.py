"""Robot descriptions: xacro to URDF (cached, atomic) and the bipedknee semantics they declare.

A bipedknee description is a URDF whose tree is rooted at the trunk, with an extra top-level
``<bipedknee>`` element that URDF parsers ignore::

    <bipedknee version="1" trunk="trunk" hip="hip" trunk_top="trunk_top">
      <leg side="left" thigh="left_thigh" shin="left_shin" foot="left_foot"
           knee_actuator="left_knee" knee_lower="-1.5" knee_upper="0.0"/>
      ...
      <loop_closure name="left_knee_loop" frame1="left_bar_b_tip" frame2="left_thigh_pivot_b"
                    axes="xz">
        <reference joint="left_bar_d" position="1.14"/>   <!-- an assembled configuration -->
        <four_bar .../>                                     <!-- optional: knee geometry -->
      </loop_closure>
    </bipedknee>

yourdfpy drops unknown elements when it writes a URDF, so bipedknee reads this element itself from
the URDF text and never round-trips a description through yourdfpy.

One concept, a description (rendered, cached, parsed, validated), keeps this module slightly
above the package's 600 lines; its physical checks live in :mod:`.urdf_check`.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from .. import _cache
from .._io import atomic_write_text
from ..exceptions import DescriptionError, InvalidInput, RobotNotFound, UnknownParameter

#: Built-in robots and their top-level xacro files in ``robots/``.
ROBOT_FILES: Mapping[str, str] = MappingProxyType(
    {"fourbar": "fourbar.urdf.xacro", "revolute": "revolute.urdf.xacro"}
)

_XACRO_NS = "http://www.ros.org/wiki/xacro"

#: Xacro arguments of the built-in robots that are lengths [m] or masses [kg] and must be > 0.
POSITIVE_ARGUMENTS = frozenset(
    {"shin_length", "thigh_mass", "l_a", "l_b", "l_c", "l_d", "l_e", "bar_b_mass", "bar_d_mass"}
)

#: Xacro arguments that choose one of a set of values: the four-bar's assembly branch is +1 (P3
#: above the line of the circle centres) or -1 (below); any other value scales the branch offset
#: and builds a loop that does not close at its declared reference.
CHOICE_ARGUMENTS: Mapping[str, tuple[int, ...]] = MappingProxyType({"knee_assembly": (1, -1)})

#: Pairs of xacro arguments (lower, upper) that must be ordered, lower < upper [rad].
ORDERED_ARGUMENTS = (("knee_lower", "knee_upper"),)

#: The four-bar's pivot arguments: P1..P4 in the shin frame at full extension [m].
PIVOT_ARGUMENTS = tuple(
    f"{pivot}_{axis}"
    for pivot in ("shin_pivot_d", "shin_pivot_b", "thigh_pivot_b", "thigh_pivot_d")
    for axis in ("x", "z")
)

#: The arguments that the pivots replace: the reconstruction's lengths and offset angles.
REPLACED_BY_PIVOTS = ("l_a", "l_b", "l_c", "l_d", "beta_a", "beta_c")

#: Groups of xacro arguments given whole or not at all, each with the arguments it replaces (a
#: partial group, or a group beside what it replaces, would leave values silently unused).
ARGUMENT_GROUPS = ((PIVOT_ARGUMENTS, REPLACED_BY_PIVOTS),)


@dataclass(frozen=True)
class LegSpec:
    """Names of one leg's parts in the URDF.

    Attributes:
        side: Leg name, ``"left"`` or ``"right"``.
        thigh: Thigh link.
        shin: Shin link.
        foot: Point-foot frame.
        knee_actuator: Joint driven by the knee motor (the knee joint itself for a revolute knee,
            the thigh end of bar d for the four-bar knee).
        knee_lower: Knee stop on theta = q_shin - q_thigh, flexion side [rad].
        knee_upper: Knee stop on theta, extension side [rad].
    """

    side: str
    thigh: str
    shin: str
    foot: str
    knee_actuator: str
    knee_lower: float
    knee_upper: float


@dataclass(frozen=True)
class LoopClosure:
    """A loop cut in the URDF tree, closed by making two frames coincide in the sagittal plane.

    Attributes:
        name: Name of the closure.
        frame1: First frame (on one side of the cut).
        frame2: Second frame (on the other side).
        reference: Joint positions of an assembled configuration, used to start the solver [rad].
        four_bar: Geometry attributes of a four-bar knee (pivot frame names, lengths [m], offset
            angles [rad]) when the loop is one; empty otherwise.
    """

    name: str
    frame1: str
    frame2: str
    reference: Mapping[str, float] = field(default_factory=dict)
    four_bar: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class RobotDescription:
    """A URDF and the bipedknee semantics it declares.

    Attributes:
        name: Robot name (a built-in name, or the URDF's robot name).
        urdf: The URDF text.
        source: The file it came from.
        arguments: Xacro arguments used (defaults merged with the user's), as strings.
        legs: Leg specifications by side.
        closures: Loop closures (empty for a tree robot).
        trunk: Trunk link.
        hip: Hip frame.
        trunk_top: Trunk-top frame.
    """

    name: str
    urdf: str
    source: Path | None
    arguments: Mapping[str, str]
    legs: Mapping[str, LegSpec]
    closures: tuple[LoopClosure, ...]
    trunk: str
    hip: str
    trunk_top: str


def robots_directory() -> Path:
    """Folder holding the xacro sources and generated URDFs of the built-in robots."""
    try:
        from importlib.resources import files

        path = Path(str(files("bipedknee.robots")))
        if (path / "common.xacro").exists():
            return path
    except (ModuleNotFoundError, TypeError):  # pragma: no cover - non-standard installs
        pass
    return Path(__file__).resolve().parents[2] / "robots"


def shipped_urdf(robot: str | os.PathLike) -> Path | None:
    """The URDF shipped with the package for a built-in robot name (its default arguments), or
    None for any other robot. ``tests/test_description.py`` holds it equal to the xacro output."""
    text = os.fspath(robot)
    if text not in ROBOT_FILES:
        return None
    path = robots_directory() / "urdf" / f"{text}.urdf"
    return path if path.is_file() else None


def robot_names() -> tuple[str, ...]:
    """Names of the built-in robots, sorted."""
    return tuple(sorted(ROBOT_FILES))


def xacro_arguments(path: str | os.PathLike) -> dict[str, str]:
    """Arguments declared by a xacro file and their defaults.

    A file is parsed once per modification time and size (every gait records its robot through
    these, so a warm ``optimize_gait`` reads no file).

    Args:
        path: Path of a xacro file.

    Returns:
        Mapping from argument name to its default value (as written in the file).
    """
    path = Path(path)
    try:
        stat = path.stat()
    except OSError as exc:
        raise DescriptionError(f"cannot read xacro file: {exc}", path) from exc
    return dict(_declared_arguments(str(path.resolve()), stat.st_mtime_ns, stat.st_size))


@functools.lru_cache(maxsize=64)
def _declared_arguments(path: str, mtime_ns: int, size: int) -> tuple[tuple[str, str], ...]:
    """The ``xacro:arg`` names and defaults of a file (cached by its stamp)."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise DescriptionError(f"cannot read xacro file: {exc}", Path(path)) from exc
    return tuple(
        (element.get("name"), element.get("default", ""))
        for element in root.iter(f"{{{_XACRO_NS}}}arg")
    )


def resolve_source(robot: str | os.PathLike) -> tuple[str, Path]:
    """The name and file of a built-in robot or of a user's xacro/URDF file.

    Raises:
        InvalidInput: ``robot`` is neither a string nor a path (``None``, a number...).
        RobotNotFound: ``robot`` is neither a built-in name nor an existing file.
    """
    if not isinstance(robot, (str, os.PathLike)):
        raise InvalidInput(
            "robot",
            robot,
            f"a built-in robot name ({', '.join(robot_names())}) or the path of a xacro/URDF file",
        )
    text = os.fspath(robot)
    if not isinstance(text, str):
        raise InvalidInput("robot", robot, "a path given as text, not bytes")
    if text in ROBOT_FILES:
        return text, robots_directory() / ROBOT_FILES[text]
    path = Path(text)
    if path.suffix in (".urdf", ".xacro") or path.exists():
        if not path.is_file():
            raise DescriptionError("file does not exist", path)
        name = path.name.split(".")[0]
        return name, path
    raise RobotNotFound(text, robot_names())


def generate_urdf(robot: str | os.PathLike = "revolute", **arguments: Any) -> str:
    """Run xacro on a robot's description and return the URDF text.

    Args:
        robot: Built-in robot name or path to a ``.xacro``/``.urdf`` file.
        arguments: Xacro arguments (``shin_length=0.5``); each must be declared by the file.

    Returns:
        The URDF as a string.

    Raises:
        UnknownParameter: An argument the xacro file does not declare.
        DescriptionError: xacro fails on the file.
    """
    name, path = resolve_source(robot)
    if path.suffix != ".xacro":
        if arguments:
            raise UnknownParameter(next(iter(arguments)), (), context=f"plain URDF {path}")
        return _read_urdf_file(path)
    arguments = check_arguments(name, path, arguments)
    import xacro

    mappings = {key: _format_argument(value) for key, value in arguments.items()}
    try:
        document = xacro.process_file(str(path), mappings=mappings)
    except Exception as exc:  # xacro raises bare XacroException and friends
        raise DescriptionError(f"xacro failed: {exc}", path) from exc
    # xacro's header names the absolute source path, which differs between checkouts
    for node in list(document.childNodes):
        if node.nodeType == node.COMMENT_NODE:
            document.removeChild(node)
    for error in document.documentElement.getElementsByTagName("bipedknee_error"):
        # the description reports a geometry that cannot be built (xacro has no error directive)
        raise DescriptionError(
            error.getAttribute("message") or "the description reports an error", path
        )
    header = document.createComment(
        f" generated by bipedknee from {path.name}; edit the xacro source, not this file "
    )
    document.insertBefore(header, document.documentElement)
    return document.toprettyxml(indent="  ")


def _read_urdf_file(path: Path) -> str:
    """The text of a plain URDF file, within :data:`~bipedknee.model.urdf_check.MAX_URDF_CHARS`.

    Raises:
        DescriptionError: The file cannot be read, is too large or is not UTF-8 text.
    """
    from .urdf_check import MAX_URDF_CHARS

    try:
        size = path.stat().st_size
        if size > MAX_URDF_CHARS:
            raise DescriptionError(f"{size} bytes, more than a URDF holds ({MAX_URDF_CHARS})", path)
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise DescriptionError(f"cannot read: {exc.strerror or exc}", path) from exc
    except UnicodeDecodeError as exc:
        raise DescriptionError(f"not UTF-8 text ({exc.reason})", path) from exc


def check_arguments(name: str, path: Path, arguments: Mapping[str, Any]) -> dict[str, Any]:
    """Check xacro arguments against those the file declares, and convert them once.

    Numbers may be Python or NumPy numbers, 0-d arrays, or text (the command line); they come back
    as Python ``int``/``float``, so that xacro reads ``0.04`` and never ``np.float64(0.04)``. An
    argument whose default is a number (or an expression) must be a finite number; the others
    (a user's xacro file may take a name) stay text.

    Returns:
        The arguments, converted.

    Raises:
        UnknownParameter: An argument the file does not declare.
        InvalidInput: A value of the wrong type or not finite, a length or mass that is not
            positive, a ``knee_assembly`` other than +1/-1, knee stops not ordered, some but
            not all of the four-bar's pivot arguments, or pivots beside the lengths they replace.
    """
    declared = xacro_arguments(path)
    out: dict[str, Any] = {}
    for key, value in arguments.items():
        if key not in declared:
            raise UnknownParameter(key, declared, context=f"robot {name!r}")
        out[key] = _convert_argument(key, value, declared[key])
    for key, choices in CHOICE_ARGUMENTS.items():
        if key in out and out[key] not in choices:
            raise InvalidInput(key, arguments[key], " or ".join(f"{c:+d}" for c in choices))
        if key in out:
            out[key] = int(out[key])
    for group, replaced in ARGUMENT_GROUPS:
        given = [k for k in group if k in out]
        if not given:
            continue
        missing = [k for k in group if k not in out]
        if missing:
            raise InvalidInput(
                ", ".join(given),
                {k: out[k] for k in given},
                f"all of {', '.join(group)} or none (missing {', '.join(missing)})",
            )
        clash = [k for k in replaced if k in out]
        if clash:
            raise InvalidInput(
                ", ".join(clash),
                {k: out[k] for k in clash},
                f"none of {', '.join(replaced)} beside {', '.join(group)}, which replace them",
            )
    for lower, upper in ORDERED_ARGUMENTS:
        if lower not in out and upper not in out:
            continue
        values = [out.get(k, _number_or_none(declared.get(k))) for k in (lower, upper)]
        if None not in values and not values[0] < values[1]:
            given = {k: out[k] for k in (lower, upper) if k in out}
            raise InvalidInput(
                " and ".join(given),
                given if len(given) > 1 else next(iter(given.values())),
                f"{lower} < {upper} (now {values[0]:g} and {values[1]:g}) [rad]",
            )
    return out


def _convert_argument(key: str, value: Any, default: str) -> Any:
    """One xacro argument as a Python number (or text, for a non-numeric argument)."""
    from .._validation import is_finite_number, is_number, scalar

    value = scalar(value)
    numeric_default = _number_or_none(default) is not None or default.strip().startswith("${")
    if isinstance(value, str):
        parsed = _number_or_none(value)
        if parsed is None:
            if numeric_default or key in POSITIVE_ARGUMENTS or key in CHOICE_ARGUMENTS:
                raise InvalidInput(key, value, "a number")
            return value
        value = parsed
    elif isinstance(value, bool) or not is_number(value):
        if isinstance(value, bool) and not numeric_default:
            return value
        raise InvalidInput(key, value, "a number (Python or NumPy, or its text)")
    if not is_finite_number(value):  # NaN, inf, or an int no float holds (OverflowError)
        raise InvalidInput(key, value, "a finite number")
    if key in POSITIVE_ARGUMENTS and not value > 0:
        raise InvalidInput(key, value, "a finite positive length [m] or mass [kg]")
    return value


def _number_or_none(text: Any) -> int | float | None:
    """The number written in ``text`` (an int when it is one), or ``None``."""
    if not isinstance(text, str):
        return None
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return None


def urdf_path(
    robot: str | os.PathLike = "revolute", cache_dir: Path | None = None, **arguments
) -> Path:
    """Generated URDF of a robot in the cache, written atomically on first use.

    The cache key hashes the xacro sources and the arguments, so editing a xacro file or changing an
    argument produces a new file. A built-in robot with its default arguments is the URDF shipped
    with the package (unless ``cache_dir`` is given), and a plain URDF is its own file: neither runs
    xacro.

    Args:
        robot: Built-in robot name or path to a xacro/URDF file.
        cache_dir: Cache folder; defaults to ``urdf/`` in the package's cache folder
            (``$BIPEDKNEE_CACHE_DIR`` or the platform's user cache folder, see
            :func:`bipedknee._cache.cache_dir`).
        arguments: Xacro arguments.

    Returns:
        Path of the URDF file.

    Raises:
        OSError: The cache folder cannot be written (:func:`load_description` then renders the
            URDF in memory instead).
    """
    name, path = resolve_source(robot)
    if path.suffix != ".xacro":
        return path
    if cache_dir is None and not arguments and (shipped := shipped_urdf(robot)) is not None:
        return shipped
    arguments = check_arguments(name, path, arguments)
    digest = hashlib.sha256()
    for source in sorted(path.parent.glob("*.xacro")):
        digest.update(source.name.encode() + b"\0" + source.read_bytes())
    digest.update(repr(sorted((k, _format_argument(v)) for k, v in arguments.items())).encode())
    folder = Path(cache_dir) / "urdf" if cache_dir is not None else _cache.cache_dir() / "urdf"
    target = folder / f"{name}-{digest.hexdigest()[:16]}.urdf"
    if not target.exists():
        atomic_write_text(target, generate_urdf(robot, **arguments))
    return target


def load_description(robot: str | os.PathLike = "revolute", **arguments: Any) -> RobotDescription:
    """Load a robot description and parse its bipedknee semantics.

    Args:
        robot: Built-in robot name (see :func:`robot_names`) or path to a xacro/URDF file.
        arguments: Xacro arguments.

    Returns:
        The description.
    """
    name, path = resolve_source(robot)
    if path.suffix == ".xacro":
        arguments = check_arguments(name, path, arguments)
        shipped = None if arguments else shipped_urdf(robot)
        if shipped is not None:
            urdf = shipped.read_text()  # the defaults of a built-in robot: no xacro run
        elif _cache.writable_folder(_cache.cache_dir() / "urdf") is not None:
            urdf = urdf_path(robot, **arguments).read_text()  # xacro runs once per arguments
        else:
            urdf = generate_urdf(robot, **arguments)  # no writable cache (one CacheWarning)
    else:
        urdf = generate_urdf(robot, **arguments)  # a plain URDF: refuses any argument
    merged = xacro_arguments(path) if path.suffix == ".xacro" else {}
    merged.update({k: _format_argument(v) for k, v in arguments.items()})
    return parse_semantics(urdf, name=name, source=path, arguments=merged)


def parse_semantics(
    urdf: str,
    name: str | None = None,
    source: Path | None = None,
    arguments: Mapping[str, str] | None = None,
) -> RobotDescription:
    """Read the ``<bipedknee>`` element of a URDF.

    The URDF is read within bounds and checked before anything else reads it
    (:func:`bipedknee.model.urdf_check.check_urdf`: physical masses, inertias, origins and limits,
    nothing urdfdom would refuse).

    Raises:
        DescriptionError: The element is missing or malformed, or the text is not a URDF.
        UnphysicalDescription: A value no physical robot has (naming the link or joint).
    """
    from .urdf_check import check_urdf, parse_urdf

    root = parse_urdf(urdf, source)
    error = root.find("bipedknee_error")
    if error is not None:
        raise DescriptionError(error.get("message", "the description reports an error"), source)
    semantics = root.find("bipedknee")
    if semantics is None:
        raise DescriptionError(
            "URDF has no <bipedknee> element declaring legs (and loop closures); "
            "see robots/README.md for its format",
            source,
        )
    check_urdf(root, source)  # a physical robot that urdfdom reads without a message
    if semantics.get("version", "1") != "1":
        raise DescriptionError(
            f"<bipedknee version={semantics.get('version')!r}> is not supported (expected 1)",
            source,
        )
    legs = {}
    for element in semantics.findall("leg"):
        attributes = _attributes(
            element, ("side", "thigh", "shin", "foot", "knee_actuator"), source
        )
        leg = LegSpec(
            **attributes,
            knee_lower=_float_attribute(element, "knee_lower", "-1.5", source),
            knee_upper=_float_attribute(element, "knee_upper", "0.0", source),
        )
        if not leg.knee_lower < leg.knee_upper:
            raise DescriptionError(
                f"<leg side={leg.side!r}> has knee_lower={leg.knee_lower:g} >= "
                f"knee_upper={leg.knee_upper:g}; the stops must be ordered [rad]",
                source,
            )
        legs[leg.side] = leg
    if set(legs) != {"left", "right"}:
        raise DescriptionError(f"expected legs 'left' and 'right', found {sorted(legs)}", source)
    closures = []
    for element in semantics.findall("loop_closure"):
        if element.get("axes", "xz") != "xz":
            raise DescriptionError("only sagittal (axes='xz') loop closures are supported", source)
        attributes = _attributes(element, ("name", "frame1", "frame2"), source)
        reference = {}
        for r in element.findall("reference"):
            joint = _attributes(r, ("joint",), source)["joint"]
            reference[joint] = _float_attribute(r, "position", None, source)
        four_bar = element.find("four_bar")
        geometry: dict[str, Any] = {}
        if four_bar is not None:
            for key, value in four_bar.attrib.items():
                try:
                    geometry[key] = float(value)
                except ValueError:
                    geometry[key] = value  # a frame name
                    continue
                if not math.isfinite(geometry[key]):
                    raise DescriptionError(
                        f"<four_bar> attribute {key}={value!r} is not a finite number", source
                    )
        closures.append(
            LoopClosure(
                **attributes,
                reference=MappingProxyType(reference),
                four_bar=MappingProxyType(geometry),
            )
        )
    return RobotDescription(
        name=name or root.get("name", "robot"),
        urdf=urdf,
        source=source,
        arguments=MappingProxyType(dict(arguments or {})),
        legs=MappingProxyType(legs),
        closures=tuple(closures),
        trunk=semantics.get("trunk", "trunk"),
        hip=semantics.get("hip", "hip"),
        trunk_top=semantics.get("trunk_top", "trunk_top"),
    )


def _attributes(element: ET.Element, names: tuple[str, ...], source: Any) -> dict[str, str]:
    """Required attributes of a ``<bipedknee>`` element, or a :class:`DescriptionError`."""
    missing = [n for n in names if not element.get(n)]
    if missing:
        raise DescriptionError(
            f"<{element.tag}> element misses attribute {', '.join(map(repr, missing))} "
            f"(it has {dict(element.attrib)})",
            source,
        )
    return {n: element.attrib[n] for n in names}


def _float_attribute(element: ET.Element, key: str, default: str | None, source: Any) -> float:
    """A finite number attribute of a ``<bipedknee>`` element, or a :class:`DescriptionError`."""
    text = element.get(key, default)
    if text is None:
        raise DescriptionError(f"<{element.tag}> element misses attribute {key!r}", source)
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not math.isfinite(value):
        raise DescriptionError(
            f"<{element.tag}> attribute {key}={text!r} is not a finite number", source
        )
    return value


def _format_argument(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def example_robot_data_path(name: str = "bolt") -> Path:
    """URDF of a robot shipped by the ``example-robot-data`` package (known-good files).

    The package ships data only (under ``cmeel.prefix/share/example-robot-data/robots``); bipedknee
    uses its URDFs to test its loading pipeline on descriptions nobody here wrote.

    Raises:
        RobotNotFound: No such robot in the package (the error lists the ones found).
    """
    from importlib import metadata

    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError as exc:
        raise ImportError("example-robot-data is missing: pip install example-robot-data") from exc
    root = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
    found = {p.stem: p for p in root.glob("*/robots/*.urdf")}
    if name not in found:
        raise RobotNotFound(name, sorted(found))
    return found[name]


def tree_structure(description: RobotDescription) -> list[tuple[str, str, str, str]]:
    """Joints of the URDF tree as ``(joint, type, parent link, child link)``, read with yourdfpy.

    yourdfpy is used read-only (it would drop the ``<bipedknee>`` element on write).
    """
    import io

    try:
        import yourdfpy
    except ImportError as exc:
        raise ImportError("tree_structure needs yourdfpy: pip install yourdfpy") from exc

    urdf = yourdfpy.URDF.load(
        io.StringIO(description.urdf), build_scene_graph=False, load_meshes=False
    )
    return [(j.name, j.type, j.parent, j.child) for j in urdf.robot.joints]
