"""The bare shaker's linear model from its measured frequency response (paper, Section 4).

The paper: "The parameters of the linear system were obtained through a single DOF linear
fitting to the measured frequency response of the shaker alone." Here the measurement is a
stepped sine of the bare head's acceleration (the measured-sweep CSV of
:mod:`design.study.measured`, ``acc`` = the head's first-harmonic acceleration amplitude,
optional ``force_n`` and ``phase_deg``), and the model is the single-DOF oscillator
m_s ẍ + c_s ẋ + k_s x = F cos ωt, whose acceleration is

    a = F H(ω),   H(ω) = -ω² / (k_s - m_s ω² + i ω c_s),   a(t) = |a| cos(ωt + arg a).

Identifiability: |a| = ω² (F/m_s) / |ω_s² - ω² + 2iζ_s ω_s ω| depends on F and m_s only
through F/m_s, so the amplitudes (and phases) determine ω_s, ζ_s and F/m_s, and m_s, k_s,
c_s (N/m, N s/m) only when the force is known: from the ``force_n`` column (per step), a
given force amplitude, or a given m_s (then F is fitted). :func:`fit_shaker` refuses the
unidentifiable case and says so.

Method. Least squares on the complex log-ratio log(a_model/a_measured): its real part (log
amplitude) always, its imaginary part (phase, rad) when the file has ``phase_deg``; the free
parameters are the logarithms of m_s, k_s, c_s (and F), so they stay positive. A step marked
not settled has weight ``unsettled_weight``. With phases, the amplitude and phase residuals
are weighted by their own residual standard deviations (estimated by a first pass). The
start is the better of two estimates: the peak and half-power bandwidth of |a|/(F ω²)
(ω_s ≈ peak, ζ_s ≈ Δω/(2ω_s), k_s = 1/(2ζ_s max|X/F|)), and Levy's linear least squares on
|F ω²/a|² = k_s² + (c_s² - 2k_s m_s) ω² + m_s² ω⁴. 95 % confidence intervals from the
Jacobian at the solution: covariance s² (JᵀJ)⁻¹ of the log parameters, s² the residual
variance, Student t on N - p degrees of freedom; the intervals are symmetric in the
logarithm (so positive), and derived quantities (f_s, ζ_s, F/m_s: linear in the log
parameters) carry the exact linearised covariance.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .measured import MeasuredData

NAMES = ("mass", "stiffness", "damping", "force")
UNITS = {"mass": "kg", "stiffness": "N/m", "damping": "N s/m", "force": "N"}
UNSETTLED_WEIGHT = 0.3


# ----------------------------------------------------------------------------------------
# The model
# ----------------------------------------------------------------------------------------

def shaker_acceleration(f_hz, mass: float, stiffness: float, damping: float, force=1.0):
    """Complex first-harmonic acceleration of the bare head, m/s²: a = F H(ω) with
    H = -ω²/(k - mω² + iωc); a(t) = |a| cos(ωt + arg a) for the force F cos ωt."""
    w = 2 * np.pi * np.asarray(f_hz, dtype=float)
    return -np.asarray(force) * w * w / (stiffness - mass * w * w + 1j * w * damping)


@dataclass
class _Points:
    f_hz: np.ndarray
    acc: np.ndarray
    phase: np.ndarray | None  # rad
    force: np.ndarray | None  # N per step (force_n)
    weight: np.ndarray
    label: list[str]
    line: np.ndarray


def _points(data: MeasuredData, use_phase: bool, unsettled_weight: float) -> _Points:
    sw = data.sweeps
    has_force = all(s.force_n is not None for s in sw)
    has_phase = use_phase and all(s.phase_deg is not None for s in sw)
    return _Points(
        f_hz=np.concatenate([s.f_hz for s in sw]), acc=np.concatenate([s.acc for s in sw]),
        phase=np.radians(np.concatenate([s.phase_deg for s in sw])) if has_phase else None,
        force=np.concatenate([s.force_n for s in sw]) if has_force else None,
        weight=np.concatenate([np.where(s.settled, 1.0, unsettled_weight) for s in sw]),
        label=[s.label for s in sw for _ in range(s.n)],
        line=np.concatenate([s.lines if s.lines is not None else np.full(s.n, -1) for s in sw]))


def _wrap(x):
    return (x + np.pi) % (2 * np.pi) - np.pi


class _Problem:
    """Residuals and Jacobian in the free log parameters (the fixed ones held)."""

    def __init__(self, pts: _Points, free: list[str], fixed: dict[str, float]):
        self.pts, self.free, self.fixed = pts, free, fixed
        self.w = 2 * np.pi * pts.f_hz
        self.Fs = pts.force  # per step, or None
        self.scale = np.array([1.0, 1.0])  # residual std of (amplitude, phase)

    def full(self, theta) -> dict[str, float]:
        p = dict(self.fixed)
        p.update({n: math.exp(t) for n, t in zip(self.free, theta)})
        return p

    def log_ratio(self, theta):
        """log(a_model / a_measured), complex (phase part wrapped)."""
        p = self.full(theta)
        F = self.Fs if self.Fs is not None else p["force"]
        a = shaker_acceleration(self.pts.f_hz, p["mass"], p["stiffness"], p["damping"], F)
        r = np.log(np.abs(a) / self.pts.acc)
        ph = None if self.pts.phase is None else _wrap(np.angle(a) - self.pts.phase)
        return r, ph

    def residuals(self, theta):
        r, ph = self.log_ratio(theta)
        out = [self.pts.weight * r / self.scale[0]]
        if ph is not None:
            out.append(self.pts.weight * ph / self.scale[1])
        return np.concatenate(out)

    def jacobian(self, theta):
        p = self.full(theta)
        w = self.w
        D = p["stiffness"] - p["mass"] * w * w + 1j * w * p["damping"]
        # d log a / d log p for each parameter (log a = log F + 2 log ω + iπ - log D)
        d = {"force": np.ones_like(w, dtype=complex), "stiffness": -p["stiffness"] / D,
             "mass": p["mass"] * w * w / D, "damping": -1j * w * p["damping"] / D}
        cols = [d[n] for n in self.free]
        J = [np.column_stack([c.real for c in cols]) * (self.pts.weight / self.scale[0])[:, None]]
        if self.pts.phase is not None:
            J.append(np.column_stack([c.imag for c in cols])
                     * (self.pts.weight / self.scale[1])[:, None])
        return np.vstack(J)


# ----------------------------------------------------------------------------------------
# Start
# ----------------------------------------------------------------------------------------

def _half_power(f_hz, G) -> tuple[float, float] | None:
    """(ω_s, ζ_s) from the peak of G = |X|/F and its half-power points (one side if need be)."""
    order = np.argsort(f_hz)
    w, g = 2 * np.pi * f_hz[order], G[order]
    i = int(np.argmax(g))
    w0 = w[i]
    if 0 < i < w.size - 1:  # parabola through the three points around the peak, log G
        y = np.log(g[i - 1:i + 2])
        x = w[i - 1:i + 2]
        den = (x[0] - x[1]) * (x[0] - x[2]) * (x[1] - x[2])
        A = (x[2] * (y[1] - y[0]) + x[1] * (y[0] - y[2]) + x[0] * (y[2] - y[1])) / den
        B = (x[2]**2 * (y[0] - y[1]) + x[1]**2 * (y[2] - y[0]) + x[0]**2 * (y[1] - y[2])) / den
        if A < 0:
            w0 = float(np.clip(-B / (2 * A), x[0], x[2]))
    half = g[i] / math.sqrt(2)
    sides = []
    for rng in (range(i, 0, -1), range(i, w.size - 1)):
        for k in rng:
            k2 = k - 1 if rng.step < 0 else k + 1
            if g[k2] < half <= g[k]:
                t = (math.log(half) - math.log(g[k])) / (math.log(g[k2]) - math.log(g[k]))
                sides.append(abs(w[k] + t * (w[k2] - w[k]) - w0))
                break
    if not sides:
        return None
    bw = sum(sides) if len(sides) == 2 else 2 * sides[0]
    return w0, bw / (2 * w0)


def _starts(pts: _Points, free: list[str], fixed: dict[str, float]) -> list[tuple[str, dict]]:
    """Candidate starts (name, parameters): half-power bandwidth and Levy's linear fit."""
    w = 2 * np.pi * pts.f_hz
    F_known = pts.force if pts.force is not None else fixed.get("force")
    G = pts.acc / (w * w) / (F_known if F_known is not None else 1.0)  # 1/|D| (or F/|D|)
    out = []
    hp = _half_power(pts.f_hz, G)
    if hp is not None:
        w0, z0 = hp
        gmax = float(np.max(G))
        if F_known is not None:
            if "mass" in fixed:
                m = fixed["mass"]
                k = m * w0**2
            else:
                k = 1 / (2 * z0 * gmax)
                m = k / w0**2
            out.append(("half-power", {"mass": m, "stiffness": k,
                                       "damping": 2 * z0 * math.sqrt(k * m)}))
        else:
            m = fixed["mass"]
            k = m * w0**2
            out.append(("half-power", {"mass": m, "stiffness": k, "damping": 2 * z0 * m * w0,
                                       "force": gmax * 2 * z0 * k}))
    u = 1 / G**2  # = |D|² (F known) or |D|²/F²
    A = np.column_stack([np.ones_like(w), w**2, w**4]) / u[:, None]
    p0, p1, p2 = np.linalg.lstsq(A, np.ones_like(w), rcond=None)[0]
    if p0 > 0 and p2 > 0:
        if F_known is not None:
            k, m, F = math.sqrt(p0), math.sqrt(p2), 1.0
        else:
            m = fixed["mass"]
            F = m / math.sqrt(p2)
            k = F * math.sqrt(p0)
        c2 = F * F * p1 + 2 * k * m
        if c2 > 0:
            cand = {"mass": m, "stiffness": k, "damping": math.sqrt(c2)}
            if F_known is None:
                cand["force"] = F
            out.append(("linear (Levy)", cand))
    return out


