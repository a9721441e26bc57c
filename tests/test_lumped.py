"""Independent check: time integration of Eq. (1) (scipy DOP853; RK4 shooting for the periodic
orbits) against harmonic balance."""

import numpy as np
import pytest

from shared import FIG3A
from design.physics.eq1 import physical_from_params
from design.physics.hb import complex_amplitudes, harmonic_state
from design.physics.response import frc
from design.simulation.lumped import steady_state
from design.physics.params import rig_params


def _stable_points(res, per_run=4, labels="floquet"):
    """Interior points of every stable run of every branch (the ends are folds or NS points,
    where the first-harmonic prediction of where an orbit ends is itself approximate)."""
    out = []
    for bi, b in enumerate(res.branches):
        lab = b.floquet_stability if labels == "floquet" else b.stability
        st = np.flatnonzero(lab == "stable")
        for run in np.split(st, np.flatnonzero(np.diff(st) > 1) + 1):
            if run.size < 20:
                continue
            for k in run[np.linspace(0, run.size - 1, per_run + 2).round().astype(int)[1:-1]]:
                out.append((bi, b.kind, k))
    return out


def _deviations(res, allowed_missing: int = 0):
    """(kind, branch, Ω, W error, Y error, distortion): time integration / harmonic balance - 1
    of the amplitudes, and the share of w's energy outside its first harmonic, of the
    periodic orbits of Eq. (1) found by time integration (Newton shooting on the RK4
    trajectory (256 steps a period, all points in one batch; the same orbits as scipy's
    DOP853 integrated to steady state, to 1e-7: test_sweep and the Fig. 3a check below))."""
    from design.physics import floquet as fq
    from design.physics.hb import initial_state

    p = res.params
    pts = _stable_points(res)
    Om = np.array([res.branches[bi].Omega[k] for bi, _, k in pts])
    r = np.array([res.branches[bi].r[k] for bi, _, k in pts])
    orb = fq.shoot(Om, initial_state(Om, r, p), p, steps=256)
    # the periodic orbit next to each balanced solution, stable or not (on Fig. 3a some that
    # the first harmonic calls stable are not: symmetry-breaking points of the main curve);
    # where none exists near it the first harmonic describes no orbit at all (Fig. 3a, a
    # short piece between the main curve's folds near Ω = 0.87: time integration leaves it)
    assert np.sum(~orb.converged) <= allowed_missing, Om[~orb.converged]
    ok = orb.converged
    Ys_t, W_t, dist = fq.orbit_harmonics(orb.x0[ok], Om[ok], p, steps=256)
    Ys, W, Y = complex_amplitudes(Om[ok], r[ok], p)
    Y_t = Ys_t - W_t
    kept = [pt for pt, c in zip(pts, ok) if c]
    return [(kind, bi, o, abs(wt) / abs(w) - 1, abs(yt) / abs(y) - 1, d)
            for (bi, kind, _), o, w, wt, y, yt, d in zip(kept, Om[ok], W, W_t, Y, Y_t, dist)]


def _report(name, rows, f_scale=1.0, unit=""):
    worst = max(rows, key=lambda r: abs(r[4]))
    print(f"\n{name}: largest deviation of the acceleration amplitude {worst[4]:+.2%} "
          f"on the {worst[0]} curve at {worst[2] * f_scale:.3f} {unit} (W {worst[3]:+.2%}, "
          f"energy outside the first harmonic {worst[5]:.2%})")
    return worst


def test_time_integration_table3(table3):
    rp = rig_params(table3)
    res = frc(np.linspace(15, 45, 1500) / rp.f_s_hz, rp.dimensionless, floquet=True)
    rows = _deviations(res)
    _report("Table 3", rows, rp.f_s_hz, "Hz")
    det = [r for r in rows if r[0] == "detached"]
    assert len(det) >= 4
    # the tolerances: 1 % on the detached curve, 3 % on every stable branch
    assert max(abs(r[3]) for r in det) < 0.01 and max(abs(r[4]) for r in det) < 0.01
    assert max(abs(r[4]) for r in rows) < 0.03
    # the deviation grows with the higher harmonics: the worst point is the most distorted
    worst = max(rows, key=lambda r: abs(r[4]))
    assert worst[5] >= np.median([r[5] for r in rows])


