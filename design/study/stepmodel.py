"""The stepped-sine prediction of measured sweeps: the model that ``compare`` and ``fit`` use.

A measured sweep (:mod:`design.study.measured`) visits frequencies f_1, f_2, ... in order.
The prediction for a rig follows the bench: the sweep starts on the branch its first points
sit on, follows that branch while it exists and is stable, and where the branch ends (a
fold) or loses stability (a Neimark–Sacker point) jumps to the stable solution nearest in
amplitude, as :func:`design.physics.response.hb_stepped_sine` does on a plotted FRC. Here
it is vectorised for a fit (many evaluations of one set of frequencies):

* **amplitudes**: the first-harmonic balance (:mod:`design.physics.hb`) at each measured
  frequency, every root at once (the cubic in r = |W|² by the closed form), each point with
  its own force when the file has ``force_n`` (γ ∝ F², the displacement unit F/k_s ∝ F);
* **which root is which**: inside the inner detached curve's band (exact,
  :func:`design.physics.isola.isola_band`) the three roots are, in ascending order, the
  detached curve's lower branch, its upper branch and the main curve; outside it three
  roots are the main curve's lower, middle and upper branches (the bent resonance), one root
  the main curve. Where a main-curve pair dies between two points, the pair is the middle
  root and the one of the others nearer to it (a fold joins the two roots that meet);
* **quasi-periodic steps**: a settled step cannot sit on an unstable orbit, but a step
  marked not settled just past a loss of stability may still be near the orbit (the slow
  departure, or the quasi-periodic response on a torus around it, which on the Table 3 rig
  in Drake lasts 0.4 Hz beyond the Floquet Neimark–Sacker point of the main curve before
  the response drops: docs/verification.md §2); there the prediction is the unstable
  orbit's amplitude when the measured one is nearer to it than to the branch the jump
  lands on, and the jump is taken at the first step that is not;
* **early departures**: the mirror image. Near the end of a stable branch its basin of
  attraction shrinks (to nothing at a fold or a subcritical Neimark–Sacker point), and the
  transient of a coarse frequency step can leave it before the branch ends: on the Table 3
  rig built with Δ = 0.32 mm, c₁ = 0.012 N s/m the detached curve's lower branch is stable
  to 29.55 Hz, and a time integration stays on it from 29.4 to 29.5 Hz but leaves it from
  29.0 to 29.5 Hz (and from 29.3, 29.2 and 29.0 to 29.4-29.5 Hz; it stays from 28.5 to 29.0
  Hz). Every departure seen there came at a step that ended less than one step before the
  branch's end. So a step ending within one step (the step just taken) of the end of the
  branch it is on may have left it already: there the prediction is the branch the jump
  would land on when the measured amplitude is nearer to it (the jump is then marked
  ``early``), else the branch. Without this a fit explains an early jump by moving the
  boundary, which biased c₁ by -30 % with a 95 % interval that missed the truth on 0.5 Hz
  steps;
* **stability labels**: from the inner-curve object (:class:`~design.physics.response.InnerCurve`)
  of the sweep's parameters, which a :class:`Labels` source supplies: the detached
  curve's lower branch is stable on ``InnerCurve.stable``; the main curve's upper branch
  (and its single-valued part) loses stability at ``InnerCurve.main_jump`` until the next
  special point of that branch; its lower branch by the slow flow at the point; the middle
  and the detached upper branch are saddles. The source is pluggable
  (:func:`make_labels`): :class:`MonodromyLabels` (default: the monodromy of the multi-
  harmonic orbit at every evaluation, 20 ms) and :class:`InnerCurveLabels` (any method of
  :func:`~design.physics.response.inner_curve`: "slow_flow", cheap but off by up to 1.7 Hz
  at light damping; "floquet", the periodic orbits of Eq. (A.1, A.2) by shooting, 1.5 s;
  a converged multi-harmonic ``inner_curve(method="mhb")`` plugs in the same way);
* **harmonic truncation**: optionally each point's amplitude times the ratio of the converged
  multi-harmonic balance (:mod:`design.physics.mhb`, cubic law or the lines' exact law) to
  the first-harmonic one on the same branch at an anchor point (:class:`Corrections`),
  refreshed by the fit: the first harmonic alone is 1-2.5 % low on the Table 3 rig's main
  curve (docs/verification.md §3), which would bias a fit at 2 % noise.

:class:`StepModel` maps model inputs (canonical names of :mod:`design.study.inputs`) to a
:class:`Prediction` per point (acceleration, branch) with the jumps each sweep makes. A
``temperature_c`` column moves each sweep's rig by the environment model
(:func:`design.study.environment.effective_rig`): the inputs are those at the reference
temperature, Δ(T) = Δ_ref + drift(T − T_ref).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from types import SimpleNamespace

import numpy as np

from ..errors import InputError
from ..physics.hb import acceleration, cubic_coefficients, cubic_positive_roots
from ..physics.isola import isola_band
from ..physics.params import Params, rig_outputs
from ..physics.response import InnerCurve, Jump, Scale, inner_curve
from ..physics import stability
from ..rig import Rig
from .inputs import model_inputs
from .measured import MeasuredData, check_drive_frequencies

UNSETTLED_WEIGHT = 0.3  # weight of a step marked settled = false (as the shaker fit)
LABEL_POINTS = 600  # FRC grid of the inner-curve object per evaluation (special points are refined)
START_POINTS = 3  # the first points of a sweep that choose its starting branch

# slot names: which root a point's solution is
DETACHED_LOWER, DETACHED_UPPER = "detached_lower", "detached_upper"
MAIN, MAIN_LOW, MAIN_MID, MAIN_HIGH = "main", "main_low", "main_mid", "main_high"
BRANCH_OF = {DETACHED_LOWER: "detached", DETACHED_UPPER: "detached", MAIN: "main",
             MAIN_LOW: "main", MAIN_MID: "main", MAIN_HIGH: "main"}


# ----------------------------------------------------------------------------------------
# Points
# ----------------------------------------------------------------------------------------

@dataclass
class Points:
    """The measured points of a file, flattened in file order (SI; Hz for frequencies)."""

    sweep: np.ndarray  # index of the point's sweep
    labels: list[str]  # sweep labels
    f_hz: np.ndarray
    acc: np.ndarray  # m/s²
    weight: np.ndarray  # 1 settled, UNSETTLED_WEIGHT not
    settled: np.ndarray
    force: np.ndarray | None  # N per point (force_n), None: the rig's
    temperature: np.ndarray | None  # °C per point, None: no column
    line: np.ndarray  # file line (-1: not from a file)

    @property
    def n(self) -> int:
        return int(self.f_hz.size)

    def of(self, s: int) -> np.ndarray:
        """Indices of sweep ``s``'s points, in the order measured."""
        return np.flatnonzero(self.sweep == s)


def points_of(data: MeasuredData, unsettled_weight: float = UNSETTLED_WEIGHT) -> Points:
    sw = data.sweeps
    has_f = all(s.force_n is not None for s in sw)
    has_t = all(s.temperature_c is not None for s in sw)
    return Points(
        sweep=np.concatenate([np.full(s.n, i) for i, s in enumerate(sw)]),
        labels=[s.label for s in sw],
        f_hz=np.concatenate([s.f_hz for s in sw]), acc=np.concatenate([s.acc for s in sw]),
        weight=np.concatenate([np.where(s.settled, 1.0, unsettled_weight) for s in sw]),
        settled=np.concatenate([s.settled for s in sw]),
        force=np.concatenate([s.force_n for s in sw]) if has_f else None,
        temperature=np.concatenate([s.temperature_c for s in sw]) if has_t else None,
        line=np.concatenate([s.lines if s.lines is not None else np.full(s.n, -1) for s in sw]))