# ----------------------------------------------------------------------------------------
# The fit
# ----------------------------------------------------------------------------------------

@dataclass
class ShakerFit:
    """Fitted bare-shaker parameters (SI) with 95 % intervals; see the module docstring."""

    params: dict[str, dict]  # name -> value, ci, unit, free, se_log
    derived: dict[str, dict]  # f_s_hz, zeta_s, force_over_mass: value, ci, unit
    correlation: dict  # names (free parameters), matrix (of their logarithms)
    residual_rms: float  # of log amplitude (≈ relative amplitude error)
    residual_rms_phase_deg: float | None
    points_used: int
    dof: int
    force_source: str  # "force_n", "given" or "fitted"
    start: str  # which start estimate the fit began from
    flagged: list[dict] = field(default_factory=list)  # points with |standardised r| > 4
    warnings: list[str] = field(default_factory=list)
    method: dict = field(default_factory=dict)
    source: str | None = None

    def value(self, name: str) -> float:
        return self.params[name]["value"]

    def to_json(self) -> dict:
        return {"params": self.params, "derived": self.derived, "correlation": self.correlation,
                "residual_rms": self.residual_rms,
                "residual_rms_phase_deg": self.residual_rms_phase_deg,
                "points_used": self.points_used, "dof": self.dof,
                "force_source": self.force_source, "start": self.start,
                "flagged": self.flagged, "warnings": self.warnings, "method": self.method,
                "source": self.source}


