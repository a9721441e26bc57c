"""Measured data back into the design: the stepped-sine model, compare and the sweep fit.

Synthetic data here come from the fit's own model (``predicted_sweeps``) where a test is
about the handling of the data (outliers, missing steps, unsettled steps, one sweep, a force
that varies, temperatures); the accuracy against independent models (time integration of
Eq. (1), Drake) is in test_identify_accuracy.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from design.physics.params import rig_params
from design.physics.response import Scale, hb_stepped_sine, rig_frc
from design.rig import paper_rig, with_changes
from design.simulation.stepped import step_frequencies
from design.study.identify import compare, fit_sweeps, noise_scale, predicted_sweeps
from design.study.measured import MeasuredData, Sweep, _perturb
from design.study.stepmodel import MonodromyLabels, StepModel, labelled_inner_curve

TRUTH = {"attachment.stretch": 0.32e-3, "attachment.damping": 0.012}
SWEEPS = [(15.0, 40.0, 0.25, "high"), (24.0, 32.0, 0.2, "low"), (29.0, 15.0, 0.25, "low")]
FAST = {"profile": False, "starts": 1, "screen": 4}  # where intervals and basins are not tested


@pytest.fixture(scope="module")
def truth():
    return with_changes(paper_rig("table3"), **TRUTH)


@pytest.fixture(scope="module")
def clean(truth):
    return predicted_sweeps(truth, SWEEPS, labels=["a", "b", "c"])


def _noisy(data, seed=1, noise=0.02, outliers=0, missing=0):
    sw, notes = _perturb(data.sweeps, np.random.default_rng(seed), noise, 0.0, outliers, 3.0,
                         missing)
    return MeasuredData(sw, notes=notes)


def _inside(p, truth_value):
    lo, hi = p.ci
    return (lo is None or lo <= truth_value) and (hi is None or truth_value <= hi)


# ----------------------------------------------------------------------------------------
# The model
# ----------------------------------------------------------------------------------------

@pytest.mark.slow
def test_first_harmonic_model_is_the_stepped_sine_on_the_branches(table3):
    """With the first harmonic only and Floquet labels the vectorised model is
    hb_stepped_sine (the analytical stepped sine on the plotted FRC) at every step: same
    branch, same jump frequency, amplitudes within hb_stepped_sine's interpolation (2e-4)."""
    rp = rig_params(table3)
    fr = rig_frc(rp, 10, 45, floquet=True)
    sweeps = []
    for lab, (a, b) in zip("abc", ((15, 40), (24, 32), (29, 15))):
        f = step_frequencies(a, b, 0.1)
        pr = hb_stepped_sine(fr, rp, f, floquet=True)
        sweeps.append((lab, f, np.array([s["acc"] for s in pr["steps"]]), pr["jumps"]))
    data = MeasuredData([Sweep(lab, f, a) for lab, f, a, _ in sweeps])
    pred = StepModel(table3, data, labels="floquet").predict({})
    assert pred.start == ["main", "detached_lower", "detached_lower"]
    want_acc = np.concatenate([a for _, _, a, _ in sweeps])
    assert np.max(np.abs(pred.acc / want_acc - 1)) < 2e-4
    got = {j["sweep"]: j["f_hz"] for j in pred.jumps}
    want = {lab: jj[0]["f_hz"] for lab, _, _, jj in sweeps}
    assert got == want  # a 36.5 (Neimark-Sacker, main), b 30.0 (NS), c 22.6 (fold) for Floquet


@pytest.mark.parametrize("c1", [0.008, 0.012, 0.024])
def test_monodromy_labels_put_the_neimark_sacker_points_where_shooting_does(c1):
    """The monodromy of the multi-harmonic orbit (cubic law, H = 7) against Newton shooting
    with Floquet multipliers: the lower branch's and the main curve's Neimark-Sacker points
    within 0.01 Hz (shooting bisects to 0.003 Hz); the slow flow misses the lower branch's by
    up to 1.7 Hz at light damping (c1 = 0.008: 27.8 against 29.5 Hz)."""
    rig = with_changes(paper_rig("table3"), stretch=0.32e-3, **{"attachment.damping": c1})
    rp = rig_params(rig)
    sc = Scale.of(rp)
    fq = labelled_inner_curve(rp.dimensionless, "floquet_ns", sc, 600, (13.0, 42.0))
    lab = MonodromyLabels(rig, "cubic")
    lab.window_hz = (13.0, 42.0)
    ic, unstable = lab.boundaries(rp.dimensionless, sc, None)
    assert ic.stable_hz[1] == pytest.approx(fq.stable_hz[1], abs=0.01)
    assert ic.main_jump.f_hz == pytest.approx(fq.main_jump.f_hz, abs=0.01)
    assert ic.jumps["up"].kind == "neimark_sacker" and ic.jumps["down"].kind == "fold"
    assert unstable[0] == pytest.approx(ic.main_jump.Omega, abs=1e-12)


