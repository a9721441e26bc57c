"""The frequency response as the bench sees it: the FRC with stability, and the one inner detached curve.

* :func:`frc` assembles the first-harmonic balance (:mod:`.hb`) into branches, labels them by
  the slow flow (:mod:`.stability`) and, on request, refines the labels and the
  Neimark–Sacker points by Floquet multipliers (:mod:`.floquet`);
* :func:`solutions_at` lists every solution at one frequency with its label;
* :func:`hb_stepped_sine` is the stepped sine on the branches: the analytical prediction of
  where a sweep jumps;
* :class:`InnerCurve` (from :func:`inner_curve`) is *the* description of the inner detached
  curve that every study reads: its fold band, its stable lower branch with the method its
  stability labels come from, the start frequency of the bench test, the jumps it meets
  going up and down (frequency, kind, accelerations before and after), the main/isola gap
  at the start, and where the main curve loses stability for a sweep from below (the
  control test). ``propose``, ``verify``, ``tolerance`` and the reports all read it.

With ``method="mhb"`` the same object is read from the converged multi-harmonic balance
(:mod:`.mhb`, odd harmonics 1..H, the cubic law (4a) or the lines' exact law (3)): fold band
from its folds, labels from the monodromy of the balanced orbits, jumps at its folds,
Neimark–Sacker and symmetry-breaking points, accelerations the first harmonic of the
suspended mass's acceleration (what a lab's accelerometer reading at the drive frequency
measures).

Stability labels come from the Floquet multipliers of the periodic orbit where computed
(``method="floquet"``: the labels ``verify`` checks and the bench protocol uses) or from
the averaged slow flow (``method="slow_flow"``: a fast screen, used by the optimiser's
search). On the Table 3 rig the two put the detached curve's Neimark–Sacker point 0.08 Hz
apart, the main curve's 0.7 Hz apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from . import floquet as fq
from . import stability
from .hb import FRC, Branch, acceleration, frc_branches, positive_roots
from ..rig import Rig
from .isola import isola_band
from .params import Params, RigParams, rig_params

STEP_HZ = 0.1  # the paper's stepped-sine step (Section 4)
METHODS = ("floquet", "slow_flow", "mhb")
# Jump kinds, one name each throughout (JSON value -> words)
JUMP_KINDS = {"fold": "fold", "neimark_sacker": "Neimark-Sacker",
              "instability": "loss of stability", "symmetry_breaking": "symmetry-breaking"}


# ----------------------------------------------------------------------------------------
# The FRC with stability
# ----------------------------------------------------------------------------------------

def frc(Omega, p: Params, *, special_points: bool = True, floquet: bool = False) -> FRC:
    """The frequency response curve over an ascending grid of Ω, with slow-flow stability.

    With ``floquet=True`` every Neimark–Sacker point and every label near one is refined by
    Floquet multipliers of the periodic orbit of Eq. (A.1, A.2) (see :mod:`.floquet`).
    """
    Omega = np.asarray(Omega, dtype=float)
    if Omega.ndim != 1 or Omega.size < 2 or not np.all(np.isfinite(Omega)):
        raise InputError("Omega", "grid", "must be a finite 1-D grid of at least 2 frequencies")
    if not (Omega[0] > 0 and np.all(np.diff(Omega) > 0)):
        raise InputError("frequency range", (float(Omega[0]), float(Omega[-1])),
                         "must be positive and ascending (fmin < fmax)")
    branches = frc_branches(Omega, p)
    for b in branches:
        b.stability = stability.classify(b.Omega, b.r, p)
    out = FRC(params=p, branches=branches, Omega_range=(float(Omega[0]), float(Omega[-1])))
    if special_points or floquet:
        out.special_points = stability.special_points(out)
        stability.insert_special_points(out)
    if floquet:
        fq.refine_frc(out)
    return out


def rig_window(rp: RigParams, f_lo: float = 5.0, f_hi: float | None = None) -> tuple[float, float]:
    """A frequency window (Hz) that holds [f_lo, f_hi] (default up to 1.6 f_s) and the whole
    inner detached curve, if there is one."""
    f_hi = f_hi if f_hi is not None else 1.6 * rp.f_s_hz
    band = isola_band(rp.dimensionless)
    if band is not None:
        f_lo = min(f_lo, 0.9 * band[0] * rp.f_s_hz)
        f_hi = max(f_hi, 1.1 * band[1] * rp.f_s_hz)
    return f_lo, f_hi


def rig_frc(rp: RigParams, f_lo: float = 5.0, f_hi: float | None = None, n: int = 2500,
            floquet: bool = True) -> FRC:
    """The FRC of a rig over [f_lo, f_hi] Hz widened by :func:`rig_window`, n frequencies."""
    lo, hi = rig_window(rp, f_lo, f_hi)
    return frc(np.linspace(lo, hi, n) / rp.f_s_hz, rp.dimensionless, floquet=floquet)


# ----------------------------------------------------------------------------------------
# Solutions at one frequency; the analytical stepped sine
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Solution:
    """One harmonic solution at a frequency: its branch, |W|², and stability label."""

    branch: int  # index into FRC.branches
    kind: str  # "main" or "detached"
    r: float  # |W|² (of the first harmonic)
    label: str  # "stable", "unstable" or "quasi_periodic"
    y1: float | None = None  # |Y1| of the suspended mass where the branch carries it (the
    #                          converged balance); else it follows from r by the first harmonic


def solutions_at(frc: FRC, Omega: float, floquet: bool = True) -> list[Solution]:
    """Every solution of the curve at Ω, by linear interpolation on each segment of each branch.

    A segment is "stable" only if both its ends are; otherwise it carries the label of its
    unstable end. Labels are Floquet's where computed and ``floquet`` is true.
    """
    out = []
    for bi, b in enumerate(frc.branches):
        O = b.Omega
        lab = b.labels(floquet)
        for k in np.flatnonzero((O[:-1] - Omega) * (O[1:] - Omega) <= 0):
            if O[k + 1] == O[k]:
                continue
            t = (Omega - O[k]) / (O[k + 1] - O[k])
            r = b.r[k] + t * (b.r[k + 1] - b.r[k])
            st = lab[k] if lab[k] != "stable" else lab[k + 1]
            ha = getattr(b, "harmonic_amplitudes", None)
            y1 = None
            if ha and "y" in ha:
                y = ha["y"][:, 0]
                y1 = float(y[k] + t * (y[k + 1] - y[k]))
            out.append(Solution(bi, b.kind, float(r), str(st), y1))
    return out


def solutions_hz(frc: FRC, rp: RigParams, f_hz: float, floquet: bool = True) -> list[dict]:
    """:func:`solutions_at` a frequency in Hz, in the bench's units: dicts with ``branch``,
    ``kind``, ``r`` (|W|²), ``label`` and ``acc`` (the suspended mass's acceleration, m/s²)."""
    Om = f_hz / rp.f_s_hz

    def acc(s):
        if s.y1 is not None:  # the converged balance's own first harmonic of y
            return float((Om * rp.omega_s) ** 2 * s.y1 * rp.x_scale)
        return float(acceleration(Om, s.r, frc.params, rp.omega_s, rp.x_scale))

    return [{"branch": s.branch, "kind": s.kind, "r": s.r, "label": s.label, "acc": acc(s)}
            for s in solutions_at(frc, Om, floquet)]


def hb_stepped_sine(frc: FRC, rp: RigParams, freqs, floquet: bool = True) -> dict:
    """The stepped sine on the harmonic-balance branches: the analytical jump prediction.

    From rest the response is assumed to settle on the stable solution of lowest amplitude
    (true of the paper's three tests, with the drive ramped up). Each step stays on the
    solution continuing the current one (same branch, nearest amplitude) while it is
    stable; when it turns unstable, quasi-periodic, or ends at a fold, the response jumps to
    the stable solution nearest in amplitude. ``freqs`` in Hz; accelerations in m/s².
    """
    p = frc.params
    cur, cur_acc = None, None
    steps, jumps = [], []

    def acc(s):
        return float(acceleration(Om, s.r, p, rp.omega_s, rp.x_scale))

    for f in np.asarray(freqs, dtype=float):
        Om = float(f) / rp.f_s_hz
        sols = solutions_at(frc, Om, floquet)
        stable = [s for s in sols if s.label == "stable"]
        nxt = None
        if cur is not None:
            same = [s for s in sols if s.branch == cur.branch]
            if same:
                c = min(same, key=lambda s: abs(math.log(s.r / cur.r)))
                if c.label == "stable" and abs(math.log(c.r / cur.r)) < 0.5:
                    nxt = c
        if nxt is None:
            if cur is None:
                nxt = min(stable, key=lambda s: s.r) if stable else None
            elif stable:
                nxt = min(stable, key=lambda s: abs(math.log(s.r / cur.r)))
            if cur is not None and nxt is not None:
                jumps.append({"f_hz": float(f), "from_acc": cur_acc, "to_acc": acc(nxt),
                              "from_kind": cur.kind, "to_kind": nxt.kind})
        if nxt is None:  # no stable harmonic solution (quasi-periodic response)
            steps.append({"f_hz": float(f), "acc": None, "kind": None, "label": "quasi_periodic"})
            continue
        cur, cur_acc = nxt, acc(nxt)
        steps.append({"f_hz": float(f), "acc": cur_acc, "kind": cur.kind, "label": "stable"})
    return {"steps": steps, "jumps": jumps}


# ----------------------------------------------------------------------------------------
# The inner detached curve
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Scale:
    """What turns the dimensionless response into the bench's units (1, 1, None: none)."""

    omega_s: float = 1.0  # rad/s
    x_scale: float = 1.0  # F/k_s, m
    f_s_hz: float | None = None  # Hz; None for dimensionless input

    @classmethod
    def of(cls, rp: RigParams | None) -> "Scale":
        return cls() if rp is None else cls(rp.omega_s, rp.x_scale, rp.f_s_hz)

    def hz(self, Omega):
        return None if (self.f_s_hz is None or Omega is None) else float(Omega * self.f_s_hz)


@dataclass(frozen=True)
class Jump:
    """Where a stepped sine leaves a stable branch, and where it lands.

    ``direction`` is the direction of the frequency steps that meet it ("up": increasing
    frequency). ``kind``: "fold" (the branch ends), "neimark_sacker" (it loses stability to
    a quasi-periodic motion) or "instability" (another loss of stability). Accelerations are
    the suspended mass's (m/s² for a rig; Ω²|Y| for dimensionless input); ``acc_after`` is
    the stable solution it lands on (None where there is none).
    """

    direction: str
    Omega: float
    kind: str
    acc_before: float
    acc_after: float | None
    f_hz: float | None = None

    @property
    def kind_words(self) -> str:
        return JUMP_KINDS[self.kind]

    def to_json(self) -> dict:
        return {"direction": self.direction, "f_hz": self.f_hz, "Omega": self.Omega,
                "kind": self.kind, "acc_before": self.acc_before, "acc_after": self.acc_after}


@dataclass(frozen=True)
class InnerCurve:
    """The inner detached curve of one parameter set, as the bench test meets it.

    Frequencies are dimensionless (Ω) with Hz properties when a rig scale is known. The fold
    band is exact (:func:`design.physics.isola.isola_band`); the stable lower branch and the
    jumps carry the labels of ``method``; accelerations at the start and the jumps are
    evaluated on the amplitude relation at those frequencies (not interpolated).
    """

    params: Params
    scale: Scale
    band: tuple[float, float]  # Ω, fold to fold
    method: str  # "floquet", "slow_flow" or "mhb": where the stability labels come from
    stable: tuple[float, float] | None  # Ω range of the stable lower branch
    start: float | None = None  # Ω of the bench test's start (middle of the stable branch)
    acc_start: float | None = None  # on the lower branch at the start
    acc_main_start: float | None = None  # on the main curve at the start (None: not stable)
    jumps: dict[str, Jump] = field(default_factory=dict)  # "up", "down"
    main_jump: Jump | None = None  # a sweep up the main curve from below: where it drops
    frc: FRC | None = field(default=None, repr=False, compare=False)
    harmonics: int | None = None  # method "mhb": H of the converged balance
    law: str | None = None  # method "mhb": "cubic" (4a) or "exact" (3)

    @property
    def gap(self) -> float | None:
        """Main-curve over lower-branch acceleration at the start frequency."""
        if self.acc_main_start is None or not self.acc_start:
            return None
        return self.acc_main_start / self.acc_start

    @property
    def band_hz(self):
        return None if self.scale.f_s_hz is None else tuple(self.scale.hz(x) for x in self.band)

    @property
    def stable_hz(self):
        if self.stable is None or self.scale.f_s_hz is None:
            return None
        return tuple(self.scale.hz(x) for x in self.stable)

    @property
    def start_hz(self):
        return self.scale.hz(self.start)

    @property
    def stable_width_hz(self) -> float:
        s = self.stable_hz
        return 0.0 if s is None else s[1] - s[0]

    def to_json(self) -> dict:
        return {"band_hz": _list(self.band_hz), "band_Omega": list(self.band),
                "stable_hz": _list(self.stable_hz),
                "stable_Omega": _list(self.stable), "stability_method": self.method,
                "start_hz": self.start_hz, "start_Omega": self.start,
                "acc_start": self.acc_start, "acc_main_start": self.acc_main_start,
                "gap": self.gap, "jumps": {k: j.to_json() for k, j in self.jumps.items()},
                "main_jump": None if self.main_jump is None else self.main_jump.to_json()} | (
                    {"harmonics": self.harmonics, "law": self.law} if self.method == "mhb" else {})


def _list(x):
    return None if x is None else list(x)


def inner_curve(p: Params | RigParams | Rig, *, method: str = "floquet", scale: Scale | None = None,
                points: int = 2500, step_hz: float = STEP_HZ, harmonics=None,
                law: str | None = None, max_harmonics: int = 41) -> InnerCurve | None:
    """The inner detached curve at the parameters' γ (None if there is none).

    Parameters
    ----------
    p : Params, RigParams or Rig
        Dimensionless parameters, or a rig's (then frequencies in Hz and accelerations in
        m/s² are available, and the start frequency is rounded to the stepped sine's step).
    method : "floquet" (default), "slow_flow" or "mhb"
        Where the stability labels come from (module docstring); "mhb" reads the whole curve
        from the converged multi-harmonic balance (:func:`design.physics.mhb.mhb_frc`).
    harmonics : "auto" (default) or an odd int; method "mhb" only
        H of the balance (auto: raised until the coefficients change by < 1e-5).
    law : "cubic" or "exact"; method "mhb" only
        The attachment's force law: default "exact" (Eq. 3, the lines' geometry) for a rig,
        "cubic" (4a) for dimensionless input, which has no lines (the exact law is then an
        :class:`InputError`).
    max_harmonics : int
        Method "mhb", ``harmonics="auto"``: :class:`~design.physics.mhb.BalanceNotConverged`
        if the balance has not converged by this H.
    scale : Scale, optional
        The bench's units for dimensionless ``p`` (a RigParams brings its own).
    points : int
        Frequencies of the FRC grid that carries the labels, over a window from
        min(0.8 Ω_lo, 0.5) to max(1.6, 1.2 Ω_hi) (the main curve's own loss of stability,
        for the control test, lies near the shaker's resonance).
    step_hz : float
        The stepped sine's step; the start is rounded to it (rig input only).
    """
    if method not in METHODS:
        raise InputError("method", method, f"must be one of {', '.join(METHODS)}")
    if method != "mhb" and (harmonics is not None or law is not None):
        raise InputError("harmonics/law", (harmonics, law), 'apply to method="mhb" only')
    if isinstance(p, Rig):
        p = rig_params(p)
    rp = p if isinstance(p, RigParams) else None
    par = rp.dimensionless if rp is not None else p
    if method == "mhb":
        return _mhb_inner_curve(rp, par, scale, points, step_hz, harmonics, law, max_harmonics)
    band = isola_band(par)
    if band is None:
        return None
    scale = Scale.of(rp) if scale is None else scale
    grid = np.linspace(min(0.8 * band[0], 0.5), max(1.6, 1.2 * band[1]), points)
    fr = frc(grid, par, floquet=method == "floquet")
    return _read_inner_curve(fr, band, method, scale, step_hz)


def _read_inner_curve(fr: FRC, band, method: str, scale: Scale, step_hz: float) -> InnerCurve:
    par = fr.params
    floq = method == "floquet"
    main_jump = _main_jump(fr, floq, scale)
    lower = _lower_arc(fr, band)
    if lower is None:
        return InnerCurve(par, scale, band, method, None, main_jump=main_jump, frc=fr)
    b, arc = lower
    Oa, lab = b.Omega[arc], b.labels(floq)[arc]
    run = _longest_stable_run(Oa, lab == "stable")
    if run is None:
        return InnerCurve(par, scale, band, method, None, main_jump=main_jump, frc=fr)
    bi = fr.branches.index(b)
    ends = {}
    for side, j, nxt in (("down", run[0], run[0] - 1), ("up", run[1], run[1] + 1)):
        fold_end = band[0] if side == "down" else band[1]
        if nxt < 0 or nxt >= arc.size:  # the stable run reaches the fold
            ends[side] = _fold_end(fr, bi, fold_end, floq)
        else:
            ends[side] = _run_end(fr, bi, Oa[j], Oa[nxt], fold_end, floq)
    stable = (ends["down"][0], ends["up"][0])
    mid = 0.5 * (stable[0] + stable[1])
    start = mid
    if scale.f_s_hz is not None:
        f0 = round(round(mid * scale.f_s_hz / step_hz) * step_hz, 6)
        if stable[0] < f0 / scale.f_s_hz < stable[1]:
            start = f0 / scale.f_s_hz
    acc = _Accelerations(fr, scale, floq)
    jumps = {}
    for side, (Om, kind) in ends.items():
        # evaluate just inside the stable run, and inside the band (a Floquet fold lies a
        # little inside the harmonic-balance one)
        inside = (min(max(Om, band[0]), band[1]) * (1 + (1e-9 if side == "down" else -1e-9)))
        lo_acc, main_acc = acc.lower_and_main(inside)
        jumps[side] = Jump(side, float(Om), kind, lo_acc, main_acc, scale.hz(Om))
    a0, m0 = acc.lower_and_main(start)
    return InnerCurve(par, scale, band, method, stable, start, a0, m0, jumps, main_jump, fr)


class _Accelerations:
    """Accelerations of the lower branch and of the stable main curve at a frequency in the
    band: there the amplitude relation has three roots, the inner curve the lower two."""

    def __init__(self, fr: FRC, scale: Scale, floquet: bool):
        self.fr, self.scale, self.floquet = fr, scale, floquet

    def lower_and_main(self, Omega: float) -> tuple[float, float | None]:
        p = self.fr.params
        roots = positive_roots([Omega], p)[0]
        roots = roots[np.isfinite(roots)]
        a = acceleration(Omega, roots, p, self.scale.omega_s, self.scale.x_scale)
        lower = float(a[0])
        main = [s for s in solutions_at(self.fr, Omega, self.floquet)
                if s.kind == "main" and s.label == "stable"]
        main_acc = float(a[-1]) if (roots.size == 3 and main) else None
        return lower, main_acc


def _lower_arc(fr: FRC, band) -> tuple[Branch, np.ndarray] | None:
    """The inner curve's branch and the indices of its lower arc, ordered by Ω."""
    pad = 1e-3 * (band[1] - band[0])
    cands = [b for b in fr.branches if b.kind == "detached" and b.closed
             and b.Omega.min() >= band[0] - pad and b.Omega.max() <= band[1] + pad]
    if not cands:
        return None
    b = min(cands, key=lambda b: float(np.min(b.r)))
    return b, _arc_of(b)


def lower_arc(b: Branch) -> np.ndarray:
    """Indices of the lower arc (in |W|) of a closed branch, from its lowest to its highest Ω:
    the arc the stable lower branch of an inner detached curve lies on."""
    return _arc_of(b)


def _arc_of(b: Branch) -> np.ndarray:
    """Indices of the lower arc of a closed branch, from its lowest to its highest Ω."""
    Om, r = b.Omega, b.r
    i0, i1 = int(np.argmin(Om)), int(np.argmax(Om))
    n = Om.size
    if np.allclose([Om[0], r[0]], [Om[-1], r[-1]]):
        n -= 1  # the closing point repeats the first
    idx_a = [(i0 + j) % n for j in range(((i1 - i0) % n) + 1)]
    idx_b = [(i1 + j) % n for j in range(((i0 - i1) % n) + 1)][::-1]
    return min((np.array(idx_a), np.array(idx_b)),
               key=lambda a: float(np.mean(np.log(np.maximum(r[a], 1e-300)))))


def _longest_stable_run(Om: np.ndarray, stable: np.ndarray) -> tuple[int, int] | None:
    best, run = None, None
    for j in range(stable.size):
        if stable[j]:
            run = (run[0], j) if run else (j, j)
            if best is None or Om[run[1]] - Om[run[0]] > Om[best[1]] - Om[best[0]]:
                best = run
        else:
            run = None
    if best is None or Om[best[1]] <= Om[best[0]]:
        return None
    return best


def _usable(sp, kind: str, methods, bi: int) -> bool:
    return (sp.kind == kind and sp.method in methods and sp.branch == bi and sp.converged
            and bool(np.isfinite(sp.Omega)))


def _fold_end(fr: FRC, bi: int, fold: float, floquet: bool):
    """(Ω, "fold") where a stable run reaches the end of its arc: the harmonic-balance fold,
    or with Floquet labels the fold of the periodic-orbit family next to it."""
    if floquet and fr.floquet:
        near = [sp.Omega for sp in fr.special_points if _usable(sp, "fold", ("floquet",), bi)
                and abs(sp.Omega - fold) < 0.01 * fold]
        if near:
            return float(min(near, key=lambda o: abs(o - fold))), "fold"
    return float(fold), "fold"


def _run_end(fr: FRC, bi: int, Om_a: float, Om_b: float, fold: float, floquet: bool):
    """(Ω, kind) where the labels of branch ``bi`` turn from stable (at grid point ``Om_a``)
    to not (at ``Om_b``): the special point of the labels' method nearest ``Om_a`` on the
    way to the arc's fold: a Neimark–Sacker point, or (Floquet labels) the periodic-orbit
    family's fold, which can come before the harmonic-balance one."""
    want = "floquet" if floquet and fr.floquet else "slow_flow"
    lo, hi = sorted((Om_a, fold))
    tol = 1e-9 * hi
    cands = []
    for sp in fr.special_points:
        if not lo - tol <= sp.Omega <= hi + tol:
            continue
        if _usable(sp, "neimark_sacker", (want,), bi):
            cands.append((abs(sp.Omega - Om_a), float(sp.Omega), "neimark_sacker"))
        elif _usable(sp, "fold", (want,), bi) and abs(sp.Omega - fold) < 0.01 * fold:
            cands.append((abs(sp.Omega - Om_a), float(sp.Omega), "fold"))
    if cands:
        _, O, kind = min(cands)
        return O, kind
    return 0.5 * (Om_a + Om_b), "instability"


def _main_jump(fr: FRC, floquet: bool, scale: Scale) -> Jump | None:
    """Paper test (a): from the bottom of the window, stepping up, the state climbs the main
    curve; where its stable run ends the response jumps down (None: stable to the top)."""
    mains = [(bi, b) for bi, b in enumerate(fr.branches) if b.kind == "main"]
    if not mains:
        return None
    bi, b = min(mains, key=lambda t: float(t[1].Omega[0]))
    Om, lab = b.Omega, b.labels(floquet)
    j = 0
    while j + 1 < Om.size and Om[j + 1] > Om[j] and lab[j + 1] == "stable":
        j += 1
    if j + 1 >= Om.size:
        return None
    if Om[j + 1] <= Om[j]:
        O, kind = float(Om[j]), "fold"
        for sp in fr.special_points:  # the refined fold
            if sp.kind == "fold" and sp.branch == bi and abs(sp.Omega - Om[j]) < 1e-6 * Om[j]:
                O = float(sp.Omega)
    else:
        O, kind = _run_end(fr, bi, Om[j], Om[j + 1], float(Om[-1]), floquet)
    p = fr.params
    r = float(np.interp(O, Om[j:j + 2], b.r[j:j + 2]))
    before = float(acceleration(O, r, p, scale.omega_s, scale.x_scale))
    below = [s for s in solutions_at(fr, O, floquet) if s.label == "stable" and s.r < r]
    after = (float(acceleration(O, max(s.r for s in below), p, scale.omega_s, scale.x_scale))
             if below else None)
    return Jump("up", O, kind, before, after, scale.hz(O))


# ----------------------------------------------------------------------------------------
# The inner detached curve by the converged multi-harmonic balance
# ----------------------------------------------------------------------------------------

# the continuation's largest step for the inner-curve object (mhb_frc's default, 0.01, is
# for a drawn curve): the object's numbers are refined special points, not samples; on the
# Table 1 and Table 3 rigs and the default proposals they equal those of 0.01 to 1e-13
# relative, at half the cost (0.03 was slower again: more rejected steps)
MHB_INNER_DS = 0.02


def _mhb_inner_curve(rp, par: Params, scale, points: int, step_hz: float, harmonics,
                     law, max_harmonics: int = 41) -> InnerCurve | None:
    """:func:`inner_curve` with ``method="mhb"``: the FRC of :func:`mhb.mhb_frc` read as the
    bench meets it.

    The window is the single-harmonic one (min(0.8 Ω_lo, 0.5) to max(1.6, 1.2 Ω_hi)). Where
    the single-harmonic model has no inner curve but the converged balance has (γ between
    the two models' interval ends), the continuation is seeded at the converged interval's
    singular points (:func:`mhb_singular.isola_seeds`) instead.
    """
    from . import mhb
    from .mhb_singular import isola_seeds

    H = "auto" if harmonics is None else mhb.check_harmonics(harmonics)
    sys = (mhb.system_from_rig_params(rp, law or "exact") if rp is not None
           else mhb.system_from_params(par, law or "cubic"))
    band1 = isola_band(sys.params)
    extra = None
    if band1 is not None:
        lo, hi = min(0.8 * band1[0], 0.5), max(1.6, 1.2 * band1[1])
    else:
        ends = _converged_ends(sys, H, max_harmonics)
        if not ends:
            return None
        om = [e.Omega for e in ends]
        lo, hi = min(0.8 * min(om), 0.5), max(1.6, 1.2 * max(om))
        extra = [sd for e in ends for sd in isola_seeds(e, sys, sys.law.param)]
    fr = mhb.mhb_frc(sys, np.linspace(lo, hi, points), harmonics=H, extra_seeds=extra,
                     max_harmonics=max_harmonics, ds_max=MHB_INNER_DS)
    sc = Scale.of(rp) if scale is None else scale
    bi = _mhb_inner_branch(fr)
    if bi is None:
        return None
    return _read_mhb(fr, bi, sc, step_hz)


def _converged_ends(sys, H, max_harmonics: int = 41) -> list:
    """The singular points bounding the converged inner interval that holds the system's γ."""
    from .mhb_singular import mhb_system_intervals

    iv = mhb_system_intervals(sys, H, max_harmonics=max_harmonics, outer=False)
    g = sys.params.gamma
    for (lo, hi), ends in zip(iv.inner, iv.inner_ends):
        if lo <= g <= hi:
            return [e for e in ends if e is not None]
    return []


def _chords(Om: np.ndarray, x: float) -> np.ndarray:
    return np.flatnonzero((np.minimum(Om[:-1], Om[1:]) <= x) & (x <= np.maximum(Om[:-1], Om[1:]))
                          & (Om[:-1] != Om[1:]))


def _mhb_inner_branch(fr) -> int | None:
    """Index of the lowest closed curve lying below every main curve in |W1| (inner)."""
    mains = [b for b in fr.branches if b.kind == "main"]
    best = None
    for bi, b in enumerate(fr.branches):
        if not (b.closed and b.kind == "detached"):
            continue
        om = 0.5 * (b.Omega.min() + b.Omega.max())
        mine = [b.r[k] + (om - b.Omega[k]) / (b.Omega[k + 1] - b.Omega[k]) * (b.r[k + 1] - b.r[k])
                for k in _chords(b.Omega, om)]
        main = [m.r[k] + (om - m.Omega[k]) / (m.Omega[k + 1] - m.Omega[k]) * (m.r[k + 1] - m.r[k])
                for m in mains for k in _chords(m.Omega, om)]
        if mine and main and max(mine) < min(main):
            if best is None or float(b.r.min()) < float(fr.branches[best].r.min()):
                best = bi
    return best


class _MHBPoints:
    """Orbits of an MHB FRC in the bench's units: the first-harmonic acceleration amplitude
    of the suspended mass, (Ω ω_s)² |Y1| X, at branch points or polished at a frequency."""

    def __init__(self, fr, scale: Scale):
        self.fr, self.scale = fr, scale
        self.special = {}  # (branch, index) -> kind of a special point inserted there
        for sp in fr.special_points:
            if sp.method != "mhb" or not sp.converged or not np.isfinite(sp.Omega):
                continue
            b = fr.branches[sp.branch]
            for k in np.flatnonzero(b.Omega == sp.Omega):
                if abs(b.r[k] - sp.r) <= 1e-9 * max(sp.r, 1e-300):
                    self.special[(sp.branch, int(k))] = sp.kind

    def acc_of(self, Om: float, y1: float) -> float:
        sc = self.scale
        return float((Om * sc.omega_s) ** 2 * y1 * sc.x_scale)

    def acc(self, bi: int, k: int) -> float:
        b = self.fr.branches[bi]
        return self.acc_of(float(b.Omega[k]), float(b.harmonic_amplitudes["y"][k, 0]))

    def at(self, bi: int, Om: float, r_hint: float | None = None) -> tuple[float, float] | None:
        """(acc, r) on branch ``bi`` at Ω: the chord nearest ``r_hint`` (in log), interpolated
        and polished by Newton at fixed Ω (kept if it stays on the same orbit)."""
        from . import mhb

        b = self.fr.branches[bi]
        ks = _chords(b.Omega, Om)
        if ks.size == 0:
            return None
        t = (Om - b.Omega[ks]) / (b.Omega[ks + 1] - b.Omega[ks])
        rs = b.r[ks] + t * (b.r[ks + 1] - b.r[ks])
        j = 0 if r_hint is None else int(np.argmin(np.abs(np.log(np.maximum(rs, 1e-300) / r_hint))))
        k, tk = int(ks[j]), float(t[j])
        x = b.x[k] + tk * (b.x[k + 1] - b.x[k])
        orb = mhb.balance(self.fr.system, Om, list(b.harmonics), x0=x)
        bs = orb.basis
        if orb.converged:
            w1 = abs(bs.complex_coefficients(orb.x, 1)[0])
            if abs(w1 * w1 / rs[j] - 1) < 0.02:
                x = orb.x
        y1 = abs(bs.complex_coefficients(x, 0)[0] - bs.complex_coefficients(x, 1)[0])
        r = float(abs(bs.complex_coefficients(x, 1)[0]) ** 2)
        return self.acc_of(Om, float(y1)), r

    def stable_main(self, Om: float, below: float | None = None) -> float | None:
        """Acceleration of the highest stable main-curve solution at Ω (with ``below``: the
        highest stable solution of any branch with |W1|² below it); None if none."""
        sols = [s for s in solutions_at(self.fr, Om, True) if s.label == "stable"
                and (s.kind == "main" if below is None else s.r < below)]
        if not sols:
            return None
        s = max(sols, key=lambda s: s.r)
        got = self.at(s.branch, Om, s.r)
        return None if got is None else got[0]


def _mhb_end(pts: _MHBPoints, bi: int, ka: int, kb: int):
    """(branch index or None, Ω, kind) where a stable run ends between adjacent points ka
    (stable) and kb: a special point inserted at either (mhb_frc places them on the arc)."""
    b = pts.fr.branches[bi]
    for k in (ka, kb):
        kind = pts.special.get((bi, int(k)))
        if kind is not None:
            return int(k), float(b.Omega[k]), kind
    return None, float(0.5 * (b.Omega[ka] + b.Omega[kb])), "instability"


def _read_mhb(fr, bi: int, scale: Scale, step_hz: float) -> InnerCurve:
    """The :class:`InnerCurve` of the closed branch ``bi`` of an MHB FRC."""
    par = fr.params
    b = fr.branches[bi]
    band = (float(b.Omega.min()), float(b.Omega.max()))
    pts = _MHBPoints(fr, scale)
    common = dict(main_jump=_mhb_main_jump(fr, pts), frc=fr, harmonics=fr.harmonics, law=fr.law)
    arc = _arc_of(b)
    Oa, lab = b.Omega[arc], b.stability[arc]
    run = _longest_stable_run(Oa, lab == "stable")
    if run is None:
        return InnerCurve(par, scale, band, "mhb", None, **common)
    jumps, ends = {}, {}
    for side, j, nxt in (("down", run[0], run[0] - 1), ("up", run[1], run[1] + 1)):
        if nxt < 0 or nxt >= arc.size:  # the run reaches the arc's end: the fold
            k, Om, kind = int(arc[j]), float(Oa[j]), "fold"
        else:
            k, Om, kind = _mhb_end(pts, bi, int(arc[j]), int(arc[nxt]))
        ends[side] = Om
        before = pts.acc(bi, k) if k is not None else pts.at(bi, Om, float(b.r[arc[j]]))[0]
        jumps[side] = Jump(side, Om, kind, before, pts.stable_main(Om), scale.hz(Om))
    stable = (ends["down"], ends["up"])
    start = 0.5 * (stable[0] + stable[1])
    if scale.f_s_hz is not None:
        f0 = round(round(start * scale.f_s_hz / step_hz) * step_hz, 6)
        if stable[0] < f0 / scale.f_s_hz < stable[1]:
            start = f0 / scale.f_s_hz
    k = _chords(Oa, start)
    r_hint = float(np.min(b.r[arc[k]])) if k.size else None
    lower = pts.at(bi, start, r_hint)
    a0 = None if lower is None else lower[0]
    return InnerCurve(par, scale, band, "mhb", stable, start, a0, pts.stable_main(start), jumps,
                      **common)


def _mhb_main_jump(fr, pts: _MHBPoints) -> Jump | None:
    """Paper test (a) on the MHB branches: up the main curve from the window's bottom until
    its stable run ends (fold, Neimark–Sacker or symmetry-breaking point); None if it does
    not end in the window."""
    mains = [(bi, b) for bi, b in enumerate(fr.branches) if b.kind == "main"]
    if not mains:
        return None
    bi, b = min(mains, key=lambda t: float(t[1].Omega.min()))
    order = np.arange(b.Omega.size)
    if b.Omega[-1] < b.Omega[0]:
        order = order[::-1]
    Om, lab = b.Omega[order], b.stability[order]
    j = 0
    while j + 1 < Om.size and Om[j + 1] > Om[j] and lab[j + 1] == "stable":
        j += 1
    if j + 1 >= Om.size:
        return None
    ka, kb = int(order[j]), int(order[j + 1])
    if Om[j + 1] <= Om[j]:
        k, O, kind = ka, float(Om[j]), "fold"
    else:
        k, O, kind = _mhb_end(pts, bi, ka, kb)
    if k is not None:
        before, r = pts.acc(bi, k), float(b.r[k])
    else:
        before, r = pts.at(bi, O, float(b.r[ka]))
    return Jump("up", O, kind, before, pts.stable_main(O, below=r), pts.scale.hz(O))


def mhb_amplitude_gap(ic: InnerCurve, samples: int = 201) -> float | None:
    """:func:`design.physics.isola.amplitude_gap` for an :class:`InnerCurve` of method "mhb":
    the smallest ratio, across the band's interior, of the main curve's first-harmonic |Y1|
    (its lowest solution where it has several) over the larger |Y1| of the detached curve at
    the same Ω, from the branches' polylines (linear in Ω along each chord). None without a
    band or without main-curve solutions in it."""
    fr = ic.frc
    if fr is None or ic.method != "mhb":
        raise InputError("inner curve", ic.method, 'mhb_amplitude_gap needs method="mhb"')
    lo, hi = ic.band
    det = [b for b in fr.branches if b.closed and b.Omega.min() >= lo - 1e-12 and b.Omega.max() <= hi + 1e-12]
    mains = [b for b in fr.branches if b.kind == "main"]
    if not det:
        return None
    x = lo + (hi - lo) * 0.5 * (1 - np.cos(np.linspace(0, np.pi, samples + 2)[1:-1]))

    def y1_at(b, om):
        y = b.harmonic_amplitudes["y"][:, 0]
        ks = _chords(b.Omega, om)
        t = (om - b.Omega[ks]) / (b.Omega[ks + 1] - b.Omega[ks])
        return y[ks] + t * (y[ks + 1] - y[ks])

    best = None
    for om in x:
        iso = np.concatenate([y1_at(b, om) for b in det])
        main = np.concatenate([y1_at(b, om) for b in mains]) if mains else np.array([])
        if iso.size and main.size:
            g = float(main.min() / iso.max())
            best = g if best is None else min(best, g)
    return best


__all__ = ["frc", "rig_frc", "rig_window", "Solution", "solutions_at", "solutions_hz",
           "hb_stepped_sine",
           "Scale", "Jump", "InnerCurve", "inner_curve", "mhb_amplitude_gap", "lower_arc", "STEP_HZ",
           "JUMP_KINDS", "METHODS"]
