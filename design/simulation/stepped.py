"""The stepped-sine virtual experiment: frequency steps to steady state, jumps, checkpoints.

A stepped sine (paper, Section 4: 0.1 Hz steps, from rest) holds each drive frequency until
the response is steady, records the first harmonics, and moves on *from the state it is
in*; that is what lets it follow one branch of a multi-valued FRC and then jump. Here:

* :func:`run_sweep` drives any :class:`~design.simulation.steady.PeriodSimulator` (the
  Drake model, :class:`design.multibody.drive.DrakeRigSimulator`, or the lumped Eq. (1),
  :class:`design.simulation.lumped.LumpedSimulator`) through the steps, each settled by
  :func:`~design.simulation.steady.settle` (criterion stated there; a cap, reported);
* every step starts at a period boundary, where the drive phase is φ0, so the drive phase
  is continuous across each frequency change; the simulation clock restarts at each step
  (the drive is F cos(ω(t - t_step) + φ0)), which is what makes a resumed run identical;
* the start: ``"rest"`` (the rest state, the drive switched on at full amplitude F),
  ``"ramp"`` (the rest state, then at the first step's frequency the amplitude rises from 0
  to F over ``ramp_periods`` drive periods along the raised cosine of
  :class:`~design.simulation.steady.Ramp`; the step then settles as any other, the ramp's
  periods counted in its ``periods``), or a state vector;
* after every step the state, the drive phase and the results so far are written
  atomically to a checkpoint keyed by a hash of the inputs (the ramp's length included);
  the same command resumes (the ramp belongs to the first step, so a resumed run never
  repeats it);
* :func:`detect_jumps` marks a change of the acceleration amplitude by more than a factor
  ``jump_ratio`` (default 1.5) between consecutive steps. On the stable branches of the
  paper's rigs the largest change over one 0.1 Hz step is 9 % away from a fold and 28 %
  at a fold of the Table 3 rig (harmonic balance), so 1.5 separates branch changes from
  the steep flanks.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..checkpoint import inputs_key, read_keyed, write_keyed  # noqa: F401 (inputs_key: re-exported)
from ..errors import InputError
from .progress import OnBranch, ProgressLines, landed_line, start_words
from .steady import Ramp, SettleOptions, SimulationDiverged, StepOutcome, settle

JUMP_RATIO = 1.5
START_CHOICES = ("rest", "ramp")
# Default ramp of a ramped start, drive periods at the first step's frequency. 50 periods are
# 2.1 s at 24 Hz, 1.7 s at 29 Hz: about 1.5-2 attachment time constants 2m/c1 (1.2 s on the
# Table 3 rig), the order of a signal generator's / amplifier's soft start.
RAMP_PERIODS = 50
# The most drive periods one stretch of simulation may be asked for (a ramp, one step's cap,
# the settling before an animation). A sweep settles a step in tens of periods; 1e5 periods
# take hours in the Drake model, and a larger number is a typo that would run for days.
MAX_PERIODS = 100_000


def check_periods(flag: str, n, least: int = 1) -> int:
    """A count of drive periods: an integer from ``least`` to :data:`MAX_PERIODS`."""
    if not (isinstance(n, (int, np.integer)) and not isinstance(n, bool)
            and least <= n <= MAX_PERIODS):
        raise InputError(flag, n, f"must be an integer from {least} to {MAX_PERIODS}")
    return int(n)


# ----------------------------------------------------------------------------------------
# Frequencies and jumps
# ----------------------------------------------------------------------------------------

def step_frequencies(f_from: float, f_to: float, step: float = 0.1) -> np.ndarray:
    """The step frequencies from ``f_from`` to ``f_to`` inclusive (down if f_to < f_from), Hz."""
    for flag, v in (("--from", f_from), ("--to", f_to), ("--step", step)):
        if not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise InputError(flag, v, "must be a finite number (Hz)")
    if not (f_from > 0 and f_to > 0):
        raise InputError("--from/--to", (f_from, f_to), "must be positive frequencies (Hz)")
    if not step > 0:
        raise InputError("--step", step, "must be a positive frequency step (Hz)")
    n = int(math.floor(abs(f_to - f_from) / step + 1e-9))
    if n > 100000:
        raise InputError("--step", step, f"gives {n} steps; at most 100000")
    sgn = 1.0 if f_to >= f_from else -1.0
    # rounded to 1e-9 Hz so that 15 + 0.1 k prints as the frequency the user typed
    return np.round(f_from + sgn * step * np.arange(n + 1), 9)


@dataclass
class SweepJump:
    f_hz: float  # first step on the new branch, Hz
    from_acc: float  # m/s², the step before
    to_acc: float  # m/s²
    f_before_hz: float  # the step before, Hz
    direction: str  # "up" or "down" (in amplitude)
    f_end_hz: float = 0.0  # last step of a jump spread over several steps, Hz


def detect_jumps(f_hz, acc, jump_ratio: float = JUMP_RATIO) -> list[SweepJump]:
    """Consecutive steps whose acceleration amplitudes differ by more than ``jump_ratio``.

    A jump that takes several steps (the steps between still in transient, e.g. leaving a
    quasi-periodic response) is one jump: consecutive jump steps in the same direction are
    merged, from the last step before to the first step after.
    """
    f = np.asarray(f_hz, dtype=float)
    a = np.asarray(acc, dtype=float)
    out: list[SweepJump] = []
    last = -2
    for k in range(1, a.size):
        if not (a[k] > 0 and a[k - 1] > 0):
            continue
        ratio = a[k] / a[k - 1]
        if ratio > jump_ratio or ratio < 1.0 / jump_ratio:
            d = "up" if ratio > 1 else "down"
            if out and last == k - 1 and out[-1].direction == d:
                out[-1].to_acc = float(a[k])
                out[-1].f_end_hz = float(f[k])
            else:
                out.append(SweepJump(f_hz=float(f[k]), from_acc=float(a[k - 1]), to_acc=float(a[k]),
                                f_before_hz=float(f[k - 1]), direction=d, f_end_hz=float(f[k])))
            last = k
    return out


# ----------------------------------------------------------------------------------------
# Results
# ----------------------------------------------------------------------------------------

@dataclass
class SweepStep:
    f_hz: float
    acc: float  # m/s², first-harmonic acceleration amplitude of the suspended mass
    W: float  # m, first-harmonic amplitude of the relative displacement
    harmonic_distortion: float  # share of the acceleration's energy outside the 1st harmonic
    settled: bool
    periods: int
    change: float
    rho: float
    extrapolations: int
    z_distortion: float
    acc_phase: float
    W_phase: float
    wobble: dict = field(default_factory=dict)  # Drake: roll, tilt (rad), lateral (m) amplitudes

    @classmethod
    def from_outcome(cls, o: StepOutcome) -> "SweepStep":
        return cls(f_hz=o.f_hz, acc=o.acc, W=o.W, harmonic_distortion=o.harmonic_distortion,
                   settled=o.settled, periods=o.periods, change=o.change, rho=o.rho,
                   extrapolations=o.extrapolations, z_distortion=o.z_distortion,
                   acc_phase=o.acc_phase, W_phase=o.W_phase, wobble=dict(o.extra))


@dataclass
class SweepResult:
    f_from: float
    f_to: float
    step: float
    start: str
    steps: list[SweepStep]
    jumps: list[SweepJump]
    final_state: np.ndarray
    phase: float
    wall_s: float
    resumed_steps: int = 0  # steps taken from a checkpoint
    model: str = ""
    options: dict = field(default_factory=dict)
    ramp: dict | None = None  # ramped start: Ramp.describe() and the first step's f_hz
    stopped: dict | None = None  # {"f_hz", "reason"} if the simulation could not go on
    landed: dict | None = None  # the first step's harmonic-balance branch (OnBranch.to_json)

    @property
    def f(self) -> np.ndarray:
        return np.array([s.f_hz for s in self.steps])

    @property
    def acc(self) -> np.ndarray:
        return np.array([s.acc for s in self.steps])

    @property
    def W(self) -> np.ndarray:
        return np.array([s.W for s in self.steps])

    @property
    def capped(self) -> list[float]:
        return [s.f_hz for s in self.steps if not s.settled]

    def to_json(self) -> dict:
        return {
            "model": self.model, "from_hz": self.f_from, "to_hz": self.f_to, "step_hz": self.step,
            "start": self.start, "ramp": self.ramp, "settle": self.options,
            "steps": [asdict(s) for s in self.steps],
            "jumps": [asdict(j) for j in self.jumps],
            "capped_f_hz": self.capped, "stopped": self.stopped, "landed": self.landed,
            "periods_total": int(sum(s.periods for s in self.steps)),
            "wall_s": self.wall_s, "resumed_steps": self.resumed_steps,
            "final_state": [float(v) for v in self.final_state], "phase": self.phase,
        }


# ----------------------------------------------------------------------------------------
# Checkpoints
# ----------------------------------------------------------------------------------------

class Checkpoint:
    """A sweep's progress on disk: results so far + state and drive phase after the last step.

    Written atomically (:func:`design.checkpoint.write_keyed`) after every step; a file whose
    key differs (other inputs), or that is not a JSON object, is never resumed from, and is
    replaced. The key is :func:`design.checkpoint.inputs_key` (re-exported here).
    """

    def __init__(self, path: str | Path, key: str):
        self.path = Path(path)
        self.key = key

    def load(self) -> dict | None:
        return read_keyed(self.path, self.key)

    def save(self, steps: list[SweepStep], state: np.ndarray, phase: float) -> None:
        body = {"steps": [asdict(s) for s in steps],
                "state": [float(v) for v in state], "phase": float(phase)}
        # repr of a float round-trips exactly, so the resumed state is bit-identical
        write_keyed(self.path, self.key, body)

    def remove(self) -> None:
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass


def is_checkpoint_file(path: str | Path) -> bool:
    """Whether ``path`` holds a sweep checkpoint (of any inputs): a JSON object with the key,
    steps, state and phase that :meth:`Checkpoint.save` writes. Anything else at a
    checkpoint's path is a user's file, never to be replaced or removed."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and {"key", "steps", "state", "phase"} <= set(data)