def test_cached_labels_do_not_depend_on_which_point_of_their_cell_came_first(truth):
    """The labels of the lines' exact law are cached per cell of parameters rounded to six
    digits. They were computed from the first caller's exact inputs, so the entry depended
    on the history: here the bands differ in the 11th digit by the order of the calls; at
    points a finite-difference step apart a noisy Table 3 fit's predicted jump was 29.49999962
    or 29.50001467 Hz, which put a measured 29.5 Hz step on one branch or the other and
    changed the fit's cost at its own x̂ by 325 in Δχ² during its profile."""
    from design.study.inputs import model_inputs
    from design.study.stepmodel import label_key, params_of

    v1 = model_inputs(truth)
    v2 = dict(v1, **{"attachment.stretch": v1["attachment.stretch"] * (1 + 1e-7)})
    (p1, s1), (p2, s2) = params_of(truth, v1), params_of(truth, v2)
    assert p1 != p2 and label_key(p1, s1) == label_key(p2, s2)  # one cell
    first, second = MonodromyLabels(truth, "exact"), MonodromyLabels(truth, "exact")
    for lab in (first, second):
        lab.window_hz = (13.0, 42.0)
    first.boundaries(p1, s1, v1)
    a, _ = first.boundaries(p2, s2, v2)
    b, _ = second.boundaries(p2, s2, v2)
    assert a.stable_hz == b.stable_hz and a.main_jump.f_hz == b.main_jump.f_hz


def test_the_converged_balance_inner_curve_plugs_in_as_a_label_source(truth, clean):
    """``inner_curve(method="mhb")`` (the converged multi-harmonic balance, exact law) as the
    label source: the same prediction as the monodromy labels, jump for jump."""
    from design.physics import response

    if "mhb" not in response.METHODS:
        pytest.skip("inner_curve has no method 'mhb' in this tree")
    data = _noisy(clean, noise=0.01)
    a = StepModel(truth, data, labels="inner_curve:mhb").predict({})
    b = StepModel(truth, data, labels="mhb:exact").predict({})
    assert [(j["sweep"], j["f_hz"]) for j in a.jumps] == [(j["sweep"], j["f_hz"]) for j in b.jumps]
    assert np.array_equal(a.slot, b.slot)


def test_noise_scale_reads_the_scatter_of_the_sweeps(clean):
    assert noise_scale(clean) < 2e-3  # smooth curves: second differences only
    assert noise_scale(_noisy(clean, noise=0.02)) == pytest.approx(0.02, rel=0.2)


# ----------------------------------------------------------------------------------------
# Compare
# ----------------------------------------------------------------------------------------

def test_compare_puts_points_on_their_branches_and_sees_the_isola(truth, clean):
    data = _noisy(clean, noise=0.01)
    res = compare(truth, data)
    js = res.to_json()
    assert set(js) >= {"points", "jumps_measured", "jumps_predicted", "isola_observed",
                       "isola_observed_hz"}
    assert set(js["points"][0]) >= {"sweep", "f_hz", "acc", "branch", "rel_error"}
    b = [p for p in js["points"] if p["sweep"] == "b"]
    assert all(p["branch"] == "detached" for p in b if 24.5 <= p["f_hz"] <= 29.4)
    assert all(p["branch"] == "main" for p in js["points"] if p["sweep"] == "a" and p["f_hz"] < 30)
    assert js["isola_observed"] is True
    assert all(r["on_prediction"] for r in js["isola_runs"])
    lo, hi = js["isola_observed_hz"]
    assert 23.4 <= lo <= 24.2 and 29.2 <= hi <= 29.6  # the truth's stable lower branch 23.5-29.6
    assert {j["sweep"] for j in js["jumps_measured"]} == {"a", "b", "c"}
    assert {(j["sweep"], j["from_branch"], j["to_branch"]) for j in js["jumps_measured"]} >= {
        ("b", "detached", "main"), ("c", "detached", "main")}
    assert len(js["jumps_predicted"]) == 3