# ----------------------------------------------------------------------------------------
# Label sources
# ----------------------------------------------------------------------------------------

LABEL_DIGITS = 6  # significant digits of the parameters at which labels are computed


def rounded(p: Params) -> Params:
    """``p`` rounded to LABEL_DIGITS significant digits: the stability labels of a fit are
    computed there, once per rounded point, so most finite-difference steps of the fit's
    Jacobian (1e-6 in ln(value)) reuse them. The boundaries are those of a point at most
    5e-6 relative away (on the Table 3 rig < 1e-4 Hz), far below a stepped sine's
    resolution; the amplitudes are always computed at the exact point."""
    return Params(**{n: float(f"{getattr(p, n):.{LABEL_DIGITS}g}")
                     for n in ("mu", "Omega0", "gamma", "zeta_s", "zeta")})


def _round(v):
    if isinstance(v, (float, int)) and not isinstance(v, bool):
        return float(f"{v:.{LABEL_DIGITS}g}")
    return v


def label_point(p: Params, scale: Scale | None = None, values: dict | None = None):
    """(key, p, scale, values), each rounded to LABEL_DIGITS significant digits: a cache of
    labels stores what was computed from the rounded quantities, so that its entry is a
    function of its key alone. (Computed from the first caller's exact inputs instead, the
    lines' exact law made an entry depend on which of the points in its cell came first: a
    predicted jump 29.49999962 or 29.50001467 Hz by the history, a measured 29.5 Hz step's
    branch with it, and the fit's cost at one x̂ changed by 325 in Δχ² during its profile.)"""
    q = rounded(p)
    key = [q.mu, q.Omega0, q.gamma, q.zeta_s, q.zeta]
    sc = None
    if scale is not None:
        sc = replace(scale, omega_s=_round(scale.omega_s), x_scale=_round(scale.x_scale),
                     f_s_hz=None if scale.f_s_hz is None else _round(scale.f_s_hz))
        key += [sc.omega_s, sc.x_scale, sc.f_s_hz or 0.0]
    vals = None
    if values is not None:
        vals = {k: _round(v) for k, v in values.items()}
        key += sorted(vals.items())
    return tuple(key), q, sc, vals


def label_key(p: Params, scale: Scale | None = None) -> tuple:
    return label_point(p, scale)[0]


class _Cache(dict):
    def get_or(self, key, make):
        if key not in self:
            if len(self) > 256:
                self.clear()
            self[key] = make()
        return self[key]


class Labels:
    """Where the stability labels (and so the jumps) of the prediction come from.

    ``window_hz``: the measured frequencies (set by :class:`StepModel`, widened by 2 Hz);
    a source may spend its effort on the stability boundaries inside it.
    """

    name = "labels"
    window_hz: tuple[float, float] | None = None

    def inner(self, p: Params, scale: Scale, values: dict | None = None) -> InnerCurve | None:
        """The inner-curve object of ``p`` (``values``: the rig's inputs, for a source that
        needs more than the dimensionless parameters, e.g. the lines' exact law)."""
        raise NotImplementedError

    def boundaries(self, p: Params, scale: Scale, values: dict | None = None):
        """(inner-curve object, Ω range where the main curve's upper branch is not stable)."""
        ic = self.inner(p, scale, values)
        return ic, _main_unstable(ic)

    def describe(self) -> dict:
        return {"labels": self.name}


class InnerCurveLabels(Labels):
    """:func:`~design.physics.response.inner_curve` with ``method`` at every evaluation.

    ``method="floquet_ns"``: Floquet labels and Neimark–Sacker points, the folds left at the
    harmonic balance's (the periodic-orbit family's fold lies 0.015 Hz inside it on the
    Table 3 rig, far below a stepped sine's step, and its refinement is two thirds of the
    cost of the Floquet labels).
    """

    def __init__(self, method: str = "slow_flow", points: int = LABEL_POINTS,
                 rig: Rig | None = None):
        self.method, self.points, self.rig = method, int(points), rig
        self.name = method
        self._cache = _Cache()

    def inner(self, p: Params, scale: Scale, values: dict | None = None) -> InnerCurve | None:
        if self.method == "mhb":  # the converged balance's curve: the rig's exact law
            key, q, _, vals = label_point(p, scale, values)
            return self._cache.get_or(key, lambda: self._mhb(q, vals))
        key, q, sc, _ = label_point(p, scale)
        return self._cache.get_or(key, lambda: labelled_inner_curve(
            q, self.method, sc, self.points, self.window_hz))

    def _mhb(self, p: Params, values: dict | None):
        """``inner_curve(rig, method="mhb")`` of the rig with ``values`` (a method of
        :func:`~design.physics.response.inner_curve` since the converged balance's inner
        curve was added; on the Table 3 rig it puts the Neimark-Sacker points where
        :class:`MonodromyLabels` does to 1e-4 Hz and the lower fold 0.016 Hz higher, in
        0.5 s instead of 20 ms)."""
        from .inputs import rig_with

        if self.rig is None or values is None:
            return inner_curve(p, method="mhb", law="cubic", points=self.points)
        return inner_curve(rig_with(self.rig, values), method="mhb", points=self.points)


def labelled_inner_curve(p: Params, method: str, scale: Scale, points: int = LABEL_POINTS,
                         window_hz: tuple[float, float] | None = None):
    """The inner-curve object with the labels of ``method`` (``"floquet_ns"``: class
    docstring of :class:`InnerCurveLabels`; any other: :func:`inner_curve`'s). With
    ``window_hz`` (and "floquet_ns") only the Neimark–Sacker points in that window are
    refined by shooting (the others keep their slow-flow place)."""
    if method != "floquet_ns":
        return inner_curve(p, method=method, scale=scale, points=points)
    from ..physics import floquet, response
    from ..physics.response import STEP_HZ, frc

    read = getattr(response, "_read_inner_curve", None)
    band = isola_band(p)
    if band is None:
        return None
    if read is None:  # the reader moved: the full Floquet labels instead
        return inner_curve(p, method="floquet", scale=scale, points=points)
    grid = np.linspace(min(0.8 * band[0], 0.5), max(1.6, 1.2 * band[1]), points)
    fr = frc(grid, p)
    away = []
    if window_hz is not None and scale.f_s_hz:
        lo, hi = window_hz[0] / scale.f_s_hz, window_hz[1] / scale.f_s_hz
        away = [sp for sp in fr.special_points if sp.kind == "neimark_sacker"
                and not lo <= sp.Omega <= hi]
        fr.special_points = [sp for sp in fr.special_points if sp not in away]
    # shooting in a window of ±0.05 in Ω (±1.6 Hz on the Table 3 rig) around each slow-flow
    # point: the Floquet points lie within 0.03 of them there (0.7 Hz on the main curve)
    floquet.refine_frc(fr, folds=False, half_width=FLOQUET_WINDOW, samples=16)
    fr.special_points.extend(away)
    return read(fr, band, "floquet", scale, STEP_HZ)


FLOQUET_WINDOW = 0.05


