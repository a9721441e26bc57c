"""The optimiser: physics chain, screen, worst case, exact search, bench test, rig files."""

import itertools
import math
import tomllib

import numpy as np
import pytest

from design.physics.params import rig_params
from design.rig import load_rig, paper_rig
from design.physics import isola
from design.study import design_space as ds
from design.study import evaluate as ev_mod
from design.study import proposal, robust, screen
from design.study import search as search_mod
from design.study.catalogue import catalogue_from_dict, load_catalogue, load_shaker
from shared import SMALL, STILL_ROOM

@pytest.fixture(scope="module")
def shaker():
    return load_shaker()


@pytest.fixture(scope="module")
def small():
    return catalogue_from_dict(tomllib.loads(SMALL))


@pytest.fixture(scope="module")
def small_top3(small, shaker):
    """The branch-and-bound search of the small catalogue (shared by several tests)."""
    return search_mod.search(shaker, small, top=3)


@pytest.fixture(scope="module")
def default_top3(shaker):
    """The search of the default catalogue (shared by several tests)."""
    return search_mod.search(shaker, load_catalogue(), top=3)


@pytest.fixture(scope="module")
def default_space(shaker):
    cat = load_catalogue()
    return cat, ds.design_space(shaker, cat)


def test_enumeration(small, shaker):
    stacks = ds.patch_stacks(small)
    # 0.05 x {0,1,2} + 0.10 x {0,1,2} without the empty stack: 0.05 ... 0.30 mm, 6 distinct
    assert [round(s.stretch * 1e6) for s in stacks] == [50, 100, 150, 200, 250, 300]
    # 0.10 mm is one 0.10 shim, not two 0.05 shims (fewest pieces)
    assert stacks[1].items == (("shim 0.10", 0.10e-3, 1),)
    assert len(ds.mass_sets(small)) == 2
    space = ds.design_space(shaker, small)
    assert space.size == 2 * 3 * 6 * 2


def test_physics_matches_rig_params(default_space, shaker):
    cat, space = default_space
    res = search_mod.SearchResult(space, shaker, cat, [], {}, {}, {})
    rng = np.random.default_rng(0)
    for i in rng.choice(space.size, 25, replace=False):
        ev = ev_mod.Evaluation(int(i), ev_mod._row(space, int(i)), None, None, 0.0)
        rp = rig_params(proposal.design_rig(ev, res, "t"))
        for k in ("k1", "k3", "mu", "Omega0", "gamma", "zeta_s", "zeta", "f_s_hz"):
            # the same chain of products: agreement to rounding
            assert getattr(rp, k) == pytest.approx(ev.x[k], rel=1e-12), k


def test_elasticities_against_differences(default_space, shaker):
    """The complex-step elasticities of θ against central differences of the physics, and
    the wrapped wire's exact power laws (k1 = nEπd_w²Δ/(2 l l_w), k3 = nEπd_w²/(4l³))."""
    cat, space = default_space
    el = robust.input_elasticities(space, cat)
    laws = {"delta": (0.0, 0.5, 0.0, 0.0, 0.0), "d_w": (0.0, 1.0, 2.0, 0.0, 0.0),
            "E": (0.0, 0.5, 1.0, 0.0, 0.0), "c1": (0.0, 0.0, 0.0, 0.0, 1.0),
            "m": (1.0, -0.5, -1.0, 0.0, -1.0)}
    for i in (1234, 77, 9001):
        x0 = ev_mod._row(space, i)
        for inp in robust.TOLERANCE_INPUTS:
            h = 1e-6
            a = robust._params_at(x0, shaker.shaker, 4, **{inp: x0[inp] * math.exp(h)})
            b = robust._params_at(x0, shaker.shaker, 4, **{inp: x0[inp] * math.exp(-h)})
            for t, law, cs in zip(robust.THETA, laws[inp], el[inp][i]):
                d = (math.log(a[t]) - math.log(b[t])) / (2 * h)
                # central differences to ~1e-9; the complex step is exact to rounding
                assert cs == pytest.approx(d, abs=1e-6), (inp, t)
                assert cs == pytest.approx(law, abs=1e-12), (inp, t)


