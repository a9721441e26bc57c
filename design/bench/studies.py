"""Benchmark: long studies on two worker processes against one, in the same run (issue 12).

Optional (minutes of Drake): ``python -m design.bench studies``. On this 2-core machine it
takes about 6-10 minutes (10 with other jobs running); ``--quick`` runs a Monte Carlo of 2
samples only.

Figures (wall time of the command as a user runs it, ``python -m design ...``, imports
included; each run with its own empty checkpoint folder, no progress lines):

* ``tolerance --monte-carlo 8 --verify`` on the Table 3 rig (Δ ±1 µm uniform, so every
  sample has its isola and gets the quick Drake check, 3-5 s of one core; one sample per
  task) with ``--workers 2``; baseline the same with ``--workers 1``. The ratio is the speed-up (2 at
  best on 2 cores); the overhead is what the 2-worker run takes beyond half the 1-worker
  run: the pool's start, each worker's own imports of pydrake and the model, and the
  samples' unequal lengths (8 tasks on 2 workers);
* ``propose --verify --top 2`` (the full Drake check of two proposals of the default
  catalogue, one per task) likewise. The search (single process, the same in both runs)
  is part of both times, so the ratio is below that of the verification alone; and the two
  checks are not equally long (37 s and 61 s measured: the second design's sweeps are
  longer), so two workers cannot reach 2x. The note gives the bound the tasks' lengths
  allow.

The pool's workers start from a fork server that has imported pydrake and the model code
(``open_executor(preload=...)``); measured on the Monte Carlo, that took 16.1 s to 15.2 s.

The load average (1 min) before each run is printed with the figures: the ratio is near 2
only when both cores are free. (Measured here with other jobs on the machine, load 2-4,
two concurrent Drake checks got half a core each: ratio about 1.)
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from . import Figure

N_SAMPLES = 8


def _cli(*args: str, json_out: bool = False) -> tuple[float, dict | None]:
    """Wall time of one command, and its JSON result (``json_out``: written to ``--json``)."""
    with tempfile.TemporaryDirectory(prefix="isola-bench-") as d:
        extra = ["--json", str(Path(d) / "out.json")] if json_out else []
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "design", *args, *extra, "--checkpoint",
                            str(Path(d) / "ck"), "--progress", "0"], capture_output=True,
                           text=True)
        dt = time.perf_counter() - t0
        if r.returncode != 0:
            raise RuntimeError(f"{' '.join(args)} failed: {r.stderr.strip()[-500:]}")
        out = json.loads((Path(d) / "out.json").read_text()) if json_out else None
    return dt, out


def _load() -> float:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan


def _pair(name: str, args: list[str], tasks=None) -> Figure:
    """2 workers against 1. ``tasks(result)``: the seconds of each task of the 1-worker run
    (from its JSON), for the best time two workers could reach with those tasks."""
    l1 = _load()
    t1, out = _cli(*args, "--workers", "1", json_out=tasks is not None)
    l2 = _load()
    t2, _ = _cli(*args, "--workers", "2")
    over = t2 - t1 / 2
    best = ""
    if tasks is not None:
        sec = sorted(tasks(out), reverse=True)
        loads = [0.0, 0.0]  # longest first onto the less loaded worker
        for x in sec:
            loads[loads.index(min(loads))] += x
        bound = t1 / (t1 - sum(sec) + max(loads))
        best = (f"; the tasks took {', '.join(f'{x:.0f}' for x in sec)} s on one worker, so "
                f"two workers can reach {bound:.2f}x at best")
    return Figure(f"{name}, 2 workers", t2, None, f"1 worker, {name}", t1,
                  note=f"ideal 2.0x; overhead {over:.1f} s beyond t1/2, efficiency "
                       f"{t1 / (2 * t2):.0%}{best}; load average before the runs "
                       f"{l1:.1f} / {l2:.1f}")


def _verification_seconds(result: dict) -> list[float]:
    return [p["verification"]["seconds"] for p in result["proposals"]
            if p.get("verification")]


def run(quick: bool) -> list[Figure]:
    from ..rig import MODELS_DIR

    n = 2 if quick else N_SAMPLES
    mc = ["tolerance", str(MODELS_DIR / "table3.toml"), "--points", "21", "--monte-carlo",
          str(n), "--seed", "0", "--uniform", "stretch=1e-6", "--verify"]
    figs = [_pair(f"tolerance --monte-carlo {n} --verify", mc)]
    if quick:
        figs.append(Figure("propose --verify --top 2", math.nan, note="not run with --quick"))
    else:
        figs.append(_pair("propose --verify --top 2", ["propose", "--verify", "--top", "2"],
                          tasks=_verification_seconds))
    return figs
