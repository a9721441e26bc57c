"""`isola-rig frc`: the harmonic-balance frequency response curve with stability."""

from __future__ import annotations

import numpy as np

from . import _common as c
from ..formulas import DRIVE_RANGE_TEXT
from ..errors import InputError

HELP = "frequency response curve: every branch, its stability, folds and Neimark-Sacker points"
DESCRIPTION = HELP + """

With a rig file the axes are frequency in Hz and the acceleration amplitude of the
suspended mass in m/s² (as in the paper's Fig. 9); with dimensionless input
(--mu --Omega0 --gamma --zeta-s --zeta) they are Ω and the amplitude Y of the suspended
mass (Fig. 3). Stability from the averaged slow flow, refined by Floquet multipliers of the
periodic orbit around each Neimark-Sacker point (skip with --no-floquet).

JSON: branches (kind "main"/"detached"; f_hz, acc [m/s²], W, Y_s, Y [m], phases [deg]
relative to the force, stability, stability_slow_flow) and
special_points (kind "fold"/"neimark_sacker", method "slow_flow"/"floquet", f_hz, acc, branch).
For dimensionless input the arrays are Omega, Y, W (dimensionless) instead.

--harmonics H|auto computes the curve by the converged multi-harmonic balance instead (odd
harmonics 1..H, pseudo-arclength continuation from the single-harmonic curve, stability
from the monodromy of each balanced orbit; special points kind fold / neimark_sacker /
symmetry_breaking, method "mhb"). For a rig file the force law is then --law exact by
default (Eq. 3, the lines' own geometric law, which Drake simulates; --law cubic for Eq. 4a,
its Maclaurin expansion); dimensionless input has the cubic law only. The arrays are the
first harmonic (acc: the acceleration amplitude of the suspended mass at the drive
frequency, what a lab reads); the JSON adds harmonics, law, convergence (largest relative
change from H - 2), notes and per branch harmonic_amplitudes {harmonics, W, Y_s, Y [m], acc
[m/s²]} (per point, per harmonic; dimensionless for dimensionless input); stability is the
monodromy's and stability_slow_flow is null. The plot always overlays the single-harmonic
curve (grey) under the converged one when H > 1. A balance that does not converge is an
error (one line, exit 2, nothing written).

examples:
  isola-rig frc models/table3.toml --fmin 15 --fmax 45 --plot fig9.png --json frc.json
  isola-rig frc --mu 0.2 --Omega0 0.2 --gamma 0.022 --zeta-s 0.02 --zeta 0.03 --plot fig3a.png
  isola-rig frc models/table3.toml --fmin 15 --fmax 45 --harmonics auto --plot fig9_mhb.png
  isola-rig frc --mu 0.2 --Omega0 0.2 --gamma 0.022 --zeta-s 0.02 --zeta 0.03 --harmonics 9"""


OMEGA_RANGE = (0.2, 1.8)  # the default --Omega-min, --Omega-max
_OMEGA_FLAGS = {"omega_min": "--Omega-min", "omega_max": "--Omega-max"}


def add_arguments(p):
    c.add_rig(p, optional=True)
    p.add_argument("--fmin", type=float, help="lowest frequency, Hz (rig input; default 0.5 f_s)")
    p.add_argument("--fmax", type=float,
                   help="highest frequency, Hz (rig input; default 1.4 f_s). Both within the "
                        f"drive frequencies the analysis handles: {DRIVE_RANGE_TEXT} times f_s")
    c.add_dimensionless(p)
    p.add_argument("--Omega-min", dest="omega_min", type=float,
                   help=f"lowest Ω for dimensionless input (default {OMEGA_RANGE[0]:g})")
    p.add_argument("--Omega-max", dest="omega_max", type=float,
                   help=f"highest Ω for dimensionless input (default {OMEGA_RANGE[1]:g}); both "
                        f"within {DRIVE_RANGE_TEXT}")
    p.add_argument("--points", type=int, default=2000, help="frequencies in the grid (default 2000)")
    p.add_argument("--no-floquet", dest="floquet", action="store_false",
                   help="slow-flow stability only (skip the Floquet refinement)")
    c.add_balance(p)
    c.add_outputs(p)


