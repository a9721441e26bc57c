"""The optimiser's best model: the converged multi-harmonic balance with the lines' exact law.

The screen and the branch and bound rank designs by the single-harmonic balance of the cubic
Eq. (1): its γ-intervals are closed-form and cost a millisecond. The converged balance
(:mod:`design.physics.mhb_singular`, odd harmonics up to convergence, the exact law Eq. (3)
that the multibody model has) moves the interval's ends by a few per cent: mostly the
lower end, the simple bifurcation at the larger amplitude (docs/isola.md). A design's
margin changes by some hundredths in ln units (Table 3 −0.007, the default proposals
+0.03 … +0.05), enough to reorder designs whose margins are close.

So the search keeps every design whose single-harmonic worst case lies within
:data:`MODEL_DELTA` of the N-th best (:func:`design.study.search.search`), and each is
re-evaluated here (:func:`converge`):

* **nominal**: the exact converged F-interval at the design's rig (its ends as γ, γ ∝ F²)
  and the margin of γ in it;
* **worst case** over the same box (build tolerances, and the room where there is one): the
  single-harmonic machinery (:func:`design.study.robust.worst_case`,
  :func:`design.study.room.worst_case_room`) with each interval end moved by its converged
  shift at the nominal design, δ = ln(end_converged / end_single-harmonic). The shift
  varies little across a box of a few per cent in the inputs (checked in the tests against
  the exact converged margin at every tolerance vertex); the corner so found is evaluated
  exactly with the converged balance, and the smaller of the two is the worst case.

A design whose converged margin is ≤ 0 where the single-harmonic one is positive (the sign
changes) is dropped with a note; the others are ranked by their converged worst case.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..physics.isola import inner_intervals, margin_of
from ..physics.params import RigParams, design_params, rig_params_of_design
from .catalogue import Catalogue, ShakerSpec

# The largest change of a worst-case margin the converged model is assumed to make (ln
# units): designs this far below the N-th best single-harmonic worst case are re-evaluated.
# Measured: |converged - single-harmonic| at most 0.05 on the default proposals, 0.007 on
# Table 3; the search says so when a re-evaluated design moved by more than this.
MODEL_DELTA = 0.1
HARMONICS = "auto"
LAW = "exact"


@dataclass
class Converged:
    """A design by the converged balance (exact law): margins and the interval in F."""

    margin: float  # nominal, ln units
    worst: float  # over the tolerance (× room) box
    worst_estimate: float  # with the nominal end shifts at every corner
    worst_exact: float  # the converged balance at the corner the estimate found
    interval_gamma: tuple[float, float] | None  # the inner interval holding γ (equivalent γ)
    interval_force: tuple[float, float] | None  # the same in F (N)
    shift: tuple[float, float]  # ln(converged/single-harmonic) of the interval's two ends
    harmonics: int
    law: str = LAW
    notes: tuple[str, ...] = ()

    def to_json(self) -> dict:
        return {"margin": self.margin, "worst_case_margin": self.worst,
                "worst_case_estimate": self.worst_estimate, "worst_case_exact": self.worst_exact,
                "gamma_interval": None if self.interval_gamma is None else list(self.interval_gamma),
                "force_interval": None if self.interval_force is None else list(self.interval_force),
                "end_shift_ln": list(self.shift), "harmonics": self.harmonics, "law": self.law,
                "notes": list(self.notes)}


def rig_params_of(x: dict, shaker) -> RigParams:
    """The RigParams of a design's physics dict (:func:`design.physics.params.design_params`)
    and its shaker (:class:`design.rig.Shaker`)."""
    return rig_params_of_design(x, shaker.force, shaker.stiffness)


def converged_interval(rp: RigParams, harmonics=HARMONICS, law: str = LAW):
    """(margin, γ-interval, F-interval, H) of a rig by the converged balance."""
    from ..physics.mhb import system_from_rig_params
    from ..physics.mhb_singular import mhb_system_intervals

    iv = mhb_system_intervals(system_from_rig_params(rp, law), harmonics, outer=False)
    m, giv = margin_of(rp.gamma, tuple(iv.inner))
    fiv = None
    if giv is not None and iv.inner_force:
        fiv = tuple(iv.inner_force[[tuple(x) for x in iv.inner].index(tuple(giv))])
    return m, giv, fiv, int(iv.harmonics)


def shifted(delta_lo: float, delta_hi: float):
    """The single-harmonic inner intervals with their ends moved by e^δ (a model's shift)."""
    f_lo, f_hi = math.exp(delta_lo), math.exp(delta_hi)

    def intervals(mu, Omega0, zeta_s, zeta):
        return tuple((lo * f_lo, hi * f_hi) for lo, hi in inner_intervals(mu, Omega0, zeta_s, zeta))

    intervals.prefetch = inner_intervals.prefetch  # the same cells, so the same batches
    return intervals


def converge(ev, shaker: ShakerSpec, cat: Catalogue, room=None) -> Converged:
    """Re-evaluate one design (an :class:`~design.study.evaluate.Evaluation`) by the
    converged exact-law balance (module docstring)."""
    from .evaluate import robust_worst

    x = ev.x
    m, giv, fiv, H = converged_interval(rig_params_of(x, shaker.shaker))
    if giv is None:
        return Converged(m, -math.inf, -math.inf, -math.inf, None, None, (0.0, 0.0), H,
                         notes=("no inner interval by the converged balance",))
    _, h1 = margin_of(x["gamma"], inner_intervals(x["mu"], x["Omega0"], x["zeta_s"], x["zeta"]))
    shift = (math.log(giv[0] / h1[0]), math.log(giv[1] / h1[1])) if h1 else (0.0, 0.0)
    wc = robust_worst(x, ev.index, shaker, cat, room, intervals=shifted(*shift))
    exact = _exact_at(x, wc, ev.index, shaker, cat, room)
    worst = min(wc.margin, exact)
    return Converged(m, worst, wc.margin, exact, giv, fiv, shift, H)


def _exact_at(x: dict, wc, index: int, shaker: ShakerSpec, cat: Catalogue, room) -> float:
    """The converged margin at the worst case's corner (tolerance moves, room state)."""
    if not math.isfinite(wc.margin):
        return wc.margin
    if room is not None and wc.room_corner is not None:
        from .room import corner_physics

        ph = corner_physics(x, wc.corner, room.corners[wc.room_corner], shaker.shaker, cat,
                            room.at(index), room.box)
        if ph is None:
            return -math.inf
    else:
        v = {k: wc.corner.get(k, x[k]) for k in ("D", "d_m", "d_w", "E", "delta", "m", "m_s", "c1")}
        sh = shaker.shaker
        ph = {k: float(q) for k, q in design_params(**v, k_s=sh.stiffness, c_s=sh.damping,
                                                    F=sh.force, pairs=cat.attachment.pairs).items()}
    return converged_interval(rig_params_of(ph, shaker.shaker))[0]


__all__ = ["MODEL_DELTA", "Converged", "converge", "converged_interval", "rig_params_of",
           "shifted"]
