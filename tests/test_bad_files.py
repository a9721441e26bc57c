"""Files a lab may hand the tool by mistake, and folders it cannot write: one line naming the
flag or file, exit status 2, nothing written (found by an audit that ran every command on
some 2500 bad inputs)."""

import errno
import json
import os

import pytest

import design.io as io
from design.cli import main
from design.rig import MODELS_DIR
from shared import SMALL

TABLE3 = MODELS_DIR / "table3.toml"


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("data, what", [
    ("# réglage du banc\n".encode("latin-1") + TABLE3.read_bytes(), "byte 0xe9"),
    (b"\x89PNG\r\n\x1a\n\x82\x00\xff", "not a UTF-8 text file"),
    (TABLE3.read_text().encode("utf-16"), "not a UTF-8 text file"),
])
def test_a_rig_file_that_is_not_utf8_is_one_line(tmp_path, capsys, data, what):
    rig = tmp_path / "rig.toml"
    rig.write_bytes(data)
    out = tmp_path / "p.json"
    assert main(["params", str(rig), "--json", str(out)]) == 2
    err = _one_line(capsys)
    assert "RIG" in err and str(rig) in err and what in err and "save it as UTF-8" in err
    assert not out.exists()


def test_a_byte_order_mark_is_read_past(tmp_path, capsys):
    rig = tmp_path / "rig.toml"
    rig.write_bytes(b"\xef\xbb\xbf" + TABLE3.read_bytes())  # as some editors save UTF-8
    assert main(["params", str(rig)]) == 0
    assert "mu  = 0.01875" in capsys.readouterr().out


def test_a_catalogue_that_is_not_utf8_is_one_line(tmp_path, capsys):
    cat = tmp_path / "parts.toml"
    cat.write_bytes(b"# \xe9tag\xe8re\n")
    assert main(["propose", "--catalogue", str(cat)]) == 2
    assert "--catalogue" in _one_line(capsys)


def _refuse_in(folder, monkeypatch):
    """Files cannot be created in ``folder`` (as on a read-only mount, which stops root too)."""
    real = io._create_temporary

    def create(path):
        if os.path.dirname(os.path.abspath(path)) == str(folder):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))
        return real(path)

    monkeypatch.setattr(io, "_create_temporary", create)


@pytest.mark.parametrize("argv", [
    ["params", str(TABLE3), "--json", "{ro}/p.json"],
    ["frc", str(TABLE3), "--points", "200", "--no-floquet", "--json", "{ok}/f.json", "--plot",
     "{ro}/f.png"],
    ["propose", "--top", "1", "--out", "{ro}/report"],
    ["sweep", str(TABLE3), "--model", "lumped", "--from", "29", "--to", "28.5", "--step", "0.5",
     "--no-progress", "--csv", "{ok}/s.csv", "--checkpoint", "{ro}/s.ck"],
])
def test_an_unwritable_output_folder_is_found_before_any_work(tmp_path, capsys, monkeypatch, argv):
    ro, ok = tmp_path / "ro", tmp_path / "ok"
    ro.mkdir()
    ok.mkdir()
    _refuse_in(ro, monkeypatch)
    assert main([a.format(ro=ro, ok=ok) for a in argv]) == 2
    err = _one_line(capsys)
    assert "cannot be written there (Read-only file system)" in err
    assert os.listdir(ro) == [] and os.listdir(ok) == []  # nothing written, not even the others


@pytest.mark.parametrize("content, what", [
    ([0.0, 0.0, 0.0, 0.0], "no 'final_state'"),
    ({"final_state": ["a", "b", "c", "d"]}, "must be a list of numbers"),
    ({"final_state": [0.0, 0.0, 0.0, 0.0], "phase": "abc"}, "must be a finite number"),
    ({"final_state": [0.0, 0.0, 0.0, 0.0], "phase": None}, "must be a finite number"),
])
def test_a_malformed_start_file_is_one_line(tmp_path, capsys, content, what):
    start = tmp_path / "s.json"
    start.write_text(json.dumps(content))
    out = tmp_path / "o.json"
    assert main(["sweep", str(TABLE3), "--model", "lumped", "--from", "29", "--to", "28.5",
                 "--step", "0.5", "--no-progress", "--start", str(start), "--json", str(out)]) == 2
    err = _one_line(capsys)
    assert "--start" in err and what in err
    assert not out.exists()