def _inputs(args):
    """(p, rp or None, grid in Ω, rig or None, inputs for the provenance) from the arguments."""
    from ..formulas import check_drive
    from ..physics.params import params_from_cli, rig_params
    from ..rig import load_rig

    if args.points < 10 or args.points > 200000:
        raise InputError("--points", args.points, "must be between 10 and 200000")
    dims = [args.mu, args.Omega0, args.gamma, args.zeta_s, args.zeta]
    if args.rig is not None:
        c.refuse_dimensionless_with_rig(args)
        c.check_unused(args, _OMEGA_FLAGS, "dimensionless input (--mu --Omega0 --gamma "
                       "--zeta-s --zeta)", "with a rig file give --fmin/--fmax (Hz)")
        rig = load_rig(args.rig)
        rp = rig_params(rig)
        fmin = args.fmin if args.fmin is not None else 0.5 * rp.f_s_hz
        fmax = args.fmax if args.fmax is not None else 1.4 * rp.f_s_hz
        fmin, fmax = c.frequency_range("--fmin", fmin, "--fmax", fmax)
        for flag, f in (("--fmin", fmin), ("--fmax", fmax)):
            check_drive(flag, f, rp.Omega0, rp.f_s_hz)
        grid = np.linspace(fmin, fmax, args.points) / rp.f_s_hz
        return rp.dimensionless, rp, grid, rig, c.rig_inputs(args.rig, rig)
    if args.fmin is not None or args.fmax is not None:
        raise InputError("--fmin/--fmax", (args.fmin, args.fmax),
                         "need a RIG file; for dimensionless input use --Omega-min/--Omega-max")
    c.require_dimensionless(args)
    p = params_from_cli(*dims)
    lo, hi = c.frequency_range(
        "--Omega-min", OMEGA_RANGE[0] if args.omega_min is None else args.omega_min,
        "--Omega-max", OMEGA_RANGE[1] if args.omega_max is None else args.omega_max, unit="-")
    for flag, O in (("--Omega-min", lo), ("--Omega-max", hi)):
        check_drive(flag, O, p.Omega0)
    return p, None, np.linspace(lo, hi, args.points), None, {"params": p}


def _arrays(p, rp, Om, r) -> dict:
    """The JSON arrays of solutions (Ω, r): Hz and SI for a rig, dimensionless otherwise."""
    from ..physics.hb import acceleration, complex_amplitudes

    Ys, W, Y = complex_amplitudes(Om, r, p)
    # phases in degrees of x = Re(X e^{iωt}) relative to the force F cos ωt
    phases = {"phase_W_deg": np.degrees(np.angle(W)), "phase_Y_s_deg": np.degrees(np.angle(Ys)),
              "phase_Y_deg": np.degrees(np.angle(Y))}
    if rp is None:
        return {"Omega": Om, "Y": np.abs(Y), "W": np.abs(W), "Y_s": np.abs(Ys)} | phases
    return {"f_hz": Om * rp.f_s_hz, "acc": acceleration(Om, r, p, rp.omega_s, rp.x_scale),
            "W": np.abs(W) * rp.x_scale, "Y_s": np.abs(Ys) * rp.x_scale,
            "Y": np.abs(Y) * rp.x_scale, "Omega": Om} | phases


