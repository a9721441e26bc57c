"""The room in the optimiser: the robust margin over the build tolerances and the environment box.

The environment box of the catalogue (:class:`~design.study.environment.EnvironmentBox`:
± ΔT, ± ΔRH, the test's hours since assembly) acts on a wrapped-wire design through the
effective rig of :func:`design.study.environment.effective_rig`: the container and the tube
grow (D' = D(1 + e_c), d_m' = d_m(1 + e_t), l_w' = l_w(1 + e_c) + 2 d_m (e_c − e_t)), the
line's modulus changes (E' = E f_E) and the stretch becomes Δ_eff = Δ_h (1 − R(t)) with
Δ_h = Δ + e_c l_w + 2 d_m (e_c − e_t) − e_l (l_w − Δ). Here the same formulas run
vectorised over every design of the space, each with the materials of its own parts
(container, line, tube: their ``material`` key, else the box's defaults).

Which states of the box (and why corners)
-----------------------------------------
The combined box is the product of the tolerance box (2⁴ vertices in Δ, E d_w², c_1, m:
:mod:`design.study.robust`) and the room's box, whose 8 corners are ΔT = ±T, ΔRH = ±RH,
t = the test's start and end. Δ_eff is affine in Δ, ΔT and ΔRH and monotonic in t, f_E is
affine in ΔT and ΔRH. The margin is min(end margins), each end margin
ln γ − ln γ_lo(θ) or ln γ_hi(θ) − ln γ; where each end margin is monotonic in each variable
across the box, the least margin over the box is on one of its 2⁴ × 8 = 128 corners — even
though the margin itself peaks inside (the minimum of min(increasing, decreasing) over an
interval is at an end). That is the same assumption :func:`~design.study.robust.worst_case`
makes for the tolerance box; across the room's box Δ_eff moves by tens of percent, so the
tests check it against a grid of 5 × 5 × 3 room states on every tolerance vertex.

Slack (the limit ``line_slack``)
--------------------------------
A line whose lowest static tension T_min = T0 − k m g / (n (k + T0/l)) (horizontal shaker
axis; T0 with a vertical one) is ≤ 0 anywhere in the box is slack there, and the design is
rejected. T_min grows with Δ, with E d_w² and falls with m, so its least value over the
tolerance box is at (Δ − t_Δ, E d_w² lowest, m + t_m); over the room's box it is at a
corner (Δ_eff and f_E affine, E d_w² Δ_eff their product, which is monotonic while f_E
moves by a few percent). Utilisation ``k m g / (n (k + T0/l)) / T0`` at that worst point
(≤ 1: tight; infinite where Δ_eff ≤ 0). The motion cannot slacken a line that is tight at
rest (docs/environment.md, "Slack"), so no response amplitude enters.

The search's bound
------------------
The first-order worst-case estimate of :func:`design.study.robust.robust_estimate` is taken
at each room corner: the corner moves ln Δ by ln(Δ_eff/Δ) and ln E by ln f_E (the
container's and tube's strains, ~10⁻⁴, are left to the error bound), the tolerance steps are
taken about it (the step of Δ becomes (1 + e_l)(1 − R) t_Δ), and the estimate is the least
over the corners. Its error is second order in those moves (at most 0.36 in ln units on the
default catalogue in four boxes: :data:`design.study.screen.ROOM_DELTA` = 0.4), and the
search widens its bound whenever an exact value exceeds it by more than half. A design the
first-order bound lets through then gets an exact bound, :func:`room_pair_bound` (the exact
margin at the pairs :func:`pair_order` predicts worst: states of the box, so never below the
combined worst case), and is evaluated in full only if that can still beat the kept designs
(:func:`design.study.search._queue`). The tests compare branch and bound with the
exhaustive search on a small catalogue with a room.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..physics.isola import end_margins, inner_intervals, margin_of
from ..physics.params import design_params
from ..rig import Shaker
from .catalogue import Catalogue
from .environment import EnvironmentBox, EnvState, environment_corners, load_materials
from .robust import (VERTICES, WorstCase, input_elasticities, log_steps, margins_ahead,
                     tolerance_steps, vertex_ends, vertex_moves)

WIRE_FACTOR = 2.0 + math.pi / 4.0  # l_w = (2 + π/4) D (paper, Section 4)
_MAT_KEYS = ("a_c", "s_c", "a_t", "s_t", "a_l", "s_l", "e_T", "e_RH", "r")


def box_is_null(box: EnvironmentBox | None) -> bool:
    """True when the box cannot move the rig: no ΔT, no ΔRH, and the test at assembly."""
    return box is None or (box.temperature == 0 and box.humidity == 0
                           and box.hours[1] <= box.reference)


@dataclass
class Room:
    """The environment box resolved for every design of a space (material arrays of N)."""

    box: EnvironmentBox
    corners: list[EnvState]
    mats: dict[str, np.ndarray]  # _MAT_KEYS -> (N,)
    names: dict[str, np.ndarray]  # line, container, tube -> material names (N,)

    def at(self, i: int) -> dict[str, float]:
        """The material constants of design ``i``."""
        return {k: float(v[i]) for k, v in self.mats.items()}

    def materials_of(self, i: int) -> dict[str, str]:
        return {k: str(v[i]) for k, v in self.names.items()}


def room_of(space, cat: Catalogue) -> Room | None:
    """The catalogue's box with the materials of each design's parts; None for a null box."""
    box = getattr(cat, "environment", None)
    if box_is_null(box):
        return None
    mats = cat.materials or load_materials()
    pick = {
        "container": [c.material or box.container_material for c in space.containers],
        "line": [x.material or box.line_material for x in space.lines],
        "tube": [m.tube.material or box.tube_material for m in space.masses],
    }
    idx = {"container": space.ci, "line": space.li, "tube": space.mi}
    names = {k: np.array(v, dtype=object)[idx[k]] for k, v in pick.items()}

    def col(role, attr):
        return np.array([getattr(mats[n], attr) for n in pick[role]])[idx[role]]

    arr = {"a_c": col("container", "expansion"), "s_c": col("container", "swelling"),
           "a_t": col("tube", "expansion"), "s_t": col("tube", "swelling"),
           "a_l": col("line", "expansion"), "s_l": col("line", "swelling"),
           "e_T": col("line", "modulus_temperature"), "e_RH": col("line", "modulus_humidity"),
           "r": col("line", "relaxation_per_decade")}
    return Room(box, environment_corners(box), arr, names)


def corner_inputs(m: dict, box: EnvironmentBox, s: EnvState, *, D, d_m, E, delta):
    """The effective (D, d_m, E, Δ, l_w) at room state ``s`` (arrays or floats; ``m``: the
    material constants, arrays or floats). The wrapped form of
    :func:`design.study.environment.effective_rig`, term by term."""
    e_c = m["a_c"] * s.dT + m["s_c"] * s.dRH
    e_t = m["a_t"] * s.dT + m["s_t"] * s.dRH
    e_l = m["a_l"] * s.dT + m["s_l"] * s.dRH
    f_E = 1.0 + m["e_T"] * s.dT + m["e_RH"] * s.dRH
    R = 0.0
    if s.hours is not None and s.hours > box.reference:
        R = np.minimum(m["r"] * math.log10(s.hours / box.reference), 1.0)
    L = WIRE_FACTOR * D
    d_h = delta + e_c * L + 2.0 * d_m * (e_c - e_t) - e_l * (L - delta)
    d_eff = np.where(d_h > 0, d_h * (1.0 - R), d_h)
    return {"D": D * (1 + e_c), "d_m": d_m * (1 + e_t), "E": E * f_E, "delta": d_eff,
            "wire_length": L * (1 + e_c) + 2.0 * d_m * (e_c - e_t),
            "f_E": f_E, "relaxed": R, "dlog_delta_dtol": (1 + e_l) * (1.0 - R)}


def _physics(v: dict, *, d_w, m, m_s, c1, shaker: Shaker, pairs: int) -> dict:
    with np.errstate(divide="ignore", invalid="ignore"):
        return design_params(D=v["D"], d_m=v["d_m"], d_w=d_w, E=v["E"], delta=v["delta"], m=m,
                             m_s=m_s, c1=c1, k_s=shaker.stiffness, c_s=shaker.damping,
                             F=shaker.force, pairs=pairs, wire_length=v["wire_length"])


def gravity_utilisation(ph: dict, m, cat: Catalogue):
    """k m g / (n (k + T0/l)) / T0: the share of the pre-tension the tube's weight can take
    from the lowest line (≤ 1: tight); inf where T0 ≤ 0. Arrays or floats."""
    att = cat.attachment
    T0, k, l = ph["T0"], ph["k"], ph["l"]
    with np.errstate(divide="ignore", invalid="ignore"):
        if att.shaker_axis == "horizontal" and att.gravity > 0:
            share = k * m * att.gravity / (att.pairs * (k + T0 / l))
        else:
            share = 0.0 * T0
        u = np.where(T0 > 0, share / T0, np.inf)
    return np.where(np.isfinite(u) & (ph["delta"] > 0), u, np.inf)


def slack_limit(space, cat: Catalogue, room: Room) -> np.ndarray:
    """Utilisation of ``line_slack`` for every design (module docstring, Slack)."""
    x, t = space.x, cat.tolerances
    d_w = np.maximum(x["d_w"] - t.line_diameter, 1e-9)
    E = x["E"] * (1 - t.line_modulus_fraction)
    delta, m = x["delta"] - t.stretch, x["m"] + t.mass
    worst = np.zeros(space.size)
    for s in room.corners:
        v = corner_inputs(room.mats, room.box, s, D=x["D"], d_m=x["d_m"], E=E, delta=delta)
        ph = _physics(v, d_w=d_w, m=m, m_s=x["m_s"], c1=x["c1"], shaker=space.shaker,
                      pairs=cat.attachment.pairs)
        u = gravity_utilisation(ph, m, cat)
        worst = np.maximum(worst, np.where(ph["l"] > 0, u, np.inf))
    return worst


def stretch_drift(space, room: Room) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) of Δ_eff over the room's corners for every design (m; no tolerances)."""
    x = space.x
    vals = [corner_inputs(room.mats, room.box, s, D=x["D"], d_m=x["d_m"], E=x["E"],
                          delta=x["delta"])["delta"] for s in room.corners]
    v = np.stack(vals)
    return v.min(axis=0), v.max(axis=0)


