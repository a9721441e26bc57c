"""Tolerance intervals: how far one rig input may stray before the isola is gone.

Changing one input x (the pre-tension stretch Δ by default) moves the dimensionless
parameters, hence both the rig's γ and the γ-interval of the inner detached curve: with
the wrapped wire, Ω0² ∝ k1 ∝ Δ while γ does not depend on Δ (see
:mod:`design.study.sensitivity`), so moving Δ slides the γ-interval past a fixed γ.
The inner detached curve exists where the isola margin m(x) > 0
(:func:`design.physics.isola.margin`: the logarithmic distance of γ to the nearer end
of the inner γ-interval, positive inside). The existence set is found in two steps:

1. a scan of m(x) on a grid (logarithmic in x, the present value on it), run through an
   executor (:mod:`design.study.executors`);
2. each change of sign between neighbours is refined by Brent's method on m(x) — or by
   bisection on "m > 0 and the rig is valid" where one neighbour is not a valid rig
   (e.g. Δ ≤ 0 or D ≤ d_m) or has no inner interval at all.

The sub-interval that holds the present value is the tolerance interval; any others
met by the scan are listed. A sub-interval narrower than the grid step can be missed:
the step is reported. When the isola still exists at an end of the scanned range, that
end is flagged open (widen ``span`` or give ``bounds``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError
from ..io import distinct_digits
from ..physics.params import rig_params
from ..rig import Rig
from .executors import map_chunks
from .inputs import model_inputs, pretension_input, resolve_input, rig_with, short_name, unit

DEFAULT_PATCH = 0.05e-3  # m: a thin plastic patch (Section 4 sets Δ with patches of known thickness)
# a patch is a shim from a film of 1 µm to a plate of 10 mm (the stretch itself stays below
# 10 % of the wire, a few mm to cm); the margins are counted in patches of this thickness
PATCH_RANGE = (1e-6, 10e-3)  # m
DEFAULT_SPAN = 4.0  # the first scan: value/4 .. value*4
MAX_SPAN = 1000.0  # the scan's widest reach: value/1000 .. value*1000
# grid points of a scan: 2001 took 25 s on one core (Table 3 rig, its extension included),
# so the cap is about 2 minutes; the ends are refined to 1e-9 whatever the grid
MAX_SCAN_POINTS = 10000


def default_param(rig: Rig) -> str:
    """The pre-tension input: ``stretch`` for a wrapped rig, ``free_length`` for direct lines."""
    return pretension_input(rig)


def scan_param(rig: Rig, param: str | None) -> str:
    """The canonical input a tolerance scan varies: ``param`` resolved, else the pre-tension."""
    return resolve_input(rig, param) if param else default_param(rig)


@dataclass(frozen=True)
class MarginModel:
    """Where a scan point's margin comes from (pluggable; picklable for executors).

    ``harmonics=None`` (the default, :data:`SINGLE_HARMONIC`): the exact γ-intervals of the
    single-harmonic balance (:func:`design.physics.isola.margin`), the fast path. An odd H
    or "auto": the converged multi-harmonic balance (:func:`design.physics.mhb_singular.
    mhb_system_intervals`) with the force ``law`` ("cubic" Eq. 4a or "exact" Eq. 3); its
    margin is the ln distance of the (equivalent) γ to the nearer end of the converged
    inner interval, which is the ln distance of F² for either law. A balance that does not
    converge raises :class:`~design.physics.mhb.BalanceNotConverged` (no number is made up).
    The band at scan points stays the single-harmonic one (``band_model``); the converged
    band at the present value is :meth:`band_at`.
    """

    harmonics: int | str | None = None
    law: str = "cubic"
    max_harmonics: int = 41

    @property
    def converged(self) -> bool:
        return self.harmonics is not None

    def describe(self) -> str:
        if not self.converged:
            return "single-harmonic balance (cubic law)"
        return f"converged balance (harmonics {self.harmonics}, {self.law} law)"

    def to_json(self) -> dict[str, Any]:
        return {"harmonics": self.harmonics, "law": self.law,
                "band_model": "single-harmonic" if self.converged else None}

    def intervals(self, r: Rig):
        """The converged :class:`~design.physics.mhb_singular.MHBIntervals` of a rig."""
        from ..physics.mhb import system_from_rig
        from ..physics.mhb_singular import mhb_system_intervals

        return mhb_system_intervals(system_from_rig(r, self.law), self.harmonics,
                                    force=r.shaker.force, max_harmonics=self.max_harmonics,
                                    outer=False)

    def margin(self, r: Rig) -> float:
        if not self.converged:
            from ..physics.isola import margin

            return float(margin(rig_params(r).dimensionless))
        return float(self.intervals(r).margin(rig_params(r).gamma))

    def band_at(self, r: Rig) -> tuple[float, float] | None:
        """The converged balance's inner detached curve's band (Hz) at the rig, or None."""
        from ..physics.response import inner_curve

        ic = inner_curve(rig_params(r), method="mhb", harmonics=self.harmonics, law=self.law,
                         max_harmonics=self.max_harmonics)
        return None if ic is None else ic.band_hz


SINGLE_HARMONIC = MarginModel()


def evaluate_point(rig: Rig, param: str, x: float, model: MarginModel | None = None) -> dict[str, Any]:
    """The isola at one value of one input: validity, margin, γ, inner γ-intervals, band.

    ``band_hz`` is the frequency range (Hz) of the inner detached curve, or None. ``model``
    (default: single-harmonic) gives the margin and the intervals (:class:`MarginModel`).
    """
    return evaluate_points([x], rig, param, model)[0]


def analysable(r: Rig) -> None:
    """InputError if the isola analysis refuses the rig's (μ, Ω0, ζ_s, ζ) (a shaker damping
    ratio below isola.ZETA_S_MIN): a scan marks that point invalid instead of stopping."""
    from ..physics.isola import check_cell

    p = rig_params(r).dimensionless
    check_cell(p.mu, p.Omega0, p.zeta_s, p.zeta)


def check_present(rig: Rig) -> None:
    """InputError naming ``shaker.damping`` when the present rig itself is not analysable:
    a tolerance interval is measured from the present value, so unlike the scan's other
    points this one cannot be merely invalid."""
    try:
        analysable(rig)
    except InputError as err:
        if err.field != "zeta_s":
            raise
        raise InputError("shaker.damping", rig.shaker.damping,
                         f"gives zeta_s = {err.value:.3g}, which {err.allowed}") from None


def invalid_point(x: float, why: str) -> dict[str, Any]:
    """A scan point where the rig is not valid (the keys of :func:`evaluate_point`)."""
    return {"x": float(x), "valid": False, "why": why, "margin": -math.inf, "gamma": None,
            "inner": [], "band_hz": None}


def isola_of_rigs(rigs) -> list[dict[str, Any]]:
    """The single-harmonic isola of each rig (keys of :func:`evaluate_point` but ``x``):
    margin, γ, inner γ-intervals and band (Hz), all rigs' folds solved in one batch."""
    from ..physics.isola import intervals_and_bands, margin_of

    rps = [rig_params(r) for r in rigs]
    out = []
    for rp, (iv, band) in zip(rps, intervals_and_bands([rp.dimensionless for rp in rps])):
        inner = [(float(a), float(b)) for a, b in iv.inner]
        m, _ = margin_of(rp.gamma, inner)
        out.append({"valid": True, "margin": float(m), "gamma": float(rp.gamma), "inner": inner,
                    "band_hz": None if band is None else (float(band[0] * rp.f_s_hz),
                                                          float(band[1] * rp.f_s_hz))})
    return out


