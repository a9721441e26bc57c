"""`tolerance --param temperature|humidity|hours`, `--sensitivity` with the room, `drift`, bad input."""

import hashlib
import json
import math

import pytest

from design.cli import main
from design.rig import paper_rig_path
from design.study.catalogue import DEFAULT_CATALOGUE
from design.study.environment import (EnvironmentBox, EnvState, drift_materials, effective_rig,
                                      environment_interval)
from design.study.sensitivity import environment_sensitivities

RIG = str(paper_rig_path("table3"))


def _json(path):
    d = json.loads(path.read_text())
    d.pop("provenance", None)
    return d


@pytest.mark.parametrize("param, unit", [("temperature", "K"), ("humidity", "%RH"), ("hours", "h")])
def test_tolerance_of_the_room_has_the_keys_of_the_other_parameters(tmp_path, capsys, param, unit):
    js, st = tmp_path / f"{param}.json", tmp_path / "stretch.json"
    png = tmp_path / f"{param}.png"
    assert main(["tolerance", RIG, "--param", param, "--points", "31", "--json", str(js),
                 "--plot", str(png)]) == 0
    assert main(["tolerance", RIG, "--points", "31", "--json", str(st)]) == 0
    out = capsys.readouterr().out
    assert unit in out
    a, b = _json(js), _json(st)
    assert set(a) == set(b)
    assert a["param"] == f"environment.{param}" and a["unit"] == unit
    assert png.stat().st_size > 10_000
    # the library's interval, same box and materials (the default catalogue's)
    r = environment_interval(paper_rig_from(RIG), param, drift_materials(), EnvironmentBox(),
                             points=31)
    assert a["interval"] == pytest.approx(list(r.interval), rel=1e-9)


def paper_rig_from(path):
    from design.rig import load_rig

    return load_rig(path)


def test_temperature_interval_of_table3_in_pvdf(tmp_path, capsys):
    """A fluorocarbon line takes up no water: the humidity interval is the whole scan."""
    js = tmp_path / "rh.json"
    assert main(["tolerance", RIG, "--param", "humidity", "--line-material", "pvdf",
                 "--points", "31", "--json", str(js)]) == 0
    d = _json(js)
    assert d["open_ends"] == [True, True]
    assert "scan limit" in capsys.readouterr().out


