"""design.study.tolerance and `isola-rig tolerance`: the existence interval of the isola in one input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from design.cli import main
from design.errors import InputError
from design.physics.isola import gamma_intervals, margin
from design.physics.params import rig_params
from design.rig import MODELS_DIR, paper_rig
from design.study.executors import open_executor
from design.study.inputs import resolve_input
from design.study.tolerance import existence_intervals, margin_at, tolerance_interval

RIG = paper_rig("table3")


@pytest.fixture(scope="module")
def stretch():
    return tolerance_interval(RIG, "stretch")


def test_stretch_upper_end_from_an_independent_root_in_Omega0(stretch):
    # γ does not depend on Δ and Ω0² ∝ Δ (Eq. 4b, 4c with Eq. 5), so the upper end is where
    # the inner interval's upper end, as a function of Ω0 alone, falls to the rig's γ.
    p = rig_params(RIG).dimensionless

    def gap(O):
        iv = gamma_intervals(p.mu, O, p.zeta_s, p.zeta).inner
        return (max(hi for lo, hi in iv) if iv else 0.0) - p.gamma

    O_hi = brentq(gap, p.Omega0, 1.5 * p.Omega0, xtol=1e-14)
    delta_hi = RIG.attachment.stretch * (O_hi / p.Omega0) ** 2
    lo, hi = stretch.interval
    # both ends converge to ~1e-9 relative (xtol_rel 1e-9 on 0.3 mm; brentq xtol 1e-14 on Ω0)
    assert hi == pytest.approx(delta_hi, rel=1e-8)
    assert stretch.margin_hi == pytest.approx(delta_hi - 0.3e-3, rel=1e-6)
    # the margin changes sign there: just inside (1e-6 relative) positive, just outside negative
    assert margin_at(RIG, "attachment.stretch", hi * (1 - 1e-6)) > 0
    assert margin_at(RIG, "attachment.stretch", hi * (1 + 1e-6)) < 0


def test_stretch_interval_facts(stretch):
    # the Table 3 rig (Δ = 0.3 mm, Section 4) has its isola; a slacker line keeps it down to
    # the scan limit (Ω0 -> 0 leaves the inner interval open below γ), a tighter one loses it
    assert stretch.exists and stretch.param == "attachment.stretch"
    assert stretch.value == 0.3e-3
    lo, hi = stretch.interval
    assert stretch.open_ends == (True, False)
    assert lo == pytest.approx(0.3e-3 / 1000)  # the default max_span
    assert 0.3e-3 < hi < 0.5e-3
    assert stretch.margin_lo == pytest.approx(0.3e-3 - lo)
    mp = stretch.margins_in_patches()
    assert mp[1] == pytest.approx(stretch.margin_hi / 0.05e-3)
    b0, b1 = stretch.band_hz
    f_s = rig_params(RIG).f_s_hz
    assert 0 < b0 < f_s < b1 or 0 < b0 < b1  # a band in Hz
    # along the way: the band shrinks to a point as Δ reaches its upper end
    inside = [s for s in stretch.scan if s["band_hz"] is not None and s["x"] > 0.3e-3]
    widths = [s["band_hz"][1] - s["band_hz"][0] for s in inside]
    assert widths == sorted(widths, reverse=True)


def test_interval_is_the_same_on_a_process_pool(stretch):
    with open_executor(workers=2) as ex:
        pooled = tolerance_interval(RIG, "stretch", executor=ex)
    assert pooled.interval == stretch.interval
    assert [s["margin"] for s in pooled.scan] == [s["margin"] for s in stretch.scan]


def test_existence_intervals_lists_every_sub_interval():
    # a margin with three positive pieces on [0, 10]: sin(x) > 0 on (0, π), (2π, 3π) and
    # the piece from 0 is open at the grid's start
    grid = np.linspace(0.1, 10.0, 200)
    f = math.sin
    ivs, opens = existence_intervals(grid, np.sin(grid), f, xtol=1e-12)
    assert len(ivs) == 2  # (0.1, π) and (2π, 3π); 3π = 9.42 < 10
    assert ivs[0] == (0.1, pytest.approx(math.pi, abs=1e-11))
    assert ivs[1] == (pytest.approx(2 * math.pi, abs=1e-11), pytest.approx(3 * math.pi, abs=1e-11))
    assert opens == [(True, False), (False, False)]


def test_existence_intervals_bisects_next_to_invalid_points():
    # positive margin up to x = 0.7, invalid (-inf) beyond: the end is found by bisection
    def f(x):
        return 1.0 if x < 0.7 else -math.inf

    grid = np.linspace(0, 1, 11)
    ivs, _ = existence_intervals(grid, [f(x) for x in grid], f, xtol=1e-10)
    assert ivs == [(0.0, pytest.approx(0.7, abs=1e-10))]


def test_direct_rig_free_length_ends_where_the_line_goes_slack():
    # Table 1 (direct lines): as l0 -> l, k1 -> 0 and the isola persists until the rig becomes
    # invalid (l0 >= l): the upper end is l itself, found by bisection to xtol.
    rig = paper_rig("table1")
    res = tolerance_interval(rig, points=41)
    assert res.param == "attachment.free_length" and res.exists
    lo, hi = res.interval
    # bisection to xtol = 1e-9 of l0 (3.4e-11 m), keeping the end on the side with the isola
    assert hi < rig.attachment.length
    assert hi == pytest.approx(rig.attachment.length, abs=4e-11)
    # the lower end: k1 grows as l0 falls, Ω0 rises out of the region (a Brent root)
    assert margin_at(rig, res.param, lo * (1 + 1e-7)) > 0 > margin_at(rig, res.param, lo * (1 - 1e-7))
    assert res.patch is None  # patches are for the stretch of a wrapped rig


def test_a_shaker_damping_below_the_analysis_floor_is_an_invalid_point_not_an_error():
    """Scanning c_s down to 1e-12 N s/m: the points whose ζ_s is below isola.ZETA_S_MIN are
    invalid (with the reason), as slack lines are; the scan does not stop at the first (a
    review found the whole scan refused). The isola persists down to the floor."""
    from design.physics.isola import ZETA_S_MIN

    rig = paper_rig("table3")
    res = tolerance_interval(rig, "shaker.damping", bounds=(1e-12, 5.0))
    bad = [p for p in res.scan if not p["valid"]]
    assert bad and all("at least 1e-12" in p["why"] for p in bad)
    lo = res.interval[0]
    zs = rig_params(paper_rig("table3")).zeta_s / rig.shaker.damping  # ζ_s per N s/m
    assert lo * zs == pytest.approx(ZETA_S_MIN, rel=1e-6)
    assert margin_at(rig, "shaker.damping", 0.5 * lo) == -math.inf < 0 < margin_at(rig, "shaker.damping", 2 * lo)


@pytest.mark.parametrize("name,match", [
    ("mass", "ambiguous"), ("damping", "ambiguous"), ("pairs", "integer"),
    ("tube_length", "geometry"), ("geometry.gravity", "geometry"), ("colour", "not a rig input"),
    ("line_stiffness", "not an input of this 'wrapped'"),
])
def test_bad_param_names(name, match):
    with pytest.raises(InputError, match=match):
        resolve_input(RIG, name)


def test_qualified_and_bare_names():
    assert resolve_input(RIG, "attachment.mass") == "attachment.mass"
    assert resolve_input(RIG, "shaker.mass") == "shaker.mass"
    assert resolve_input(RIG, "force") == "shaker.force"
    assert resolve_input(RIG, "line_diameter") == "attachment.line_diameter"


def test_no_isola_at_the_present_value_lists_where_it_is():
    # a doubled stretch (0.6 mm) is past the upper end: no interval, but the scan finds the
    # isola at smaller Δ and lists it
    from design.rig import with_changes

    rig = with_changes(RIG, stretch=0.6e-3)
    res = tolerance_interval(rig, "stretch", points=61)
    assert not res.exists and res.interval is None and res.margin_lo is None
    assert res.other_intervals and res.other_intervals[0][1] < 0.6e-3
    assert margin(rig_params(rig).dimensionless) < 0


# ---------------------------------------------------------------- the command

def test_cli_json_keys_and_plot(tmp_path, capsys):
    out, png = tmp_path / "tol.json", tmp_path / "tol.png"
    rc = main(["tolerance", str(MODELS_DIR / "table3.toml"), "--workers", "1", "--points", "61",
               "--json", str(out), "--plot", str(png)])
    assert rc == 0
    d = json.loads(out.read_text())
    for key in ("param", "interval", "value", "margin_lo", "margin_hi", "provenance"):
        assert key in d
    assert d["param"] == "attachment.stretch" and d["value"] == 0.3e-3
    assert d["margin_hi"] == pytest.approx(d["interval"][1] - d["value"], rel=1e-12)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = capsys.readouterr().out
    assert "patches of 0.05 mm" in text and "band" in text


def test_cli_other_param_and_sensitivity(tmp_path):
    out = tmp_path / "tol.json"
    rc = main(["tolerance", str(MODELS_DIR / "table3.toml"), "--param", "attachment.mass", "--workers", "1",
               "--points", "41", "--sensitivity", "--json", str(out)])
    assert rc == 0
    d = json.loads(out.read_text())
    assert d["param"] == "attachment.mass" and d["margin_lo_patches"] is None
    assert d["interval"][0] < 0.006 < d["interval"][1]
    assert d["sensitivity"]["normalised"]["mu"]["attachment.mass"] == 1.0


@pytest.mark.parametrize("argv,flag", [
    (["--param", "mass"], "ambiguous"),
    (["--param", "stretch", "--range", "1e-3", "2e-3"], "--range"),
    (["--span", "0.5"], "--span"),
    (["--patch", "0"], "--patch"),
    (["--normal", "stretch=1e-5"], "--monte-carlo"),
    (["--monte-carlo", "10"], "needs tolerances"),
])
def test_cli_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, argv, flag):
    out = tmp_path / "tol.json"
    rc = main(["tolerance", str(MODELS_DIR / "table3.toml"), "--workers", "1", "--json", str(out)] + argv)
    err = capsys.readouterr().err
    assert rc == 2 and flag in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_cli_tolerance_problems_are_found_before_any_work(tmp_path, capsys):
    """An input toleranced twice, or a tolerance file whose distribution is not a name: one
    line, exit 2, before the scan prints anything (the duplicate was found only after it)."""
    out = tmp_path / "tol.json"
    bad = tmp_path / "tol.toml"
    bad.write_text('[stretch]\ndistribution = ["normal"]\nstd = 1e-5\n')
    for extra in (["--normal", "stretch=1e-5", "--uniform", "stretch=1%"], ["--tolerances", str(bad)]):
        rc = main(["tolerance", str(MODELS_DIR / "table3.toml"), "--workers", "1", "--json",
                   str(out), "--monte-carlo", "10"] + extra)
        cap = capsys.readouterr()
        assert rc == 2 and len(cap.err.strip().splitlines()) == 1 and "Traceback" not in cap.err
        assert cap.out == "" and not out.exists()
        assert ("toleranced once" in cap.err) if "--normal" in extra else ("distribution" in cap.err)