def _free_and_fixed(pts: _Points, mass, force) -> tuple[list[str], dict[str, float], str]:
    fixed: dict[str, float] = {}
    if pts.force is not None and force is not None:
        raise InputError("--force", force, "the data have a force_n column; give one or the "
                         "other")
    if mass is not None:
        fixed["mass"] = float(mass)
    if force is not None:
        fixed["force"] = float(force)
    if pts.force is not None:
        src = "force_n"
    elif force is not None:
        src = "given"
    elif mass is not None:
        src = "fitted"
    else:
        raise InputError("force", None,
                         "unknown: without a force_n column the acceleration determines only "
                         "F/m_s, ω_s and ζ_s (|a| = ω²(F/m_s)/|ω_s² - ω² + 2iζ_sω_sω|); give "
                         "force_n in the file, the force amplitude F, or the head mass m_s")
    free = [n for n in ("mass", "stiffness", "damping") if n not in fixed]
    if src == "fitted":
        free.append("force")
    return free, fixed, src


def check_known(name: str, v) -> None:
    """A given mass or force: positive and of a rig file's physical magnitude (--mass 1e300
    gave a fit of stiffness 4e304 and zeta_s 0)."""
    if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
        raise InputError(f"--{name}", v, f"must be a positive number ({UNITS[name]})")
    if v is not None:
        from ..rig import si_number

        si_number(f"--{name}", v, None, UNITS[name], positive=True)


