"""The benchmark: each figure beside its baseline measured in the same run.

``python -m design.bench [SECTION ...]`` runs the sections (all of ``SECTIONS`` by default;
those of ``OPTIONAL``, minutes of Drake, only when named). Each section module
``design/bench/<name>.py`` provides ``run(quick: bool) -> list[Figure]``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

SECTIONS = ["hb", "isola", "mhb", "propose", "sweep", "identify"]
OPTIONAL = ["studies"]  # 6-10 min: Monte Carlo and propose --verify on 1 and 2 workers


@dataclass
class Figure:
    name: str
    seconds: float  # the measured figure (best of the repeats)
    target: float | None = None  # the target in seconds, if the issue names one
    baseline_name: str | None = None
    baseline_seconds: float | None = None
    note: str = ""

    def line(self) -> str:
        t = f"{_fmt(self.seconds):>9}"
        tgt = f"target {_fmt(self.target)}" if self.target is not None else ""
        ok = ""
        if self.target is not None:
            ok = "  ok " if self.seconds <= self.target else "  OVER"
        base = ""
        if self.baseline_seconds is not None:
            ratio = self.baseline_seconds / self.seconds
            how = f"{ratio:7.1f}x faster than" if ratio >= 1 else f"{1 / ratio:7.1f}x slower than"
            base = f"  {how} {self.baseline_name} ({_fmt(self.baseline_seconds)})"
        note = f"  [{self.note}]" if self.note else ""
        return f"{self.name:<48} {t}  {tgt:<16}{ok}{base}{note}"


def _fmt(s: float | None) -> str:
    if s is None:
        return "-"
    if s < 1e-3:
        return f"{s * 1e6:.0f} µs"
    if s < 1:
        return f"{s * 1e3:.1f} ms"
    return f"{s:.2f} s"


def best_of(fn: Callable[[], object], repeats: int = 5) -> float:
    """Best wall time of ``repeats`` calls (the least disturbed by the other core's load),
    each started with the isola module's caches empty (a repetition computes; it does not
    read the last one's intervals or analyses)."""
    from ..physics.isola import clear_caches

    best = float("inf")
    for _ in range(repeats):
        clear_caches()
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best
