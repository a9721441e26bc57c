"""Singular points of the multi-harmonic balance; converged γ- and F-intervals of detached curves.

A detached curve is born as a point or merges with the main curve where the solution set
of the balance R(x, Ω; p) = 0 (:mod:`design.physics.mhb`) is not a smooth curve: where
[R_x | R_Ω] drops rank to n - 1. With a left null vector φ (φᵀR_x = 0, φᵀR_Ω = 0) the
singular point is a regular solution of the augmented system (unknowns x, Ω, p, φ)

    R(x, Ω; p) = 0,   R_xᵀ φ = 0,   φᵀ R_Ω = 0,   cᵀ φ = 1        (2n + 2 equations)

(c the previous φ), solved by Newton with the analytic Jacobian: the second derivatives
contract to φᵀR_xx = Eᵀ diag(g_nl''(w_j) (Pᵀφ_w)_j) E, φᵀR_xΩ = L'(Ω)ᵀφ, φᵀR_ΩΩ = φᵀL''(Ω)x,
R_p = P g_p(w), φᵀR_xp = Eᵀ(g_wp ⊙ Pᵀφ_w) (E synthesis, P analysis, L the linear part).
The parameter p is γ for the cubic law and the force amplitude F for the exact law
(λ, λ0 ∝ 1/F). Every singular point of the single-harmonic model
(:func:`design.physics.isola.gamma_intervals`, complete by construction: the real roots of
a polynomial) is carried to H = 3, 5, ... in turn (coefficients padded with zeros) until p
and the coefficients change by less than ``tol``; with the exact law it is first carried
from the cubic (4a) to Eq. (3) by the homotopy of :class:`~design.physics.mhb.ExactLaw`
(``blend`` 0 -> 1) at H = 1.

**Kind.** On the two-dimensional null space V of [R_x | R_Ω] the solutions near the point
satisfy ½ ξᵀQξ + (φᵀR_p) δp = 0 with the reduced Hessian Q = Vᵀ ∇²(φᵀR) V in (x, Ω):
definite -> an isolated point, an **isola centre** (a curve shrinks to a point; it exists
for δp of the sign of -(φᵀR_p) sign(Q): ``event`` "born" or "vanishes" as p increases);
indefinite -> two crossing curves, a **simple bifurcation** ("reconnection").

**Intervals.** The single-harmonic analysis gives the γ-intervals between consecutive
singular γ and which of them hold an inner or an outer curve; the same pieces, bounded by
the converged singular points, are the converged intervals (checked: the converged points
keep their order in p and their kind; a change is reported in ``notes``). A single-harmonic
singular point need not persist: the homotopy in the new harmonics can turn back (it meets
another singular point and both vanish). Then the interval's end is found from the balance
itself: its detached curve is traced at a test γ inside the interval and the curve's folds
are continued in p (the fold curve R = 0, R_x v = 0) to the first extremum of p, which is a
singular point (every singular point is a critical point of p along the fold curve), then
converged in H. On Fig. 3 (a) this happens to the outer interval's upper end: the
single-harmonic reconnection at γ = 0.00248 (Ω = 0.389) does not exist in the balance, whose
outer curve persists to γ = 0.00426, where it meets the main curve's superharmonic loop
(Ω = 0.339, 3Ω near the primary resonance). The tests check every end independently: at
±1 % continuation finds the closed curve inside and none outside.

**Which end moves more with H.** The lower end of the inner interval, the simple bifurcation
where the curve detaches from the main curve, moves more than the upper end, the isola
centre where it shrinks to a point: on Fig. 3 (a)'s parameters -3.7 % against -2.0 %
(0.021706 -> 0.020909 and 0.026026 -> 0.025517), on the Table 3 rig -3.0 % against -0.8 %.
The relative size of the third harmonic grows like γ|W|², and the lower end lies at the
larger amplitude (|W| ≈ 5.4 against 2.9 on Fig. 3 (a), γ|W|² ≈ 0.6 against 0.2; 53 against
7.6 on Table 3), so that is where the single-harmonic balance is most wrong. Both ends move
to smaller γ on these two cases (measured, not a general result).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import isola
from .isola import IsolaIntervals, SingularPoint
from .mhb import (Basis, BalanceNotConverged, CubicLaw, ExactLaw, MHBSystem, Orbit, _linear,
                  _x_from_hb, check_harmonics, harmonic_set, jacobian)
from .params import Params

__all__ = ["MHBSingularPoint", "MHBIntervals", "mhb_singular_points", "mhb_gamma_intervals",
           "mhb_force_intervals", "mhb_system_intervals", "isola_seeds", "solve_singular"]


@dataclass(frozen=True, eq=False)
class MHBSingularPoint(SingularPoint):
    """A singular point of the balance (:class:`isola.SingularPoint` fields, converged).

    ``gamma`` is γ (cubic) or the equivalent γ of the exact law's Maclaurin cubic at F;
    ``force`` F in N for a rig (None for dimensionless input); ``param`` the value of the
    law's continuation parameter (γ or F); ``x``, ``phi`` on ``harmonics``.
    """

    force: float | None = None
    param: float = float("nan")
    harmonics: int = 1
    converged: bool = True
    change: float = float("nan")  # relative change of p from H - 2
    x: np.ndarray | None = None
    phi: np.ndarray | None = None
    source: SingularPoint | None = None  # the single-harmonic point it was continued from

    def to_json(self) -> dict:
        d = super().to_json()
        if self.force is not None:
            d["force"] = self.force
        d["harmonics"] = self.harmonics
        return d


@dataclass
class MHBIntervals(IsolaIntervals):
    """:class:`isola.IsolaIntervals` of the balance, plus ``harmonics``, ``law`` and, for a
    rig, the intervals in force amplitude F (N): ``inner_force``, ``outer_force``."""

    harmonics: int = 1
    law: str = "cubic"
    inner_force: list[tuple[float, float]] | None = None
    outer_force: list[tuple[float, float]] | None = None
    notes: list[str] = field(default_factory=list)

    def to_json(self) -> dict:
        d = super().to_json()
        d["harmonics"] = self.harmonics
        d["law"] = self.law
        if self.inner_force is not None:
            d["inner_force_intervals"] = [list(iv) for iv in self.inner_force]
            d["outer_force_intervals"] = [list(iv) for iv in self.outer_force]
        return d

    def margin(self, gamma: float) -> float:
        """ln distance of γ to the nearer end of its inner interval (>0 inside), as
        :func:`isola.margin`; -inf with no inner interval."""
        if not self.inner or gamma <= 0:
            return -math.inf
        return isola._nearest(self.inner, gamma)[3]


# ----------------------------------------------------------------------------------------
# The augmented system
# ----------------------------------------------------------------------------------------

def _pieces(v, sys: MHBSystem, bs: Basis, rho=None):
    """Everything the augmented system needs at v = (x, Ω, p, φ).

    ``rho`` (m,) scales the nonlinear force in each w-equation (the homotopy that brings in
    new harmonics: 0 for them, the balance of the lower H; 1 the full balance).
    """
    n, m = bs.n, bs.m
    x, Om, p, phi = v[:n], v[n], v[n + 1], v[n + 2:]
    law = sys.law.with_param(p)
    s = sys.with_law(law)
    R, J, RO = (a[0] for a in jacobian(x[None], [Om], s, bs))
    wt = x[m:] @ bs.E.T
    if rho is not None:
        L = _linear(s, bs, [Om])[0]
        G = bs.P @ law.g(wt)
        R[m:] += (rho - 1) * G
        J[m:] = L[m:] + rho[:, None] * (J[m:] - L[m:])
        phi_w = rho * phi[m:]
    else:
        phi_w = phi[m:]
        rho = 1.0
    pw = bs.P.T @ phi_w
    L1 = _linear(s, bs, [Om], 1)[0]
    L2 = _linear(s, bs, [Om], 2)[0]
    Hphi = np.zeros((n, n))
    Hphi[m:, m:] = (bs.E.T * (law.d2g(wt) * pw)[None, :]) @ bs.E
    Rp = np.zeros(n)
    Rp[m:] = rho * (bs.P @ law.dp(wt))
    Rxp_phi = np.zeros(n)
    Rxp_phi[m:] = bs.E.T @ (law.dwp(wt) * pw)
    return dict(x=x, Om=Om, p=p, phi=phi, R=R, J=J, RO=RO, L1=L1, L2=L2, Hphi=Hphi, Rp=Rp,
                Rxp_phi=Rxp_phi)


def _aug(v, c, sys, bs, rho=None):
    """(F, dF/dv) of the augmented system at v; c the normalisation vector of φ."""
    n = bs.n
    q = _pieces(v, sys, bs, rho)
    phi = q["phi"]
    L1phi = q["L1"].T @ phi
    F = np.concatenate([q["R"], q["J"].T @ phi, [phi @ q["RO"]], [c @ phi - 1.0]])
    A = np.zeros((2 * n + 2, 2 * n + 2))
    A[:n, :n] = q["J"]
    A[:n, n] = q["RO"]
    A[:n, n + 1] = q["Rp"]
    A[n:2 * n, :n] = q["Hphi"]
    A[n:2 * n, n] = L1phi
    A[n:2 * n, n + 1] = q["Rxp_phi"]
    A[n:2 * n, n + 2:] = q["J"].T
    A[2 * n, :n] = L1phi
    A[2 * n, n] = phi @ q["L2"] @ q["x"]
    A[2 * n, n + 2:] = q["RO"]
    A[2 * n + 1, n + 2:] = c
    return F, A


def solve_singular(v0, sys: MHBSystem, bs: Basis, *, iters: int = 30, tol: float = 1e-12,
                   rho=None):
    """Newton on the augmented system from v0 = (x, Ω, p, φ). Returns (v, converged)."""
    n = bs.n
    v = np.array(v0, dtype=float)
    v[n + 2:] /= np.linalg.norm(v[n + 2:])
    c = v[n + 2:].copy()
    with np.errstate(all="ignore"):
        for _ in range(iters):
            F, A = _aug(v, c, sys, bs, rho)
            if not (np.all(np.isfinite(F)) and np.all(np.isfinite(A))):
                return v, False
            try:
                dv = -np.linalg.solve(A, F)
            except np.linalg.LinAlgError:
                return v, False
            xs = max(np.abs(v[:n]).max(), 1e-300)
            rel = max(np.abs(dv[:n]).max() / xs, abs(dv[n]) / v[n], abs(dv[n + 1]) / abs(v[n + 1]),
                      np.abs(dv[n + 2:]).max())
            # damped: at most 10 % in Ω and p, 30 % in the coefficients per step
            lim = min(1.0, 0.1 * v[n] / max(abs(dv[n]), 1e-300),
                      0.1 * abs(v[n + 1]) / max(abs(dv[n + 1]), 1e-300),
                      0.3 * xs / max(np.abs(dv[:n]).max(), 1e-300))
            v = v + lim * dv
            if rel < tol and lim == 1.0:
                return v, bool(v[n] > 0 and v[n + 1] > 0)
    return v, False


def _kind(v, sys, bs):
    """(kind, event, det Q) from the reduced Hessian on the null space of [R_x | R_Ω]."""
    n = bs.n
    q = _pieces(v, sys, bs)
    M = np.concatenate([q["J"], q["RO"][:, None]], axis=1)
    scale = np.concatenate([np.full(n, max(np.abs(q["x"]).max(), 1e-300)), [q["Om"]]])
    _, _, Vt = np.linalg.svd(M * scale[None, :])
    V = (Vt[-2:].T) * scale[:, None]  # (n+1, 2), a basis of the null space
    L1phi = q["L1"].T @ q["phi"]
    Hf = np.zeros((n + 1, n + 1))
    Hf[:n, :n] = q["Hphi"]
    Hf[:n, n] = Hf[n, :n] = L1phi
    Hf[n, n] = q["phi"] @ q["L2"] @ q["x"]
    Q = V.T @ Hf @ V
    det = float(np.linalg.det(Q))
    cp = float(q["phi"] @ q["Rp"])
    if det > 0:
        born = np.sign(Q[0, 0]) * cp < 0
        return "isola_centre", ("born" if born else "vanishes"), det, Q, V, cp
    return "simple_bifurcation", "reconnection", det, Q, V, cp


def _start(sp: SingularPoint, sys: MHBSystem, p_value: float):
    """v at H = 1 from a single-harmonic singular point (x from hb, φ the left null vector)."""
    bs = Basis((1,), alias=sys.law.alias)
    p1 = Params(sys.mu, math.sqrt(sys.law.lin), sp.gamma, sys.zeta_s, sys.zeta)
    x = _x_from_hb(np.array([sp.Omega]), np.array([sp.W**2]), p1, bs)[0]
    s = sys.with_law(sys.law.with_param(p_value))
    _, J, _ = jacobian(x[None], [sp.Omega], s, bs)
    U, _, _ = np.linalg.svd(J[0])
    phi = U[:, -1]
    return np.concatenate([x, [sp.Omega, p_value], phi]), bs


def _raise_H(v, bs: Basis, sys: MHBSystem):
    """A singular point on basis bs carried to H + 2 by the homotopy ε: 0 -> 1 on the new
    harmonics' nonlinear force (adaptive steps, secant predictor). Returns (v, basis, ok)."""
    nb = Basis(harmonic_set(bs.ks[-1] + 2), alias=sys.law.alias)
    n = bs.n
    new = np.array([c not in bs.cols for c in nb.cols])
    w = np.concatenate([nb.embed(v[:n], bs), v[n:n + 2], nb.embed(v[n + 2:], bs)])
    w, ok = solve_singular(w, sys, nb, rho=np.where(new, 0.0, 1.0))
    if not ok:
        return w, nb, False
    eps, step = 0.0, 0.25
    hist = [(0.0, w)]
    while eps < 1.0:
        e1 = min(1.0, eps + step)
        guess = w
        if len(hist) >= 2:  # secant predictor in ε
            (ea, va), (eb, vb) = hist[-2], hist[-1]
            guess = vb + (e1 - eb) / (eb - ea) * (vb - va)
        w1, ok = solve_singular(guess, sys, nb, rho=np.where(new, e1, 1.0))
        if ok and abs(w1[nb.n] / w[nb.n] - 1) < 0.2:
            eps, w = e1, w1
            hist.append((eps, w))
            step = min(0.5, 1.5 * step)
        else:
            step *= 0.5
            if step < 1e-3:
                return w, nb, False
    return w, nb, True


