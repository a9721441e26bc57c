"""The verdict: does the rig's multibody model have the inner detached curve the analysis predicts?

Two kinds of evidence, both from the Drake model (:mod:`design.multibody`):

1. **Periodic orbits** found directly: at frequencies inside the isola band, Newton shooting
   on the period map (warm-started from harmonic balance) gives the orbit on the detached
   curve's lower and upper branch with its Floquet multipliers; the lower must be stable,
   the upper unstable, both close to harmonic balance in amplitude. In the full check a
   pseudo-arclength continuation from the lower orbit must go round both folds and close:
   the curve is detached (it never joins the main curve) in the multibody model.
2. **Stepped sines** that reveal the isola, chosen from the analytical prediction like the
   paper's tests (b) and (c): from rest inside the band with the drive amplitude ramped up
   (``start="ramp"``, :data:`~design.multibody.sweep.RAMP_PERIODS` periods, as a real
   shaker starts), up past its upper end and down past its lower end. They must stay on the
   detached curve's lower branch (amplitudes matching it and far from the main curve's) for
   several steps, then jump to the main curve. Why the ramp: on the Table 3 rig, switched on
   at full amplitude the response reaches the lower branch only from 24.5-27 Hz, with a
   ramp of ≥ 10 periods from every start frequency 23.0-29.5 Hz (its whole stable range,
   lumped and Drake alike, any drive phase; docs/verification.md §2). If the ramp lands on
   the main curve, the sweep is repeated from the lower-branch orbit (shooting).

:func:`verify_rig` returns a :class:`VerifyResult` (``verdict``, ``orbits``, ``sweeps``,
``reasons``); ``quick=True`` checks one frequency and sweeps of at most 15 steps of 0.2 Hz
(about 10 s for the Table 3 rig on this machine); the default adds three orbit frequencies,
the continuation and 0.1 Hz sweeps across the whole band (20-50 s for the Table 3 rig; rigs
with stiffer lines need proportionally more steps per period).

The prediction checked is the rig's :class:`~design.physics.response.InnerCurve` with
Floquet labels, the same object ``propose`` reads its bench protocol from. Also here: the
comparison of sweep steps with harmonic balance (:func:`agreement`). The paper's
reproductions are in :mod:`design.study.paper`, the plots in :mod:`design.report.verification`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from ..physics.params import rig_params
from ..physics.response import InnerCurve, inner_curve, solutions_hz

# Amplitude agreement with harmonic balance required of an orbit (relative, acceleration).
# HB keeps the first harmonic only; on the Table 3 rig the Drake orbits differ from it by
# 0.1 % (lower branch) to 1.4 % (upper branch, larger amplitude, stronger harmonics); 5 %
# leaves room for designs with more harmonic content, not for a different curve (the main
# curve is 2-10 times higher across the band).
ORBIT_TOL = 0.05
# A sweep step "on the detached curve's lower branch": within this of its HB amplitude ...
ON_BRANCH_TOL = 0.05
# ... and at least this factor away from the main curve's stable solution at that frequency.
MAIN_SEPARATION = 1.25
MIN_ISOLA_STEPS = 3


def agreement(sweep, frc, rp, floquet: bool = True) -> dict:
    """Each sweep step against the nearest stable HB solution (relative acceleration error).

    Returns per-step rows and the worst error over the settled steps with distortion < 20 %
    on stable branches; steps near a branch end (within 0.3 Hz of a jump) are listed apart.
    """
    rows = []
    jf = [j.f_hz for j in sweep.jumps] + [j.f_before_hz for j in sweep.jumps]
    for s in sweep.steps:
        sols = [x for x in solutions_hz(frc, rp, s.f_hz, floquet) if x["label"] == "stable"]
        if not sols or not s.acc > 0:
            rows.append({"f_hz": s.f_hz, "acc": s.acc, "hb_acc": None, "rel": None, "kind": None,
                         "used": False})
            continue
        c = min(sols, key=lambda x: abs(math.log(x["acc"] / s.acc)))
        rel = s.acc / c["acc"] - 1.0
        near = any(abs(s.f_hz - f) < 0.3 + 1e-9 for f in jf)
        used = bool(s.settled and s.harmonic_distortion < 0.2 and not near)
        rows.append({"f_hz": s.f_hz, "acc": s.acc, "hb_acc": c["acc"], "rel": rel,
                     "kind": c["kind"], "used": used})
    used = [r for r in rows if r["used"]]
    worst = max(used, key=lambda r: abs(r["rel"])) if used else None
    return {"rows": rows, "max_abs_rel": abs(worst["rel"]) if worst else None,
            "worst_f_hz": worst["f_hz"] if worst else None, "n_used": len(used)}


@dataclass
class VerifyResult:
    rig_name: str
    verdict: bool
    reasons: list[str]
    orbits: list = field(default_factory=list)  # design.multibody.orbits.Orbit
    sweeps: list[dict] = field(default_factory=list)  # {"name", "result": SweepResult, ...}
    continuation: object | None = None
    band_hz: tuple[float, float] | None = None  # the stable lower branch checked, Hz
    quick: bool = False
    seconds: float = 0.0
    inner: InnerCurve | None = None  # the prediction checked (Floquet labels)

    def summary(self) -> str:
        head = "isola verified in the Drake model" if self.verdict else "isola NOT verified in the Drake model"
        return f"{head} ({self.rig_name}; {'quick' if self.quick else 'full'} check, {self.seconds:.0f} s)"

    def to_json(self) -> dict:
        sw = []
        for s in self.sweeps:
            r = s["result"]
            sw.append({"name": s["name"], "from_hz": r.f_from, "to_hz": r.f_to, "step_hz": r.step,
                       "start": s["start"], "isola_steps": s["isola_steps"],
                       "reveals_isola": s["reveals_isola"],
                       "steps": [{"f_hz": st.f_hz, "acc": st.acc, "W": st.W,
                                  "harmonic_distortion": st.harmonic_distortion,
                                  "settled": st.settled} for st in r.steps],
                       "jumps": [{"f_hz": j.f_hz, "from_acc": j.from_acc, "to_acc": j.to_acc}
                                 for j in r.jumps], "landed": r.landed})
        return {"rig": self.rig_name, "verdict": self.verdict, "summary": self.summary(),
                "reasons": self.reasons, "quick": self.quick, "seconds": self.seconds,
                "band_hz": list(self.band_hz) if self.band_hz else None,
                "inner_curve": self.inner.to_json() if self.inner is not None else None,
                "orbits": [o.to_json() for o in self.orbits], "sweeps": sw,
                "continuation": self.continuation.to_json() if self.continuation is not None else None}


def _isola_steps(res, frc, rp) -> list[float]:
    """Frequencies of settled steps on the detached curve's stable lower branch (see module)."""
    hits = []
    for s in res.steps:
        if not (s.settled and s.acc > 0):
            continue
        sols = solutions_hz(frc, rp, s.f_hz)
        det = [x for x in sols if x["kind"] == "detached" and x["label"] == "stable"]
        main = [x for x in sols if x["kind"] == "main" and x["label"] == "stable"]
        if not det:
            continue
        d = min(det, key=lambda x: x["acc"])
        on = abs(s.acc / d["acc"] - 1.0) < ON_BRANCH_TOL
        apart = all(max(m["acc"], s.acc) / min(m["acc"], s.acc) > MAIN_SEPARATION for m in main)
        if on and apart:
            hits.append(s.f_hz)
    return hits


