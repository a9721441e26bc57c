"""Figures of measured data against the design: compare, and the fits (sweeps, jumps, shaker,
ring-down). They draw what :mod:`design.study.identify`, :mod:`design.study.jumpfit`,
:mod:`design.study.fit_shaker` and :mod:`design.study.ringdown` return.
"""

from __future__ import annotations

import numpy as np

from ..io import distinct_digits
from ..physics.params import rig_params
from ..physics.response import rig_frc
from .plots import plot_frc

BRANCH_COLOURS = {"main": "tab:orange", "detached": "tab:blue", "none": "tab:red"}
SWEEP_MARKERS = ("s", ">", "<", "o", "^", "v", "D", "P")


def _frc_of(rig, f_lo: float, f_hi: float):
    """The rig's FRC for a figure, its line styles and special points from the Floquet
    multipliers of Eq. (1)'s orbits (about 1 s): the slow flow would put the main curve's
    Neimark-Sacker point 0.7 Hz from where the prediction's monodromy labels have it on the
    Table 3 rig (36.4 against 35.74 Hz; Floquet 35.8 Hz), and the curve would contradict the
    dotted boundary lines drawn over it."""
    rp = rig_params(rig)
    return rp, rig_frc(rp, f_lo, f_hi, n=1500, floquet=True)


def _top_labels(ax, marks, colour) -> None:
    """Label frequencies (f_hz, text) on a top axis, clear of the legend and text boxes."""
    if marks:
        top = ax.secondary_xaxis("top")
        top.set_xticks([f for f, _ in marks], labels=[t for _, t in marks])
        top.tick_params(labelsize=6, colors=colour, rotation=90, length=3)


def _sweep_marker(k: int) -> str:
    return SWEEP_MARKERS[k % len(SWEEP_MARKERS)]


def _value_text(name: str, value: float, determined: bool) -> str:
    from ..study.inputs import unit

    _, disp, sc = unit(name)
    return (f"{name.split('.')[-1]} = {value * sc:.4g} {disp}"
            + ("" if determined else " (not determined)"))


def plot_comparison(cmp, title: str | None = None):
    """Measured points over the rig's FRC (Fig. 9 style), coloured by the branch each sits
    on (main curve, detached curve's lower branch, none within the tolerance); predicted
    jumps as dotted lines, measured ones as arrows. Returns the figure."""
    import matplotlib.pyplot as plt

    pts = cmp.points
    f = np.array([p["f_hz"] for p in pts])
    lo, hi = max(1.0, f.min() - 1.0), f.max() + 1.0
    rp, frc = _frc_of(cmp.rig, lo, hi)
    fig, ax = plt.subplots(figsize=(8.5, 5.2))
    plot_frc(frc, ax=ax, rig_params=rp, title=title or f"{cmp.rig.name}: measured points "
             f"against the prediction (tolerance {cmp.tolerance:.0%})")
    labels = list(dict.fromkeys(p["sweep"] for p in pts))
    seen = set()
    for k, lab in enumerate(labels):
        for br in ("main", "detached", "none"):
            sel = [p for p in pts if p["sweep"] == lab and p["branch"] == br]
            if not sel:
                continue
            ok = [p for p in sel if p["settled"]]
            bad = [p for p in sel if not p["settled"]]
            key = (lab, br)
            name = {"main": "main curve", "detached": "detached curve, lower branch",
                    "none": "no branch"}[br]
            col = BRANCH_COLOURS[br]
            if ok:
                ax.plot([p["f_hz"] for p in ok], [p["acc"] for p in ok], _sweep_marker(k),
                        ls="none", ms=4, mfc=col, mec="k", mew=0.3, zorder=6,
                        label=f"sweep {lab}: {name}" if key not in seen else None)
            if bad:
                ax.plot([p["f_hz"] for p in bad], [p["acc"] for p in bad], _sweep_marker(k),
                        ls="none", ms=4, mfc="none", mec=col, mew=0.8, zorder=6,
                        label=f"sweep {lab}: {name}, not settled")
            seen.add(key)
    # the predicted boundaries: dotted lines, labelled on a top axis (clear of the legend)
    marks = [(j["f_model_hz"], f"{j['sweep']}: {j['f_model_hz']:.2f}")
             for j in cmp.jumps_predicted if j.get("f_model_hz")]
    for f, _ in marks:
        ax.axvline(f, color="0.5", ls=":", lw=0.9, zorder=1)
    _top_labels(ax, marks, "0.35")
    for j in cmp.jumps_measured:
        ax.annotate("", xy=(j["f_hz"], j["acc_after"]), xytext=(j["f_before_hz"], j["acc_before"]),
                    arrowprops={"arrowstyle": "->", "color": "k", "lw": 0.8}, zorder=7)
    verdict = ("inner detached curve observed, "
               f"{cmp.isola_observed_hz[0]:.1f}-{cmp.isola_observed_hz[1]:.1f} Hz"
               if cmp.isola_observed else "inner detached curve not observed")
    off = [r["max_rel_error"] for r in cmp.isola_runs if not r["on_prediction"]]
    if off:  # observed, but the file's lower branch is not where the points are
        verdict += f"\nits points up to {100 * max(off):.0f} % off the file's lower branch"
    # the boxes of text above the points (zorder 6), which made their digits unreadable
    ax.text(0.99, 0.98, verdict, transform=ax.transAxes, ha="right", va="top", fontsize=8,
            bbox={"fc": "white", "ec": "0.7"}, zorder=8)
    ax.set_xlim(lo, hi)
    ax.legend(fontsize=6.5, loc="upper left", framealpha=0.9)
    return fig