def default_checkpoint_path(json_path: str | Path | None, key: str) -> Path:
    """Beside the JSON output (FILE.json -> FILE.checkpoint.json), else in the working folder."""
    if json_path:
        p = Path(json_path)
        return p.with_name(p.stem + ".checkpoint.json")
    return Path(f".isola-sweep-{key[:12]}.checkpoint.json")


# ----------------------------------------------------------------------------------------
# The engine
# ----------------------------------------------------------------------------------------

def _initial_state(sim, start, checkpoint: Checkpoint | None) -> list[SweepStep]:
    """Put ``sim`` in its starting state: the checkpoint's (then its steps are returned), the
    rest state, or the given state vector."""
    data = checkpoint.load() if checkpoint is not None else None
    if data is not None:
        if not math.isclose(float(data["phase"]), float(sim.phase), abs_tol=1e-15):
            raise InputError("checkpoint", str(checkpoint.path),
                             f"was written with drive phase {data['phase']!r} rad; the simulator "
                             f"has {sim.phase!r} (same key, so the file was edited)")
        # the stored state is at a period boundary, where the drive phase is φ0 = sim.phase
        sim.set_state(np.asarray(data["state"], dtype=float))
        return [SweepStep(**s) for s in data["steps"]]
    if isinstance(start, str):
        if start not in START_CHOICES:
            raise InputError("--start", start, 'must be "rest", "ramp" or a state file')
        sim.set_state(sim.rest_state())
    else:
        sim.set_state(np.asarray(start, dtype=float))
    return []