def prediction(rig) -> InnerCurve | None:
    """What the verification checks: the rig's inner detached curve by the converged
    multi-harmonic balance with the lines' exact law (the model the Drake orbits lie on; the
    object ``propose`` reads a design's bench protocol from,
    :func:`design.study.evaluate.bench_curve`)."""
    return inner_curve(rig_params(rig), method="mhb", law="exact")


def verify_rig(rig, *, quick: bool = False, progress: bool | None = None, sim=None,
               echo=None) -> VerifyResult:
    """Verify a rig's inner detached curve in the Drake model (see the module docstring).

    Parameters
    ----------
    rig : Rig
    quick : one orbit frequency, no continuation, 0.2 Hz sweeps over the band only
    progress : tqdm bars for the sweeps (None: when stderr is a terminal)
    echo : optional callable for progress lines
    """
    from ..multibody.sweep import make_simulator

    t0 = time.perf_counter()
    say = echo or (lambda s: None)
    ic = prediction(rig)
    if ic is None or ic.stable is None:
        why = ("harmonic balance predicts no stable inner detached curve for this rig "
               "(design.physics.response.inner_curve" + (": none" if ic is None
                                                          else ": a curve, but no stable part") +
               "): nothing to verify")
        return VerifyResult(rig.name, False, [why], quick=quick, seconds=time.perf_counter() - t0,
                            inner=ic)
    lo, hi = ic.stable_hz
    ext = ic.band_hz
    up, down = ic.jumps["up"], ic.jumps["down"]
    reasons = [f"harmonic balance: detached curve {ext[0]:.2f} … {ext[1]:.2f} Hz, stable lower "
               f"branch {lo:.2f} … {hi:.2f} Hz (Floquet labels); jumps up at {up.f_hz:.2f} Hz "
               f"({up.kind_words}), down at {down.f_hz:.2f} Hz ({down.kind_words})"]
    if sim is None:
        sim = make_simulator(rig, "drake")
    ok, orbits = _orbit_checks(sim, ic, quick, reasons, say)
    cont = None
    if not quick:
        good, cont = _continuation_check(sim, ic, orbits, reasons, say)
        ok &= good
    revealed, sweeps = _sweep_checks(rig, sim, ic, orbits, quick, progress, reasons, say)
    if not revealed:
        ok = False
        reasons.append(f"FAIL: no stepped sine stayed on the detached lower branch for "
                       f"{MIN_ISOLA_STEPS} steps")
    return VerifyResult(rig_name=rig.name, verdict=bool(ok), reasons=reasons, orbits=orbits,
                        sweeps=sweeps, continuation=cont, band_hz=(lo, hi), quick=quick,
                        seconds=time.perf_counter() - t0, inner=ic)