def _carry_point(v, bs, sys, H_to, auto, tol):
    """Carry one singular point from basis bs to H = H_to (auto: until converged)."""
    n = bs.n
    change = float("nan")
    ok = True
    while bs.ks[-1] < H_to:
        x = v[:n]
        w, nb, ok = _raise_H(v, bs, sys)
        if not ok:
            return w, nb, False, change
        m_ = nb.n
        d = np.abs(w[:m_] - nb.embed(x, bs)).max() / np.abs(w[:m_]).max()
        change = max(abs(w[m_ + 1] / v[n + 1] - 1), abs(w[m_] / v[n] - 1), d)
        v, bs, n = w, nb, m_
        if auto and change < tol:
            break
    return v, bs, ok, change


def _singular_from(sps1, sys: MHBSystem, p_of_gamma, H, tol, max_harmonics, force_of=None):
    """Carry single-harmonic singular points to the balance (list of MHBSingularPoint)."""
    auto = H == "auto"
    Ht = max_harmonics if auto else H
    out = []
    for sp in sps1:
        p0 = p_of_gamma(sp.gamma)
        v, bs = _start(sp, sys if isinstance(sys.law, CubicLaw) else
                       sys.with_law(sys.law.with_blend(0.0)), p0)
        ok = True
        if isinstance(sys.law, ExactLaw):  # homotopy from the law's cubic to Eq. (3)
            for s in np.linspace(0.0, 1.0, 6)[1:]:
                v, ok = solve_singular(v, sys.with_law(sys.law.with_blend(s)), bs)
                if not ok:
                    break
        else:
            v, ok = solve_singular(v, sys, bs)
        change = float("nan")
        if ok:
            v, bs, ok, change = _carry_point(v, bs, sys, Ht, auto, tol)
            if auto and not change < tol:
                ok = False
        n = bs.n
        law = sys.law.with_param(v[n + 1])
        s = sys.with_law(law)
        kind, event, det = (sp.kind, sp.event, float("nan"))
        if ok:
            kind, event, det, *_ = _kind(v, s, bs)
        W1 = float(np.abs(bs.complex_coefficients(v[:n], 1)[0]))
        out.append(MHBSingularPoint(gamma=float(law.cubic_gamma), Omega=float(v[n]), W=W1,
                                    kind=kind, event=event, hessian_det=det, branch=sp.branch,
                                    force=None if force_of is None else float(force_of(v[n + 1])),
                                    param=float(v[n + 1]), harmonics=bs.ks[-1], converged=bool(ok),
                                    change=change, x=v[:n].copy(), phi=v[n + 2:].copy(), source=sp))
    return out