def _corner_shifts(space, cat: Catalogue, room: Room):
    """Per corner: the ln moves of (Δ, E) and the tolerance steps of Δ about them."""
    x, tol = space.x, cat.tolerances
    out = []
    for s in room.corners:
        v = corner_inputs(room.mats, room.box, s, D=x["D"], d_m=x["d_m"], E=x["E"],
                          delta=x["delta"])
        with np.errstate(invalid="ignore", divide="ignore"):
            dl = np.where(v["delta"] > 0, np.log(np.maximum(v["delta"], 1e-300) / x["delta"]), -np.inf)
            step = v["dlog_delta_dtol"] * tol.stretch / np.maximum(v["delta"], 1e-300)
            up = np.log1p(step)
            dn = np.log(np.maximum(1.0 - step, 1e-3))
        out.append({"delta": dl, "E": np.log(v["f_E"]) + np.zeros_like(dl), "delta_steps": (up, dn)})
    return out


def robust_estimate_room(space, cat: Catalogue, sc, room: Room) -> np.ndarray:
    """The first-order worst case over tolerances × room (module docstring, The search's bound)."""
    x = space.x
    steps = log_steps(cat, x)
    elastic = input_elasticities(space, cat)
    gam = np.log(x["gamma"])
    best = np.full(space.size, np.inf)
    for sh in _corner_shifts(space, cat, room):
        st = dict(steps, delta=sh["delta_steps"])
        for e, sign in (("lo", 1.0), ("hi", -1.0)):
            val = sign * (gam - (sc.ln_lo if e == "lo" else sc.ln_hi))
            g = sc.g_lo if e == "lo" else sc.g_hi
            for k in ("delta", "d_w", "E", "c1", "m"):
                mu_, O_, ga_, zs_, z_ = elastic[k].T
                slope = sign * (ga_ - (g[:, 0] * mu_ + g[:, 1] * O_ + g[:, 2] * zs_ + g[:, 3] * z_))
                up, dn = st[k]
                val = val + np.minimum(slope * up, slope * dn)
                if k in ("delta", "E"):
                    with np.errstate(invalid="ignore"):
                        val = val + np.where(slope == 0, 0.0, slope * sh[k])
            best = np.minimum(best, np.where(np.isnan(val), -np.inf, val))
    # near a change of the interval's structure the screen knows only a bound (as robust_estimate)
    return np.where(sc.need | (best == np.inf), sc.margin, best)


