"""After a fit: is the as-built rig still in the isola region, why not, and what to change.

The as-built rig (the rig file with the fitted values) is judged by the pre-tension it
was built with, as ``tolerance`` judges a design: the interval of the stretch Δ over which
the inner detached curve exists (:func:`design.study.tolerance.tolerance_interval`; for
direct lines the free length l0) and the margins to both ends. The verdict:

* ``outside``: the as-built Δ lies outside every interval (no inner detached curve);
* ``tight``: inside, but a margin is below the catalogue's Δ tolerance (a patch seats to
  ±20 µm: ``[tolerances] stretch``), so a re-assembly may lose the isola;
* ``ok``: inside with at least that margin on both sides.

Why: each fitted input is put back to the rig file's value alone and the isola's γ-margin
(:func:`design.physics.isola.margin`, the log-distance of γ to the nearer end of the inner
γ-interval) recomputed: the change in margin that input's move made, and how far it moved.

What to change, smallest first, each with the new margins and its bench protocol (read from
the inner-curve object with the monodromy labels of the fit):

* **patches**: add or remove catalogue patches (``[[patch]]`` thickness × count, Δ =
  stretch_per_thickness × stack) to bring Δ to the middle of its interval, or as near as
  the stacks allow;
* **force**: the drive amplitude F that puts γ ∝ F² at the logarithmic middle of its inner
  interval (the isola's existence depends on F only through γ; the accelerations scale with
  F), checked against the shaker's rated force when known;
* **line**: each catalogue line (its d_w and E) at the stack that centres Δ for it.

A change is proposed when it gives both Δ-margins at least the tolerance; the table lists
every candidate with its margins, ranked by the size of the change.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

from ..errors import InputError
from ..io import distinct_digits
from ..physics.isola import gamma_intervals, margin
from ..physics.params import rig_params
from ..rig import Rig
from .inputs import model_inputs, pretension_input, rig_with, short_name, unit

PATCH_STACK_LIMIT = 6  # patches per stack considered


@dataclass
class Option:
    """One change to the as-built rig and what it gives."""

    kind: str  # "patches", "force", "line", "none"
    change: str  # in words
    size: float  # how big the change is (|ΔΔ| in m, |ln F ratio|, line: |ln d_w ratio|)
    rig: Rig | None
    delta: float | None  # Δ after the change (m)
    margin: float  # γ log-margin after the change
    delta_margins: tuple[float, float] | None  # m, to the ends of the Δ interval
    band_hz: tuple[float, float] | None
    bench: dict = field(default_factory=dict)
    ok: bool = False  # both Δ margins ≥ the tolerance

    def to_json(self) -> dict:
        return {"kind": self.kind, "change": self.change, "size": self.size,
                "delta": self.delta, "margin": self.margin,
                "delta_margins": None if self.delta_margins is None else list(self.delta_margins),
                "isola_band_hz": None if self.band_hz is None else list(self.band_hz),
                "bench_test": self.bench, "meets_tolerance": self.ok,
                "force": None if self.rig is None else self.rig.shaker.force,
                "line_diameter": None if self.rig is None else self.rig.attachment.line_diameter}


@dataclass
class Diagnosis:
    verdict: str  # "ok", "tight", "outside"
    summary: str
    margin_nominal: float
    margin_fitted: float
    delta_interval: tuple[float, float] | None
    delta_margins: tuple[float, float] | None
    tolerance: float  # m, the catalogue's Δ tolerance
    causes: list[dict]
    options: list[Option]
    proposal: Option | None
    pretension: str = "attachment.stretch"  # the input judged: stretch, or free_length (direct)

    def to_json(self) -> dict:
        return {"verdict": self.verdict, "summary": self.summary,
                "margin_nominal": self.margin_nominal, "margin_fitted": self.margin_fitted,
                "delta_interval": None if self.delta_interval is None else list(self.delta_interval),
                "delta_margins": None if self.delta_margins is None else list(self.delta_margins),
                "tolerance": self.tolerance, "causes": self.causes,
                "options": [o.to_json() for o in self.options],
                "proposal": None if self.proposal is None else self.proposal.to_json()}


def _margin(rig: Rig) -> float:
    return float(margin(rig_params(rig).dimensionless))


def _delta_interval(rig: Rig, points: int = 41):
    """(interval, (margin below, margin above), the Δ of the largest γ-margin) of the
    pre-tension input, m; a margin is inf at an open end (the isola persists to the end of
    the scan, Δ → 0 for a slacker line). Interval and margins None outside."""
    from .tolerance import tolerance_interval

    res = tolerance_interval(rig, pretension_input(rig), points=points)
    best = max((s for s in res.scan if s["valid"]), key=lambda s: s["margin"], default=None)
    x_best = None if best is None or best["margin"] <= 0 else best["x"]
    if res.interval is None:
        near = min(res.other_intervals, key=lambda iv: min(abs(res.value - iv[0]),
                                                           abs(res.value - iv[1])),
                   default=None)
        if near is not None:  # an end at the scan's end is open
            lo, hi = res.scan_range
            near = (0.0 if near[0] <= lo * (1 + 1e-9) else near[0],
                    math.inf if near[1] >= hi * (1 - 1e-9) else near[1])
        return near, None, x_best
    lo_open, hi_open = res.open_ends
    dm = (math.inf if lo_open else res.margin_lo, math.inf if hi_open else res.margin_hi)
    return res.interval, dm, x_best


def _bench(rig: Rig) -> tuple[dict, tuple[float, float] | None]:
    """The bench protocol (propose's shape) and the isola band, from the inner-curve object
    with the monodromy labels (exact law)."""
    from ..physics.response import Scale
    from .inputs import model_inputs as mi
    from .stepmodel import MonodromyLabels

    rp = rig_params(rig)
    ic, _ = MonodromyLabels(rig, "exact").boundaries(rp.dimensionless, Scale.of(rp), mi(rig))
    if ic is None:
        return {}, None
    band = ic.band_hz
    if ic.stable is None:
        return {}, band
    up, down = ic.jumps["up"], ic.jumps["down"]
    f0 = ic.start_hz
    bench = {"start_hz": f0, "step_hz": 0.1, "stability_method": ic.method,
             "acc_start": ic.acc_start, "acc_main_start": ic.acc_main_start,
             "tests": [{"name": "up (paper test b)", "from_hz": f0, "to_hz": round(up.f_hz + 2.0, 1),
                        "direction": "up", "jump_hz": up.f_hz, "jump_kind": up.kind,
                        "acc_before": up.acc_before, "acc_after": up.acc_after},
                       {"name": "down (paper test c)", "from_hz": f0,
                        "to_hz": round(max(down.f_hz - 2.0, 0.1), 1), "direction": "down",
                        "jump_hz": down.f_hz, "jump_kind": down.kind,
                        "acc_before": down.acc_before, "acc_after": down.acc_after}],
             "initial_state": "rest, then ramp the drive amplitude up over at least 10 periods "
                              "(50 recommended) at the start frequency"}
    return bench, band


def _option(kind: str, change: str, size: float, rig: Rig | None, tol: float) -> Option:
    if rig is None:
        return Option(kind, change, size, None, None, -math.inf, None, None)
    m = _margin(rig)
    iv, dm, _ = _delta_interval(rig) if m > 0 else (None, None, None)
    bench, band = _bench(rig) if m > 0 else ({}, None)
    ok = dm is not None and min(dm) >= tol
    d = model_inputs(rig)[pretension_input(rig)]
    return Option(kind, change, size, rig, d, m, dm, band, bench, ok)


def _stacks(cat) -> list[tuple[float, str]]:
    """Every patch stack the catalogue allows (thickness m, description), thinnest first."""
    parts = [(p.thickness, p.name, p.count) for p in cat.patches]
    out = {0.0: "no patch"}
    ranges = [range(c + 1) for _, _, c in parts]
    for counts in itertools.product(*ranges):
        if sum(counts) > PATCH_STACK_LIMIT:
            continue
        t = sum(n * p[0] for n, p in zip(counts, parts))
        key = round(t, 12)
        if key not in out:
            out[key] = " + ".join(f"{n} × {p[1]}" for n, p in zip(counts, parts) if n)
    return sorted(out.items())


def _patch_options(fitted: Rig, cat, iv, x_best, tol: float) -> list[Option]:
    """Patch stacks added or removed: the smallest change that gives both Δ-margins the
    tolerance, and the one nearest the Δ of the largest γ-margin (the most robust)."""
    if fitted.attachment.form != "wrapped" or iv is None:
        return []
    per = cat.attachment.stretch_per_thickness
    d0 = fitted.attachment.stretch
    lo, hi = iv[0] + tol, iv[1] - tol
    cands = []
    for t, words in _stacks(cat):
        if t == 0:
            continue
        for sign, verb in ((+1, "add"), (-1, "remove")):
            d = d0 + sign * per * t
            if d > 0:
                cands.append((d, f"{verb} {words} (Δ {'+' if sign > 0 else '-'}{per * t * 1e3:.3g} mm)"))
    chosen = {}
    inside = [c for c in cands if lo <= c[0] <= hi]
    if inside:
        chosen["smallest"] = min(inside, key=lambda c: abs(c[0] - d0))
    if x_best is not None and cands:
        chosen["centred"] = min(cands, key=lambda c: abs(c[0] - x_best))
    out, seen = [], set()
    for d, words in chosen.values():
        if d in seen:
            continue
        seen.add(d)
        try:
            r = rig_with(fitted, {"attachment.stretch": d})
        except InputError:
            continue
        out.append(_option("patches", words, abs(d - d0), r, tol))
    return out


def _force_option(fitted: Rig, shaker_rating: float | None, tol: float) -> list[Option]:
    """F that puts γ at the logarithmic middle of its nearest inner interval."""
    p = rig_params(fitted).dimensionless
    ivs = gamma_intervals(p.mu, p.Omega0, p.zeta_s, p.zeta).inner
    if not ivs:
        return []
    g = p.gamma
    lo, hi = min(ivs, key=lambda iv: 0.0 if iv[0] <= g <= iv[1] else
                 min(abs(math.log(g / iv[0])), abs(math.log(g / iv[1]))))
    g_star = math.sqrt(lo * hi)
    F0 = fitted.shaker.force
    F = F0 * math.sqrt(g_star / g)
    words = f"set the force amplitude F to {F:.3g} N (from {F0:.3g} N; γ ∝ F²)"
    if shaker_rating is not None and F > shaker_rating:
        words += f"; above the shaker's rated {shaker_rating:.3g} N"
    try:
        r = rig_with(fitted, {"shaker.force": F})
    except InputError:
        return []
    return [_option("force", words, abs(math.log(F / F0)), r, tol)]


def _line_options(fitted: Rig, cat, tol: float) -> list[Option]:
    """Each other catalogue line, with Δ re-centred by the stack nearest the middle."""
    if fitted.attachment.form != "wrapped":
        return []
    a = fitted.attachment
    out = []
    for line in cat.lines:
        if abs(line.diameter - a.line_diameter) < 1e-9 and abs(line.modulus - a.line_modulus) < 1:
            continue
        try:
            r = rig_with(fitted, {"attachment.line_diameter": line.diameter,
                                  "attachment.line_modulus": line.modulus})
        except InputError:
            continue
        iv, _, x_best = _delta_interval(r)
        words = f"change the line to {line.name}"
        if iv is not None and x_best is not None:
            target = x_best
            per = cat.attachment.stretch_per_thickness
            stacks = _stacks(cat)
            # the stack under the wire now: the as-built Δ is set by it (Δ = per × stack)
            t, sw = min(stacks, key=lambda s: abs(per * s[0] - target))
            try:
                r = rig_with(r, {"attachment.stretch": max(per * t, 1e-6)})
                words += f" with {sw} (Δ {per * t * 1e3:.3g} mm)"
            except InputError:
                pass
        out.append(_option("line", words, abs(math.log(line.diameter / a.line_diameter)), r, tol))
    return out


def _causes(nominal: Rig, fitted: Rig, names: list[str]) -> list[dict]:
    """Each fitted input back at the rig file's value alone: its share of the margin change."""
    v_fit = model_inputs(fitted)
    v_nom = model_inputs(nominal)
    m_fit = _margin(fitted)
    out = []
    for n in names:
        try:
            back = rig_with(fitted, {n: v_nom[n]})
            m_back = _margin(back)
        except InputError:
            m_back = math.nan
        _, disp, scale = unit(n)
        out.append({"param": n, "name": short_name(nominal, n), "nominal": v_nom[n],
                    "fitted": v_fit[n], "moved": v_fit[n] - v_nom[n],
                    "moved_rel": v_fit[n] / v_nom[n] - 1 if v_nom[n] else None,
                    "margin_change": m_fit - m_back if math.isfinite(m_back) else None,
                    "unit": disp, "scale": scale})
    return sorted(out, key=lambda c: -abs(c["margin_change"] or 0.0))


def diagnose(nominal: Rig, fitted: Rig, names: list[str], catalogue=None,
             shaker_rating: float | None = None) -> Diagnosis:
    """The verdict on the as-built rig, its causes and the changes that restore the margin
    (module docstring). ``names``: the fitted inputs (canonical)."""
    from .catalogue import load_catalogue

    cat = catalogue if catalogue is not None else load_catalogue()
    tol = cat.tolerances.stretch
    m_nom, m_fit = _margin(nominal), _margin(fitted)
    iv, dm, x_best = _delta_interval(fitted)
    if dm is None:
        verdict = "outside"
    elif min(dm) < tol:
        verdict = "tight"
    else:
        verdict = "ok"
    causes = _causes(nominal, fitted, names)
    options: list[Option] = []
    if verdict != "ok":
        options += _patch_options(fitted, cat, iv, x_best, tol)
        options += _force_option(fitted, shaker_rating, tol)
        options += _line_options(fitted, cat, tol)
    options.sort(key=lambda o: (not o.ok, {"patches": 0, "force": 1, "line": 2}.get(o.kind, 3),
                                o.size))
    options = [o for o in options if o.rig is not None]
    proposal = next((o for o in options if o.ok), None)
    return Diagnosis(verdict, _summary(verdict, fitted, iv, dm, tol, causes, proposal),
                     m_nom, m_fit, iv, dm, tol, causes, options, proposal,
                     pretension_input(fitted))


def _summary(verdict, fitted, iv, dm, tol, causes, proposal) -> str:
    n = pretension_input(fitted)
    _, disp, sc = unit(n)
    v = model_inputs(fitted)[n]
    def m(x, end):
        # an open end is no end: "margin none" read as no margin at all
        return (f"no {end} end (the isola persists to the end of the scan)" if not math.isfinite(x)
                else f"margin to the {end} end of its interval {x * sc:.3g} {disp}")

    if verdict == "ok":
        s = (f"the as-built rig keeps the isola: {short_name(fitted, n)} = {v * sc:.4g} {disp}; "
             f"{m(dm[0], 'lower')}; {m(dm[1], 'upper')} (tolerance {tol * sc:.3g} {disp})")
    elif verdict == "tight":
        s = (f"the as-built rig has the isola but a margin of only {min(dm) * sc:.3g} {disp} "
             f"(below the tolerance of {tol * sc:.3g} {disp})")
    else:
        where = ""
        if iv is not None:
            a = "0" if iv[0] == 0 else f"{iv[0] * sc:.4g}"
            b = "beyond the scan" if not math.isfinite(iv[1]) else f"{iv[1] * sc:.4g}"
            where = f"; the isola exists for {a}-{b} {disp}"
        s = f"the as-built rig has no inner detached curve at {short_name(fitted, n)} = {v * sc:.4g} {disp}{where}"
    top = [c for c in causes if c["margin_change"]]
    if top and verdict != "ok":
        c = top[0]
        a, b = c["nominal"] * c["scale"], c["fitted"] * c["scale"]
        d = distinct_digits(a, b)  # a free length moved by 2 µm read "34 to 34 mm"
        s += (f"; the largest cause: {c['name']} moved from {a:.{d}g} to {b:.{d}g} {c['unit']} "
              f"(γ-margin change {c['margin_change']:+.3g})")
    if verdict != "ok":
        s += "; proposed: " + (proposal.change if proposal else "no catalogue change meets the "
                                "tolerance (see the options)")
    return s


__all__ = ["Diagnosis", "Option", "diagnose"]
