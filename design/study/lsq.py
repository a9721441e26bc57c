"""Bounded, robust nonlinear least squares for the fits of measured data: a screen of the
box, local fits from its best points, and profile-likelihood intervals.

Used by :mod:`design.study.identify` (stepped sines) and :mod:`design.study.jumpfit`
(jump frequencies). Parameters are x = ln(value/nominal) in a box; an objective provides
``residuals(x)`` (a vector) and ``used(x)`` (which residuals are data). The solver is
scipy.optimize.least_squares (trust region reflective, finite-difference Jacobian).

Intervals (:func:`intervals`): the Jacobian's, ±t·sqrt(diag(s² (JᵀJ)⁻¹)) with J the loss-
scaled Jacobian at the solution, and the profile likelihood's, where χ² = 2·cost/s² (the
other parameters refitted) has risen by t²(0.975, dof) (or χ²₁(0.95) = 3.84 when s is
known). s² is the residual variance over the inliers (:func:`robust_variance`) unless given.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..errors import InputError
from ..rig import Rig
from .inputs import default_params, model_inputs, resolve_input

# the default box: (low, high) factors on the nominal value
BOX = {"attachment.stretch": (0.5, 2.0),  # the free length's: on its pre-stretch (parse_box)
       "attachment.damping": (0.2, 5.0), "shaker.force": (0.5, 2.0),
       "shaker.damping": (0.5, 2.0), "shaker.stiffness": (0.8, 1.25),
       "attachment.line_modulus": (0.5, 2.0), "attachment.mass": (0.8, 1.25),
       "shaker.mass": (0.8, 1.25)}
DEFAULT_BOX = (0.5, 2.0)
LOSSES = ("soft_l1", "huber", "linear")
# a profile point's refit of the other inputs: loose (near the minimum the cost is flat in
# them), but not so loose that it stops short in a valley that runs along a step of the cost
# (6 evaluations left such a profile's end 4 % short, 10 within 0.5 %); where it ends on a
# plateau (Δχ² above PLATEAU x the threshold) it is tried again from points near the last
# inside point (TRACK_LEVELS) and, with two or more others, from the best of PROFILE_SCAN
# points spread over the others' standard errors (x SCAN_SE)
PROFILE_REFIT = (1e-5, 10)  # (tolerance, evaluations)
PROFILE_SCAN = 8
SCAN_SE = 4.0
PLATEAU = 4.0
# the scans near a point (a refit's start, the fit's polish): each component moved by
# ±width·2^-k, k = TRACK_LEVELS..1
TRACK_LEVELS = 6
# a profile point this far below x̂ in Δχ² means x̂ was not the minimum: the fit is polished
# from that point and the intervals start again (at most RESTARTS times); the polish takes
# a scanned point that is lower by POLISH_GAIN in Δχ²
BETTER = 0.3
RESTARTS = 2
POLISH_GAIN = 0.01
POLISH_ROUNDS = 3


def resolve_params(rig: Rig, names: Sequence[str] | str | None, data=None,
                   flag: str = "--params") -> list[str]:
    """Canonical input names of ``names`` (a list or "a,b,c"; None: the rig's
    :func:`~design.study.inputs.default_params`); each once; not the force when the data
    have a ``force_n`` column (it is measured, not fitted)."""
    if names is None:
        names = default_params(rig)
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",") if n.strip()]
    if not names:
        raise InputError(flag, names, "give at least one input to fit, e.g. stretch")
    out = []
    for n in names:
        c = resolve_input(rig, n, flag)
        if c in out:
            raise InputError(flag, n, "is named twice")
        out.append(c)
    if data is not None and "shaker.force" in out and all(s.force_n is not None for s in data.sweeps):
        raise InputError(flag, "force", "is measured (the file has a force_n column, used per "
                         "point); remove it from --params")
    return out


def parse_box(rig: Rig, names: list[str], box: dict | None) -> dict[str, tuple[float, float]]:
    """The search box (SI) of each fitted input: ``box`` {name: (lo, hi)} or the defaults
    (:data:`BOX` factors on the nominal value)."""
    nominal = model_inputs(rig)
    out = {}
    given = {resolve_input(rig, k, "--box"): v for k, v in (box or {}).items()}
    for n in names:
        v0 = nominal[n]
        if n in given:
            lo, hi = (float(x) for x in given[n])
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
                raise InputError("--box", f"{n}={lo}:{hi}", "must be 0 < LO < HI (SI units)")
        elif n == "attachment.free_length":
            # direct lines: the pre-stretch e = l - l0 between half and twice the file's, as
            # the wrapped stretch (±1 % of l0 was ±110 e on the Table 1 rig: slack lines)
            e = rig.attachment.length - v0
            lo, hi = rig.attachment.length - 2.0 * e, rig.attachment.length - 0.5 * e
        else:
            f0, f1 = BOX.get(n, DEFAULT_BOX)
            lo, hi = v0 * f0, v0 * f1
        out[n] = (lo, hi)
    for k in given:
        if k not in names:
            raise InputError("--box", k, f"is not fitted (--params {','.join(names)})")
    return out


def _rho_soft_l1(z):
    return 2.0 * (np.sqrt(1.0 + z) - 1.0)


def value_of(v0: float, x: float | None) -> float | None:
    """v0 e^x, with x clipped to ±50 (a Jacobian interval of a parameter the data do not see
    can be astronomically wide); None stays None."""
    return None if x is None else float(v0 * math.exp(min(max(x, -50.0), 50.0)))


def robust_cost(r: np.ndarray, f: float, loss: str) -> float:
    """least_squares' cost 0.5 Σ f² ρ((r/f)²) of a residual vector."""
    z = (r / f) ** 2
    if loss == "linear":
        rho = z
    elif loss == "huber":
        rho = np.where(z <= 1, z, 2 * np.sqrt(z) - 1)
    else:
        rho = _rho_soft_l1(z)
    return float(0.5 * f * f * np.sum(rho))


