"""`isola-rig tolerance`: how far a rig input may stray before the isola is gone."""

from __future__ import annotations

import numpy as np

from . import _common as c
from ..io import distinct_digits
from ._room import add_room_arguments, check_room_unused, room_from_args
from ..errors import InputError

ROOM_PARAMS = ("environment.temperature", "environment.humidity", "environment.hours")

HELP = "tolerance interval of the pre-tension (or any input), sensitivities, Monte Carlo"
DESCRIPTION = HELP + """

The interval of one rig input (default the stretch Δ of a wrapped rig; the free length l0
for direct lines) over which the inner detached curve exists, the present value's margin
to both ends (shown in mm, g, ...; for the stretch also in patch thicknesses, --patch), and
the isola's frequency band (Hz) along the way. The scan starts at value/SPAN .. value*SPAN
and is extended on a side where the isola reaches its end, up to a factor 1000; an end
still inside the isola there is reported open. Sub-intervals narrower than the scan step
(--points) can be missed; every one found is listed. The single-harmonic scan runs in this
process unless --workers or --dask is given (it takes a fraction of a second); the Monte Carlo
and the converged scan (--harmonics) run on all cores by default.

--param takes bare names where unique (stretch, line_diameter, container_diameter,
tube_diameter, line_modulus, wire_length, force, stiffness, ...); mass and damping exist
in both sections: write attachment.mass / shaker.mass, attachment.damping /
shaker.damping. --range is in SI units of the input (m, kg, N, ...).

--param temperature | humidity | hours: the room's variables (docs/environment.md): ΔT in K
and ΔRH in %RH from the state at assembly, or the hours since assembly (the lines relax);
the other two stay at assembly / the test's start. Materials and the environment box
from --catalogue (default the shipped one) or --line-material etc.; --range in K, %RH, h.

--sensitivity adds the local sensitivities d ln y / d ln x of mu, Omega0, gamma, zeta_s,
zeta, the isola band and d margin / d ln x to every input, and d y / d x (per K, per %RH,
per ln h) to the room's variables.

--monte-carlo N draws N rigs with the inputs' tolerances (from --tolerances FILE.toml,
or --normal NAME=STD / --uniform NAME=HALF_WIDTH, SI units or P% of the value) and
reports the probability that the isola exists with its confidence interval. Samples run
on a process pool (--workers), or on a Dask cluster (--dask tcp://host:port); the same
--seed gives the same result on either. The study checkpoints every chunk (beside --json:
FILE.checkpoint/, or --checkpoint DIR); killed (SIGTERM, SIGKILL, Ctrl-C) and run again
with the same command, it computes only the samples that are missing, and its JSON is the
same as an uninterrupted run's. A progress line (samples done, the probability so far and
its interval) goes to stderr every --progress seconds. Tolerance file:
    [stretch]
    distribution = "normal"
    std = 0.05e-3          # m
    [attachment.mass]
    distribution = "uniform"
    rel_half_width = 0.02  # ±2 %

--harmonics H|auto [--law cubic|exact] switches the margin of the scan to the converged
multi-harmonic balance's (the converged inner interval of each scanned rig; for a rig the
law is exact by default, Eq. 3, the lines' own law, which Drake simulates); the band along
the scan stays the single-harmonic one, the band at the present value is the converged
curve's; JSON adds "model" {harmonics, law, band_model}. About 0.1 s per scanned rig.
--sensitivity and --monte-carlo stay single-harmonic.

JSON keys (SI): param, interval [lo, hi], value, margin_lo, margin_hi, margin_lo_patches,
margin_hi_patches, open_ends, other_intervals, band_hz, scan; with --sensitivity
"sensitivity"; with --monte-carlo "monte_carlo" (probability, ci, n, n_exist, seed, ...).

examples:
  isola-rig tolerance models/table3.toml --plot tol.png --json tol.json
  isola-rig tolerance models/table3.toml --param line_diameter --sensitivity
  isola-rig tolerance models/table3.toml --param temperature --line-material pvdf --plot t.png
  isola-rig tolerance models/table3.toml --param force --harmonics auto --law exact
  isola-rig tolerance models/table3.toml --monte-carlo 2000 --seed 1 --normal stretch=0.03e-3 \\
      --uniform attachment.mass=2%"""


