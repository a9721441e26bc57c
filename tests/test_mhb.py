"""Multi-harmonic balance (design.physics.mhb, mhb_singular): derivation checks, independent
methods (time integration of Eq. (1) and of the exact law (3), Newton shooting with Floquet
multipliers, the closed-form single-harmonic isola analysis) and the topology of the FRC."""

import math

import numpy as np
import pytest

from shared import FIG3A
from design.errors import InputError
from design.physics import floquet as fq
from design.physics import isola, mhb
from design.physics import mhb_singular as ms
from design.physics.hb import cubic_coefficients, frc_branches, positive_roots
from design.physics.response import frc
from design.physics.params import attachment_force, rig_params

# ----------------------------------------------------------------------------------------
# Shared results (computed once)
# ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def fig3a_frc():
    return mhb.mhb_frc(FIG3A, (0.2, 1.8), harmonics="auto")


@pytest.fixture(scope="module")
def table3_cubic(table3):
    s = mhb.system_from_rig(table3, "cubic")
    f = s.scale.f_s_hz
    return mhb.mhb_frc(s, (15 / f, 45 / f), harmonics="auto")


@pytest.fixture(scope="module")
def table3_exact(table3):
    s = mhb.system_from_rig(table3, "exact")
    f = s.scale.f_s_hz
    return mhb.mhb_frc(s, (15 / f, 45 / f), harmonics="auto")


@pytest.fixture(scope="module")
def fig3a_intervals():
    return ms.mhb_gamma_intervals(FIG3A.mu, FIG3A.Omega0, FIG3A.zeta_s, FIG3A.zeta)


def _orbit_state(bs, x, Om, scale=1.0, omega=None):
    """(y_s, w, y_s', w') at θ = 0 from coefficients (τ-derivatives; physical if scaled)."""
    om = Om if omega is None else omega
    ys, w = bs.complex_coefficients(x, 0), bs.complex_coefficients(x, 1)
    k = np.array(bs.ks, float)
    return scale * np.array([ys.real.sum(), w.real.sum(), (om * k * -ys.imag).sum(), (om * k * -w.imag).sum()])


def _stable_points(res, per_run=2, min_run=6):
    out = []
    for bi, b in enumerate(res.branches):
        st = np.flatnonzero(b.stability == "stable")
        for run in np.split(st, np.flatnonzero(np.diff(st) > 1) + 1):
            if run.size < min_run:
                continue
            for k in run[np.linspace(0, run.size - 1, per_run + 2).round().astype(int)[1:-1]]:
                out.append((bi, int(k)))
    return out


# ----------------------------------------------------------------------------------------
# Input
# ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("H", [4, 0, -1, 2, True, 3.0, "4", "three", 101, 10001])
def test_bad_harmonics(H):
    with pytest.raises(InputError) as e:
        mhb.check_harmonics(H)
    assert e.value.field == "--harmonics"
    assert e.value.allowed == "must be an odd integer from 1 to 99 or auto"


def test_good_harmonics():
    assert mhb.check_harmonics("auto") == "auto"
    assert mhb.check_harmonics(5) == 5 and mhb.check_harmonics("7") == 7
    assert mhb.check_harmonics(np.int64(9)) == 9 and mhb.check_harmonics(99) == 99


def test_exact_law_needs_a_rig():
    with pytest.raises(InputError) as e:
        mhb.mhb_frc(FIG3A, (0.5, 1.0), law="exact")
    assert e.value.field == "--law"


def test_not_converged_is_one_line():
    """A balance that cannot reach the tolerance within max_harmonics: an InputError-style
    one-line message, no result."""
    with pytest.raises(mhb.BalanceNotConverged) as e:
        mhb.mhb_frc(FIG3A, (0.2, 1.8), harmonics="auto", max_harmonics=5)
    assert isinstance(e.value, InputError) and "\n" not in str(e.value)
    assert "did not converge" in str(e.value)