def make_labels(labels: str | Labels, rig: Rig | None = None) -> Labels:
    """A label source from a name: "mhb" / "mhb:exact" / "mhb:cubic"
    (:class:`MonodromyLabels`, the fit's default; "mhb" takes the lines' exact law), or
    "slow_flow", "floquet", "floquet_ns", "inner_curve:mhb" (:class:`InnerCurveLabels`: the
    last is the converged balance's ``inner_curve(method="mhb")``)."""
    if isinstance(labels, Labels):
        return labels
    if isinstance(labels, str) and (labels == "mhb" or labels.startswith("mhb:")):
        law = labels.split(":", 1)[1] if ":" in labels else "exact"
        return MonodromyLabels(rig, law=law)
    if isinstance(labels, str) and labels in ("slow_flow", "floquet", "floquet_ns"):
        return InnerCurveLabels(labels)
    if isinstance(labels, str) and labels == "inner_curve:mhb":
        return InnerCurveLabels("mhb", rig=rig)
    raise InputError("--labels", labels, 'must be "mhb", "mhb:cubic", "mhb:exact", '
                     '"slow_flow", "floquet", "floquet_ns" or "inner_curve:mhb"')


# ----------------------------------------------------------------------------------------
# Stability by the monodromy of the multi-harmonic orbit
# ----------------------------------------------------------------------------------------

MONODROMY_POINTS = 16  # orbits along the detached curve's lower branch per evaluation
MAIN_WINDOW = 0.06  # Ω half-width searched around the slow flow's main-curve loss of stability


def mhb_system(p: Params, law: str, rig: Rig | None = None, values: dict | None = None):
    """The multi-harmonic balance's system of one parameter set: the cubic law from ``p``,
    or the lines' exact law (Eq. 3) from the rig's inputs ``values`` (κ = 2nk/(μ k_s),
    λ = l/X, λ0 = l0/X, X = F/k_s; :func:`design.physics.mhb.system_from_rig`)."""
    from ..physics import mhb
    from ..rig import wrapped_lines

    if law == "cubic" or rig is None or values is None:
        return mhb.system_from_params(p, "cubic")
    a = rig.attachment
    v = values
    if a.form == "wrapped":
        lw = v["attachment.wire_length"] if a.wire_length is not None else None
        l, _, l0, k = wrapped_lines(v["attachment.container_diameter"], v["attachment.tube_diameter"],
                                    v["attachment.line_diameter"], v["attachment.line_modulus"],
                                    v["attachment.stretch"], lw)
    else:
        k, l, l0 = v["attachment.line_stiffness"], v["attachment.length"], v["attachment.free_length"]
    X = v["shaker.force"] / v["shaker.stiffness"]
    kappa = 2 * a.pairs * k / (p.mu * v["shaker.stiffness"])
    law_ = mhb.ExactLaw(kappa, l / X, l0 / X, v["shaker.force"])
    return mhb.MHBSystem(p.mu, p.zeta_s, p.zeta, law_)


def _balanced(sys, Om, r, p: Params, H: int):
    """(x, basis, converged): the balance with odd harmonics to H at fixed Ω from the
    first-harmonic solutions (Om, r), batched Newton."""
    from ..physics.hb import complex_amplitudes
    from ..physics.mhb import Basis, harmonic_set, jacobian

    bs = Basis(harmonic_set(max(1, H)), alias=sys.law.alias)
    Ys, W, _ = complex_amplitudes(Om, r, p)
    x = np.zeros((Om.size, bs.n))
    ia, ib = bs.index(1, 0), bs.index(1, 1)
    x[:, ia], x[:, ib] = Ys.real, -Ys.imag
    x[:, bs.m + ia], x[:, bs.m + ib] = W.real, -W.imag
    ok = np.zeros(Om.size, bool)
    with np.errstate(all="ignore"):
        for _ in range(40):
            R, J, _ = jacobian(x, Om, sys, bs)
            fin = np.all(np.isfinite(J), axis=(1, 2)) & np.all(np.isfinite(R), axis=1)
            J[~fin] = np.eye(bs.n)
            R[~fin] = 0.0
            try:
                dx = -np.linalg.solve(J, R[:, :, None])[:, :, 0]
            except np.linalg.LinAlgError:
                break
            dx = np.where(np.isfinite(dx), dx, 0.0)
            x = x + dx
            ok = fin & (np.max(np.abs(dx), axis=1) <= 1e-12 * np.maximum(np.max(np.abs(x), axis=1), 1e-300))
            if ok.all():
                return x, bs, ok
        R = np.max(np.abs(jacobian(x, Om, sys, bs)[0]), axis=1)
    return x, bs, ok | (R < 1e-10)


def _stability_test(sys, Om, r, p: Params, H: int):
    """(test value, kind) per orbit: the largest |multiplier| - 1 (< 0 stable) and whether
    the largest is complex ("neimark_sacker") or real ("instability"); NaN where the balance
    does not converge."""
    from ..physics.mhb import monodromy

    x, bs, ok = _balanced(sys, Om, r, p, H)
    v = np.full(Om.size, np.nan)
    cplx = np.zeros(Om.size, bool)
    if ok.any():
        # q = 0.3 (RK4 with Richardson): the boundaries agree with q = 0.1 to 1e-4 Hz on the
        # Table 3 rig at two thirds of the cost
        _, mult, _ = monodromy(x[ok], Om[ok], sys, bs, q=0.3)
        mod = np.abs(mult)
        j = np.argmax(mod, axis=1)
        v[ok] = mod[np.arange(mod.shape[0]), j] - 1.0
        cplx[ok] = np.abs(mult[np.arange(mod.shape[0]), j].imag) > 1e-7 * mod.max(axis=1)
    return v, cplx


def _root_on(Om, p: Params, which: str) -> np.ndarray:
    """The lowest ("lower") or highest ("high") first-harmonic root at each Ω."""
    R = roots_at(np.atleast_1d(Om), SimpleNamespace(**vars(p)))
    if which == "lower":
        return R[:, 0]
    return np.nanmax(R, axis=1)


def _crossings(sys, p: Params, H: int, jobs: list[tuple], stages: int = 2,
               inner: int = 7) -> list[float]:
    """Zero crossings of the stability test, one per job (which, Oa, va < 0, Ob, vb ≥ 0):
    ``stages`` rounds of ``inner`` orbits inside every bracket at once (one batch), then
    linear interpolation in the last bracket (the bracket shrinks by (inner+1) per round:
    0.3 Hz / 64 on the Table 3 rig's lower branch; the test is smooth in Ω)."""
    br = [list(j) for j in jobs]
    for _ in range(stages):
        live = [b for b in br if np.isfinite(b[2]) and np.isfinite(b[4]) and b[3] != b[1]]
        if not live:
            break
        Oms, roots = [], []
        for which, Oa, va, Ob, vb in live:
            O = Oa + (Ob - Oa) * np.arange(1, inner + 1) / (inner + 1)
            Oms.append(O)
            roots.append(_root_on(O, p, which))
        v, _ = _stability_test(sys, np.concatenate(Oms), np.concatenate(roots), p, H)
        for n, b in enumerate(live):
            O, vv = Oms[n], v[n * inner:(n + 1) * inner]
            Os = np.concatenate([[b[1]], O, [b[3]]])
            vs = np.concatenate([[b[2]], vv, [b[4]]])
            ok = np.isfinite(vs)
            Os, vs = Os[ok], vs[ok]
            k = int(np.flatnonzero(np.diff(np.sign(vs)) != 0)[0]) if np.any(np.diff(np.sign(vs)) != 0) else None
            if k is None:
                continue
            b[1], b[2], b[3], b[4] = Os[k], vs[k], Os[k + 1], vs[k + 1]
    out = []
    for _, Oa, va, Ob, vb in br:
        out.append(float(Oa - va * (Ob - Oa) / (vb - va)) if vb != va else 0.5 * (Oa + Ob))
    return out


