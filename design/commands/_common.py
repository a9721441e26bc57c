"""Argument helpers shared by the subcommands."""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
from pathlib import Path

from ..errors import InputError, MissingInput
from ..formulas import DIMENSIONLESS_RANGES, GAMMA_MIN
from ..io import check_writable, provenance, write_json


def add_rig(parser: argparse.ArgumentParser, optional: bool = False) -> None:
    parser.add_argument("rig", metavar="RIG.toml", nargs="?" if optional else None,
                        help="rig description (TOML, SI units)")


def add_dimensionless(parser: argparse.ArgumentParser, gamma: bool = True,
                      linear: bool = True) -> None:
    """--mu --Omega0 [--gamma] --zeta-s --zeta; ``linear``: --gamma 0 is allowed (an FRC of
    the linear system), else γ must be positive (a point of the γ-intervals)."""
    g = parser.add_argument_group("dimensionless input (instead of a rig file)")
    g.add_argument("--mu", type=float, help="mass ratio m/m_s (-)")
    g.add_argument("--Omega0", type=float, help="frequency ratio sqrt(k1/(mu k_s)) (-)")
    if gamma:
        g.add_argument("--gamma", type=float,
                       help="nonlinearity k3 F²/(mu k_s³) (-): " + ("0 (linear) or " if linear
                                                                   else "")
                            + f"{GAMMA_MIN:g} to {DIMENSIONLESS_RANGES['gamma'][1]:g}")
    g.add_argument("--zeta-s", dest="zeta_s", type=float, help="shaker damping ratio (-)")
    g.add_argument("--zeta", type=float, help="attachment damping ratio c1/(2 m ω_s) (-)")


_DIMENSIONLESS_FLAGS = {"mu": "--mu", "Omega0": "--Omega0", "gamma": "--gamma",
                        "zeta_s": "--zeta-s", "zeta": "--zeta"}


def refuse_dimensionless_with_rig(args) -> None:
    """A rig file and dimensionless flags both given: one line naming the flags given."""
    given = [(f, getattr(args, n)) for n, f in _DIMENSIONLESS_FLAGS.items()
             if getattr(args, n, None) is not None]
    if given:
        raise InputError(" ".join(f for f, _ in given), given[0][1] if len(given) == 1 else
                         [v for _, v in given], "give either a RIG file or dimensionless "
                         "parameters, not both")


def require_dimensionless(args, names=tuple(_DIMENSIONLESS_FLAGS)) -> None:
    """Without a rig file every dimensionless flag in ``names`` is needed; if any is missing,
    one line that leads with what to give (all of them missing: ``no input: ...``)."""
    flags = [_DIMENSIONLESS_FLAGS[n] for n in names]
    missing = [f for n, f in zip(names, flags) if getattr(args, n, None) is None]
    if not missing:
        return
    give = f"give a RIG.toml file or all of {' '.join(flags)}"
    raise MissingInput("no input" if len(missing) == len(flags) else f"missing {' '.join(missing)}",
                       give)


def check_unused(args, flags, needs: str, why: str = "without it the flag would be ignored"
                 ) -> None:
    """Flags given to a run that does not use them are an error, not silently ignored.

    ``flags``: argparse dests whose default is None (so "given" is "not None", whatever the
    value), as a mapping dest -> flag or an iterable of dests (flag ``--dest`` with ``-``).
    The first one given is one line: the flag, its value, ``needs <needs>; <why>``.
    """
    items = flags.items() if isinstance(flags, dict) else ((d, "--" + d.replace("_", "-"))
                                                           for d in flags)
    for dest, flag in items:
        v = getattr(args, dest, None)
        if v is not None:
            raise InputError(flag, v, f"needs {needs}; {why}")


def only_with(args, used: bool, defaults: dict, needs: str, why: str,
              flags: dict | None = None) -> None:
    """Flags (argparse default None) that only a run with ``used`` reads: given to another
    run, one line (:func:`check_unused`, ``flags`` as there: dest -> flag where the flag is
    not ``--dest``); not given, their ``defaults`` (dest -> value)."""
    if not used:
        check_unused(args, flags or tuple(defaults), needs, why)
    for dest, value in defaults.items():
        if getattr(args, dest, None) is None:
            setattr(args, dest, value)


def add_outputs(parser: argparse.ArgumentParser, plot: bool = True) -> None:
    parser.add_argument("--json", metavar="FILE", help="write the result as JSON (SI units)")
    if plot:
        parser.add_argument("--plot", metavar="FILE.png", help="draw the result as a PNG")


# flags that name a file the command reads (an output must never be one of them)
INPUT_FLAGS = ("rig", "data", "jumps", "ringdown", "shaker", "base", "catalogue", "tolerances",
               "start")
POSITIONAL = {"rig": "RIG", "data": "DATA"}  # the inputs given without a flag