def test_a_settled_step_just_past_the_loss_of_stability_is_on_its_orbit(truth, clean):
    """Sweep a drops off the main curve where the main curve loses stability (a Neimark-
    Sacker point). Put the steps after the drop back on the main curve's (now unstable)
    orbit, marked settled, as a sweep whose dwell is too short to see the slow departure
    does: compare puts them on the main curve, flagged, up to 0.5 Hz past the last stable
    step (further: on no branch), and the isola's observation is as before. The same
    amplitude after the sweep has dropped to the main curve's lower branch is on none."""
    base = compare(truth, clean)
    pred = base.prediction
    a_rows = [k for k, p in enumerate(base.points) if p["sweep"] == "a"]
    drop = next(j for j in base.jumps_predicted if j["sweep"] == "a" and j["direction"] == "down")
    i = next(n for n, k in enumerate(a_rows) if base.points[k]["f_hz"] == drop["f_hz"])

    def high_orbit(n):  # the unstable upper orbit of the main curve at sweep a's step n
        k = a_rows[n]
        amp = [float(pred.A[k, j]) for j in range(3)
               if pred.slots[k][j] == "main_high" and not pred.stable[k, j]]
        assert len(amp) == 1
        return amp[0]

    def rows_with(steps):
        sweeps = [Sweep(s.label, s.f_hz.copy(), s.acc.copy()) for s in clean.sweeps]
        for n, factor in steps.items():
            sweeps[0].acc[n] = high_orbit(n) * factor
        res = compare(truth, MeasuredData(sweeps))
        return res, [p for p in res.points if p["sweep"] == "a"]

    assert not any(p["past_stability_loss"] for p in base.points)
    step = clean.sweeps[0].f_hz[1] - clean.sweeps[0].f_hz[0]
    assert step == pytest.approx(0.25)
    res, rows = rows_with({i: 1.003})
    assert rows[i]["branch"] == "main" and rows[i]["past_stability_loss"]
    assert rows[i]["rel_error"] == pytest.approx(0.003, abs=1e-9)
    assert res.isola_observed_hz == base.isola_observed_hz
    # 0.25, 0.5 and 0.75 Hz past the last stable step on the upper branch
    _, rows = rows_with({i: 1.0, i + 1: 1.0, i + 2: 1.0})
    assert [rows[n]["past_stability_loss"] for n in (i, i + 1, i + 2)] == [True, True, False]
    assert rows[i + 2]["branch"] == "none"
    # after the drop to the lower branch, the upper orbit's amplitude is no delay: a jump back
    _, rows = rows_with({i + 1: 1.0})
    assert rows[i + 1]["branch"] == "none" and not rows[i + 1]["past_stability_loss"]


def test_compare_with_a_rig_slightly_off_observes_the_isola_and_says_it_is_off(clean):
    """The data show the isola whether the file predicts its amplitude or not: against the
    file's Δ = 0.30 mm the lower-branch points of the 0.32 mm rig are 15-37 % from the
    file's branch (beyond the 5 % tolerance), observed but not on the prediction."""
    res = compare(paper_rig("table3"), clean)
    assert res.isola_observed
    assert not any(p["branch"] == "detached" for p in res.points)
    assert {r["sweep"] for r in res.isola_runs} == {"b", "c"}
    for r in res.isola_runs:
        assert not r["on_prediction"] and res.tolerance < r["max_rel_error"] < 1.0
    b = [p for p in res.points if p["sweep"] == "b" and 24.5 <= p["f_hz"] <= 29.4]
    assert all(p["nearest_branch"] == "detached" for p in b)
    lo, hi = res.isola_observed_hz
    assert lo <= 24.5 and 29.0 <= hi < 29.6


def test_compare_with_a_rig_far_off_sees_no_isola_and_says_why(clean):
    far = with_changes(paper_rig("table3"), stretch=0.2e-3)
    res = compare(far, clean)
    assert not res.isola_observed and res.isola_observed_hz is None
    assert sum(p["branch"] == "none" for p in res.points) > 50


# ----------------------------------------------------------------------------------------
# The fit: handling of real data (point 8)
# ----------------------------------------------------------------------------------------

def _check_fit(fit, truth_values=TRUTH, delta_tol=0.01e-3):
    d = fit.params["attachment.stretch"]
    assert abs(d.value - truth_values["attachment.stretch"]) < delta_tol
    for n, v in truth_values.items():
        assert _inside(fit.params[n], v), (n, fit.params[n])