def test_screen_within_its_bounds(default_space, shaker):
    """The screen's margins and first-order worst case against exact values on a sample."""
    cat, space = default_space
    sc = screen.screen_margins(space, cat, shaker)
    est = robust.robust_estimate(space, cat, sc)
    x = space.x
    rng = np.random.default_rng(1)
    pos = np.flatnonzero((sc.margin > 0) & ~sc.need)
    errs = []
    for i in rng.choice(pos, 40, replace=False):
        m, _ = isola.margin_of(x["gamma"][i], isola.inner_intervals(x["mu"][i], x["Omega0"][i],
                                                          x["zeta_s"][i], x["zeta"][i]))
        errs.append(abs(m - sc.margin[i]))
    assert max(errs) < screen.SCREEN_DELTA
    # the worst case never beats the estimate by more than its assumed bound (the best
    # designs, where the bound decides where the search stops)
    for i in np.argsort(-est)[:12]:
        wc = robust.worst_case(ev_mod._row(space, int(i)), shaker.shaker, cat)
        assert wc.margin <= est[i] + screen.ROBUST_DELTA
    # designs flagged near the edge of the region have only a bound, never below 0 ...
    assert np.all(sc.margin[sc.need] >= 0)
    # ... unless their exact margin is asked for (the search asks for those within the
    # cheap limits); nothing else changes
    near = np.flatnonzero(sc.need)[::40]
    asked = np.zeros(space.size, dtype=bool)
    asked[near] = True
    sc2 = screen.screen_margins(space, cat, shaker, exact=asked)
    for i in near:
        m, _ = isola.margin_of(x["gamma"][i], isola.inner_intervals(x["mu"][i], x["Omega0"][i],
                                                              x["zeta_s"][i], x["zeta"][i]))
        assert sc2.margin[i] == pytest.approx(m, rel=1e-12)  # batched: equal to rounding
    assert np.array_equal(sc2.margin[~asked], sc.margin[~asked])
    assert sc2.calls == sc.calls + near.size


def test_the_screen_claims_no_isola_at_a_force_too_weak_for_any(default_space, shaker):
    """F = 1 µN puts every design's γ ~1e-15, 25 ln units or more below its inner interval:
    no design has an isola. The screen's bound near the edge of the region ignores γ, so
    `propose` said "about 428 show an inner detached curve"; their exact margins say none."""
    import dataclasses

    cat, _ = default_space
    weak = dataclasses.replace(shaker, shaker=dataclasses.replace(shaker.shaker, force=1e-6))
    space = ds.design_space(weak, cat)
    bound_only = screen.screen_margins(space, cat, weak)
    assert np.sum(bound_only.margin > 0) == np.sum(bound_only.need) > 0  # regression: 578
    sc = screen.screen_margins(space, cat, weak, exact=np.ones(space.size, dtype=bool))
    assert not np.any(sc.margin > 0)


def test_margins_ahead_prefetches_in_growing_blocks_and_gives_the_one_by_one_margins():
    """robust.margins_ahead: the same margins with the intervals prefetched as without; a
    consumer that stops at the first item has made at most two cells be computed."""
    cells = [{"mu": 0.2, "Omega0": O0, "gamma": 0.02, "zeta_s": 0.02, "zeta": 0.03}
             for O0 in np.linspace(0.15, 0.6, 11)] + [None]
    asked = []

    def plain(mu, Omega0, zeta_s, zeta):
        return tuple(isola.gamma_intervals(mu, Omega0, zeta_s, zeta).inner)

    def batched(mu, Omega0, zeta_s, zeta):
        return isola.inner_intervals(mu, Omega0, zeta_s, zeta)

    batched.prefetch = lambda cl: asked.append(len(cl)) or isola.prefetch_intervals(cl)
    a = list(robust.margins_ahead(cells, lambda c: c, plain))
    b = list(robust.margins_ahead(cells, lambda c: c, batched))
    assert [x[0] for x in a] == [x[0] for x in b] == cells
    assert [x[1] for x in a] == pytest.approx([x[1] for x in b], rel=1e-12)
    assert any(math.isfinite(x[1]) for x in a) and b[-1][1] == -math.inf
    assert asked == [2, 4, 5]  # blocks of 2, 4, 8 (the last cut to the 6 left: 5 cells, a None)
    asked.clear()
    for _ in robust.margins_ahead(cells, lambda c: c, batched):
        break
    assert asked == [2]


