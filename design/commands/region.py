"""`isola-rig region`: the (Ω0, μ) map of where an inner detached curve can exist (Fig. 2)."""

from __future__ import annotations

import os

from . import _common as c
from ..errors import InputError
from ..formulas import DIMENSIONLESS_RANGES

MAX_RESOLUTION = 2000
DEFAULT_LINES = 12  # --lines with --harmonics when not given
DEFAULT_ZETA = 0.001  # Fig. 2 is computed for small damping (Gatti [11]); see docs/isola.md

HELP = "(Omega0, mu) map shaded where no inner detached curve exists for any gamma (Fig. 2)"
DESCRIPTION = HELP + f"""

For every grid point the exact inner gamma-intervals are computed (isola-rig isola); the map
is shaded where there is none, and a second panel shows the width ln(gamma_hi/gamma_lo) of
the widest. The paper's four markers of Fig. 2 are drawn; --rig adds rigs (repeatable).
Fig. 2 is adapted from Gatti [11] and computed for small damping: the default damping is
zeta_s = zeta = {DEFAULT_ZETA} (the boundary moves little with damping: docs/isola.md).
All quantities are dimensionless; a rig is placed at its (Omega0, mu).

--harmonics H|auto adds the boundary of the region for the converged multi-harmonic balance
(cubic law: the map is dimensionless). It is coarser than the map: on --lines rows (fixed mu)
and as many columns (fixed Omega0) that cross the single-harmonic boundary, the inner
interval's two ends are converged at the last cell inside and continued along the line until
they meet (design.physics.mhb_region; the same march at H = 1 checks the map's boundary). The
plot marks those points and says how many lines; JSON adds "converged_boundary" {{harmonics,
lines, coarse: true, note, points [{{along, mu, Omega0, step, harmonics, converged,
single_harmonic, gamma}}]}}.

JSON keys: Omega0 [...], mu [...], zeta_s, zeta, exists [[bool per Omega0] per mu],
width, gamma_lo, gamma_hi (same shape, null where none), rigs [{{name, Omega0, mu,
inner_gamma_intervals, exists}}].

examples:
  isola-rig region --plot fig2.png
  isola-rig region --zeta-s 0.02 --zeta 0.03 --rig models/table3.toml --rig models/table1.toml \\
      --resolution 200 --plot fig2.png --json fig2.json
  isola-rig region --zeta-s 0.02 --zeta 0.03 --harmonics auto --plot fig2_mhb.png"""


def add_arguments(p):
    p.add_argument("--zeta-s", dest="zeta_s", type=float, default=DEFAULT_ZETA,
                   help=f"shaker damping ratio (-), default {DEFAULT_ZETA}")
    p.add_argument("--zeta", type=float, default=DEFAULT_ZETA,
                   help=f"attachment damping ratio c1/(2 m ω_s) (-), default {DEFAULT_ZETA}")
    p.add_argument("--rig", action="append", metavar="RIG.toml", default=[],
                   help="mark a rig on the map (repeatable)")
    p.add_argument("--resolution", type=int, default=120,
                   help="grid points per axis (default 120; 200 takes about 15 s on 2 cores)")
    p.add_argument("--Omega0-max", dest="omega0_max", type=float, default=1.2,
                   help="right end of the Omega0 axis (default 1.2)")
    p.add_argument("--mu-max", dest="mu_max", type=float, default=0.5,
                   help="top of the mu axis (default 0.5)")
    p.add_argument("--workers", type=int, default=None,
                   help="processes for the map (default: the number of cores; at most 4 "
                        "per core)")
    c.add_balance(p, law=False)
    p.add_argument("--lines", type=int, default=None,
                   help="with --harmonics: rows and columns on which the converged boundary is "
                        f"marched (2-200; default {DEFAULT_LINES} each)")
    c.add_outputs(p)


def _axis_range(name: str) -> tuple[float, float]:
    """The axis maxima the map allows: its cells (the first at max/(2 resolution)) within the
    range of ``name`` that the analysis handles (design.formulas.DIMENSIONLESS_RANGES)."""
    lo, hi = DIMENSIONLESS_RANGES[name]
    return float(f"{2 * MAX_RESOLUTION * lo:.6g}"), hi


def _check_flags(args):
    """(ζ_s, ζ, Ω0 max, μ max, workers, H) from the flags, each checked (one line, exit 2)."""
    zs = c.number("--zeta-s", args.zeta_s, nonnegative=True)
    z = c.number("--zeta", args.zeta, nonnegative=True)
    for flag, name, v in (("--zeta-s", "zeta_s", zs), ("--zeta", "zeta", z)):
        if v > DIMENSIONLESS_RANGES[name][1]:
            raise InputError(flag, v, f"must lie between 0 and {DIMENSIONLESS_RANGES[name][1]:g}, "
                             "the range the analysis handles")
    if not (zs > 0 or z > 0):
        raise InputError("--zeta-s/--zeta", (zs, z), "at least one damping ratio must be positive")
    if not 4 <= args.resolution <= MAX_RESOLUTION:
        raise InputError("--resolution", args.resolution, f"must be between 4 and {MAX_RESOLUTION}")
    omax = c.number("--Omega0-max", args.omega0_max, positive=True)
    mmax = c.number("--mu-max", args.mu_max, positive=True)
    for flag, name, v in (("--Omega0-max", "Omega0", omax), ("--mu-max", "mu", mmax)):
        lo, hi = _axis_range(name)
        if not lo <= v <= hi:
            raise InputError(flag, v, f"must lie between {lo:g} and {hi:g} (the map's {name} "
                             f"from 0 to it; the analysis handles {name} "
                             f"{DIMENSIONLESS_RANGES[name][0]:g} to {hi:g})")
    from ..study.executors import check_workers

    workers = check_workers(args.workers) or os.cpu_count() or 1
    H, _ = c.balance_options(args, rig=False)
    c.only_with(args, H is not None, {"lines": DEFAULT_LINES}, "--harmonics H|auto",
                "only the converged boundary is marched on lines")
    if H is not None and not 2 <= args.lines <= 200:
        raise InputError("--lines", args.lines, "must be between 2 and 200")
    return zs, z, omax, mmax, workers, H


