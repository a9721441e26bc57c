"""`isola-rig drift`: the isola's band and jumps as the room drifts and the lines relax."""

from __future__ import annotations

import math

import numpy as np

from . import _common as c
from ._room import add_room_arguments, room_from_args
from ..errors import InputError
from ..study.environment import MAX_HOURS

HELP = "the isola's band and jumps (Hz) against room temperature, humidity and time since assembly"
DESCRIPTION = HELP + """

The pre-tension of the lines is a displacement of a fraction of a millimetre: the room's
temperature and humidity and the lines' relaxation at fixed stretch move it
(docs/environment.md). Over the environment box (from --catalogue, default the shipped one:
±2 K, ±10 %RH, a 3 h test 1 h after assembly; each flag overrides it) this maps the isola's
band and the stepped-sine test's predicted jumps (slow-flow labels of the inner detached
curve) against ΔT and hours since assembly, and the band against ΔRH, and says

* when to run the test after assembly: the earliest start at which the lines' relaxation
  moves the jumps by less than one 0.1 Hz step over the test's duration (bisection in
  log time on the inner curves themselves, room at its state at assembly);
* how still the room must be: the ΔT and ΔRH at which the jumps move by one step, and the
  ΔT and ΔRH (from assembly, at the test's start) over which the isola survives at all;
* whether the box keeps the lines tight and the isola (worst margin over the box).

Units: K, %RH, h, Hz, mm on the terminal; JSON in SI (m) with K, %RH, h and Hz.
JSON keys: temperatures_K, hours, humidities_pct, band_lo_hz, band_hi_hz, jump_up_hz,
jump_down_hz, margin, delta_m, slack (2-D [temperature][hours]), *_humidity (1-D), box,
materials, summary (start_hz, jumps_hz, wait_h, room_for_one_step, survives, worst).

examples:
  isola-rig drift models/table3.toml --plot drift.png
  isola-rig drift models/table3.toml --line-material pvdf --temperature 1 --humidity 2 --json drift.json"""

JUMP_POINTS = 800  # FRC grid of the slow-flow inner curve per room state (jumps are refined)


def add_arguments(p):
    c.add_rig(p)
    add_room_arguments(p, box=True)
    g = p.add_argument_group("the map")
    g.add_argument("--temperatures", type=int, default=25, metavar="N",
                   help="ΔT points over ±max(5 K, 2.5 × the box) (default 25)")
    g.add_argument("--times", type=int, default=15, metavar="N",
                   help="hours points, log-spaced from the end of the assembly to 3 × the end "
                        "of the test (default 15)")
    c.add_outputs(p)


def slow_flow_jumps(rig):
    """The stepped-sine jumps (Hz) of a rig: its inner detached curve's, slow-flow labels."""
    from ..physics.params import rig_params
    from ..physics.response import inner_curve

    ic = inner_curve(rig_params(rig), method="slow_flow", points=JUMP_POINTS)
    if ic is None or not ic.jumps:
        return None
    return ic.jumps["up"].f_hz, ic.jumps["down"].f_hz


def _jumps_at(rig, materials, box, s):
    from ..study.environment import effective_rig

    e = effective_rig(rig, s, materials, reference=box.reference)
    return None if e.slack else slow_flow_jumps(e.rig)


def _shift(rig, materials, box, t: float) -> float | None:
    """How far the jumps move (Hz, the larger of up and down) over a test of the box's
    duration started ``t`` h after assembly, the room at its state at assembly."""
    from ..study.environment import EnvState

    a = _jumps_at(rig, materials, box, EnvState(0.0, 0.0, t))
    b = _jumps_at(rig, materials, box, EnvState(0.0, 0.0, t + box.duration))
    if a is None or b is None:
        return None
    return max(abs(b[0] - a[0]), abs(b[1] - a[1]))


WAIT_MAX_H = MAX_HOURS  # the box's own horizon (design.study.environment)


