"""Coarse steps leave a branch before its end: the stepped-sine model lets the data say so.

The data here are time integrations of Eq. (1) with the lines' exact law (the lumped
stepped-sine engine), a model the fit's harmonic balance did not make. Near the end of the
detached curve's lower branch its basin shrinks, and a 0.5 Hz step can leave it while the
orbit it steps to is still stable (stepmodel's module docstring, "early departures").
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from design.rig import paper_rig, with_changes
from design.study.identify import fit_sweeps
from design.study.measured import simulate_measurement
from design.study.stepmodel import StepModel

TRUTH = {"attachment.stretch": 0.32e-3, "attachment.damping": 0.012}


@pytest.fixture(scope="module")
def truth():
    return with_changes(paper_rig("table3"), **TRUTH)


def _lumped(rig, sweeps, noise=0.0, seed=1, labels=None):
    return simulate_measurement(rig, sweeps, model="lumped", force="exact", noise=noise,
                                seed=seed, labels=labels)


def _up_jump(pred):
    (j,) = [j for j in pred.jumps if j["from_branch"] == "detached"]
    return j


def test_a_half_hertz_step_leaves_the_lower_branch_early_and_the_model_follows(truth):
    data = _lumped(truth, [(24.0, 30.0, 0.5, "ramp")], labels=["b"])
    f, acc = data.sweeps[0].f_hz, data.sweeps[0].acc
    i = int(np.flatnonzero(np.isclose(f, 29.5))[0])
    # the time integration is on the main curve at 29.5 Hz, 7.6 times the lower branch
    assert acc[i] > 5 * acc[i - 1]
    model = StepModel(truth, data, labels="mhb:exact")
    pred = model.predict({})
    j = _up_jump(pred)
    # the lower branch is still stable at 29.5 Hz: its end lies within the next half step
    assert 29.5 < j["f_model_hz"] < 30.0
    assert j["early"] and j["f_before_hz"] == 29.0 and j["f_hz"] == 29.5
    assert pred.branch[i] == "main"
    # the first harmonic alone (no Corrections) is 1-2.5 % off on the main curve
    assert abs(math.log(pred.acc[i] / acc[i])) < 0.025
    # the model without early departures sits on the lower branch there: a factor 6 off
    model.early = False
    old = model.predict({})
    assert old.branch[i] == "detached" and abs(math.log(old.acc[i] / acc[i])) > 1.5
    assert not _up_jump(old)["early"] and _up_jump(old)["f_hz"] == 30.0


def test_a_tenth_of_a_hertz_step_stays_to_the_end_and_no_early_jump_is_made(truth):
    data = _lumped(truth, [(29.0, 30.0, 0.1, "ramp")], labels=["b"])
    f = data.sweeps[0].f_hz
    pred = StepModel(truth, data, labels="mhb:exact").predict({})
    j = _up_jump(pred)
    # the step from 29.4 to 29.5 Hz ends within a step of the branch's end and stays on it
    assert 29.5 < j["f_model_hz"] < 29.6
    assert not j["early"] and j["f_before_hz"] == 29.5 and j["f_hz"] == 29.6
    i = int(np.flatnonzero(np.isclose(f, 29.5))[0])
    assert pred.branch[i] == "detached"
    assert abs(math.log(pred.acc[i] / data.sweeps[0].acc[i])) < 0.01


@pytest.mark.slow
def test_coarse_sweeps_give_an_interval_that_holds_the_damping(truth):
    """Notebook 04's coarse sweeps (1, 0.5 and 1 Hz steps, 58 points, 2 % noise). Without
    early departures the fit explained sweep (b)'s early jump by moving the branch's end:
    c₁ 0.0086, 95 % 0.0061-0.0101 against the true 0.012 (5 of 5 noise seeds missed it)."""
    rig = paper_rig("table3")
    data = _lumped(truth, [(15.0, 40.0, 1.0, "rest"), (24.0, 32.0, 0.5, "ramp"),
                           (29.0, 15.0, 1.0, "ramp")], noise=0.02, seed=1,
                   labels=["a", "b", "c"])
    fit = fit_sweeps(rig, data)
    for name, value in TRUTH.items():
        lo, hi = fit.params[name].ci
        assert (lo is None or lo <= value) and (hi is None or value <= hi), (name, lo, hi)
    # Δ is pinned to ±1 µm; c₁ is not determined by steps this coarse, and it says so
    lo, hi = fit.params["attachment.stretch"].ci
    assert hi - lo < 3e-6
    assert not fit.params["attachment.damping"].determined
    assert any(j.get("early") for j in fit.jumps_fitted)