class Solver:
    """Local fits, the screen and the profiles on one objective (the fixed settings)."""

    def __init__(self, obj, lb, ub, f_scale: float, loss: str, diff_step: float = 1e-6):
        self.obj, self.lb, self.ub, self.f, self.loss = obj, np.asarray(lb), np.asarray(ub), f_scale, loss
        self.diff_step = diff_step

    def cost(self, x) -> float:
        return robust_cost(self.obj.residuals(x), self.f, self.loss)

    def local(self, x0, free=None, fixed=None, tol: float = 1e-8, max_nfev: int = 200):
        """Least squares from x0 over the ``free`` components (all by default); the others
        held at ``fixed``. Returns (x, cost, jac of the free components)."""
        from scipy.optimize import least_squares

        n = self.lb.size
        free = np.arange(n) if free is None else np.asarray(free, dtype=int)
        base = np.array(x0 if fixed is None else fixed, float)

        def full(y):
            x = base.copy()
            x[free] = y
            return x

        if free.size == 0:
            x = full(np.array([]))
            return x, self.cost(x), np.zeros((self.obj.w.size, 0))
        y0 = np.clip(np.asarray(x0, float)[free], self.lb[free] + 1e-12, self.ub[free] - 1e-12)
        lo, hi = self.lb[free], self.ub[free]

        def fun(y):
            return self.obj.residuals(full(y))

        def jac(y):
            """Forward differences with the absolute step ``diff_step`` in x = ln(value)
            (backward at the upper bound): scipy's relative steps vanish at x = 0."""
            f0 = fun(y)
            J = np.empty((f0.size, y.size))
            for i in range(y.size):
                h = self.diff_step if y[i] + self.diff_step <= hi[i] else -self.diff_step
                yy = y.copy()
                yy[i] += h
                J[:, i] = (fun(yy) - f0) / h
            return J

        res = least_squares(fun, y0, jac=jac, bounds=(lo, hi), loss=self.loss, f_scale=self.f,
                            xtol=tol, ftol=tol, gtol=tol, max_nfev=max_nfev)
        return full(res.x), float(res.cost), res.jac

    def jacobian(self, x) -> np.ndarray:
        """The Jacobian at x for the intervals, scaled by the robust loss as least_squares'
        ``jac`` is: each column the forward or the backward difference (step ``diff_step``),
        whichever is smaller. A fit often ends within a step of an edge of the cost (it is
        pulled there), and the difference across the edge is the step's height over 1e-6:
        on two noisy Table 3 fits the stretch's backward column was 1.8e6 against a forward
        14.7, which would have made its standard error 1e5 times too small."""
        x = np.asarray(x, float)
        f0 = self.obj.residuals(x)
        J = np.empty((f0.size, x.size))
        h = self.diff_step
        for j in range(x.size):
            cols = []
            for sgn in (1.0, -1.0):
                y = x.copy()
                y[j] += sgn * h
                if self.lb[j] <= y[j] <= self.ub[j]:
                    cols.append((self.obj.residuals(y) - f0) / (sgn * h))
            cols = [c for c in cols if np.all(np.isfinite(c))] or cols
            if not cols:  # a box narrower than the step: to its farther bound
                y = x.copy()
                y[j] = self.ub[j] if self.ub[j] - x[j] >= x[j] - self.lb[j] else self.lb[j]
                cols.append((self.obj.residuals(y) - f0) / (y[j] - x[j]))
            J[:, j] = min(cols, key=lambda c: float(np.linalg.norm(c)))
        return J * self._loss_scale(f0)[:, None]

    def _loss_scale(self, f) -> np.ndarray:
        """sqrt(ρ' + 2 z ρ''), z = (f / f_scale)²: least_squares' scaling of the Jacobian's
        rows for the robust loss (at least machine epsilon under the root)."""
        if self.loss == "linear":
            return np.ones_like(f)
        z = (f / self.f) ** 2
        if self.loss == "soft_l1":
            t = 1.0 + z
            r1, r2 = t ** -0.5, -0.5 * t ** -1.5
        else:  # huber
            small = z <= 1
            with np.errstate(divide="ignore"):
                r1 = np.where(small, 1.0, z ** -0.5)
                r2 = np.where(small, 0.0, -0.5 * z ** -1.5)
        return np.sqrt(np.maximum(r1 + 2.0 * r2 * z, np.finfo(float).eps))

    def scan_free(self, centre, free, spread, n: int | None = None) -> list[np.ndarray]:
        """Points that are ``centre`` with the ``free`` components spread over centre ±
        ``spread``, centre and points within the box: the ``n`` (default
        :data:`PROFILE_SCAN`) cell centres of a grid for one component, a scrambled Sobol'
        sample (seed 0) of 2^ceil(log2 n) points for several."""
        n = PROFILE_SCAN if n is None else n
        free = np.asarray(free, dtype=int)
        c = np.asarray(centre, float).copy()
        c[free] = np.clip(c[free], self.lb[free], self.ub[free])
        lo = np.maximum(c[free] - spread, self.lb[free])
        hi = np.minimum(c[free] + spread, self.ub[free])
        if free.size == 1:
            u = ((np.arange(n) + 0.5) / n)[:, None]
        else:
            from scipy.stats import qmc

            u = qmc.Sobol(free.size, scramble=True, seed=0).random(2 ** math.ceil(math.log2(n)))
        X = np.repeat(c[None, :], len(u), axis=0)
        X[:, free] = lo + u * (hi - lo)
        return list(X)

    def scan_near(self, centre, free, width, levels: int = TRACK_LEVELS) -> list[np.ndarray]:
        """Points that are ``centre`` with one ``free`` component at a time moved by
        ±width·2^-k, k = levels..1 (nearest first), within the box."""
        c = np.asarray(centre, float)
        out = []
        for k in range(levels, 0, -1):
            for n, j in enumerate(np.asarray(free, dtype=int)):
                for sgn in (-1.0, 1.0):
                    x = c.copy()
                    x[j] = min(max(c[j] + sgn * width[n] * 2.0 ** -k, self.lb[j]), self.ub[j])
                    if x[j] != c[j]:
                        out.append(x)
        return out

    def widths(self, se, comps=None, clip: bool = True) -> np.ndarray:
        """SCAN_SE standard errors ``se`` of the components ``comps`` (all by default), at
        most their box (``clip``); the whole box for one the Jacobian does not see (a
        variance that is zero or not finite, from the pinv of a singular JᵀJ)."""
        box = self.ub - self.lb if comps is None else (self.ub - self.lb)[comps]
        se = np.asarray(se, float)
        seen = np.isfinite(se) & (se > 0)
        w = SCAN_SE * np.where(seen, se, 0.0)
        return np.where(seen, np.minimum(w, box) if clip else w, box)

    def polish(self, x, jac, s2: float | None = None, rounds: int = POLISH_ROUNDS):
        """(x, jac, moves): x moved off the edge of a step of the cost. A stepped-sine fit's
        local solver ends where the smooth part pulls it, which is often just across a step
        from a lower cost (one measured point on the wrong branch, its residual capped by
        the robust loss): the gradient does not see the step. So: the costs at the points
        of :meth:`scan_near` (widths :meth:`widths`), and a refit from the lowest if it is lower by POLISH_GAIN
        in Δχ²; ``rounds`` times at most."""
        x = np.asarray(x, float)
        moves = 0
        for _ in range(rounds):
            c0 = self.cost(x)
            var = s2 if s2 is not None else robust_variance(
                self.obj.residuals(x)[self.obj.used(x)], x.size)[0]
            se = np.sqrt(np.maximum(np.diag(var * np.linalg.pinv(jac.T @ jac)), 0.0))
            best, cbest = None, c0
            for y in self.scan_near(x, np.arange(x.size), self.widths(se)):
                c = self.cost(y)
                if c < cbest:
                    best, cbest = y, c
            if best is None or 2.0 * (c0 - cbest) / var <= POLISH_GAIN:
                break
            y, cy, _ = self.local(best)
            if not cy < c0:
                break
            x, jac, moves = y, self.jacobian(y), moves + 1
        return x, jac, moves

    def screen(self, n: int, seed: int) -> list[tuple[float, np.ndarray]]:
        """Costs at the nominal point and at a scrambled Sobol' sample of the box, best first."""
        from scipy.stats import qmc

        d = self.lb.size
        m = int(2 ** math.ceil(math.log2(max(2, n))))
        u = qmc.Sobol(d, scramble=True, seed=seed).random(m)
        X = np.vstack([np.clip(np.zeros(d), self.lb, self.ub), self.lb + u * (self.ub - self.lb)])
        return sorted(((self.cost(x), x) for x in X), key=lambda t: t[0])