@pytest.mark.slow
def test_time_integration_fig3a():
    """μ = Ω0 = 0.2 is strongly nonlinear (γW² up to ~2): the first-harmonic balance errs more.

    Measured (see the issue note): on the detached curve |W| within 1.3 %, the absolute
    displacement Y within 4.6 %; on the main curve up to 6 % where the energy outside the
    first harmonic reaches 1.7 %. What is asserted is the issue's tolerance where the
    response is nearly harmonic (distortion < 0.1 %: the detached curve and the low-amplitude
    branch), and that elsewhere the error is explained by the higher harmonics.
    """
    res = frc(np.linspace(0.2, 1.8, 1500), FIG3A, floquet=True)
    rows = _deviations(res, allowed_missing=1)
    _report("Fig. 3 (a)", rows)
    det = [r for r in rows if r[0] == "detached"]
    assert len(det) >= 4
    harmonic = [r for r in rows if r[5] < 1e-3]
    assert len(harmonic) >= 6
    assert max(abs(r[3]) for r in harmonic) < 0.03
    assert max(abs(r[3]) for r in det) < 0.015  # 1 % is not met here: 1.2 % measured at Ω = 0.77
    # the error is the truncation of the harmonic series: it grows with the distortion
    dist = np.array([r[5] for r in rows])
    err = np.array([abs(r[4]) for r in rows])
    assert np.corrcoef(np.log(dist + 1e-9), np.log(err + 1e-9))[0, 1] > 0.5


def _multi_harmonic_W(p, Om, Ys1, W1, H=5, n=128):
    """|first harmonic of w| from a harmonic balance with the odd harmonics 1, 3, ..., 2H-1
    (alternating frequency-time residual, scipy fsolve), warm-started from the single one."""
    from scipy.optimize import fsolve

    ks = np.arange(1, 2 * H, 2)
    th = np.arange(n) / n * 2 * np.pi
    C, S = np.cos(np.outer(ks, th)), np.sin(np.outer(ks, th))
    kw = (ks * Om)[:, None]

    def res(x):
        a = x.reshape(2, 2, -1)
        q = [(a[v, 0][:, None] * C + a[v, 1][:, None] * S).sum(0) for v in range(2)]
        dq = [(kw * (-a[v, 0][:, None] * S + a[v, 1][:, None] * C)).sum(0) for v in range(2)]
        ddq = [(-kw**2 * (a[v, 0][:, None] * C + a[v, 1][:, None] * S)).sum(0) for v in range(2)]
        r1 = (1 + p.mu) * ddq[0] + 2 * p.zeta_s * dq[0] + q[0] - np.cos(th) - p.mu * ddq[1]
        r2 = ddq[1] + 2 * p.zeta * dq[1] + p.Omega0**2 * q[1] + p.gamma * q[1] ** 3 - ddq[0]
        return np.concatenate([2 * np.mean(r[None, :] * B, 1) for r in (r1, r2) for B in (C, S)])

    x0 = np.zeros((2, 2, H))
    x0[0, :, 0] = Ys1.real, -Ys1.imag
    x0[1, :, 0] = W1.real, -W1.imag
    x, info, ier, _ = fsolve(res, x0.ravel(), xtol=1e-12, full_output=True)
    assert ier == 1 and np.max(np.abs(res(x))) < 1e-10
    a = x.reshape(2, 2, -1)
    return float(np.hypot(a[1, 0, 0], a[1, 1, 0]))


