"""Buildability limits of a proposal: line tension, travel, stroke and the wobble modes.

All functions are vectorised over designs (arrays in, arrays out) so that the optimiser
can screen a whole catalogue at once.

Wobble: the rigid-body modes of the suspended mass, analytically
---------------------------------------------------------------------
The suspended mass (tube + accelerometer + rings) hangs on 2n pre-tensioned straight lines
in n/2 planes of four (0°, 90°, 180°, 270°) perpendicular to the shaker axis x. A line
runs from its anchor A on the container wall (radius D/2) to its attachment point P on the
tube (radius d_m/2); its assembled length is l, free length l0, axial stiffness
k = EA/l0 and pre-tension T0 = k (l - l0) = E A ε.

For small rigid-body motion q = (δ, θ) of the body about its centre of mass G, P moves by
u = δ + θ × r (r = P - G). The potential V = Σ ½ k (|A - P| - l0)² has the Hessian

    K = Σ_lines  Gᵀ [k e eᵀ + (T0/l)(I - e eᵀ)] G  +  [[0, 0], [0, H_i]],
    G = [I, -[r]×],   H_i = T0 [(e·r) I - ½ (e rᵀ + r eᵀ)],

where e is the unit vector from P to A. The first term is the line's point stiffness:
stiff (k) along the line, a taut string (T0/l) across it. H_i is the geometric stiffness
of a tension acting at the lever r: it is what holds the body against roll and tilt about
the lines' own plane. Gravity adds no stiffness in these coordinates (its potential is
linear in δ when the body is described about G); it only sags the body by mg/k_lateral,
micrometres here. With the mass matrix diag(m, m, m, I_xx, I_yy, I_zz) at G the modes are
the eigenpairs of K q = ω² M q.

Closed forms that follow (one plane of four lines, G at the lines' centre, ρ = d_m/2):

* axial (x): 4 T0/l per plane, summed: k1 = 2n T0 / l exactly (Eq. 4b);
* lateral (y): 2k + 2T0/l per plane: ~ 1/(2ε) times stiffer than axial;
* roll about x: T0 ρ (l + ρ)/l per line;
* tilt about y or z: 2 T0 ρ (1 + ρ/l) per plane, plus k (s/2)² for each line of a
  plane at axial offset s/2 whose length the tilt changes. With one plane (n = 2) only
  the T0 terms remain and the tilt is as soft as the axial mode: the wobble of the
  paper's n = 2 rig (Section 3, Fig. 6b); a second plane (n = 4, Fig. 7) adds the k (s/2)²
  term and lifts the tilt modes far above the band.

The mass model is the Drake model's (:mod:`design.multibody.model`): the whole mass m as a
solid cylinder of the tube's length and diameter about its centre of mass, which the
accelerometer on the tube's outer end moves off the planes' centre by c = m_a l_m/(2m).
The planes are spaced by ``plane_spacing`` (default half the tube length, as in
:class:`design.rig.Geometry`), centred on the tube's centre.
"""

from __future__ import annotations

import numpy as np


def _skew(r: np.ndarray) -> np.ndarray:
    """(N, 3) -> (N, 3, 3) cross-product matrices [r]×."""
    z = np.zeros(r.shape[0])
    return np.stack([np.stack([z, -r[:, 2], r[:, 1]], -1),
                     np.stack([r[:, 2], z, -r[:, 0]], -1),
                     np.stack([-r[:, 1], r[:, 0], z], -1)], axis=1)


def plane_positions(pairs: int, spacing) -> np.ndarray:
    """(N, n/2) axial positions of the planes of four lines, centred on 0 (m)."""
    spacing = np.atleast_1d(np.asarray(spacing, dtype=float))
    planes = max(1, pairs // 2)
    if planes == 1:
        return np.zeros((spacing.size, 1))
    frac = np.linspace(-0.5, 0.5, planes)
    return spacing[:, None] * frac[None, :]


def attachment_stiffness(*, k, T0, l, tube_diameter, pairs: int, spacing, com_offset) -> np.ndarray:
    """(N, 6, 6) stiffness of the lines for body motion (δ, θ) about the centre of mass.

    Parameters (arrays of N designs, SI)
    ----------
    k : axial stiffness of one line segment, N/m
    T0 : pre-tension of a line, N
    l : assembled line length, m
    tube_diameter : d_m, m (the lines attach at radius d_m/2)
    pairs : n (n/2 planes of four lines)
    spacing : axial distance between the outer planes, m
    com_offset : axial position of the centre of mass from the planes' centre, m
    """
    k, T0, l, dm, spacing, c = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, dtype=float))
                                                     for v in (k, T0, l, tube_diameter, spacing,
                                                               com_offset)))
    n = k.size
    rho = 0.5 * dm
    xs = plane_positions(pairs, spacing)
    K = np.zeros((n, 6, 6))
    eye = np.eye(3)[None]
    for j in range(xs.shape[1]):
        for phi in (0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi):
            e = np.tile([0.0, np.cos(phi), np.sin(phi)], (n, 1))
            r = np.stack([xs[:, j] - c, rho * e[:, 1], rho * e[:, 2]], -1)
            ee = e[:, :, None] * e[:, None, :]
            Kp = k[:, None, None] * ee + (T0 / l)[:, None, None] * (eye - ee)
            # Gᵀ Kp G with G = [I, -R], R = [r]× = -Rᵀ: blocks Kp, -Kp R, R Kp, -R Kp R
            R = _skew(r)
            KpR = Kp @ R
            K[:, :3, :3] += Kp
            K[:, :3, 3:] -= KpR
            K[:, 3:, :3] += R @ Kp
            K[:, 3:, 3:] -= R @ KpR
            er = np.sum(e * r, axis=1)
            sym = 0.5 * (e[:, :, None] * r[:, None, :] + r[:, :, None] * e[:, None, :])
            K[:, 3:, 3:] += T0[:, None, None] * (er[:, None, None] * eye - sym)
    return K