# ----------------------------------------------------------------------------------------
# Public API
# ----------------------------------------------------------------------------------------

def mhb_singular_points(mu, Omega0, zeta_s, zeta, harmonics="auto", *, tol: float = 1e-5,
                        max_harmonics: int = 41) -> list[MHBSingularPoint]:
    """Every singular point of the cubic balance (dimensionless), ascending in γ."""
    iv = isola.gamma_intervals(mu, Omega0, zeta_s, zeta)
    return _intervals_cubic(iv, mu, Omega0, zeta_s, zeta, harmonics, tol, max_harmonics).singular_points


def mhb_gamma_intervals(mu, Omega0, zeta_s, zeta, harmonics="auto", *, tol: float = 1e-5,
                        max_harmonics: int = 41) -> MHBIntervals:
    """The γ-intervals of inner and outer detached curves of the balance with the cubic law.

    The structure of :func:`isola.gamma_intervals` (same keys), with the ends replaced by
    the converged singular points. :class:`~design.physics.mhb.BalanceNotConverged` if the
    end of an interval does not converge.
    """
    H = check_harmonics(harmonics)
    iv = isola.gamma_intervals(mu, Omega0, zeta_s, zeta)
    return _intervals_cubic(iv, mu, Omega0, zeta_s, zeta, H, tol, max_harmonics)


