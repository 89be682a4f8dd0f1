"""Tests of the atmosphere models against independent implementations and the 1976 tables."""

import math

import ambiance
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ascent_jax.model import ExponentialAtmosphere, USStandardAtmosphere1976
from ascent_jax.model import _atmosphere as atm

from .helpers import central_difference, rel_err

US76 = USStandardAtmosphere1976()
# Jitted once and reused: eager dispatch of the many small ops would dominate the runtime.
RHO = jax.jit(US76)
P = jax.jit(US76.pressure_Pa)
T = jax.jit(US76.temperature_K)
TM = jax.jit(US76.molecular_temperature_K)
DRHO = jax.jit(jax.grad(US76))
R0 = 6356.766

# Geometric altitudes (km) of the layer bases 11, 20, 32, 47, 51, 71 km' and of 86 km.
BOUNDARIES_KM = [R0 * hp / (R0 - hp) for hp in (11.0, 20.0, 32.0, 47.0, 51.0, 71.0)] + [86.0]


def _np(x):
    return np.asarray(x, dtype=np.float64)


# ----------------------------------------------------------------------------- US 1976


def test_base_pressures_match_published_1976_values():
    # The standard's Table 4 lists the base pressures to 7 significant figures; ours are
    # integrated from the hydrostatic equation, so this checks that integration.
    published = [101325.0, 22632.06, 5474.889, 868.0187, 110.9063, 66.93887, 3.956420]
    assert rel_err(atm._P_BASE, np.array(published)) < 1e-6
    assert np.allclose(atm._T_BASE, [288.15, 216.65, 216.65, 228.65, 270.65, 270.65, 214.65])


def test_us76_against_ambiance():
    # ambiance implements ICAO 1993 (identical to US 1976 below 80 km) with the ICAO
    # R = 287.05287 J/(kg K) and base pressures rounded to 6 figures, which alone shifts
    # p and rho by up to 9e-6 (measured max: rho 8.4e-6, p 9.1e-6, T 4.4e-16).
    z = np.linspace(-5.0, 81.0, 1721)
    ref = ambiance.Atmosphere(z * 1e3)
    assert rel_err(RHO(z), ref.density) < 2e-5
    assert rel_err(P(z), ref.pressure) < 2e-5
    assert rel_err(TM(z), ref.temperature) < 1e-12
    below_80 = z <= 80.0
    assert rel_err(T(z[below_80]), ref.temperature[below_80]) < 1e-12


def test_us76_against_ussa1976_below_86km():
    ussa1976 = pytest.importorskip("ussa1976")
    # ussa1976 derives M0 from its species mixture (28.96442528 instead of the defined
    # 28.9644), which shifts p and rho by up to 1.1e-5 at 86 km (measured max: rho 1.0e-5,
    # p 1.1e-5). It reports the molecular-scale temperature below 86 km.
    z = np.linspace(0.0, 86.0, 861)
    ds = ussa1976.compute(z=z * 1e3, variables=["rho", "t", "p"])
    assert rel_err(RHO(z), ds["rho"].values) < 2e-5
    assert rel_err(P(z), ds["p"].values) < 2e-5
    assert rel_err(TM(z), ds["t"].values) < 1e-12


def test_us76_kinetic_temperature_80_to_86km():
    # Kinetic T = T_M M/M0 with the standard's M/M0 (Table 8); 186.8673 K at 86 km.
    z = np.array([80.0, 81.0, 83.5, 85.0, 86.0])
    ratio = np.array([1.0, 0.999989, 0.999829, 0.999694, 186.8673 / _np(TM(86.0))])
    assert rel_err(T(z), _np(TM(z)) * ratio) < 1e-12
    assert abs(float(T(86.0)) - 186.8673) < 1e-9


def test_us76_upper_temperature_against_ussa1976():
    ussa1976 = pytest.importorskip("ussa1976")
    # Both implement the standard's analytic kinetic temperature above 86 km (measured 4e-16).
    z = np.linspace(86.001, 1000.0, 900)
    ds = ussa1976.compute(z=z * 1e3, variables=["t"])
    assert rel_err(T(z), ds["t"].values) < 1e-10