def _prediction_lines(ax, model, pred, style: str, colour: str, label: str) -> None:
    pts = model.points
    for s in range(len(pts.labels)):
        idx = pts.of(s)
        a = pred.acc[idx]
        ax.plot(pts.f_hz[idx], a, style, color=colour, lw=1.1,
                label=label if s == 0 else None, zorder=4)


def plot_sweep_fit(fit, title: str | None = None):
    """Data, the nominal rig's and the fitted rig's stepped-sine predictions on one axis,
    the residuals ln(a_measured / a_fitted) below (outliers dropped by the fit as crosses).
    Returns the figure."""
    import matplotlib.pyplot as plt

    model, pts = fit.model, fit.model.points
    fig, (ax, axr) = plt.subplots(2, 1, figsize=(8.5, 6.4), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1.2]})
    lo, hi = max(1.0, pts.f_hz.min() - 1.0), pts.f_hz.max() + 1.0
    rp, frc = _frc_of(fit.fitted, lo, hi)
    plot_frc(frc, ax=ax, rig_params=rp, labels=False, special=False,
             title=title or f"{fit.rig.name}: stepped sines fitted")
    for line in ax.lines:
        line.set_color("0.75")
        line.set_linewidth(0.8)
    _prediction_lines(ax, model, fit.prediction_nominal, "--", "tab:gray", "prediction, rig file")
    _prediction_lines(ax, model, fit.prediction_fitted, "-", "tab:green", "prediction, fitted")
    for s, lab in enumerate(pts.labels):
        idx = pts.of(s)
        ok = idx[pts.settled[idx]]
        bad = idx[~pts.settled[idx]]
        m = _sweep_marker(s)
        ax.plot(pts.f_hz[ok], pts.acc[ok], m, ls="none", ms=3.5, mfc="tab:blue", mec="k",
                mew=0.3, label=f"sweep {lab}", zorder=6)
        if bad.size:
            ax.plot(pts.f_hz[bad], pts.acc[bad], m, ls="none", ms=3.5, mfc="none",
                    mec="tab:blue", mew=0.7, zorder=6)
        with np.errstate(invalid="ignore", divide="ignore"):
            r = np.log(pts.acc[idx] / fit.prediction_fitted.acc[idx])
        axr.plot(pts.f_hz[idx], 100 * r, m, ls="none", ms=3, mfc="tab:blue", mec="k", mew=0.2)
    if fit.outliers:
        k = np.array(fit.outliers, int)
        with np.errstate(invalid="ignore", divide="ignore"):
            r = np.log(pts.acc[k] / fit.prediction_fitted.acc[k])
        axr.plot(pts.f_hz[k], 100 * np.clip(r, -0.5, 0.5), "x", color="tab:red", ms=5,
                 label="dropped as outliers (clipped to ±50 %)")
        axr.legend(fontsize=6.5, loc="upper left")
    ax.set_xlim(lo, hi)
    ax.set_xlabel("")
    ax.legend(fontsize=6.5, loc="upper left", framealpha=0.9)
    txt = "\n".join(_value_text(n, p.value, p.determined) for n, p in fit.params.items())
    ax.text(0.99, 0.98, txt, transform=ax.transAxes, ha="right", va="top", fontsize=7,
            bbox={"fc": "white", "ec": "0.7"}, zorder=8)
    # room above the data for that box (it stood over the resonance peak's points)
    ax.set_ylim(top=max(ax.get_ylim()[1], 1.2 * float(np.nanmax(pts.acc))))
    s = 100 * fit.residual_rms if fit.residual_rms == fit.residual_rms else float("nan")
    axr.axhline(0, color="k", lw=0.6)
    axr.set_ylabel("residual (%)")
    axr.set_xlabel("Frequency (Hz)")
    axr.set_title(f"ln(measured / fitted), rms {s:.2g} % over {fit.points_used} points",
                  fontsize=8)
    axr.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_jump_fit(jf, title: str | None = None):
    """The fitted rig's FRC with the measured jump frequencies (bands of ±2 sd) and the
    model's jumps (markers). Returns the figure."""
    import matplotlib.pyplot as plt

    f = [j["measured"]["f_hz"] for j in jf.jumps]
    lo, hi = max(1.0, min(f) - 4.0), max(f) + 4.0
    rp, frc = _frc_of(jf.fitted, lo, hi)
    fig, ax = plt.subplots(figsize=(8.5, 5.0))
    plot_frc(frc, ax=ax, rig_params=rp, title=title or f"{jf.rig.name}: jump frequencies fitted "
             f"(χ² = {jf.chi2:.3g}, {jf.dof} degrees of freedom)")
    for j in jf.jumps:
        m = j["measured"]
        sd = m["sd_hz"] or 0.05
        ax.axvspan(m["f_hz"] - 2 * sd, m["f_hz"] + 2 * sd, color="tab:red", alpha=0.12, lw=0)
        ax.axvline(m["f_hz"], color="tab:red", lw=0.9)
        if j["f_model_hz"] is not None:
            ax.axvline(j["f_model_hz"], color="tab:green", ls="--", lw=0.9)
    _top_labels(ax, [(j["f_model_hz"], f"{j['measured']['sweep']}: {j['measured']['f_hz']:g}"
                      f" / {j['f_model_hz']:.2f}")
                     for j in jf.jumps if j["f_model_hz"] is not None], "k")
    ax.set_xlim(lo, hi)
    txt = "\n".join(_value_text(n, p["value"], p["determined"]) for n, p in jf.params.items())
    ax.text(0.99, 0.02, txt + "\nred: measured (±2 sd), green dashed: fitted model"
            "\n(top: sweep: measured / model Hz)",
            transform=ax.transAxes, ha="right", va="bottom", fontsize=7,
            bbox={"fc": "white", "ec": "0.7"}, zorder=8)
    return fig