def add_arguments(p):
    c.add_rig(p)
    p.add_argument("--param", metavar="NAME",
                   help="input to vary (default stretch; e.g. line_diameter, attachment.mass, force)")
    p.add_argument("--patch", metavar="MM", type=float, default=None,
                   help="patch thickness in mm, for the stretch's margins (0.001-10; default "
                        "0.05); only with the stretch")
    p.add_argument("--span", type=float, default=None,
                   help="first scan from value/SPAN to value*SPAN, extended while the isola "
                        "lasts, up to value/1000 .. value*1000 (1 < SPAN <= 1000; default "
                        "4); not with --range or a room parameter")
    p.add_argument("--range", nargs=2, type=float, metavar=("LO", "HI"),
                   help="scan range instead of --span, SI units of the input")
    p.add_argument("--points", type=int, default=121,
                   help="scan points (5-10000; default 121)")
    p.add_argument("--sensitivity", action="store_true",
                   help="also print and store local sensitivities to every input")
    c.add_balance(p)
    mc = p.add_argument_group("Monte Carlo")
    mc.add_argument("--monte-carlo", dest="monte_carlo", type=int, metavar="N",
                    help="draw N rigs from the tolerances; probability that the isola exists "
                         "(1-1000000; with --verify 1-1000)")
    mc.add_argument("--seed", type=int, help="random seed (default 0)")
    mc.add_argument("--tolerances", metavar="FILE.toml", help="tolerance distributions (TOML)")
    mc.add_argument("--normal", action="append", default=[], metavar="NAME=STD",
                    help="normal tolerance, SI or P%% (repeatable)")
    mc.add_argument("--uniform", action="append", default=[], metavar="NAME=HALF_WIDTH",
                    help="uniform tolerance, SI or P%% (repeatable)")
    mc.add_argument("--ci", choices=("wilson", "clopper-pearson"),
                    help="confidence interval of the probability (default wilson)")
    mc.add_argument("--confidence", type=float,
                    help="confidence level, strictly between 0 and 1 (default 0.95)")
    mc.add_argument("--verify", action="store_true",
                    help="also verify every sample in Drake (design.study.verify, quick check; "
                         "seconds a sample)")
    c.add_study_options(p, "samples")
    p.add_argument("--chunk-size", dest="chunk_size", type=int, default=None,
                   help="samples per task (default 8 for the scan; Monte Carlo 64, 1 with "
                        "--verify); changes no result")
    add_room_arguments(p, box=False)
    c.add_outputs(p)


def _fmt(v, scale, digits=4):
    return "-" if v is None else f"{v * scale:.{digits}g}"


def _print_interval(res, rig) -> None:
    from ..study.inputs import unit

    _, disp, scale = (None, res.unit, 1.0) if res.param in ROOM_PARAMS else unit(res.param)
    d = 4 if res.interval is None else distinct_digits(
        *(v * scale for v in (res.interval[0], res.value, res.interval[1])))
    c.echo(f"rig {rig.name}: {res.name} = {_fmt(res.value, scale, d)} {disp} "
           f"(scanned {_fmt(res.scan_range[0], scale)} … {_fmt(res.scan_range[1], scale)} {disp}, "
           f"{len(res.scan)} points)")
    if res.interval is None:
        c.echo(f"  no inner detached curve at the present value (margin {res.margin_at_value:.3g})")
    else:
        c.echo(f"  {res.summary()}")
        line = f"  margin: -{_fmt(res.margin_lo, scale, 3)} {disp} / +{_fmt(res.margin_hi, scale, 3)} {disp}"
        mp = res.margins_in_patches()
        if mp is not None:
            line += f"   = {mp[0]:.3g} / {mp[1]:.3g} patches of {res.patch * 1e3:.3g} mm"
        c.echo(line)
        c.echo(f"  log-margin of gamma inside its interval: {res.margin_at_value:.4g}")
    for iv in res.other_intervals:
        c.echo(f"  also an isola for {_fmt(iv[0], scale)} … {_fmt(iv[1], scale)} {disp}")
    if res.band_hz is not None:
        c.echo(f"  isola band at the present value: {res.band_hz[0]:.2f} … {res.band_hz[1]:.2f} Hz")
    lo_w, hi_w = res.window()
    inside = [s for s in res.scan if s["band_hz"] is not None and lo_w <= s["x"] <= hi_w]
    if inside:
        c.echo(f"  along the way:  {res.name} [{disp}]   gamma-interval            band [Hz]")
        xs = np.array([s["x"] for s in inside])
        # about eight rows evenly spread in x over the part of the window with the isola
        want = np.linspace(xs[0], xs[-1], 8)
        rows = sorted({int(np.argmin(abs(xs - w))) for w in want} |
                      {int(np.argmin(abs(xs - res.value)))})
        for k in rows:
            s = inside[k]
            iv = next((iv for iv in s["inner"] if iv[0] < s["gamma"] < iv[1]), None)
            ivs = f"{iv[0]:.4g} … {iv[1]:.4g}" if iv else "-"
            mark = "  <- present" if s["x"] == res.value else ""
            c.echo(f"    {s['x'] * scale:12.5g}   {ivs:>24}   {s['band_hz'][0]:6.2f} … "
                   f"{s['band_hz'][1]:.2f}{mark}")


