"""Tests of design.physics.isola: singular points, γ-intervals, margin and its gradient."""

from __future__ import annotations

import math

import numpy as np
import pytest

from design.errors import InputError
from design.physics import isola
from design.physics.hb import amplitude_poly2d, complex_amplitudes, poly2d_eval, positive_roots
from design.physics.isola_poly import f8_coefficients, fold_coefficients
from design.physics.params import Params, gamma_upper_eq2, rig_params
from design.rig import paper_rig

FIG3 = dict(zeta_s=0.02, zeta=0.03)  # Fig. 3 caption


def _random_sets(n, seed):
    """(μ, Ω0, ζ_s, ζ) log-uniform in the range the docstring claims as validated."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        out.append((math.exp(rng.uniform(math.log(0.005), math.log(0.5))), rng.uniform(0.1, 1.2),
                    math.exp(rng.uniform(math.log(0.002), math.log(0.08))),
                    math.exp(rng.uniform(math.log(0.002), math.log(0.08)))))
    return out


# ----------------------------------------------------------------------------------------
# The generated polynomials against numerics from hb.amplitude_poly2d
# ----------------------------------------------------------------------------------------

def _quad_coeffs_in_t(p: Params, s: float):
    """E1 = s M_s - 2M and E2 = M + t M_t as quadratics in t at s, from hb's F (β = 1)."""
    C = amplitude_poly2d(p.replace(gamma=4.0 / 3.0))  # β = 3γ/4 = 1: C[:, 1:] are M's
    m = C[:, 1:]
    i = np.arange(m.shape[0])[:, None]
    k = np.arange(m.shape[1])[None, :]
    sp = s ** np.arange(m.shape[0])
    return sp @ ((i - 2) * m), sp @ ((k + 1) * m)


@pytest.mark.parametrize("args", _random_sets(5, 11) + [(0.2, 0.2, 0.02, 0.03)])
def test_f8_is_the_factor_of_the_resultant(args):
    mu, O0, zs, z = args
    p = Params(mu, O0, 0.01, zs, z)
    c8 = f8_coefficients(mu, O0**2, zs, z)
    for s in (0.13, 0.5, 0.97, 1.6):
        a, b = _quad_coeffs_in_t(p, s)
        # resultant of two quadratics a0 + a1 t + a2 t², b0 + b1 t + b2 t²
        res = (a[2] * b[0] - a[0] * b[2]) ** 2 - (a[2] * b[1] - a[1] * b[2]) * (a[1] * b[0] - a[0] * b[1])
        q2 = z * (1 - (1 + mu) * s) ** 2 + zs * mu * s * s + 4 * z * zs * zs * s
        f8 = np.polyval(c8[::-1], s)
        # the numeric side cancels digits near resonances (light damping: ~1e-9 relative
        # seen); a wrong generated coefficient would be off by O(1)
        assert res == pytest.approx(16 * s * q2 * f8, rel=1e-6)


@pytest.mark.parametrize("args", _random_sets(4, 12))
def test_fold_polynomial_is_the_discriminant_factor(args):
    """disc_r F = -s β² D12(s; β) (isola_poly docstring) at random (s, β)."""
    mu, O0, zs, z = args
    d = fold_coefficients(mu, O0**2, zs, z)
    for beta in (1e-4, 3e-3, 0.05):
        p = Params(mu, O0, beta / 0.75, zs, z)
        C = amplitude_poly2d(p)
        for s in (0.2, 0.8, 1.3):
            c0, c1, c2, c3 = (np.polyval(C[::-1, j], s) for j in range(4))
            disc = (18 * c3 * c2 * c1 * c0 - 4 * c2**3 * c0 + c2**2 * c1**2 - 4 * c3 * c1**3
                    - 27 * c3**2 * c0**2)
            D12 = np.polyval((d[0] + beta * d[1] + beta**2 * d[2])[::-1], s)
            # the expanded coefficients cancel digits near resonances (~3e-8 relative seen);
            # a wrong generated coefficient would be off by O(1)
            assert disc == pytest.approx(-s * beta**2 * D12, rel=1e-6)


