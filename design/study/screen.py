"""The screen: approximate nominal margins of the whole design space from a few exact intervals.

Within one suspended mass m the designs differ in Ω0 and γ only, up to the container's
mass in m_s (a few per cent in μ, ζ_s, ζ). For each mass the inner interval's ends are
computed exactly at nodes along ln Ω0 (ratio SCREEN_RATIO) for a hub m_s, with their
analytic gradients (implicit function theorem at the bounding singular points,
design.physics.isola.singular_gamma_gradient); between nodes ln γ_lo, ln γ_hi are cubic
Hermite interpolants in ln Ω0, corrected to first order for the container's m_s. The
screen only orders the search and bounds it (every design the search keeps gets its
exact margin), so its error enters through SCREEN_DELTA, an upper bound of that error
(tests check it on the default catalogue; the search widens it if an exact value ever
comes out further from the screen).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..physics.isola import (cached_gamma_intervals, gamma_intervals_many, margin_of,
                             singular_gamma_gradient)
from .catalogue import Catalogue, ShakerSpec
from .design_space import Space

SCREEN_RATIO = 1.3
SCREEN_DELTA = 0.02  # ln units
# Bound of the screen's first-order worst-case margin's optimism (ln units): on the default
# catalogue the exact worst case exceeded the estimate by at most 0.062 in 300 random
# designs; the search widens it whenever an evaluated design exceeds half of it.
ROBUST_DELTA = 0.1
# The same over the build tolerances × the environment box (design.study.room), where Δ
# moves by tens of percent and the first order errs more: at most 0.36 on the default
# catalogue in 4 boxes (±0.5 K/±0.5 %RH to ±3 K/±20 %RH, 90 designs each, the best 30 among
# them); p95 0.08.
ROOM_DELTA = 0.4
EDGE_BISECTIONS = 3  # the edge bracket shrinks to SCREEN_RATIO^(1/8)
REFINE_TOL = 0.003  # ln units: brackets whose interpolation may err more are split ...
REFINE_RATIO = 1.02  # ... down to this Ω0 ratio


@dataclass
class _Node:
    Omega0: float
    count: int  # inner intervals at the node
    ln_lo: float = math.nan
    ln_hi: float = math.nan
    g_lo: dict = field(default_factory=dict)  # d ln γ_lo / d ln θ, θ in (mu, Omega0, zeta_s, zeta)
    g_hi: dict = field(default_factory=dict)


def _node(mu: float, Omega0: float, zeta_s: float, zeta: float) -> _Node:
    iv = cached_gamma_intervals(mu, Omega0, zeta_s, zeta)
    if len(iv.inner) != 1:
        return _Node(Omega0, len(iv.inner))
    th = {"mu": mu, "Omega0": Omega0, "zeta_s": zeta_s, "zeta": zeta}
    out = _Node(Omega0, 1)
    for (end, val), sp in zip((("lo", iv.inner[0][0]), ("hi", iv.inner[0][1])), iv.inner_ends[0]):
        if sp is None or not (0 < val < math.inf):
            ln, g = (-math.inf if end == "lo" else math.inf), {k: 0.0 for k in th}
        else:
            d = singular_gamma_gradient(sp, mu, Omega0, zeta_s, zeta)
            ln, g = math.log(val), {k: d[k] * th[k] / val for k in th}
        setattr(out, f"ln_{end}", ln)
        setattr(out, f"g_{end}", g)
    return out


def _hermite(x0, x1, f0, f1, d0, d1, x):
    h = x1 - x0
    t = (x - x0) / h
    h00, h10 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t
    h01, h11 = -2 * t**3 + 3 * t**2, t**3 - t**2
    return h00 * f0 + h10 * h * d0 + h01 * f1 + h11 * h * d1


GRAD_KEYS = ("mu", "Omega0", "zeta_s", "zeta")


@dataclass
class Screen:
    """The screen's answer for every design (arrays of N)."""

    margin: np.ndarray  # approximate nominal margin (where ``need``: exact where asked, else a bound)
    need: np.ndarray  # near a change of the interval's structure: only a bound is known
    calls: int  # exact γ-interval computations spent
    ln_lo: np.ndarray
    ln_hi: np.ndarray
    g_lo: np.ndarray  # (N, 4): d ln γ_lo / d ln θ, θ in GRAD_KEYS
    g_hi: np.ndarray


