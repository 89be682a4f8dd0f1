"""Tests of ascent_jax._orbit against SPEC §6, textbook cases and two-body invariants."""

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ascent_jax.model import (
    MU_KM3_S2,
    Conic,
    OrbitalElements,
    orbital_elements,
    state_from_elements,
)

from .helpers import central_difference, rel_err, tree_allclose

MU = MU_KM3_S2

# SPEC §6 check rows: (case, r km, V km/s, γ deg, h km²/s, a km, e as printed, rp km, ra km).
# rp/ra are None where the SPEC says not to test them (the reference row's printed rp/ra do not
# follow from its own a and e).
SPEC_ROWS = [
    ("target", 6578.14, 7.75439, 0.0, 51009.48, 6528.14, "0.0077", 6478.14, 6578.14),
    ("reference", 6580.793, 7.75276, 0.21, 51018.96, 6530.656, "0.0085", None, None),
    ("no_coast", 7068.65, 3.27162, -8.7, 22860.59, 3904.92, "0.815", 722.37, 7087.48),
    ("coast_214", 6457.17, 6.71858, -7.1, 43050.3, 5089.36, "0.2940", 3593.32, 6585.4),
]
ROW_IDS = [row[0] for row in SPEC_ROWS]


def _half_unit(printed: str) -> float:
    """Half a unit of the last printed digit of a decimal string."""
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    return 0.5 * 10.0**-decimals


# Compiled once and shared: eager dispatch compiles every primitive for every new shape, which
# would dominate the runtime of this file. Eager calls are compared with this in the jit test.
elements = jax.jit(orbital_elements)


def _elements(r, v, gamma_deg):
    return elements(r, v, math.radians(gamma_deg))


@pytest.mark.parametrize("row", SPEC_ROWS, ids=ROW_IDS)
def test_spec_row_a_h_rp_ra(row):
    _, r, v, gamma_deg, h, a, _, rp, ra = row
    el = _elements(r, v, gamma_deg)
    assert int(el.conic) == Conic.ELLIPSE
    assert rel_err(el.a_km, a) <= 1e-5
    assert rel_err(el.h_km2s, h) <= 2e-4
    if rp is not None:
        assert abs(float(el.rp_km) - rp) <= 0.5
        assert abs(float(el.ra_km) - ra) <= 0.5


# The 214 s row prints e = 0.2940, but its printed r, V and γ = -7.1° give e = 0.293949, which
# misses "0.2940 to its printed digits" by 7e-7 (the residual is 5.07e-5 against a half unit of
# 5e-5). γ is printed to 0.1° and e moves by 3.4e-4 across that rounding interval, so the row is
# consistent with the study, just not at the rounded γ: see the next test.
@pytest.mark.parametrize(
    "row",
    [
        pytest.param(
            row,
            marks=pytest.mark.xfail(
                strict=True, reason="printed γ rounding: e = 0.293949 vs printed 0.2940"
            ),
        )
        if row[0] == "coast_214"
        else row
        for row in SPEC_ROWS
    ],
    ids=ROW_IDS,
)
def test_spec_row_e_at_printed_gamma(row):
    _, r, v, gamma_deg, _, _, e_printed, _, _ = row
    el = _elements(r, v, gamma_deg)
    assert abs(float(el.e) - float(e_printed)) <= _half_unit(e_printed)


@pytest.mark.parametrize("row", SPEC_ROWS, ids=ROW_IDS)
def test_spec_row_e_at_gamma_implied_by_h(row):
    # h is printed to 6–7 significant digits, γ only to 0.1° (0.01° for the reference row): the
    # γ that reproduces the printed h, kept inside the printed γ's rounding interval, pins the
    # study's unrounded γ far better than its printed value does.
    _, r, v, gamma_deg, h, _, e_printed, _, _ = row
    gamma_step = 0.01 if gamma_deg == 0.21 else 0.1
    cos_g = min(h / (r * v), 1.0)
    gamma_h = math.copysign(math.degrees(math.acos(cos_g)), gamma_deg)
    gamma_h = min(max(gamma_h, gamma_deg - gamma_step / 2), gamma_deg + gamma_step / 2)
    el = _elements(r, v, gamma_h)
    assert abs(float(el.e) - float(e_printed)) <= _half_unit(e_printed)


def test_spec_target_apocentre_injection():
    # SPEC §9: injection at apocentre, so ra is the injection radius itself.
    el = _elements(6578.14, 7.75439, 0.0)
    assert abs(float(el.ra_km) - 6578.14) <= 1e-6
    assert abs(float(el.rp_km) - (6578.14 - 100.0)) <= 0.5


