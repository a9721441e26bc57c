"""Rig files: the paper's rigs load; every kind of bad input is one clear line, exit 2."""

import json
import math
import subprocess
import sys

import pytest

from design.errors import InputError
from design.rig import MODELS_DIR, load_rig, paper_rig, rig_from_dict, rig_to_toml, with_changes

GOOD = """
[shaker]
mass = 0.32
stiffness = 1.37e4
damping = 1.96
force = 1.8
[attachment]
container_diameter = 0.075
tube_diameter = 0.008
line_diameter = 0.3e-3
line_modulus = 3e9
stretch = 0.3e-3
wire_length = 0.2
mass = 0.006
pairs = 4
damping = 0.01
"""

DIRECT = """
[shaker]
mass = 0.2
stiffness = 1e4
damping = 7.55
force = 1.11
[attachment]
form = "direct"
line_stiffness = 40006.67
length = 0.034
free_length = 0.033997
mass = 0.003
pairs = 2
damping = 0.026
"""


def test_paper_rigs_load(table3, table1):
    assert table3.attachment.pairs == 4 and table1.attachment.pairs == 2
    # Section 4: l = (D - d_m)/2 = 0.0335 m, l0 ≈ 0.03345 m from Eq. (5) with l_w = 0.2 m
    assert table3.attachment.length == pytest.approx(0.0335, rel=1e-12)
    assert table3.attachment.free_length == pytest.approx(0.03345, abs=5e-7)
    # Table 2: l_G = l_m / 4
    assert table1.geometry.com_offset == pytest.approx(table1.geometry.tube_length / 4)


def test_default_wire_length():
    data = __import__("tomllib").loads(GOOD.replace("wire_length = 0.2\n", ""))
    rig = rig_from_dict(data)
    # (2 + π/4) D for D = 0.075 m is 0.2089 m (docs/paper-notes.md §4)
    eps = 0.3e-3 / ((2 + math.pi / 4) * 0.075)
    assert rig.attachment.free_length == pytest.approx(0.0335 / (1 + eps), rel=1e-12)


def test_roundtrip(tmp_path, table3, table1):
    for rig in (table3, table1):
        f = tmp_path / f"{rig.name}.toml"
        f.write_text(rig_to_toml(rig))
        back = load_rig(f)
        assert back.attachment == rig.attachment and back.shaker == rig.shaker
        assert back.geometry == rig.geometry


def test_with_changes(table3):
    r2 = with_changes(table3, stretch=0.6e-3)
    # doubling Δ doubles the strain, so (l - l0) nearly doubles
    d1 = table3.attachment.length - table3.attachment.free_length
    d2 = r2.attachment.length - r2.attachment.free_length
    assert d2 / d1 == pytest.approx(2.0, rel=2e-3)
    with pytest.raises(InputError, match="param"):
        with_changes(table3, mass=0.01)  # ambiguous: shaker.mass or attachment.mass
    assert with_changes(table3, **{"attachment.mass": 0.01}).attachment.mass == 0.01


def _edit(text, old, new):
    assert old in text, old
    return text.replace(old, new, 1)