class MonodromyLabels(Labels):
    """Slow-flow inner-curve object with its stability boundaries from the monodromy of the
    multi-harmonic periodic orbit (:func:`design.physics.mhb.monodromy`), every evaluation.

    The detached curve's lower branch: MONODROMY_POINTS orbits across the band (the
    balance with the odd harmonics to ``harmonics``, Newton at fixed Ω from the first-
    harmonic root), the longest stable run, its ends refined by regula falsi on the largest
    |multiplier| - 1 (a fold where the run reaches the band's edge: the harmonic balance's
    fold). The main curve's loss of stability: the same test on its highest root in a window
    of ±MAIN_WINDOW in Ω around the slow flow's. ``law``: "cubic" (Eq. 4a, as the Floquet
    labels of :mod:`design.physics.floquet`) or "exact" (the lines' Eq. 3). The slow flow's
    averaging misplaces these boundaries by 0.1-1.7 Hz on the Table 3 rig, the more the
    lighter the damping (the lower branch's Neimark–Sacker point: slow flow 27.8 Hz,
    monodromy and shooting 29.5 Hz at c₁ = 0.008 N s/m), too much for a fit's jumps; the
    monodromy agrees with Newton shooting (``floquet``) to the shooting's bisection
    tolerance and costs about 20 ms instead of 0.6-1.5 s.
    """

    def __init__(self, rig: Rig | None = None, law: str = "exact", harmonics: int = 7,
                 points: int = LABEL_POINTS):
        if law not in ("cubic", "exact"):
            raise InputError("--law", law, 'must be "cubic" or "exact"')
        self.rig, self.law, self.H, self.points = rig, law, int(harmonics), int(points)
        self.name = f"mhb monodromy ({law} law, H = {self.H})"
        self._cache = _Cache()

    def inner(self, p: Params, scale: Scale, values: dict | None = None) -> InnerCurve | None:
        return self.boundaries(p, scale, values)[0]

    def boundaries(self, p: Params, scale: Scale, values: dict | None = None):
        exact = self.law == "exact" and self.rig is not None and values is not None
        key, q, sc, vals = label_point(p, scale, values if exact else None)
        return self._cache.get_or(key, lambda: self._boundaries(q, sc, vals))

    def _boundaries(self, p: Params, scale: Scale, values):
        band = isola_band(p)
        sys = mhb_system(p, self.law, self.rig, values)
        ends, kinds, jobs = ({}, {}, {}) if band is None else self._lower(sys, p, band)
        main = self._main_scan(p, scale)
        mj_kind = None
        if main is not None:
            mj_kind, job = self._main(sys, p, main[0])
            if job is not None:
                jobs["main"] = job
        found = dict(zip(jobs, _crossings(sys, p, self.H, list(jobs.values()))))
        ends.update({k: v for k, v in found.items() if k != "main"})
        unstable, mj = None, None
        om = found.get("main", main[0]) if main is not None else math.nan
        if math.isfinite(om):
            unstable = (om, main[1])
            mj = _main_jump_at(p, scale, om, mj_kind or "neimark_sacker")
        if band is None:
            return None, unstable
        return self._inner_curve(p, scale, band, ends, kinds, mj), unstable

    def _inner_curve(self, p, scale, band, ends, kinds, mj) -> InnerCurve:
        stable, jumps, start, a0, m0 = None, {}, None, None, None
        if "down" in ends and "up" in ends and ends["up"] > ends["down"]:
            stable = (ends["down"], ends["up"])
            for side in ("down", "up"):
                jumps[side] = _jump_at(p, scale, side, ends[side], kinds[side], band)
            start = 0.5 * (stable[0] + stable[1])
            if scale.f_s_hz:
                f0 = round(round(start * scale.f_s_hz / STEP) * STEP, 6)
                if stable[0] < f0 / scale.f_s_hz < stable[1]:
                    start = f0 / scale.f_s_hz
            a0, m0 = _lower_and_main(p, scale, start)
        return InnerCurve(p, scale, band, f"mhb_monodromy_{self.law}", stable, start, a0, m0,
                          jumps, mj, None)

    def _main_scan(self, p: Params, scale: Scale):
        """The slow flow's first loss of stability of the main curve's highest root going up
        through the window, and where it is stable again: (Ω_loss, Ω_end) or None."""
        lo, hi = (0.3, 2.0) if not (self.window_hz and scale.f_s_hz) else (
            self.window_hz[0] / scale.f_s_hz, self.window_hz[1] / scale.f_s_hz)
        Om = np.linspace(lo, hi, MAIN_SCAN_POINTS)
        r = _root_on(Om, p, "high")
        a = stability.char_poly(stability.slow_flow_jacobian(Om, r, p))
        a1, _, a3, a4 = a.T
        ok = (a1 > 0) & (a3 > 0) & (a4 > 0) & (stability.hurwitz(a) > 0)
        # a loss of stability between two orbits that both exist (a root lost to rounding
        # is no instability: it gave NaN for Ω_loss at 5000 Hz on the Table 3 rig)
        k = np.flatnonzero(ok[:-1] & ~ok[1:] & np.isfinite(r[1:]))
        if not k.size or not ok[0]:
            return None
        k = int(k[0])
        x, _, conv = stability.refine_ns(Om[k:k + 1], r[k:k + 1], Om[k + 1:k + 2], r[k + 1:k + 2], p)
        O = float(x[0]) if bool(conv[0]) and np.isfinite(x[0]) else 0.5 * (Om[k] + Om[k + 1])
        back = np.flatnonzero(ok[k + 1:])
        end = float(Om[k + 1 + back[0]]) if back.size else math.inf
        return O, end

    def _lower(self, sys, p: Params, band):
        n = MONODROMY_POINTS
        Om = band[0] + (band[1] - band[0]) * (np.arange(n) + 0.5) / n
        v, cplx = _stability_test(sys, Om, _root_on(Om, p, "lower"), p, self.H)
        ok = np.isfinite(v) & (v < 0)
        run = None
        k = 0
        while k < n:  # the longest run of stable orbits
            if ok[k]:
                j = k
                while j + 1 < n and ok[j + 1]:
                    j += 1
                if run is None or j - k > run[1] - run[0]:
                    run = (k, j)
                k = j + 1
            else:
                k += 1
        if run is None:
            return {}, {}, {}
        ends, kinds, jobs = {}, {}, {}
        for side, j, nb, edge in (("down", run[0], run[0] - 1, band[0]),
                                  ("up", run[1], run[1] + 1, band[1])):
            if 0 <= nb < n and np.isfinite(v[nb]):
                jobs[side] = ("lower", Om[j], v[j], Om[nb], v[nb])
                kinds[side] = "neimark_sacker" if cplx[nb] else "instability"
            elif 0 <= nb < n:  # the balance lost between: keep the last stable orbit
                ends[side], kinds[side] = float(Om[j]), "instability"
            else:
                ends[side], kinds[side] = float(edge), "fold"
        return ends, kinds, jobs

    def _main(self, sys, p: Params, O_sf: float):
        """The main curve's loss of stability near the slow flow's Ω_sf: (kind, the crossing's
        bracket as a job for :func:`_crossings`; None: none found, the slow flow's kept)."""
        Om = np.linspace(O_sf - MAIN_WINDOW, O_sf + MAIN_WINDOW, 9)
        v, cplx = _stability_test(sys, Om, _root_on(Om, p, "high"), p, self.H)
        good = np.isfinite(v)
        up = np.flatnonzero(good[:-1] & good[1:] & (v[:-1] < 0) & (v[1:] >= 0))
        if not up.size:
            return None, None
        k = int(up[0])
        return ("neimark_sacker" if cplx[k + 1] else "instability",
                ("high", Om[k], v[k], Om[k + 1], v[k + 1]))

    def describe(self) -> dict:
        return {"labels": self.name}


