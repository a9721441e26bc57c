"""The proposal report: terminal tables and the Markdown report of ``isola-rig propose``.

Everything here formats the plain result of :func:`design.study.optimise.result_dict`
(SI values) for people: lengths in mm, masses in g, frequencies in Hz, accelerations in
m/s². :func:`frc_figure` draws a proposal's frequency response with its bench test.
"""

from __future__ import annotations

import json
import math
from typing import Any

from .text import interval, kind_words

LIMIT_NAMES = {
    "geometry": "geometry", "isola_exists": "isola exists", "line_tension": "line tension",
    "wobble": "wobble modes", "relative_displacement": "travel |z|/l",
    "shaker_stroke": "shaker stroke", "shaker_force": "shaker force",
    "isola_in_band": "isola in band", "isola_band_width": "isola width",
    "acceleration_gap": "acceleration gap", "gravity_sag": "gravity sag",
    "line_slack": "slack lines", "isola_robust": "isola over tolerances and room",
}


def _g(v, fmt="{:.3g}", none="-"):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return none
    return fmt.format(v)


def _hz(v):
    return _g(v, "{:.1f}")


def _band(b):
    return "-" if not b else interval(b[0], b[1], "{:.1f}")


def table(rows: list[list[str]], headers: list[str], align: str | None = None) -> list[str]:
    """A fixed-width text table (``align``: one of 'l'/'r' per column; default right)."""
    cols = len(headers)
    align = align or "l" + "r" * (cols - 1)
    w = [max(len(str(r[j])) for r in [headers] + rows) for j in range(cols)]

    def line(r):
        return "  ".join(str(c).ljust(w[j]) if align[j] == "l" else str(c).rjust(w[j])
                         for j, c in enumerate(r)).rstrip()

    return [line(headers), line(["-" * x for x in w])] + [line(r) for r in rows]


def md_cell(text) -> str:
    """A table cell's text with the characters that would break the row escaped: a pipe ends
    a cell in every Markdown table dialect (``|z|/l`` -> ``\\|z\\|/l``), a newline the row."""
    return " ".join(str(text).replace("\\", "\\\\").replace("|", "\\|").split())


def markdown_table(rows: list[list[str]], headers: list[str]) -> list[str]:
    """A pipe table (GitHub / CommonMark tables extension); every header cell named."""
    if not all(str(h).strip() for h in headers):
        raise ValueError(f"empty header cell in {headers!r}")
    if any(len(r) != len(headers) for r in rows):
        raise ValueError("a row with another number of cells than the header")
    out = ["| " + " | ".join(md_cell(h) for h in headers) + " |",
           "|" + "|".join("---" for _ in headers) + "|"]
    out += ["| " + " | ".join(md_cell(c) for c in r) + " |" for r in rows]
    return out


def design_rows(props: list[dict]) -> tuple[list[list[str]], list[str]]:
    headers = ["#", "D mm", "d_w mm", "Δ mm", "m g", "m_s g", "μ", "Ω0", "γ", "γ-interval",
               "margin", "worst", "conv. margin", "conv. worst", "Δ drift mm", "isola Hz",
               "start Hz", "jumps Hz up/down", "binding limit"]
    rows = []
    for p in props:
        j = p.get("jump_frequencies_hz") or {}
        iv = p["gamma_interval"]
        b = p["binding"]
        rows.append([
            str(p["rank"]), f"{p['D'] * 1e3:.1f}", f"{p['d_w'] * 1e3:.3g}",
            f"{p['delta'] * 1e3:.3g}", f"{p['m'] * 1e3:.3g}", f"{p['m_s'] * 1e3:.4g}",
            f"{p['mu']:.4f}", f"{p['Omega0']:.3f}", f"{p['gamma']:.3e}",
            interval(iv[0], iv[1], "{:.2e}"), f"{p['margin']:.3f}", f"{p['worst_case_margin']:.3f}",
            _g(p.get("margin_converged"), "{:.3f}"), _g(p.get("worst_case_margin_converged"), "{:.3f}"),
            f"±{p.get('delta_drift', 0.0) * 1e3:.3f} ({p.get('delta_drift_fraction', 0.0):.0%})",
            _band(p.get("isola_band_hz")), _hz((p.get("bench_test") or {}).get("start_hz")),
            f"{_hz(j.get('up'))} / {_hz(j.get('down'))}",
            f"{LIMIT_NAMES.get(b['name'], b['name'])} {_g(b['utilisation'], '{:.0%}')}",
        ])
    return rows, headers


