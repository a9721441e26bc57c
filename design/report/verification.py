"""Figures of the verification: sweeps over the FRC (Fig. 9 style), a verdict, Section 3's panels.

They draw what :mod:`design.study.verify` and :mod:`design.study.paper` return.
"""

from __future__ import annotations

import math

import numpy as np

from ..io import save_figure
from ..physics.params import rig_params
from ..physics.response import rig_frc
from .plots import legend_inside, plot_frc

# Fig. 9 colours: the paper's markers; a ramped start in a darker shade of its test's colour
FIG9_COLOURS = {"a": "gold", "b": "c", "c": "tab:red", "b ramp": "tab:blue",
                "c ramp": "tab:purple", "b'": "tab:blue", "c'": "tab:purple"}


def plot_fig9(rig, rows, frc=None, path=None, prov=None):
    """Fig. 9 in simulation: the rows of :func:`fig9` (test (a) may be added as a row with
    the same keys) over the analytical FRC, markers as in the paper."""
    import matplotlib

    matplotlib.use("Agg")
    def start(sw):
        if sw.start == "ramp":
            return f"from rest, amplitude ramp of {sw.ramp['periods']} periods"
        return "from rest" if sw.start == "rest" else "from a lower-branch orbit"

    items = [(f"({r['test'].split()[0]}) {r['sweep'].f_from:g} -> {r['sweep'].f_to:g} Hz "
              f"{start(r['sweep'])}", r["sweep"], r["marker"],
              FIG9_COLOURS.get(r["test"], "tab:orange")) for r in rows]
    # plot_frc adds the line-style note as the title's second line
    ax = plot_sweeps(rig, items, frc=frc, f_range=(14.0, 41.0),
                     title="Fig. 9 in simulation: stepped sines on the Drake model of the Table 3 rig")
    legend_inside(ax, fontsize=6.5, loc="upper left", framealpha=0.9)
    if path is not None:
        save_figure(ax.figure, path, prov or {})
    return ax.figure


# a sweep's model (SweepResult.model, from multibody.sweep.simulator_description) in a legend
MODEL_NAMES = {"drake": "Drake", "lumped": "lumped Eq. (1)"}


def plot_sweeps(rig, sweeps, frc=None, ax=None, title: str | None = None,
                f_range: tuple[float, float] | None = None):
    """Simulated steps over the analytical FRC in the style of Fig. 9.

    ``sweeps``: list of (label, SweepResult, marker[, colour]); the legend names the model
    each sweep ran on (its ``model``: Drake, or the lumped Eq. (1)). Settled steps filled,
    capped hollow. Markers as in Fig. 9: squares (a), right-pointing (b), left-pointing (c)
    triangles.
    """
    import matplotlib.pyplot as plt

    rp = rig_params(rig)
    if f_range is None:
        fs = (np.concatenate([np.r_[it[1].f, it[1].f_from, it[1].f_to] for it in sweeps])
              if sweeps else np.array([0.5, 1.5]) * rp.f_s_hz)
        f_range = (max(1.0, fs.min() - 1.0), fs.max() + 1.0)
    if frc is None:
        frc = rig_frc(rp, *f_range)
    if ax is None:
        _, ax = plt.subplots(figsize=(8, 5))
    plot_frc(frc, ax=ax, rig_params=rp, title=title)
    colours = {"s": "gold", ">": "c", "<": "tab:red"}
    for item in sweeps:
        label, s, marker = item[:3]
        ok = np.array([st.settled for st in s.steps], dtype=bool)
        col = item[3] if len(item) > 3 else colours.get(marker, "tab:orange")
        who = MODEL_NAMES.get(s.model, "simulated")
        ax.plot(s.f[ok], s.acc[ok], marker, ls="none", ms=4, mfc=col, mec="k", mew=0.4,
                label=f"{who} {label}", zorder=6)
        if (~ok).any():
            ax.plot(s.f[~ok], s.acc[~ok], marker, ls="none", ms=4, mfc="none", mec=col, mew=0.8,
                    label=f"{who} {label}: cap reached (not steady)", zorder=6)
    ax.set_xlim(*f_range)
    legend_inside(ax, fontsize=7, loc="upper left")
    return ax


def plot_verify(rig, vr, path=None, prov=None):
    """The FRC with the verification's sweeps, orbits (stable filled, unstable hollow circles)
    and the continued curve."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rp = rig_params(rig)
    lo, hi = vr.band_hz if vr.band_hz else (0.5 * rp.f_s_hz, 1.2 * rp.f_s_hz)
    f_range = (max(1.0, lo - 4.0), hi + 4.0)
    fig, ax = plt.subplots(figsize=(8, 5))
    markers = {"up": ">", "down": "<"}
    plot_sweeps(rig, [(f"sweep {s['name']}", s["result"], markers.get(s["name"], "s"))
                      for s in vr.sweeps], ax=ax, f_range=f_range,
                title=vr.summary())
    if vr.continuation is not None:
        c = vr.continuation
        ax.plot([o.f_hz for o in c.orbits], [o.acc for o in c.orbits], "-", color="tab:green",
                lw=0.8, alpha=0.8, label="Drake continuation (shooting)")
    seen = set()
    for o in vr.orbits:  # a legend entry for each kind drawn, none for a kind not drawn
        lab = "Drake orbit, stable" if o.stable else "Drake orbit, unstable"
        ax.plot([o.f_hz], [o.acc], "o", ms=7, mfc="tab:green" if o.stable else "none",
                mec="tab:green", mew=1.2, zorder=7, label=None if lab in seen else lab)
        seen.add(lab)
    legend_inside(ax, fontsize=7, loc="upper left")
    if path is not None:
        save_figure(fig, path, prov or {})
    return fig


def plot_section3(s3: dict, rigs, path=None, prov=None):
    """Fig. 6-style panels: the HB FRC of each rig with the Drake orbits (filled: stable,
    hollow: unstable or quasi-periodic, x: shooting did not converge near HB) and the
    from-rest responses (diamonds, as the paper's Fig. 6b)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(rigs), figsize=(6.5 * len(rigs), 4.8), squeeze=False)
    for ax, rig in zip(axes[0], rigs):
        rp = rig_params(rig)
        d = s3["rigs"][rig.name]
        plot_frc(rig_frc(rp, 10.0, 46.0), ax=ax, rig_params=rp,
                 title=f"{rig.name}: n = {d['pairs']}, static tilt {math.degrees(d['tilt_rad']):.2f}°")
        first = set()
        for r in d["orbits"]:
            if not r["converged"]:
                key, kw = "nc", dict(marker="x", color="tab:grey", ms=6, ls="none")
                lab = "Drake: no orbit near HB"
            elif r["label"] == "stable":
                key, kw = "s", dict(marker="o", mfc="tab:green", mec="tab:green", ms=6, ls="none")
                lab = "Drake orbit, stable"
            else:
                key, kw = "u", dict(marker="o", mfc="none", mec="tab:green", ms=6, mew=1.2, ls="none")
                lab = "Drake orbit, unstable / quasi-periodic"
            ax.plot([r["f_hz"]], [r["acc"]], label=None if key in first else lab, zorder=7, **kw)
            first.add(key)
        rest = d["from_rest"]
        ax.plot([r["f_hz"] for r in rest], [r["acc"] for r in rest], "D", ms=5, mfc="gold", mec="k",
                mew=0.5, ls="none", label="Drake from rest (Fig. 6b method)", zorder=8)
        ax.set_yscale("log")
        ax.set_ylim(0.5, 400)
        ax.legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, prov or {})
    return fig
