"""Proposals as the lab receives them: the rig file, the parts, the bench test, the JSON.

Everything here reads a :class:`design.study.search.SearchResult`: :func:`result_dict` is
the whole answer of ``isola-rig propose`` as plain JSON values (SI; frequencies in Hz);
:func:`bench_test` the stepped-sine protocol that reveals a proposal's isola, read from its
inner detached curve with Floquet labels (the same object ``verify`` checks);
:func:`run_verification` the Drake verification of proposal 1.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

from ..physics.response import STEP_HZ
from ..rig import Geometry, Materials, Rig, Shaker, rig_to_toml, wrapped_attachment
from ..simulation.stepped import RAMP_PERIODS
from . import constraints as cons
from .converged import MODEL_DELTA
from .evaluate import Evaluation
from .limits import CONSTRAINTS
from .search import SearchResult


def design_rig(ev: Evaluation, res: SearchResult, name: str) -> Rig:
    """The rig file of a design (the container's mass is in the shaker's m_s)."""
    x, sh, cat = ev.x, res.shaker.shaker, res.catalogue
    shaker = Shaker(mass=x["m_s"], stiffness=sh.stiffness, damping=sh.damping, force=sh.force)
    att = wrapped_attachment(container_diameter=x["D"], tube_diameter=x["d_m"],
                             line_diameter=x["d_w"], line_modulus=x["E"], stretch=x["delta"],
                             mass=x["m"], pairs=cat.attachment.pairs, damping=x["c1"])
    geo = Geometry(tube_length=x["tube_length"], com_offset=x["com_offset"],
                   plane_spacing=x["plane_spacing"], shaker_axis=cat.attachment.shaker_axis,
                   gravity=cat.attachment.gravity)
    return Rig(shaker=shaker, attachment=att, geometry=geo, name=name,
               materials=design_materials(ev, res))


def design_materials(ev: Evaluation, res: SearchResult) -> Materials:
    """What a design's parts are made of (the rig file's [materials], so that ``drift`` and
    ``tolerance --param temperature`` on the file see the room ``propose`` saw): each part's
    catalogue material, else the catalogue's default for its role."""
    if res.room is not None:
        return Materials(**res.room.materials_of(ev.index))
    from .environment import EnvironmentBox

    s, i = res.space, ev.index
    box = getattr(res.catalogue, "environment", None) or EnvironmentBox()
    return Materials(line=getattr(s.lines[s.li[i]], "material", None) or box.line_material,
                     container=(getattr(s.containers[s.ci[i]], "material", None)
                                or box.container_material),
                     tube=getattr(s.masses[s.mi[i]].tube, "material", None) or box.tube_material)


def parts(ev: Evaluation, res: SearchResult) -> dict[str, str]:
    """Names of the catalogue parts of a design (continuous variables by value)."""
    s = res.space
    i = ev.index
    out = {"container": s.containers[s.ci[i]].name, "line": s.lines[s.li[i]].name,
           "patches": s.stacks[s.si[i]].describe(), "suspended": s.masses[s.mi[i]].describe()}
    x = ev.x
    r = res.catalogue.ranges
    if r.container_diameter is not None:
        out["container"] = f"container D = {x['D'] * 1e3:.2f} mm"
    if r.line_diameter is not None:
        out["line"] = f"line d_w = {x['d_w'] * 1e3:.3f} mm"
    if r.stretch is not None:
        out["patches"] = f"Δ = {x['delta'] * 1e3:.3f} mm"
    if r.mass is not None:
        out["suspended"] = f"m = {x['m'] * 1e3:.2f} g"
    return out


BENCH_LOGIC = (
    "The inner detached curve lies below the main curve. Inside its band the stable states are "
    "the main curve's high-amplitude branch and the detached curve's lower branch (its upper "
    "branch is unstable). Started from rest with the drive amplitude ramped up smoothly (over "
    "at least 10 drive periods, 50 recommended), the response settles on the low-amplitude "
    "state, the detached curve's lower branch, as in the paper's tests (b) and (c); switching "
    "the full force on at once can throw it onto the main curve instead (measured on the "
    "Table 3 rig in Drake and Eq. (1): docs/verification.md, section 2). A sweep "
    "begun below the band climbs the main curve and never enters the isola (test a). Stepping "
    "the frequency, the response follows the lower branch while it is stable and jumps up to "
    "the main curve where the branch ends: at its fold with the unstable upper branch, or where "
    "it loses stability to a quasi-periodic motion (Neimark-Sacker point). The start is the "
    "middle of the stable lower branch, the farthest from both jumps, so that tolerances that "
    "shift the curve leave it inside.")


