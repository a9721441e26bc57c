"""Steady state of a harmonically driven simulation: harmonics, period-map extrapolation, settling.

This module knows nothing about Drake. It works against a small *period simulator*
protocol (:class:`PeriodSimulator`): a simulation that advances by whole periods of a
drive F cos(ωt + φ0), reports its state at the period boundaries (drive phase φ0, so the
phase is continuous when the frequency changes there), and samples two signals at N
equally spaced phase points per period:

* ``v``: the axial velocity of the suspended mass (absolute, m/s). The first harmonic of
  its acceleration is iω times that of ``v`` (exact for the Fourier coefficient of a
  periodic signal), so the accelerometer's signal needs no extra dynamics evaluation;
* ``z``: the relative displacement z = x_s - x of the attachment (m).

Steady-state criterion (the one stated to users)
    Let a_k be the complex first-harmonic amplitudes (acceleration and W) over period k and
    d_k = max |a_k - a_{k-1}| / |a_k| their relative change over one period. The transient
    decays like ρ^k, ρ the largest modulus among the Floquet multipliers still excited,
    so the remaining distance to the limit is about d_k ρ/(1 - ρ). A step is *settled* when
    ``d_k / (1 - ρ) < tol`` on the last period, with ρ estimated from the period-map
    iterates (the Ritz values of :func:`extrapolate`), or when d_k is below round-off
    (``floor``). A step that reaches ``max_periods`` is reported as not settled.

Acceleration (optional, on by default)
    Lightly damped attachments settle slowly (time constant 2m/c1 ≈ 1.2 s on the Table 3
    rig, ~40 periods per e-fold at 33 Hz). Every ``cycle`` periods the iterates of the
    period map x_{k+1} = P(x_k) are used to identify P's linearisation on the span of
    the differences (a minimal-polynomial / reduced-rank extrapolation, Skelboe 1980) and
    to jump to its fixed point. The jump is taken only when every Ritz value lies inside
    the unit circle by a margin and the linear model fits the iterates, so the
    extrapolation never jumps *onto* an unstable orbit: near a jump of the stepped sine
    the physical transient is simulated as it is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


class SimulationDiverged(RuntimeError):
    """The motion left what the simulation can follow (non-finite state, or the tube tumbled)."""


class PeriodSimulator(Protocol):
    """What the stepped sine needs from a simulation (Drake or lumped)."""

    samples_per_period: int  # N phase points per period

    @property
    def omega(self) -> float:  # rad/s of the drive now
        ...

    @property
    def phase(self) -> float:  # drive phase φ0 at period boundaries, rad
        ...

    def set_frequency(self, f_hz: float) -> None:
        """Change the drive frequency at the current period boundary (phase continuous)."""

    def get_state(self) -> np.ndarray:
        """State at the current period boundary (a flat float vector)."""

    def set_state(self, x: np.ndarray) -> None:
        """Set the state at the current period boundary (projected onto any constraint)."""

    def state_scale(self) -> np.ndarray:
        """Positive weights that make the state components comparable (for extrapolation)."""

    def run(self, periods: int, envelope: "Ramp | None" = None) -> "PeriodRecord":
        """Advance ``periods`` whole periods and return the samples.

        ``envelope``: the drive amplitude is F·e(t) instead of F over this run, with
        ``e = envelope.factor`` of the time since the run's start in drive periods (a
        ramped start; :class:`Ramp`). None: F throughout.
        """


@dataclass
class PeriodRecord:
    """Samples of ``periods`` whole periods: ``v`` and ``z`` are (periods, N); ``states`` is
    (periods + 1, n), the state at each period boundary, the first being the start."""

    v: np.ndarray
    z: np.ndarray
    states: np.ndarray
    extra: dict = field(default_factory=dict)  # simulator-specific measures (e.g. wobble)


@dataclass(frozen=True)
class Ramp:
    """Amplitude envelope of a ramped start: a raised cosine from 0 to 1 over ``periods``.

    e(t) = (1 - cos(π t / (K T))) / 2 for 0 ≤ t ≤ K T, K = ``periods`` drive periods of
    length T at the current frequency (t from the start of the run), and e = 1 after it.
    Why a raised cosine: its slope is zero at both ends, so the envelope adds no step in
    force (at the start) nor in its rate (at the end) — the smooth onset of a signal
    generator / current amplifier. Why whole periods: the ramp ends at a period boundary,
    where the drive phase is φ0, so the step then settles like any other and the drive
    phase stays continuous.
    """

    periods: int

    def __post_init__(self):
        if not (isinstance(self.periods, (int, np.integer)) and self.periods >= 1):
            raise ValueError(f"Ramp: periods must be an integer >= 1, got {self.periods!r}")

    def factor(self, t_periods):
        """e at times ``t_periods`` (in drive periods from the start of the ramp)."""
        if isinstance(t_periods, float):  # one time, the integrator's call: no array overhead
            t = min(max(t_periods / self.periods, 0.0), 1.0)
            return 0.5 * (1.0 - math.cos(math.pi * t))
        t = np.clip(np.asarray(t_periods, dtype=float) / self.periods, 0.0, 1.0)
        return 0.5 * (1.0 - np.cos(np.pi * t))

    def describe(self) -> dict:
        return {"periods": int(self.periods),
                "envelope": "raised cosine (1 - cos(pi t / (K T)))/2, K = periods, T the first "
                            "step's drive period; then 1"}


# ----------------------------------------------------------------------------------------
# Harmonics
# ----------------------------------------------------------------------------------------

def period_harmonics(x: np.ndarray) -> np.ndarray:
    """First-harmonic complex amplitude of each period of samples x (P, N): X with
    x(t) ≈ Re(X e^{iωt}), t measured from the period's start (drive phase φ0)."""
    N = x.shape[-1]
    e = np.exp(-2j * np.pi * np.arange(N) / N)
    return (2.0 / N) * (x @ e)