STEP = 0.1  # Hz, the stepped sine's step the start frequency is rounded to (as inner_curve)
MAIN_SCAN_POINTS = 160  # slow-flow test of the main curve across the window


def _lower_and_main(p: Params, scale: Scale, Om: float):
    """First-harmonic accelerations of the lower root and (three roots) the highest at Ω."""
    R = roots_at(np.array([Om]), SimpleNamespace(**vars(p)))[0]
    R = R[np.isfinite(R)]
    a = acceleration(Om, R, p, scale.omega_s, scale.x_scale)
    return float(a[0]), (float(a[-1]) if R.size == 3 else None)


def _main_jump_at(p: Params, scale: Scale, om: float, kind: str) -> Jump | None:
    """The main curve's loss of stability at Ω = om, going up: from its highest root to the
    stable root below (the lowest of three; None if single-valued there). None when the
    amplitude relation has no root left at om (lost to rounding): no jump to describe."""
    R = roots_at(np.array([om]), SimpleNamespace(**vars(p)))[0]
    R = R[np.isfinite(R)]
    if not R.size:
        return None
    a = acceleration(om, R, p, scale.omega_s, scale.x_scale)
    return Jump("up", float(om), kind, float(a[-1]), float(a[0]) if R.size == 3 else None,
                scale.hz(om))


def _jump_at(p: Params, scale: Scale, side: str, om: float, kind: str, band) -> Jump:
    """The jump leaving the lower branch at Ω = om: accelerations of the lower branch and of
    the main curve there (first harmonic)."""
    inside = min(max(om, band[0]), band[1]) * (1 + (1e-9 if side == "down" else -1e-9))
    R = roots_at(np.array([inside]), SimpleNamespace(**vars(p)))[0]
    R = R[np.isfinite(R)]
    a = acceleration(inside, R, p, scale.omega_s, scale.x_scale)
    return Jump(side, float(om), kind, float(a[0]), float(a[-1]) if R.size == 3 else None,
                scale.hz(om))


# ----------------------------------------------------------------------------------------
# Roots at every point (vectorised, per-point parameters)
# ----------------------------------------------------------------------------------------

def roots_at(Om: np.ndarray, P: SimpleNamespace, polish: int = 2) -> np.ndarray:
    """(N, 3) positive roots r = |W|² of the amplitude relation, ascending, NaN-padded;
    the parameters in ``P`` may be arrays (one value per point): the same closed form and
    Newton polish as :func:`design.physics.hb.positive_roots`."""
    c = cubic_coefficients(Om, P)
    with np.errstate(all="ignore"):  # γ = 0 points divide by c[:, 0] = 0: replaced below
        r = cubic_positive_roots(c, polish)
    linear = np.asarray(P.gamma) * np.ones_like(Om) == 0
    if linear.any():
        r[linear] = np.nan
        r[linear, 0] = -c[linear, 3] / c[linear, 2]
    return np.sort(r, axis=1)


# ----------------------------------------------------------------------------------------
# Groups: the parameters of one sweep
# ----------------------------------------------------------------------------------------

@dataclass
class Group:
    """One sweep's parameters: dimensionless, its scale and the label object."""

    params: Params
    scale: Scale
    values: dict  # model inputs (SI) of this sweep
    inner: InnerCurve | None = None
    band: tuple[float, float] | None = None
    main_unstable: tuple[float, float] | None = None  # Ω range, main curve's upper branch


def params_of(rig: Rig, v: dict) -> tuple[Params, Scale]:
    o = rig_outputs(rig, v)
    p = Params(mu=float(o["mu"]), Omega0=float(o["Omega0"]), gamma=float(o["gamma"]),
               zeta_s=float(o["zeta_s"]), zeta=float(o["zeta"]))
    f_s = float(o["f_s_hz"])
    return p, Scale(2 * math.pi * f_s, v["shaker.force"] / v["shaker.stiffness"], f_s)


def _main_unstable(ic: InnerCurve | None) -> tuple[float, float] | None:
    """Ω range where the main curve's upper branch is not stable: from the inner-curve
    object's ``main_jump`` to the next special point of that branch (None: stable)."""
    if ic is None or ic.main_jump is None or ic.main_jump.kind == "fold" or ic.frc is None:
        return None
    fr = ic.frc
    mains = [(bi, b) for bi, b in enumerate(fr.branches) if b.kind == "main"]
    if not mains:
        return None
    bi, b = min(mains, key=lambda t: float(t[1].Omega[0]))
    O = ic.main_jump.Omega
    later = [sp.Omega for sp in fr.special_points
             if sp.branch == bi and sp.kind == "neimark_sacker" and sp.Omega > O * (1 + 1e-9)
             and np.isfinite(sp.Omega)]
    # no later Neimark–Sacker point: unstable to the end of the branch (its top fold)
    return (O, float(min(later)) if later else float(np.max(b.Omega)))


# ----------------------------------------------------------------------------------------
# Corrections for harmonic truncation
# ----------------------------------------------------------------------------------------

class Corrections:
    """Per point and root, |first harmonic of the acceleration| of the converged
    multi-harmonic balance over the first-harmonic balance's, at an anchor point.

    ``law``: "cubic" (Eq. 4a, the model the first-harmonic balance truncates) or "exact"
    (the lines' law, Eq. 3: what a built rig and the Drake model have). ``harmonics``: the
    odd harmonics up to H; the ratio is also computed at H - 2 and the larger difference
    is reported (``convergence``). Points where the balance does not converge from the
    first-harmonic solution (at a fold the branches of the two balances end at different
    frequencies) keep ratio 1.
    """

    def __init__(self, law: str = "exact", harmonics: int = 7):
        if law not in ("cubic", "exact"):
            raise InputError("law", law, 'must be "cubic" or "exact"')
        self.law, self.H = law, int(harmonics)
        self.ratio: np.ndarray | None = None  # (N, 3), 1 where none
        self.convergence = None
        self.failed = 0

    def describe(self) -> dict:
        return {"harmonics": self.H, "law": self.law, "convergence": self.convergence,
                "not_converged_points": self.failed}

    def anchor(self, rig: Rig, model: "StepModel", theta: dict) -> None:
        """Compute the ratios at ``theta`` (every point, every root; at each sweep's mean
        force: the ratio's own dependence on a step-to-step force change is second order)."""
        from .inputs import rig_with

        pts = model.points
        groups = model.groups(theta, with_labels=False)
        ratio = np.ones((pts.n, 3))
        worst, failed = 0.0, 0
        for gi, g in enumerate(groups):
            idx = np.flatnonzero(model.group_of == gi)
            if not idx.size:
                continue
            sys = _mhb_system(rig_with(rig, g.values), self.law)
            Om_all = pts.f_hz[idx] / g.scale.f_s_hz
            R = roots_at(Om_all, SimpleNamespace(**vars(g.params)))
            for j in range(3):
                sel = np.isfinite(R[:, j])
                if not sel.any():
                    continue
                k, Om, r = idx[sel], Om_all[sel], R[sel, j]
                hb = acceleration(Om, r, g.params, 1.0, 1.0)
                a_H, ok_H = _mhb_first_harmonic(sys, Om, r, self.H, g.params)
                a_L, ok_L = _mhb_first_harmonic(sys, Om, r, self.H - 2, g.params)
                with np.errstate(all="ignore"):
                    ok = ok_H & ok_L & (np.abs(np.log(a_H / hb)) < 0.2)
                ratio[k[ok], j] = a_H[ok] / hb[ok]
                failed += int((~ok).sum())
                if ok.any():
                    worst = max(worst, float(np.max(np.abs(a_H[ok] / a_L[ok] - 1))))
        self.ratio, self.convergence, self.failed = ratio, worst, failed