def check_outputs(args, *names: str) -> None:
    """Fail before any work if an output cannot be written, is one of the command's input
    files, or is another output's file (one would overwrite the other)."""
    inputs = {}
    for flag in INPUT_FLAGS:
        v = getattr(args, flag, None)
        for one in (v if isinstance(v, (list, tuple)) else [v]):  # DATA.csv may be several
            if isinstance(one, (str, Path)) and Path(one).is_file():
                inputs[Path(one).resolve()] = POSITIONAL.get(flag, f"--{flag}")
    seen = {}
    for name in names:
        flag = f"--{name.replace('_', '-')}"
        path = check_writable(getattr(args, name, None), flag)
        if path is None:
            continue
        where = path.resolve()
        if where in inputs:
            raise InputError(flag, str(path), f"is an input file ({inputs[where]}); give a new "
                             "file name")
        if where in seen:
            raise InputError(flag, str(path), f"is also the file of {seen[where]}; give each "
                             "output its own file")
        seen[where] = flag


def check_seed(seed: int) -> None:
    """--seed: numpy's generators take 0 .. 2**63 - 1."""
    if not 0 <= seed < 2**63:
        raise InputError("--seed", seed, "must be an integer from 0 to 2**63 - 1")


def number(flag: str, value, positive: bool = False, nonnegative: bool = False) -> float:
    if value is None:
        raise InputError(flag, value, "missing")
    if not math.isfinite(value):
        raise InputError(flag, value, "must be a finite number")
    if positive and not value > 0:
        raise InputError(flag, value, "must be positive")
    if nonnegative and value < 0:
        raise InputError(flag, value, "must be zero or positive")
    return float(value)


def frequency_range(lo_flag: str, lo, hi_flag: str, hi, unit: str = "Hz") -> tuple[float, float]:
    lo = number(lo_flag, lo, positive=True)
    hi = number(hi_flag, hi, positive=True)
    if not lo < hi:
        raise InputError(f"{lo_flag}/{hi_flag}", (lo, hi), f"must satisfy {lo_flag} < {hi_flag} ({unit})")
    return lo, hi


def emit_json(args, result: dict, inputs, seed=None) -> None:
    if getattr(args, "json", None):
        write_json(args.json, result, provenance(inputs, seed))


def rig_inputs(rig_path: str | None, rig=None) -> dict:
    out = {}
    if rig_path:
        out["rig_file"] = str(rig_path)
        out["rig_text"] = Path(rig_path).read_text()
    if rig is not None:
        out["rig"] = rig.to_dict()
    return out


def file_inputs(**paths) -> dict:
    """Data files a result was computed from, for the provenance: each path (None when not
    given) and the SHA-256 of its bytes as read (``<name>_sha256``, a trailing ``_file``
    dropped: ``catalogue_file`` -> ``catalogue_sha256``), so that a result names the very
    data it came from, not only where it lay."""
    import hashlib

    out = {}
    for name, path in paths.items():
        base = name[:-len("_file")] if name.endswith("_file") else name
        if isinstance(path, (list, tuple)) and len(path) == 1:  # one file: its path, as before
            path = path[0]
        if isinstance(path, (list, tuple)):  # several files (DATA.csv ...): lists, in order
            out[name] = [str(p) for p in path]
            out[f"{base}_sha256"] = [hashlib.sha256(Path(p).read_bytes()).hexdigest() for p in path]
            continue
        out[name] = None if path is None else str(path)
        if path is not None:
            out[f"{base}_sha256"] = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    return out


# a predicted jump marked early (design.study.stepmodel, early departures), as compare and
# fit print it
EARLY_JUMP = (" (early: the step ends within a step of the branch's end and the measured "
              "point is already on the landing branch)")


def echo(line: str = "") -> None:
    print(line, file=sys.stdout)


LAW_HELP = ("force law of the lines for --harmonics: exact (Eq. 3, f = 2nkz(1 - l0/sqrt(z²+l²)), "
            "the default for rig files: it is the lines' own law and the one Drake simulates; "
            "the cubic is its Maclaurin expansion) or cubic (Eq. 4a, k1 z + k3 z³; the only "
            "law of dimensionless input, which has no line geometry)")


def add_balance(parser: argparse.ArgumentParser, law: bool = True) -> None:
    """--harmonics H|auto (and --law) for the converged multi-harmonic balance."""
    g = parser.add_argument_group("converged multi-harmonic balance (design.physics.mhb)")
    g.add_argument("--harmonics", metavar="H|auto",
                   help="odd harmonics 1, 3, ..., H in the balance (an odd integer), or auto: "
                        "raise H until the harmonic amplitudes change by < 1e-5 relative "
                        "(default: the single-harmonic balance)")
    g.add_argument("--max-harmonics", dest="max_harmonics", type=int, metavar="N",
                   help="with --harmonics auto: give up (an error, nothing written) if the "
                        f"balance has not converged by H = N (default {MAX_HARMONICS})")
    if law:
        g.add_argument("--law", choices=("cubic", "exact"), help=LAW_HELP)


