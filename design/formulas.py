"""The paper's closed-form construction formulas, in one place (floor 0: rigs and physics use them).

* Eq. (5), the wrapped wire: l = (D - d_m)/2, l_w = (2 + π/4) D, ε = Δ/l_w, l0 = l/(1 + ε),
  k = E π d_w²/(4 l0) (:func:`wrapped_lines`);
* Eqs. (4b, 4c), the lines' linear and cubic stiffness (:func:`k1_k3`);
* Section 2, the dimensionless numbers (:func:`dimensionless_arrays`), and the ranges of them
  that the analysis handles (:data:`DIMENSIONLESS_RANGES`, :func:`check_ranges`): a rig file is
  checked against them when it is read (:mod:`design.rig`), dimensionless input likewise.

Plain arithmetic and numpy ufuncs only, so every formula takes floats, arrays (the optimiser's
design space) and complex numbers (complex-step derivatives) alike.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InputError, finite_number


def default_wire_length(container_diameter: float) -> float:
    """l_w = (2 + π/4) D: the wire wrapped around the container (paper, Section 4)."""
    return (2.0 + math.pi / 4.0) * container_diameter


def wrapped_lines(D, d_m, d_w, E, stretch, wire_length=None):
    """Eq. (5): (l, l_w, l0, k) of the wrapped wire, elementwise.

    l = (D - d_m)/2, l_w = (2 + π/4) D unless given, ε = Δ/l_w, l0 = l/(1 + ε),
    k = E π d_w²/(4 l0). Plain arithmetic only, so it takes floats, numpy arrays (the
    optimiser's design space) and complex numbers (complex-step derivatives) alike.
    """
    lw = default_wire_length(D) if wire_length is None else wire_length
    length = 0.5 * (D - d_m)
    free_length = length / (1.0 + stretch / lw)
    return length, lw, free_length, E * math.pi * d_w**2 / (4.0 * free_length)


def k1_k3(k: float, l: float, l0: float, pairs: int) -> tuple[float, float]:
    """Linear and cubic stiffness of 2n pre-tensioned lines, Eqs. (4b, 4c).

    (4b, 4c) are the Maclaurin expansion of f = 2 n k z (1 - l0/sqrt(z² + l²)); the
    paper's Eq. (3) drops the factor 2 (docs/paper-notes.md §2).
    """
    return 2 * pairs * k * (1 - l0 / l), pairs * k * l0 / l**3


def dimensionless_arrays(m_s, k_s, c_s, F, m, k1, k3, c1) -> dict:
    """Section 2's definitions, elementwise (floats, arrays, or complex for complex steps).

    Returns mu, Omega0, gamma, zeta_s, zeta, omega_s (rad/s) and f_s_hz.
    """
    w_s = np.sqrt(k_s / m_s)
    mu = m / m_s
    return {"mu": mu, "Omega0": np.sqrt(k1 / (mu * k_s)), "gamma": k3 * F**2 / (mu * k_s**3),
            "zeta_s": c_s / (2 * m_s * w_s), "zeta": c1 / (2 * m * w_s), "omega_s": w_s,
            "f_s_hz": w_s / (2 * math.pi)}


# The ranges of the dimensionless numbers that the analysis handles: the first-harmonic
# balance and the exact γ-intervals (design.physics.isola) were probed over, and beyond,
# these (μ 1e-15 … 1e3, Ω0 1e-9 … 1e4, γ 1e-100 … 1e30, ζ_s and ζ 0 … 100). Every rig and
# every dimensionless input is checked against them once, when it is read.
DIMENSIONLESS_RANGES = {"mu": (1e-9, 1e3), "Omega0": (1e-6, 1e4), "gamma": (0.0, 1e30),
                        "zeta_s": (0.0, 100.0), "zeta": (0.0, 100.0)}
# γ is 0 (a linear attachment) or at least GAMMA_MIN. The amplitude relation's cubic in W²
# has γ² as its leading coefficient and the hardening's two roots ~1/γ away from the linear
# one (design.physics.hb.cubic_positive_roots keeps the linear one to full precision down to
# γ = 1e-30, checked against the linear closed form); from about γ = 1e-60 the squares
# overflow (measured). At 1e-30 the hardening changes the response by ~1e-30 relative: the
# attachment is linear, and γ = 0 says so.
GAMMA_MIN = 1e-30


def check_ranges(p, *, names: dict[str, str] | None = None,
                 origin: dict[str, str] | None = None, source: str | None = None):
    """Raise :class:`InputError` if a dimensionless number lies outside
    :data:`DIMENSIONLESS_RANGES`. ``p``: a mapping or an object with the five numbers (a
    :class:`design.physics.params.Params`); ``names``: the field to name per number (e.g.
    its flag), ``origin``: where it comes from (the inputs to change), ``source``: the file.
    Returns ``p``.
    """
    for name, (lo, hi) in DIMENSIONLESS_RANGES.items():
        v = float(p[name] if isinstance(p, dict) else getattr(p, name))
        tiny = name == "gamma" and 0 < v < GAMMA_MIN
        if not lo <= v <= hi or tiny:
            why = f" ({origin[name]})" if origin and name in origin else ""
            span = (f"be 0 (a linear attachment) or lie between {GAMMA_MIN:g} and {hi:g}"
                    if name == "gamma" else f"lie between {lo:g} and {hi:g}")
            raise InputError((names or {}).get(name, name), v,
                             f"must {span}{why}, the range the analysis handles", source)
    return p


# The drive frequencies the analysis handles, as Ω = ω/ω_s: from DRIVE_SPAN[0]·min(1, Ω0) to
# DRIVE_SPAN[1]·max(1, Ω0), two decades below and one above the two linear resonances (the
# shaker's at Ω = 1, the attachment's near Ω0; the hardening bends the main curve up by tens
# of percent: Table 3's upper fold is at Ω = 1.4). Far beyond, the closed-form roots of the
# amplitude relation lose the response to rounding (Table 3 rig: from Ω ≈ 100 on, where a jump
# measured at 5000 Hz found a "loss of stability" of a response that had no root left; a rig
# of Ω0 = 0.01 from Ω ≈ 20; below Ω ≈ 1e-3 min(1, Ω0): measured), and a simulated drive's
# cost grows with the frequency (steps per period). No rig's test band comes near either end.
DRIVE_SPAN = (0.01, 10.0)
# the range in words, for help texts and messages
DRIVE_RANGE_TEXT = f"{DRIVE_SPAN[0]:g} min(1, Omega0) to {DRIVE_SPAN[1]:g} max(1, Omega0)"


def _round_out(x: float, up: bool) -> float:
    """``x`` rounded to 4 significant digits, away from the range it bounds."""
    e = math.floor(math.log10(x)) - 3
    m = x / 10.0**e
    m = math.ceil(m - 1e-9) if up else math.floor(m + 1e-9)
    return m * 10.0**e


def drive_range(Omega0: float, f_s_hz: float | None = None) -> tuple[float, float]:
    """(lo, hi): the drive frequencies the analysis handles (:data:`DRIVE_SPAN`) as Ω, or in
    Hz when ``f_s_hz`` (the shaker's natural frequency) is given; rounded outward to 4
    significant digits, so that the limits printed are the limits checked."""
    lo, hi = DRIVE_SPAN[0] * min(1.0, Omega0), DRIVE_SPAN[1] * max(1.0, Omega0)
    if f_s_hz is not None:
        lo, hi = lo * f_s_hz, hi * f_s_hz
    return _round_out(lo, up=False), _round_out(hi, up=True)


def check_drive(field: str, value, Omega0: float, f_s_hz: float | None = None,
                source: str | None = None) -> float:
    """``value`` (Hz with ``f_s_hz``, else Ω) as a float, or :class:`InputError` if it is not
    a finite number within :func:`drive_range`."""
    unit = "Hz" if f_s_hz is not None else "Omega = ω/ω_s"
    v = finite_number(field, value, source=source, unit=unit, positive=True)
    lo, hi = drive_range(Omega0, f_s_hz)
    if not lo <= v <= hi:
        times = f" times f_s = {f_s_hz:.4g} Hz" if f_s_hz is not None else ""
        raise InputError(field, value, f"must lie between {lo:g} and {hi:g} ({unit}): the drive "
                         f"frequencies the analysis handles, {DRIVE_RANGE_TEXT}{times} "
                         f"(Omega0 = {Omega0:.4g})", source)
    return v


RIG_ORIGIN = {"mu": "mu = m/m_s: attachment.mass, shaker.mass",
              "Omega0": "Omega0 = sqrt(k1/(mu k_s)): the lines' k1, shaker.stiffness",
              "gamma": "gamma = k3 F²/(mu k_s³): the lines' k3, shaker.force, shaker.stiffness",
              "zeta_s": "zeta_s = c_s/(2 m_s omega_s): shaker.damping",
              "zeta": "zeta = c1/(2 m omega_s): attachment.damping, attachment.mass"}