@pytest.mark.slow  # the trace of a nearly undamped resonance: 5-10 s
def test_orbits_lost_when_raising_H_end_the_raise_at_once(table3):
    """A nearly undamped shaker (ζ_s = 3e-5, Table 3 otherwise): carrying the traced curve to
    a higher H loses orbits at two H in turn, and every later H would start from their wreck
    (before: H raised to 41 regardless, minutes for ζ_s ~ 1e-6). One line naming the H and the
    damping."""
    import dataclasses

    from design.physics.params import rig_params

    p = dataclasses.replace(rig_params(table3).dimensionless, zeta_s=3e-5)
    with pytest.raises(mhb.BalanceNotConverged) as e:
        mhb.mhb_frc(p, (0.5, 1.6), harmonics="auto")
    msg = str(e.value)
    assert "\n" not in msg and "lost orbits of the traced curve at H = " in msg
    h1, h2 = (int(h) for h in msg.split("at H = ")[1].split(":")[0].split(" and "))
    assert h2 == h1 + 2 and h2 < 41 and "zeta_s = 3e-05" in msg


# ----------------------------------------------------------------------------------------
# The force laws and the residual
# ----------------------------------------------------------------------------------------

def test_exact_law_constants(table3):
    """κ, λ, λ0 of the dimensionless Eq. (3): Ω0² = κ(1 - λ0/λ) and γ = κλ0/(2λ³) equal the
    Eq. (4b, 4c) values of the rig (rig_params), and f(wX)/(μF) = Ω0²w + g_nl(w)."""
    rp = rig_params(table3)
    law = mhb.system_from_rig(table3, "exact").law
    a, s = table3.attachment, table3.shaker
    assert law.kappa == pytest.approx(2 * a.pairs * a.line_stiffness / (rp.mu * s.stiffness), rel=1e-14)
    assert law.lam == pytest.approx(a.length / rp.x_scale, rel=1e-14)
    assert law.lin == pytest.approx(law.kappa * (1 - law.lam0 / law.lam), rel=1e-12)
    assert law.lin == pytest.approx(rp.Omega0**2, rel=1e-10)
    assert law.cubic_gamma == pytest.approx(law.kappa * law.lam0 / (2 * law.lam**3), rel=1e-14)
    assert law.cubic_gamma == pytest.approx(rp.gamma, rel=1e-10)
    w = np.linspace(-60, 60, 41)
    phys = attachment_force(w * rp.x_scale, a.line_stiffness, a.length, a.free_length, a.pairs)
    assert np.allclose(law.lin * w + law.g(w), phys / (rp.mu * s.force), rtol=1e-9, atol=1e-12)
    # small w: the Maclaurin cubic; blend 0: exactly the cubic
    assert law.g(1e-3) / (law.cubic_gamma * 1e-9) == pytest.approx(1, rel=1e-6)
    assert np.allclose(law.with_blend(0.0).g(w), law.cubic_gamma * w**3, rtol=1e-13)
    # F scales λ, λ0 as 1/F; γ ∝ F²
    l2 = law.with_param(2 * s.force)
    assert l2.lam == pytest.approx(law.lam / 2) and l2.cubic_gamma == pytest.approx(4 * rp.gamma, rel=1e-12)


@pytest.mark.parametrize("which", ["cubic", "exact", "blend"])
def test_law_derivatives(table3, which):
    law = mhb.system_from_rig(table3, "exact").law
    if which == "cubic":
        law = mhb.CubicLaw(0.5, 0.03)
    elif which == "blend":
        law = law.with_blend(0.4)
    w = np.linspace(-80, 80, 17)
    h = 1e-5
    assert np.allclose(law.dg(w), (law.g(w + h) - law.g(w - h)) / (2 * h), rtol=1e-7, atol=1e-9)
    assert np.allclose(law.d2g(w), (law.dg(w + h) - law.dg(w - h)) / (2 * h), rtol=1e-6, atol=1e-9)
    g, dg = law.g_dg(w)  # the Jacobian's pair: the same numbers as the two calls
    assert np.array_equal(g, law.g(w)) and np.array_equal(dg, law.dg(w))
    p = law.param
    hp = 1e-6 * p
    gp = (law.with_param(p + hp).g(w) - law.with_param(p - hp).g(w)) / (2 * hp)
    assert np.allclose(law.dp(w), gp, rtol=1e-6, atol=1e-9 * np.abs(gp).max())
    dgp = (law.with_param(p + hp).dg(w) - law.with_param(p - hp).dg(w)) / (2 * hp)
    assert np.allclose(law.dwp(w), dgp, rtol=1e-6, atol=1e-9 * np.abs(dgp).max())


