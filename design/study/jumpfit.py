"""Jump frequencies alone: the as-built parameters from where the response jumped.

Many labs note only where a stepped sine jumped. The file (CSV, ``#`` comments) has one row
per jump: ``sweep`` (a label), ``direction`` (``up`` or ``down``: the jump's direction in
amplitude, as the paper reports them: test (a) "jumps down at about 36 Hz", test (c) "jumps
up at about 24 Hz" while sweeping down) and ``f_hz`` (the first frequency on the new
branch, Hz); optional ``sd_hz`` (the jump frequency's standard uncertainty, Hz; default the
fit's ``sd``) and ``sweep_direction`` (``up``/``down``: the way the frequency went); a row
may leave these empty.

The model: the rig's jumps, each a boundary of a stable branch
(:class:`~design.study.stepmodel.MonodromyLabels` by default: the monodromy of the multi-
harmonic orbit at every evaluation):

* the inner detached curve's lower branch going up: it ends at its upper end (a Neimark–
  Sacker point or the fold) and the response jumps up to the main curve (paper test b);
* the same going down: its lower end (fold), jump up (test c);
* the main curve going up: where its upper branch loses stability (test a; jump down);
* the main curve's lower branch going down: the lower fold of the bent resonance (jump up).

Each measured jump is matched to the candidate of its direction (and sweep direction when
given) nearest in frequency at the starting parameters (the rig file's); the match is
checked again at the answer and the fit repeated if it changed. Least squares on
(f_model - f_measured)/sd (Gaussian, σ known), from the best points of a screen of the box;
95 % intervals by profile likelihood (Δχ² = 3.84), open where the profile stays below inside
the box. With as many parameters as jumps the fit interpolates (χ² = 0, no test of the
model); with more jumps χ² on N - p degrees of freedom says whether the model can explain
them at all.

The stepped sine's jump lies between the last step on the old branch and ``f_hz``; a
measured ``f_hz`` therefore sits on average half a step beyond the boundary, which the model
adds (``step_hz``, default the paper's 0.1 Hz: +0.05 Hz for a sweep up, -0.05 Hz down;
step_hz = 0 for frequencies that are the boundaries themselves). A Neimark–Sacker point
can also be followed by a quasi-periodic response before the jump (on the Table 3 rig's main
curve in Drake 0.4 Hz): give such a jump a larger sd_hz.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import InputError
from ..io import interval_ends
from ..rig import Rig
from .inputs import half_width, model_inputs, rig_with, unit
from .lsq import (Solver, at_estimate_notes, distinct_starts, intervals, merge_solutions,
                  parse_box, resolve_params, value_of)
from .measured import cell_frequency, cell_number, check_drive_frequencies, check_label, read_table
from .stepmodel import Labels, make_labels, params_of

JUMP_COLUMNS = ("sweep", "direction", "f_hz", "sd_hz", "sweep_direction")
DEFAULT_SD = 0.05  # Hz: half the paper's 0.1 Hz step
DEFAULT_STEP = 0.1  # Hz
CHI2_95 = 3.841458820694124


# ----------------------------------------------------------------------------------------
# The file
# ----------------------------------------------------------------------------------------

@dataclass
class MeasuredJump:
    sweep: str
    direction: str  # amplitude: "up" / "down"
    f_hz: float
    sd_hz: float | None = None
    sweep_direction: str | None = None
    line: int | None = None

    def to_json(self) -> dict:
        return {"sweep": self.sweep, "direction": self.direction, "f_hz": self.f_hz,
                "sd_hz": self.sd_hz, "sweep_direction": self.sweep_direction, "line": self.line}


@dataclass
class JumpData:
    jumps: list[MeasuredJump]
    source: str | None = None
    comments: list[str] = field(default_factory=list)


def _updown(text: str, lineno: int, col: str, src: str) -> str:
    t = text.strip().lower()
    if t not in ("up", "down"):
        raise InputError(f"line {lineno}, column {col}", text, "must be up or down", src)
    return t


def read_jumps(path: str | Path) -> JumpData:
    """Read a jump file (module docstring); one InputError line naming the line and column
    for a missing or unknown column, a direction other than up/down, text, NaN or a value
    ≤ 0 in a frequency or an uncertainty, the same jump twice, an empty file."""
    t = read_table(path, JUMP_COLUMNS, example="sweep,direction,f_hz")
    src, h = t.source, t.header
    for col in ("sweep", "direction", "f_hz"):
        if col not in h:
            raise InputError(f"line {t.header_line}, column {col}", None,
                             "missing; a jump file has columns sweep, direction (up/down, the "
                             "jump's direction in amplitude) and f_hz", src)
    out, seen = [], {}
    for lineno, cells in t.rows:
        d = dict(zip(h, cells))
        if not d["sweep"]:
            raise InputError(f"line {lineno}, column sweep", "", "missing sweep label", src)
        j = MeasuredJump(sweep=d["sweep"], direction=_updown(d["direction"], lineno, "direction", src),
                         f_hz=cell_frequency(d["f_hz"], lineno, "f_hz", src),
                         line=lineno)
        if d.get("sd_hz", ""):  # the optional columns may be left empty in a row
            j.sd_hz = cell_number(d["sd_hz"], lineno, "sd_hz", src, "Hz", positive=True)
        if d.get("sweep_direction", ""):
            j.sweep_direction = _updown(d["sweep_direction"], lineno, "sweep_direction", src)
        key = (j.sweep, j.direction, j.f_hz)
        if key in seen:
            raise InputError(f"line {lineno}, column f_hz", j.f_hz,
                             f"repeats the jump of line {seen[key]}", src)
        seen[key] = lineno
        out.append(j)
    return JumpData(jumps=out, source=src, comments=t.comments)


def write_jumps(path: str | Path, jumps: Sequence[MeasuredJump], prov: dict) -> None:
    """Write jumps in the same format, atomically, the provenance as '#' lines."""
    from ..io import write_csv

    if not jumps:
        raise InputError("jumps", [], "nothing to write: no jump")
    header = ["sweep", "direction", "f_hz", "sd_hz", "sweep_direction"]
    rows = []
    for j in jumps:
        check_label(j.sweep)
        rows.append([j.sweep, j.direction, float(j.f_hz),
                     "" if j.sd_hz is None else float(j.sd_hz), j.sweep_direction or ""])
    if all(j.sd_hz is None for j in jumps):
        header.remove("sd_hz")
        rows = [[r[0], r[1], r[2], r[4]] for r in rows]
    if all(j.sweep_direction is None for j in jumps):
        header.remove("sweep_direction")
        rows = [r[:-1] for r in rows]
    write_csv(path, header, rows, prov)


# ----------------------------------------------------------------------------------------
# The model's jumps
# ----------------------------------------------------------------------------------------

MAX_STEP = 5.0  # Hz, the largest --step: a stepped sine's step is a fraction of a hertz

CANDIDATES = {  # name -> (amplitude direction, sweep direction, words)
    "isola_up": ("up", "up", "the detached curve's lower branch ends going up"),
    "isola_down": ("up", "down", "the detached curve's lower branch ends going down"),
    "main_up": ("down", "up", "the main curve's upper branch loses stability going up"),
    "main_fold_down": ("up", "down", "the main curve's lower branch ends at its fold going down"),
}


def _main_low_fold(p, scale, window_hz) -> float | None:
    """Ω of the lower fold of the main curve's bent resonance: the first window of three
    solutions that is not the inner detached curve's starting inside the window, going up
    (its fold, exact: :func:`design.physics.isola.three_solution_windows`)."""
    from ..physics.isola import three_solution_windows

    lo, hi = window_hz[0] / scale.f_s_hz, window_hz[1] / scale.f_s_hz
    return next((float(a) for a, _, kind in three_solution_windows(p)
                 if kind != "inner" and lo < a <= hi), None)


def model_jumps(labels: Labels, rig: Rig, values: dict, window_hz) -> dict[str, dict]:
    """The rig's candidate jumps (module docstring): name -> {f_hz, kind}."""
    p, sc = params_of(rig, values)
    labels.window_hz = window_hz
    ic, unstable = labels.boundaries(p, sc, values)
    out = {}
    if ic is not None and ic.stable is not None:
        for side, name in (("up", "isola_up"), ("down", "isola_down")):
            j = ic.jumps[side]
            out[name] = {"f_hz": j.Omega * sc.f_s_hz, "kind": j.kind}
    if ic is not None and ic.main_jump is not None:
        out["main_up"] = {"f_hz": ic.main_jump.Omega * sc.f_s_hz, "kind": ic.main_jump.kind}
    elif unstable is not None:
        out["main_up"] = {"f_hz": unstable[0] * sc.f_s_hz, "kind": "neimark_sacker"}
    fold = _main_low_fold(p, sc, window_hz)
    if fold is not None:
        out["main_fold_down"] = {"f_hz": fold * sc.f_s_hz, "kind": "fold"}
    return out