# What the proposal table's columns that do not explain themselves mean (shown under it)
COLUMN_NOTES = [
    ("margin", "ln of the distance of γ to the nearer end of its inner γ-interval, "
               "min(ln(γ/γ_lo), ln(γ_hi/γ)), at the nominal values; > 0: the isola exists, "
               "0.69 = a factor 2 in γ (or F²) to spare"),
    ("worst", "the smallest margin over the build tolerances (the corner of Δ, d_w, E, c_1, m "
              "that hurts most) and the room's box where there is one"),
    ("conv. margin, conv. worst", "the same by the converged multi-harmonic balance with the "
                                  "lines' exact law (the model the Drake orbits lie on); "
                                  "conv. worst is the ranking key"),
    ("Δ drift mm", "the largest change of the effective Δ over the room's box (temperature, "
                   "humidity and hours after assembly, the catalogue's [environment]; build "
                   "tolerances apart), and that as a fraction of Δ"),
    ("isola Hz", "the inner detached curve's band, fold to fold, at the nominal values"),
    ("start Hz", "frequency of the bench test's start from rest (middle of the stable lower "
                 "branch)"),
    ("jumps Hz up/down", "where stepping up / down from the start leaves the detached curve"),
    ("binding limit", "the limit nearest to binding and how much of it the design uses "
                      "(value / allowed value; 100 % = at the limit)"),
]


def column_notes() -> list[str]:
    """One line per column of the proposal table that is not self-explaining."""
    return [f"{k}: {v}." for k, v in COLUMN_NOTES]


def parts_lines(p: dict) -> str:
    q = p["parts"]
    return f"{q['container']}; {q['line']}; patches {q['patches']}; {q['suspended']}"


def bench_lines(p: dict) -> list[str]:
    """The stepped-sine tests of a proposal, in words."""
    bt = p.get("bench_test") or {}
    if not bt:
        return ["  (no stable lower branch found: no bench test)"]
    out = [f"  Start from rest at {bt['start_hz']:.1f} Hz and ramp the drive amplitude up smoothly "
           f"over at least 10 periods (50 recommended; `isola-rig sweep --start ramp`): the "
           f"response settles on the lower branch of the inner detached curve, "
           f"about {_g(bt['acc_start'])} m/s² (the main curve there: "
           f"{_g(bt['acc_main_start'])} m/s²)."]
    for t in bt["tests"]:
        out.append(f"  - step {t['direction']} in {bt['step_hz']:.1f} Hz steps from "
                   f"{t['from_hz']:.1f} to {t['to_hz']:.1f} Hz ({t['name']}): stays on the "
                   f"detached curve, jumps up at {t['jump_hz']:.1f} Hz ({kind_words(t['jump_kind'])}) from "
                   f"{_g(t['acc_before'])} to {_g(t['acc_after'])} m/s².")
    ms = p.get("main_sweep_up")
    if ms:
        out.append(f"  - control ({bt['control']}): the main curve jumps down at "
                   f"{ms['jump_hz']:.1f} Hz ({kind_words(ms['end'])}).")
    if bt["tests"]:
        out.append(f"  Keep the steps at {bt['step_hz']:.1f} Hz or finer near the jumps: near its end the "
                   "lower branch's basin shrinks and a coarser step can leave it early (on the "
                   "Table 3 rig a 2 Hz step left it 0.8 Hz before its end; docs/identify.md §1).")
    return out + room_lines(p)


