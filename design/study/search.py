"""The global search over the catalogue, and the continuous polish of its best designs.

Objective (how margin and detectability are combined)
-----------------------------------------------------
*Detectability is a gate, robustness the rank.* A design is proposed only if its inner
detached curve would be seen on the bench: the isola lies inside the test band, its
stable lower branch spans at least ``limits.min_isola_band`` Hz (enough steps of a
stepped sine), and at the start frequency of the test the main curve's acceleration is at
least ``limits.min_gap`` times the detached curve's (the jump is unmistakable). Among
those, proposals are ranked by the *worst-case margin*: the smallest isola margin
(:func:`design.physics.isola.margin`, the natural-log distance of γ to the nearer end of
its inner γ-interval, positive inside) over the box of build tolerances on Δ, d_w, E, c_1
and m (:mod:`design.study.robust`) and the catalogue's environment box (± ΔT, ± ΔRH, the
test's hours after assembly: :mod:`design.study.room`); a design whose lines go slack
anywhere in that box (``line_slack``) or whose isola is lost somewhere in it
(``isola_robust``) is not proposed. The band width and the gap are reported beside it, and
break ties.

Search
------
1. Enumerate every combination (:mod:`design.study.design_space`); the cheap limits are
   vectorised over all of them (:func:`design.study.limits.cheap_limits`).
2. Screen (:mod:`design.study.screen`): approximate nominal margins of every design from a
   few exact γ-intervals, and a first-order estimate of each worst case
   (:func:`design.study.robust.robust_estimate`).
3. Branch and bound: candidates in decreasing estimate; each gets its exact nominal margin,
   the frequency-response limits (cheapest first) and, if it passes, its exact worst case
   (:func:`design.study.evaluate.evaluate_design`). The search stops when the next estimate
   plus its error bound (:data:`~design.study.screen.ROBUST_DELTA`, widened whenever an
   evaluated design exceeds half of it) cannot beat the N-th best worst case.
   ``exhaustive=True`` computes every design exactly and evaluates all of them; the tests
   check that both give the same proposals.
4. Confirm (:func:`confirm`): the search's detectability gates use the slow flow's labels
   (a fast screen); the designs it keeps get their inner detached curve with the Floquet
   multipliers' labels, the ones ``verify`` checks and the bench protocol uses, and a design
   whose gates fail with them is dropped (and said so).
5. Continuous ranges: each of the best grid designs is polished by ``scipy.optimize``
   (SLSQP, bounds = the ranges) on the worst-case margin, with the cheap limits as
   inequality constraints, then re-checked in full.

Why scipy.optimize and not Drake's MathematicalProgram: the problem has at most four
continuous variables, box bounds and a handful of smooth inequality constraints; its
objective is a numpy black box (polynomial roots) whose gradient comes from the isola
helper or from differences. SLSQP handles exactly that with no wrapping, while
MathematicalProgram would need the cost wrapped as a generic Python cost and would import
pydrake (seconds of start-up) into a command whose budget is 10 s; IPOPT's and SNOPT's
strengths (large sparse problems) do not apply to four variables. The global part is the
enumeration, which no local solver replaces.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..errors import InputError
from ..physics.isola import inner_intervals, margin_of
from . import constraints as cons
from .catalogue import Catalogue, ShakerSpec
from .design_space import Space, design_space, physics, plane_spacing
from .evaluate import (Evaluation, _evaluate_x, _row, bench_curve, detectability, evaluate_design,
                       robust_worst)
from .limits import cheap_limits, wobble
from .robust import robust_estimate, vertex_order
from .room import pair_order, robust_estimate_room, room_of, slack_limit
from .converged import MODEL_DELTA, converge
from .screen import ROBUST_DELTA, ROOM_DELTA, SCREEN_DELTA, screen_margins


BOUND_PAIRS = 4  # with a room: exact states of the box behind a design's second bound


@dataclass
class SearchResult:
    """The ranked feasible designs and what limited them."""

    space: Space
    shaker: ShakerSpec
    catalogue: Catalogue
    best: list[Evaluation]  # ranked, feasible
    screened_out: dict[str, int]  # by the cheap limits and the screen: limit -> count
    rejected_better: dict[str, int]  # limit -> designs that could have beaten proposal 1
    counts: dict[str, int]
    exhaustive: bool = False
    refined: bool = False
    screen_delta: float = SCREEN_DELTA
    dropped: list[tuple[Evaluation, str]] = field(default_factory=list)  # by confirm(), why
    model_shift: float = 0.0  # largest |converged - single-harmonic| worst case seen
    room: object = None  # design.study.room.Room (None: the room does not drift)
    room_needed: dict | None = None  # no proposal in the box: what the room would need to be


def _cheap_screen(util0: dict[str, np.ndarray], n: int) -> tuple[np.ndarray, dict[str, int]]:
    """Designs within every cheap limit, and how many each limit turned away."""
    ok = np.ones(n, dtype=bool)
    screened: dict[str, int] = {}
    for name, u in util0.items():
        bad = ok & ~(u <= 1.0)
        if bad.any():
            screened[name] = int(bad.sum())
        ok &= u <= 1.0
    return ok, screened


def _estimates(space: Space, shaker: ShakerSpec, cat: Catalogue, util0, ok, exhaustive: bool,
               room=None):
    """(approximate nominal margin, bound on the worst case, error bound, screen, calls);
    ``ok``: the designs within the cheap limits (where the screen's bounds are made exact)."""
    x, n = space.x, space.size
    if exhaustive:
        approx = np.full(n, -math.inf)
        for i in np.flatnonzero(util0["geometry"] <= 1.0):
            approx[i], _ = margin_of(float(x["gamma"][i]), inner_intervals(
                x["mu"][i], x["Omega0"][i], x["zeta_s"][i], x["zeta"][i]))
        # every design with an isola is evaluated: the bound only orders
        return approx, approx, 0.0, None, int(np.sum(util0["geometry"] <= 1.0))
    sc = screen_margins(space, cat, shaker, exact=ok)
    if room is None:
        return sc.margin, robust_estimate(space, cat, sc), ROBUST_DELTA, sc, sc.calls
    return sc.margin, robust_estimate_room(space, cat, sc, room), ROOM_DELTA, sc, sc.calls


def _binding(rejected: list[Evaluation], util0, approx, cutoff: float) -> dict[str, int]:
    """The limits that turned away designs which could have beaten proposal 1."""
    rej: dict[str, int] = {}
    for ev in rejected:
        if ev.margin > cutoff:
            for k in ev.violated:
                rej[k] = rej.get(k, 0) + 1
    for name, u in util0.items():
        if name == "geometry":
            continue
        k = int(np.sum(~(u <= 1.0) & (approx > cutoff)))
        if k:
            rej[name] = rej.get(name, 0) + k
    return rej


def search(shaker: ShakerSpec, cat: Catalogue, top: int = 5, *, exhaustive: bool = False,
           polish: bool = True, progress: Callable[[str], None] | None = None,
           explain_room: bool = True) -> SearchResult:
    """The ``top`` best feasible designs of the catalogue (module docstring, steps 1-5).

    ``polish=False`` leaves continuous ranges at their grid (step 5 skipped).
    ``explain_room``: when the room's box keeps no design, find how still the room would have
    to be (:func:`room_needed`, which searches with it off).
    """
    if top < 1:
        raise InputError("--top", top, "must be a positive integer")
    space = design_space(shaker, cat)
    util0 = cheap_limits(space, shaker, cat)
    room = room_of(space, cat)
    if room is not None:  # the environment box: lines tight everywhere in it (design.study.room)
        util0["line_slack"] = slack_limit(space, cat, room)
    n = space.size
    ok, screened = _cheap_screen(util0, n)
    if progress:
        progress(f"{n} combinations; {int(ok.sum())} within the geometry, static tension" +
                 (", wobble and slack-line limits" if room is not None else " and wobble limits"))
    approx, bound, delta, sc, calls = _estimates(space, shaker, cat, util0, ok, exhaustive,
                                                   room)
    cand = np.flatnonzero(ok & (approx + (0.0 if exhaustive else SCREEN_DELTA) > 0))
    n_iso = int(np.sum(ok & (approx > 0)))
    screened["isola_exists"] = int(ok.sum() - n_iso)
    order = cand[np.lexsort((cand, -bound[cand]))]  # decreasing estimate, then index
    if progress:
        progress(f"{'' if exhaustive else 'about '}{n_iso} show an inner detached curve at "
                 f"their nominal values ({calls} exact γ-intervals)")
    best: list[Evaluation] = []
    rejected: list[Evaluation] = []
    lost: list[int] = []  # designs whose isola the room removes (room_corner_bound <= 0)
    evaluated = 0
    orders: dict[int, list] = {}

    def pairs_of(i: int) -> list:  # the (vertex, corner) order, computed once per design
        if i not in orders:
            orders[i] = pair_order(space, cat, sc, room, i)
        return orders[i]

    for i in _queue(order, bound, lambda: delta, lambda: _threshold(best, top, room), room,
                    exhaustive, space, shaker, cat, lost, pairs_of):
        wc = {}
        if not exhaustive:
            wc["order"] = (vertex_order(space, cat, sc, int(i)) if room is None
                           else pairs_of(int(i)))
            if math.isfinite(thr := _threshold(best, top, room)):
                wc["threshold"] = thr
        ev = evaluate_design(space, int(i), shaker, cat, util0, room=room, **wc)
        evaluated += 1
        if not exhaustive and ev.worst is not None and not ev.worst.partial and math.isfinite(bound[i]):
            err = ev.robust_margin - bound[i]
            if err > 0.5 * delta:  # the estimate erred more than assumed: widen its bound
                delta = 2.0 * err
        if ev.feasible and not ev.worst.partial:
            best.append(ev)
            best.sort(key=Evaluation.rank_key, reverse=True)
            thr = _threshold(best, top, room)
            best = [e for e in best if e.robust_margin >= thr]
        elif ev.margin > 0 and not ev.feasible:
            rejected.append(ev)
    counts = {"combinations": n, "pass_cheap_limits": int(ok.sum()), "nominal_isola": n_iso,
              "fully_evaluated": evaluated, "exact_intervals_screen": calls}
    res = SearchResult(space, shaker, cat, best, screened, {}, counts, exhaustive=exhaustive,
                       screen_delta=delta, room=room)
    if polish and cat.ranges.continuous and best:
        refine(res, count=top, progress=progress)
    rank_converged(res, top, progress=progress)
    confirm(res, top, progress=progress)
    cutoff = res.best[0].robust_margin if res.best else -math.inf
    res.rejected_better = _binding(rejected + [ev for ev, _ in res.dropped], util0, approx, cutoff)
    k = sum(1 for i in lost if approx[i] > cutoff)
    if k:
        res.rejected_better["isola_robust"] = res.rejected_better.get("isola_robust", 0) + k
    res.counts["room_corner_bounds"] = len(lost)
    if room is not None and not res.best and not exhaustive and explain_room:
        res.room_needed = room_needed(shaker, cat, progress=progress)
    return res


def _threshold(best: list[Evaluation], top: int, room) -> float:
    """The single-harmonic worst case a design must reach to be kept: within MODEL_DELTA of
    the ``top``-th best, since the converged model may reorder that close
    (:mod:`design.study.converged`); with a room > 0 in any case."""
    floor = 0.0 if room is not None else -math.inf
    if len(best) >= top:
        return max(best[top - 1].robust_margin - MODEL_DELTA, floor)
    return floor


def rank_converged(res: SearchResult, top: int, progress=None) -> None:
    """Re-evaluate the kept designs by the converged exact-law balance and rank by its worst
    case (module docstring, step 4); a design whose converged margin changes sign is dropped."""
    out = []
    for ev in res.best:
        ev.converged = converge(ev, res.shaker, res.catalogue, res.room)
        if not ev.converged.margin > 0:
            res.dropped.append((ev, "by the converged balance (exact law) the isola is gone: "
                                    f"margin {ev.converged.margin:.3f}"))
            if progress:
                progress(f"design {ev.index} dropped: no isola by the converged balance")
            continue
        out.append(ev)
    moved = [abs(ev.converged.worst - ev.robust_margin) for ev in out]
    res.model_shift = max(moved, default=0.0)
    out.sort(key=Evaluation.rank_key, reverse=True)
    res.best = out


def _queue(order, bound, delta, threshold, room, exhaustive, space, shaker, cat, lost, pairs_of):
    """The designs to evaluate in full, best bound first (module docstring, step 3).

    Without a room: ``order`` (decreasing first-order bound) until the bound plus its error
    ``delta()`` cannot beat ``threshold()``. With a room the first-order bound is loose
    (Δ moves by tens of percent across the box), so a design taken from ``order`` first gets
    a second, exact bound: its least exact margin over the ``BOUND_PAIRS`` (tolerance
    vertex, room corner) pairs that the first-order model predicts worst
    (:func:`design.study.room.room_pair_bound`; those states are in the box, so the
    combined worst case cannot exceed it), and waits in a heap under that key. The
    next design evaluated in full is the one with the highest key of either kind; the search
    stops when neither can beat the threshold.
    """
    import heapq

    from .room import room_pair_bound

    if exhaustive:
        yield from order
        return
    if room is None:
        for i in order:
            if bound[i] + delta() <= threshold():
                return
            yield i
        return
    heap: list[tuple[float, int]] = []
    j = 0
    while True:
        thr = threshold()
        a = bound[order[j]] + delta() if j < len(order) else -math.inf
        b = -heap[0][0] if heap else -math.inf
        if max(a, b) <= thr:
            return
        if a > b:
            i = int(order[j])
            j += 1
            u = room_pair_bound(_row(space, i), shaker.shaker, cat, room, i,
                                pairs_of(i)[:BOUND_PAIRS], threshold=thr)
            if u <= 0:
                lost.append(i)
            elif u > thr:
                heapq.heappush(heap, (-u, i))
        else:
            yield heapq.heappop(heap)[1]


ROOM_FRACTIONS = (0.5, 0.25, 0.125, 0.0625, 0.03125)


def room_needed(shaker: ShakerSpec, cat: Catalogue, *, progress=None) -> dict | None:
    """No design survives the room: how still would the room have to be?

    First the box without its temperature and humidity swings (same test hours): if that
    keeps nothing either, the room is not what rules the designs out, and the answer is
    ``{"fraction": None, ...}`` at once. Otherwise the box's ± ΔT and ± ΔRH scaled together
    by 1/2, 1/4, ... 1/32, the search rerun at each until one proposes: that design, and the
    fraction (a factor 2 from the largest that works). None when even 1/32 of the box keeps
    nothing. The searches here do not ask the question again (``explain_room=False``): each
    would rerun the fractions of its own box, 5 more searches per level, without end when no
    room helps (a shaker force of 1e-6 N ran for over 10 minutes).
    """
    from dataclasses import replace

    box = cat.environment
    still = replace(box, temperature=0.0, humidity=0.0)
    if not search(shaker, replace(cat, environment=still), top=1, explain_room=False).best:
        if progress:
            progress("nothing survives the room, nor a room whose temperature and humidity "
                     "hold still: the room is not what rules the designs out")
        return {"fraction": None, "temperature": 0.0, "humidity": 0.0, "hours": list(box.hours)}
    for f in ROOM_FRACTIONS:
        small = replace(box, temperature=f * box.temperature, humidity=f * box.humidity)
        res = search(shaker, replace(cat, environment=small), top=1, explain_room=False)
        if res.best:
            ev, sp = res.best[0], res.space
            out = {"fraction": f, "temperature": small.temperature, "humidity": small.humidity,
                   "hours": list(box.hours), "container": sp.containers[sp.ci[ev.index]].name,
                   "line": sp.lines[sp.li[ev.index]].name, "delta": ev.x["delta"],
                   "margin_environment": ev.robust_margin}
            if progress:
                progress(f"nothing survives the room; with ±{small.temperature:.2g} K and "
                         f"±{small.humidity:.2g} %RH: {out['container']}, {out['line']}")
            return out
    return None


def confirm(res: SearchResult, top: int, progress=None) -> None:
    """Give each kept design its inner detached curve by the converged balance (exact law,
    monodromy labels; module docstring, step 5), in rank order until ``top`` pass the
    detectability gates with it; the others are dropped with the reason."""
    out = []
    for ev in res.best:
        if len(out) >= top:
            break
        ev.inner = bench_curve(ev.x, res.shaker)
        detectability(ev, res.catalogue)
        if ev.feasible:
            out.append(ev)
            continue
        why = ", ".join(ev.violated)
        res.dropped.append((ev, f"by the converged balance's inner curve: {why}"))
        if progress:
            progress(f"design {ev.index} dropped: by the converged balance's inner curve it "
                     f"violates {why}")
    res.best = out


def _variables(cat: Catalogue) -> list[str]:
    names = {"container_diameter": "D", "line_diameter": "d_w", "stretch": "delta", "mass": "m"}
    return [names[k] for k in cat.ranges.continuous]


def _bounds(cat: Catalogue) -> list[tuple[float, float]]:
    return [tuple(getattr(cat.ranges, k)) for k in cat.ranges.continuous]


def _design_at(ev: Evaluation, shaker: ShakerSpec, cat: Catalogue, values: dict[str, float]) -> dict:
    """The physics of ``ev``'s design with continuous variables set to ``values``."""
    x = dict(ev.x)
    x.update(values)
    if "d_w" in values:
        x["breaking_load"] = cat.ranges.line_strength * math.pi * values["d_w"] ** 2 / 4
    ph = physics(D=x["D"], d_m=x["d_m"], d_w=x["d_w"], E=x["E"], delta=x["delta"], m=x["m"],
                 m_s=x["m_s"], c1=x["c1"], shaker=shaker.shaker, pairs=cat.attachment.pairs)
    x.update({k: float(v) for k, v in ph.items()})
    if "m" in values:
        # a continuous m is a uniform body: no sensor offset known
        _, c, Ir, It = cons.body_inertia(tube_mass=x["m"], tube_length=x["tube_length"],
                                          tube_diameter=x["d_m"], sensor_mass=0.0, extra_mass=0.0)
        x.update(com_offset=float(c[0]), I_roll=float(Ir[0]), I_tilt=float(It[0]))
    x["plane_spacing"] = float(plane_spacing(x["tube_length"], x["com_offset"]))
    arr = {k: np.array([v]) for k, v in x.items() if not isinstance(v, str)}
    f_w, lab = wobble(arr, cat.attachment.pairs)
    x["wobble_hz"], x["wobble_mode"] = float(f_w[0]), lab[0]
    return x


def _discrete_key(res: SearchResult, ev: Evaluation) -> tuple:
    """The parts of a design that are not continuous variables (grid indices are not parts)."""
    sp, r, i = res.space, res.catalogue.ranges, ev.index
    return tuple(int(a[i]) for a, var in ((sp.ci, r.container_diameter), (sp.li, r.line_diameter),
                                          (sp.si, r.stretch), (sp.mi, r.mass)) if var is None)


def _polish(ev: Evaluation, res: SearchResult) -> Evaluation:
    """One design polished by SLSQP on its worst-case margin in the continuous variables, the
    cheap limits as constraints; the polished design if it is feasible and better, else ``ev``."""
    from scipy.optimize import minimize

    shaker, cat = res.shaker, res.catalogue
    names, bounds = _variables(cat), _bounds(cat)
    lim = cat.limits
    x0 = np.log([ev.x[k] for k in names])
    lb = np.log([b[0] for b in bounds])
    ub = np.log([b[1] for b in bounds])

    @functools.lru_cache(maxsize=512)
    def at(key):
        return _design_at(ev, shaker, cat, dict(zip(names, np.exp(np.array(key)))))

    def design(z):
        return at(tuple(np.round(np.clip(z, lb, ub), 12)))

    def objective(z):
        x = design(z)
        v = -robust_worst(x, ev.index, shaker, cat, res.room).margin if x["l"] > 0 else 10.0
        return v if math.isfinite(v) else 10.0

    cons = [lambda z: 1.0 - design(z)["T0"] / (design(z)["breaking_load"] / lim.safety_factor),
            lambda z: 1.0 - lim.wobble_factor * lim.band[1] / design(z)["wobble_hz"],
            lambda z: design(z)["l"] / design(z)["D"]]
    sol = minimize(objective, x0, method="SLSQP", bounds=list(zip(lb, ub)),
                   constraints=[{"type": "ineq", "fun": c} for c in cons],
                   options={"maxiter": 30, "ftol": 1e-6, "eps": 1e-3})
    cand = _evaluate_x(design(sol.x), ev.index, shaker, cat, room=res.room)
    return cand if (cand.feasible and cand.robust_margin > ev.robust_margin) else ev


def refine(res: SearchResult, count: int | None = None, progress=None) -> None:
    """Polish the ``count`` best designs (all by default) in the continuous variables (module
    docstring, step 5); the others stay as found, behind them."""
    names = _variables(res.catalogue)
    count = len(res.best) if count is None else count
    head, tail = res.best[:count], res.best[count:]
    out = []
    for ev in head:
        out.append(_polish(ev, res))
        if progress:
            progress(f"refined design {ev.index}: worst-case margin {ev.robust_margin:.4f} -> "
                     f"{out[-1].robust_margin:.4f}")
    # two starts may polish into the same design: keep one, and the other's grid design
    seen, final = set(), []
    for ev, orig in sorted(zip(out, head), key=lambda t: Evaluation.rank_key(t[0]), reverse=True):
        for cand in (ev, orig):
            key = _discrete_key(res, cand) + tuple(float(f"{cand.x[k]:.3g}") for k in names)
            if key not in seen:
                seen.add(key)
                final.append(cand)
                break
    final.sort(key=Evaluation.rank_key, reverse=True)
    res.best = final + tail
    res.refined = True