def _special_json(p, rp, sp) -> dict:
    if not np.isfinite(sp.Omega):
        return {"kind": sp.kind, "method": sp.method, "branch": sp.branch, "converged": False,
                "note": sp.note, ("f_hz" if rp else "Omega"): None, ("acc" if rp else "Y"): None}
    a = _arrays(p, rp, np.array([sp.Omega]), np.array([sp.r]))
    d = {"kind": sp.kind, "method": sp.method, "branch": sp.branch, "converged": sp.converged}
    if rp is not None:
        d |= {"f_hz": float(a["f_hz"][0]), "acc": float(a["acc"][0]), "W": float(a["W"][0])}
    else:
        d |= {"Omega": float(a["Omega"][0]), "Y": float(a["Y"][0]), "W": float(a["W"][0])}
    if sp.note:
        d["note"] = sp.note
    return d


def _mhb_arrays(res, b, rp) -> dict:
    """The JSON arrays of an MHB branch: the first harmonic as :func:`_arrays`, and
    ``harmonic_amplitudes`` per point and harmonic."""
    from ..physics.mhb import Basis

    bs = Basis(b.harmonics, alias=res.system.law.alias)
    ys, w = bs.complex_coefficients(b.x, 0), bs.complex_coefficients(b.x, 1)
    y = ys - w
    X = 1.0 if rp is None else rp.x_scale
    phases = {"phase_W_deg": np.degrees(np.angle(w[:, 0])),
              "phase_Y_s_deg": np.degrees(np.angle(ys[:, 0])),
              "phase_Y_deg": np.degrees(np.angle(y[:, 0]))}
    ha = {"harmonics": list(b.harmonics), "W": np.abs(w) * X, "Y_s": np.abs(ys) * X,
          "Y": np.abs(y) * X}
    if rp is None:
        out = {"Omega": b.Omega, "Y": np.abs(y[:, 0]), "W": np.abs(w[:, 0]), "Y_s": np.abs(ys[:, 0])}
    else:
        out = {"f_hz": b.Omega * rp.f_s_hz, "acc": b.acc, "W": np.abs(w[:, 0]) * X,
               "Y_s": np.abs(ys[:, 0]) * X, "Y": np.abs(y[:, 0]) * X, "Omega": b.Omega}
        ha["acc"] = b.acc_harmonics
    return out | phases | {"harmonic_amplitudes": ha}


def _mhb_special_json(res, rp, sp, arrays) -> dict:
    """A special point of the balance: the branch point inserted there (its first harmonic)."""
    b = res.branches[sp.branch]
    d = {"kind": sp.kind, "method": sp.method, "branch": sp.branch, "converged": sp.converged}
    if not np.isfinite(sp.Omega):
        return d | {("f_hz" if rp else "Omega"): None, ("acc" if rp else "Y"): None, "note": sp.note}
    k = int(np.argmin(np.abs(b.Omega - sp.Omega) + np.abs(b.r - sp.r) / max(sp.r, 1e-300)))
    a = arrays[sp.branch]
    if rp is not None:
        d |= {"f_hz": float(sp.Omega * rp.f_s_hz), "acc": float(a["acc"][k]), "W": float(a["W"][k])}
    else:
        d |= {"Omega": float(sp.Omega), "Y": float(a["Y"][k]), "W": float(a["W"][k])}
    if sp.note:
        d["note"] = sp.note
    return d


