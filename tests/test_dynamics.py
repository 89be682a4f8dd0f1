"""The two coordinate forms of the equations of motion against each other, by the chain rule.

`fly` integrates (x, r, V, γ, m); the batched engine integrates (x, r, v_r, v_t, m) with
v_r = V sin γ, v_t = V cos γ. Both call the same `specific_forces`; their kinematics must be the
same ODE: d/dt (V sin γ) = V̇ sin γ + V γ̇ cos γ and d/dt (V cos γ) = V̇ cos γ − V γ̇ sin γ.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.model import equations_of_motion, polar_equations_of_motion

VEHICLE = aj.Vehicle.from_shares(warn=False)


def random_states(n, seed):
    rng = np.random.default_rng(seed)
    return np.stack([
        rng.uniform(0.0, 3000.0, n),                       # x, km
        aj.R_EARTH_KM + rng.uniform(-0.001, 400.0, n),     # r, km (from the impact level up)
        10 ** rng.uniform(-3.0, np.log10(9.0), n),         # V, km/s (1 m/s .. 9 km/s)
        rng.uniform(-0.5 * np.pi, 0.5 * np.pi, n),         # γ, rad
        rng.uniform(50.0, 12_800.0, n),                    # m, kg
    ], axis=-1), rng.uniform(0.0, 2000.0, n), rng.uniform(0.0, 700.0, n)


def polar_from_speed_angle(y, dy):
    """The chain rule: (ẋ, ṙ, v̇_r, v̇_t, ṁ) from the (V, γ) form's rates."""
    _, _, v, g, _ = y
    _, _, dv, dg, _ = dy
    return (dy[0], dy[1], dv * jnp.sin(g) + v * dg * jnp.cos(g),
            dv * jnp.cos(g) - v * dg * jnp.sin(g), dy[4])


@pytest.mark.parametrize("downrange", ["flat", "round"])
@pytest.mark.parametrize("atmosphere", ["exponential", "us1976"])
def test_polar_and_speed_angle_fields_agree_to_1e12(downrange, atmosphere):
    atm = aj.ExponentialAtmosphere() if atmosphere == "exponential" else \
        aj.USStandardAtmosphere1976()
    scenario = aj.Scenario(downrange=downrange, atmosphere=atm, density_scale=1.3)
    ys, thrust, mdot = random_states(2000, seed=7 if downrange == "flat" else 8)

    def both(y, t, md):
        dy = equations_of_motion(y, t, md, VEHICLE, scenario)
        polar = (y[0], y[1], y[2] * jnp.sin(y[3]), y[2] * jnp.cos(y[3]), y[4])
        return (jnp.stack(polar_from_speed_angle(y, dy)),
                jnp.stack(polar_equations_of_motion(polar, t, md, VEHICLE, scenario)))

    want, got = jax.jit(jax.vmap(both))(jnp.asarray(ys), jnp.asarray(thrust), jnp.asarray(mdot))
    # Relative to the size of each rate's terms: |V̇|, V|γ̇| and the rates themselves.
    scale = np.maximum(np.abs(np.asarray(want)), np.abs(np.asarray(got)))
    scale[:, 2:4] = np.maximum(scale[:, 2:4], np.max(scale[:, 2:4], axis=1, keepdims=True))
    err = np.abs(np.asarray(got) - np.asarray(want)) / np.maximum(scale, 1e-300)
    assert err.max() < 1e-12, err.max()


def test_density_scale_multiplies_the_drag():
    base = aj.Scenario()
    scaled = aj.Scenario(density_scale=1.7)
    d0 = aj.drag_kN(30.0, 1.5, VEHICLE, base)
    d1 = aj.drag_kN(30.0, 1.5, VEHICLE, scaled)
    assert float(d1 / d0) == pytest.approx(1.7, rel=1e-15)
    # D = ½ ρ V² S C_D with ρ in kg/km³ and S in km²: an independent evaluation.
    rho = 1.225 * np.exp(-30.0 / 7.2) * 1e9
    want = 0.5 * rho * 1.5**2 * (np.pi * 0.55**2 / 4 * 1e-6) * 0.5
    assert float(d0) == pytest.approx(want, rel=1e-14)
