"""Isola region: the FRC's singular points, the exact γ-intervals of inner and outer detached curves.

The question: for which γ does the frequency response of Eq. (A.1, A.2) have an inner detached
curve, for given (μ, Ω0, ζ_s, ζ) and any damping? The paper gives only the undamped upper
limit, Eq. (2), and says no simple lower limit is known. Both are computed here, exactly up to
rounding, from eliminations in closed form rather than from sweeps.

Method
------
Notation as in :mod:`design.physics.hb`: s = Ω², r = W² (W the amplitude of the relative
displacement), β = 3γ/4, t = βr, P = 1 - (1+μ)s + 2iζ_sΩ, Q = Ω0² - s + t + 2iζΩ,
Z = μs² - PQ, M(s, t) = |Z|², and the amplitude relation is F(s, r; γ) = M(s, βr) r - s².

1. **The fold curve.** Folds (F = F_r = 0) satisfy E2 = M + t M_t = 0, which does not contain
   γ. Z is linear in t (Z = Z0 - Pt), and with a + ib = conj(Z0)P, D = a² - 3b², E2 = 0 has
   the two roots t± = (2a ± √D) / (3|P|²), real and positive where a ≥ √3 b (b > 0 for
   s > 0). Along each branch the γ of the fold is explicit:
   β±(s) = ((a - τ)² + b²) τ / (|P|⁴ s²), τ = |P|² t±, formed without cancellation.
   The branches exist on s-intervals bounded by the real roots of a - √3 b, a polynomial of
   degree 6 in Ω (the cusps, where they meet); the last interval reaches s -> ∞, where both
   β± -> ∞. At a fold with double root r_f = t/β the third root is r3 = -c2/c3 - 2 r_f =
   (2a/|P|² - 2t)/β, so r_f < r3 ⇔ t < 2a/(3|P|²) ⇔ the fold is on the minus branch:
   **a fold on β- creates or destroys the lower pair of solutions, one on β+ the upper pair**.
2. **Singular points** (F = F_Ω = F_W = 0; since (Ω, W) -> (s, r) is a diffeomorphism for
   Ω, W > 0 this is F = F_s = F_r = 0) are the critical points of β± along the fold curve
   (differentiating G = M t - β s² = 0 along E2 = 0 gives G_s = s² dβ/ds). Eliminating β
   from G = G_s = G_t = 0 leaves E1 = s M_s - 2M = 0 and E2 = 0, both quadratic in t; their
   resultant in t factors exactly as 16 s q2(s) f8(s) with q2 > 0 for s > 0
   (:mod:`design.physics.isola_poly`). So **every** singular point is a real root of the
   degree-8 polynomial f8: the method is complete, not dependent on starting guesses. Each
   real positive root is polished by Newton on dβ±/ds (complex-step derivative, exact to
   rounding) on both branches and kept where dβ/ds changes sign across it (a genuine simple
   critical point, on that branch); as a safety net against roots the companion eigenvalues
   might lose, dβ±/ds is also sampled on every monotone piece (24 points) and any sign change
   is bisected.
   The Hessian of F in (s, r) tells the kind: definite -> an isolated real point of F = 0,
   an **isola centre** (a detached curve is born or vanishes as a point); indefinite -> a
   crossing, a **simple bifurcation** (two branches touch and reconnect). The Hessian in
   (Ω, W) has the same signature (the gradient vanishes, so it transforms by congruence).
   At every singular point F_γ = (3/4) M_t r² = -(3/4) M r / β < 0, hence a closed curve
   near a centre with positive (negative) definite Hessian exists for γ above (below) γ*:
   ``event`` is "born" or "vanishes" as γ increases.
3. **Topology at one γ.** Between consecutive critical points β± is monotone, so the folds at
   a given β are found by bracketing (one per monotone piece at most; a safeguarded Newton
   iteration, all pieces at once) and sorted in Ω. The
   number of positive solutions is 1 at Ω -> 0 (F(s, 0) = -s² < 0, c3 > 0) and alternates
   1, 3, 1, ... across the folds. The main curve is the one unbounded curve (Ω -> 0 to
   Ω -> ∞); it crosses every vertical line, so in a window of three solutions a closed curve
   takes exactly two and the main curve one. A window bounded by two β- folds is a closed
   curve below the main curve in W across its whole band: **inner**; by two β+ folds, above
   it: **outer**; mixed: an S (hysteresis) of the main curve.
4. **γ-intervals.** Between consecutive singular γ the topology is constant, so one test γ
   (the geometric mean of the ends; half the first, twice the last) classifies each interval;
   adjacent intervals that both hold an inner (outer) curve are merged. Every end is a
   singular point.

**Inner vs outer** is decided in W, the relative displacement: the coordinate in which the
solutions are ordered, so the classification is exact. :func:`amplitude_gap` reports the
ratio in the suspended mass's acceleration (the accelerometer on m, Fig. 9): the main curve's
single solution over the isola's higher one at the same frequency, minimised across the band;
below 1 would mean the isola pokes above the main curve in |Y| although it is inside in W.

Margin: ln(γ/lo) or ln(hi/γ) for the end of the nearest inner interval (positive inside,
negative outside; the same formula on both sides), -inf if no inner interval exists (pass
``floor`` for a finite value). Gradients: at a singular point F = F_s = F_r = 0, so by the
implicit function theorem dγ*/dθ = -F_θ / F_γ, with F_θ = 2 r Re(conj(Z) ∂Z/∂θ) analytic.

Validated range: the tests compare with a brute-force count of closed curves on a 40 001-point
frequency grid for random (μ, Ω0, ζ_s, ζ) in [0.005, 0.5] x [0.1, 1.2] x [0.002, 0.08]²
(docs/isola.md); the algebra holds for any positive damping, and ζ_s = ζ = 1e-5 still gives
consistent intervals. An undamped shaker (ζ_s = 0) is rejected: then P = 1 - (1+μ)Ω² is real
and vanishes at Ω² = 1/(1+μ), every FRC passes through r = 1/(μ²s²) there whatever γ, and
the fold curve β±(s) = ((a - τ)² + b²)τ/(|P|⁴ s²) has a pole (found by fuzzing rig files:
it made the inner interval reach γ = ∞). ζ = 0 with ζ_s > 0 is fine.

Eq. (2) and damping
-------------------
As the damping goes to zero the computed upper limit converges (to 6 digits by
ζ_s = ζ = 1e-4), but **not** to Eq. (2): the undamped limit of the first-harmonic model is
0.025512 for μ = Ω0 = 0.2 where Eq. (2) gives 0.025005 (-2.0 %); -0.01 % for the Table 1
point (μ = 0.015, Ω0 = 0.3), -0.11 % for Table 3's (0.0188, 0.543). Eq. (2) is thus an
approximation whose error grows with μ (it is exact only as μ -> 0), and damping raises the
limit (0.02603 at ζ_s = 0.02, ζ = 0.03). The upper limit is an isola centre (the inner curve
shrinks to a point and vanishes); the lower limit is a simple bifurcation (the curve
detaches from the main curve). See docs/isola.md for the table.
"""

from __future__ import annotations

import cmath
import collections
import functools
import math
import threading
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from ..errors import InputError, finite_number
from .isola_poly import f8_coefficients
from .params import Params

