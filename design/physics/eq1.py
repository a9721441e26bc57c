"""Eq. (1), the lumped 2-DOF model: its coefficients, the attachment's force laws, its right-hand side.

Eq. (1) with the consistent (1b) (docs/paper-notes.md), in physical units::

    m_s ẍ_s + c_s ẋ_s + k_s x_s + f_a = F cos(ωt + φ0)
    m (ẍ_s - z̈) - f_a = 0,          f_a = c_1 ż + f_k(z),   z = x_s - x

so that m_s ẍ_s = F cos(ωt + φ0) - c_s ẋ_s - k_s x_s - f_a and z̈ = ẍ_s - f_a/m. The lines'
restoring force f_k is either the cubic (4a), k1 z + k3 z³, or the exact geometric law of
2n pre-tensioned lines (Eq. 3 with 2n springs), 2nkz(1 - l0/√(z² + l²)), whose Maclaurin
expansion the cubic is (Eqs. 4b, 4c) and which is what the multibody model has along its
axis. The dimensionless system (A.1, A.2) is the same with m_s = k_s = F = 1
(:func:`physical_from_params`, ω_s = 1).

This is the one right-hand side of Eq. (1) in the project: the lumped simulators
(:mod:`design.simulation.lumped`) integrate :meth:`Lumped.rhs`, the Floquet shooting of
:mod:`design.physics.floquet` integrates :meth:`Lumped.rhs_variational` (the state with its
variational matrix). State x = (x_s, z, ẋ_s, ż), batch-friendly: any leading shape (..., 4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .params import Params, RigParams

LAWS = ("cubic", "exact")


@dataclass(frozen=True)
class Lumped:
    """Coefficients of Eq. (1) (SI, or dimensionless with m_s = k_s = F = 1).

    ``law`` "cubic": f_k = k1 z + k3 z³; "exact": f_k = 2 n k z (1 - l0/√(z² + l²)) with the
    per-line stiffness ``k``, the assembled and free lengths ``l``, ``l0`` and ``pairs`` n.
    """

    m_s: float
    c_s: float
    k_s: float
    F: float
    m: float
    c1: float
    k1: float
    k3: float
    law: str = "cubic"
    k: float = 0.0
    l: float = 0.0
    l0: float = 0.0
    pairs: int = 0

    def __post_init__(self):
        if self.law not in LAWS:
            raise InputError("law", self.law, f"must be one of {', '.join(LAWS)}")
        if self.law == "exact" and not (self.k > 0 and self.l > self.l0 > 0 and self.pairs > 0):
            raise InputError("law", self.law, "needs the lines' k, l > l0 > 0 and pairs")

    @property
    def omega_s(self) -> float:
        return float(np.sqrt(self.k_s / self.m_s))

    def restoring(self, z):
        """The lines' static force f_k(z) (N), elementwise."""
        if self.law == "cubic":
            return self.k1 * z + self.k3 * z * z * z
        # ** 0.5, not np.sqrt: the same expression serves a Python float (rhs's one state)
        return 2 * self.pairs * self.k * z * (1 - self.l0 / (z * z + self.l * self.l) ** 0.5)

    def stiffness(self, z):
        """df_k/dz (N/m), elementwise."""
        if self.law == "cubic":
            return self.k1 + 3 * self.k3 * z * z
        l2 = self.l * self.l
        rho = np.sqrt(z * z + l2)
        return 2 * self.pairs * self.k * (1 - self.l0 * l2 / (rho * rho * rho))

    def rhs(self, t, x, omega, phase: float = 0.0, force_factor=1.0):
        """ẋ of the state x = (x_s, z, ẋ_s, ż) (..., 4) at time t under F·factor·cos(ωt + φ0).

        One state (shape (4,), the integrators' call) is computed in Python floats, a batch
        in arrays; both by :meth:`_derivative`. On one state the floats take about a fifth of
        the arrays' time (numpy's per-call overhead on a 4-vector was most of a lumped
        simulation's time).
        """
        if type(x) is np.ndarray and x.shape == (4,):
            xs, z, vs, vz = x.tolist()
            drive = self.F * force_factor * math.cos(omega * t + phase)
            return np.array(self._derivative(xs, z, vs, vz, drive))
        x = np.asarray(x)
        drive = self.F * force_factor * np.cos(omega * t + phase)
        out = np.empty(np.shape(x))
        (out[..., 0], out[..., 1], out[..., 2],
         out[..., 3]) = self._derivative(x[..., 0], x[..., 1], x[..., 2], x[..., 3], drive)
        return out

    def _derivative(self, xs, z, vs, vz, drive):
        """(ẋ_s, ż, ẍ_s, z̈) of Eq. (1) under the drive force ``drive`` (floats or arrays)."""
        fa = self.c1 * vz + self.restoring(z)
        acc_s = (drive - self.c_s * vs - self.k_s * xs - fa) / self.m_s
        return vs, vz, acc_s, acc_s - fa / self.m

    def jacobian(self, x):
        """∂ẋ/∂x (..., 4, 4) at the states x (the forcing does not depend on x)."""
        x = np.asarray(x)
        kz = self.stiffness(x[..., 1])
        J = np.zeros(x.shape[:-1] + (4, 4))
        J[..., 0, 2] = 1.0
        J[..., 1, 3] = 1.0
        # a_s = (... - c_s v_s - k_s x_s - c1 v_z - f_k(z)) / m_s, a_z = a_s - (c1 v_z + f_k)/m
        J[..., 2, 0] = -self.k_s / self.m_s
        J[..., 2, 1] = -kz / self.m_s
        J[..., 2, 2] = -self.c_s / self.m_s
        J[..., 2, 3] = -self.c1 / self.m_s
        J[..., 3, 0] = J[..., 2, 0]
        J[..., 3, 1] = J[..., 2, 1] - kz / self.m
        J[..., 3, 2] = J[..., 2, 2]
        J[..., 3, 3] = J[..., 2, 3] - self.c1 / self.m
        return J

    def rhs_variational(self, t, S, omega, phase: float = 0.0):
        """Ṡ for S = [x | V] (..., 4, 5): the state x = S[..., 0] and its variational matrix
        V = ∂x/∂x0 = S[..., 1:], stepped together so that the shooting's Jacobian is exact.

        V̇ = (∂ẋ/∂x) V (:meth:`jacobian`): the velocities' rows are copied and the
        accelerations' rows are linear in the columns, with the lines' force f_k(z) acting on
        the state's column and its stiffness df_k/dz on the variations'. One array for both
        halves, so each Runge–Kutta stage is a dozen array operations, not two dozen.
        """
        z = S[..., 1, 0]
        spring = self.stiffness(z)[..., None] * S[..., 1, :]
        spring[..., 0] = self.restoring(z)
        fa = self.c1 * S[..., 3, :] + spring
        acc = self.k_s * S[..., 0, :] + self.c_s * S[..., 2, :] + fa
        acc[..., 0] -= self.F * np.cos(omega * t + phase)
        acc *= -1.0 / self.m_s
        dS = np.empty(np.shape(S))
        dS[..., 0, :] = S[..., 2, :]
        dS[..., 1, :] = S[..., 3, :]
        dS[..., 2, :] = acc
        dS[..., 3, :] = acc - fa / self.m
        return dS


def physical_from_params(p: Params) -> Lumped:
    """The dimensionless system (A.1, A.2) as Eq. (1) with m_s = k_s = F = 1 (ω_s = 1)."""
    return Lumped(m_s=1.0, c_s=2 * p.zeta_s, k_s=1.0, F=1.0, m=p.mu, c1=2 * p.zeta * p.mu,
                  k1=p.mu * p.Omega0**2, k3=p.mu * p.gamma)


def physical_from_rig(rig, rp: RigParams, law: str = "cubic") -> Lumped:
    """Eq. (1) of a rig (SI), with the cubic (4a) or the exact line law (Eq. 3, 2n lines)."""
    s, a = rig.shaker, rig.attachment
    return Lumped(m_s=s.mass, c_s=s.damping, k_s=s.stiffness, F=s.force, m=a.mass,
                  c1=a.damping, k1=rp.k1, k3=rp.k3, law=law, k=a.line_stiffness, l=a.length,
                  l0=a.free_length, pairs=a.pairs)


__all__ = ["Lumped", "LAWS", "physical_from_params", "physical_from_rig"]