# ----------------------------------------------------------------------------------------
# Singular points
# ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("args", _random_sets(8, 13) + [(0.2, 0.2, 0.02, 0.03)])
def test_singular_points_solve_the_system(args):
    """F = F_s = F_r = 0 at every point, checked with hb's expanded polynomial."""
    mu, O0, zs, z = args
    pts = isola.singular_points(mu, O0, zs, z)
    for sp in pts:
        p = Params(mu, O0, sp.gamma, zs, z)
        C = amplitude_poly2d(p)
        s, r = sp.Omega**2, sp.W**2
        terms = np.abs(C) * (s ** np.arange(C.shape[0]))[:, None] * (r ** np.arange(C.shape[1]))[None, :]
        F = poly2d_eval(C, s, r)
        Fs = poly2d_eval(C, s, r, ds=1) * s  # scaled to the size of the terms
        Fr = poly2d_eval(C, s, r, dr=1) * r
        # the expanded polynomial loses digits to cancellation (terms up to 1e6 x the result
        # at large W): 1e-9 of the largest term
        tol = 1e-9 * terms.max()
        assert abs(F) <= tol and abs(Fs) <= 10 * tol and abs(Fr) <= 10 * tol
        H = np.array([[poly2d_eval(C, s, r, ds=2), poly2d_eval(C, s, r, ds=1, dr=1)],
                      [poly2d_eval(C, s, r, ds=1, dr=1), poly2d_eval(C, s, r, dr=2)]])
        det = np.linalg.det(H)
        assert (det > 0) == (sp.kind == "isola_centre")


def test_singular_points_of_the_circle():
    kinds = [(sp.kind, sp.event) for sp in isola.singular_points(0.2, 0.2, **FIG3)]
    assert kinds == [("isola_centre", "born"), ("simple_bifurcation", "reconnection"),
                     ("simple_bifurcation", "reconnection"), ("isola_centre", "vanishes")]


def test_isola_centre_births_a_small_closed_curve():
    """Just past a centre (on its "born" side) a tiny closed curve surrounds (Ω*, W*)."""
    sps = isola.singular_points(0.2, 0.2, **FIG3)
    centres = [sp for sp in sps if sp.kind == "isola_centre"]
    assert len(centres) == 2  # the outer curve's birth and the inner curve's end
    for sp in centres:
        side = 1 if sp.event == "born" else -1
        for delta, present in ((1e-4, True), (-1e-4, False)):
            g = sp.gamma * (1 + side * delta)
            curves = isola.detached_curves(Params(0.2, 0.2, g, **FIG3))
            near = [cv for cv in curves if cv.Omega_lo < sp.Omega < cv.Omega_hi]
            assert bool(near) == present
            if present:  # size ~ sqrt(δ): well below 5 % of Ω*
                assert near[0].Omega_hi - near[0].Omega_lo < 0.05 * sp.Omega


# ----------------------------------------------------------------------------------------
# Brute force: closed curves counted on a fine frequency grid
# ----------------------------------------------------------------------------------------

GRID = np.geomspace(0.05, 5.0, 30001)


def _pair_at_edge(p, inside, outside):
    """Bisect the count change between two frequencies; True if the lower pair merges there."""
    for _ in range(40):
        mid = 0.5 * (inside + outside)
        if np.isfinite(positive_roots([mid], p)[0, 2]):
            inside = mid
        else:
            outside = mid
    lr = np.log(positive_roots([inside], p)[0])
    return (lr[1] - lr[0]) < (lr[2] - lr[1]), inside


def brute_closed_curves(p):
    """Windows of three solutions on GRID, edges bisected, kind from the merging pairs."""
    R = positive_roots(GRID, p)
    three = np.isfinite(R[:, 2])
    change = np.flatnonzero(np.diff(three.astype(int)))
    out = []
    starts = change[~three[change]] + 1
    ends = change[three[change]]
    for a in starts:
        later = ends[ends >= a]
        if later.size == 0:
            continue
        b = later[0]
        la, oa = _pair_at_edge(p, GRID[a], GRID[a - 1])
        lb, ob = _pair_at_edge(p, GRID[b], GRID[b + 1])
        if la == lb:
            out.append(("inner" if la else "outer", oa, ob, b - a + 1))
    return out


