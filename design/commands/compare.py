"""`isola-rig compare`: measured stepped sines against a rig's prediction."""

from __future__ import annotations

from . import _common as c

HELP = "measured stepped sines against the rig's predicted FRC: branches, jumps, was the isola seen"
DESCRIPTION = HELP + """

DATA.csv is a measured-sweep file (docs/measured-data.md; `sweep --csv` writes the same
format), or several, e.g. one per sweep (each sweep's label in one file only). Each point is put on the stable solution nearest in amplitude (the main curve or
the inner detached curve's lower branch), or on none when that one is further than the
tolerance (--tol, relative; default max(5 %, 4 x the data's noise, estimated from the
scatter of each sweep)); a point still on the orbit its sweep was following, up to 0.5 Hz
past that orbit's loss of stability, is put on it and flagged (past_stability_loss). The jumps found in each sweep (a factor 1.5 between steps) are
listed beside the predicted ones: the stepped sine on the rig's branches, each sweep started
on the branch its first points sit on, stability by the monodromy of the multi-harmonic
orbit (Neimark-Sacker points; folds from the harmonic balance), amplitudes with the
multi-harmonic correction (--law). The verdict: the inner detached curve was
observed where a sweep has 3 or more settled consecutive points nearest to its lower branch
(within a factor 2, inside the tolerance or not: a built rig off its file still shows it)
with the main curve at least 1.25x above.

Units: Hz, m/s². JSON keys: points (sweep, f_hz, acc, branch, nearest_branch, rel_error, nearest_acc,
predicted_branch, predicted_acc, main_acc, settled, past_stability_loss, line), jumps_measured, jumps_predicted,
isola_observed, isola_observed_hz, isola_runs, tolerance, noise, predicted_inner_curve.

examples:
  isola-rig sweep models/table3.toml --from 29 --to 15 --start ramp --csv c.csv --label c
  isola-rig compare models/table3.toml c.csv --plot compare.png --json compare.json"""


def add_arguments(p):
    c.add_rig(p)
    p.add_argument("data", metavar="DATA.csv", nargs="+",
                   help="measured-sweep file(s) (docs/measured-data.md): one with all the sweeps, "
                        "or one per sweep (each sweep's label once)")
    p.add_argument("--tol", type=float, metavar="REL",
                   help="largest relative error of a point on a branch (default max(0.05, 4 x noise))")
    p.add_argument("--law", choices=("exact", "cubic"), default="exact",
                   help="the lines' force law of the prediction (default exact, Eq. 3)")
    p.add_argument("--labels", default="mhb", metavar="SOURCE",
                   help="stability labels: mhb (default), slow_flow, floquet, floquet_ns, "
                        "inner_curve:mhb")
    c.add_outputs(p)


def _print(res, rig) -> None:
    pts = res.points
    c.echo(f"rig {rig.name}: {len(pts)} measured points in "
           f"{len({p['sweep'] for p in pts})} sweeps; tolerance {res.tolerance:.3g}"
           + ("" if res.noise is None else f" (noise of the data {res.noise:.2g})"))
    for lab in dict.fromkeys(p["sweep"] for p in pts):
        sel = [p for p in pts if p["sweep"] == lab]
        n = {b: sum(p["branch"] == b for p in sel) for b in ("main", "detached", "none")}
        c.echo(f"  sweep {lab}: {sel[0]['f_hz']:g} -> {sel[-1]['f_hz']:g} Hz, {len(sel)} points: "
               f"{n['main']} on the main curve, {n['detached']} on the detached curve's lower "
               f"branch, {n['none']} on none")
        past = [p for p in sel if p.get("past_stability_loss")]
        if past:
            where = ", ".join(f"{p['f_hz']:g}" for p in past)
            c.echo(f"    {len(past)} of them still on the {past[0]['branch']} curve's orbit just "
                   f"past its loss of stability ({where} Hz): the departure is slow there")
    for j in res.jumps_measured:
        c.echo(f"  measured jump, sweep {j['sweep']}: {j['direction']} at {j['f_before_hz']:g} -> "
               f"{j['f_hz']:g} Hz ({j['acc_before']:.4g} -> {j['acc_after']:.4g} m/s², "
               f"{j.get('from_branch', '?')} -> {j.get('to_branch', '?')})")
    for j in res.jumps_predicted:
        f = "" if j.get("f_model_hz") is None else f" (boundary {j['f_model_hz']:.2f} Hz, {j['kind']})"
        early = c.EARLY_JUMP if j.get("early") else ""
        c.echo(f"  predicted jump, sweep {j['sweep']}: {j['direction']} at {j['f_before_hz']:g} -> "
               f"{j['f_hz']:g} Hz{f}, {j['from_branch']} -> {j['to_branch']}{early}")
    ic = res.inner
    if ic is not None and ic.stable_hz is not None:
        c.echo(f"  predicted lower branch of the inner detached curve: {ic.stable_hz[0]:.2f} - "
               f"{ic.stable_hz[1]:.2f} Hz (band {ic.band_hz[0]:.2f} - {ic.band_hz[1]:.2f} Hz)")
    elif ic is None:
        c.echo("  the rig has no inner detached curve (prediction)")
    if res.isola_observed:
        runs = ", ".join(f"sweep {r['sweep']} {r['from_hz']:g}-{r['to_hz']:g} Hz ({r['points']} points)"
                         for r in res.isola_runs)
        c.echo(f"verdict: the inner detached curve was observed, {res.isola_observed_hz[0]:g} - "
               f"{res.isola_observed_hz[1]:g} Hz ({runs})")
        off = [r for r in res.isola_runs if not r["on_prediction"]]
        if off:
            worst = max(r["max_rel_error"] for r in off)
            c.echo(f"  but its points lie up to {100 * worst:.0f} % from the rig file's lower branch, "
                   f"beyond the tolerance {100 * res.tolerance:.0f} %: the built rig differs from "
                   "the file (isola-rig fit finds its parameters)")
    else:
        low = [p for p in pts if p["branch"] == "none" and p["main_acc"]
               and p["main_acc"] >= 1.25 * p["acc"]]
        hint = (f"; {len(low)} points lie well below the main curve on no predicted branch: the "
                "built rig may differ from the file (isola-rig fit finds its parameters)") if low else ""
        c.echo(f"verdict: the inner detached curve was not observed{hint}")


def run(args) -> int:
    from ..io import provenance, save_figure
    from ..rig import load_rig
    from ..study.identify import compare
    from ..study.measured import read_sweep_files

    c.check_outputs(args, "json", "plot")
    rig = load_rig(args.rig)
    data = read_sweep_files(args.data)
    res = compare(rig, data, tol=args.tol, law=args.law, labels=args.labels)
    _print(res, rig)
    inputs = c.rig_inputs(args.rig, rig) | c.file_inputs(data=args.data) | {
        "tol": args.tol, "law": args.law, "labels": args.labels}
    c.emit_json(args, res.to_json(), inputs)
    if args.json:
        c.echo(f"JSON: {args.json}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        from ..report.identify import plot_comparison

        save_figure(plot_comparison(res), args.plot, provenance(inputs))
        c.echo(f"plot: {args.plot}")
    return 0
