"""Four-bar knee geometry by its pivots, and its mass law.

A four-bar knee is four pivots in the shin frame at full extension (origin at the shin's knee
point K_s, x forward, z along the shin towards the thigh, every link vertical): two on the shin,
``shin_pivot_d`` (P1) and ``shin_pivot_b`` (P2), and two on the thigh, ``thigh_pivot_b`` (P3)
and ``thigh_pivot_d`` (P4). Bar b joins P2 and P3 and is passive; bar d joins P1 and P4 and is
the motor's bar (the knee motor sits on the thigh at P4 and turns bar d: the seed's
``alpha1 = q_g12 - q2``, section III-B-2). The bar lengths and the seed's l_a..l_d, beta_a,
beta_c follow from the pivots (robots/README.md). :class:`KneeGeometry` holds one such design,
converts it to and from the arguments of ``robots/fourbar.urdf.xacro`` and solves its kinematics
in closed form (:meth:`KneeGeometry.pose`); :func:`~bipedknee.model.knee_admissibility.check_admissible` tells whether it is a knee
worth walking on, without any dynamics; :class:`MassLaw` gives its bar and thigh masses;
:func:`~bipedknee.model.knee_descriptors.knee_descriptors` sums up its kinematics (leg shortening against the single-axis leg,
centre of rotation, transmission ratio, inertia about the hip) without any gait.

Knee angle: the seed's ``theta1 = q1 - q2`` (shin minus thigh); the flexion is ``-theta1``, the
thigh's rotation relative to the shin (counterclockwise, x forward and z up).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import as_finite
from ..exceptions import AssemblyError, InvalidInput
from .description import PIVOT_ARGUMENTS, REPLACED_BY_PIVOTS, check_arguments, resolve_source

if TYPE_CHECKING:  # pragma: no cover
    from .knee_admissibility import Admissibility, AdmissibilityCriteria

#: The four pivots, in the order P1, P2, P3, P4 (the frame names of ``fourbar.urdf.xacro``).
PIVOT_NAMES = ("shin_pivot_d", "shin_pivot_b", "thigh_pivot_b", "thigh_pivot_d")

#: The seed's four-bar lengths [m] (section II): l_a the shin's pivot segment, l_b bar b, l_c the
#: thigh's pivot segment, l_d bar d, l_e the knee point K_s to the thigh's K_t at extension.
SEED_LENGTHS: Mapping[str, float] = MappingProxyType(
    {"l_a": 0.0425, "l_b": 0.03, "l_c": 0.025, "l_d": 0.051, "l_e": 0.004}
)

#: The seed's bar masses m_b, m_d [kg] and the four-bar robot's thigh mass m2 [kg] (section II).
SEED_BAR_B_MASS, SEED_BAR_D_MASS, SEED_THIGH_MASS = 0.25, 0.35, 7.5

#: Thigh plus bars of one leg [kg]: the single-axis robot's thigh (8.1 kg, seed section II), which
#: is the four-bar robot's 7.5 kg thigh plus its 0.25 + 0.35 kg of bars. Both robots weigh 66.51 kg.
SEED_THIGH_AND_BARS = 8.1

#: The reconstruction's offset of the thigh segment beta_c [rad]: the thigh's pivot segment
#: reversed, which closes the seed's loop with the leg straight and crosses the bars
#: (robots/README.md).
RECONSTRUCTION_BETA_C = math.pi

#: The open (uncrossed) variant's beta_c [rad] (with ``assembly=-1``; robots/README.md).
OPEN_VARIANT_BETA_C = math.pi / 4


def _rotate(phi: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors ``v`` (2,) or (n, 2) turned counterclockwise by ``phi`` (n,) [rad]: (n, 2)."""
    c, s = np.cos(phi), np.sin(phi)
    v = np.broadcast_to(v, (len(phi), 2))
    return np.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]], axis=-1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _line_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Acute angle between the lines along ``a`` and ``b`` [rad], in [0, pi/2]."""
    return np.arctan2(np.abs(_cross(a, b)), np.abs(np.sum(a * b, axis=-1)))


def _point(value: Any, name: str) -> tuple[float, float]:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(name, value, "a point (x, z) [m]") from None
    if array.shape != (2,) or not np.all(np.isfinite(array)):
        raise InvalidInput(name, value, "a point (x, z) of two finite numbers [m]")
    return (float(array[0]), float(array[1]))


# ---------------------------------------------------------------------------- mass law
@dataclass(frozen=True)
class MassLaw:
    """Bar and thigh masses of a four-bar design.

    The default is the design study's law: each bar's mass follows its length at the
    seed's linear density (m_b / l_b, m_d / l_d, seed section II), and the thigh's mass is
    reduced so that thigh and bars stay 8.1 kg, the single-axis robot's thigh, as in the seed
    (both robots, and every design, weigh 66.51 kg). The thigh's centre of mass and inertia about
    it stay the seed's (s2, I2), and each bar is a uniform rod (inertia m l^2 / 12). The
    single-axis knee's law, when its axis moves, is
    :class:`~bipedknee.model.knee_axis.AxisMassLaw` (every segment kept by default, 66.51 kg).

    Attributes:
        bar_b_density: Linear density of bar b [kg/m]; ``None`` keeps the seed's 0.25 kg
            whatever its length.
        bar_d_density: Linear density of bar d [kg/m]; ``None`` keeps the seed's 0.35 kg.
        thigh_and_bars: Mass of thigh plus bars of one leg [kg]; ``None`` keeps the seed's
            7.5 kg thigh whatever the bars weigh.
    """

    bar_b_density: float | None = SEED_BAR_B_MASS / SEED_LENGTHS["l_b"]
    bar_d_density: float | None = SEED_BAR_D_MASS / SEED_LENGTHS["l_d"]
    thigh_and_bars: float | None = SEED_THIGH_AND_BARS

    def __post_init__(self) -> None:
        for name in ("bar_b_density", "bar_d_density", "thigh_and_bars"):
            value = getattr(self, name)
            if value is None:
                continue
            value = as_finite(value, name, "a finite positive number, or None")
            if not value > 0:
                raise InvalidInput(name, value, "a finite positive number, or None")
            object.__setattr__(self, name, value)

    def masses(self, geometry: KneeGeometry) -> dict[str, float]:
        """The xacro mass arguments of a design: ``bar_b_mass``, ``bar_d_mass``, ``thigh_mass``
        [kg].

        Raises:
            InvalidInput: The bars would weigh at least ``thigh_and_bars`` (no thigh left).
        """
        if not isinstance(geometry, KneeGeometry):
            raise InvalidInput("geometry", geometry, "a KneeGeometry")
        mb = SEED_BAR_B_MASS if self.bar_b_density is None else self.bar_b_density * geometry.l_b
        md = SEED_BAR_D_MASS if self.bar_d_density is None else self.bar_d_density * geometry.l_d
        if self.thigh_and_bars is None:
            thigh = SEED_THIGH_MASS
        else:
            thigh = self.thigh_and_bars - mb - md
            if not thigh > 0:
                raise InvalidInput(
                    "geometry",
                    geometry.lengths,
                    f"bars lighter than thigh_and_bars = {self.thigh_and_bars:g} kg (they weigh "
                    f"{mb:.3f} + {md:.3f} kg)",
                )
        return {"bar_b_mass": mb, "bar_d_mass": md, "thigh_mass": thigh}


#: The design study's mass law: bar masses by length, thigh + bars = 8.1 kg.
DEFAULT_MASS_LAW = MassLaw()

#: The seed's fixed masses whatever the lengths (0.25 kg, 0.35 kg, a 7.5 kg thigh).
SEED_MASSES = MassLaw(bar_b_density=None, bar_d_density=None, thigh_and_bars=None)


@dataclass(frozen=True)
class KneeGeometry:
    """A four-bar knee given by its four pivots at full extension.

    Points are (x, z) in the shin frame at full extension relative to the shin's knee point K_s
    (x forward, z along the shin towards the thigh) [m]. Bar b joins ``shin_pivot_b`` and
    ``thigh_pivot_b``; bar d joins ``shin_pivot_d`` and ``thigh_pivot_d`` and is the motor's bar
    (the knee motor turns it at ``thigh_pivot_d``, seed eqs. 7-10).

    Attributes:
        shin_pivot_d: P1, the shin end of bar d [m].
        shin_pivot_b: P2, the shin end of bar b [m].
        thigh_pivot_b: P3, the thigh end of bar b [m].
        thigh_pivot_d: P4, the thigh end of bar d, the knee motor's axis [m].
        l_e: Height of the thigh's reference point K_t above K_s at extension [m] (the seed's
            l_e; the hip is the thigh length l2 above K_t, so the extended leg is l1 + l_e + l2).
        assembly: The declared assembly branch, +1 or -1: the sign of the cross product
            (P3 - P2) x (P4 - P1) of bar b and bar d, which tells the two assemblies of a four-bar
            with a given knee angle apart (mirror images about the line of the circle centres)
            and changes only where the bars are parallel. It is the xacro's ``knee_assembly``.
    """

    shin_pivot_d: tuple[float, float]
    shin_pivot_b: tuple[float, float]
    thigh_pivot_b: tuple[float, float]
    thigh_pivot_d: tuple[float, float]
    l_e: float = SEED_LENGTHS["l_e"]
    assembly: int = 1

    def __post_init__(self) -> None:
        for name in PIVOT_NAMES:
            object.__setattr__(self, name, _point(getattr(self, name), name))
        l_e = as_finite(self.l_e, "l_e", "a finite positive length [m]")
        if not l_e > 0:
            raise InvalidInput("l_e", self.l_e, "a finite positive length [m]")
        object.__setattr__(self, "l_e", l_e)
        if isinstance(self.assembly, bool) or self.assembly not in (1, -1):
            raise InvalidInput("assembly", self.assembly, "+1 or -1")
        object.__setattr__(self, "assembly", int(self.assembly))

    # ------------------------------------------------------------------ derived quantities
    def pivot(self, name: str) -> np.ndarray:
        """One pivot as an array (x, z) [m]."""
        if name not in PIVOT_NAMES:
            raise InvalidInput("name", name, f"one of {', '.join(PIVOT_NAMES)}")
        return np.array(getattr(self, name))

    @property
    def pivots(self) -> dict[str, np.ndarray]:
        """The four pivots by name, P1..P4 [m]."""
        return {name: self.pivot(name) for name in PIVOT_NAMES}

    @property
    def l_a(self) -> float:
        """Shin pivot segment ``|P1 - P2|`` [m]."""
        return float(np.hypot(*(self.pivot("shin_pivot_d") - self.pivot("shin_pivot_b"))))

    @property
    def l_b(self) -> float:
        """Bar b, ``|P3 - P2|`` [m]."""
        return float(np.hypot(*(self.pivot("thigh_pivot_b") - self.pivot("shin_pivot_b"))))

    @property
    def l_c(self) -> float:
        """Thigh pivot segment ``|P4 - P3|`` [m]."""
        return float(np.hypot(*(self.pivot("thigh_pivot_d") - self.pivot("thigh_pivot_b"))))

    @property
    def l_d(self) -> float:
        """Bar d (the motor's bar), ``|P4 - P1|`` [m]."""
        return float(np.hypot(*(self.pivot("thigh_pivot_d") - self.pivot("shin_pivot_d"))))

    @property
    def beta_a(self) -> float:
        """Direction of P1 - P2 from the shin's x axis [rad] (the reconstruction's offset)."""
        x, z = self.pivot("shin_pivot_d") - self.pivot("shin_pivot_b")
        return math.atan2(z, x)

    @property
    def beta_c(self) -> float:
        """Direction of P4 - P3 from the thigh's x axis at extension [rad]."""
        x, z = self.pivot("thigh_pivot_d") - self.pivot("thigh_pivot_b")
        return math.atan2(z, x)

    @property
    def lengths(self) -> dict[str, float]:
        """The seed's l_a..l_e [m] and the offsets beta_a, beta_c [rad] of this geometry."""
        return {
            "l_a": self.l_a,
            "l_b": self.l_b,
            "l_c": self.l_c,
            "l_d": self.l_d,
            "l_e": self.l_e,
            "beta_a": self.beta_a,
            "beta_c": self.beta_c,
        }

    @property
    def bar_cross(self) -> float:
        """The cross product of P3 - P2 and P4 - P1 at extension [m^2], whose sign is the branch
        the pivots are on."""
        b = self.pivot("thigh_pivot_b") - self.pivot("shin_pivot_b")
        d = self.pivot("thigh_pivot_d") - self.pivot("shin_pivot_d")
        return float(_cross(b, d))

    @property
    def branch(self) -> int:
        """The branch the pivots are on (+1/-1), 0 when the bars are parallel at extension."""
        return int(np.sign(self.bar_cross))

    # ------------------------------------------------------------------ named points
    @classmethod
    def from_lengths(
        cls,
        l_a: float = SEED_LENGTHS["l_a"],
        l_b: float = SEED_LENGTHS["l_b"],
        l_c: float = SEED_LENGTHS["l_c"],
        l_d: float = SEED_LENGTHS["l_d"],
        l_e: float = SEED_LENGTHS["l_e"],
        beta_a: float = 0.0,
        beta_c: float = RECONSTRUCTION_BETA_C,
        assembly: int = 1,
    ) -> KneeGeometry:
        """The geometry of the xacro's length arguments (the reconstruction's parametrisation).

        As in ``fourbar.urdf.xacro``: the shin segment (l_a, at beta_a from the shin's x axis) is
        centred on K_s, and P3 is the intersection of the circles (P2, l_b) and
        (P1 - l_c e(beta_c), l_d) on the declared branch. The defaults are the seed's lengths
        (section II) with the reconstruction's offsets; the literal reading of the seed,
        ``beta_c=0``, does not assemble.

        Args:
            l_a, l_b, l_c, l_d, l_e: Lengths [m], positive.
            beta_a, beta_c: Offsets of the shin and thigh pivot segments [rad].
            assembly: Branch, +1 or -1 (the xacro's ``knee_assembly``).

        Raises:
            InvalidInput: A length that is not a positive finite number, an offset that is not
                finite, an assembly other than +1/-1.
            AssemblyError: The bars cannot span the gap between the circle centres (the error's
                residual is the missing or excess distance [m]).
        """
        values = {}
        for name, value in (("l_a", l_a), ("l_b", l_b), ("l_c", l_c), ("l_d", l_d), ("l_e", l_e)):
            values[name] = as_finite(value, name, "a finite positive length [m]")
            if not values[name] > 0:
                raise InvalidInput(name, value, "a finite positive length [m]")
        ba = as_finite(beta_a, "beta_a", "a finite angle [rad]")
        bc = as_finite(beta_c, "beta_c", "a finite angle [rad]")
        if isinstance(assembly, bool) or assembly not in (1, -1):
            raise InvalidInput("assembly", assembly, "+1 or -1")
        la, lb, lc, ld = (values[k] for k in ("l_a", "l_b", "l_c", "l_d"))
        # the same arithmetic as fourbar.urdf.xacro, term by term
        p1x, p1z = la / 2 * math.cos(ba), la / 2 * math.sin(ba)
        p2x, p2z = -p1x, -p1z
        c2x, c2z = p1x - lc * math.cos(bc), p1z - lc * math.sin(bc)
        dcx, dcz = c2x - p2x, c2z - p2z
        dc = math.sqrt(dcx * dcx + dcz * dcz)
        ca = (lb * lb - ld * ld + dc * dc) / (2 * dc) if dc > 0 else math.inf
        h2 = lb * lb - ca * ca
        if not h2 >= 0:
            gap = max(abs(ld - lb) - dc, dc - (lb + ld), 0.0) if dc > 0 else abs(ld - lb)
            raise AssemblyError(
                f"four-bar knee (l_a={la:g}, l_b={lb:g}, l_c={lc:g}, l_d={ld:g} m, "
                f"beta_a={ba:g}, beta_c={bc:g} rad) cannot assemble at extension: the circle "
                f"centres P2 and P1 - l_c e(beta_c) are {dc:.6g} m apart, outside "
                f"[|l_d - l_b|, l_b + l_d] = [{abs(ld - lb):.6g}, {lb + ld:.6g}] m",
                theta=np.zeros(5),
                residual=gap,
            )
        ch = math.sqrt(max(h2, 0.0))
        p3x = p2x + ca * dcx / dc - assembly * ch * dcz / dc
        p3z = p2z + ca * dcz / dc + assembly * ch * dcx / dc
        p4x, p4z = p3x + lc * math.cos(bc), p3z + lc * math.sin(bc)
        return cls((p1x, p1z), (p2x, p2z), (p3x, p3z), (p4x, p4z), values["l_e"], int(assembly))

    @classmethod
    def reconstruction(cls) -> KneeGeometry:
        """The reconstruction of the lost Fig. 3: the seed's lengths, ``beta_a = 0``,
        ``beta_c = pi`` (crossed bars), branch +1; ``load_biped("fourbar")``'s knee."""
        return cls.from_lengths(beta_c=RECONSTRUCTION_BETA_C, assembly=1)

    @classmethod
    def open_variant(cls) -> KneeGeometry:
        """The reconstruction's open (uncrossed) variant: the seed's lengths with
        ``beta_c = pi/4`` and branch -1 (P3 below the shin pivots; robots/README.md)."""
        return cls.from_lengths(beta_c=OPEN_VARIANT_BETA_C, assembly=-1)

    # ------------------------------------------------------------------ xacro arguments
    def xacro_arguments(
        self, mass_law: MassLaw | None = DEFAULT_MASS_LAW
    ) -> dict[str, float | int]:
        """Arguments of ``fourbar.urdf.xacro`` that build this knee (by its pivots).

        Args:
            mass_law: Bar and thigh masses to add (``thigh_mass``, ``bar_b_mass``,
                ``bar_d_mass``): default :data:`DEFAULT_MASS_LAW` (bar masses by length, thigh
                + bars 8.1 kg); ``None`` adds none, so the xacro's defaults (the seed's masses)
                apply.

        Returns:
            The arguments: the eight pivot coordinates [m], ``l_e`` [m], ``knee_assembly``.
        """
        out: dict[str, float | int] = {}
        for name in PIVOT_NAMES:
            x, z = getattr(self, name)
            out[f"{name}_x"], out[f"{name}_z"] = x, z
        out["l_e"] = self.l_e
        out["knee_assembly"] = self.assembly
        if mass_law is not None:
            if not isinstance(mass_law, MassLaw):
                raise InvalidInput("mass_law", mass_law, "a MassLaw or None")
            out.update(mass_law.masses(self))
        return out

    @classmethod
    def from_xacro_arguments(cls, arguments: Mapping[str, Any]) -> KneeGeometry:
        """The knee that ``fourbar.urdf.xacro`` builds from these arguments.

        Either the eight pivot arguments (``shin_pivot_d_x`` .. ``thigh_pivot_d_z``) or the
        lengths ``l_a``, ``l_b``, ``l_c``, ``l_d``, ``beta_a``, ``beta_c`` (each defaulting as in the
        xacro file); ``l_e`` and ``knee_assembly`` in both cases. The other arguments of the
        file (masses, shin length, knee stops) are accepted and do not enter the geometry.

        Raises:
            UnknownParameter: An argument the xacro file does not declare.
            InvalidInput: A value of the wrong type, an incomplete set of pivots, pivots beside
                the lengths they replace.
            AssemblyError: Lengths that cannot assemble (see :meth:`from_lengths`).
        """
        if not isinstance(arguments, Mapping):
            raise InvalidInput("arguments", arguments, "a mapping of fourbar.urdf.xacro arguments")
        name, path = resolve_source("fourbar")
        values = check_arguments(name, path, arguments)
        l_e = values.get("l_e", SEED_LENGTHS["l_e"])
        assembly = values.get("knee_assembly", 1)
        if PIVOT_ARGUMENTS[0] in values:
            points = [(values[f"{p}_x"], values[f"{p}_z"]) for p in PIVOT_NAMES]
            return cls(*points, l_e=l_e, assembly=assembly)
        lengths = {k: values[k] for k in REPLACED_BY_PIVOTS if k in values}
        return cls.from_lengths(l_e=l_e, assembly=assembly, **lengths)

    @classmethod
    def from_biped(cls, biped: Any, side: str = "left") -> KneeGeometry:
        """The knee of a loaded four-bar robot, read from its model at full extension.

        The pivots are the positions of the pivot frames relative to the knee point, in the shin
        frame, at ``theta = 0``; ``l_e`` and the branch come from the ``<four_bar>`` element.

        Args:
            biped: A :class:`~bipedknee.Biped` with four-bar knees.
            side: The leg, ``"left"`` or ``"right"``.
        """
        import pinocchio as pin

        from .biped import Biped

        if not isinstance(biped, Biped):
            raise InvalidInput("biped", biped, "a Biped (see bipedknee.load_biped)")
        if side not in ("left", "right"):
            raise InvalidInput("side", side, "'left' or 'right'")
        closures = [c for c in biped.description.closures if c.name.startswith(side)]
        if not closures or not closures[0].four_bar:
            raise InvalidInput("biped", biped.name, "a robot with four-bar knees")
        four_bar = closures[0].four_bar
        data = biped.model.createData()
        pin.framesForwardKinematics(biped.model, data, biped.state(np.zeros(5)).x)
        knee = data.oMf[biped.frame_id(f"{side}_knee_point")]
        keys = dict(
            zip(PIVOT_NAMES, ("shin_front", "shin_back", "thigh_b", "thigh_d"), strict=True)
        )
        points = {}
        for name, key in keys.items():
            world = data.oMf[biped.frame_id(four_bar[key])].translation
            points[name] = (knee.rotation.T @ (world - knee.translation))[[0, 2]]
        return cls(**points, l_e=four_bar["l_e"], assembly=int(four_bar["assembly"]))

    def load_biped(self, mass_law: MassLaw | None = DEFAULT_MASS_LAW, **arguments: Any) -> Any:
        """The four-bar robot with this knee: ``load_biped("fourbar", **xacro_arguments)``.

        Args:
            mass_law: As in :meth:`xacro_arguments` (default :data:`DEFAULT_MASS_LAW`; ``None``:
                the seed's masses).
            arguments: Other xacro arguments (``shin_length``, ``knee_lower``...).
        """
        from .biped import load_biped

        return load_biped("fourbar", **self.xacro_arguments(mass_law), **arguments)

    # ------------------------------------------------------------------ kinematics
    def pose(self, flexion: Any) -> KneePose:
        """The linkage in closed form at knee flexions ``-theta1``, on the declared branch.

        The shin stays fixed; the thigh turns by the flexion (counterclockwise) and translates
        so that both bars keep their lengths: P3 is the intersection of the circles (P2, l_b)
        and (P1 - R (P4 - P3)_0, l_d) on the side :attr:`assembly` declares.

        Args:
            flexion: Knee flexion angles [rad] (scalar or 1-d).

        Returns:
            The pose at each angle (NaN entries, and ``closes`` False, where it cannot close).
        """
        try:
            phi = np.atleast_1d(np.asarray(flexion, dtype=float))
        except (TypeError, ValueError):
            raise InvalidInput("flexion", flexion, "knee flexion angles [rad]") from None
        if phi.ndim != 1 or not np.all(np.isfinite(phi)):
            raise InvalidInput("flexion", flexion, "a 1-d array of finite angles [rad]")
        if phi.size > MAX_POSE_SAMPLES:
            raise InvalidInput(
                "flexion", flexion, f"at most {MAX_POSE_SAMPLES} angles (MAX_POSE_SAMPLES)"
            )
        p1, p2, p3, p4 = (self.pivot(n) for n in PIVOT_NAMES)
        lb, ld = self.l_b, self.l_d
        c = _rotate(phi, p4 - p3)
        d = p1 - c - p2  # from P2 to the second circle's centre
        with np.errstate(divide="ignore", invalid="ignore"):
            dc = np.hypot(d[:, 0], d[:, 1])
            a = (lb * lb - ld * ld + dc * dc) / (2 * dc)
            h2 = lb * lb - a * a
            closes = (dc > 0) & (h2 >= 0)
            h = np.sqrt(np.where(closes, h2, np.nan))
            u = d / dc[:, None]
        perp = np.stack([-u[:, 1], u[:, 0]], axis=-1)
        q3 = p2 + a[:, None] * u + self.assembly * h[:, None] * perp
        q4 = q3 + c
        b_bar, d_bar = q3 - p2, q4 - p1
        shin = p1 - p2
        with np.errstate(divide="ignore", invalid="ignore"):
            r = -_cross(b_bar, shin) / _cross(b_bar, d_bar)
        return KneePose(
            flexion=phi,
            closes=closes,
            thigh_pivot_b=q3,
            thigh_pivot_d=q4,
            translation=q3 - _rotate(phi, p3),
            icr=p1 + r[:, None] * d_bar,
            transmission_ratio=r,
            bar_angle=_line_angle(b_bar, d_bar),
            shin_b_angle=_line_angle(b_bar, shin),
            shin_d_angle=_line_angle(d_bar, shin),
            thigh_b_angle=_line_angle(b_bar, q4 - q3),
            thigh_d_angle=_line_angle(d_bar, q4 - q3),
        )

    def check(self, criteria: AdmissibilityCriteria | None = None) -> Admissibility:
        """:func:`~bipedknee.model.knee_admissibility.check_admissible` of this geometry."""
        from .knee_admissibility import check_admissible

        return check_admissible(self, criteria)


#: Most knee angles one :meth:`KneeGeometry.pose` call evaluates (vectorised: about 1 us each).
MAX_POSE_SAMPLES = 1_000_000


@dataclass(frozen=True)
class KneePose:
    """The four-bar at a set of knee flexions, in the shin frame (relative to K_s) [m].

    Attributes:
        flexion: Knee flexions -theta1 [rad], shape (n,).
        closes: Whether the loop closes there on the declared branch, (n,).
        thigh_pivot_b: P3, (n, 2) [m].
        thigh_pivot_d: P4, (n, 2) [m].
        translation: The thigh's placement: a thigh point p (at extension) is at
            ``R(flexion) p + translation``, (n, 2) [m].
        icr: Instantaneous centre of rotation of the thigh relative to the shin, the
            intersection of the bar lines, (n, 2) [m].
        transmission_ratio: d alpha / d theta1, the knee motor's angle (bar d relative to the
            thigh) per knee angle; the knee torque is this ratio times the motor torque (the
            first entry of the seed's D_Gamma). It is the signed distance from P1 to the centre
            along bar d divided by l_d, so its size is
            ``(l_a / l_d) sin(shin_b_angle) / sin(bar_angle)`` (law of sines in P1, P2, ICR).
        bar_angle: Acute angle between the lines of bar b and bar d [rad].
        shin_b_angle: At P2, between bar b and the shin segment P2-P1 [rad].
        shin_d_angle: At P1, between bar d and the shin segment [rad].
        thigh_b_angle: At P3, between bar b and the thigh segment P3-P4 [rad].
        thigh_d_angle: At P4, between bar d and the thigh segment [rad].
    """

    flexion: np.ndarray
    closes: np.ndarray
    thigh_pivot_b: np.ndarray
    thigh_pivot_d: np.ndarray
    translation: np.ndarray
    icr: np.ndarray
    transmission_ratio: np.ndarray
    bar_angle: np.ndarray
    shin_b_angle: np.ndarray
    shin_d_angle: np.ndarray
    thigh_b_angle: np.ndarray
    thigh_d_angle: np.ndarray

    def thigh_point(self, point: Any) -> np.ndarray:
        """Where a thigh point, given at extension in the shin frame [m], is at each flexion
        (n, 2) [m]."""
        p = np.asarray(_point(point, "point"))
        return _rotate(self.flexion, p) + self.translation
