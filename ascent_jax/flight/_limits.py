"""The loads of a flight: dynamic pressure q = ½ ρ V_rel² and the axial (sensed) acceleration
(T cos δ − D)/m, and their peaks (docs/model.md, "Steering and limits").

`fly` samples both, with their rates, at its peak-sampling points of each phase (the burn's
thrust at its own end, so a burnout's load is sampled exactly) and takes the largest of the
cubic Hermite pieces between them (`_peaks`); the batched kernel does the same step by step
(`batch/_kernel`).
"""

import jax
import jax.numpy as jnp

from ..model import G0_KMS2, drag_kN, dynamic_pressure_kPa, phase_thrust, steering_angle

__all__ = ["loads", "phase_samples", "phase_samples_and_rates"]


def loads(form, y, thrust_kN, delta_rad, vehicle, scenario):
    """(q kPa, axial acceleration in g0) of the solver's state y of `form` with the phase's
    thrust (kN) and steering angle (rad, or None for δ = 0)."""
    h, v, m = form.tree_air(y, scenario)
    q = dynamic_pressure_kPa(h, v, scenario)
    push = thrust_kN if delta_rad is None else thrust_kN * jnp.cos(delta_rad)
    return q, (push - drag_kN(h, v, vehicle, scenario)) / m / G0_KMS2


def phase_samples(form, s, y, args):
    """(radius km, q kPa, axial g0) of the solver's state at normalised time s of a phase, for
    a diffrax `SubSaveAt(fn=...)`; args = (τ, thrust, ṁ, vehicle, scenario, t0)."""
    tau, thrust, mdot, vehicle, scenario, t0 = args
    thrust, _ = phase_thrust(thrust, mdot, tau, s, form.tree_air(y, scenario)[0], scenario, t0)
    q, axial = loads(form, y, thrust, steering_angle(scenario, t0, tau, s), vehicle, scenario)
    return jnp.stack([form.tree_radius(y), q, axial])


def phase_samples_and_rates(form, s, y, args):
    """(3, 2): `phase_samples` and their rates d/ds (per unit of the phase's normalised time),
    the total derivative along the solution: the steering angle and a motor table's thrust
    move with s as well as the state."""
    dy = form.vector_field(s, y, args)
    values, rates = jax.jvp(lambda s_, y_: phase_samples(form, s_, y_, args), (s, y),
                            (jnp.ones_like(s), dy))
    return jnp.stack([values, rates], axis=-1)
