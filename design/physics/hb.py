"""First-harmonic balance of Eq. (A.1, A.2): amplitude relation, branches and special points.

Derivation (docs/paper-notes.md §3 and §6; the appendix's coefficient h has a misprint).
With y_s = Re(Y_s e^{iΩτ}), w = Re(W e^{iΩτ}) and the first harmonic of w³ equal to
(3/4)|W|² W, Eq. (A.1, A.2) give

    (A + 2iζ_sΩ) Y_s = 1 - μΩ² W,        A = 1 - (1+μ)Ω²
    Q W = -Ω² Y_s,                        Q = Ω0² - Ω² + (3/4)γ|W|² + 2iζΩ

so that W [μΩ⁴ - (A + 2iζ_sΩ) Q] = Ω². With s = Ω² and r = |W|², the squared modulus
is the amplitude relation

    F(s, r) = |μ s² - (A + 2iζ_sΩ) Q|² r - s² = c3 r³ + c2 r² + c1 r + c0 = 0,

a cubic in r whose coefficients are polynomials in s (the appendix's (A.3) times e).
F(s, 0) = -s² < 0 and c3 = (9/16)γ² e > 0, so there are one or three positive roots.
The absolute amplitude of the suspended mass is Y = Y_s - W = -(Q + Ω²) W / Ω².
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..numerics import real_cubic_roots
from .params import Params


# ----------------------------------------------------------------------------------------
# The amplitude relation as a polynomial in (s = Ω², r = W²)
# ----------------------------------------------------------------------------------------

def amplitude_poly2d(p: Params) -> np.ndarray:
    """Coefficients C[i, j] of F(s, r) = Σ C[i, j] s^i r^j (s = Ω², r = |W|²)."""
    mu, O2, beta = p.mu, p.Omega0**2, 0.75 * p.gamma
    A = np.array([[1.0], [-(1.0 + mu)]])  # 1 - (1+μ)s
    q = np.array([[O2, beta], [-1.0, 0.0]])  # Ω0² - s + βr
    R = -convolve2d(A, q)  # -A q
    R = _add(R, np.array([[0.0], [4 * p.zeta * p.zeta_s], [mu]]))  # + 4ζζ_s s + μ s²
    G = _add(p.zeta * A, p.zeta_s * q)  # ζA + ζ_s q ; I² = 4 s G²
    I2 = 4 * np.pad(convolve2d(G, G), ((1, 0), (0, 0)))
    M = _add(convolve2d(R, R), I2)  # |μs² - PQ|²
    Fc = np.pad(M, ((0, 0), (1, 0)))  # × r
    Fc = _add(Fc, np.array([[0.0], [0.0], [-1.0]]))  # - s²
    return Fc


def convolve2d(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Product of two 2-D coefficient arrays (full 2-D convolution; arrays are tiny)."""
    out = np.zeros((a.shape[0] + b.shape[0] - 1, a.shape[1] + b.shape[1] - 1))
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            out[i:i + b.shape[0], j:j + b.shape[1]] += a[i, j] * b
    return out