def body_inertia(*, tube_mass, tube_length, tube_diameter, sensor_mass, extra_mass):
    """Mass m, centre-of-mass offset c and principal inertias (I_roll, I_tilt) about G.

    c (m) is measured from the tube's centre (the planes' centre) towards the sensor, which
    sits on the tube's outer end; rings sit at the centre. The inertias are those of the
    Drake model (:mod:`design.multibody.model`): the whole mass as a solid cylinder of the
    tube's length and diameter about G, so that the analytic modes and Drake's
    ``rig_modes`` describe the same body. Arrays of N designs, SI.
    """
    mt, L, dm, ma, me = (np.atleast_1d(np.asarray(v, dtype=float))
                         for v in (tube_mass, tube_length, tube_diameter, sensor_mass, extra_mass))
    m = mt + ma + me
    c = ma * (0.5 * L) / m
    r = 0.5 * dm
    I_roll = 0.5 * m * r * r
    I_tilt = m * (3.0 * r * r + L * L) / 12.0
    return m, c, I_roll, I_tilt


def rigid_body_modes(K: np.ndarray, m, I_roll, I_tilt):
    """Natural frequencies (N, 6) in Hz, ascending, and labels (N, 6) of K q = ω² M q.

    Labels: "axial" (x), "lateral" (y, z), "roll" (about x), "tilt" (about y, z), by the
    largest share of the mode's kinetic energy.
    """
    m, Ir, It = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (m, I_roll, I_tilt))
    n = K.shape[0]
    Mdiag = np.stack([m, m, m, np.maximum(Ir, 1e-300 + 0 * Ir), It, It], -1)
    s = 1.0 / np.sqrt(Mdiag)
    A = K * s[:, :, None] * s[:, None, :]
    lam, vec = np.linalg.eigh(0.5 * (A + np.swapaxes(A, 1, 2)))
    freq = np.sqrt(np.maximum(lam, 0.0)) / (2 * np.pi)
    share = vec**2  # kinetic-energy share of each coordinate (mass-normalised)
    groups = np.stack([share[:, 0], share[:, 1] + share[:, 2], share[:, 3],
                       share[:, 4] + share[:, 5]], axis=1)  # (N, 4, 6)
    names = np.array(["axial", "lateral", "roll", "tilt"], dtype=object)
    labels = names[np.argmax(groups, axis=1)]
    # A lateral-tilt pair shares energy; call it by its larger part (already done) but make
    # sure exactly one mode is "axial": the one with the largest x share.
    ax = np.argmax(share[:, 0], axis=1)
    labels = np.where(labels == "axial", "lateral", labels)
    labels[np.arange(n), ax] = "axial"
    return freq, labels


def wobble_frequency(freq: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lowest tilt/lateral frequency (Hz) and its label, per design (roll is left out: the
    axial shaking of a body symmetric about the axis does not drive it)."""
    mask = (labels == "tilt") | (labels == "lateral")
    f = np.where(mask, freq, np.inf)
    j = np.argmin(f, axis=1)
    idx = np.arange(freq.shape[0])
    return f[idx, j], labels[idx, j]


SAG_STIFFENING = 0.1  # limit of 3 k3 z_g² / k1: the sag may stiffen the attachment by 10 %


def gravity_sag(k1, k3, m, g):
    """Static axial sag z_g (m) of the suspended mass when gravity acts along the lines'
    normal (a vertical shaker axis): the root of k1 z + k3 z³ = m g (Eq. 4a), and the
    relative stiffening 3 k3 z_g² / k1 of the attachment about it.

    About a sagged equilibrium the restoring force k1(z_g+u) + k3(z_g+u)³ - mg has the
    linear stiffness k1 + 3k3 z_g² and a quadratic term 3k3 z_g u², neither in Eq. (A.2):
    keep 3k3 z_g²/k1 small (:data:`SAG_STIFFENING`) and the model's Ω0 holds to ~5 %.
    """
    k1, k3, w = (np.asarray(v, dtype=float) for v in (k1, k3, np.asarray(m, float) * g))
    # Cardano for z³ + p z - q = 0 (one real root: p > 0)
    p = k1 / k3
    q = w / k3
    d = np.sqrt((q / 2) ** 2 + (p / 3) ** 3)
    z = np.cbrt(q / 2 + d) + np.cbrt(q / 2 - d)
    return z, 3 * k3 * z * z / k1


def line_tension(k, l, l0, z):
    """Tension of one line at relative displacement z (m): T = k (√(z² + l²) - l0), N."""
    k, l, l0, z = (np.asarray(v, dtype=float) for v in (k, l, l0, z))
    return k * (np.sqrt(z * z + l * l) - l0)


__all__ = ["attachment_stiffness", "body_inertia", "rigid_body_modes", "wobble_frequency",
           "line_tension", "plane_positions", "gravity_sag"]
