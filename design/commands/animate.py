"""`isola-rig animate`: a self-contained Meshcat recording of the rig in steady vibration."""

from __future__ import annotations

from . import _common as c
from ..formulas import DRIVE_RANGE_TEXT

HELP = "record the Drake rig in steady vibration at one drive frequency as an offline HTML page"
DESCRIPTION = HELP + """

Drives the rig's Drake model with F cos(2π f t) from its static equilibrium, lets the
transient decay (five decay times of the attachment, c_1/(2m), unless --settle is given),
then records --periods periods, replayed --slowdown times slower. The page is Meshcat's
static HTML (three.js inlined): it opens offline in a browser. The minimum tension of
every line is reported; if a fishing line would have to push, the run is repeated with
tension-only lines (or use --tension-only from the start). Units: --f-hz in Hz,
--settle in s; the terminal shows mm, m/s², g and N. --json (SI): amplitudes, tensions.

example: isola-rig animate models/table3.toml --f-hz 30 --out rig30.html"""


# periods an animation records: 1000 periods at the default frame rate are already a page
# of tens of MB
MAX_PERIODS = 1000
# playback: 10^4 plays 3 periods at 30 Hz in 17 minutes, and 0.1 ten times faster than real
# time (a slow rig's few hertz); beyond either the page's timeline is of no use
SLOWDOWN_RANGE = (0.1, 1e4)


def add_arguments(p):
    c.add_rig(p)
    p.add_argument("--f-hz", dest="f_hz", type=float, required=True,
                   help=f"drive frequency, Hz: within {DRIVE_RANGE_TEXT} times f_s (the "
                        "analysis's drive range)")
    p.add_argument("--out", metavar="FILE.html", required=True, help="the HTML page to write")
    p.add_argument("--periods", type=int, default=3, help="periods recorded (default 3)")
    p.add_argument("--slowdown", type=float, default=50.0,
                   help="playback this many times slower than real time (0.1-10000; default 50)")
    p.add_argument("--settle", type=float, default=None,
                   help="time simulated before recording, s (default: 5 decay times)")
    p.add_argument("--tension-only", action="store_true",
                   help="lines that cannot push from the start")
    p.add_argument("--json", metavar="FILE", help="write amplitudes and line tensions as JSON (SI)")


def run(args) -> int:
    import html
    import json
    import math

    from ..errors import InputError
    from ..formulas import check_drive
    from ..io import atomic_write_text, provenance
    from ..physics.params import rig_params
    from ..rig import load_rig
    from ..simulation.stepped import MAX_PERIODS as MAX_SIMULATED

    c.check_outputs(args, "out", "json")
    if not 1 <= args.periods <= MAX_PERIODS:
        raise InputError("--periods", args.periods, f"must be an integer from 1 to {MAX_PERIODS} "
                         "(the page holds every frame)")
    lo, hi = SLOWDOWN_RANGE
    if not lo <= c.number("--slowdown", args.slowdown, positive=True) <= hi:
        raise InputError("--slowdown", args.slowdown, f"must lie between {lo:g} and {hi:g} "
                         "(times slower than real time)")
    if args.settle is not None:
        c.number("--settle", args.settle, nonnegative=True)
    rig = load_rig(args.rig)
    rp = rig_params(rig)
    # the drive range of the analysis: the Drake steps follow the drive's period, so 1e9 Hz
    # would have taken days to settle
    f = check_drive("--f-hz", args.f_hz, rp.Omega0, rp.f_s_hz)
    if args.settle is not None and args.settle * f > MAX_SIMULATED:
        raise InputError("--settle", args.settle, f"must be at most {MAX_SIMULATED / f:.4g} s "
                         f"({MAX_SIMULATED} periods of the drive at {f:g} Hz)")
    from ..multibody.animate import recording_html, steady_vibration
    from ..multibody.model import rig_geometry

    rig_geometry(rig)  # reject rigs the Drake model cannot build before simulating
    sv = steady_vibration(rig, f, tension_only=True if args.tension_only else None,
                          settle_time=args.settle, periods=args.periods)
    r, ten = sv.response, sv.tensions
    c.echo(f"rig {rig.name} at {f:g} Hz, F = {rig.shaker.force:g} N: simulated "
           f"{sv.trajectory.settle_time:.3g} s, recorded {args.periods} periods"
           f" ({'tension-only' if sv.tension_only else 'spring'} lines)")
    c.echo(f"  amplitudes: shaker x_s {r['x_s_amplitude'] * 1e3:.4g} mm, relative z "
           f"{r['z_amplitude'] * 1e3:.4g} mm, tube acceleration {r['acceleration_amplitude']:.4g} "
           f"m/s² ({r['acceleration_amplitude'] / 9.80665:.3g} g)")
    from ..simulation.progress import HBBranches

    # which harmonic-balance branch the switch-on from rest landed on (first harmonic)
    landed = HBBranches.of_rig(rig_params(rig), f, f)(f, r["acceleration_first_harmonic"])
    c.echo(f"  landed on {landed.words(at=True)}")
    if math.isfinite(r["amplitude_drift"]):
        c.echo(f"  steadiness: z amplitude changed {r['amplitude_drift'] * 100:.2g} % over the recording")
    else:
        c.echo("  steadiness: not checked (one period recorded)")
    c.echo(f"  minimum line tension: {ten['min']:.4g} N  ("
           + ", ".join(f"{k} {v:.3g}" for k, v in ten["min_tension"].items()) + " N)")
    if sv.springs_went_slack:
        c.echo(f"  SLACK: with spring lines {', '.join(ten['slack'])} would push; "
               "recorded with tension-only lines")
    elif ten["slack"]:
        c.echo(f"  SLACK: {', '.join(ten['slack'])} went slack (tension-only lines)")
    page = recording_html(sv.trajectory, slowdown=args.slowdown)
    inputs = c.rig_inputs(args.rig, rig) | {"f_hz": f, "periods": args.periods,
                                            "slowdown": args.slowdown, "settle": args.settle,
                                            "tension_only": bool(args.tension_only)}
    prov = provenance(inputs)
    blob = json.dumps(prov).replace("</", "<\\/")
    page = page.replace("<title>Drake MeshCat</title>",
                        f"<title>isola-rig: {html.escape(rig.name)} at {f:g} Hz</title>\n"
                        f'  <script type="application/json" id="isola-rig-provenance">{blob}</script>',
                        1)
    atomic_write_text(args.out, page)
    c.echo(f"  wrote {args.out} (playback {args.slowdown:g}x slower than real time)")
    out = {"f_hz": f, "response": r, "line_tensions": ten, "tension_only": sv.tension_only,
           "springs_went_slack": sv.springs_went_slack, "settle_time": sv.trajectory.settle_time,
           "landed": landed.to_json()}
    c.emit_json(args, out, inputs)
    return 0
