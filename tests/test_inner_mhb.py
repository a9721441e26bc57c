"""The inner detached curve read from the converged multi-harmonic balance
(design.physics.response.inner_curve(method="mhb")): against the Floquet-labelled
single-harmonic curve on the Table 3 rig, the exact law by default for a rig, the JSON, and
the parameters where only the converged balance has an isola."""

import math

import numpy as np
import pytest

from shared import FIG3A
from design.errors import InputError
from design.physics import floquet as fq
from design.physics import mhb
from design.physics.isola import isola_band
from design.physics.params import rig_params
from design.physics.response import _arc_of, inner_curve


@pytest.fixture(scope="module")
def t3(table3):
    rp = rig_params(table3)
    return {"rp": rp, "floquet": inner_curve(rp, method="floquet"),
            "cubic": inner_curve(rp, method="mhb", law="cubic"),
            "exact": inner_curve(table3, method="mhb")}


def test_table3_mhb_inner_curve_matches_floquet(t3):
    """Table 3 rig, cubic law: the converged balance's stable lower branch, its jumps (kind
    and frequency) and the main curve's drop (Fig. 9 a) within 0.01 Hz of the Floquet
    shooting of the single-harmonic curve (NS 29.91 / 35.75 Hz, fold 22.66 Hz)."""
    fl, mh = t3["floquet"], t3["cubic"]
    assert mh.method == "mhb" and mh.law == "cubic" and mh.harmonics >= 5
    assert np.allclose(mh.stable_hz, fl.stable_hz, atol=0.01)
    for side in ("up", "down"):
        assert mh.jumps[side].kind == fl.jumps[side].kind
        assert mh.jumps[side].f_hz == pytest.approx(fl.jumps[side].f_hz, abs=0.01)
    assert (mh.jumps["up"].kind, mh.jumps["down"].kind) == ("neimark_sacker", "fold")
    assert mh.main_jump.kind == fl.main_jump.kind == "neimark_sacker"
    assert mh.main_jump.f_hz == pytest.approx(fl.main_jump.f_hz, abs=0.01)
    # the band is the fold to fold of the periodic orbits: the lower fold is the Floquet fold
    assert mh.band_hz[0] == pytest.approx(fl.jumps["down"].f_hz, abs=0.01)
    assert mh.band_hz[1] == pytest.approx(fl.band_hz[1], abs=0.05)
    # accelerations: the first harmonic of m's acceleration, within a few per cent of the
    # single-harmonic values on this weakly nonlinear curve; the jumps go up to the main curve
    assert mh.acc_start == pytest.approx(fl.acc_start, rel=0.02)
    assert mh.gap == pytest.approx(fl.gap, rel=0.03)
    for j in mh.jumps.values():
        assert j.acc_after > 2 * j.acc_before
    assert mh.start_hz == fl.start_hz == 26.3


def test_accelerations_are_the_branch_data(t3):
    """acc_before at a jump is the acceleration of the orbit at the special point (the branch
    point there); acc_start the polished orbit at the start frequency, on the lower arc."""
    mh = t3["exact"]
    fr = mh.frc
    det = [b for b in fr.branches if b.closed][0]
    up = mh.jumps["up"]
    k = np.flatnonzero(det.Omega == up.Omega)
    assert k.size == 1 and det.acc[k[0]] == pytest.approx(up.acc_before, rel=1e-12)
    arc = _arc_of(det)  # the lower arc, from the lower fold to the upper
    k0 = arc[int(np.argmin(np.abs(det.Omega[arc] - mh.start)))]
    orb = mhb.balance(fr.system, mh.start, fr.harmonics, x0=det.x[k0])
    assert orb.converged
    sc = fr.system.scale
    y1 = abs(orb.coefficients("y")[0])
    assert mh.acc_start == pytest.approx((mh.start * sc.omega_s) ** 2 * y1 * sc.x_scale, rel=1e-8)


def test_rig_default_law_is_exact_and_json(t3, table3):
    ex = t3["exact"]
    assert ex.law == "exact" and ex.frc.law == "exact"
    d = ex.to_json()
    assert d["harmonics"] == ex.harmonics and d["law"] == "exact"
    assert d["stability_method"] == "mhb"
    # the existing methods' JSON is unchanged (no harmonics/law keys)
    assert "harmonics" not in t3["floquet"].to_json()
    # the exact law moves the detached curve's NS point by a few mHz on this rig (z/l < 0.1)
    assert abs(ex.jumps["up"].f_hz - t3["cubic"].jumps["up"].f_hz) < 0.02
    # RigParams and the Rig give the same system
    a, b = mhb.system_from_rig(table3, "exact"), mhb.system_from_rig_params(t3["rp"], "exact")
    assert a.law.kappa == pytest.approx(b.law.kappa, rel=1e-12)
    assert a.law.force == pytest.approx(b.law.force, rel=1e-12)
    assert (a.law.lam, a.law.lam0, a.scale) == (b.law.lam, b.law.lam0, b.scale)


