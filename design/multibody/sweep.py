"""A stepped sine of a rig: its period simulator (the Drake model or the lumped Eq. (1)), its
checkpoint key, and one call from a rig and a frequency range to a sweep.

The engine (steps to steady state, jumps, checkpoints, ramped start) is
:mod:`design.simulation.stepped`; the Drake simulator, :class:`.drive.DrakeRigSimulator`, and
the lumped one, :class:`design.simulation.lumped.LumpedSimulator`, both plug into it.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..simulation.lumped import LumpedSimulator
from ..simulation.progress import HBBranches
from ..simulation.steady import Ramp, SettleOptions
from ..simulation.stepped import (JUMP_RATIO, RAMP_PERIODS, Checkpoint, SweepResult,
                                  check_periods, inputs_key, run_sweep, step_frequencies)

MODELS = ("drake", "lumped")


def make_simulator(rig, model: str = "drake", *, gravity: bool = True, phase: float = 0.0,
                   integrator: str = "rk4", samples_per_period: int | None = None,
                   stability: float | None = None, force: str = "cubic"):
    """The period simulator of a rig: the Drake model or the lumped Eq. (1)."""
    if model == "drake":
        from .drive import DrakeRigSimulator

        return DrakeRigSimulator(rig, gravity=gravity, phase=phase, integrator=integrator,
                                 samples_per_period=samples_per_period or 32, stability=stability)
    if model == "lumped":
        return LumpedSimulator(rig, phase=phase, force=force,
                               samples_per_period=samples_per_period or 64)
    raise InputError("--model", model, f"must be one of {', '.join(MODELS)}")


def simulator_description(sim) -> dict:
    if hasattr(sim, "describe"):
        return {"model": "drake", **sim.describe()}
    return {"model": "lumped", "force": sim.force, "rtol": sim.rtol,
            "samples_per_period": sim.samples_per_period}


def sweep_inputs(rig, freqs, start, sim, opts: SettleOptions, jump_ratio: float,
                 ramp_periods: int = RAMP_PERIODS) -> dict:
    """Everything that determines a sweep's result (hashed into the checkpoint key)."""
    from .. import __version__

    st = start if isinstance(start, str) else [float(v) for v in np.asarray(start).ravel()]
    out = {"version": __version__, "rig": rig.to_dict(),
           "freqs": [float(f) for f in freqs], "start": st, "phase": float(sim.phase),
           "simulator": simulator_description(sim), "settle": asdict(opts),
           "jump_ratio": float(jump_ratio)}
    if isinstance(start, str) and start == "ramp":  # (kept out otherwise: old keys unchanged)
        out["ramp"] = Ramp(int(ramp_periods)).describe()
    return out


def sweep_rig(rig, f_from: float, f_to: float, step: float = 0.1, *, start="rest",
              sim=None, model: str = "drake", opts: SettleOptions = SettleOptions(),
              checkpoint: str | Path | None = None, progress: bool | None = None,
              on_step=None, jump_ratio: float = JUMP_RATIO, phase: float = 0.0,
              ramp_periods: int = RAMP_PERIODS, predictor=None, lines=None) -> SweepResult:
    """A stepped sine of ``rig`` from ``f_from`` to ``f_to`` (Hz), steps of ``step`` Hz.

    ``start``: "rest", "ramp" (from rest, the amplitude ramped up over ``ramp_periods``
    drive periods at ``f_from``; see :func:`run_sweep`) or a state vector (at drive phase
    ``phase``, rad). ``checkpoint``: a
    path; when given, the sweep resumes from it if it was written by the same inputs and
    rewrites it after every step (it is left in place; the caller removes it when the
    result is safely written). ``predictor``: names the harmonic-balance branch of each
    step in the progress and ``SweepResult.landed`` (default: the rig's first-harmonic FRC,
    :class:`design.simulation.progress.HBBranches`; False: none). ``progress``, ``lines``:
    see :func:`design.simulation.stepped.run_sweep`.
    """
    freqs = step_frequencies(f_from, f_to, step)
    if sim is None:
        sim = make_simulator(rig, model, phase=phase)
    if isinstance(start, str) and start == "ramp":
        check_periods("--ramp-periods", ramp_periods)
    key = inputs_key(sweep_inputs(rig, freqs, start, sim, opts, jump_ratio, ramp_periods))
    ck = Checkpoint(checkpoint, key) if checkpoint is not None else None
    if predictor is None:
        from ..physics.params import rig_params

        predictor = HBBranches.of_rig(rig_params(rig), float(freqs.min()), float(freqs.max()))
    res = run_sweep(sim, freqs, opts=opts, start=start, checkpoint=ck, progress=progress,
                    on_step=on_step, jump_ratio=jump_ratio,
                    model=simulator_description(sim)["model"], ramp_periods=ramp_periods,
                    predictor=predictor or None, lines=lines)
    res.options["simulator"] = simulator_description(sim)
    res.options["key"] = key
    return res