@pytest.mark.parametrize("args", _random_sets(30, 2017))
def test_topology_matches_brute_force(args):
    """Every interval between singular γ: the same closed curves as a 30 001-point count.

    Curves narrower than 8 grid points are beyond the brute force's resolution and only
    compared when the brute force sees them.
    """
    mu, O0, zs, z = args
    iv = isola.gamma_intervals(mu, O0, zs, z)
    dx = math.log(GRID[1] / GRID[0])
    for lo, hi, g, curves in iv.pieces:
        if g is None:
            continue
        p = Params(mu, O0, g, zs, z)
        brute = brute_closed_curves(p)
        mine = [(cv.kind, cv.Omega_lo, cv.Omega_hi) for cv in curves]
        for kind, a, b, npts in brute:  # everything the brute force sees, we see
            hit = [m for m in mine if m[0] == kind and abs(math.log(m[1] / a)) < 1e-6
                   and abs(math.log(m[2] / b)) < 1e-6]  # bisected edges agree to 1e-6
            assert hit, (args, g, mine, brute)
        for kind, a, b in mine:  # and every curve wide enough for the grid is seen
            if math.log(b / a) > 8 * dx:
                assert any(q[0] == kind and abs(math.log(q[1] / a)) < 1e-6 for q in brute), \
                    (args, g, mine, brute)


def brute_windows(p):
    """Every window of three solutions on GRID (edges bisected): (kind, Ω_lo, Ω_hi, points),
    kind "inner"/"outer" when the same pair merges at both edges, "s" when not."""
    R = positive_roots(GRID, p)
    three = np.isfinite(R[:, 2])
    change = np.flatnonzero(np.diff(three.astype(int)))
    starts, ends = change[~three[change]] + 1, change[three[change]]
    out = []
    for a in starts:
        later = ends[ends >= a]
        if later.size:
            b = later[0]
            la, oa = _pair_at_edge(p, GRID[a], GRID[a - 1])
            lb, ob = _pair_at_edge(p, GRID[b], GRID[b + 1])
            out.append(("s" if la != lb else ("inner" if la else "outer"), oa, ob, b - a + 1))
    return out


@pytest.mark.parametrize("args", _random_sets(12, 4242))
def test_three_solution_windows_match_brute_force(args):
    """Every window of three solutions (closed curves and the bent main curve's S) at
    interval test points and at γ large enough to bend the resonance: the windows of a
    30 001-point count with bisected edges, kinds included; the closed ones are
    :func:`detached_curves`'."""
    mu, O0, zs, z = args
    iv = isola.gamma_intervals(mu, O0, zs, z)
    gammas = [g for _, _, g, _ in iv.pieces if g is not None] + [0.5, 2.0]
    dx = math.log(GRID[1] / GRID[0])
    for g in gammas:
        p = Params(mu, O0, g, zs, z)
        mine = isola.three_solution_windows(p)
        assert all(a < b for a, b, _ in mine) and all(
            b1 < a2 for (_, b1, _), (a2, _, _) in zip(mine, mine[1:]))
        assert [(a, b, k) for a, b, k in mine if k != "s"] == [
            (cv.Omega_lo, cv.Omega_hi, cv.kind) for cv in isola.detached_curves(p)]
        brute = [w for w in brute_windows(p) if GRID[0] < w[1] and w[2] < GRID[-1]]
        for kind, a, b, _ in brute:
            assert any(k == kind and abs(math.log(m / a)) < 1e-6 and abs(math.log(n / b)) < 1e-6
                       for m, n, k in mine), (args, g, mine, brute)
        for a, b, kind in mine:
            if math.log(b / a) > 8 * dx and GRID[0] < a and b < GRID[-1]:
                assert any(q[0] == kind and abs(math.log(q[1] / a)) < 1e-6 for q in brute), \
                    (args, g, mine, brute)
    assert isola.three_solution_windows(Params(mu, O0, 0.0, zs, z)) == []