def test_mhb_inner_curve_bad_input(table3):
    with pytest.raises(InputError) as e:
        inner_curve(FIG3A, method="mhb", law="exact")
    assert e.value.field == "--law"
    with pytest.raises(InputError):
        inner_curve(FIG3A, method="mhb", harmonics=4)
    with pytest.raises(InputError):
        inner_curve(FIG3A, method="floquet", harmonics=3)
    with pytest.raises(mhb.BalanceNotConverged):
        # the balance of Fig. 3 (a) needs H = 17: a cap of 41 is fine, of 5 not; through
        # inner_curve the cap is mhb_frc's default, so call the FRC it reads directly
        mhb.mhb_frc(FIG3A, (0.4, 1.6), harmonics="auto", max_harmonics=5)


@pytest.mark.slow
def test_fig3a_symmetry_breaking_on_the_main_curve():
    """Fig. 3 (a): the converged balance finds the main curve's symmetric orbit unstable
    through a symmetry-breaking pitchfork below the isola's lower fold (0.537 < Ω < 0.597),
    which the single-harmonic labels do not see; checked by Newton shooting of Eq. (1) with
    Floquet multipliers: a real multiplier above 1 inside, none outside."""
    ic = inner_curve(FIG3A, method="mhb")
    assert ic.harmonics >= 15 and ic.main_jump.kind == "symmetry_breaking"
    assert ic.main_jump.Omega == pytest.approx(0.5367, abs=1e-3)
    fr = ic.frc
    b = next(b for b in fr.branches if b.kind == "main")
    bs = mhb.Basis(mhb.harmonic_set(fr.harmonics))
    for Om, unstable in ((0.52, False), (0.56, True), (0.62, False)):
        k = int(np.argmin(np.abs(b.Omega - Om)))
        ys, w = bs.complex_coefficients(b.x[k], 0), bs.complex_coefficients(b.x[k], 1)
        kk = np.array(bs.ks, float)
        O = b.Omega[k]
        x0 = np.array([ys.real.sum(), w.real.sum(), (O * kk * -ys.imag).sum(), (O * kk * -w.imag).sum()])
        orb = fq.shoot([O], x0[None], FIG3A, steps=2048)
        assert orb.converged[0]
        m = orb.multipliers[0]
        real_out = np.any((np.abs(m.imag) < 1e-9) & (np.abs(m) > 1))
        assert real_out == unstable and (b.stability[k] != "stable") == unstable
    # the lower branch is stable fold to fold; there is no stable symmetric orbit on the main
    # curve at either fold, so the jumps land on none the balance knows (acc_after None)
    assert ic.stable == ic.band
    assert ic.jumps["down"].acc_after is None and ic.jumps["up"].acc_after is None
    # the FRC plot gives the symmetry-breaking points their own marker and legend entry
    import matplotlib.pyplot as plt

    from design.report.plots import plot_frc

    ax = plot_frc(fr)
    handles, labels = ax.get_legend_handles_labels()
    sb = [h for h, t in zip(handles, labels) if t == "symmetry-breaking (converged balance)"]
    assert len(sb) == 1 and sb[0].get_marker() == "D"
    assert "fold (converged balance)" in labels and "Neimark-Sacker (converged balance)" in labels
    plt.close(ax.figure)


@pytest.mark.slow
def test_isola_only_in_the_converged_balance():
    """γ = 0.0213 on Fig. 3 (a): above the converged inner interval's lower end (0.020909)
    but below the single-harmonic one (0.021706): no single-harmonic isola, yet the
    converged balance's curve is found (seeded at the converged singular point)."""
    p = FIG3A.replace(gamma=0.0213)
    assert isola_band(p) is None
    assert inner_curve(p, method="floquet") is None
    ic = inner_curve(p, method="mhb")
    assert ic is not None and ic.frc.notes == []
    lo, hi = ic.band
    assert 0.5 < lo < hi < 0.9 and math.isfinite(ic.acc_start)


def test_the_object_does_not_depend_on_the_continuation_step(t3, monkeypatch):
    """The inner-curve object's numbers are refined special points: the continuation's
    larger step for it (MHB_INNER_DS, twice a drawn curve's) gives those of the drawn
    curve's step to rounding (measured 5e-14 relative on this rig, 4e-10 on the proposals)."""
    from design.physics import response

    assert response.MHB_INNER_DS > 0.01
    monkeypatch.setattr(response, "MHB_INNER_DS", 0.01)
    fine = inner_curve(t3["rp"], method="mhb", law="cubic")
    mh = t3["cubic"]
    assert mh.frc.branches[0].Omega.size < 0.75 * fine.frc.branches[0].Omega.size
    assert np.allclose(mh.band_hz, fine.band_hz, rtol=1e-9, atol=0)
    assert np.allclose(mh.stable_hz, fine.stable_hz, rtol=1e-9, atol=0)
    for side in ("up", "down"):
        a, b = mh.jumps[side], fine.jumps[side]
        assert a.kind == b.kind
        assert [a.f_hz, a.acc_before, a.acc_after] == pytest.approx(
            [b.f_hz, b.acc_before, b.acc_after], rel=1e-9)
    assert mh.main_jump.kind == fine.main_jump.kind
    assert mh.main_jump.f_hz == pytest.approx(fine.main_jump.f_hz, rel=1e-9)
    assert mh.gap == pytest.approx(fine.gap, rel=1e-9) and mh.start_hz == fine.start_hz