PARAM_KEYS = ("mu", "Omega0", "zeta_s", "zeta", "gamma")

# roots of f8 whose imaginary part is below this fraction of their modulus are treated as
# real candidates: near-double real roots come out of the companion eigenvalues with
# imaginary parts ~ sqrt(machine eps) relative, so the tolerance must be above 1e-8; a
# candidate is kept only if dβ/ds changes sign next to it, so a generous value is safe.
_REAL_TOL = 1e-6

# the smallest shaker damping ratio analysed: 2ζ_sΩ beside terms of order 1 is lost to
# rounding well before 1e-16 (μ = Ω0 = 0.2, ζ = 0.03: the inner interval's lower end is
# 0.021207 for ζ_s = 1e-15 and 1e-12, but 0.00246 for ζ_s = 1e-20 and below)
ZETA_S_MIN = 1e-12


# ----------------------------------------------------------------------------------------
# Data
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SingularPoint:
    """A point where the FRC changes topology: F = F_Ω = F_W = 0 (dimensionless)."""

    gamma: float
    Omega: float
    W: float  # relative displacement amplitude |W| at the point
    kind: str  # "isola_centre" or "simple_bifurcation"
    event: str = ""  # centres: "born" / "vanishes" as γ increases; bifurcations: "reconnection"
    hessian_det: float = float("nan")  # det of the Hessian of F in (s, r)
    branch: int = 0  # -1: on the fold curve's lower branch (t-), +1: upper (t+)

    def to_json(self) -> dict:
        return {"gamma": self.gamma, "Omega": self.Omega, "W": self.W, "kind": self.kind,
                "event": self.event}


@dataclass(frozen=True)
class DetachedCurve:
    """A closed curve of the FRC at one γ: its band in Ω and whether it is inner or outer."""

    Omega_lo: float
    Omega_hi: float
    kind: str  # "inner" or "outer"


@dataclass
class IsolaIntervals:
    """γ-intervals with inner / outer detached curves, and the singular points bounding them.

    ``inner_ends[k]`` are the singular points at the two ends of ``inner[k]`` (None for an
    end at 0 or ∞). ``pieces`` lists every interval between consecutive singular γ with the
    detached curves found at its test γ: (lo, hi, test_gamma, [DetachedCurve, ...]).
    """

    inner: list[tuple[float, float]]
    outer: list[tuple[float, float]]
    singular_points: list[SingularPoint]
    inner_ends: list[tuple[SingularPoint | None, SingularPoint | None]] = field(default_factory=list)
    outer_ends: list[tuple[SingularPoint | None, SingularPoint | None]] = field(default_factory=list)
    pieces: list[tuple[float, float, float, list[DetachedCurve]]] = field(default_factory=list)

    def to_json(self) -> dict:
        return {"singular_points": [sp.to_json() for sp in self.singular_points],
                "inner_gamma_intervals": [list(iv) for iv in self.inner],
                "outer_gamma_intervals": [list(iv) for iv in self.outer]}


@dataclass
class IntervalEnds:
    """The inner interval containing γ (or the nearest one), with gradients of its ends."""

    lo: float
    hi: float
    contains: bool
    dlo: dict[str, float]
    dhi: dict[str, float]


@dataclass
class RegionMap:
    """Fig. 2: where an inner detached curve exists for some γ, on an (Ω0, μ) grid.

    ``exists[i, j]`` and ``width[i, j]`` belong to (Omega0[j], mu[i]); ``width`` is
    ln(hi/lo) of the widest inner γ-interval (NaN where none; inf if unbounded).
    ``lo`` and ``hi`` are that interval's ends.
    """

    Omega0: np.ndarray
    mu: np.ndarray
    zeta_s: float
    zeta: float
    exists: np.ndarray
    width: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    def to_json(self) -> dict:
        return {"Omega0": self.Omega0, "mu": self.mu, "zeta_s": self.zeta_s, "zeta": self.zeta,
                "exists": self.exists, "width": self.width, "gamma_lo": self.lo,
                "gamma_hi": self.hi}


# ----------------------------------------------------------------------------------------
# Polynomials
# ----------------------------------------------------------------------------------------
# Polynomials and the fold curve
# ----------------------------------------------------------------------------------------

def _check(mu, Omega0, zeta_s, zeta) -> None:
    finite_number("mu", mu, positive=True)
    finite_number("Omega0", Omega0, positive=True)
    finite_number("zeta_s", zeta_s, nonnegative=True)
    finite_number("zeta", zeta, nonnegative=True)
    if not zeta_s > 0:
        raise InputError("zeta_s", zeta_s,
                         "must be positive for the isola analysis (shaker.damping > 0 in a rig "
                         "file): without shaker damping every "
                         "FRC passes through one point at Ω² = 1/(1+μ), where the fold curve has "
                         "a pole and the γ-intervals degenerate (a real shaker is damped; "
                         "docs/isola.md)")
    if zeta_s < ZETA_S_MIN:
        raise InputError("zeta_s", zeta_s,
                         f"must be at least {ZETA_S_MIN:g} for the isola analysis (shaker.damping "
                         "in a rig file): below, the shaker's damping terms vanish in rounding "
                         "and the analysis meets the undamped case's pole (docs/isola.md)")


def check_cell(mu, Omega0, zeta_s, zeta) -> None:
    """InputError unless the analysis takes (μ, Ω0, ζ_s, ζ): positive μ and Ω0, damping
    ratios ≥ 0 with ζ_s at least :data:`ZETA_S_MIN` (for a scan that marks such a point
    invalid rather than stop)."""
    _check(mu, Omega0, zeta_s, zeta)


def _mderivs(s: float, t: float, c: tuple):
    """M = |Z|² and its derivatives up to order 2 in (s, t), from the complex Z (not expanded).

    Returns (M, Ms, Mt, Mss, Mst, Mtt). Z = μs² - PQ is evaluated directly so that M keeps
    its relative accuracy where |Z| is small (light damping near a resonance).
    """
    mu, O2, zs, z = c
    w = math.sqrt(s)
    P = complex(1 - (1 + mu) * s, 2 * zs * w)
    Q = complex(O2 - s + t, 2 * z * w)
    Z = mu * s * s - P * Q
    Ps = complex(-(1 + mu), zs / w)
    Qs = complex(-1.0, z / w)
    Zs = 2 * mu * s - Ps * Q - P * Qs
    Pss = complex(0.0, -zs / (2 * s * w))
    Qss = complex(0.0, -z / (2 * s * w))
    Zss = 2 * mu - Pss * Q - 2 * Ps * Qs - P * Qss
    Zc = Z.conjugate()
    M = (Z * Zc).real
    Ms = 2 * (Zc * Zs).real
    Mt = -2 * (Zc * P).real  # Z_t = -P
    Mss = 2 * (abs(Zs) ** 2 + (Zc * Zss).real)
    Mst = 2 * ((-P.conjugate()) * Zs + Zc * (-Ps)).real  # Z_st = -P_s
    Mtt = 2 * abs(P) ** 2
    return M, Ms, Mt, Mss, Mst, Mtt


