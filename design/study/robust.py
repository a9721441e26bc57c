"""The robust margin: the worst isola margin over the box of build tolerances.

Build tolerances are half-widths on Δ, d_w, E, c_1 and m (:class:`design.study.catalogue.Tolerances`).
:func:`worst_case` takes the least exact margin over the box's vertices; d_w and E act only
through E d_w² (k1 and k3 are both proportional to it), so 2⁴ = 16 vertices. It is the true
worst case when the margin is monotonic in each input across the box (the box is small),
and it is never above the nominal margin.

For the search, :func:`robust_estimate` predicts the worst case of every design to first
order in the logarithms of the inputs, from the screen's interval ends and their gradients
(:mod:`design.study.screen`) and the elasticities d ln θ / d ln input of θ = (μ, Ω0, γ,
ζ_s, ζ), taken by complex steps of the same chain that computes θ
(:func:`input_elasticities`). On the wrapped wire they are exact power laws
(k1 = nEπd_w²Δ/(2 l l_w), k3 = nEπd_w²/(4l³): Δ moves Ω0 as √Δ and leaves γ alone).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..numerics import complex_step_jacobian
from ..physics.isola import end_margins, inner_intervals, margin_of
from ..physics.params import design_params
from ..rig import Shaker
from .catalogue import Catalogue
from .design_space import Space, physics
from .screen import Screen

TOLERANCE_INPUTS = ("delta", "d_w", "E", "c1", "m")
THETA = ("mu", "Omega0", "gamma", "zeta_s", "zeta")
_DESIGN_INPUTS = ("D", "d_m", "d_w", "E", "delta", "m", "m_s", "c1")


def input_elasticities(space: Space, cat: Catalogue) -> dict[str, np.ndarray]:
    """d ln θ / d ln input of every design: input -> (N, 5) array, θ in :data:`THETA`.

    Complex steps through :func:`design.physics.params.design_params` (cached on the space).
    """
    if space.elasticities is not None:
        return space.elasticities
    sh = space.shaker

    def theta(v):
        d = design_params(**v, k_s=sh.stiffness, c_s=sh.damping, F=sh.force,
                          pairs=cat.attachment.pairs)
        return {t: d[t] for t in THETA}

    with np.errstate(divide="ignore", invalid="ignore"):
        _, el = complex_step_jacobian(theta, {k: space.x[k] for k in _DESIGN_INPUTS},
                                      TOLERANCE_INPUTS)
    out = {k: np.stack([np.broadcast_to(el[t][k], (space.size,)) for t in THETA], axis=-1)
           for k in TOLERANCE_INPUTS}
    space.elasticities = out
    return out


def log_steps(cat: Catalogue, x: dict[str, np.ndarray]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(ln(x+t) - ln x, ln(x-t) - ln x) of each tolerance input (arrays)."""
    t = cat.tolerances
    half = {"delta": t.stretch / x["delta"], "d_w": t.line_diameter / x["d_w"],
            "E": t.line_modulus_fraction + 0 * x["E"], "c1": t.damping_fraction + 0 * x["c1"],
            "m": t.mass / x["m"]}
    with np.errstate(invalid="ignore", divide="ignore"):
        return {k: (np.log1p(v), np.log(np.maximum(1.0 - v, 1e-3))) for k, v in half.items()}


# the inputs of each tolerance-box axis (a vertex's signs, in VERTICES' order)
VERTEX_GROUPS = (("delta",), ("d_w", "E"), ("c1",), ("m",))


def vertex_ends(sc: Screen, i: int, gam: float, elastic: dict, steps: dict, v: tuple,
                shift: dict | None = None) -> list[float]:
    """The screen's first-order margins of design ``i`` to the lower and the upper end of its
    γ-interval at tolerance vertex ``v``: ``gam`` = ln γ, ``elastic[k]`` input k's five
    log-elasticities (μ, Ω0, γ, ζ_s, ζ), ``steps[k]`` its (up, down) log steps; ``shift[k]``
    a log change of input k at every vertex (a room's corner)."""
    ends = []
    for e, sign in (("lo", 1.0), ("hi", -1.0)):
        val = sign * (gam - float((sc.ln_lo if e == "lo" else sc.ln_hi)[i]))
        g = (sc.g_lo if e == "lo" else sc.g_hi)[i]
        for grp, sv in zip(VERTEX_GROUPS, v):
            for k in grp:
                mu_, O_, ga_, zs_, z_ = elastic[k]
                slope = sign * (ga_ - (g[0] * mu_ + g[1] * O_ + g[2] * zs_ + g[3] * z_))
                val += slope * (steps[k][0] if sv > 0 else steps[k][1])
                if shift is not None and k in shift and slope:
                    val += slope * shift[k]
        ends.append(val)
    return ends