def room_lines(p: dict) -> list[str]:
    """When to test after assembly and how still the room must be (the environment box)."""
    env = p.get("environment")
    if not env:
        return []
    b = env["box"]
    lo, hi = env["delta_range"]
    return [f"  Room: run the tests between {b['settle']:.3g} h and "
            f"{b['settle'] + b['duration']:.3g} h after assembly (the lines relax meanwhile); "
            f"keep the room within "
            f"±{b['temperature']:.3g} K and ±{b['humidity']:.3g} %RH of its state at assembly. "
            f"Over that box Δ drifts by ±{p['delta_drift'] * 1e3:.3f} mm "
            f"({p['delta_drift_fraction']:.0%} of Δ; {lo * 1e3:.3f}-{hi * 1e3:.3f} mm) and the "
            f"isola keeps a worst-case margin of {p['margin_environment']:.2f}."] + _wait_lines(env)


def _wait_lines(env: dict) -> list[str]:
    rel = env.get("relaxation")
    if not rel:
        return []
    b = env["box"]
    if rel["wait_h"] <= b["settle"] * 1.0001:
        return [f"  Relaxation: over the test the jumps move by {rel['shift_at_settle_hz']:.2f} Hz, "
                f"less than one {rel['step_hz']:g} Hz step."]
    return [f"  Relaxation: a test started {b['settle']:.3g} h after assembly sees the jumps move "
            f"by {rel['shift_at_settle_hz']:.2f} Hz; to keep that below one {rel['step_hz']:g} Hz "
            f"step start {rel['wait_h']:.2g} h after assembly (and set the catalogue's "
            f"[environment] settle to it: the margin above is for the window given)."]


def limit_rows(p: dict) -> tuple[list[list[str]], list[str]]:
    rows = []
    for k, u in p["utilisation"].items():
        rows.append([LIMIT_NAMES.get(k, k), _g(u, "{:.0%}"), "ok" if (u is not None and u <= 1) else "VIOLATED"])
    return rows, ["limit", "use of limit", "status"]


def table_lines(result: dict[str, Any], counts: bool = True) -> list[str]:
    """What the terminal shows (``counts=False``: without the search counts the search's
    progress lines have already printed)."""
    props = result["proposals"]
    s = result["search"]
    sh = result["shaker"]
    how = " (exhaustive)" if s["exhaustive"] else " (branch and bound)"
    out = [f"isola-rig propose: {sh['name']} (m_s {sh['mass'] * 1e3:.4g} g, F {sh['force']:.3g} N), "
           f"catalogue '{result['catalogue']}'"]
    if counts:
        out.append(f"  {s['combinations']} combinations, {s['pass_cheap_limits']} within "
                   f"tension/wobble limits, {'' if s['exhaustive'] else 'about '}"
                   f"{s['nominal_isola']} with an inner detached curve, {s['fully_evaluated']} "
                   f"checked in full" + how)
    else:
        out.append(f"  {s['fully_evaluated']} designs checked in full" + how)
    out.append("")
    if not props:
        out.append("No design meets every limit. Limits that turned designs away: " +
                   ", ".join(f"{LIMIT_NAMES.get(k, k)} ({v})" for k, v in s["screened_out"].items()
                             if v) + ".")
        return out + room_needed_lines(result)
    out.append("Proposals, ranked by the worst-case isola margin over the build tolerances" +
               (" and the room" if (result.get("environment") or {}).get("drifts") else "") +
               " by the converged balance with the exact line law (ln units; > 0 keeps the "
               "isola):")
    rows, headers = design_rows(props)
    rows, headers = with_verdicts(rows, headers, props)
    out += ["  " + line for line in table(rows, headers)]
    out += ["  " + line for line in column_notes()]
    if result.get("verification"):
        out.append(f"  {result['verification']['note']}.")
    out.append("")
    for p in props:
        out.append(f"  {p['rank']}: {parts_lines(p)}")
    rb = s.get("rejected_with_better_margin") or {}
    if rb:
        out.append("")
        out.append("  Binding: designs that could have beaten proposal 1 were turned away by " +
                   ", ".join(f"{LIMIT_NAMES.get(k, k)} ({v})" for k, v in
                             sorted(rb.items(), key=lambda kv: -kv[1])) + ".")
    out.append("")
    p = props[0]
    out.append(f"Bench test for proposal 1 (isola {_band(p.get('isola_band_hz'))} Hz, stable lower "
               f"branch {_band(p.get('stable_lower_branch_hz'))} Hz):")
    out += bench_lines(p)
    out.append(f"  Force knob: γ ∝ F², so F = {p['force_for_centred_gamma']:.3g} N would put γ at "
               "the centre of its interval.")
    return out


