"""How far long simulations are, in plain lines, and which harmonic-balance branch they are on.

A progress bar (tqdm) needs a terminal; in a log file, a notebook or CI it either vanishes
or fills the output with carriage returns. :class:`ProgressLines` writes one plain line
to stderr at least every ``every`` steps or every ``interval_s`` seconds, whichever comes
first, plus the first step (where the start landed) and the last: the frequency, the branch
the response is on, the drive periods so far and the time. Lines are written between
steps; one step is at most ``SettleOptions.max_periods`` periods (about 1.5 s for the
Table 3 rig in Drake at the default cap of 300), so on the paper's rigs the 10 s holds.

:class:`HBBranches` names the branch a simulated steady state is on: at the step's
frequency it lists every first-harmonic solution (:func:`design.physics.response.solutions_hz`)
and picks the one nearest in log acceleration; the name says which curve (the main curve,
a detached curve) and which of its branches (lower, middle, upper: by amplitude among that
curve's solutions at that frequency), and the relative difference from harmonic balance.
Farther than ``tol`` from every solution, the step is on none (a quasi-periodic response,
or a transient the cap cut short). Stability labels are the slow flow's: they say what the
branch is, not what the simulation found; the simulation is the evidence.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import Callable

from ..physics.params import RigParams

# A steady state farther than this (relative, acceleration) from every harmonic-balance
# solution is on none of them. The single-harmonic balance is within 2.4 % of Eq. (1) on the
# Table 3 rig's main curve (README, physics notes) and the Drake model within 1.4 % of it on
# the detached curve (design.study.verify.ORBIT_TOL); the branches at one frequency are a
# factor 2-10 apart, so 25 % names the branch without guessing.
BRANCH_TOL = 0.25


@dataclass(frozen=True)
class OnBranch:
    """Which harmonic-balance branch a steady state is on (``curve`` None: on none)."""

    f_hz: float
    acc: float  # the simulated acceleration amplitude, m/s²
    curve: str | None  # "main" or "detached"
    position: str  # "lower", "middle", "upper", or "" (the curve's only solution there)
    hb_acc: float | None  # the nearest solution's acceleration, m/s²
    label: str | None  # its slow-flow stability label

    @property
    def rel(self) -> float | None:
        """Simulated over harmonic-balance acceleration, minus 1."""
        return None if not self.hb_acc else self.acc / self.hb_acc - 1.0

    @property
    def name(self) -> str:
        """"the detached curve's lower branch", "the main curve", ... (words)."""
        if self.curve is None:
            return "no harmonic-balance branch"
        curve = "the main curve" if self.curve == "main" else "the detached curve"
        return f"{curve}'s {self.position} branch" if self.position else curve

    def words(self, at: bool = False) -> str:
        """The name with the agreement: "the detached curve's lower branch, within 0.3 % of
        harmonic balance" (``at``: "... lower branch at 27.00 Hz, within ...")."""
        where = f" at {self.f_hz:.2f} Hz" if at else ""
        if self.curve is None:
            near = (f" (nearest {self.hb_acc:.3g} m/s², {self.rel * 100:+.0f} %)"
                    if self.hb_acc else "")
            return f"no harmonic-balance branch{where}{near}: quasi-periodic or not yet steady"
        within = max(abs(self.rel) * 100, 0.1)
        txt = f"{self.name}{where}, within {within:.2g} % of harmonic balance"
        if self.label and self.label != "stable":
            txt += f" (a branch harmonic balance labels {self.label.replace('_', '-')})"
        return txt

    def to_json(self) -> dict:
        return {"f_hz": self.f_hz, "acc": self.acc, "curve": self.curve,
                "position": self.position, "branch": self.name, "hb_acc": self.hb_acc,
                "rel": self.rel, "label": self.label}


