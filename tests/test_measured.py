"""The measured-sweep CSV (design.study.measured): reader, writer, `sweep --csv`, synthetic data."""

import json
import math

import numpy as np
import pytest

from design.cli import main
from design.errors import InputError
from design.multibody.sweep import sweep_rig
from design.rig import MODELS_DIR
from design.study.measured import (G0, MeasuredData, Sweep, _perturb, read_sweeps,
                                   simulate_measurement, simulated_law, sweep_from_result,
                                   wrap_degrees, write_sweeps)

GOOD = """# a lab file: comments and blank lines are skipped
# second comment
sweep,f_hz,acc_g,force_n,phase_deg,settled,temperature_c
a,15.0,1.00,1.80,-170.0,true,21.5

a,15.1,1.02,1.79,-171.0,TRUE,21.5
a,15.2,1.05,1.81,-172.5,1,21.6
b,29.0,0.50,1.80,10.0,no,21.7
b,28.9,0.52,1.80,11.0,False,21.7
"""


def _write(tmp_path, text, name="d.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_reads_a_lab_file_in_g_with_every_column(tmp_path):
    d = read_sweeps(_write(tmp_path, GOOD))
    assert d.labels == ["a", "b"] and d.n_points == 5
    a, b = d.sweeps
    assert a.direction == "up" and b.direction == "down"
    assert a.acc == pytest.approx(np.array([1.0, 1.02, 1.05]) * 9.80665, rel=1e-15)
    assert G0 == 9.80665
    assert a.lines.tolist() == [4, 6, 7] and b.lines.tolist() == [8, 9]  # file line numbers
    assert a.settled.tolist() == [True, True, True] and b.settled.tolist() == [False, False]
    assert a.force_n.tolist() == [1.80, 1.79, 1.81]
    assert b.phase_deg.tolist() == [10.0, 11.0] and b.temperature_c.tolist() == [21.7, 21.7]
    assert d.comments[0].startswith("a lab file")
    assert "acc_g" in d.columns
    json.dumps(MeasuredData(d.sweeps).to_json(), default=lambda x: x.tolist())


def test_minimal_file_defaults_settled_and_leaves_optional_columns_out(tmp_path):
    d = read_sweeps(_write(tmp_path, "f_hz,acc,sweep\n20,3.5,up1\n20.5,3.7,up1\n"))
    (s,) = d.sweeps
    assert s.f_hz.tolist() == [20.0, 20.5] and s.acc.tolist() == [3.5, 3.7]
    assert s.settled.tolist() == [True, True]
    assert s.force_n is None and s.phase_deg is None and s.temperature_c is None


HEAD = "sweep,f_hz,acc\n"


@pytest.mark.parametrize("text,where,what", [
    ("", "d.csv", "empty"),
    ("# only comments\n\n", "d.csv", "empty"),
    (HEAD, "d.csv", "no data rows"),
    ("sweep,acc\na,3.0\n", "line 1, column f_hz", "missing"),
    ("sweep,f_hz\na,3.0\n", "line 1, column acc", "missing"),
    ("f_hz,acc\n3.0,1.0\n", "line 1, column sweep", "missing"),
    ("sweep,f_hz,acc,acc_g\na,20,1,0.1\n", "line 1, columns acc and acc_g", "give one"),
    ("sweep,f_hz,acc,speed\na,20,1,3\n", "line 1, column 'speed'", "unknown column"),
    ("sweep;f_hz;acc\na;20;1\n", "column 'sweep;f_hz;acc'", "separated by commas"),
    ("sweep,f_hz,acc,acc\na,20,1,1\n", "line 1, column 'acc'", "twice"),
    (HEAD + "a,20,1\na,twenty,1\n", "line 3, column f_hz", "must be a number (Hz)"),
    (HEAD + "a,20,1\na,21,nan\n", "line 3, column acc", "finite"),
    (HEAD + "a,20,1\na,21,inf\n", "line 3, column acc", "finite"),
    (HEAD + "a,20,1\na,21,-2.0\n", "line 3, column acc", "positive"),
    ("sweep,f_hz,acc_g\na,20,0\na,21,1\n", "line 2, column acc_g", "positive (g)"),
    (HEAD + "a,0,1\na,21,1\n", "line 2, column f_hz", "positive (Hz)"),
    (HEAD + "a,-20,1\na,21,1\n", "line 2, column f_hz", "positive (Hz)"),
    (HEAD + "a,20,1\na,21,1\na,21,1.1\n", "line 4, column f_hz", "repeats line 3"),
    (HEAD + "a,20,1\na,21,1\na,20.5,1.1\n", "line 4, column f_hz", "turns back"),
    (HEAD + "a,20,1\nb,21,1\nb,22,1\n", "line 2, column sweep", "one point"),
    (HEAD + "a,20,1\na,21,1\nb,21,1\nb,22,1\na,23,1\n", "line 6, column sweep", "contiguous"),
    (HEAD + "a,20,1\na,21\n", "line 3", "has 2 fields"),
    (HEAD + "a,20,1\n,21,1\n", "line 3, column sweep", "missing sweep label"),
    (HEAD + "a,20,1\na,21,\n", "line 3, column acc", "missing value"),
    ("sweep,f_hz,acc,settled\na,20,1,true\na,21,1,maybe\n", "line 3, column settled",
     "true or false"),
    ("sweep,f_hz,acc,force_n\na,20,1,1.8\na,21,1,0\n", "line 3, column force_n", "positive"),
    ("sweep,f_hz,acc,force_n\na,20,1,1.8\na,21,1,\n", "line 3, column force_n", "missing"),
    ("sweep,f_hz,acc,phase_deg\na,20,1,x\na,21,1,3\n", "line 2, column phase_deg", "number"),
    ("sweep,f_hz,acc,temperature_c\na,20,1,20\na,21,1,-300\n", "line 3, column temperature_c",
     "at least -50 (°C); a laboratory's temperature"),
    # a unit or typing slip, not a measurement (found by a review)
    ("sweep,f_hz,acc,temperature_c\na,20,1,20\na,21,1,5000\n", "line 3, column temperature_c",
     "at most 100 (°C)"),
    (HEAD + "a,20,1\na,21,1e300\n", "line 3, column acc", "at most 1e+15 (m/s²)"),
    ("sweep,f_hz,acc_g\na,20,1\na,21,1e300\n", "line 3, column acc_g", "at most 1.01972e+14 (g)"),
    ("sweep,f_hz,acc,force_n\na,20,1,1.8\na,21,1,1e300\n", "line 3, column force_n",
     "at most 1e+15 (N)"),
])
def test_bad_input_is_one_error_naming_line_and_column(tmp_path, text, where, what):
    with pytest.raises(InputError) as exc:
        read_sweeps(_write(tmp_path, text))
    msg = str(exc.value)
    assert "\n" not in msg
    assert str(tmp_path / "d.csv") in msg
    assert where in msg and what in msg, msg


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_sweeps(tmp_path / "nope.csv")
    p = tmp_path / "bin.csv"
    p.write_bytes(b"\xff\xfe\x00\x81sweep")
    with pytest.raises(InputError, match="UTF-8"):
        read_sweeps(p)
    # a spreadsheet's byte-order mark is not part of the first column's name
    p.write_bytes("\ufeffsweep,f_hz,acc\na,1,1\na,2,1\n".encode("utf-8"))
    assert read_sweeps(p).labels == ["a"]


def test_write_then_read_is_bit_identical(tmp_path):
    rng = np.random.default_rng(3)
    s1 = Sweep("up 15-40", np.linspace(15, 40, 7), rng.lognormal(size=7), force_n=rng.random(7) + 1,
               phase_deg=rng.uniform(-180, 180, 7), settled=rng.random(7) > 0.3,
               temperature_c=20 + rng.random(7))
    s2 = Sweep("down", np.linspace(29, 15, 5), rng.lognormal(size=5), force_n=np.ones(5),
               phase_deg=np.zeros(5), temperature_c=np.full(5, 21.0))
    p = tmp_path / "w.csv"
    write_sweeps(p, [s1, s2], {"inputs": "test"})
    assert p.read_text().startswith("# ")  # provenance lines
    d = read_sweeps(p)
    for a, b in zip([s1, s2], d.sweeps):
        assert a.label == b.label and a.direction == b.direction
        for name in ("f_hz", "acc", "force_n", "phase_deg", "settled", "temperature_c"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
    # a label the file cannot hold, or columns only some sweeps have: refused, nothing written
    q = tmp_path / "bad.csv"
    for sweeps in ([Sweep("a,b", [1, 2], [1, 1])], [Sweep("#x", [1, 2], [1, 1])],
                   [s1, Sweep("c", [1, 2], [1, 1])], [Sweep("one", [1.0], [1.0])]):
        with pytest.raises(InputError):
            write_sweeps(q, sweeps, {})
    assert not q.exists()


def test_wrap_degrees():
    assert wrap_degrees([180, -180, 190, -190, 540, 0.5]).tolist() == [180, 180, -170, 170, 180, 0.5]


def test_cli_sweep_csv_round_trip_on_the_lumped_model(tmp_path, capsys):
    rig = str(MODELS_DIR / "table3.toml")
    js, cs = tmp_path / "s.json", tmp_path / "s.csv"
    rc = main(["sweep", rig, "--from", "26", "--to", "25", "--step", "0.5", "--model", "lumped",
               "--json", str(js), "--csv", str(cs), "--label", "fig9c", "--no-progress"])
    assert rc == 0 and f"CSV: {cs}" in capsys.readouterr().out
    steps = json.loads(js.read_text())["steps"]
    d = read_sweeps(cs)
    (s,) = d.sweeps
    assert s.label == "fig9c" and s.direction == "down" and s.n == len(steps) == 3
    assert s.f_hz.tolist() == [st["f_hz"] for st in steps]
    assert s.acc.tolist() == [st["acc"] for st in steps]  # repr floats: bit-identical
    assert s.settled.tolist() == [st["settled"] for st in steps]
    assert s.force_n.tolist() == [1.8] * 3  # the rig's F (Table 3)
    phase = np.degrees([st["acc_phase"] for st in steps])  # start from rest: φ0 = 0
    assert np.allclose(np.cos(np.radians(s.phase_deg - phase)), 1.0, atol=1e-12)
    assert any(c.startswith("{") and '"inputs"' in c for c in d.comments)  # provenance
    assert simulated_law(d) == "cubic"  # the lumped model of `sweep` is Eq. (1)


def test_the_simulating_models_law_is_read_from_the_provenance(tmp_path):
    from design.io import provenance

    sw = [Sweep("a", np.array([20.0, 20.5]), np.array([1.0, 1.1]))]
    for inputs, law in (({"model": "lumped"}, "cubic"), ({"model": "lumped", "force": "exact"},
                                                         "exact"),
                        ({"model": "drake"}, "exact"), ({"rig": "x"}, None)):
        path = tmp_path / "s.csv"
        write_sweeps(path, sw, provenance(inputs))
        assert simulated_law(read_sweeps(path)) == law, inputs
    (tmp_path / "lab.csv").write_text("# bench 3, 14 May\nsweep,f_hz,acc\na,20,1.0\na,20.5,1.1\n")
    assert simulated_law(read_sweeps(tmp_path / "lab.csv")) is None  # measured: nothing said
    assert simulated_law(MeasuredData(sw, notes={"model": "lumped", "force": "exact"})) == "exact"


def test_cli_sweep_csv_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys):
    rig = str(MODELS_DIR / "table3.toml")
    cs = tmp_path / "s.csv"
    for extra in (["--to", "25", "--label", "a,b"], ["--to", "25.05"],
                  ["--to", "26", "--csv", str(tmp_path / "no" / "x.csv")]):
        argv = ["sweep", rig, "--from", "25", "--step", "0.1", "--model", "lumped",
                "--csv", str(cs), "--no-progress", *extra]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "error" in err
    assert not cs.exists()


def test_simulated_measurement_without_noise_is_the_engine(table3, tmp_path):
    p = tmp_path / "m.csv"
    d = simulate_measurement(table3, [(25, 25.5, 0.25), (25.5, 25, 0.25, "previous")],
                             noise=0.0, labels=["up", "back"], path=p)
    ref = sweep_rig(table3, 25, 25.5, 0.25, model="lumped", progress=False)
    up, back = d.sweeps
    assert np.array_equal(up.acc, ref.acc) and np.array_equal(up.f_hz, ref.f)
    assert np.array_equal(up.phase_deg, sweep_from_result(ref).phase_deg)
    # "previous": the second sweep starts where the first ended (the shaker left running)
    assert back.acc[0] == pytest.approx(up.acc[-1], rel=1e-3)
    r = read_sweeps(p)
    assert r.labels == ["up", "back"] and np.array_equal(r.sweeps[1].acc, back.acc)
    with pytest.raises(InputError):
        simulate_measurement(table3, [(25, 25.5, 0.25, "previous")])


def _clean(n=4000):
    f = np.linspace(15, 40, n)
    return [Sweep("a", f, np.full(n, 10.0), phase_deg=np.zeros(n), force_n=np.full(n, 1.8)),
            Sweep("b", f[:5][::-1], np.full(5, 2.0), phase_deg=np.zeros(5),
                  force_n=np.full(5, 1.8))]


def test_noise_is_log_normal_with_the_stated_sigma():
    out, notes = _perturb(_clean(), np.random.default_rng(7), 0.02, 1.0, 0, 3.0, 0)
    r = np.log(out[0].acc / 10.0)
    # 4000 samples: the standard error of the std is 0.02/sqrt(8000) = 2.2e-4
    assert r.std() == pytest.approx(0.02, abs=1e-3) and abs(r.mean()) < 1.5e-3
    assert out[0].phase_deg.std() == pytest.approx(1.0, abs=0.05)
    assert notes["outliers"] == [] and notes["missing"] == []


def test_outliers_and_missing_steps_are_where_the_notes_say():
    clean = _clean(40)
    out, notes = _perturb(clean, np.random.default_rng(2), 0.0, 0.0, 3, 3.0, 4)
    assert len(notes["outliers"]) == 3 and len(notes["missing"]) == 4
    assert sum(s.n for s in out) == sum(s.n for s in clean) - 4
    assert all(s.n >= 2 for s in out)
    for lab, f in notes["outliers"]:
        s = next(s for s in out if s.label == lab)
        a = s.acc[s.f_hz == f][0] / (10.0 if lab == "a" else 2.0)
        assert math.isclose(a, 3.0) or math.isclose(a, 1 / 3.0)
    missing = {(lab, f) for lab, f in notes["missing"]}
    for s in out:
        assert not any((s.label, f) in missing for f in s.f_hz)
    # sweep "b" has 5 points: dropping 40 + 3 would leave fewer than two per sweep
    with pytest.raises(InputError):
        _perturb(clean, np.random.default_rng(2), 0.0, 0.0, 0, 3.0, 43)


def test_the_documented_example_reads(tmp_path):
    from pathlib import Path

    doc = (Path(__file__).resolve().parent.parent / "docs" / "measured-data.md").read_text()
    block = doc.split("```csv\n", 1)[1].split("```", 1)[0]
    assert block.count("\n") == 5  # the five-line example
    d = read_sweeps(_write(tmp_path, block))
    (s,) = d.sweeps
    assert s.label == "c" and s.direction == "down" and s.n == 3
    assert s.force_n.tolist() == [1.80, 1.79, 1.80]


@pytest.mark.drake
def test_simulated_measurement_on_the_drake_model_agrees_with_the_lumped_one(table3):
    """Three steps at 25 Hz on the main curve, from rest: the multibody model (gravity on)
    and the lumped Eq. (1) give the same amplitudes to 1e-3 (6e-5 measured)."""
    kw = dict(noise=0.0, labels=["d"])
    d = simulate_measurement(table3, [(25, 25.2, 0.1)], model="drake", **kw).sweeps[0]
    lu = simulate_measurement(table3, [(25, 25.2, 0.1)], model="lumped", **kw).sweeps[0]
    assert d.settled.all() and np.array_equal(d.f_hz, lu.f_hz)
    assert d.acc == pytest.approx(lu.acc, rel=1e-3)