def match_jumps(jumps: Sequence[MeasuredJump], cands: dict[str, dict]) -> list[str | None]:
    """The candidate of each measured jump: same direction (and sweep direction when
    given), nearest in frequency; None when none of its direction exists."""
    out = []
    for j in jumps:
        ok = [(n, c) for n, c in cands.items() if CANDIDATES[n][0] == j.direction
              and (j.sweep_direction is None or CANDIDATES[n][1] == j.sweep_direction)]
        out.append(min(ok, key=lambda t: abs(t[1]["f_hz"] - j.f_hz))[0] if ok else None)
    return out


# ----------------------------------------------------------------------------------------
# The fit
# ----------------------------------------------------------------------------------------

class _JumpObjective:
    """Residuals (f_model + step offset - f_measured)/sd in x = ln(value/nominal)."""

    MISSING = 30.0  # residual of a jump whose candidate does not exist at x (in sd)

    def __init__(self, rig, names, jumps, labels, sd, step_hz, window_hz):
        self.rig, self.names, self.jumps, self.labels = rig, names, jumps, labels
        nominal = model_inputs(rig)
        self.base = nominal
        self.v0 = np.array([nominal[n] for n in names])
        self.sd = np.array([j.sd_hz or sd for j in jumps])
        self.f = np.array([j.f_hz for j in jumps])
        self.step = step_hz
        self.window = window_hz
        self.match: list[str | None] = [None] * len(jumps)
        self.nfev = 0
        self._cache: dict = {}
        self.w = np.ones(len(jumps))

    def theta(self, x) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.names, self.v0 * np.exp(np.asarray(x, float)))}

    def candidates(self, x) -> dict:
        key = tuple(np.round(np.asarray(x, float), 15))
        if key not in self._cache:
            self.nfev += 1
            if len(self._cache) > 64:
                self._cache.clear()
            try:
                self._cache[key] = model_jumps(self.labels, self.rig, {**self.base, **self.theta(x)},
                                               self.window)
            except InputError:
                self._cache[key] = {}
        return self._cache[key]

    def predicted(self, x) -> np.ndarray:
        c = self.candidates(x)
        out = np.full(len(self.jumps), np.nan)
        for i, (j, m) in enumerate(zip(self.jumps, self.match)):
            if m is not None and m in c:
                off = 0.5 * self.step * (1 if CANDIDATES[m][1] == "up" else -1)
                out[i] = c[m]["f_hz"] + off
        return out

    def residuals(self, x) -> np.ndarray:
        r = (self.predicted(x) - self.f) / self.sd
        return np.where(np.isfinite(r), r, self.MISSING)

    def used(self, x) -> np.ndarray:
        return np.ones(len(self.jumps), bool)


