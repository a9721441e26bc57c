"""`isola-rig compare` and `isola-rig fit` on the command line: outputs, files, bad input."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from design.cli import main
from design.rig import MODELS_DIR, load_rig, paper_rig, with_changes
from design.study.identify import predicted_sweeps
from design.study.jumpfit import MeasuredJump, read_jumps, write_jumps
from design.study.measured import _perturb, write_sweeps

TABLE3 = str(MODELS_DIR / "table3.toml")
TRUTH = {"attachment.stretch": 0.32e-3, "attachment.damping": 0.012}


@pytest.fixture(scope="module")
def sweeps_csv(tmp_path_factory):
    truth = with_changes(paper_rig("table3"), **TRUTH)
    clean = predicted_sweeps(truth, [(15.0, 40.0, 0.5, "high"), (24.0, 32.0, 0.25, "low"),
                                     (29.0, 18.0, 0.25, "low")], labels=["a", "b", "c"])
    sw, _ = _perturb(clean.sweeps, np.random.default_rng(0), 0.02, 0.0, 0, 3.0, 0)
    path = tmp_path_factory.mktemp("data") / "sweeps.csv"
    write_sweeps(path, sw, {"note": "test"})
    return path


def _run(args, capsys):
    rc = main([str(a) for a in args])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_compare_writes_json_and_plot(sweeps_csv, tmp_path, capsys):
    js, png = tmp_path / "c.json", tmp_path / "c.png"
    rc, out, _ = _run(["compare", TABLE3, sweeps_csv, "--json", js, "--plot", png], capsys)
    assert rc == 0
    assert "verdict" in out
    d = json.loads(js.read_text())
    assert set(d) >= {"points", "jumps_measured", "jumps_predicted", "isola_observed",
                      "isola_observed_hz", "provenance"}
    assert {"sweep", "f_hz", "acc", "branch", "rel_error"} <= set(d["points"][0])
    assert png.stat().st_size > 10000
    # the provenance names the data by its bytes, not only by where it lay
    inp = d["provenance"]["inputs"]
    assert inp["data"] == str(sweeps_csv)
    assert inp["data_sha256"] == hashlib.sha256(sweeps_csv.read_bytes()).hexdigest()


def _rig_file_provenance(path) -> dict:
    """The provenance line (a JSON comment) of a rig file that `fit --out` wrote."""
    (line,) = [ln for ln in path.read_text().splitlines() if ln.startswith("# {")]
    return json.loads(line[2:])


@pytest.mark.slow
def test_fit_writes_the_fitted_rig_json_and_plot(sweeps_csv, tmp_path, capsys):
    js, png, out_rig = tmp_path / "f.json", tmp_path / "f.png", tmp_path / "built.toml"
    rc, out, _ = _run(["fit", TABLE3, sweeps_csv, "--json", js, "--plot", png, "--out", out_rig],
                      capsys)
    assert rc == 0
    d = json.loads(js.read_text())
    assert set(d) >= {"params", "correlation", "residual_rms", "points_used", "jumps_measured",
                      "jumps_fitted", "isola_observed", "fitted_rig", "diagnosis"}
    p = d["params"]["attachment.stretch"]
    assert set(p) >= {"value", "ci", "nominal", "unit"} and p["unit"] == "m"
    assert abs(p["value"] - TRUTH["attachment.stretch"]) < 0.01e-3
    built = load_rig(out_rig)
    assert built.attachment.stretch == pytest.approx(p["value"])
    assert built.name == "table3_fitted"
    assert "diagnosis: ok" in out and "NOT DETERMINED" in out  # c1 from stepped sines
    assert png.stat().st_size > 10000


@pytest.mark.parametrize("params", ["stretch", "stretch,"])
def test_fit_of_one_parameter(sweeps_csv, tmp_path, capsys, params):
    # one fitted input: its profile refits no other (an empty set of free inputs; it was an
    # IndexError)
    js = tmp_path / "one.json"
    rc, out, err = _run(["fit", TABLE3, sweeps_csv, "--params", params, "--json", js], capsys)
    assert rc == 0, err
    p = json.loads(js.read_text())["params"]
    assert list(p) == ["attachment.stretch"]
    lo, hi = p["attachment.stretch"]["ci"]
    assert lo < p["attachment.stretch"]["value"] < hi
    assert abs(p["attachment.stretch"]["value"] - TRUTH["attachment.stretch"]) < 0.01e-3


def test_fit_bad_seed_is_one_line(sweeps_csv, capsys):
    rc, _, err = _run(["fit", TABLE3, sweeps_csv, "--seed", "-1"], capsys)
    assert rc == 2 and err.count("\n") == 1 and "--seed = -1" in err


def test_fit_never_writes_over_its_input(sweeps_csv, tmp_path, capsys):
    rig = tmp_path / "rig.toml"
    rig.write_text((MODELS_DIR / "table3.toml").read_text())
    before = rig.read_text()
    rc, _, err = _run(["fit", rig, sweeps_csv, "--out", rig], capsys)
    assert rc == 2 and "is an input file" in err and err.count("\n") == 1
    assert rig.read_text() == before
    rc, _, err = _run(["fit", rig, sweeps_csv, "--out", sweeps_csv], capsys)
    assert rc == 2 and "is an input file" in err


@pytest.mark.parametrize("args, msg", [
    (["fit", TABLE3], "give exactly one of"),
    (["fit", TABLE3, "DATA", "--jumps", "J"], "give exactly one of"),
    (["fit", "--shaker", "S", TABLE3], "takes no rig file"),
    (["fit", TABLE3, "DATA", "--params", "stretch,colour"], "colour"),
    (["fit", TABLE3, "DATA", "--params", "stretch,stretch"], "named twice"),
    (["fit", TABLE3, "DATA", "--params", "mass"], "ambiguous"),
    (["fit", TABLE3, "DATA", "--box", "stretch=1:x"], "NAME=LO:HI"),
    (["fit", TABLE3, "DATA", "--box", "stretch=2e-4:1e-4"], "0 < LO < HI"),
    (["fit", TABLE3, "DATA", "--box", "force=1:3"], "is not fitted"),
    (["fit", TABLE3, "DATA", "--harmonics", "4"], "odd"),
    (["fit", TABLE3, "DATA", "--mass", "0.3"], "bare-shaker"),
    (["compare", TABLE3, "DATA", "--tol", "2"], "between 0 and 1"),
    (["fit", TABLE3, "DATA", "--reference-temperature", "-300"], "temperature"),
    (["fit", TABLE3, "DATA", "--labels", "tea_leaves"], "--labels"),
    (["compare", TABLE3, "DATA", "--labels", "tea_leaves"], "--labels"),
    (["fit", TABLE3, "--jumps", "J", "--jump-sd", "0"], "positive"),
    # a flag of another kind of data was silently ignored (exit 0)
    (["fit", TABLE3, "DATA", "--jump-sd", "0.1"], "--jump-sd = 0.1: needs --jumps; the "
                                                  "stepped-sine fit does not use it"),
    (["fit", TABLE3, "--jumps", "J", "--loss", "huber"], "--loss = 'huber': needs DATA.csv"),
    (["fit", TABLE3, "--jumps", "J", "--harmonics", "9"], "--harmonics = 9: needs DATA.csv"),
    (["fit", TABLE3, "--jumps", "J", "--labels", "slow_flow", "--law", "cubic"],
     "--law = 'cubic': needs --labels mhb with --jumps; the jump fit's --labels slow_flow"),
    (["fit", TABLE3, "--ringdown", "J", "--params", "stretch"],
     "--params = 'stretch': needs DATA.csv (stepped sines) or --jumps; the tap-test fit"),
    (["fit", "--shaker", "S", "--seed", "3"], "--seed = 3: needs DATA.csv (stepped sines) or "
                                              "--jumps; the bare-shaker fit (--shaker)"),
    # found by a review: a flag ignored without the column it needs, labels naming a law the
    # --law contradicts, a step of a kilohertz
    (["fit", TABLE3, "DATA", "--reference-temperature", "25"], "needs a temperature_c column"),
    (["fit", TABLE3, "DATA", "--labels", "mhb:cubic", "--law", "exact"], "contradicts --labels"),
    (["fit", TABLE3, "--jumps", "J", "--step", "1000"], "--step = 1000.0: must be at most 5 Hz"),
    (["fit", "--shaker", "S", "--mass", "1e300"], "--mass = 1e+300: is no physical value (kg)"),
    (["fit", "--shaker", "S", "--force", "1e-300"], "--force = 1e-300: is no physical value (N)"),
])
def test_bad_input_is_one_line_exit_2_and_nothing_written(args, msg, sweeps_csv, tmp_path, capsys):
    args = [sweeps_csv if a == "DATA" else tmp_path / "x.csv" if a in ("J", "S") else a for a in args]
    if any(a == tmp_path / "x.csv" for a in args):
        (tmp_path / "x.csv").write_text("sweep,direction,f_hz\na,up,30\n")
    js = tmp_path / "out.json"
    rc, out, err = _run(args + ["--json", js], capsys)
    assert rc == 2, (out, err)
    assert msg in err and err.count("\n") == 1 and "Traceback" not in err
    assert not js.exists()


@pytest.mark.parametrize("text, msg", [
    ("sweep,f_hz\na,20\na,21\n", "column acc"),
    ("sweep,f_hz,acc\na,20,1\na,x,2\n", "line 3, column f_hz"),
    ("sweep,f_hz,acc\na,20,-1\na,21,2\n", "must be positive"),
    ("sweep,f_hz,acc\na,20,1\na,20,2\n", "repeats line 2"),
    ("sweep,f_hz,acc\na,20,1\n", "one point"),
    ("", "is empty"),
    ("sweep,f_hz,acc,colour\na,20,1,red\na,21,1,blue\n", "unknown column"),
])
def test_bad_data_files_are_one_line_exit_2(text, msg, tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text(text)
    for cmd in (["compare", TABLE3, bad], ["fit", TABLE3, bad]):
        out_rig = tmp_path / "o.toml"
        rc, _, err = _run(cmd + ["--out", out_rig] if cmd[0] == "fit" else cmd, capsys)
        assert rc == 2 and msg in err and err.count("\n") == 1
        assert not out_rig.exists()


@pytest.mark.slow
def test_fit_from_jumps_alone(tmp_path, capsys):
    """The truth's own jumps (boundaries, step 0): Δ comes back."""
    from design.study.jumpfit import model_jumps
    from design.study.inputs import model_inputs
    from design.study.stepmodel import make_labels

    truth = with_changes(paper_rig("table3"), **TRUTH)
    cands = model_jumps(make_labels("mhb:exact", truth), truth, model_inputs(truth), (20, 40))
    jumps = [MeasuredJump("a", "down", round(cands["main_up"]["f_hz"], 3), sweep_direction="up"),
             MeasuredJump("b", "up", round(cands["isola_up"]["f_hz"], 3)),
             MeasuredJump("c", "up", round(cands["isola_down"]["f_hz"], 3))]
    path = tmp_path / "jumps.csv"
    write_jumps(path, jumps, {})
    assert [j.f_hz for j in read_jumps(path).jumps] == [j.f_hz for j in jumps]
    js, out_rig = tmp_path / "j.json", tmp_path / "j.toml"
    rc, out, _ = _run(["fit", TABLE3, "--jumps", path, "--step", "0", "--jump-sd", "0.01",
                       "--json", js, "--out", out_rig], capsys)
    assert rc == 0
    d = json.loads(js.read_text())
    p = d["params"]["attachment.stretch"]
    assert p["value"] == pytest.approx(TRUTH["attachment.stretch"], rel=2e-3)
    assert p["ci"][0] <= TRUTH["attachment.stretch"] <= p["ci"][1]
    assert [j["candidate"] for j in d["jumps_fitted"]] == ["main_up", "isola_up", "isola_down"]
    assert load_rig(out_rig).attachment.stretch == pytest.approx(p["value"])
    # the fitted rig file says what it was fitted to: the data file and its hash, the flags
    prov = _rig_file_provenance(out_rig)
    inp = prov["inputs"]
    assert inp["jumps"] == str(path) and inp["data"] is None
    assert inp["jumps_sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert inp["rig_file"] == str(TABLE3) and inp["step"] == 0 and inp["jump_sd"] == 0.01
    assert "rig_text" not in inp and prov["git_commit"] == d["provenance"]["git_commit"]


@pytest.mark.parametrize("text, msg", [
    ("sweep,f_hz\na,30\n", "column direction"),
    ("sweep,direction,f_hz\na,sideways,30\n", "must be up or down"),
    ("sweep,direction,f_hz\na,up,-30\n", "must be positive"),
    ("sweep,direction,f_hz\na,up,30\na,up,30\n", "repeats the jump"),
    ("sweep,direction,f_hz,sd_hz\na,up,30,0\n", "must be positive"),
])
def test_bad_jump_files(text, msg, tmp_path, capsys):
    bad = tmp_path / "j.csv"
    bad.write_text(text)
    rc, _, err = _run(["fit", TABLE3, "--jumps", bad], capsys)
    assert rc == 2 and msg in err and err.count("\n") == 1


def test_fit_ringdown_gives_the_stretch_and_c1(tmp_path, capsys):
    from design.study.ringdown import simulate_ringdown, write_ringdown

    truth = with_changes(paper_rig("table3"), **TRUTH)
    tap = tmp_path / "tap.csv"
    write_ringdown(tap, simulate_ringdown(truth, noise=0.05, duration=4.0, law="exact"), {})
    js, out_rig = tmp_path / "r.json", tmp_path / "r.toml"
    rc, out, _ = _run(["fit", TABLE3, "--ringdown", tap, "--json", js, "--out", out_rig], capsys)
    assert rc == 0
    built = load_rig(out_rig)
    assert built.attachment.stretch == pytest.approx(TRUTH["attachment.stretch"], rel=1e-3)
    assert built.attachment.damping == pytest.approx(TRUTH["attachment.damping"], rel=0.02)
    assert "fitted_rig" in json.loads(js.read_text())


def test_fit_shaker_writes_a_shaker_file_propose_reads(tmp_path, capsys):
    from design.study.catalogue import load_shaker
    from design.study.fit_shaker import shaker_acceleration
    from design.study.measured import Sweep

    f = np.round(np.arange(20.0, 45.0, 0.25), 6)
    a = shaker_acceleration(f, 0.32, 1.37e4, 1.96, 1.8)
    rng = np.random.default_rng(1)
    bare = tmp_path / "bare.csv"
    write_sweeps(bare, [Sweep("up", f, np.abs(a) * np.exp(0.01 * rng.standard_normal(f.size)),
                              force_n=np.full(f.size, 1.8))], {})
    out, png = tmp_path / "shaker.toml", tmp_path / "s.png"
    rc, text, _ = _run(["fit", "--shaker", bare, "--out", out, "--plot", png], capsys)
    assert rc == 0
    spec = load_shaker(out)
    assert spec.shaker.mass == pytest.approx(0.32, rel=0.01)
    assert spec.shaker.stiffness == pytest.approx(1.37e4, rel=0.01)
    assert png.exists()
    rc, _, err = _run(["fit", "--shaker", bare, "--out", bare], capsys)
    assert rc == 2 and "input file" in err
    # a shaker file the reader refuses (a force of 1e-20 N, no physical value): one line and
    # no output at all (the JSON and the plot were written before the file was checked)
    tiny = tmp_path / "tiny.csv"
    write_sweeps(tiny, [Sweep("up", f, np.abs(shaker_acceleration(f, 0.32, 1.37e4, 1.96, 1e-20)),
                              force_n=np.full(f.size, 1e-20))], {})
    out2, js2, png2 = tmp_path / "s2.toml", tmp_path / "s2.json", tmp_path / "s2.png"
    rc, _, err = _run(["fit", "--shaker", tiny, "--out", out2, "--json", js2, "--plot", png2],
                      capsys)
    assert rc == 2 and "shaker.force = 1e-20" in err and len(err.strip().splitlines()) == 1
    assert not any(p.exists() for p in (out2, js2, png2))


@pytest.fixture(scope="module")
def per_sweep_csvs(sweeps_csv, tmp_path_factory):
    """The same sweeps as ``sweeps_csv``, a file per sweep (as three `sweep --csv` runs)."""
    from design.study.measured import read_sweeps

    folder = tmp_path_factory.mktemp("per_sweep")
    out = []
    for sw in read_sweeps(sweeps_csv).sweeps:
        path = folder / f"{sw.label}.csv"
        write_sweeps(path, [sw], {"note": f"sweep {sw.label}"})
        out.append(path)
    return out


def test_compare_reads_a_file_per_sweep_as_one_file(sweeps_csv, per_sweep_csvs, tmp_path, capsys):
    one, three = tmp_path / "one.json", tmp_path / "three.json"
    assert _run(["compare", TABLE3, sweeps_csv, "--json", one], capsys)[0] == 0
    rc, out, err = _run(["compare", TABLE3, *per_sweep_csvs, "--json", three], capsys)
    assert rc == 0, err
    a, b = json.loads(one.read_text()), json.loads(three.read_text())
    # the same points, branches and verdict; the line numbers are each file's own
    drop = lambda pts: [{k: v for k, v in p.items() if k != "line"} for p in pts]  # noqa: E731
    assert drop(a["points"]) == drop(b["points"])
    assert [p["line"] for p in b["points"] if p["sweep"] == "b"][0] == 3  # header, then data
    assert a["isola_observed_hz"] == b["isola_observed_hz"] and a["jumps_measured"] == b["jumps_measured"]
    inp = b["provenance"]["inputs"]
    assert inp["data"] == [str(p) for p in per_sweep_csvs]
    assert inp["data_sha256"] == [hashlib.sha256(p.read_bytes()).hexdigest() for p in per_sweep_csvs]


def test_fit_reads_a_file_per_sweep_as_one_file(sweeps_csv, per_sweep_csvs, tmp_path, capsys):
    vals = []
    for data in ([sweeps_csv], per_sweep_csvs):
        js = tmp_path / f"f{len(data)}.json"
        rc, _, err = _run(["fit", TABLE3, *data, "--params", "stretch", "--json", js], capsys)
        assert rc == 0, err
        vals.append(json.loads(js.read_text())["params"]["attachment.stretch"])
    assert vals[0]["value"] == vals[1]["value"] and vals[0]["ci"] == vals[1]["ci"]


def test_a_sweep_label_in_two_files_is_one_line_exit_2(per_sweep_csvs, tmp_path, capsys):
    js = tmp_path / "x.json"
    for cmd in ("compare", "fit"):
        rc, _, err = _run([cmd, TABLE3, per_sweep_csvs[0], per_sweep_csvs[0], "--json", js], capsys)
        assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err
        assert "sweep = 'a': is in both" in err and "give each sweep its own label" in err
        assert not js.exists()


def test_data_from_sweep_csv_is_read_by_compare(tmp_path, capsys):
    """`sweep --csv` (lumped model, a few steps) writes what compare reads."""
    csv = tmp_path / "s.csv"
    rc, _, _ = _run(["sweep", TABLE3, "--from", "25", "--to", "26", "--step", "0.5", "--start",
                     "ramp", "--model", "lumped", "--csv", csv, "--label", "b", "--no-progress"],
                    capsys)
    assert rc == 0
    rc, out, _ = _run(["compare", TABLE3, csv], capsys)
    assert rc == 0 and "3 on the detached curve's lower branch" in out


def test_the_readme_example_is_the_documented_file_and_reads(tmp_path):
    from pathlib import Path

    from design.study.measured import read_sweeps

    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    section = readme.split("## Measured data back into the design", 1)[1].split("\n## ", 1)[0]
    block = section.split("```csv\n", 1)[1].split("```", 1)[0]
    doc = (root / "docs" / "measured-data.md").read_text().split("```csv\n", 1)[1].split("```", 1)[0]
    assert block == doc and block.count("\n") == 5
    csv = tmp_path / "x.csv"
    csv.write_text(block)
    assert read_sweeps(csv).sweeps[0].n == 3
    assert "isola-rig compare models/table3.toml" in section and "isola-rig fit models/table3.toml" in section


@pytest.mark.slow
def test_fit_with_a_temperature_column_holds_at_the_reference(tmp_path, capsys):
    from design.study.environment import EnvState, drift_materials, effective_rig

    truth = with_changes(paper_rig("table3"), **TRUTH)
    sweeps = []
    for T, spec, lab in zip((21.5, 24.5), [(24.0, 32.0, 0.25, "low"), (29.0, 18.0, 0.25, "low")], "bc"):
        s = predicted_sweeps(effective_rig(truth, EnvState(dT=T - 23.0), drift_materials()).rig,
                             [spec], labels=[lab]).sweeps[0]
        s.temperature_c = np.full(s.n, T)
        sweeps.append(s)
    csv, js = tmp_path / "t.csv", tmp_path / "t.json"
    write_sweeps(csv, sweeps, {})
    from design.study.catalogue import DEFAULT_CATALOGUE

    rc, _, _ = _run(["fit", TABLE3, csv, "--reference-temperature", "23", "--catalogue",
                     DEFAULT_CATALOGUE, "--json", js], capsys)
    assert rc == 0
    d = json.loads(js.read_text())
    assert d["temperature_reference_c"] == 23.0
    inp = d["provenance"]["inputs"]  # the catalogue gives the materials: it is an input
    assert inp["catalogue_file"] == str(DEFAULT_CATALOGUE)
    assert inp["catalogue_sha256"] == hashlib.sha256(DEFAULT_CATALOGUE.read_bytes()).hexdigest()
    assert abs(d["params"]["attachment.stretch"]["value"] - TRUTH["attachment.stretch"]) < 1e-6


def test_a_narrow_interval_is_printed_with_the_digits_that_tell_its_ends_apart():
    from design.commands.fit import _param_lines

    p = {"attachment.stretch": {"value": 0.165e-3, "ci": [0.16497e-3, 0.16503e-3],
                                "determined": True, "nominal": 0.15e-3}}
    (line,) = _param_lines(p)
    # it read "0.165 .. 0.165" (four digits for every interval)
    assert "(95 % 0.16497 .. 0.16503; rig file 0.15)" in line
    p["attachment.stretch"]["ci"] = [0.1644e-3, 0.1653e-3]
    assert "(95 % 0.1644 .. 0.1653;" in _param_lines(p)[0]


def test_the_free_length_box_is_on_the_pre_stretch():
    """Direct lines: the box of l0 spans half to twice the pre-stretch l - l0 (it was ±1 % of
    l0, ±110 pre-stretches on the Table 1 rig: every screen point a slack line, Ω0 = NaN)."""
    from design.study.lsq import parse_box

    rig = load_rig(MODELS_DIR / "table1.toml")
    a = rig.attachment
    e = a.length - a.free_length
    lo, hi = parse_box(rig, ["attachment.free_length"], None)["attachment.free_length"]
    assert lo == pytest.approx(a.length - 2 * e) and hi == pytest.approx(a.length - 0.5 * e)
    assert 0 < lo < a.free_length < hi < a.length


@pytest.mark.slow
def test_fit_of_a_direct_rig_fits_its_free_length_by_default(tmp_path, capsys):
    """`fit RIG DATA` on the paper's Table 1 rig (direct lines, no stretch): the default
    inputs are its pre-tension, l0, and c1 ('stretch' is not an input of a direct attachment,
    and the default --params was an error there). Data: the lumped exact law, 2 % noise."""
    from design.study.measured import simulate_measurement

    rig = load_rig(MODELS_DIR / "table1.toml")
    a = rig.attachment
    truth = {"attachment.free_length": a.free_length - 2e-6, "attachment.damping": 1.2 * a.damping}
    built = with_changes(rig, **truth)
    csv = tmp_path / "t1.csv"
    simulate_measurement(built, [(10.0, 45.0, 0.5, "rest"), (26.5, 33.8, 0.25, "ramp"),
                                 (26.5, 19.3, 0.25, "ramp")], model="lumped", force="exact",
                         noise=0.02, seed=1, labels=["a", "b", "c"], path=csv)
    js = tmp_path / "f.json"
    rc, out, err = _run(["fit", MODELS_DIR / "table1.toml", csv, "--json", js], capsys)
    assert rc == 0, err
    p = json.loads(js.read_text())["params"]
    assert list(p) == ["attachment.free_length", "attachment.damping"]
    for name, v in truth.items():
        lo, hi = p[name]["ci"]
        assert lo <= v <= hi, (name, p[name])


def test_determined_means_a_quarter_of_what_the_input_sets():
    """An interval of l0 is judged against the pre-stretch l - l0 it sets, not l0: ±1 µm on
    the Table 1 rig's 34 mm l0 is 3e-5 of it but a third of its 3 µm pre-stretch."""
    from design.study.inputs import half_width

    rig = load_rig(MODELS_DIR / "table1.toml")
    l0 = rig.attachment.free_length
    assert half_width(rig, "attachment.free_length", l0, l0 - 1e-6, l0 + 1e-6) == pytest.approx(1 / 3, rel=1e-3)
    assert half_width(rig, "attachment.damping", 0.02, 0.015, 0.025) == pytest.approx(0.25)