def _evaluate_converged(r: Rig, x: float, model: MarginModel) -> dict[str, Any]:
    """:func:`evaluate_point` by the converged balance (band: single-harmonic, see model)."""
    from ..physics.isola import isola_band

    rp = rig_params(r)
    iv = model.intervals(r)
    m = float(iv.margin(rp.gamma))
    band = isola_band(rp.dimensionless) if m > 0 else None
    return {"x": float(x), "valid": True, "margin": m, "gamma": float(rp.gamma),
            "inner": [(float(a), float(b)) for a, b in iv.inner],
            "inner_force": [(float(a), float(b)) for a, b in iv.inner_force or []],
            "band_hz": None if band is None else (float(band[0] * rp.f_s_hz),
                                                  float(band[1] * rp.f_s_hz)),
            "harmonics": iv.harmonics}


def evaluate_points(xs, rig: Rig, param: str, model: MarginModel | None = None) -> list[dict[str, Any]]:
    """:func:`evaluate_point` over a chunk of values (the unit of work sent to executors);
    with the single-harmonic model in one batch (:func:`isola_of_each`)."""
    def rig_of(x):
        try:
            r = rig_with(rig, {param: x})
            analysable(r)
        except InputError as err:
            return invalid_point(x, str(err))
        return _evaluate_converged(r, x, model) if model is not None and model.converged else r

    return isola_of_each(map(float, xs), rig_of)


