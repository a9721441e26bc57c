"""Measured sweeps back into the design: compare them with a rig, fit its as-built parameters.

* :func:`compare` puts the measured points over the rig's predicted FRC: each point is
  assigned to the stable solution nearest in amplitude (the main curve or the inner detached
  curve's lower branch) or to none when the nearest is further than the tolerance, the
  jumps in the data (:func:`design.simulation.stepped.detect_jumps`) are listed beside the
  predicted ones (the stepped-sine model of :mod:`design.study.stepmodel`), and the verdict
  says whether the inner detached curve was observed and over which frequencies.
* :func:`fit_sweeps` identifies model inputs (default the stretch Δ and the attachment
  damping c₁) from the sweeps: least squares on the log acceleration with a robust loss
  (scipy.optimize.least_squares, soft_l1) against the stepped-sine prediction, in which each
  sweep follows the branch its first points sit on and jumps where that branch ends, so the
  points on both sides of every jump are used. Started from the best points of a screen of
  the parameter box (a wrong basin is not reported: the best local solution wins and the
  others are listed). 95 % intervals by profile likelihood, with the Jacobian's beside them.

Method details of the fit
-------------------------
Parameters are fitted as x = ln(value/nominal), bounded by the box. The residual of a
point is w (ln a_model - ln a_measured), w = 1 for a settled step and 0.3 for one marked
``settled = false``; the loss is soft_l1 with scale σ, the noise of the data estimated from
the scatter of second differences of ln a along each sweep (robust: median absolute
deviation; a floor of 0.1 % keeps noise-free data well posed). The model's stability
labels come from the monodromy of the multi-harmonic orbit at every evaluation
(:class:`~design.study.stepmodel.MonodromyLabels`), its amplitudes are the first harmonic's
times the converged multi-harmonic balance's ratio at an anchor
(:class:`~design.study.stepmodel.Corrections`): the nominal point for the screen, then the
solution, refreshed and refitted until the parameters move by less than 5 % of their
standard errors.

Intervals: the profile likelihood of each parameter (the others refitted) crossing
Δχ² = t²(0.975, N - p), χ² = 2·cost/s², s² the robust residual variance (the IRLS-weighted
residuals at the solution, N - p degrees of freedom). A profile that does not cross inside
the box gives an open interval: the parameter is reported as not determined by the data.
The Jacobian interval ±t·sqrt(diag(s² (JᵀUJ)⁻¹)) (U the robust weights) and the correlation
come from the same s².
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..errors import InputError
from ..io import interval_ends
from ..numerics import robust_sd
from ..rig import Rig
from ..simulation.stepped import JUMP_RATIO, detect_jumps
from .inputs import half_width, model_inputs, rig_with, unit
from .measured import MeasuredData, simulated_law
from .lsq import (LOSSES, Solver, at_estimate_notes, distinct_starts, intervals, merge_solutions,
                  parse_box, resolve_params, robust_variance, value_of)
from .stepmodel import (BRANCH_OF, DETACHED_LOWER, MAIN, MAIN_HIGH, MAIN_LOW, Corrections, Labels,
                        MonodromyLabels, StepModel, make_labels)

NOISE_FLOOR = 1e-3  # smallest noise scale of ln a used by the robust loss
TOL_FLOOR = 0.05  # compare: smallest tolerance on a point's relative error (HB truncation ≤ 2.5 %)
MIN_ISOLA_STEPS = 3  # compare: consecutive points on the lower branch that make an observation
MAIN_SEPARATION = 1.25  # ... with the main curve at least this factor above
# ... each within this factor of the predicted lower branch and nearer to it than to any
# other stable solution, inside the tolerance or not: an observation is a fact of the data,
# the tolerance says whether the rig file predicts it (the benchmark's as-built rig, Δ 0.32
# mm, sits 13-32 % above the file's lower branch, Δ 0.30 mm; a file with 0.20 mm, 3 times)
OBSERVE_FACTOR = 2.0
SCREEN_POINTS = 16  # screen of the box (plus the nominal point), per parameter count 2
STARTS = 3  # local fits started from the best screened points
UNDETERMINED = 0.25  # an interval wider than ±25 % (or open): "not determined" by the data


# ----------------------------------------------------------------------------------------
# Noise and tolerance from the data
# ----------------------------------------------------------------------------------------

def noise_scale(data: MeasuredData) -> float:
    """Relative noise σ of the amplitudes, from the second differences of ln a along each
    sweep (white noise σ gives differences of standard deviation σ√6; the median absolute
    deviation ignores jumps and steep flanks). NaN with fewer than 5 differences."""
    d2 = []
    for s in data.sweeps:
        la = np.log(s.acc[s.settled]) if s.settled.sum() >= 3 else np.log(s.acc)
        if la.size >= 3:
            d2.append(la[2:] - 2 * la[1:-1] + la[:-2])
    if not d2:
        return math.nan
    d = np.concatenate(d2)
    if d.size < 5:
        return math.nan
    return robust_sd(d) / math.sqrt(6.0)


# ----------------------------------------------------------------------------------------
# The model's own sweeps (synthetic data without time integration)
# ----------------------------------------------------------------------------------------

def predicted_sweeps(rig: Rig, sweeps, *, law: str = "exact", harmonics: int = 7,
                     forces: Sequence | None = None, labels: Sequence[str] | None = None
                     ) -> MeasuredData:
    """The stepped sines of ``rig`` as this module's model predicts them, in the measured-
    sweep format: ``sweeps`` = (from_hz, to_hz, step_hz, start) with start "low" (on the
    lowest stable solution at the first frequency: the inner detached curve's lower branch
    inside its band) or "high" (the highest); monodromy labels and multi-harmonic amplitudes
    with ``law``. ``forces``: per sweep, None (the rig's F) or one force amplitude per step
    (force_n; the prediction per point uses its own). For tests of the fit's handling of
    data (the accuracy tests use time integration, an independent model)."""
    from ..simulation.stepped import step_frequencies
    from .measured import Sweep

    out = []
    for k, spec in enumerate(sweeps):
        f0, f1, step, start = spec
        if start not in ("low", "high"):
            raise InputError(f"sweeps[{k}].start", start, 'must be "low" or "high"')
        f = step_frequencies(f0, f1, step)
        F = None if forces is None or forces[k] is None else np.asarray(forces[k], float)
        acc = np.full(f.size, 1e-6 if start == "low" else 1e6)
        out.append(Sweep(labels[k] if labels else f"s{k + 1}", f, acc,
                         force_n=F if F is not None else (None if forces is None else
                                                          np.full(f.size, rig.shaker.force))))
    data = MeasuredData(out)
    corr = Corrections(law, harmonics) if harmonics > 1 else None
    # early=False: the amplitudes are placeholders, so each branch ends where the model says
    model = StepModel(rig, data, labels=f"mhb:{law}", corrections=corr, early=False)
    if corr is not None:
        corr.anchor(rig, model, {})
    pred = model.predict({})
    res = []
    for s_idx, sw in enumerate(out):
        a = pred.acc[model.points.of(s_idx)]
        ok = np.isfinite(a)
        res.append(Sweep(sw.label, sw.f_hz[ok], a[ok],
                         force_n=None if sw.force_n is None else sw.force_n[ok]))
    return MeasuredData(res, notes={"model": "predicted_sweeps", "law": law,
                                    "harmonics": harmonics})


# ----------------------------------------------------------------------------------------
# Compare
# ----------------------------------------------------------------------------------------

@dataclass
class Comparison:
    rig: Rig
    points: list[dict]
    jumps_measured: list[dict]
    jumps_predicted: list[dict]
    isola_observed: bool
    isola_observed_hz: list[float] | None
    isola_runs: list[dict]
    tolerance: float
    noise: float
    inner: Any  # InnerCurve of the rig (None: no isola predicted)
    frc: Any = field(default=None, repr=False)
    prediction: Any = field(default=None, repr=False)

    def to_json(self) -> dict:
        ic = self.inner
        return {"points": self.points, "jumps_measured": self.jumps_measured,
                "jumps_predicted": self.jumps_predicted, "isola_observed": self.isola_observed,
                "isola_observed_hz": self.isola_observed_hz, "isola_runs": self.isola_runs,
                "tolerance": self.tolerance, "noise": self.noise,
                "predicted_inner_curve": None if ic is None else ic.to_json()}


def compare(rig: Rig, data: MeasuredData, *, tol: float | None = None,
            labels: str | Labels = "mhb", law: str = "exact", harmonics: int = 7,
            jump_ratio: float = JUMP_RATIO, unsettled_weight: float = 0.3) -> Comparison:
    """The measured points against the rig's prediction (module docstring).

    ``tol``: the largest |relative error| at which a point counts as on a branch (default
    max(5 %, 4σ), σ the data's noise, :func:`noise_scale`). ``labels``: the stability labels
    (default the monodromy of the multi-harmonic orbit with ``law``); ``harmonics``: the
    multi-harmonic amplitudes' H (1: the first harmonic only).
    """
    sigma = noise_scale(data)
    if tol is None:
        tol = max(TOL_FLOOR, 4 * sigma) if math.isfinite(sigma) else TOL_FLOOR
    elif not (isinstance(tol, (int, float)) and math.isfinite(tol) and 0 < tol < 1):
        raise InputError("--tol", tol, "must be a relative error between 0 and 1")
    if isinstance(labels, str) and labels == "mhb":
        labels = f"mhb:{law}"
    corrections = Corrections(law, harmonics) if harmonics and harmonics > 1 else None
    model = StepModel(rig, data, labels=labels, corrections=corrections,
                      unsettled_weight=unsettled_weight)
    if corrections is not None:
        corrections.anchor(rig, model, {})
    pred = model.predict({})
    rows = assign_points(model.points, pred, tol)
    runs = isola_runs(rows, model.points)
    ic = pred.groups[0].inner if pred.groups else None
    return Comparison(rig=rig, points=rows, jumps_measured=measured_jumps(data, rows, jump_ratio),
                      jumps_predicted=pred.jumps, isola_observed=bool(runs),
                      isola_observed_hz=observed_hz(runs), isola_runs=runs, tolerance=float(tol),
                      noise=float(sigma) if math.isfinite(sigma) else None, inner=ic,
                      frc=None if ic is None else ic.frc, prediction=pred)


def observed_hz(runs: list[dict]) -> list[float] | None:
    return [min(r["from_hz"] for r in runs), max(r["to_hz"] for r in runs)] if runs else None


def assign_points(pts, pred, tol: float) -> list[dict]:
    """Each point on the stable solution nearest in ln a ("main" or "detached": the inner
    curve's lower branch), or "none" when that one is more than ``tol`` (relative) away;
    with the stepped-sine prediction beside it. A point on no stable solution but on the
    orbit its sweep was following, just past that orbit's loss of stability, is put on it
    (``past_stability_loss``; :data:`SLOW_DEPARTURE_HZ`)."""
    rows = []
    last: dict[int, tuple[str, float]] = {}  # sweep -> (slot, f_hz) of its last point on one
    for k in range(pts.n):
        cands = [(pred.slots[k][j], float(pred.A[k, j])) for j in range(3)
                 if pred.slots[k][j] is not None and pred.stable[k, j]
                 and np.isfinite(pred.A[k, j]) and pred.A[k, j] > 0]
        slot, near = None, "none"
        if cands:
            slot, a = min(cands, key=lambda t: abs(math.log(t[1] / pts.acc[k])))
            rel = pts.acc[k] / a - 1.0
            if abs(math.log(pts.acc[k] / a)) <= math.log(OBSERVE_FACTOR):
                near = BRANCH_OF[slot]
            if abs(rel) > tol:
                slot = None
        else:
            a, rel = None, None
        sw = int(pts.sweep[k])
        past = None if slot is not None else _past_stability_loss(pts, pred, k, tol, last.get(sw))
        if past is not None:  # still on the orbit just past its loss of stability
            slot, a = past
            rel = pts.acc[k] / a - 1.0
            near = BRANCH_OF[slot]
        elif slot is not None:
            last[sw] = (slot, float(pts.f_hz[k]))
        branch = "none" if slot is None else BRANCH_OF[slot]
        main_acc = max([x for bb, x in pred.solutions(k) if bb == "main"], default=None)
        ok = np.isfinite(pred.acc[k]) and pred.slot[k] != "quasi_periodic"
        rows.append({"sweep": pts.labels[pts.sweep[k]], "f_hz": float(pts.f_hz[k]),
                     "acc": float(pts.acc[k]), "branch": branch, "nearest_branch": near,
                     "rel_error": None if rel is None else float(rel),
                     "nearest_acc": None if a is None else float(a),
                     "predicted_branch": pred.branch[k] if ok else "none",
                     "predicted_acc": float(pred.acc[k]) if ok else None,
                     "main_acc": main_acc, "settled": bool(pts.settled[k]),
                     "past_stability_loss": past is not None,
                     "line": int(pts.line[k]) if pts.line[k] >= 0 else None})
    return rows


# A step just past a loss of stability (a Neimark-Sacker point, where the orbit goes on,
# unstable) may still sit on the orbit: near the point it repels so slowly that one step's
# dwell does not show it, and the step may even be marked settled. The lumped Eq. (1) of the
# Table 3 rig settles on the main curve at 35.75 Hz, 0.01 Hz past the exact law's point;
# Drake stays 0.4 Hz past Floquet's (docs/verification.md §2). ``compare`` puts such a point
# on the orbit it sits on (flagged ``past_stability_loss``) up to this far past the sweep's
# last point on that orbit's stable part, and does not count it in an observation of the
# isola.
SLOW_DEPARTURE_HZ = 0.5
# the roots that continue a slot's orbit (a main-curve pair is born or dies between steps)
_CONTINUES = {MAIN_HIGH: (MAIN_HIGH, MAIN), MAIN: (MAIN, MAIN_HIGH, MAIN_LOW),
              MAIN_LOW: (MAIN_LOW, MAIN), DETACHED_LOWER: (DETACHED_LOWER,)}


def _past_stability_loss(pts, pred, k: int, tol: float, last):
    """(slot, acceleration) of the unstable orbit continuing the one the sweep was on
    (``last``: (slot, f_hz) of its last point on a stable solution) that point ``k`` sits
    on within ``tol``, when ``k`` is at most SLOW_DEPARTURE_HZ past that point; else None."""
    if last is None or abs(float(pts.f_hz[k]) - last[1]) > SLOW_DEPARTURE_HZ:
        return None
    best = None
    for j in range(3):
        name, a = pred.slots[k][j], float(pred.A[k, j])
        if (name not in _CONTINUES.get(last[0], ()) or pred.stable[k, j]
                or not np.isfinite(a) or a <= 0):
            continue
        err = abs(pts.acc[k] / a - 1.0)
        if err <= tol and (best is None or err < best[0]):
            best = (err, (name, a))
    return None if best is None else best[1]


def isola_runs(rows: list[dict], pts) -> list[dict]:
    """Runs of ≥ MIN_ISOLA_STEPS consecutive settled points of one sweep nearest to the
    detached curve's lower branch (its stable part, within OBSERVE_FACTOR; a point still
    near the orbit past its loss of stability does not extend a run) with the main curve ≥
    MAIN_SEPARATION above: an observation. Each run says how far its points are from the
    prediction (``max_rel_error``) and whether all are within the tolerance
    (``on_prediction``: they are on the branch, ``branch`` = "detached")."""
    out = []
    for s, lab in enumerate(pts.labels):
        idx = pts.of(s)
        run: list[int] = []
        for k in list(idx) + [None]:
            ok = (k is not None and rows[k]["nearest_branch"] == "detached" and rows[k]["settled"]
                  and not rows[k]["past_stability_loss"]) and (
                rows[k]["main_acc"] is None or rows[k]["main_acc"] >= MAIN_SEPARATION * rows[k]["acc"])
            if ok:
                run.append(k)
                continue
            if len(run) >= MIN_ISOLA_STEPS:
                f = [rows[j]["f_hz"] for j in run]
                out.append({"sweep": lab, "from_hz": min(f), "to_hz": max(f), "points": len(run),
                            "max_rel_error": max(abs(rows[j]["rel_error"]) for j in run),
                            "on_prediction": all(rows[j]["branch"] == "detached" for j in run)})
            run = []
    return out


def measured_jumps(data: MeasuredData, rows: list[dict] | None = None,
                   jump_ratio: float = JUMP_RATIO) -> list[dict]:
    """The jumps of each measured sweep (detect_jumps), with the branches either side when
    the points were assigned (``rows`` of :func:`compare`)."""
    out, k0 = [], 0
    for s in data.sweeps:
        for j in detect_jumps(s.f_hz, s.acc, jump_ratio):
            d = {"sweep": s.label, "f_before_hz": j.f_before_hz, "f_hz": j.f_hz,
                 "f_end_hz": j.f_end_hz, "acc_before": j.from_acc, "acc_after": j.to_acc,
                 "direction": j.direction, "sweep_direction": s.direction}
            if rows is not None:
                kb = k0 + int(np.flatnonzero(s.f_hz == j.f_before_hz)[0])
                ka = k0 + int(np.flatnonzero(s.f_hz == j.f_end_hz)[0])
                d["from_branch"], d["to_branch"] = rows[kb]["branch"], rows[ka]["branch"]
            out.append(d)
        k0 += s.n
    return out


# ----------------------------------------------------------------------------------------
# Fit
# ----------------------------------------------------------------------------------------

@dataclass
class FitParam:
    name: str  # canonical input name
    value: float  # SI
    nominal: float
    ci: tuple[float, float] | None  # 95 %, profile likelihood (None end: open at the box)
    ci_jacobian: tuple[float, float]
    box: tuple[float, float]
    determined: bool
    unit: str

    def to_json(self) -> dict:
        return {"value": self.value, "ci": None if self.ci is None else list(self.ci),
                "ci_method": "profile likelihood",
                "ci_jacobian": list(self.ci_jacobian), "nominal": self.nominal,
                "unit": self.unit, "box": list(self.box), "determined": self.determined}


@dataclass
class SweepFit:
    rig: Rig  # the input rig
    fitted: Rig  # the rig with the fitted values
    params: dict[str, FitParam]
    correlation: np.ndarray
    residual_rms: float  # of ln a over the points used (robust-weighted)
    points_used: int
    points_total: int
    noise: float
    cost: float
    solutions: list[dict]  # every local solution (x, cost), best first
    jumps_measured: list[dict]
    jumps_fitted: list[dict]
    isola_observed: bool
    isola_observed_hz: list[float] | None
    prediction_nominal: Any = field(repr=False, default=None)
    prediction_fitted: Any = field(repr=False, default=None)
    model: Any = field(repr=False, default=None)
    labels: dict = field(default_factory=dict)
    corrections: dict | None = None
    reference_c: float | None = None
    evaluations: int = 0
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)
    residuals: np.ndarray | None = field(repr=False, default=None)
    outliers: list[int] = field(default_factory=list)  # point indices dropped by the fit
    diagnosis: Any = None  # design.study.diagnose.Diagnosis, when asked for

    def to_json(self) -> dict:
        names = list(self.params)
        return {"params": {n: p.to_json() for n, p in self.params.items()},
                "correlation": {"names": names, "matrix": self.correlation},
                "residual_rms": self.residual_rms, "points_used": self.points_used,
                "points_total": self.points_total, "noise": self.noise,
                "jumps_measured": self.jumps_measured, "jumps_fitted": self.jumps_fitted,
                "isola_observed": self.isola_observed,
                "isola_observed_hz": self.isola_observed_hz,
                "fitted_rig": self.fitted.to_dict(), "solutions": self.solutions,
                "labels": self.labels, "corrections": self.corrections,
                "temperature_reference_c": self.reference_c, "evaluations": self.evaluations,
                "seconds": self.seconds, "notes": self.notes,
                "outliers": [self._point(k) for k in self.outliers],
                "diagnosis": None if self.diagnosis is None else self.diagnosis.to_json()}

    def _point(self, k: int) -> dict:
        pts = self.model.points
        return {"sweep": pts.labels[pts.sweep[k]], "f_hz": float(pts.f_hz[k]),
                "acc": float(pts.acc[k]), "line": int(pts.line[k]) if pts.line[k] >= 0 else None}


class _Objective:
    """Residuals of the points in x = ln(value/nominal) (module docstring)."""

    def __init__(self, model: StepModel, names: list[str], nominal: dict[str, float]):
        self.model, self.names = model, names
        self.v0 = np.array([nominal[n] for n in names])
        pts = model.points
        self.w = pts.weight
        self.keep = np.ones(pts.n, bool)  # False: dropped as an outlier
        self.la = np.log(pts.acc)
        self.nfev = 0
        self._cache: dict = {}

    def theta(self, x) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.names, self.v0 * np.exp(np.asarray(x, float)))}

    def predict(self, x):
        key = tuple(np.round(np.asarray(x, float), 15))
        if key not in self._cache:
            self.nfev += 1
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = self.model.predict(self.theta(x))
        return self._cache[key]

    def residuals(self, x) -> np.ndarray:
        pr = self.predict(x)
        with np.errstate(invalid="ignore", divide="ignore"):
            r = self.w * (np.log(pr.acc) - self.la)
        return np.where(np.isfinite(r) & self.keep, r, 0.0)

    def used(self, x) -> np.ndarray:
        return np.isfinite(self.predict(x).acc) & (self.w > 0) & self.keep


def fit_sweeps(rig: Rig, data: MeasuredData, params: Sequence[str] | str | None = None, *,
               box: dict | None = None, labels: str | Labels = "mhb",
               harmonics: int | None = 7, law: str = "exact", loss: str = "soft_l1",
               starts: int = STARTS, screen: int = SCREEN_POINTS, seed: int = 0,
               reference_c: float | None = None, materials=None, profile: bool = True,
               unsettled_weight: float = 0.3, max_rounds: int = 4,
               jump_ratio: float = JUMP_RATIO) -> SweepFit:
    """The as-built values of ``params`` from measured stepped sines (module docstring);
    ``params`` None: :func:`design.study.inputs.default_params` (the pre-tension and c₁).

    ``harmonics``: the multi-harmonic correction's H (None or 1: first harmonic only), with
    the force ``law`` ("exact": the lines' Eq. (3), as built; "cubic": Eq. (4a), e.g. for
    data simulated with the cubic Eq. (1)). ``labels``: the stability-label source
    (:func:`design.study.stepmodel.make_labels`). ``box``: {name: (lo, hi)} in SI.
    """
    import time

    t0 = time.perf_counter()
    if loss not in LOSSES:
        raise InputError("--loss", loss, f"must be one of {', '.join(LOSSES)}")
    names = resolve_params(rig, params, data)
    bx = parse_box(rig, names, box)
    nominal = model_inputs(rig)
    corr = Corrections(law, harmonics) if harmonics and harmonics > 1 else None
    if isinstance(labels, str) and labels == "mhb":
        labels = f"mhb:{law}"
    lab = make_labels(labels, rig)
    if isinstance(lab, MonodromyLabels):
        lab.H = harmonics if harmonics and harmonics > 1 else lab.H
    model = StepModel(rig, data, labels=lab, corrections=corr, reference_c=reference_c,
                      materials=materials, unsettled_weight=unsettled_weight)
    obj = _Objective(model, names, nominal)
    sigma = noise_scale(data)
    f_scale = max(sigma, NOISE_FLOOR) if math.isfinite(sigma) else 0.02
    lb = np.array([math.log(bx[n][0] / nominal[n]) for n in names])
    ub = np.array([math.log(bx[n][1] / nominal[n]) for n in names])
    sol = Solver(obj, lb, ub, f_scale, loss)
    clock = {"start": time.perf_counter()}
    if corr is not None:  # the corrections of the nominal rig for the screen
        _anchor(model, obj, corr, rig, np.clip(np.zeros(len(names)), lb, ub))
    clock["nominal anchor"] = time.perf_counter()
    x, jac, sols = _multistart(sol, screen * max(1, len(names) // 2), starts, seed)
    clock["screen and local fits"] = time.perf_counter()
    notes: list[str] = []
    made = simulated_law(data)
    if made is not None and made != law:
        notes.append(f"the data's provenance says a model with the lines' {made} law simulated "
                     f"them (sweep --model lumped is the cubic Eq. 1); fitted with the {law} "
                     f"law, which biases the damping c1 by 20-40 % with an interval that does "
                     f"not show it: fit with --law {made}")
    x, jac = _anchor_rounds(sol, model, corr, rig, x, jac, max_rounds if corr else 0, notes)
    clock["anchor rounds"] = time.perf_counter()
    x, jac = _reject_outliers(sol, x, jac, notes)
    clock["outliers"] = time.perf_counter()
    def moved(y):  # the corrections were anchored where the fit was before it moved
        return _anchor_rounds(sol, model, corr, rig, y, sol.jacobian(y), max_rounds, notes)[0]

    hook = moved if corr is not None else None
    x, jac, moves = sol.polish(x, sol.jacobian(x))
    if moves and hook is not None:
        x = hook(x)
        jac = sol.jacobian(x)
    clock["polish"] = time.perf_counter()
    iv = intervals(sol, x, jac, profile, moved=hook)
    if iv["restarts"]:
        notes.append(f"the profile intervals found a lower cost than the local fit's and "
                     f"started again from it ({iv['restarts']} time(s)): the cost has steps "
                     "(a predicted jump crossing a measured step) that the local fit does not "
                     "see")
    notes.extend(at_estimate_notes(iv, names))
    x = iv["x"]
    clock["intervals"] = time.perf_counter()
    cost = sol.cost(x)
    sols = merge_solutions([(x, cost)] + [(y, sol.cost(y)) for y, _ in sols[1:]], sol.lb, sol.ub)
    items = list(clock.items())
    notes.append("time: " + ", ".join(f"{k} {b - a:.2f} s" for (_, a), (k, b) in
                                      zip(items[:-1], items[1:]))
                 + f"; {obj.nfev} model evaluations")
    return _assemble_fit(rig, data, model, obj, sol, x, cost, iv, sols, bx, nominal, names,
                         sigma, corr, lab, notes, jump_ratio, time.perf_counter() - t0)


def _multistart(sol: Solver, screen: int, starts: int, seed: int):
    """Local fits from the best distinct points of a screen of the box; (x, jac, solutions)."""
    screened = sol.screen(max(screen, 2), seed)
    # the local fits of the multi-start to 1e-6 (the anchor rounds polish the best one)
    local = [sol.local(x0, tol=1e-6) for x0 in distinct_starts(screened, starts, sol.lb, sol.ub)]
    sols = merge_solutions([(y, c) for y, c, _ in local], sol.lb, sol.ub)
    x = sols[0][0]
    return x, next(j for y, _, j in local if y is x), sols


def _anchor_rounds(sol: Solver, model: StepModel, corr, rig, x, jac, rounds: int,
                   notes: list[str]):
    """Anchor the amplitude corrections at x, refit; until the fit moves by less than 5 % of
    its standard errors (or 1e-4 relative)."""
    obj = sol.obj
    for _ in range(rounds):
        _anchor(model, obj, corr, rig, x)
        x_new, _, jac = sol.local(x)
        se = intervals(sol, x_new, jac, False)["se"]
        moved = np.abs(x_new - x)
        x = x_new
        if np.all((moved <= 0.05 * se) | (moved < 1e-4)):
            return x, jac
    if rounds:
        notes.append(f"the anchored corrections had not settled after {rounds} rounds")
    return x, jac


def _anchor(model: StepModel, obj, corr, rig, x) -> None:
    """Anchor the amplitude corrections at x."""
    if corr is not None:
        corr.anchor(rig, model, obj.theta(x))
    obj._cache.clear()


OUTLIER_K = 5.0  # a residual beyond 5 robust standard deviations is an outlier: dropped


def _reject_outliers(sol: Solver, x, jac, notes: list[str], passes: int = 2):
    """Drop the points whose residual exceeds OUTLIER_K robust standard deviations and refit
    (twice at most). The robust loss bounds an outlier's pull but does not remove it; on a
    parameter the amplitudes hardly see (c₁ on the Table 3 rig) even that pull matters."""
    obj = sol.obj
    for _ in range(passes):
        r = obj.residuals(x)
        used = obj.used(x)
        s2, _ = robust_variance(r[used], x.size)
        bad = used & (np.abs(r) > OUTLIER_K * math.sqrt(s2))
        if not bad.any():
            break
        obj.keep &= ~bad
        obj._cache.clear()
        x, _, jac = sol.local(x)
    dropped = np.flatnonzero(~obj.keep)
    if dropped.size:
        pts = obj.model.points
        notes.append(f"{dropped.size} outlier(s) dropped (residual > {OUTLIER_K:g} robust "
                     "standard deviations): " + ", ".join(
                         f"{pts.labels[pts.sweep[k]]} {pts.f_hz[k]:g} Hz" for k in dropped[:12])
                     + (" ..." if dropped.size > 12 else ""))
    return x, jac


def _assemble_fit(rig, data, model, obj, sol, x, cost, iv, sols, bx, nominal, names, sigma,
                  corr, lab, notes, jump_ratio, seconds) -> SweepFit:
    theta = obj.theta(x)
    params = {}
    for i, n in enumerate(names):
        v0 = nominal[n]
        jl, jh = iv["jac_ci"][i]
        prof = iv["profile"][i]
        ci = None
        if prof is not None:
            ci = (None if prof[0] is None else value_of(v0, prof[0]),
                  None if prof[1] is None else value_of(v0, prof[1]))
        value = theta[n]
        ends = ci if ci is not None else (value_of(v0, jl), value_of(v0, jh))
        closed = ends[0] is not None and ends[1] is not None
        determined = closed and half_width(rig, n, value, *ends) <= UNDETERMINED
        params[n] = FitParam(n, value, v0, ci, (value_of(v0, jl), value_of(v0, jh)), bx[n],
                             bool(determined), unit(n)[0])
        if not determined:
            notes.append(_undetermined_note(n, params[n]))
    fitted = rig_with(rig, theta)
    pred = obj.predict(x)
    r = obj.residuals(x)
    used = obj.used(x)
    s = math.sqrt(iv["s2"])
    inl = used & (np.abs(r) <= 4 * max(s, 1e-12))
    rms = float(np.sqrt(np.mean(r[inl] ** 2))) if inl.any() else math.nan
    rows = assign_points(model.points, pred, max(TOL_FLOOR, 4 * s))
    runs = isola_runs(rows, model.points)
    pred0 = model.predict({})
    return SweepFit(
        rig=rig, fitted=fitted, params=params, correlation=iv["corr"], residual_rms=rms,
        points_used=int(used.sum()), points_total=model.points.n,
        noise=float(sigma) if math.isfinite(sigma) else None, cost=float(cost),
        solutions=[{"values": obj.theta(y), "cost": float(c)} for y, c in sols],
        jumps_measured=measured_jumps(data, rows, jump_ratio), jumps_fitted=pred.jumps,
        isola_observed=bool(runs), isola_observed_hz=observed_hz(runs),
        prediction_nominal=pred0, prediction_fitted=pred, model=model,
        labels=lab.describe(), corrections=None if corr is None else corr.describe(),
        reference_c=model.reference_c, evaluations=obj.nfev, seconds=seconds, notes=notes,
        residuals=r, outliers=[int(k) for k in np.flatnonzero(~obj.keep)])


RINGDOWN_HINT = ("a ring-down (tap test with the shaker head held still: isola-rig fit RIG.toml "
                 "--ringdown TAP.csv) measures c1 and k1 directly")


def _undetermined_note(name: str, p: FitParam) -> str:
    _, disp, scale = unit(name)
    ends = p.ci if p.ci is not None else p.ci_jacobian
    lo, hi, _ = interval_ends(ends, p.value * scale, scale=scale, open_text="open (box edge)")
    hint = f"; {RINGDOWN_HINT}" if name in ("attachment.damping", "attachment.stretch") else ""
    return (f"{name} is not determined by these sweeps: 95 % interval {lo} .. {hi} {disp}"
            f"{hint}")
