"""Equations of motion of the point-mass gravity turn (docs/model.md, "Equations of motion" and
"Launch site and the rotating Earth").

The physics is written once, in `specific_forces` and its two parts `along_force_kN` (thrust
less drag along the velocity relative to the air) and `gravity`. The one formulation is the
Cartesian 3-D field, `cartesian_equations_of_motion`: inertial position and velocity over a
spherical Earth that turns at ω, thrust and drag along v − ω×r, gravity μr/|r|³. It needs no
sin or cos.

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

from ._atmosphere import ambient_pressure_Pa
from ._constants import G0_KMS2, R_EARTH_KM
from .motors._table import MotorTable, mdot_at, thrust_at

__all__ = [
    "V_FLOOR_KMS", "air_velocity", "cartesian_equations_of_motion", "cartesian_phase_vector_field",
    "density_kgm3", "drag_kN", "dynamic_pressure_kPa", "dynamic_pressure_of_density_kPa",
    "equations_of_motion", "gravity", "inertial_equations_of_motion", "inertial_loads",
    "phase_thrust", "phase_vector_field", "polar_equations_of_motion", "specific_forces",
    "steered_forces", "steering_angle",
]

# Below this speed (km/s, i.e. 1 µm/s) the g/V term of γ̇ (and the thrust direction v/V of the
# polar form) uses the floor instead of V. A falling-back vehicle swings γ to −90° while V passes
# a small positive minimum; the floor only keeps a pathological exact V = 0 from producing
# inf/NaN, and never binds on a normal flight.
V_FLOOR_KMS = 1e-9


def density_kgm3(h_km: Float[ArrayLike, "..."], scenario) -> Float[Array, "..."]:
    """Air density ρ(h), kg/m³: the scenario's (or a `Planet`'s) atmosphere times its
    `density_scale`."""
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


def dynamic_pressure_kPa(h_km, V_kms, scenario):
    """q = ½ ρ(h) V², kPa, with V (km/s) relative to the air."""
    return dynamic_pressure_of_density_kPa(density_kgm3(h_km, scenario), V_kms)


def dynamic_pressure_of_density_kPa(rho_kgm3, V_kms):
    """q = ½ ρ V², kPa, of a density (kg/m³) and a speed relative to the air (km/s): ρ in kg/m³
    and V in m/s give Pa."""
    return 0.5e3 * rho_kgm3 * V_kms**2


def specific_forces(r_km, V_kms, m_kg, thrust_kN, vehicle, scenario):
    """(a_T, g), km/s²: the along-velocity acceleration (T − D)/m of thrust and drag, and the
    gravitational acceleration μ/r², at radius r (km), speed V (km/s) and mass m (kg)."""
    return along_force_kN(r_km, V_kms, thrust_kN, vehicle, scenario) / m_kg, gravity(r_km,
                                                                                   scenario)


def _along_over_speed(r_km, V_kms, m_kg, thrust_kN, vehicle, scenario):
    """(T − D)/(m V) of the gravity turn, 1/s (the velocity's rate of change over itself),
    in one division: both vector fields use it at every Runge–Kutta stage of the engine."""
    return (along_force_kN(r_km, V_kms, thrust_kN, vehicle, scenario)
            / (m_kg * jnp.maximum(V_kms, V_FLOOR_KMS)))


def along_force_kN(r_km, V_kms, thrust_kN, vehicle, scenario):
    """T − D, kN: thrust less drag along the velocity relative to the air."""
    return thrust_kN - drag_kN(r_km - R_EARTH_KM, V_kms, vehicle, scenario)


def gravity(r_km, scenario):
    """μ/r², km/s². Written with 1/r, which the polar form also needs, so that a compiled
    right-hand side divides once for both (a division costs a CPU as much as ten products)."""
    inv_r = 1.0 / r_km
    return scenario.mu_km3_s2 * (inv_r * inv_r)


def _downrange_rate(v_t, r_km, scenario):
    if scenario.downrange == "round":
        return v_t * (R_EARTH_KM * (1.0 / r_km))
    return v_t


def steered_forces(r_km, V_kms, m_kg, thrust_kN, delta_rad, vehicle, scenario):
    """(a_along, a_normal, g), km/s²: with the thrust at angle δ from the velocity toward the
    local vertical, the along-velocity acceleration (T cos δ − D)/m, the normal one T sin δ / m,
    and gravity μ/r²."""
    g = gravity(r_km, scenario)
    drag = drag_kN(r_km - R_EARTH_KM, V_kms, vehicle, scenario)
    return ((thrust_kN * jnp.cos(delta_rad) - drag) / m_kg,
            thrust_kN * jnp.sin(delta_rad) / m_kg, g)


def equations_of_motion(
    y: Float[Array, "5"],
    thrust_kN: Float[ArrayLike, ""],
    mdot_kgs: Float[ArrayLike, ""],
    vehicle,
    scenario,
    delta_rad=None,
) -> Float[Array, "5"]:
    """dy/dt for y = (x km, r km, V km/s, γ rad, m kg), in units per second:

        ẋ = V cos γ,  ṙ = V sin γ,  V̇ = (T − D)/m − g sin γ,  γ̇ = (V/r − g/V) cos γ,  ṁ = −ṁ_p.

    Thrust is along the velocity (gravity turn, zero angle of attack), or with a steering angle
    `delta_rad` δ toward the vertical: V̇ gets (T cos δ − D)/m and γ̇ gains T sin δ / (m V).
    """
    _, r, v, gamma, m = y
    cos_g, sin_g = jnp.cos(gamma), jnp.sin(gamma)
    v_safe = jnp.maximum(v, V_FLOOR_KMS)
    if delta_rad is None:
        a_t, g = specific_forces(r, v, m, thrust_kN, vehicle, scenario)
        turn = (v / r - g / v_safe) * cos_g
    else:
        a_t, a_n, g = steered_forces(r, v, m, thrust_kN, delta_rad, vehicle, scenario)
        turn = a_n / v_safe + (v / r - g / v_safe) * cos_g
    return jnp.stack(
        [
            _downrange_rate(v * cos_g, r, scenario),
            v * sin_g,
            a_t - g * sin_g,
            turn,
            -jnp.asarray(mdot_kgs, dtype=float) + jnp.zeros_like(m),
        ]
    )


def polar_equations_of_motion(y, thrust_kN, mdot_kgs, vehicle, scenario, delta_rad=None):
    """The same ODE for y = (x km, r km, v_r km/s, v_t km/s, m kg), a tuple of arrays:

        ẋ = v_t,  ṙ = v_r,  v̇_r = a_T v_r/V − g + v_t²/r,  v̇_t = a_T v_t/V − v_r v_t/r,
        ṁ = −ṁ_p,   with V = |(v_r, v_t)|;

    with steering δ, a_T v/V becomes a_along v/V + a_normal n/V, n = (v_t, −v_r) the velocity
    turned toward the vertical. Returns a tuple in the same order, units per second.
    """
    _, r, vr, vt, m = y
    inv_r = 1.0 / r
    v = jnp.sqrt(vr * vr + vt * vt)
    if delta_rad is None:
        g = gravity(r, scenario)
        a_over_v = _along_over_speed(r, v, m, thrust_kN, vehicle, scenario)
        a_r, a_h = a_over_v * vr, a_over_v * vt
    else:
        a_t, a_n, g = steered_forces(r, v, m, thrust_kN, delta_rad, vehicle, scenario)
        inv_v = 1.0 / jnp.maximum(v, V_FLOOR_KMS)
        a_r = (a_t * vr + a_n * vt) * inv_v
        a_h = (a_t * vt - a_n * vr) * inv_v
    return (
        _downrange_rate(vt, r, scenario),
        vr,
        a_r - g + vt * vt * inv_r,
        a_h - vr * vt * inv_r,
        -mdot_kgs + 0.0 * m,
    )


def steering_angle(scenario, t0_s, tau_s, s):
    """δ (rad) at normalised time s of a phase that starts at t0 (s) and lasts τ (s), or None
    without a steering program."""
    if getattr(scenario, "steering", None) is None:
        return None
    return scenario.steering.angle_rad(t0_s + tau_s * s)


def phase_thrust(thrust, mdot_kgs, tau_s, s, h_km, scenario, t0_s=None):
    """(thrust kN, propellant mass flow kg/s) at normalised time s of a phase of τ s, at
    altitude h (km): the phase's constants, or, where `thrust` is a `MotorTable` (a motor that
    really burns, docs/model.md "Motors in flight"), its values at τ·s after ignition, the
    thrust less the pressure thrust of the ambient pressure at h (`mdot_kgs` is then unused).
    With the phase's start t0 (s) and a steering that yaws the thrust out of the trajectory
    plane (a guided flight's `CycleSteering`), the thrust is its part in the plane, T cos ψ
    (docs/model.md, "Closed-loop steering")."""
    if isinstance(thrust, MotorTable):
        t = tau_s * s
        p_amb = ambient_pressure_Pa(scenario.atmosphere, h_km)
        thrust, mdot_kgs = 1e-3 * thrust_at(thrust, t, p_amb), mdot_at(thrust, t)
    factor = getattr(getattr(scenario, "steering", None), "thrust_factor", None)
    if factor is not None and t0_s is not None:
        thrust = thrust * factor(t0_s + tau_s * s)
    return thrust, mdot_kgs


def phase_vector_field(s, y, args):
    """dy/ds = τ f(y) for the study's state y = (x, r, V, γ, m), in a phase's normalised time
    s ∈ [0, 1]. args = (τ s, thrust kN, ṁ kg/s, vehicle, scenario[, t0 s]); a phase of τ = 0 is
    a solve of zero length; t0, the phase's start, places a steering program in time. The
    thrust may be a `MotorTable` (`phase_thrust`)."""
    tau, thrust, mdot, vehicle, scenario = args[:5]
    delta = steering_angle(scenario, args[5], tau, s) if len(args) > 5 else None
    thrust, mdot = phase_thrust(thrust, mdot, tau, s, y[1] - R_EARTH_KM, scenario,
                                args[5] if len(args) > 5 else None)
    return tau * equations_of_motion(y, thrust, mdot, vehicle, scenario, delta)


def cartesian_equations_of_motion(y, thrust_kN, mdot_kgs, vehicle, scenario, delta_rad=None):
    """dy/dt for y = (x, r_x, r_y, r_z, v_x, v_y, v_z, m) (km, km/s, kg) in the inertial frame
    of a spherical Earth turning about +z at ω = scenario.earth_rotation_rad_s, as a tuple in
    the same order, units per second:

        ṙ = v,   v̇ = a_T v_rel / |v_rel| − μ r / |r|³,   ṁ = −ṁ_p,
        ẋ = |v_rel,h| (flat) or (R_E/r) |v_rel,h| (round),

    with v_rel = v − ω×r (the air turns with the Earth), a_T = (T − D)/m from
    `specific_forces` at |v_rel|, and v_rel,h its horizontal part: the downrange is the ground
    track's length. With steering δ the thrust is turned by δ from v_rel toward the local
    vertical, in the plane of r and v_rel: a_along v_rel/|v_rel| + a_normal n̂, with n̂ the unit
    vector of r̂ − (r̂·v̂_rel) v̂_rel. `y` is a tuple (or a sequence) of arrays of one shape.
    """
    x, rx, ry, rz, vx, vy, vz, m = y
    omega = scenario.earth_rotation_rad_s
    r2 = rx * rx + ry * ry + rz * rz
    r = jnp.sqrt(r2)
    ux, uy = vx + omega * ry, vy - omega * rx  # v − ω×r, with ω×r = (−ω r_y, ω r_x, 0)
    uz = vz
    v2 = ux * ux + uy * uy + uz * uz
    v = jnp.sqrt(v2)
    g_over_r = scenario.mu_km3_s2 / (r2 * r)
    radial = (ux * rx + uy * ry + uz * rz) / r
    # |r × v_rel| / r, not sqrt(V² − v_r²): no cancellation on a near-vertical climb.
    cx, cy, cz = ry * uz - rz * uy, rz * ux - rx * uz, rx * uy - ry * ux
    ground = jnp.sqrt(cx * cx + cy * cy + cz * cz) / r
    if delta_rad is None:
        a_over_v = _along_over_speed(r, v, m, thrust_kN, vehicle, scenario)
        ax, ay, az = a_over_v * ux, a_over_v * uy, a_over_v * uz
    else:
        a_t, a_n, _ = steered_forces(r, v, m, thrust_kN, delta_rad, vehicle, scenario)
        inv_v = 1.0 / jnp.maximum(v, V_FLOOR_KMS)
        # n̂ = (r̂ − (v_r/V) v̂) / (ground/V): the vertical turned perpendicular to v_rel.
        k_r = a_n * v / (r * jnp.maximum(ground, V_FLOOR_KMS))
        k_u = a_t * inv_v - a_n * radial * inv_v / jnp.maximum(ground, V_FLOOR_KMS)
        ax, ay, az = k_u * ux + k_r * rx, k_u * uy + k_r * ry, k_u * uz + k_r * rz
    return (
        _downrange_rate(ground, r, scenario),
        vx, vy, vz,
        ax - g_over_r * rx,
        ay - g_over_r * ry,
        az - g_over_r * rz,
        -mdot_kgs + 0.0 * m,
    )


def cartesian_phase_vector_field(s, y, args):
    """dy/ds = τ f(y) of `cartesian_equations_of_motion` for an array y (8,), in a phase's
    normalised time: the vector field of every 3-D per-phase diffrax solve."""
    tau, thrust, mdot, vehicle, scenario = args[:5]
    delta = steering_angle(scenario, args[5], tau, s) if len(args) > 5 else None
    if isinstance(thrust, MotorTable):
        h = jnp.sqrt(y[1] * y[1] + y[2] * y[2] + y[3] * y[3]) - R_EARTH_KM
        thrust, mdot = phase_thrust(thrust, mdot, tau, s, h, scenario)
    dy = cartesian_equations_of_motion(tuple(y[i] for i in range(8)), thrust, mdot, vehicle,
                                       scenario, delta)
    return tau * jnp.stack(dy)


def air_velocity(r_vec, v_vec, omega_rad_s):
    """v − ω×r (3,), km/s: the inertial velocity less the air's, which turns with the planet
    about +z at ω (rad/s)."""
    return v_vec + omega_rad_s * jnp.stack([r_vec[1], -r_vec[0], 0.0 * r_vec[2]])


def inertial_equations_of_motion(y, thrust_kN, mdot_kgs, direction, planet, vehicle):
    """dy/dt (7,) for y = (r (3) km, v (3) km/s, m kg) of a staged vehicle in the inertial
    frame of a `Planet`, with the thrust T (kN) along the unit vector `direction` (3,):

        ṙ = v,   v̇ = −μ r/|r|³ + (T/m) u − D v_rel/(m |v_rel|),   ṁ = −ṁ_p,

    D = ½ ρ(|r| − R) |v_rel|² S C_D (`drag_kN`'s formula) with v_rel = v − ω×r. The same
    physics as `cartesian_equations_of_motion`, with the thrust pointed by the attitude instead
    of along v_rel; a test checks the two agree when u = v_rel/|v_rel|."""
    r_vec, v_vec, m = y[0:3], y[3:6], y[6]
    r2 = jnp.sum(r_vec * r_vec)
    r = jnp.sqrt(r2)
    v_rel = air_velocity(r_vec, v_vec, planet.rotation_rad_s)
    speed = jnp.sqrt(jnp.sum(v_rel * v_rel))
    rho_kg_km3 = density_kgm3(r - planet.radius_km, planet) * 1e9
    drag_over_speed = (0.5 * rho_kg_km3 * speed * vehicle.reference_area_m2 * 1e-6
                       * vehicle.drag_coefficient)
    accel = (-(planet.mu_km3_s2 / (r2 * r)) * r_vec + (thrust_kN / m) * direction
             - (drag_over_speed / m) * v_rel)
    return jnp.concatenate([v_vec, accel, jnp.reshape(-mdot_kgs + 0.0 * m, (1,))])


def inertial_loads(y, thrust_kN, direction, planet, vehicle):
    """(q kPa, axial acceleration in g0) of a staged vehicle's inertial state y = (r, v, m)
    with the thrust T (kN) along `direction`: q = ½ ρ V_rel² and the sensed acceleration along
    the air-relative velocity, (T u·v̂_rel − D)/m, as the study's (T cos δ − D)/m. At rest in
    the air (V_rel = 0, a launch from the pad) the thrust counts whole."""
    r_vec, v_vec, m = y[0:3], y[3:6], y[6]
    h = jnp.sqrt(jnp.sum(r_vec * r_vec)) - planet.radius_km
    v_rel = air_velocity(r_vec, v_vec, planet.rotation_rad_s)
    speed = jnp.sqrt(jnp.sum(v_rel * v_rel))
    moving = speed > 0
    along = jnp.where(moving, thrust_kN * (direction @ v_rel) / jnp.where(moving, speed, 1.0),
                      thrust_kN)
    q = dynamic_pressure_kPa(h, speed, planet)
    return q, (along - drag_kN(h, speed, vehicle, planet)) / m / G0_KMS2