@pytest.mark.slow
def test_fit_recovers_the_rig_from_noisy_sweeps_and_reports_c1_as_barely_determined(clean):
    fit = fit_sweeps(paper_rig("table3"), _noisy(clean))
    _check_fit(fit)
    js = fit.to_json()
    assert set(js) >= {"params", "correlation", "residual_rms", "points_used", "jumps_measured",
                       "jumps_fitted", "isola_observed", "fitted_rig"}
    assert set(js["params"]["attachment.stretch"]) >= {"value", "ci", "nominal", "unit"}
    assert js["params"]["attachment.stretch"]["determined"]
    assert not js["params"]["attachment.damping"]["determined"]  # stepped sines barely see c1
    assert any("ring-down" in n for n in fit.notes)
    assert fit.residual_rms == pytest.approx(0.02, rel=0.25)
    assert js["isola_observed"] and len(js["jumps_fitted"]) == 3
    assert fit.fitted.attachment.stretch == pytest.approx(fit.params["attachment.stretch"].value)


def test_a_fit_with_another_law_than_the_simulating_model_says_so(clean):
    data = MeasuredData(_noisy(clean).sweeps, notes={"model": "lumped", "force": "cubic"})
    fit = fit_sweeps(paper_rig("table3"), data, **FAST)
    assert any("--law cubic" in n and "c1" in n for n in fit.notes)
    fit = fit_sweeps(paper_rig("table3"), data, law="cubic", **FAST)
    assert not any("provenance says" in n for n in fit.notes)


def test_outliers_are_dropped_and_listed(clean):
    data = _noisy(clean, outliers=4, seed=3)
    fit = fit_sweeps(paper_rig("table3"), data, **FAST)
    _check_fit_values(fit)
    dropped = {(o["sweep"], o["f_hz"]) for o in fit.to_json()["outliers"]}
    assert {tuple(o) for o in data.notes["outliers"]} <= dropped


def _check_fit_values(fit, delta_tol=0.01e-3):
    assert abs(fit.params["attachment.stretch"].value - TRUTH["attachment.stretch"]) < delta_tol


def test_missing_steps_do_not_matter(clean):
    data = _noisy(clean, missing=40, seed=4)
    assert data.n_points == clean.n_points - 40
    _check_fit_values(fit_sweeps(paper_rig("table3"), data, **FAST))


@pytest.mark.slow
def test_unsettled_steps_weigh_less(clean):
    """Steps marked settled = false, 25 % off: down-weighted (0.3), they move Δ less than
    the same steps marked settled."""
    data = _noisy(clean, seed=5)
    rng = np.random.default_rng(6)
    bad = []
    for s in data.sweeps:
        k = rng.choice(s.n, size=4, replace=False)
        s.acc[k] *= 1.25
        bad.append(k)
    settled = fit_sweeps(paper_rig("table3"), data, **FAST)
    for s, k in zip(data.sweeps, bad):
        s.settled[k] = False
    unsettled = fit_sweeps(paper_rig("table3"), data, **FAST)
    assert unsettled.model.points.weight.min() == pytest.approx(0.3)
    err = [abs(f.params["attachment.stretch"].value - TRUTH["attachment.stretch"])
           for f in (settled, unsettled)]
    assert err[1] <= err[0]
    _check_fit_values(unsettled)


@pytest.mark.slow
def test_a_sweep_entirely_on_the_main_curve_is_enough_for_the_stretch(truth):
    data = _noisy(predicted_sweeps(truth, [(15.0, 40.0, 0.2, "high")]), seed=7)
    fit = fit_sweeps(paper_rig("table3"), data)
    assert fit.params["attachment.stretch"].determined
    _check_fit(fit, delta_tol=0.02e-3)
    assert not fit.isola_observed


def test_force_varying_from_step_to_step_is_used_per_point(truth):
    """force_n varies by 5 % from step to step (γ ∝ F²; the acceleration ∝ F): the fit
    that uses it per point recovers the rig; one that takes the rig's F at every step is
    several times worse."""
    rng = np.random.default_rng(8)
    specs = SWEEPS[1:]
    forces = [truth.shaker.force * np.exp(0.05 * rng.standard_normal(
        step_frequencies(*s[:3]).size)) for s in specs]
    data = _noisy(predicted_sweeps(truth, specs, forces=forces), seed=9, noise=0.01)
    assert data.sweeps[0].force_n.std() > 0.05
    with_f = fit_sweeps(paper_rig("table3"), data, **FAST)
    _check_fit_values(with_f, delta_tol=0.005e-3)
    for s in data.sweeps:
        s.force_n = None
    without = fit_sweeps(paper_rig("table3"), data, **FAST)
    assert without.residual_rms > 2 * with_f.residual_rms