BAD = {
    "missing section": (GOOD.split("[attachment]")[0], "attachment"),
    "missing field": (_edit(GOOD, "force = 1.8\n", ""), "shaker.force"),
    "unknown key": (_edit(GOOD, "force = 1.8\n", "force = 1.8\nforse = 2\n"), "shaker.forse"),
    "unknown section": (GOOD + "\n[extra]\na = 1\n", "extra"),
    "negative mass": (_edit(GOOD, "mass = 0.006", "mass = -0.006"), "attachment.mass"),
    "zero shaker stiffness": (_edit(GOOD, "stiffness = 1.37e4", "stiffness = 0"), "shaker.stiffness"),
    "NaN damping": (_edit(GOOD, "damping = 1.96", "damping = nan"), "shaker.damping"),
    "inf force": (_edit(GOOD, "force = 1.8", "force = inf"), "shaker.force"),
    "string value": (_edit(GOOD, "mass = 0.32", 'mass = "heavy"'), "shaker.mass"),
    "slack line (stretch 0)": (_edit(GOOD, "stretch = 0.3e-3", "stretch = 0.0"), "attachment.stretch"),
    "negative stretch": (_edit(GOOD, "stretch = 0.3e-3", "stretch = -0.3e-3"), "attachment.stretch"),
    "D <= d_m": (_edit(GOOD, "container_diameter = 0.075", "container_diameter = 0.008"),
                 "attachment.container_diameter"),
    "pairs zero": (_edit(GOOD, "pairs = 4", "pairs = 0"), "attachment.pairs"),
    "pairs float": (_edit(GOOD, "pairs = 4", "pairs = 2.5"), "attachment.pairs"),
    "pairs bool": (_edit(GOOD, "pairs = 4", "pairs = true"), "attachment.pairs"),
    "unknown form": (_edit(GOOD, "[attachment]\n", '[attachment]\nform = "knitted"\n'), "attachment.form"),
    "direct l0 >= l": (_edit(DIRECT, "free_length = 0.033997", "free_length = 0.035"),
                       "attachment.free_length"),
    "direct l0 == l": (_edit(DIRECT, "free_length = 0.033997", "free_length = 0.034"),
                       "attachment.free_length"),
    "direct with wrapped key": (_edit(DIRECT, "pairs = 2", "pairs = 2\nstretch = 1e-4"), "attachment.stretch"),
    "negative wire length": (_edit(GOOD, "wire_length = 0.2", "wire_length = -0.2"), "attachment.wire_length"),
    "bad geometry axis": (GOOD + '\n[geometry]\nshaker_axis = "diagonal"\n', "geometry.shaker_axis"),
    "com offset outside tube": (GOOD + "\n[geometry]\ntube_length = 0.01\ncom_offset = 0.05\n",
                                "geometry.com_offset"),
    "not TOML": ("[shaker\nmass = 1", "RIG"),
    "unknown material role": (GOOD + '\n[materials]\nglue = "epoxy"\n', "materials.glue"),
    "material not a name": (GOOD + "\n[materials]\nline = 6\n", "materials.line"),
    "material blank": (GOOD + '\n[materials]\nline = " "\n', "materials.line"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_rig_raises_naming_field(tmp_path, name):
    text, field = BAD[name]
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(InputError) as exc:
        load_rig(f)
    assert exc.value.field == field
    assert "\n" not in str(exc.value)


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "design", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=120)


@pytest.mark.parametrize("name", ["negative mass", "slack line (stretch 0)", "D <= d_m", "unknown key",
                                  "missing section", "NaN damping"])
def test_bad_rig_cli_one_line_exit_2_no_output(tmp_path, name):
    text, field = BAD[name]
    f = tmp_path / "bad.toml"
    f.write_text(text)
    out = tmp_path / "out.json"
    r = _cli("params", str(f), "--json", str(out))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in r.stderr
    assert not out.exists() and not list(tmp_path.glob(".out.json*"))


@pytest.mark.parametrize("args,field", [
    (["--fmin", "40", "--fmax", "15"], "--fmin/--fmax"),
    (["--fmin", "-5", "--fmax", "15"], "--fmin"),
    (["--fmin", "0", "--fmax", "15"], "--fmin"),
    (["--fmin", "nan", "--fmax", "15"], "--fmin"),
])
def test_bad_frequency_range(tmp_path, args, field):
    out = tmp_path / "frc.json"
    r = _cli("frc", str(MODELS_DIR / "table3.toml"), *args, "--json", str(out), "--no-floquet")
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and field in r.stderr
    assert not out.exists()


def test_missing_file_and_bad_flag(tmp_path):
    r = _cli("params", str(tmp_path / "nope.toml"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "no such rig file" in r.stderr
    r = _cli("params", str(MODELS_DIR / "table3.toml"), "--bogus")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    r = _cli("params", str(MODELS_DIR / "table3.toml"), "--json", str(tmp_path / "no" / "dir.json"))
    assert r.returncode == 2 and "--json" in r.stderr


def test_params_json_keys(tmp_path):
    out = tmp_path / "p.json"
    r = _cli("params", str(MODELS_DIR / "table3.toml"), "--json", str(out))
    assert r.returncode == 0, r.stderr
    d = json.loads(out.read_text())
    from design.physics.params import rig_params

    rp = rig_params(paper_rig("table3"))
    for k in ["k", "l", "l0", "k1", "k3", "mu", "Omega0", "gamma", "zeta_s", "zeta", "f_s_hz"]:
        assert isinstance(d[k], float) and d[k] == getattr(rp, k)
    prov = d["provenance"]
    assert prov["inputs"]["rig_text"] and prov["versions"]["numpy"] and "git_commit" in prov
    assert "seed" in prov


def test_console_script_and_module_agree():
    import shutil

    exe = shutil.which("isola-rig")
    if exe is None:
        pytest.fail("console script isola-rig not installed (pip install -e .)")
    a = subprocess.run([exe, "--help"], capture_output=True, text=True, timeout=60).stdout
    b = _cli("--help").stdout
    assert a == b and "params" in a and "frc" in a


def test_materials_round_trip_and_survive_changes(tmp_path, table3):
    """[materials] names what the parts are made of (the room's drift reads it); the file
    written is the file read, and a changed input keeps them."""
    from dataclasses import replace

    from design.rig import Materials

    rig = replace(table3, materials=Materials(line="pvdf", container="glass"))
    f = tmp_path / "m.toml"
    f.write_text(rig_to_toml(rig))
    back = load_rig(f)
    assert back.materials == Materials(line="pvdf", container="glass", tube=None)
    assert with_changes(back, stretch=0.31e-3).materials == back.materials
    assert "[materials]" not in rig_to_toml(table3)  # a rig that names none writes none