def test_us76_upper_hits_1976_table_values():
    # Published 1976 values (the knots of the continuation) are reproduced to round-off.
    z = atm._Z_UP_RHO[1:]
    assert rel_err(RHO(z), atm._RHO_UP[1:]) < 1e-12
    assert rel_err(P(atm._Z_UP_P[1:]), atm._P_UP[1:]) < 1e-12
    # 86 km: the lower model's own value agrees with the table's 6.958e-6 and 0.37338 Pa.
    assert abs(float(RHO(86.0)) / 6.958e-6 - 1.0) < 1e-4
    assert abs(float(P(86.0)) / 0.37338 - 1.0) < 1e-4


def test_us76_upper_against_ussa1976():
    ussa1976 = pytest.importorskip("ussa1976")
    # Above 86 km ussa1976 solves the species diffusion itself and departs from the printed
    # 1976 tables by up to ~7 % (e.g. 300 km: 2.019e-11 vs table 1.916e-11), so this only
    # bounds the total discrepancy (measured max: rho 6.4 %, p 6.4 %).
    z = np.linspace(86.0, 1000.0, 915)
    ds = ussa1976.compute(z=z * 1e3, variables=["rho", "p"])
    assert rel_err(RHO(z), ds["rho"].values) < 0.08
    assert rel_err(P(z), ds["p"].values) < 0.08


@pytest.mark.parametrize(
    "var, knots, model, tol_all, tol_150",
    [
        ("rho", atm._Z_UP_RHO, US76, 0.015, 0.012),
        ("p", atm._Z_UP_P, US76.pressure_Pa, 0.015, 0.007),
    ],
)
def test_upper_interpolation_error_on_a_smooth_profile(var, knots, model, tol_all, tol_150):
    ussa1976 = pytest.importorskip("ussa1976")
    # The interpolation error alone: put ussa1976's (smooth) profile on the same knots and
    # interpolate it as the model does. Measured max: rho 1.2 % (near 107 km), 0.94 % above
    # 150 km; p 1.1 % (near 96 km), 0.51 % above 150 km.
    y = np.log(ussa1976.compute(z=knots * 1e3, variables=[var])[var].values)
    z = np.linspace(86.0, 1000.0, 1829)
    ref = ussa1976.compute(z=z * 1e3, variables=[var])[var].values
    slope0 = float(jax.jit(jax.grad(lambda h: jnp.log(model(h))))(86.0))
    d = atm._pchip_slopes(knots, y, slope0)
    interp = jax.jit(lambda zz: atm._hermite(knots, y, d, zz))
    err = np.abs(np.exp(_np(interp(jnp.asarray(z)))) / ref - 1.0)
    assert err.max() < tol_all
    assert err[z >= 150.0].max() < tol_150


def test_us76_continuity_at_boundaries():
    for zb in BOUNDARIES_KM:
        for f in (RHO, P, T):
            below, at, above = _np(f(jnp.array([zb - 1e-9, zb, zb + 1e-9])))
            assert abs(above / below - 1.0) < 1e-9, (zb, f)
            assert abs(at / below - 1.0) < 1e-9, (zb, f)
    # Log slope of rho is continuous at 86 km (the continuation starts C1).
    dlog = jax.jit(jax.grad(lambda h: jnp.log(US76(h))))
    assert abs(float(dlog(86.0 - 1e-9)) / float(dlog(86.0 + 1e-9)) - 1.0) < 1e-6


def test_us76_monotone_positive():
    z = jnp.linspace(-5.0, 1500.0, 30001)
    rho = _np(RHO(z))
    p = _np(P(z))
    assert np.all(rho > 0.0) and np.all(p > 0.0)
    assert np.all(np.diff(rho) < 0.0)
    assert np.all(np.diff(p) < 0.0)
    # The clamp keeps values finite far underground.
    assert np.isfinite(float(RHO(-50.0))) and float(RHO(-50.0)) == float(RHO(-5.0))