class _Nodes:
    """The exact γ-interval ends of one suspended mass at nodes along ln Ω0 (a hub m_s)."""

    def __init__(self, mu: float, zeta_s: float, zeta: float):
        self.mu, self.zeta_s, self.zeta = mu, zeta_s, zeta
        self.nodes: list[_Node] = []
        self.calls = 0

    def at(self, Omega0: float) -> _Node:
        self.calls += 1
        return _node(self.mu, Omega0, self.zeta_s, self.zeta)

    def place(self, grid: np.ndarray) -> None:
        """Nodes on the grid of ln Ω0, with the region's edge closed in on by bisection."""
        nodes, extra, seen_inner = self.nodes, [], False
        for g in grid:
            if seen_inner and nodes and nodes[-1].count == 0:
                nodes.append(_Node(float(math.exp(g)), 0))  # past the region: none
                continue
            nd = self.at(float(math.exp(g)))
            if nodes and (nd.count > 0) != (nodes[-1].count > 0):
                lo_n, hi_n = nodes[-1], nd
                for _ in range(EDGE_BISECTIONS):
                    mid = self.at(math.sqrt(lo_n.Omega0 * hi_n.Omega0))
                    if (mid.count > 0) == (lo_n.count > 0):
                        nodes.append(mid)
                        lo_n = mid
                    else:
                        hi_n = mid
                        extra.append(mid)
                nodes += sorted(extra, key=lambda q: q.Omega0)
                extra.clear()
            nodes.append(nd)
            seen_inner |= nd.count > 0
        nodes.sort(key=lambda q: q.Omega0)

    def refine(self, smax: dict[str, float]) -> None:
        """Split brackets whose interpolation cannot be trusted: the ends bend fast near the
        edge of the region, and an end can switch to another singular point (a kink in
        ln γ_lo(Ω0)). Both show as a secant slope far from the mean of the end slopes, or as
        gradients in (μ, ζ_s, ζ) that differ between the bracket's nodes (``smax``: the
        largest shift of each from the hub)."""
        changed = True
        while changed:
            changed = False
            for A, B in zip(self.nodes[:-1], self.nodes[1:]):
                if not (A.count == 1 and B.count == 1 and B.Omega0 / A.Omega0 > REFINE_RATIO):
                    continue
                h = math.log(B.Omega0 / A.Omega0)
                est = 0.0
                for e in ("lo", "hi"):
                    fa, fb = getattr(A, f"ln_{e}"), getattr(B, f"ln_{e}")
                    if not (math.isfinite(fa) and math.isfinite(fb)):
                        continue
                    ga, gb = getattr(A, f"g_{e}"), getattr(B, f"g_{e}")
                    # a quarter of each mismatch: the interpolants err by a fraction of it
                    est = max(est, 0.25 * abs((fb - fa) - 0.5 * h * (ga["Omega0"] + gb["Omega0"])))
                    est = max(est, 0.25 * max(abs(ga[k] - gb[k]) * smax[k] for k in smax))
                if est > REFINE_TOL:
                    self.nodes.append(self.at(math.sqrt(A.Omega0 * B.Omega0)))
                    changed = True
            self.nodes.sort(key=lambda q: q.Omega0)


