"""Benchmark: measured data back into the design (issue 14, points 7 and 10).

Data: the Table 3 rig built with Δ = 0.32 mm and c₁ = 0.012 N s/m (the file has 0.30 mm
and 0.010 N s/m), simulated on the Drake model, the three sweeps of Fig. 9 from rest (the
isola's with the ramped start, 50 periods), 0.1 Hz steps, 2 % log-normal noise (473 points).

Figures:

* the full accuracy test (b): ``fit`` of the 473 points (Δ, c₁), the errors and whether the
  truth lies inside the 95 % intervals (in the note);
* ``compare`` of 300 of the points (every second step of test a, all of b, two of every
  three of c), target 2 s;
* ``fit`` of the same 300 points, two parameters, target 10 s; its same-run baseline is a fit
  that re-simulates every sweep with the lumped Eq. (1) (LSODA, the stepped-sine
  engine) at every model evaluation: the time of one such step measured here (on a few
  steps of each sweep), times the 300 steps, times the evaluations the fit made.

``quick``: coarser sweeps (0.5 / 0.25 Hz steps, about 110 points) and no 300-point figures.
"""

from __future__ import annotations

import time

import numpy as np

from . import Figure, best_of
from ..rig import paper_rig, with_changes

TRUTH = {"attachment.stretch": 0.32e-3, "attachment.damping": 0.012}


def _subset(data):
    """About 300 of the 473 points: test a every second step, b all, c two of three."""
    from ..study.measured import MeasuredData, Sweep

    out = []
    for s in data.sweeps:
        keep = {"a": np.arange(s.n) % 2 == 0, "c": np.arange(s.n) % 3 != 2}.get(
            s.label, np.ones(s.n, bool))
        out.append(Sweep(s.label, s.f_hz[keep], s.acc[keep], force_n=s.force_n[keep],
                         phase_deg=s.phase_deg[keep], settled=s.settled[keep]))
    return MeasuredData(out)


def _lumped_step_seconds(truth, specs, steps: int = 4) -> float:
    """Seconds per settled step of the lumped Eq. (1) on the stepped-sine engine, measured
    on the first ``steps`` steps of each sweep."""
    from ..multibody.sweep import sweep_rig
    from ..simulation.lumped import LumpedSimulator

    t, n = 0.0, 0
    for f0, f1, step, start in specs:
        f_end = f0 + (steps - 1) * step * (1 if f1 > f0 else -1)
        t0 = time.perf_counter()
        res = sweep_rig(truth, f0, f_end, step, start=start, sim=LumpedSimulator(truth),
                        progress=False)
        t += time.perf_counter() - t0
        n += len(res.steps)
    return t / n


def _accuracy_note(fit) -> str:
    d, c = fit.params["attachment.stretch"], fit.params["attachment.damping"]

    def inside(p, v):
        lo, hi = p.ci
        return (lo is None or lo <= v) and (hi is None or v <= hi)

    def ci(p, sc):
        return "-".join("open" if e is None else f"{e * sc:.4g}" for e in p.ci)

    return (f"Δ {d.value * 1e3:.5f} mm (truth 0.32: {1e6 * (d.value - TRUTH['attachment.stretch']):+.2f} µm; "
            f"95 % {ci(d, 1e3)} mm, truth inside: {inside(d, TRUTH['attachment.stretch'])}), "
            f"c1 {c.value:.4g} N s/m (truth 0.012; 95 % {ci(c, 1)}, truth inside: "
            f"{inside(c, TRUTH['attachment.damping'])}; determined: {c.determined})")


def run(quick: bool) -> list[Figure]:
    from ..study.identify import compare, fit_sweeps
    from ..study.measured import simulate_measurement

    truth = with_changes(paper_rig("table3"), **TRUTH)
    rig = paper_rig("table3")
    steps = (0.5, 0.25, 0.25) if quick else (0.1, 0.1, 0.1)
    specs = [(15.0, 40.0, steps[0], "rest"), (24.0, 32.0, steps[1], "ramp"),
             (29.0, 15.0, steps[2], "ramp")]
    t0 = time.perf_counter()
    data = simulate_measurement(truth, specs, model="drake", noise=0.02, seed=2,
                                labels=["a", "b", "c"])
    t_data = time.perf_counter() - t0
    figs = []
    t0 = time.perf_counter()
    full = fit_sweeps(rig, data)
    t_full = time.perf_counter() - t0
    figs.append(Figure(f"fit, (b) Drake data, {data.n_points} points, Δ and c1", t_full,
                       note=_accuracy_note(full) + f"; data simulated in {t_data:.0f} s"))
    if quick:
        return figs
    sub = _subset(data)
    t_cmp = best_of(lambda: compare(rig, sub), repeats=3)
    figs.append(Figure(f"compare, {sub.n_points} points", t_cmp, target=2.0))
    holder = {}

    def one_fit():
        holder["fit"] = fit_sweeps(rig, sub)

    t_fit = best_of(one_fit, repeats=2)
    fit = holder["fit"]
    t_step = _lumped_step_seconds(truth, specs)
    base = t_step * sub.n_points * fit.evaluations
    figs.append(Figure(f"fit, {sub.n_points} points, 2 parameters", t_fit, target=10.0,
                       baseline_name="re-simulating the lumped Eq. (1) per evaluation",
                       baseline_seconds=base,
                       note=f"{fit.evaluations} model evaluations; lumped {t_step:.2f} s per "
                            f"step (extrapolated); " + _accuracy_note(fit)))
    return figs
