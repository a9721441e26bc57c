"""Plots a scientist would sign: axes that cover what the title states, labelled amplitudes,
numbered proposals, and no legend entry for a style that is not on the plot."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from design.physics.params import rig_params  # noqa: E402
from design.physics.response import frc, inner_curve, rig_frc  # noqa: E402
from design.report.plots import _shows, _style, plot_frc  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from design.rig import paper_rig  # noqa: E402

from shared import FIG3A  # noqa: E402


@pytest.fixture(scope="module")
def table3():
    return paper_rig("table3")


def check_legends(fig) -> list[str]:
    """Every legend entry of every axes stands for something drawn inside the axes: an
    artist of the axes that shows there (design.report.plots._shows), or a proxy for
    annotations the axes carry. Returns the legend texts."""
    fig.canvas.draw()
    texts = []
    for ax in fig.axes:
        leg = ax.get_legend()
        if leg is None:
            continue
        arrows = any(getattr(t, "arrow_patch", None) is not None for t in ax.texts)
        shown = {_style(ln) for ln in ax.lines if _shows(ln, ax)}
        for h, t in zip(leg.legend_handles, leg.get_texts()):
            text = t.get_text()
            assert text.strip(), "an empty legend entry"
            texts.append(text)
            if not isinstance(h, Line2D):
                continue  # fills and spans: drawn where they are
            # the legend's handle copies its artist's style: a line of that style must show
            # inside the axes, or (a proxy) the axes carry the annotations it stands for
            assert _style(h) in shown or (arrows and text.startswith("predicted jump")), \
                f"legend entry {text!r}: nothing of its style inside the axes"
    return texts


def test_dimensionless_frc_says_what_y_is():
    fig, ax = plt.subplots()
    plot_frc(frc(np.linspace(0.2, 1.8, 1500), FIG3A), ax=ax)
    assert "suspended mass" in ax.get_ylabel() and "F/k_s" in ax.get_ylabel()
    assert "ω_s" in ax.get_xlabel()
    check_legends(fig)
    plt.close(fig)


def test_fig9_legend_names_only_what_is_drawn(table3):
    """With Floquet refinement the slow-flow folds it supersedes are not drawn (they would
    hide under the Floquet ones), so the legend has no 'fold (slow flow)'; kinds and methods
    in words."""
    rp = rig_params(table3)
    fig, ax = plt.subplots()
    plot_frc(rig_frc(rp, 15, 45), ax=ax, rig_params=rp)
    texts = check_legends(fig)
    assert "Neimark-Sacker (Floquet)" in texts and "fold (Floquet)" in texts
    assert not any("slow flow" in t or "floquet" in t or "_" in t for t in texts), texts
    plt.close(fig)


def test_a_legend_entry_outside_the_axes_is_dropped(table3):
    """Zoomed after drawing (as the sweep plot does), special points outside the view lose
    their legend entries."""
    from design.report.plots import legend_inside

    rp = rig_params(table3)
    fig, ax = plt.subplots()
    plot_frc(rig_frc(rp, 15, 45), ax=ax, rig_params=rp)
    ax.set_xlim(15, 25)  # the Neimark-Sacker points are at 29.9, 35.8, 41.2 Hz
    legend_inside(ax)
    texts = check_legends(fig)
    assert "fold (Floquet)" in texts and not any("Neimark" in t for t in texts)
    plt.close(fig)


def _tolerance(rig, param):
    from design.study.tolerance import tolerance_interval

    return tolerance_interval(rig, param)


@pytest.mark.parametrize("param,log", [("stretch", True), ("attachment.mass", False)])
def test_tolerance_plot_covers_both_ends_of_its_interval(table3, param, log):
    """Table 3 rig: the stretch interval runs from the scan limit 0.0003 mm to 0.381 mm
    (three decades: a log axis), the mass interval 5.05 … 9.96 g (linear). The axis shows
    both ends; the band panel has a legend."""
    from design.report.tolerance_plot import plot_tolerance
    from design.study.inputs import unit

    res = _tolerance(table3, param)
    fig = plot_tolerance(res)
    ax_g, ax_b = fig.axes[:2]
    _, _, scale = unit(res.param)
    lo, hi = (v * scale for v in res.interval)
    x0, x1 = ax_b.get_xlim()
    assert x0 <= lo and hi <= x1
    assert (ax_b.get_xscale() == "log") == log
    assert ax_b.get_legend() is not None
    texts = check_legends(fig)
    assert "inner detached curve, fold to fold" in texts and "present value" in texts
    plt.close(fig)


def test_region_map_numbers_the_proposals_and_says_its_damping():
    from design.report.region import proposals_figure

    props = [{"rank": k + 1, "mu": mu, "Omega0": O0, "zeta_s": zs, "zeta": z}
             for k, (mu, O0, zs, z) in enumerate([(0.0124, 0.263, 0.0139, 0.0057),
                                                  (0.0122, 0.263, 0.0139, 0.0058),
                                                  (0.0139, 0.258, 0.0144, 0.0062)])]
    fig = proposals_figure({"proposals": props})
    texts = check_legends(fig)
    # the paper's Fig. 3 markers (μ = 0.2, 0.4) lie outside this zoomed map: not drawn
    assert not any("Fig. 3" in t for t in texts)
    assert any(t.startswith("Table 3 rig") for t in texts)
    for ax in fig.axes[:2]:
        numbers = sorted(t.get_text() for t in ax.texts)
        assert numbers == ["1", "2", "3"]
        for t in ax.texts:  # each number points at its proposal
            p = props[int(t.get_text()) - 1]
            assert t.xy == pytest.approx((p["Omega0"], p["mu"]))
    sup = fig._suptitle.get_text()
    assert "damping of proposal 1" in sup and "ζ_s = 0.0139" in sup and "ζ = 0.0057" in sup
    plt.close(fig)


def test_proposal_frc_explains_its_arrows(table3):
    from design.report.markdown import frc_figure

    rp = rig_params(table3)
    ic = inner_curve(rp)
    up, down = ic.jumps["up"], ic.jumps["down"]
    prop = {"bench_test": {"start_hz": ic.start_hz, "tests": [
        {"jump_hz": j.f_hz, "acc_before": j.acc_before, "acc_after": j.acc_after}
        for j in (up, down)]}}
    fig = frc_figure(ic.frc, rp, prop, title="Table 3")
    texts = check_legends(fig)
    assert "predicted jump of the bench test (stepped sine)" in texts
    assert "start (from rest, amplitude ramped)" in texts
    plt.close(fig)


@pytest.mark.slow
def test_sweep_plot_legend(table3):
    """A lumped sweep over the FRC: its steps in the legend under the model's name, a 'cap
    reached' entry only when a step hit the cap."""
    from design.report.verification import plot_sweeps
    from design.simulation.lumped import LumpedSimulator
    from design.simulation.steady import SettleOptions
    from design.simulation.stepped import run_sweep

    res = run_sweep(LumpedSimulator(table3), [29.0, 28.8], start="ramp", ramp_periods=10,
                    progress=False, model="lumped")
    ax = plot_sweeps(table3, [("29 -> 28.8 Hz", res, "<")])
    texts = check_legends(ax.figure)
    assert "lumped Eq. (1) 29 -> 28.8 Hz" in texts and not any("cap" in t for t in texts)
    assert not any("Drake" in t for t in texts)  # the legend once said Drake for lumped steps
    plt.close(ax.figure)
    capped = run_sweep(LumpedSimulator(table3), [29.0], opts=SettleOptions(max_periods=8),
                       progress=False, model="lumped")
    assert capped.capped
    ax = plot_sweeps(table3, [("29 Hz", capped, "<")])
    texts = check_legends(ax.figure)
    assert any("cap reached" in t for t in texts) and "lumped Eq. (1) 29 Hz" not in texts
    plt.close(ax.figure)