def pair_order(space, cat: Catalogue, sc, room: Room, i: int) -> list[tuple[tuple, int]]:
    """The 16 × 8 (tolerance vertex, room corner) pairs of design ``i``, worst first by the
    first-order model (the order only speeds up a search with a threshold)."""
    sub = _Sub(space, i)
    elastic = {k: v[i] for k, v in input_elasticities(space, cat).items()}
    steps = {k: (float(a[0]), float(b[0])) for k, (a, b) in log_steps(cat, sub.x).items()}
    shifts = _corner_shifts(sub, cat, _SubRoom(room, i))
    gam = math.log(sub.x["gamma"][0])
    pred = []
    for ci, sh in enumerate(shifts):
        st = dict(steps, delta=(float(sh["delta_steps"][0][0]), float(sh["delta_steps"][1][0])))
        shift = {k: float(sh[k][0]) for k in ("delta", "E")}
        for v in VERTICES:
            ends = vertex_ends(sc, i, gam, elastic, st, v, shift)
            pred.append((min(ends) if all(math.isfinite(q) for q in ends) else -math.inf, v, ci))
    pred.sort(key=lambda t: t[0])
    return [(v, ci) for _, v, ci in pred]


class _Sub:
    """One design of a space, as a space of one (for the vectorised helpers)."""

    def __init__(self, space, i):
        self.x = {k: np.asarray(v[i:i + 1]) for k, v in space.x.items() if v.dtype != object}
        self.size = 1