def _intervals_cubic(iv, mu, Omega0, zeta_s, zeta, H, tol, max_harmonics):
    sys = MHBSystem(mu, zeta_s, zeta, CubicLaw(Omega0, 1.0))
    sps = _singular_from(iv.singular_points, sys, lambda g: g, H, tol, max_harmonics)
    ctx = dict(sys=sys, p_of_gamma=lambda g: g, force_of=None, H=H, tol=tol,
               max_harmonics=max_harmonics)
    return _assemble(iv, sps, "cubic", None, ctx)


def mhb_force_intervals(rig, harmonics="auto", *, law: str = "exact", tol: float = 1e-5,
                        max_harmonics: int = 41) -> MHBIntervals:
    """A rig's intervals of force amplitude F (N) with an inner / outer detached curve.

    With the exact law (3) F is the parameter (λ, λ0 ∝ 1/F); ``inner``/``outer`` are the
    equivalent γ = κλ0/(2λ³) (the Maclaurin cubic's γ = k3F²/(μk_s³)) at the ends, and
    ``inner_force``/``outer_force`` the ends in N. With the cubic law γ is the parameter
    and F = F_rig √(γ/γ_rig).
    """
    from .mhb import system_from_rig

    return mhb_system_intervals(system_from_rig(rig, law), harmonics, force=rig.shaker.force,
                                tol=tol, max_harmonics=max_harmonics)