def test_a_negative_seed_is_one_line(capsys):
    assert main(["tolerance", str(TABLE3), "--points", "21", "--monte-carlo", "8", "--normal",
                 "stretch=1e-5", "--seed", "-1", "--workers", "1"]) == 2
    assert "--seed = -1" in _one_line(capsys)


def test_an_unreadable_data_file_is_one_line(tmp_path, capsys, monkeypatch):
    data = tmp_path / "sweeps.csv"
    data.write_text("sweep,direction,f_hz,acc\na,up,20,1\n")
    real = type(data).read_text

    def read_text(self, *a, **k):
        if self == data:
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(self))
        return real(self, *a, **k)

    monkeypatch.setattr(type(data), "read_text", read_text)
    assert main(["compare", str(TABLE3), str(data)]) == 2
    err = _one_line(capsys)
    assert str(data) in err and "cannot be read (Permission denied)" in err


@pytest.mark.parametrize("argv, flag, what", [
    (["params", "{rig}", "--json", "{rig}"], "--json", "is an input file (RIG)"),
    (["sweep", "{rig}", "--model", "lumped", "--from", "29", "--to", "28.5", "--step", "0.5",
      "--no-progress", "--csv", "{rig}"], "--csv", "is an input file (RIG)"),
    (["compare", "{rig}", "{data}", "--plot", "{data}"], "--plot", "is an input file (DATA)"),
    (["frc", "{rig}", "--points", "200", "--no-floquet", "--json", "{tmp}/o.out", "--plot",
      "{tmp}/o.out"], "--plot", "is also the file of --json"),
])
def test_an_output_never_overwrites_an_input_or_another_output(tmp_path, capsys, argv, flag, what):
    rig, data = tmp_path / "rig.toml", tmp_path / "sweeps.csv"
    rig.write_bytes(TABLE3.read_bytes())
    data.write_text("sweep,direction,f_hz,acc\na,up,20,1\na,up,21,1.1\n")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert main([a.format(rig=rig, data=data, tmp=tmp_path) for a in argv]) == 2
    err = _one_line(capsys)
    assert flag in err and what in err
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # untouched


@pytest.mark.parametrize("content", [None, b"\x00\x01 not json", b'{"x": 1}'])
def test_a_checkpoint_path_that_holds_another_file_is_refused(tmp_path, capsys, content):
    # the sweep replaces its checkpoint after every step and removes it at the end: a file
    # that is not a sweep checkpoint (here the rig file itself, or any other) must survive
    rig = tmp_path / "rig.toml"
    rig.write_bytes(TABLE3.read_bytes())
    ck = rig if content is None else tmp_path / "other.json"
    if content is not None:
        ck.write_bytes(content)
    kept = ck.read_bytes()
    assert main(["sweep", str(rig), "--model", "lumped", "--from", "29", "--to", "28.5", "--step",
                 "0.5", "--no-progress", "--checkpoint", str(ck)]) == 2
    assert "is not a sweep checkpoint" in _one_line(capsys)
    assert ck.read_bytes() == kept


def test_an_input_error_raised_in_a_worker_process_arrives_as_itself():
    # an InputError crosses back from a pool's worker pickled; it must arrive as itself, not
    # as a broken pool
    import pickle

    from design.errors import InputError, MissingInput, finite_number
    from design.physics.mhb import BalanceNotConverged
    from design.study.executors import open_executor

    for e in (InputError("a.b", 1.0, "must be 2", "r.toml"), MissingInput("no input", "give X"),
              BalanceNotConverged("--harmonics", "auto", "did not converge")):
        back = pickle.loads(pickle.dumps(e))
        assert type(back) is type(e) and str(back) == str(e) and back.field == e.field
    with open_executor(workers=2) as ex:
        fut = ex.submit(finite_number, "attachment.mass", -1.0, positive=True, source="r.toml")
        with pytest.raises(InputError) as info:
            fut.result()
    assert type(info.value) is InputError and info.value.field == "attachment.mass"
    assert str(info.value).startswith("r.toml: attachment.mass = -1.0: must be")