# ---------------------------------------------------------------------------- textbook cases


def test_circular_orbit():
    r = 6578.14
    el = elements(r, math.sqrt(MU / r), 0.0)
    assert int(el.conic) == Conic.ELLIPSE
    assert abs(float(el.e)) <= 1e-12
    for value in (el.a_km, el.rp_km, el.ra_km):
        assert rel_err(value, r) <= 1e-12
    assert rel_err(el.energy_km2s2, -MU / (2 * r)) <= 1e-12


def test_escape_speed_is_parabola():
    r = 7000.0
    for gamma in (0.0, 0.4, -1.0):
        el = elements(r, math.sqrt(2 * MU / r), gamma)
        assert int(el.conic) == Conic.PARABOLA
        assert float(el.a_km) == math.inf
        assert float(el.ra_km) == math.inf
        assert abs(float(el.e) - 1.0) <= 1e-12
        h = r * math.sqrt(2 * MU / r) * math.cos(gamma)
        assert rel_err(el.rp_km, h**2 / (2 * MU)) <= 1e-12


def test_hyperbola_matches_vis_viva():
    r, v, gamma = 7000.0, 12.0, 0.3
    el = elements(r, v, gamma)
    a = 1.0 / (2.0 / r - v**2 / MU)  # the SPEC's formula, negative here
    h = r * v * math.cos(gamma)
    e = math.sqrt(1.0 - h**2 / (MU * a))
    assert int(el.conic) == Conic.HYPERBOLA
    assert float(el.a_km) < 0 and float(el.e) > 1
    assert rel_err(el.a_km, a) <= 1e-12
    assert rel_err(el.e, e) <= 1e-12
    assert rel_err(el.rp_km, a * (1 - e)) <= 1e-12  # a < 0 and e > 1: a(1 − e) > 0
    assert float(el.ra_km) == math.inf


@pytest.mark.parametrize("gamma", [math.pi / 2, -math.pi / 2])
@pytest.mark.parametrize("v", [0.0, 3.0, math.sqrt(2 * MU / 6578.14), 15.0])
def test_vertical_is_rectilinear_and_finite(gamma, v):
    r = 6578.14
    el = elements(r, v, gamma)
    assert int(el.conic) == Conic.RECTILINEAR
    assert abs(float(el.e) - 1.0) <= 1e-12
    assert abs(float(el.rp_km)) <= 1e-9
    energy = v**2 / 2 - MU / r
    # Absolute, on the scale of μ/r: at escape speed ε is 0 up to rounding.
    assert abs(float(el.energy_km2s2) - energy) <= 1e-12 * MU / r
    for leaf in (el.e, el.h_km2s, el.energy_km2s2, el.rp_km):
        assert np.isfinite(float(leaf))
    if energy < -1e-9:
        # A vertical shot stops at r_max = μ/(−ε) = 2a.
        assert rel_err(el.ra_km, MU / -energy) <= 1e-12
        assert rel_err(el.a_km, MU / (-2 * energy)) <= 1e-12
    else:
        assert float(el.ra_km) == math.inf
        assert not np.isnan(float(el.a_km))


def test_vallado_example():
    # Vallado, "Fundamentals of Astrodynamics and Applications", 4th ed., Example 2-5 (RV2COE):
    # r = (6524.834, 6862.875, 6448.296) km, v = (4.901327, 5.533756, -1.976341) km/s give
    # p = 11067.790 km, a = 36127.343 km, e = 0.832853, ν = 92.335°, with μ = 398600.4418.
    r_vec = np.array([6524.834, 6862.875, 6448.296])
    v_vec = np.array([4.901327, 5.533756, -1.976341])
    r, v = np.linalg.norm(r_vec), np.linalg.norm(v_vec)
    gamma = math.asin(float(r_vec @ v_vec) / (r * v))
    el = elements(r, v, gamma)
    assert int(el.conic) == Conic.ELLIPSE
    # The inputs are printed to 1e-3 km and 1e-6 km/s; on this eccentric orbit that rounding
    # alone moves a by ~8e-7 and p by ~5e-7 relative (the exact values are a = 36127.3376,
    # p = 11067.7983), so 1e-6 is as close as the printed example can be held.
    assert rel_err(el.a_km, 36127.343) <= 1e-6
    assert abs(float(el.e) - 0.832853) <= 1e-6
    assert rel_err(el.h_km2s**2 / MU, 11067.790) <= 1e-6
    # And back: the state at the printed a, e, ν has the example's r and V (to the printed ν).
    r2, v2, gamma2 = states(36127.343, 0.832853, math.radians(92.335))
    assert rel_err(r2, r) <= 1e-5
    assert rel_err(v2, v) <= 1e-5
    assert abs(float(gamma2) - gamma) <= 1e-4


