"""The diagnosis after a fit: verdict against the catalogue's tolerance, causes, changes."""

from __future__ import annotations

import math

import pytest

from design.rig import paper_rig, with_changes
from design.study.catalogue import load_catalogue
from design.study.diagnose import diagnose

NAMES = ["attachment.stretch", "attachment.damping"]


@pytest.fixture(scope="module")
def cat():
    return load_catalogue()


def _built(stretch, c1=0.01):
    return with_changes(paper_rig("table3"), stretch=stretch, **{"attachment.damping": c1})


def test_a_rig_well_inside_is_ok_and_gets_no_changes(cat):
    dg = diagnose(paper_rig("table3"), _built(0.32e-3, 0.018), NAMES, cat)
    assert dg.verdict == "ok" and not dg.options and dg.proposal is None
    assert dg.delta_margins[1] >= cat.tolerances.stretch
    assert math.isinf(dg.delta_margins[0])  # a slacker line keeps the isola (to Δ -> 0)
    # an open end is said as such, not as a margin of "none" (read as no margin at all)
    assert ("no lower end (the isola persists to the end of the scan); margin to the upper end "
            "of its interval") in dg.summary


@pytest.mark.slow
def test_a_margin_below_the_tolerance_is_tight_and_a_patch_fixes_it(cat):
    dg = diagnose(paper_rig("table3"), _built(0.37e-3), NAMES, cat)
    assert dg.verdict == "tight"
    assert 0 < dg.delta_margins[1] < cat.tolerances.stretch
    p = dg.proposal
    assert p is not None and p.kind == "patches" and p.change.startswith("remove")
    assert min(p.delta_margins) >= cat.tolerances.stretch and p.margin > dg.margin_fitted
    assert p.bench["tests"][0]["direction"] == "up" and p.bench["start_hz"] > 20


@pytest.mark.slow
def test_a_rig_outside_says_why_and_every_kind_of_change_is_offered(cat):
    dg = diagnose(paper_rig("table3"), _built(0.40e-3, 0.012), NAMES, cat)
    assert dg.verdict == "outside" and dg.delta_margins is None and dg.margin_fitted < 0
    assert dg.causes[0]["param"] == "attachment.stretch"  # the stretch moved it, not c1
    assert dg.causes[0]["margin_change"] < -0.5
    kinds = {o.kind for o in dg.options if o.ok}
    assert kinds == {"patches", "force", "line"}
    force = next(o for o in dg.options if o.kind == "force")
    assert force.rig.shaker.force < 1.8  # γ ∝ F² was above its interval
    assert force.margin > 0.5
    assert "stretch moved from 0.3 to 0.4 mm" in dg.summary
    js = dg.to_json()
    assert js["proposal"]["meets_tolerance"] and js["options"][0]["bench_test"]


def test_a_direct_rig_is_diagnosed_in_its_own_terms():
    """Direct lines: the pre-tension is l0, moved by micrometres. The table had no d_w to
    print (a TypeError), and the moves read '34 -> 34 mm (-0.0 %)'."""
    from design.report.identify import diagnosis_lines
    from design.rig import paper_rig, with_changes

    rig = paper_rig("table1")
    a = rig.attachment
    fitted = with_changes(rig, **{"attachment.free_length": a.free_length - 2e-6})
    text = "\n".join(diagnosis_lines(diagnose(rig, fitted, ["attachment.free_length"])))
    assert "free_length: 33.997 -> 33.995 mm (-0.0059 %)" in text
    assert "l0 mm" in text and "Δ mm" not in text and "l0 tolerance" in text