def test_an_undamped_shaker_is_refused_before_a_tolerance_scan_on_a_pool(tmp_path, capsys):
    # the scan's other points may be invalid, the present rig may not: refused naming the
    # rig's field before any worker starts, not a scan of invalid points reported as "no
    # inner detached curve at the present value" (what a review found, with exit 0)
    rig = tmp_path / "rig.toml"
    rig.write_text(TABLE3.read_text().replace("damping = 1.96", "damping = 0.0", 1))
    assert "damping = 0.0" in rig.read_text()
    out = tmp_path / "t.json"
    for scan in (["--workers", "2"], ["--param", "temperature"]):  # a rig input, the room
        assert main(["tolerance", str(rig), "--points", "21", *scan, "--json", str(out)]) == 2
        err = _one_line(capsys)
        assert "shaker.damping = 0.0: gives zeta_s = 0, which must be positive for the isola" in err
        assert not out.exists()


def test_no_command_is_one_line(capsys):
    assert main([]) == 2
    err = _one_line(capsys)
    assert "give a command" in err and "propose" in err


# every design variable from a range (no parts), each on a grid of 9 points
RANGES = """
[ranges]
grid = 9
container_diameter = [0.05, 0.1]
line_diameter = [0.2e-3, 0.5e-3]
line_modulus = 3e9
line_strength = 6e8
stretch = [0.1e-3, 1e-3]
mass = [1e-3, 5e-3]
tube_diameter = 0.008
tube_length = 0.03
"""


@pytest.mark.parametrize("change, field", [
    (("count = 2\n", "count = 1000000\n"), "patch[0].count"),
    (("[[patch]]", "[attachment]\npairs = 1000\n\n[[patch]]"), "attachment.pairs"),
    (("[[patch]]", "[attachment]\ngravity = 1000.0\n\n[[patch]]"), "attachment.gravity"),
    # each count within its cap, but the search enumerates every stack of them: six more
    # patch lists of count 50 are 51^6 times the stacks, 10^12 designs (it ran for days)
    (("[[tube]]", "".join(f'[[patch]]\nname = "p{i}"\nthickness = {11 + i}e-6\ncount = 50\n\n'
                          for i in range(6)) + "[[tube]]"), "catalogue = 1900399082496: "
     "1900399082496 combinations (2 containers x 3 lines x 158366590208 stretches"),
    # a catalogue of four ranges: grid^4 designs (300: numpy asked for 60 GiB, a MemoryError
    # traceback)
    ((SMALL, RANGES.replace("grid = 9", "grid = 3000")), "ranges.grid = 3000: gives "
     "81000000000000 combinations (3000 containers x 3000 lines x 3000 stretches"),
])
def test_a_catalogue_beyond_the_rig_files_limits_is_one_line(tmp_path, capsys, change, field):
    # a rig file allows at most 100 pairs and 100 m/s²; a catalogue's stack counts are
    # enumerated (10^6 patches ran the machine out of memory), and so are its designs: at
    # most 10^6 of them
    assert change[0] in SMALL
    cat = tmp_path / "parts.toml"
    cat.write_text(SMALL.replace(*change, 1))
    assert main(["propose", "--catalogue", str(cat)]) == 2
    assert field in _one_line(capsys)


@pytest.mark.parametrize("extra", [["--catalogue", "nope.toml"], ["--line-material", "pvdf"],
                                   ["--container-material", "glass"]])
def test_room_flags_on_a_run_without_the_room_are_one_line(capsys, extra):
    # tolerance of the stretch (no --sensitivity) does not read the room: its flags would be
    # ignored, and a missing catalogue would pass unnoticed
    assert main(["tolerance", str(TABLE3), "--points", "21", *extra]) == 2
    err = _one_line(capsys)
    assert extra[0] in err and "does not use the room" in err


@pytest.mark.parametrize("argv, data, what", [
    (["compare", "{rig}", "{data}"], "sweep,f_hz,acc\na,20,1\na,5000,1.1\n",
     "line 3, column f_hz = 5000.0"),
    (["fit", "{rig}", "{data}"], "sweep,f_hz,acc\na,20,1\na,5000,1.1\n",
     "line 3, column f_hz = 5000.0"),
    (["fit", "{rig}", "--jumps", "{data}"], "sweep,direction,f_hz\na,up,5000\n",
     "line 2, column f_hz = 5000.0"),
])
def test_data_beyond_the_drive_frequencies_of_the_model_is_one_line(tmp_path, capsys, argv,
                                                                    data, what):
    # at 5000 Hz the amplitude relation lost its root to rounding (an IndexError; so did
    # 1e308 Hz, now refused when read). The Table 3 rig's analysis handles 0.179 ... 329.4 Hz
    # (0.01 min(1, Omega0) ... 10 max(1, Omega0) times f_s = 32.93 Hz)
    csv = tmp_path / "d.csv"
    csv.write_text(data)
    out = tmp_path / "o.json"
    assert main([a.format(rig=TABLE3, data=csv) for a in argv] + ["--json", str(out)]) == 2
    err = _one_line(capsys)
    assert what in err and "must lie between 0.179 and 329.4 (Hz)" in err and str(csv) in err
    assert not out.exists()