@pytest.mark.parametrize("law", ["cubic", "exact"])
def test_analytic_jacobian(table3, law):
    s = mhb.system_from_rig(table3, law)
    bs = mhb.Basis(mhb.harmonic_set(7), alias=s.law.alias)
    rng = np.random.default_rng(3)
    x = rng.normal(size=(3, bs.n)) * np.r_[np.ones(bs.m), 20 * np.ones(bs.m)]
    Om = np.array([0.7, 0.9, 1.1])
    _, J, RO = mhb.jacobian(x, Om, s, bs)
    h = 1e-6
    for i in range(bs.n):
        e = np.zeros(bs.n)
        e[i] = h * max(1, abs(x[0, i]))
        fd = (mhb.residual(x + e, Om, s, bs) - mhb.residual(x - e, Om, s, bs)) / (2 * e[i])
        assert np.allclose(J[:, :, i], fd, rtol=1e-6, atol=1e-6 * np.abs(J).max())
    fd = (mhb.residual(x, Om + h, s, bs) - mhb.residual(x, Om - h, s, bs)) / (2 * h)
    assert np.allclose(RO, fd, rtol=1e-6, atol=1e-6 * np.abs(RO).max())


def test_h1_is_the_first_harmonic_balance():
    """At H = 1 the AFT of γw³ is exactly (3/4)|W|²W: hb's solutions are roots of the
    balance, and the H = 1 FRC lies on hb's amplitude relation with hb's folds."""
    Om = np.linspace(0.3, 1.6, 60)
    R = positive_roots(Om, FIG3A)
    s = mhb.system_from_params(FIG3A)
    bs = mhb.Basis((1,))
    for j in range(3):
        ok = np.isfinite(R[:, j])
        x = mhb._x_from_hb(Om[ok], R[ok, j], FIG3A, bs)
        assert np.abs(mhb.residual(x, Om[ok], s, bs)).max() < 1e-12 * max(1, np.abs(x).max())
    res = mhb.mhb_frc(FIG3A, (0.2, 1.8), harmonics=1)
    for b in res.branches:  # the cubic in r of hb (A.3), relative residual
        c = cubic_coefficients(b.Omega, FIG3A)
        powers = np.stack([b.r**3, b.r**2, b.r, np.ones_like(b.r)], axis=1)
        rel = np.abs(np.sum(c * powers, axis=1)) / np.sum(np.abs(c * powers), axis=1)
        assert rel.max() < 1e-10
    hb_res = frc(np.linspace(0.2, 1.8, 1500), FIG3A)
    f_hb = sorted(s.Omega for s in hb_res.special_points if s.kind == "fold")
    f_mhb = sorted(s.Omega for s in res.special_points if s.kind == "fold")
    assert np.allclose(f_hb, f_mhb, rtol=1e-7)
    assert math.isnan(res.convergence) and res.harmonics == 1


def test_even_harmonics_vanish():
    """Symmetry (y, τ) -> (-y, τ + T/2): solved with all harmonics 0..7 from a start with
    even harmonics and a mean, the orbit has even coefficients at round-off."""
    Om = 0.3146  # Fig. 3 (a), stable lower part of the main curve
    odd = mhb.balance(FIG3A, Om, 7)
    assert odd.converged
    ks = list(range(8))
    bs = mhb.Basis(ks)
    x0 = bs.embed(odd.x, odd.basis)
    rng = np.random.default_rng(1)
    even = np.array([k % 2 == 0 for k, _ in bs.cols] * 2)
    x0[even] = 0.05 * rng.normal(size=even.sum()) * np.abs(x0).max()
    full = mhb.balance(FIG3A, Om, ks, x0=x0)
    assert full.converged and full.residual < 1e-12
    assert np.abs(full.x[even]).max() < 1e-12 * np.abs(full.x).max()
    assert np.allclose(full.x[~even], odd.x, rtol=0, atol=1e-11 * np.abs(odd.x).max())


# ----------------------------------------------------------------------------------------
# Branches
# ----------------------------------------------------------------------------------------