def _mhb_system(rig: Rig, law: str):
    from ..physics.mhb import system_from_rig

    return system_from_rig(rig, law=law)


def _mhb_first_harmonic(sys, Om, r, H: int, p: Params) -> tuple[np.ndarray, np.ndarray]:
    """|Ω² Y_1| (the dimensionless acceleration's first harmonic) of the balance with the odd
    harmonics up to H at fixed Ω, by Newton from the first-harmonic solution r (batched over
    the points, :func:`_balanced`); (values, converged)."""
    x, bs, ok = _balanced(sys, Om, r, p, H)
    ys = bs.complex_coefficients(x, 0)[:, 0]
    w = bs.complex_coefficients(x, 1)[:, 0]
    return Om * Om * np.abs(ys - w), ok


# ----------------------------------------------------------------------------------------
# The prediction
# ----------------------------------------------------------------------------------------

@dataclass
class Prediction:
    """The stepped-sine prediction at every measured point (file order)."""

    acc: np.ndarray  # m/s² (NaN: no stable harmonic solution, a quasi-periodic response)
    slot: np.ndarray  # object: which root (DETACHED_LOWER, MAIN_HIGH, ...) or "quasi_periodic"
    jumps: list[dict]  # per jump: sweep, f_before_hz, f_hz, from/to branch, kind, f_model_hz
    groups: list[Group]
    start: list[str]  # the starting slot of each sweep
    A: np.ndarray | None = None  # (N, 3) acceleration of every root (NaN: none)
    slots: list | None = None  # per point, the slot name of each root
    stable: np.ndarray | None = None  # (N, 3) stability of every root

    def solutions(self, k: int) -> list[tuple[str, float]]:
        """The stable solutions at point ``k``: (branch, acceleration in m/s²)."""
        return [(BRANCH_OF[self.slots[k][j]], float(self.A[k, j])) for j in range(3)
                if self.slots[k][j] is not None and self.stable[k, j] and np.isfinite(self.A[k, j])]

    @property
    def branch(self) -> np.ndarray:
        return np.array([BRANCH_OF.get(s, "none") for s in self.slot], dtype=object)


class StepModel:
    """The stepped-sine prediction of the points of ``data`` for ``rig`` with some inputs changed.

    ``theta``: canonical input name -> SI value (inputs not named keep the rig's). With a
    ``temperature_c`` column the values are those at ``reference_c`` (default: the mean
    temperature of the data) and each sweep is moved by its mean temperature's drift
    (:func:`design.study.environment.effective_rig` on the rig, with ``materials``).
    """

    def __init__(self, rig: Rig, data: MeasuredData, *, labels: str | Labels = "slow_flow",
                 corrections: Corrections | None = None, reference_c: float | None = None,
                 materials=None, unsettled_weight: float = UNSETTLED_WEIGHT,
                 early: bool = True):
        self.rig, self.data = rig, data
        self.points = points_of(data, unsettled_weight)
        for sw in data.sweeps:  # each with its own file's line numbers
            check_drive_frequencies(rig, sw.f_hz, sw.lines, sw.source or data.source)
        self.labels = make_labels(labels, rig)
        self.labels.window_hz = (max(float(self.points.f_hz.min()) - 2.0, 0.1),
                                 float(self.points.f_hz.max()) + 2.0)
        self.corrections = corrections
        # the measured amplitude decides a step that may have left its branch early (module
        # docstring); off for data without amplitudes (predicted_sweeps)
        self.early = early
        self.base = model_inputs(rig)
        pts = self.points
        nsw = len(pts.labels)
        self.group_of = pts.sweep.copy()  # one group per sweep
        F0 = rig.shaker.force
        if pts.force is not None:
            # the median: exactly the force of a sweep whose force_n is constant
            self.group_force = np.array([np.median(pts.force[pts.of(s)]) for s in range(nsw)])
            self.force_ratio = pts.force / self.group_force[pts.sweep]
        else:
            self.group_force = None
            self.force_ratio = np.ones(pts.n)
        self.F0 = F0
        self.drift = self._drifts(reference_c, materials)
        self._bands = _Cache()

    # -- temperature ---------------------------------------------------------------------
    def _drifts(self, reference_c, materials) -> list[dict] | None:
        pts = self.points
        if pts.temperature is None:
            self.reference_c = None
            return None
        from .environment import EnvState, drift_materials, effective_rig

        mats = materials if materials is not None else drift_materials(rig=self.rig)
        t_sw = np.array([pts.temperature[pts.of(s)].mean() for s in range(len(pts.labels))])
        self.reference_c = float(np.mean(pts.temperature)) if reference_c is None else float(reference_c)
        self.sweep_temperature = t_sw
        out = []
        for t in t_sw:
            eff = effective_rig(self.rig, EnvState(dT=float(t) - self.reference_c), mats)
            if eff.rig is None:
                raise InputError("temperature_c", float(t), "slackens the lines of the rig (the "
                                 "environment model's effective rig has no pre-tension)")
            new = model_inputs(eff.rig)
            d = {}
            for k, v0 in self.base.items():
                if k in ("attachment.stretch", "attachment.free_length", "attachment.length"):
                    d[k] = ("add", new[k] - v0)
                elif new[k] != v0:
                    d[k] = ("mul", new[k] / v0)
            out.append(d)
        return out

    # -- parameters per sweep ------------------------------------------------------------
    def sweep_values(self, theta: dict, s: int) -> dict:
        v = dict(self.base)
        v.update(theta)
        if self.group_force is not None:
            v["shaker.force"] = float(self.group_force[s])
        if self.drift is not None:
            for k, (op, x) in self.drift[s].items():
                v[k] = v[k] + x if op == "add" else v[k] * x
        return v

    def groups(self, theta: dict, with_labels: bool = True) -> list[Group]:
        out, cache = [], {}
        for s in range(len(self.points.labels)):
            v = self.sweep_values(theta, s)
            key = tuple((k, float(f"{x:.12g}")) for k, x in sorted(v.items()))
            if key in cache:
                out.append(cache[key])
                continue
            p, sc = params_of(self.rig, v)
            g = Group(p, sc, v)
            band = self._bands.get_or(label_key(p), lambda: isola_band(rounded(p)))
            g.band = band
            if with_labels:
                g.inner, g.main_unstable = self.labels.boundaries(p, sc, v)
                if g.inner is None and band is not None:
                    g.band = None
            cache[key] = g
            out.append(g)
        return out

    def point_params(self, k: np.ndarray, g: Group) -> SimpleNamespace:
        """Dimensionless parameters at points ``k`` of group ``g`` (γ ∝ F² per point)."""
        p = g.params
        rho = self.force_ratio[k]
        return SimpleNamespace(mu=p.mu, Omega0=p.Omega0, gamma=p.gamma * rho * rho,
                               zeta_s=p.zeta_s, zeta=p.zeta)

    def roots_and_groups(self, theta: dict, with_labels: bool = False):
        groups = self.groups(theta, with_labels)
        pts = self.points
        R = np.full((pts.n, 3), np.nan)
        for gi, g in enumerate(groups):
            k = np.flatnonzero(self.group_of == gi)
            if k.size:
                R[k] = roots_at(pts.f_hz[k] / g.scale.f_s_hz, self.point_params(k, g))
        return R, groups

    # -- the prediction ------------------------------------------------------------------
    def predict(self, theta: dict | None = None) -> Prediction:
        theta = theta or {}
        pts = self.points
        R, groups = self.roots_and_groups(theta, with_labels=True)
        A = np.full_like(R, np.nan)
        slots: list = [(None, None, None)] * pts.n
        stable = np.zeros((pts.n, 3), dtype=bool)
        for gi, g in enumerate(groups):
            k = np.flatnonzero(self.group_of == gi)
            if not k.size:
                continue
            Om = pts.f_hz[k] / g.scale.f_s_hz
            P = self.point_params(k, g)
            rho = self.force_ratio[k]
            for j in range(3):
                ok = np.isfinite(R[k, j])
                if ok.any():
                    kk = k[ok]
                    Pj = SimpleNamespace(**{n: (np.asarray(v)[ok] if np.ndim(v) else v)
                                            for n, v in vars(P).items()})
                    A[kk, j] = acceleration(Om[ok], R[kk, j], Pj, g.scale.omega_s,
                                            g.scale.x_scale * rho[ok])
            _slots_and_labels(Om, R[k], g, P, slots, stable, k)
        if self.corrections is not None and self.corrections.ratio is not None:
            A = A * self.corrections.ratio
        acc = np.full(pts.n, np.nan)
        slot = np.full(pts.n, "quasi_periodic", dtype=object)
        jumps, starts = [], []
        for s in range(len(pts.labels)):
            idx = pts.of(s)
            st = _walk_sweep(idx, pts, A, R, slots, stable, groups[s], acc, slot, jumps, s,
                             self.early)
            starts.append(st)
        return Prediction(acc=acc, slot=slot, jumps=jumps, groups=groups, start=starts, A=A,
                          slots=slots, stable=stable)