@pytest.mark.parametrize("argv", [["fit", "--shaker", "{data}"], ["compare", "{rig}", "{data}"]])
def test_a_frequency_no_shaker_drives_is_one_line_when_read(tmp_path, capsys, argv):
    # the bare-shaker fit has no rig to bound the frequencies: 1e308 Hz made |X|/F = acc/ω²
    # underflow to 0 and its half-power start took the log of it (math domain error)
    csv = tmp_path / "d.csv"
    csv.write_text("sweep,f_hz,acc,force_n\n" + "".join(f"a,{f},{a},1\n" for f, a in
                                                       ((20, 1), (25, 1.5), (30, 2), (35, 2.5),
                                                        (40, 3), ("1e308", 1.1))))
    assert main([a.format(rig=TABLE3, data=csv) for a in argv]) == 2
    err = _one_line(capsys)
    assert "line 7, column f_hz = '1e308': must lie between 0.001 and 100000 Hz" in err


@pytest.mark.parametrize("change, field", [
    (("force = 1.8 ", "force = 1e-300 "), "shaker.force"),
    (("stroke = 6.5e-3 ", "stroke = 1e300 "), "rating.stroke"),
])
def test_a_shaker_file_is_checked_as_a_rig_files_shaker(tmp_path, capsys, change, field):
    # a force of 1e-300 N passed the shaker file (positive, finite) and reached the search as
    # gamma = 0, where math.log(gamma) failed (math domain error); a rig file's [shaker]
    # refuses it: SI inputs have magnitudes 1e-15 ... 1e15
    from design.study.catalogue import DEFAULT_SHAKER

    text = DEFAULT_SHAKER.read_text()
    assert change[0] in text
    sh = tmp_path / "shaker.toml"
    sh.write_text(text.replace(*change, 1))
    assert main(["propose", "--shaker", str(sh)]) == 2
    err = _one_line(capsys)
    assert f"{field} = " in err and "the magnitude of a rig's SI inputs lies between 1e-15" in err


FIG3A = ["--mu", "0.2", "--Omega0", "0.2", "--zeta-s", "0.02", "--zeta", "0.03"]