def _beta_c(s, sign, c: tuple):
    """β on the fold curve's branch ``sign`` (+1 upper, -1 lower) at s, and t.

    Scalars or arrays, real or complex (complex step). With a + ib = conj(Z0) P (Z0 = Z at
    t = 0) and D = a² - 3b², the fold condition E2 = F_r = 0 gives
    t± = (2a ± √D) / (3|P|²) and β = M t / s² = ((a - τ)² + b²) τ / (|P|⁴ s²), τ = |P|² t;
    every term is formed without cancellation.
    """
    mu, O2, zs, z = c
    sqrt = cmath.sqrt if np.isscalar(s) else np.sqrt
    A = 1 - (1 + mu) * s
    P2 = A * A + 4 * zs * zs * s
    a = mu * s * s * A - P2 * (O2 - s)
    b = 2 * sqrt(s) * (mu * zs * s * s + z * P2)
    sq = sqrt(a * a - 3 * b * b)
    tau = (2 * a + sign * sq) / 3
    am = (a - sign * sq) / 3
    return (am * am + b * b) * tau / (P2 * P2 * s * s), tau / P2


def _dbeta(s: float, sign: int, c: tuple) -> float:
    """dβ/ds on a branch by complex step (exact to rounding, no subtraction)."""
    h = 1e-30 * s
    return _beta_c(complex(s, h), sign, c)[0].imag / h


def _beta_d(s: np.ndarray, sign, c: tuple):
    """(β, dβ/ds) on arrays of s and branch signs, one complex-step evaluation."""
    h = 1e-30 * s
    v = _beta_c(s + 1j * h, sign, c)[0]
    return v.real, v.imag / h


# ----------------------------------------------------------------------------------------
# Singular points: critical points of β along the fold curve
# ----------------------------------------------------------------------------------------

def _domains_many(C: np.ndarray) -> list[list[tuple[float, float]]]:
    """s-intervals where the fold curve exists (a ≥ √3 b > 0), per cell; the last reaches ∞.

    ``C`` is an (n, 4) array of (μ, Ω0², ζ_s, ζ). h(w) = a(w²) - 2√3 w bq(w²) (b = 2w bq) is
    a polynomial of degree 6 in w = Ω with leading coefficient 1 + μ; its positive real roots
    are the cusps of the FRC (three solutions merge), where the two branches meet.
    """
    mu, O2, zs, z = C.T
    k = 1 + mu
    p1 = 4 * zs * zs - 2 * k  # |P|² = 1 + p1 s + k² s²
    r3 = 2 * math.sqrt(3)
    h = np.stack([-O2, -r3 * z, 1 - O2 * p1, -r3 * z * p1, mu - O2 * k * k + p1,
                  -r3 * (z * k * k + mu * zs), k * k - mu * k], axis=1)  # ascending in w
    n = h.shape[0]
    comp = np.zeros((n, 6, 6))
    comp[:, 0, :] = -h[:, -2::-1] / h[:, -1:]
    comp[:, np.arange(1, 6), np.arange(5)] = 1.0
    lam = np.linalg.eigvals(comp)
    ok = (np.abs(lam.imag) <= 1e-9 * np.abs(lam)) & (lam.real > 0)
    w = np.where(ok, lam.real, np.nan)
    dh = h[:, 1:] * np.arange(1, 7)
    for _ in range(3):  # Newton polish of the (simple) roots
        hv = np.zeros_like(w)
        dv = np.zeros_like(w)
        for j in range(6, -1, -1):
            hv = hv * w + h[:, j:j + 1]
        for j in range(5, -1, -1):
            dv = dv * w + dh[:, j:j + 1]
        w = w - hv / dv
    out = []
    for i in range(n):
        # h < 0 at w -> 0 (a(0) = -Ω0²) and h > 0 as w -> ∞: the domain starts at odd roots
        pts = [float(x) ** 2 for x in np.unique(w[i][np.isfinite(w[i]) & (w[i] > 0)])]
        out.append([(pts[j], pts[j + 1] if j + 1 < len(pts) else math.inf)
                    for j in range(0, len(pts), 2)])
    return out


_SCAN = np.linspace(0.0, 1.0, 26)[1:-1]  # interior sample fractions (in ln s) of a piece


