"""The optimiser over the build tolerances × the environment box (design.study.room)."""

import dataclasses
import itertools
import math
import tomllib

import numpy as np
import pytest

from design.physics.params import rig_params
from design.study import evaluate as ev_mod
from design.study import proposal, robust, room
from design.study import search as search_mod
from design.study.catalogue import catalogue_from_dict, load_shaker
from design.study.design_space import design_space
from design.study.environment import (DriftMaterials, EnvState, effective_rig, environment_grid,
                                      load_materials)
from shared import SMALL_ROOM


@pytest.fixture(scope="module")
def shaker():
    return load_shaker()


@pytest.fixture(scope="module")
def cat():
    return catalogue_from_dict(tomllib.loads(SMALL_ROOM))


@pytest.fixture(scope="module")
def space(shaker, cat):
    return design_space(shaker, cat)


@pytest.fixture(scope="module")
def bb(shaker, cat):
    return search_mod.search(shaker, cat, top=3)


def _rig(space, i, shaker, cat):
    res = search_mod.SearchResult(space, shaker, cat, [], {}, {}, {})
    ev = ev_mod.Evaluation(i, ev_mod._row(space, i), None, None, 0.0)
    return proposal.design_rig(ev, res, "t")


def _mats(rm, i):
    m = load_materials()
    n = rm.materials_of(i)
    return DriftMaterials(line=m[n["line"]], container=m[n["container"]], tube=m[n["tube"]])


def test_corner_physics_is_the_effective_rig(space, shaker, cat):
    """The vectorised corner inputs against effective_rig of the design's rig file."""
    rm = room.room_of(space, cat)
    for i in (3, 40, 51, 70):
        rig = _rig(space, i, shaker, cat)
        x = ev_mod._row(space, i)
        for s in rm.corners:
            e = effective_rig(rig, s, _mats(rm, i), reference=rm.box.reference)
            v = room.corner_inputs(rm.at(i), rm.box, s, D=x["D"], d_m=x["d_m"], E=x["E"],
                                   delta=x["delta"])
            assert float(v["delta"]) == pytest.approx(e.stretch, rel=1e-12, abs=1e-15)
            if e.rig is None:
                continue
            ph = room._physics({k: float(q) for k, q in v.items()}, d_w=x["d_w"], m=x["m"],
                               m_s=x["m_s"], c1=x["c1"], shaker=shaker.shaker, pairs=4)
            rp = rig_params(e.rig)
            for k in ("k1", "k3", "mu", "Omega0", "gamma", "zeta"):
                assert float(ph[k]) == pytest.approx(getattr(rp, k), rel=1e-10), k
            u = float(room.gravity_utilisation(ph, x["m"], cat))
            assert (u > 1) == (e.min_tension <= 0)
            assert e.tension * (1 - u) == pytest.approx(e.min_tension, rel=1e-9, abs=1e-12)


def test_slack_limit_is_the_worst_vertex_and_corner(space, shaker, cat):
    """line_slack against brute force: every tolerance vertex at every corner."""
    rm = room.room_of(space, cat)
    u = room.slack_limit(space, cat, rm)
    t = cat.tolerances
    for i in range(0, space.size, 7):
        x = ev_mod._row(space, i)
        worst = 0.0
        for sd, sw, se, sm in itertools.product((-1, 1), repeat=4):
            d_w = x["d_w"] + sw * t.line_diameter
            E = x["E"] * (1 + se * t.line_modulus_fraction)
            m = x["m"] + sm * t.mass
            for s in rm.corners:
                v = room.corner_inputs(rm.at(i), rm.box, s, D=x["D"], d_m=x["d_m"], E=E,
                                       delta=x["delta"] + sd * t.stretch)
                ph = room._physics(v, d_w=d_w, m=m, m_s=x["m_s"], c1=x["c1"],
                                   shaker=shaker.shaker, pairs=4)
                worst = max(worst, float(room.gravity_utilisation(ph, m, cat)))
        assert u[i] == pytest.approx(worst, rel=1e-12) or (math.isinf(u[i]) and math.isinf(worst))


@pytest.mark.slow
def test_room_worst_case_is_on_a_corner(bb, shaker, cat):
    """The worst case over 16 vertices × 8 corners against a 5 × 5 × 3 grid of room states on
    every vertex (the proposals: where the claim matters)."""
    rm = bb.room
    for ev in bb.best[:2]:
        x0 = ev.x
        wc = room.worst_case_room(x0, shaker.shaker, cat, rm, ev.index)
        assert wc.evaluations == 129 and not wc.partial
        steps = robust.tolerance_steps(cat, x0)
        grid = environment_grid(rm.box, 5)
        grid = [s for s in grid if s.hours in (rm.box.hours[0], rm.box.hours[1])] + \
            [EnvState(s.dT, s.dRH, math.sqrt(rm.box.hours[0] * rm.box.hours[1])) for s in grid
             if s.hours == rm.box.hours[0]]
        worst = math.inf
        for v in robust.VERTICES:
            mv = robust.vertex_moves(x0, steps, *v)
            for s in grid:
                worst = min(worst, room.room_margin(x0, mv, s, shaker.shaker, cat, rm.at(ev.index),
                                                    rm.box)[0])
        # the grid contains the corners: never below them, and the corners are the worst
        assert wc.margin == pytest.approx(worst, abs=1e-12)
        assert wc.margin < ev.margin