@pytest.mark.parametrize("argv, what", [
    # 1e308 Hz overflowed the amplitude relation (RuntimeWarnings, exit 0, NaN curves)
    (["frc", str(TABLE3), "--fmax", "1e308"], "--fmax = 1e+308: must lie between 0.179 and 329.4 (Hz)"),
    (["frc", *FIG3A, "--gamma", "0.022", "--Omega-max", "1e300"],
     "--Omega-max = 1e+300: must lie between 0.002 and 10 (Omega"),
    # a sweep at 1 MHz stepped the lumped model at the drive's period for days
    (["sweep", str(TABLE3), "--model", "lumped", "--from", "1e6", "--to", "1e6", "--step", "1"],
     "--from = 1000000.0: must lie between 0.179 and 329.4 (Hz)"),
    (["sweep", str(TABLE3), "--model", "lumped", "--from", "20", "--to", "5000", "--step", "10"],
     "--to = 5000.0: must lie between 0.179 and 329.4 (Hz)"),
    # gamma² underflowed in the cubic (divide by zero); below 1e-30 the hardening is nil
    (["frc", *FIG3A, "--gamma", "1e-300"], "--gamma = 1e-300: must be 0 (a linear attachment) "
                                           "or lie between 1e-30 and 1e+30"),
    (["drift", str(TABLE3), "--duration", "1e300"], "--duration = 1e+300: must be at most 1000 h"),
    (["tolerance", str(TABLE3), "--span", "1e300"], "--span = 1e+300: must be a number greater "
                                                    "than 1 and at most 1000"),
    (["tolerance", str(TABLE3), "--patch", "1e300"], "--patch = 1e+300: must lie between 0.001 "
                                                     "and 10 mm"),
    # a step's cap of 1e9 periods: a step that never settles (near a Neimark-Sacker point)
    # would have run for weeks; the same cap as the ramp's
    (["sweep", str(TABLE3), "--model", "lumped", "--from", "29", "--to", "28.5",
      "--max-periods", "1000000000"], "--max-periods = 1000000000: must be an integer from 8 "
                                      "to 100000"),
    # 10^12 samples asked numpy for 7 TiB of draws after the scan (a MemoryError traceback);
    # a sample takes about 3 ms, one verified in Drake seconds
    (["tolerance", str(TABLE3), "--points", "21", "--monte-carlo", "1000000000000", "--normal",
      "stretch=1e-5"], "--monte-carlo = 1000000000000: must be an integer from 1 to 1000000"),
    (["tolerance", str(TABLE3), "--points", "21", "--monte-carlo", "1001", "--verify",
      "--normal", "stretch=1e-5"], "--monte-carlo = 1001: must be an integer from 1 to 1000 "
                                   "(samples verified in Drake"),
    # the region map's damping and axes: beyond the analysis's ranges the resultants
    # overflowed (RuntimeWarnings, then a "numerical failure" line) or ran on cells the
    # analysis does not handle (exit 0: ζ = 1000, μ up to 1e-300)
    (["region", "--resolution", "6", "--workers", "1", "--zeta-s", "1e300"],
     "--zeta-s = 1e+300: must lie between 0 and 100"),
    (["region", "--resolution", "6", "--workers", "1", "--zeta", "1000"],
     "--zeta = 1000.0: must lie between 0 and 100"),
    (["region", "--resolution", "6", "--workers", "1", "--Omega0-max", "1e300"],
     "--Omega0-max = 1e+300: must lie between 0.004 and 10000"),
    (["region", "--resolution", "6", "--workers", "1", "--mu-max", "1e-300"],
     "--mu-max = 1e-300: must lie between 4e-06 and 1000"),
])
def test_huge_or_tiny_flag_values_are_one_line(tmp_path, capsys, argv, what):
    out = tmp_path / "o.json"
    assert main([*argv, "--json", str(out)]) == 2
    assert what in _one_line(capsys)
    assert not out.exists()


def test_a_rig_whose_gamma_is_below_what_the_analysis_resolves_is_one_line(tmp_path, capsys):
    # F = 1e-14 N on the Table 3 rig: gamma = 4.68e-32, below what the cubic's squares hold
    rig = tmp_path / "rig.toml"
    rig.write_text(TABLE3.read_text().replace("force = 1.8", "force = 1e-14", 1))
    assert "force = 1e-14" in rig.read_text()
    assert main(["frc", str(rig)]) == 2
    err = _one_line(capsys)
    assert "gamma = 4.6" in err and "must be 0 (a linear attachment) or lie between 1e-30" in err
    assert "shaker.force" in err


@pytest.mark.parametrize("argv", [
    ["region", "--resolution", "8"],
    ["tolerance", str(TABLE3), "--points", "21"],
    ["propose", "--top", "1", "--verify"],
])
def test_more_workers_than_four_per_core_is_one_line(capsys, monkeypatch, argv):
    # --workers 100000 forked thousands of processes until the machine stalled; the studies
    # are CPU-bound: at most 4 processes per core (here 2 cores: 8; 9 is the first refused,
    # so that a regression forks 9 processes, not 100000)
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    assert main([*argv, "--workers", "9"]) == 2
    assert "--workers = 9: must be an integer from 1 to 8 (4 per core, 2 cores here" in _one_line(capsys)


def test_more_scan_points_than_the_cap_is_one_line(tmp_path, capsys):
    # --points 1e8 would have run for days (about 12 ms a point); 10001 is the first refused
    out = tmp_path / "t.json"
    assert main(["tolerance", str(TABLE3), "--points", "10001", "--json", str(out)]) == 2
    assert "--points = 10001: must be an integer from 5 to 10000" in _one_line(capsys)
    assert not out.exists()