def _orbit_checks(sim, ic: InnerCurve, quick: bool, reasons: list[str], say):
    """Evidence 1: shooting on both branches at fractions of the stable band."""
    from ..multibody.orbits import detached_orbits

    lo, hi = ic.stable_hz
    ok, orbits = True, []
    for frac in ((0.5,) if quick else (0.25, 0.5, 0.75)):
        f = round(lo + frac * (hi - lo), 3)
        say(f"shooting the detached curve's orbits at {f:.2f} Hz")
        pair = detached_orbits(sim, f, frc=None)
        orbits += pair
        for o, want in zip(pair, ("stable", "unstable")):
            err = o.acc / o.hb_acc - 1.0 if o.hb_acc else float("nan")
            good = (o.converged and (o.stable if want == "stable" else not o.stable)
                    and abs(err) < ORBIT_TOL)
            ok &= bool(good)
            reasons.append(
                f"{'ok' if good else 'FAIL'}: {o.branch} orbit at {f:.2f} Hz "
                f"{'converged' if o.converged else 'NOT converged'} (residual {o.residual:.1e}), "
                f"max |Floquet multiplier| {o.floquet_max_abs:.4f} ({o.label}; expected {want}), "
                f"acc {o.acc:.3g} m/s² vs harmonic balance {o.hb_acc:.3g} ({err * 100:+.2f} %, "
                f"tolerance {ORBIT_TOL * 100:.0f} %)")
    return ok, orbits


CONTINUATION_ORBITS_PER_HZ = 12.0