def isola_of_each(values, rig_of) -> list[dict[str, Any]]:
    """The scan records of ``values``: ``rig_of(x)`` is the rig at x, or the point's whole
    record (a dict: an invalid rig, or one evaluated otherwise). The rigs' isolas are
    evaluated together (:func:`isola_of_rigs`) and recorded as {"x": x, ...}."""
    out: list[dict[str, Any]] = []
    rigs, where = [], []
    for x in values:
        r = rig_of(x)
        if isinstance(r, dict):
            out.append(r)
            continue
        rigs.append(r)
        where.append(len(out))
        out.append({"x": x})
    for k, res in zip(where, isola_of_rigs(rigs)):
        out[k] |= res
    return out


def margin_at(rig: Rig, param: str, x: float, model: MarginModel | None = None) -> float:
    """The isola margin with ``param`` set to ``x``; -inf where the rig is invalid."""
    from ..physics.isola import margin

    try:
        r = rig_with(rig, {param: x})
        analysable(r)
    except InputError:
        return -math.inf
    if model is not None and model.converged:
        return model.margin(r)
    return float(margin(rig_params(r).dimensionless))


@dataclass
class ToleranceResult:
    """The existence interval of the inner detached curve in one input.

    All values in SI units of the input. ``interval`` is None when the present rig has no
    isola; ``margin_lo``/``margin_hi`` are then None too. ``open_ends`` flags ends that
    are the scanned range's limits (the isola continues beyond).
    """

    param: str  # canonical name, e.g. "attachment.stretch"
    name: str  # short name, e.g. "stretch"
    value: float
    interval: tuple[float, float] | None
    margin_lo: float | None
    margin_hi: float | None
    open_ends: tuple[bool, bool]
    other_intervals: list[tuple[float, float]]
    margin_at_value: float  # the log margin of γ at the present value
    band_hz: tuple[float, float] | None  # isola band at the present value
    scan_range: tuple[float, float]
    scan_step_rel: float  # the grid's step in ln x
    scan: list[dict[str, Any]] = field(repr=False, default_factory=list)
    patch: float | None = None  # m: patch thickness (length inputs only)
    unit: str = ""
    model: MarginModel | None = None  # None: the single-harmonic default

    @property
    def exists(self) -> bool:
        return self.interval is not None

    def summary(self) -> str:
        """One line: where the isola exists, in display units, open ends said so."""
        _, disp, scale = unit(self.param)
        if self.interval is None:
            return f"no isola at {self.name} = {self.value * scale:.4g} {disp}"
        lo, hi = (v * scale for v in self.interval)
        d = distinct_digits(lo, self.value * scale, hi)  # l0 33.99 < 34 mm said nothing
        left = (f"{self.name} down to {lo:.{d}g} {disp} (scan limit)" if self.open_ends[0]
                else f"{lo:.{d}g} {disp} < {self.name}")
        right = (f"up to {hi:.{d}g} {disp} (scan limit)" if self.open_ends[1]
                 else f"< {hi:.{d}g} {disp}")
        if self.open_ends[0]:
            return f"isola for {left}, {right}".replace(", <", ", below").replace(", up", ", and up")
        return f"isola for {left} {right}"

    def window(self, factor: float = 2.5) -> tuple[float, float]:
        """The x-range worth showing (SI): value/factor .. value·factor within the scan,
        widened to the interval's ends when they lie within a further factor of 5."""
        lo_s, hi_s = self.scan_range
        x0 = self.value
        if x0 <= 0:
            return lo_s, hi_s
        lo, hi = max(lo_s, x0 / factor), min(hi_s, x0 * factor)
        if self.interval is not None:
            a, b = self.interval
            if a >= x0 / (5 * factor):
                lo = min(lo, a / 1.1)
            if b <= x0 * 5 * factor:
                hi = max(hi, b * 1.1)
        return max(lo, lo_s), min(hi, hi_s)

    def margins_in_patches(self) -> tuple[float, float] | None:
        if self.interval is None or self.patch is None:
            return None
        return self.margin_lo / self.patch, self.margin_hi / self.patch

    def to_json(self) -> dict[str, Any]:
        mp = self.margins_in_patches()
        return {
            "param": self.param, "name": self.name, "unit": self.unit, "value": self.value,
            "interval": None if self.interval is None else list(self.interval),
            "margin_lo": self.margin_lo, "margin_hi": self.margin_hi,
            "patch": self.patch,
            "margin_lo_patches": None if mp is None else mp[0],
            "margin_hi_patches": None if mp is None else mp[1],
            "open_ends": list(self.open_ends),
            "other_intervals": [list(iv) for iv in self.other_intervals],
            "margin_at_value": self.margin_at_value,
            "band_hz": None if self.band_hz is None else list(self.band_hz),
            "scan_range": list(self.scan_range), "scan_step_rel": self.scan_step_rel,
            "scan": [{"x": s["x"], "valid": s["valid"],
                      "margin": s["margin"] if math.isfinite(s["margin"]) else None,
                      "gamma": s["gamma"], "inner": [list(iv) for iv in s["inner"]],
                      "band_hz": None if s["band_hz"] is None else list(s["band_hz"])}
                     for s in self.scan],
        } | ({} if self.model is None else {"model": self.model.to_json()})