def mhb_system_intervals(system: MHBSystem, harmonics="auto", *, force: float | None = None,
                         tol: float = 1e-5, max_harmonics: int = 41,
                         outer: bool = True) -> MHBIntervals:
    """The intervals of a system of :mod:`design.physics.mhb` (either law).

    Exact law: F is the parameter, ``system.law.force`` the present F (N); the F-intervals
    are reported. Cubic law: γ is the parameter; with ``force`` (the rig's F, N) the
    F-intervals F = force·√(γ/γ_system) are reported too. ``inner``/``outer`` are always in
    (equivalent) γ, so :meth:`MHBIntervals.margin` of the system's γ is the ln distance of
    γ, which is the ln distance of F² (γ ∝ F² for either law's Maclaurin cubic).
    ``outer=False`` skips the outer intervals (empty, with a note): what a margin needs, and
    it saves the end search by continuation when an outer end does not persist with H
    (about 0.9 s of Fig. 3 a's 1 s).
    """
    H = check_harmonics(harmonics)
    sys = system
    p = sys.params
    iv = isola.gamma_intervals(p.mu, p.Omega0, p.zeta_s, p.zeta)
    exact = isinstance(sys.law, ExactLaw)
    F_rig = sys.law.force if exact else force
    g_rig = p.gamma  # of the Maclaurin cubic: γ ∝ F²
    F_of_gamma = None if F_rig is None else (lambda g: F_rig * math.sqrt(g / g_rig))  # noqa: E731
    if exact:
        p_of, f_of = F_of_gamma, (lambda F: F)
    else:
        p_of, f_of = (lambda g: g), F_of_gamma
    sps = _singular_from(iv.singular_points, sys, p_of, H, tol, max_harmonics, force_of=f_of)
    ctx = dict(sys=sys, p_of_gamma=p_of, force_of=f_of, H=H, tol=tol, max_harmonics=max_harmonics)
    return _assemble(iv, sps, sys.law.name, F_of_gamma, ctx, outer=outer)