def plot_shaker_fit(fit, data, title: str | None = None):
    """The bare-shaker sweep: |a| (and phase) measured and fitted, residuals below."""
    import matplotlib.pyplot as plt

    from ..study.fit_shaker import shaker_acceleration

    p = {n: fit.value(n) for n in ("mass", "stiffness", "damping", "force")}
    fig, (ax, axr) = plt.subplots(2, 1, figsize=(7.5, 5.8), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1.2]})
    for k, s in enumerate(data.sweeps):
        F = s.force_n if s.force_n is not None else p["force"]
        a = shaker_acceleration(s.f_hz, p["mass"], p["stiffness"], p["damping"], F)
        ax.plot(s.f_hz, s.acc, _sweep_marker(k), ls="none", ms=3.5, mfc="tab:blue", mec="k",
                mew=0.3, label=f"sweep {s.label}")
        axr.plot(s.f_hz, 100 * np.log(s.acc / np.abs(a)), _sweep_marker(k), ls="none", ms=3)
    fs = np.linspace(min(s.f_hz.min() for s in data.sweeps), max(s.f_hz.max() for s in data.sweeps), 600)
    ax.plot(fs, np.abs(shaker_acceleration(fs, p["mass"], p["stiffness"], p["damping"], p["force"])),
            "-", color="tab:green", label="fitted single-DOF model")
    ax.set_ylabel("Head acceleration amplitude (m/s²)")
    ax.set_title(title or "bare shaker: m_s = {:.4g} kg, k_s = {:.4g} N/m, c_s = {:.4g} N s/m".format(
        p["mass"], p["stiffness"], p["damping"]), fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    axr.axhline(0, color="k", lw=0.6)
    axr.set_ylabel("residual (%)")
    axr.set_xlabel("Frequency (Hz)")
    axr.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_ringdown_fit(rd, fit, title: str | None = None):
    """The tap test's record with the fitted free decay over the fit window, residuals below."""
    import matplotlib.pyplot as plt

    from ..study.ringdown import ringdown_model

    names = ["A_c", "A_s", "a0", "sigma", "omega_d", "beta"]
    p = np.array([fit.fit["params"][n]["value"] for n in names])
    tw = fit.fit["window_s"][0]
    w = rd.t_s >= tw
    model = ringdown_model(rd.t_s[w] - tw, p)
    fig, (ax, axr) = plt.subplots(2, 1, figsize=(8, 5.6), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1.2]})
    ax.plot(rd.t_s, rd.acc, "-", color="0.6", lw=0.6, label="record")
    ax.plot(rd.t_s[w], model, "-", color="tab:green", lw=0.8, label="fitted free decay")
    ax.axvline(tw, color="k", ls=":", lw=0.8)
    r = fit.results
    txt = (f"f_n = {r['f_n_hz']['value']:.4f} Hz, k1 = {r['k1']['value']:.4g} N/m, "
           f"c1 = {r['c1']['value']:.4g} N s/m"
           + (f", Δ = {r['stretch']['value'] * 1e3:.4f} mm" if "stretch" in r else ""))
    ax.set_title(title or "tap test: " + txt, fontsize=9)
    ax.set_ylabel("Acceleration (m/s²)")
    ax.legend(fontsize=7)
    axr.plot(rd.t_s[w], rd.acc[w] - model, "-", color="tab:blue", lw=0.5)
    axr.set_ylabel("residual (m/s²)")
    axr.set_xlabel("Time (s)")
    axr.grid(alpha=0.3)
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------------------
# Text: the diagnosis table (the style of propose's)
# ----------------------------------------------------------------------------------------