def _print_sensitivity(sens, rig) -> None:
    from ..study.inputs import short_name

    outs = [y for y in ("mu", "Omega0", "gamma", "zeta_s", "zeta", "margin", "band_lo_hz",
                        "band_hi_hz") if y in sens.normalised]
    c.echo("  sensitivities d ln y / d ln x (margin: d margin / d ln x):")
    c.echo("    " + f"{'input':<22}" + "".join(f"{y:>11}" for y in outs))
    for x in sens.inputs:
        c.echo("    " + f"{short_name(rig, x):<22}" +
               "".join(f"{sens.normalised[y][x]:11.3g}" for y in outs))
    for note in sens.notes:
        c.echo(f"  note: {note}")
    env = getattr(sens, "environment", None) or {}
    if env:
        c.echo("  the room (d y / d x per K, per %RH, per ln h; ln for mu ... zeta, the band):")
        keys = ("delta", "Omega0", "gamma", "margin", "band_lo_hz", "band_hi_hz")
        c.echo("    " + f"{'variable':<22}" + "".join(f"{y:>11}" for y in keys))
        for name, row in env.items():
            c.echo("    " + f"{name + ' [' + row['unit'] + ']':<22}" +
                   "".join(f"{row['d'].get(y, float('nan')):11.3g}" for y in keys))


def _check_room_range(param: str, bounds, box) -> None:
    """--range of a room variable within the limits of the room's own flags (the box's): ΔT
    within ±MAX_TEMPERATURE of assembly, the humidity within 0-100 %RH, hours up to
    MAX_HOURS (the library scans any range it is given)."""
    from ..study.environment import MAX_HOURS, MAX_TEMPERATURE

    lo, hi = bounds
    if param == "temperature" and max(-lo, hi) > MAX_TEMPERATURE:
        raise InputError("--range", list(bounds), f"ΔT must lie within ±{MAX_TEMPERATURE:g} K of "
                         "the temperature at assembly (the material data hold near room "
                         "temperature)")
    rh = box.assembly_humidity
    if param == "humidity" and (lo < -rh or hi > 100.0 - rh):
        raise InputError("--range", list(bounds), f"ΔRH must keep the humidity within 0-100 %RH: "
                         f"{-rh:g} to {100.0 - rh:g} %RH from the {rh:g} %RH at assembly")
    if param == "hours" and hi > MAX_HOURS:
        raise InputError("--range", list(bounds), f"must end at most {MAX_HOURS:g} h after "
                         "assembly (the horizon of the lines' relaxation law here)")


def _tolerances(args, rig):
    from ..study.montecarlo import load_tolerances, parse_tolerance_flag

    tols = []
    if args.tolerances:
        tols += load_tolerances(args.tolerances, rig)
    tols += [parse_tolerance_flag(rig, t, "normal") for t in args.normal]
    tols += [parse_tolerance_flag(rig, t, "uniform") for t in args.uniform]
    if not tols:
        raise InputError("--monte-carlo", args.monte_carlo,
                         "needs tolerances: --tolerances FILE.toml, --normal NAME=STD or "
                         "--uniform NAME=HALF_WIDTH")
    names = [t.param for t in tols]
    dup = sorted({x for x in names if names.count(x) > 1})
    if dup:  # before any work (the study would refuse it only after the scan)
        raise InputError("--tolerances/--normal/--uniform", dup, "each input may be toleranced once")
    return tols