def test_sweeps_at_different_temperatures_fit_one_rig_at_the_reference(truth):
    """Two sweeps taken at 21 and 25 °C: each sweep's rig is the truth moved by the
    environment model (Δ(T) = Δ_ref + drift); with the temperature_c column the fit returns
    Δ at the reference (23 °C), without it the sweeps disagree."""
    from design.study.environment import EnvState, drift_materials, effective_rig

    mats = drift_materials()
    sweeps = []
    for T, spec, lab in zip((21.0, 25.0), SWEEPS[1:], "bc"):
        rig_T = effective_rig(truth, EnvState(dT=T - 23.0), mats).rig
        s = predicted_sweeps(rig_T, [spec], labels=[lab]).sweeps[0]
        s.temperature_c = np.full(s.n, T)
        sweeps.append(s)
    data = _noisy(MeasuredData(sweeps), seed=10, noise=0.01)
    for s, T in zip(data.sweeps, (21.0, 25.0)):
        s.temperature_c = np.full(s.n, T)
    fit = fit_sweeps(paper_rig("table3"), data, reference_c=23.0, **FAST)
    assert fit.reference_c == 23.0
    _check_fit_values(fit, delta_tol=0.003e-3)
    for s in data.sweeps:
        s.temperature_c = None
    blind = fit_sweeps(paper_rig("table3"), data, **FAST)
    assert blind.residual_rms > 1.5 * fit.residual_rms


def test_a_wrong_basin_is_not_the_answer(clean):
    """Started from a far corner of the box, the fit still returns the global solution: the
    screen's best points start the local fits, the best of them wins; the other basins are
    listed with their (higher) costs."""
    fit = fit_sweeps(with_changes(paper_rig("table3"), stretch=0.45e-3), _noisy(clean),
                     box={"stretch": (0.2e-3, 0.6e-3)}, profile=False)
    _check_fit_values(fit)
    costs = [s["cost"] for s in fit.solutions]
    assert costs == sorted(costs)


def test_force_is_not_fitted_when_it_is_measured(clean):
    from design.errors import InputError

    data = predicted_sweeps(paper_rig("table3"), SWEEPS[1:2],
                            forces=[np.full(41, 1.8)])
    with pytest.raises(InputError, match="force_n"):
        fit_sweeps(paper_rig("table3"), data, "stretch,force")


def test_the_force_can_be_added_to_the_fitted_inputs(truth):
    rig = with_changes(truth, force=1.9)  # the file's F is 5 % high
    data = _noisy(predicted_sweeps(truth, SWEEPS[1:]), seed=11, noise=0.01)
    fit = fit_sweeps(rig, data, "stretch,attachment.damping,force", **FAST)
    assert fit.params["shaker.force"].value == pytest.approx(truth.shaker.force, rel=0.02)
    assert math.isfinite(fit.correlation[0, 2])


def test_simulate_measurement_drives_each_step_with_its_own_force(table3):
    """force_variation: F_k = F e^{v z_k} per step, written to force_n; on the detached
    curve's lower branch (nearly linear there) the lumped Eq. (1)'s amplitude follows each
    step's force as the first-harmonic balance at that force does (within 0.5 %)."""
    from design.study.measured import simulate_measurement

    d = simulate_measurement(table3, [(25.0, 26.0, 0.25, "ramp")], noise=0.0,
                             force_variation=0.05, seed=3).sweeps[0]
    assert d.force_n.std() > 0.01 and d.settled.all()
    data = MeasuredData([Sweep("s", d.f_hz, d.acc, force_n=d.force_n)])
    pred = StepModel(table3, data, labels="slow_flow").predict({})
    assert np.all(pred.slot == "detached_lower")
    assert np.max(np.abs(d.acc / pred.acc - 1)) < 5e-3
    same = MeasuredData([Sweep("s", d.f_hz, d.acc)])  # the rig's F at every step instead
    assert np.max(np.abs(d.acc / StepModel(table3, same, labels="slow_flow").predict({}).acc - 1)) > 0.02


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # beyond the drive range on purpose
def test_the_main_scan_is_robust_to_a_root_lost_to_rounding():
    # far above the model's drive range (Table 3 rig at 5000 Hz, Omega = 152) the closed-form
    # roots lose the response at some frequencies; a lost root is no loss of stability, and
    # no jump is made of it (this ended in an IndexError in _main_jump_at)
    from design.study.inputs import model_inputs
    from design.study.stepmodel import make_labels, params_of

    rig = paper_rig()
    lab = make_labels("mhb", rig)
    lab.window_hz = (4997.0, 5003.0)
    ic, unstable = lab.boundaries(*params_of(rig, model_inputs(rig)), model_inputs(rig))
    assert ic is not None and ic.main_jump is None and unstable is None