def test_first_interval_has_no_detached_curve():
    """γ -> 0 is the linear system: single-valued (module docstring)."""
    for args in _random_sets(20, 5):
        iv = isola.gamma_intervals(*args)
        assert iv.pieces[0][3] == []


# ----------------------------------------------------------------------------------------
# The paper
# ----------------------------------------------------------------------------------------

def test_paper_circle_has_inner_interval_near_stated_range():
    """Section 2: 'approximately 0.020 < γ < 0.025' for μ = Ω0 = 0.2 (ζ_s = 0.02, ζ = 0.03)."""
    iv = isola.gamma_intervals(0.2, 0.2, **FIG3)
    assert len(iv.inner) == 1
    lo, hi = iv.inner[0]
    assert lo <= 0.022 <= hi  # Fig. 3(a): γ = 0.022 shows the inner detached curve
    # "approximately": within 10 % of the stated ends (computed 0.02171, 0.02603)
    assert abs(lo / 0.020 - 1) < 0.10 and abs(hi / 0.025 - 1) < 0.10
    lo_pt, hi_pt = iv.inner_ends[0]
    assert lo_pt.kind == "simple_bifurcation"  # it detaches from the main curve
    assert hi_pt.kind == "isola_centre" and hi_pt.event == "vanishes"  # and shrinks away


def test_paper_square_has_no_inner_curve():
    """Fig. 3(b): μ = 0.4, Ω0 = 0.2, γ = 0.022: no inner detached curve (none for any γ)."""
    iv = isola.gamma_intervals(0.4, 0.2, **FIG3)
    assert iv.inner == []
    p = Params(0.4, 0.2, 0.022, **FIG3)
    assert isola.isola_band(p) is None
    assert isola.margin(p) == -math.inf
    assert isola.margin(p, floor=-5.0) == -5.0


@pytest.mark.parametrize("name", ["table3", "table1"])
def test_paper_rigs_are_inside(name):
    out = isola.rig_isola(paper_rig(name))
    assert out["inside"] and out["margin"] > 0
    lo, hi = out["isola_band_hz"]
    assert lo < hi
    assert out["amplitude_gap"] > 1  # the inner curve lies below in acceleration too
    assert {"singular_points", "inner_gamma_intervals", "outer_gamma_intervals", "gamma"} <= set(out)


def test_table3_band_matches_experiment():
    """Fig. 9: the lower branch of the detached curve was followed between ~24 and ~30 Hz."""
    lo, hi = isola.rig_isola(paper_rig("table3"))["isola_band_hz"]
    assert lo < 24.5 and 29.5 < hi < 31.5  # jump-up at ~30 Hz (test b) is the curve's end


def test_eq2_is_the_small_mu_undamped_limit():
    """Eq. (2) against the computed upper limit as damping -> 0 (docs/isola.md)."""
    tiny = dict(zeta_s=1e-5, zeta=1e-5)
    for O0 in (0.2, 0.4, 0.6):
        hi = isola.gamma_intervals(1e-4, O0, **tiny).inner[-1][1]
        assert abs(hi / gamma_upper_eq2(1e-4, O0) - 1) < 1e-5  # exact as μ -> 0
    # converged in the damping: 1e-4 and 1e-5 agree to 1e-6
    a = isola.gamma_intervals(0.2, 0.2, 1e-4, 1e-4).inner[-1][1]
    b = isola.gamma_intervals(0.2, 0.2, **tiny).inner[-1][1]
    assert abs(a / b - 1) < 1e-6
    # ... but not to Eq. (2) at finite μ: 2.0 % low at the circle (finding, docs/isola.md)
    assert 0.019 < 1 - gamma_upper_eq2(0.2, 0.2) / b < 0.021
    # damping raises the upper limit (0.0260 at Fig. 3's damping)
    assert isola.gamma_intervals(0.2, 0.2, **FIG3).inner[0][1] > b


# ----------------------------------------------------------------------------------------
# Margin, gradients
# ----------------------------------------------------------------------------------------