class _SubRoom(Room):
    def __init__(self, room: Room, i: int):
        super().__init__(room.box, room.corners, {k: v[i:i + 1] for k, v in room.mats.items()},
                         {k: v[i:i + 1] for k, v in room.names.items()})


def worst_case_room(x0: dict[str, float], shaker: Shaker, cat: Catalogue, room: Room, i: int, *,
                    threshold: float = -math.inf, order=None,
                    intervals=inner_intervals) -> WorstCase:
    """The least exact margin over the 16 tolerance vertices × 8 room corners (module
    docstring); -inf where a line goes slack. ``order``/``threshold`` as in
    :func:`design.study.robust.worst_case`. ``room`` info in ``WorstCase.room``."""
    pairs = cat.attachment.pairs
    mats = room.at(i)
    from .robust import _params_at

    p0 = _params_at(x0, shaker, pairs)
    m0, _ = margin_of(p0["gamma"], intervals(p0["mu"], p0["Omega0"], p0["zeta_s"], p0["zeta"]))
    worst: tuple[float, dict, str, int] | None = None
    n_eval = 1
    seq = order or [(v, c) for c in range(len(room.corners)) for v in VERTICES]
    for (mv, ci), m, (lo, hi) in _pair_margins(x0, seq, shaker, cat, room, mats, intervals):
        n_eval += 1
        if worst is None or m < worst[0]:
            worst = (m, mv, "lower" if lo <= hi else "upper", ci)
        if worst[0] < threshold:
            break
    partial = worst[0] < threshold
    info = room_info(x0, room, i, worst[3])
    return WorstCase(worst[0], m0, worst[1], worst[2], n_eval, partial=partial, room=info,
                     room_corner=worst[3])


def corner_physics(x0: dict, moves: dict, s: EnvState, shaker: Shaker, cat: Catalogue,
                   mats: dict, box: EnvironmentBox) -> dict | None:
    """The design's physics (:func:`design.physics.params.design_params`) with the tolerance
    ``moves`` at room state ``s``; None where a line is slack or the rig is not valid."""
    v0 = {k: moves.get(k, x0[k]) for k in ("D", "d_m", "d_w", "E", "delta", "m", "c1")}
    v = corner_inputs(mats, box, s, D=v0["D"], d_m=v0["d_m"], E=v0["E"], delta=v0["delta"])
    v = {k: float(q) for k, q in v.items()}
    if not v["delta"] > 0 or not v["E"] > 0:
        return None
    ph = _physics(v, d_w=v0["d_w"], m=v0["m"], m_s=x0["m_s"], c1=v0["c1"], shaker=shaker,
                  pairs=cat.attachment.pairs)
    if not (float(gravity_utilisation(ph, v0["m"], cat)) <= 1.0):
        return None
    if not (float(ph["mu"]) > 0 and float(ph["Omega0"]) > 0 and math.isfinite(float(ph["Omega0"]))):
        return None
    return {k: float(q) for k, q in ph.items()}


def _pair_margins(x0: dict, pairs, shaker: Shaker, cat: Catalogue, room: Room, mats: dict,
                  intervals=inner_intervals):
    """:func:`~design.study.robust.margins_ahead` over (tolerance vertex, room corner)
    ``pairs``: ((moves, corner index), margin, end margins); -inf where a move leaves an
    input <= 0 or a line slack."""
    steps = tolerance_steps(cat, x0)

    def physics_of(item):
        mv, ci = item
        if any(v <= 0 for v in mv.values()):
            return None
        return corner_physics(x0, mv, room.corners[ci], shaker, cat, mats, room.box)

    return margins_ahead([(vertex_moves(x0, steps, *v), ci) for v, ci in pairs], physics_of,
                         intervals)