def test_the_rig_files_materials_are_the_drifts_default_and_a_flag_overrides_them(tmp_path, capsys):
    """A rig file that names its line (propose writes the parts' materials) drifts as that
    line, as --line-material would make it; the flag stands before the file."""
    text = open(RIG).read() + '\n[materials]\nline = "pvdf"\n'
    named = tmp_path / "pvdf.toml"
    named.write_text(text)
    out = {}
    for key, args in (("file", [str(named)]), ("flag", [RIG, "--line-material", "pvdf"]),
                      ("override", [str(named), "--line-material", "nylon6"]),
                      ("plain", [RIG])):
        js = tmp_path / f"{key}.json"
        assert main(["drift", *args, "--temperatures", "5", "--times", "3", "--json", str(js)]) == 0
        out[key] = _json(js)
    capsys.readouterr()
    assert out["file"]["materials"]["line"] == "pvdf"
    assert out["file"]["summary"] == out["flag"]["summary"]
    assert out["override"]["materials"]["line"] == "nylon6"
    assert out["override"]["summary"] == out["plain"]["summary"] != out["file"]["summary"]
    # a name no catalogue has: one line naming the file's key
    named.write_text(open(RIG).read() + '\n[materials]\nline = "unobtainium"\n')
    assert main(["drift", str(named), "--json", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err
    assert "materials.line = 'unobtainium'" in err and err.count("\n") == 1
    assert not (tmp_path / "x.json").exists()


def test_sensitivity_includes_the_room(tmp_path, capsys):
    js = tmp_path / "s.json"
    assert main(["tolerance", RIG, "--points", "21", "--sensitivity", "--json", str(js)]) == 0
    env = _json(js)["sensitivity"]["environment"]
    assert set(env) == {"temperature", "humidity", "hours"}
    rig = paper_rig_from(RIG)
    mats, box = drift_materials(), EnvironmentBox()
    # Δ_eff is affine in ΔT and ΔRH: the central difference is the secant over ±1
    for name, s in (("temperature", lambda v: EnvState(v, 0.0, box.settle)),
                    ("humidity", lambda v: EnvState(0.0, v, box.settle))):
        d = (effective_rig(rig, s(1.0), mats, reference=box.reference).stretch
             - effective_rig(rig, s(-1.0), mats, reference=box.reference).stretch) / 2
        assert env[name]["d"]["delta"] == pytest.approx(d, rel=1e-6)
    # relaxation: Δ_eff = Δ_h (1 − r log10(t/t0)): dΔ/d ln t = −Δ_h r / ln 10
    r = mats.line.relaxation_per_decade
    assert env["hours"]["d"]["delta"] == pytest.approx(-rig.attachment.stretch * r / math.log(10),
                                                       rel=1e-6)
    # the margin's derivative against a wider difference of the margin itself
    from design.study.environment import isola_margin

    def m(v):
        return isola_margin(effective_rig(rig, EnvState(v, 0.0, box.settle), mats,
                                          reference=box.reference).rig)
    assert env["temperature"]["d"]["margin"] == pytest.approx((m(0.1) - m(-0.1)) / 0.2, rel=1e-3)
    lib = environment_sensitivities(rig, mats, box)
    assert lib["humidity"]["d"]["margin"] == pytest.approx(env["humidity"]["d"]["margin"])
    assert "the room" in capsys.readouterr().out


@pytest.mark.slow
def test_drift_json_plot_and_what_a_lab_reads(tmp_path, capsys):
    js, png = tmp_path / "d.json", tmp_path / "d.png"
    assert main(["drift", RIG, "--line-material", "pvdf", "--temperature", "1", "--humidity", "2",
                 "--temperatures", "7", "--times", "9", "--json", str(js), "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "start at least" in out and "hold the room to" in out
    d = _json(js)
    assert len(d["temperatures_K"]) == 7 and len(d["hours"]) == 9
    # the catalogue the room came from (the shipped one), by path and by its bytes
    inp = json.loads(js.read_text())["provenance"]["inputs"]
    assert inp["catalogue_file"] == str(DEFAULT_CATALOGUE)
    assert inp["catalogue_sha256"] == hashlib.sha256(DEFAULT_CATALOGUE.read_bytes()).hexdigest()
    assert len(d["jump_up_hz"]) == 7 and len(d["jump_up_hz"][0]) == 9
    s = d["summary"]
    assert s["worst"]["slack"] is False and s["worst"]["margin_environment"] > 0
    # the stepped-sine jumps lie inside the band (the slow flow's lower branch ends)
    for row_u, row_lo, row_hi in zip(d["jump_up_hz"], d["band_lo_hz"], d["band_hi_hz"]):
        for u, lo, hi in zip(row_u, row_lo, row_hi):
            if u is not None:
                assert lo - 1e-6 <= u <= hi + 1e-6
    # relaxation in log time: the jumps' shift over a test falls with the start time, and the
    # recommended start is where it drops below one step
    sh = [v for v in s["relaxation"]["shift_over_test_hz"] if v is not None]
    assert all(a >= b - 1e-9 for a, b in zip(sh, sh[1:]))
    assert s["wait_h"] > 1.0 and s["relaxation"]["shift_at_settle_hz"] > s["step_hz"]
    assert png.stat().st_size > 20_000


@pytest.mark.parametrize("args, field", [
    (["drift", RIG, "--duration", "-1"], "--duration"),
    (["drift", RIG, "--humidity", "60"], "environment.humidity"),  # 50 ± 60 %RH
    (["drift", RIG, "--assembly-humidity", "120"], "--assembly-humidity"),
    (["drift", RIG, "--temperature", "nan"], "--temperature"),
    (["drift", RIG, "--line-material", "silk"], "--line-material"),
    (["drift", RIG, "--times", "1"], "--times"),
    (["tolerance", RIG, "--param", "hours", "--range", "-1", "10"], "--range"),
    # the room's scans keep to the limits of the room's flags (below absolute zero, 150 %RH)
    (["tolerance", RIG, "--param", "temperature", "--range", "-1000", "1000"], "within ±30 K"),
    (["tolerance", RIG, "--param", "humidity", "--range", "-100", "100"], "within 0-100 %RH"),
    (["tolerance", RIG, "--param", "hours", "--range", "1", "1e6"], "at most 1000 h"),
    (["tolerance", RIG, "--param", "temperature", "--container-material", "tin"],
     "--container-material"),
])
def test_bad_room_flags_are_one_line_exit_2_nothing_written(tmp_path, capsys, args, field):
    js, png = tmp_path / "x.json", tmp_path / "x.png"
    assert main(args + ["--json", str(js), "--plot", str(png)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0]
    assert not js.exists() and not png.exists()


@pytest.mark.parametrize("snippet, field", [
    ('[materials.pvdf]\nexpansion = "-5e-5 /K"\n', "materials.pvdf.expansion"),
    ("[materials.pvdf]\nexpansion = -50\n", "materials.pvdf.expansion"),  # ppm/K, no unit
])
def test_drift_rejects_a_catalogue_expansion_without_units(tmp_path, capsys, snippet, field):
    bad = tmp_path / "bad.toml"
    bad.write_text(DEFAULT_CATALOGUE.read_text() + "\n" + snippet)
    js = tmp_path / "x.json"
    assert main(["drift", RIG, "--catalogue", str(bad), "--json", str(js)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0]
    assert not js.exists()


def test_the_wait_after_assembly_linearised_and_by_bisection():
    """The bench protocol's wait (one central difference, Δ_eff linear in log t) against the
    drift command's bisection on the inner curves themselves (Table 3: about 5.2 h)."""
    from design.commands.drift import _shift, wait_time
    from design.physics.response import STEP_HZ
    from design.study.room import relaxation_wait

    rig, mats, box = paper_rig_from(RIG), drift_materials(), EnvironmentBox()
    lin = relaxation_wait(rig, mats, box, STEP_HZ)
    at = _shift(rig, mats, box, box.settle)
    assert lin["shift_at_settle_hz"] == pytest.approx(at, rel=0.02)
    assert lin["wait_h"] == pytest.approx(wait_time(rig, mats, box, STEP_HZ, at), rel=0.03)
    # and the bisection's answer is where the shift crosses one step
    w = wait_time(rig, mats, box, STEP_HZ, at)
    assert _shift(rig, mats, box, 0.98 * w) > STEP_HZ > _shift(rig, mats, box, 1.02 * w)
