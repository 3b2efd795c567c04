"""The verdict matrix (:mod:`bipedknee.study.verdict_matrix`) from a tiny hand-made table of
claims: each cell's verdict and range by hand, what holds and what flips, the paragraph and the
JSON record; the claims are written here directly, not computed from a study."""

from __future__ import annotations

import json
import math

import pytest

from bipedknee.exceptions import InvalidInput
from bipedknee.study.claims import FOURBAR, REVOLUTE, Claim
from bipedknee.study.verdict_matrix import Cell, cell, verdict_matrix


def claim(key: str, verdict: str, values: dict | None = None) -> Claim:
    return Claim(key, f"the seed's {key} claim", verdict, "by hand", values or {})


def relative(*percent: float) -> dict:
    return {"relative_difference_percent": list(percent)}


#: Two claims under three variants: the cost claim holds under the baseline, holds partly under
#: "wet" and does not hold under "high"; the stability claim does not hold anywhere. "high" has no
#: stability claim at all (untested there).
TABLE = {
    "baseline": [
        claim("cost", "holds", relative(-12.0, -4.0, -8.0)),
        claim("stability", "does not hold", relative(-3.0, -1.0)),
    ],
    "wet": [
        claim("cost", "partly", relative(-2.0, 3.0, float("nan"))),
        claim("stability", "does not hold", relative(-2.0)),
    ],
    "high": [claim("cost", "does not hold", relative(5.0, 5.0))],
}


def test_each_cell_is_the_verdict_and_the_range_of_its_differences():
    matrix = verdict_matrix(TABLE, {"wet": "friction_coefficient=0.5"})
    assert matrix.claims == ("cost", "stability") and matrix.baseline == "baseline"
    assert matrix.variants == ("baseline", "wet", "high")
    assert matrix.cells[("cost", "baseline")] == Cell(
        "holds", -12.0, -4.0, "holds (-12.0 to -4.0 %)"
    )
    wet = matrix.cells[("cost", "wet")]  # the NaN is left out of the range
    assert (wet.low, wet.high, wet.text) == (-2.0, 3.0, "partly (-2.0 to +3.0 %)")
    assert matrix.cells[("cost", "high")].text == "does not hold (+5.0 %)"  # one value: no range
    assert matrix.cells[("stability", "high")] == Cell("untested", None, None, "-")
    assert matrix.statements["cost"] == "the seed's cost claim"


def test_what_holds_everywhere_and_what_flips():
    matrix = verdict_matrix(TABLE, {"wet": "friction_coefficient=0.5"})
    assert matrix.stable() == {}  # stability is untested under "high"
    assert matrix.flips() == {
        "cost": [("wet", "partly"), ("high", "does not hold")],
        "stability": [("high", "untested")],
    }
    text = matrix.paragraph()
    assert (
        "cost flips: holds under baseline, but does not hold under high; partly under wet "
        "(friction_coefficient=0.5) (2 of 2 other variants)." in text
    )
    assert text.endswith("stability holds under none of the 3 variants.")
    assert "No verdict flips" not in text


def test_one_stable_verdict_and_one_variant():
    two = {k: v for k, v in TABLE.items() if k != "high"}
    matrix = verdict_matrix(two)
    assert matrix.stable() == {"stability": "does not hold"}
    assert "The same verdict under every variant (2 run): stability does not hold." in (
        matrix.paragraph()
    )
    alone = verdict_matrix({"baseline": TABLE["baseline"]})
    assert alone.flips() == {}
    assert alone.paragraph().startswith("Only one variant (baseline) was run: nothing can flip.")
    nothing = verdict_matrix(
        {"a": [claim("cost", "does not hold")], "b": [claim("cost", "partly")]}
    )
    assert nothing.paragraph().endswith("No claim holds under any of the 2 variants.")


def test_the_share_and_template_cells():
    """The stance-leg share shows both robots' shares; the template its relative utilisation
    (0.6 against 0.8: -25 %) and the four-bar's u."""
    share = cell(claim("stance_leg_share", "partly", {REVOLUTE: [55.0, 58.0], FOURBAR: [61.0]}))
    assert share == Cell("partly", None, None, "partly (rev 55.0 to 58.0 %, 4b 61.0 %)")
    template = cell(claim("template", "holds", {FOURBAR: {"u": 0.6}, REVOLUTE: {"u": 0.8}}))
    assert template.low == template.high == pytest.approx(-25.0)
    assert template.text == "holds (-25.0 %, u 0.60)"
    assert cell(claim("template", "holds", {FOURBAR: {"u": math.nan}})).text == "holds"
    assert cell(claim("cost", "untested", relative(1.0))) == Cell(
        "untested", None, None, "untested"
    )


def test_the_record_is_json_and_no_variant_is_an_error():
    matrix = verdict_matrix(TABLE)
    data = json.loads(json.dumps(matrix.to_dict()))
    assert data["variants"] == ["baseline", "wet", "high"]
    assert data["cells"]["cost"]["wet"] == {
        "verdict": "partly",
        "low": -2.0,
        "high": 3.0,
        "text": "partly (-2.0 to +3.0 %)",
    }
    assert data["paragraph"] == matrix.paragraph()
    with pytest.raises(InvalidInput) as info:
        verdict_matrix({})
    assert info.value.name == "claims"
