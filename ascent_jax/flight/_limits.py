"""The loads of a flight: dynamic pressure q = ½ ρ V_rel² and the axial (sensed) acceleration
(T cos δ − D)/m, and their peaks (docs/model.md, "Steering and limits").

`fly` samples both at its peak-sampling points of each phase (the burn's thrust at its own
end, so a burnout's load is sampled exactly) and refines the largest sample by the parabola
through its neighbours; the batched kernel follows them step by step (`batch/_kernel`).
"""

import jax.numpy as jnp

from ..model import G0_KMS2, drag_kN, dynamic_pressure_kPa, phase_thrust, steering_angle

__all__ = ["loads", "peak_and_position", "phase_samples"]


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
    thrust, _ = phase_thrust(thrust, mdot, tau, s, form.tree_air(y, scenario)[0], scenario)
    q, axial = loads(form, y, thrust, steering_angle(scenario, t0, tau, s), vehicle, scenario)
    return jnp.stack([form.tree_radius(y), q, axial])


def peak_and_position(values):
    """(largest value, its fractional index) of equally spaced samples (n,), the largest
    refined by the parabola through its neighbours (as the peak altitude is)."""
    i = jnp.argmax(values)
    n = values.shape[0]
    lo, mid, hi = (values[jnp.clip(i - 1, 0, n - 1)], values[i],
                   values[jnp.clip(i + 1, 0, n - 1)])
    interior = (i > 0) & (i < n - 1)
    curvature = lo - 2.0 * mid + hi
    ok = interior & (curvature < 0.0)
    safe = jnp.where(ok, curvature, -1.0)
    delta = jnp.clip((lo - hi) / (2.0 * safe), -1.0, 1.0)
    value = jnp.where(ok, mid - 0.25 * (lo - hi) * delta, mid)
    return value, i.astype(values.dtype) + jnp.where(ok, delta, 0.0)