def scan_grid(value: float, lo: float, hi: float, n: int) -> np.ndarray:
    """n points from lo to hi, logarithmic when lo > 0, with ``value`` exactly on it."""
    if lo > 0:
        g = np.geomspace(lo, hi, n)
    else:
        g = np.linspace(lo, hi, n)
    g = np.union1d(g, [value])
    return g


def _refine(f_margin, a: float, b: float, ma: float, mb: float, xtol: float) -> float:
    """The end of existence between a and b (exactly one of them has the isola)."""
    if math.isfinite(ma) and math.isfinite(mb) and ma != 0 and mb != 0:
        from scipy.optimize import brentq  # here: the CLI's parser imports this module

        return float(brentq(f_margin, a, b, xtol=xtol, rtol=4 * np.finfo(float).eps,
                            maxiter=200))
    # bisection on the predicate (an invalid rig or a missing γ-interval at one end)
    ea = ma > 0
    while abs(b - a) > xtol:
        c = 0.5 * (a + b)
        if (f_margin(c) > 0) == ea:
            a = c
        else:
            b = c
    return a if ea else b  # the end that has the isola: the interval stays inside


def existence_intervals(grid, margins, f_margin, xtol: float):
    """Maximal sub-intervals of the grid's range where the margin is positive, ends refined.

    Parameters
    ----------
    grid : increasing array of x
    margins : array
        The margin at the grid points (-inf where invalid or without an inner interval).
    f_margin : callable
        x -> margin, for the refinement (Brent's method, or bisection next to -inf).
    xtol : float
        Absolute tolerance of the ends.

    Returns
    -------
    intervals : list of (lo, hi)
    opens : list of (bool, bool)
        True where the interval runs to the grid's end (not a refined end).
    """
    grid = np.asarray(grid, dtype=float)
    m = np.asarray(margins, dtype=float)
    inside = m > 0
    intervals, opens = [], []
    i = 0
    while i < grid.size:
        if not inside[i]:
            i += 1
            continue
        j = i
        while j + 1 < grid.size and inside[j + 1]:
            j += 1
        a = grid[0] if i == 0 else _refine(f_margin, grid[i - 1], grid[i], m[i - 1], m[i], xtol)
        b = (grid[-1] if j == grid.size - 1
             else _refine(f_margin, grid[j], grid[j + 1], m[j], m[j + 1], xtol))
        intervals.append((float(a), float(b)))
        opens.append((i == 0, j == grid.size - 1))
        i = j + 1
    return intervals, opens