def wait_time(rig, materials, box, step: float, at_settle: float | None) -> float | None:
    """The earliest start (h after assembly, not before ``box.settle``) at which the jumps
    move by less than ``step`` over the test: bisection in log t (the relaxation law is
    linear in log t, so the shift falls with the start time). None if not by 1000 h."""
    t0 = max(box.settle, box.reference)
    if at_settle is not None and at_settle < step:
        return t0
    lo, hi = math.log(t0), math.log(WAIT_MAX_H)
    s_hi = _shift(rig, materials, box, WAIT_MAX_H)
    if s_hi is None or s_hi >= step:
        return None
    for _ in range(14):  # to 0.05 % in t
        mid = 0.5 * (lo + hi)
        sm = _shift(rig, materials, box, math.exp(mid))
        lo, hi = (lo, mid) if (sm is not None and sm < step) else (mid, hi)
    return math.exp(hi)


def summary(rig, dm, materials, box) -> dict:
    """When to test and how still the room must be (module docstring), from the map and a
    few extra inner curves (central differences of the jumps at the test's start)."""
    from ..physics.response import STEP_HZ
    from ..study.environment import EnvState, environment_interval, worst_over_environment

    t0 = box.settle
    base = EnvState(0.0, 0.0, t0)
    j0 = _jumps_at(rig, materials, box, base)
    out: dict = {"step_hz": STEP_HZ, "at": base.to_json(),
                 "jumps_hz": None if j0 is None else {"up": j0[0], "down": j0[1]}}
    # how still: the jumps' slopes per K and per %RH (central differences, 0.05 K / %RH)
    slopes = {}
    for name, h, mk in (("temperature", 0.05, lambda v: EnvState(v, 0.0, t0)),
                        ("humidity", 0.05, lambda v: EnvState(0.0, v, t0))):
        a, b = _jumps_at(rig, materials, box, mk(h)), _jumps_at(rig, materials, box, mk(-h))
        if a is None or b is None:
            slopes[name] = None
            continue
        d = max(abs(a[0] - b[0]), abs(a[1] - b[1])) / (2 * h)
        slopes[name] = {"hz_per_unit": d, "one_step": STEP_HZ / d if d > 0 else math.inf}
    out["room_for_one_step"] = slopes
    # when to test: the jumps' shift over the test's duration against the start time
    i0 = int(np.argmin(np.abs(dm.temperatures)))
    H = dm.hours
    lnH = np.log(H)
    shift = []
    for t in H:
        t_end = t + box.duration
        if t_end > H[-1]:
            shift.append(math.nan)
            continue
        d = 0.0
        for arr in (dm.jump_up[i0], dm.jump_down[i0]):
            ok = np.isfinite(arr)
            if ok.sum() < 2:
                d = math.nan
                break
            f = np.interp([math.log(t), math.log(t_end)], lnH[ok], arr[ok])
            d = max(d, abs(f[1] - f[0]))
        shift.append(d)
    shift = np.array(shift)
    at_settle = _shift(rig, materials, box, t0)
    out["relaxation"] = {"hours": H.tolist(), "shift_over_test_hz": [
        None if not math.isfinite(v) else float(v) for v in shift],
        "shift_at_settle_hz": at_settle}
    out["wait_h"] = wait_time(rig, materials, box, STEP_HZ, at_settle)
    # where the isola survives at the test's start, and over the whole box
    surv = {}
    for name in ("temperature", "humidity"):
        r = environment_interval(rig, name, materials, box, points=61)
        surv[name] = None if r.interval is None else {"interval": list(r.interval),
                                                      "open_ends": list(r.open_ends)}
    out["survives"] = surv
    out["worst"] = worst_over_environment(rig, materials, box).to_json()
    return out


