"""`isola-rig fit`: the as-built parameters from measured data (sweeps, jumps, tap test, shaker)."""

from __future__ import annotations

import math
from pathlib import Path

from . import _common as c
from ..errors import InputError
from ..io import interval_ends

HELP = "as-built parameters from measured stepped sines, jumps, a tap test or the bare shaker"
DESCRIPTION = HELP + """

Four kinds of data (one per run):
  fit RIG.toml DATA.csv ...    stepped sines (docs/measured-data.md; one file or one per
                               sweep, each sweep's label once): --params (default
                               stretch,attachment.damping; free_length for direct lines;
                               names as `tolerance --param`)
  fit RIG.toml --jumps J.csv   jump frequencies only (columns sweep, direction up/down = the
                               jump's direction in amplitude, f_hz; optional sd_hz,
                               sweep_direction)
  fit RIG.toml --ringdown T.csv  tap test with the shaker head held still (t_s, acc): k1 (so Δ)
                               and c1
  fit --shaker BARE.csv        the bare shaker's m_s, k_s, c_s (and F without force_n; give
                               --mass or --force when the file has no force_n)

Stepped sines: the model is the stepped sine on the rig's harmonic-balance branches, each
sweep started on the branch its first points sit on and jumping where that branch ends
(fold) or loses stability (Neimark-Sacker point, from the monodromy of the multi-harmonic
orbit with --law, every evaluation), amplitudes corrected for harmonic truncation
(--harmonics, odd H; 1 = first harmonic only). Least squares on ln(acceleration), robust
loss (--loss), from the best points of a screen of the box (--box NAME=LO:HI, SI; default
0.5-2 x the rig file's value, 0.2-5 x for c1); points beyond 5 robust standard deviations
are dropped and listed; unsettled steps weigh 0.3. 95 % intervals by profile likelihood
(the Jacobian's beside them). A temperature_c column moves each sweep by the environment
model (design/data/materials.toml), the values fitted are those at
--reference-temperature (default the data's mean). After the fit: the diagnosis (is the
as-built rig inside the isola region with the catalogue's tolerance, why not, which patch /
force / line change restores it; --catalogue).

--out writes the fitted rig (or shaker) file, atomically, never over an input.
Units: SI in files and JSON; the terminal shows mm, g, N s/m, Hz.
JSON keys (stepped sines): params (name -> value, ci, ci_method, ci_jacobian, nominal, unit,
box, determined), correlation, residual_rms, points_used, jumps_measured, jumps_fitted,
isola_observed, isola_observed_hz, fitted_rig, outliers, notes, diagnosis.

examples:
  isola-rig fit models/table3.toml sweeps.csv --out built.toml --json fit.json --plot fit.png
  isola-rig fit models/table3.toml sweeps.csv --params stretch,attachment.damping,force
  isola-rig fit models/table3.toml --jumps jumps.csv --json jumps.json
  isola-rig fit models/table3.toml --ringdown tap.csv --out built.toml
  isola-rig fit --shaker bare.csv --force 1.8 --out shaker.toml"""


