"""Tap test of the attachment alone (design.study.ringdown): the fit of the free decay of a
hardening attachment, k1, c1 and the stretch Δ with honest intervals."""

import math

import numpy as np
import pytest

from design.errors import InputError
from design.physics.params import rig_params
from design.rig import with_changes
from design.study.ringdown import (RingDown, fit_ringdown, read_ringdown, simulate_ringdown,
                                   stretch_from_k1, write_ringdown)

# the as-built truth of the synthetic tests: the Table 3 rig with another stretch and c1
TRUE_STRETCH, TRUE_C1 = 0.35e-3, 0.015


@pytest.fixture(scope="module")
def built(table3):
    return with_changes(table3, stretch=TRUE_STRETCH, **{"attachment.damping": TRUE_C1})


def test_stretch_from_k1_inverts_eqs_4b_and_5_exactly(table3):
    for d in (0.1e-3, 0.3e-3, 0.35e-3, 1.0e-3):
        rig = with_changes(table3, stretch=d)
        assert stretch_from_k1(table3, rig_params(rig).k1) == pytest.approx(d, rel=1e-12)
    # and k1 is linear in Δ: Table 3's k1 = 75.96 N/m at Δ = 0.3 mm (docs/paper-notes.md §4)
    assert rig_params(table3).k1 == pytest.approx(75.96, abs=0.005)


def test_a_damped_sinusoid_is_recovered_exactly_by_both_models():
    """The linear oscillator's a(t) (closed form): ω_n = sqrt(ω_d² + σ²), c1 = 2mσ."""
    m, wn, zeta = 0.006, 2 * math.pi * 18.0, 0.007
    sig = zeta * wn
    wd = math.sqrt(wn * wn - sig * sig)
    t = np.arange(6000) / 1000.0
    a = 9.0 * np.exp(-sig * t) * np.cos(wd * t + 0.4) + 0.02
    for model in ("linear", "backbone"):
        fit = fit_ringdown(RingDown(t, a), mass=m, t_start=0.0, model=model)
        assert fit.value("f_n_hz") == pytest.approx(wn / (2 * math.pi), rel=1e-9)
        assert fit.value("k1") == pytest.approx(m * wn * wn, rel=1e-9)
        assert fit.value("c1") == pytest.approx(2 * m * sig, rel=1e-7)
        assert fit.value("zeta_attachment") == pytest.approx(zeta, rel=1e-7)
        assert abs(fit.fit["params"]["beta"]["value"]) < 1e-6 * wd
        assert fit.fit["params"]["a0"]["value"] == pytest.approx(0.02, abs=1e-9)


def test_hardening_ring_down_gives_k1_c1_and_the_stretch(table3, built):
    """Cubic law from z0 = 1 mm (a 10 % frequency shift at the start), 0.05 m/s² noise."""
    rp = rig_params(built)
    rd = simulate_ringdown(built, z0=1e-3, duration=6.0, fs=2000.0, noise=0.05, seed=1,
                           pre_trigger=0.2)
    fit = fit_ringdown(rd, table3)  # the rig file as designed: its m, E, d_w, l_w
    assert rd.t_s[0] < 0 and fit.fit["t_start_s"] == pytest.approx(0.0, abs=1e-3)  # the release
    assert fit.start["beta"] / fit.start["omega_d"] > 0.05  # the shift the model must handle
    for name, truth, rel in (("k1", rp.k1, 2e-4), ("c1", TRUE_C1, 1e-2),
                             ("stretch", TRUE_STRETCH, 2e-4)):
        lo, hi = fit.ci(name)
        assert lo <= truth <= hi, name
        assert fit.value(name) == pytest.approx(truth, rel=rel), name
    assert abs(fit.value("stretch") - TRUE_STRETCH) < 1e-5  # issue 14: Δ within 0.01 mm
    assert fit.results["stretch"]["nominal"] == 0.3e-3 and fit.results["c1"]["nominal"] == 0.01
    assert fit.results["zeta"]["value"] == pytest.approx(TRUE_C1 / (2 * 0.006 * rp.omega_s),
                                                         rel=1e-2)
    assert fit.results["k3_backbone"]["value"] == pytest.approx(rp.k3, rel=0.05)
    assert fit.residual_rms == pytest.approx(0.05, rel=0.1) and not fit.warnings
    # a plain damped sinusoid over the whole record ignores the hardening: k1 8 % and c1 60 %
    # high, the truth far outside its intervals
    naive = fit_ringdown(rd, table3, model="linear", max_shift=1.0)
    assert naive.value("k1") > 1.05 * rp.k1 and not naive.ci("k1")[0] <= rp.k1 <= naive.ci("k1")[1]
    assert naive.value("c1") > 1.4 * TRUE_C1


