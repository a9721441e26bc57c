"""Time integration of the lumped 2-DOF model, Eq. (1): the independent check of harmonic balance.

Two integrators of the one right-hand side :meth:`design.physics.eq1.Lumped.rhs`, both by
:func:`integrate` (scipy's LSODA, tight tolerances; DOP853 on request):

* :func:`steady_state`: integrate blocks of periods from an initial state until the first
  harmonic settles; the dimensionless system (A.1, A.2) is Eq. (1) with m_s = k_s = F = 1
  (:func:`design.physics.eq1.physical_from_params`), so one integrator serves both;
* :class:`LumpedSimulator`: Eq. (1) of a rig behind the period-simulator protocol of
  :mod:`design.simulation.steady`, so the stepped-sine engine drives it like the Drake model
  (the cross-check and the test double of the multibody simulations).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.integrate import ODEintWarning, odeint, solve_ivp

from ..errors import InputError
from ..physics.eq1 import LAWS, Lumped, physical_from_rig
from ..physics.params import rig_params
from .steady import PeriodRecord, SimulationDiverged

METHODS = ("LSODA", "DOP853")
# LumpedSimulator's default tolerances. LSODA's error is not the same from one period to the
# next (its steps and orders do not repeat with the drive), and the settling test's
# extrapolation of period-to-period changes sees that as noise: at 1e-11 a Table 3 sweep
# (24 -> 32 Hz, ramped start) takes as many periods as DOP853 at 1e-10 (1515 vs 1625) and
# agrees with it to 6e-11; at 1e-10 it took 2300.
RTOL = {"LSODA": 1e-11, "DOP853": 1e-10}


def integrate(f, x0, t_eval, *, rtol: float, atol, method: str = "LSODA", args=(),
              max_steps: int = 200000):
    """States (len(t_eval), 4) of x' = f(t, x, *args) from x0 at t_eval[0] (= 0), and the
    number of right-hand-side evaluations.

    LSODA (ODEPACK through :func:`scipy.integrate.odeint`: Adams or BDF with interpolated
    output) by default: on Eq. (1) at 1e-10 it is as accurate as DOP853 at 1e-10 with 60 %
    of its evaluations and a tenth of its time (scipy's DOP853 steps in Python; 100 periods
    of the Table 3 rig at 27 Hz, 0.11 s against 1.07 s). DOP853 is
    kept as the method the benchmark's baselines name. A failed integration (too much work,
    a state that is not finite) raises :class:`SimulationDiverged`. (The package's parallel
    studies run in processes; with scipy 1.17, odeint on 8 threads at once gave results
    identical to serial runs.)
    """
    if method == "LSODA":
        with warnings.catch_warnings():  # a failure is raised below, as one line
            warnings.simplefilter("ignore", ODEintWarning)
            y, info = odeint(f, x0, t_eval, args=args, rtol=rtol, atol=atol, tfirst=True,
                             mxstep=max_steps, full_output=True)
        if info["message"] != "Integration successful." or not np.all(np.isfinite(y)):
            raise SimulationDiverged(f"LSODA: {info['message']}")
        return y, int(info["nfe"][-1])
    if method != "DOP853":
        raise InputError("method", method, f"must be one of {', '.join(METHODS)}")
    sol = solve_ivp(f, (t_eval[0], t_eval[-1]), x0, method="DOP853", t_eval=t_eval, rtol=rtol,
                    atol=atol, args=args or None)
    if sol.status != 0 or not np.all(np.isfinite(sol.y)):
        raise SimulationDiverged(f"DOP853: {sol.message}")
    return sol.y.T, int(sol.nfev)


@dataclass
class SteadyState:
    X_s: complex  # first harmonic of x_s, m
    Z: complex  # of z, m
    X: complex  # of the suspended mass's displacement x = x_s - z, m
    acc: float  # acceleration amplitude of the suspended mass, ω²|X|, m/s²
    periods: int  # periods integrated
    settled: bool
    change: float  # relative change of |Z| over the last check
    distortion: float  # share of the energy of z outside the first harmonic
    state: np.ndarray  # state at the end (phase 0 of the drive)


def steady_state(L: Lumped, omega: float, x0, *, rtol: float = 1e-9, tol: float = 1e-7,
                 block: int = 20, max_periods: int = 4000, n_per_period: int = 64,
                 method: str = "LSODA") -> SteadyState:
    """Integrate Eq. (1) until the first harmonic settles; report its amplitudes.

    Settled means the first-harmonic amplitude of z over one block of ``block`` periods
    changes by less than ``tol`` (relative) from the previous block. :func:`integrate` with
    ``rtol`` (absolute tolerance scaled to the state).
    """
    T = 2 * np.pi / omega
    x = np.asarray(x0, dtype=float)
    scale = np.maximum(np.abs(x), L.F / L.k_s * 1e-3)
    atol = rtol * np.concatenate([scale[:2].max() * np.ones(2), scale[2:].max() * np.ones(2)])
    prev = None
    periods = 0
    change = np.inf
    while True:
        t_eval = np.arange(block * n_per_period) * (T / n_per_period)
        Y, _ = integrate(L.rhs, x, np.append(t_eval, block * T), rtol=rtol, atol=atol,
                         method=method, args=(omega,))
        y = Y[:-1]  # the drive restarts at phase 0 each block: t resets, phase continuous
        x = Y[-1]
        periods += block
        n = y.shape[0]
        e = np.exp(-2j * np.pi * np.arange(n) * block / n)
        H = 2.0 / n * (e @ y)
        if prev is not None:
            change = abs(abs(H[1]) - abs(prev[1])) / max(abs(H[1]), 1e-300)
        prev = H
        if change < tol or periods >= max_periods:
            break
    z = y[:, 1]
    zc = z - z.mean()
    energy = np.mean(zc * zc)
    first = 0.5 * abs(H[1]) ** 2
    X = H[0] - H[1]
    return SteadyState(X_s=complex(H[0]), Z=complex(H[1]), X=complex(X), acc=float(omega**2 * abs(X)),
                       periods=periods, settled=bool(change < tol), change=float(change),
                       distortion=float(max(0.0, 1 - first / energy)) if energy > 0 else 0.0,
                       state=x)


class LumpedSimulator:
    """Eq. (1) of a rig integrated by :func:`integrate` (LSODA; ``method="DOP853"`` for
    scipy's DOP853), behind the period-simulator protocol.

    State (x_s, z, ẋ_s, ż) in m and m/s. ``force="cubic"`` is Eq. (1)'s k1 z + k3 z³;
    ``force="exact"`` is the lines' law of Eq. (3) with 2n springs, 2nkz(1 - l0/√(z²+l²)),
    which is what the multibody model has along its axis (the cubic is its Maclaurin
    expansion, Eq. 4).
    """

    def __init__(self, rig, *, samples_per_period: int = 64, rtol: float | None = None,
                 force: str = "cubic", phase: float = 0.0, method: str = "LSODA"):
        if force not in LAWS:
            raise InputError("force", force, 'must be "cubic" or "exact"')
        if method not in METHODS:
            raise InputError("method", method, f"must be one of {', '.join(METHODS)}")
        self.method = method
        rp = rig_params(rig)
        self.eq = physical_from_rig(rig, rp, law=force)
        self.force = force
        self.samples_per_period = int(samples_per_period)
        self.rtol = float(RTOL[method] if rtol is None else rtol)
        self._phase = float(phase)
        self._omega = 2 * math.pi * rp.f_s_hz
        self._x = np.zeros(4)
        self.x_scale = rp.x_scale
        self.nfev = 0
        self._envelope = None

    @property
    def omega(self) -> float:
        return self._omega

    @property
    def phase(self) -> float:
        return self._phase

    def set_frequency(self, f_hz: float) -> None:
        self._omega = 2 * math.pi * float(f_hz)

    def rest_state(self) -> np.ndarray:
        return np.zeros(4)

    def get_state(self) -> np.ndarray:
        return self._x.copy()

    def set_state(self, x) -> None:
        self._x = np.array(x, dtype=float).reshape(4)

    def state_scale(self) -> np.ndarray:
        xs = self.x_scale
        return np.array([xs, xs, xs * self._omega, xs * self._omega])

    def _rhs(self, t, y):
        factor = 1.0
        if self._envelope is not None:  # ramped start: F e(t), t in drive periods
            factor = float(self._envelope.factor(t * self._omega / (2 * math.pi)))
        return self.eq.rhs(t, y, self._omega, self._phase, factor)

    def run(self, periods: int, envelope=None) -> PeriodRecord:
        """``periods`` whole drive periods from the current boundary state; ``envelope``
        (a :class:`~design.simulation.steady.Ramp`): drive amplitude F·e(t) over this run."""
        self._envelope = envelope
        try:
            return self._run(periods)
        finally:
            self._envelope = None

    def _run(self, periods: int) -> PeriodRecord:
        N = self.samples_per_period
        T = 2 * math.pi / self._omega
        t_eval = np.arange(periods * N + 1) * (T / N)
        t_eval[-1] = periods * T
        xs = self.x_scale
        atol = self.rtol * np.array([xs, xs, xs * self._omega, xs * self._omega])
        Y, nfev = integrate(self._rhs, self._x, t_eval, rtol=self.rtol, atol=atol,
                            method=self.method)
        self.nfev += nfev
        y = Y.T
        v = (y[2, :-1] - y[3, :-1]).reshape(periods, N)  # ẋ = ẋ_s - ż
        z = y[1, :-1].reshape(periods, N)
        states = y[:, ::N].T.copy()
        self._x = y[:, -1].copy()
        return PeriodRecord(v=v, z=z, states=states)