def add_arguments(p):
    c.add_rig(p, optional=True)
    p.add_argument("data", metavar="DATA.csv", nargs="*",
                   help="measured stepped sines: one file with all the sweeps, or one per sweep")
    src = p.add_argument_group("other data (instead of DATA.csv)")
    src.add_argument("--jumps", metavar="FILE.csv", help="jump frequencies")
    src.add_argument("--ringdown", metavar="FILE.csv", help="tap test: free decay of the tube")
    src.add_argument("--shaker", metavar="FILE.csv", help="bare-shaker stepped sine (no rig file)")
    p.add_argument("--params", metavar="NAMES",
                   help="inputs to fit, comma-separated (default: the lines' pre-tension, "
                        "stretch or for direct lines free_length, and attachment.damping)")
    p.add_argument("--box", action="append", metavar="NAME=LO:HI",
                   help="search box of an input, SI units (repeatable)")
    p.add_argument("--out", metavar="FILE.toml", help="write the fitted rig (shaker) file")
    p.add_argument("--law", choices=("exact", "cubic"),
                   help="the lines' force law of the model: exact (Eq. 3, as built; default) or "
                        "cubic (Eq. 4a, e.g. for data simulated with the cubic Eq. 1)")
    p.add_argument("--labels", metavar="SOURCE",
                   help="stability labels of the model: mhb (monodromy of the multi-harmonic "
                        "orbit with --law, default), slow_flow, floquet, floquet_ns or "
                        "inner_curve:mhb (the converged balance's inner curve)")
    p.add_argument("--harmonics", type=int, metavar="H",
                   help="odd harmonics of the multi-harmonic correction and labels (default 7)")
    p.add_argument("--loss", choices=("soft_l1", "huber", "linear"),
                   help="robust loss of the stepped-sine fit (default soft_l1)")
    p.add_argument("--seed", type=int, help="seed of the screen of the box (default 0)")
    p.add_argument("--reference-temperature", dest="reference_c", type=float, metavar="C",
                   help="°C at which the fitted values hold (with a temperature_c column)")
    p.add_argument("--catalogue", metavar="FILE", help="parts and tolerances for the diagnosis")
    p.add_argument("--jump-sd", dest="jump_sd", type=float, metavar="HZ",
                   help="with --jumps: uncertainty of a jump frequency without sd_hz (default 0.05)")
    p.add_argument("--step", type=float, metavar="HZ",
                   help="with --jumps: the sweeps' step (a jump is seen half a step late; 0 for "
                        "boundary frequencies; default 0.1)")
    sh = p.add_argument_group("bare shaker (--shaker)")
    sh.add_argument("--mass", type=float, metavar="KG", help="the head's moving mass m_s, kg")
    sh.add_argument("--force", type=float, metavar="N", help="the force amplitude F, N")
    sh.add_argument("--base", metavar="SHAKER.toml", help="shaker file whose rating and test "
                    "force the fitted file keeps")
    p.add_argument("--mass-sd", dest="mass_sd", type=float, metavar="KG",
                   help="with --ringdown: standard uncertainty of the suspended mass, kg")
    c.add_outputs(p)


# the flags of each kind of data (argparse default None: "given" is "not None"), with the
# value a run that uses the flag takes when it is not given
_FLAGS = {"params": ("--params", ("data", "jumps"), None),  # None: inputs.default_params
          "box": ("--box", ("data", "jumps"), []),
          "law": ("--law", ("data", "jumps"), "exact"),
          "labels": ("--labels", ("data", "jumps"), "mhb"),
          "seed": ("--seed", ("data", "jumps"), 0),
          "harmonics": ("--harmonics", ("data",), 7),
          "loss": ("--loss", ("data",), "soft_l1"),
          "reference_c": ("--reference-temperature", ("data",), None),
          "catalogue": ("--catalogue", ("data",), None),
          "jump_sd": ("--jump-sd", ("jumps",), 0.05),
          "step": ("--step", ("jumps",), 0.1),
          "mass_sd": ("--mass-sd", ("ringdown",), 0.0)}
_DATA = {"data": "DATA.csv (stepped sines)", "jumps": "--jumps", "ringdown": "--ringdown",
         "shaker": "--shaker"}
_FIT = {"data": "the stepped-sine fit", "jumps": "the jump fit", "ringdown": "the tap-test fit "
        "(--ringdown)", "shaker": "the bare-shaker fit (--shaker)"}


def _flags(args, mode: str) -> None:
    """A flag of another kind of data is an error (it would be silently ignored); the others
    get their defaults."""
    if (args.labels or "").startswith("mhb:") and args.law is not None \
            and args.law != args.labels.split(":", 1)[1]:
        raise InputError("--law", args.law, f"contradicts --labels {args.labels} (which names "
                         f"its law); give one of them")
    if mode == "jumps" and args.labels not in (None, "mhb"):
        # the jump fit's model is the labels' boundaries alone: only mhb takes the law
        c.check_unused(args, ("law",), "--labels mhb with --jumps",
                       f"the jump fit's --labels {args.labels} does not use the law")
    for dest, (flag, modes, default) in _FLAGS.items():
        c.only_with(args, mode in modes, {dest: list(default) if isinstance(default, list)
                                          else default},
                    " or ".join(_DATA[m] for m in modes), f"{_FIT[mode]} does not use it",
                    flags={dest: flag})


def _mode(args) -> str:
    given = [n for n in ("data", "jumps", "ringdown", "shaker") if getattr(args, n)]
    if len(given) != 1:
        what = ", ".join("DATA.csv" if n == "data" else f"--{n}" for n in given) or "nothing"
        raise InputError("data", what, "give exactly one of DATA.csv (stepped sines), --jumps, "
                         "--ringdown or --shaker")
    mode = given[0]
    if mode == "shaker" and args.rig:
        raise InputError("RIG.toml", args.rig, "a bare-shaker fit (--shaker) takes no rig file")
    if mode != "shaker" and not args.rig:
        raise InputError("RIG.toml", None, "missing; the fit starts from a rig file")
    if mode != "shaker" and (args.mass is not None or args.force is not None or args.base):
        raise InputError("--mass/--force/--base", None, "belong to the bare-shaker fit (--shaker)")
    if mode == "data" and args.rig and args.data and Path(args.rig).suffix.lower() == ".csv":
        raise InputError("RIG.toml", args.rig, "is a CSV file; the rig file comes first")
    return mode