def room_needed_lines(result: dict[str, Any]) -> list[str]:
    """No proposal in the room's box: say so, and how still the room would have to be."""
    env, need = result.get("environment") or {}, result.get("room_needed")
    if not env.get("drifts"):
        return []
    out = [f"No design keeps its lines tight and its isola over the room's box (±"
           f"{env['temperature']:.3g} K, ±{env['humidity']:.3g} %RH, {env['settle']:.3g}-"
           f"{env['settle'] + env['duration']:.3g} h after assembly)."]
    fix = ("use a line that takes up no water (fluorocarbon, material \"pvdf\"), or narrow "
           "the catalogue's [environment] to what your room holds (docs/environment.md)")
    if need and need.get("fraction") is None:
        out.append("  A room whose temperature and humidity hold still keeps none of them "
                   "either: the room is not what rules them out (the limits above are).")
    elif need:
        out.append(f"  With the room held to ±{need['temperature']:.2g} K and "
                   f"±{need['humidity']:.2g} %RH (1/{1 / need['fraction']:.0f} of the box) the "
                   f"catalogue builds {need['container']}, {need['line']}, Δ "
                   f"{need['delta'] * 1e3:.3g} mm (worst-case margin "
                   f"{need['margin_environment']:.2f}); or {fix}.")
    else:
        out.append(f"  Not even 1/32 of the box keeps one of the catalogue's designs: {fix}.")
    return out


def provenance_lines(prov: dict) -> list[str]:
    """The report's provenance section: what produced it, readable and as JSON."""
    v = prov.get("versions") or {}
    inp = prov.get("inputs") or {}
    commit = prov.get("git_commit") or "unknown (neither a checkout nor a wheel built from one)"
    L = ["## Provenance", "",
         f"- created {prov.get('created_utc')} by `{' '.join(map(str, prov.get('command') or []))}`",
         f"- git commit {commit}; seed "
         + ("none (no random numbers)" if prov.get("seed") is None else str(prov["seed"])),
         "- versions: " + ", ".join(f"{k} {val}" for k, val in v.items())]
    for key, val in inp.items():
        L.append(f"- input {key}: `{val}`")
    L += ["", "The same as JSON (the input files' full texts are in `proposals.json`, key "
          "`provenance`):", "", "```json", json.dumps(prov, ensure_ascii=False), "```", ""]
    return L