def _same_topology(res, grid, p):
    """Every single-harmonic branch has its curve at H (kind, closed), none missed, none extra."""
    b1 = frc_branches(grid, p)
    assert len(res.branches) == len(b1)
    for a, b in zip(sorted(b1, key=lambda x: (x.kind, x.Omega.min())),
                    sorted(res.branches, key=lambda x: (x.kind, x.Omega.min()))):
        assert a.kind == b.kind and bool(a.closed) == bool(b.closed)
        assert abs(a.Omega.min() / b.Omega.min() - 1) < 0.05 and abs(a.Omega.max() / b.Omega.max() - 1) < 0.05
    assert not res.notes


def test_fig3a_branches(fig3a_frc):
    res = fig3a_frc
    _same_topology(res, np.linspace(0.2, 1.8, 600), FIG3A)
    assert res.harmonics >= 9 and res.convergence < 1e-5 and res.law == "cubic"
    det = [b for b in res.branches if b.kind == "detached"]
    assert len(det) == 1 and det[0].closed and det[0].end == ("closed", "closed")
    # the closed curve's polyline closes
    assert np.allclose(det[0].x[0], det[0].x[-1]) and det[0].Omega[0] == det[0].Omega[-1]
    for b in res.branches:
        nh = len(res.branches[0].harmonics)
        assert b.harmonic_amplitudes["w"].shape == (b.Omega.size, nh)
        assert np.allclose(b.r, b.harmonic_amplitudes["w"][:, 0] ** 2)
        assert np.all(np.isin(b.stability, ["stable", "unstable", "quasi_periodic"]))
        assert b.floquet_stability is b.stability
        ys, w, y = (b.harmonic_amplitudes[k] for k in ("y_s", "w", "y"))
        assert np.all(y <= ys + w + 1e-12) and np.all(y >= np.abs(ys - w) - 1e-12)
    assert all(sp.method == "mhb" and sp.converged for sp in res.special_points)


def test_auto_converged_independently(fig3a_frc):
    """The auto curve against a fresh balance with H + 4 at fixed Ω (points away from folds)."""
    res = fig3a_frc
    bs = mhb.Basis(mhb.harmonic_set(res.harmonics))
    checked = 0
    for b in res.branches:
        for k in np.linspace(2, b.Omega.size - 3, 9).round().astype(int):
            if abs(b.Omega[k + 1] - b.Omega[k - 1]) < 1e-3 * b.Omega[k]:
                continue  # near a fold: fixed-Ω Newton is ill-conditioned there
            hi = mhb.balance(FIG3A, b.Omega[k], res.harmonics + 4,
                             x0=mhb.Basis(mhb.harmonic_set(res.harmonics + 4)).embed(b.x[k], bs))
            assert hi.converged
            assert abs(abs(hi.coefficients("w")[0]) / b.W[k] - 1) < 1e-5
            checked += 1
    assert checked >= 15


def test_table3_branches(table3_cubic, table3_exact, table3):
    rp = rig_params(table3)
    grid = np.linspace(15, 45, 600) / rp.f_s_hz
    for res in (table3_cubic, table3_exact):
        _same_topology(res, grid, rp.dimensionless)
        assert res.convergence < 1e-5
        for b in res.branches:
            assert b.acc is not None and np.all(b.acc > 0)
            # the first-harmonic acceleration of m: (Ω ω_s)² |Y1| X
            y1 = b.harmonic_amplitudes["y"][:, 0]
            assert np.allclose(b.acc, (b.Omega * rp.omega_s) ** 2 * y1 * rp.x_scale, rtol=1e-12)
    assert table3_exact.law == "exact"


# ----------------------------------------------------------------------------------------
# Stability
# ----------------------------------------------------------------------------------------