def _monte_carlo(args, rig, tols, ex, root, line):
    from ..study.montecarlo import monte_carlo

    mc = monte_carlo(rig, tols, args.monte_carlo, args.seed, verify=args.verify,
                     executor=ex, chunk_size=args.chunk_size, ci=args.ci,
                     confidence=args.confidence, progress=line, checkpoint=root)
    lo, hi = mc.ci
    c.echo(f"  Monte Carlo ({mc.n} samples, seed {mc.seed}; "
           + ", ".join(t.describe(rig) for t in tols) + "):")
    if mc.resumed:
        c.echo(f"    ({mc.resumed} samples from the checkpoint {mc.checkpoint.folder})")
    c.echo(f"    P(isola exists) = {mc.probability:.4g}   {mc.confidence:.0%} "
           f"{mc.ci_method} interval {lo:.4g} - {hi:.4g}   ({mc.n_exist} of {mc.n}"
           + (f"; {mc.n_invalid} samples were not valid rigs" if mc.n_invalid else "") + ")")
    if mc.n_verified is not None:
        vlo, vhi = mc.ci_verified
        c.echo(f"    P(verified in Drake) = {mc.probability_verified:.4g}   "
               f"interval {vlo:.4g} - {vhi:.4g}")
    return mc


def _check(args, patch: float | None) -> None:
    from ..study.executors import check_workers
    from ..study.tolerance import check_patch, check_scan_points, check_span

    if args.span is not None:
        check_span(args.span)
    check_patch(patch)
    check_scan_points(args.points)
    if args.chunk_size is not None and args.chunk_size < 1:
        raise InputError("--chunk-size", args.chunk_size, "must be a positive integer")
    check_workers(args.workers)
    if args.monte_carlo is None and (args.tolerances or args.normal or args.uniform or args.verify):
        raise InputError("--monte-carlo", None, "is needed with --tolerances/--normal/--uniform/"
                         "--verify (the number of samples)")
    mc = args.monte_carlo is not None
    c.only_with(args, mc, {"checkpoint": None}, "--monte-carlo N",
                "only the Monte Carlo keeps a checkpoint")
    c.only_with(args, mc, {"seed": 0, "ci": "wilson", "confidence": 0.95}, "--monte-carlo N",
                "only the Monte Carlo draws samples")
    c.only_with(args, mc, {"progress": c.PROGRESS_S}, "--monte-carlo N",
                "only the Monte Carlo prints progress lines")
    if not 0 < args.confidence < 1:  # before the scan, not after it
        raise InputError("--confidence", args.confidence, "must lie strictly between 0 and 1")
    if args.monte_carlo is not None:
        from ..study.montecarlo import check_samples

        check_samples(args.monte_carlo, args.verify)
    c.check_seed(args.seed)


def _scan_options(args, rig, room_param: str, patch: float | None) -> tuple:
    """(span, patch) of the scan: each flag only where the scan uses it (one line, exit 2,
    rather than silently ignored), else the default; None where the scan has no such thing.
    """
    from ..study.environment import ENV_PARAMS
    from ..study.tolerance import DEFAULT_PATCH, DEFAULT_SPAN, scan_param

    room = room_param in ENV_PARAMS
    if args.span is not None and (args.range or room):
        raise InputError("--span", args.span, "needs a scan of a rig input without --range; "
                         + ("--range sets the scan" if args.range else
                            f"the room's {room_param} is scanned over its own range"))
    canonical = None if room else scan_param(rig, args.param)
    if canonical != "attachment.stretch":
        if patch is not None:
            raise InputError("--patch", args.patch, "needs --param stretch (a wrapped rig's "
                             f"pre-tension); the margins of {canonical or room_param} are not "
                             "counted in patches")
    elif patch is None:
        patch = DEFAULT_PATCH
    span = None if (args.range or room) else (args.span or DEFAULT_SPAN)
    return span, patch


def _scan(args, rig, ex, model, room, room_param, bounds, patch, tols, root, line) -> tuple:
    """The interval along --param (the rig's input or the room's ``room_param``), then
    --sensitivity and --monte-carlo on the same executor: (interval result, JSON, Monte Carlo
    result or None)."""
    from ..study.environment import ENV_PARAMS, environment_interval
    from ..study.sensitivity import sensitivities
    from ..study.tolerance import DEFAULT_SPAN, tolerance_interval

    if room_param in ENV_PARAMS:
        res = environment_interval(rig, room_param, room[0], room[1], bounds=bounds,
                                   points=args.points, executor=ex, chunk_size=args.chunk_size or 8)
    else:
        # args.span is None with --range (the bounds decide the scan)
        res = tolerance_interval(rig, args.param, span=args.span or DEFAULT_SPAN, bounds=bounds,
                                 points=args.points, patch=patch, executor=ex,
                                 chunk_size=args.chunk_size or 8, model=model)
    if model is not None:
        c.echo(f"margin model: {model.describe()} (band along the scan: single-harmonic)")
        if args.sensitivity or tols is not None:
            c.echo("  note: --sensitivity and --monte-carlo use the single-harmonic model")
    _print_interval(res, rig)
    out = dict(res.to_json())
    if args.sensitivity:
        sens = sensitivities(rig, environment=room[:2])
        _print_sensitivity(sens, rig)
        out["sensitivity"] = sens.to_json()
    mc = None
    if tols is not None:
        mc = _monte_carlo(args, rig, tols, ex, root, line)
        out["monte_carlo"] = mc.to_json(rig)
    return res, out, mc