def report_markdown(result: dict[str, Any], figures: dict[str, str], prov: dict | None = None) -> str:
    """The Markdown report; ``figures`` maps 'frc-<rank>' / 'region' to PNG file names
    relative to the report, as are the proposals' ``rig_file``; ``prov`` (see
    :func:`design.io.provenance`, without long texts) ends it."""
    props = result["proposals"]
    s, sh, lim, tol = result["search"], result["shaker"], result["limits"], result["tolerances"]
    L = ["# Rig proposals: an inner detached frequency response curve", ""]
    L += [f"Shaker: **{sh['name']}** — m_s = {sh['mass'] * 1e3:.4g} g, k_s = {sh['stiffness']:.4g} N/m, "
          f"c_s = {sh['damping']:.3g} N s/m, F = {sh['force']:.3g} N; rated force "
          f"{_g(sh['rated_force'])} N, stroke ±{_g(sh['stroke'] and sh['stroke'] * 1e3)} mm.",
          f"Catalogue: **{result['catalogue']}**. Attachment: wrapped wire (paper, Section 4).", ""]
    L += ["## How the proposals are chosen", "", result["objective"] + ".", "",
          f"Build tolerances (half-widths): Δ ±{tol['stretch'] * 1e3:.3g} mm, d_w "
          f"±{tol['line_diameter'] * 1e3:.3g} mm, E ±{tol['line_modulus_fraction']:.0%}, c_1 "
          f"±{tol['damping_fraction']:.0%}, m ±{tol['mass'] * 1e3:.3g} g.",
          f"Limits: line tension ≤ breaking load / {lim['safety_factor']:.3g}; |z| ≤ "
          f"{lim['displacement_fraction']:.3g} l; test band {interval(*lim['band'])} Hz; "
          f"wobble modes ≥ {lim['wobble_factor']:.3g} × {lim['band'][1]:.3g} Hz.", "",
          f"Search: {s['combinations']} combinations; {s['pass_cheap_limits']} within the tension "
          f"and wobble limits; {s['nominal_isola']} with an inner detached curve at nominal values; "
          f"{s['fully_evaluated']} checked in full "
          f"({'exhaustive' if s['exhaustive'] else 'branch and bound, exact'}).", ""]
    if s.get("screened_out"):
        L.append("Turned away before the full check: " + ", ".join(
            f"{LIMIT_NAMES.get(k, k)} {v}" for k, v in s["screened_out"].items() if v) + ".")
    rb = s.get("rejected_with_better_margin") or {}
    if rb:
        L.append("**Binding limits** (designs that could have beaten proposal 1 were turned away): " +
                 ", ".join(f"{LIMIT_NAMES.get(k, k)} ({v})" for k, v in
                           sorted(rb.items(), key=lambda kv: -kv[1])) + ".")
    L.append("")
    if not props:
        L += ["No design meets every limit."] + [x.strip() for x in room_needed_lines(result)] + [""]
        L += provenance_lines(prov) if prov else []
        return "\n".join(L)
    L += ["## Proposals", ""]
    rows, headers = design_rows(props)
    rows, headers = with_verdicts(rows, headers, props)
    L += markdown_table(rows, headers) + [""]
    L += [f"- {line}" for line in column_notes()] + [""]
    if result.get("verification"):
        L += [f"{result['verification']['note']} (see Drake verification below).", ""]
    if "region" in figures:
        L += [f"![Region map with the proposals]({figures['region']})", ""]
    for p in props:
        r = p["rank"]
        rig = p["rig_file"] or p["rig_name"] + ".toml"
        L += [f"### Proposal {r}", "", f"Parts: {parts_lines(p)}.", "",
              f"Rig file: [{rig}]({rig}) — ready for `isola-rig frc`, "
              "`isola-rig verify`, `isola-rig tolerance`.", "",
              f"- l = {p['l'] * 1e3:.4g} mm, l0 = {p['l0'] * 1e3:.5g} mm, k = {p['k']:.4g} N/m per line, "
              f"k1 = {p['k1']:.4g} N/m, k3 = {p['k3']:.4g} N/m³, pre-tension T0 = {p['T0']:.3g} N",
              f"- μ = {p['mu']:.4f}, Ω0 = {p['Omega0']:.4f}, γ = {p['gamma']:.4e}, ζ_s = "
              f"{p['zeta_s']:.4f}, ζ = {p['zeta']:.4f}, f_s = {p['f_s_hz']:.2f} Hz",
              f"- inner γ-interval {interval(*p['gamma_interval'], '{:.4e}')}; margin "
              f"{p['margin']:.3f}, worst case {p['worst_case_margin']:.3f} (at the {p['worst_case']['end']} "
              "end)",
              f"- isola {_band(p.get('isola_band_hz'))} Hz, stable lower branch "
              f"{_band(p.get('stable_lower_branch_hz'))} Hz, acceleration gap "
              f"{_g(p.get('acceleration_gap'))}×",
              f"- max |z| = {_g(p['z_max'] and p['z_max'] * 1e3)} mm, max |x_s| = "
              f"{_g(p['xs_max'] and p['xs_max'] * 1e3)} mm, max line tension "
              f"{_g(p['line_tension_max'])} N (breaking {p['breaking_load']:.3g} N), lowest wobble "
              f"mode {p['wobble_hz']:.0f} Hz ({p['wobble_mode']})",
              f"- force knob: γ ∝ F²; F = {p['force_for_centred_gamma']:.3g} N centres γ in its interval",
              "", "Bench test:", ""]
        L += [line.strip() for line in bench_lines(p)] + [""]
        if r == 1 and (p.get("bench_test") or {}).get("why"):
            L += [f"Why this test: {p['bench_test']['why']}", ""]
        rows, headers = limit_rows(p)
        L += markdown_table(rows, headers) + [""]
        if f"frc-{r}" in figures:
            L += [f"![FRC of proposal {r}]({figures[f'frc-{r}']})", ""]
    L += verification_markdown(result)
    L += provenance_lines(prov) if prov else []
    return "\n".join(L)


