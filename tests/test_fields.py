"""The steered equations of motion at the vector field (docs/model.md, "Equations of motion",
"Steering and limits", "Launch site and the rotating Earth").

With a steering angle δ ≠ 0 (rad in the fields, deg in a `Steering` program, positive toward the
local vertical) the thrust leaves the velocity, and each form of the equations has a steered
branch of its own: the study's (x, r, V, γ, m) (`equations_of_motion`), the polar
(x, r, v_r, v_t, m) (`polar_equations_of_motion`) and the Cartesian (x, r⃗, v⃗, m)
(`cartesian_equations_of_motion`). Whole flights compare them only through an integrator's
error (1e-9); here the fields themselves, at the same states and δ, must agree to 1e-12 of the
size of their terms (g + (T + D)/m + V²/r): the planar two mapped into 3-D at random sites
against the Cartesian one, the study's against the polar by the chain rule, the Cartesian (also
on a turning Earth) against an acceleration built here from first principles, δ = 0 against the
gravity turn's own branch, ṁ = −ṁ_p in every form, and a `Steering` program through a flight's
phase vector field. Evaluated eagerly on arrays of states: nothing here compiles a flight.
"""

import jax.numpy as jnp
import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.flight import CARTESIAN, PLANAR
from ascent_jax.model import (
    OMEGA_EARTH_RAD_S,
    State,
    cartesian_equations_of_motion,
    density_kgm3,
    drag_kN,
    equations_of_motion,
    polar_equations_of_motion,
)

VEHICLE = aj.Vehicle.from_shares(warn=False)
DELTAS_DEG = np.array([-20.0, -3.0, 5.0, 30.0, 80.0])
R_E = aj.R_EARTH_KM