def _points():
    t3 = rig_params(paper_rig("table3")).dimensionless
    t1 = rig_params(paper_rig("table1")).dimensionless
    return [Params(0.2, 0.2, 0.022, **FIG3),  # inside, nearest end lo
            Params(0.2, 0.2, 0.0255, **FIG3),  # inside, nearest end hi
            Params(0.2, 0.2, 0.03, **FIG3),  # outside above
            Params(0.2, 0.2, 0.015, **FIG3),  # outside below
            t3, t1]


def test_margin_signs():
    m = [isola.margin(p) for p in _points()]
    assert m[0] > 0 and m[1] > 0 and m[2] < 0 and m[3] < 0 and m[4] > 0 and m[5] > 0
    lo, hi = isola.gamma_intervals(0.2, 0.2, **FIG3).inner[0]
    assert m[2] == pytest.approx(math.log(hi / 0.03), rel=1e-12)
    assert m[3] == pytest.approx(math.log(0.015 / lo), rel=1e-12)


@pytest.mark.parametrize("k", range(6))
def test_margin_gradient_matches_finite_differences(k):
    p = _points()[k]
    m, g = isola.margin_and_gradient(p)
    assert m == isola.margin(p)
    for key in isola.PARAM_KEYS:
        h = 1e-6 * getattr(p, key)
        fd = (isola.margin(p.replace(**{key: getattr(p, key) + h}))
              - isola.margin(p.replace(**{key: getattr(p, key) - h}))) / (2 * h)
        # central differences with h = 1e-6 relative: truncation ~1e-12, rounding of the
        # margin (~1e-14) / h ~1e-8 relative to the largest component
        assert g[key] == pytest.approx(fd, rel=1e-5, abs=1e-7 * max(abs(v) for v in g.values()))


def test_interval_end_gradients_match_finite_differences():
    p = Params(0.05, 0.4, 0.004, 0.01, 0.02)
    ends = isola.interval_ends_and_gradient(p)
    assert ends.contains
    for key in ("mu", "Omega0", "zeta_s", "zeta"):
        h = 1e-6 * getattr(p, key)
        up = isola.gamma_intervals(**{k: getattr(p.replace(**{key: getattr(p, key) + h}), k)
                                      for k in ("mu", "Omega0", "zeta_s", "zeta")}).inner[0]
        dn = isola.gamma_intervals(**{k: getattr(p.replace(**{key: getattr(p, key) - h}), k)
                                      for k in ("mu", "Omega0", "zeta_s", "zeta")}).inner[0]
        for j, d in ((0, ends.dlo), (1, ends.dhi)):
            fd = (up[j] - dn[j]) / (2 * h)
            # same finite-difference error budget as the margin test
            assert d[key] == pytest.approx(fd, rel=1e-5, abs=1e-9 * max(ends.lo, ends.hi) / h * 1e-6)
    assert ends.dlo["gamma"] == 0 and ends.dhi["gamma"] == 0


def test_no_interval_gives_none_and_zero_gradient():
    p = Params(0.4, 0.2, 0.022, **FIG3)
    assert isola.interval_ends_and_gradient(p) is None
    m, g = isola.margin_and_gradient(p, floor=-3.0)
    assert m == -3.0 and all(v == 0 for v in g.values())


# ----------------------------------------------------------------------------------------
# Band and amplitude gap
# ----------------------------------------------------------------------------------------

def test_band_ends_are_the_folds_of_the_inner_curve():
    p = Params(0.2, 0.2, 0.022, **FIG3)
    lo, hi = isola.isola_band(p)
    brute = [b for b in brute_closed_curves(p) if b[0] == "inner"]
    assert len(brute) == 1
    # the bisected brute-force edges agree to 1e-9 (40 halvings of a 1.5e-4 grid step)
    assert brute[0][1] == pytest.approx(lo, rel=1e-9) and brute[0][2] == pytest.approx(hi, rel=1e-9)