def _fallback_end(sp1: MHBSingularPoint, sps, lo: float, hi: float, what: str, ctx) -> MHBSingularPoint:
    """An interval end whose single-harmonic point did not persist, from the detached curve.

    At a test γ inside the single-harmonic interval [lo, hi] (geometric mean) the balance's
    detached curve of kind ``what`` is traced, its folds continued in p towards the old end
    (:func:`_end_by_folds`) and the singular point found there converged in H. Returns
    ``sp1`` unchanged (not converged) if any step fails.
    """
    ok_H = [s.harmonics for s in sps if s.converged]
    H = ctx["H"] if ctx["H"] != "auto" else max(ok_H + [3])
    g_test = math.sqrt(lo * hi) if lo > 0 and math.isfinite(hi) else (2 * lo if lo > 0 else 0.5 * hi)
    sysc = ctx["sys"]
    c1 = [c for c in isola.detached_curves(Params(sysc.mu, math.sqrt(sysc.law.lin), g_test,
                                                  sysc.zeta_s, sysc.zeta)) if c.kind == what]
    if not c1:
        return sp1
    band = (min(c.Omega_lo for c in c1), max(c.Omega_hi for c in c1))
    found = _end_by_folds(sysc, H, ctx["p_of_gamma"](g_test), ctx["p_of_gamma"](sp1.source.gamma),
                          what, band)
    if found is None:
        return sp1
    v, bs = found
    change, ok = float("nan"), True
    if ctx["H"] == "auto":
        v, bs, ok, change = _carry_point(v, bs, sysc, ctx["max_harmonics"], True, ctx["tol"])
        ok = ok and change < ctx["tol"]
    n = bs.n
    s = sysc.with_param(v[n + 1])
    kind, event, det, *_ = _kind(v, s, bs)
    f_of = ctx["force_of"]
    return MHBSingularPoint(gamma=float(s.law.cubic_gamma), Omega=float(v[n]),
                            W=float(np.abs(bs.complex_coefficients(v[:n], 1)[0])), kind=kind,
                            event=event, hessian_det=det, branch=sp1.branch,
                            force=None if f_of is None else float(f_of(v[n + 1])),
                            param=float(v[n + 1]), harmonics=bs.ks[-1], converged=bool(ok),
                            change=change, x=v[:n].copy(), phi=v[n + 2:].copy(), source=sp1.source)


def _assemble(iv: IsolaIntervals, sps: list[MHBSingularPoint], law: str, F_of_gamma, ctx,
              outer: bool = True) -> MHBIntervals:
    """Intervals of the single-harmonic structure bounded by the converged singular points.

    An end whose single-harmonic singular point does not persist in the balance (the
    homotopy in the new harmonics turns back: it meets another singular point and both
    vanish) is found from the detached curve itself (:func:`_end_by_folds`) at a test γ
    inside the single-harmonic interval, then converged in H like the others.
    """
    index = {id(sp): k for k, sp in enumerate(iv.singular_points)}
    notes: list[str] = []
    sps = list(sps)

    def conv(end):
        return None if end is None else sps[index[id(end)]]

    def build(ivs, ends, what):
        out, out_e = [], []
        for (lo, hi), (a, b) in zip(ivs, ends):
            for end in (a, b):
                k = None if end is None else index[id(end)]
                if k is not None and not sps[k].converged:
                    new = _fallback_end(sps[k], sps, lo, hi, what, ctx)
                    if new.converged:
                        notes.append(f"the single-harmonic singular point at γ = {end.gamma:.6g} "
                                     f"(Ω = {end.Omega:.4g}) does not persist with H; the {what} "
                                     f"interval's end is at γ = {new.gamma:.6g} (Ω = {new.Omega:.4g}, "
                                     f"{new.kind}), found from the detached curve's folds")
                        sps[k] = new
            ca, cb = conv(a), conv(b)
            for e in (ca, cb):
                if e is not None and not e.converged:
                    raise BalanceNotConverged(f"{what} interval end", round(e.source.gamma, 12),
                                              f"the singular point at Ω = {e.source.Omega:.4g} did not "
                                              f"converge with H by H = {e.harmonics} (change "
                                              f"{e.change:.2g}" + (f"; --max-harmonics "
                                              f"{ctx['max_harmonics']} is the limit)"
                                              if ctx["H"] == "auto" else ")"))
            out.append((ca.gamma if ca else lo, cb.gamma if cb else hi))
            out_e.append((ca, cb))
        return out, out_e

    inner, inner_e = build(iv.inner, iv.inner_ends, "inner")
    skipped = set()
    if outer:
        outer, outer_e = build(iv.outer, iv.outer_ends, "outer")
    else:
        outer, outer_e = [], []
        skipped = {index[id(e)] for ends in iv.outer_ends for e in ends if e is not None}
        notes.append("outer intervals not computed (outer=False)")
    ok = [sp for sp in sps if sp.converged]
    for k, sp in enumerate(sps):
        if not sp.converged and k not in skipped:
            notes.append(f"singular point at γ = {sp.source.gamma:.6g} (Ω = {sp.source.Omega:.4g}) "
                         f"of the single-harmonic model does not persist with H; it bounds no interval")
        elif sp.kind != sp.source.kind:
            notes.append(f"singular point at γ = {sp.gamma:.6g} changed kind ({sp.source.kind} -> {sp.kind})")
    order1 = [index[id(sp.source)] for sp in sorted(ok, key=lambda s: s.source.gamma)]
    orderH = [index[id(sp.source)] for sp in sorted(ok, key=lambda s: s.gamma)]
    if order1 != orderH:
        notes.append("the converged singular points are not in the single-harmonic order in γ: "
                     "the interval structure may differ")
    Hs = max([sp.harmonics for sp in ok], default=1)
    res = MHBIntervals(inner=inner, outer=outer, singular_points=sorted(ok, key=lambda s: s.gamma),
                       inner_ends=inner_e, outer_ends=outer_e, pieces=[], harmonics=Hs, law=law,
                       notes=notes)
    if F_of_gamma is not None:
        def force(e, g):
            if e is not None:
                return e.force
            return 0.0 if g == 0 else math.inf
        res.inner_force = [(force(a, lo), force(b, hi)) for (lo, hi), (a, b) in zip(inner, inner_e)]
        res.outer_force = [(force(a, lo), force(b, hi)) for (lo, hi), (a, b) in zip(outer, outer_e)]
    return res


