"""Stepped-sine engine (design.simulation.steady / stepped) on the lumped Eq. (1) and synthetic data:
harmonics, extrapolation, the steady-state criterion, the cap, jumps, checkpoints, the CLI."""

import hashlib
import json
import math

import numpy as np
import pytest

from design.cli import main
from design.errors import InputError
from design.multibody.sweep import make_simulator, sweep_inputs
from design.simulation.lumped import LumpedSimulator
from design.simulation.steady import (SettleOptions, acceleration_distortion, extrapolate,
                                      period_harmonics, settle)
from design.simulation.stepped import (Checkpoint, default_checkpoint_path, detect_jumps,
                                       inputs_key, run_sweep, step_frequencies)
from design.rig import MODELS_DIR


def test_step_frequencies_up_down_inclusive():
    f = step_frequencies(15, 40, 0.1)
    assert f.size == 251 and f[0] == 15 and f[-1] == 40  # Fig. 9 (a): 251 steps
    d = step_frequencies(29, 15, 0.1)
    assert d[0] == 29 and d[-1] == 15 and np.all(np.diff(d) < 0)
    assert step_frequencies(30, 30, 0.1).tolist() == [30.0]
    for bad in ((15, 40, 0.0), (15, 40, -0.1), (0, 10, 0.1), (15, float("nan"), 0.1)):
        with pytest.raises(InputError):
            step_frequencies(*bad)


def test_first_harmonic_and_distortion_are_exact_on_trig_polynomials():
    N, P = 32, 4
    t = np.arange(P * N) / N * 2 * np.pi  # ωt over P periods
    v = 0.7 * np.cos(t) - 0.2 * np.sin(t) + 0.1 * np.cos(3 * t) + 0.05
    H = period_harmonics(v.reshape(P, N))
    assert np.allclose(H, 0.7 + 0.2j, atol=1e-13)  # v = Re(H e^{iωt})
    # acceleration amplitudes: ω |H| at ω and 3ω × 0.1 at 3ω -> share 0.09/(0.53 + 0.09)
    share = acceleration_distortion(v.reshape(P, N))
    assert share == pytest.approx(0.09 / (0.7**2 + 0.2**2 + 0.09), rel=1e-12)
    # a quasi-periodic (incommensurate) component lands outside the drive's bin
    w = np.cos(t) + 0.3 * np.cos(0.75 * t)
    assert acceleration_distortion(w.reshape(P, N)) > 0.02


def test_extrapolation_finds_fixed_point_of_a_linear_map_and_refuses_an_unstable_one():
    rng = np.random.default_rng(1)
    # contraction with a slow complex pair (|λ| = 0.97) and a fast real mode: like the rig
    lam = 0.97 * np.exp(0.6j)
    A0 = np.array([[lam.real, -lam.imag, 0, 0], [lam.imag, lam.real, 0, 0], [0, 0, 0.5, 0],
                   [0, 0, 0, 0.96]])
    S = rng.normal(size=(4, 4))
    A = S @ A0 @ np.linalg.inv(S)
    b = rng.normal(size=4)
    xstar = np.linalg.solve(np.eye(4) - A, b)
    X = [rng.normal(size=4)]
    for _ in range(8):
        X.append(A @ X[-1] + b)
    ext = extrapolate(np.array(X), np.ones(4))
    assert ext.ok
    assert np.allclose(ext.x, xstar, rtol=1e-8, atol=1e-8)
    assert ext.rho == pytest.approx(0.97, rel=1e-6)
    # an unstable map (an orbit the stepped sine must leave, not jump onto)
    Au = S @ np.diag([1.05, 0.5, 0.3, 0.2]) @ np.linalg.inv(S)
    X = [rng.normal(size=4)]
    for _ in range(8):
        X.append(Au @ X[-1] + b)
    assert not extrapolate(np.array(X), np.ones(4)).ok