def _mm(v, digits: int = 3):
    if v is None:
        return "-"
    if v == float("inf"):
        return "open"
    return f"{v * 1e3:.{digits}g}"


def _percent(rel: float) -> str:
    """A relative change in per cent: one decimal, or two significant digits below 0.1 %
    (the free length's -0.0059 % read "-0.0 %")."""
    p = 100 * rel
    return f"{p:+.2g} %" if 0 < abs(p) < 0.1 else f"{p:+.1f} %"


def _pretension_symbol(dg) -> str:
    return "l0" if dg.pretension == "attachment.free_length" else "Δ"


def diagnosis_rows(dg) -> tuple[list[list[str]], list[str]]:
    """Rows of the options table: the change, Δ, F, d_w, γ-margin, Δ margins, isola band,
    start frequency, jumps up/down, whether the Δ margins meet the tolerance."""
    # direct lines: the pre-tension input is the free length l0, and there is no d_w
    pre = _pretension_symbol(dg)
    headers = ["#", "change", f"{pre} mm", "F N", "d_w mm", "margin", f"{pre} margin -/+ mm",
               "isola Hz", "start Hz", "jumps Hz up/down", "tolerance"]
    rows = []
    # the pre-tension column with the digits that tell the options apart (l0 34 mm for all)
    pre_mm = {c["nominal"] * c["scale"] for c in dg.causes if c["param"] == dg.pretension}
    digits = distinct_digits(*(pre_mm | {o.delta * 1e3 for o in dg.options if o.delta is not None}),
                             least=3)
    for k, o in enumerate(dg.options, start=1):
        bt = o.bench or {}
        tests = {t["direction"]: t for t in bt.get("tests", [])}
        band = o.band_hz
        dm = o.delta_margins
        rows.append([str(k), o.change, _mm(o.delta, digits),
                     "-" if o.rig is None else f"{o.rig.shaker.force:.3g}",
                     ("-" if o.rig is None or o.rig.attachment.line_diameter is None
                      else f"{o.rig.attachment.line_diameter * 1e3:.3g}"),
                     f"{o.margin:.3f}" if o.margin > -1e300 else "none",
                     "-" if dm is None else f"{_mm(dm[0])} / {_mm(dm[1])}",
                     "-" if band is None else f"{band[0]:.1f}-{band[1]:.1f}",
                     "-" if not bt else f"{bt['start_hz']:.1f}",
                     "-" if not tests else f"{tests['up']['jump_hz']:.1f} / {tests['down']['jump_hz']:.1f}",
                     "meets" if o.ok else "below"])
    return rows, headers


def diagnosis_lines(dg) -> list[str]:
    """What the terminal shows of a :class:`design.study.diagnose.Diagnosis`."""
    from .markdown import bench_lines, table

    out = [f"diagnosis: {dg.verdict}: {dg.summary}."]
    if dg.causes:
        out.append("  what moved (each fitted input alone back at the rig file's value):")
        for c in dg.causes:
            mc = "-" if c["margin_change"] is None else f"{c['margin_change']:+.3g}"
            a, b = c["nominal"] * c["scale"], c["fitted"] * c["scale"]
            d = distinct_digits(a, b)  # a free length moved by 2 µm read "34 -> 34 mm"
            out.append(f"    {c['name']}: {a:.{d}g} -> {b:.{d}g} {c['unit']} "
                       f"({_percent(c['moved_rel'] or 0)}), γ-margin {mc}")
    if dg.options:
        out.append(f"  changes ({_pretension_symbol(dg)} tolerance {dg.tolerance * 1e3:.3g} mm; "
                   "margin: ln distance of γ to the nearer end of its inner interval):")
        rows, headers = diagnosis_rows(dg)
        out += ["    " + line for line in table(rows, headers, align="rl" + "r" * 9)]
        if dg.proposal is not None and dg.proposal.bench:
            out.append(f"  bench test after the proposed change ({dg.proposal.change}):")
            out += bench_lines({"bench_test": dg.proposal.bench})
    return out
