"""Small numerical kernels shared by the analytical model and the simulators.

One copy each of: the real roots of a cubic in closed form (the amplitude relation's cubic
in W², the static sag of the attachment), the classical Runge–Kutta step (Floquet
shooting of Eq. (A.1, A.2), the Drake period map and its variational equations) and the
robust standard deviation of a sample (the noise of measured sweeps and tap tests).
Nothing here knows about rigs; everything works elementwise on numpy arrays.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np


def real_cubic_roots(a2, a1, a0) -> np.ndarray:
    """Real roots of x³ + a2 x² + a1 x + a0 (vectorised): an array (..., 3), NaN-padded.

    Trigonometric form where the discriminant gives three real roots, Cardano's where it
    gives one (then in column 0). Roots are not sorted and not polished: callers that need
    full precision near a double root polish them on their own polynomial.
    """
    a2, a1, a0 = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (a2, a1, a0)))
    shift = a2 / 3
    P = a1 - a2 * shift  # depressed cubic t³ + P t + Q, x = t - a2/3
    Q = 2 * shift**3 - a1 * shift + a0
    disc = (Q / 2) ** 2 + (P / 3) ** 3
    out = np.full(a2.shape + (3,), np.nan)
    three = disc < 0
    with np.errstate(invalid="ignore", divide="ignore"):
        # three real roots: t = 2 sqrt(-P/3) cos(φ/3 - 2πk/3)
        m = 2 * np.sqrt(-P[three] / 3)
        arg = np.clip(3 * Q[three] / (P[three] * m), -1.0, 1.0)
        phi = np.arccos(arg)
        for k in range(3):
            out[three, k] = m * np.cos(phi / 3 - 2 * np.pi * k / 3) - shift[three]
        one = ~three
        sq = np.sqrt(disc[one])
        t = np.cbrt(-Q[one] / 2 + sq) + np.cbrt(-Q[one] / 2 - sq)
        out[one, 0] = t - shift[one]
    return out


def _axpy(x, a, y):
    """x + a y for arrays or tuples of arrays (a state and its variations); ``a`` may be a
    tuple of the same length (a step broadcast differently against each component)."""
    if isinstance(x, tuple):
        a = a if isinstance(a, tuple) else (a,) * len(x)
        return tuple(xi + ai * yi for xi, ai, yi in zip(x, a, y))
    return x + a * y


def _times(h, c: float):
    return tuple(c * hi for hi in h) if isinstance(h, tuple) else c * h


def rk4_step(f: Callable[[Any, Any], Any], x, h, s0, s_half, s1):
    """One classical Runge–Kutta step of x' = f(x, s).

    ``s0``, ``s_half`` and ``s1`` are what the right-hand side depends on besides the state
    at the start, the middle and the end of the step: the times t, t + h/2, t + h, or the
    values of a drive tabulated at those times. ``x`` is an array or a tuple of arrays (a
    state and its variational matrix integrated together, so that the Jacobian of the
    discrete map is exact); ``h`` is a step that broadcasts against the state (a batch of
    steps), or a tuple of such, one per component of a tuple state.
    """
    k1 = f(x, s0)
    k2 = f(_axpy(x, _times(h, 0.5), k1), s_half)
    k3 = f(_axpy(x, _times(h, 0.5), k2), s_half)
    k4 = f(_axpy(x, h, k3), s1)
    if isinstance(x, tuple):
        return _axpy(x, _times(h, 1.0 / 6.0), tuple(a + 2.0 * (b + c) + d
                                                   for a, b, c, d in zip(k1, k2, k3, k4)))
    return x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def complex_step_jacobian(fn: Callable[[dict], dict], x: dict, names=None) -> tuple[dict, dict]:
    """Derivatives of ``fn(x)`` (a dict of outputs) w.r.t. the inputs ``names`` of ``x``, by
    complex steps (exact to rounding: no subtraction, no step-size trade-off).

    Returns ``(absolute, elasticity)``, each ``{output: {input: value}}``: dy/dx, and
    d ln y / d ln x. Inputs may be numbers or arrays (elementwise: a batch of designs; the
    values are then arrays). Elasticities are taken at x(1 + ih); at an input of zero (an
    undamped rig) they are the limit x -> 0+ (taken at a vanishing positive x); where y = 0
    they are 0. ``fn`` must be built from arithmetic and numpy ufuncs (no ``math``
    functions, no comparisons on the inputs), elementwise in its inputs.
    """
    names = list(x) if names is None else list(names)
    h = 1e-30
    base = {k: np.asarray(v, dtype=float) + 0j for k, v in x.items()}
    y0 = fn(base)
    absolute = {y: {} for y in y0}
    elastic = {y: {} for y in y0}

    def out(v):
        v = np.asarray(v)
        return float(v) if v.ndim == 0 else v

    for n in names:
        xv = base[n].real
        step = np.where(xv != 0, h * np.abs(xv), h)
        ya = fn(base | {n: xv + 1j * step})
        at = np.where(xv != 0, xv, 1e-200)  # the limit x -> 0+ of a relative derivative
        yr = fn(base | {n: at * (1 + 1j * h)})
        for y in y0:
            absolute[y][n] = out(np.imag(ya[y]) / step)
            den = np.real(yr[y])
            with np.errstate(divide="ignore", invalid="ignore"):
                elastic[y][n] = out(np.where(den != 0, np.imag(yr[y]) / (h * den), 0.0))
    return absolute, elastic


__all__ = ["real_cubic_roots", "rk4_step", "complex_step_jacobian"]


def robust_sd(x) -> float:
    """1.4826 × the median absolute deviation from the median: the standard deviation of
    Gaussian data, unmoved by a minority of outliers or jumps."""
    x = np.asarray(x, dtype=float)
    return float(1.4826 * np.median(np.abs(x - np.median(x))))
