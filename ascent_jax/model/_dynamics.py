"""Equations of motion of the point-mass gravity turn (docs/model.md, "Equations of motion" and
"Launch site and the rotating Earth").

The physics is written once, in `specific_forces`: thrust and drag along the velocity relative
to the air, and gravity, per unit mass. The one formulation is the Cartesian 3-D field,
`cartesian_equations_of_motion`: inertial position and velocity over a spherical Earth that
turns at ω, thrust and drag along v − ω×r, gravity μr/|r|³. It needs no sin or cos.

On a non-rotating Earth a gravity turn stays in its launch plane, and two planar forms of the
same ODE serve:

- `equations_of_motion`, the study's form in (x, r, V, γ, m), which `fly` integrates;
- `polar_equations_of_motion`, the same ODE in polar velocity components
  (x, r, v_r = V sin γ, v_t = V cos γ, m), which the batched engine integrates because its
  right-hand side needs no sin or cos and has no 1/V in the γ equation.

Each planar flight also carries θ, the central angle flown from the launch site
(θ̇ = V cos γ / r), which places it on the globe; it does not feed back. The tests check the
three forms against each other on random states: the planar two by the chain rule, and the
Cartesian one with ω = 0 in the plane of the planar state, to 1e-12.
"""

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ._constants import R_EARTH_KM

__all__ = [
    "V_FLOOR_KMS",
    "cartesian_equations_of_motion",
    "cartesian_phase_vector_field",
    "density_kgm3",
    "drag_kN",
    "equations_of_motion",
    "planar_phase_vector_field",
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
    """dy/ds = τ f(y) for the study's state y = (x, r, V, γ, m), in a phase's normalised time
    s ∈ [0, 1]. args = (τ s, thrust kN, ṁ kg/s, vehicle, scenario); a phase of τ = 0 is a solve
    of zero length."""
    tau, thrust, mdot, vehicle, scenario = args
    return tau * equations_of_motion(y, thrust, mdot, vehicle, scenario)


def planar_phase_vector_field(s, y, args):
    """`phase_vector_field` for y = (x, r, V, γ, m, θ): the study's state and the central angle
    flown, θ̇ = V cos γ / r. The vector field of every planar per-phase diffrax solve (`fly`,
    the sweep's prefix)."""
    tau, thrust, mdot, vehicle, scenario = args
    dy = equations_of_motion(y[:5], thrust, mdot, vehicle, scenario)
    return tau * jnp.concatenate([dy, (y[2] * jnp.cos(y[3]) / y[1])[None]])


def cartesian_equations_of_motion(y, thrust_kN, mdot_kgs, vehicle, scenario):
    """dy/dt for y = (x, r_x, r_y, r_z, v_x, v_y, v_z, m) (km, km/s, kg) in the inertial frame
    of a spherical Earth turning about +z at ω = scenario.earth_rotation_rad_s, as a tuple in
    the same order, units per second:

        ṙ = v,   v̇ = a_T v_rel / |v_rel| − μ r / |r|³,   ṁ = −ṁ_p,
        ẋ = |v_rel,h| (flat) or (R_E/r) |v_rel,h| (round),

    with v_rel = v − ω×r (the air turns with the Earth), a_T = (T − D)/m from
    `specific_forces` at |v_rel|, and v_rel,h its horizontal part: the downrange is the ground
    track's length. `y` is a tuple (or a sequence) of arrays of one shape.
    """
    x, rx, ry, rz, vx, vy, vz, m = y
    omega = scenario.earth_rotation_rad_s
    r2 = rx * rx + ry * ry + rz * rz
    r = jnp.sqrt(r2)
    ux, uy = vx + omega * ry, vy - omega * rx  # v − ω×r, with ω×r = (−ω r_y, ω r_x, 0)
    uz = vz
    v2 = ux * ux + uy * uy + uz * uz
    v = jnp.sqrt(v2)
    a_t, _ = specific_forces(r, v, m, thrust_kN, vehicle, scenario)
    a_over_v = a_t / jnp.maximum(v, V_FLOOR_KMS)
    g_over_r = scenario.mu_km3_s2 / (r2 * r)
    # |r × v_rel| / r, not sqrt(V² − v_r²): no cancellation on a near-vertical climb.
    cx, cy, cz = ry * uz - rz * uy, rz * ux - rx * uz, rx * uy - ry * ux
    ground = jnp.sqrt(cx * cx + cy * cy + cz * cz) / r
    return (
        _downrange_rate(ground, r, scenario),
        vx, vy, vz,
        a_over_v * ux - g_over_r * rx,
        a_over_v * uy - g_over_r * ry,
        a_over_v * uz - g_over_r * rz,
        -mdot_kgs + 0.0 * m,
    )


def cartesian_phase_vector_field(s, y, args):
    """dy/ds = τ f(y) of `cartesian_equations_of_motion` for an array y (8,), in a phase's
    normalised time: the vector field of every 3-D per-phase diffrax solve."""
    tau, thrust, mdot, vehicle, scenario = args
    dy = cartesian_equations_of_motion(tuple(y[i] for i in range(8)), thrust, mdot, vehicle,
                                       scenario)
    return tau * jnp.stack(dy)