def vertex_order(space: Space, cat: Catalogue, sc: Screen, i: int) -> list[tuple]:
    """The 16 vertices of the tolerance box, worst first by the screen's first-order model."""
    x = {k: np.asarray(v[i:i + 1]) for k, v in space.x.items() if v.dtype != object}
    steps = {k: (a[0], b[0]) for k, (a, b) in log_steps(cat, x).items()}
    elastic = {k: e[i] for k, e in input_elasticities(space, cat).items()}
    gam = math.log(float(x["gamma"][0]))
    pred = [min(vertex_ends(sc, i, gam, elastic, steps, v)) for v in VERTICES]
    return [VERTICES[j] for j in np.argsort(pred, kind="stable")]


def robust_estimate(space: Space, cat: Catalogue, sc: Screen) -> np.ndarray:
    """The worst-case margin to first order in the logarithms of the inputs (the elasticities
    of θ from :func:`input_elasticities`; the ends' gradients from the screen)."""
    x = space.x
    steps = log_steps(cat, x)
    elastic = input_elasticities(space, cat)
    gam = np.log(x["gamma"])
    out = []
    for e, sign in (("lo", 1.0), ("hi", -1.0)):
        val = sign * (gam - (sc.ln_lo if e == "lo" else sc.ln_hi))
        g = sc.g_lo if e == "lo" else sc.g_hi
        for k in TOLERANCE_INPUTS:
            mu_, O_, ga_, zs_, z_ = elastic[k].T
            d_end = g[:, 0] * mu_ + g[:, 1] * O_ + g[:, 2] * zs_ + g[:, 3] * z_
            slope = sign * (ga_ - d_end)
            up, dn = steps[k]
            val = val + np.minimum(slope * up, slope * dn)
        out.append(val)
    est = np.minimum(out[0], out[1])
    return np.where(sc.need | ~np.isfinite(est), sc.margin, est)


def tolerance_steps(cat: Catalogue, x0: dict[str, float]) -> dict[str, float]:
    """Half-width of the tolerance box for each input (SI)."""
    t = cat.tolerances
    return {"delta": t.stretch, "d_w": t.line_diameter, "E": t.line_modulus_fraction * x0["E"],
            "c1": t.damping_fraction * x0["c1"], "m": t.mass}


def _params_at(x0: dict[str, float], shaker: Shaker, pairs: int, **moves) -> dict[str, float]:
    v = {k: x0[k] for k in ("D", "d_m", "d_w", "E", "delta", "m", "m_s", "c1")}
    v.update(moves)
    out = physics(shaker=shaker, pairs=pairs, **v)
    return {k: float(out[k]) for k in ("mu", "Omega0", "gamma", "zeta_s", "zeta")}


@dataclass
class WorstCase:
    margin: float  # worst-case margin over the tolerance box
    nominal: float
    corner: dict[str, float]  # the inputs (SI) at the worst point
    end: str  # "lower" or "upper": which end of the γ-interval is nearest there
    evaluations: int  # exact interval computations (the nominal one included)
    partial: bool = False  # stopped below a threshold: ``margin`` is an upper bound
    room: dict | None = None  # with the environment box: design.study.room.room_info
    room_corner: int | None = None  # index of the room's corner at the worst point


VERTICES = tuple(itertools.product((-1, 1), repeat=4))  # signs of (Δ, E d_w², c_1, m)