def test_detect_jumps_merges_a_jump_spread_over_steps():
    f = [36.6, 36.7, 36.8, 36.9, 37.0, 37.1]
    a = [190.0, 177.0, 170.0, 32.0, 9.7, 9.5]
    (j,) = detect_jumps(f, a)
    assert (j.f_hz, j.f_before_hz, j.f_end_hz, j.direction) == (36.9, 36.8, 37.0, "down")
    assert (j.from_acc, j.to_acc) == (170.0, 9.7)
    # steep flanks (< factor 1.5 per step) are not jumps
    assert detect_jumps([1, 2, 3], [10.0, 14.0, 19.0]) == []


def test_lumped_steady_state_is_the_periodic_orbit(table3):
    """The settled state at drive phase 0 is the fixed point of the period map found by
    Newton shooting (design.physics.floquet) on the dimensionless Eq. (A.1, A.2)."""
    from design.physics import floquet, hb
    from design.physics.params import rig_params

    rp = rig_params(table3)
    f = 20.0
    sim = LumpedSimulator(table3)
    sim.set_frequency(f)
    sim.set_state(sim.rest_state())
    o = settle(sim, f, SettleOptions(tol=1e-6))
    assert o.settled and o.periods < 400
    Om = f / rp.f_s_hz
    r = hb.positive_roots([Om], rp.dimensionless)[0]
    x0 = hb.initial_state(np.array([Om]), r[np.isfinite(r)][:1], rp.dimensionless)
    orb = floquet.shoot(np.array([Om]), x0, rp.dimensionless)
    assert orb.converged[0]
    scale = np.array([1, 1, rp.omega_s, rp.omega_s]) * rp.x_scale
    # settle's tol 1e-6 on the harmonics; the state then agrees to ~1e-5 of its size
    assert np.allclose(sim.get_state() / scale, orb.x0[0], atol=2e-5 * np.abs(orb.x0[0]).max())
    # and the reported amplitude is the orbit's first harmonic: ω²|X| with X = X_s - Z
    assert o.acc == pytest.approx(float(hb.acceleration(Om, r[0], rp.dimensionless, rp.omega_s,
                                                        rp.x_scale)), rel=0.01)  # HB truncation ~0.6 %


def test_cap_is_reported(table3):
    sim = LumpedSimulator(table3)
    sim.set_frequency(26.0)
    sim.set_state(sim.rest_state())
    o = settle(sim, 26.0, SettleOptions(max_periods=8, cycle=8, extrapolate=False))
    assert not o.settled and o.capped and o.periods == 8


@pytest.mark.slow
def test_extrapolated_and_plain_settling_agree(table3):
    """The period-map extrapolation changes the cost, not the answer."""
    out = []
    for ext in (True, False):
        sim = LumpedSimulator(table3)
        sim.set_frequency(25.0)
        sim.set_state(sim.rest_state())
        out.append(settle(sim, 25.0, SettleOptions(extrapolate=ext, max_periods=2000)))
    a, b = out
    assert a.settled and b.settled
    assert a.periods < b.periods / 2
    assert a.acc == pytest.approx(b.acc, rel=1e-3)  # both within tol (2e-4) of the orbit


def _interrupt_after(k):
    class Stop(Exception):
        pass

    def cb(i, step):
        if i == k - 1:
            raise Stop()
    return cb, Stop


def test_checkpoint_resume_gives_the_same_result(table3, tmp_path):
    freqs = step_frequencies(24.6, 25.1, 0.1)
    full = run_sweep(LumpedSimulator(table3), freqs, progress=False)
    sim = LumpedSimulator(table3)
    key = inputs_key(sweep_inputs(table3, freqs, "rest", sim, SettleOptions(), 1.5))
    ck = Checkpoint(tmp_path / "ck.json", key)
    cb, Stop = _interrupt_after(3)
    with pytest.raises(Stop):
        run_sweep(sim, freqs, checkpoint=ck, on_step=cb, progress=False)
    saved = json.loads((tmp_path / "ck.json").read_text())
    assert len(saved["steps"]) == 3 and saved["key"] == key
    # a checkpoint of other inputs is not resumed from
    assert Checkpoint(tmp_path / "ck.json", "other").load() is None
    res = run_sweep(LumpedSimulator(table3), freqs, checkpoint=ck, progress=False)
    assert res.resumed_steps == 3
    assert [s.acc for s in res.steps] == [s.acc for s in full.steps]  # bit-identical
    assert [s.W for s in res.steps] == [s.W for s in full.steps]
    assert np.array_equal(res.final_state, full.final_state)