def distinct_starts(screened, k: int, lb, ub) -> list[np.ndarray]:
    """The ``k`` best screened points at least a fifth of the box apart (in each box width)."""
    out: list[np.ndarray] = []
    w = np.maximum(np.asarray(ub) - np.asarray(lb), 1e-12)
    for _, x in screened:
        if all(np.max(np.abs(x - y) / w) > 0.2 for y in out):
            out.append(x)
        if len(out) >= k:
            break
    return out


def merge_solutions(sols: list[tuple[np.ndarray, float]], lb, ub) -> list[tuple[np.ndarray, float]]:
    """Local solutions, best first, those within 1e-3 of a box width of a better one dropped."""
    w = np.maximum(np.asarray(ub) - np.asarray(lb), 1e-12)
    out: list[tuple[np.ndarray, float]] = []
    for x, c in sorted(sols, key=lambda t: t[1]):
        if all(np.max(np.abs(x - y) / w) > 1e-3 for y, _ in out):
            out.append((x, c))
    return out


def robust_variance(r: np.ndarray, p: int) -> tuple[float, np.ndarray]:
    """(s², inliers): the residual variance over the inliers |r| ≤ 4 s0, s0 = 1.4826 MAD
    (so a few outliers neither inflate it nor, through the robust loss's weights, the
    intervals), N_in - p degrees of freedom; s² at least (1e-6)²."""
    s0 = 1.4826 * float(np.median(np.abs(r))) if r.size else 0.0
    inl = np.abs(r) <= 4 * max(s0, 1e-12)
    n = int(inl.sum())
    s2 = float(np.sum(r[inl] ** 2) / max(n - p, 1)) if n else float(np.mean(r * r))
    return max(s2, 1e-12), inl


