"""The verdict (design.study.verify): analytical jump prediction, a rig without isola, the quick
Drake verification through the CLI (JSON keys, plot)."""

import json

import numpy as np
import pytest

from design.cli import main
from design.physics.params import rig_params
from design.physics.response import hb_stepped_sine, inner_curve, rig_frc
from design.rig import MODELS_DIR, with_changes
from design.simulation.stepped import step_frequencies
from design.study.paper import FIG9_TESTS, fig9
from design.study.verify import verify_rig


@pytest.fixture(scope="module")
def frc3(table3):
    return rig_frc(rig_params(table3), 10.0, 45.0)


def test_hb_stepped_sine_predicts_the_fig9_jumps(table3, frc3):
    """The analytical stepped sine jumps where the followed branch ends: test (a) at the
    main curve's Neimark–Sacker point, (b) at the detached curve's, (c) at its lower fold."""
    rp = rig_params(table3)
    ns = {}  # the first (lowest) Floquet Neimark–Sacker point of each branch
    for sp in frc3.special_points:
        if sp.kind == "neimark_sacker" and sp.method == "floquet" and sp.converged:
            ns[sp.branch] = min(ns.get(sp.branch, np.inf), sp.Omega * rp.f_s_hz)
    folds = [sp.Omega * rp.f_s_hz for sp in frc3.special_points if sp.kind == "fold"]
    main_i = next(i for i, b in enumerate(frc3.branches) if b.kind == "main")
    det_i = next(i for i, b in enumerate(frc3.branches) if b.kind == "detached")
    pred = {}
    for t in FIG9_TESTS:
        freqs = step_frequencies(t["from_hz"], t["to_hz"], 0.01)
        pred[t["test"]] = hb_stepped_sine(frc3, rp, freqs)["jumps"]
    (a,), (b,), (c,) = pred["a"], pred["b"], pred["c"]
    # 0.01 Hz steps: the first step beyond the special point
    assert a["f_hz"] == pytest.approx(ns[main_i], abs=0.02)
    assert a["from_kind"] == "main" and a["to_acc"] < a["from_acc"] / 3  # jump down
    assert b["f_hz"] == pytest.approx(ns[det_i], abs=0.02)
    assert (b["from_kind"], b["to_kind"]) == ("detached", "main")
    assert c["f_hz"] == pytest.approx(min(folds), abs=0.02)
    assert (c["from_kind"], c["to_kind"]) == ("detached", "main")
    # and the paper's "about 36, 30 and 24 Hz" (Fig. 9) within its reading precision + HB error
    assert abs(a["f_hz"] - 36) < 1 and abs(b["f_hz"] - 30) < 0.5 and abs(c["f_hz"] - 24) < 1.5


def test_isola_band_of_table3(table3):
    lo, hi = inner_curve(rig_params(table3)).stable_hz
    # regression values of the analysis (harmonic balance's lower fold, the Floquet NS point)
    assert lo == pytest.approx(22.65, abs=0.05)
    assert hi == pytest.approx(29.9, abs=0.1)


def test_no_isola_no_verification(table3):
    """A rig whose γ is below the inner interval (force 0.5 N: γ/13) has nothing to verify."""
    rig = with_changes(table3, force=0.5)
    vr = verify_rig(rig, quick=True)
    assert vr.verdict is False and not vr.orbits
    assert "no stable inner detached curve" in vr.reasons[0]
    assert vr.to_json()["verdict"] is False


@pytest.mark.slow
@pytest.mark.drake
def test_verify_quick_table3_cli(tmp_path, capsys):
    js, png = tmp_path / "v.json", tmp_path / "v.png"
    rc = main(["verify", str(MODELS_DIR / "table3.toml"), "--quick", "--json", str(js),
               "--plot", str(png), "--no-progress"])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "VERDICT: isola verified" in out
    d = json.loads(js.read_text())
    assert d["verdict"] is True
    assert {"verdict", "orbits", "sweeps", "reasons"} <= set(d)
    branches = {o["branch"]: o for o in d["orbits"]}
    assert set(branches) == {"lower", "upper"}
    for o in d["orbits"]:
        assert {"f_hz", "branch", "acc", "floquet_max_abs"} <= set(o)
    assert branches["lower"]["floquet_max_abs"] < 1 < branches["upper"]["floquet_max_abs"]
    assert any(s["reveals_isola"] for s in d["sweeps"])
    # from rest with the amplitude ramped, both sweeps (up from 24.5, down from 29.2 Hz) are on
    # the lower branch: no fallback to the shooting orbit (measured: 16 steps each)
    for s in d["sweeps"]:
        assert s["start"].startswith("rest, ramp") and s["reveals_isola"], s["start"]
    for s in d["sweeps"]:
        assert {"steps", "jumps"} <= set(s)
    assert png.stat().st_size > 10000
    assert d["provenance"]["inputs"]["quick"] is True
    assert np.isfinite(d["seconds"])