def test_amplitude_gap_is_the_minimum_ratio_over_the_band():
    p = rig_params(paper_rig("table3")).dimensionless
    lo, hi = isola.isola_band(p)
    gap = isola.amplitude_gap(p)
    Om = np.linspace(lo, hi, 4001)[1:-1]
    R = positive_roots(Om, p)
    ok = np.all(np.isfinite(R), axis=1)
    Y = np.stack([np.abs(complex_amplitudes(Om[ok], R[ok, j], p)[2]) for j in range(3)])
    ratio = Y[2] / np.maximum(Y[0], Y[1])
    assert gap <= ratio.min() * (1 + 1e-12)  # the refined minimum is at least as low
    assert gap == pytest.approx(ratio.min(), rel=1e-4)  # grid step 2e-4 of the band


def test_undamped_is_rejected():
    with pytest.raises(InputError):
        isola.gamma_intervals(0.2, 0.2, 0.0, 0.0)
    with pytest.raises(InputError):
        isola.singular_points(-0.2, 0.2, 0.01, 0.01)
    # a damping lost to rounding is the undamped case (1e-300 gave a lower end of 0.00246
    # against 0.021207 from 1e-15 up); the floor itself is analysed, and agrees
    with pytest.raises(InputError, match="at least 1e-12"):
        isola.gamma_intervals(0.2, 0.2, 1e-13, 0.03)
    for bad in (None, "0.2", True, 10**400):  # checked as given, before the cache's float()
        with pytest.raises(InputError):
            isola.isola_band(Params(bad, 0.2, 0.022, 0.02, 0.03))
    lo_floor = isola.gamma_intervals(0.2, 0.2, isola.ZETA_S_MIN, 0.03).inner[0][0]
    assert lo_floor == pytest.approx(isola.gamma_intervals(0.2, 0.2, 1e-9, 0.03).inner[0][0], rel=1e-6)



def test_the_cached_analysis_is_the_analysis_and_is_not_shared_out():
    """The analysis behind the band and the intervals is cached by (μ, Ω0, ζ_s, ζ): the
    band and the intervals equal those of a fresh analysis, a caller that edits the list of
    singular points does not edit the cache, and bad input is refused on every call."""
    p = rig_params(paper_rig("table3")).dimensionless
    cell = (p.mu, p.Omega0, p.zeta_s, p.zeta)
    isola._analysed.cache_clear()
    band = isola.isola_band(p)
    iv = isola.gamma_intervals(*cell)
    assert isola._analysed.cache_info().misses == 1 and isola._analysed.cache_info().hits == 1
    fresh = isola._analyse_many([cell])[0]
    assert [sp.gamma for sp in fresh[0]] == [sp.gamma for sp in iv.singular_points]
    assert isola._windows(isola._folds_at(fresh[1], fresh[2], 0.75 * p.gamma))[0].Omega_lo == band[0]
    assert iv == isola.gamma_intervals_many([cell])[0]  # the batch's (uncached) result
    assert isinstance(iv.singular_points, list)
    sps = isola.singular_points(*cell)
    sps.clear()
    assert len(isola.singular_points(*cell)) == len(fresh[0]) > 0
    for _ in range(2):
        with pytest.raises(InputError):
            isola.singular_points(0.2, 0.2, 0.0, 0.0)

# ----------------------------------------------------------------------------------------
# Region map
# ----------------------------------------------------------------------------------------

def test_region_map_marks_the_paper_points():
    """Fig. 2: circle, triangle, diamond white (a curve can exist); square shaded."""
    O = np.array([0.2, 0.3, 0.543, 1.1])
    M = np.array([0.015, 0.0188, 0.2, 0.4])
    for zs, z in ((0.001, 0.001), (0.02, 0.03)):
        rm = isola.region_map(O, M, zs, z)
        ex = {(o, m): rm.exists[i, j] for i, m in enumerate(M) for j, o in enumerate(O)}
        assert ex[(0.2, 0.2)] and ex[(0.3, 0.015)] and ex[(0.543, 0.0188)]
        assert not ex[(0.2, 0.4)]
        assert not ex[(1.1, 0.4)]  # far outside (Ω0 > 1, large μ)
        assert np.all(np.isnan(rm.width[~rm.exists])) and np.all(rm.width[rm.exists] > 0)