def test_cli_sweep_lumped_json_keys_and_resume(table3, tmp_path, capsys):
    rig = str(MODELS_DIR / "table3.toml")
    js = tmp_path / "s.json"
    # a killed run of the same command left a checkpoint beside the JSON output
    freqs = step_frequencies(25.0, 25.4, 0.2)
    sim = make_simulator(table3, "lumped")
    opts = SettleOptions(tol=2e-4, max_periods=300)
    key = inputs_key(sweep_inputs(table3, freqs, "rest", sim, opts, 1.5))
    ck_path = default_checkpoint_path(js, key)
    cb, Stop = _interrupt_after(2)
    with pytest.raises(Stop):
        run_sweep(sim, freqs, opts=opts, checkpoint=Checkpoint(ck_path, key), on_step=cb,
                  progress=False)
    rc = main(["sweep", rig, "--from", "25", "--to", "25.4", "--step", "0.2", "--model", "lumped",
               "--json", str(js), "--no-progress"])
    assert rc == 0
    assert "resumed 2 steps" in capsys.readouterr().out
    d = json.loads(js.read_text())
    assert len(d["steps"]) == 3
    for s in d["steps"]:
        assert {"f_hz", "acc", "W", "harmonic_distortion", "settled"} <= set(s)
        assert s["settled"] and 0 <= s["harmonic_distortion"] < 1
    # from rest at 25 Hz the response settles on the detached curve's lower branch and stays
    # there: no jump, and every step within 2 % of harmonic balance (single harmonic)
    assert d["jumps"] == []
    from design.physics.params import rig_params
    from design.physics.response import inner_curve, solutions_hz

    rp = rig_params(table3)
    ic = inner_curve(rp, method="slow_flow")
    for s in d["steps"]:
        lower = min(x["acc"] for x in solutions_hz(ic.frc, rp, s["f_hz"]))
        assert s["acc"] == pytest.approx(lower, rel=0.02)
    assert d["provenance"]["inputs"]["from_hz"] == 25
    assert not ck_path.exists()  # removed once the result is written
    # a sweep can start from another's final state
    js2 = tmp_path / "s2.json"
    assert main(["sweep", rig, "--from", "25.4", "--to", "25.6", "--step", "0.2", "--model",
                 "lumped", "--start", str(js), "--json", str(js2), "--no-progress"]) == 0
    d2 = json.loads(js2.read_text())
    assert d2["steps"][0]["acc"] == pytest.approx(d["steps"][-1]["acc"], rel=0.05)
    # the start state is an input: the file it came from, by path and by its bytes
    inp2 = d2["provenance"]["inputs"]
    assert inp2["start"] == inp2["start_file"] == str(js)
    assert inp2["start_sha256"] == hashlib.sha256(js.read_bytes()).hexdigest()


def test_cli_sweep_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys):
    rig = str(MODELS_DIR / "table3.toml")
    js = tmp_path / "x.json"
    for extra in (["--step", "-1"], ["--start", str(tmp_path / "missing.json")], ["--tol", "0"]):
        rc = main(["sweep", rig, "--from", "25", "--to", "26", "--model", "lumped", "--json", str(js),
                   *extra])
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1 and "error" in err
    assert not js.exists()
    assert main(["sweep", rig, "--from", "25", "--to", "26", "--json",
                 str(tmp_path / "nodir" / "x.json")]) == 2


def test_drive_phase_continuity_of_the_response(table3):
    """Frequency changes at period boundaries keep the drive phase: the response's phase
    moves smoothly from step to step (no restart transient)."""
    freqs = step_frequencies(20.0, 20.3, 0.1)
    res = run_sweep(LumpedSimulator(table3), freqs, progress=False)
    ph = np.unwrap([s.acc_phase for s in res.steps])
    assert np.all(np.abs(np.diff(ph)) < 0.05)  # rad per 0.1 Hz, far from resonance
    assert all(s.settled for s in res.steps)
    assert math.isclose(res.phase, 0.0)


