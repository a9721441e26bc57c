"""Multi-harmonic balance (MHB) of Eq. (A.1, A.2): periodic orbits, branches, stability.

The model
---------
Dimensionless Eq. (A.1, A.2) (paper, Section 2 and Appendix; docs/paper-notes.md §1), τ = ω_s t::

    (1+μ) y_s'' + 2ζ_s y_s' + y_s - μ w''  = cos Ωτ
    w'' + 2ζ w' + g(w) - y_s''             = 0

with the restoring force of the attachment ``g(w) = Ω0² w + g_nl(w)`` by one of two laws:

* **cubic**, Eq. (4a): g_nl(w) = γ w³ (:class:`CubicLaw`);
* **exact**, Eq. (3) with 2n lines (docs/paper-notes.md §2). The physical law f(z) = 2nkz(1 - l0/√(z²+l²))
  with X = F/k_s, w = z/X enters (A.2) as f(wX)/(μF) = κ w (1 - λ0/√(w²+λ²)), κ = 2nk/(μ k_s),
  λ = l/X, λ0 = l0/X; so Ω0² = κ(1 - λ0/λ) and its Maclaurin cubic is γ = κλ0/(2λ³)
  (:class:`ExactLaw`). The force amplitude F enters only through λ, λ0 ∝ 1/F.

Symmetry and the odd harmonics
------------------------------
The equations are invariant under (y_s, w, τ) -> (-y_s, -w, τ + T/2), T = 2π/Ω, because g is
odd and cos Ω(τ + T/2) = -cos Ωτ. The orbit family continued from the (symmetric) linear
response is mapped to itself, x(τ + T/2) = -x(τ), and a T-periodic function with that
property has only odd harmonics (and no mean). The balance is therefore written with the
harmonics k = 1, 3, ..., H; :func:`balance` also accepts any list (the tests solve one point
with all harmonics 0..H and find the even ones at round-off). An orbit that breaks the
symmetry (a pitchfork of the symmetric family) is not in this family; its onset is detected by
the monodromy (``symmetry_breaking`` special points).

The balance
-----------
With θ = Ωτ and q(θ) = Σ_k a_k cos kθ + b_k sin kθ for q ∈ {y_s, w}, the unknowns are
x = (a, b of y_s; a, b of w) (2 per harmonic, 1 for k = 0). Galerkin projection on the same
basis gives R(x, Ω) = L(Ω) x + (0, G(x)) - f = 0 with the linear part block-diagonal per
harmonic (d/dτ -> kΩ rotation) and G the projection of g_nl(w(θ)). G is computed by the
alternating frequency–time method: w is sampled at N equidistant θ (N ≥ 4H + 1 for the
cubic, for which the projection is then exact; N ≥ 8H and ≥ 32 for the exact law), g_nl is
evaluated there and transformed back (a DFT by a precomputed N × 2m matrix: with m ≤ 20
coefficients this is faster than an FFT call and it batches over many orbits). The Jacobian
is analytic: R_x = L(Ω) + P diag(g_nl'(w(θ_j))) E (E the synthesis, P the analysis matrix).
At H = 1 the cubic balance is exactly the first-harmonic one of :mod:`design.physics.hb`.

Branches (:func:`mhb_frc`)
--------------------------
Pseudo-arclength continuation (Keller) in u = (x, Ω) with a weighted norm (each DOF scaled
by its largest first-harmonic amplitude on the window, Ω by the window's width), started
from the single-harmonic FRC (:func:`design.physics.hb.frc_branches`): several seeds per
single-harmonic branch are carried to H (H = 3, 5, ... in turn, each corrected on the
hyperplane through the previous solution normal to the single-harmonic tangent, so the
correction also works at folds); a seed already on a traced curve is skipped, every other
seed starts a new curve. A curve is traced until it leaves the window (its end placed on
the window's edge) or comes back to its start (a closed curve: ``closed=True``).

``harmonics="auto"`` raises H (1, 3, 5, ...) on the seeds until the harmonic coefficients of
y_s, w and y change by less than ``tol`` (1e-5) relative to their norm; the curve is then
traced at that H and every traced point is compared with H - 2 (each point corrected at
H - 2 on the hyperplane normal to its tangent, all at once). If a point changes by ``tol``
or more, the whole traced curve is carried to H + 2 the same way (no second trace) and
compared again. ``MHBFRC.convergence`` is the largest change found (inf if some point has
no counterpart at H - 2). :class:`BalanceNotConverged` (an :class:`~design.errors.InputError`,
one line for the CLI) if ``max_harmonics`` is reached.

Stability (:func:`monodromy`)
-----------------------------
The variational equation z' = A(τ) z of Eq. (A.1, A.2), A depending on τ through
g'(w(τ)), is integrated along the Fourier series of the balanced orbit (exact up to the
truncation in H, no shooting) by the classical Runge–Kutta scheme written as a product of
per-step propagator matrices (all steps and all orbits at once, product by pairwise
reduction), the step count per orbit from its fastest rate and two step counts combined by
Richardson extrapolation (≲ 1e-8). For the symmetric family g' is even and
w(τ + T/2) = -w(τ), so A has period T/2 and Φ(T) = Φ(T/2)²: half a period is integrated. Multipliers are the eigenvalues of Φ(T)
(squares of those of Φ(T/2)). Labels as in :mod:`design.physics.floquet`: all |ρ| ≤ 1
"stable"; a complex pair outside "quasi_periodic" (Neimark–Sacker); else "unstable".
The half-period map -Φ(T/2) tells a fold of the symmetric family (its eigenvalue through +1)
from a symmetry-breaking pitchfork (through -1) and period doubling (through ±i).

Special points (method "mhb") are located by root finding on the arc, not to the grid: a
fold where the Ω-component of the tangent changes sign, a Neimark–Sacker point where the
modulus of a complex pair crosses 1, a symmetry-breaking point where a real negative
eigenvalue of -Φ(T/2) crosses -1 (Illinois regula falsi on the chord between two
continuation points, each evaluation corrected onto the curve), and inserted into the
branch. A crossing is told from a pair that only meets on the real axis outside the circle
(which relabels "quasi_periodic" <-> "unstable" without a bifurcation) by :func:`_crossings`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace as dc_replace
from typing import ClassVar

import numpy as np

from ..errors import InputError
from ..numerics import rk4_step
from .hb import FRC, Branch, SpecialPoint, complex_amplitudes, frc_branches
from .params import Params, RigParams

__all__ = ["CubicLaw", "ExactLaw", "MHBSystem", "Scale", "Basis", "BalanceNotConverged",
           "MHBBranch", "MHBFRC", "Orbit", "system_from_params", "system_from_rig", "balance",
           "mhb_frc", "monodromy", "harmonic_set", "check_harmonics", "fsolve_baseline",
           "system_from_rig_params"]


class BalanceNotConverged(InputError):
    """The balance (or its H-convergence) failed: one line for the CLI, never a number."""

    def __init__(self, what: str, value, detail: str):
        super().__init__(what, value, detail)

    def __reduce__(self):
        return type(self), (self.field, self.value, self.allowed)


# ----------------------------------------------------------------------------------------
# Force laws (dimensionless): g(w) = lin * w + g_nl(w)
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class CubicLaw:
    """Eq. (4a): g(w) = Ω0² w + γ w³. The continuation parameter is γ."""

    Omega0: float
    gamma: float
    name: ClassVar[str] = "cubic"
    param_name: ClassVar[str] = "gamma"
    alias: ClassVar[int] = 4  # N ≥ 4H + 1 makes the projection of w³ exact

    @property
    def lin(self) -> float:
        return self.Omega0**2

    @property
    def param(self) -> float:
        return self.gamma

    @property
    def cubic_gamma(self) -> float:
        return self.gamma

    def with_param(self, value: float) -> "CubicLaw":
        return CubicLaw(self.Omega0, float(value))

    def g(self, w):
        return self.gamma * w * w * w

    def dg(self, w):
        return 3 * self.gamma * w * w

    def g_dg(self, w):
        """(g_nl(w), g_nl'(w)) together, for the Jacobian."""
        return self.g(w), self.dg(w)

    def d2g(self, w):
        return 6 * self.gamma * w

    def dp(self, w):
        """∂g_nl/∂γ."""
        return w * w * w

    def dwp(self, w):
        """∂²g_nl/∂w∂γ."""
        return 3 * w * w


@dataclass(frozen=True)
class ExactLaw:
    """Eq. (3) with 2n lines: g(w) = κ w (1 - λ0/√(w²+λ²)), with λ = l/X, λ0 = l0/X, X = F/k_s.

    Written as g = Ω0² w + κρ w h(a w²) with ρ = λ0/λ, a = 1/λ², Ω0² = κ(1 - ρ) and
    h(u) = 1 - (1+u)^(-1/2) = u / (√(1+u)(1 + √(1+u))) (no cancellation at small u).
    ``force`` is the F (N) at which λ, λ0 are given; the continuation parameter is F
    (λ, λ0 ∝ 1/F, κ and ρ fixed). ``blend`` ∈ [0, 1] is a homotopy to the law's own
    Maclaurin cubic, h_s(u) = s h(u) + (1 - s) u/2 (1: Eq. 3; 0: the cubic (4a) of the same
    lines, γ = κρa/2 = κλ0/(2λ³)); it is used to carry solutions from the cubic law.
    """

    kappa: float
    lam: float
    lam0: float
    force: float = 1.0
    blend: float = 1.0
    name: ClassVar[str] = "exact"
    param_name: ClassVar[str] = "force"
    alias: ClassVar[int] = 8

    def __post_init__(self):
        if not (self.kappa > 0 and 0 < self.lam0 < self.lam and self.force > 0):
            raise InputError("exact law", (self.kappa, self.lam, self.lam0),
                             "needs κ > 0 and 0 < l0 < l (pre-tensioned lines)")

    @property
    def rho(self) -> float:
        return self.lam0 / self.lam

    @property
    def a(self) -> float:
        return 1.0 / (self.lam * self.lam)

    @property
    def lin(self) -> float:
        return self.kappa * (self.lam - self.lam0) / self.lam

    @property
    def param(self) -> float:
        return self.force

    @property
    def cubic_gamma(self) -> float:
        """γ of the Maclaurin cubic of the law, κλ0/(2λ³)."""
        return self.kappa * self.lam0 / (2 * self.lam**3)

    def with_param(self, value: float) -> "ExactLaw":
        f = self.force / float(value)
        return ExactLaw(self.kappa, self.lam * f, self.lam0 * f, float(value), self.blend)

    def with_blend(self, s: float) -> "ExactLaw":
        return ExactLaw(self.kappa, self.lam, self.lam0, self.force, float(s))

    def _h(self, w):
        u = self.a * w * w
        sq = np.sqrt(1 + u)
        h = u / (sq * (1 + sq))
        h1 = 0.5 / (sq * (1 + u))
        h2 = -0.75 / (sq * (1 + u) ** 2)
        s = self.blend
        if s != 1.0:
            h, h1, h2 = s * h + (1 - s) * 0.5 * u, s * h1 + (1 - s) * 0.5, s * h2
        return u, h, h1, h2

    def g(self, w):
        _, h, _, _ = self._h(w)
        return self.kappa * self.rho * w * h

    def dg(self, w):
        u, h, h1, _ = self._h(w)
        return self.kappa * self.rho * (h + 2 * u * h1)

    def g_dg(self, w):
        """(g_nl(w), g_nl'(w)) from one evaluation of h and its derivatives, for the Jacobian."""
        u, h, h1, _ = self._h(w)
        kr = self.kappa * self.rho
        return kr * w * h, kr * (h + 2 * u * h1)

    def d2g(self, w):
        u, _, h1, h2 = self._h(w)
        return self.kappa * self.rho * self.a * w * (6 * h1 + 4 * u * h2)

    def dp(self, w):
        """∂g_nl/∂F = (∂g_nl/∂a)(2a/F)."""
        _, _, h1, _ = self._h(w)
        return self.kappa * self.rho * w**3 * h1 * (2 * self.a / self.force)

    def dwp(self, w):
        u, _, h1, h2 = self._h(w)
        return self.kappa * self.rho * w * w * (3 * h1 + 2 * u * h2) * (2 * self.a / self.force)


@dataclass(frozen=True)
class Scale:
    """Physical scale of a rig: ω_s (rad/s), X = F/k_s (m), f_s (Hz)."""

    omega_s: float
    x_scale: float
    f_s_hz: float


@dataclass(frozen=True)
class MHBSystem:
    """Eq. (A.1, A.2) with a force law; ``scale`` for physical output (a rig)."""

    mu: float
    zeta_s: float
    zeta: float
    law: CubicLaw | ExactLaw
    scale: Scale | None = None

    @property
    def params(self) -> Params:
        """The dimensionless parameters of the (equivalent) cubic model."""
        return Params(self.mu, math.sqrt(self.law.lin), self.law.cubic_gamma, self.zeta_s, self.zeta)

    def with_law(self, law) -> "MHBSystem":
        return dc_replace(self, law=law)

    def with_param(self, value: float) -> "MHBSystem":
        return dc_replace(self, law=self.law.with_param(value))


def system_from_params(p: Params, law: str = "cubic") -> MHBSystem:
    """Dimensionless input: the cubic law only (the exact law needs the rig's l, l0, k, n)."""
    if law != "cubic":
        raise InputError("--law", law, "the exact law needs a rig file (l, l0, k, n); "
                         "dimensionless input has the cubic law only")
    return MHBSystem(p.mu, p.zeta_s, p.zeta, CubicLaw(p.Omega0, p.gamma))


def system_from_rig(rig, law: str = "exact") -> MHBSystem:
    """A rig (:class:`design.rig.Rig`) with the cubic (4a) or the exact law (3), dimensionless.

    κ = 2nk/(μ k_s), λ = l/X, λ0 = l0/X with X = F/k_s (module docstring).
    """
    from .params import rig_params

    if law not in ("cubic", "exact"):
        raise InputError("--law", law, 'must be "cubic" or "exact"')
    rp = rig_params(rig)
    sc = Scale(rp.omega_s, rp.x_scale, rp.f_s_hz)
    if law == "cubic":
        lw = CubicLaw(rp.Omega0, rp.gamma)
    else:
        a = rig.attachment
        kappa = 2 * a.pairs * a.line_stiffness / (rp.mu * rig.shaker.stiffness)
        lw = ExactLaw(kappa, a.length / rp.x_scale, a.free_length / rp.x_scale, rig.shaker.force)
    return MHBSystem(rp.mu, rp.zeta_s, rp.zeta, lw, sc)


def system_from_rig_params(rp, law: str = "exact") -> MHBSystem:
    """:func:`system_from_rig` from a rig's :class:`~design.physics.params.RigParams`.

    RigParams carries k, l, l0, k1 and the scale, which is all the exact law needs:
    k1 = 2nk(1 - l0/l) and μk_s = k1/Ω0², so κ = 2nk/(μk_s) = Ω0²/(1 - l0/l), λ = l/X,
    λ0 = l0/X, and F = X k_s with k_s = k1/(μΩ0²).
    """
    if law not in ("cubic", "exact"):
        raise InputError("--law", law, 'must be "cubic" or "exact"')
    sc = Scale(rp.omega_s, rp.x_scale, rp.f_s_hz)
    if law == "cubic":
        lw = CubicLaw(rp.Omega0, rp.gamma)
    else:
        kappa = rp.Omega0**2 / (1 - rp.l0 / rp.l)
        force = rp.x_scale * rp.k1 / (rp.mu * rp.Omega0**2)
        lw = ExactLaw(kappa, rp.l / rp.x_scale, rp.l0 / rp.x_scale, force)
    return MHBSystem(rp.mu, rp.zeta_s, rp.zeta, lw, sc)


def _as_system(system, law=None) -> MHBSystem:
    if isinstance(system, MHBSystem):
        if law is None or law == system.law.name:
            return system
        if isinstance(law, (CubicLaw, ExactLaw)):
            return system.with_law(law)
        raise InputError("--law", law, f"the system already has the {system.law.name} law")
    if isinstance(system, Params):
        if isinstance(law, (CubicLaw, ExactLaw)):
            return MHBSystem(system.mu, system.zeta_s, system.zeta, law)
        return system_from_params(system, law or "cubic")
    if isinstance(system, RigParams):
        return system_from_rig_params(system, law or "exact")
    if hasattr(system, "shaker") and hasattr(system, "attachment"):
        return system_from_rig(system, law or "exact")
    raise InputError("system", type(system).__name__,
                     "must be Params, RigParams, a Rig or an MHBSystem")


# ----------------------------------------------------------------------------------------
# Harmonics and the trigonometric basis
# ----------------------------------------------------------------------------------------

def check_harmonics(harmonics):
    """'auto' or an odd positive integer; anything else is an :class:`InputError`."""
    if isinstance(harmonics, str) and harmonics == "auto":
        return "auto"
    ok = isinstance(harmonics, (int, np.integer)) and not isinstance(harmonics, bool)
    if isinstance(harmonics, str):
        try:
            v = int(harmonics)
            ok, harmonics = str(v) == harmonics.strip(), v
        except ValueError:
            ok = False
    if not ok or harmonics < 1 or harmonics % 2 == 0 or harmonics > H_MAX:
        raise InputError("--harmonics", harmonics, f"must be an odd integer from 1 to {H_MAX} "
                         "or auto")
    return int(harmonics)


# the highest harmonic a balance may be asked for: the converged Table 3 curves need H = 11,
# a rig near the lines' slack limit some tens; H = 10001 ran for minutes before giving up
H_MAX = 99


def harmonic_set(H: int) -> tuple[int, ...]:
    """The odd harmonics 1, 3, ..., H."""
    return tuple(range(1, int(H) + 1, 2))


class Basis:
    """Trigonometric basis of the harmonics ``ks`` sampled at N points of one period.

    Columns: (k, 0) cos kθ and (k, 1) sin kθ (only cos for k = 0). ``E`` (N, m) synthesis,
    ``P`` (m, N) the Galerkin projection (2/N Σ, 1/N for k = 0), ``D1`` (m, m) the derivative
    d/dθ on the coefficients, ``k2`` the squared harmonic numbers per column.
    """

    _cache: ClassVar[dict] = {}

    def __new__(cls, ks, N: int | None = None, alias: int = 4):
        ks = tuple(sorted(set(int(k) for k in ks)))
        if not ks or ks[0] < 0:
            raise InputError("harmonics", ks, "must be non-negative integers")
        kmax = ks[-1]
        if N is None:
            need = max(32, alias * kmax + 1)
            N = 1 << (need - 1).bit_length()
        key = (ks, N)
        if key in cls._cache:
            return cls._cache[key]
        self = super().__new__(cls)
        self.ks, self.N = ks, N
        cols = [(k, t) for k in ks for t in ((0,) if k == 0 else (0, 1))]
        self.cols = cols
        self.m = len(cols)
        th = 2 * np.pi * np.arange(N) / N
        self.theta = th
        E = np.empty((N, self.m))
        kk = np.array([k for k, _ in cols], dtype=float)
        for j, (k, t) in enumerate(cols):
            E[:, j] = np.cos(k * th) if t == 0 else np.sin(k * th)
        self.E = E
        w = np.where(kk == 0, 1.0 / N, 2.0 / N)
        self.P = (E * w[None, :]).T.copy()
        D1 = np.zeros((self.m, self.m))
        index = {c: j for j, c in enumerate(cols)}
        for k in ks:
            if k == 0:
                continue
            ia, ib = index[(k, 0)], index[(k, 1)]
            D1[ia, ib] = k  # (a cos + b sin)' = k b cos - k a sin
            D1[ib, ia] = -k
        self.D1 = D1
        self.k = kk
        self.k2 = kk * kk
        self.odd = all(k % 2 == 1 for k in ks)
        self.f = np.zeros(2 * self.m)
        self.f[index[(1, 0)]] = 1.0 if (1, 0) in index else 0.0
        cls._cache[key] = self
        return self

    @property
    def n(self) -> int:
        return 2 * self.m

    def index(self, k: int, t: int) -> int:
        return self.cols.index((k, t))

    def embed(self, x: np.ndarray, other: "Basis") -> np.ndarray:
        """Coefficients ``x`` on ``other`` carried to this basis (missing ones zero), (..., 2m)."""
        x = np.asarray(x, dtype=float)
        out = np.zeros(x.shape[:-1] + (self.n,))
        mine = {c: j for j, c in enumerate(self.cols)}
        for j, c in enumerate(other.cols):
            if c in mine:
                out[..., mine[c]] = x[..., j]
                out[..., self.m + mine[c]] = x[..., other.m + j]
        return out

    def complex_coefficients(self, x: np.ndarray, dof: int) -> np.ndarray:
        """(..., len(ks)) complex amplitudes X_k = a_k - i b_k of one DOF (0: y_s, 1: w)."""
        c = np.asarray(x)[..., dof * self.m:(dof + 1) * self.m]
        out = np.zeros(c.shape[:-1] + (len(self.ks),), dtype=complex)
        for j, (k, t) in enumerate(self.cols):
            i = self.ks.index(k)
            out[..., i] += c[..., j] if t == 0 else -1j * c[..., j]
        return out


# ----------------------------------------------------------------------------------------
# Residual and Jacobian (batched over orbits)
# ----------------------------------------------------------------------------------------

_OPS: dict = {}


def _ops(sys: MHBSystem, bs: Basis):
    """Constant matrices of the linear part, L(Ω) = Ω² L2 + Ω L1 + L0.

    L2 and L1 are cached per (μ, ζ_s, ζ, basis); L0 = diag(I, k_lin I) is assembled per call
    from two cached halves, because k_lin (Ω0², or the exact law's linear stiffness) changes
    with the parameter a continuation or a singular-point solve varies (the cache keyed on
    it missed about 3000 times in one `propose`, each miss three np.block calls)."""
    key = (sys.mu, sys.zeta_s, sys.zeta, bs.ks, bs.N)
    if key not in _OPS:
        m, mu = bs.m, sys.mu
        D1, D2, I, Z = bs.D1, -np.diag(bs.k2), np.eye(m), np.zeros((m, m))
        L2 = np.block([[(1 + mu) * D2, -mu * D2], [-D2, D2]])
        L1 = np.block([[2 * sys.zeta_s * D1, Z], [Z, 2 * sys.zeta * D1]])
        if len(_OPS) > 256:
            _OPS.clear()
        _OPS[key] = (L2, L1, np.block([[I, Z], [Z, Z]]), np.block([[Z, Z], [Z, I]]))
    L2, L1, L0s, L0w = _OPS[key]
    return L2, L1, L0s + sys.law.lin * L0w


def _linear(sys: MHBSystem, bs: Basis, Om: np.ndarray, order: int = 0) -> np.ndarray:
    """(B, n, n) linear part L(Ω) of R, or its Ω-derivative of ``order`` 1 or 2."""
    L2, L1, L0 = _ops(sys, bs)
    Om = np.asarray(Om, dtype=float)[:, None, None]
    if order == 0:
        return Om * Om * L2 + Om * L1 + L0
    if order == 1:
        return 2 * Om * L2 + L1
    return np.broadcast_to(2 * L2, (Om.shape[0],) + L2.shape).copy()


def residual(x, Om, sys: MHBSystem, bs: Basis) -> np.ndarray:
    """R(x, Ω) (B, n) of the balance: L(Ω)x + (0, P g_nl(E w)) - f."""
    x = np.atleast_2d(x)
    Om = np.atleast_1d(np.asarray(Om, dtype=float))
    L2, L1, L0 = _ops(sys, bs)
    O = Om[:, None]
    R = (O * O) * (x @ L2.T) + O * (x @ L1.T) + x @ L0.T
    R[:, bs.m:] += sys.law.g(x[:, bs.m:] @ bs.E.T) @ bs.P.T
    R -= bs.f[None, :]
    return R


def jacobian(x, Om, sys: MHBSystem, bs: Basis):
    """(R, R_x (B, n, n), R_Ω (B, n)) analytically: R_x = L(Ω) + P diag(g_nl'(w_j)) E."""
    x = np.atleast_2d(x)
    Om = np.atleast_1d(np.asarray(Om, dtype=float))
    m = bs.m
    L2, L1, L0 = _ops(sys, bs)
    wt = x[:, m:] @ bs.E.T
    O = Om[:, None]
    xL2, xL1 = x @ L2.T, x @ L1.T
    R = (O * O) * xL2 + O * xL1 + x @ L0.T
    g, dg = sys.law.g_dg(wt)
    R[:, m:] += g @ bs.P.T
    R -= bs.f[None, :]
    Oc = Om[:, None, None]
    J = (Oc * Oc) * L2 + Oc * L1 + L0
    J[:, m:, m:] += (bs.P[None, :, :] * dg[:, None, :]) @ bs.E
    RO = 2 * O * xL2 + xL1
    return R, J, RO


# ----------------------------------------------------------------------------------------
# Newton solvers (batched)
# ----------------------------------------------------------------------------------------

def _wnorm(d, wts):
    return np.sqrt(np.sum(d * d * wts, axis=-1))


def _newton(u, c, c0, sys, bs, wts, *, iters=12, tol=1e-11, limit=None):
    """Newton on R(x, Ω) = 0 with one linear constraint c·u = c0 per orbit (batched).

    u (B, n+1) = (x, Ω); c (B, n+1). Returns (u, converged). ``limit``: largest accepted
    step in the weighted norm (a step beyond it marks the orbit as failed).
    """
    u = np.array(u, dtype=float, ndmin=2)
    c = np.broadcast_to(np.asarray(c, dtype=float), u.shape)
    c0 = np.broadcast_to(np.asarray(c0, dtype=float), u.shape[:1])
    B, n1 = u.shape
    ok = np.zeros(B, bool)
    bad = np.zeros(B, bool)
    act = np.arange(B)
    with np.errstate(all="ignore"):
        for _ in range(iters):
            ua = u[act]
            R, J, RO = jacobian(ua[:, :-1], ua[:, -1], sys, bs)
            A = np.empty((act.size, n1, n1))
            A[:, :-1, :-1] = J
            A[:, :-1, -1] = RO
            A[:, -1, :] = c[act]
            rhs = np.concatenate([R, (np.einsum("bi,bi->b", c[act], ua) - c0[act])[:, None]], axis=1)
            fin = np.all(np.isfinite(A), axis=(1, 2)) & np.all(np.isfinite(rhs), axis=1)
            A[~fin] = np.eye(n1)
            rhs[~fin] = 0
            try:
                du = -np.linalg.solve(A, rhs[:, :, None])[:, :, 0]
            except np.linalg.LinAlgError:
                du = -np.stack([np.linalg.lstsq(a, r, rcond=None)[0] for a, r in zip(A, rhs)])
            step = _wnorm(du, wts)
            fail = ~fin | ~np.isfinite(step) | ((step > limit) if limit is not None else False)
            u[act] = np.where(fail[:, None], u[act], ua + du)
            done = step < tol
            bad[act[fail]] = True
            ok[act[done & ~fail]] = True
            act = act[~done & ~fail]
            if act.size == 0:
                break
    return u, ok & ~bad


def _tangent(u, d, sys, bs, wts):
    """Unit (weighted) tangents of the solution curve at u (B, n+1), oriented along the
    directions d (B, n+1): the solution of [R_x R_Ω; (W d)ᵀ] t = e_{n+1}, normalised."""
    u = np.atleast_2d(u)
    _, J, RO = jacobian(u[:, :-1], u[:, -1], sys, bs)
    B, n1 = u.shape
    A = np.empty((B, n1, n1))
    A[:, :-1, :-1] = J
    A[:, :-1, -1] = RO
    A[:, -1, :] = d * wts
    e = np.zeros((B, n1, 1))
    e[:, -1, 0] = 1.0
    t = np.linalg.solve(A, e)[:, :, 0]
    return t / _wnorm(t, wts)[:, None]


@dataclass
class Orbit:
    """One balanced periodic orbit: coefficients on ``basis`` at Ω."""

    Omega: float
    x: np.ndarray
    basis: Basis
    converged: bool
    residual: float

    def coefficients(self, dof: str) -> np.ndarray:
        """Complex amplitudes per harmonic of "y_s", "w" or "y" (= y_s - w)."""
        ys = self.basis.complex_coefficients(self.x, 0)
        w = self.basis.complex_coefficients(self.x, 1)
        return {"y_s": ys, "w": w, "y": ys - w}[dof]


def balance(system, Omega: float, harmonics, x0=None, *, law=None, iters: int = 30) -> Orbit:
    """Balance at one Ω by Newton from ``x0`` (default: the first-harmonic solution nearest
    the linear one, i.e. the smallest root). ``harmonics``: an odd H or any list of k ≥ 0."""
    sys = _as_system(system, law)
    ks = harmonic_set(check_harmonics(harmonics)) if not isinstance(harmonics, (list, tuple)) \
        else tuple(harmonics)
    bs = Basis(ks, alias=sys.law.alias)
    if x0 is None:
        from .hb import positive_roots

        r = positive_roots([Omega], sys.params)[0]
        r = r[np.isfinite(r)][0]
        x0 = _x_from_hb(np.array([Omega]), np.array([r]), sys.params, bs)[0]
    x0 = np.asarray(x0, dtype=float)
    if x0.size != bs.n:
        raise InputError("x0", x0.size, f"must have {bs.n} coefficients for harmonics {ks}")
    u = np.concatenate([x0, [Omega]])
    c = np.zeros(bs.n + 1)
    c[-1] = 1.0
    wts = np.ones(bs.n + 1)
    u, ok = _newton(u[None], c[None], [Omega], sys, bs, wts, iters=iters, tol=1e-13)
    res = float(np.abs(residual(u[:, :-1], u[:, -1], sys, bs)).max())
    return Orbit(float(Omega), u[0, :-1], bs, bool(ok[0]), res)


def _x_from_hb(Om, r, p: Params, bs: Basis) -> np.ndarray:
    """Coefficients of single-harmonic solutions (Ω, r) on basis ``bs`` (others zero)."""
    Ys, W, _ = complex_amplitudes(Om, r, p)
    x = np.zeros((np.size(Om), bs.n))
    ia, ib = bs.index(1, 0), bs.index(1, 1)
    x[:, ia], x[:, ib] = Ys.real, -Ys.imag
    x[:, bs.m + ia], x[:, bs.m + ib] = W.real, -W.imag
    return x


# ----------------------------------------------------------------------------------------
# Monodromy of the balanced orbit
# ----------------------------------------------------------------------------------------

def _fold_product(S: np.ndarray) -> np.ndarray:
    """S[..., 0] applied first: the ordered product S_{n-1} ... S_1 S_0 (n a power of two)."""
    while S.shape[1] > 1:
        S = S[:, 1::2] @ S[:, 0::2]
    return S[:, 0]


# step matrices held at once by _rk4_propagator (orbits x steps): 2^13 keep each of its
# (…, 4, 4) arrays at 1 MB, in cache (one array of 938 orbits x 8193 stages was 1 GB). The
# Fig. 3(a) FRC's 938 orbits, measured: default monodromy 0.44 -> 0.17 s, 4096 steps 15 ->
# 2.8 s (2^12: 0.18 / 3.2 s, 2^14: 0.23 / 2.4 s, 2^16: 0.41 / 4.2 s)
_PROPAGATOR_BLOCK = 1 << 13


def _rk4_propagator(x, Om, sys: MHBSystem, bs: Basis, steps: int) -> np.ndarray:
    """Φ over half a period (odd harmonics) or a period: the product of RK4 step matrices
    (in blocks of orbits, :data:`_PROPAGATOR_BLOCK` step matrices at a time)."""
    per = max(1, _PROPAGATOR_BLOCK // steps)
    if x.shape[0] > per:
        return np.concatenate([_rk4_propagator(x[i:i + per], Om[i:i + per], sys, bs, steps)
                               for i in range(0, x.shape[0], per)])
    B, m, mu = x.shape[0], bs.m, sys.mu
    span = np.pi if bs.odd else 2 * np.pi
    h = span / steps
    th = np.arange(2 * steps + 1) * (h / 2)
    Ef = np.empty((th.size, m))
    for j, (k, t) in enumerate(bs.cols):
        Ef[:, j] = np.cos(k * th) if t == 0 else np.sin(k * th)
    kw = sys.law.lin + sys.law.dg(x[:, m:] @ Ef.T)  # (B, 2 steps + 1)
    # A(θ) = (1/Ω) A_τ; only the entries (2, 1), (3, 1) depend on θ
    A0 = np.zeros((4, 4))
    A0[0, 2] = A0[1, 3] = 1.0
    A0[2, 0] = A0[3, 0] = -1.0
    A0[2, 2] = A0[3, 2] = -2 * sys.zeta_s
    A0[2, 3] = -2 * mu * sys.zeta
    A0[3, 3] = -2 * (1 + mu) * sys.zeta
    A = np.broadcast_to(A0, (B, th.size, 4, 4)).copy()
    A[:, :, 2, 1] = -mu * kw
    A[:, :, 3, 1] = -(1 + mu) * kw
    A /= Om[:, None, None, None]
    # each step's transition matrix: the RK4 step of Ṡ = A(θ) S from S = I (all steps at once)
    A1, A2, A4 = A[:, 0:-1:2], A[:, 1::2], A[:, 2::2]
    I = np.broadcast_to(np.eye(4), A1.shape)
    # the first stage is A1 @ I = A1 exactly (finite entries): not multiplied out
    S = rk4_step(lambda X, Ai: Ai if X is I else Ai @ X, I, h, A1, A2, A4)
    return _fold_product(S)


def _stiffness(x, Om, sys: MHBSystem, bs: Basis) -> np.ndarray:
    """λ/Ω: a bound of the fastest rate of the variational equation in θ-time, per orbit."""
    th = np.linspace(0, 2 * np.pi, 4 * bs.k.max().astype(int) + 9)
    Ef = np.stack([np.cos(k * th) if t == 0 else np.sin(k * th) for k, t in bs.cols], axis=1)
    kw = sys.law.lin + sys.law.dg(x[:, bs.m:] @ Ef.T)
    return np.sqrt((1 + sys.mu) * np.abs(kw).max(axis=1) + 1.0) / Om


def monodromy(x, Om, sys: MHBSystem, bs: Basis, steps: int | None = None, q: float = 0.1):
    """(Φ(T) (B, 4, 4), multipliers (B, 4), half-period eigenvalues or None).

    State z = (y_s, w, y_s', w') (τ-derivatives); z' = A(τ)z with
    A = [[0, I], [-M⁻¹K(τ), -M⁻¹C]], M⁻¹ = [[1, μ], [1, 1+μ]], K = diag(1, Ω0² + g_nl'(w(τ))).
    Integrated in θ = Ωτ over half a period (odd harmonics: A has period T/2, Φ(T) = Φ(T/2)²)
    or a period (any even harmonic). Default: per orbit N steps, the power of two with
    (λ/Ω)(π/N) ≤ ``q`` (λ a bound of the fastest rate), RK4 with N and 2N steps combined by
    Richardson extrapolation, Φ = Φ_2N + (Φ_2N - Φ_N)/15 (relative error ≲ 1e-8 at q = 0.1,
    checked against 4096 steps). ``steps``: plain RK4 with that many steps for every orbit.
    The returned ``half`` holds the eigenvalues of the half-period map -Φ(T/2).
    """
    x = np.atleast_2d(x)
    Om = np.atleast_1d(np.asarray(Om, dtype=float))
    if steps is not None:
        Phi = _rk4_propagator(x, Om, sys, bs, 1 << (int(steps) - 1).bit_length())
    else:
        need = np.pi * _stiffness(x, Om, sys, bs) / q
        N = np.maximum(32, 2 ** np.ceil(np.log2(np.maximum(need, 1)))).astype(int)
        Phi = np.empty((x.shape[0], 4, 4))
        for n in np.unique(N):
            sel = N == n
            P1 = _rk4_propagator(x[sel], Om[sel], sys, bs, int(n))
            P2 = _rk4_propagator(x[sel], Om[sel], sys, bs, int(2 * n))
            Phi[sel] = P2 + (P2 - P1) / 15
    half = None
    if bs.odd:
        half = np.linalg.eigvals(-Phi)
        mult = half**2
        Phi = Phi @ Phi
    else:
        mult = np.linalg.eigvals(Phi)
    return Phi, mult, half


def floquet_labels(mult: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """"stable" / "quasi_periodic" / "unstable" per orbit (as :func:`floquet.floquet_label`)."""
    mod = np.abs(mult)
    big = mod > 1 + tol
    cplx = np.abs(mult.imag) > 1e-9 * mod
    out = np.full(mult.shape[0], "stable", dtype=object)
    out[big.any(axis=1)] = "unstable"
    out[(big & cplx).any(axis=1)] = "quasi_periodic"
    return out


def _crossings(mult: np.ndarray, half: np.ndarray | None):
    """Test functions of the Neimark–Sacker and symmetry-breaking points.

    Returns (n_ns, v_ns, n_sb, v_sb), each count as (outside, total): the numbers of complex
    multipliers outside the unit circle and in all, and among the complex ones |ρ| - 1 of the
    one nearest the circle (NaN if none); the same for the real negative eigenvalues of the
    half-period map -Φ(T/2). A crossing between two orbits is a change of the outside count
    (by 2, a pair; by 1) with the total unchanged (the same pair, still complex: a pair that
    meets on the real axis outside the circle changes both) and a sign change of the value.
    """
    def nearest(vals, sel):
        d = np.where(sel, vals, np.inf)
        k = np.argmin(np.abs(d), axis=1)
        v = np.take_along_axis(d, k[:, None], axis=1)[:, 0]
        return np.where(np.isfinite(v), v, np.nan)

    mod = np.abs(mult)
    cplx = np.abs(mult.imag) > 1e-7 * mod
    n_ns = np.stack([np.sum(cplx & (mod > 1), axis=1), np.sum(cplx, axis=1)], axis=1)
    v_ns = nearest(mod - 1, cplx)
    if half is None:
        z = np.zeros((mult.shape[0], 2), int)
        return n_ns, v_ns, z, np.full(mult.shape[0], np.nan)
    hm = np.abs(half)
    rn = (np.abs(half.imag) <= 1e-7 * hm) & (half.real < 0)
    n_sb = np.stack([np.sum(rn & (hm > 1), axis=1), np.sum(rn, axis=1)], axis=1)
    return n_ns, v_ns, n_sb, nearest(hm - 1, rn)


# ----------------------------------------------------------------------------------------
# Output
# ----------------------------------------------------------------------------------------

@dataclass
class MHBBranch(Branch):
    """A branch of the balance: :class:`hb.Branch` (Ω, r = |W1|², kind, closed, labels) plus
    the coefficients ``x`` (M, n) on ``harmonics``, the multipliers and the amplitudes."""

    x: np.ndarray | None = None
    harmonics: tuple[int, ...] = ()
    multipliers: np.ndarray | None = None  # (M, 4) complex
    harmonic_amplitudes: dict = field(default_factory=dict)  # "w", "y_s", "y": (M, len(harmonics))
    acc: np.ndarray | None = None  # first-harmonic acceleration amplitude of m, m/s² (rig scale)
    acc_harmonics: np.ndarray | None = None  # (M, len(harmonics)) per harmonic, m/s²
    end: tuple[str, str] = ("", "")  # how the trace ended at either end: "edge", "closed", ...

    def to_json(self) -> dict:
        d = {"kind": self.kind, "closed": self.closed, "Omega": self.Omega, "W": self.W,
             "r": self.r, "stability": self.stability, "harmonics": list(self.harmonics),
             "harmonic_amplitudes": {k: v for k, v in self.harmonic_amplitudes.items()}}
        if self.acc is not None:
            d["acc"] = self.acc
        return d


@dataclass
class MHBFRC(FRC):
    """:class:`hb.FRC` of the balance, with ``harmonics`` (H), ``law`` and the convergence
    measure (largest relative change from H - 2 on the curve), ``system`` and ``notes``
    (e.g. a single-harmonic branch with no counterpart at H). ``params`` are the parameters
    of the equivalent cubic model (for the exact law: Ω0² = κ(1 - λ0/λ), γ = κλ0/(2λ³)).
    ``timings``: seconds spent in the single-harmonic FRC, the trace and the stability."""

    harmonics: int = 1
    law: str = "cubic"
    convergence: float = float("nan")
    system: MHBSystem | None = None
    notes: list[str] = field(default_factory=list)
    timings: dict = field(default_factory=dict)


def _fill_branch(b: MHBBranch, sys: MHBSystem, bs: Basis) -> None:
    """Derived arrays of a branch from its coefficients (amplitudes, r, acceleration)."""
    ys = bs.complex_coefficients(b.x, 0)
    w = bs.complex_coefficients(b.x, 1)
    y = ys - w
    b.harmonics = bs.ks
    b.harmonic_amplitudes = {"w": np.abs(w), "y_s": np.abs(ys), "y": np.abs(y)}
    i1 = bs.ks.index(1)
    b.r = np.abs(w[:, i1]) ** 2
    if sys.scale is not None:
        k = np.array(bs.ks, float)[None, :]
        om = b.Omega[:, None] * sys.scale.omega_s
        b.acc_harmonics = (k * om) ** 2 * np.abs(y) * sys.scale.x_scale
        b.acc = b.acc_harmonics[:, i1]


# ----------------------------------------------------------------------------------------
# Pseudo-arclength continuation
# ----------------------------------------------------------------------------------------

@dataclass
class _Ctx:
    sys: MHBSystem
    bs: Basis
    wts: np.ndarray  # weights of the norm on u = (x, Ω)
    lo: float
    hi: float
    ds_max: float = 0.01
    ds_min: float = 1e-7
    cos_max: float = 0.985  # largest turn of the tangent per step (~10°)
    max_steps: int = 20000
    tol: float = 1e-11


def _step(ctx: _Ctx, u, t, ds):
    """One predictor-corrector step (Keller). Returns (u_new, t_new, iterations) or None."""
    pred = u + ds * t
    c = t * ctx.wts
    un, ok = _newton(pred[None], c[None], [c @ pred], ctx.sys, ctx.bs, ctx.wts, iters=8,
                     tol=ctx.tol, limit=ds)
    if not ok[0] or abs(_wnorm(un[0] - pred, ctx.wts)) > 0.5 * ds:
        return None
    tn = _tangent(un, t[None], ctx.sys, ctx.bs, ctx.wts)[0]
    return un[0], tn


def _on_edge(ctx: _Ctx, ua, ub, edge):
    """The point of the curve between ua and ub at Ω = edge (Newton at fixed Ω)."""
    s = (edge - ua[-1]) / (ub[-1] - ua[-1])
    guess = ua + s * (ub - ua)
    guess[-1] = edge
    c = np.zeros(ua.size)
    c[-1] = 1.0
    u, ok = _newton(guess[None], c[None], [edge], ctx.sys, ctx.bs, ctx.wts, iters=12, tol=ctx.tol)
    return u[0] if ok[0] else None


def _trace(ctx: _Ctx, u0, t0, ds0):
    """Continue from u0 along t0 until the window's edge or back to u0.

    Returns (points (M, n+1), tangents (M, n+1), end) with end "edge", "closed",
    "stuck" (the step fell below ds_min) or "max_steps".
    """
    U, T = [u0], [t0]
    u, t, ds = u0, t0, ds0
    arc = 0.0
    for _ in range(ctx.max_steps):
        res = _step(ctx, u, t, ds)
        if res is None or float(t @ (res[1] * ctx.wts)) < ctx.cos_max:
            ds *= 0.5
            if ds < ctx.ds_min:
                return np.array(U), np.array(T), "stuck"
            continue
        un, tn = res
        # back to the start: the chord passes by u0 (a closed curve)
        if len(U) > 4 and arc > 3 * ds:
            d = un - u
            s = float(((u0 - u) * ctx.wts) @ d / max((d * ctx.wts) @ d, 1e-300))
            if 0.0 <= s <= 1.0 and _wnorm(u + s * d - u0, ctx.wts) < 0.25 * _wnorm(d, ctx.wts) \
                    and float(t0 @ (tn * ctx.wts)) > 0.5:
                return np.array(U), np.array(T), "closed"
        Om = un[-1]
        if Om < ctx.lo or Om > ctx.hi:
            ue = _on_edge(ctx, u, un, ctx.lo if Om < ctx.lo else ctx.hi)
            if ue is not None:
                U.append(ue)
                T.append(_tangent(ue[None], t[None], ctx.sys, ctx.bs, ctx.wts)[0])
            return np.array(U), np.array(T), "edge"
        arc += _wnorm(un - u, ctx.wts)
        U.append(un)
        T.append(tn)
        u, t = un, tn
        ds = min(ds * 1.6, ctx.ds_max)
    return np.array(U), np.array(T), "max_steps"


def _trace_both(ctx: _Ctx, u0, t0):
    """A whole curve through u0: forward; if it does not close, backward too, joined."""
    ds0 = 0.1 * ctx.ds_max
    Uf, Tf, ef = _trace(ctx, u0, t0, ds0)
    if ef == "closed":
        return Uf, Tf, ("closed", "closed")
    Ub, Tb, eb = _trace(ctx, u0, -t0, ds0)
    U = np.concatenate([Ub[::-1], Uf[1:]])
    T = np.concatenate([-Tb[::-1], Tf[1:]])
    return U, T, (eb, ef)


def _on_curve(ctx: _Ctx, u, curves, tol=1e-6) -> bool:
    """Is u on one of the traced curves? Nearest chord, then corrected onto the curve there."""
    for U, *_ in curves:
        a, b = U[:-1], U[1:]
        d = b - a
        dd = np.maximum(np.sum(d * d * ctx.wts, axis=1), 1e-300)
        s = np.clip(np.sum((u - a) * d * ctx.wts, axis=1) / dd, 0, 1)
        p = a + s[:, None] * d
        dist = _wnorm(p - u, ctx.wts)
        k = int(np.argmin(dist))
        if dist[k] > 0.05:
            continue
        c = d[k] * ctx.wts
        pc, ok = _newton(u[None], c[None], [c @ u], ctx.sys, ctx.bs, ctx.wts, iters=10,
                         tol=ctx.tol, limit=0.2)
        if ok[0] and _wnorm(pc[0] - u, ctx.wts) < tol:
            return True
        if dist[k] < 1e-8:
            return True
    return False


# ----------------------------------------------------------------------------------------
# Seeds from the single-harmonic FRC, carried through H = 3, 5, ...
# ----------------------------------------------------------------------------------------

@dataclass
class _Seeds:
    u: np.ndarray  # (S, n+1) on the current basis
    c: np.ndarray  # (S, n+1) hyperplane normals (weighted single-harmonic tangents)
    branch: np.ndarray  # (S,) index of the single-harmonic branch
    kind: list[str]
    ok: np.ndarray  # (S,) converged so far
    bs: Basis


def _weights(sys: MHBSystem, branches, lo, hi, bs: Basis) -> np.ndarray:
    """Norm weights: y_s and w coefficients by their largest first-harmonic amplitude in the
    window (single-harmonic FRC), Ω by the window's width."""
    p = sys.params
    ay, aw = 1e-12, 1e-12
    for b in branches:
        Ys, W, _ = complex_amplitudes(b.Omega, b.r, p)
        ay, aw = max(ay, np.abs(Ys).max()), max(aw, np.abs(W).max())
    return np.concatenate([np.full(bs.m, 1 / ay**2), np.full(bs.m, 1 / aw**2), [1 / (hi - lo) ** 2]])


def _seeds_from_hb(sys: MHBSystem, branches, per_branch: int) -> _Seeds:
    """Seeds on every single-harmonic branch, spread along its arc, away from its ends.

    Each carries the chord of its two neighbours as the hyperplane normal (the
    single-harmonic tangent), so that it can be corrected at higher H also at a fold.
    """
    p = sys.params
    bs1 = Basis((1,), alias=sys.law.alias)
    us, cs, bi_, kinds = [], [], [], []
    for bi, b in enumerate(branches):
        M = b.Omega.size
        if M < 3:
            continue
        x = _x_from_hb(b.Omega, b.r, p, bs1)
        U = np.concatenate([x, b.Omega[:, None]], axis=1)
        seg = np.sqrt(np.sum(np.diff(np.log(np.abs(U) + 1e-300), axis=0) ** 2, axis=1))
        arc = np.concatenate([[0], np.cumsum(seg)])
        targets = arc[-1] * (np.arange(per_branch) + 0.5) / per_branch
        idx = np.unique(np.clip(np.searchsorted(arc, targets), 1, M - 2))
        # the seed nearest the middle of the arc first: it starts the trace of the branch
        idx = idx[np.argsort(np.abs(arc[idx] - 0.5 * arc[-1]))]
        for k in idx:
            us.append(U[k])
            cs.append(U[k + 1] - U[k - 1])
            bi_.append(bi)
            kinds.append(b.kind)
    u = np.array(us).reshape(-1, bs1.n + 1)
    return _Seeds(u=u, c=np.array(cs).reshape(u.shape), branch=np.array(bi_, int), kind=kinds,
                  ok=np.ones(len(us), bool), bs=bs1)


def _embed_u(u, bs_to: Basis, bs_from: Basis):
    return np.concatenate([bs_to.embed(u[..., :-1], bs_from), u[..., -1:]], axis=-1)


def _carry(seeds: _Seeds, sys: MHBSystem, bs: Basis, wts) -> tuple[_Seeds, np.ndarray]:
    """Seeds carried to basis ``bs`` on their hyperplanes; returns (seeds, relative change)."""
    u0 = _embed_u(seeds.u, bs, seeds.bs)
    c = _embed_u(seeds.c, bs, seeds.bs) * wts[None, :]
    u, ok = _newton(u0, c, np.einsum("bi,bi->b", c, u0), sys, bs, wts, iters=15, tol=1e-11,
                    limit=0.5)
    change = _rel_change(u[:, :-1], u0[:, :-1], bs)
    return _Seeds(u, _embed_u(seeds.c, bs, seeds.bs), seeds.branch, seeds.kind, seeds.ok & ok, bs), change


def _rel_change(x, x_ref, bs: Basis) -> np.ndarray:
    """Per orbit: max over y_s, w, y of |Δcoefficients| / |coefficients| (Euclidean)."""
    m = bs.m
    out = np.zeros(x.shape[0])
    d = x - x_ref
    for a, b in ((x[:, :m], d[:, :m]), (x[:, m:], d[:, m:]), (x[:, :m] - x[:, m:], d[:, :m] - d[:, m:])):
        out = np.maximum(out, np.sqrt(np.sum(b * b, axis=1)) / np.maximum(np.sqrt(np.sum(a * a, axis=1)), 1e-300))
    return out


def _carry_to(seeds: _Seeds, sys, H_from: int, H_to: int, wts_of, *, auto: bool, tol: float):
    """Carry seeds through H_from + 2, ..., H_to (auto: stop once the change is below tol).

    Returns (seeds, H reached, last relative change on the converged seeds).
    """
    H, change = H_from, float("nan")
    while H < H_to:
        H += 2
        bs = Basis(harmonic_set(H), alias=sys.law.alias)
        seeds, ch = _carry(seeds, sys, bs, wts_of(bs))
        change = float(np.max(ch[seeds.ok])) if seeds.ok.any() else float("inf")
        if auto and change < tol:
            break
    return seeds, H, change


def _grid(Omega, grid_points: int) -> np.ndarray:
    arr = np.asarray(Omega, dtype=float)
    if arr.ndim == 1 and arr.size == 2 and isinstance(Omega, tuple):
        lo, hi = float(arr[0]), float(arr[1])
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise InputError("frequency range", (lo, hi), "must be positive and ascending (fmin < fmax)")
        return np.linspace(lo, hi, grid_points)
    if arr.ndim != 1 or arr.size < 2 or not np.all(np.isfinite(arr)):
        raise InputError("Omega", "grid", "must be a finite 1-D grid of at least 2 frequencies")
    if not (arr[0] > 0 and np.all(np.diff(arr) > 0)):
        raise InputError("frequency range", (float(arr[0]), float(arr[-1])),
                         "must be positive and ascending (fmin < fmax)")
    return arr


def mhb_frc(system, Omega, harmonics="auto", *, law=None, stability: bool = True,
            tol: float = 1e-5, max_harmonics: int = 41, seeds_per_branch: int = 8,
            extra_seeds=None, ds_max: float = 0.01, steps: int | None = None,
            grid_points: int = 600) -> MHBFRC:
    """The frequency response curve of the multi-harmonic balance, with stability.

    Parameters
    ----------
    system : Params | Rig | MHBSystem
        Dimensionless parameters (cubic law), a rig (``law`` "exact" by default, or
        "cubic") or a system built by :func:`system_from_rig` / :func:`system_from_params`.
    Omega : (lo, hi) tuple or ascending grid
        The window in Ω = ω/ω_s (-). A grid is used for the single-harmonic FRC the
        continuation starts from; a tuple gets ``grid_points`` points.
    harmonics : "auto" or odd int
        H (harmonics 1, 3, ..., H), or raised until the change is below ``tol``.
    extra_seeds : list of (Orbit, direction or None), optional
        Further starting orbits (e.g. near an isola's birth point, where the
        single-harmonic FRC has no curve); each is corrected at H and traced if new.

    Returns
    -------
    MHBFRC
        Branches along the arc (``Omega``, ``r`` = |W1|², ``harmonic_amplitudes``,
        ``stability``, ``multipliers``, ``acc`` for a rig), ``special_points`` (method
        "mhb"), ``harmonics``, ``law``, ``convergence`` (largest relative change of the
        coefficients from H - 2 on the curve).
    """
    import time

    t_start = time.perf_counter()
    sys = _as_system(system, law)
    H = check_harmonics(harmonics)
    auto = H == "auto"
    grid = _grid(Omega, grid_points)
    lo, hi = float(grid[0]), float(grid[-1])
    branches1 = frc_branches(grid, sys.params)
    t_hb = time.perf_counter()
    wts_of = lambda bs: _weights(sys, branches1, lo, hi, bs)  # noqa: E731
    seeds = _seeds_from_hb(sys, branches1, seeds_per_branch)
    notes: list[str] = []
    Hmax = max_harmonics if auto else H
    seeds, Hc, change = _carry_to(seeds, sys, 1, Hmax, wts_of, auto=auto, tol=tol)
    if auto and not change < tol:
        raise BalanceNotConverged("--harmonics", "auto", f"the balance did not converge to "
                                  f"{tol:g} by H = {Hc} (change {change:.2g})")
    bs = Basis(harmonic_set(Hc), alias=sys.law.alias)
    ctx = _Ctx(sys, bs, wts_of(bs), lo, hi, ds_max=ds_max)
    curves = _trace_all(ctx, seeds, extra_seeds, branches1, notes)
    conv = _curve_convergence(ctx, curves, Hc)
    # auto: the traced curve is carried to H + 2 (each point on the hyperplane normal to
    # its tangent, all at once) until no point changes by tol; no second trace
    lost = 0  # H raises in a row that lost orbits of the traced curve
    while auto and not conv < tol:
        if Hc + 2 > max_harmonics:
            raise BalanceNotConverged("--harmonics", "auto", f"the balance did not converge to "
                                      f"{tol:g} by H = {Hc} on the traced curve (change {conv:.2g})")
        Hc += 2
        ctx, curves, conv = _carry_curves(ctx, curves, Basis(harmonic_set(Hc), alias=sys.law.alias),
                                          wts_of)
        lost = lost + 1 if not math.isfinite(conv) else 0
        if lost >= 2:  # orbits lost at two H in turn: each later H starts from their wreck
            p = sys.params
            raise BalanceNotConverged("--harmonics", "auto", f"the balance lost orbits of the "
                                      f"traced curve at H = {Hc - 2} and {Hc}: the response is too strongly "
                                      f"nonlinear there to converge in harmonics (damping ratios "
                                      f"zeta_s = {p.zeta_s:.2g}, zeta = {p.zeta:.2g})")
    t_trace = time.perf_counter()
    out = MHBFRC(params=sys.params, branches=[], Omega_range=(lo, hi), floquet=stability,
                 harmonics=Hc, law=sys.law.name, convergence=conv, system=sys, notes=notes)
    tangents = []
    for U, T, ends, kind in curves:
        closed = ends == ("closed", "closed")
        if closed:  # repeat the start: the polyline closes
            U, T = np.concatenate([U, U[:1]]), np.concatenate([T, T[:1]])
        b = MHBBranch(kind="detached" if closed else kind, Omega=U[:, -1].copy(), r=np.zeros(len(U)),
                      closed=closed, x=U[:, :-1].copy(), end=ends)
        out.branches.append(b)
        tangents.append(T)
    order = sorted(range(len(out.branches)), key=lambda i: (out.branches[i].kind != "main",
                                                             out.branches[i].Omega.min()))
    out.branches = [out.branches[i] for i in order]
    tangents = [tangents[i] for i in order]
    if stability:
        _stability(out, ctx, tangents, steps)
    for b in out.branches:
        _fill_branch(b, sys, ctx.bs)
    t_end = time.perf_counter()
    out.timings = {"hb": t_hb - t_start, "trace": t_trace - t_hb, "stability": t_end - t_trace,
                   "total": t_end - t_start}
    return out


def _trace_all(ctx: _Ctx, seeds: _Seeds, extra_seeds, branches1, notes) -> list:
    """Trace a curve from every seed not on a curve already traced."""
    bs, wts = ctx.bs, ctx.wts
    U0 = [u for u in seeds.u]
    C0 = [c for c in seeds.c]
    OK = list(seeds.ok)
    KIND = list(seeds.kind)
    BR = list(seeds.branch)
    for orb, direction in (extra_seeds or []):
        u = np.concatenate([bs.embed(orb.x, orb.basis), [orb.Omega]])
        d = np.zeros(bs.n + 1) if direction is None else \
            np.concatenate([bs.embed(direction[:-1], orb.basis), direction[-1:]])
        if direction is None:
            d[-1] = 1.0
        c = d * wts
        uc, ok = _newton(u[None], c[None], [c @ u], ctx.sys, bs, wts, iters=20, tol=ctx.tol, limit=0.5)
        U0.append(uc[0])
        C0.append(d)
        OK.append(bool(ok[0]))
        KIND.append("detached")
        BR.append(-1)
    curves: list = []
    traced_branch = set()
    for u, c, ok, kind, br in zip(U0, C0, OK, KIND, BR):
        if not ok or not (ctx.lo <= u[-1] <= ctx.hi):
            continue
        if _on_curve(ctx, u, curves):
            traced_branch.add(br)
            continue
        t = _tangent(u[None], c[None], ctx.sys, bs, wts)[0]
        U, T, ends = _trace_both(ctx, u, t)
        curves.append((U, T, ends, kind))
        traced_branch.add(br)
        for e in ends:
            if e in ("stuck", "max_steps"):
                notes.append(f"a curve traced from Ω = {u[-1]:.6g} ended ({e}) inside the window")
    for bi, b in enumerate(branches1):
        if b.Omega.size >= 3 and bi not in traced_branch:
            notes.append(f"single-harmonic branch {bi} ({b.kind}, Ω {b.Omega.min():.4g}–"
                         f"{b.Omega.max():.4g}) could not be carried to H = {bs.ks[-1]}")
    return curves


def _carry_curves(ctx: _Ctx, curves, bs_new: Basis, wts_of):
    """The traced curves carried to ``bs_new`` point by point; (ctx, curves, change)."""
    wts = wts_of(bs_new)
    sizes = [len(c[0]) for c in curves]
    U = _embed_u(np.concatenate([c[0] for c in curves]), bs_new, ctx.bs)
    T = _embed_u(np.concatenate([c[1] for c in curves]), bs_new, ctx.bs)
    c = T * wts[None, :]
    u, ok = _newton(U, c, np.einsum("bi,bi->b", c, U), ctx.sys, bs_new, wts, iters=15,
                    tol=1e-11, limit=0.5)
    change = float(_rel_change(u[:, :-1], U[:, :-1], bs_new).max()) if ok.all() else float("inf")
    t = _tangent(u, T, ctx.sys, bs_new, wts)
    out, start = [], 0
    for (U0, T0, ends, kind), nk in zip(curves, sizes):
        out.append((u[start:start + nk], t[start:start + nk], ends, kind))
        start += nk
    return dc_replace(ctx, bs=bs_new, wts=wts), out, change


def _curve_convergence(ctx: _Ctx, curves, H: int) -> float:
    """Largest relative change of the coefficients from H - 2 over every traced point."""
    if H < 3 or not curves:
        return float("nan")
    bs_lo = Basis(harmonic_set(H - 2), alias=ctx.sys.law.alias)
    U = np.concatenate([c[0] for c in curves])
    T = np.concatenate([c[1] for c in curves])
    wl = np.concatenate([ctx.wts[:bs_lo.m], ctx.wts[ctx.bs.m:ctx.bs.m + bs_lo.m], ctx.wts[-1:]])
    ul = _embed_u(U, bs_lo, ctx.bs)
    cl = _embed_u(T, bs_lo, ctx.bs) * wl[None, :]
    u, ok = _newton(ul, cl, np.einsum("bi,bi->b", cl, ul), ctx.sys, bs_lo, wl, iters=15,
                    tol=1e-11, limit=0.5)
    if not ok.all():
        return float("inf")
    ch = _rel_change(_embed_u(u, ctx.bs, bs_lo)[:, :-1], U[:, :-1], ctx.bs)
    return float(ch.max())


# ----------------------------------------------------------------------------------------
# Stability labels and special points
# ----------------------------------------------------------------------------------------

def _stability(frc: MHBFRC, ctx: _Ctx, tangents, steps: int) -> None:
    """Multipliers at every point, labels, and the special points located on the arc."""
    sizes = [b.Omega.size for b in frc.branches]
    if not sizes:
        return
    X = np.concatenate([b.x for b in frc.branches])
    Om = np.concatenate([b.Omega for b in frc.branches])
    _, mult, half = monodromy(X, Om, ctx.sys, ctx.bs, steps)
    n_ns, v_ns, n_sb, v_sb = _crossings(mult, half)
    start = 0
    jobs = []  # (branch, k, kind)
    for bi, (b, T) in enumerate(zip(frc.branches, tangents)):
        sl = slice(start, start + b.Omega.size)
        start += b.Omega.size
        b.multipliers = mult[sl]
        b.stability = floquet_labels(mult[sl])
        tO = T[:, -1]
        for k in np.flatnonzero(np.sign(tO[:-1]) * np.sign(tO[1:]) < 0):
            jobs.append((bi, int(k), "fold"))
        for name, cnt, val, dn in (("neimark_sacker", n_ns[sl], v_ns[sl], 2),
                                   ("symmetry_breaking", n_sb[sl], v_sb[sl], 1)):
            hit = ((np.abs(np.diff(cnt[:, 0])) == dn) & (np.diff(cnt[:, 1]) == 0)
                   & (np.sign(val[:-1]) * np.sign(val[1:]) < 0))
            for k in np.flatnonzero(hit):
                jobs.append((bi, int(k), name))
    found = _refine(frc, ctx, jobs, steps)
    inserts: dict[int, list] = {}
    for (bi, k, kind), (u, ok, mlt) in zip(jobs, found):
        b = frc.branches[bi]
        r = float(np.abs(ctx.bs.complex_coefficients(u[:-1], 1)[ctx.bs.ks.index(1)]) ** 2)
        frc.special_points.append(SpecialPoint(kind, "mhb", float(u[-1]), r, bi, converged=bool(ok),
                                               note="" if ok else "root finding on the arc did not converge"))
        if ok:
            inserts.setdefault(bi, []).append((k, u, mlt))
    for bi, lst in inserts.items():
        b = frc.branches[bi]

        def order(z, b=b):  # chord, then distance from its start: inserted back to front
            return z[0], _wnorm(z[1] - np.concatenate([b.x[z[0]], [b.Omega[z[0]]]]), ctx.wts)

        for k, u, mlt in sorted(lst, key=order, reverse=True):
            b.x = np.insert(b.x, k + 1, u[:-1], axis=0)
            b.Omega = np.insert(b.Omega, k + 1, u[-1])
            b.multipliers = np.insert(b.multipliers, k + 1, mlt, axis=0)
            b.stability = np.insert(b.stability, k + 1, b.stability[k])
            b.r = np.zeros(b.Omega.size)
    for b in frc.branches:
        b.floquet_stability = b.stability


def _refine(frc: MHBFRC, ctx: _Ctx, jobs, steps: int, iters: int = 60, xtol: float = 1e-10):
    """Zeros of the indicators on the chords (vectorised Illinois regula falsi).

    The point at fraction s of the chord u_a -> u_b is the curve's point on the hyperplane
    through u_a + s (u_b - u_a) normal to the chord. Indicators: the Ω-component of the
    tangent (fold), the complex pair's modulus - 1 (Neimark–Sacker), the real negative
    eigenvalue of the half-period map's modulus - 1 (symmetry breaking).
    """
    if not jobs:
        return []
    def u_at(bi, k):
        return np.concatenate([frc.branches[bi].x[k], [frc.branches[bi].Omega[k]]])

    ua = np.array([u_at(bi, k) for bi, k, _ in jobs])
    ub = np.array([u_at(bi, k + 1) for bi, k, _ in jobs])
    kinds = np.array([j[2] for j in jobs])
    d = ub - ua
    c = d * ctx.wts[None, :]

    def evaluate(u):
        t = _tangent(u, d, ctx.sys, ctx.bs, ctx.wts)
        _, mult, half = monodromy(u[:, :-1], u[:, -1], ctx.sys, ctx.bs, steps)
        _, v_ns, _, v_sb = _crossings(mult, half)
        v = np.where(kinds == "fold", t[:, -1], np.where(kinds == "neimark_sacker", v_ns, v_sb))
        return v, mult

    def point(s, guess):
        target = ua + s[:, None] * d
        u, ok = _newton(guess, c, np.einsum("bi,bi->b", c, target), ctx.sys, ctx.bs, ctx.wts,
                        iters=10, tol=ctx.tol)
        return u, ok

    fa, ma = evaluate(ua)
    fb, mb = evaluate(ub)
    s0, s1 = np.zeros(len(jobs)), np.ones(len(jobs))
    u0, u1 = ua.copy(), ub.copy()
    side = np.zeros(len(jobs), int)
    uc, mc, ok = ua.copy(), ma, np.isfinite(fa) & np.isfinite(fb)
    for _ in range(iters):
        den = np.where(fb - fa == 0, 1.0, fb - fa)
        sc = np.clip((s0 * fb - s1 * fa) / den, np.minimum(s0, s1), np.maximum(s0, s1))
        sc = np.where(np.isfinite(sc), sc, 0.5 * (s0 + s1))
        w = ((sc - s0) / np.where(s1 == s0, 1, s1 - s0))[:, None]
        uc, good = point(sc, (1 - w) * u0 + w * u1)
        fc, mc = evaluate(uc)
        good &= np.isfinite(fc)
        ok &= good
        left = np.sign(fc) == np.sign(fa)
        fb = np.where(left & (side == 1), fb / 2, fb)
        fa = np.where(~left & (side == -1), fa / 2, fa)
        s0, u0, fa = np.where(left, sc, s0), np.where(left[:, None], uc, u0), np.where(left, fc, fa)
        s1, u1, fb = np.where(~left, sc, s1), np.where(~left[:, None], uc, u1), np.where(~left, fc, fb)
        side = np.where(left, 1, -1)
        span = np.abs(s1 - s0) * _wnorm(d, ctx.wts)
        if np.all(~ok | (span < xtol) | (fc == 0)):
            break
    conv = ok & ((np.abs(s1 - s0) * _wnorm(d, ctx.wts) < 1e-7) | (fc == 0))
    return [(uc[i], bool(conv[i]), mc[i]) for i in range(len(jobs))]


# ----------------------------------------------------------------------------------------
# Baseline for the benchmark: a per-frequency fsolve balance with a finite-difference Jacobian
# ----------------------------------------------------------------------------------------

def fsolve_baseline(system, Omega, H: int, *, law=None):
    """Per-frequency balance by ``scipy.optimize.fsolve`` (finite-difference Jacobian) on a
    grid, started from every single-harmonic root; stability by the same monodromy.

    The naive method the continuation is measured against (it cannot pass folds and
    needs a grid). Returns (Omega (K,), x (K, n), converged (K,), labels (K,)).
    """
    from scipy.optimize import fsolve

    from .hb import positive_roots

    sys = _as_system(system, law)
    bs = Basis(harmonic_set(check_harmonics(H)), alias=sys.law.alias)
    grid = np.asarray(Omega, dtype=float)
    R = positive_roots(grid, sys.params)
    bs1 = Basis((1,), alias=sys.law.alias)
    Oms, xs, oks = [], [], []
    for Om, rr in zip(grid, R):
        for r in rr[np.isfinite(rr)]:
            x0 = bs.embed(_x_from_hb(np.array([Om]), np.array([r]), sys.params, bs1)[0], bs1)
            x, _, ier, _ = fsolve(lambda v: residual(v[None], [Om], sys, bs)[0], x0,
                                  full_output=True, xtol=1e-12)
            Oms.append(Om)
            xs.append(x)
            oks.append(ier == 1)
    Oms, xs = np.array(Oms), np.array(xs)
    _, mult, _ = monodromy(xs, Oms, sys, bs)
    return Oms, xs, np.array(oks), floquet_labels(mult)
