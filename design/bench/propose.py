"""Benchmark: `isola-rig propose` on the built-in defaults, without and with Drake (issue 6, point 8).

Figures (wall time on this machine):

* the command as a user runs it (``python -m design propose``, imports included), target 10 s;
  its same-run baseline is the search without the screen: the exact γ-interval of every
  design (measured on a sample of designs, scaled to the catalogue — labelled so);
* the screen and the search alone (in-process, imports excluded);
* ``propose --verify --top 1`` (Drake verification of proposal 1), target 3 min, when
  this build has the verification; otherwise printed as not available.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time

import numpy as np

from . import Figure, best_of

SAMPLE = 200  # designs timed for the no-screen baseline


def _cli(*args: str) -> float:
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "design", "propose", *args], capture_output=True,
                       text=True)
    if r.returncode != 0:
        raise RuntimeError(f"propose {' '.join(args)} failed: {r.stderr.strip()[-500:]}")
    return time.perf_counter() - t0


def run(quick: bool) -> list[Figure]:
    from ..physics import isola
    from ..study.catalogue import load_catalogue, load_shaker
    from ..study.design_space import design_space
    from ..study.search import search as run_search

    figs = []
    shaker, cat = load_shaker(), load_catalogue()
    t_cli = best_of(lambda: _cli(), 1 if quick else 3)

    # baseline: exact interval of every design, timed on a sample (fresh cache each time)
    space = design_space(shaker, cat)
    x = space.x
    rng = np.random.default_rng(0)
    idx = rng.choice(np.flatnonzero(x["l"] > 0), SAMPLE, replace=False)
    isola.clear_caches()
    t0 = time.perf_counter()
    for i in idx:
        isola.inner_intervals(x["mu"][i], x["Omega0"][i], x["zeta_s"][i], x["zeta"][i])
    per = (time.perf_counter() - t0) / SAMPLE
    isola.clear_caches()
    figs.append(Figure(f"propose, defaults, CLI ({space.size} designs)", t_cli, 10.0,
                       "exact interval of every design", per * space.size,
                       note=f"baseline scaled from {SAMPLE} designs"))

    def search():
        isola.clear_caches()
        run_search(shaker, cat, top=3)

    figs.append(Figure("  of which: screen + search, in-process", best_of(search, 1 if quick else 3)))

    if quick:
        figs.append(Figure("propose --verify (Drake)", math.nan, None, note="not run with --quick"))
    else:
        figs.append(Figure("propose --verify --top 1 (Drake), CLI", _cli("--verify", "--top", "1"),
                           180.0))
    return figs
