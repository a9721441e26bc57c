"""Benchmark: the exact γ-interval and the Fig. 2 region map (issue 3, point 7).

Baselines, measured in the same run:

* interval: counting closed curves with :func:`design.physics.hb.frc` on a γ grid (40 log-spaced
  values) to bracket the inner interval, then bisecting both ends with further counts until
  each is bracketed to 1e-6 relative. (The exact method resolves the ends to ~1e-13; the
  baseline's tolerance is far looser, so the ratio understates the gain.)
* region map: the same brute force per cell, timed on a few cells and scaled to the grid.
* tolerance scan and Monte Carlo (Table 3 rig, one process): the same values evaluated one
  at a time, each a batch of one (the chunk's batch shares the folds' Newton iterations).
"""

from __future__ import annotations

import math
import os
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from . import Figure, best_of
from ..physics.response import frc, solutions_at
from ..physics.isola import gamma_intervals, region_map
from ..physics.params import Params

CIRCLE = (0.2, 0.2, 0.02, 0.03)  # Fig. 3(a): μ = Ω0 = 0.2, ζ_s = 0.02, ζ = 0.03
GRID = np.linspace(0.3, 1.6, 1500)  # Ω window holding every detached curve of these sets


def _has_inner(mu, O0, zs, z, g) -> bool:
    """Brute force: an FRC with a closed detached branch lying below the main curve in W."""
    res = frc(GRID, Params(mu, O0, g, zs, z), special_points=False)
    main = [b for b in res.branches if b.kind == "main"]
    for b in res.branches:
        if b.kind != "detached" or not b.closed:
            continue
        om = 0.5 * (b.Omega.min() + b.Omega.max())
        sols = solutions_at(res, om)
        mains = [s.r for s in sols if s.kind == "main"]
        mine = [s.r for s in sols if res.branches[s.branch] is b]
        if main and mains and mine and max(mine) < min(mains):
            return True
    return False


def brute_interval(mu, O0, zs, z, rtol=1e-6, lo=1e-4, hi=0.1, n=40):
    """The widest inner γ-interval by scanning and bisecting frc counts; None if none seen."""
    gs = np.geomspace(lo, hi, n)
    flags = [_has_inner(mu, O0, zs, z, g) for g in gs]
    if not any(flags):
        return None
    k = flags.index(True)
    j = k
    while j + 1 < n and flags[j + 1]:
        j += 1

    def bisect(a, b, inside_at_b):
        while b / a - 1 > rtol:
            m = math.sqrt(a * b)
            if _has_inner(mu, O0, zs, z, m) == inside_at_b:
                b = m
            else:
                a = m
        return math.sqrt(a * b)

    g_lo = bisect(gs[k - 1], gs[k], True) if k > 0 else gs[0]
    g_hi = bisect(gs[j], gs[j + 1], False) if j + 1 < n else gs[-1]
    return g_lo, g_hi


def run(quick: bool) -> list[Figure]:
    figs = []
    reps = 3 if quick else 20
    t_exact = best_of(lambda: gamma_intervals(*CIRCLE), reps)
    exact = gamma_intervals(*CIRCLE).inner[0]
    t0 = time.perf_counter()
    brute = brute_interval(*CIRCLE)
    t_brute = time.perf_counter() - t0
    err = max(abs(brute[0] / exact[0] - 1), abs(brute[1] / exact[1] - 1)) if brute else float("nan")
    figs.append(Figure("isola: one complete gamma-interval (mu=Omega0=0.2)", t_exact, 0.020,
                       "frc counts on a gamma grid + bisection to 1e-6", t_brute,
                       f"[{exact[0]:.6g}, {exact[1]:.6g}]; brute force agrees to {err:.1e}"))

    n = 50 if quick else 200
    O = (np.arange(n) + 0.5) * 1.2 / n
    M = (np.arange(n) + 0.5) * 0.5 / n
    workers = min(2, os.cpu_count() or 1)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as ex:
        rm = region_map(O, M, 0.001, 0.001, executor=ex)
    t_map = time.perf_counter() - t0
    # baseline per cell: the brute-force interval at a few cells, scaled to n x n
    cells = [(0.1, 0.3), (0.2, 0.2), (0.05, 0.6), (0.4, 0.2)] if not quick else [(0.2, 0.2)]
    t0 = time.perf_counter()
    for mu, O0 in cells:
        brute_interval(mu, O0, 0.001, 0.001, rtol=1e-3)
    per_cell = (time.perf_counter() - t0) / len(cells)
    figs.append(Figure(f"isola: {n} x {n} region map, {workers} processes", t_map,
                       60.0 if n == 200 else None,
                       f"brute force per cell (1e-3) x {n * n}, {workers} cores",
                       per_cell * n * n / workers,
                       f"extrapolated from {len(cells)} cells; {rm.exists.mean() * 100:.1f} % of "
                       f"the map has an inner curve"))
    figs += _scans(quick)
    return figs


def _scans(quick: bool) -> list[Figure]:
    """The stretch's tolerance interval and a Monte Carlo of it, batched against one by one."""
    from ..physics.isola import clear_caches
    from ..rig import paper_rig
    from ..study.montecarlo import draw_samples, evaluate_samples, make_tolerance, monte_carlo
    from ..study.tolerance import evaluate_points, tolerance_interval

    rig = paper_rig("table3")
    reps = 1 if quick else 3

    def scan():
        clear_caches()  # the ends' refinement would reuse the last run's
        return tolerance_interval(rig, "stretch")

    res = scan()  # and the imports done before the timing
    t_scan = best_of(scan, reps)
    xs = [s["x"] for s in res.scan]
    t_one = best_of(lambda: [evaluate_points([x], rig, res.param) for x in xs], reps)
    t_chunks = best_of(lambda: [evaluate_points(xs[k:k + 8], rig, res.param)
                                for k in range(0, len(xs), 8)], reps)
    lo, hi = res.interval
    figs = [Figure(f"tolerance: stretch interval of Table 3 ({len(xs)} points + ends)", t_scan,
                   None, "its points one at a time", t_one,
                   f"{lo * 1e3:.4g} .. {hi * 1e3:.4g} mm; the points alone in chunks of 8: "
                   f"{t_chunks:.3g} s")]
    n = 200 if quick else 2000
    tol = [make_tolerance(rig, "stretch", "normal", width=0.03e-3)]
    mc = monte_carlo(rig, tol, n, seed=1)  # and scipy.stats imported before the timing
    t_mc = best_of(lambda: monte_carlo(rig, tol, n, seed=1), reps)
    X = draw_samples(tol, n, 1)
    t_mc1 = best_of(lambda: [evaluate_samples(row, rig, [tol[0].param]) for row in X], reps)
    figs.append(Figure(f"Monte Carlo, {n} samples of the stretch (Table 3), one process",
                       t_mc, None, "its samples one at a time", t_mc1,
                       f"P(isola) = {mc.probability:.4g}"))
    return figs
