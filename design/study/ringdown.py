"""The attachment alone from a tap test: linear natural frequency and decay, hence k₁, c₁, Δ.

The test (issue 14, point 4): the shaker head is held still, the suspended tube is tapped,
and the accelerometer on it records the free decay a(t) (CSV: ``t_s``, ``acc`` in m/s² or
``acc_g`` in g; ``#`` comments). With the base fixed the attachment is a single-DOF
oscillator m z̈ + c₁ ż + k₁ z + k₃ z³ = 0 (the lines' exact law has the same expansion,
Eq. 4) and the accelerometer reads a = -z̈.

Model. A hardening attachment's frequency rises with amplitude, so a plain damped sinusoid
fitted to a large tap is biased (on the Table 3 rig from z₀ = 1 mm: k₁ 8 % high, c₁ 65 %
high; tested). To first order in u = (k₃/k₁)Z² (Z the displacement amplitude), from the
Lindstedt-Poincaré solution z = Z cos θ + (uZ/32)(cos 3θ - cos θ) and the energy balance
d V(Z)/dt = -c₁⟨ż²⟩, the free decay has

* frequency θ' = ω_n (1 + (3/8)u) and u ∝ e^{-2σt}, σ = c₁/(2m): the frequency relaxes as
  ω_d + β e^{-2σt} (β the shift at the window start, rad/s);
* the first harmonic of a = -z̈ = ω_n²(z + (k₃/k₁)z³) decaying as d ln A₁/dt = -σ(1 + 9u/8)
  (not -σ: the amplitude-dependent part of the decay is first order in u);
* a third harmonic (9/32)u = (3/4)(β/ω_d)e^{-2στ} of the fundamental, at phase 3θ.

The fitted model, with u₀ = 8β/(3ω_n) eliminated,

    a(τ) = E(τ) [Re(C e^{iψ}) + (3/4)(β/ω_d) e^{-2στ} Re(C³/|C|² e^{3iψ})] + a₀,
    E(τ) = e^{-στ - (3β/2ω_d)(1 - e^{-2στ})},   ψ(τ) = ω_d τ + (β/2σ)(1 - e^{-2στ}),
    C = A_c + i A_s,   τ = t - t_w,

has β = 0 as the exact damped sinusoid of the linear oscillator (a = -z̈ of
z = Z e^{-σt} cos(ω_d t + φ) is again such a sinusoid); ω_d is the small-amplitude (linear)
damped frequency. What the model leaves out is second order in u: the fit uses the record
after t_w, the time at which the fitted shift β e^{-2στ}/ω_d has fallen to ``max_shift``
(default 1 %). Measured on noise-free records of the Table 3 rig (z₀ = 1 mm, cubic law),
the bias left is 1.6e-5 in k₁ and 7.5e-5 in c₁ at 1 % (6e-5 and 3.5e-4 at 2 %: quadratic
in the shift), below the statistical error of a record with 0.05 m/s² noise (5e-5 and
1.2e-3). So both remedies are used: the amplitude-dependent frequency is in the model,
and the large-amplitude start is left out. ``model="linear"`` fixes β = 0 (a damped
sinusoid on the part where the start estimates put the shift below ``max_shift``).

Start: an FFT peak (Hann window, zero-padded, parabolic interpolation) for the frequency,
the log decrement of the successive positive peaks (a straight line through ln a_peak
against t) for σ, and a straight line through the peak-to-peak frequencies against
e^{-2σt} for ω_d and β; then nonlinear least squares (scipy, Levenberg-Marquardt) on all six
parameters (A_c, A_s, a₀, σ, ω_d, β).

Results: ω_n = sqrt(ω_d² + σ²) = sqrt(k₁/m) (base fixed), k₁ = m ω_n², c₁ = 2mσ with m from
the rig file (or given), and for a wrapped rig the stretch by inverting Eq. (4b, 5):
k₁ = 2nk(1 - l₀/l), k = Eπd_w²/(4l₀), l₀ = l/(1 + Δ/l_w) give exactly
k₁ = nEπd_w²Δ/(2 l l_w), so Δ = 2 l l_w k₁/(nEπd_w²) (linear; E and d_w taken from the rig
file, whose uncertainty moves Δ in proportion, Δ ∝ 1/(E d_w²), and is not in the interval).
95 % intervals: Jacobian covariance s²(JᵀJ)⁻¹ of the six parameters (s² the residual
variance, white noise assumed), propagated to the results by their gradients (delta
method), plus an optional standard uncertainty of m; Student t on N - 6 degrees of freedom.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..numerics import robust_sd
from .measured import G0, cell_number, read_table

RINGDOWN_COLUMNS = ("t_s", "acc", "acc_g")
MAX_SHIFT = 0.01
MIN_POINTS = 50


# ----------------------------------------------------------------------------------------
# Data
# ----------------------------------------------------------------------------------------

@dataclass
class RingDown:
    """A free-decay record: times (s, strictly increasing) and accelerations (m/s²)."""

    t_s: np.ndarray
    acc: np.ndarray
    lines: np.ndarray | None = None
    source: str | None = None
    comments: list[str] = field(default_factory=list)

    def __post_init__(self):
        self.t_s = np.asarray(self.t_s, dtype=float)
        self.acc = np.asarray(self.acc, dtype=float)


DT_RANGE = (1e-7, 1.0)  # s, the median sampling interval of a tap test's record (10 MHz .. 1 Hz)


def read_ringdown(path: str | Path) -> RingDown:
    """Read a ring-down CSV (``t_s``, ``acc`` m/s² or ``acc_g`` g; '#' comments).

    One :class:`~design.errors.InputError` naming the line and column for a missing or
    unknown column, both acc and acc_g, text or NaN in a number, a time that does not
    increase, or fewer than ``MIN_POINTS`` samples.
    """
    t = read_table(path, RINGDOWN_COLUMNS, example="t_s,acc")
    src, h = t.source, t.header
    if "t_s" not in h:
        raise InputError(f"line {t.header_line}, column t_s", None, "missing; a ring-down has "
                         "columns t_s (s) and acc (m/s²) or acc_g (g)", src)
    if "acc" in h and "acc_g" in h:
        raise InputError(f"line {t.header_line}, columns acc and acc_g", "acc,acc_g",
                         "give one of them: m/s² (acc) or g (acc_g)", src)
    if "acc" not in h and "acc_g" not in h:
        raise InputError(f"line {t.header_line}, column acc", None,
                         "missing; give acc (m/s²) or acc_g (g)", src)
    col = "acc" if "acc" in h else "acc_g"
    it, ia = h.index("t_s"), h.index(col)
    ts, acc, lines = [], [], []
    for lineno, cells in t.rows:
        tv = cell_number(cells[it], lineno, "t_s", src, "s")
        if ts and not tv > ts[-1]:
            raise InputError(f"line {lineno}, column t_s", cells[it],
                             f"must increase (the line before has {ts[-1]!r} s)", src)
        a = cell_number(cells[ia], lineno, col, src, "m/s²" if col == "acc" else "g")
        ts.append(tv)
        acc.append(a if col == "acc" else a * G0)
        lines.append(lineno)
    if len(ts) < MIN_POINTS:
        raise InputError("DATA", src, f"has {len(ts)} samples; a ring-down needs at least "
                         f"{MIN_POINTS}")
    dt = float(np.median(np.diff(ts)))
    if not DT_RANGE[0] <= dt <= DT_RANGE[1]:
        raise InputError("column t_s", f"sampling interval {dt:.3g} s", f"is no accelerometer "
                         f"record's (between {DT_RANGE[0]:g} and {DT_RANGE[1]:g} s; t_s is in "
                         f"seconds)", src)
    return RingDown(np.array(ts), np.array(acc), np.array(lines), src, t.comments)


def write_ringdown(path: str | Path, rd: RingDown, prov: dict) -> None:
    """Write a ring-down CSV (t_s, acc), atomically, the provenance as '#' lines."""
    from ..io import write_csv

    write_csv(path, ["t_s", "acc"], zip(map(float, rd.t_s), map(float, rd.acc)), prov)


def simulate_ringdown(rig, *, z0: float = 1e-3, duration: float = 6.0, fs: float = 2000.0,
                      noise: float = 0.0, seed: int = 0, law: str = "cubic",
                      pre_trigger: float = 0.0, model: str = "lumped") -> RingDown:
    """A synthetic tap test of ``rig``'s attachment alone (base fixed), for tests.

    ``model="lumped"``: integrates m z̈ + c₁ ż + f(z) = 0 from z(0) = ``z0`` (m), ż(0) = 0
    by scipy's DOP853 (rtol 1e-11), f the cubic k₁z + k₃z³ (``law="cubic"``) or the lines'
    exact law 2nkz(1 - l₀/√(z² + l²)) (``"exact"``), and samples a = -z̈ = (c₁ż + f(z))/m;
    ``model="drake"``: the multibody rig with the head held
    (:func:`design.multibody.tap.tap_test`; ``law`` does not apply). Sampled at ``fs`` Hz
    for ``duration`` s, plus white Gaussian noise of rms ``noise`` (m/s²). With
    ``pre_trigger`` s of noise before the release (t < 0 in the record's own time).
    """
    if model not in ("lumped", "drake"):
        raise InputError("model", model, 'must be "lumped" or "drake"')
    if model == "drake":
        from ..multibody.tap import tap_test

        t, acc = tap_test(rig, z0=z0, duration=duration, fs=fs)
        law = "the multibody model's"
    else:
        t, acc = _lumped_ringdown(rig, z0, duration, fs, law)
    if pre_trigger > 0:
        n_pre = int(round(pre_trigger * fs))
        t = np.concatenate([(np.arange(n_pre) - n_pre) / fs, t])
        acc = np.concatenate([np.zeros(n_pre), acc])
    rng = np.random.default_rng(seed)
    acc = acc + noise * rng.standard_normal(acc.size)
    return RingDown(t, acc, source=None,
                    comments=[f"simulated tap test ({model}): z0 = {z0} m, {law} law, "
                              f"noise {noise} m/s²"])


def _lumped_ringdown(rig, z0: float, duration: float, fs: float, law: str):
    from scipy.integrate import solve_ivp

    from ..physics.eq1 import LAWS, physical_from_rig
    from ..physics.params import rig_params

    rp = rig_params(rig)
    a = rig.attachment
    m, c1 = a.mass, a.damping
    if law not in LAWS:
        raise InputError("law", law, 'must be "cubic" or "exact"')
    force = physical_from_rig(rig, rp, law=law).restoring  # Eq. (4a) or Eq. (3)
    t = np.arange(int(round(duration * fs)) + 1) / fs
    sol = solve_ivp(lambda _t, y: [y[1], -(c1 * y[1] + force(y[0])) / m], (0.0, t[-1]),
                    [z0, 0.0], method="DOP853", t_eval=t, rtol=1e-11,
                    atol=[1e-12 * z0, 1e-12 * z0 * rp.omega_s])
    z, v = sol.y
    return t, (c1 * v + force(z)) / m


# ----------------------------------------------------------------------------------------
# Start estimates
# ----------------------------------------------------------------------------------------

def _uniform(t, a):
    """The record on a uniform grid (interpolated if the sampling is not uniform)."""
    dt = np.diff(t)
    if np.ptp(dt) <= 1e-6 * np.median(dt):
        return t, a
    tu = np.linspace(t[0], t[-1], t.size)
    return tu, np.interp(tu, t, a)


def fft_peak(t, a) -> float:
    """Frequency of the largest spectral peak (rad/s): Hann window, zero padding ×8,
    parabola through the log magnitudes of the three bins around the peak."""
    tu, au = _uniform(t, a)
    dt = tu[1] - tu[0]
    x = (au - au.mean()) * np.hanning(au.size)
    n = 8 * au.size
    spec = np.abs(np.fft.rfft(x, n))
    f = np.fft.rfftfreq(n, dt)
    lo = max(1, int(np.ceil(2.0 / (tu[-1] - tu[0]) / (f[1] - f[0]))))  # two cycles at least
    i = lo + int(np.argmax(spec[lo:-1]))
    y0, y1, y2 = np.log(spec[i - 1:i + 2] + 1e-300)
    den = y0 - 2 * y1 + y2
    shift = 0.5 * (y0 - y2) / den if den < 0 else 0.0
    return 2 * math.pi * (f[i] + shift * (f[1] - f[0]))


def _peaks(t, a, omega, floor):
    """Positive peaks above ``floor`` at least 0.7 periods apart; times refined by a parabola."""
    from scipy.signal import find_peaks

    dt = np.median(np.diff(t))
    idx, _ = find_peaks(a, distance=max(1, int(0.7 * 2 * math.pi / omega / dt)), height=floor)
    idx = idx[(idx > 0) & (idx < a.size - 1)]
    y0, y1, y2 = a[idx - 1], a[idx], a[idx + 1]
    den = y0 - 2 * y1 + y2
    s = np.where(den < 0, 0.5 * (y0 - y2) / np.where(den < 0, den, -1.0), 0.0)
    return t[idx] + s * dt, y1 - 0.25 * (y0 - y2) * s


def log_decrement(t, a, omega, floor, source: str | None = None) -> tuple[float, float, np.ndarray, np.ndarray]:
    """σ (1/s) and the amplitude at t[0] from the successive positive peaks: a straight line
    through ln(peak) against time (the log decrement δ = σ·2π/ω_d, averaged)."""
    tp, ap = _peaks(t, a, omega, floor)
    if tp.size < 3:
        raise InputError("DATA", source, f"has {tp.size} clear peaks above the noise; a "
                         "ring-down fit needs several cycles of decay")
    slope, icpt = np.polyfit(tp - t[0], np.log(ap), 1)
    return max(-slope, 1e-6 * omega), math.exp(icpt), tp, ap


def _noise_floor(t, a) -> float:
    """Robust noise level of the record's last tenth (MAD), m/s², with the tail's own
    oscillation taken out first (its FFT frequency, a linear envelope): a record that ends
    before the decay reaches the noise still rings there, and that ring counted as noise
    left 2 peaks above five times it on a 2 s record of the Table 3 tube that holds 36."""
    n = max(10, a.size // 10)
    tt, tail = t[-n:], a[-n:]
    raw = robust_sd(tail)
    if n < 16 or not tt[-1] > tt[0]:
        return raw
    w = fft_peak(tt, tail)
    tau = tt - tt.mean()
    c, s_ = np.cos(w * tau), np.sin(w * tau)
    X = np.column_stack([np.ones_like(tau), tau, c, s_, tau * c, tau * s_])
    coef, *_ = np.linalg.lstsq(X, tail, rcond=None)
    return min(raw, robust_sd(tail - X @ coef))


# ----------------------------------------------------------------------------------------
# The model
# ----------------------------------------------------------------------------------------

def ringdown_model(tau, p):
    """a(τ) for p = (A_c, A_s, a₀, σ, ω_d, β); see the module docstring."""
    Ac, As, a0, sig, wd, beta = p
    psi, env = _phase_envelope(tau, sig, wd, beta)
    out = env * (Ac * np.cos(psi) - As * np.sin(psi)) + a0
    if beta != 0.0:  # the cubic's third harmonic, (3/4)(shift) of the fundamental, phase 3ψ
        C = complex(Ac, As)
        C3 = C**3 / max(abs(C) ** 2, 1e-300)
        h = 0.75 * (beta / wd) * np.exp(-2 * sig * tau) * env
        out = out + h * (C3.real * np.cos(3 * psi) - C3.imag * np.sin(3 * psi))
    return out


def _phase_envelope(tau, sig, wd, beta):
    """ψ(τ) and the envelope e^{-στ - (3β/2ω_d)(1 - e^{-2στ})} of the model."""
    q = np.exp(-2 * sig * tau)
    psi = wd * tau + (beta / (2 * sig)) * (1 - q)
    return psi, np.exp(-sig * tau - (1.5 * beta / wd) * (1 - q))


def _jacobian(tau, p, free):
    """Central differences of the model in each free parameter (step ~1e-6 relative)."""
    cols = []
    for j in free:
        h = 1e-6 * max(abs(p[j]), 1e-3 if j != 5 else 1e-3 * abs(p[4]))
        pp, pm = p.copy(), p.copy()
        pp[j] += h
        pm[j] -= h
        cols.append((ringdown_model(tau, pp) - ringdown_model(tau, pm)) / (2 * h))
    return np.column_stack(cols)


def _linear_part(tau, a, sig, wd, beta):
    """A_c, A_s, a₀ by linear least squares for given (σ, ω_d, β)."""
    psi, env = _phase_envelope(tau, sig, wd, beta)
    M = np.column_stack([env * np.cos(psi), -env * np.sin(psi), np.ones_like(tau)])
    return np.linalg.lstsq(M, a, rcond=None)[0]


def _fit_window(tau, a, start, free):
    from scipy.optimize import least_squares

    p = np.array(start, dtype=float)

    def fun(x):
        q = p.copy()
        q[free] = x
        return ringdown_model(tau, q) - a

    def jac(x):
        q = p.copy()
        q[free] = x
        return _jacobian(tau, q, free)

    sol = least_squares(fun, p[free], jac=jac, method="lm", xtol=1e-12, ftol=1e-12,
                        max_nfev=200 * len(free))
    p[free] = sol.x
    return p


# ----------------------------------------------------------------------------------------
# The fit
# ----------------------------------------------------------------------------------------

@dataclass
class RingdownFit:
    """What a tap test gives (SI); each entry of ``results``: value, ci (95 %), unit."""

    results: dict[str, dict]  # f_d_hz, f_n_hz, sigma, zeta_attachment, k1, c1, (stretch), ...
    fit: dict  # the six model parameters (value, se) and the window
    residual_rms: float  # m/s²
    noise_rms: float  # m/s², of the record's last tenth (robust)
    points_used: int
    dof: int
    model: str
    start: dict  # the start estimates (FFT peak, log decrement)
    mass: float  # m, kg
    warnings: list[str] = field(default_factory=list)
    method: dict = field(default_factory=dict)
    source: str | None = None

    def value(self, name: str) -> float:
        return self.results[name]["value"]

    def ci(self, name: str) -> list[float]:
        return self.results[name]["ci"]

    def to_json(self) -> dict:
        return {"results": self.results, "fit": self.fit, "residual_rms": self.residual_rms,
                "noise_rms": self.noise_rms, "points_used": self.points_used, "dof": self.dof,
                "model": self.model, "start": self.start, "mass": self.mass,
                "warnings": self.warnings, "method": self.method, "source": self.source}


def stretch_from_k1(rig, k1: float) -> float:
    """Δ (m) of a wrapped rig with linear stiffness k1 (N/m): Δ = 2 l l_w k1/(nEπd_w²),
    the exact inverse of Eqs. (4b, 5) (k1 is linear in Δ)."""
    a = rig.attachment
    if a.form != "wrapped":
        raise InputError("attachment.form", a.form, "the stretch is defined for a wrapped rig")
    from ..rig import default_wire_length

    lw = a.wire_length if a.wire_length is not None else default_wire_length(a.container_diameter)
    return 2 * a.length * lw * k1 / (a.pairs * a.line_modulus * math.pi * a.line_diameter**2)


def _auto_start(rd: RingDown) -> float:
    """The free decay's start: one sample after the largest |a| (the tap or the release)."""
    i = int(np.argmax(np.abs(rd.acc - np.median(rd.acc))))
    return float(rd.t_s[min(i + 1, rd.t_s.size - 1)])


def _starts(t, a, floor, source: str | None = None):
    """(σ, ω_d, β) from the FFT peak, the log decrement and the peak-to-peak frequencies."""
    w_fft = fft_peak(t, a)
    sig, amp, tp, _ = log_decrement(t, a - np.median(a), w_fft, max(5 * floor, 1e-300), source)
    tm = 0.5 * (tp[1:] + tp[:-1]) - t[0]
    wk = 2 * math.pi / np.diff(tp)
    beta, wd = 0.0, w_fft
    if wk.size >= 3:
        slope, icpt = np.polyfit(np.exp(-2 * sig * tm), wk, 1)
        if 0.5 * w_fft < icpt < 1.5 * w_fft and slope > -0.2 * icpt:
            wd, beta = float(icpt), float(max(slope, 0.0))
    return {"omega_fft": w_fft, "f_fft_hz": w_fft / (2 * math.pi), "sigma": sig,
            "amplitude": amp, "omega_d": wd, "beta": beta, "peaks": int(tp.size)}


def fit_ringdown(rd: RingDown, rig=None, *, mass: float | None = None, mass_sd: float = 0.0,
                 t_start: float | None = None, t_end: float | None = None,
                 max_shift: float = MAX_SHIFT, model: str = "backbone") -> RingdownFit:
    """Fit a tap test's free decay; see the module docstring.

    ``rig``: gives m (``attachment.mass``) and, for a wrapped rig, the construction to turn
    k₁ into the stretch Δ; or give ``mass`` (kg). ``mass_sd``: standard uncertainty of m
    (kg), added to the intervals of k₁ and c₁. ``t_start``/``t_end`` (s): the part of the
    record to use (default: from just after the largest |a|, the tap, to the end); the fit
    window then starts where the frequency shift has fallen to ``max_shift``.
    ``model``: "backbone" (amplitude-dependent frequency) or "linear" (β = 0).
    """
    if model not in ("backbone", "linear"):
        raise InputError("model", model, 'must be "backbone" or "linear"')
    if mass is None:
        if rig is None:
            raise InputError("mass", None, "give the rig (its attachment.mass) or the mass m (kg)")
        mass = rig.attachment.mass
    if not (isinstance(mass, (int, float)) and math.isfinite(mass) and mass > 0):
        raise InputError("mass", mass, "must be a positive number (kg)")
    if not (math.isfinite(mass_sd) and mass_sd >= 0):
        raise InputError("mass_sd", mass_sd, "must be zero or positive (kg)")
    if not (max_shift > 0):
        raise InputError("max_shift", max_shift, "must be positive (relative frequency shift)")
    t0 = _auto_start(rd) if t_start is None else float(t_start)
    t1 = rd.t_s[-1] if t_end is None else float(t_end)
    sel = (rd.t_s >= t0) & (rd.t_s <= t1)
    if sel.sum() < MIN_POINTS:
        raise InputError("t_start/t_end", (t0, t1), f"leave {int(sel.sum())} samples; at least "
                         f"{MIN_POINTS} are needed")
    t, a = rd.t_s[sel], rd.acc[sel]
    floor = _noise_floor(t, a)
    st = _starts(t, a, floor, rd.source)
    free = [0, 1, 2, 3, 4, 5] if model == "backbone" else [0, 1, 2, 3, 4]
    p = np.array([0.0, 0.0, 0.0, st["sigma"], st["omega_d"], st["beta"]])
    # the window starts where the start estimates put the frequency shift at max_shift
    tw = _shifted_start(t, float(t[0]), p, max_shift)
    p[5] *= math.exp(-2 * p[3] * (tw - t[0]))
    if model == "linear":
        p[5] = 0.0
    for _ in range(5):  # the window follows the fitted frequency shift
        w = t >= tw
        tau = t[w] - tw
        p[:3] = _linear_part(tau, a[w], p[3], p[4], p[5])
        p = _fit_window(tau, a[w], p, free)
        tw_new = _shifted_start(t, tw, p, max_shift) if model == "backbone" else tw
        if (t >= tw_new).sum() == w.sum():
            break
        p[5] *= math.exp(-2 * p[3] * (tw_new - tw))  # the model's state at the new start
        tw = tw_new
    else:  # the window moved at the last pass: fit on it once more
        w = t >= tw
        p[:3] = _linear_part(t[w] - tw, a[w], p[3], p[4], p[5])
        p = _fit_window(t[w] - tw, a[w], p, free)
    return _ringdown_result(rd, rig, t, a, tw, p, free, mass, mass_sd, floor, st, model,
                            max_shift)


def _shifted_start(t, tw: float, p, max_shift: float) -> float:
    """The time after ``tw`` at which the frequency shift β e^{-2στ}/ω_d falls to max_shift."""
    sig, wd, beta = p[3], p[4], p[5]
    if beta <= max_shift * wd:
        return tw
    tw_new = tw + math.log(beta / (max_shift * wd)) / (2 * sig)
    if (t >= tw_new).sum() < MIN_POINTS:
        raise InputError("max_shift", max_shift, "leaves too little of the record: the "
                         "frequency shift stays above it; record longer or raise max_shift")
    return tw_new


def _ringdown_result(rd, rig, t, a, tw, p, free, mass, mass_sd, floor, st, model, max_shift):
    from scipy.stats import t as student

    w = t >= tw
    tau = t[w] - tw
    r = a[w] - ringdown_model(tau, p)
    J = _jacobian(tau, p, free)
    dof = int(r.size - len(free))
    s2 = float(r @ r) / dof
    cov = np.zeros((6, 6))
    cov[np.ix_(free, free)] = s2 * np.linalg.inv(J.T @ J)
    tq = float(student.ppf(0.975, dof))
    sig, wd = p[3], p[4]
    wn = math.hypot(wd, sig)
    k1, c1 = mass * wn * wn, 2 * mass * sig
    # gradients in (σ, ω_d) (indices 3, 4); the mass enters k1 and c1 in proportion
    grads = {"f_d_hz": (wd / (2 * math.pi), {4: 1 / (2 * math.pi)}, "Hz", 0.0),
             "f_n_hz": (wn / (2 * math.pi), {3: sig / wn / (2 * math.pi),
                                             4: wd / wn / (2 * math.pi)}, "Hz", 0.0),
             "sigma": (sig, {3: 1.0}, "1/s", 0.0),
             "zeta_attachment": (sig / wn, {3: wd * wd / wn**3, 4: -sig * wd / wn**3}, "-", 0.0),
             "k1": (k1, {3: 2 * mass * sig, 4: 2 * mass * wd}, "N/m", wn * wn * mass_sd),
             "c1": (c1, {3: 2 * mass}, "N s/m", 2 * sig * mass_sd)}
    results = {}
    for name, (v, g, unit, extra) in grads.items():
        gv = np.zeros(6)
        for j, d in g.items():
            gv[j] = d
        se = math.sqrt(float(gv @ cov @ gv) + extra**2)
        results[name] = {"value": v, "ci": [v - tq * se, v + tq * se], "se": se, "unit": unit}
    warnings = []
    if rig is not None:
        _rig_results(rig, results, tq, wd, sig, mass)
    if model == "backbone" and p[5] > 0:
        Z0 = math.hypot(p[0], p[1]) / (wd + p[5]) ** 2
        results["k3_backbone"] = {
            "value": 8 * mass * wn * p[5] / (3 * Z0 * Z0), "unit": "N/m³",
            "note": "from the fitted frequency shift at the window start (first-order averaging, "
                    "Z from the acceleration amplitude); a consistency check, no interval"}
    n_cycles = (t[-1] - tw) * wd / (2 * math.pi)
    if n_cycles < 5:
        warnings.append(f"the fit window holds {n_cycles:.1f} cycles; record longer")
    amp_end = math.hypot(p[0], p[1]) * math.exp(-sig * (t[-1] - tw))
    if amp_end > 0.3 * math.hypot(p[0], p[1]):
        warnings.append("the record ends before the decay: σ is poorly determined; record longer")
    if math.sqrt(s2) > 3 * max(floor, 1e-300) and floor > 0:
        warnings.append(f"the residual ({math.sqrt(s2):.3g} m/s²) is well above the record's "
                        f"noise ({floor:.3g} m/s²): the model misses something (a second mode, "
                        "the shaker head not held still?)")
    names = ["A_c", "A_s", "a0", "sigma", "omega_d", "beta"]
    return RingdownFit(
        results=results,
        fit={"params": {n: {"value": float(p[j]), "se": float(math.sqrt(cov[j, j]))}
                        for j, n in enumerate(names)},
             "window_s": [float(tw), float(t[-1])], "t_start_s": float(t[0]),
             "shift_at_window_start": float(p[5] / wd)},
        residual_rms=float(math.sqrt(np.mean(r * r))), noise_rms=float(floor),
        points_used=int(r.size), dof=dof, model=model, start=st, mass=float(mass),
        warnings=warnings, source=rd.source,
        method={"model": "a = e^{-στ}((ω_d+βe^{-2στ})/(ω_d+β))²[A_c cos ψ - A_s sin ψ] + a₀, "
                         "ψ = ω_d τ + (β/2σ)(1-e^{-2στ})" if model == "backbone"
                         else "a = e^{-στ}[A_c cos ω_dτ - A_s sin ω_dτ] + a₀ (damped sinusoid)",
                "window": f"from where the frequency shift is {max_shift:g} of ω_d, to the end"
                          + ("" if model == "backbone" else " (shift from the start estimates)"),
                "ci": f"95 %, Jacobian covariance s²(JᵀJ)⁻¹, delta method, Student t on {dof} "
                      "degrees of freedom" + (f", plus m's standard uncertainty {mass_sd:g} kg"
                                              if mass_sd else ""),
                "omega_n": "sqrt(ω_d² + σ²) = sqrt(k1/m) (base held still)"})


def _rig_results(rig, results, tq, wd, sig, mass):
    """Δ (wrapped) or l₀ (direct) from k₁, and the paper's ζ = c₁/(2mω_s)."""
    from ..physics.params import rig_params

    a = rig.attachment
    k1, k1se = results["k1"]["value"], results["k1"]["se"]
    if a.form == "wrapped":
        K = stretch_from_k1(rig, 1.0)
        v, se = K * k1, K * k1se
        results["stretch"] = {"value": v, "ci": [v - tq * se, v + tq * se], "se": se, "unit": "m",
                              "nominal": a.stretch,
                              "note": "Δ = 2 l l_w k1/(nEπd_w²) with E, d_w, l_w from the rig "
                                      "file (their uncertainty not included)"}
    else:  # l0 = l (1 - k1/(2nk))
        dv = a.length / (2 * a.pairs * a.line_stiffness)
        v, se = a.length - dv * k1, dv * k1se
        results["free_length"] = {"value": v, "ci": [v - tq * se, v + tq * se], "se": se,
                                  "unit": "m", "nominal": a.free_length}
    w_s = rig_params(rig).omega_s
    c = results["c1"]
    results["zeta"] = {"value": c["value"] / (2 * mass * w_s),
                       "ci": [x / (2 * mass * w_s) for x in c["ci"]], "se": c["se"] / (2 * mass * w_s),
                       "unit": "-", "nominal": rig_params(rig).zeta,
                       "note": "the paper's ζ = c1/(2 m ω_s), ω_s of the rig file's shaker"}
    results["k1"]["nominal"] = rig_params(rig).k1
    results["c1"]["nominal"] = a.damping


__all__ = ["RingDown", "RingdownFit", "read_ringdown", "write_ringdown", "simulate_ringdown",
           "fit_ringdown", "ringdown_model", "stretch_from_k1", "fft_peak", "log_decrement"]