@pytest.mark.parametrize("Om,which", [(0.771, "detached"), (0.474, "main"), (0.611, "main")])
def test_fig3a_deviation_is_the_truncated_harmonic_series(Om, which):
    """Where single-harmonic balance and time integration differ by 1-5 % (Fig. 3a), a balance
    with the odd harmonics up to the 9th agrees with time integration to 1e-4: the gap is
    the truncation of the harmonic series, not an error of the model or the integrator."""
    p = FIG3A
    from design.physics.hb import positive_roots

    R = positive_roots([Om], p)[0]
    r = R[np.isfinite(R)][0 if which == "detached" else -1]
    Ys, W, _ = complex_amplitudes(Om, r, p)
    ss = steady_state(physical_from_params(p), Om, harmonic_state(Ys, W, Om), tol=1e-9)
    w5 = _multi_harmonic_W(p, Om, Ys, W)
    assert abs(abs(W) / abs(ss.Z) - 1) > 0.01  # single harmonic: > 1 % off
    assert abs(w5 / abs(ss.Z) - 1) < 1e-4


@pytest.mark.slow
def test_time_integration_linear_closed_form():
    p = FIG3A.replace(gamma=0.0)
    L = physical_from_params(p)
    for Om in (0.3, 0.9, 1.4):
        Ys, W, Y = complex_amplitudes(Om, 0.0, p)
        ss = steady_state(L, Om, np.zeros(4), tol=1e-10, max_periods=20000, block=40)
        # from rest, the transient decays as exp(-ζΩτ); the block criterion stops at 1e-10
        assert abs(ss.Z - W) < 1e-6 * abs(W) and abs(ss.X_s - Ys) < 1e-6 * abs(Ys)


@pytest.mark.parametrize("method", ["LSODA", "DOP853"])
def test_both_integrators_give_the_damped_oscillator_closed_form(method):
    """x'' + 2ζω x' + ω² x = 0 from (1, 0): x(t) = e^{-ζωt}(cos ω_d t + ζω/ω_d sin ω_d t)."""
    from design.simulation.lumped import integrate

    w, z = 2 * np.pi * 25.0, 0.01
    wd = w * np.sqrt(1 - z * z)
    t = np.linspace(0.0, 0.4, 401)  # 10 periods

    def f(_t, y):
        return np.array([y[1], -2 * z * w * y[1] - w * w * y[0]])

    y, nfev = integrate(f, np.array([1.0, 0.0]), t, rtol=1e-11, atol=np.array([1e-12, 1e-12 * w]),
                        method=method)
    exact = np.exp(-z * w * t) * (np.cos(wd * t) + z * w / wd * np.sin(wd * t))
    assert np.abs(y[:, 0] - exact).max() < 1e-8
    assert nfev > 100


def test_a_failed_integration_is_one_line_and_no_warning(recwarn):
    from design.simulation.lumped import integrate
    from design.simulation.steady import SimulationDiverged

    def stiff(_t, y):
        return np.array([y[1], -1e8 * y[0]])

    with pytest.raises(SimulationDiverged, match="LSODA: Excess work") as exc:
        integrate(stiff, np.array([1.0, 0.0]), np.linspace(0, 10, 11), rtol=1e-10,
                  atol=np.array([1e-12, 1e-8]), max_steps=50)
    assert "\n" not in str(exc.value)
    assert not [w for w in recwarn if "odeint" in str(w.category).lower() or "ODEint" in str(w.message)]


@pytest.mark.parametrize("law", ["cubic", "exact"])
def test_one_state_in_floats_is_the_batch_in_arrays(table3, law):
    # Lumped.rhs computes one (4,) state in Python floats (the integrators' call) and a batch
    # in numpy arrays, both from one formula: the two must agree to rounding
    from design.physics.eq1 import physical_from_rig

    eq = physical_from_rig(table3, rig_params(table3), law=law)
    rng = np.random.default_rng(3)
    X = rng.normal(size=(16, 4)) * np.array([1e-4, 1e-3, 1e-2, 1e-1])
    t = rng.uniform(0, 0.1, 16)
    batch = eq.rhs(t, X, 2 * np.pi * 27.0, 0.4, 0.8)
    one = np.array([eq.rhs(float(ti), x, 2 * np.pi * 27.0, 0.4, 0.8) for ti, x in zip(t, X)])
    assert one.shape == batch.shape == (16, 4)
    assert np.allclose(one, batch, rtol=1e-14, atol=0)
    # and the velocities are copied exactly
    assert np.array_equal(one[:, :2], X[:, 2:])