def _rigs(paths, zs, z) -> tuple[list, list]:
    """Each rig file's point (Ω0, μ) on the map and whether some γ gives it an inner curve at
    the map's damping; and the files' provenance."""
    from ..physics.isola import gamma_intervals
    from ..physics.params import rig_params
    from ..rig import load_rig

    rigs, inputs = [], []
    for path in paths:
        rig = load_rig(path)
        rp = rig_params(rig)
        iv = gamma_intervals(rp.mu, rp.Omega0, zs, z)
        rigs.append({"name": rig.name, "Omega0": rp.Omega0, "mu": rp.mu,
                     "inner_gamma_intervals": [list(x) for x in iv.inner],
                     "exists": bool(iv.inner)})
        inputs.append(c.rig_inputs(path, rig))
    return rigs, inputs


def _maps(O, M, zs, z, H, lines: int, workers: int):
    """The region map on the grid and, with --harmonics, its converged boundary (on a process
    pool when ``workers`` > 1)."""
    from ..physics.isola import region_map

    if workers == 1:
        rm = region_map(O, M, zs, z)
        return rm, None if H is None else _converged(rm, H, lines, None)
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=workers) as ex:
        rm = region_map(O, M, zs, z, executor=ex)
        return rm, None if H is None else _converged(rm, H, lines, ex)


def run(args) -> int:
    import numpy as np

    from ..physics.isola import gamma_intervals

    c.check_outputs(args, "json", "plot")
    zs, z, omax, mmax, workers, H = _check_flags(args)
    rigs, rig_inputs = _rigs(args.rig, zs, z)
    n = args.resolution
    # cell centres: μ and Ω0 must be positive, the axes start at 0 as in Fig. 2
    O = (np.arange(n) + 0.5) * omax / n
    M = (np.arange(n) + 0.5) * mmax / n
    rm, boundary = _maps(O, M, zs, z, H, args.lines, workers)
    frac = float(rm.exists.mean())
    c.echo(f"zeta_s = {zs:.4g}, zeta = {z:.4g}: an inner detached curve exists for some gamma on "
           f"{frac * 100:.1f} % of the {n} x {n} grid (Omega0 up to {omax:g}, mu up to {mmax:g})")
    for m, O0, mu, label in _paper_points():
        ex_ = bool(gamma_intervals(mu, O0, zs, z).inner)
        c.echo(f"  {label}: {'inner detached curve possible' if ex_ else 'none (shaded)'}")
    for r in rigs:
        c.echo(f"  rig {r['name']} (Omega0 = {r['Omega0']:.4g}, mu = {r['mu']:.4g}): "
               f"{'inner detached curve possible' if r['exists'] else 'none (shaded)'}")
    inputs = {"zeta_s": zs, "zeta": z, "resolution": n, "Omega0_max": omax, "mu_max": mmax,
              "rigs": rig_inputs, "harmonics": args.harmonics, "lines": args.lines}
    result = rm.to_json() | {"rigs": rigs}
    if boundary is not None:
        result["converged_boundary"] = _boundary_json(boundary, args.harmonics, args.lines)
        _print_boundary(boundary, args.lines)
    fig = None
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        from ..report.region import plot_converged_boundary, region_figure

        fig = region_figure(rm, rigs=[(r["name"], r["Omega0"], r["mu"]) for r in rigs])
        if boundary is not None:
            plot_converged_boundary(fig.axes[0], boundary, args.harmonics, args.lines)
    c.emit_json(args, result, inputs)
    if fig is not None:
        from ..io import provenance, save_figure

        save_figure(fig, args.plot, provenance(inputs))
    return 0


def _converged(rm, H, lines, executor):
    from ..physics.mhb_region import converged_boundary

    return converged_boundary(rm, H, lines=lines, executor=executor)


def _boundary_json(points, harmonics, lines) -> dict:
    return {"harmonics": harmonics, "law": "cubic", "lines": lines, "coarse": True,
            "note": f"converged boundary only where {lines} rows and {lines} columns cross the "
                    "single-harmonic boundary (marched by continuation of the interval's ends)",
            "points": [p.to_json() for p in points]}


def _print_boundary(points, lines) -> None:
    ok = [p for p in points if p.converged]
    c.echo(f"converged balance: boundary on {len(ok)} of {len(points)} crossings of {lines} rows "
           f"and {lines} columns")
    for p in points:
        if p.converged:
            sh = "-" if p.single_harmonic is None else f"{p.single_harmonic:.5g}"
            c.echo(f"  {'row mu' if p.along == 'Omega0' else 'column Omega0'} = "
                   f"{p.mu if p.along == 'Omega0' else p.Omega0:.4g}: {p.along} = "
                   f"{p.Omega0 if p.along == 'Omega0' else p.mu:.5g} (H = {p.harmonics}; "
                   f"single-harmonic {sh})")
        else:
            c.echo(f"  {p.along} line at mu = {p.mu:.4g}, Omega0 = {p.Omega0:.4g}: not found ({p.note})")


def _paper_points():
    from ..report.region import PAPER_MARKERS

    return PAPER_MARKERS
