"""A tap test on the Drake rig: the tube's free decay with the shaker head held still.

The lab's tap test (docs/measured-data.md, ``fit --ringdown``) holds the shaker head, pulls or
taps the tube along the axis and records its accelerometer. Here the head is held by scaling
the shaker's mass, stiffness and damping together by ``HOLD`` / m_s (its natural frequency
kept, the tube's reaction on it divided by ~1e6), the rig is put at its static equilibrium
under gravity with the tube moved ``z0`` along the axis, released at rest, and the tube's
axial acceleration (at its centre of mass, where the accelerometer sits) sampled at ``fs``.
Drake's error-controlled RK3 integrator at ``accuracy``; everything the multibody model
has (the lines' geometry, gravity's sag and tilt, the centre-of-mass offset, the wobble
modes a tap excites) is in the record, which the 1-DOF fit of :mod:`design.study.ringdown`
did not make.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..rig import Rig, with_changes

HOLD = 1e4  # kg: the held head's mass (the Table 3 tube is 6 g: a reaction ratio of 6e-7)


def tap_test(rig: Rig, *, z0: float = 1e-3, duration: float = 4.0, fs: float = 2000.0,
             accuracy: float = 1e-9, gravity: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(t s, axial acceleration m/s²) of the tube's free decay from an axial offset ``z0``
    (m) with the head held; t = 0 at the release."""
    from pydrake.systems.analysis import Simulator

    from .model import build_rig_model

    for name, v in (("z0", z0), ("duration", duration), ("fs", fs), ("accuracy", accuracy)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(name, v, "must be a positive number")
    s = rig.shaker
    k = HOLD / s.mass
    held = with_changes(rig, **{"shaker.mass": s.mass * k, "shaker.stiffness": s.stiffness * k,
                                "shaker.damping": s.damping * k})
    model = build_rig_model(held, scene_graph=False, gravity=gravity)
    ctx = model.diagram.CreateDefaultContext()
    model.diagram.get_input_port(0).FixValue(ctx, [0.0])
    # x_s = 0, the tube z0 from the head along the axis, its sag and tilt as at rest
    model.set_state_from_lumped(ctx, 0.0, z0, around_equilibrium=True)
    sim = Simulator(model.diagram, ctx)
    sim.get_mutable_integrator().set_target_accuracy(accuracy)
    sim.Initialize()
    t = np.arange(int(round(duration * fs)) + 1) / fs
    acc = np.empty(t.size)
    for i, ti in enumerate(t):
        sim.AdvanceTo(float(ti))
        acc[i] = model.tube_axial_acceleration(ctx)
    return t, acc