def _interpolate(out: Screen, nodes: list[_Node], sel, lnO, gam, shift) -> None:
    """Interval ends, gradients and margins of the designs ``sel`` from the nodes (Hermite
    in ln Ω0, first order in the shift of (μ, ζ_s, ζ) from the hub); near a change of the
    interval's structure only a bound (``need``)."""
    lg = np.log([nd.Omega0 for nd in nodes])
    j = np.clip(np.searchsorted(lg, lnO, side="right") - 1, 0, len(nodes) - 2)
    for q in range(sel.size):
        A, B = nodes[j[q]], nodes[j[q] + 1]
        i = sel[q]
        if A.count == 0 and B.count == 0:
            continue
        if A.count != 1 or B.count != 1 or not np.isfinite([A.ln_lo, A.ln_hi, B.ln_lo, B.ln_hi]).all():
            # a change of structure in between: bound the margin by half the widest interval
            # at the two nodes (the interval shrinks to nothing at the edge of the region);
            # the search computes it exactly if it ever gets there
            widths = [nd.ln_hi - nd.ln_lo for nd in (A, B) if nd.count == 1]
            out.need[i] = True
            out.margin[i] = 0.5 * max(widths) if widths and np.isfinite(widths).all() else math.inf
            continue
        t = (lnO[q] - lg[j[q]]) / (lg[j[q] + 1] - lg[j[q]])
        ends = []
        for e in ("lo", "hi"):
            ga, gb = getattr(A, f"g_{e}"), getattr(B, f"g_{e}")
            f = _hermite(lg[j[q]], lg[j[q] + 1], getattr(A, f"ln_{e}"), getattr(B, f"ln_{e}"),
                         ga["Omega0"], gb["Omega0"], lnO[q])
            for th in ("mu", "zeta_s", "zeta"):
                f += ((1 - t) * ga[th] + t * gb[th]) * shift[th][q]
            ends.append(f)
            (out.g_lo if e == "lo" else out.g_hi)[i] = [(1 - t) * ga[th] + t * gb[th]
                                                         for th in GRAD_KEYS]
        out.ln_lo[i], out.ln_hi[i] = ends
        out.margin[i] = min(gam[q] - ends[0], ends[1] - gam[q])


def screen_margins(space: Space, cat: Catalogue, shaker: ShakerSpec,
                   ratio: float = SCREEN_RATIO, exact: np.ndarray | None = None) -> Screen:
    """Approximate nominal margins and interval ends of every design (module docstring).

    ``exact``: a mask of designs (e.g. those within the cheap limits) whose margin, where
    the screen has only a bound (``need``: near the edge of the region), is computed
    exactly instead. The bound ignores γ: at a weak force it claimed isolas for designs
    whose γ lies 25 ln units below their interval (578 of the default catalogue's designs
    are near an edge, and none of them has an isola at F = 1.8 N either).
    """
    x, n = space.x, space.size
    out = Screen(np.full(n, -math.inf), np.zeros(n, dtype=bool), 0, np.full(n, np.nan),
                 np.full(n, np.nan), np.zeros((n, 4)), np.zeros((n, 4)))
    sh = shaker.shaker
    ms_hub = float(np.median(np.unique(x["m_s"])))
    w_hub = math.sqrt(sh.stiffness / ms_hub)
    for s_idx in range(len(space.masses)):
        sel = np.flatnonzero((space.mi == s_idx) & (x["l"] > 0))
        if sel.size == 0:
            continue
        m = space.masses[s_idx].mass
        hub = _Nodes(m / ms_hub, sh.damping / (2 * ms_hub * w_hub),
                     cat.attachment.damping / (2 * m * w_hub))
        lnO = np.log(x["Omega0"][sel])
        a, b = float(lnO.min()), float(lnO.max())
        k = max(1, int(math.ceil((b - a) / math.log(ratio))))
        hub.place(np.linspace(a, b, k + 1) if b > a else np.array([a, a + 1e-9]))
        # shift of (μ, ζ_s, ζ) from the hub m_s to the designs' m_s (first order)
        shift = {"mu": np.log(x["mu"][sel] / hub.mu), "zeta_s": np.log(x["zeta_s"][sel] / hub.zeta_s),
                 "zeta": np.log(x["zeta"][sel] / hub.zeta)}
        hub.refine({k: float(np.max(np.abs(v))) for k, v in shift.items()})
        _interpolate(out, hub.nodes, sel, lnO, np.log(x["gamma"][sel]), shift)
        out.calls += hub.calls
    if exact is not None:
        idx = np.flatnonzero(out.need & exact)
        ivs = gamma_intervals_many([(x["mu"][i], x["Omega0"][i], x["zeta_s"][i], x["zeta"][i])
                                    for i in idx])
        for i, iv in zip(idx, ivs):
            out.margin[i], _ = margin_of(float(x["gamma"][i]), iv.inner)
        out.calls += idx.size
    return out
