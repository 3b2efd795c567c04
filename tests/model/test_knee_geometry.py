"""Four-bar knee geometry by pivots: xacro round trip, admissibility, mass law."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
import xacro
from helpers import random_theta

import bipedknee
from bipedknee.exceptions import (
    AssemblyError,
    DescriptionError,
    InadmissibleKnee,
    InvalidInput,
    UnknownParameter,
)
from bipedknee.model import fourbar as fb
from bipedknee.model.description import parse_semantics, resolve_source, xacro_arguments
from bipedknee.model.knee_admissibility import (
    DEFAULT_KNEE_RANGE,
    AdmissibilityCriteria,
    check_admissible,
)
from bipedknee.model.knee_descriptors import (
    knee_descriptors,
    leg_shortening,
    single_axis_shortening,
)
from bipedknee.model.knee_geometry import (
    DEFAULT_MASS_LAW,
    SEED_LENGTHS,
    SEED_MASSES,
    KneeGeometry,
    MassLaw,
)

# Seed section II, written out here independently of the module.
SEED = {"l_a": 0.0425, "l_b": 0.03, "l_c": 0.025, "l_d": 0.051, "l_e": 0.004}
M_B, M_D, THIGH, THIGH_REVOLUTE = 0.25, 0.35, 7.5, 8.1
TOTAL_MASS = 66.51

#: Today's xacro arguments of the two named points.
TODAY = {
    "reconstruction": {},
    "open": {"beta_c": math.pi / 4, "knee_assembly": -1},
}


def _named(name: str) -> KneeGeometry:
    return (
        KneeGeometry.reconstruction() if name == "reconstruction" else KneeGeometry.open_variant()
    )


def _pivot_positions(biped, theta, side="left"):
    """Pivot frames relative to the knee point in the shin frame, from the Pinocchio model."""
    data = biped.model.createData()
    pin.framesForwardKinematics(biped.model, data, biped.state(theta).x)
    knee = data.oMf[biped.frame_id(f"{side}_knee_point")]
    return {
        n: (
            knee.rotation.T
            @ (data.oMf[biped.frame_id(f"{side}_{n}")].translation - knee.translation)
        )[[0, 2]]
        for n in ("shin_pivot_d", "shin_pivot_b", "thigh_pivot_b", "thigh_pivot_d")
    }


def _assert_same_geometry(a: KneeGeometry, b: KneeGeometry, atol: float) -> None:
    for name in ("shin_pivot_d", "shin_pivot_b", "thigh_pivot_b", "thigh_pivot_d"):
        np.testing.assert_allclose(a.pivot(name), b.pivot(name), rtol=0, atol=atol, err_msg=name)
    assert a.l_e == pytest.approx(b.l_e, abs=atol)
    assert a.assembly == b.assembly


# --------------------------------------------------------------------------- named points
def test_reconstruction_pivots_by_hand():
    """Both segments horizontal and centred: P3 = (x, h), P4 = (x - l_c, h) with
    |P3 - P2| = l_b and |P4 - P1| = l_d; subtracting the two squared lengths gives x."""
    g = KneeGeometry.reconstruction()
    half = SEED["l_a"] / 2
    x = ((SEED["l_b"] ** 2 - SEED["l_d"] ** 2) / (2 * half + SEED["l_c"]) + SEED["l_c"]) / 2
    h = math.sqrt(SEED["l_b"] ** 2 - (x + half) ** 2)
    assert x == pytest.approx(-0.0001, abs=1e-15)
    assert h * 1000 == pytest.approx(21.3, abs=0.05)  # robots/README.md: 21.3 mm above
    np.testing.assert_allclose(g.shin_pivot_d, (half, 0.0), atol=1e-15)
    np.testing.assert_allclose(g.shin_pivot_b, (-half, 0.0), atol=1e-15)
    np.testing.assert_allclose(g.thigh_pivot_b, (x, h), atol=1e-15)
    np.testing.assert_allclose(g.thigh_pivot_d, (x - SEED["l_c"], h), atol=1e-15)
    for key, value in SEED.items():
        assert g.lengths[key] == pytest.approx(value, abs=1e-15)
    assert g.lengths["beta_a"] == 0.0
    assert g.lengths["beta_c"] == pytest.approx(math.pi, abs=1e-15)
    assert g.branch == g.assembly == 1  # crossed bars: bar d counterclockwise from bar b


def test_named_points_use_the_xacro_defaults():
    _, path = resolve_source("fourbar")
    defaults = xacro_arguments(path)
    for key, value in SEED.items():
        assert float(defaults[key]) == SEED_LENGTHS[key] == value
    assert defaults["beta_c"] == "${pi}" and float(defaults["beta_a"]) == 0.0
    assert int(defaults["knee_assembly"]) == 1
    assert DEFAULT_KNEE_RANGE == (float(defaults["knee_lower"]), float(defaults["knee_upper"]))
    for key, value in {"bar_b_mass": M_B, "bar_d_mass": M_D, "thigh_mass": THIGH}.items():
        assert float(defaults[key]) == value
    assert KneeGeometry.from_xacro_arguments({}) == KneeGeometry.reconstruction()
    assert KneeGeometry.from_xacro_arguments(TODAY["open"]) == KneeGeometry.open_variant()
    o = KneeGeometry.open_variant()
    assert o.assembly == o.branch == -1
    assert o.beta_c == pytest.approx(math.pi / 4, abs=1e-15)
    assert o.thigh_pivot_b[1] < 0  # README: P3 below the shin pivots


def test_seed_lengths_taken_literally_do_not_assemble():
    """beta_c = 0 (the seed's equations as printed): the gap between the circle centres is
    |l_a - l_c| = 17.5 mm, less than l_d - l_b = 21 mm (robots/README.md)."""
    with pytest.raises(AssemblyError) as info:
        KneeGeometry.from_lengths(**SEED, beta_c=0.0)
    assert info.value.residual == pytest.approx(0.021 - 0.0175, abs=1e-15)
    assert "0.0175" in str(info.value) and "cannot assemble" in str(info.value)


# --------------------------------------------------------------------------- round trip
@pytest.mark.parametrize("name", sorted(TODAY))
def test_round_trip_pivots_xacro_urdf(name):
    """Pivots -> xacro arguments -> URDF gives today's robot: the same model and the same
    dynamics to 1e-12, and the URDF gives the pivots back."""
    geometry = _named(name)
    arguments = geometry.xacro_arguments(mass_law=None)
    assert set(arguments) == {
        *(
            f"{p}_{a}"
            for p in ("shin_pivot_d", "shin_pivot_b", "thigh_pivot_b", "thigh_pivot_d")
            for a in "xz"
        ),
        "l_e",
        "knee_assembly",
    }
    assert KneeGeometry.from_xacro_arguments(arguments) == geometry  # exact
    today = bipedknee.load_biped("fourbar", **TODAY[name])
    pivots = bipedknee.load_biped("fourbar", **arguments)
    # the same robot: every body's inertia and every joint placement
    assert today.model.njoints == pivots.model.njoints
    for a, b in zip(today.model.inertias, pivots.model.inertias, strict=True):
        np.testing.assert_allclose(b.toDynamicParameters(), a.toDynamicParameters(), atol=1e-12)
    for a, b in zip(today.model.jointPlacements, pivots.model.jointPlacements, strict=True):
        np.testing.assert_allclose(b.homogeneous, a.homogeneous, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pivots.x_reference, today.x_reference, rtol=0, atol=1e-12)
    # the same dynamics at random walking configurations
    rng = np.random.default_rng(1401)
    for theta in [np.zeros(5)] + [random_theta(rng) for _ in range(4)]:
        for quantity in ("mass_matrix", "gravity_vector", "torque_map"):
            np.testing.assert_allclose(
                getattr(pivots, quantity)(theta),
                getattr(today, quantity)(theta),
                rtol=1e-12,
                atol=1e-12,
                err_msg=quantity,
            )
    # URDF -> pivots, on both legs and both robots
    for biped in (today, pivots):
        for side in ("left", "right"):
            _assert_same_geometry(KneeGeometry.from_biped(biped, side), geometry, 1e-12)
    # the <four_bar> element of the pivot robot gives today's lengths and offsets
    four_bar = pivots.description.closures[0].four_bar
    for key in ("l_a", "l_b", "l_c", "l_d", "beta_a", "beta_c"):
        assert four_bar[key] == pytest.approx(getattr(geometry, key), abs=1e-12)
    # and the seed's closure equations hold on it
    assert np.max(np.abs(fb.seed_closure_residual(pivots, random_theta(rng)))) < 1e-10


def test_general_pivots_build_a_robot_that_closes():
    """A four-bar the length arguments cannot express (shin segment off the shin axis)."""
    g = KneeGeometry((0.015, 0.01), (-0.02, -0.012), (0.004, 0.03), (-0.022, 0.026))
    assert check_admissible(g).admissible
    biped = g.load_biped(mass_law=None)
    rng = np.random.default_rng(1402)
    for theta in [np.zeros(5)] + [random_theta(rng) for _ in range(3)]:
        assert np.max(np.abs(fb.seed_closure_residual(biped, theta))) < 1e-10
    _assert_same_geometry(KneeGeometry.from_biped(biped), g, 1e-12)
    # the linkage moves as the closed form says: thigh pivots in the shin frame over flexion
    flexion = np.array([0.3, 0.9, 1.4])
    pose = g.pose(flexion)
    for i, phi in enumerate(flexion):
        p = _pivot_positions(biped, np.array([-phi, 0.1, -0.2, -0.3, 0.05]))
        np.testing.assert_allclose(p["thigh_pivot_b"], pose.thigh_pivot_b[i], atol=1e-10)
        np.testing.assert_allclose(p["thigh_pivot_d"], pose.thigh_pivot_d[i], atol=1e-10)
        np.testing.assert_allclose(p["shin_pivot_d"], g.shin_pivot_d, atol=1e-12)


def test_the_length_arguments_give_the_checked_in_urdf():
    """The pivot arguments default to "not given": the length arguments alone give the checked-in
    URDF."""
    checked_in = (
        bipedknee.model.description.robots_directory() / "urdf" / "fourbar.urdf"
    ).read_text()
    assert bipedknee.generate_urdf("fourbar") == checked_in


# --------------------------------------------------------------------------- argument errors
def test_pivot_arguments_all_or_none():
    args = KneeGeometry.reconstruction().xacro_arguments(mass_law=None)
    partial = {k: v for k, v in args.items() if k != "thigh_pivot_d_z"}
    with pytest.raises(InvalidInput) as info:
        bipedknee.load_biped("fourbar", **partial)
    assert "missing thigh_pivot_d_z" in info.value.expected
    with pytest.raises(InvalidInput) as info:
        bipedknee.load_biped("fourbar", **args, l_a=0.04)
    assert info.value.name == "l_a" and "replace" in info.value.expected
    with pytest.raises(InvalidInput) as info:
        KneeGeometry.from_xacro_arguments({**args, "shin_pivot_b_x": "nan"})
    assert info.value.name == "shin_pivot_b_x"
    with pytest.raises(UnknownParameter):
        KneeGeometry.from_xacro_arguments({"pivot_e_x": 0.0})


def test_xacro_itself_refuses_partial_pivots_and_a_wrong_branch():
    """Rendered by xacro directly (bypassing bipedknee's argument checks), the description
    reports the error itself and bipedknee refuses to load it."""
    _, path = resolve_source("fourbar")
    args = KneeGeometry.reconstruction().xacro_arguments(mass_law=None)
    partial = {"shin_pivot_d_x": "0.02"}
    urdf = xacro.process_file(str(path), mappings=partial).toxml()
    with pytest.raises(DescriptionError, match="1 of the 8 pivot arguments"):
        parse_semantics(urdf)
    wrong = {**args, "knee_assembly": -1}
    with pytest.raises(DescriptionError, match="not on knee_assembly=-1"):
        bipedknee.load_biped("fourbar", **wrong)


def test_geometry_validation():
    g = KneeGeometry.reconstruction()
    for bad in (
        dict(shin_pivot_d=(0.0, math.nan)),
        dict(shin_pivot_d=(0.0, 0.0, 0.0)),
        dict(thigh_pivot_b="P3"),
        dict(l_e=0.0),
        dict(assembly=0),
        dict(assembly=True),
    ):
        fields = {
            **{
                n: getattr(g, n)
                for n in (
                    "shin_pivot_d",
                    "shin_pivot_b",
                    "thigh_pivot_b",
                    "thigh_pivot_d",
                    "l_e",
                    "assembly",
                )
            },
            **bad,
        }
        with pytest.raises(InvalidInput) as info:
            KneeGeometry(**fields)
        assert info.value.name == next(iter(bad))
    with pytest.raises(InvalidInput):
        KneeGeometry.from_lengths(l_b=-0.03)
    with pytest.raises(InvalidInput):
        g.pose([0.1, math.inf])
    with pytest.raises(InvalidInput):
        KneeGeometry.from_biped(bipedknee.load_biped("revolute"))


# --------------------------------------------------------------------------- admissibility
def test_reconstruction_is_admissible():
    """Today's reconstruction against the default check (reported in robots/README.md): its
    least bar angle is 69.8 deg and its least dead-point angle 45.2 deg over the knee stops;
    the angles at P1 (4.9 deg) and P3 (16.7 deg) are small but harmless."""
    result = check_admissible(KneeGeometry.reconstruction())
    assert result.admissible and result.violations == () and result.reasons == ()
    assert result.require() == KneeGeometry.reconstruction()
    degrees = {k: math.degrees(v) for k, v in result.min_angles.items()}
    assert degrees["bar_angle"] == pytest.approx(69.83, abs=0.01)
    assert degrees["shin_b_angle"] == pytest.approx(45.17, abs=0.01)
    assert degrees["shin_d_angle"] == pytest.approx(4.88, abs=0.01)
    assert degrees["thigh_b_angle"] == pytest.approx(16.66, abs=0.01)
    assert degrees["thigh_d_angle"] == pytest.approx(24.66, abs=0.01)


def test_min_angles_agree_with_the_pinocchio_model(fourbar):
    """The closed-form angles against the pivot frames of the loaded robot over the range."""
    pose = KneeGeometry.reconstruction().pose(np.linspace(0.0, 1.5, 7))
    for i, phi in enumerate(pose.flexion):
        p = _pivot_positions(fourbar, np.array([-phi, 0.2, 0.1, -0.4, -0.1]))
        b = p["thigh_pivot_b"] - p["shin_pivot_b"]
        d = p["thigh_pivot_d"] - p["shin_pivot_d"]
        shin = p["shin_pivot_d"] - p["shin_pivot_b"]

        def angle(u, v):
            c = abs(u @ v) / np.linalg.norm(u) / np.linalg.norm(v)
            return math.acos(min(c, 1.0))

        assert pose.bar_angle[i] == pytest.approx(angle(b, d), abs=1e-9)
        assert pose.shin_b_angle[i] == pytest.approx(angle(b, shin), abs=1e-9)
        assert pose.shin_d_angle[i] == pytest.approx(angle(d, shin), abs=1e-9)


def test_open_variant_fails_only_the_box():
    """The open variant's P3 is 47.3 mm behind the knee point, outside the 8 cm wide box."""
    result = check_admissible(KneeGeometry.open_variant())
    assert result.checks == ("box",)
    (violation,) = result.violations
    assert violation.where == "thigh_pivot_b"
    assert violation.value == pytest.approx(0.04735 - 0.04, abs=5e-5)
    assert "thigh_pivot_b" in violation.message and "outside" in violation.message
    assert check_admissible(
        KneeGeometry.open_variant(), AdmissibilityCriteria(box_width=0.1)
    ).admissible
    with pytest.raises(InadmissibleKnee) as info:
        result.require()
    assert info.value.violations == result.violations
    assert info.value.geometry == KneeGeometry.open_variant()


def test_rejects_a_design_that_toggles_inside_the_knee_range():
    """Bars of 20 and 51 mm on a 20 mm shin segment: they turn parallel near 0.98 rad of flexion,
    and the Pinocchio model cannot close the loop beyond it either."""
    g = KneeGeometry.from_lengths(l_a=0.02, l_b=0.02, l_c=0.015, l_d=0.051, assembly=-1)
    result = check_admissible(g)
    assert result.checks == ("range", "bar_angle")
    toggle = result.violations[0].where
    assert 0.95 < toggle < 1.0
    assert "does not close" in result.reasons[0] and "parallel" in result.reasons[1]
    assert result.violations[1].value < math.radians(3)
    # the same knee in the dynamics model
    biped = g.load_biped(mass_law=None)
    biped.state(np.array([-(toggle - 0.05), 0.0, 0.0, -0.2, 0.0]))
    with pytest.raises((AssemblyError, bipedknee.SingularConfiguration)):
        biped.state(np.array([-(toggle + 0.05), 0.0, 0.0, -0.2, 0.0]))
    # a knee range that stops well before the toggle (bars 22.8 deg apart at 0.6 rad) accepts it
    assert check_admissible(g, AdmissibilityCriteria(knee_range=(-0.6, 0.0))).admissible
    assert check_admissible(g, AdmissibilityCriteria(knee_range=(-0.8, 0.0))).checks == (
        "bar_angle",
    )


def test_rejects_a_design_outside_the_box():
    g = KneeGeometry.reconstruction()
    moved = KneeGeometry(g.shin_pivot_d, g.shin_pivot_b, (0.0, 0.07), (-0.025, 0.07))
    result = check_admissible(moved)
    assert "box" in result.checks
    where = [v.where for v in result.violations if v.check == "box"]
    assert where == ["thigh_pivot_b", "thigh_pivot_d"]
    assert [v.value for v in result.violations if v.check == "box"] == pytest.approx([0.01, 0.01])
    tall = AdmissibilityCriteria(box_height=0.16)
    assert "box" not in check_admissible(moved, tall).checks


def test_rejects_a_design_that_does_not_assemble_on_its_branch():
    """The reconstruction's pivots with the other branch declared: the loop would assemble as
    the mirror image, not with these pivots (and xacro refuses to build it)."""
    g = KneeGeometry.reconstruction()
    wrong = KneeGeometry(
        g.shin_pivot_d, g.shin_pivot_b, g.thigh_pivot_b, g.thigh_pivot_d, assembly=-1
    )
    result = check_admissible(wrong)
    assert result.checks == ("assembly",)
    assert "declared branch -1" in result.reasons[0] and "branch +1" in result.reasons[0]
    assert all(math.isnan(v) for v in result.min_angles.values())  # no range check ran
    with pytest.raises(DescriptionError):
        wrong.load_biped()
    # parallel bars at extension: on neither branch
    parallel = KneeGeometry((0.02, 0.0), (-0.02, 0.0), (-0.02, 0.03), (0.02, 0.03))
    result = check_admissible(parallel)
    assert result.checks == ("assembly",) and "neither" in result.reasons[0]


def test_rejects_short_links_and_reports_every_reason():
    g = KneeGeometry((0.004, 0.0), (-0.004, 0.0), (-0.05, 0.07), (0.05, 0.071))
    result = check_admissible(g)
    assert result.checks[:2] == ("length", "box")
    assert [v.where for v in result.violations if v.check == "length"] == ["l_a"]
    assert result.violations[0].value == pytest.approx(0.008, abs=1e-15)


def test_dead_point_is_where_bar_b_meets_the_shin_segment(fourbar):
    """The transmission ratio is (l_a / l_d) sin(shin_b_angle) / sin(bar_angle): it vanishes
    where bar b is collinear with the shin segment (the dead point) and stays finite where bar d
    is (the open variant passes it at 0.288 rad), checked against Pinocchio's torque map."""
    for g in (KneeGeometry.reconstruction(), KneeGeometry.open_variant()):
        pose = g.pose(np.linspace(0.0, 1.5, 301))
        law = g.l_a / g.l_d * np.sin(pose.shin_b_angle) / np.sin(pose.bar_angle)
        np.testing.assert_allclose(np.abs(pose.transmission_ratio), law, rtol=1e-12)
    # the open variant: bar d through P2 at 0.288 rad, the motor still drives the knee
    open_variant = KneeGeometry.open_variant()
    pose = open_variant.pose(np.linspace(0.0, 1.5, 1501))
    i = int(np.argmin(pose.shin_d_angle))
    assert pose.shin_d_angle[i] < math.radians(0.01)
    assert pose.flexion[i] == pytest.approx(0.288, abs=0.002)
    biped = open_variant.load_biped(mass_law=None)
    ratio = biped.torque_map(np.array([-pose.flexion[i], 0.1, 0.1, -0.3, 0.0]))[0, 0]
    assert ratio == pytest.approx(pose.transmission_ratio[i], abs=1e-9)
    assert 0.7 < ratio < 0.9
    # a design through the dead point: bar b passes the shin segment's line near 0.32 rad, where
    # Pinocchio's torque map says the knee motor has no hold on the knee (and changes sign)
    dead = KneeGeometry.from_lengths(l_d=0.03, beta_c=4.2, assembly=-1)
    result = check_admissible(dead)
    assert result.checks == ("dead_point",)
    assert result.violations[0].value < math.radians(0.5)
    pose = dead.pose(np.linspace(0.25, 0.4, 15001))
    i = int(np.argmin(pose.shin_b_angle))
    assert pose.shin_b_angle[i] < 1e-4 and pose.flexion[i] == pytest.approx(0.32, abs=0.01)
    biped = dead.load_biped(mass_law=None)
    ratios = [
        biped.torque_map(np.array([-phi, 0.1, 0.1, -0.3, 0.0]))[0, 0]
        for phi in (pose.flexion[i] - 0.05, pose.flexion[i], pose.flexion[i] + 0.05)
    ]
    assert abs(ratios[1]) < 1e-4
    assert ratios[0] * ratios[2] < 0 and min(abs(ratios[0]), abs(ratios[2])) > 0.02


def test_criteria_validation():
    for bad in (
        dict(knee_range=(0.0, -1.5)),
        dict(knee_range=(math.nan, 0.0)),
        dict(min_bar_angle=-0.1),
        dict(min_dead_point_angle=2.0),
        dict(box_width=0.0),
        dict(samples=1),
        dict(samples=2.5),
    ):
        with pytest.raises(InvalidInput) as info:
            AdmissibilityCriteria(**bad)
        assert info.value.name == next(iter(bad))
    with pytest.raises(InvalidInput):
        check_admissible("reconstruction")


# --------------------------------------------------------------------------- mass law
def _random_admissible(count: int, seed: int) -> list[KneeGeometry]:
    """Admissible designs drawn uniformly in the default box (rejection sampling)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        points = rng.uniform([-0.04, -0.06], [0.04, 0.06], size=(4, 2))
        branch = KneeGeometry(*points).branch
        if branch == 0:
            continue
        g = KneeGeometry(*points, assembly=branch)
        if check_admissible(g).admissible:
            out.append(g)
    return out


def test_mass_law_keeps_66_51_kg_for_random_admissible_designs():
    rho_b, rho_d = M_B / SEED["l_b"], M_D / SEED["l_d"]
    for g in _random_admissible(4, seed=1403):
        masses = DEFAULT_MASS_LAW.masses(g)
        assert masses["bar_b_mass"] == pytest.approx(rho_b * g.l_b, rel=1e-15)
        assert masses["bar_d_mass"] == pytest.approx(rho_d * g.l_d, rel=1e-15)
        biped = g.load_biped()
        assert biped.mass == pytest.approx(TOTAL_MASS, abs=1e-9)
        model = biped.model
        for side in ("left", "right"):
            mass = {
                link: model.inertias[
                    model.frames[model.getFrameId(f"{side}_{link}")].parentJoint
                ].mass
                for link in ("thigh", "bar_b", "bar_d")
            }
            assert mass["bar_b"] == pytest.approx(rho_b * g.l_b, rel=1e-12)
            assert mass["bar_d"] == pytest.approx(rho_d * g.l_d, rel=1e-12)
            assert sum(mass.values()) == pytest.approx(THIGH_REVOLUTE, abs=1e-12)
        # the other choice: the seed's 7.5 kg thigh whatever the bars weigh
        kept = g.load_biped(mass_law=MassLaw(thigh_and_bars=None))
        extra = 2 * (rho_b * g.l_b + rho_d * g.l_d - M_B - M_D)
        assert kept.mass == pytest.approx(TOTAL_MASS + extra, abs=1e-9)
        assert abs(extra) > 1e-3  # the choice matters for these designs
    # the reconstruction keeps the seed's masses under either law
    rec = KneeGeometry.reconstruction()
    for law in (DEFAULT_MASS_LAW, SEED_MASSES):
        np.testing.assert_allclose(
            list(law.masses(rec).values()), [M_B, M_D, THIGH], rtol=0, atol=1e-15
        )


def test_mass_law_validation():
    with pytest.raises(InvalidInput):
        MassLaw(bar_b_density=-1.0)
    with pytest.raises(InvalidInput):
        MassLaw(thigh_and_bars=math.nan)
    with pytest.raises(InvalidInput) as info:
        MassLaw(thigh_and_bars=0.5).masses(KneeGeometry.reconstruction())
    assert "0.5 kg" in info.value.expected
    with pytest.raises(InvalidInput):
        KneeGeometry.reconstruction().xacro_arguments(mass_law="seed")


# --------------------------------------------------------------------------- descriptors
def test_the_reconstruction_descriptors_to_their_measured_precision():
    """The reconstruction's descriptors, to the precision they were measured at: the centre 13 mm above and 8 mm
    behind K_s; 1.9 / 7.4 / 14.7 mm less shortening at 0.2 / 0.6 / 1.0 rad; 0.543 rad of flexion
    for 3 cm against 0.492 rad; +5.8 % inertia about the hip."""
    d = knee_descriptors(KneeGeometry.reconstruction())
    assert d.shortening_flexions == (0.2, 0.6, 1.0)
    assert [round(v * 1000, 1) for v in d.shortening_deficit] == [1.9, 7.4, 14.7]
    assert round(d.flexion_for_target, 3) == 0.543
    assert round(d.single_axis_flexion_for_target, 3) == 0.492
    assert round(d.icr_at_extension[1] * 1000) == 13 and round(-d.icr_at_extension[0] * 1000) == 8
    assert round(100 * d.hip_inertia_change, 1) == 5.8
    assert 0 < d.max_lengthening < 0.001  # the leg first lengthens (by 0.13 mm)
    assert d.transmission_ratio_range == pytest.approx((0.6296, 0.8526), abs=1e-4)
    assert d.icr_path_length == pytest.approx(0.017616, abs=1e-6)
    row = d.as_row()
    assert row["shortening_deficit_0.6"] == d.shortening_deficit[1]
    assert row["hip_inertia_change"] == d.hip_inertia_change


def test_shortening_and_centre_against_the_pinocchio_models(fourbar, revolute):
    """Leg length foot to hip and the centre of rotation, from the loaded robots' frames and
    velocities (bipedknee.model.fourbar.instantaneous_center), against the closed form."""
    g = KneeGeometry.reconstruction()
    flexion = np.array([0.0, 0.2, 0.6, 1.0, 1.4])
    four_bar, single = leg_shortening(g, flexion), single_axis_shortening(flexion)
    for robot, expected in ((fourbar, four_bar), (revolute, single)):
        lengths = []
        for phi in flexion:
            points = robot.points(np.array([-phi, 0.1, -0.2, -0.3, 0.05]))
            lengths.append(np.linalg.norm(points["hip"] - points["left_foot"]))
        np.testing.assert_allclose(lengths[0] - np.array(lengths), expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        fb.center_over_flexion(fourbar, flexion), g.pose(flexion).icr, rtol=0, atol=1e-10
    )


def test_transmission_ratio_by_finite_differences(fourbar):
    """d alpha / d theta1 against a central difference of the motor joint's angle alpha1 in
    the Pinocchio tree, and against the torque map's first entry."""
    g = KneeGeometry.reconstruction()
    joint = fourbar.model.joints[fourbar.model.getJointId("left_bar_d_joint")].idx_q

    def alpha(theta1):
        return fourbar.configuration(np.array([theta1, 0.2, -0.1, -0.3, 0.1]))[joint]

    h = 1e-5
    for phi in (0.05, 0.5, 1.0, 1.45):
        ratio = g.pose(phi).transmission_ratio[0]
        difference = (alpha(-phi + h) - alpha(-phi - h)) / (2 * h)
        assert ratio == pytest.approx(difference, abs=1e-8)
        torque = fourbar.torque_map(np.array([-phi, 0.2, -0.1, -0.3, 0.1]))[0, 0]
        assert ratio == pytest.approx(torque, abs=1e-10)


def test_hip_inertia_by_hand():
    """Parallel-axis sums over thigh, shin and bars (seed section II, uniform-rod bars)."""
    revolute = 0.145 + 8.1 * 0.215**2 + 0.058 + 3.48 * (0.497 + 0.215) ** 2
    g = KneeGeometry.reconstruction()
    hip = np.array([0.0, 0.004 + 0.497])
    four_bar = 0.145 + 7.5 * 0.215**2 + 0.058 + 3.48 * (0.497 + 0.004 + 0.215) ** 2
    for mass, length, ends in (
        (M_B, SEED["l_b"], ("shin_pivot_b", "thigh_pivot_b")),
        (M_D, SEED["l_d"], ("shin_pivot_d", "thigh_pivot_d")),
    ):
        centre = (g.pivot(ends[0]) + g.pivot(ends[1])) / 2
        four_bar += mass * length**2 / 12 + mass * np.sum((centre - hip) ** 2)
    d = knee_descriptors(g)
    assert d.single_axis_hip_inertia == pytest.approx(revolute, rel=1e-12)
    assert d.hip_inertia == pytest.approx(four_bar, rel=1e-12)


def test_descriptors_follow_the_geometry():
    """Scaling every pivot and l_e about K_s scales the centre and its path and leaves the
    transmission ratio unchanged; the open variant's descriptors differ from the
    reconstruction's."""
    g = KneeGeometry.reconstruction()
    k = 0.5
    small = KneeGeometry(
        *(
            k * g.pivot(n)
            for n in ("shin_pivot_d", "shin_pivot_b", "thigh_pivot_b", "thigh_pivot_d")
        ),
        l_e=k * g.l_e,
    )
    a, b = knee_descriptors(g), knee_descriptors(small)
    np.testing.assert_allclose(b.icr_at_extension, k * np.array(a.icr_at_extension), atol=1e-15)
    assert b.icr_path_length == pytest.approx(k * a.icr_path_length, rel=1e-9)
    np.testing.assert_allclose(b.transmission_ratio_range, a.transmission_ratio_range, rtol=1e-12)
    # lighter bars: the hip inertia falls towards the single-axis leg's
    assert a.hip_inertia_change > b.hip_inertia_change > 0
    o = knee_descriptors(KneeGeometry.open_variant())
    assert o.icr_at_extension[0] < -0.017 and o.icr_at_extension[1] < 0.003
    assert o.flexion_for_target > a.flexion_for_target > a.single_axis_flexion_for_target
    assert o.single_axis_flexion_for_target == a.single_axis_flexion_for_target


def test_descriptors_refuse_a_knee_that_does_not_close():
    g = KneeGeometry.from_lengths(l_a=0.02, l_b=0.02, l_c=0.015, l_d=0.051, assembly=-1)
    with pytest.raises(InadmissibleKnee) as info:
        knee_descriptors(g)
    assert [v.check for v in info.value.violations] == ["range"]
    early = {"knee_range": (-0.9, 0.0), "flexions": (0.2, 0.6)}  # closes up to 0.977 rad
    d = knee_descriptors(g, **early)
    assert d.flexion_for_target < 0.9 and d.knee_range == (-0.9, 0.0)
    assert all(np.isfinite(list(d.as_row().values())))
    never = knee_descriptors(g, **early, target_shortening=0.5)
    assert never.flexion_for_target == math.inf
    with pytest.raises(InvalidInput) as info:
        knee_descriptors(g, knee_range=(-0.9, 0.0))  # 1.0 rad lies beyond the knee stop
    assert info.value.name == "flexions"
    with pytest.raises(InvalidInput) as info:
        knee_descriptors(KneeGeometry.reconstruction(), target_shortening=-0.01)
    assert info.value.name == "target_shortening"