def _slots_and_labels(Om, R, g: Group, P, slots, stable, k) -> None:
    """Fill the slot names and stability of the roots at points ``k`` (module docstring)."""
    n = np.sum(np.isfinite(R), axis=1)
    band = g.band
    inb = (np.zeros(Om.size, bool) if band is None
           else (Om >= band[0]) & (Om <= band[1]))
    three = n == 3
    iso = three & inb
    bent = three & ~inb
    one = ~three
    ic = g.inner
    for i in np.flatnonzero(iso):
        slots[k[i]] = (DETACHED_LOWER, DETACHED_UPPER, MAIN)
    for i in np.flatnonzero(bent):
        slots[k[i]] = (MAIN_LOW, MAIN_MID, MAIN_HIGH)
    for i in np.flatnonzero(one):
        slots[k[i]] = (MAIN, None, None)
    # stability
    mu = g.main_unstable
    main_ok = np.ones(Om.size, bool) if mu is None else ~((Om >= mu[0]) & (Om < mu[1]))
    lower_ok = (np.zeros(Om.size, bool) if ic is None or ic.stable is None
                else (Om >= ic.stable[0]) & (Om <= ic.stable[1]))
    stable[k[iso], 0] = lower_ok[iso]
    stable[k[iso], 2] = main_ok[iso]
    stable[k[one], 0] = main_ok[one]
    stable[k[bent], 2] = main_ok[bent]
    if bent.any():  # the main curve's lower branch: slow flow at the point
        sel = np.flatnonzero(bent)
        Pb = SimpleNamespace(**{n: (np.asarray(v)[sel] if np.ndim(v) else v)
                                for n, v in vars(P).items()})
        lab = stability.classify(Om[sel], R[sel, 0], Pb)
        stable[k[sel], 0] = lab == "stable"


def _walk_sweep(idx, pts: Points, A, R, slots, stable, g: Group, acc, slot, jumps, s,
                early: bool = True) -> str:
    """The stepped sine through the points ``idx`` of one sweep: start on the stable slot
    that fits the first points best, then continue / jump (module docstring)."""
    k0 = idx[0]
    cands = [j for j in range(3) if slots[k0][j] is not None and stable[k0, j]
             and np.isfinite(A[k0, j])]
    if not cands:
        cands = [j for j in range(3) if slots[k0][j] is not None and np.isfinite(A[k0, j])]
    if not cands:
        return "none"
    first = idx[:START_POINTS]
    best = None
    for j in cands:
        a = _walk(first, pts, A, R, slots, stable, g, slots[k0][j])[0] if len(cands) > 1 else None
        if a is None:
            best = (0.0, slots[k0][j])
            break
        good = np.isfinite(a)
        cost = (float(np.sum(pts.weight[first][good] * np.abs(np.log(a[good] / pts.acc[first][good]))))
                + 10.0 * float(np.sum(~good)))
        if best is None or cost < best[0]:
            best = (cost, slots[k0][j])
    name = best[1]
    a, sl, jj = _walk(idx, pts, A, R, slots, stable, g, name, early)
    acc[idx] = a
    slot[idx] = sl
    for j in jj:
        j["sweep"] = pts.labels[s]
    jumps.extend(jj)
    return name


_INDEX = {}  # slot tuple -> {name: root index}


def _root_of(slots_k, name) -> int | None:
    d = _INDEX.get(slots_k)
    if d is None:
        d = _INDEX[slots_k] = {n: j for j, n in enumerate(slots_k) if n is not None}
    return d.get(name)


def _continue(prev_slots, prev_A, cur, slots_k, A_k) -> int | None:
    """The root at this point that continues slot ``cur`` of the previous point (None: the
    branch has ended at a fold between the two points)."""
    if cur in (DETACHED_LOWER, DETACHED_UPPER):
        return _root_of(slots_k, cur)
    prev_three = prev_slots[1] == MAIN_MID
    now_three = slots_k[1] == MAIN_MID
    if prev_three and now_three:
        return _root_of(slots_k, cur)
    if now_three:  # a pair born: continue to the nearer of low/high
        j_prev = _root_of(prev_slots, cur)
        if j_prev is None:
            return None
        a = prev_A[j_prev]
        return 0 if abs(math.log(A_k[0] / a)) < abs(math.log(A_k[2] / a)) else 2
    if prev_three:  # a pair died: the middle and the one nearer to it
        if cur == MAIN_MID:
            return None
        la = np.log(prev_A)
        dying = MAIN_LOW if abs(la[0] - la[1]) < abs(la[2] - la[1]) else MAIN_HIGH
        if cur == dying:
            return None
    # the single-valued main curve (in or out of the isola band)
    return _root_of(slots_k, MAIN)