@dataclass
class JumpFit:
    rig: Rig
    fitted: Rig
    params: dict[str, dict]
    correlation: np.ndarray
    chi2: float
    dof: int
    p_value: float | None
    jumps: list[dict]  # measured, matched, fitted
    solutions: list[dict]
    labels: dict
    seconds: float
    notes: list[str] = field(default_factory=list)

    def to_json(self) -> dict:
        return {"params": self.params, "correlation": {"names": list(self.params),
                                                       "matrix": self.correlation},
                "chi2": self.chi2, "dof": self.dof, "p_value": self.p_value,
                "jumps_measured": [j["measured"] for j in self.jumps],
                "jumps_fitted": [{k: v for k, v in j.items() if k != "measured"} for j in self.jumps],
                "fitted_rig": self.fitted.to_dict(), "solutions": self.solutions,
                "labels": self.labels, "seconds": self.seconds, "notes": self.notes}


def fit_jumps(rig: Rig, data: JumpData, params: Sequence[str] | str | None = None,
              *, box: dict | None = None, labels: str | Labels = "mhb:exact",
              sd: float = DEFAULT_SD, step_hz: float = DEFAULT_STEP, screen: int = 32,
              starts: int = 3, seed: int = 0, profile: bool = True) -> JumpFit:
    """The values of ``params`` that put the rig's jumps where ``data`` has them."""
    t0 = time.perf_counter()
    for name, v in (("--jump-sd", sd), ("--step", step_hz)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise InputError(name, v, "must be a finite number >= 0 (Hz)")
    if not sd > 0:
        raise InputError("--jump-sd", sd, "must be positive (Hz)")
    if step_hz > MAX_STEP:
        raise InputError("--step", step_hz, f"must be at most {MAX_STEP:g} Hz (a stepped sine's "
                         "frequency step)")
    names = resolve_params(rig, params)
    bx = parse_box(rig, names, box)
    lab = make_labels(labels, rig)
    f = [j.f_hz for j in data.jumps]
    check_drive_frequencies(rig, f, [j.line for j in data.jumps], data.source)
    window = (max(min(f) - 3.0, 0.1), max(f) + 3.0)
    obj = _JumpObjective(rig, names, data.jumps, lab, sd, step_hz, window)
    nominal = model_inputs(rig)
    lb = np.array([math.log(bx[n][0] / nominal[n]) for n in names])
    ub = np.array([math.log(bx[n][1] / nominal[n]) for n in names])
    x0 = np.clip(np.zeros(len(names)), lb, ub)
    obj.match = match_jumps(data.jumps, obj.candidates(x0))
    notes: list[str] = []
    # the jumps are the labels, computed at parameters rounded to 6 digits: a step of 1e-3
    # in ln(value) keeps the finite differences clear of the rounding
    sol = Solver(obj, lb, ub, 1.0, "linear", diff_step=1e-3)
    for _ in range(3):
        screened = sol.screen(screen, seed)
        local = [sol.local(y) for y in distinct_starts(screened, starts, lb, ub)]
        sols = merge_solutions([(y, c) for y, c, _ in local], lb, ub)
        x = sols[0][0]
        jac = next(j for y, _, j in local if y is x)
        again = match_jumps(data.jumps, obj.candidates(x))
        if again == obj.match:
            break
        notes.append("the match of measured to model jumps changed at the fit; refitted")
        obj.match = again
    unmatched = [j for j, m in zip(data.jumps, obj.match) if m is None]
    for j in unmatched:
        notes.append(f"jump {j.sweep} {j.direction} at {j.f_hz:g} Hz: the rig has no jump of "
                     "that direction; it is left out")
    return _assemble(rig, data, obj, sol, x, jac, sols, bx, nominal, names, lab, profile, notes,
                     time.perf_counter() - t0)


def _assemble(rig, data, obj, sol, x, jac, sols, bx, nominal, names, lab, profile, notes,
              seconds) -> JumpFit:
    from scipy.stats import chi2 as chi2_dist

    def moved(y):  # the match of measured to model jumps where the fit now is
        again = match_jumps(data.jumps, obj.candidates(y))
        if again == obj.match:
            return y
        notes.append("the match of measured to model jumps changed at a restarted fit; refitted")
        obj.match = again
        return sol.local(y)[0]

    iv = intervals(sol, x, jac, profile, s2=1.0, moved=moved)
    if iv["restarts"]:
        notes.append(f"the profile intervals found a lower χ² than the local fit's and started "
                     f"again from it ({iv['restarts']} time(s))")
        # the stuck fit (solutions[0]) is not a local minimum of its own
        sols = merge_solutions([(iv["x"], sol.cost(iv["x"]))] + list(sols[1:]), sol.lb, sol.ub)
    notes.extend(at_estimate_notes(iv, names))
    x = iv["x"]
    r = obj.residuals(x)
    used = np.array([m is not None for m in obj.match])
    chi2 = float(np.sum(r[used] ** 2))
    dof = int(used.sum()) - len(names)
    pval = float(chi2_dist.sf(chi2, dof)) if dof > 0 else None
    theta = obj.theta(x)
    params = {}
    for i, n in enumerate(names):
        v0 = nominal[n]
        prof = iv["profile"][i]
        ci = None if prof is None else [value_of(v0, e) for e in prof]
        jl, jh = iv["jac_ci"][i]
        closed = ci is not None and None not in ci
        determined = bool(closed and half_width(rig, n, theta[n], *ci) <= 0.25)
        params[n] = {"value": theta[n], "ci": ci, "ci_method": "profile likelihood",
                     "ci_jacobian": [value_of(v0, jl), value_of(v0, jh)], "nominal": v0,
                     "unit": unit(n)[0], "box": list(bx[n]), "determined": determined}
        if not determined:
            _, disp, sc = unit(n)
            lo, hi, _ = interval_ends(ci, theta[n] * sc, scale=sc)
            notes.append(f"{n} is not determined by these jumps: 95 % interval {lo} .. {hi} {disp}")
    if dof < 0:
        notes.append(f"{len(names)} parameters from {int(used.sum())} jumps: underdetermined")
    elif dof == 0:
        notes.append("as many parameters as jumps: the fit interpolates (no test of the model)")
    elif pval is not None and pval < 0.01:
        notes.append(f"χ² = {chi2:.3g} on {dof} degrees of freedom (p = {pval:.2g}): these "
                     f"parameters cannot put every jump where it was measured")
    cands = obj.candidates(x)
    pred = obj.predicted(x)
    rows = []
    for j, m, fp, rr in zip(data.jumps, obj.match, pred, r):
        rows.append({"measured": j.to_json(), "candidate": m,
                     "what": None if m is None else CANDIDATES[m][2],
                     "kind": None if m is None or m not in cands else cands[m]["kind"],
                     "f_model_hz": None if m is None or m not in cands else cands[m]["f_hz"],
                     "f_predicted_hz": None if not np.isfinite(fp) else float(fp),
                     "residual_sd": float(rr) if m is not None else None})
    return JumpFit(rig=rig, fitted=rig_with(rig, theta), params=params,
                   correlation=iv["corr"], chi2=chi2, dof=dof, p_value=pval, jumps=rows,
                   solutions=[{"values": obj.theta(y), "chi2": 2 * float(c)} for y, c in sols],
                   labels=lab.describe(), seconds=seconds, notes=notes)


__all__ = ["MeasuredJump", "JumpData", "read_jumps", "write_jumps", "model_jumps", "match_jumps",
           "fit_jumps", "JumpFit", "CANDIDATES"]