@pytest.mark.slow
@pytest.mark.drake
def test_drake_stepped_sine_jumps_off_the_isola_where_hb_says(table3):
    """Fig. 9 (b) and (c) started on the detached curve's lower branch (shooting orbit), over
    the last steps before the jumps: up at its Neimark–Sacker point (HB Floquet 29.9 Hz;
    paper ~30 Hz), down at its lower fold (HB 22.65 Hz; paper ~24 Hz, see docs §2)."""
    from design.multibody.drive import DrakeRigSimulator
    from design.multibody.orbits import detached_orbits
    from design.multibody.sweep import sweep_rig

    sim = DrakeRigSimulator(table3)
    up_start = detached_orbits(sim, 29.0)[0]
    up = sweep_rig(table3, 29.0, 30.6, 0.1, sim=sim, start=up_start.x0, progress=False)
    (j,) = up.jumps
    assert j.direction == "up" and 29.8 <= j.f_hz <= 30.2  # 0.1 Hz steps around 29.9-30.0
    assert j.to_acc > 4 * j.from_acc  # onto the main curve
    down_start = detached_orbits(sim, 23.5)[0]
    down = sweep_rig(table3, 23.5, 22.0, 0.1, sim=sim, start=down_start.x0, progress=False)
    (j,) = down.jumps
    assert j.direction == "up" and 22.5 <= j.f_hz <= 22.7  # the fold at 22.65 Hz
    assert all(s.settled for s in down.steps)


@pytest.mark.slow
def test_fig9_ramped_start_follows_the_isola_and_jumps_where_hb_says(table3, frc3):
    """Fig. 9 (b), its last 1.3 Hz, on the lumped model (fast): from 29 Hz switched on at
    full amplitude the rig is on the main curve and never jumps; ramped up (the default 50
    periods) it is on the detached curve's lower branch and jumps up where that branch loses
    stability (HB Floquet 29.9 Hz: the first 0.1 Hz step beyond is 30.0; Drake, docs §2:
    30.0 Hz)."""
    from design.simulation.lumped import LumpedSimulator

    test = {"test": "b", "from_hz": 29.0, "to_hz": 30.3, "paper_jump_hz": 30.0, "marker": ">"}
    rows = {r["test"]: r for r in fig9(table3, sim=LumpedSimulator(table3), frc=frc3,
                                       tests=(test,), progress=False)}
    assert set(rows) == {"b", "b ramp"}  # 29 Hz is inside the band: the ramp run is added
    assert rows["b"]["drake_jumps"] == [] and rows["b"]["sweep"].steps[0].acc > 100
    ramp = rows["b ramp"]
    assert ramp["sweep"].start == "ramp" and ramp["sweep"].ramp["periods"] == 50
    ((f, a0, a1),) = ramp["drake_jumps"]
    assert f == 30.0 == ramp["hb_jump_hz_floquet"] and a1 > 4 * a0
    # the steps before the jump are on the lower branch, within 3 % of HB (acceptance)
    assert ramp["agreement"]["max_abs_rel"] < 0.03


# propose's first rig of the default catalogue on 2026-12-22: an isola 13.2-30.1 Hz wide,
# twice Table 3's, whose continuation took 93 orbits to close (the budget was 90)
WIDE_ISOLA = """
name = "wide"
[shaker]
mass = 0.352
stiffness = 13700.0
damping = 1.96
force = 1.8
[attachment]
form = "wrapped"
container_diameter = 0.085
tube_diameter = 0.01
line_diameter = 0.0003
line_modulus = 2e9
stretch = 0.00015
mass = 0.0043
pairs = 4
damping = 0.01
[geometry]
tube_length = 0.03
com_offset = 0.00174418604651
plane_spacing = 0.015
"""


@pytest.mark.drake
@pytest.mark.slow
def test_the_full_check_closes_the_continuation_round_a_wide_isola():
    import tomllib

    from design.rig import rig_from_dict

    rig = rig_from_dict(tomllib.loads(WIDE_ISOLA))
    vr = verify_rig(rig, quick=False, progress=False)
    assert vr.verdict
    (line,) = [r for r in vr.reasons if "continuation" in r]
    assert line.startswith("ok: continuation closed the curve"), line
