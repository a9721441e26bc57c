"""Benchmark: the stepped sine on the Drake model (Fig. 9) and periodic orbits (issue 5, point 10).

Figures (Table 3 rig):

* Fig. 9 (a), 15 -> 40 Hz in 0.1 Hz steps (251 steps) on the Drake model, target 60 s; its
  same-run baseline is the same sweep of the lumped Eq. (1) integrated by scipy (DOP853,
  rtol 1e-8), with the same steady-state engine;
* convergence of the sweep: the same sweep with half the step (RK4 error / 32) and a 10×
  tighter steady-state tolerance; the largest amplitude difference over settled steps;
* one periodic orbit with its Floquet multipliers (shooting from harmonic balance), target 2 s;
* Fig. 9 (b), (c) (from rest and with a ramped start) and the Section 3 checks (full run
  only): jump frequencies beside the
  paper's and the analytical prediction; the n = 2 and n = 4 rigs of Table 1.

``quick``: the sweep and its baseline over 15 -> 20 Hz (51 steps), no Section 3.
"""

from __future__ import annotations

import time


from . import Figure, best_of
from ..rig import paper_rig


def _settled_rel_diff(a, b, exclude=()):
    """Largest |acc_a/acc_b - 1| over steps settled in both runs (and not in ``exclude``)."""
    worst, at = 0.0, None
    for x, y in zip(a.steps, b.steps):
        if not (x.settled and y.settled) or any(lo <= x.f_hz <= hi for lo, hi in exclude):
            continue
        d = abs(x.acc / y.acc - 1)
        if d > worst:
            worst, at = d, x.f_hz
    return worst, at


def _bistable(a, b, roll_min=0.01):
    """Frequency ranges where one run is on a rolled orbit (|roll| > 0.01 rad) and the other not:
    the torsion bifurcation of the main curve (see docs/verification.md), not discretisation."""
    out = []
    for x, y in zip(a.steps, b.steps):
        ra, rb = x.wobble.get("roll", 0.0), y.wobble.get("roll", 0.0)
        if (ra > roll_min) != (rb > roll_min):
            out.append((x.f_hz, x.f_hz))
    return out


def _convergence(rig, a, f_to: float) -> Figure:
    """The same sweep at half the step and a tenth of the settling tolerance: the reference."""
    from ..multibody.drive import DrakeRigSimulator
    from ..multibody.sweep import sweep_rig
    from ..simulation.steady import SettleOptions

    # -- convergence: half the step, 10x tighter steady-state tolerance
    t0 = time.perf_counter()
    fine = sweep_rig(rig, 15.0, f_to, 0.1, sim=DrakeRigSimulator(rig, stability=1.2, samples_per_period=64),
                     opts=SettleOptions(tol=2e-5), progress=False)
    t_fine = time.perf_counter() - t0
    bist = _bistable(a, fine)
    qp = [(min(a.capped + fine.capped) - 0.15, max(a.capped + fine.capped) + 0.35)] if (a.capped or fine.capped) else []
    d, at = _settled_rel_diff(a, fine, exclude=qp + bist)
    d_all, at_all = _settled_rel_diff(a, fine)
    return Figure(
        "  same sweep, h/2 and tol/10 (converged reference)", t_fine,
        note=f"max |acc/acc_ref - 1| = {d * 100:.3f} % at {at} Hz over settled steps"
             + (f" outside the quasi-periodic range {qp[0][0]:.1f}-{qp[0][1]:.1f} Hz" if qp else "")
             + (f" and {len(bist)} steps where one run is on the rolled orbit" if bist else "")
             + f"; {d_all * 100:.2f} % at {at_all} Hz including them")


def _paper(rig, rp, sim, frc, a, t_drake: float) -> list[Figure]:
    """Fig. 9 (a)-(c) and Section 3 on the Drake model, each with the paper's and the
    harmonic-balance jump frequencies."""
    from ..physics.response import hb_stepped_sine
    from ..study.paper import FIG9_TESTS, fig9, section3

    figs = []
    # Fig. 9 (b), (c): from rest at full amplitude, and from rest with the amplitude ramped
    fa = [dict(test="a", start="rest", sweep=a, paper_jump_hz=36.0,
               drake_jump_hz=a.jumps[0].f_hz if a.jumps else None,
               hb_jump_hz_floquet=hb_stepped_sine(frc, rp, a.f)["jumps"][0]["f_hz"],
               hb_jump_hz_slow_flow=hb_stepped_sine(frc, rp, a.f, floquet=False)["jumps"][0]["f_hz"],
               seconds=t_drake)]
    for row in fa + fig9(rig, sim=sim, frc=frc, tests=FIG9_TESTS[1:], progress=False):
        s = row["sweep"]
        figs.append(Figure(
            f"Fig. 9 ({row['test']}) {s.f_from:g} -> {s.f_to:g} Hz from {row['start']}", row["seconds"],
            note=f"jump Drake {row['drake_jump_hz']} Hz | paper ~{row['paper_jump_hz']:g} | HB Floquet "
                 f"{row['hb_jump_hz_floquet']} | HB slow flow {row['hb_jump_hz_slow_flow']}"))

    # Section 3: Table 1 dynamics, n = 2 (Fig. 5b) and n = 4 (Fig. 7)
    t0 = time.perf_counter()
    s3 = section3(quick=False)
    figs.append(Figure("Section 3: Table 1 rig, n = 2 and n = 4 orbits", time.perf_counter() - t0,
                       note="; ".join(s3["summary"])))
    return figs


