"""The best four-bar of the default design search shipped as package data
(:mod:`bipedknee.study.shipped_design`): read as data, an admissible robot, from the defaults."""

from __future__ import annotations

import json

import numpy as np
import pytest

import bipedknee as bk
from bipedknee.exceptions import StudyError
from bipedknee.model.knee_admissibility import check_admissible
from bipedknee.model.knee_geometry import DEFAULT_MASS_LAW, KneeGeometry
from bipedknee.study import design, shipped_design
from bipedknee.study.design_folder import is_xacro_arguments


def test_the_shipped_design_is_an_admissible_four_bar_of_the_seed_s_mass():
    found = shipped_design.shipped_design()
    assert found.knee == "fourbar" and is_xacro_arguments(found.arguments)
    robot = bk.load_biped("fourbar", **found.arguments)
    # the knee read back from the loaded model (not from the arguments) passes every criterion
    geometry = KneeGeometry.from_biped(robot)
    verdict = check_admissible(geometry)
    assert verdict.admissible, verdict
    # the mass law moves mass between the thigh and the bars of a leg: the robot keeps the
    # seed's 66.51 kg, and its masses are those the law gives its pivots (regenerable)
    np.testing.assert_allclose(robot.mass, 66.51, atol=1e-9)
    again = geometry.xacro_arguments(DEFAULT_MASS_LAW)
    for name, value in found.arguments.items():
        np.testing.assert_allclose(again[name], value, rtol=1e-9, atol=1e-12, err_msg=name)


def test_the_shipped_design_records_the_default_search_that_found_it():
    provenance = shipped_design.shipped_design().provenance
    assert provenance["command"] == "bipedknee design"
    assert provenance["date"].startswith("2026-")
    options = provenance["options"]
    assert tuple(options["speeds"]) == tuple(design.DEFAULT_SPEEDS)
    assert options["designs"] == design.DEFAULT_DESIGNS
    assert options["refine"] == design.DEFAULT_REFINE
    assert options["refine_evaluations"] == design.DEFAULT_REFINE_EVALUATIONS
    assert options["options"] == {}  # the seed's cubic, every gait option at its default
    assert "relative to the single-axis robot" in provenance["objective"]


@pytest.mark.parametrize(
    "document, reason",
    [
        ([], "not a shipped design"),
        ({"format": "other"}, "not a shipped design"),
        ({"format": shipped_design.FORMAT, "knee": "kangaroo"}, "knee"),
        ({"format": shipped_design.FORMAT, "knee": "fourbar", "arguments": {"l_e": "0.1"}},
         "not xacro arguments"),
        ({"format": shipped_design.FORMAT, "knee": "fourbar", "arguments": {}},
         "not xacro arguments"),
        ({"format": shipped_design.FORMAT, "knee": "fourbar", "arguments": {"l_e": 0.004}},
         "no provenance"),
    ],
)  # fmt: skip
def test_a_document_that_is_not_a_shipped_design_is_refused(document, reason):
    with pytest.raises(StudyError, match=reason):
        shipped_design.design_of(json.loads(json.dumps(document)))
