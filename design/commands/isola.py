"""`isola-rig isola`: the exact γ-intervals of inner (and outer) detached curves, with any damping."""

from __future__ import annotations

import math

from . import _common as c
from ..errors import InputError

HELP = "singular points and exact gamma-intervals of inner/outer detached curves; a rig's margin"
DESCRIPTION = HELP + """

Every γ at which the frequency response changes topology is found from a resultant (complete,
no starting guesses) and classified: "isola_centre" (a detached curve is born or vanishes as
a point) or "simple_bifurcation" (two branches touch and reconnect). Between them the
topology is constant; the intervals with a detached curve below the main curve (inner, in
the relative displacement W) and above it (outer) are listed. See docs/isola.md.

With a rig file, also: its gamma, whether it is inside an inner interval, the margin
(natural-log distance of gamma to the nearer end of its inner interval: > 0 inside, < 0
outside, null if no inner interval exists), the isola's band in Hz and the amplitude gap
(smallest ratio of main-curve to isola acceleration of the suspended mass across the band).
With dimensionless input, --gamma adds the same (band in Ω, dimensionless).

JSON keys: singular_points [{gamma, Omega, W, kind, event}], inner_gamma_intervals
[[lo, hi], ...], outer_gamma_intervals; for a rig also gamma, inside, margin, isola_band_hz
[f_lo, f_hi], amplitude_gap (and f_hz per singular point). Dimensionless: Omega, W (-).

--harmonics H|auto: the singular points and intervals of the converged multi-harmonic
balance (design.physics.mhb_singular: the single-harmonic points continued through
H = 3, 5, ... until they change by < 1e-5), with the same keys plus harmonics, law and notes.
For a rig the force law is --law exact by default (Eq. 3, the lines' own law, which Drake
simulates; --law cubic for Eq. 4a): with it the interval is one of force amplitude F, and
inner_force_intervals / outer_force_intervals give it in N (singular points carry force);
inner_gamma_intervals are then in the equivalent gamma k3 F²/(mu k_s³) of the law's Maclaurin
cubic at that F, so the margin, ln distance of gamma, is the ln distance of F² either way.
isola_band_hz and amplitude_gap come from the converged balance's detached curve (first
harmonics). Dimensionless input has the cubic law only.

examples:
  isola-rig isola --mu 0.2 --Omega0 0.2 --zeta-s 0.02 --zeta 0.03
  isola-rig isola models/table3.toml --json isola.json
  isola-rig isola models/table3.toml --harmonics auto --law exact"""


def add_arguments(p):
    c.add_rig(p, optional=True)
    c.add_dimensionless(p, linear=False)  # a point against the γ-intervals: γ > 0
    c.add_balance(p)
    c.add_outputs(p, plot=False)


def _mhb_rig(rig, H, law, max_harmonics: int = 41) -> dict:
    """The keys of :func:`isola.rig_isola` from the converged balance (and its extra keys)."""
    from ..physics.mhb_singular import mhb_force_intervals
    from ..physics.params import gamma_upper_eq2, rig_params
    from ..physics.response import inner_curve, mhb_amplitude_gap

    rp = rig_params(rig)
    iv = mhb_force_intervals(rig, H, law=law, max_harmonics=max_harmonics)
    g = rp.gamma
    out = iv.to_json()
    for d, sp in zip(out["singular_points"], iv.singular_points):
        d["f_hz"] = sp.Omega * rp.f_s_hz
    inside = any(lo <= g <= hi for lo, hi in iv.inner)
    ic = (inner_curve(rp, method="mhb", harmonics=H, law=law, max_harmonics=max_harmonics)
          if inside else None)
    out |= {"gamma": g, "force": rig.shaker.force, "inside": bool(inside), "margin": iv.margin(g),
            "isola_band_hz": None if ic is None else list(ic.band_hz),
            "amplitude_gap": None if ic is None else mhb_amplitude_gap(ic),
            "mu": rp.mu, "Omega0": rp.Omega0, "zeta_s": rp.zeta_s, "zeta": rp.zeta,
            "f_s_hz": rp.f_s_hz, "gamma_upper_eq2": gamma_upper_eq2(rp.mu, rp.Omega0),
            "notes": list(iv.notes)}
    return out


def _print_mhb(out) -> None:
    c.echo(f"converged balance: odd harmonics up to {out['harmonics']}, {out['law']} law")
    if out.get("inner_force_intervals") is not None:
        fmt = ", ".join(f"[{lo:.5g}, {hi:.5g}]" for lo, hi in out["inner_force_intervals"]) or "none"
        c.echo(f"inner detached curve for force amplitude F in (N): {fmt}")
    for note in out.get("notes", []):
        c.echo(f"  note: {note}")


def run(args) -> int:
    c.check_outputs(args, "json")
    H, law = c.balance_options(args, args.rig is not None)
    if args.rig is not None:
        c.refuse_dimensionless_with_rig(args)
        out, inputs = _rig_region(args, H, law)
    else:
        out, inputs = _dimensionless_region(args, H)
    c.emit_json(args, out, inputs)
    return 0