def test_intervals_are_as_wide_as_the_scatter_of_repeated_tests(table3, built):
    """40 tap tests (the lines' exact law, 0.1 m/s² noise, different noise each): Δ and c1
    come out to the precision the data allow - the 95 % intervals hold the truth about
    95 % of the time and their width matches the scatter of the estimates."""
    clean = simulate_ringdown(built, z0=1e-3, duration=4.0, fs=1000.0, law="exact",
                              pre_trigger=0.1)
    rng = np.random.default_rng(0)
    truth = {"k1": rig_params(built).k1, "c1": TRUE_C1, "stretch": TRUE_STRETCH}
    est = {k: [] for k in truth}
    se = {k: [] for k in truth}
    inside = {k: 0 for k in truth}
    n = 40
    for _ in range(n):
        rd = RingDown(clean.t_s, clean.acc + 0.1 * rng.standard_normal(clean.acc.size))
        fit = fit_ringdown(rd, table3)
        for k in truth:
            est[k].append(fit.value(k))
            se[k].append(fit.results[k]["se"])
            lo, hi = fit.ci(k)
            inside[k] += lo <= truth[k] <= hi
    for k in truth:
        assert inside[k] >= 0.85 * n, (k, inside[k])  # binomial(40, 0.95): 3 sd below is 0.85
        ratio = np.std(est[k], ddof=1) / np.mean(se[k])
        assert 0.7 < ratio < 1.4, (k, ratio)
        # no bias to speak of: the mean of 40 is within 0.5 se (3 sd of the mean: 0.47 se)
        assert abs(np.mean(est[k]) - truth[k]) < 0.5 * np.mean(se[k]), k
    # what these figures are (regression values of this record: 0.014 % on k1 and Δ, 0.33 % on c1)
    assert np.mean(se["stretch"]) / TRUE_STRETCH < 3e-4
    assert np.mean(se["c1"]) / TRUE_C1 < 5e-3


def test_a_direct_rig_gives_the_free_length(table1):
    rp = rig_params(table1)
    rd = simulate_ringdown(table1, z0=0.5e-3, duration=4.0, fs=2000.0, noise=0.02, seed=3)
    fit = fit_ringdown(rd, table1)
    assert "stretch" not in fit.results
    # the n = 2 rig is strongly nonlinear (a 50 % shift at 0.5 mm) and its l - l0 is 3 µm:
    # within 3 standard errors (the coverage is tested above)
    for name, truth in (("free_length", rp.l0), ("k1", rp.k1), ("c1", table1.attachment.damping)):
        r = fit.results[name]
        assert abs(r["value"] - truth) < 3 * r["se"], name
    assert fit.value("k1") == pytest.approx(rp.k1, rel=1e-2)


def test_mass_uncertainty_widens_k1_and_c1(built):
    rd = simulate_ringdown(built, duration=4.0, fs=1000.0, noise=0.05, seed=2)
    a = fit_ringdown(rd, mass=0.006)
    b = fit_ringdown(rd, mass=0.006, mass_sd=0.0001)
    for k in ("k1", "c1"):
        assert b.results[k]["se"] > a.results[k]["se"]
    assert b.results["k1"]["se"] == pytest.approx(
        math.hypot(a.results["k1"]["se"], a.value("k1") / 0.006 * 0.0001), rel=1e-9)
    assert b.value("f_n_hz") == a.value("f_n_hz")