def vertex_moves(x0, steps, sd, sw, sc, sm) -> dict[str, float]:
    """The inputs at the tolerance vertex of signs (Δ, E d_w², c_1, m): each input moved by
    its half-width ``steps`` (d_w and E together), those without a tolerance left out."""
    mv = {"delta": x0["delta"] + sd * steps["delta"], "d_w": x0["d_w"] + sw * steps["d_w"],
          "E": x0["E"] + sw * steps["E"], "c1": x0["c1"] + sc * steps["c1"],
          "m": x0["m"] + sm * steps["m"]}
    return {k: v for k, v in mv.items() if steps[k] > 0}


def margins_ahead(items, physics_of, intervals=inner_intervals):
    """(item, margin, end margins) of each of ``items`` in turn, lazily.

    ``physics_of(item)``: its (μ, Ω0, γ, ζ_s, ζ) as a dict, or None where it has no margin
    (a slack line, an invalid rig: -inf). Where ``intervals`` can prefetch (the cached
    single-harmonic intervals can), the intervals of the next 2, 4, 8, ... (at most 32)
    items are computed in one batch before they are read: a worst case that runs through
    all its corners pays about a third of the one-by-one cost, one that stops at its first
    item no more than twice it.
    """
    prefetch = getattr(intervals, "prefetch", None)
    items = list(items)
    k, block = 0, 2
    while k < len(items):
        chunk = items[k:k + block]
        phs = [physics_of(it) for it in chunk]
        if prefetch is not None:
            prefetch([(p["mu"], p["Omega0"], p["zeta_s"], p["zeta"]) for p in phs if p is not None])
        for it, p in zip(chunk, phs):
            if p is None:
                yield it, -math.inf, (-math.inf, -math.inf)
                continue
            m, iv = margin_of(p["gamma"], intervals(p["mu"], p["Omega0"], p["zeta_s"], p["zeta"]))
            yield it, m, end_margins(p["gamma"], iv)
        k += block
        block = min(2 * block, 32)


def worst_case(x0: dict[str, float], shaker: Shaker, cat: Catalogue, *,
               threshold: float = -math.inf, order=None, intervals=inner_intervals) -> WorstCase:
    """Worst-case margin over the tolerance box: the least margin over its vertices.

    d_w and E enter only through E d_w² (k1 and k3 are both proportional to it), so their
    four combinations reduce to the two that move E d_w² furthest; with Δ, c_1 and m that
    leaves 2⁴ = 16 vertices. The least margin over them is the worst case whenever the
    margin is monotonic in each input across the box (the box is small).

    ``order`` lists the vertices (sign tuples of :data:`VERTICES`) worst-first as far as
    the caller can tell; with a ``threshold`` the evaluation stops as soon as a vertex falls
    below it (``partial``: the margin returned is then only an upper bound, below the
    threshold — all a search needs to set the design aside). ``intervals``: the model's inner
    γ-intervals of (μ, Ω0, ζ_s, ζ) (default the single-harmonic balance's, cached).
    """
    pairs = cat.attachment.pairs
    steps = tolerance_steps(cat, x0)

    def physics_of(moves):
        p = _params_at(x0, shaker, pairs, **moves)
        return p if p["mu"] > 0 and p["Omega0"] > 0 and math.isfinite(p["Omega0"]) else None

    _, m0, (lo0, hi0) = next(margins_ahead([{}], physics_of, intervals))
    if not math.isfinite(m0):
        return WorstCase(m0, m0, {}, "lower", 1)
    worst = (m0, {}, "lower" if lo0 <= hi0 else "upper")
    n_eval = 1
    corners = [vertex_moves(x0, steps, *v) for v in (order or VERTICES)]
    # the vertices up to the first with an input <= 0 (there the design has no worst case)
    stop = next((k for k, mv in enumerate(corners) if any(v <= 0 for v in mv.values())), None)
    for mv, m, (lo, hi) in margins_ahead(corners[:stop], physics_of, intervals):
        n_eval += 1
        if m < worst[0]:
            worst = (m, mv, "lower" if lo <= hi else "upper")
        if worst[0] < threshold:
            return WorstCase(worst[0], m0, worst[1], worst[2], n_eval, partial=True)
    if stop is not None:
        return WorstCase(-math.inf, m0, corners[stop], "lower", n_eval)
    return WorstCase(worst[0], m0, worst[1], worst[2], n_eval)