def test_worst_case_is_the_worst_corner(default_space, shaker):
    """Brute force over the 32 corners of the tolerance box."""
    cat, space = default_space
    sc = screen.screen_margins(space, cat, shaker)
    i = int(np.argmax(np.where(sc.need, -np.inf, sc.margin)))
    x0 = ev_mod._row(space, i)
    wc = robust.worst_case(x0, shaker.shaker, cat)
    steps = robust.tolerance_steps(cat, x0)
    worst = math.inf
    for signs in itertools.product((-1, 1), repeat=5):
        mv = {k: x0[k] + s * steps[k] for k, s in zip(robust.TOLERANCE_INPUTS, signs)}
        p = robust._params_at(x0, shaker.shaker, 4, **mv)
        m, _ = isola.margin_of(p["gamma"], isola.inner_intervals(p["mu"], p["Omega0"], p["zeta_s"], p["zeta"]))
        worst = min(worst, m)
    # the same corner, evaluated the same way: equal to rounding
    assert wc.margin == pytest.approx(worst, abs=1e-12)
    assert wc.margin < wc.nominal


@pytest.mark.slow
def test_search_equals_exhaustive(small, shaker, small_top3):
    bb = small_top3
    ex = search_mod.search(shaker, small, top=3, exhaustive=True)
    assert [e.index for e in bb.best] == [e.index for e in ex.best]
    assert [e.robust_margin for e in bb.best] == pytest.approx([e.robust_margin for e in ex.best], abs=0)
    # the bound prunes: fewer designs evaluated in full than by enumeration
    assert bb.counts["fully_evaluated"] < ex.counts["fully_evaluated"]
    for ev in bb.best:
        assert ev.feasible and all(u <= 1 for u in ev.utilisation.values())


@pytest.mark.slow
def test_limits_are_never_violated_and_bind(small, shaker, small_top3):
    top = small_top3.best[0]
    lo = top.isola_band_hz[0]
    # raise the bottom of the test band above the proposal's isola: it must go, and the
    # limit that turned it away is named
    cat = small.with_limits(band=(lo + 1.0, 50.0))
    res = search_mod.search(shaker, cat, top=3)
    assert top.index not in [e.index for e in res.best]
    for ev in res.best:
        assert ev.isola_band_hz[0] >= lo + 1.0
    assert "isola_in_band" in res.rejected_better
    d = proposal.result_dict(res)
    assert all(p["utilisation"]["isola_in_band"] <= 1 for p in d["proposals"])


def test_proposal_rig_file_round_trip(small_top3, tmp_path):
    d = proposal.result_dict(small_top3)["proposals"][0]
    path = tmp_path / "p.toml"
    path.write_text(d["rig_toml"])
    rp = rig_params(load_rig(path))
    # The rig file writes each input with the fewest digits within 1e-12 of the computed
    # value (design.rig.toml_number: 0.0045, not 0.0045000000000000005). The sum of the
    # |elasticities| of (μ, Ω0, γ, ζ_s, ζ) over the rig's inputs is at most 14.5 (γ; measured
    # on 300 designs of the default catalogue), so the numbers the file reproduces can differ
    # from the proposal's by at most ~1.5e-11 relative; 1e-9 leaves a margin of ~70 and still
    # catches an input written with fewer than ~9 significant digits.
    for k in ("mu", "Omega0", "gamma", "zeta_s", "zeta"):
        assert getattr(rp, k) == pytest.approx(d[k], rel=1e-9)
    lo, hi = d["gamma_interval"]
    assert lo < d["gamma"] < hi and d["margin"] == pytest.approx(min(math.log(d["gamma"] / lo),
                                                                      math.log(hi / d["gamma"])))
    for key in ("D", "d_w", "delta", "m", "mu", "Omega0", "gamma", "gamma_interval", "margin",
                "isola_band_hz", "rig_file"):
        assert key in d