def _add(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    n = max(a.shape[0], b.shape[0]), max(a.shape[1], b.shape[1])
    out = np.zeros(n)
    out[: a.shape[0], : a.shape[1]] += a
    out[: b.shape[0], : b.shape[1]] += b
    return out


def poly2d_eval(C: np.ndarray, s, r, ds: int = 0, dr: int = 0):
    """Evaluate ∂^{ds+dr} F / ∂s^ds ∂r^dr of a 2-D polynomial at (s, r), vectorised."""
    s = np.asarray(s, dtype=float)
    r = np.asarray(r, dtype=float)
    C = C.copy()
    for _ in range(ds):
        C = C[1:, :] * np.arange(1, C.shape[0])[:, None]
    for _ in range(dr):
        C = C[:, 1:] * np.arange(1, C.shape[1])[None, :]
    if C.size == 0:
        return np.zeros(np.broadcast(s, r).shape)
    # Horner in s of (Horner in r)
    out = np.zeros(np.broadcast(s, r).shape)
    for i in range(C.shape[0] - 1, -1, -1):
        row = np.zeros_like(out)
        for j in range(C.shape[1] - 1, -1, -1):
            row = row * r + C[i, j]
        out = out * s + row
    return out


def cubic_coefficients(Omega, p: Params) -> np.ndarray:
    """(N, 4) coefficients [c3, c2, c1, c0] of F in r at each Ω (vectorised)."""
    Om = np.asarray(Omega, dtype=float)
    s = Om * Om
    mu, O2, beta = p.mu, p.Omega0**2, 0.75 * p.gamma
    A = 1 - (1 + mu) * s
    q0 = O2 - s
    R0 = mu * s * s - A * q0 + 4 * p.zeta * p.zeta_s * s
    R1 = -A * beta
    I0 = -2 * Om * (p.zeta * A + p.zeta_s * q0)
    I1 = -2 * Om * p.zeta_s * beta
    c3 = R1 * R1 + I1 * I1
    c2 = 2 * (R0 * R1 + I0 * I1)
    c1 = R0 * R0 + I0 * I0
    c0 = -s * s
    return np.stack([c3, c2, c1, c0], axis=-1)


def positive_roots(Omega, p: Params, polish: int = 2) -> np.ndarray:
    """All real positive roots r = W² of the amplitude relation: (N, 3), ascending, NaN-padded."""
    Om = np.atleast_1d(np.asarray(Omega, dtype=float))
    c = cubic_coefficients(Om, p)
    n = Om.size
    out = np.full((n, 3), np.nan)
    if p.gamma == 0.0:
        out[:, 0] = -c[:, 3] / c[:, 2]
        return out
    r = np.sort(cubic_positive_roots(c, polish), axis=1)
    k = np.minimum(3, r.shape[1])
    out[:, :k] = r[:, :k]
    return out


def cubic_positive_roots(c: np.ndarray, polish: int = 2) -> np.ndarray:
    """The real positive roots of c[:, 0] r³ + c[:, 1] r² + c[:, 2] r + c[:, 3] (one cubic per
    row, c[:, 0] ≠ 0): (N, 3), unsorted, NaN where a root is complex or not positive.

    The closed form (:func:`real_cubic_roots`) finds a root as t - a2/3, with an absolute error
    of about eps |a2|, so a root much smaller than the others loses its digits: for a weak
    hardening (γ → 0) the two roots of the hardening are ~1/γ and the linear response r is
    what remains after cancelling them (at γ = 1e-12 on the Table 3 rig's Ω0 it came out
    negative at a third of the frequencies). The reversed cubic in 1/r has that root as its
    largest, found to full precision. Where a root of the direct form is small against |a2|
    (or none is positive), the reversed cubic is solved too; both sets are Newton-polished on
    the original cubic, and the reversed set replaces the direct one where a direct root fits
    badly (backward error, the residual over the sum of the terms' magnitudes, above
    :data:`BACKWARD_TOL`) and the reversed set fits better.
    """
    a2, a1, a0 = (c[:, 1] / c[:, 0]), (c[:, 2] / c[:, 0]), (c[:, 3] / c[:, 0])
    r = _polished(c, np.where((r := real_cubic_roots(a2, a1, a0)) > 0, r, np.nan), polish)
    # rows where some root is below 1e-10 |a2|: it lost 6 of its ~16 digits to the shift, more
    # than two polishing Newton steps restore (those above keep the direct form's roots)
    small = np.abs(r) < 1e-10 * np.abs(a2)[:, None]
    rows = np.flatnonzero(np.any(small, axis=1) | ~np.any(np.isfinite(r), axis=1))
    if rows.size:
        cr = c[rows]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = real_cubic_roots(cr[:, 2] / cr[:, 3], cr[:, 1] / cr[:, 3], cr[:, 0] / cr[:, 3])
            inv = _polished(cr, np.where(s > 0, 1.0 / s, np.nan), polish)
        r[rows] = _best_fitting(cr, r[rows], inv)
    return r


def _polished(c: np.ndarray, r: np.ndarray, polish: int) -> np.ndarray:
    """Newton steps on the original cubic (closed forms lose digits at a large spread)."""
    for _ in range(polish):
        f = ((c[:, 0:1] * r + c[:, 1:2]) * r + c[:, 2:3]) * r + c[:, 3:4]
        df = (3 * c[:, 0:1] * r + 2 * c[:, 1:2]) * r + c[:, 2:3]
        step = np.where(np.abs(df) > 0, f / np.where(df == 0, 1, df), 0.0)
        # never let a polish step move a root further than a tenth of itself (near double roots)
        r = r - np.clip(step, -0.1 * np.abs(r), 0.1 * np.abs(r))
    return r


BACKWARD_TOL = 1e-10  # a root fits when its backward error is below this


def _best_fitting(c: np.ndarray, direct: np.ndarray, reversed_: np.ndarray) -> np.ndarray:
    """Per row, the direct roots if every one fits, else the reversed ones if every one fits,
    else the roots of either that fit (a reversed one only where no direct one lies within
    1e-6 of it), the best three; the direct roots where nothing fits."""
    ed, er = _backward_error(c, direct), _backward_error(c, reversed_)
    fit_d, fit_r = ed < BACKWARD_TOL, er < BACKWARD_TOL
    all_d = np.all(fit_d | np.isnan(direct), axis=1) & np.any(fit_d, axis=1)
    all_r = np.all(fit_r | np.isnan(reversed_), axis=1) & np.any(fit_r, axis=1)
    out = np.where(all_d[:, None], direct, np.where(all_r[:, None], reversed_, direct))
    for i in np.flatnonzero(~all_d & ~all_r):
        cand = [(e, x) for e, x, ok in zip(ed[i], direct[i], fit_d[i]) if ok]
        for e, x, ok in zip(er[i], reversed_[i], fit_r[i]):
            if ok and all(abs(x - y) > 1e-6 * abs(x) for _, y in cand):
                cand.append((e, x))
        if cand:
            best = sorted(cand)[:3]
            out[i] = [x for _, x in best] + [np.nan] * (3 - len(best))
    return out


def _backward_error(c: np.ndarray, r: np.ndarray) -> np.ndarray:
    """|p(r)| / Σ|c_k r^k| per root (NaN roots: NaN): the relative change of the coefficients
    that makes r an exact root."""
    terms = np.stack([c[:, 0:1] * r**3, c[:, 1:2] * r**2, c[:, 2:3] * r, c[:, 3:4] + 0 * r])
    return np.abs(terms.sum(0)) / np.abs(terms).sum(0)


def complex_amplitudes(Omega, r, p: Params):
    """Complex first-harmonic amplitudes (Y_s, W, Y) of a solution (Ω, r = |W|²).

    Phases are relative to the force cos(Ωτ): x(τ) = Re(X e^{iΩτ}).
    """
    Om = np.asarray(Omega, dtype=float)
    s = Om * Om
    Q = p.Omega0**2 - s + 0.75 * p.gamma * r + 2j * p.zeta * Om
    P = 1 - (1 + p.mu) * s + 2j * p.zeta_s * Om
    W = s / (p.mu * s * s - P * Q)
    Ys = -Q * W / s
    Y = Ys - W
    return Ys, W, Y


def harmonic_state(Ys, W, omega, scale: float = 1.0, phase: float = 0.0) -> np.ndarray:
    """State (x_s, z, ẋ_s, ż) at drive phase φ0 of the harmonic motion with amplitudes (Y_s, W).

    The drive is F cos(ωt + φ0) and the motion Re(X e^{i(ωt + φ0)}) with X = ``scale`` · (Y_s,
    W) (``scale`` = F/k_s for a rig, 1 for the dimensionless system, where ``omega`` is Ω). At a
    period boundary, t = 0: x = Re(X e^{iφ0}), ẋ = -ω Im(X e^{iφ0}). Vectorised: (..., 4).
    """
    rot = np.exp(1j * phase) * scale
    Xs, Z = np.asarray(Ys) * rot, np.asarray(W) * rot
    om = np.asarray(omega, dtype=float)
    return np.stack([Xs.real, Z.real, -om * Xs.imag, -om * Z.imag], axis=-1)


def initial_state(Omega, r, p: Params) -> np.ndarray:
    """(..., 4) state (y_s, w, y_s', w') at drive phase 0 of the harmonic-balance solutions
    (Ω, r) of the dimensionless system."""
    Ys, W, _ = complex_amplitudes(Omega, r, p)
    return harmonic_state(Ys, W, Omega)


def acceleration(Omega, r, p: Params, omega_s: float, x_scale: float):
    """Acceleration amplitude of the suspended mass, m/s² (what Fig. 9 plots).

    ``omega_s`` = sqrt(k_s/m_s) in rad/s and ``x_scale`` = F/k_s in m (:class:`RigParams`).
    """
    _, _, Y = complex_amplitudes(Omega, r, p)
    return (np.asarray(Omega) * omega_s) ** 2 * np.abs(Y) * x_scale


def solve_r(Omega, r_guess, p: Params, iters: int = 30) -> np.ndarray:
    """Newton on the cubic in r at fixed Ω, vectorised; steps limited to halve/double r."""
    Om = np.atleast_1d(np.asarray(Omega, dtype=float))
    r = np.atleast_1d(np.asarray(r_guess, dtype=float)).copy()
    c = cubic_coefficients(Om, p)
    for _ in range(iters):
        f = ((c[:, 0] * r + c[:, 1]) * r + c[:, 2]) * r + c[:, 3]
        df = (3 * c[:, 0] * r + 2 * c[:, 1]) * r + c[:, 2]
        step = np.clip(f / np.where(df == 0, 1e-300, df), -0.5 * r, 0.5 * r)
        r = r - step
        if np.all(np.abs(step) <= 1e-14 * r):
            break
    return r


def refine_folds(Omega, r, p: Params, C: np.ndarray | None = None):
    """Newton on F = ∂F/∂r = 0 for folds near the guesses (vectorised). Returns (Ω, r, ok)."""
    C = amplitude_poly2d(p) if C is None else C
    Cs = C[1:, :] * np.arange(1, C.shape[0])[:, None]
    Cr = C[:, 1:] * np.arange(1, C.shape[1])[None, :]
    Crr = Cr[:, 1:] * np.arange(1, Cr.shape[1])[None, :]
    Crs = Cr[1:, :] * np.arange(1, Cr.shape[0])[:, None]
    s = np.asarray(Omega, dtype=float) ** 2
    x = np.log(np.asarray(r, dtype=float))
    ok = np.zeros(s.shape, dtype=bool)
    with np.errstate(all="ignore"):
        for _ in range(60):
            rr = np.exp(x)
            f, fr = poly2d_eval(C, s, rr), poly2d_eval(Cr, s, rr)
            fs, frr, frs = poly2d_eval(Cs, s, rr), poly2d_eval(Crr, s, rr), poly2d_eval(Crs, s, rr)
            # unknowns (s, x = log r): ∂/∂x = r ∂/∂r
            a, b, c, d = fs, fr * rr, frs, frr * rr
            det = a * d - b * c
            ds = (-f * d + b * fr) / det
            dx = (-a * fr + c * f) / det
            ds = np.clip(np.nan_to_num(ds), -0.2 * s, 0.2 * s)
            dx = np.clip(np.nan_to_num(dx), -0.5, 0.5)
            ds[ok], dx[ok] = 0.0, 0.0
            s, x = s + ds, x + dx
            ok |= (np.abs(ds) < 1e-11 * s) & (np.abs(dx) < 1e-9)  # Newton: the next step is at round-off
            if ok.all():
                break
    return np.sqrt(s), np.exp(x), ok


# ----------------------------------------------------------------------------------------
# Branches
# ----------------------------------------------------------------------------------------

@dataclass
class Branch:
    """One connected curve of harmonic solutions, ordered along its arc."""

    kind: str  # "main" or "detached"
    Omega: np.ndarray
    r: np.ndarray  # |W|²
    closed: bool = False  # a closed curve lies wholly inside the window
    stability: np.ndarray | None = None  # "stable" / "unstable" / "quasi_periodic"
    floquet_stability: np.ndarray | None = None

    @property
    def W(self) -> np.ndarray:
        return np.sqrt(self.r)

    def labels(self, floquet: bool = True) -> np.ndarray:
        """Stability labels: the Floquet multipliers' where computed and asked for, else the
        slow flow's (see :attr:`FRC.floquet`)."""
        if floquet and self.floquet_stability is not None:
            return self.floquet_stability
        return self.stability


@dataclass
class SpecialPoint:
    kind: str  # "fold" or "neimark_sacker"
    method: str  # "slow_flow" or "floquet"
    Omega: float
    r: float
    branch: int
    converged: bool = True
    note: str = ""


@dataclass
class FRC:
    """A frequency response curve: branches with stability and special points."""

    params: Params
    branches: list[Branch]
    special_points: list[SpecialPoint] = field(default_factory=list)
    Omega_range: tuple[float, float] = (0.0, 0.0)
    floquet: bool = False


def _log(r):
    return np.log(np.maximum(r, 1e-300))


def _pair_index(many: np.ndarray, few: np.ndarray, R: np.ndarray, k0: int, born: bool) -> int:
    """Index j of the pair (j, j+1) of ``many`` roots that is born (or dies) at a fold.

    Continuity decides first: the roots that carry on across the fold are those nearest
    (in log r) to the ``few`` roots on the other side, extrapolated linearly from the grid
    point beyond them when that one has the same count. This gets an S-shaped bend
    between two grid points right (the pair born is not the pair that dies), where the
    closest pair would make a spurious tiny closed curve. If continuity is ambiguous
    (the carried-on root would sit between the pair), the closest pair is used.
    """
    lf = _log(few)
    nb = k0 - 2 if born else k0 + 1  # the grid point beyond `few`, away from the fold
    if 0 <= nb < R.shape[0]:
        beyond = R[nb][np.isfinite(R[nb])]
        if beyond.size == few.size:
            lf = 2 * lf - _log(beyond)
    lm = _log(many)
    carried = {int(np.argmin(np.abs(lm - x))) for x in lf}
    rest = [j for j in range(many.size) if j not in carried]
    if len(rest) == 2 and rest[1] == rest[0] + 1:
        return rest[0]
    return int(np.argmin(np.diff(lm)))


def _assemble(Om: np.ndarray, R: np.ndarray, refine=None):
    """Join sorted roots on a grid into curves that pass through the folds.

    Returns a list of (points, closed) with points an (M, 2) array of (Ω, r) along the
    curve and ``closed`` true for a closed curve. Between two grid points where the number
    of roots changes, the pair born or dying there (the closest pair in log r) is joined at
    a fold; ``refine(Omega_guess, r_guess, lo, hi)`` (vectorised) places the folds exactly.
    Work is per block of constant root count, so the cost is O(number of folds) in Python.
    """
    segs, bracket = _segments(Om, R)
    fold_pt, by_fold = _fold_points(segs, bracket, refine)
    return _walk(segs, fold_pt, by_fold)


def _segments(Om: np.ndarray, R: np.ndarray):
    """Runs of each root between the grid's folds: dicts with ``chunks`` ((n, 2) arrays of (Ω,
    r), None where a fold point goes), ``start`` and ``end`` ("L"/"R" window ends, ("fold", id),
    ("cut", k)); and the grid bracket of each fold."""
    cnt = np.sum(np.isfinite(R), axis=1)
    segs: list[dict] = []  # "chunks": list of (n, 2) arrays or None (the fold point)
    nfold = 0
    bracket: list[tuple[float, float]] = []

    def new_seg(start):
        segs.append({"chunks": [], "start": start, "end": None})
        return len(segs) - 1

    starts = np.concatenate([[0], np.flatnonzero(np.diff(cnt)) + 1])
    ends = np.concatenate([starts[1:], [Om.size]])
    open_idx: list[int] = []
    for k0, k1 in zip(starts, ends):
        n = int(cnt[k0])
        if k0 == 0:
            open_idx = [new_seg("L") for _ in range(n)]
        else:
            roots, prev = R[k0, :n], R[k0 - 1, : cnt[k0 - 1]]
            fid = ("fold", nfold)
            nfold += 1
            bracket.append((Om[k0 - 1], Om[k0]))
            if n == len(open_idx) + 2:  # a pair is born between k0-1 and k0
                j = _pair_index(roots, prev, R, k0, born=True)
                a, b = new_seg(fid), new_seg(fid)
                segs[a]["chunks"].append(None)
                segs[b]["chunks"].append(None)
                open_idx = open_idx[:j] + [a, b] + open_idx[j:]
            elif n == len(open_idx) - 2:  # a pair dies between k0-1 and k0
                j = _pair_index(prev, roots, R, k0, born=False)
                for si in (open_idx[j], open_idx[j + 1]):
                    segs[si]["end"] = fid
                    segs[si]["chunks"].append(None)
                open_idx = open_idx[:j] + open_idx[j + 2:]
            else:  # several folds between two grid points: cut and restart
                for si in open_idx:
                    segs[si]["end"] = ("cut", int(k0))
                open_idx = [new_seg(("cut", int(k0))) for _ in range(n)]
        for j, si in enumerate(open_idx):
            segs[si]["chunks"].append(np.stack([Om[k0:k1], R[k0:k1, j]], axis=1))
    for si in open_idx:
        segs[si]["end"] = "R"
    return segs, bracket


def _fold_points(segs, bracket, refine):
    """Each fold's point (Ω, r): the midpoint of its two neighbours, refined by ``refine``."""
    by_fold: dict = {}
    for si, sg in enumerate(segs):
        for end in ("start", "end"):
            if isinstance(sg[end], tuple) and sg[end][0] == "fold":
                by_fold.setdefault(sg[end], []).append((si, end))
    fids = sorted(by_fold, key=lambda f: f[1])
    mids = np.zeros((len(fids), 2))
    for n, fid in enumerate(fids):
        nb = [segs[si]["chunks"][1][0] if end == "start" else segs[si]["chunks"][-2][-1]
              for si, end in by_fold[fid]]
        mids[n] = 0.5 * (nb[0][0] + nb[-1][0]), np.exp(0.5 * (_log(nb[0][1]) + _log(nb[-1][1])))
    if refine is not None and len(fids):
        br = np.array([bracket[f[1]] for f in fids])
        fo, fr, ok = refine(mids[:, 0], mids[:, 1])
        span = br[:, 1] - br[:, 0]
        # accept a refined fold only if it lies between its neighbours (the same fold)
        good = ok & (fo >= br[:, 0] - span) & (fo <= br[:, 1] + span)
        mids[good, 0], mids[good, 1] = fo[good], fr[good]
    fold_pt = {fid: mids[n][None, :] for n, fid in enumerate(fids)}
    return fold_pt, by_fold


def _walk(segs, fold_pt, by_fold):
    """Join the segments through their folds into curves: [(points, closed)]."""
    def points(si):
        sg = segs[si]
        parts = [c if c is not None else fold_pt[sg["start"] if i == 0 else sg["end"]]
                 for i, c in enumerate(sg["chunks"])]
        return np.concatenate(parts)

    used = [False] * len(segs)
    curves = []

    def walk(si, forward):
        parts = []
        closed = False
        while True:
            used[si] = True
            sp = points(si)
            if not forward:
                sp = sp[::-1]
            parts.append(sp if not parts else sp[1:])
            node = segs[si]["end"] if forward else segs[si]["start"]
            if not (isinstance(node, tuple) and node[0] == "fold"):
                break
            others = [(sj, e) for sj, e in by_fold[node] if sj != si]
            if not others:
                break
            sj, e = others[0]
            if used[sj]:
                closed = True
                break
            si, forward = sj, (e == "start")
        return np.concatenate(parts), closed

    # open curves first (they start at a window edge or a cut), then closed loops
    for si, sg in enumerate(segs):
        if used[si]:
            continue
        if not (isinstance(sg["start"], tuple) and sg["start"][0] == "fold"):
            curves.append(walk(si, True))
        elif not (isinstance(sg["end"], tuple) and sg["end"][0] == "fold"):
            curves.append(walk(si, False))
    for si in range(len(segs)):
        if not used[si]:
            curves.append(walk(si, True))
    return curves


def _extended_grid(lo: float, hi: float, p: Params, n_side: int = 150):
    """Coarse grids below and above the window, out to where the response is single-valued."""
    lo_ext = min(lo, 0.05)
    hi_ext = max(hi * 1.5, 4.0 * max(1.0, p.Omega0))
    for _ in range(8):
        if np.sum(np.isfinite(positive_roots([hi_ext], p))) == 1:
            break
        hi_ext *= 2
    below = np.geomspace(lo_ext, lo, n_side)[:-1] if lo > lo_ext else np.array([])
    above = np.geomspace(hi, hi_ext, n_side)[1:] if hi_ext > hi else np.array([])
    return below, above


def frc_branches(Omega: np.ndarray, p: Params) -> list[Branch]:
    """Every real positive solution on the grid, assembled into continuous branches.

    The grid is extended (coarsely) on both sides to where the response is single-valued, so
    that the main curve, the one curve reaching Ω → 0 and Ω → ∞, is told from detached ones.
    """
    Omega = np.asarray(Omega, dtype=float)
    lo, hi = float(Omega[0]), float(Omega[-1])
    below, above = _extended_grid(lo, hi, p)
    full = np.concatenate([below, Omega, above])
    R = positive_roots(full, p)
    C = amplitude_poly2d(p)
    curves = _assemble(full, R, refine=lambda o, r: refine_folds(o, r, p, C))
    lo_ext, hi_ext = full[0], full[-1]
    branches: list[Branch] = []
    for pts, closed in curves:
        Om, r = pts[:, 0], pts[:, 1]
        reaches_ends = (np.isclose(Om.min(), lo_ext) and np.isclose(Om.max(), hi_ext))
        kind = "main" if (reaches_ends and not closed) else "detached"
        inside = (Om >= lo * (1 - 1e-12)) & (Om <= hi * (1 + 1e-12))
        if not inside.any():
            continue
        # split into contiguous runs inside the window
        idx = np.flatnonzero(inside)
        runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
        whole = closed and inside.all()
        for run in runs:
            if run.size < 2:
                continue
            branches.append(Branch(kind=kind, Omega=Om[run], r=r[run], closed=whole))
    branches.sort(key=lambda b: (b.kind != "main", b.Omega.min()))
    return branches