def fit_shaker(data: MeasuredData, *, mass: float | None = None, force: float | None = None,
               use_phase: bool = True, unsettled_weight: float = UNSETTLED_WEIGHT) -> ShakerFit:
    """Fit m_s, k_s, c_s (and F) to a bare-shaker stepped sine; see the module docstring.

    ``mass`` (kg) or ``force`` (N, amplitude, when the file has no ``force_n``) fix that
    parameter; one of the force (column or value) and the mass must be known.
    """
    from scipy.optimize import least_squares

    check_known("mass", mass)
    check_known("force", force)
    pts = _points(data, use_phase, unsettled_weight)
    free, fixed, fsrc = _free_and_fixed(pts, mass, force)
    n_res = pts.f_hz.size * (2 if pts.phase is not None else 1)
    if n_res <= len(free) + 1:
        raise InputError("DATA", data.source, f"has {pts.f_hz.size} points; fitting "
                         f"{', '.join(free)} needs more than {len(free) + 1} residuals")
    prob = _Problem(pts, free, fixed)
    starts = _starts(pts, free, fixed)
    if not starts:
        raise InputError("DATA", data.source, "shows no resonance peak with a half-power point "
                         "and no linear estimate: the sweep must span the shaker's resonance")
    best = None
    for name, p in starts:
        th = np.log([p[n] for n in free])
        cost = 0.5 * float(np.sum(prob.residuals(th) ** 2))
        if best is None or cost < best[0]:
            best = (cost, name, th)
    _, start_name, th = best
    for _ in range(2 if pts.phase is not None else 1):
        sol = least_squares(prob.residuals, th, jac=prob.jacobian, method="lm", xtol=1e-14,
                            ftol=1e-14, gtol=1e-14, max_nfev=2000)
        th = sol.x
        if pts.phase is not None:  # weight amplitude and phase by their own scatter
            r, ph = prob.log_ratio(th)
            frac = 1 - len(free) / n_res
            sw = np.sum(pts.weight**2)
            prob.scale = np.array([math.sqrt(np.sum((pts.weight * r) ** 2) / (sw * frac)),
                                   math.sqrt(np.sum((pts.weight * ph) ** 2) / (sw * frac))])
    return _result(prob, th, fsrc, start_name, data)


def _derived(p: dict, C: np.ndarray, tq: float, force_val: float, fsrc: str) -> dict:
    """f_s, ζ_s (and F/m_s): exp of linear combinations of the log parameters, whose
    covariance g C gᵀ is exact in the linearisation."""
    out = {}
    combos = {"f_s_hz": (0.5 * math.log(p["stiffness"] / p["mass"]) - math.log(2 * math.pi),
                         [-0.5, 0.5, 0, 0], "Hz"),
              "zeta_s": (math.log(p["damping"] / 2) - 0.5 * math.log(p["stiffness"] * p["mass"]),
                         [-0.5, -0.5, 1, 0], "-")}
    if fsrc != "force_n":
        combos["force_over_mass"] = (math.log(force_val / p["mass"]), [-1, 0, 0, 1], "N/kg")
    for n, (lv, g, unit) in combos.items():
        g = np.array(g, dtype=float)
        se = math.sqrt(max(float(g @ C @ g), 0.0))
        v = math.exp(lv)
        out[n] = {"value": v, "ci": [v * math.exp(-tq * se), v * math.exp(tq * se)], "unit": unit}
    return out


