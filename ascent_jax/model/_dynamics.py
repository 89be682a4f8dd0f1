"""Equations of motion of the point-mass gravity turn (docs/model.md, "Equations of motion").

The physics is written once, in `specific_forces`: thrust, drag and gravity per unit mass.
Two coordinate forms of the same ODE use it:

- `equations_of_motion`, the study's form in (x, r, V, γ, m), which `fly` integrates;
- `polar_equations_of_motion`, the same ODE in polar velocity components
  (x, r, v_r = V sin γ, v_t = V cos γ, m), which the batched engine integrates because its
  right-hand side needs no sin or cos and has no 1/V in the γ equation.

Only kinematics differ between the two; the tests check them against each other by the chain
rule on random states.
"""

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ._constants import R_EARTH_KM

__all__ = [
    "V_FLOOR_KMS",
    "density_kgm3",
    "drag_kN",
    "equations_of_motion",
    "phase_vector_field",
    "polar_equations_of_motion",
    "specific_forces",
]

# Below this speed (km/s, i.e. 1 µm/s) the g/V term of γ̇ (and the thrust direction v/V of the
# polar form) uses the floor instead of V. A falling-back vehicle swings γ to −90° while V passes
# a small positive minimum; the floor only keeps a pathological exact V = 0 from producing
# inf/NaN, and never binds on a normal flight.
V_FLOOR_KMS = 1e-9


def density_kgm3(h_km: Float[ArrayLike, "..."], scenario) -> Float[Array, "..."]:
    """Air density ρ(h), kg/m³: the scenario's atmosphere times its `density_scale`."""
    return scenario.density_scale * scenario.atmosphere(h_km)


def drag_kN(
    h_km: Float[ArrayLike, "..."],
    V_kms: Float[ArrayLike, "..."],
    vehicle,
    scenario,
) -> Float[Array, "..."]:
    """Drag D = ½ ρ(h) V² S C_D in kg·km/s² (= kN); ρ in kg/m³ is converted to kg/km³."""
    rho_kg_km3 = density_kgm3(h_km, scenario) * 1e9
    area_km2 = vehicle.reference_area_m2 * 1e-6
    return 0.5 * rho_kg_km3 * V_kms**2 * area_km2 * vehicle.drag_coefficient


def specific_forces(r_km, V_kms, m_kg, thrust_kN, vehicle, scenario):
    """(a_T, g), km/s²: the along-velocity acceleration (T − D)/m of thrust and drag, and the
    gravitational acceleration μ/r², at radius r (km), speed V (km/s) and mass m (kg)."""
    g = scenario.mu_km3_s2 / r_km**2
    drag = drag_kN(r_km - R_EARTH_KM, V_kms, vehicle, scenario)
    return (thrust_kN - drag) / m_kg, g


def _downrange_rate(v_t, r_km, scenario):
    if scenario.downrange == "round":
        return v_t * R_EARTH_KM / r_km
    return v_t


def equations_of_motion(
    y: Float[Array, "5"],
    thrust_kN: Float[ArrayLike, ""],
    mdot_kgs: Float[ArrayLike, ""],
    vehicle,
    scenario,
) -> Float[Array, "5"]:
    """dy/dt for y = (x km, r km, V km/s, γ rad, m kg), in units per second:

        ẋ = V cos γ,  ṙ = V sin γ,  V̇ = (T − D)/m − g sin γ,  γ̇ = (V/r − g/V) cos γ,  ṁ = −ṁ_p.

    Thrust is along the velocity (gravity turn, zero angle of attack).
    """
    _, r, v, gamma, m = y
    a_t, g = specific_forces(r, v, m, thrust_kN, vehicle, scenario)
    cos_g, sin_g = jnp.cos(gamma), jnp.sin(gamma)
    v_safe = jnp.maximum(v, V_FLOOR_KMS)
    return jnp.stack(
        [
            _downrange_rate(v * cos_g, r, scenario),
            v * sin_g,
            a_t - g * sin_g,
            (v / r - g / v_safe) * cos_g,
            -jnp.asarray(mdot_kgs, dtype=float) + jnp.zeros_like(m),
        ]
    )


def polar_equations_of_motion(y, thrust_kN, mdot_kgs, vehicle, scenario):
    """The same ODE for y = (x km, r km, v_r km/s, v_t km/s, m kg), a tuple of arrays:

        ẋ = v_t,  ṙ = v_r,  v̇_r = a_T v_r/V − g + v_t²/r,  v̇_t = a_T v_t/V − v_r v_t/r,
        ṁ = −ṁ_p,   with V = |(v_r, v_t)|.

    Returns a tuple in the same order, units per second.
    """
    _, r, vr, vt, m = y
    inv_r = 1.0 / r
    v = jnp.sqrt(vr * vr + vt * vt)
    a_t, g = specific_forces(r, v, m, thrust_kN, vehicle, scenario)
    a_over_v = a_t / jnp.maximum(v, V_FLOOR_KMS)
    return (
        _downrange_rate(vt, r, scenario),
        vr,
        a_over_v * vr - g + vt * vt * inv_r,
        a_over_v * vt - vr * vt * inv_r,
        -mdot_kgs + 0.0 * m,
    )


def phase_vector_field(s, y, args):
    """dy/ds = τ f(y), the vector field in a phase's normalised time s ∈ [0, 1] that every
    per-phase diffrax solve integrates (`fly`, the sweep's prefix). args = (τ s, thrust kN,
    ṁ kg/s, vehicle, scenario); a phase of τ = 0 is a solve of zero length."""
    tau, thrust, mdot, vehicle, scenario = args
    return tau * equations_of_motion(y, thrust, mdot, vehicle, scenario)
