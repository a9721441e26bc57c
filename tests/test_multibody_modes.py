"""design.multibody.modes / animate and the `modes`, `animate` commands."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from design.cli import main
from design.multibody.animate import steady_vibration
from design.multibody.model import rig_geometry
from design.multibody.modes import LABELS, axial_force, lumped_modes, rig_modes
from design.physics.params import attachment_force, rig_params
from design.rig import MODELS_DIR, rig_to_toml, with_changes

pytestmark = pytest.mark.drake  # the multibody model (pydrake)


@pytest.fixture(scope="module")
def modes3(table3):
    return rig_modes(table3)


@pytest.fixture(scope="module")
def modes1(table1):
    return rig_modes(table1)


def _axial_pair(res):
    return sorted((m for m in res.modes if m.label in ("axial attachment", "shaker")),
                  key=lambda m: m.f_hz)


# ---------------------------------------------------------------- force law (issue point 4)
@pytest.mark.parametrize("which", ["table3", "table1"])
def test_axial_force_is_eq3_up_to_half_l(which, request):
    rig = request.getfixturevalue(which)
    rp = rig_params(rig)
    z = np.linspace(-0.5 * rp.l, 0.5 * rp.l, 41)
    f = axial_force(rig, z)
    ref = attachment_force(z, rp.k, rp.l, rp.l0, rig.attachment.pairs)
    nz = z != 0
    # Eq. (3) with 2n lines is the exact statics of radial lines: only round-off separates
    # them (k (L - l0) loses ~log10(l/(l-l0)) ≈ 3-4 digits), far inside the 1e-6.
    assert np.max(np.abs(f[nz] / ref[nz] - 1)) < 1e-6
    assert abs(f[~nz][0]) < 1e-12


@pytest.mark.parametrize("which", ["table3", "table1"])
def test_axial_force_fit_gives_eq4(which, request):
    rig = request.getfixturevalue(which)
    rp = rig_params(rig)
    z = np.linspace(-0.05 * rp.l, 0.05 * rp.l, 41)
    f = axial_force(rig, z)
    # cubic fit with the next odd term (z^5) to soak up the truncation; what is left, the
    # z^7 term over |z| <= l/20, biases the coefficients by O((1/20)^4) ~ 1e-5 relative
    c = np.linalg.lstsq(np.stack([z, z**3, z**5], axis=1), f, rcond=None)[0]
    assert c[0] == pytest.approx(rp.k1, rel=2e-5)  # Eq. (4b)
    assert c[1] == pytest.approx(rp.k3, rel=2e-5)  # Eq. (4c)


# ---------------------------------------------------------------- modes (issue point 3)
def test_table3_axial_modes_agree_with_eq1(table3, modes3):
    drake = _axial_pair(modes3)
    ref = lumped_modes(table3)
    assert [m.label for m in drake] == ["axial attachment", "shaker"]
    for m, (f, z) in zip(drake, ref):
        # issue acceptance: 0.5 %; with gravity the µm sag shifts them by ~1e-6 only
        assert m.f_hz == pytest.approx(f, rel=5e-3)
        assert m.zeta == pytest.approx(z, rel=5e-3)


def test_weightless_axial_modes_are_eq1_exactly(table3):
    # Without gravity the axial linearisation is exactly k1 (4b) with masses m_s and m:
    # only the eigen-solver's round-off remains
    res = rig_modes(table3, gravity=False)
    for m, (f, z) in zip(_axial_pair(res), lumped_modes(table3)):
        assert m.f_hz == pytest.approx(f, rel=1e-9)
        assert m.zeta == pytest.approx(z, rel=1e-7)


def test_table3_labels_and_frequencies(modes3):
    labels = [m.label for m in modes3.modes]
    assert sorted(labels) == sorted(["axial attachment", "shaker", "torsion", "lateral", "lateral",
                                     "tilt/wobble", "tilt/wobble"])
    assert set(labels) <= set(LABELS)
    for m in modes3.modes:
        assert m.kind == "oscillatory" and m.f_hz > 0 and 0 < m.zeta < 0.1
        assert max(m.energy.values()) > 0.99  # symmetric rig: modes are pure


def test_torsion_has_the_tension_stiffness(table3):
    # Torsion about the axis with radial lines: only the tension's geometric stiffness,
    # T r R / l per line (T = k (l - l0)), over the axial inertia m r²/2 — positive, small.
    res = rig_modes(table3, gravity=False)
    g = rig_geometry(table3)
    k_t = 2 * g.pairs * g.tension * g.tube_radius * g.container_radius / g.length
    f = math.sqrt(k_t / g.tube_inertia_axial) / (2 * math.pi)
    (tors,) = res.by_label("torsion")
    assert tors.f_hz == pytest.approx(f, rel=1e-6)  # damping ratio 2e-3 shifts |λ| by 0


def test_table1_tilt_far_lower_than_table3(table1, modes1, modes3):
    # Section 3: one plane of lines with l_G = l_m/4 wobbles; two planes (Fig. 7) stop it
    tilt1 = min(m.f_hz for m in modes1.by_label("tilt/wobble"))
    tilt3 = min(m.f_hz for m in modes3.by_label("tilt/wobble"))
    assert tilt1 < 0.1 * tilt3
    # ...and below the shaker's natural frequency: inside the band the rig is driven in
    # (Fig. 6, 10-40 Hz), where the n = 4 rig has none
    assert tilt1 < rig_params(table1).f_s_hz < tilt3
    assert modes1.equilibrium.tilt > math.radians(1)


def test_n1_has_a_neutral_swivel(table3):
    # two collinear lines: the tube turns freely about them (zero stiffness) — physics
    res = rig_modes(with_changes(table3, pairs=1))
    neutral = [m for m in res.modes if m.kind == "neutral"]
    assert len(neutral) == 1 and neutral[0].label == "tilt/wobble" and neutral[0].direction == "z"
    assert all(m.f_hz > 0 for m in res.modes if m.kind == "oscillatory")


# ---------------------------------------------------------------- line tension (issue point 5)
def test_slack_lines_are_flagged_and_rerun_tension_only(table3):
    # almost no pre-stretch: the tube's weight unloads the lower lines past zero
    rig = with_changes(table3, stretch=1e-7)
    sv = steady_vibration(rig, 30.0, settle_time=0.0, periods=1, samples_per_period=10)
    assert sv.springs_went_slack and sv.tension_only
    assert set(sv.tensions["slack"]) == {"plane0-z", "plane1-z"}
    assert sv.tensions["min"] == 0.0  # a tension-only line carries nothing, never a push


def test_paper_rig_lines_stay_taut(table3):
    sv = steady_vibration(table3, 30.0, settle_time=0.2, periods=1, samples_per_period=40)
    assert not sv.springs_went_slack and sv.tensions["slack"] == []
    assert sv.tensions["min"] > 0.5 * rig_geometry(table3).tension


# ---------------------------------------------------------------- CLI (issue point 6)
def test_modes_cli_json(tmp_path, capsys):
    out = tmp_path / "modes.json"
    assert main(["modes", str(MODELS_DIR / "table3.toml"), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Hz" in text and "mm" in text and "deg" in text
    data = json.loads(out.read_text())
    assert {"modes", "equilibrium", "provenance"} <= set(data)
    assert all({"f_hz", "zeta", "label"} <= set(m) for m in data["modes"])
    assert {"sag", "tilt"} <= set(data["equilibrium"])
    assert data["provenance"]["inputs"]["gravity"] is True
    # without gravity the modes differ, and the provenance says why
    off = tmp_path / "modes-off.json"
    assert main(["modes", str(MODELS_DIR / "table3.toml"), "--no-gravity", "--json", str(off)]) == 0
    data_off = json.loads(off.read_text())
    assert data_off["provenance"]["inputs"]["gravity"] is False
    assert data_off["equilibrium"]["sag"] != data["equilibrium"]["sag"]


def test_modes_cli_rejects_n3(tmp_path, capsys, table1):
    rig = tmp_path / "n3.toml"
    rig.write_text(rig_to_toml(with_changes(table1, pairs=3)))
    out = tmp_path / "m.json"
    assert main(["modes", str(rig), "--json", str(out)]) == 2
    err = capsys.readouterr().err
    assert "attachment.pairs" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_animate_cli_writes_offline_html(tmp_path, capsys):
    out = tmp_path / "rig.html"
    js = tmp_path / "rig.json"
    assert main(["animate", str(MODELS_DIR / "table3.toml"), "--f-hz", "30", "--out", str(out),
                 "--settle", "0.05", "--periods", "1", "--json", str(js)]) == 0
    page = out.read_text()
    assert 'id="isola-rig-provenance"' in page
    # the page and the JSON name every flag that shaped the recording
    blob = re.search(r'id="isola-rig-provenance">(.*?)</script>', page).group(1)
    for inputs in (json.loads(blob.replace("<\\/", "</"))["inputs"],
                   json.loads(js.read_text())["provenance"]["inputs"]):
        assert (inputs["f_hz"], inputs["periods"], inputs["settle"], inputs["tension_only"]) == \
            (30.0, 1, 0.05, False)
    # self-contained: three.js and meshcat are inlined, no script is fetched
    assert re.search(r"<script[^>]*\bsrc=", page) is None
    assert "minimum line tension" in capsys.readouterr().out


@pytest.mark.parametrize("extra", [["--f-hz", "0"], ["--f-hz", "25", "--periods", "100000000"]])
def test_animate_cli_bad_frequency_writes_nothing(tmp_path, capsys, extra):
    out = tmp_path / "rig.html"
    assert main(["animate", str(MODELS_DIR / "table3.toml"), *extra, "--out", str(out)]) == 2
    assert not out.exists()
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