# ----------------------------------------------------------------------------------------
# Ramped start (start="ramp"): the amplitude rises 0 -> F at the first step
# ----------------------------------------------------------------------------------------

def test_ramp_envelope_is_the_raised_cosine_of_the_docstring(table3):
    from design.simulation.steady import Ramp

    r = Ramp(10)
    t = np.array([-1.0, 0.0, 2.5, 5.0, 7.5, 10.0, 12.0])
    assert np.allclose(r.factor(t), [0, 0, 0.5 - 0.5 * math.sqrt(0.5), 0.5,
                                     0.5 + 0.5 * math.sqrt(0.5), 1, 1], atol=1e-15)
    # zero slope at both ends (no step in force, nor in its rate): e ~ (π t/2K)² near 0
    eps = 1e-4
    assert r.factor(eps) == pytest.approx((math.pi * eps / 20) ** 2, rel=1e-6)
    assert 1 - r.factor(10 - eps) == pytest.approx((math.pi * eps / 20) ** 2, rel=1e-6)
    assert np.all(np.diff(r.factor(np.linspace(0, 10, 101))) > 0)  # monotone rise
    # one time (a Python float, the integrator's call) gives what the array does
    assert [r.factor(float(x)) for x in t] == pytest.approx(r.factor(t), rel=1e-15, abs=1e-16)
    for bad in (0, -3, 2.5):
        with pytest.raises(ValueError):
            Ramp(bad)
    # the lumped simulator applies F e(t) cos(ωt + φ0): at rest the shaker's acceleration
    # is the drive force over m_s
    sim = LumpedSimulator(table3, phase=0.3)
    sim.set_frequency(25.0)
    T = 1 / 25.0
    sim._envelope = r
    for tp in (0.0, 3.3, 5.0, 9.9, 11.0):
        acc_s = sim._rhs(tp * T, [0.0, 0.0, 0.0, 0.0])[2]
        want = sim.eq.F * r.factor(tp) * math.cos(2 * math.pi * tp + 0.3) / sim.eq.m_s
        assert acc_s == pytest.approx(want, rel=1e-12, abs=1e-12)
    sim._envelope = None
    # run() applies it over that run only
    rec = sim.run(2, envelope=r)
    assert sim._envelope is None and rec.v.shape == (2, sim.samples_per_period)


def _on_lower_branch(table3, f, acc):
    """acc within 5 % of the detached curve's lower-branch HB amplitude at f (HB's truncation
    error on that branch is ~1 %; the main curve is 3-10x higher at 23-29.5 Hz)."""
    from design.physics import hb
    from design.physics.params import rig_params

    rp = rig_params(table3)
    Om = f / rp.f_s_hz
    r = hb.positive_roots([Om], rp.dimensionless)[0]
    r = r[np.isfinite(r)]
    assert r.size == 3  # inside the isola band: main + the detached curve's two branches
    a = hb.acceleration(Om, r, rp.dimensionless, rp.omega_s, rp.x_scale)
    lower = sorted(a)[0]
    return abs(acc / lower - 1) < 0.05


def test_ramp_start_reaches_the_detached_lower_branch_where_rest_does_not(table3):
    """Measured on the Table 3 rig (docs/verification.md §2): switched on at full amplitude
    the lumped model lands on the main curve at 23.0 and 29.0 Hz; with a ramp of 10 periods
    it reaches the detached curve's lower branch there (and at every 0.5 Hz from 23.0 to
    29.5 Hz); with 5 periods at 29.0 Hz it still lands on the main curve."""
    for f in (23.0, 29.0):
        rest = run_sweep(LumpedSimulator(table3), [f], progress=False)
        ramp = run_sweep(LumpedSimulator(table3), [f], start="ramp", ramp_periods=10,
                         progress=False)
        assert rest.steps[0].settled and ramp.steps[0].settled
        assert not _on_lower_branch(table3, f, rest.steps[0].acc)
        assert rest.steps[0].acc > 3 * ramp.steps[0].acc  # on the main curve
        assert _on_lower_branch(table3, f, ramp.steps[0].acc)
        assert ramp.start == "ramp" and ramp.ramp["periods"] == 10 and ramp.ramp["f_hz"] == f
        assert ramp.steps[0].periods >= 10  # the ramp's periods are the first step's
    short = run_sweep(LumpedSimulator(table3), [29.0], start="ramp", ramp_periods=5,
                      progress=False)
    assert not _on_lower_branch(table3, 29.0, short.steps[0].acc)