def bench_test(ev: Evaluation) -> dict[str, Any]:
    """The stepped-sine tests that reveal the isola, read from the design's inner detached
    curve (:class:`design.physics.response.InnerCurve`, Floquet labels for a proposal).

    The inner detached curve lies below the main curve. At the start frequency the stable
    states are the main curve's high-amplitude branch and the detached curve's lower
    branch; a start from rest with the drive amplitude ramped up over ≥ 10 periods settles on
    the low-amplitude one — which is how the paper found it (Section 4, tests b and c); a
    full-amplitude switch-on can land on the main curve — whereas a sweep begun below the
    band climbs the main curve and never enters the isola (test a). From the start the
    state follows the lower branch while it is stable and jumps up to the main curve where
    the branch ends: at its fold with the detached curve's unstable upper branch, or where
    it loses stability to a quasi-periodic motion (Neimark–Sacker point).
    """
    ic = ev.inner
    if ic is None or ic.stable is None:
        return {}
    f0 = ic.start_hz
    up, down = ic.jumps["up"], ic.jumps["down"]
    return {
        "start_hz": f0,
        "step_hz": STEP_HZ,
        "initial_state": ("rest, then ramp the drive amplitude up smoothly over at least 10 drive "
                          "periods (50 recommended) at the start frequency"),
        "ramp_periods": RAMP_PERIODS,
        "expect_branch": "lower branch of the inner detached curve",
        "stability_method": ic.method,
        "acc_start": ic.acc_start,
        "acc_main_start": ic.acc_main_start,
        "tests": [
            {"name": "up (paper test b)", "from_hz": f0, "to_hz": round(up.f_hz + 2.0, 1),
             "direction": "up", "jump_hz": up.f_hz, "jump_kind": up.kind,
             "acc_before": up.acc_before, "acc_after": up.acc_after},
            {"name": "down (paper test c)", "from_hz": f0, "to_hz": round(max(down.f_hz - 2.0, 0.1), 1),
             "direction": "down", "jump_hz": down.f_hz, "jump_kind": down.kind,
             "acc_before": down.acc_before, "acc_after": down.acc_after},
        ],
        "control": "a sweep up from the bottom of the band, from rest, follows the main curve "
                   "and does not show the detached curve (paper test a)",
        "why": BENCH_LOGIC,
    }


def main_sweep_up(ev: Evaluation) -> dict[str, Any] | None:
    """Paper test (a): from rest below the band, stepping up, the state climbs the main
    curve; where its stable run ends the response jumps down. None if not found."""
    j = None if ev.inner is None else ev.inner.main_jump
    return None if j is None else {"jump_hz": j.f_hz, "end": j.kind}


def _f(v):
    return None if v is None or not math.isfinite(v) else float(v)


def _room_of_proposal(ev: Evaluation, res: SearchResult, rig: Rig) -> dict[str, Any] | None:
    """The worst case's room information with the wait after assembly for the relaxation
    (:func:`design.study.room.relaxation_wait`)."""
    info = ev.worst.room
    if info is None or res.room is None:
        return info
    from .environment import DriftMaterials, load_materials
    from .room import relaxation_wait

    mats = res.catalogue.materials or load_materials()
    names = res.room.materials_of(ev.index)
    dm = DriftMaterials(line=mats[names["line"]], container=mats[names["container"]],
                        tube=mats[names["tube"]])
    return {**info, "relaxation": relaxation_wait(rig, dm, res.room.box, STEP_HZ)}