def _boxes(items) -> dict:
    out = {}
    for it in items:
        name, sep, rng = it.partition("=")
        lo, sep2, hi = rng.partition(":")
        try:
            out[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise InputError("--box", it, "must be NAME=LO:HI (SI units), e.g. stretch=0.2e-3:0.5e-3") from None
        if not (sep and sep2):
            raise InputError("--box", it, "must be NAME=LO:HI (SI units)")
    return out


def _fitted_toml(fitted, comments: list[str]) -> str:
    from ..rig import rig_to_toml

    return "\n".join(f"# {line}" for line in comments) + "\n" + rig_to_toml(fitted)


def _rig_text(args, fitted, what: str, lines: list[str], prov: dict) -> str:
    """The fitted rig file's text, validated as the rig reader would (before any output is
    written: a fitted value the reader refuses leaves no JSON or plot behind either)."""
    import json

    from ..rig import rig_from_dict
    import tomllib

    # the inputs without the rig's text and table (the file the fit started from is named,
    # with the data files' hashes and the flags)
    short = {"inputs": {k: v for k, v in prov["inputs"].items() if k not in ("rig_text", "rig")}}
    short |= {k: prov.get(k) for k in ("command", "git_commit", "versions", "created_utc", "seed")}
    text = _fitted_toml(fitted, [what] + lines + [json.dumps(short)])
    rig_from_dict(tomllib.loads(text), name=Path(args.out).stem, source=args.out)  # valid
    return text


def _param_lines(params: dict) -> list[str]:
    from ..study.inputs import unit

    out = []
    for n, p in params.items():
        _, disp, sc = unit(n)
        get = (lambda k: p[k]) if isinstance(p, dict) else (lambda k: getattr(p, k))
        ci = get("ci")
        if ci is None:
            ci = get("ci_jacobian")
        v, nom = get("value") * sc, get("nominal") * sc
        lo, hi, digits = interval_ends(ci, v, nom, scale=sc)  # a narrow interval told apart
        det = "" if get("determined") else "   NOT DETERMINED by these data"
        out.append(f"{n} = {v:.{max(digits, 5)}g} {disp}  (95 % {lo} .. {hi}; rig file "
                   f"{nom:.{digits}g}){det}")
    return out


def _run_sweeps(args, rig):
    from ..study.catalogue import load_catalogue
    from ..study.diagnose import diagnose
    from ..study.identify import fit_sweeps
    from ..study.measured import read_sweep_files

    data = read_sweep_files(args.data)
    if args.reference_c is not None and not all(s.temperature_c is not None for s in data.sweeps):
        raise InputError("--reference-temperature", args.reference_c, f"needs a temperature_c "
                         f"column in {' '.join(args.data)}; without it the flag would be ignored")
    cat = load_catalogue(args.catalogue) if args.catalogue else load_catalogue()
    materials = None
    if all(s.temperature_c is not None for s in data.sweeps):
        from ..study.environment import drift_materials

        # the rig file's [materials], else the catalogue's line, container and tube
        materials = drift_materials(cat, rig=rig)
    fit = fit_sweeps(rig, data, args.params, box=_boxes(args.box), law=args.law,
                     labels=args.labels,
                     harmonics=args.harmonics, loss=args.loss, seed=args.seed,
                     reference_c=args.reference_c, materials=materials)
    noise = "-" if fit.noise is None else f"{fit.noise:.2g}"
    c.echo(f"rig {rig.name}: {fit.points_used} of {fit.points_total} points fitted in "
           f"{fit.seconds:.1f} s ({fit.evaluations} model evaluations); noise of the data "
           f"{noise}, residual rms {fit.residual_rms:.3g} (ln a)")
    for line in _param_lines(fit.params):
        c.echo("  " + line)
    names = list(fit.params)
    if len(names) > 1:
        c.echo("  correlation: " + ", ".join(f"{names[i].split('.')[-1]}/{names[j].split('.')[-1]} "
                                             f"{fit.correlation[i, j]:+.2f}"
                                             for i in range(len(names)) for j in range(i + 1, len(names))))
    for jm in fit.jumps_measured:
        c.echo(f"  measured jump, sweep {jm['sweep']}: {jm['direction']} at {jm['f_before_hz']:g} -> "
               f"{jm['f_hz']:g} Hz")
    for jf in fit.jumps_fitted:
        f = "" if jf.get("f_model_hz") is None else f", boundary {jf['f_model_hz']:.2f} Hz ({jf['kind']})"
        early = c.EARLY_JUMP if jf.get("early") else ""
        c.echo(f"  fitted rig's jump, sweep {jf['sweep']}: {jf['direction']} at "
               f"{jf['f_before_hz']:g} -> {jf['f_hz']:g} Hz{f}{early}")
    c.echo("  inner detached curve observed: " + (
        f"yes, {fit.isola_observed_hz[0]:g} - {fit.isola_observed_hz[1]:g} Hz" if fit.isola_observed
        else "no"))
    for n in fit.notes:
        c.echo(f"  note: {n}")
    fit.diagnosis = diagnose(rig, fit.fitted, names, cat,
                             shaker_rating=None)
    from ..report.identify import diagnosis_lines

    for line in diagnosis_lines(fit.diagnosis):
        c.echo(line)
    return fit, data


def run(args) -> int:
    from ..io import provenance, save_figure

    mode = _mode(args)
    _flags(args, mode)
    c.check_outputs(args, "json", "plot", "out")  # --out: the fitted rig (or shaker) file
    c.check_seed(args.seed)
    if args.harmonics < 1 or args.harmonics % 2 == 0 or args.harmonics > 31:
        raise InputError("--harmonics", args.harmonics, "must be an odd integer from 1 to 31")
    if args.reference_c is not None and not (math.isfinite(args.reference_c) and args.reference_c > -273.15):
        raise InputError("--reference-temperature", args.reference_c, "must be a temperature in °C")
    if mode == "shaker":
        return _run_shaker(args)
    from ..rig import load_rig

    rig = load_rig(args.rig)
    inputs = (c.rig_inputs(args.rig, rig)
              | c.file_inputs(data=args.data or None, jumps=args.jumps, ringdown=args.ringdown,
                              catalogue_file=args.catalogue)
              | {k: getattr(args, k) for k in ("params", "box", "law", "labels", "harmonics",
                                               "loss", "seed", "reference_c", "jump_sd", "step",
                                               "mass_sd")})
    prov = provenance(inputs, args.seed)
    if args.plot:  # the figures' modules only when a figure is asked for
        import matplotlib

        matplotlib.use("Agg")
        from ..report import identify as plots
    if mode == "data":
        res, data = _run_sweeps(args, rig)
        out, fitted = res.to_json(), res.fitted
        what = f"Rig fitted to the stepped sines in {' '.join(args.data)} (isola-rig fit)."
        lines = _param_lines(res.params)
        fig = plots.plot_sweep_fit(res) if args.plot else None
    elif mode == "jumps":
        res = _run_jumps(args, rig)
        out, fitted = res.to_json(), res.fitted
        what = f"Rig fitted to the jump frequencies in {args.jumps} (isola-rig fit --jumps)."
        lines = _param_lines(res.params)
        fig = plots.plot_jump_fit(res) if args.plot else None
    else:
        res, rd, fitted, lines = _run_ringdown(args, rig)
        out = res.to_json() | {"fitted_rig": fitted.to_dict()}
        what = f"Rig with k1 (stretch) and c1 from the tap test in {args.ringdown} (isola-rig fit --ringdown)."
        fig = plots.plot_ringdown_fit(rd, res) if args.plot else None
    rig_text = None
    if args.out:
        from dataclasses import replace

        rig_text = _rig_text(args, replace(fitted, name=f"{rig.name}_fitted"), what, lines, prov)
    if args.json:
        c.emit_json(args, out, inputs, args.seed)
        c.echo(f"JSON: {args.json}")
    if fig is not None:
        save_figure(fig, args.plot, prov)
        c.echo(f"plot: {args.plot}")
    if rig_text is not None:
        from ..io import atomic_write_text

        atomic_write_text(args.out, rig_text)
        c.echo(f"fitted rig: {args.out}")
    return 0


def _run_jumps(args, rig):
    from ..study.jumpfit import fit_jumps, read_jumps

    data = read_jumps(args.jumps)
    labels = f"mhb:{args.law}" if args.labels == "mhb" else args.labels
    res = fit_jumps(rig, data, args.params, box=_boxes(args.box), labels=labels,
                    sd=c.number("--jump-sd", args.jump_sd, positive=True),
                    step_hz=c.number("--step", args.step, nonnegative=True), seed=args.seed)
    c.echo(f"rig {rig.name}: {len(data.jumps)} jumps fitted in {res.seconds:.1f} s; χ² = "
           f"{res.chi2:.3g} on {res.dof} degrees of freedom"
           + ("" if res.p_value is None else f" (p = {res.p_value:.2g})"))
    for line in _param_lines(res.params):
        c.echo("  " + line)
    for j in res.jumps:
        m = j["measured"]
        fm = "-" if j["f_model_hz"] is None else f"{j['f_model_hz']:.2f} Hz"
        c.echo(f"  jump {m['sweep']} {m['direction']} at {m['f_hz']:g} Hz: {j['what'] or 'no match'}"
               f"; fitted rig {fm} ({j['kind']}), residual "
               + ("-" if j["residual_sd"] is None else f"{j['residual_sd']:+.2f} sd"))
    for n in res.notes:
        c.echo(f"  note: {n}")
    return res


def _run_ringdown(args, rig):
    from ..study.inputs import rig_with
    from ..study.ringdown import fit_ringdown, read_ringdown

    rd = read_ringdown(args.ringdown)
    res = fit_ringdown(rd, rig, mass_sd=c.number("--mass-sd", args.mass_sd, nonnegative=True))
    r = res.results
    lines = []
    for name, disp, sc in (("f_n_hz", "Hz", 1.0), ("k1", "N/m", 1.0), ("c1", "N s/m", 1.0),
                           ("stretch", "mm", 1e3), ("free_length", "mm", 1e3),
                           ("zeta_attachment", "-", 1.0)):
        if name in r:
            lo, hi = r[name]["ci"]
            lines.append(f"{name} = {r[name]['value'] * sc:.6g} {disp}  (95 % {lo * sc:.6g} .. "
                         f"{hi * sc:.6g})")
    c.echo(f"rig {rig.name}: tap test, {res.points_used} samples fitted ({res.model} model)")
    for line in lines:
        c.echo("  " + line)
    for w in res.warnings:
        c.echo(f"  warning: {w}")
    changes = {"attachment.damping": r["c1"]["value"]}
    if "stretch" in r:
        changes["attachment.stretch"] = r["stretch"]["value"]
    elif "free_length" in r:
        changes["attachment.free_length"] = r["free_length"]["value"]
    return res, rd, rig_with(rig, changes), lines


def _run_shaker(args) -> int:
    from ..io import provenance, save_figure
    from ..study.catalogue import load_shaker
    from ..study.fit_shaker import check_known, fit_shaker, shaker_file_text
    from ..study.measured import read_sweeps

    check_known("mass", args.mass)  # the flags before the files
    check_known("force", args.force)
    data = read_sweeps(args.shaker)
    base = load_shaker(args.base) if args.base else None
    res = fit_shaker(data, mass=args.mass, force=args.force)
    c.echo(f"bare shaker: {res.points_used} points fitted (force {res.force_source})")
    units = {"mass": ("g", 1e3), "stiffness": ("N/m", 1.0), "damping": ("N s/m", 1.0),
             "force": ("N", 1.0)}
    for n, p in res.params.items():
        disp, sc = units[n]
        ci = p.get("ci")
        rng = f"  (95 % {ci[0] * sc:.5g} .. {ci[1] * sc:.5g})" if ci and p.get("free") else ""
        c.echo(f"  {n} = {p['value'] * sc:.6g} {disp}{rng}")
    for n, d in res.derived.items():
        c.echo(f"  {n} = {d['value']:.6g} {d.get('unit', '')}")
    for w in res.warnings:
        c.echo(f"  warning: {w}")
    inputs = c.file_inputs(shaker_data=args.shaker, base=args.base) | {"mass": args.mass,
                                                                       "force": args.force}
    prov = provenance(inputs)
    # the shaker file's text first, validated as the shaker reader would: a fitted value it
    # refuses leaves no JSON or plot behind either
    shaker_text = (shaker_file_text(args.out, res, base=base, prov=prov,
                                    protect=(args.shaker, args.base)) if args.out else None)
    if args.json:
        c.emit_json(args, res.to_json(), inputs)
        c.echo(f"JSON: {args.json}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        from ..report.identify import plot_shaker_fit

        save_figure(plot_shaker_fit(res, data), args.plot, prov)
        c.echo(f"plot: {args.plot}")
    if shaker_text is not None:
        from ..io import atomic_write_text

        atomic_write_text(args.out, shaker_text[0])
        c.echo(f"shaker file: {args.out}")
    return 0