@pytest.mark.parametrize("argv, what", [
    # --f-hz 1e9: the Drake steps follow the drive period, the run would have taken days
    (["--f-hz", "1e9"], "--f-hz = 1000000000.0: must lie between 0.179 and 329.4 (Hz)"),
    # a million seconds of settling at 28 Hz: 2.8e7 periods, weeks in Drake; the cap is the
    # sweep's 100000 periods (3571 s at 28 Hz)
    (["--f-hz", "28", "--settle", "1e6"], "--settle = 1000000.0: must be at most 3571 s "
                                          "(100000 periods of the drive at 28 Hz)"),
    # a playback 1e300 times slower put the frames at time indices of 1e300
    (["--f-hz", "28", "--slowdown", "1e300"], "--slowdown = 1e+300: must lie between 0.1 and "
                                              "10000"),
])
def test_an_animation_beyond_what_can_be_simulated_is_one_line_before_drake(tmp_path, capsys,
                                                                           argv, what):
    # checked against the rig's drive range before pydrake is imported
    out = tmp_path / "a.html"
    assert main(["animate", str(TABLE3), *argv, "--out", str(out)]) == 2
    assert what in _one_line(capsys)
    assert not out.exists()


@pytest.mark.parametrize("argv, flag, needs", [
    (["frc", str(TABLE3), "--points", "50", "--no-floquet", "--max-harmonics", "5"],
     "--max-harmonics = 5", "needs --harmonics auto"),
    (["isola", str(TABLE3), "--harmonics", "7", "--max-harmonics", "9"],
     "--max-harmonics = 9", "needs --harmonics auto"),
    (["sweep", str(TABLE3), "--model", "lumped", "--from", "29", "--to", "28.5",
      "--no-progress", "--ramp-periods", "10"], "--ramp-periods = 10", "needs --start ramp"),
    (["tolerance", str(TABLE3), "--points", "21", "--checkpoint", "{tmp}/ck"],
     "--checkpoint = ", "needs --monte-carlo N"),
    (["frc", str(TABLE3), "--points", "50", "--no-floquet", "--Omega-min", "0.5"],
     "--Omega-min = 0.5", "needs dimensionless input (--mu --Omega0"),
    (["frc", str(TABLE3), "--points", "50", "--no-floquet", "--Omega-max", "1.8"],
     "--Omega-max = 1.8", "with a rig file give --fmin/--fmax (Hz)"),
    # a progress line of a study that does not run
    (["tolerance", str(TABLE3), "--points", "21", "--progress", "5"],
     "--progress = 5.0", "needs --monte-carlo N; only the Monte Carlo prints progress lines"),
    (["propose", "--top", "1", "--progress", "5"], "--progress = 5.0", "needs --verify"),
    # the margins of other inputs than the stretch are not counted in patches
    (["tolerance", str(TABLE3), "--points", "21", "--param", "force", "--patch", "0.05"],
     "--patch = 0.05", "needs --param stretch"),
    (["tolerance", str(TABLE3), "--points", "21", "--param", "temperature", "--patch", "0.1"],
     "--patch = 0.1", "needs --param stretch"),
    # --range sets the scan, and a room variable has its own range
    (["tolerance", str(TABLE3), "--points", "21", "--range", "1e-4", "1e-3", "--span", "4"],
     "--span = 4.0", "needs a scan of a rig input without --range; --range sets the scan"),
    (["tolerance", str(TABLE3), "--points", "21", "--param", "hours", "--span", "3"],
     "--span = 3.0", "the room's hours is scanned over its own range"),
    (["region", "--resolution", "6", "--workers", "1", "--lines", "5"], "--lines = 5",
     "needs --harmonics H|auto"),
    (["sweep", str(TABLE3), "--model", "lumped", "--from", "29", "--to", "28.5",
      "--no-progress", "--no-gravity"], "--no-gravity = True", "needs --model drake"),
    (["sweep", str(TABLE3), "--model", "lumped", "--from", "29", "--to", "28.5",
      "--no-progress", "--label", "sweep"], "--label = 'sweep'", "needs --csv"),
    (["tolerance", str(TABLE3), "--points", "21", "--seed", "3"], "--seed = 3",
     "needs --monte-carlo N"),
    (["tolerance", str(TABLE3), "--points", "21", "--confidence", "0.9"], "--confidence = 0.9",
     "needs --monte-carlo N"),
])
def test_a_flag_the_run_would_ignore_is_one_line(tmp_path, capsys, argv, flag, needs):
    # each was silently ignored (exit 0, and the result not what was asked for); "given" is
    # an argparse default of None, so even the default's value given is refused
    out = tmp_path / "o.json"
    assert main([a.format(tmp=tmp_path) for a in argv] + ["--json", str(out)]) == 2
    err = _one_line(capsys)
    assert flag in err and needs in err
    assert not out.exists() and not (tmp_path / "ck").exists()