def _compute(args, p, rp, grid, rig):
    """(FRC, single-harmonic FRC for the overlay or None, branches JSON, specials JSON, extra
    JSON keys) by the single-harmonic or the converged balance."""
    from ..physics.response import frc

    H, law = c.balance_options(args, rig is not None)
    if H is None:
        res = frc(grid, p, floquet=args.floquet)
        branches = [{"kind": b.kind, "closed": b.closed, **_arrays(p, rp, b.Omega, b.r),
                     "stability": list(b.labels()), "stability_slow_flow": list(b.stability)}
                    for b in res.branches]
        specials = [_special_json(p, rp, sp) for sp in res.special_points]
        src = "floquet near Neimark-Sacker points, slow flow elsewhere" if args.floquet else "slow_flow"
        return res, None, branches, specials, {"stability_source": src}
    from ..physics import mhb

    if not args.floquet:
        raise InputError("--no-floquet", True, "applies to the single-harmonic curve; with "
                         "--harmonics stability comes from the monodromy of the balanced orbits")
    system = mhb.system_from_rig(rig, law) if rig is not None else mhb.system_from_params(p, law)
    res = mhb.mhb_frc(system, grid, harmonics=H, stability=True, max_harmonics=args.max_harmonics)
    arrays = [_mhb_arrays(res, b, rp) for b in res.branches]
    branches = [{"kind": b.kind, "closed": b.closed, **a, "stability": list(b.stability),
                 "stability_slow_flow": None} for b, a in zip(res.branches, arrays)]
    specials = [_mhb_special_json(res, rp, sp, arrays) for sp in res.special_points]
    extra = {"stability_source": "monodromy of the balanced orbits (mhb)",
             "harmonics": res.harmonics, "law": res.law,
             "convergence": res.convergence if np.isfinite(res.convergence) else None,
             "notes": list(res.notes)}
    over = frc(grid, p, floquet=False, special_points=False) if res.harmonics > 1 else None
    return res, over, branches, specials, extra


def run(args) -> int:
    c.check_outputs(args, "json", "plot")
    p, rp, grid, rig, inputs = _inputs(args)
    inputs |= {"grid": [float(grid[0]), float(grid[-1]), int(grid.size)], "floquet": args.floquet,
               "harmonics": args.harmonics, "law": args.law}
    res, over, branches, specials, extra = _compute(args, p, rp, grid, rig)
    result = {"params": p, "branches": branches, "special_points": specials} | extra
    _print_summary(res, rp, specials)
    if "harmonics" in extra:
        conv = extra["convergence"]
        c.echo(f"converged balance: odd harmonics 1..{extra['harmonics']}, {extra['law']} law"
               + (f", largest change from H - 2 on the curve {conv:.2g}" if conv is not None else ""))
        for note in extra["notes"]:
            c.echo(f"  note: {note}")
    fig = None
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ..report.plots import plot_frc, plot_overlay

        fig, ax = plt.subplots(figsize=(7.5, 5))
        title = (f"{rig.name}: " if rig else "") + (f"μ={p.mu:.4g}, Ω0={p.Omega0:.4g}, "
                                                     f"γ={p.gamma:.4g}, ζs={p.zeta_s:.3g}, ζ={p.zeta:.3g}")
        if over is not None:
            plot_overlay(over, ax, rig_params=rp)
            title += f"\nconverged balance H = {res.harmonics} ({res.law} law); grey: single-harmonic"
        plot_frc(res, ax=ax, rig_params=rp, title=title)
    # outputs last, each atomic
    c.emit_json(args, result, inputs)
    if fig is not None:
        from ..io import provenance, save_figure

        save_figure(fig, args.plot, provenance(inputs))
    return 0


def _print_summary(res, rp, specials) -> None:
    from ..report.text import hz_interval, interval, kind_words

    for bi, b in enumerate(res.branches):
        lo, hi = b.Omega.min(), b.Omega.max()
        span = (f"{hz_interval(lo * rp.f_s_hz, hi * rp.f_s_hz)} Hz" if rp
                else f"Ω {interval(lo, hi, '{:.4g}')}")
        c.echo(f"branch {bi}: {b.kind}{' (closed)' if b.closed else ''}, {span}")
    for d in specials:
        kind, method = kind_words(d["kind"]), d["method"].replace("_", " ")
        if d.get("f_hz" if rp else "Omega") is None:
            c.echo(f"  {kind} ({method}) on branch {d['branch']}: not found ({d.get('note', '')})")
            continue
        if rp:
            c.echo(f"  {kind:<15} {method:<10} branch {d['branch']}: {d['f_hz']:.2f} Hz, "
                   f"{d['acc']:.4g} m/s²")
        else:
            c.echo(f"  {kind:<15} {method:<10} branch {d['branch']}: Ω = {d['Omega']:.6f}, "
                   f"Y = {d['Y']:.4g}")