def t95(dof: int) -> float:
    from scipy.stats import t

    return float(t.ppf(0.975, max(dof, 1)))


class _Lower(Exception):
    """A profile point below x̂ by BETTER in Δχ²: x̂ was not the minimum."""

    def __init__(self, x):
        super().__init__("a lower cost than the fit's")
        self.x = x


def _profile_end(sol: Solver, x_hat, i: int, side: int, s2: float, c_hat: float,
                 thresh: float, cov, iters: int = 12, lower: bool = False) -> float | None:
    """Where the profile of component ``i`` (the others refitted) rises by Δχ² = ``thresh``
    on ``side`` (+1 / -1) of x̂; None if it stays below inside the box. ``cov``: the
    Jacobian covariance of x̂ (its steps and where the others' refits look).

    The profile of a stepped-sine fit is piecewise smooth: it steps where a predicted jump
    crosses a measured frequency. So: outward steps (extrapolating sqrt(Δχ²), which is
    linear in the distance for a quadratic profile, by at most 4x) until Δχ² is above the
    threshold, then regula falsi (Illinois) on sqrt(Δχ²) - sqrt(threshold), which is
    secant-fast on a smooth profile and bisection-safe on a step, to 3 % of the distance.

    The cost's steps make the others' refit the delicate part: a local refit cannot leave a
    plateau beyond a step, where the gradient is zero. x̂ itself often lies against a step
    (the smooth part of the cost pulls across it), so a refit from x̂'s values, or from the
    last point's, can land on one and stay: the interval then shrank to x̂ on that side and
    missed the true value (3 of 6 noisy sweep sets of the Table 3 rig, and c₁'s ends were
    10 % narrow on the identify benchmark's Drake data; Δ's lower end 5x too close on the
    notebook's data, where the valley between two steps moved with x_i faster than the
    Jacobian predicts). So each refit starts from the lowest of: the last inside point's
    values (or the last refit's), their linear prediction x̂_j + (C_ji / C_ii) d, and the
    secant through the last two inside points. One that ends on a plateau (Δχ² above
    PLATEAU x the threshold) is tried again from the points near the last inside point's
    values (each other moved by ±2^-k of ±SCAN_SE standard errors, nearest first) and, with
    two or more others, from a scrambled scan around the linear prediction; only a scanned
    point off the plateaus is refitted. A plateau point is outside only provisionally: once
    an inside point has halved the distance to it, it is tried again from there. An end
    whose every point is outside (a step at x̂) stops at 1/64 of the first step.

    ``lower``: raise :class:`_Lower` at a point below x̂ by BETTER in Δχ².
    """
    bound = sol.ub[i] if side > 0 else sol.lb[i]
    free = [j for j in range(x_hat.size) if j != i]
    cov = np.asarray(cov, float)
    se = math.sqrt(max(float(cov[i, i]), 0.0))
    seen = free and math.isfinite(se) and se > 0
    slope = np.nan_to_num(cov[free, i] / cov[i, i] if seen else np.zeros(len(free)),
                          nan=0.0, posinf=0.0, neginf=0.0)
    sd = np.sqrt(np.maximum(np.diag(cov)[free], 0.0))
    spread = sol.widths(sd, free)
    # the last two inside points (d, x), x̂ at first: a refit starts from the last one's
    # values (or the last refit's, ``warm``, when that was outside), and their secant
    # predicts where a moving valley goes
    track = [(0.0, np.array(x_hat, float))]
    warm = None
    target = math.sqrt(thresh)

    def dchi2(cost):
        return 2.0 * (cost - c_hat) / s2

    def local(x, comps):
        return sol.local(x, free=comps, fixed=x, tol=PROFILE_REFIT[0],
                         max_nfev=PROFILE_REFIT[1])[:2]

    def refit(x):
        """The others refitted from x. With two or more of them, a refit that ends above
        the threshold but not on a plateau is continued one component at a time, then
        jointly again: one of them held at a step's edge makes every joint trust-region
        step that moves it across rejected, and the others stop with it."""
        xf, cost = local(x, free)
        if len(free) > 1 and thresh < dchi2(cost) <= PLATEAU * thresh:
            for j in free:
                xf, cost = local(xf, [j])
            xf, cost = local(xf, free)
        return xf, cost

    def predicted(d):
        """x̂ with x_i moved by d and the others along their linear prediction
        x̂_j + (C_ji / C_ii) d, within the box."""
        x = np.array(x_hat, float)
        x[i] = x_hat[i] + d
        x[free] = np.clip(x[free] + slope * d, sol.lb[free], sol.ub[free])
        return x

    def secant(d):
        """The others extrapolated along the last two inside points' secant, within the box."""
        (d0, x0), (d1, x1) = track
        x = x1 + (x1 - x0) * (d - d1) / (d1 - d0)
        x[i] = x_hat[i] + d
        x[free] = np.clip(x[free], sol.lb[free], sol.ub[free])
        return x

    def rescan(d, xf, cost):
        """(x, cost): the refit from the best scanned point of the others if that is
        lower, else the given refit. The points nearest the centre come first, and the
        first below the threshold ends the scan (a start in the valley is all it needs)."""
        near = track[-1][1].copy()
        near[i] = x_hat[i] + d
        pts = sol.scan_near(near, free, spread)
        # one other input: the points near the last inside one cover its range; several:
        # the scrambled scan adds joint moves (it cost 8 evaluations a plateau point, a
        # fifth of the benchmark fit's time, and found nothing more with one)
        if len(free) > 1:
            centre = np.array(x_hat, float)
            centre[i] = x_hat[i] + d
            centre[free] = centre[free] + slope * d
            scan = sol.scan_free(centre, free, spread)
            unit = sol.widths(sd, free, clip=False)  # nearest first, in standard errors
            scan.sort(key=lambda p: float(np.max(np.abs(p[free] - centre[free]) / unit)))
            pts += scan
        y, ycost = None, math.inf
        for p in pts:
            c = sol.cost(p)
            if c < ycost:
                y, ycost = p, c
            if dchi2(c) < thresh:
                break
        # a refit from a scanned point still on a plateau stays on it (the cost is flat
        # there): only one off the plateaus is refitted
        if ycost < cost and dchi2(ycost) <= PLATEAU * thresh:
            yf, ycost = refit(y)
            if ycost < cost:
                return yf, ycost
        return xf, cost

    def q(d):
        """sqrt(Δχ²) - target at x_i = x̂_i + d, the other components refitted."""
        nonlocal warm
        cands = []
        for y in (track[-1][1], warm):
            if y is None:
                continue
            x = y.copy()
            x[i] = x_hat[i] + d
            if not any(np.array_equal(x, c) for c in cands):
                cands.append(x)
        if free:
            for x in [predicted(d)] + ([secant(d)] if len(track) == 2 else []):
                if not any(np.array_equal(x, c) for c in cands):
                    cands.append(x)
        xf, cost = refit(min(cands, key=sol.cost) if free and len(cands) > 1 else cands[0])
        # every plateau point is scanned: a step's height is the same wherever it is met,
        # so a plateau cannot be told from another by its level (remembering the levels of
        # failed scans put the ends of a cliff-bounded valley 10-65 % of the way back to x̂)
        if free and dchi2(cost) > PLATEAU * thresh:
            xf, cost = rescan(d, xf, cost)
        if lower and dchi2(cost) < -BETTER:
            raise _Lower(xf)
        v = math.sqrt(max(dchi2(cost), 0.0)) - target
        if v < 0:  # inside points lie ever farther from x̂: the secant's d's differ
            warm = None
            track[:] = [track[-1], (d, xf)]
        else:
            warm = xf
        return v

    room = abs(bound - x_hat[i])
    if room <= 0:
        return None
    c = min(max(target * se if (math.isfinite(se) and se > 0) else 0.1 * room, 1e-12 * room),
            0.5 * room)
    # a point whose refit ends on a plateau may be a refit that did not find the valley: it
    # is outside only provisionally, and is tried again once an inside point has halved the
    # distance to it since it was last tried (each time after an inside point tried it
    # again at a cliff 0.3-0.6 away four times, 2 s of a 5 s end on the benchmark's data)
    plateau = math.sqrt(PLATEAU * thresh) - target
    a, fa = 0.0, -target
    b = fb = fb_raw = None
    gap = math.inf  # b - a when b was last tried
    retry, keep, width, grow = False, 0, math.inf, 4.0
    first = c
    for _ in range(2 * iters):
        if b is None:  # outward steps
            if a > 0:
                c = min(a * grow, room)
        elif retry:
            c, retry = b, False
        else:  # Illinois regula falsi on [a (inside), b (outside)], bisecting when a step
            if b - a <= 0.04 * b:  # did not halve the bracket (a step-like profile)
                break
            if a == 0 and b <= first / 64:  # above the threshold at once: a step at x̂
                break
            if b - a > 0.5 * width:
                c = 0.5 * (a + b)
            else:
                c = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
                c = min(max(c, a + 0.05 * (b - a)), b - 0.05 * (b - a))
            width = b - a
        fc = q(side * c)
        if b is not None and abs(fc) <= 0.03 * target:
            return float(x_hat[i] + side * c)
        if fc < 0:
            if b is not None and c == b:  # the retried point is inside: outward again
                b, keep, width = None, 0, math.inf
            a, fa = c, fc
            if b is None:
                if c >= room:
                    return None
                g = (target / (fc + target)) if fc + target > 1e-9 else 4.0
                grow = min(max(g, 1.5), 4.0)
            else:
                retry = fb_raw > plateau and b - a <= 0.5 * gap
                fb = fb / 2 if keep == 1 else fb
                keep = 1
        elif b is not None and c == b:  # the retried point is outside again
            fb = fb_raw = fc
            gap, keep = b - a, -1
        else:
            b, fb, fb_raw = c, fc, fc
            gap = b - a
            fa = fa / 2 if keep == -1 else fa
            keep = -1
    if b is None:
        return None
    return float(x_hat[i] + side * 0.5 * (a + b))