def test_csv_round_trip_and_bad_input(built, tmp_path):
    rd = simulate_ringdown(built, duration=3.0, fs=1000.0, noise=0.05, seed=4)
    p = tmp_path / "tap.csv"
    write_ringdown(p, rd, {"inputs": "synthetic"})
    back = read_ringdown(p)
    assert np.array_equal(back.t_s, rd.t_s) and np.array_equal(back.acc, rd.acc)
    assert fit_ringdown(back, built).value("k1") == fit_ringdown(rd, built).value("k1")
    head = "t_s,acc\n" + "".join(f"{k / 1000},{math.cos(k / 10)}\n" for k in range(60))
    cases = [
        ("", "empty"),
        ("t_s\n0,1\n", "has 2 fields"),
        ("acc\n1\n", "column t_s"),
        ("t_s,acc,acc_g\n0,1,1\n", "acc and acc_g"),
        ("t_s,acc,force_n\n0,1,1\n", "unknown column"),
        (head + "0.06,x\n", "line 62, column acc"),
        (head + "0.06,nan\n", "line 62, column acc"),
        (head + "0.059,1\n", "line 62, column t_s"),
        ("t_s,acc\n0,1\n0.001,1\n", "at least 50"),
        # a time column in other units than seconds (found by a review: overflow warnings)
        ("t_s,acc\n" + "".join(f"{k * 1e297},{math.cos(k / 10)}\n" for k in range(60)),
         "sampling interval 1e\\+297 s"),
        ("t_s,acc\n" + "".join(f"{k * 1e-300},{math.cos(k / 10)}\n" for k in range(60)),
         "is no accelerometer record's"),
    ]
    for text, what in cases:
        q = tmp_path / "bad.csv"
        q.write_text(text)
        with pytest.raises(InputError, match=what):
            read_ringdown(q)
    # acc_g is converted; comments are allowed
    q = tmp_path / "g.csv"
    q.write_text("# tap test\nt_s,acc_g\n" + "".join(f"{k / 1000},0.5\n" for k in range(60)))
    assert read_ringdown(q).acc[0] == 0.5 * 9.80665


def test_fit_refuses_what_it_cannot_do(built):
    rd = simulate_ringdown(built, duration=3.0, fs=1000.0, noise=0.05, seed=5)
    with pytest.raises(InputError, match="mass"):
        fit_ringdown(rd)
    with pytest.raises(InputError, match="model"):
        fit_ringdown(rd, built, model="quadratic")
    with pytest.raises(InputError, match="max_shift"):
        fit_ringdown(rd, built, max_shift=1e-9)  # the shift never falls that far in 3 s
    with pytest.raises(InputError, match="samples"):
        fit_ringdown(rd, built, t_start=2.99)
    flat = type(rd)(rd.t_s, np.zeros_like(rd.acc), source="flat.csv")  # the file is named
    with pytest.raises(InputError, match="flat.csv': has 0 clear peaks"):
        fit_ringdown(flat, built)


def test_a_record_that_ends_before_the_decay_reaches_the_noise_still_fits(table3):
    """2 s of the Table 3 tube (36 cycles, to 18 % of the tap): its last tenth still rings,
    and that ring taken as noise left 2 peaks above five times it ("has 2 clear peaks above
    the noise"). The tail's own oscillation is taken out before its noise is measured."""
    rd = simulate_ringdown(table3, duration=2.0, noise=0.01, law="exact", seed=1)
    fit = fit_ringdown(rd, table3)
    c1 = fit.results["c1"]
    assert c1["ci"][0] <= table3.attachment.damping <= c1["ci"][1]
    assert abs(fit.results["stretch"]["value"] - table3.attachment.stretch) < 0.5e-6
    assert any("ends before the decay" in w for w in fit.warnings)


@pytest.mark.drake
@pytest.mark.slow
def test_a_tap_test_on_the_drake_rig_gives_the_attachment(table3):
    """The fit's 1-DOF model against the multibody rig: the head held, the tube released
    1 mm along the axis, its centre-of-mass offset (1 mm here) coupling the axial motion to
    the rocking modes. Measured: the Drake record is the lumped exact law's to 3e-5 (Table 3)
    and 7.5e-5 (propose's first rig, 1.7 mm offset) of its peak; c1 and Δ back to 1e-4."""
    from dataclasses import replace

    rig = replace(table3, geometry=replace(table3.geometry, com_offset=1e-3))
    rd = simulate_ringdown(rig, model="drake", duration=3.0, fs=1000.0, noise=0.05, seed=2)
    ref = simulate_ringdown(rig, law="exact", duration=3.0, fs=1000.0)
    assert np.max(np.abs(rd.acc - ref.acc)) < 4 * 0.05 + 1e-3 * np.max(np.abs(ref.acc))
    fit = fit_ringdown(rd, rig)
    for name, truth in (("c1", rig.attachment.damping), ("stretch", rig.attachment.stretch)):
        lo, hi = fit.results[name]["ci"]
        assert lo <= truth <= hi, (name, fit.results[name])
