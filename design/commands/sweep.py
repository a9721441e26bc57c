"""`isola-rig sweep`: a stepped-sine virtual experiment on the Drake model of a rig."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from . import _common as c
from ..simulation.stepped import RAMP_PERIODS, check_periods


HELP = "stepped-sine virtual experiment on the Drake multibody model (steady state at each step, jumps)"
DESCRIPTION = HELP + """

Each step holds the drive frequency until the response is steady: the relative change of the
complex first harmonics (acceleration, W) over one period, divided by (1 - rho) with rho the
largest Ritz value of the period map, must fall below --tol; a step that reaches
--max-periods is reported as not settled (the cap). The drive phase is continuous across
every frequency change. --start rest (default) switches the drive on at full amplitude at the
first frequency; --start ramp raises it from 0 to F over --ramp-periods drive periods (raised
cosine (1 - cos(pi t/(K T)))/2, zero slope at both ends: the soft start of a signal generator
and current amplifier), then settles the first step as usual. The sweep checkpoints after every step (beside the JSON output, or
--checkpoint); killed and run again with the same command, it resumes.

Units: frequencies in Hz; acc = first-harmonic acceleration amplitude of the suspended mass,
m/s²; W = first-harmonic amplitude of the relative displacement, m (shown in mm);
harmonic_distortion = share of the acceleration's energy outside the first harmonic.
JSON: steps (f_hz, acc, W, harmonic_distortion, settled, ...), jumps (f_hz, from_acc,
to_acc, ...), final_state (to start another sweep with --start FILE.json).
--csv writes the steps in the measured-sweep format (docs/measured-data.md): sweep (--label),
f_hz, acc (m/s²), force_n (the rig's F), phase_deg (acceleration vs force), settled.

examples:
  isola-rig sweep models/table3.toml --from 15 --to 40 --json a.json --plot a.png
  isola-rig sweep models/table3.toml --from 29 --to 15          # sweeps down
  isola-rig sweep models/table3.toml --from 24 --to 32 --start ramp   # Fig. 9 (b), soft start
  isola-rig sweep models/table3.toml --from 30 --to 35 --start a.json"""


DEFAULT_LABEL = "sweep"  # --label with --csv when not given


def add_arguments(p):
    c.add_rig(p)
    p.add_argument("--from", dest="f_from", type=float, required=True, metavar="HZ",
                   help="first frequency, Hz")
    p.add_argument("--to", dest="f_to", type=float, required=True, metavar="HZ",
                   help="last frequency, Hz (below --from: sweep down)")
    p.add_argument("--step", type=float, default=0.1, metavar="HZ",
                   help="frequency step, Hz (default 0.1, as in the paper)")
    p.add_argument("--start", default="rest", metavar="rest|ramp|FILE.json",
                   help="'rest' (static equilibrium, drive switched on at full amplitude; "
                        "default), 'ramp' (from rest, the amplitude ramped up over "
                        "--ramp-periods) or a JSON file with a state: a sweep's final_state or "
                        "a checkpoint's state")
    p.add_argument("--ramp-periods", type=int, metavar="N",
                   help=f"with --start ramp: drive periods (at --from) over which the amplitude "
                        f"rises from 0 to F, raised cosine (default {RAMP_PERIODS})")
    c.add_outputs(p)
    p.add_argument("--csv", metavar="FILE",
                   help="write the steps as a measured-sweep CSV (sweep, f_hz, acc m/s², force_n, "
                        "phase_deg, settled; docs/measured-data.md), the format compare/fit read")
    p.add_argument("--label",
                   help=f"with --csv: the sweep's label in the file (default {DEFAULT_LABEL!r})")
    p.add_argument("--checkpoint", metavar="FILE",
                   help="checkpoint file (default: beside --json, else in the working folder)")
    p.add_argument("--model", choices=("drake", "lumped"), default="drake",
                   help="drake (multibody, default) or lumped (Eq. 1 with scipy, a cross-check)")
    p.add_argument("--tol", type=float, default=2e-4,
                   help="steady-state tolerance, relative (default 2e-4)")
    p.add_argument("--max-periods", type=int, default=300,
                   help="cap on the drive periods per step (8-100000; default 300)")
    p.add_argument("--no-gravity", action="store_true", help="switch gravity off (Drake model)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar or progress lines")


def _start_state(arg: str):
    """'rest' or (state, phase) from a JSON file."""
    from ..errors import InputError

    if arg in ("rest", "ramp"):
        return arg, 0.0
    path = Path(arg)
    if not path.is_file():
        raise InputError("--start", arg, "must be 'rest', 'ramp' or an existing JSON file with a state")
    try:
        data = json.loads(path.read_text())
    except ValueError as exc:
        raise InputError("--start", arg, f"is not valid JSON ({exc})") from None
    state = data.get("final_state", data.get("state")) if isinstance(data, dict) else None
    if not isinstance(state, list) or not state:
        raise InputError("--start", arg, "has no 'final_state' (sweep output) or 'state' list")
    import numpy as np

    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in state):
        raise InputError("--start", arg, "its state must be a list of numbers")
    x = np.asarray(state, dtype=float)
    if not np.all(np.isfinite(x)):
        raise InputError("--start", arg, "state contains non-finite values")
    phase = data.get("phase", 0.0)
    if not (isinstance(phase, (int, float)) and not isinstance(phase, bool) and math.isfinite(phase)):
        raise InputError("--start", arg, f"its phase {phase!r} must be a finite number (rad)")
    return x, float(phase)


def _check_flags(args, freqs) -> None:
    """The flags that the rig file and the step list do not check (one line, exit 2)."""
    from ..errors import InputError

    if not (args.tol > 0 and args.tol < 0.1):
        raise InputError("--tol", args.tol, "must be between 0 and 0.1 (relative)")
    check_periods("--max-periods", args.max_periods, least=8)
    if args.no_gravity and args.model == "lumped":
        raise InputError("--no-gravity", True, "needs --model drake; the lumped Eq. (1) has no "
                         "gravity, the flag would be ignored")
    c.only_with(args, bool(args.csv), {"label": DEFAULT_LABEL}, "--csv",
                "only the CSV file names the sweep")
    if args.csv:
        from ..study.measured import check_label

        check_label(args.label, "--label")
        if freqs.size < 2:
            raise InputError("--csv", args.csv, "a measured sweep needs at least two steps "
                             "(--from and --to one --step or more apart)")
    c.only_with(args, args.start == "ramp", {"ramp_periods": RAMP_PERIODS}, "--start ramp",
                "only the ramp raises the drive's amplitude over periods")
    check_periods("--ramp-periods", args.ramp_periods)


def _echo_result(res, max_periods: int) -> None:
    """What the sweep found, a line each: resumed steps, length, landing, jumps, stops, caps."""
    if res.resumed_steps:
        c.echo(f"  resumed {res.resumed_steps} steps from the checkpoint")
    c.echo(f"  {len(res.steps)} steps, {sum(s.periods for s in res.steps)} drive periods, "
           f"{res.wall_s:.1f} s")
    if res.landed:
        c.echo(f"  {res.landed['words']}")
    for j in res.jumps:
        span = f"{j.f_before_hz:g} -> {j.f_hz:g}" + (f" (settled by {j.f_end_hz:g})"
                                                     if j.f_end_hz and j.f_end_hz != j.f_hz else "")
        c.echo(f"  jump {j.direction} at {span} Hz: {j.from_acc:.4g} -> {j.to_acc:.4g} m/s²")
    if not res.jumps:
        c.echo("  no jump")
    if res.stopped:
        c.echo(f"  stopped at {res.stopped['f_hz']:g} Hz: {res.stopped['reason']}")
    if res.capped:
        c.echo(f"  cap of {max_periods} periods reached (not steady) at {len(res.capped)} steps: "
               f"{', '.join(f'{f:g}' for f in res.capped[:12])}{' ...' if len(res.capped) > 12 else ''} Hz")
    if res.steps:  # (none when the first step could not be simulated)
        amax = max(res.steps, key=lambda s: s.acc)
        c.echo(f"  largest response {amax.acc:.4g} m/s² (W = {amax.W * 1e3:.4g} mm) at {amax.f_hz:g} Hz")


def _inputs(args, rig) -> dict:
    """The run's inputs for the provenance: the rig file's and every flag that shapes the result."""
    return c.rig_inputs(args.rig, rig) | {
        "from_hz": args.f_from, "to_hz": args.f_to, "step_hz": args.step, "start": args.start,
        **({"ramp_periods": args.ramp_periods} if args.start == "ramp" else {}),
        **(c.file_inputs(start_file=args.start) if args.start not in ("rest", "ramp") else {}),
        "model": args.model, "tol": args.tol, "max_periods": args.max_periods,
        "gravity": not args.no_gravity}


def _write_outputs(args, rig, res, freqs, prov) -> None:
    """--json, --csv and --plot, each written whole (atomically) with the run's provenance."""
    from ..io import save_figure, write_json
    from ..physics.params import rig_params

    if args.json:
        out = res.to_json()
        out["rig"] = rig.name
        out["f_s_hz"] = rig_params(rig).f_s_hz
        write_json(args.json, out, prov)
        c.echo(f"JSON: {args.json}")
    if args.csv:
        from ..study.measured import sweep_from_result, write_sweeps

        if len(res.steps) >= 2:
            write_sweeps(args.csv, [sweep_from_result(res, args.label, rig.shaker.force)], prov)
            c.echo(f"CSV: {args.csv}")
        else:
            c.echo(f"CSV not written: {len(res.steps)} step (a measured sweep needs two or more)")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        from ..report.verification import plot_sweeps

        marker = "s" if freqs[-1] >= freqs[0] else "<"
        ax = plot_sweeps(rig, [(f"{freqs[0]:g} -> {freqs[-1]:g} Hz", res, marker)],
                         title=f"{rig.name}: stepped sine on the Drake model" if args.model == "drake"
                         else f"{rig.name}: stepped sine on the lumped Eq. (1)")
        save_figure(ax.figure, args.plot, prov)
        c.echo(f"plot: {args.plot}")


def run(args) -> int:
    from ..errors import InputError
    from ..io import check_writable, provenance
    from ..multibody.sweep import make_simulator, sweep_inputs, sweep_rig
    from ..simulation.steady import SettleOptions
    from ..simulation.stepped import (default_checkpoint_path, inputs_key, is_checkpoint_file,
                                      step_frequencies)
    from ..formulas import check_drive
    from ..physics.params import rig_params
    from ..rig import load_rig

    c.check_outputs(args, "json", "plot", "csv")
    if args.checkpoint:
        check_writable(args.checkpoint, "--checkpoint")
    rig = load_rig(args.rig)
    # the drive range of the analysis (design.formulas.drive_range): the steps follow the
    # drive's period, so a sweep far above it would take days to settle
    rp = rig_params(rig)
    for flag, f in (("--from", args.f_from), ("--to", args.f_to)):
        check_drive(flag, f, rp.Omega0, rp.f_s_hz)
    freqs = step_frequencies(args.f_from, args.f_to, args.step)
    _check_flags(args, freqs)
    start, phase = _start_state(args.start)
    sim = make_simulator(rig, args.model, gravity=not args.no_gravity, phase=phase)
    if not isinstance(start, str) and start.size != sim.get_state().size:
        raise InputError("--start", args.start,
                         f"has a state of {start.size} values; the {args.model} model has "
                         f"{sim.get_state().size}")
    opts = SettleOptions(tol=args.tol, max_periods=args.max_periods)
    key = inputs_key(sweep_inputs(rig, freqs, start, sim, opts, 1.5, args.ramp_periods))
    ck_path = Path(args.checkpoint) if args.checkpoint else default_checkpoint_path(args.json, key)
    if ck_path.exists() and not is_checkpoint_file(ck_path):
        raise InputError("--checkpoint", str(ck_path), "exists and is not a sweep checkpoint "
                         "(the sweep would replace it, then remove it); give a new file name")
    direction = "up" if freqs[-1] >= freqs[0] else "down"
    c.echo(f"rig {rig.name}: stepped sine {freqs[0]:g} -> {freqs[-1]:g} Hz in {args.step:g} Hz steps "
           f"({freqs.size} steps, {direction}), start {args.start}"
           + (f" ({args.ramp_periods} periods, {args.ramp_periods / freqs[0]:.2f} s)"
              if args.start == "ramp" else "") + f", {args.model} model"
           + ("" if args.model == "lumped" else f", gravity {'off' if args.no_gravity else 'on'}"))
    c.echo(f"  checkpoint: {ck_path}")
    try:
        res = sweep_rig(rig, args.f_from, args.f_to, args.step, start=start, sim=sim, opts=opts,
                        checkpoint=ck_path, progress=False if args.no_progress else None,
                        phase=phase, ramp_periods=args.ramp_periods)
    except KeyboardInterrupt:
        kept = (f"; checkpoint kept in {ck_path}: the same command resumes from it"
                if ck_path.exists() else "")
        print(f"isola-rig sweep: interrupted{kept}", file=sys.stderr)
        return 130
    _echo_result(res, args.max_periods)
    _write_outputs(args, rig, res, freqs, provenance(_inputs(args, rig)))
    if ck_path.exists():  # the result is written: the checkpoint has done its job
        ck_path.unlink()
        c.echo(f"checkpoint {ck_path} removed (the sweep is complete)")
    return 0