def _branch_end_within(i, idx, pts: Points, A, slots, stable, g: Group, cur: str):
    """(True, ended) when the branch ``cur`` (stable at point idx[i]) ends
    or loses stability less than the step just taken ahead of point idx[i]: the next point
    of the sweep, no farther than that step, is off it (``ended``: the root is gone, a
    fold), or the model's boundary of the detached curve's lower branch or the main curve's
    loss of stability lies within it. (False, False) otherwise."""
    f = pts.f_hz
    k = idx[i]
    s_in = float(f[k] - f[idx[i - 1]])
    if s_in == 0.0:
        return False, False
    reach = abs(s_in) * (1 + 1e-9)
    if i + 1 < idx.size:
        kn = idx[i + 1]
        s_next = float(f[kn] - f[k])
        if s_next * s_in > 0 and abs(s_next) <= reach:
            jn = _continue(slots[k], A[k], cur, slots[kn], A[kn])
            if jn is None or not stable[kn, jn]:
                return True, jn is None
    fs, ic, ahead = g.scale.f_s_hz, g.inner, []
    if cur == DETACHED_LOWER and ic is not None and ic.stable is not None:
        ahead = [ic.stable[1] * fs] if s_in > 0 else [ic.stable[0] * fs]
    elif cur in (MAIN, MAIN_HIGH) and g.main_unstable is not None:
        lo, hi = g.main_unstable
        ahead = [lo * fs] if s_in > 0 else ([hi * fs] if math.isfinite(hi) else [])
    for fb in ahead:
        d = (fb - float(f[k])) * math.copysign(1.0, s_in)
        if 0.0 < d < reach:
            return True, False
    return False, False


def _early_landing(i, idx, pts: Points, A, slots, stable, g: Group, cur: str, j: int):
    """(root, ended) of the branch the step to point idx[i] landed on when it left branch
    ``cur`` early (module docstring): the stable solution a jump from it would land on,
    when the measured amplitude is nearer to that one; None otherwise."""
    k = idx[i]
    others = [m for m in range(3) if m != j and slots[k][m] is not None and stable[k, m]
              and np.isfinite(A[k, m])]
    if not others:
        return None
    near, ended = _branch_end_within(i, idx, pts, A, slots, stable, g, cur)
    if not near:
        return None
    m = min(others, key=lambda m: abs(math.log(A[k, m] / A[k, j])))
    la = math.log(pts.acc[k])
    if abs(math.log(A[k, m]) - la) < abs(math.log(A[k, j]) - la):
        return m, ended
    return None


def _walk(idx, pts: Points, A, R, slots, stable, g: Group, start: str, early: bool = True):
    """(acc, slot, jumps) of one sweep started on slot ``start`` at its first point;
    ``early``: a step may leave a branch within a step of its end (module docstring)."""
    n = idx.size
    a = np.full(n, np.nan)
    sl = np.full(n, "quasi_periodic", dtype=object)
    jumps = []
    cur, cur_acc, prev = start, None, None
    f = pts.f_hz
    for i in range(n):
        k = idx[i]
        sk = slots[k]
        j = _root_of(sk, cur) if prev is None else _continue(slots[prev], A[prev], cur, sk, A[k])
        if j is not None and stable[k, j]:
            land = (_early_landing(i, idx, pts, A, slots, stable, g, sk[j], j)
                    if early and i > 0 else None)
            if land is None:
                a[i], sl[i] = A[k, j], sk[j]
                cur, cur_acc, prev = sk[j], A[k, j], k
                continue
            m, ended = land
            kind, f_model = _jump_kind(sk[j], ended, f[idx[i - 1]], f[k], g, float(R[k, j]))
            jumps.append(_jump_record(f[idx[i - 1]], f[k], sk[j], sk[m],
                                      A[k, j] if cur_acc is None else cur_acc, A[k, m],
                                      kind, f_model, early=True))
            a[i], sl[i] = A[k, m], sk[m]
            cur, cur_acc, prev = sk[m], A[k, m], k
            continue
        # the branch ends (fold) or is not stable here: jump to the nearest stable solution
        ok = [m for m in range(3) if sk[m] is not None and stable[k, m]]
        ref = cur_acc if cur_acc is not None else (A[k, j] if j is not None else None)
        if not ok or ref is None:  # quasi-periodic: no stable harmonic solution; the
            if j is not None:       # unstable orbit's amplitude is kept as the estimate
                a[i] = A[k, j]
                cur = sk[j]
            prev = k
            continue
        m = min(ok, key=lambda m: abs(math.log(A[k, m] / ref)))
        if (j is not None and not pts.settled[k] and np.isfinite(A[k, j])
                and abs(math.log(A[k, j] / pts.acc[k])) < abs(math.log(A[k, m] / pts.acc[k]))):
            # an unsettled step just past a loss of stability that is still near the orbit
            # (a slow departure or a quasi-periodic response around it): not yet jumped
            a[i], sl[i] = A[k, j], "quasi_periodic"
            cur, prev = sk[j], k
            continue
        if i > 0 and cur_acc is not None:
            jp = _root_of(slots[prev], cur)
            kind, f_model = _jump_kind(cur, j is None, f[idx[i - 1]], f[k], g,
                                       None if jp is None else float(R[prev, jp]))
            jumps.append(_jump_record(f[idx[i - 1]], f[k], cur, sk[m], cur_acc, A[k, m],
                                      kind, f_model))
        a[i], sl[i] = A[k, m], sk[m]
        cur, cur_acc, prev = sk[m], A[k, m], k
    return a, sl, jumps


def _jump_record(f_before, f_now, cur: str, to: str, acc_before, acc_after, kind: str,
                 f_model, early: bool = False) -> dict:
    """A predicted jump of a sweep; ``early``: the step left its branch before the branch's
    end (module docstring), the end (``f_model_hz``) lying ahead within one step."""
    return {"f_before_hz": float(f_before), "f_hz": float(f_now),
            "from_branch": BRANCH_OF[cur], "to_branch": BRANCH_OF[to],
            "acc_before": float(acc_before), "acc_after": float(acc_after),
            "direction": "up" if acc_after > acc_before else "down",
            "sweep_direction": "up" if f_now > f_before else "down",
            "kind": kind, "f_model_hz": f_model, "early": bool(early)}


def _jump_kind(cur: str, ended: bool, f_prev: float, f_now: float, g: Group, r_prev=None):
    """Kind of the jump that left slot ``cur`` between two frequencies (Hz), and the model's
    frequency of it (Hz): the inner-curve object's jump for the detached curve's lower
    branch and for the main curve's loss of stability, the refined fold where a main-curve
    branch ends (:func:`design.physics.hb.refine_folds` from the bracket)."""
    ic, fs = g.inner, g.scale.f_s_hz
    side = "up" if f_now > f_prev else "down"
    if cur == DETACHED_LOWER and ic is not None and side in ic.jumps:
        j = ic.jumps[side]
        return j.kind, j.Omega * fs
    if cur in (MAIN, MAIN_HIGH) and not ended and g.main_unstable is not None:
        if side == "up" and ic is not None and ic.main_jump is not None:
            return ic.main_jump.kind, ic.main_jump.Omega * fs
        return "neimark_sacker", g.main_unstable[1] * fs
    if ended and r_prev is not None:
        from ..physics.hb import refine_folds

        Om, _, ok = refine_folds(np.array([0.5 * (f_prev + f_now) / fs]), np.array([r_prev]),
                                 g.params)
        lo, hi = sorted((f_prev, f_now))
        f = float(Om[0]) * fs
        if bool(ok[0]) and lo - (hi - lo) <= f <= hi + (hi - lo):
            return "fold", f
        return "fold", None
    return ("fold" if ended else "instability"), None