def _criticals_many(C: np.ndarray, doms_all) -> list[list[tuple[float, int]]]:
    """Critical points (s, branch) of β±(s) per cell: roots of f8, checked by a scan of dβ/ds."""
    n = C.shape[0]
    # (n, 9) ascending; scalar arithmetic is much faster than numpy for a single cell
    f8 = (f8_coefficients(*C[0].tolist())[None, :] if n == 1 else f8_coefficients(*C.T).T)
    comp = np.zeros((n, 8, 8))
    comp[:, 0, :] = -f8[:, -2::-1] / f8[:, -1:]
    comp[:, np.arange(1, 8), np.arange(7)] = 1.0
    lam = np.linalg.eigvals(comp)
    real = (np.abs(lam.imag) <= _REAL_TOL * np.abs(lam)) & (lam.real > 0)
    crit: list[list[tuple[float, int]]] = [[] for _ in range(n)]
    cell, s0 = [], []
    for i in range(n):
        for s in lam[i].real[real[i]]:
            if any(lo < s < hi for lo, hi in doms_all[i]):
                cell += [i, i]
                s0 += [s, s]
    if s0:
        cell_a = np.array(cell)
        s0 = np.array(s0)
        sg = np.tile([-1.0, 1.0], s0.size // 2)
        cc = tuple(C[cell_a, j] for j in range(4))
        cc3 = tuple(np.concatenate([x, x, x]) for x in cc)
        sg3 = np.concatenate([sg, sg, sg])
        m = s0.size
        s = s0.copy()
        # Newton on dβ/ds from the (already accurate) roots; the second derivative by
        # central differences (δ = 1e-6, error ~1e-10) of complex-step first derivatives
        for _ in range(3):
            _, d = _beta_d(np.concatenate([s, s * (1 + 1e-6), s * (1 - 1e-6)]), sg3, cc3)
            d2 = (d[m:2 * m] - d[2 * m:]) / (2e-6 * s)
            with np.errstate(invalid="ignore", divide="ignore"):
                step = np.clip(-d[:m] / d2, -1e-3 * s, 1e-3 * s)
            s = s + np.where(np.isfinite(step), step, 0.0)
        # a genuine simple critical point: dβ/ds changes sign across it, near the candidate
        cc2 = tuple(np.concatenate([x, x]) for x in cc)
        _, d = _beta_d(np.concatenate([s * (1 - 1e-9), s * (1 + 1e-9)]), sg3[:2 * m], cc2)
        ok = (np.abs(s / s0 - 1) < 1e-3) & (np.sign(d[:m]) * np.sign(d[m:]) < 0)
        for i, si, gi in zip(cell_a[ok].tolist(), s[ok].tolist(), sg[ok].tolist()):
            if any(lo < si < hi for lo, hi in doms_all[i]):
                _add_crit(crit[i], si, int(gi))
    # Safety net against roots the companion eigenvalues might lose: between consecutive known
    # critical points dβ/ds keeps its sign; sample every piece (24 points) and bisect changes.
    xs, gs, owner = [], [], []
    for i in range(n):
        for lo, hi in doms_all[i]:
            for sign in (-1, 1):
                ks = sorted(s for s, g in crit[i] if g == sign and lo < s < hi)
                edges = [lo] + ks + [hi if math.isfinite(hi) else max(8.0 * lo, 16.0)]
                for a_, b_ in zip(edges[:-1], edges[1:]):
                    xs.append(a_ * (b_ / a_) ** _SCAN)
                    gs.append(sign)
                    owner.append(i)
    if xs:
        x = np.concatenate(xs)
        rep = _SCAN.size
        g = np.repeat(np.array(gs, dtype=float), rep)
        own = np.repeat(np.array(owner), rep)
        sid = np.repeat(np.arange(len(xs)), rep)
        _, d = _beta_d(x, g, tuple(C[own, j] for j in range(4)))
        change = np.flatnonzero((np.sign(d[1:]) * np.sign(d[:-1]) < 0) & (sid[1:] == sid[:-1]))
        for j in change:  # rare: a critical point the resultant's roots missed
            i, sign = int(own[j]), int(g[j])
            c = tuple(float(v) for v in C[i])
            _add_crit(crit[i], brentq(_dbeta, x[j], x[j + 1], args=(sign, c),
                                      xtol=1e-15 * x[j], rtol=1e-15), sign)
    for lst in crit:
        lst.sort()
    return crit


def _add_crit(crit, s, sign):
    if not any(g == sign and abs(s - s1) <= 1e-10 * s for s1, g in crit):
        crit.append((s, sign))


def singular_points(mu, Omega0, zeta_s, zeta) -> list[SingularPoint]:
    """Every γ > 0 at which the FRC changes topology, with its (Ω, W) and kind.

    Parameters
    ----------
    mu, Omega0 : float
        Mass ratio m/m_s and frequency ratio sqrt(k1/(μ k_s)) (-), positive.
    zeta_s, zeta : float
        Damping ratios of the shaker and the attachment (-), at least one positive.

    Returns
    -------
    list of SingularPoint, ascending in γ.
    """
    return list(_analyse(mu, Omega0, zeta_s, zeta)[0])


def _analyse(mu, Omega0, zeta_s, zeta):
    """Singular points, the fold curve's monotone pieces, and the constants tuple c (cached:
    shared, not to be modified)."""
    _check(mu, Omega0, zeta_s, zeta)  # the inputs as given, before they are made floats
    return _analysed(float(mu), float(Omega0), float(zeta_s), float(zeta))


@functools.lru_cache(maxsize=1024)
def _analysed(mu: float, Omega0: float, zeta_s: float, zeta: float):
    """:func:`_analyse`'s cache. The analysis does not depend on γ, and a caller often asks
    for a rig's band (:func:`isola_band`) and its intervals (:func:`gamma_intervals`) in
    turn, or for the band twice (the room's drift map: the fold band, then the inner curve's
    jumps), each of which analysed the same (μ, Ω0, ζ_s, ζ) again (1.4 ms a time)."""
    out = _analyse_many([(mu, Omega0, zeta_s, zeta)])[0]
    return tuple(out[0]), tuple(out[1]), out[2]


def _analyse_many(cells):
    """[(singular points, monotone pieces, c)] for several (μ, Ω0, ζ_s, ζ) at once."""
    for cl in cells:
        _check(*cl)
    C = np.array([(float(mu), float(O0) ** 2, float(zs), float(z)) for mu, O0, zs, z in cells])
    doms_all = _domains_many(C)
    crit_all = _criticals_many(C, doms_all)
    # β and t at every critical point and every finite domain edge, in one evaluation
    es, eg, eo = [], [], []
    runs_all = []
    for i in range(len(cells)):
        runs = []
        for lo, hi in doms_all[i]:
            for sign in (-1, 1):
                runs.append((sign, [lo] + sorted(s for s, sg in crit_all[i]
                                                 if sg == sign and lo < s < hi) + [hi]))
        runs_all.append(runs)
        for s, sign in crit_all[i]:
            es.append(s)
            eg.append(float(sign))
            eo.append(i)
        for sign, edges in runs:
            for e in edges:
                if math.isfinite(e):
                    es.append(e)
                    eg.append(float(sign))
                    eo.append(i)
    if es:
        own = np.array(eo)
        bv, tv = _beta_c(np.array(es) + 0j, np.array(eg), tuple(C[own, j] for j in range(4)))
        vals = iter(zip(bv.real.tolist(), tv.real.tolist()))
    out = []
    for i in range(len(cells)):
        c = tuple(float(v) for v in C[i])
        sps: list[SingularPoint] = []
        for s, sign in crit_all[i]:
            beta, t = next(vals)
            if not (beta > 0 and t > 0):
                continue
            r = t / beta
            M, Ms, Mt, Mss, Mst, Mtt = _mderivs(s, t, c)
            # Hessian of F(s, r) = M(s, βr) r - s² in (s, r)
            Fss = Mss * r - 2
            Fsr = Ms + Mst * t
            Frr = 2 * beta * Mt + beta * t * Mtt
            det = Fss * Frr - Fsr * Fsr
            if det > 0:
                # F_γ < 0 at every singular point (module docstring): a positive-definite
                # Hessian means the closed curve exists for γ > γ*.
                kind, event = "isola_centre", ("born" if Fss > 0 else "vanishes")
            else:
                kind, event = "simple_bifurcation", "reconnection"
            sps.append(SingularPoint(gamma=4.0 * beta / 3.0, Omega=math.sqrt(s),
                                     W=math.sqrt(r), kind=kind, event=event,
                                     hessian_det=float(det), branch=sign))
        sps.sort(key=lambda q: q.gamma)
        # monotone pieces of each branch: (sign, s_lo, s_hi, β_lo, β_hi, cusp_lo, cusp_hi)
        pieces = []
        for sign, edges in runs_all[i]:
            v = [next(vals)[0] if math.isfinite(e) else math.inf for e in edges]
            last = len(edges) - 2
            for k in range(len(edges) - 1):
                # the domain's finite ends are cusps (β ~ β_c + c √(s - s_c) there)
                pieces.append((sign, edges[k], edges[k + 1], v[k], v[k + 1], k == 0,
                               k == last and math.isfinite(edges[-1])))
        out.append((sps, pieces, c))
    return out


# ----------------------------------------------------------------------------------------
# Detached curves at one γ
# ----------------------------------------------------------------------------------------

def _folds_many(pieces, c, betas) -> list[list[tuple[float, int]]]:
    """Folds at each β: sorted [(s, sign)]; sign -1 = the lower pair of solutions, +1 upper."""
    return _folds_jobs([(pieces, c, betas)])[0]


def _folds_jobs(jobs) -> list[list[list[tuple[float, int]]]]:
    """Folds for several (pieces, c, betas) jobs at once (e.g. a row of the region map).

    One fold per monotone piece whose β-range contains β; all are solved together by a
    bracketed Newton iteration on ln β - ln β_target in a variable v in [0, 1] with
    s = s_lo + (s_hi - s_lo) φ(v), φ quadratic at a cusp end (where β - β_c ∝ √(s - s_c)),
    so that the function is smooth in v at both ends. (scipy.optimize.elementwise.find_root,
    Chandrupatla's bracketed method without derivatives, finds the same folds to 1e-14 but
    took 1.2x as long on a region-map row and 2.6x on one γ-interval, measured: the
    complex-step derivative makes Newton converge in a few steps.)
    """
    out = [[[] for _ in betas] for _, _, betas in jobs]
    K, cols = _fold_brackets(jobs)
    if not K:
        return out
    s = _solve_folds(*cols)
    for (ji, k), si, gi in zip(K, s.tolist(), cols[1].tolist()):
        out[ji][k].append((si, int(gi)))
    for job in out:
        for lst in job:
            lst.sort()
    return out


def _fold_brackets(jobs):
    """One bracket per (job, β, monotone piece whose β-range holds β): the (job, β) indices
    and the columns (c, sign, s_lo, s_hi, residual sign at s_lo, cusp at s_lo, cusp at
    s_hi, β(s_lo), ln β) as arrays, c as a tuple of per-bracket parameter arrays."""
    K, SG, A, B, SA, CL, CH, VA, LB, CC = [], [], [], [], [], [], [], [], [], []
    for ji, (pieces, c, betas) in enumerate(jobs):
        for k, beta in enumerate(betas):
            for sign, a, b, va, vb, cl, ch in pieces:
                if min(va, vb) < beta < max(va, vb):
                    VA.append(va)
                    K.append((ji, k))
                    SG.append(float(sign))
                    A.append(a)
                    B.append(b)
                    SA.append(1.0 if va > beta else -1.0)
                    CL.append(cl)
                    CH.append(ch)
                    LB.append(math.log(beta))
                    CC.append(c)
    if not K:
        return K, ()
    c = tuple(np.array(x) for x in zip(*CC))
    return K, (c, np.array(SG), np.array(A), np.array(B), np.array(SA), np.array(CL),
               np.array(CH), np.array(VA), np.array(LB))


def _solve_folds(c, sg, a, b, sa, cl, ch, va, lb) -> np.ndarray:
    """The fold s of every bracket (see :func:`_folds_jobs`), all at once."""
    inf = ~np.isfinite(b)
    if inf.any():  # last piece: β -> ∞ as s -> ∞ (at least as s²); expand until β(b) > β
        ci = tuple(x[inf] for x in c)
        vi = va[inf]
        ratio = np.exp(lb[inf]) / np.where(vi > 0, vi, np.inf)  # va <= 0 (rounding): start at 2a
        bi = a[inf] * np.maximum(2.0, 1.5 * np.sqrt(ratio))
        for _ in range(200):
            low = _beta_c(bi + 0j, sg[inf], ci)[0].real < np.exp(lb[inf])
            if not low.any():
                break
            bi = np.where(low, 2 * bi, bi)
        b = b.copy()
        b[inf] = bi
    both, lo_only, hi_only = cl & ch, cl & ~ch, ch & ~cl
    # φ(v) = v + q v(1 - v): q = -1 quadratic at a cusp at s_lo (v²), q = +1 at s_hi
    # (1 - (1 - v)²), q = 0 linear; a cusp at both ends takes φ = (1 - cos πv)/2
    q = np.where(lo_only, -1.0, np.where(hi_only, 1.0, 0.0))
    span = b - a
    any_both = bool(both.any())

    def s_of(v):
        phi = v + q * v * (1 - v)
        dphi = 1 + q * (1 - 2 * v)
        if any_both:
            phi = np.where(both, 0.5 * (1 - np.cos(np.pi * v)), phi)
            dphi = np.where(both, 0.5 * np.pi * np.sin(np.pi * v), dphi)
        return a + span * phi, span * dphi

    n = a.size
    va_, vb_ = np.zeros(n), np.ones(n)
    v = np.full(n, 0.5)
    for _ in range(80):
        s, ds = s_of(v)
        val, d = _beta_d(s, sg, c)
        g = np.log(np.maximum(val, 1e-300)) - lb
        same = np.sign(g) == sa  # sa: the sign of the residual at v = 0
        va_ = np.where(same, v, va_)
        vb_ = np.where(same, vb_, v)
        with np.errstate(invalid="ignore", divide="ignore"):
            vn = v - g / (d / val * ds)
        bad = ~np.isfinite(vn) | (vn <= va_) | (vn >= vb_)
        vn = np.where(bad, 0.5 * (va_ + vb_), vn)
        # converged: a Newton step below 1e-9 (quadratic convergence: the step just taken
        # leaves an error at rounding level; the folds equal those of a 1e-15 criterion to
        # 2e-16, one iteration sooner), a zero residual, or a bracket collapsed to rounding
        done = (np.abs(vn - v) <= 1e-9) | (g == 0) | (vb_ - va_ <= 4e-16)
        v = np.where(g == 0, v, vn)
        if done.all():
            break
    return s_of(v)[0]


def _folds_at(pieces, c, beta):
    return _folds_many(pieces, c, [beta])[0]


def _windows(folds) -> list[DetachedCurve]:
    """Closed curves from the sorted folds: windows (0,1), (2,3), ... of three solutions.

    Between folds the count of positive solutions alternates 1, 3, 1, ... starting with 1 at
    Ω -> 0. A window bounded by two lower-pair folds is a closed curve below the main curve
    (inner), by two upper-pair folds one above it (outer); mixed is an S of the main curve.
    """
    out = []
    for k in range(0, len(folds) - 1, 2):
        (sa, ga), (sb, gb) = folds[k], folds[k + 1]
        if ga == gb:
            out.append(DetachedCurve(math.sqrt(sa), math.sqrt(sb), "inner" if ga < 0 else "outer"))
    return out


def three_solution_windows(p: Params) -> list[tuple[float, float, str]]:
    """Every Ω-window of three solutions at p.gamma, ascending: (Ω_lo, Ω_hi, kind), kind
    "inner" or "outer" (a closed curve: :func:`detached_curves`) or "s" (the main curve
    bent over itself: its lower branch ends at Ω_lo going down, its upper at Ω_hi going up).
    The ends are the folds, located to rounding."""
    if p.gamma <= 0:
        _check(p.mu, p.Omega0, p.zeta_s, p.zeta)
        return []
    _, pieces, c = _analyse(p.mu, p.Omega0, p.zeta_s, p.zeta)
    folds = _folds_at(pieces, c, 0.75 * p.gamma)
    out = []
    for k in range(0, len(folds) - 1, 2):
        (sa, ga), (sb, gb) = folds[k], folds[k + 1]
        kind = "s" if ga != gb else ("inner" if ga < 0 else "outer")
        out.append((math.sqrt(sa), math.sqrt(sb), kind))
    return out


def detached_curves(p: Params) -> list[DetachedCurve]:
    """The closed curves of the FRC at the given γ, each with its Ω-band and inner/outer kind."""
    if p.gamma <= 0:
        _check(p.mu, p.Omega0, p.zeta_s, p.zeta)
        return []
    _, pieces, c = _analyse(p.mu, p.Omega0, p.zeta_s, p.zeta)
    return _windows(_folds_at(pieces, c, 0.75 * p.gamma))


# ----------------------------------------------------------------------------------------
# γ-intervals
# ----------------------------------------------------------------------------------------

def gamma_intervals(mu, Omega0, zeta_s, zeta) -> IsolaIntervals:
    """The γ-intervals in which an inner (and, separately, an outer) detached curve exists.

    Parameters
    ----------
    mu, Omega0, zeta_s, zeta : float
        Dimensionless parameters (-), as for :func:`singular_points`.

    Returns
    -------
    IsolaIntervals
        ``inner`` and ``outer`` as lists of (lo, hi) in γ; an end is a singular γ (``inf``
        would mean a curve persisting for all larger γ; not met in this model).
    """
    prep = _prepare(mu, Omega0, zeta_s, zeta)
    return _finish(prep, _folds_jobs([prep[4]])[0])


def gamma_intervals_many(cells) -> list[IsolaIntervals]:
    """:func:`gamma_intervals` of several (μ, Ω0, ζ_s, ζ) at once, the folds of all solved in
    one batch (equal to the one-by-one values to rounding)."""
    return _intervals_many(cells)[0]


def _intervals_many(cells):
    cells = [tuple(float(v) for v in cl) for cl in cells]
    analysed = _analyse_many(cells) if cells else []
    preps = [_prepare(*cl, an) for cl, an in zip(cells, analysed)]
    return [_finish(pr, fd) for pr, fd in zip(preps, _folds_jobs([pr[4] for pr in preps]))], analysed


def intervals_and_bands(ps) -> list[tuple[IsolaIntervals, tuple[float, float] | None]]:
    """:func:`gamma_intervals` and :func:`isola_band` of several parameter sets at once.

    Each set is analysed once, and the folds of all are solved in two batches: the
    intervals', then the bands' of the sets whose γ lies in an inner interval (the others
    have no inner curve: None). A tolerance scan's chunk takes a third of the time of the
    point-by-point calls, which analysed each set up to three times.
    """
    ps = list(ps)
    ivs, analysed = _intervals_many([(p.mu, p.Omega0, p.zeta_s, p.zeta) for p in ps])
    inside = [k for k, (p, iv) in enumerate(zip(ps, ivs)) if margin_of(p.gamma, iv.inner)[0] > 0]
    folds = _folds_jobs([(analysed[k][1], analysed[k][2], [0.75 * ps[k].gamma]) for k in inside])
    bands: list[tuple[float, float] | None] = [None] * len(ps)
    for k, fd in zip(inside, folds):
        cv = _widest_inner(_windows(fd[0]))
        bands[k] = None if cv is None else (cv.Omega_lo, cv.Omega_hi)
    return list(zip(ivs, bands))


def _prepare(mu, Omega0, zeta_s, zeta, analysed=None):
    """Singular points, distinct singular γ, test γ per interval and the folds job."""
    sps, pieces, c = analysed if analysed is not None else _analyse(mu, Omega0, zeta_s, zeta)
    # distinct singular γ (two points at the same γ are one topology event)
    gs: list[float] = []
    ends: list[SingularPoint] = []
    for sp in sps:
        if gs and sp.gamma - gs[-1] <= 1e-12 * sp.gamma:
            continue
        gs.append(sp.gamma)
        ends.append(sp)
    bounds = [0.0] + gs + [math.inf]
    tests = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        if a == 0.0 and b == math.inf:
            tests.append(None)  # no singular point: the topology of γ -> 0, single-valued
        elif a == 0.0:
            tests.append(0.5 * b)
        elif b == math.inf:
            tests.append(2.0 * a)
        else:
            tests.append(math.sqrt(a * b))
    job = (pieces, c, [0.75 * g for g in tests if g is not None])
    return sps, gs, ends, tests, job


def _finish(prep, folds) -> IsolaIntervals:
    sps, gs, ends, tests, _ = prep
    bounds = [0.0] + gs + [math.inf]
    it = iter(folds)
    parts = [(a, b, g, _windows(next(it)) if g is not None else [])
             for (a, b), g in zip(zip(bounds[:-1], bounds[1:]), tests)]
    end_of = {0.0: None, math.inf: None} | {g: sp for g, sp in zip(gs, ends)}

    def merge(kind):
        ivs, pts = [], []
        for a, b, _, curves in parts:
            if not any(cv.kind == kind for cv in curves):
                continue
            if ivs and ivs[-1][1] == a:
                ivs[-1] = (ivs[-1][0], b)
                pts[-1] = (pts[-1][0], end_of[b])
            else:
                ivs.append((a, b))
                pts.append((end_of[a], end_of[b]))
        return ivs, pts

    inner, inner_ends = merge("inner")
    outer, outer_ends = merge("outer")
    return IsolaIntervals(inner=inner, outer=outer, singular_points=list(sps), inner_ends=inner_ends,
                          outer_ends=outer_ends, pieces=parts)


# ----------------------------------------------------------------------------------------
# Margin and its gradient
# ----------------------------------------------------------------------------------------

def _nearest(intervals, gamma):
    """Index, end ("lo"/"hi") and log-distance-signed margin of the nearest inner interval end."""
    best = None
    for k, (lo, hi) in enumerate(intervals):
        for end, val in (("lo", math.log(gamma / lo) if lo > 0 else math.inf),
                         ("hi", math.log(hi / gamma) if hi < math.inf else math.inf)):
            inside = lo <= gamma <= hi
            # inside: the margin is the smaller of the two; outside: the end nearest in log
            key = (0 if inside else 1, abs(val))
            if best is None or key < best[0]:
                best = (key, k, end, val)
    return best


def margin_of(gamma: float, intervals) -> tuple[float, tuple[float, float] | None]:
    """(margin, interval) of γ against given inner γ-intervals; (-inf, None) with none.

    The margin is the natural-log distance of γ to the nearer end of the interval that holds
    it (> 0), or minus the distance to the nearest end of any interval (< 0); an end at 0 or
    ∞ is infinitely far. The interval is the one whose end decides.
    """
    if not intervals or not gamma > 0:
        return -math.inf, None
    _, k, _, val = _nearest(intervals, gamma)
    return val, tuple(intervals[k])


def end_margins(gamma: float, iv: tuple[float, float] | None) -> tuple[float, float]:
    """(ln γ - ln γ_lo, ln γ_hi - ln γ) for the interval ``iv`` (an end at 0 or ∞ is
    infinitely far; (-inf, -inf) without an interval)."""
    if iv is None:
        return -math.inf, -math.inf
    lg = math.log(gamma)
    lo, hi = iv
    return (math.inf if lo <= 0 else lg - math.log(lo)), (math.inf if hi == math.inf else math.log(hi) - lg)


class _IntervalCache:
    """:func:`gamma_intervals` by (μ, Ω0, ζ_s, ζ), the least recently used dropped beyond
    ``maxsize``: filled one cell at a time (a miss in a call) or many at once (:meth:`fill`,
    their folds solved in one batch, at a quarter of the cost per cell for 16 cells)."""

    def __init__(self, maxsize: int):
        self.maxsize = maxsize
        self._d: collections.OrderedDict = collections.OrderedDict()
        self._lock = threading.Lock()  # studies may ask from threads (a Dask worker's)

    def __call__(self, mu: float, Omega0: float, zeta_s: float, zeta: float) -> IsolaIntervals:
        key = (mu, Omega0, zeta_s, zeta)
        with self._lock:
            out = self._d.get(key)
            if out is not None:
                self._d.move_to_end(key)
                return out
        out = gamma_intervals(*key)
        self._put([(key, out)])
        return out

    def fill(self, cells) -> int:
        """Compute the cells not cached yet, in one batch; how many that was."""
        keys = list(dict.fromkeys(tuple(float(v) for v in cl) for cl in cells))
        missing = []
        with self._lock:
            for k in keys:  # the cached ones are about to be read: the most recently used
                if k in self._d:
                    self._d.move_to_end(k)
                else:
                    missing.append(k)
        if len(missing) == 1:  # one cell: the scalar path, without the batch's set-up
            self._put([(missing[0], gamma_intervals(*missing[0]))])
        elif missing:
            self._put(zip(missing, gamma_intervals_many(missing)))
        return len(missing)

    def _put(self, pairs) -> None:
        with self._lock:
            for key, out in pairs:
                self._d[key] = out
                self._d.move_to_end(key)
            while len(self._d) > self.maxsize:
                self._d.popitem(last=False)

    def cache_clear(self) -> None:
        with self._lock:
            self._d.clear()


_cached_intervals = _IntervalCache(20_000)


def clear_caches() -> None:
    """Empty this module's caches (the intervals and the analyses): for a benchmark whose
    repetitions must each compute, not read the last one's result."""
    _cached_intervals.cache_clear()
    _analysed.cache_clear()


def cached_gamma_intervals(mu, Omega0, zeta_s, zeta) -> IsolaIntervals:
    """:func:`gamma_intervals`, cached (the result is shared: do not modify it).

    The intervals do not depend on γ, so a study that moves γ (the force, the line) or
    revisits a design asks once per (μ, Ω0, ζ_s, ζ).
    """
    return _cached_intervals(float(mu), float(Omega0), float(zeta_s), float(zeta))


def prefetch_intervals(cells) -> int:
    """Fill the cache of :func:`cached_gamma_intervals` with the cells (μ, Ω0, ζ_s, ζ) it
    lacks, their folds solved in one batch (equal to the one-by-one values to rounding);
    how many were computed. For a study that knows which cells it will ask for next."""
    return _cached_intervals.fill(cells)


def inner_intervals(mu, Omega0, zeta_s, zeta) -> tuple:
    """The inner γ-intervals of (μ, Ω0, ζ_s, ζ) as a tuple of (lo, hi), cached.
    (``inner_intervals.prefetch``: :func:`prefetch_intervals`, for callers that batch.)"""
    return tuple((float(a), float(b)) for a, b in
                 cached_gamma_intervals(mu, Omega0, zeta_s, zeta).inner)


inner_intervals.prefetch = prefetch_intervals


def margin(p: Params, floor: float | None = None) -> float:
    """Natural-log distance of γ to the nearer end of its inner interval (>0 inside, <0 outside).

    Outside every inner interval, the (negative) log distance to the nearest end of any inner
    interval. With no inner interval at all: -inf, or ``floor`` if given (a finite value for
    optimisers).
    """
    val, _ = margin_of(p.gamma, inner_intervals(p.mu, p.Omega0, p.zeta_s, p.zeta))
    return val if floor is None else max(val, float(floor))


def dF_dparams(p: Params, s: float, r: float) -> dict[str, float]:
    """Partial derivatives of F(s, r) w.r.t. (μ, Ω0, ζ_s, ζ, γ) at fixed (s, r), analytic."""
    Om = math.sqrt(s)
    P = 1 - (1 + p.mu) * s + 2j * p.zeta_s * Om
    Q = p.Omega0**2 - s + 0.75 * p.gamma * r + 2j * p.zeta * Om
    Z = p.mu * s * s - P * Q
    dZ = {"mu": s * s + s * Q, "Omega0": -2 * p.Omega0 * P, "zeta_s": -2j * Om * Q,
          "zeta": -2j * Om * P, "gamma": -0.75 * r * P}
    return {k: float(2 * r * (Z.conjugate() * v).real) for k, v in dZ.items()}


def singular_gamma_gradient(sp: SingularPoint, mu, Omega0, zeta_s, zeta) -> dict[str, float]:
    """dγ*/dθ of a singular point for θ in (μ, Ω0, ζ_s, ζ) (implicit function theorem); γ: 0."""
    p = Params(mu, Omega0, sp.gamma, zeta_s, zeta)
    dF = dF_dparams(p, sp.Omega**2, sp.W**2)
    out = {k: -dF[k] / dF["gamma"] for k in ("mu", "Omega0", "zeta_s", "zeta")}
    out["gamma"] = 0.0
    return out


def interval_ends_and_gradient(p: Params) -> IntervalEnds | None:
    """The inner interval containing γ (else the nearest in log distance) and d(lo), d(hi).

    Gradients are w.r.t. (mu, Omega0, zeta_s, zeta, gamma); an end at 0 or ∞ has zero
    gradient. None if no inner interval exists.
    """
    iv = gamma_intervals(p.mu, p.Omega0, p.zeta_s, p.zeta)
    if not iv.inner or p.gamma <= 0:
        return None
    _, k, _, _ = _nearest(iv.inner, p.gamma)
    lo, hi = iv.inner[k]
    e_lo, e_hi = iv.inner_ends[k]
    zero = {key: 0.0 for key in PARAM_KEYS}
    args = (p.mu, p.Omega0, p.zeta_s, p.zeta)
    dlo = singular_gamma_gradient(e_lo, *args) if e_lo is not None else dict(zero)
    dhi = singular_gamma_gradient(e_hi, *args) if e_hi is not None else dict(zero)
    return IntervalEnds(lo=lo, hi=hi, contains=lo <= p.gamma <= hi, dlo=dlo, dhi=dhi)


def margin_and_gradient(p: Params, floor: float | None = None) -> tuple[float, dict[str, float]]:
    """:func:`margin` and its gradient w.r.t. (mu, Omega0, zeta_s, zeta, gamma).

    The margin is smooth except where γ is equidistant (in log) from two ends; there the
    gradient of the end chosen by :func:`margin` is returned. With no inner interval the
    gradient is zero (and the value -inf or ``floor``).
    """
    iv = gamma_intervals(p.mu, p.Omega0, p.zeta_s, p.zeta)
    zero = {key: 0.0 for key in PARAM_KEYS}
    if not iv.inner or p.gamma <= 0:
        return (-math.inf if floor is None else float(floor)), zero
    _, k, end, val = _nearest(iv.inner, p.gamma)
    if floor is not None and val < floor:
        return float(floor), zero
    sp = iv.inner_ends[k][0 if end == "lo" else 1]
    args = (p.mu, p.Omega0, p.zeta_s, p.zeta)
    de = singular_gamma_gradient(sp, *args) if sp is not None else dict(zero)
    g = {}
    if end == "lo":  # margin = ln γ - ln lo
        lo = iv.inner[k][0]
        for key in ("mu", "Omega0", "zeta_s", "zeta"):
            g[key] = -de[key] / lo
        g["gamma"] = 1.0 / p.gamma
    else:  # margin = ln hi - ln γ
        hi = iv.inner[k][1]
        for key in ("mu", "Omega0", "zeta_s", "zeta"):
            g[key] = de[key] / hi
        g["gamma"] = -1.0 / p.gamma
    return val, g


# ----------------------------------------------------------------------------------------
# The inner curve at a given γ: its band and how far below the main curve it lies
# ----------------------------------------------------------------------------------------

def _widest_inner(curves) -> DetachedCurve | None:
    inner = [cv for cv in curves if cv.kind == "inner"]
    if not inner:
        return None
    # generically at most one inner curve exists at a time; if several, the widest
    return max(inner, key=lambda cv: cv.Omega_hi / cv.Omega_lo)


def _inner_curve(p: Params) -> DetachedCurve | None:
    return _widest_inner(detached_curves(p))


def isola_band(p: Params) -> tuple[float, float] | None:
    """(Ω_lo, Ω_hi): the dimensionless frequency band of the inner detached curve at p.gamma.

    The band ends are the curve's two folds, located to rounding. None if there is no
    inner detached curve at this γ.
    """
    cv = _inner_curve(p)
    return None if cv is None else (cv.Omega_lo, cv.Omega_hi)


def _gap_at(Omega, p: Params) -> np.ndarray:
    """|Y| of the main curve over the highest |Y| of the inner curve, at each Ω in its band.

    Inside the band there are exactly three solutions, ordered in W: the inner curve takes
    the lower two, the main curve the highest (module docstring). NaN where the count is
    not three (the band's very ends, where the curve's two solutions merge).
    """
    from .hb import complex_amplitudes, positive_roots

    Om = np.atleast_1d(np.asarray(Omega, dtype=float))
    R = positive_roots(Om, p)
    ok = np.all(np.isfinite(R), axis=1)
    out = np.full(Om.size, np.nan)
    if ok.any():
        Yabs = np.stack([np.abs(complex_amplitudes(Om[ok], R[ok, k], p)[2]) for k in range(3)])
        out[ok] = Yabs[2] / np.maximum(Yabs[0], Yabs[1])
    return out


def amplitude_gap(p: Params) -> float | None:
    """Smallest ratio of main-curve to inner-curve acceleration of the suspended mass across the band.

    At each frequency in the band the main curve has a single solution (above the inner
    curve in W); its acceleration amplitude Ω²|Y| is divided by the larger of the inner
    curve's two (the same Ω, so the ratio is |Y_main| / |Y_isola|), and the minimum over the
    band is returned (> 1: the whole inner curve is below the main curve in acceleration
    too). None if there is no inner detached curve at p.gamma.
    """
    from scipy.optimize import minimize_scalar

    band = isola_band(p)
    if band is None:
        return None
    lo, hi = band
    # interior points only: at the folds the two solutions of the isola coincide
    x = lo + (hi - lo) * 0.5 * (1 - np.cos(np.linspace(0, np.pi, 203)[1:-1]))
    g = _gap_at(x, p)
    if not np.isfinite(g).any():
        return None
    k = int(np.nanargmin(g))
    a, b = x[max(k - 1, 0)], x[min(k + 1, x.size - 1)]
    best = float(g[k])
    if b > a:
        res = minimize_scalar(lambda o: float(np.nan_to_num(_gap_at([o], p)[0], nan=np.inf)),
                              bounds=(a, b), method="bounded", options={"xatol": 1e-10 * b})
        if res.success and np.isfinite(res.fun):
            best = min(best, float(res.fun))
    return best


# ----------------------------------------------------------------------------------------
# A rig
# ----------------------------------------------------------------------------------------

def rig_isola(rig) -> dict:
    """The isola verdict of a rig (SI / Hz), the JSON fields of ``isola-rig isola RIG.toml``.

    Keys: singular_points (gamma, Omega, W, kind, event, f_hz), inner_gamma_intervals,
    outer_gamma_intervals, gamma, inside, margin (ln distance to the nearer end of the inner
    interval; None in JSON when no inner interval exists), isola_band_hz ([f_lo, f_hi] or
    None), amplitude_gap (or None), plus mu, Omega0, zeta_s, zeta, f_s_hz and
    gamma_upper_eq2 for reference.
    """
    from .params import gamma_upper_eq2, rig_params

    rp = rig_params(rig)
    p = rp.dimensionless
    iv = gamma_intervals(p.mu, p.Omega0, p.zeta_s, p.zeta)
    inside = any(lo <= p.gamma <= hi for lo, hi in iv.inner)
    band = isola_band(p)
    sps = []
    for sp in iv.singular_points:
        d = sp.to_json()
        d["f_hz"] = sp.Omega * rp.f_s_hz
        sps.append(d)
    return {
        "singular_points": sps,
        "inner_gamma_intervals": [list(x) for x in iv.inner],
        "outer_gamma_intervals": [list(x) for x in iv.outer],
        "gamma": p.gamma,
        "inside": bool(inside),
        "margin": margin(p),
        "isola_band_hz": None if band is None else [band[0] * rp.f_s_hz, band[1] * rp.f_s_hz],
        "amplitude_gap": amplitude_gap(p) if band is not None else None,
        "mu": p.mu, "Omega0": p.Omega0, "zeta_s": p.zeta_s, "zeta": p.zeta,
        "f_s_hz": rp.f_s_hz, "gamma_upper_eq2": gamma_upper_eq2(p.mu, p.Omega0),
    }


# ----------------------------------------------------------------------------------------
# Fig. 2: the (Ω0, μ) existence map
# ----------------------------------------------------------------------------------------

def _region_row(args):
    """One row (fixed μ) of the region map: (exists, width, lo, hi) over Ω0.

    The folds of every cell of the row are solved in one batch (the costly part).
    """
    mu, Omega0_values, zeta_s, zeta = args
    n = len(Omega0_values)
    exists = np.zeros(n, dtype=bool)
    width = np.full(n, np.nan)
    lo = np.full(n, np.nan)
    hi = np.full(n, np.nan)
    analysed = _analyse_many([(mu, O0, zeta_s, zeta) for O0 in Omega0_values])
    preps = [_prepare(mu, O0, zeta_s, zeta, an) for O0, an in zip(Omega0_values, analysed)]
    folds = _folds_jobs([pr[4] for pr in preps])
    for j, (pr, fd) in enumerate(zip(preps, folds)):
        inner = _finish(pr, fd).inner
        if inner:
            a, b = max(inner, key=lambda iv: math.log(iv[1] / iv[0]) if iv[0] > 0 else math.inf)
            exists[j] = True
            width[j] = math.log(b / a) if a > 0 else math.inf
            lo[j], hi[j] = a, b
    return exists, width, lo, hi


def region_map(Omega0_values, mu_values, zeta_s, zeta, executor=None) -> RegionMap:
    """Where an inner detached curve exists for some γ, on the (Ω0, μ) grid (Fig. 2).

    Parameters
    ----------
    Omega0_values, mu_values : array_like
        Grid of frequency ratios (x) and mass ratios (y), positive (-).
    zeta_s, zeta : float
        Damping ratios (-).
    executor : optional
        Anything with ``map(fn, iterable)`` like :class:`concurrent.futures.Executor`
        (a process pool, or a Dask client's ``get_executor()``); rows of μ are mapped.
    """
    O = np.asarray(Omega0_values, dtype=float)
    M = np.asarray(mu_values, dtype=float)
    for name, arr in (("Omega0", O), ("mu", M)):
        if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
            raise InputError(name, "grid", "must be a non-empty 1-D grid of positive numbers")
    _check(float(M[0]), float(O[0]), zeta_s, zeta)
    tasks = [(float(mu), O.tolist(), float(zeta_s), float(zeta)) for mu in M]
    rows = list(executor.map(_region_row, tasks)) if executor is not None else [
        _region_row(t) for t in tasks]
    return RegionMap(Omega0=O, mu=M, zeta_s=float(zeta_s), zeta=float(zeta),
                     exists=np.array([r[0] for r in rows]), width=np.array([r[1] for r in rows]),
                     lo=np.array([r[2] for r in rows]), hi=np.array([r[3] for r in rows]))