class HBBranches:
    """Names the harmonic-balance branch of a steady state: ``judge(f_hz, acc)`` -> OnBranch.

    Built from an FRC of the rig (``of_rig``: slow-flow labels, 2500 points over the
    frequencies asked for, widened to hold the whole inner detached curve; ~30 ms).
    """

    def __init__(self, frc, rp: RigParams, tol: float = BRANCH_TOL):
        self.frc, self.rp, self.tol = frc, rp, tol

    @classmethod
    def of_rig(cls, rp: RigParams, f_lo: float, f_hi: float, tol: float = BRANCH_TOL) -> "HBBranches":
        lo, hi = min(f_lo, f_hi), max(f_lo, f_hi)
        from ..physics.response import rig_frc  # here: the CLI's parser imports this module

        return cls(rig_frc(rp, max(0.5 * lo, lo - 1.0), hi + 1.0, floquet=False), rp, tol)

    def __call__(self, f_hz: float, acc: float) -> OnBranch:
        from ..physics.response import solutions_hz

        sols = [s for s in solutions_hz(self.frc, self.rp, f_hz, floquet=False) if s["acc"] > 0]
        if not sols or not (acc > 0 and math.isfinite(acc)):
            return OnBranch(float(f_hz), float(acc), None, "", None, None)
        near = min(sols, key=lambda s: abs(math.log(s["acc"] / acc)))
        if abs(math.log(near["acc"] / acc)) > math.log1p(self.tol):
            return OnBranch(float(f_hz), float(acc), None, "", near["acc"], near["label"])
        # the curve's solutions at this frequency: the main curve (one or more branches of
        # kind "main"), or this one detached curve
        same = sorted((s for s in sols if s["kind"] == near["kind"]
                       and (near["kind"] == "main" or s["branch"] == near["branch"])),
                      key=lambda s: s["acc"])
        k = next(j for j, s in enumerate(same) if s is near)
        pos = ("" if len(same) == 1 else "lower" if k == 0 else
               "upper" if k == len(same) - 1 else "middle")
        return OnBranch(float(f_hz), float(acc), near["kind"], pos, near["acc"], near["label"])


class ProgressLines:
    """Plain progress lines: at least every ``every`` steps or ``interval_s`` seconds.

    ``clock`` (seconds, monotonic) and ``write`` (one line) can be replaced, e.g. by a fake
    clock and ``list.append`` in a test.
    """

    def __init__(self, label: str = "stepped sine", *, every: int = 10, interval_s: float = 10.0,
                 clock: Callable[[], float] = time.monotonic,
                 write: Callable[[str], None] | None = None):
        self.label, self.every, self.interval_s, self.clock = label, every, interval_s, clock
        self.write = write or (lambda s: print(s, file=sys.stderr, flush=True))
        self.t0 = self.last_t = None
        self.last_i = -1

    def start(self, total: int, done: int = 0) -> None:
        self.t0 = self.last_t = self.clock()
        self.last_i = done - 1
        self.total = total
        if done:
            self.write(f"{self.label}: resumed after {done} of {total} steps from the checkpoint")

    def step(self, i: int, f_hz: float, acc: float, periods: int, settled: bool = True,
             branch: OnBranch | None = None) -> None:
        """After step ``i`` (0-based) at ``f_hz``; ``periods``: drive periods so far."""
        now = self.clock()
        first, last = i == 0, i == self.total - 1
        if not (first or last or i - self.last_i >= self.every
                or now - self.last_t >= self.interval_s):
            return
        on = f", on {branch.words()}" if branch is not None else ""
        self.write(f"{self.label}: step {i + 1}/{self.total} at {f_hz:.2f} Hz, {acc:.3g} m/s²"
                   f"{'' if settled else ' (not settled: cap)'}{on}; {periods} periods so far, "
                   f"{now - self.t0:.0f} s")
        self.last_i, self.last_t = i, now


def landed_line(start: str, branch: OnBranch) -> str:
    """``started from rest at 27.00 Hz: landed on the detached curve's lower branch, within
    0.3 % of harmonic balance``."""
    return f"started {start} at {branch.f_hz:.2f} Hz: landed on {branch.words()}"


def start_words(start) -> str:
    """How a sweep started, in words."""
    if isinstance(start, str):
        return {"rest": "from rest (full amplitude at once)",
                "ramp": "from rest (amplitude ramped up)"}.get(start, start)
    return "from a given state"


__all__ = ["BRANCH_TOL", "OnBranch", "HBBranches", "ProgressLines", "landed_line", "start_words"]