# ------------------------------------------------------------------------ inverse and invariants

states = jax.jit(state_from_elements)
_round_trip_elements = jax.jit(lambda a, e, nu: orbital_elements(*state_from_elements(a, e, nu)))


@settings(max_examples=100, deadline=None)
@given(
    a=st.floats(6400.0, 40000.0),
    e=st.one_of(st.just(0.0), st.floats(0.0, 0.9)),
    nu=st.floats(-math.pi, math.pi),
)
def test_round_trip(a, e, nu):
    el = _round_trip_elements(a, e, nu)
    assert int(el.conic) == Conic.ELLIPSE
    assert rel_err(el.a_km, a) <= 1e-10
    # e is compared absolutely: relative error is meaningless as e → 0.
    assert abs(float(el.e) - e) <= 1e-10
    assert rel_err(el.rp_km, a * (1 - e)) <= 1e-10
    assert rel_err(el.ra_km, a * (1 + e)) <= 1e-10


@pytest.mark.parametrize("a, e", [(7000.0, 0.0), (8000.0, 0.3), (26600.0, 0.74), (-9000.0, 1.8)])
def test_kepler_invariants(a, e):
    nu_max = math.acos(-1 / e) - 0.1 if e > 1 else math.pi
    nu = jnp.linspace(-nu_max, nu_max, 13)
    r, v, gamma = states(a, e, nu)
    el = elements(r, v, gamma)
    h0 = math.sqrt(MU * a * (1 - e**2))
    assert rel_err(el.h_km2s, jnp.full_like(nu, h0)) <= 1e-12
    assert rel_err(el.energy_km2s2, jnp.full_like(nu, -MU / (2 * a))) <= 1e-12
    # And the state itself obeys vis-viva and r = p/(1 + e cos ν).
    assert rel_err(v**2, MU * (2 / r - 1 / a)) <= 1e-12
    assert rel_err(r, a * (1 - e**2) / (1 + e * jnp.cos(nu))) <= 1e-12
    expected = Conic.HYPERBOLA if e > 1 else Conic.ELLIPSE
    assert np.all(np.asarray(el.conic) == expected)


def test_flight_path_angle_sign():
    # Climbing from periapsis to apoapsis: γ > 0; descending: γ < 0; zero at the apsides.
    _, _, g = states(8000.0, 0.3, jnp.array([0.0, 1.0, math.pi, -1.0]))
    g = np.asarray(g)
    assert g[0] == 0.0 and g[1] > 0 and abs(g[2]) <= 1e-15 and g[3] < 0


# ------------------------------------------------------------------------------- gradients

FIELDS = ("a_km", "e", "rp_km", "ra_km")
# Natural scale of each input (km, km/s, rad): finite-difference steps and absolute floors.
_X_SCALE = (6500.0, 7.0, 1.0)

ELLIPTIC_STATES = [
    (7068.65, 3.27162, math.radians(-8.7)),  # SPEC no-coast row, e = 0.815
    (6457.17, 6.71858, math.radians(-7.1)),  # SPEC coast-214 row, e = 0.294
    (8116.16, 4.74713, math.radians(26.9)),  # SPEC Table 6, coast 10 s, e = 0.66
    (7000.0, 8.2, math.radians(3.0)),  # e ≈ 0.14, climbing
]


@functools.cache
def _field_fn(name):
    return jax.jit(lambda x: getattr(orbital_elements(x[0], x[1], x[2]), name))


@functools.cache
def _field_grad(name):
    return jax.jit(jax.grad(_field_fn(name)))


@pytest.mark.parametrize("state", ELLIPTIC_STATES)
@pytest.mark.parametrize("name", FIELDS)
def test_gradients_match_central_differences(name, state):
    f = _field_fn(name)
    x0 = jnp.array(state)
    grad = np.asarray(_field_grad(name)(x0))
    f0 = abs(float(f(x0)))
    for i, scale in enumerate(_X_SCALE):
        unit = jnp.zeros(3).at[i].set(1.0)
        step = 1e-6 * scale
        fd = float(central_difference(lambda t, unit=unit: f(x0 + t * unit), 0.0, step))
        # Relative 1e-6, with an absolute floor for derivatives that vanish (∂a/∂γ = 0): the
        # rounding noise of the difference itself, ~1e-16·|f|/step, is far below this floor.
        atol = 1e-9 * f0 / scale
        assert abs(grad[i] - fd) <= 1e-6 * abs(fd) + atol, (name, i, grad[i], fd)