def run(quick: bool) -> list[Figure]:
    from ..multibody.drive import DrakeRigSimulator
    from ..multibody.sweep import sweep_rig
    from ..physics.params import rig_params
    from ..physics.response import rig_frc
    from ..simulation.lumped import LumpedSimulator
    from ..simulation.steady import SettleOptions
    from ..study.verify import agreement

    rig = paper_rig("table3")
    rp = rig_params(rig)
    f_to = 20.0 if quick else 40.0
    figs = []
    frc = rig_frc(rp, 10.0, 45.0)

    # -- the sweep on the Drake model (one run: 251 steps take tens of seconds)
    sim = DrakeRigSimulator(rig)
    t0 = time.perf_counter()
    a = sweep_rig(rig, 15.0, f_to, 0.1, sim=sim, progress=False)
    t_drake = time.perf_counter() - t0
    periods = sum(s.periods for s in a.steps)

    # -- baseline: the same sweep of the lumped Eq. (1) with scipy
    t0 = time.perf_counter()
    lump = sweep_rig(rig, 15.0, f_to, 0.1, sim=LumpedSimulator(rig, rtol=1e-8, method="DOP853"), progress=False)
    t_lump = time.perf_counter() - t0
    lump_ref = sweep_rig(rig, 15.0, min(f_to, 17.0), 0.1, sim=LumpedSimulator(rig, rtol=1e-11, method="DOP853"),
                         opts=SettleOptions(tol=2e-5), progress=False)
    dl, _ = _settled_rel_diff(lump, lump_ref)
    jumps = ", ".join(f"{j.direction} at {j.f_hz:g} Hz ({j.from_acc:.0f} -> {j.to_acc:.0f} m/s²)"
                      for j in a.jumps) or "no jump"
    figs.append(Figure(
        f"stepped sine 15 -> {f_to:g} Hz, {len(a.steps)} steps, Drake", t_drake,
        target=60.0 if not quick else None, baseline_name="lumped Eq. (1), scipy DOP853",
        baseline_seconds=t_lump,
        note=f"{periods} periods, {len(a.capped)} capped; jumps {jumps}; lumped rtol 1e-8 within "
             f"{dl * 100:.3f} % of rtol 1e-11 (15-17 Hz)"))

    figs.append(_convergence(rig, a, f_to))

    # -- one periodic orbit with its Floquet multipliers
    osim = DrakeRigSimulator(rig)
    res = {}
    from ..multibody.orbits import hb_solutions, orbit_from_hb

    r_lo = min(s["r"] for s in hb_solutions(rig, 26.0, frc) if s["kind"] == "detached")
    t_orbit = best_of(lambda: res.__setitem__("o", orbit_from_hb(osim, 26.0, r_lo)), 1 if quick else 3)
    o = res["o"]
    figs.append(Figure(
        "one periodic orbit + Floquet multipliers (26 Hz)", t_orbit, target=2.0,
        note=f"lower branch, {o.iterations} Newton iterations, residual {o.residual:.1e}, "
             f"max|λ| {o.floquet_max_abs:.4f}, acc {o.acc:.4g} vs HB {o.hb_acc:.4g} m/s²"))

    ag = agreement(a, frc, rp)
    figs.append(Figure(
        "  Drake steps vs harmonic balance (stable branches)", 0.0,
        note=f"max |rel| {ag['max_abs_rel'] * 100:.2f} % at {ag['worst_f_hz']} Hz over {ag['n_used']} "
             f"settled steps (distortion < 20 %, > 0.3 Hz from a jump)"))
    if quick:
        return figs

    figs += _paper(rig, rp, sim, frc, a, t_drake)
    return figs