def _reporters(progress: bool | None, lines: ProgressLines | None, total: int, done: int):
    """(tqdm bar or None, ProgressLines or None) for ``run_sweep``'s ``progress``/``lines``."""
    if progress is None:
        progress = sys.stderr.isatty()
        if not progress and lines is None:
            lines = ProgressLines()
    bar = None
    if progress and done < total:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=done, unit="step", file=sys.stderr,
                   desc="stepped sine", leave=False)
    if lines is not None:
        lines.start(total, done)
    return bar, lines


def run_sweep(sim, freqs, *, opts: SettleOptions = SettleOptions(), start: str | np.ndarray = "rest",
              checkpoint: Checkpoint | None = None, progress: bool | None = None,
              on_step: Callable[[int, SweepStep], None] | None = None,
              jump_ratio: float = JUMP_RATIO, model: str = "",
              ramp_periods: int = RAMP_PERIODS,
              predictor: Callable[[float, float], OnBranch] | None = None,
              lines: ProgressLines | None = None) -> SweepResult:
    """Step ``sim`` through ``freqs`` (Hz), each to steady state; see the module docstring.

    Parameters
    ----------
    sim : PeriodSimulator
    freqs : step frequencies in Hz, in the order they are visited
    start : "rest" (``sim.rest_state()``, drive on at full amplitude), "ramp" (the rest
        state, amplitude ramped up over ``ramp_periods`` at the first frequency; raised
        cosine, :class:`~design.simulation.steady.Ramp`) or a state vector at drive phase
        ``sim.phase``
    ramp_periods : int, drive periods of the ramp (``start="ramp"`` only)
    checkpoint : resume from it when its key matches, write it after every step
    progress : True: a tqdm bar on stderr; None (default): the bar when stderr is a terminal,
        else plain progress lines (:class:`~design.simulation.progress.ProgressLines`: at
        least every 10 steps or 10 s, for logs, notebooks, CI); False: neither
    on_step : called after each step (and after its checkpoint is written)
    predictor : ``predictor(f_hz, acc)`` -> :class:`~design.simulation.progress.OnBranch`,
        the harmonic-balance branch a step is on (e.g.
        :class:`~design.simulation.progress.HBBranches`): named in the progress and, for the
        first step, in ``SweepResult.landed`` (where the start landed)
    lines : the progress-line reporter to use (default: a new one when stderr is not a
        terminal and ``progress`` is None)
    """
    freqs = np.asarray(freqs, dtype=float)
    t0 = time.perf_counter()
    steps = _initial_state(sim, start, checkpoint)
    resumed = len(steps)
    stopped = None
    start_label = start if isinstance(start, str) else "state"
    ramp = None
    if isinstance(start, str) and start == "ramp":
        ramp = Ramp(check_periods("--ramp-periods", ramp_periods))
    bar, lines = _reporters(progress, lines, freqs.size, resumed)
    periods = sum(s.periods for s in steps)
    try:
        for i in range(resumed, freqs.size):
            f = float(freqs[i])
            sim.set_frequency(f)
            n_ramp = 0
            try:
                if i == 0 and ramp is not None:  # from rest, the amplitude rises 0 -> F
                    sim.run(ramp.periods, envelope=ramp)
                    n_ramp = ramp.periods
                st = SweepStep.from_outcome(settle(sim, f, opts, seed=[20170208, i]))
            except SimulationDiverged as exc:
                # the steps so far stand; the rest cannot be simulated (reported, not hidden)
                stopped = {"f_hz": f, "reason": str(exc)}
                break
            st.periods += n_ramp
            steps.append(st)
            if checkpoint is not None:
                checkpoint.save(steps, sim.get_state(), sim.phase)
            periods += st.periods
            on = predictor(f, st.acc) if predictor is not None and (bar or lines) else None
            if bar is not None:
                bar.set_postfix_str(f"{f:.2f} Hz {st.acc:.3g} m/s²" + ("" if st.settled else " cap")
                                    + (f", {on.name}" if on is not None else ""))
                bar.update(1)
            if lines is not None:
                lines.step(i, f, st.acc, periods, st.settled, on)
            if on_step is not None:
                on_step(i, st)
    finally:
        if bar is not None:
            bar.close()
    landed = None
    if predictor is not None and steps:
        on = predictor(steps[0].f_hz, steps[0].acc)
        landed = on.to_json() | {"start": start_label, "words": landed_line(start_words(start), on)}
    jumps = detect_jumps([s.f_hz for s in steps], [s.acc for s in steps], jump_ratio)
    o = asdict(opts)
    o["criterion"] = ("d_k/(1-rho) < tol: d_k relative change of the complex first harmonics "
                      "(acc, W) over one period, rho the largest Ritz value of the period map")
    o["jump_ratio"] = jump_ratio
    return SweepResult(f_from=float(freqs[0]), f_to=float(freqs[-1]),
                       step=float(abs(freqs[1] - freqs[0])) if freqs.size > 1 else 0.0,
                       start=start_label, steps=steps, jumps=jumps, final_state=sim.get_state(),
                       phase=float(sim.phase), wall_s=time.perf_counter() - t0,
                       resumed_steps=resumed, model=model, options=o, stopped=stopped,
                       landed=landed,
                       ramp=(ramp.describe() | {"f_hz": float(freqs[0]),
                                                "seconds": ramp.periods / float(freqs[0])})
                       if ramp is not None else None)