def _inputs(args, rig, res, bounds, patch, tols, room) -> dict:
    """The provenance's inputs: the rig file's and every flag that shapes the result."""
    inputs = c.rig_inputs(args.rig, rig) | {
        "param": res.param, "span": args.span, "range": bounds, "points": args.points,
        "patch": res.patch,
        "tolerances": None if tols is None else [t.__dict__ for t in tols],
        "monte_carlo": args.monte_carlo, "ci": args.ci, "confidence": args.confidence,
        "harmonics": args.harmonics, "law": args.law, "verify": args.verify}
    if room is not None:
        inputs["room"] = room[2]
    return inputs


def _plot(path, res, rig, model, prov) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from ..io import save_figure
    from ..report.tolerance_plot import plot_tolerance

    title = f"rig {rig.name}" + ("" if model is None else
                                 f"; margin: {model.describe()}, band: single-harmonic")
    save_figure(plot_tolerance(res, title=title), path, prov)
    c.echo(f"  plot: {path}")


def run(args) -> int:
    from ..io import provenance
    from ..rig import load_rig
    from ..study.environment import ENV_PARAMS
    from ..study.executors import DRAKE_PRELOAD, STUDY_PRELOAD, open_executor
    from ..study.tolerance import MarginModel

    c.check_outputs(args, "json", "plot")
    H, law = c.balance_options(args, rig=True)
    model = None if H is None else MarginModel(H, law, args.max_harmonics)
    patch = None if args.patch is None else c.number("--patch", args.patch, positive=True) * 1e-3
    _check(args, patch)
    rig = load_rig(args.rig)
    tols = root = None
    owned = False
    if args.monte_carlo is not None:
        tols = _tolerances(args, rig)  # validate before any work
        root, owned = c.study_checkpoint_root(args, args.json)
    line = c.progress_line(args, "Monte Carlo", "samples")
    bounds = tuple(args.range) if args.range else None
    room_param = (args.param or "").removeprefix("environment.")
    if room_param in ENV_PARAMS and model is not None:
        raise InputError("--harmonics", args.harmonics, f"applies to the rig's inputs; the room's "
                         f"{room_param} is scanned with the single-harmonic model")
    args.span, patch = _scan_options(args, rig, room_param, patch)
    if room_param in ENV_PARAMS or args.sensitivity:
        room = room_from_args(args, rig)
        if bounds is not None and room_param in ENV_PARAMS:
            _check_room_range(room_param, bounds, room[1])
    else:
        room = None
        check_room_unused(args, "--sensitivity or a room parameter (--param temperature|"
                                "humidity|hours)")
    # a single-harmonic scan alone is a fraction of a second in this process (batched):
    # a pool's start would take longer (2.2 s against 1.2-1.5 s for the Table 3 stretch)
    workers = args.workers
    if workers is None and tols is None and model is None:
        workers = 1
    try:
        with c.terminate_as_interrupt(), open_executor(
                workers=workers, dask=args.dask,
                preload=STUDY_PRELOAD + (DRAKE_PRELOAD if args.verify else ())) as ex:
            res, out, mc = _scan(args, rig, ex, model, room, room_param, bounds, patch, tols,
                                 root, line)
    except KeyboardInterrupt as exc:
        if root is None:
            raise
        return c.interrupted("tolerance", exc, root)
    inputs = _inputs(args, rig, res, bounds, patch, tols, room)
    seed = args.seed if args.monte_carlo is not None else None
    c.emit_json(args, out, inputs, seed)
    if args.plot:
        _plot(args.plot, res, rig, model, provenance(inputs, seed))
    if mc is not None:
        c.finish_checkpoint(mc.checkpoint, owned)
    return 0