def test_bench_test_on_the_paper_rig():
    """Table 3 rig: the detached curve's stable lower branch and its jumps (Fig. 9)."""
    from design.physics.response import inner_curve

    rp = rig_params(paper_rig("table3"))
    for method in ("slow_flow", "floquet"):
        ic = inner_curve(rp, method=method)
        lo, hi = ic.stable_hz
        assert lo < ic.start_hz < hi
        # Fig. 9, tests (b) and (c): the jumps up from the detached curve at "about 30 Hz" and
        # "about 24 Hz" (measured). Harmonic balance puts them at the Neimark-Sacker point,
        # 29.83 Hz (slow flow) / 29.91 Hz (Floquet), and at the fold, 22.65 Hz; 1.5 Hz covers
        # the paper's "about" and its 0.1 Hz steps.
        assert ic.jumps["up"].f_hz == pytest.approx(30.0, abs=1.5)
        assert ic.jumps["up"].kind == "neimark_sacker"
        assert ic.jumps["down"].f_hz == pytest.approx(24.0, abs=1.5)
        assert ic.jumps["down"].kind == "fold"
        # the fold end of the stable branch: the band's end (harmonic balance, exact) with the
        # slow flow's labels, the periodic orbits' fold next to it with Floquet's (22.66 Hz)
        if method == "slow_flow":
            assert ic.jumps["down"].Omega == ic.band[0]
        else:
            assert ic.jumps["down"].f_hz == pytest.approx(ic.band_hz[0], abs=0.03)
        # the jumps go up to the main curve: acceleration after > before
        for j in ic.jumps.values():
            assert j.acc_after > j.acc_before
        # the main curve is well above the detached curve at the start (the jump is visible)
        assert ic.gap > 2
    # the control, test (a): the main curve drops at its Neimark-Sacker point, ~36 Hz in the
    # paper; 35.75 Hz by Floquet (regression value of design.physics.floquet)
    assert ic.main_jump.kind == "neimark_sacker"
    assert ic.main_jump.f_hz == pytest.approx(35.75, abs=0.02)  # regression value


def test_default_catalogue_proposes(default_top3):
    res = default_top3
    assert len(res.best) == 3
    d = proposal.result_dict(res)
    for p in d["proposals"]:
        assert p["worst_case_margin"] > 0 and p["worst_case_margin"] <= p["margin"]
        lo, hi = p["isola_band_hz"]
        assert 10.0 <= lo < hi <= 50.0  # the default test band
        bt = p["bench_test"]
        assert p["stable_lower_branch_hz"][0] < bt["start_hz"] < p["stable_lower_branch_hz"][1]
        assert {t["direction"] for t in bt["tests"]} == {"up", "down"}


@pytest.mark.slow
def test_continuous_ranges_are_polished(shaker):
    data = tomllib.loads(SMALL)
    del data["patch"], data["container"]
    data["ranges"] = {"stretch": [0.05e-3, 0.6e-3], "container_diameter": [0.06, 0.1],
                      "container_mass": 0.03, "grid": 4}
    cat = catalogue_from_dict(data)
    res = search_mod.search(shaker, cat, top=2)
    assert res.refined and len(res.best) == 2
    grid = search_mod.search(shaker, cat, top=2, polish=False)  # the grid designs, for reference
    for ev in res.best:
        assert 0.05e-3 <= ev.x["delta"] <= 0.6e-3 and 0.06 <= ev.x["D"] <= 0.1
        assert ev.feasible
    # polishing never loses: the best polished design is at least the best grid design
    assert not grid.refined and all(e.x["delta"] in {s.stretch for s in ds.patch_stacks(cat)}
                                    for e in grid.best)
    assert res.best[0].robust_margin >= max(e.robust_margin for e in grid.best) - 1e-12
    # two distinct proposals
    a, b = res.best
    assert (a.index, round(a.x["D"], 6), round(a.x["delta"], 9)) != (b.index, round(b.x["D"], 6),
                                                                       round(b.x["delta"], 9))