def _print(rig, s, box, materials) -> None:
    w = s["worst"]
    c.echo(f"rig {rig.name}: line {materials.line.name}, container {materials.container.name}; "
           f"room box ±{box.temperature:g} K, ±{box.humidity:g} %RH at {box.assembly_humidity:g} "
           f"%RH, test {box.hours[0]:g}-{box.hours[1]:g} h after assembly")
    j = s["jumps_hz"]
    if j:
        c.echo(f"  at the test's start: jumps up {j['up']:.2f} Hz / down {j['down']:.2f} Hz")
    else:
        c.echo("  at the test's start: no inner detached curve")
    lo, hi = w["delta_range"]
    c.echo(f"  over the box: Δ_eff {lo * 1e3:.3f} to {hi * 1e3:.3f} mm (Δ = "
           f"{w['delta_nominal'] * 1e3:.3f} mm, drift ±{w['delta_drift'] * 1e3:.3f} mm = "
           f"{w['delta_drift_fraction']:.0%})" + ("; the lines go SLACK" if w["slack"] else ""))
    m = w["margin_environment"]
    c.echo("  worst margin over the box: " + ("-inf (slack lines or no isola): the box is too wide "
                                               "for this rig" if m is None else
                                               f"{m:.3f}" + (" (isola kept)" if m > 0 else
                                                             " (isola LOST)")))
    sv = s["survives"]
    for name, u in (("temperature", "K"), ("humidity", "%RH")):
        iv = sv[name]
        if iv is None:
            text = "- (none)"
        else:
            (a, b), (oa, ob) = iv["interval"], iv["open_ends"]
            text = (f"{a:+.3g}{' (scan limit)' if oa else ''} to {b:+.3g} {u}"
                    f"{' (scan limit)' if ob else ''}")
        c.echo(f"  isola survives Δ{'T' if name == 'temperature' else 'RH'} from {text} "
               "(from assembly, at the test's start)")
    st = s["room_for_one_step"]
    parts = [f"±{st[n]['one_step']:.2g} {u} ({st[n]['hz_per_unit']:.3g} Hz/{u})"
             for n, u in (("temperature", "K"), ("humidity", "%RH")) if st.get(n)]
    if parts:
        c.echo(f"  to keep the jumps within one {s['step_hz']:g} Hz step, hold the room to "
               + " and ".join(parts))
    rel = s["relaxation"]
    if rel["shift_at_settle_hz"] is not None:
        c.echo(f"  relaxation: a {box.duration:g} h test started {box.settle:g} h after assembly "
               f"sees the jumps move by {rel['shift_at_settle_hz']:.2f} Hz; "
               + (f"start at least {s['wait_h']:.2g} h after assembly to keep that below "
                  f"{s['step_hz']:g} Hz" if s["wait_h"] is not None
                  else f"no start within {WAIT_MAX_H:g} h keeps that below one step"))


def run(args) -> int:
    from ..rig import load_rig
    from ..study.environment import drift_map

    c.check_outputs(args, "json", "plot")
    for flag, v in (("--temperatures", args.temperatures), ("--times", args.times)):
        if not 3 <= v <= 201:
            raise InputError(flag, v, "must be an integer from 3 to 201")
    rig = load_rig(args.rig)
    materials, box, room_inputs = room_from_args(args, rig)
    wT = max(5.0, 2.5 * box.temperature)
    hi_h = 3 * box.hours[1] if box.hours[1] > box.reference else 10 * box.reference
    dm = drift_map(rig, materials, box, temperatures=np.linspace(-wT, wT, args.temperatures),
                   hours=np.geomspace(box.reference, hi_h, args.times), jumps_fn=slow_flow_jumps)
    s = summary(rig, dm, materials, box)
    _print(rig, s, box, materials)
    out = dm.to_json()
    out["jumps"] = "stepped-sine jumps of the inner detached curve (slow-flow stability labels)"
    out["summary"] = s
    inputs = c.rig_inputs(args.rig, rig) | room_inputs | {
        "temperatures": args.temperatures, "times": args.times}
    c.emit_json(args, out, inputs)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        from ..io import provenance, save_figure
        from ..report.drift_plot import plot_drift

        fig = plot_drift(dm, title=f"rig {rig.name}: isola band (shaded) and stepped-sine jumps "
                                   f"(dashed) under drift; line {materials.line.name}, container "
                                   f"{materials.container.name}")
        if s["wait_h"] is not None:  # when the relaxation has slowed to < 1 step per test
            ax = fig.axes[1]
            ax.axvline(s["wait_h"], color="tab:green", lw=1.5, ls="-.",
                       label=f"start after {s['wait_h']:.2g} h: jumps move < "
                             f"{s['step_hz']:g} Hz per test")
            ax.legend(fontsize=7, loc="upper right")
        save_figure(fig, args.plot, provenance(inputs))
        c.echo(f"  plot: {args.plot}")
    return 0