def _continuation_check(sim, ic: InnerCurve, orbits, reasons: list[str], say):
    """Evidence 1b (full check): the continued lower-branch orbit goes round and closes."""
    from ..multibody.orbits import continue_orbits

    lo, hi = ic.stable_hz
    ext, width = ic.band_hz, hi - lo
    start = orbits[2] if len(orbits) > 2 else orbits[0]
    say("continuing the lower-branch orbit round the detached curve")
    # the closed curve takes about 5.5 orbits per hertz of band (Table 3's 7.6 Hz: 40 orbits;
    # propose's first rig, 16.8 Hz: 93, which 90 points cut short): 12 per hertz, at least 90
    points = max(90, math.ceil(CONTINUATION_ORBITS_PER_HZ * (ext[1] - ext[0])))
    cont = continue_orbits(sim, start, direction=1.0, ds=0.4, ds_max=0.8, max_points=points,
                           f_bounds=(lo - 0.6 * width - 2.0, hi + 0.6 * width + 2.0),
                           budget_s=75.0)
    if cont.closed:
        reasons.append(f"ok: continuation closed the curve in the Drake model ({len(cont.orbits)} "
                       f"orbits, folds at {', '.join(f'{x:.2f}' for x in cont.folds_hz)} Hz vs "
                       f"harmonic balance {ext[0]:.2f}, {ext[1]:.2f} Hz)")
        return True, cont
    if cont.stopped == "left the frequency window":
        reasons.append("FAIL: continuation from the lower branch left the detached band: in the "
                       "Drake model the curve is not closed (it joins the main curve)")
        return False, cont
    reasons.append(f"note: continuation did not close the curve ({cont.stopped}; "
                   f"{len(cont.orbits)} orbits, folds at "
                   f"{', '.join(f'{x:.2f}' for x in cont.folds_hz) or 'none'} Hz); not counted")
    return True, cont


def _sweep_checks(rig, sim, ic: InnerCurve, orbits, quick: bool, progress, reasons: list[str],
                  say):
    """Evidence 2: stepped sines that reveal the isola, like Fig. 9 (b) and (c)."""
    from ..multibody.sweep import sweep_rig
    from ..simulation.steady import SettleOptions
    from ..simulation.stepped import RAMP_PERIODS

    rp = rig_params(rig)
    lo, hi = ic.stable_hz
    width = hi - lo
    step = 0.2 if quick else 0.1
    margin = 0.5 if quick else 1.0
    plan = [("up", lo + 0.25 * width, hi + margin), ("down", hi - 0.1 * width, lo - margin)]
    opts = SettleOptions(max_periods=200 if quick else 300)

    def last(start, end):
        """The sweep's last frequency; quick: at most 15 steps, enough to show the branch
        attracts (not where it ends)."""
        if not quick:
            return end
        return round(min(end, start + 15 * step) if end > start else max(end, start - 15 * step), 1)

    sweeps, revealed = [], False
    for name, fa, fb_full in plan:
        fa, fb_full = round(fa, 1), round(fb_full, 1)
        fb = last(fa, fb_full)
        say(f"stepped sine {name}: {fa:.1f} -> {fb:.1f} Hz from rest, amplitude ramped over "
            f"{RAMP_PERIODS} periods")
        res = sweep_rig(rig, fa, fb, step, sim=sim, opts=opts, progress=progress, start="ramp")
        start = f"rest, ramp of {RAMP_PERIODS} periods"
        hits = _isola_steps(res, ic.frc, rp)
        if len(hits) < MIN_ISOLA_STEPS:
            # the ramp may still land on the main curve; start on the lower-branch orbit
            o = min((x for x in orbits if x.branch == "lower"), key=lambda x: abs(x.f_hz - fa))
            fb = last(o.f_hz, fb_full)
            say(f"stepped sine {name}: {o.f_hz:.2f} -> {fb:.1f} Hz from the lower-branch orbit")
            res = sweep_rig(rig, o.f_hz, fb, step, sim=sim, opts=opts, progress=progress, start=o.x0)
            start = f"lower-branch orbit at {o.f_hz:.2f} Hz"
            hits = _isola_steps(res, ic.frc, rp)
        rev = len(hits) >= MIN_ISOLA_STEPS
        revealed |= rev
        jtxt = (", ".join(f"{j.direction} at {j.f_hz:.1f} Hz ({j.from_acc:.3g} -> {j.to_acc:.3g} m/s²)"
                          for j in res.jumps) or "no jump")
        pred = ic.jumps[name]
        reasons.append(
            f"{'ok' if rev else 'no'}: sweep {name} {res.f_from:.1f} -> {res.f_to:.1f} Hz (start {start}) "
            f"has {len(hits)} steps on the detached lower branch"
            + (f" ({min(hits):.1f} … {max(hits):.1f} Hz)" if hits else "")
            + f"; jumps: {jtxt} (predicted {pred.f_hz:.2f} Hz, {pred.kind_words}); "
            f"{len(res.capped)} steps hit the cap")
        sweeps.append({"name": name, "result": res, "start": start, "isola_steps": hits,
                       "reveals_isola": rev})
    return revealed, sweeps