@pytest.mark.slow
def test_monodromy_matches_shooting_and_converges(fig3a_frc):
    """Multipliers of the balanced orbit = those of the shot periodic orbit (Newton shooting,
    2048 RK4 steps), and the default (adaptive steps, Richardson) agrees with 4096 RK4 steps."""
    res = fig3a_frc
    bs = mhb.Basis(mhb.harmonic_set(res.harmonics))
    s = mhb.system_from_params(FIG3A)
    X = np.concatenate([b.x for b in res.branches])
    Om = np.concatenate([b.Omega for b in res.branches])
    P, _, _ = mhb.monodromy(X, Om, s, bs)
    Pref, _, _ = mhb.monodromy(X, Om, s, bs, steps=4096)
    assert (np.abs(P - Pref).max(axis=(1, 2)) / np.abs(Pref).max(axis=(1, 2))).max() < 1e-7
    pts = [(b, k) for b in res.branches
           for k in np.linspace(1, b.Omega.size - 2, 4).round().astype(int)]
    Om_k = np.array([b.Omega[k] for b, k in pts])
    # one batch: each orbit's Newton iterates and period maps are those of shooting it alone
    orb = fq.shoot(Om_k, np.stack([_orbit_state(bs, b.x[k], b.Omega[k]) for b, k in pts]),
                   FIG3A, steps=2048)
    assert orb.converged.all()
    for j, (b, k) in enumerate(pts):
        _, m, _ = mhb.monodromy(b.x[k:k + 1], [b.Omega[k]], s, bs)
        a, c = np.sort_complex(m[0]), np.sort_complex(orb.multipliers[j])
        assert np.abs(a - c).max() < 1e-6 * max(1, np.abs(c).max())


def test_table3_special_points_match_floquet_shooting(table3, table3_cubic):
    """Neimark–Sacker points and folds of the Table 3 rig within 0.01 Hz of Newton shooting
    with Floquet multipliers (recomputed here: hb.frc(..., floquet=True); regression values
    of the project: NS 35.75 / 41.23 / 29.91 Hz, folds 35.23 / 22.66 / 30.18 Hz)."""
    rp = rig_params(table3)
    ref = frc(np.linspace(15, 45, 1500) / rp.f_s_hz, rp.dimensionless, floquet=True)
    fs = rp.f_s_hz
    for kind in ("neimark_sacker", "fold"):
        shot = sorted(s.Omega * fs for s in ref.special_points if s.method == "floquet" and s.kind == kind)
        mine = sorted(s.Omega * fs for s in table3_cubic.special_points if s.kind == kind)
        assert len(shot) == 3 and len(mine) == 3
        assert np.abs(np.array(shot) - np.array(mine)).max() < 0.01, (kind, shot, mine)
    assert not any(s.kind == "symmetry_breaking" for s in table3_cubic.special_points)


def test_labels_change_at_special_points(table3_cubic):
    """Between two consecutive special points (or ends) a branch keeps one label; the labels
    change only at a fold, Neimark–Sacker or symmetry-breaking point."""
    res = table3_cubic
    for bi, b in enumerate(res.branches):
        sp_om = [s.Omega for s in res.special_points if s.branch == bi]
        changes = np.flatnonzero(b.stability[1:] != b.stability[:-1])
        for k in changes:
            near = [o for o in sp_om if abs(o - b.Omega[k]) <= abs(b.Omega[k + 1] - b.Omega[k]) + 1e-12
                    or abs(o - b.Omega[k + 1]) < 1e-12]
            # the collision of a complex pair outside the circle on the real axis relabels
            # quasi_periodic <-> unstable without a bifurcation
            pair = {b.stability[k], b.stability[k + 1]} == {"quasi_periodic", "unstable"}
            assert near or pair


# ----------------------------------------------------------------------------------------
# Accuracy against time integration (independent method)
# ----------------------------------------------------------------------------------------

@pytest.mark.slow
def test_fig3a_against_time_integration(fig3a_frc):
    """Fig. 3 (a): the converged balance's |W1| agrees with the periodic orbits of Eq. (1) by
    time integration (Newton shooting on the RK4 trajectory, 256 steps a period, started from
    the single-harmonic solution; the same orbits as scipy's DOP853 integrated to steady state
    to 1e-7, tests/test_lumped.py) to 1e-4 at two frequencies of every stable run of every
    branch, the detached curve's lower branch included; the single-harmonic balance is off by
    percent there."""
    from design.physics.hb import initial_state

    res = fig3a_frc
    pts = _stable_points(res)
    assert sum(res.branches[bi].kind == "detached" for bi, _ in pts) >= 2
    Om = np.array([res.branches[bi].Omega[k] for bi, k in pts])
    W_mhb = np.array([res.branches[bi].W[k] for bi, k in pts])
    r = []
    for o, w in zip(Om, W_mhb):
        r1 = positive_roots([o], FIG3A)[0]
        r1 = r1[np.isfinite(r1)]
        r.append(r1[np.argmin(np.abs(np.sqrt(r1) - w))])
    r = np.array(r)
    x0 = initial_state(Om, r, FIG3A)
    orb = fq.shoot(Om, x0, FIG3A, steps=256)
    far = ~orb.converged  # Newton from the first harmonic too far: integrate towards the orbit
    if far.any():
        x = x0[far]
        for _ in range(60):  # the stable orbit attracts: 60 periods of plain time integration
            x, _ = fq.period_map(x, Om[far], FIG3A, steps=256)
        again = fq.shoot(Om[far], x, FIG3A, steps=256)
        orb.x0[far], orb.converged[far] = again.x0, again.converged
    assert orb.converged.all()
    _, W_t, _ = fq.orbit_harmonics(orb.x0, Om, FIG3A, steps=256)
    assert np.max(np.abs(np.abs(W_t) / W_mhb - 1)) < 1e-4
    assert np.max(np.abs(np.sqrt(r) / np.abs(W_t) - 1)) > 0.02  # single-harmonic: percent off


@pytest.mark.slow
def test_table3_exact_law_against_lumped_integration(table3, table3_exact):
    """Table 3 rig, exact line law Eq. (3): the balance's first harmonic of z agrees with
    LumpedSimulator(force="exact") (DOP853, rtol 1e-11; started on the balanced orbit and
    integrated until it changes by < 1e-10 per 10 periods) to 1e-4 on every stable run."""
    from design.simulation.lumped import LumpedSimulator

    res = table3_exact
    sc = res.system.scale
    bs = mhb.Basis(mhb.harmonic_set(res.harmonics), alias=res.system.law.alias)
    sim = LumpedSimulator(table3, force="exact", rtol=1e-11, samples_per_period=64)
    pts = _stable_points(res)
    assert sum(res.branches[bi].kind == "detached" for bi, _ in pts) >= 2
    for bi, k in pts:
        b = res.branches[bi]
        Om = b.Omega[k]
        sim.set_frequency(Om * sc.f_s_hz)
        sim.set_state(_orbit_state(bs, b.x[k], Om, sc.x_scale, Om * sc.omega_s))
        prev = None
        for _ in range(100):
            z = sim.run(10).z[-1]
            a = abs(2 / z.size * np.sum(z * np.exp(-2j * np.pi * np.arange(z.size) / z.size))) / sc.x_scale
            if prev is not None and abs(a - prev) < 1e-10 * a:
                break
            prev = a
        else:
            pytest.fail("did not settle")
        assert abs(a / b.W[k] - 1) < 1e-4, (b.kind, Om * sc.f_s_hz)


@pytest.mark.slow
def test_isola_orbits_are_periodic_orbits(fig3a_frc):
    """Orbits of the converged detached curve, stable and unstable, shot with Newton
    (Floquet, 2048 RK4 steps) from the balance's state, converge onto themselves."""
    res = fig3a_frc
    bs = mhb.Basis(mhb.harmonic_set(res.harmonics))
    det = [b for b in res.branches if b.closed][0]
    for k in np.linspace(3, det.Omega.size - 4, 6).round().astype(int):
        x0 = _orbit_state(bs, det.x[k], det.Omega[k])
        orb = fq.shoot([det.Omega[k]], x0[None], FIG3A, steps=2048)
        assert orb.converged[0]
        assert np.abs(orb.x0[0] - x0).max() < 1e-7 * np.abs(x0).max()
    assert {"stable", "unstable"} <= set(det.stability)


# ----------------------------------------------------------------------------------------
# Singular points and the converged intervals
# ----------------------------------------------------------------------------------------

def test_singular_points_h1_equal_isola():
    """At H = 1 the augmented system's solutions are isola.gamma_intervals' singular points."""
    for args in ((0.2, 0.2, 0.02, 0.03), (0.0188, 0.543, 0.0148, 0.004), (0.015, 0.3, 0.02, 0.01)):
        ref = isola.gamma_intervals(*args)
        iv = ms.mhb_gamma_intervals(*args, harmonics=1)
        assert len(iv.singular_points) == len(ref.singular_points)
        for a, b in zip(iv.singular_points, ref.singular_points):
            assert a.gamma == pytest.approx(b.gamma, rel=1e-10)
            assert a.Omega == pytest.approx(b.Omega, rel=1e-10) and a.W == pytest.approx(b.W, rel=1e-9)
            assert (a.kind, a.event) == (b.kind, b.event)
        assert np.allclose(iv.inner, ref.inner, rtol=1e-10) and np.allclose(iv.outer, ref.outer, rtol=1e-10)


@pytest.mark.parametrize("law", ["cubic", "exact"])
def test_augmented_jacobians(table3, law):
    """Analytic Jacobians of the singular-point and fold systems against finite differences."""
    s = mhb.system_from_rig(table3, law)
    bs = mhb.Basis(mhb.harmonic_set(5), alias=s.law.alias)
    rng = np.random.default_rng(5)
    n = bs.n
    v = np.concatenate([rng.normal(size=bs.m), 20 * rng.normal(size=bs.m), [0.9, s.law.param],
                        rng.normal(size=n)])
    c = rng.normal(size=n)
    rho = np.linspace(0.3, 1, bs.m)
    for fun in (lambda y: ms._aug(y, c, s, bs), lambda y: ms._aug(y, c, s, bs, rho),
                lambda y: ms._fold_system(y, c, s, bs)):
        F, A = fun(v)
        for i in range(v.size):
            h = 1e-6 * max(1.0, abs(v[i]))
            e = np.zeros(v.size)
            e[i] = h
            fd = (fun(v + e)[0] - fun(v - e)[0]) / (2 * h)
            assert np.allclose(A[:, i], fd, rtol=1e-5, atol=1e-6 * np.abs(A).max()), i


def _crossing(Omega, Om):
    """Indices k of the chords (k, k+1) of a branch that span Ω = Om."""
    return np.flatnonzero((np.minimum(Omega[:-1], Omega[1:]) <= Om) & (Om <= np.maximum(Omega[:-1], Omega[1:])))


def _closed_kinds(res):
    """(inner/outer, Ω band) of every closed curve: inner if below every main curve in |W1|."""
    mains = [b for b in res.branches if b.kind == "main"]
    out = []
    for b in res.branches:
        if not b.closed:
            continue
        Om = 0.5 * (b.Omega.min() + b.Omega.max())
        Wm = [m.W[k] for m in mains for k in _crossing(m.Omega, Om)]
        out.append(("inner" if max(b.W[_crossing(b.Omega, Om)]) < min(Wm) else "outer",
                    b.Omega.min(), b.Omega.max()))
    return out


def _check_ends(iv, system, window, H):
    """±1 % either side of each end: a closed curve of the interval's kind inside, none outside."""
    for what, ivs, ends in (("inner", iv.inner, iv.inner_ends), ("outer", iv.outer, iv.outer_ends)):
        for (lo, hi), (a, b) in zip(ivs, ends):
            for sp, side in ((a, +1), (b, -1)):
                if sp is None:
                    continue
                for f in (1.01, 0.99):
                    val = sp.param * f  # γ (cubic) or F (exact law)
                    inside = (f > 1) == (side > 0)
                    res = mhb.mhb_frc(system.with_param(val), window, harmonics=H, stability=False,
                                      extra_seeds=ms.isola_seeds(sp, system, val))
                    kinds = [k for k, *_ in _closed_kinds(res)]
                    if inside:
                        assert kinds.count(what) == 1, (what, sp.kind, val, kinds)
                    else:
                        assert what not in kinds, (what, sp.kind, val, kinds)


@pytest.mark.slow
def test_fig3a_intervals_checked_by_continuation(fig3a_intervals):
    """Fig. 3 (a)'s converged inner and outer γ-intervals: at ±1 % of each end continuation
    of the converged balance finds the closed curve inside and none outside."""
    iv = fig3a_intervals
    assert len(iv.inner) == 1 and len(iv.outer) == 1
    system = mhb.MHBSystem(FIG3A.mu, FIG3A.zeta_s, FIG3A.zeta, mhb.CubicLaw(FIG3A.Omega0, FIG3A.gamma))
    _check_ends(iv, system, (0.25, 1.1), iv.harmonics)
    # γ = 0.022 of Fig. 3 (a) is inside the converged inner interval (the paper's isola)
    assert iv.inner[0][0] < 0.022 < iv.inner[0][1]


def test_fig3a_intervals(fig3a_intervals):
    """Regression values of the project (converged balance, tol 1e-5): inner
    (0.020909, 0.025517), outer (0.0012694, 0.0042606); single-harmonic
    (0.021706, 0.026026) and (0.0012625, 0.0024819). The outer interval's upper end of the
    single-harmonic model does not persist with H (note)."""
    iv = fig3a_intervals
    assert iv.inner[0] == pytest.approx((0.020909, 0.025517), rel=1e-4)
    assert iv.outer[0] == pytest.approx((0.0012694, 0.0042606), rel=1e-4)
    assert [e.kind for e in iv.inner_ends[0]] == ["simple_bifurcation", "isola_centre"]
    assert [e.kind for e in iv.outer_ends[0]] == ["isola_centre", "simple_bifurcation"]
    assert iv.inner_ends[0][1].event == "vanishes" and iv.outer_ends[0][0].event == "born"
    assert len(iv.notes) == 1 and "does not persist" in iv.notes[0]
    d = iv.to_json()
    assert {"singular_points", "inner_gamma_intervals", "outer_gamma_intervals", "harmonics", "law"} <= set(d)


def test_which_end_moves_more(fig3a_intervals, table3):
    """The lower end of the inner interval (the simple bifurcation, at the larger amplitude)
    moves more with H than the upper end (the isola centre, small amplitude)."""
    rp = rig_params(table3)
    for args, iv in (((FIG3A.mu, FIG3A.Omega0, FIG3A.zeta_s, FIG3A.zeta), fig3a_intervals),
                     ((rp.mu, rp.Omega0, rp.zeta_s, rp.zeta), None)):
        iv = iv or ms.mhb_gamma_intervals(*args)
        ref = isola.gamma_intervals(*args)
        (lo, hi), (lo1, hi1) = iv.inner[0], ref.inner[0]
        assert abs(math.log(lo / lo1)) > 1.5 * abs(math.log(hi / hi1))
        e_lo, e_hi = iv.inner_ends[0]
        assert e_lo.W > e_hi.W


def test_table3_force_intervals(table3):
    """The rig's F-intervals: exact law (F the parameter) and cubic law (F = F_rig √(γ/γ_rig));
    γ reported is the equivalent γ of the law's Maclaurin cubic at F; F = 1.8 N is inside."""
    rp = rig_params(table3)
    F = table3.shaker.force
    ex = ms.mhb_force_intervals(table3, law="exact")
    cu = ms.mhb_force_intervals(table3, law="cubic")
    for iv in (ex, cu):
        assert len(iv.inner) == 1 and len(iv.inner_force) == 1
        (g_lo, g_hi), (f_lo, f_hi) = iv.inner[0], iv.inner_force[0]
        assert f_lo < F < f_hi
        assert g_lo == pytest.approx(rp.gamma * (f_lo / F) ** 2, rel=1e-10)
        assert g_hi == pytest.approx(rp.gamma * (f_hi / F) ** 2, rel=1e-10)
        assert not iv.notes
        assert "inner_force_intervals" in iv.to_json()
    # the exact law hardens less at large amplitude: its interval sits slightly higher in F,
    # by less than one per cent here (z/l < 0.1 at the ends)
    assert ex.inner_force[0][0] > cu.inner_force[0][0]
    assert ex.inner_force[0][0] / cu.inner_force[0][0] - 1 < 0.01


@pytest.mark.slow
def test_table3_exact_force_interval_checked_by_continuation(table3):
    iv = ms.mhb_force_intervals(table3, law="exact")
    iv.outer, iv.outer_ends = [], []  # the outer curves sit at |W| ~ 200: checked on Fig. 3 (a)
    system = mhb.system_from_rig(table3, "exact")
    f = system.scale.f_s_hz
    _check_ends(iv, system, (15 / f, 40 / f), iv.harmonics)