def _flagged(prob: _Problem, r, ph, s2: float) -> list[dict]:
    """Points more than 4 standard deviations off the fit (amplitude or phase)."""
    pts = prob.pts
    z = np.abs(pts.weight * r) / (prob.scale[0] * math.sqrt(s2))
    big = np.abs(r) > 1e-6  # below 1 ppm a residual is rounding, not an outlier
    if ph is not None:
        z = np.maximum(z, np.abs(pts.weight * ph) / (prob.scale[1] * math.sqrt(s2)))
        big |= np.abs(ph) > 1e-6
    return [{"sweep": pts.label[i], "f_hz": float(pts.f_hz[i]), "line": int(pts.line[i]),
             "standardised_residual": float(z[i])} for i in np.flatnonzero((z > 4) & big)]


def _result(prob: _Problem, th, fsrc: str, start: str, data: MeasuredData) -> ShakerFit:
    from scipy.stats import t as student

    pts, free = prob.pts, prob.free
    res = prob.residuals(th)
    J = prob.jacobian(th)
    dof = res.size - len(free)
    s2 = float(res @ res) / dof
    warnings = []
    JtJ = J.T @ J
    if np.linalg.cond(JtJ) > 1e14:
        warnings.append("the Jacobian is (nearly) singular: the data do not determine the "
                        "free parameters separately")
        cov_free = np.full((len(free), len(free)), np.inf)
    else:
        cov_free = s2 * np.linalg.inv(JtJ)
    tq = float(student.ppf(0.975, dof))
    p = prob.full(th)
    idx = {n: i for i, n in enumerate(free)}
    # covariance of (log m, log k, log c, log F); fixed parameters have none
    C = np.zeros((4, 4))
    for a, na in enumerate(NAMES):
        for b, nb in enumerate(NAMES):
            if na in idx and nb in idx:
                C[a, b] = cov_free[idx[na], idx[nb]]
    force_val = p.get("force")
    if force_val is None:  # per-step force_n: the median is the test's force amplitude
        force_val = float(np.median(pts.force))
    params = {}
    for a, n in enumerate(NAMES):
        v = force_val if n == "force" else p[n]
        se = math.sqrt(C[a, a]) if n in idx else 0.0
        params[n] = {"value": v, "ci": [v * math.exp(-tq * se), v * math.exp(tq * se)],
                     "unit": UNITS[n], "free": n in idx, "se_log": se,
                     "source": "fitted" if n in idx else
                     ("median of force_n" if n == "force" and fsrc == "force_n" else "given")}
    derived = _derived(p, C, tq, force_val, fsrc)
    sd = np.sqrt(np.diag(cov_free))
    corr = cov_free / np.outer(sd, sd) if np.all(np.isfinite(sd)) else cov_free
    r, ph = prob.log_ratio(th)
    flagged = _flagged(prob, r, ph, s2)
    if flagged:
        warnings.append(f"{len(flagged)} point(s) more than 4 standard deviations off the fit "
                        "(outliers?): see 'flagged'")
    order = np.argsort(pts.f_hz)
    g = pts.acc[order]
    if int(np.argmax(g)) in (0, g.size - 1):
        warnings.append("the largest amplitude is at the edge of the data: the sweep does not "
                        "bracket the resonance, so the fit extrapolates")
    return ShakerFit(
        params=params, derived=derived,
        correlation={"names": free, "matrix": corr.tolist(), "of": "log parameters"},
        residual_rms=float(math.sqrt(np.mean(r**2))),
        residual_rms_phase_deg=None if ph is None else float(math.degrees(math.sqrt(np.mean(ph**2)))),
        points_used=int(pts.f_hz.size), dof=int(dof), force_source=fsrc, start=start,
        flagged=flagged, warnings=warnings, source=data.source,
        method={"model": "single-DOF a = -ω²F/(k_s - m_sω² + iωc_s) (paper, Section 4)",
                "residuals": "log amplitude" + (" and phase (rad), each weighted by its own "
                                                "residual scatter" if ph is not None else ""),
                "unsettled_weight": float(prob.pts.weight.min()) if np.any(prob.pts.weight < 1)
                else None,
                "ci": "95 %, Jacobian covariance s²(JᵀJ)⁻¹ of the log parameters, Student t "
                      f"on {dof} degrees of freedom, symmetric in the logarithm"})


