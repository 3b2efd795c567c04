"""The fair verdict across gait families: the words that say whether an
advantage of the four-bar exists in every family, in none or only inside one, on constructed
answers, and the reading of a comparison folder as data."""

from __future__ import annotations

import json

import pytest

import bipedknee as bk
from bipedknee.study.family_verdict import (
    FamilyAnswer,
    family_label,
    family_verdict,
    read_comparison,
    searched_and_evaluated,
)


def test_the_family_verdict_in_words():
    """Constructed answers: an advantage in the cubic only is called an artefact of the family;
    one in none or in all families is said so."""

    def answer(gains, **options):
        rows = [
            {"speed": 0.6 + 0.4 * k, "gain_single_axis": g, "gain_axis_at_icr": g + 0.01}
            for k, g in enumerate(gains)
        ]
        return FamilyAnswer.of("x", {}, options, rows)

    cubic, free = answer([0.97, 0.98, 0.99]), answer([1.02, 1.03, 1.01], family="free")
    text = family_verdict([cubic, free]).text
    assert "only inside the seed's cubic, not in the other 1 family" in text
    assert "artefact of the family" in text and "mean -2.00 %" in text and "mean +2.00 %" in text
    assert "Free trajectory (direct collocation, 20 intervals" in text  # a sentence's start
    text = family_verdict([free, answer([1.1, 1.2, 1.3], bezier_degree=8)]).text
    assert "In none of the 2 families does the best four-bar need less energy" in text
    text = family_verdict([cubic, answer([0.9, 0.9, 0.9], bezier_degree=8)]).text
    assert (
        "In every one of the 2 families the best four-bar needs less energy than the best" in text
    )
    verdict = family_verdict([cubic, free])
    assert verdict.speeds == (0.6, 1.0, 1.4)
    with pytest.raises(bk.InvalidInput):
        family_verdict([])


def test_family_labels_and_the_searched_family():
    assert family_label({}) == "the seed's cubic"
    assert family_label({"bezier_degree": 8}) == "Bezier degree 8"
    assert family_label({"family": "free", "free_intervals": 12}) == (
        "free trajectory (direct collocation, 12 intervals refined up to 80, torque-rate weight "
        "1e-05 lowered towards 1e-08 on each mesh, from the seed's cubic gaits)"
    )
    before = {"family": "free", "free_intervals": 12, "free_alternate": False}
    assert "lowered towards 1e-08 on the first mesh," in family_label(before)
    single = {"free_refine": False, "free_weight_continuation": False}
    assert family_label({"family": "free", "free_intervals": 12, **single}) == (
        "free trajectory (direct collocation, 12 intervals, torque-rate weight 1e-05, from the "
        "seed's cubic gaits)"
    )
    same = searched_and_evaluated({"bezier_degree": 8}, {"bezier_degree": 8})
    assert same == "Designs searched and gaits compared at the same gait options: Bezier degree 8."
    other = searched_and_evaluated({"bezier_degree": 8}, {"bezier_degree": 8, "family": "free"})
    assert other.startswith("Designs searched at Bezier degree 8; their gaits re-evaluated at free")
    assert "The designs were not searched at free trajectory" in other
    with pytest.raises(bk.UnknownParameter):
        family_label({"degree": 8})


def _folder(tmp_path, rows, options=None, searched=None):
    folder = tmp_path / "c"
    folder.mkdir(exist_ok=True)
    record = {"options": options or {}, "searched_options": searched or {}}
    (folder / "compare.json").write_text(json.dumps(record))
    (folder / "comparison.json").write_text(json.dumps(rows))
    return folder


def test_a_comparison_folder_is_read_as_data(tmp_path):
    rows = [{"speed": 1.0, "gain_single_axis": 1.1, "gain_axis_at_icr": 1.02}]
    folder = _folder(tmp_path, rows, {"family": "free"})
    answer = read_comparison(folder)
    assert answer.rows == tuple(rows) and answer.options == {"family": "free"}
    assert answer.mean("gain_single_axis") == pytest.approx(1.1, rel=1e-15)
    assert answer.counts("gain_single_axis") == (0, 1) and not answer.advantage("gain_single_axis")
    verdict = family_verdict([folder])
    assert verdict.speeds == (1.0,) and "+10.00 %" in verdict.text
    for bad in ([{"speed": 1.0}], [{"speed": 1.0, "gain_single_axis": "x",
                                    "gain_axis_at_icr": 1.0}], {"rows": 1}):  # fmt: skip
        folder = _folder(tmp_path, bad)
        with pytest.raises(bk.StudyError):
            read_comparison(folder)
    (folder / "compare.json").unlink()
    with pytest.raises(bk.StudyError, match="not a finished comparison"):
        read_comparison(folder)
    with pytest.raises(bk.InvalidInput, match="beside"):
        read_comparison(3)


def test_a_family_without_a_common_speed_is_said_so():
    walking = FamilyAnswer.of("a", {}, {}, [
        {"speed": 1.0, "gain_single_axis": 1.1, "gain_axis_at_icr": 1.0}])  # fmt: skip
    verdict = family_verdict([walking, FamilyAnswer.of("b", {}, {"family": "free"}, [])])
    assert "Free trajectory (direct collocation" in verdict.text
    assert "no speed where all three robots walk" in verdict.text
    assert verdict.speeds == () and "In none of the 1 families" in verdict.text
    assert len(verdict.blocks()) == 2  # the paragraph and the table of families, no speed table