def check_scan_points(points) -> int:
    """--points of a scan: an integer from 5 to :data:`MAX_SCAN_POINTS`."""
    if isinstance(points, bool) or not isinstance(points, int) or not 5 <= points <= MAX_SCAN_POINTS:
        raise InputError("--points", points, f"must be an integer from 5 to {MAX_SCAN_POINTS}")
    return points


def check_span(span: float, max_span: float = MAX_SPAN) -> float:
    """--span: greater than 1 and at most ``max_span``, the limit the scan extends to."""
    if not (span > 1 and span <= max_span):
        raise InputError("--span", span, f"must be a number greater than 1 and at most "
                         f"{max_span:g} (the scan extends to value/{max_span:g} .. "
                         f"value*{max_span:g} while the isola lasts)")
    return float(span)


def check_patch(patch: float | None) -> None:
    """--patch (given in mm, here in m): within :data:`PATCH_RANGE` (None: no patches)."""
    lo, hi = PATCH_RANGE
    if patch is not None and not (math.isfinite(patch) and lo <= patch <= hi):
        raise InputError("--patch", patch * 1e3, f"must lie between {lo * 1e3:g} and {hi * 1e3:g} "
                         "mm (a patch from a film to a plate)")


def _scan_range(rig: Rig, canonical: str, x0: float, span: float, bounds,
                max_span: float = MAX_SPAN) -> tuple[float, float]:
    """The first scan's range: value/span .. value·span (1 < span <= ``max_span``, the limit
    the scan extends to), or the given bounds (checked)."""
    if bounds is None:
        check_span(span, max_span)
        if x0 == 0:
            raise InputError("--range", None, f"is required: {short_name(rig, canonical)} is zero, "
                             "so a range relative to it is empty")
        return x0 / span, x0 * span
    lo, hi = (float(v) for v in bounds)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise InputError("--range", bounds, "must be two finite numbers LO < HI")
    if not lo <= x0 <= hi:
        raise InputError("--range", bounds, f"must contain the present value {x0!r}")
    return lo, hi


def _extend_scan(grid, scan, x0: float, span: float, max_span: float, step: float, run):
    """Where the isola reaches an end of the scan, extend that side (same log step, by
    factors of ``span``) until it stops or the range reaches value/max_span .. value·max_span.
    ``run(xs)`` evaluates new points. Returns the grid and the scan, extended."""
    while True:
        inside = [s["valid"] and s["margin"] > 0 for s in scan]
        i0 = int(np.searchsorted(grid, x0))
        if not inside[i0]:
            return grid, scan
        j_lo = i0
        while j_lo > 0 and inside[j_lo - 1]:
            j_lo -= 1
        j_hi = i0
        while j_hi + 1 < len(inside) and inside[j_hi + 1]:
            j_hi += 1
        grow_lo = j_lo == 0 and grid[0] > x0 / max_span * (1 + 1e-12)
        grow_hi = j_hi == len(inside) - 1 and grid[-1] < x0 * max_span * (1 - 1e-12)
        if not (grow_lo or grow_hi):
            return grid, scan
        if grow_lo:
            new_lo = max(grid[0] / span, x0 / max_span)
            n = max(2, int(math.ceil(math.log(grid[0] / new_lo) / step)))
            ext = np.geomspace(new_lo, grid[0], n + 1)[:-1]
            scan = run(ext) + scan
            grid = np.concatenate([ext, grid])
        if grow_hi:
            new_hi = min(grid[-1] * span, x0 * max_span)
            n = max(2, int(math.ceil(math.log(new_hi / grid[-1]) / step)))
            ext = np.geomspace(grid[-1], new_hi, n + 1)[1:]
            scan = scan + run(ext)
            grid = np.concatenate([grid, ext])