def at_estimate_notes(iv: dict, names: Sequence[str]) -> list[str]:
    """The notes for the profile ends that lie at the estimate (``iv["at_estimate"]``)."""
    return [f"the profile of {names[i]} rises past the threshold at once {side} the estimate: "
            "a step of the cost lies at the fit (or a valley the refits did not find), and "
            "that end of its interval is the estimate itself" for i, side in iv["at_estimate"]]


def intervals(sol: Solver, x_hat, jac, profile: bool, s2: float | None = None,
              restarts: int = RESTARTS, moved=None) -> dict:
    """Jacobian covariance, correlation and (optionally) profile-likelihood ends, in x.

    ``s2``: the residuals' known variance (then the normal quantile, Δχ² = 3.84); default
    the robust estimate with Student's t on the inliers' degrees of freedom.

    A profile that finds a cost below x̂'s (by BETTER in Δχ²) shows that x̂ was not the
    minimum: the fit is refitted and polished from there and everything computed again, up
    to ``restarts`` times. ``moved(x) -> x``, if given, is called with the refitted point
    before the intervals start again: the caller's state that depends on where the fit is
    (the anchor of the harmonic corrections, a jump fit's match of jumps) is brought there,
    and the fit it returns is used. ``out["x"]`` is the final x̂ (the caller's, if no
    restart) and ``out["restarts"]`` their number."""
    if profile and restarts > 0:
        try:
            return _intervals(sol, x_hat, jac, profile, s2, lower=True)
        except _Lower as low:
            x = sol.local(low.x)[0]
            x, jac, _ = sol.polish(x, sol.jacobian(x), s2)
            if moved is not None:
                x = moved(x)
                jac = sol.jacobian(x)
            out = intervals(sol, x, jac, profile, s2, restarts - 1, moved)
            out["restarts"] += 1
            return out
    return _intervals(sol, x_hat, jac, profile, s2, lower=False)