@pytest.mark.parametrize("h", [0.0, 5.0, 15.0, 25.0, 40.0, 49.0, 60.0, 78.0, 85.9, 95.0, 150.0])
def test_us76_gradient_vs_finite_difference(h):
    # 15 and 49 km lie inside isothermal layers. Step 1e-4 km: truncation ~1e-9 relative.
    grad = float(DRHO(h))
    fd = float(central_difference(RHO, jnp.asarray(h), 1e-4))
    assert abs(grad / fd - 1.0) < 1e-6


def test_us76_gradient_finite_everywhere():
    z = jnp.concatenate([jnp.linspace(-10.0, 1200.0, 24201), jnp.array(BOUNDARIES_KM)])
    z = jnp.concatenate([z, jnp.array([-5.0, 91.0, 110.0, 120.0, 1000.0])])
    for f in (US76, US76.pressure_Pa, US76.temperature_K):
        g = _np(jax.jit(jax.vmap(jax.grad(f)))(z))
        assert np.all(np.isfinite(g))
    g_rho = _np(jax.jit(jax.vmap(jax.grad(US76)))(z))
    assert np.all(g_rho[z > -5.0] < 0.0)


def test_us76_jit_vmap_shapes():
    z = jnp.linspace(0.0, 200.0, 12).reshape(3, 4)
    out = jax.jit(US76)(z)
    assert out.shape == (3, 4) and out.dtype == jnp.float64
    assert rel_err(jax.jit(jax.vmap(US76))(z.ravel()), out.ravel()) < 1e-13
    assert RHO(10.0).shape == ()


# ------------------------------------------------------------------------- exponential


def test_exponential_value_and_gradient():
    m = ExponentialAtmosphere()
    h = jnp.array([0.0, 7.2, 30.0, 120.0])
    expected = 1.225 * np.exp(-_np(h) / 7.2)
    assert rel_err(m(h), expected) < 1e-14
    assert rel_err(jax.vmap(jax.grad(m))(h), -expected / 7.2) < 1e-14
    # Underground: clamped at -5 km, so still finite and bounded by rho0 e^(5/H).
    assert float(m(-1000.0)) == pytest.approx(1.225 * math.exp(5.0 / 7.2), rel=1e-14)


def test_exponential_parameter_gradient():
    h = 12.0

    def rho(params):
        return ExponentialAtmosphere(*params)(h)

    g_rho0, g_H = jax.grad(rho)((jnp.asarray(1.2), jnp.asarray(8.0)))
    expected = math.exp(-h / 8.0)
    assert float(g_rho0) == pytest.approx(expected, rel=1e-14)
    assert float(g_H) == pytest.approx(1.2 * expected * h / 64.0, rel=1e-14)


def test_exponential_jit_vmap_over_parameters():
    h = jnp.linspace(0.0, 50.0, 5)

    @jax.jit
    @jax.vmap
    def batch(H):
        return ExponentialAtmosphere(1.225, H)(h)

    H = jnp.array([6.0, 7.2, 8.5])
    out = batch(H)
    assert out.shape == (3, 5)
    assert rel_err(out, 1.225 * np.exp(-_np(h)[None, :] / _np(H)[:, None])) < 1e-14
    assert eqx.filter_jit(lambda m, x: m(x))(ExponentialAtmosphere(), 3.0).dtype == jnp.float64


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"scale_height_km": -1.0}, "scale_height_km"),
        ({"scale_height_km": 0.0}, "scale_height_km"),
        ({"rho0_kgm3": -0.5}, "rho0_kgm3"),
        ({"rho0_kgm3": float("nan")}, "rho0_kgm3"),
        ({"scale_height_km": np.array([7.0, -2.0])}, "scale_height_km"),
    ],
)
def test_exponential_bad_parameters(kwargs, field):
    with pytest.raises(ValueError, match=field) as info:
        ExponentialAtmosphere(**kwargs)
    assert "valid range (0, inf)" in str(info.value)


def test_exponential_message_names_value():
    with pytest.raises(ValueError, match=r"scale_height_km = -1\.0 is outside the valid range"):
        ExponentialAtmosphere(scale_height_km=-1.0)