@pytest.mark.slow
def test_gravity_sag_binds_on_a_vertical_shaker(shaker):
    from dataclasses import replace

    from design.study import constraints as cons

    # the default parts with the widest jar and the thinnest lines (1008 designs), in a
    # room that does not drift (nylon lines this thin go slack in the default one)
    cat = load_catalogue()
    cat = replace(cat, containers=cat.containers[-1:], lines=cat.lines[:2],
                  environment=replace(cat.environment, **STILL_ROOM))
    vert = replace(cat, attachment=replace(cat.attachment, shaker_axis="vertical"))
    ev = search_mod.search(shaker, vert, top=1).best[0]
    z, st = cons.gravity_sag(ev.x["k1"], ev.x["k3"], ev.x["m"], 9.81)
    assert ev.x["k1"] * z + ev.x["k3"] * z**3 == pytest.approx(ev.x["m"] * 9.81, rel=1e-10)
    assert st <= cons.SAG_STIFFENING and ev.utilisation["gravity_sag"] <= 1
    hor = search_mod.search(shaker, cat, top=1).best[0]
    # the softer design a horizontal shaker prefers would sag too far on a vertical one
    _, st_h = cons.gravity_sag(hor.x["k1"], hor.x["k3"], hor.x["m"], 9.81)
    assert st_h > cons.SAG_STIFFENING and hor.x["k1"] < ev.x["k1"]


def test_margin_is_the_isola_helpers(default_space):
    """margin_of on the cached intervals is design.physics.isola.margin."""
    from design.physics.isola import margin
    from design.physics.params import Params

    _, space = default_space
    x = space.x
    rng = np.random.default_rng(4)
    for i in rng.choice(np.flatnonzero(x["l"] > 0), 15, replace=False):
        p = Params(x["mu"][i], x["Omega0"][i], x["gamma"][i], x["zeta_s"][i], x["zeta"][i])
        mine, _ = isola.margin_of(p.gamma, isola.inner_intervals(p.mu, p.Omega0, p.zeta_s, p.zeta))
        theirs = margin(p)
        assert mine == theirs or (math.isinf(mine) and math.isinf(theirs)) or \
            mine == pytest.approx(theirs, abs=1e-12)


def _same_curve(a, b, rel=1e-9):
    """Band, stable lower branch and jumps (frequency and kind) of two inner curves agree."""
    assert a.method == b.method == "mhb"  # the converged balance, exact law
    assert a.band_hz == pytest.approx(b.band_hz, rel=rel)
    assert a.stable_hz == pytest.approx(b.stable_hz, rel=rel)
    for side in ("up", "down"):
        assert a.jumps[side].kind == b.jumps[side].kind
        assert a.jumps[side].f_hz == pytest.approx(b.jumps[side].f_hz, rel=rel)


@pytest.mark.slow
def test_propose_prints_what_verify_checks(default_top3):
    """One inner-curve object: the bench protocol propose prints (band, stable lower branch,
    jumps) is what verify checks, for the Table 3 rig and the top three default proposals."""
    from design.physics.params import design_params
    from design.study.evaluate import bench_curve
    from design.study.verify import prediction

    # the Table 3 rig through the optimiser's chain (design_params, bench_curve) ...
    rig = paper_rig("table3")
    a, s = rig.attachment, rig.shaker
    x = design_params(D=a.container_diameter, d_m=a.tube_diameter, d_w=a.line_diameter,
                      E=a.line_modulus, delta=a.stretch, m=a.mass, m_s=s.mass, c1=a.damping,
                      k_s=s.stiffness, c_s=s.damping, F=s.force, pairs=a.pairs,
                      wire_length=a.wire_length)
    tab3 = load_shaker()
    from dataclasses import replace

    tab3 = replace(tab3, shaker=s)
    _same_curve(bench_curve({k: float(v) for k, v in x.items()}, tab3), prediction(rig))
    # ... and the default proposals, from the JSON a lab receives and the rig files it writes
    res = default_top3
    d = proposal.result_dict(res)
    for p, ev in zip(d["proposals"], res.best):
        want = prediction(ev_rig := _rig_from_toml(p["rig_toml"]))
        _same_curve(ev.inner, want)
        assert p["stable_lower_branch_hz"] == pytest.approx(list(want.stable_hz), rel=1e-9)
        assert p["isola_band_hz"] == pytest.approx(list(want.band_hz), rel=1e-9)
        for t in p["bench_test"]["tests"]:
            j = want.jumps[t["direction"]]
            assert (t["jump_hz"], t["jump_kind"]) == (pytest.approx(j.f_hz, rel=1e-9), j.kind)
        assert ev_rig.name == p["rig_name"]


def _rig_from_toml(text):
    from design.rig import rig_from_dict

    d = tomllib.loads(text)
    return rig_from_dict(d, name=d.get("name", "rig"))