# ----------------------------------------------------------------------------------------
# Orbits near a singular point (seeds for the continuation)
# ----------------------------------------------------------------------------------------

def isola_seeds(sp: MHBSingularPoint, sys: MHBSystem, value: float, count: int = 4):
    """Orbits predicted near a singular point at parameter ``value`` (γ or F), with directions.

    Local model ½ξᵀQξ + (φᵀR_p)δp = 0 on the null space: an ellipse around an isola
    centre (empty on the side where the curve does not exist: then the point itself is
    returned), the two crossing curves' points at a simple bifurcation. For
    :func:`design.physics.mhb.mhb_frc`'s ``extra_seeds``.
    """
    bs = Basis(harmonic_set(sp.harmonics), alias=sys.law.alias)
    v = np.concatenate([sp.x, [sp.Omega, sp.param], sp.phi])
    s = sys.with_law(sys.law.with_param(sp.param))
    _, _, _, Q, V, cp = _kind(v, s, bs)
    lam, ev = np.linalg.eigh(Q)
    dirs = V @ ev  # principal directions (n+1, 2)
    rhs = -2.0 * cp * (value - sp.param)
    u0 = np.concatenate([sp.x, [sp.Omega]])
    pts = []
    if np.all(lam * rhs > 0):  # ellipse
        a = np.sqrt(rhs / lam)
        for al in np.linspace(0, 2 * np.pi, count, endpoint=False):
            u = u0 + dirs @ (a * np.array([math.cos(al), math.sin(al)]))
            d = dirs @ (a * np.array([-math.sin(al), math.cos(al)]))
            pts.append((u, d))
    elif lam[0] * lam[1] < 0:  # hyperbola: the axis on which it crosses
        j = 0 if lam[0] * rhs > 0 else 1
        a = math.sqrt(rhs / lam[j])
        for sgn in (1, -1):
            pts.append((u0 + sgn * a * dirs[:, j], dirs[:, 1 - j]))
    else:
        pts.append((u0, dirs[:, 0]))
    return [(Orbit(float(u[-1]), u[:-1], bs, True, float("nan")), d) for u, d in pts]


# ----------------------------------------------------------------------------------------
# Fallback: an interval end by continuation of the detached curve's folds in the parameter
# ----------------------------------------------------------------------------------------

def _fold_system(y, c, sys: MHBSystem, bs: Basis):
    """G(y) = (R, R_x v, cᵀv - 1) and dG/dy (2n+1, 2n+2), y = (x, Ω, p, v)."""
    n, m = bs.n, bs.m
    x, Om, p, v = y[:n], y[n], y[n + 1], y[n + 2:]
    law = sys.law.with_param(p)
    s = sys.with_law(law)
    R, J, RO = (a[0] for a in jacobian(x[None], [Om], s, bs))
    wt = x[m:] @ bs.E.T
    ev = bs.E @ v[m:]
    L1 = _linear(s, bs, [Om], 1)[0]
    G = np.concatenate([R, J @ v, [c @ v - 1.0]])
    A = np.zeros((2 * n + 1, 2 * n + 2))
    A[:n, :n] = J
    A[:n, n] = RO
    A[n - m:n, n + 1] = bs.P @ law.dp(wt)
    A[2 * n - m:2 * n, n - m:n] = (bs.P * (law.d2g(wt) * ev)[None, :]) @ bs.E
    A[n:2 * n, n] = L1 @ v
    A[2 * n - m:2 * n, n + 1] = bs.P @ (law.dwp(wt) * ev)
    A[n:2 * n, n + 2:] = J
    A[2 * n, n + 2:] = c
    return G, A