def proposal_dict(ev: Evaluation, res: SearchResult, rank: int) -> dict[str, Any]:
    """A proposal as plain JSON values (SI; frequencies in Hz)."""
    x = ev.x
    rig = design_rig(ev, res, name=f"proposal-{rank}")
    ic = ev.inner
    b_name, b_util = ev.binding
    lo, hi = ev.interval
    # γ ∝ F²: the force amplitude that would put γ at the centre of its interval (a knob
    # the bench has: the amplifier's gain in current mode)
    f_centre = res.shaker.shaker.force * math.sqrt(math.sqrt(lo * hi) / x["gamma"])
    mx = ev.maxima or {}
    T_max = float(cons.line_tension(x["k"], x["l"], x["l0"], mx.get("z_max", 0.0)))
    return {
        "rank": rank,
        "parts": parts(ev, res),
        "D": x["D"], "d_w": x["d_w"], "delta": x["delta"], "m": x["m"],
        "d_m": x["d_m"], "E": x["E"], "m_s": x["m_s"], "c1": x["c1"],
        "pairs": res.catalogue.attachment.pairs, "breaking_load": x["breaking_load"],
        "l": x["l"], "l0": x["l0"], "k": x["k"], "k1": x["k1"], "k3": x["k3"], "T0": x["T0"],
        "mu": x["mu"], "Omega0": x["Omega0"], "gamma": x["gamma"], "zeta_s": x["zeta_s"],
        "zeta": x["zeta"], "f_s_hz": x["f_s_hz"],
        "gamma_interval": [lo, hi],
        "margin": ev.margin,
        "worst_case_margin": ev.robust_margin,
        "margin_converged": ev.converged.margin if ev.converged is not None else None,
        "worst_case_margin_converged": ev.converged.worst if ev.converged is not None else None,
        "converged": ev.converged.to_json() if ev.converged is not None else None,
        "worst_case": {"inputs": ev.worst.corner, "end": ev.worst.end,
                       "evaluations": ev.worst.evaluations,
                       "room_state": (ev.worst.room or {}).get("state")},
        # the worst margin over tolerances and the environment box together (= the worst
        # case above), and the largest change of the effective Δ over the box (m)
        "margin_environment": ev.robust_margin,
        "delta_drift": (ev.worst.room or {}).get("delta_drift", 0.0),
        "delta_drift_fraction": (ev.worst.room or {}).get("delta_drift_fraction", 0.0),
        "environment": _room_of_proposal(ev, res, rig),
        # the bench protocol's curve (the converged balance), else the screen's fold band
        "isola_band_hz": (list(ic.band_hz) if ic is not None and ic.band_hz
                          else list(ev.isola_band_hz) if ev.isola_band_hz else None),
        "stable_lower_branch_hz": list(ic.stable_hz) if ic and ic.stable_hz else None,
        "jump_frequencies_hz": ({k: j.f_hz for k, j in ic.jumps.items()}
                                if ic and ic.jumps else None),
        "acceleration_gap": _f(ic.gap if ic else None),
        "inner_curve": ic.to_json() if ic else None,
        "bench_test": bench_test(ev),
        "main_sweep_up": main_sweep_up(ev),
        "z_max": mx.get("z_max"), "xs_max": mx.get("xs_max"),
        "line_tension_max": T_max,
        "wobble_hz": x["wobble_hz"], "wobble_mode": x["wobble_mode"],
        "force_for_centred_gamma": f_centre,
        "utilisation": {k: _f(v) for k, v in ev.utilisation.items()},
        "binding": {"name": b_name, "utilisation": _f(b_util), "limit": CONSTRAINTS.get(b_name, b_name)},
        "rig_name": rig.name,
        "rig_toml": rig_to_toml(rig),
        "rig_file": None,
    }


def result_dict(res: SearchResult) -> dict[str, Any]:
    """The whole answer as plain JSON values."""
    cat, sh = res.catalogue, res.shaker
    props = [proposal_dict(ev, res, k + 1) for k, ev in enumerate(res.best)]
    return {
        "objective": ("screen and search by the single-harmonic balance, then rank the designs "
                      "within " f"{MODEL_DELTA:g} of the best by the worst-case isola margin of the "
                      "converged multi-harmonic balance with the lines' exact law over the build "
                      "tolerances" +
                      ("" if res.room is None else " and the environment box") + " (ln units); "
                      "detectability (isola inside the band, stable lower branch >= "
                      f"{cat.limits.min_isola_band} Hz, acceleration gap >= {cat.limits.min_gap}) "
                      "and every limit are constraints"),
        "shaker": {"name": sh.name, **asdict(sh.shaker), "rated_force": sh.rated_force,
                   "stroke": sh.stroke},
        "catalogue": cat.name,
        "limits": asdict(cat.limits),
        "tolerances": asdict(cat.tolerances),
        "environment": {**cat.environment.to_json(), "drifts": res.room is not None},
        "room_needed": res.room_needed,
        "search": {**res.counts, "screened_out": res.screened_out,
                   "rejected_with_better_margin": res.rejected_better,
                   "exhaustive": res.exhaustive, "refined": res.refined,
                   "model_delta": MODEL_DELTA, "model_shift_max": res.model_shift,
                   "dropped": [{"index": ev.index, "why": why} for ev, why in res.dropped],
                   "continuous": list(cat.ranges.continuous)},
        "constraints": CONSTRAINTS,
        "proposals": props,
    }


def run_verification(res: SearchResult, echo=print, quick: bool = False) -> dict:
    """Run the Drake verification on proposal 1 (``quick``: the quick check) and return its
    JSON-able result."""
    from ..multibody.modes import rig_modes
    from .verify import verify_rig

    ev = res.best[0]
    rig = design_rig(ev, res, name="proposal-1")
    # the analytic wobble estimate against Drake's linearised modes
    drake = rig_modes(rig, gravity=True)
    wob = [m.f_hz for m in drake.modes if m.label in ("lateral", "tilt/wobble")]
    modes = {"analytic_wobble_hz": ev.x["wobble_hz"], "analytic_wobble_mode": ev.x["wobble_mode"],
             "drake_wobble_hz": min(wob) if wob else None,
             "drake_modes": [m.to_json() for m in drake.modes]}
    if wob:
        echo(f"  lowest tilt/lateral mode: {min(wob):.1f} Hz in Drake (with gravity), "
             f"{ev.x['wobble_hz']:.1f} Hz estimated")
    out = verify_rig(rig, quick=quick)
    echo(f"  {out.summary()}")
    return {"summary": out.summary(), "result": out.to_json(), "modes": modes}