def random_states(seed, n=24):
    """n random states, each repeated for every δ of DELTAS_DEG: a dict of (n·5,) arrays. Half
    in the atmosphere (h < 80 km); γ from −89° to 89.9°; the first an equatorial launch due
    east. Not closer to the vertical: the Cartesian normal r̂ − (r̂·v̂)v̂ has length cos γ, so
    its float64 error is about ε/cos γ (1.3e-13 at 89.9°, 1.3e-12 at 89.99°), which is the
    conditioning of a 3-D state's heading, not a disagreement of the physics. At γ = 90° and
    past it the forms part (the Cartesian turns the thrust toward r̂, the planar ones raise γ
    on through the vertical): not a state these tests claim."""
    rng = np.random.default_rng(seed)
    gamma_deg = rng.uniform(-85.0, 85.0, n)
    gamma_deg[:4] = (10.0, 89.9, 89.0, -89.0)
    s = dict(r=R_E + np.concatenate([rng.uniform(0.0, 80.0, n // 2),
                                     rng.uniform(80.0, 600.0, n - n // 2)]),
             V=10 ** rng.uniform(-2.0, np.log10(9.0), n), gamma=np.deg2rad(gamma_deg),
             m=rng.uniform(50.0, 12_800.0, n), lat=np.deg2rad(rng.uniform(-85.0, 85.0, n)),
             lon=rng.uniform(-np.pi, np.pi, n), head=rng.uniform(0.0, 2 * np.pi, n),
             thrust=rng.uniform(1.0, 2000.0, n), mdot=rng.uniform(0.0, 700.0, n))
    s["lat"][0], s["lon"][0], s["head"][0] = 0.0, 0.0, 0.5 * np.pi
    out = {k: np.repeat(v, len(DELTAS_DEG)) for k, v in s.items()}
    out["delta"] = np.deg2rad(np.tile(DELTAS_DEG, n))
    return out


def place(s):
    """(r⃗, v⃗, û, ĥ), each (N, 3): the state on the globe from first principles, ĥ the
    horizontal direction of the heading (clockwise from north)."""
    cp, sp, cl, sl = np.cos(s["lat"]), np.sin(s["lat"]), np.cos(s["lon"]), np.sin(s["lon"])
    up = np.stack([cp * cl, cp * sl, sp], axis=-1)
    east = np.stack([-sl, cl, 0.0 * sl], axis=-1)
    north = np.stack([-sp * cl, -sp * sl, cp], axis=-1)
    along = np.cos(s["head"])[:, None] * north + np.sin(s["head"])[:, None] * east
    v_dir = np.cos(s["gamma"])[:, None] * along + np.sin(s["gamma"])[:, None] * up
    return s["r"][:, None] * up, s["V"][:, None] * v_dir, up, along


def fields(s, scenario, r_vec, v_vec, delta):
    """(study, polar, Cartesian) rates at the states s, as NumPy arrays (5, N), (5, N), (8, N)."""
    zero = 0.0 * s["r"]
    args = (s["thrust"], s["mdot"], VEHICLE, scenario, delta)
    study = equations_of_motion(jnp.stack([zero, s["r"], s["V"], s["gamma"], s["m"]]), *args)
    polar = polar_equations_of_motion((zero, s["r"], s["V"] * np.sin(s["gamma"]),
                                       s["V"] * np.cos(s["gamma"]), s["m"]), *args)
    cart = cartesian_equations_of_motion((zero, *r_vec.T, *v_vec.T, s["m"]), *args)
    return tuple(np.array(jnp.stack(d)) for d in (study, polar, cart))


def term_scale(s, scenario):
    """g + (T + D)/m + V²/r, km/s²: the size of an acceleration's terms at each state."""
    drag = np.asarray(drag_kN(s["r"] - R_E, s["V"], VEHICLE, scenario))
    return scenario.mu_km3_s2 / s["r"] ** 2 + (s["thrust"] + drag) / s["m"] + s["V"] ** 2 / s["r"]


def worst(a, b, scale):
    """max over states of |a − b|∞ / scale, for (N, k) arrays a, b and (N,) scale."""
    return float(np.max(np.max(np.abs(a - b), axis=-1) / scale))


@pytest.mark.parametrize("downrange", ["flat", "round"])
def test_planar_steered_fields_mapped_to_3d_are_the_cartesian_field(downrange):
    scenario = aj.Scenario(downrange=downrange, density_scale=1.3)
    s = random_states(1 if downrange == "flat" else 2)
    r_vec, v_vec, up, along = place(s)
    lib = State(0.0 * s["r"], s["r"], s["V"], s["gamma"], s["m"], s["lat"], s["lon"],
                s["head"]).to_cartesian()
    np.testing.assert_allclose(lib[:, 1:4], r_vec, rtol=0, atol=1e-15 * 7000)
    np.testing.assert_allclose(lib[:, 4:7], v_vec, rtol=0, atol=1e-15 * 9)
    study, polar, cart = fields(s, scenario, r_vec, v_vec, s["delta"])
    r, v, g = s["r"][:, None], s["V"][:, None], s["gamma"][:, None]
    # Inertial acceleration of each planar form; the local frame (û, ĥ) turns at θ̇ = V cos γ/r.
    normal = np.cos(g) * up - np.sin(g) * along          # ∂v̂/∂γ, toward the vertical
    a_study = (study[2][:, None] * (v_vec / v)
               + v * (study[3][:, None] - v * np.cos(g) / r) * normal)
    vr, vt = v * np.sin(g), v * np.cos(g)
    a_polar = (polar[2][:, None] - vt * vt / r) * up + (polar[3][:, None] + vr * vt / r) * along
    a_cart = cart[4:7].T
    scale = term_scale(s, scenario)
    assert worst(a_study, a_cart, scale) < 1e-12, worst(a_study, a_cart, scale)
    assert worst(a_polar, a_cart, scale) < 1e-12, worst(a_polar, a_cart, scale)
    # Position rates: ṙ⃗ = ṙ û + r θ̇ ĥ is v⃗; the downrange rates agree.
    rdot_study = study[1][:, None] * up + v * np.cos(g) * along
    np.testing.assert_allclose(rdot_study, cart[1:4].T, rtol=0, atol=1e-14 * 9)
    np.testing.assert_allclose(polar[1][:, None] * up + vt * along, cart[1:4].T, rtol=0,
                               atol=1e-14 * 9)
    np.testing.assert_allclose(study[0], cart[0], rtol=1e-12)
    np.testing.assert_allclose(polar[0], cart[0], rtol=1e-12)


@pytest.mark.parametrize("downrange", ["flat", "round"])
def test_study_and_polar_steered_fields_agree_by_the_chain_rule(downrange):
    scenario = aj.Scenario(downrange=downrange, atmosphere=aj.USStandardAtmosphere1976())
    s = random_states(3)
    s["lat"][:], s["lon"][:], s["head"][:] = 0.0, 0.0, 0.5 * np.pi  # equatorial, due east
    r_vec, v_vec, _, _ = place(s)
    study, polar, _ = fields(s, scenario, r_vec, v_vec, s["delta"])
    v, g, dv, dg = s["V"], s["gamma"], study[2], study[3]
    chain = np.stack([dv * np.sin(g) + v * dg * np.cos(g), dv * np.cos(g) - v * dg * np.sin(g)])
    err = worst(chain.T, polar[2:4].T, term_scale(s, scenario))
    assert err < 1e-12, err
    np.testing.assert_allclose(polar[[0, 1, 4]], study[[0, 1, 4]], rtol=1e-14)


@pytest.mark.parametrize("omega", [0.0, OMEGA_EARTH_RAD_S])
def test_cartesian_steered_field_is_the_acceleration_built_by_hand(omega):
    scenario = aj.Scenario(earth_rotation_rad_s=omega, density_scale=1.3)
    s = random_states(4)
    r_vec, v_vec, _, _ = place(s)
    _, _, cart = fields(s, scenario, r_vec, v_vec, s["delta"])
    r = np.linalg.norm(r_vec, axis=-1, keepdims=True)
    v_rel = v_vec - np.cross(np.array([0.0, 0.0, omega]), r_vec)  # the air turns with the Earth
    u = np.linalg.norm(v_rel, axis=-1, keepdims=True)
    m, thrust, delta = s["m"][:, None], s["thrust"][:, None], s["delta"][:, None]
    rho = np.asarray(density_kgm3(r[:, 0] - R_E, scenario))[:, None] * 1e9   # kg/km³
    area = float(VEHICLE.reference_area_m2) * 1e-6                           # km²
    drag = 0.5 * rho * area * float(VEHICLE.drag_coefficient) * u * v_rel / m
    # The thrust: v̂_rel turned by δ about k̂ = v̂_rel × r̂ (Rodrigues), i.e. toward r̂ for δ > 0.
    v_hat = v_rel / u
    k = np.cross(v_hat, r_vec / r)
    k /= np.linalg.norm(k, axis=-1, keepdims=True)
    direction = np.cos(delta) * v_hat + np.sin(delta) * np.cross(k, v_hat)
    want = -scenario.mu_km3_s2 * r_vec / r**3 - drag + thrust / m * direction
    scale = (scenario.mu_km3_s2 / r[:, 0] ** 2
             + (s["thrust"] + np.linalg.norm(drag * m, axis=-1)) / s["m"])
    assert worst(cart[4:7].T, want, scale) < 1e-12, worst(cart[4:7].T, want, scale)
    np.testing.assert_array_equal(cart[1:4].T, v_vec)
    radial = np.sum(v_rel * r_vec / r, axis=-1, keepdims=True) * r_vec / r
    ground = np.linalg.norm(v_rel - radial, axis=-1)
    np.testing.assert_allclose(cart[0], ground, rtol=1e-12)


FORMS = ["study", "polar", "cartesian", "cartesian, turning Earth"]


@pytest.mark.parametrize("form", FORMS)
def test_zero_steering_is_the_gravity_turn(form):
    omega = OMEGA_EARTH_RAD_S if "turning" in form else 0.0
    scenario = aj.Scenario(earth_rotation_rad_s=omega, downrange="round")
    s = random_states(5)
    r_vec, v_vec, _, _ = place(s)
    i = FORMS.index(form) if omega == 0.0 else 2
    steered = fields(s, scenario, r_vec, v_vec, 0.0 * s["delta"])[i]
    plain = fields(s, scenario, r_vec, v_vec, None)[i]
    if form == "study":  # γ̇ as the acceleration V γ̇
        steered[3], plain[3] = s["V"] * steered[3], s["V"] * plain[3]
    scale = term_scale(s, scenario)[None, :]
    err = float(np.max(np.abs(steered - plain) / scale))
    assert err <= 1e-15, err


@pytest.mark.parametrize("form", FORMS)
def test_mass_rate_is_the_propellant_flow_in_every_form(form):
    omega = OMEGA_EARTH_RAD_S if "turning" in form else 0.0
    scenario = aj.Scenario(earth_rotation_rad_s=omega)
    s = random_states(6)
    r_vec, v_vec, _, _ = place(s)
    i = FORMS.index(form) if omega == 0.0 else 2
    for delta in (s["delta"], None):
        np.testing.assert_array_equal(fields(s, scenario, r_vec, v_vec, delta)[i][-1], -s["mdot"])


@pytest.mark.parametrize("form", [PLANAR, CARTESIAN], ids=lambda f: f.name)
def test_a_steering_program_reaches_the_field_in_degrees_at_the_phase_time(form):
    # Knots 0° at t = 0 and 40° at t = 100 s: a phase from t0 = 20 s of τ = 50 s, at s = 0.4,
    # is at t = 40 s, δ = 16°.
    omega = OMEGA_EARTH_RAD_S if form is CARTESIAN else 0.0
    program = aj.Steering([0.0, 100.0], [0.0, 40.0])
    scenario = aj.Scenario(earth_rotation_rad_s=omega, steering=program)
    s = random_states(7, n=4)
    r_vec, v_vec, _, _ = place(s)
    tau, args = 50.0, (s["thrust"], s["mdot"], VEHICLE, scenario)
    y5 = jnp.stack([0.0 * s["r"], s["r"], s["V"], s["gamma"], s["m"]])
    want = tau * fields(s, scenario, r_vec, v_vec, np.deg2rad(16.0))[0 if form is PLANAR else 2]
    if form is PLANAR:
        got, _ = PLANAR.vector_field(0.4, (y5, 0.0 * s["r"]), (tau, *args, 20.0))
    else:
        y8 = jnp.stack([0.0 * s["r"], *r_vec.T, *v_vec.T, s["m"]])
        got = CARTESIAN.vector_field(0.4, y8, (tau, *args, 20.0))
    np.testing.assert_allclose(np.asarray(got), want, rtol=1e-13, atol=1e-13 * np.abs(want).max())