def _fold_trace(y0, sys, bs, direction: float, p_lo: float, p_hi: float, max_steps: int = 400):
    """Pseudo-arclength along the fold curve from y0 with dp/ds of sign ``direction``.

    Returns the first point where p turns (an extremum: a singular point), as a start for
    :func:`solve_singular`, or None if p leaves [p_lo, p_hi] or the trace fails.
    """
    n = bs.n
    c = y0[n + 2:] / np.dot(y0[n + 2:], y0[n + 2:])
    scale = np.concatenate([np.full(n, np.abs(y0[:n]).max()), [y0[n], abs(y0[n + 1])], np.ones(n)])
    wts = 1.0 / scale**2

    def tangent(y, prev):
        _, A = _fold_system(y, c, sys, bs)
        M = np.vstack([A, prev * wts])
        t = np.linalg.solve(M, np.eye(2 * n + 2)[-1])
        return t / math.sqrt(np.sum(t * t * wts))

    y = y0.copy()
    e = np.zeros(2 * n + 2)
    e[n + 1] = direction * abs(y0[n + 1])
    t = tangent(y, e)
    ds = 0.01
    for _ in range(max_steps):
        pred = y + ds * t
        yn = pred.copy()
        ok = False
        with np.errstate(all="ignore"):
            for _ in range(10):
                G, A = _fold_system(yn, c, sys, bs)
                M = np.vstack([A, t * wts])
                rhs = np.concatenate([G, [np.sum(t * wts * (yn - pred))]])
                try:
                    d = -np.linalg.solve(M, rhs)
                except np.linalg.LinAlgError:
                    break
                yn = yn + d
                if math.sqrt(np.sum(d * d * wts)) < 1e-11:
                    ok = bool(np.all(np.isfinite(yn)))
                    break
        if not ok:
            ds *= 0.5
            if ds < 1e-7:
                return None
            continue
        tn = tangent(yn, t)
        if np.sum(tn * t * wts) < 0.985:
            ds *= 0.5
            continue
        if tn[n + 1] * t[n + 1] < 0:  # p turns: the singular point lies between y and yn
            w = abs(t[n + 1]) / (abs(t[n + 1]) + abs(tn[n + 1]))
            return y + w * (yn - y)
        y, t = yn, tn
        if not (p_lo < y[n + 1] < p_hi):
            return None
        ds = min(1.6 * ds, 0.05)
    return None


def _end_by_folds(sys: MHBSystem, H: int, p_test: float, p_end1: float, kind: str, band):
    """The end of an interval beyond p_test towards p_end1 (the single-harmonic end).

    The balance's FRC at p_test near the detached curve's band is traced; from each of its
    folds the fold curve is continued in p towards p_end1 and the nearest extremum of p is
    polished as a singular point. Returns (v, basis) or None.
    """
    from .mhb import mhb_frc

    s = sys.with_param(p_test)
    lo, hi = band
    res = mhb_frc(s, (0.7 * lo, 1.3 * hi), harmonics=H, stability=True, grid_points=300)
    bs = Basis(harmonic_set(res.harmonics), alias=sys.law.alias)
    det = [bi for bi, b in enumerate(res.branches) if b.closed]
    direction = 1.0 if p_end1 > p_test else -1.0
    best = None
    for sp in res.special_points:
        if sp.kind != "fold" or sp.branch not in det or not sp.converged:
            continue
        b = res.branches[sp.branch]
        k = int(np.argmin(np.abs(b.Omega - sp.Omega) + np.abs(b.r - sp.r) / max(sp.r, 1e-300)))
        x = b.x[k]
        _, J, _ = jacobian(x[None], [b.Omega[k]], s, bs)
        _, _, Vt = np.linalg.svd(J[0])
        y0 = np.concatenate([x, [b.Omega[k], p_test], Vt[-1]])
        p_lo, p_hi = (p_test, p_test * 10) if direction > 0 else (p_test / 10, p_test)
        y = _fold_trace(y0, sys, bs, direction, p_lo, p_hi)
        if y is None:
            continue
        n = bs.n
        _, J, _ = jacobian(y[None, :n], [y[n]], sys.with_param(y[n + 1]), bs)
        U, _, _ = np.linalg.svd(J[0])
        v, ok = solve_singular(np.concatenate([y[:n + 2], U[:, -1]]), sys, bs)
        if ok and (best is None or direction * (v[n + 1] - best[0][n + 1]) < 0):
            best = (v, bs)
    return best