def room_margin(x0: dict, moves: dict, s: EnvState, shaker: Shaker, cat: Catalogue,
                mats: dict, box: EnvironmentBox,
                intervals=inner_intervals) -> tuple[float, tuple[float, float]]:
    """The exact margin (and end margins) of design ``x0`` with the tolerance ``moves`` at
    room state ``s``; -inf where a line is slack. ``intervals``: the model's inner
    γ-intervals of (μ, Ω0, ζ_s, ζ) (default the single-harmonic balance's)."""
    ph = corner_physics(x0, moves, s, shaker, cat, mats, box)
    if ph is None:
        return -math.inf, (-math.inf, -math.inf)
    m, iv = margin_of(ph["gamma"], intervals(ph["mu"], ph["Omega0"], ph["zeta_s"], ph["zeta"]))
    return m, end_margins(ph["gamma"], iv)


def room_corner_bound(x0: dict, shaker: Shaker, cat: Catalogue, room: Room, i: int, *,
                      threshold: float = -math.inf) -> float:
    """The least exact margin over the room's 8 corners at nominal tolerances: an upper
    bound of the combined worst case (its states are in the box); stops below
    ``threshold``."""
    mats = room.at(i)
    worst = math.inf
    for _, m, _ in margins_ahead(room.corners, lambda s: corner_physics(x0, {}, s, shaker, cat,
                                                                         mats, room.box)):
        worst = min(worst, m)
        if worst <= threshold:
            break
    return worst


def room_pair_bound(x0: dict, shaker: Shaker, cat: Catalogue, room: Room, i: int, pairs, *,
                    threshold: float = -math.inf) -> float:
    """The least exact margin over the (tolerance vertex, room corner) ``pairs``: an upper
    bound of the combined worst case (its states are in the box); stops below ``threshold``."""
    worst = math.inf
    for _, m, _ in _pair_margins(x0, pairs, shaker, cat, room, room.at(i)):
        worst = min(worst, m)
        if worst <= threshold:
            break
    return worst


def room_info(x0: dict[str, float], room: Room, i: int, corner: int | None) -> dict[str, Any]:
    """The drift of Δ over the room's corners (no tolerances) and where the worst case is."""
    mats = room.at(i)
    d = [float(corner_inputs(mats, room.box, s, D=x0["D"], d_m=x0["d_m"], E=x0["E"],
                             delta=x0["delta"])["delta"]) for s in room.corners]
    drift = max(abs(v - x0["delta"]) for v in d)
    return {"delta_drift": drift, "delta_drift_fraction": drift / x0["delta"],
            "delta_range": [min(d), max(d)],
            "state": None if corner is None else room.corners[corner].to_json(),
            "box": room.box.to_json(), "materials": room.materials_of(i)}


def relaxation_wait(rig, materials, box: EnvironmentBox, step_hz: float) -> dict[str, Any] | None:
    """How long after assembly to wait so that the lines' relaxation moves the stepped-sine
    jumps by less than ``step_hz`` over the test (room at its state at assembly).

    Δ_eff falls linearly in log t, so a jump moves at a nearly constant rate S = dJ/d ln t
    (one central difference of the slow-flow inner curve at the test's start, ±0.05 in ln t);
    over a test of duration d started at t it moves S ln(1 + d/t), below ``step_hz`` for
    t ≥ d / (exp(step_hz/S) − 1). None without an inner curve. (``isola-rig drift`` finds the
    same time by bisection on the inner curves themselves.)
    """
    from ..physics.params import rig_params
    from ..physics.response import inner_curve
    from .environment import effective_rig

    t0 = max(box.settle, box.reference * 1.0001)
    h = 0.05
    jumps = []
    for t in (t0 * math.exp(h), t0 * math.exp(-h)):
        e = effective_rig(rig, EnvState(0.0, 0.0, t), materials, reference=box.reference)
        ic = None if e.slack else inner_curve(rig_params(e.rig), method="slow_flow", points=800)
        if ic is None or not ic.jumps:
            return None
        jumps.append((ic.jumps["up"].f_hz, ic.jumps["down"].f_hz))
    S = max(abs(a - b) for a, b in zip(*jumps)) / (2 * h)
    shift = S * math.log1p(box.duration / t0) if box.duration > 0 else 0.0
    wait = t0 if shift < step_hz else (box.duration / math.expm1(step_hz / S))
    return {"hz_per_ln_h": S, "shift_at_settle_hz": shift, "wait_h": wait, "step_hz": step_hz}


__all__ = ["Room", "room_of", "box_is_null", "corner_inputs", "gravity_utilisation",
           "slack_limit", "stretch_drift", "robust_estimate_room", "pair_order",
           "worst_case_room", "room_margin", "room_corner_bound", "room_pair_bound", "room_info",
           "relaxation_wait"]
