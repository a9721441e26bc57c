"""Floquet multipliers of the periodic orbits of Eq. (A.1, A.2), by Newton shooting.

The averaged slow flow (:mod:`.stability`) keeps only the first harmonic; on a strongly
hardening branch it can misplace a Neimark–Sacker point by more than a hertz. Here the
periodic orbit itself is found: Newton on the period map P(x0) - x0 = 0, with P and its
Jacobian (the monodromy matrix Φ) from the variational equations, integrated with a
fixed-step classical Runge–Kutta scheme over one drive period T = 2π/Ω. Many orbits are
integrated at once (vectorised over a batch of frequencies), which is what makes the
refinement of every Neimark–Sacker point of an FRC take a fraction of a second.

Fixed-step RK4 with ``steps`` per period: the multipliers' error is O((ω_max T/steps)^4).
The default 128 steps place the Table 3 rig's Neimark–Sacker points within 1e-4 Hz of the
256-step result (the tests check the multipliers against a doubled step count).

A multiplier of modulus > 1 that is real and positive: "unstable" (a saddle: fold);
real negative: "unstable" (period doubling); a complex pair: "quasi_periodic" (Neimark–Sacker).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..numerics import rk4_step
from .eq1 import physical_from_params
from .hb import FRC, SpecialPoint, initial_state
from .params import Params


def period_map(x0: np.ndarray, Om: np.ndarray, p: Params, steps: int = 128):
    """x(T) and Φ = ∂x(T)/∂x0 for a batch: x0 (B, 4), Om (B,).

    Eq. (A.1, A.2) as Eq. (1) with m_s = k_s = F = 1 (:mod:`design.physics.eq1`), its state
    and variational matrix stepped together by the classical Runge–Kutta scheme.
    """
    eq = physical_from_params(p)
    B = x0.shape[0]
    h = 2 * np.pi / Om / steps
    hS = h[:, None, None]
    S = np.empty((B, 4, 5))
    S[:, :, 0] = x0
    S[:, :, 1:] = np.eye(4)
    t = np.zeros(B)
    for _ in range(steps):
        S = rk4_step(lambda X, tt: eq.rhs_variational(tt, X, Om), S, hS, t, t + 0.5 * h, t + h)
        t = t + h
    return S[:, :, 0], S[:, :, 1:]


def orbit_harmonics(x0: np.ndarray, Om: np.ndarray, p: Params, steps: int = 128):
    """First harmonics of the orbits through x0 (B, 4) at Om (B,), from their RK4 trajectory.

    One period sampled at its ``steps`` step boundaries; the discrete Fourier coefficients of
    the sampled periodic signal. Returns (Y_s, W, distortion): the complex first harmonics of
    y_s and w, phase vs the force cos Ωτ (x(τ) = Re(X e^{iΩτ})), and the share of w's energy
    (about its mean) outside the first harmonic. With x0 a converged orbit of :func:`shoot`
    this is the time integration's answer to what harmonic balance predicts.
    """
    eq = physical_from_params(p)
    x = np.array(x0, dtype=float)
    h = (2 * np.pi / Om / steps)[:, None]
    t = np.zeros(x.shape[0])
    samples = np.empty((x.shape[0], steps, 2))
    for n in range(steps):
        samples[:, n] = x[:, :2]
        x = rk4_step(lambda y, tt: eq.rhs(tt, y, Om), x, h, t, t + 0.5 * h[:, 0], t + h[:, 0])
        t = t + h[:, 0]
    # x = Re(X e^{iΩτ}) = (X e^{iθ} + conj(X) e^{-iθ})/2: the DFT's bin 1 is X/2
    first = 2 * (np.fft.fft(samples, axis=1) / steps)[:, 1]
    w = samples[:, :, 1] - samples[:, :, 1].mean(axis=1, keepdims=True)
    energy = np.mean(w * w, axis=1)
    distortion = np.where(energy > 0, 1 - 0.5 * np.abs(first[:, 1]) ** 2 / np.where(energy > 0, energy, 1), 0.0)
    return first[:, 0], first[:, 1], np.maximum(distortion, 0.0)


@dataclass
class Orbits:
    Omega: np.ndarray
    x0: np.ndarray  # (B, 4) state at drive phase 0
    multipliers: np.ndarray  # (B, 4) complex
    converged: np.ndarray  # (B,) bool
    residual: np.ndarray

    def labels(self) -> np.ndarray:
        return np.array([floquet_label(m) for m in self.multipliers], dtype=object)

    @property
    def max_abs(self) -> np.ndarray:
        return np.abs(self.multipliers).max(axis=1)


def floquet_label(mult: np.ndarray, tol: float = 1e-9) -> str:
    big = np.abs(mult) > 1 + tol
    if not big.any():
        return "stable"
    if np.any(big & (np.abs(mult.imag) > 1e-9 * np.abs(mult))):
        return "quasi_periodic"
    return "unstable"


def shoot(Omega, x0, p: Params, *, steps: int = 128, tol: float = 1e-10, max_iter: int = 25) -> Orbits:
    """Newton shooting for a batch of periodic orbits from initial guesses x0 (B, 4)."""
    Om = np.atleast_1d(np.asarray(Omega, dtype=float))
    x = np.array(x0, dtype=float, ndmin=2)
    guess = x.copy()
    conv = np.zeros(Om.size, dtype=bool)
    failed = np.zeros(Om.size, dtype=bool)
    res = np.full(Om.size, np.inf)
    with np.errstate(all="ignore"):
        for _ in range(max_iter):
            xT, Phi = period_map(x, Om, p, steps)
            x_mapped = x.copy()
            g = xT - x
            scale = np.maximum(np.abs(x).max(axis=1), 1e-12)
            res = np.abs(g).max(axis=1) / scale
            # a diverging Newton iterate (blown-up orbit) is abandoned, not propagated
            failed |= ~np.isfinite(res) | ~np.all(np.isfinite(Phi), axis=(1, 2)) | (res > 1e3)
            conv = (res < tol) & ~failed
            if np.all(conv | failed):
                break
            A = Phi - np.eye(4)
            A[failed] = np.eye(4)
            g[failed] = 0.0
            dx = np.linalg.solve(A, -g[:, :, None])[:, :, 0]
            # damp long steps (keeps Newton on the branch it was warm-started on)
            n = np.abs(dx).max(axis=1) / scale
            damp = np.minimum(1.0, 0.5 / np.maximum(n, 1e-300))
            x = np.where((conv | failed)[:, None], x, x + damp[:, None] * dx)
        # an orbit far from its warm start belongs to another branch (or the warm-started one
        # does not exist there): not a solution of this branch
        far = np.abs(x - guess).max(axis=1) > 0.25 * np.maximum(np.abs(guess).max(axis=1), 1e-12)
        failed |= far
        conv &= ~far
        x[failed] = guess[failed]
        # the monodromy at the final x: the last map's where x has not moved since (every
        # converged orbit), a new map only for the rest (same rows, same arithmetic)
        redo = np.any(x != x_mapped, axis=1)
        if redo.any():
            _, Phi[redo] = period_map(x[redo], Om[redo], p, steps)
        Phi[~np.all(np.isfinite(Phi), axis=(1, 2))] = np.nan
    mult = np.full((Om.size, 4), np.nan, dtype=complex)
    okphi = np.all(np.isfinite(Phi), axis=(1, 2))
    if okphi.any():
        mult[okphi] = np.linalg.eigvals(Phi[okphi])
    return Orbits(Omega=Om, x0=x, multipliers=mult, converged=conv, residual=res)


def orbits_on_branch(frc: FRC, bi: int, idx, steps: int = 128) -> Orbits:
    b = frc.branches[bi]
    idx = np.asarray(idx)
    return shoot(b.Omega[idx], initial_state(b.Omega[idx], b.r[idx], frc.params), frc.params,
                 steps=steps)


def _ns_indicator(orb: Orbits) -> np.ndarray:
    """Largest modulus among complex multipliers minus 1 (NaN where none is complex)."""
    m = orb.multipliers
    cplx = np.abs(m.imag) > 1e-9 * np.abs(m)
    mod = np.where(cplx, np.abs(m), -np.inf)
    out = mod.max(axis=1) - 1
    out[~np.isfinite(out)] = np.nan
    out[~orb.converged] = np.nan
    return out


def _window(b, sp, half_width: float, samples: int):
    """Branch indices around a slow-flow NS point: a monotone run within ±half_width in Ω."""
    near = np.abs(np.log(b.r / sp.r)) < 1.0
    k0 = int(np.argmin(np.abs(b.Omega - sp.Omega) + 1e9 * ~near))
    d = np.diff(b.Omega)
    sgn = np.sign(d[min(k0, d.size - 1)])
    lo = k0
    while lo > 0 and np.sign(d[lo - 1]) == sgn and abs(b.Omega[lo - 1] - sp.Omega) <= half_width:
        lo -= 1
    hi = k0
    while hi < b.Omega.size - 1 and np.sign(d[hi]) == sgn and abs(b.Omega[hi + 1] - sp.Omega) <= half_width:
        hi += 1
    return k0, lo, hi, np.unique(np.linspace(lo, hi, min(samples, hi - lo + 1)).round().astype(int))


def _sample_windows(wins, p: Params, steps: int) -> list:
    """Orbits at the sampled branch points of every window (one batch): Floquet labels for the
    window, and for each window the bracket of the NS crossing nearest the slow-flow point
    (a job for the bisection, or None when the complex pair does not cross there)."""
    Om_all = np.concatenate([b.Omega[idx] for _, b, _, _, _, idx in wins])
    x_all = np.concatenate([initial_state(b.Omega[idx], b.r[idx], p) for _, b, _, _, _, idx in wins])
    orb_all = shoot(Om_all, x_all, p, steps=steps)
    jobs = []
    start = 0
    for sp, b, k0, lo, hi, idx in wins:
        sl = slice(start, start + idx.size)
        start += idx.size
        conv = orb_all.converged[sl]
        lab = np.array([floquet_label(m) for m in orb_all.multipliers[sl]], dtype=object)
        lab[~conv] = b.stability[idx][~conv]
        ind = _ns_indicator(Orbits(orb_all.Omega[sl], orb_all.x0[sl], orb_all.multipliers[sl], conv,
                                   orb_all.residual[sl]))
        run = np.arange(lo, hi + 1)
        nearest = np.abs(run[:, None] - idx[None, :]).argmin(axis=1)
        b.floquet_stability[run] = lab[nearest]
        cross = np.flatnonzero(np.isfinite(ind[:-1]) & np.isfinite(ind[1:])
                               & (np.sign(ind[:-1]) != np.sign(ind[1:])))
        if cross.size == 0:
            jobs.append(None)
            continue
        j = int(cross[np.argmin(np.abs(idx[cross] - k0))])
        ka, kc = int(idx[j]), int(idx[j + 1])
        jobs.append({"sp": sp, "b": b, "ka": ka, "kc": kc, "ta": 0.0, "tc": 1.0, "ia": ind[j],
                     "xa": orb_all.x0[sl][j], "xc": orb_all.x0[sl][j + 1],
                     "la": lab[j], "lc": lab[j + 1], "ts": np.linspace(0, 1, kc - ka + 1)})
    return jobs


def refine_frc(frc: FRC, *, half_width: float = 0.15, samples: int = 40,
               tol_Omega: float = 1e-4, steps: int = 128, folds: bool = True) -> None:
    """Locate every Neimark–Sacker point by Floquet multipliers and relabel around it.

    For each slow-flow Neimark–Sacker point, periodic orbits are computed at up to
    ``samples`` branch points within ``half_width`` in Ω either side (0.15 ≈ 5 Hz on the
    Table 3 rig). Where the complex pair's modulus crosses 1, the crossing is refined by
    8-way bisection along the branch to ``tol_Omega`` in Ω (1e-4 ≈ 0.003 Hz at
    f_s = 33 Hz). All points are processed in one batch per round. Labels in the window
    become the Floquet labels (``Branch.floquet_stability``).
    """
    p = frc.params
    for b in frc.branches:
        b.floquet_stability = b.stability.copy()
    sps = [s for s in frc.special_points if s.kind == "neimark_sacker" and s.method == "slow_flow"]
    wins = [(sp, frc.branches[sp.branch], *_window(frc.branches[sp.branch], sp, half_width, samples))
            for sp in sps]
    if not wins:
        if folds:
            frc.special_points.extend(refine_folds(frc, steps=steps))
        frc.floquet = True
        return
    jobs = _sample_windows(wins, p, steps)

    def om_of(jb, t):
        return np.interp(t, jb["ts"], jb["b"].Omega[jb["ka"]:jb["kc"] + 1])

    def r_of(jb, t):
        return np.interp(t, jb["ts"], jb["b"].r[jb["ka"]:jb["kc"] + 1])

    for _ in range(20):
        active = [jb for jb in jobs if jb is not None and abs(om_of(jb, jb["tc"]) - om_of(jb, jb["ta"])) >= tol_Omega]
        if not active:
            break
        ts, Om_b, x_b = [], [], []
        for jb in active:
            t = np.linspace(jb["ta"], jb["tc"], 10)[1:-1]
            w = ((t - jb["ta"]) / (jb["tc"] - jb["ta"]))[:, None]
            ts.append(t)
            Om_b.append(om_of(jb, t))
            x_b.append((1 - w) * jb["xa"][None, :] + w * jb["xc"][None, :])  # warm start between brackets
        o = shoot(np.concatenate(Om_b), np.concatenate(x_b), p, steps=steps)
        it_all = _ns_indicator(o)
        for n, jb in enumerate(active):
            sl = slice(8 * n, 8 * n + 8)
            it, x0s = it_all[sl], o.x0[sl]
            flip = [k for k in range(8) if np.isfinite(it[k]) and np.sign(it[k]) != np.sign(jb["ia"])]
            if not flip:
                if np.all(np.isfinite(it)):  # the crossing lies beyond the last interior point
                    jb["ta"], jb["ia"], jb["xa"] = ts[n][-1], it[-1], x0s[-1]
                else:  # orbits lost inside the bracket: stop, reported as not converged
                    jb["stuck"] = True
                    jb["tc"] = jb["ta"]
                continue
            k = flip[0]
            jb["tc"], jb["xc"] = ts[n][k], x0s[k]
            if k > 0:
                jb["ta"], jb["ia"], jb["xa"] = ts[n][k - 1], it[k - 1], x0s[k - 1]
    found = []
    for (sp, *_), jb in zip(wins, jobs):
        if jb is None:
            found.append(SpecialPoint("neimark_sacker", "floquet", float("nan"), float("nan"),
                                      sp.branch, converged=False,
                                      note=f"no crossing within ±{half_width} in Ω of the slow-flow point"))
            continue
        t_ns = 0.5 * (jb["ta"] + jb["tc"])
        for k in range(jb["ka"], jb["kc"] + 1):
            jb["b"].floquet_stability[k] = jb["la"] if jb["ts"][k - jb["ka"]] <= t_ns else jb["lc"]
        found.append(SpecialPoint("neimark_sacker", "floquet", float(om_of(jb, t_ns)), float(r_of(jb, t_ns)),
                                  sp.branch, converged=not jb.get("stuck", False)))
    frc.special_points.extend(found)
    if folds:
        frc.special_points.extend(refine_folds(frc, steps=steps))
    frc.floquet = True


def _fold_newton(x0, Om0, A, p: Params, steps: int, iters: int = 12, tol: float = 1e-10):
    """Periodic orbits at a prescribed phase-0 amplitude A of w (batched).

    Unknowns (x0, Ω); equations P(x0; Ω) - x0 = 0 and w0² + (w0'/Ω)² = A². This
    parametrisation passes through a fold of the orbit family, where Ω alone cannot.
    """
    x = np.array(x0, float)
    Om = np.array(Om0, float)
    ok = np.zeros(Om.size, bool)
    with np.errstate(all="ignore"):
        for _ in range(iters):
            # the orbit and its two neighbours in Ω in one batch (a third of the calls)
            dOm = 1e-6 * Om
            xT3, Phi3 = period_map(np.concatenate([x, x, x]),
                                   np.concatenate([Om, Om + dOm, Om - dOm]), p, steps)
            xT, xp, xm = np.split(xT3, 3)
            Phi = Phi3[:Om.size]
            dP = (xp - xm) / (2 * dOm[:, None])
            g = np.concatenate([xT - x, (x[:, 1] ** 2 + (x[:, 3] / Om) ** 2 - A**2)[:, None]], axis=1)
            J = np.zeros((Om.size, 5, 5))
            J[:, :4, :4] = Phi - np.eye(4)
            J[:, :4, 4] = dP
            J[:, 4, 1] = 2 * x[:, 1]
            J[:, 4, 3] = 2 * x[:, 3] / Om**2
            J[:, 4, 4] = -2 * x[:, 3] ** 2 / Om**3
            bad = ~np.all(np.isfinite(J), axis=(1, 2)) | ~np.all(np.isfinite(g), axis=1)
            J[bad] = np.eye(5)
            g[bad] = 0
            d = np.linalg.solve(J, -g[:, :, None])[:, :, 0]
            scale = np.maximum(np.abs(x).max(axis=1), 1e-12)
            lim = np.minimum(1.0, 0.2 / np.maximum(np.abs(d[:, :4]).max(axis=1) / scale, 1e-300))
            lim = np.minimum(lim, 0.02 * Om / np.maximum(np.abs(d[:, 4]), 1e-300))
            x = x + lim[:, None] * d[:, :4]
            Om = Om + lim * d[:, 4]
            ok = ~bad & (np.abs(g[:, :4]).max(axis=1) < tol * scale) & (np.abs(d[:, 4]) < 1e-9 * Om)
            if ok.all():
                break
    return x, Om, ok


def _fold_guesses(frc: FRC, folds, A0, A):
    """Initial states and frequencies for the orbits at amplitudes ``A[n]`` around fold n: the
    harmonic-balance solutions of the same amplitude on the contiguous arc of the branch
    through the fold (wrapping on a closed curve), not other parts of the curve."""
    p = frc.params
    xs, Oms = [], []
    for n, s in enumerate(folds):
        b = frc.branches[s.branch]
        W = np.sqrt(b.r)
        k = int(np.argmin(np.abs(b.Omega - s.Omega) + np.abs(W - A0[n]) / A0[n]))
        m = b.Omega.size
        near = np.abs(b.Omega - s.Omega) <= 0.03 * s.Omega
        arc = [k]
        for step in (-1, 1):
            j = k
            for _ in range(300):
                j += step
                if b.closed:
                    j %= m
                elif not 0 <= j < m:
                    break
                if not near[j]:
                    break
                arc.append(j)
        arc = np.array(arc)
        seg_W, seg_O, seg_r = W[arc], b.Omega[arc], b.r[arc]
        for a in A[n]:
            j = int(np.argmin(np.abs(seg_W - a)))
            xs.append(initial_state(seg_O[j], seg_r[j], p))
            Oms.append(seg_O[j])
    return np.array(xs).reshape(-1, 4), np.array(Oms)


def refine_folds(frc: FRC, *, steps: int = 128, rounds: int = 5, spread: float = 0.06) -> list[SpecialPoint]:
    """Folds of the periodic-orbit family (a real multiplier through +1) near each slow-flow fold.

    For each fold the orbits are found at five amplitudes A around the harmonic-balance
    fold (see :func:`_fold_newton`); the extremum of Ω(A) is located by fitting a parabola
    to the samples and re-centring the samples on its vertex with half the spread, for
    ``rounds`` rounds. All folds are processed in one batch per round.
    """
    p = frc.params
    folds = [s for s in frc.special_points if s.kind == "fold" and s.method == "slow_flow"]
    if not folds:
        return []
    offs = np.linspace(-1, 1, 5)
    A0 = np.array([np.sqrt(s.r) for s in folds])
    centre, width = A0.copy(), spread * A0
    result = [None] * len(folds)

    def guesses(A):
        return _fold_guesses(frc, folds, A0, A)

    x_prev = None
    for rd in range(rounds):
        A = centre[:, None] + width[:, None] * offs[None, :]
        if x_prev is None:
            xg, Og = guesses(A)
        else:
            xg, Og = x_prev
        x, Om, ok = _fold_newton(xg, Og, A.ravel(), p, steps)
        Om = Om.reshape(len(folds), 5)
        ok = ok.reshape(len(folds), 5)
        x = x.reshape(len(folds), 5, 4)
        new_centre = centre.copy()
        for n in range(len(folds)):
            if ok[n].sum() < 3:
                continue
            c2, c1, c0 = np.polyfit(A[n][ok[n]], Om[n][ok[n]], 2)
            if c2 == 0:
                continue
            vertex = -c1 / (2 * c2)
            vertex = float(np.clip(vertex, A[n].min() - width[n], A[n].max() + width[n]))
            # converged: the last round's parabola rests on at least three converged orbits
            result[n] = (float(np.polyval([c2, c1, c0], vertex)), vertex, rd == rounds - 1,
                         float(width[n]))
            new_centre[n] = vertex
        centre = new_centre
        width = width / 2
        # warm starts for the next round: the converged orbits (nearest amplitude)
        xs, Oms = [], []
        for n in range(len(folds)):
            for a in centre[n] + width[n] * offs:
                j = int(np.argmin(np.abs(A[n] - a) + 1e9 * ~ok[n])) if ok[n].any() else 2
                xs.append(x[n, j] if ok[n].any() else guesses(A)[0][n * 5 + j])
                Oms.append(Om[n, j] if ok[n].any() else folds[n].Omega)
        x_prev = (np.array(xs), np.array(Oms))
    out = []
    for s, res in zip(folds, result):
        if res is None:
            out.append(SpecialPoint("fold", "floquet", float("nan"), float("nan"), s.branch, converged=False,
                                    note="no periodic orbits found near the harmonic-balance fold"))
            continue
        Om_f, A_f, ok, w = res
        if abs(Om_f - s.Omega) > 0.05 * s.Omega or abs(A_f - np.sqrt(s.r)) > 0.5 * np.sqrt(s.r):
            # a vertex far from the harmonic-balance fold is another part of the orbit family
            out.append(SpecialPoint("fold", "floquet", float("nan"), float("nan"), s.branch, converged=False,
                                    note="orbit family did not turn near the harmonic-balance fold"))
            continue
        out.append(SpecialPoint("fold", "floquet", Om_f, A_f**2, s.branch, converged=ok,
                                note="" if ok else "some orbits near the fold did not converge"))
    return out