@pytest.mark.slow
def test_search_with_room_equals_exhaustive(bb, shaker, cat):
    ex = search_mod.search(shaker, cat, top=3, exhaustive=True)
    assert [e.index for e in bb.best] == [e.index for e in ex.best]
    assert [e.robust_margin for e in bb.best] == pytest.approx([e.robust_margin for e in ex.best], abs=0)
    assert bb.counts["fully_evaluated"] < ex.counts["fully_evaluated"]
    # every proposal keeps its lines tight and its isola everywhere in the box
    for ev in bb.best:
        assert ev.utilisation["line_slack"] <= 1 and ev.robust_margin > 0
        assert ev.utilisation["isola_robust"] == 0


def test_the_estimate_bounds_the_exact_room_worst_case(space, shaker, cat):
    """The first-order bound over tolerances × room is never beaten by more than its error."""
    from design.study.screen import ROOM_DELTA, screen_margins

    rm = room.room_of(space, cat)
    sc = screen_margins(space, cat, shaker)
    est = room.robust_estimate_room(space, cat, sc, rm)
    sl = room.slack_limit(space, cat, rm)
    for i in np.flatnonzero((sl <= 1) & (sc.margin > 0) & ~sc.need):
        wc = room.worst_case_room(ev_mod._row(space, int(i)), shaker.shaker, cat, rm, int(i))
        assert wc.margin <= est[i] + ROOM_DELTA, i


@pytest.mark.slow
def test_nylon_in_a_humid_room_is_slack_and_named(shaker, cat):
    """Nylon lines and ±10 %RH: every design slackens, the limit is named, and the search says
    how still the room would have to be."""
    nylon = dataclasses.replace(cat, lines=tuple(dataclasses.replace(l, material="nylon6")
                                                 for l in cat.lines),
                                environment=dataclasses.replace(cat.environment, temperature=2.0,
                                                                humidity=10.0))
    res = search_mod.search(shaker, nylon, top=2)
    assert not res.best
    assert res.screened_out.get("line_slack", 0) > 0
    need = res.room_needed
    assert need is not None and 0 < need["fraction"] < 1
    assert need["humidity"] < 10.0 and need["temperature"] < 2.0
    # that room does keep the design it names, and a room twice as wide keeps none
    box = nylon.environment
    for f, n in ((need["fraction"], 1), (2 * need["fraction"], 0)):
        r = search_mod.search(shaker, dataclasses.replace(nylon, environment=dataclasses.replace(
            box, temperature=f * 2.0, humidity=f * 10.0)), top=1)
        assert len(r.best) == n
    d = proposal.result_dict(res)
    assert d["room_needed"]["humidity"] == need["humidity"]
    from design.report.markdown import table_lines

    text = "\n".join(table_lines(d))
    assert "slack lines" in text and "%RH" in text and "fluorocarbon" in text


def test_proposal_json_has_the_drift(bb):
    d = proposal.result_dict(bb)
    p = d["proposals"][0]
    ev = bb.best[0]
    assert p["margin_environment"] == ev.robust_margin == p["worst_case_margin"]
    lo, hi = p["environment"]["delta_range"]
    assert p["delta_drift"] == pytest.approx(max(hi - p["delta"], p["delta"] - lo), rel=1e-12)
    assert 0 < p["delta_drift"] < p["delta"]
    assert d["environment"]["temperature"] == 1.0
    from design.report.markdown import bench_lines, table_lines

    text = "\n".join(table_lines(d))
    assert "drift" in text
    b = "\n".join(bench_lines(p))
    assert "after assembly" in b and "±1 K" in b and "±2 %RH" in b
    rel = p["environment"]["relaxation"]
    assert rel["wait_h"] >= 1.0 and rel["hz_per_ln_h"] > 0 and "Relaxation" in b


def test_when_no_room_helps_the_search_says_so_and_ends(shaker, cat, monkeypatch):
    """A shaker force of 1 µN: no design of the catalogue has an isola, room or no room. The
    search asks once whether a room without temperature and humidity swings would keep one,
    and stops there. Before, every search of a smaller box asked again (5 more per level):
    `propose` with the default catalogue ran for over 10 minutes without an answer."""
    weak = dataclasses.replace(shaker, shaker=dataclasses.replace(shaker.shaker, force=1e-6))
    calls = []
    real = search_mod.search
    monkeypatch.setattr(search_mod, "search",
                        lambda *a, **k: calls.append(k.get("explain_room", True)) or real(*a, **k))
    res = search_mod.search(weak, cat, top=1)
    assert not res.best
    assert res.room_needed == {"fraction": None, "temperature": 0.0, "humidity": 0.0,
                               "hours": list(cat.environment.hours)}
    assert calls == [True, False]  # the search, then the still room, nothing more
    from design.report.markdown import table_lines

    text = "\n".join(table_lines(proposal.result_dict(res)))
    assert "the room is not what rules them out" in text
