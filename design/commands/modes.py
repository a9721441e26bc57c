"""`isola-rig modes`: static equilibrium and labelled linear modes of the rig's Drake model."""

from __future__ import annotations

from . import _common as c

HELP = "static sag/tilt under gravity and the labelled linear modes of the Drake rig model"
DESCRIPTION = HELP + """

Builds the rig as a Drake MultibodyPlant (n = 1, 2 or 4 pairs of lines; the rig needs
attachment.tube_diameter), finds its static equilibrium under gravity and linearises
about it. Each mode: natural frequency (Hz), damping ratio and a label (shaker, axial
attachment, lateral, tilt/wobble, torsion). The two axial-coupled modes are shown beside
the linear 2-dof model, Eq. (1) with k3 = 0.

Terminal: Hz, mm, degrees, N. JSON (SI): "modes" (each f_hz, zeta, label, direction,
energy), "equilibrium" (sag m, tilt rad, roll rad, lateral m, x_s m, z m, line_tensions N),
"lumped_modes" (f_hz, zeta of Eq. 1).

example: isola-rig modes models/table3.toml --json modes.json"""


def add_arguments(p):
    c.add_rig(p)
    p.add_argument("--json", metavar="FILE", help="write the result as JSON (SI units)")
    p.add_argument("--no-gravity", action="store_true",
                   help="linearise the weightless rig (no sag, no tilt)")


def _tidy(x: float) -> str:
    # Newton leaves round-off (~1e-18) where symmetry makes a value zero; show it as 0
    return "0" if abs(x) < 1e-12 else f"{x:.4g}"


def _where(mode, horizontal: bool) -> str:
    """Rig-frame direction in words: R's y is horizontal, z vertical for a horizontal shaker."""
    if mode.label not in ("lateral", "tilt/wobble"):
        return ""
    if not horizontal:
        return f" ({mode.direction})"
    if mode.label == "lateral":
        return " (horizontal)" if mode.direction == "y" else " (vertical)"
    # rotation about y swings the tube in the vertical plane, about z in the horizontal one
    return " (vertical plane)" if mode.direction == "y" else " (horizontal plane)"


def run(args) -> int:
    import math

    from ..multibody.modes import lumped_modes, rig_modes
    from ..rig import load_rig

    c.check_outputs(args, "json")
    rig = load_rig(args.rig)
    res = rig_modes(rig, gravity=not args.no_gravity)
    lumped = lumped_modes(rig)
    eq = res.equilibrium
    n = rig.attachment.pairs
    c.echo(f"rig {rig.name}: n = {n} ({2 * n} lines), {rig.geometry.shaker_axis} shaker, "
           f"gravity {'off' if args.no_gravity else 'on'}")
    c.echo(f"  equilibrium: sag {_tidy(eq.sag * 1e3)} mm, tilt {_tidy(math.degrees(eq.tilt))} deg, "
           f"axial offset z {_tidy(eq.z * 1e3)} mm, shaker offset {_tidy(eq.x_s * 1e3)} mm")
    tmin = float(min(eq.tensions))
    c.echo(f"  line tension at rest: {tmin:.4g} … {float(max(eq.tensions)):.4g} N"
           + ("   SLACK: a line would push" if tmin <= 0 else ""))
    c.echo(f"  {'f [Hz]':>10}  {'zeta':>8}  mode")
    horizontal = rig.geometry.shaker_axis == "horizontal"
    for m in res.modes:
        note = {"neutral": "  [neutral: no stiffness]", "real": "  [over-damped]"}.get(m.kind, "")
        c.echo(f"  {m.f_hz:10.2f}  {m.zeta:8.4f}  {m.label}" + _where(m, horizontal) + note)
    c.echo("  linear 2-dof model, Eq. (1) with k3 = 0: "
           + ", ".join(f"{f:.2f} Hz (zeta {z:.4f})" for f, z in lumped))
    out = res.to_json()
    out["lumped_modes"] = [{"f_hz": f, "zeta": z} for f, z in lumped]
    c.emit_json(args, out, c.rig_inputs(args.rig, rig) | {"gravity": not args.no_gravity})
    return 0