def _intervals(sol: Solver, x_hat, jac, profile: bool, s2: float | None, lower: bool) -> dict:
    r = sol.obj.residuals(x_hat)
    used = sol.obj.used(x_hat)
    p = x_hat.size
    n_used = int(used.sum())
    if s2 is None:
        s2, inl = robust_variance(r[used], p)
        dof = max(int(inl.sum()) - p, 1)
    else:
        dof = None
    JtJ = jac.T @ jac
    try:
        cov = s2 * np.linalg.inv(JtJ)
    except np.linalg.LinAlgError:
        cov = s2 * np.linalg.pinv(JtJ)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    tq = t95(dof) if dof is not None else 1.959963984540054
    out = {"s2": s2, "cov": cov, "se": se, "corr": corr, "t": tq, "dof": dof, "n_used": n_used,
           "jac_ci": [(x_hat[i] - tq * se[i], x_hat[i] + tq * se[i]) for i in range(p)],
           "profile": [None] * p, "x": np.asarray(x_hat, float), "restarts": 0,
           "at_estimate": []}
    if profile:
        c_hat = sol.cost(x_hat)
        for i in range(p):
            lo = _profile_end(sol, x_hat, i, -1, s2, c_hat, tq * tq, cov, lower=lower)
            hi = _profile_end(sol, x_hat, i, +1, s2, c_hat, tq * tq, cov, lower=lower)
            out["profile"][i] = (lo, hi)
            # an end within 2 % of the Jacobian's half-width: the profile rose past the
            # threshold at once, a step of the cost at x̂ (or a valley no refit found)
            near = 0.02 * tq * se[i] if math.isfinite(se[i]) and se[i] > 0 else 0.0
            for side, e in (("below", lo), ("above", hi)):
                if e is not None and abs(e - x_hat[i]) <= near:
                    out["at_estimate"].append((i, side))
    return out