MAX_HARMONICS = 41  # --max-harmonics when not given


def balance_options(args, rig: bool) -> tuple:
    """(H or None, law) from --harmonics/--law; None: the single-harmonic model (cubic law).

    The law defaults to exact for a rig file and cubic for dimensionless input; --law
    without --harmonics, exact with dimensionless input, or --max-harmonics without
    --harmonics auto is an InputError. ``args.max_harmonics`` is set to its default
    (:data:`MAX_HARMONICS`) when not given.
    """
    from ..physics.mhb import H_MAX, check_harmonics

    h = getattr(args, "harmonics", None)
    law = getattr(args, "law", None)
    H = None if h is None else check_harmonics(h)
    only_with(args, H == "auto", {"max_harmonics": MAX_HARMONICS}, "--harmonics auto",
              f"with --harmonics {H} the balance has H = {H} fixed" if H is not None else
              "without --harmonics the model is the single-harmonic balance")
    if H is None:
        if law == "exact":
            raise InputError("--law", law, "needs --harmonics H|auto (without it the model is "
                             "the single-harmonic balance of the cubic law)")
        return None, "cubic"
    mh = args.max_harmonics
    if not (isinstance(mh, int) and 1 <= mh <= H_MAX and mh % 2 == 1):
        raise InputError("--max-harmonics", mh, f"must be an odd integer from 1 to {H_MAX}")
    if law is None:
        law = "exact" if rig else "cubic"
    if law == "exact" and not rig:
        raise InputError("--law", law, "the exact law needs a rig file (l, l0, k, n); "
                         "dimensionless input has the cubic law only")
    return H, law


# ---------------------------------------------------------------- long studies

class Terminated(KeyboardInterrupt):
    """SIGTERM inside :func:`terminate_as_interrupt` (exit status 143)."""


@contextlib.contextmanager
def terminate_as_interrupt():
    """Inside the block SIGTERM stops the command as Ctrl-C does (raises :class:`Terminated`),
    so that a study stops its workers and says where its checkpoint is. The previous
    handler is restored on exit. (SIGKILL cannot be caught: the checkpoint is on disk
    anyway.)"""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated()

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


PROGRESS_S = 10.0  # a long study's progress line, every so many seconds


def add_study_options(parser, what: str) -> None:
    """--workers, --dask, --checkpoint, --progress (study commands)."""
    g = parser.add_argument_group(f"where {what} run, checkpoints, progress")
    g.add_argument("--workers", type=int,
                   help="local processes (default: all cores; 1: serial; at most 4 per core)")
    g.add_argument("--dask", metavar="ADDRESS",
                   help="Dask scheduler, e.g. tcp://host:8786 (see README, Scaling out)")
    g.add_argument("--checkpoint", metavar="DIR",
                   help="folder for the study's checkpoint (default: beside the output, "
                        "FILE.checkpoint/; else .isola-checkpoints/ here)")
    g.add_argument("--progress", metavar="S", type=float, default=None,
                   help=f"a progress line on stderr every S seconds (default {PROGRESS_S:g}; "
                        "0: none)")


def study_checkpoint_root(args, output) -> tuple[Path, bool]:
    """The checkpoint root of a study command, checked before any work; and whether it
    belongs to the output alone (then stale checkpoints of other inputs in it are removed)."""
    from ..checkpoint import check_checkpoint_root, default_checkpoint_root

    if args.checkpoint:
        return check_checkpoint_root(args.checkpoint), False
    return check_checkpoint_root(default_checkpoint_root(output), "checkpoint folder"), bool(output)


def finish_checkpoint(store, owned: bool) -> None:
    """The result is written: remove the study's checkpoint (and, in a root that belongs to
    the output, checkpoints of earlier inputs)."""
    if store is None:
        return
    if owned:
        store.remove_stale()
    store.remove()


def interrupted(command: str, exc: KeyboardInterrupt, root: Path) -> int:
    """One line on stderr after an interrupted study; the exit status (130, 143 SIGTERM)."""
    kept = (f"; its checkpoint is kept in {root}: the same command resumes from it"
            if root.is_dir() else "")
    what = "terminated" if isinstance(exc, Terminated) else "interrupted"
    print(f"isola-rig {command}: {what}{kept}", file=sys.stderr)
    return 143 if isinstance(exc, Terminated) else 130


def check_progress(args) -> float:
    """--progress in s (default :data:`PROGRESS_S`), checked."""
    if args.progress is None:
        args.progress = PROGRESS_S
    if not math.isfinite(args.progress) or args.progress < 0:
        raise InputError("--progress", args.progress, "must be zero (none) or a positive "
                         "number of seconds")
    return float(args.progress)


def progress_line(args, label: str, unit: str):
    """The study's :class:`~design.study.progress.ProgressLine` (every --progress seconds)."""
    from ..study.progress import ProgressLine

    return ProgressLine(label, unit, interval=check_progress(args))