def window_spectrum(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One-sided complex amplitudes of a window of whole periods x (P, N) and their
    frequencies in units of the drive frequency (bin k ↔ k/P)."""
    P, N = x.shape
    y = x.reshape(-1)
    c = np.fft.rfft(y) * (2.0 / y.size)
    c[0] *= 0.5
    if y.size % 2 == 0:
        c[-1] *= 0.5
    return c, np.arange(c.size) / P


def acceleration_distortion(v: np.ndarray) -> float:
    """Share of the acceleration's AC energy outside the first harmonic, over a window.

    From the velocity samples v (P, N): the acceleration's amplitude at frequency kω/P is
    (kω/P) times the velocity's, so its spectrum is the velocity spectrum weighted by the
    frequency. The window holds whole drive periods, so the first harmonic falls on one bin
    (k = P) and any subharmonic, wobble or quasi-periodic content falls elsewhere.
    """
    c, nu = window_spectrum(v)
    P = v.shape[0]
    power = 0.5 * np.abs(c * nu) ** 2
    power[0] = 0.0
    total = power.sum()
    if not total > 0:
        return 0.0
    return float(max(0.0, 1.0 - power[P] / total))


def displacement_distortion(z: np.ndarray) -> float:
    """Share of the AC energy of z outside the first harmonic over a window (P, N)."""
    c, _ = window_spectrum(z)
    P = z.shape[0]
    power = 0.5 * np.abs(c) ** 2
    power[0] = 0.0
    total = power.sum()
    return float(max(0.0, 1.0 - power[P] / total)) if total > 0 else 0.0


# ----------------------------------------------------------------------------------------
# Period-map extrapolation
# ----------------------------------------------------------------------------------------

@dataclass
class Extrapolation:
    x: np.ndarray  # predicted fixed point of the period map (unscaled state)
    ritz: np.ndarray  # eigenvalue estimates of the period map's Jacobian on the iterates' span
    fit: float  # relative residual of the linear model on the iterates
    rank: int
    ok: bool  # safe to jump: all |ritz| < rho_max and the model fits

    @property
    def rho(self) -> float:
        return float(np.max(np.abs(self.ritz))) if self.ritz.size else 0.0


def extrapolate(states: np.ndarray, scale: np.ndarray, *, rho_max: float = 0.9995,
                fit_max: float = 0.05, rank_tol: float = 1e-9) -> Extrapolation:
    """Fixed point of a period map from its iterates x_0..x_K (K+1, n), by a reduced-rank model.

    With differences u_j = x_{j+1} - x_j (scaled by ``scale``), a linear period map gives
    u_{j+1} = M u_j. M is identified on the span of u_0..u_{K-2} (an orthonormal basis Q
    of rank r, truncated where singular values fall below ``rank_tol`` of the largest):
    B = Qᵀ U₊ (QᵀU₋)⁺. The fixed point is then x* = x_K + Q (I - B)⁻¹ B Qᵀ u_{K-1}
    (the geometric tail summed), and the eigenvalues of B (Ritz values) estimate the
    multipliers that are still excited. ``ok`` requires max|λ| < ``rho_max`` (never
    extrapolate onto, or across, an instability) and a relative fit residual < ``fit_max``.
    """
    X = np.asarray(states, dtype=float) / scale[None, :]
    U = np.diff(X, axis=0).T  # (n, K)
    if U.shape[1] < 3:
        return Extrapolation(states[-1].copy(), np.zeros(0), np.inf, 0, False)
    Um, Up = U[:, :-1], U[:, 1:]
    Qf, s, _ = np.linalg.svd(Um, full_matrices=False)
    if not s.size or not s[0] > 0:
        return Extrapolation(states[-1].copy(), np.zeros(0), 0.0, 0, False)
    r = int(np.sum(s > rank_tol * s[0]))
    Q = Qf[:, :r]
    Cm = Q.T @ Um
    Cp = Q.T @ Up
    B = Cp @ np.linalg.pinv(Cm)
    resid = np.linalg.norm(Up - Q @ (B @ Cm)) / max(np.linalg.norm(Up), 1e-300)
    ritz = np.linalg.eigvals(B)
    rho = float(np.max(np.abs(ritz)))
    ok = bool(rho < rho_max and resid < fit_max and np.all(np.isfinite(B)))
    if ok:
        y = Q.T @ U[:, -1]
        tail = Q @ np.linalg.solve(np.eye(r) - B, B @ y)
        x = (X[-1] + tail) * scale
    else:
        x = states[-1].copy()
    return Extrapolation(x=x, ritz=ritz, fit=float(resid), rank=r, ok=ok)


# ----------------------------------------------------------------------------------------
# Settling one step
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SettleOptions:
    """How one frequency step is run to steady state (see the module docstring).

    tol : relative distance to the limit cycle allowed (of the complex first harmonics)
    max_periods : cap; a step that reaches it is reported ``settled = False``
    cycle : periods per extrapolation cycle (iterates used to identify the period map)
    window : periods over which the reported harmonics and distortion are taken
    extrapolate : use the period-map extrapolation (False: plain simulation)
    floor : a relative change per period below this is round-off: settled
    perturbation : each step starts from the state plus a seeded random perturbation of this
        size relative to ``sim.state_scale()`` (the imperfections and noise of a real rig).
        The multibody model is mirror-symmetric; without it an orbit that is unstable only
        in a symmetry-breaking direction (roll, yaw) is never left, because nothing excites
        that direction. 1e-6 is far below the 1 % accuracy asked of a step and far above
        round-off (1e-15), so an instability with multiplier 1.2 shows within ~80 periods.
    """

    tol: float = 2e-4
    max_periods: int = 300
    min_periods: int = 4
    cycle: int = 5
    window: int = 4
    extrapolate: bool = True
    floor: float = 1e-9
    rho_max: float = 0.9995
    perturbation: float = 1e-6

    def __post_init__(self):
        if not (self.window <= self.cycle and self.cycle >= 4 and self.tol > 0):
            raise ValueError("SettleOptions: need window <= cycle, cycle >= 4, tol > 0")
        # cycle = 5: four differences identify the slow pair(s) of multipliers that a 0.1 Hz
        # step excites; on the Fig. 9 (a) sweep it needs 2/3 of the periods of cycle = 8
        # with amplitudes within 3e-6 of each other (measured).


@dataclass
class StepOutcome:
    """The steady state (or the state at the cap) of one frequency step."""

    f_hz: float
    acc: float  # first-harmonic acceleration amplitude of the suspended mass, m/s²
    W: float  # first-harmonic amplitude of the relative displacement z, m
    acc_phase: float  # rad, of the acceleration vs the drive cos(ωt + φ0)
    W_phase: float
    harmonic_distortion: float  # share of the acceleration's energy outside the 1st harmonic
    z_distortion: float
    settled: bool
    periods: int  # periods simulated in this step
    change: float  # last relative change per period d_k
    rho: float  # contraction estimate used by the criterion
    extrapolations: int
    capped: bool = False
    extra: dict = field(default_factory=dict)


def perturb(sim: PeriodSimulator, size: float, seed) -> None:
    """Add a seeded normal perturbation of ``size`` × ``sim.state_scale()`` to the state."""
    if size <= 0:
        return
    rng = np.random.default_rng(seed)
    x = sim.get_state()
    sim.set_state(x + size * sim.state_scale() * rng.standard_normal(x.size))


def settle(sim: PeriodSimulator, f_hz: float, opts: SettleOptions = SettleOptions(),
           seed=0) -> StepOutcome:
    """Run the simulator at its current frequency until steady state (or the cap).

    ``seed`` makes the step's perturbation (``opts.perturbation``) reproducible.
    """
    omega = sim.omega
    scale = sim.state_scale()
    perturb(sim, opts.perturbation, seed)
    periods = 0
    n_ext = 0
    extra: dict = {}
    v_hist: list[np.ndarray] = []
    z_hist: list[np.ndarray] = []
    change = np.inf
    rho = 1.0
    settled = False
    while periods < opts.max_periods:
        k = min(opts.cycle, opts.max_periods - periods)
        rec = sim.run(k)
        periods += k
        if v_hist and rec.v.shape[1] != v_hist[-1].shape[1]:
            # the simulator refined its step (the Drake model halves h when a mode outruns
            # it): the earlier periods have another sample count; the window restarts
            v_hist, z_hist = [], []
        v_hist.append(rec.v)
        z_hist.append(rec.z)
        extra = rec.extra
        V = period_harmonics(rec.v)
        Z = period_harmonics(rec.z)
        if k >= 2:
            dv = abs(V[-1] - V[-2]) / max(abs(V[-1]), 1e-300)
            dz = abs(Z[-1] - Z[-2]) / max(abs(Z[-1]), 1e-300)
            change = float(max(dv, dz))
        ext = extrapolate(rec.states, scale, rho_max=opts.rho_max) if k >= 4 else None
        if ext is not None and ext.ritz.size and ext.fit < 0.05:
            rho = min(ext.rho, 1.0)
        if periods >= opts.min_periods and (change < opts.floor
                                            or (rho < 1.0 and change / (1.0 - rho) < opts.tol)):
            settled = True
            break
        if opts.extrapolate and ext is not None and ext.ok and periods < opts.max_periods:
            sim.set_state(ext.x)
            n_ext += 1
    v = np.concatenate(v_hist)[-opts.window:]
    z = np.concatenate(z_hist)[-opts.window:]
    Vw = _window_first(v)
    Zw = _window_first(z)
    A = 1j * omega * Vw
    dist_window_v = np.concatenate(v_hist)[-opts.cycle:]
    return StepOutcome(
        f_hz=float(f_hz), acc=float(abs(A)), W=float(abs(Zw)), acc_phase=float(np.angle(A)),
        W_phase=float(np.angle(Zw)),
        harmonic_distortion=acceleration_distortion(dist_window_v),
        z_distortion=displacement_distortion(np.concatenate(z_hist)[-opts.cycle:]),
        settled=settled, periods=periods, change=float(change), rho=float(rho),
        extrapolations=n_ext, capped=not settled, extra=dict(extra))


def _window_first(x: np.ndarray) -> complex:
    """First harmonic over a window of whole periods (P, N)."""
    return complex(np.mean(period_harmonics(x)))