def _verdict(v: dict | None) -> str:
    if not v:
        return "-"
    return ("verified" if v["verdict"] else "NOT verified") + (" (quick)" if v.get("quick") else "")


def with_verdicts(rows: list[list[str]], headers: list[str], props: list[dict]):
    """The proposals table with a "Drake" column of verdicts, once ``propose --verify`` ran."""
    if not any(p.get("verification") for p in props):
        return rows, headers
    return [r + [_verdict(p.get("verification"))] for r, p in zip(rows, props)], headers + ["Drake"]


def verification_lines(result: dict[str, Any]) -> list[str]:
    """What the terminal shows after ``propose --verify``: the table with the verdicts, the
    ranking note, and the reasons of each proposal not verified (the report has them all)."""
    props = result["proposals"]
    rows, headers = with_verdicts(*design_rows(props), props)
    out = ["", "Proposals with their Drake verdicts:"]
    out += ["  " + line for line in table(rows, headers)]
    out.append(f"  {result['verification']['note']}.")
    for p in props:
        v = p.get("verification")
        if v and not v["verdict"]:
            out.append(f"  {p['rank']}: {v['summary']}; why:")
            out += [f"     - {r}" for r in v["reasons"]]
    return out


def verification_markdown(result: dict[str, Any]) -> list[str]:
    """The report's section on the Drake verification of each verified proposal."""
    if not result.get("verification"):
        return []
    L = ["## Drake verification", "", result["verification"]["note"] + ".", ""]
    for p in result["proposals"]:
        v = p.get("verification")
        if not v:
            continue
        L += [f"### Proposal {p['rank']} in Drake: {_verdict(v)}", "", f"**{v['summary']}**", ""]
        L += [f"- {r}" for r in v.get("reasons") or []] + [""]
        md = v.get("modes") or {}
        if md.get("drake_wobble_hz"):
            L += [f"Lowest tilt/lateral mode: {md['drake_wobble_hz']:.1f} Hz in the Drake model "
                  f"(with gravity), {md['analytic_wobble_hz']:.1f} Hz by the analytic estimate.", ""]
    return L


def frc_figure(fr, rig_params, proposal: dict, title: str | None = None):
    """A proposal's FRC (Hz, m/s²) with its start frequency and predicted jumps marked."""
    import matplotlib.pyplot as plt

    from .plots import plot_frc

    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    plot_frc(fr, ax=ax, rig_params=rig_params, title=title, log=True)
    bt = proposal.get("bench_test") or {}
    if bt:
        from matplotlib.lines import Line2D

        from .plots import legend_inside

        ax.axvline(bt["start_hz"], color="tab:green", lw=1, ls="-.", label="start (from rest, amplitude ramped)")
        arrows = 0
        for t in bt["tests"]:
            if t["acc_after"] is not None:
                ax.annotate("", xy=(t["jump_hz"], t["acc_after"]), xytext=(t["jump_hz"], t["acc_before"]),
                            arrowprops={"arrowstyle": "->", "color": "tab:green", "lw": 1.2})
                arrows += 1
        leg = legend_inside(ax, fontsize=7, loc="upper left")
        if arrows and leg is not None:  # the arrows are annotations: a proxy entry for them
            handles, labels = leg.legend_handles, [t.get_text() for t in leg.get_texts()]
            handles.append(Line2D([], [], color="tab:green", lw=1.2))
            labels.append("predicted jump of the bench test (stepped sine)")
            ax.legend(handles, labels, fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig
