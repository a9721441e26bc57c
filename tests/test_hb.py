"""Harmonic balance: amplitude relation, roots, branches; closed forms and independent checks."""

import numpy as np
import pytest

from shared import FIG3A, FIG3B
from design.physics.hb import (amplitude_poly2d, complex_amplitudes, cubic_coefficients,
                               frc_branches, poly2d_eval, positive_roots)
from design.physics.response import frc
from design.physics.params import Params


def _linear_direct(Om, p):
    """γ = 0: solve the complex 2×2 system of (A.1, A.2) directly (no amplitude relation)."""
    out = []
    for w in np.atleast_1d(Om):
        M = np.array([[1 + p.mu, -p.mu], [-1.0, 1.0]])
        C = np.diag([2 * p.zeta_s, 2 * p.zeta])
        K = np.diag([1.0, p.Omega0**2])
        a = np.linalg.solve(K - w * w * M + 1j * w * C, np.array([1.0, 0.0]))
        out.append(a)
    return np.array(out)


def test_linear_limit_closed_form():
    p = FIG3A.replace(gamma=0.0)
    Om = np.linspace(0.05, 2.5, 400)
    res = frc(Om, p, special_points=False)
    assert len(res.branches) == 1 and res.branches[0].kind == "main"
    b = res.branches[0]
    inside = (b.Omega >= Om[0]) & (b.Omega <= Om[-1])
    a = _linear_direct(b.Omega[inside], p)
    Ys, W, Y = complex_amplitudes(b.Omega[inside], b.r[inside], p)
    np.testing.assert_allclose(np.abs(W), np.abs(a[:, 1]), rtol=1e-10)
    np.testing.assert_allclose(Ys, a[:, 0], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(Y, a[:, 0] - a[:, 1], rtol=1e-10, atol=1e-14)
    assert np.all(b.stability == "stable")  # a damped linear system is stable everywhere


@pytest.mark.parametrize("Omega0, gamma", [(0.54, 1e-9), (0.54, 1e-12), (0.54, 1e-16),
                                           (0.54, 1e-30), (3.0, 1e-9), (0.1, 3e-10)])
def test_weak_hardening_tends_to_the_linear_closed_form(Omega0, gamma):
    # γ → 0: one real root (the cubic's other two are a complex pair ~1/γ), within 1e-4 of
    # the linear response (the hardening moves it by < 3e-6 here) over two decades below and
    # one above the resonances, and an exact root of the cubic to 1e-13 (its residual in exact
    # rational arithmetic). The closed form found it as the difference of two ~1/γ numbers: at
    # γ = 1e-12 it was negative (no root) at 7010 of these 20001 frequencies, and 700 times too
    # large at others; at γ = 1e-9 it was off by a factor 2.4 near Ω = 0.005
    from fractions import Fraction

    p = Params(mu=0.2, Omega0=Omega0, gamma=gamma, zeta_s=0.02, zeta=0.03)
    Om = np.linspace(0.01 * min(1, Omega0), 10 * max(1, Omega0), 20001)
    R = positive_roots(Om, p)
    assert np.all(np.sum(np.isfinite(R), axis=1) == 1)
    lin = positive_roots(Om, p.replace(gamma=0.0))[:, 0]
    assert np.max(np.abs(R[:, 0] / lin - 1)) < 1e-4
    c = cubic_coefficients(Om, p)
    for k in range(0, Om.size, 97):
        r, ck = Fraction(R[k, 0]), [Fraction(v) for v in c[k]]
        terms = [ck[0] * r**3, ck[1] * r**2, ck[2] * r, ck[3]]
        assert abs(sum(terms)) / sum(abs(t) for t in terms) < 1e-13, Om[k]


def test_poly2d_matches_cubic_coefficients():
    for p in (FIG3A, FIG3B, Params(0.0188, 0.543, 0.0015, 0.0148, 0.004)):
        C = amplitude_poly2d(p)
        Om = np.linspace(0.1, 2, 7)
        r = np.linspace(0.1, 30, 7)
        c = cubic_coefficients(Om, p)
        direct = ((c[:, 0] * r + c[:, 1]) * r + c[:, 2]) * r + c[:, 3]
        np.testing.assert_allclose(poly2d_eval(C, Om**2, r), direct, rtol=1e-12, atol=1e-14)


def test_appendix_a3_with_corrected_h():
    """Our cubic is (A.3) times e, with h's last term 8 ζ_s ζ μ Ω² (docs/paper-notes.md §3)."""
    p = FIG3A
    Om = np.linspace(0.3, 1.7, 9)
    s = Om**2
    e = (1 - s * (1 + p.mu)) ** 2 + 4 * p.zeta_s**2 * s
    g = -1.5 * p.mu * (1 - s * (1 + p.mu))
    h = s * s * p.mu**2 - 2 * p.mu * (1 - s * (1 + p.mu)) * (p.Omega0**2 - s) + 8 * p.zeta_s * p.zeta * p.mu * s
    a = 9 / 16
    b = 1.5 * (p.Omega0**2 - s) + s * s * g / e
    c = (p.Omega0**2 - s) ** 2 + 4 * p.zeta**2 * s + s * s * h / e
    d = -s * s / e
    ours = cubic_coefficients(Om, p) / e[:, None]
    paper = np.stack([np.full_like(s, a * p.gamma**2), b * p.gamma, c, d], axis=1)
    np.testing.assert_allclose(ours, paper, rtol=1e-12)


def test_hb_solution_balances_first_harmonic_numerically():
    """Independent of the algebra: the first Fourier coefficient of the ODE residual vanishes."""
    p = FIG3A
    Om = np.array([0.6, 0.75, 1.3])
    R = positive_roots(Om, p)
    n = 256
    tau = np.arange(n) / n * 2 * np.pi
    for k, w in enumerate(Om):
        for r in R[k][np.isfinite(R[k])]:
            Ys, W, _ = complex_amplitudes(w, r, p)
            e = np.exp(1j * w * tau / w)  # phase θ = Ωτ over one period
            ys, ws = (Ys * e).real, (W * e).real
            dys, dws = (1j * w * Ys * e).real, (1j * w * W * e).real
            ddys, ddws = (-w * w * Ys * e).real, (-w * w * W * e).real
            r1 = (1 + p.mu) * ddys + 2 * p.zeta_s * dys + ys - np.cos(w * tau / w) - p.mu * ddws
            r2 = ddws + 2 * p.zeta * dws + p.Omega0**2 * ws + p.gamma * ws**3 - ddys
            for res in (r1, r2):
                c1 = 2 * np.mean(res * np.exp(-1j * w * tau / w))
                assert abs(c1) < 1e-11 * max(1, abs(W) ** 3 * p.gamma)


def test_roots_are_all_positive_real_roots():
    p = FIG3A
    Om = np.linspace(0.2, 1.8, 300)
    R = positive_roots(Om, p)
    c = cubic_coefficients(Om, p)
    for k in range(Om.size):
        ref = np.roots(c[k])
        ref = np.sort(ref[(abs(ref.imag) < 1e-9 * abs(ref)) & (ref.real > 0)].real)
        got = R[k][np.isfinite(R[k])]
        np.testing.assert_allclose(got, ref, rtol=1e-8)


def test_fig3_topology():
    """Fig. 3 (a): an inner detached curve at γ = 0.022; (b) μ = 0.4: none (paper, Section 2)."""
    a = frc_branches(np.linspace(0.2, 1.8, 1500), FIG3A)
    b = frc_branches(np.linspace(0.2, 1.8, 1500), FIG3B)
    det_a = [x for x in a if x.kind == "detached"]
    assert len(det_a) == 1 and det_a[0].closed
    assert [x.kind for x in b] == ["main"]
    # the detached curve lies below the main curve across its band (inner)
    main = [x for x in a if x.kind == "main"][0]
    iso = det_a[0]
    for w in np.linspace(iso.Omega.min() + 1e-3, iso.Omega.max() - 1e-3, 20):
        R = positive_roots([w], FIG3A)[0]
        assert np.sum(np.isfinite(R)) == 3
        top = np.nanmax(R)
        k = np.argmin(abs(main.Omega - w))
        assert np.isclose(main.r[k], top, rtol=0.05)


def test_branches_are_connected_and_cover_all_roots():
    p = FIG3A
    Om = np.linspace(0.2, 1.8, 1500)
    res = frc(Om, p)
    R = positive_roots(Om, p)
    pts = np.concatenate([np.stack([b.Omega, np.log(b.r)], 1) for b in res.branches])
    for k in range(0, Om.size, 25):
        for r in R[k][np.isfinite(R[k])]:
            d = np.min(np.hypot(pts[:, 0] - Om[k], pts[:, 1] - np.log(r)))
            assert d < 1e-9
    step = Om[1] - Om[0]
    for b in res.branches:
        # consecutive points are neighbours: no jump in Ω larger than a grid step, none in r
        assert np.max(np.abs(np.diff(b.Omega))) <= step * 1.0000001
        assert np.max(np.abs(np.diff(np.log(b.r)))) < 0.2


@pytest.mark.parametrize("p", [FIG3A, FIG3B, Params(0.0188, 0.543, 0.0015, 0.0148, 0.004)])
def test_branch_points_solve_the_amplitude_relation(p):
    res = frc(np.linspace(0.2, 1.8, 800), p)
    C = amplitude_poly2d(p)
    for b in res.branches:
        f = poly2d_eval(C, b.Omega**2, b.r)
        scale = poly2d_eval(C, b.Omega**2, b.r, dr=1) * b.r
        assert np.all(np.abs(f) <= 1e-8 * np.maximum(np.abs(scale), b.Omega**4))


def test_s_bend_between_grid_points_is_not_a_closed_curve():
    """Two folds within one grid step (an S-bend near a resonance) belong to the main curve;
    pairing by closeness alone made a spurious 5-point closed curve here."""
    p = Params(0.373, 0.526, 0.001559, 0.0037, 0.051)
    for n in (1000, 2000, 20000):
        kinds = [b.kind for b in frc_branches(np.linspace(0.2, 1.8, n), p)]
        assert kinds == ["main", "detached"], n


def test_detached_curves_agree_with_the_exact_isola_analysis():
    """Random parameter sets: the branch assembly finds the closed curves that the
    singular-point analysis (design.physics.isola) finds, with the same Ω-band."""
    from design.physics.isola import detached_curves

    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(60):
        p = Params(mu=float(rng.uniform(0.005, 0.35)), Omega0=float(rng.uniform(0.1, 0.9)),
                   gamma=float(10 ** rng.uniform(-4, -1)), zeta_s=float(10 ** rng.uniform(-2.5, -1.2)),
                   zeta=float(10 ** rng.uniform(-2.5, -1.2)))
        exact = detached_curves(p)
        if any(c.Omega_lo < 0.05 or c.Omega_hi > 2.9 for c in exact):
            continue
        got = [b for b in frc_branches(np.linspace(0.05, 3.0, 3000), p) if b.kind == "detached"]
        assert len(got) == len(exact), p
        for b, c in zip(sorted(got, key=lambda b: b.Omega.min()), sorted(exact, key=lambda c: c.Omega_lo)):
            # the band edges are folds, refined by Newton in both
            assert abs(b.Omega.min() - c.Omega_lo) < 1e-6 and abs(b.Omega.max() - c.Omega_hi) < 1e-6
        checked += len(exact)
    assert checked >= 5