# ----------------------------------------------------------------------------------------
# The shaker file
# ----------------------------------------------------------------------------------------

def shaker_toml(fit: ShakerFit, base=None, *, name: str | None = None,
                comments: list[str] = ()) -> str:
    """The fitted shaker as a shaker file (:func:`design.study.catalogue.load_shaker`).

    ``base`` (a :class:`~design.study.catalogue.ShakerSpec`): its ``[rating]`` and its test
    force F are kept (the force is the planned isola test's, not the bare-shaker test's);
    without it F is the bare-shaker test's force (given, fitted or the median of force_n).
    """
    force = base.shaker.force if base is not None else fit.value("force")
    nm = name or (f"{base.name} (m_s, k_s, c_s fitted)" if base is not None else "fitted shaker")
    p = {n: fit.params[n] for n in NAMES}

    def ci(n):
        lo, hi = p[n]["ci"]
        return f"95 % interval {lo:.4g} .. {hi:.4g}" if p[n]["free"] else p[n]["source"]

    lines = [f"# {c}" for c in comments]
    lines += [f"name = {_toml_str(nm)}", "", "[shaker]",
              f"mass = {fit.value('mass')!r}  # m_s, kg ({ci('mass')})",
              f"stiffness = {fit.value('stiffness')!r}  # k_s, N/m ({ci('stiffness')})",
              f"damping = {fit.value('damping')!r}  # c_s, N s/m ({ci('damping')})",
              f"force = {force!r}  # F, N (" + ("kept from the base shaker file" if base is not None
                                               else ci("force")) + ")"]
    if base is not None and (base.rated_force is not None or base.stroke is not None):
        lines += ["", "[rating]  # kept from the base shaker file"]
        if base.rated_force is not None:
            lines.append(f"force = {base.rated_force!r}  # N, rated sine force (peak)")
        if base.stroke is not None:
            lines.append(f"stroke = {base.stroke!r}  # m, displacement amplitude limit")
    return "\n".join(lines) + "\n"


def _toml_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def shaker_file_text(path: str | Path, fit: ShakerFit, *, base=None, prov: dict | None = None,
                     protect: tuple = ()) -> tuple[str, Any]:
    """(text, :class:`ShakerSpec`) of the fitted shaker file for ``path``, validated by the
    shaker-file reader (a fitted force above the base's rated force is refused there);
    never one of the ``protect`` inputs. Nothing is written."""
    import json

    from .catalogue import shaker_from_dict

    path = Path(path)
    for q in protect:
        if q is not None and Path(q).exists() and path.exists() and path.resolve() == Path(q).resolve():
            raise InputError("--out", str(path), "is an input file; give a new file name")
    comments = ["Shaker fitted to a bare-shaker stepped sine (design.study.fit_shaker)."]
    if prov is not None:
        comments += json.dumps(prov).splitlines()
    text = shaker_toml(fit, base, comments=comments)
    return text, shaker_from_dict(tomllib.loads(text), name=path.stem, source=str(path))


def write_shaker_file(path: str | Path, fit: ShakerFit, *, base=None, prov: dict | None = None,
                      protect: tuple = ()) -> Any:
    """Write the fitted shaker file atomically (:func:`shaker_file_text`, then the write);
    returns the :class:`ShakerSpec`."""
    from ..io import atomic_write_text

    text, spec = shaker_file_text(path, fit, base=base, prov=prov, protect=protect)
    atomic_write_text(path, text)
    return spec


__all__ = ["ShakerFit", "fit_shaker", "shaker_acceleration", "shaker_toml", "shaker_file_text",
           "write_shaker_file", "check_known"]