def test_region_map_executor_gives_the_same_map():
    from concurrent.futures import ThreadPoolExecutor

    O = np.linspace(0.1, 1.0, 5)
    M = np.linspace(0.01, 0.4, 4)
    a = isola.region_map(O, M, 0.01, 0.01)
    with ThreadPoolExecutor(2) as ex:
        b = isola.region_map(O, M, 0.01, 0.01, executor=ex)
    assert np.array_equal(a.exists, b.exists)
    assert np.array_equal(np.nan_to_num(a.width), np.nan_to_num(b.width))


def test_batched_intervals_and_bands_equal_single_calls():
    """gamma_intervals_many and intervals_and_bands (the scans' and screen's batches) against
    gamma_intervals and isola_band one at a time: cells with none, one and two inner
    intervals, γ inside and outside them."""
    cells = [(mu, O0, zs, z) for mu in (0.05, 0.2, 0.4) for O0 in (0.15, 0.2, 0.35, 0.6)
             for zs, z in ((0.02, 0.03), (0.001, 0.001))]
    batch = isola.gamma_intervals_many(cells)
    kinds = set()
    for cl, iv in zip(cells, batch):
        one = isola.gamma_intervals(*cl)
        kinds.add(len(one.inner))
        assert len(iv.inner) == len(one.inner) and len(iv.outer) == len(one.outer)
        for a, b in zip(iv.inner + iv.outer, one.inner + one.outer):
            assert a == pytest.approx(b, rel=1e-12)
    assert {0, 1} <= kinds
    ps = [Params(mu, O0, g, zs, z) for (mu, O0, zs, z) in cells for g in (0.005, 0.022, 0.05)]
    bands = 0
    for p, (iv, band) in zip(ps, isola.intervals_and_bands(ps)):
        assert len(iv.inner) == len(isola.gamma_intervals(p.mu, p.Omega0, p.zeta_s, p.zeta).inner)
        one = isola.isola_band(p) if isola.margin(p) > 0 else None
        assert (band is None) == (one is None)
        if band is not None:
            bands += 1
            assert band == pytest.approx(one, rel=1e-12)
    assert bands >= 3


def test_region_map_batch_equals_single_cells():
    """The batched row (arrays, vectorised folds) gives the same intervals as single calls."""
    O = np.linspace(0.1, 0.9, 7)
    M = np.array([0.01, 0.1, 0.25])
    rm = isola.region_map(O, M, 0.01, 0.02)
    for i, mu in enumerate(M):
        for j, O0 in enumerate(O):
            inner = isola.gamma_intervals(mu, O0, 0.01, 0.02).inner
            assert rm.exists[i, j] == bool(inner)
            if inner:
                lo, hi = max(inner, key=lambda iv: iv[1] / iv[0])
                # same algebra, different evaluation order: agree to rounding
                assert rm.lo[i, j] == pytest.approx(lo, rel=1e-12)
                assert rm.hi[i, j] == pytest.approx(hi, rel=1e-12)


def test_interval_cache_fills_in_batches_and_drops_the_least_recently_used():
    """The cache behind cached_gamma_intervals: fill() computes only the cells it lacks, in
    one batch, equal to single calls to rounding; beyond maxsize the least recently used
    cell goes; a hit returns the cached object itself."""
    cache = isola._IntervalCache(maxsize=4)
    cells = [(0.2, O0, 0.02, 0.03) for O0 in (0.15, 0.2, 0.35)]
    assert cache.fill(cells + cells[:1]) == 3  # duplicates asked once
    assert cache.fill(cells) == 0
    for cl in cells:
        one = isola.gamma_intervals(*cl)
        got = cache(*cl)
        assert got is cache(*cl)
        assert len(got.inner) == len(one.inner)
        for a, b in zip(got.inner + got.outer, one.inner + one.outer):
            assert a == pytest.approx(b, rel=1e-12)
    assert cache.fill([cells[0]]) == 0  # cells[0] is now the most recently used ...
    assert cache.fill([(0.4, 0.6, 0.02, 0.03), (0.05, 0.6, 0.02, 0.03)]) == 2
    assert cache.fill([cells[0]]) == 0  # ... so it stayed; the oldest, cells[1], went
    assert cache.fill([cells[1]]) == 1
    cache.cache_clear()
    assert cache.fill(cells[:1]) == 1