def _rig_region(args, H, law) -> tuple[dict, dict]:
    """The rig file's point, its γ-intervals and whether it is inside (printed, and as JSON)."""
    from ..physics import isola
    from ..report.text import hz_interval
    from ..rig import load_rig

    rig = load_rig(args.rig)
    out = isola.rig_isola(rig) if H is None else _mhb_rig(rig, H, law, args.max_harmonics)
    inputs = c.rig_inputs(args.rig, rig) | {"harmonics": args.harmonics, "law": args.law}
    c.echo(f"rig {rig.name}: mu = {out['mu']:.6g}, Omega0 = {out['Omega0']:.6g}, "
           f"gamma = {out['gamma']:.6g}, zeta_s = {out['zeta_s']:.4g}, zeta = {out['zeta']:.4g}")
    _print_points(out["singular_points"], out["f_s_hz"])
    _print_intervals(out)
    if H is not None:
        _print_mhb(out)
    c.echo(f"Eq. (2), undamped upper limit: {out['gamma_upper_eq2']:.6g}")
    if out["inside"] and out["isola_band_hz"] is not None:
        lo, hi = out["isola_band_hz"]
        c.echo(f"inside: yes, margin {out['margin']:+.4f} (ln); inner detached curve "
               f"{hz_interval(lo, hi)} Hz; amplitude gap {out['amplitude_gap']:.4g}")
    else:
        m = out["margin"]
        c.echo("inside: no" + (f", margin {m:+.4f} (ln)" if math.isfinite(m)
                               else " (no inner interval at any gamma)"))
    return out, inputs


def _dimensionless_region(args, H) -> tuple[dict, dict]:
    """The γ-intervals of (μ, Ω0, ζ_s, ζ) from the flags, and the point --gamma if given."""
    from ..physics import isola
    from ..physics.params import CLI_FLAGS, Params, check_ranges, gamma_upper_eq2

    c.require_dimensionless(args, ("mu", "Omega0", "zeta_s", "zeta"))
    for flag, v in (("--mu", args.mu), ("--Omega0", args.Omega0), ("--zeta-s", args.zeta_s),
                    ("--zeta", args.zeta)):
        c.number(flag, v, positive=flag in ("--mu", "--Omega0"),
                 nonnegative=flag not in ("--mu", "--Omega0"))
    if not (args.zeta_s > 0 or args.zeta > 0):
        raise InputError("--zeta-s/--zeta", (args.zeta_s, args.zeta),
                         "at least one damping ratio must be positive")
    g0 = c.number("--gamma", args.gamma, positive=True) if args.gamma is not None else 0.0
    check_ranges(Params(args.mu, args.Omega0, g0, args.zeta_s, args.zeta), names=CLI_FLAGS)
    if H is None:
        iv = isola.gamma_intervals(args.mu, args.Omega0, args.zeta_s, args.zeta)
    else:
        from ..physics.mhb_singular import mhb_gamma_intervals

        iv = mhb_gamma_intervals(args.mu, args.Omega0, args.zeta_s, args.zeta, H,
                                 max_harmonics=args.max_harmonics)
    out = iv.to_json()
    inputs = {"mu": args.mu, "Omega0": args.Omega0, "zeta_s": args.zeta_s, "zeta": args.zeta,
              "gamma": args.gamma, "harmonics": args.harmonics, "law": args.law}
    c.echo(f"mu = {args.mu:.6g}, Omega0 = {args.Omega0:.6g}, zeta_s = {args.zeta_s:.4g}, "
           f"zeta = {args.zeta:.4g}")
    _print_points(out["singular_points"], None)
    _print_intervals(out)
    if H is not None:
        out["notes"] = list(iv.notes)
        _print_mhb(out)
    out["gamma_upper_eq2"] = gamma_upper_eq2(args.mu, args.Omega0)
    c.echo(f"Eq. (2), undamped upper limit: {out['gamma_upper_eq2']:.6g}")
    if args.gamma is not None:
        out |= _at_gamma(args, iv, H)
    return out, inputs


def _at_gamma(args, iv, H) -> dict:
    """Whether the point --gamma is inside, its margin, the band and gap of its inner curve."""
    from ..physics import isola
    from ..physics.params import Params
    from ..report.text import interval

    g = c.number("--gamma", args.gamma, positive=True)
    p = Params(args.mu, args.Omega0, g, args.zeta_s, args.zeta)
    if H is None:
        band = isola.isola_band(p)
        gap = isola.amplitude_gap(p) if band else None
        m = isola.margin(p)
    else:
        from ..physics.response import inner_curve, mhb_amplitude_gap

        m = iv.margin(g)
        ic = (inner_curve(p, method="mhb", harmonics=H, max_harmonics=args.max_harmonics)
              if m > 0 else None)
        band = None if ic is None else ic.band
        gap = None if ic is None else mhb_amplitude_gap(ic)
    out = {"gamma": g, "inside": any(lo <= g <= hi for lo, hi in iv.inner),
           "margin": m, "isola_band": None if band is None else list(band), "amplitude_gap": gap}
    mtxt = (f"margin {m:+.4f} (ln)" if math.isfinite(m) else "no inner interval at any gamma")
    c.echo(f"gamma = {g:.6g}: inside {'yes' if out['inside'] else 'no'}, {mtxt}"
           + (f", band Omega {interval(*band, '{:.5f}')}, amplitude gap {gap:.4g}" if band else ""))
    return out


def _print_points(points, f_s_hz) -> None:
    if not points:
        c.echo("no singular points: the response is single-valued in topology for every gamma")
        return
    c.echo("singular points (topology changes):")
    for sp in points:
        f = f"  f = {sp['Omega'] * f_s_hz:7.2f} Hz" if f_s_hz else ""
        c.echo(f"  gamma = {sp['gamma']:.6g}  Omega = {sp['Omega']:.5f}  W = {sp['W']:.4g}{f}  "
               f"{sp['kind']} ({sp['event']})")


def _print_intervals(out) -> None:
    def fmt(ivs):
        return ", ".join(f"[{lo:.6g}, {hi:.6g}]" for lo, hi in ivs) or "none"

    c.echo(f"inner detached curve for gamma in: {fmt(out['inner_gamma_intervals'])}")
    c.echo(f"outer detached curve for gamma in: {fmt(out['outer_gamma_intervals'])}")
