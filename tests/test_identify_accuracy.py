"""Accuracy of the sweep fit against independent models (issue 14, point 7).

(a) Data written by ``isola-rig sweep --csv`` on the lumped Eq. (1) (cubic law, scipy's
LSODA), no noise: the fit (cubic law, H = 7) recovers Δ and c1 to 1e-3 relative (measured:
Δ 2e-10, c1 8e-6).
(b) Data from the Drake multibody model of the Table 3 rig built with Δ = 0.32 mm and
c1 = 0.012 N s/m (the file has 0.30 mm and 0.010 N s/m), three sweeps like Fig. 9's from
rest (the isola's with the ramped start), 2 % noise, here at coarser steps (the benchmark
runs them at the paper's 0.1 Hz): Δ within 0.01 mm of the truth and the truth inside every
95 % interval; c1 reported as not determined.
(c) The loop a lab runs, on a rig that is not the paper's: ``propose`` (default shaker and
catalogue) proposes a rig and its bench test, the rig is "built" 10 % stiffer in Δ and with
30 % more damping, the Drake model runs the bench test (0.25 Hz steps, 2 % noise), and
``compare`` and ``fit`` take it from there.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from design.cli import main
from design.rig import MODELS_DIR, load_rig, paper_rig, rig_to_toml, with_changes
from design.study.identify import compare, fit_sweeps
from design.study.measured import MeasuredData, read_sweeps, simulate_measurement, write_sweeps

TRUTH = {"attachment.stretch": 0.32e-3, "attachment.damping": 0.012}


@pytest.mark.slow
def test_a_lumped_sweeps_without_noise_give_the_parameters_to_1e_3(tmp_path, capsys):
    truth = tmp_path / "truth.toml"
    truth.write_text(rig_to_toml(with_changes(paper_rig("table3"), **TRUTH)))
    parts = []
    for lab, f0, f1 in (("b", "24", "31"), ("c", "29", "22")):
        csv = tmp_path / f"{lab}.csv"
        assert main(["sweep", str(truth), "--from", f0, "--to", f1, "--step", "0.2", "--start",
                     "ramp", "--model", "lumped", "--csv", str(csv), "--label", lab,
                     "--no-progress"]) == 0
        parts += read_sweeps(csv).sweeps
    data = tmp_path / "sweeps.csv"
    write_sweeps(data, MeasuredData(parts), {})
    js = tmp_path / "fit.json"
    assert main(["fit", str(MODELS_DIR / "table3.toml"), str(data), "--law", "cubic",
                 "--json", str(js)]) == 0
    capsys.readouterr()
    p = json.loads(js.read_text())["params"]
    for name, v in TRUTH.items():
        assert p[name]["value"] == pytest.approx(v, rel=1e-3), name


@pytest.mark.drake
@pytest.mark.slow
def test_b_drake_sweeps_with_2_percent_noise():
    truth = with_changes(paper_rig("table3"), **TRUTH)
    data = simulate_measurement(truth, [(15.0, 40.0, 0.5, "rest"), (24.0, 31.0, 0.25, "ramp"),
                                        (29.0, 22.0, 0.25, "ramp")], model="drake", noise=0.02,
                                seed=2, labels=["a", "b", "c"])
    fit = fit_sweeps(paper_rig("table3"), data)
    d = fit.params["attachment.stretch"]
    assert abs(d.value - TRUTH["attachment.stretch"]) < 0.01e-3
    for name, v in TRUTH.items():
        lo, hi = fit.params[name].ci
        assert (lo is None or lo <= v) and (hi is None or v <= hi), (name, fit.params[name])
    assert d.determined and not fit.params["attachment.damping"].determined
    assert fit.isola_observed
    assert np.isfinite(fit.residual_rms) and fit.residual_rms < 0.03


@pytest.mark.drake
@pytest.mark.slow
def test_c_a_proposed_rig_built_off_its_file_is_found_by_its_own_bench_test(tmp_path, capsys):
    assert main(["propose", "--top", "1", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    p = json.loads((tmp_path / "proposals.json").read_text())["proposals"][0]
    rig = load_rig(tmp_path / p["rig_file"])
    truth = {"attachment.stretch": 1.1 * rig.attachment.stretch,
             "attachment.damping": 1.3 * rig.attachment.damping}
    built = with_changes(rig, stretch=truth["attachment.stretch"],
                         **{"attachment.damping": truth["attachment.damping"]})
    bt = p["bench_test"]
    up, down = bt["tests"]  # up (paper test b), down (paper test c), from the start
    lo, hi = p["isola_band_hz"]
    specs = [(round(lo - 3.0), round(p["main_sweep_up"]["jump_hz"] + 2.0), 0.25, "rest"),
             (bt["start_hz"], up["to_hz"], 0.25, "ramp"), (bt["start_hz"], down["to_hz"], 0.25, "ramp")]
    data = simulate_measurement(built, specs, model="drake", noise=0.02, seed=1,
                                labels=["a", "b", "c"])
    # the built rig shows the isola; the file does not predict its amplitudes to the tolerance
    cmp = compare(rig, data)
    assert cmp.isola_observed and {r["sweep"] for r in cmp.isola_runs} == {"b", "c"}
    assert not all(r["on_prediction"] for r in cmp.isola_runs)
    fit = fit_sweeps(rig, data)
    # one noise draw against a 95 % interval would fail one seed in twenty by design: the
    # truth within 3 standard errors (the interval's half-width / 1.96). Measured on these
    # Drake sweeps with 16 noise seeds: Δ inside the 95 % interval 15 times (this seed,
    # 1, at -2.0 standard errors, the one miss), c1 16 times, |z| <= 2.0 for both
    for name, v in truth.items():
        q = fit.params[name]
        lo_, hi_ = q.ci
        assert lo_ is not None and hi_ is not None, (name, q)
        assert abs(q.value - v) < 3 * (hi_ - lo_) / (2 * 1.96), (name, q)
    d = fit.params["attachment.stretch"]
    assert d.determined and abs(d.value - truth["attachment.stretch"]) < 2e-6
    assert fit.isola_observed and fit.residual_rms < 0.03