def test_resume_with_a_ramp_start_is_identical(table3, tmp_path):
    freqs = step_frequencies(29.0, 28.6, 0.1)
    full = run_sweep(LumpedSimulator(table3), freqs, start="ramp", ramp_periods=10, progress=False)
    sim = LumpedSimulator(table3)
    key = inputs_key(sweep_inputs(table3, freqs, "ramp", sim, SettleOptions(), 1.5, 10))
    # the ramp's length is in the key: a checkpoint of another ramp (or of "rest") is not used
    assert key != inputs_key(sweep_inputs(table3, freqs, "ramp", sim, SettleOptions(), 1.5, 50))
    assert key != inputs_key(sweep_inputs(table3, freqs, "rest", sim, SettleOptions(), 1.5, 10))
    ck = Checkpoint(tmp_path / "ck.json", key)
    cb, Stop = _interrupt_after(2)
    with pytest.raises(Stop):
        run_sweep(sim, freqs, start="ramp", ramp_periods=10, checkpoint=ck, on_step=cb,
                  progress=False)
    res = run_sweep(LumpedSimulator(table3), freqs, start="ramp", ramp_periods=10,
                    checkpoint=ck, progress=False)
    assert res.resumed_steps == 2
    assert [s.acc for s in res.steps] == [s.acc for s in full.steps]  # bit-identical
    assert [s.periods for s in res.steps] == [s.periods for s in full.steps]  # ramp not redone
    assert np.array_equal(res.final_state, full.final_state)
    assert res.ramp == full.ramp
    assert _on_lower_branch(table3, 28.6, res.steps[-1].acc)


def test_cli_sweep_ramp_start(tmp_path, capsys):
    rig = str(MODELS_DIR / "table3.toml")
    js = tmp_path / "r.json"
    assert main(["sweep", rig, "--from", "29", "--to", "28.8", "--step", "0.2", "--model", "lumped",
                 "--start", "ramp", "--ramp-periods", "10", "--json", str(js), "--no-progress"]) == 0
    assert "start ramp (10 periods" in capsys.readouterr().out
    d = json.loads(js.read_text())
    assert d["start"] == "ramp" and d["ramp"]["periods"] == 10
    assert d["provenance"]["inputs"]["ramp_periods"] == 10
    assert d["steps"][0]["acc"] < 20  # the lower branch (16.5 m/s²), not the main curve (132)
    js2 = tmp_path / "bad.json"
    rc = main(["sweep", rig, "--from", "29", "--to", "28.8", "--model", "lumped", "--start", "ramp",
               "--ramp-periods", "0", "--json", str(js2)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "--ramp-periods" in err
    assert not js2.exists()


def test_a_simulation_that_cannot_go_on_stops_the_sweep_with_its_reason(table3):
    """A step the simulator cannot follow (e.g. the n = 2 rig's tube tumbling) ends the sweep:
    the steps before it stand and the reason is in the result, not a traceback."""
    from design.simulation.steady import SimulationDiverged

    class Tumbles(LumpedSimulator):
        def run(self, periods, envelope=None):
            if self.omega / (2 * math.pi) < 24.75:
                raise SimulationDiverged("the tube tumbled")
            return super().run(periods, envelope)

    freqs = step_frequencies(25.0, 24.5, 0.1)
    res = run_sweep(Tumbles(table3), freqs, progress=False)
    assert [round(s.f_hz, 1) for s in res.steps] == [25.0, 24.9, 24.8]
    assert res.stopped == {"f_hz": 24.7, "reason": "the tube tumbled"}
    assert res.to_json()["stopped"]["f_hz"] == 24.7