def tolerance_interval(rig: Rig, param: str | None = None, *, span: float = DEFAULT_SPAN,
                       bounds: tuple[float, float] | None = None, points: int = 121,
                       extend: bool = True, max_span: float = MAX_SPAN, xtol_rel: float = 1e-9,
                       patch: float | None = DEFAULT_PATCH, executor=None,
                       chunk_size: int = 8, model: MarginModel | None = None) -> ToleranceResult:
    """Where the inner detached curve exists as one input varies, the others fixed.

    Parameters
    ----------
    rig : Rig
    param : str, optional
        A model input, bare (``stretch``, ``line_diameter``, ``force``) or qualified
        (``attachment.mass``, ``shaker.damping``); default the pre-tension (Δ for a wrapped
        rig, l0 for direct lines).
    span : float
        Scan from value/span to value·span first (ignored when ``bounds`` is given).
    extend : bool
        Where the isola reaches an end of that scan, extend the scan on that side (by
        factors of ``span``, same step) up to value/max_span .. value·max_span.
    max_span : float
        Limit of the extension; an end still inside the isola there is reported open.
    bounds : (float, float), optional
        Scan range in SI units of the input (required when its present value is zero).
    points : int
        Grid points of the scan (a sub-interval narrower than the step may be missed).
    xtol_rel : float
        Tolerance of the refined ends, relative to the present value (or to the range).
    patch : float, optional
        Patch thickness in m, to express the margins of the stretch Δ in patches.
    executor : concurrent.futures.Executor, optional
        Runs the scan's chunks (serial here by default).
    model : MarginModel, optional
        Where the margin comes from; default the single-harmonic closed form. With a
        converged model, ``band_hz`` at the present value is the converged balance's.
    """
    canonical = scan_param(rig, param)
    x0 = model_inputs(rig)[canonical]
    check_present(rig)
    lo, hi = _scan_range(rig, canonical, x0, span, bounds, max_span)
    check_scan_points(points)
    check_patch(patch)
    grid = scan_grid(x0, lo, hi, points)

    conv = model if (model is not None and model.converged) else None

    def run(xs):
        if conv is None:
            return map_chunks(evaluate_points, list(xs), rig, canonical, executor=executor,
                              chunk_size=chunk_size)
        return map_chunks(evaluate_points, list(xs), rig, canonical, conv, executor=executor,
                          chunk_size=chunk_size)

    scan = run(grid)
    step = float(np.log(hi / lo) / (points - 1)) if lo > 0 else float((hi - lo) / (points - 1))
    if extend and bounds is None and lo > 0:
        grid, scan = _extend_scan(grid, scan, x0, span, max_span, step, run)
        lo, hi = float(grid[0]), float(grid[-1])
    mvals = np.array([s["margin"] if s["valid"] else -math.inf for s in scan])
    xtol = xtol_rel * (abs(x0) if x0 != 0 else hi - lo)
    intervals, opens = existence_intervals(grid, mvals, lambda x: margin_at(rig, canonical, x, conv),
                                           xtol)
    i0 = int(np.searchsorted(grid, x0))
    containing = next((k for k, (a, b) in enumerate(intervals) if a <= x0 <= b and mvals[i0] > 0),
                      None)
    s0 = scan[i0]
    si, disp, _ = unit(canonical)
    if containing is None:
        interval, mlo, mhi, open_ends = None, None, None, (False, False)
        others = intervals
    else:
        interval = intervals[containing]
        mlo, mhi = x0 - interval[0], interval[1] - x0
        open_ends = opens[containing]
        others = [iv for k, iv in enumerate(intervals) if k != containing]
    return ToleranceResult(
        param=canonical, name=short_name(rig, canonical), value=x0, interval=interval,
        margin_lo=mlo, margin_hi=mhi, open_ends=open_ends, other_intervals=others,
        margin_at_value=float(s0["margin"]),
        band_hz=s0["band_hz"] if conv is None or interval is None else conv.band_at(rig),
        scan_range=(lo, hi), scan_step_rel=step, scan=scan,
        patch=patch if canonical == "attachment.stretch" else None, unit=si, model=conv)