_SPECIAL_STATES = {
    "circular_exact": (MU, 1.0, 0.0),  # r v²/μ = 1 exactly: e = 0 to the bit
    "circular": (6578.14, math.sqrt(MU / 6578.14), 0.0),
    "parabolic": (7000.0, math.sqrt(2 * MU / 7000.0), 0.3),
    "hyperbolic": (7000.0, 12.0, 0.3),
    "rectilinear_up": (6578.14, 3.0, math.pi / 2),
    "rectilinear_escape": (6578.14, 15.0, -math.pi / 2),
    "at_rest": (6578.14, 0.0, math.pi / 2),
}


@pytest.mark.parametrize("state", list(_SPECIAL_STATES.values()), ids=list(_SPECIAL_STATES))
@pytest.mark.parametrize("name", FIELDS + ("h_km2s", "energy_km2s2"))
def test_gradients_finite_in_every_branch(name, state):
    grad = _field_grad(name)(jnp.array(state))
    assert np.all(np.isfinite(np.asarray(grad))), grad


def test_exact_circle_is_e_zero_with_zero_subgradient():
    # With μ = r = V = 1 every operation is exact in any evaluation order, so e_vec = 0 to the bit
    # even under jit and the masked branch of the square root is what is differentiated.
    f = jax.jit(lambda x: orbital_elements(x[0], x[1], x[2], mu=1.0).e)
    x = jnp.array([1.0, 1.0, 0.0])
    assert float(f(x)) == 0.0
    assert np.all(np.asarray(jax.jit(jax.grad(f))(x)) == 0.0)


# ----------------------------------------------------------------------------- jit and vmap


def _batch():
    rows = np.array([[row[1], row[2], math.radians(row[3])] for row in SPEC_ROWS])
    extra = np.array([v for v in _SPECIAL_STATES.values()])
    return jnp.asarray(np.concatenate([rows, extra]))


def test_jit_and_vmap_match_scalar_calls():
    x = _batch()
    scalar = [orbital_elements(*row) for row in x]
    stacked = jax.tree_util.tree_map(lambda *leaves: jnp.stack(leaves), *scalar)
    broadcast = elements(x[:, 0], x[:, 1], x[:, 2])
    jit_vmapped = jax.jit(jax.vmap(orbital_elements))(x[:, 0], x[:, 1], x[:, 2])
    jit_scalar = [elements(*row) for row in x]
    # Compiled code may fuse and reorder floating-point operations, so agreement is to rounding:
    # relative for the nonzero values, absolute (1e-12 in km, km/s units) for those that are 0 up
    # to rounding (e of a circle, ε of a parabola).
    for result in (broadcast, jit_vmapped):
        assert isinstance(result, OrbitalElements)
        assert tree_allclose(result, stacked, rtol=1e-13, atol=1e-12)
    for a, b in zip(jit_scalar, scalar, strict=True):
        assert tree_allclose(a, b, rtol=1e-13, atol=1e-12)


def test_broadcasting_over_leading_shape():
    r = jnp.full((2, 3), 7000.0)
    v = jnp.linspace(6.0, 12.0, 3)
    el = elements(r, v, 0.1)
    for leaf in jax.tree_util.tree_leaves(el):
        assert leaf.shape == (2, 3)
    assert el.conic.dtype == jnp.int32
    assert el.a_km.dtype == jnp.float64


def test_state_from_elements_jit_vmap():
    a = jnp.array([7000.0, 9000.0, -9000.0])
    e = jnp.array([0.0, 0.5, 1.5])
    nu = jnp.array([0.3, -2.0, 1.0])
    scalar = [states(*args) for args in zip(a, e, nu, strict=True)]
    stacked = jax.tree_util.tree_map(lambda *leaves: jnp.stack(leaves), *scalar)
    assert tree_allclose(states(a, e, nu), stacked, rtol=1e-13, atol=1e-15)
    assert tree_allclose(jax.jit(jax.vmap(state_from_elements))(a, e, nu), stacked, rtol=1e-13)
