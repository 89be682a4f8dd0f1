"""The flight simulator against independent truth: rocket equation, Kepler invariants, scipy."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ascent_jax import Design, Scenario, Status, Vehicle, fly
from ascent_jax.model import V_FLOOR_KMS

from .helpers import central_difference, fly_tight, tree_allclose

G0 = 9.80665e-3  # km/s², SPEC §1
MU = 398600.4418
RE = 6378.14

STUDY = dict(isp_s=[263.0, 230.0, 260.0], mdot_kgs=[380.228, 625.961, 120.0])  # 1D 2B 3C
VEHICLE = Vehicle.from_shares(warn=False)


def study_design(c1=0.0, c2=0.0):
    return Design(coast_s=[c1, c2], **STUDY)


def test_rocket_equation_per_stage_in_vacuum_without_gravity():
    # With S = 0 and μ = 0, V̇ = T/m exactly: ΔV = g0 Isp ln(m0/mf) per stage.
    vehicle = Vehicle(VEHICLE.propellant_kg, VEHICLE.structure_kg, 50.0, reference_area_m2=0.0)
    scenario = Scenario(mu_km3_s2=0.0, t_final_s=200.0)
    design = study_design(5.0, 7.0)
    flight = fly_tight(design, vehicle, scenario)
    assert flight.status == Status.OK
    v = np.asarray(flight.phase_end.V_kms)
    m_start = np.asarray(vehicle.sub_rocket_mass_kg)
    m_end = m_start - np.asarray(vehicle.propellant_kg)
    v_start = np.array([0.01, v[1], v[3]])
    expected = G0 * np.asarray(design.isp_s) * np.log(m_start / m_end)
    got = v[[0, 2, 4]] - v_start
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    # Coasts keep V unchanged without gravity and drag.
    np.testing.assert_allclose(v[[1, 3, 5]], v[[0, 2, 4]], rtol=1e-12)
    np.testing.assert_allclose(np.asarray(flight.phase_end.m_kg)[[0, 2, 4]], m_end, rtol=1e-12)


def test_vacuum_coast_conserves_energy_and_angular_momentum():
    vehicle = Vehicle(VEHICLE.propellant_kg, VEHICLE.structure_kg, 50.0, reference_area_m2=0.0)
    flight = fly_tight(study_design(120.0, 30.0), vehicle, Scenario())
    assert flight.status == Status.OK
    s = flight.phase_end
    energy = np.asarray(s.V_kms**2 / 2 - MU / s.r_km)
    h = np.asarray(s.r_km * s.V_kms * jnp.cos(s.gamma_rad))
    # Coast 1 runs from the end of phase 0 to the end of phase 1, and so on.
    for start, end in [(0, 1), (2, 3), (4, 5)]:
        assert abs(energy[end] - energy[start]) <= 1e-10 * abs(energy[start])
        assert abs(h[end] - h[start]) <= 1e-10 * abs(h[start])


# ---------------------------------------------------------------------------------------------
# Independent reference: scipy DOP853 on a vector field written here from SPEC §4, not the
# library's.


def _scipy_rhs(thrust, mdot, area_m2, cd):
    def rhs(t, y):
        x, r, v, gam, m = y
        rho = 1.225 * np.exp(-(r - RE) / 7.2) * 1e9  # kg/km³
        drag = 0.5 * rho * v * v * area_m2 * 1e-6 * cd
        g = MU / r**2
        return [
            v * np.cos(gam),
            v * np.sin(gam),
            (thrust - drag) / m - g * np.sin(gam),
            (v / r - g / v) * np.cos(gam),
            -mdot,
        ]

    return rhs


def scipy_flight(isp, mdot, coasts, t_final=555.0, v0=0.01, gamma0_deg=70.0):
    mp = [9318.4, 768.0, 113.6]
    mc = [2329.6, 192.0, 28.4]
    y = np.array([0.0, RE, v0, np.deg2rad(gamma0_deg), 12800.0])
    area, cd = np.pi * 0.55**2 / 4, 0.5
    t = 0.0
    for n in range(3):
        tb = mp[n] / mdot[n]
        phases = [(tb, isp[n] * mdot[n] * G0, mdot[n])]
        coast = coasts[n] if n < 2 else max(t_final - (t + tb), 0.0)
        phases.append((coast, 0.0, 0.0))
        for k, (dur, thrust, md) in enumerate(phases):
            if dur > 0:
                sol = solve_ivp(_scipy_rhs(thrust, md, area, cd), (t, t + dur), y,
                                method="DOP853", rtol=1e-13, atol=1e-12)
                assert sol.success
                y = sol.y[:, -1]
            t += dur
            if k == 0:
                y = y.copy()
                y[4] -= mc[n]
    return y


@pytest.mark.parametrize(
    "isp, mdot, coasts",
    [
        (STUDY["isp_s"], STUDY["mdot_kgs"], (0.0, 0.0)),
        (STUDY["isp_s"], STUDY["mdot_kgs"], (214.0, 0.0)),
        ([286.0, 285.0, 310.0], [573.213, 173.613, 99.668], (60.0, 25.0)),  # 1E 2H 3H
    ],
)
def test_matches_scipy_dop853(isp, mdot, coasts):
    flight = fly_tight(Design(isp, mdot, coasts), VEHICLE, Scenario())
    assert flight.status == Status.OK
    ref = scipy_flight(isp, mdot, coasts)
    got = np.array([flight.final.r_km, flight.final.V_kms, flight.final.gamma_rad])
    np.testing.assert_allclose(got, ref[1:4], rtol=1e-7)
    np.testing.assert_allclose(flight.final.x_km, ref[0], rtol=1e-7)
    np.testing.assert_allclose(flight.final.m_kg, ref[4], rtol=1e-12)


# ---------------------------------------------------------------------------------------------
# Gradients against central finite differences.


@pytest.mark.parametrize("coasts", [(150.0, 10.0), (214.0, 3.0)])
def test_gradient_of_perigee_matches_finite_differences(coasts):
    def rp(params):
        isp, mdot, coast = params
        return fly(Design(isp, mdot, coast), VEHICLE, Scenario(), rtol=1e-13, atol=1e-13
                   ).orbit.rp_km

    rp_jit = jax.jit(rp)
    p0 = (jnp.asarray(STUDY["isp_s"]), jnp.asarray(STUDY["mdot_kgs"]), jnp.asarray(coasts))
    grad = jax.jit(jax.grad(rp))(p0)
    # Relative steps of 1e-5 keep truncation (h²) and solver noise (rtol/h) below 1e-7.
    for leaf in range(3):
        for i in range(p0[leaf].shape[0]):
            x0 = float(p0[leaf][i])
            h = 1e-5 * max(abs(x0), 1.0)

            def f(x, leaf=leaf, i=i):
                p = list(p0)
                p[leaf] = p0[leaf].at[i].set(x)
                return float(rp_jit(tuple(p)))

            fd = central_difference(f, x0, h)
            g = float(grad[leaf][i])
            assert abs(g - fd) <= 1e-5 * max(abs(fd), 1e-3), (leaf, i, g, fd)


@pytest.mark.slow
def test_forward_mode_matches_reverse_mode():
    def ra(coast):
        return fly(Design(STUDY["isp_s"], STUDY["mdot_kgs"], coast), VEHICLE,
                   adjoint=diffrax.ForwardMode()).orbit.ra_km

    c0 = jnp.array([100.0, 5.0])
    jf = jax.jit(jax.jacfwd(ra))(c0)

    def ra_rev(coast):
        return fly(Design(STUDY["isp_s"], STUDY["mdot_kgs"], coast), VEHICLE).orbit.ra_km

    jr = jax.jit(jax.grad(ra_rev))(c0)
    np.testing.assert_allclose(jf, jr, rtol=1e-8)


# ---------------------------------------------------------------------------------------------
# Failures are statuses, never NaN.


def _all_finite(tree):
    return all(bool(jnp.all(jnp.isfinite(x))) for x in jax.tree_util.tree_leaves(tree)
               if jnp.issubdtype(jnp.asarray(x).dtype, jnp.floating))


@pytest.mark.slow
def test_underpowered_stage_one_impacts_without_nan():
    # 1C: 56 kN against a 125.5 kN liftoff weight.
    design = Design([253.0, 230.0, 260.0], [22.71, 625.961, 120.0])
    flight = fly(design, VEHICLE, n_save=64)
    assert flight.status == Status.IMPACT
    assert 0.0 < float(flight.t_s) < 20.0
    assert abs(float(flight.final.altitude_km)) < 1e-5
    assert _all_finite(flight.final) and _all_finite(flight.trajectory)
    assert _all_finite((flight.t_s, flight.phase_end, flight.max_alt_km))
    assert np.all(np.isfinite(np.asarray(flight.orbit.rp_km)))
    # The later phases are frozen at the impact.
    np.testing.assert_array_equal(flight.phase_end_t_s[1:], flight.t_s)
    g = jax.grad(lambda d: fly(d, VEHICLE).final.V_kms)(design)
    assert _all_finite(g)


def test_step_limit_is_a_status():
    flight = fly(study_design(10.0), VEHICLE, max_steps=4)
    assert flight.status == Status.MAX_STEPS


def test_fall_back_through_zero_speed_stays_finite():
    # A nearly vertical launch with thrust just under weight: V passes near zero while γ
    # swings to −90°; the g/V term must not blow up.
    design = Design([200.0, 230.0, 260.0], [63.0, 625.961, 120.0])
    flight = fly(design, VEHICLE, Scenario(gamma0_deg=89.9), n_save=64)
    assert flight.status == Status.IMPACT
    assert _all_finite(flight.trajectory)
    assert float(jnp.min(flight.trajectory.state.V_kms)) > V_FLOOR_KMS


def test_batch_with_one_bad_member_does_not_fail():
    designs = Design(
        isp_s=jnp.array([STUDY["isp_s"], [253.0, 230.0, 260.0]]),
        mdot_kgs=jnp.array([STUDY["mdot_kgs"], [22.71, 625.961, 120.0]]),
        coast_s=jnp.array([[0.0, 0.0], [0.0, 0.0]]),
    )
    flights = jax.jit(jax.vmap(lambda d: fly(d, VEHICLE)))(designs)
    assert flights.status.tolist() == [Status.OK, Status.IMPACT]


def test_vmapped_batch_equals_loop_of_single_flights():
    coasts = jnp.array([[0.0, 0.0], [50.0, 0.0], [214.0, 10.0], [300.0, 0.0]])
    batch = Design(
        isp_s=jnp.broadcast_to(jnp.asarray(STUDY["isp_s"]), (4, 3)),
        mdot_kgs=jnp.broadcast_to(jnp.asarray(STUDY["mdot_kgs"]), (4, 3)),
        coast_s=coasts,
    )
    def single(d):
        return fly(d, VEHICLE)

    batched = jax.jit(jax.vmap(lambda d: fly(d, VEHICLE)))(batch)
    for i in range(4):
        one = single(study_design(*coasts[i].tolist()))
        got = jax.tree_util.tree_map(lambda a, i=i: a[i], batched)
        # Vectorised arithmetic rounds differently, which can flip one adaptive step choice:
        # the two agree to the solver tolerance (1e-10), not bitwise.
        assert got.status == one.status
        assert tree_allclose(eqx.tree_at(lambda f: f.num_steps, got, None),
                             eqx.tree_at(lambda f: f.num_steps, one, None), rtol=1e-9)


# ---------------------------------------------------------------------------------------------
# Bad input.


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(isp_s=[-1.0, 230.0, 260.0], mdot_kgs=STUDY["mdot_kgs"]), "isp_s"),
        (dict(isp_s=STUDY["isp_s"], mdot_kgs=[380.0, 0.0, 120.0]), "mdot_kgs"),
        (dict(coast_s=[-5.0, 0.0], **STUDY), "coast_s"),
        (dict(isp_s=[263.0, 230.0], mdot_kgs=STUDY["mdot_kgs"]), "isp_s"),
    ],
)
def test_bad_design_raises_naming_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Design(**kwargs)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(v0_kms=0.0), "v0_kms"),
        (dict(gamma0_deg=120.0), "gamma0_deg"),
        (dict(t_final_s=-1.0), "t_final_s"),
        (dict(downrange="spherical"), "downrange"),
    ],
)
def test_bad_scenario_raises_naming_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Scenario(**kwargs)


def test_bad_motor_codes_raise():
    with pytest.raises((KeyError, ValueError), match="9Z"):
        Design.from_catalogue(["9Z", "2B", "3C"])
    with pytest.raises(ValueError, match="stage"):
        Design.from_catalogue(["2B", "1D", "3C"])
    with pytest.raises(ValueError, match="3"):
        Design.from_catalogue(["1D", "2B"])


def test_catalogue_design_is_the_study_vehicle():
    d = Design.from_catalogue(["1D", "2B", "3C"], coast1_s=214.0)
    assert tree_allclose(d, study_design(214.0))


def test_round_downrange_is_shorter_than_flat():
    flat = fly(study_design(), VEHICLE)
    rnd = fly(study_design(), VEHICLE, Scenario(downrange="round"))
    assert float(rnd.final.x_km) < float(flat.final.x_km)
    np.testing.assert_allclose(rnd.final.r_km, flat.final.r_km, rtol=1e-12)


@pytest.mark.slow
def test_gradient_of_a_flight_with_a_burn_of_millions_of_seconds_is_finite():
    # Guards issue 21 item 15: diffrax's first step was 1 % of the phase (hours for a 9e6 s
    # burn of ṁ = 1e-3 kg/s); its stages overflowed, the step was rejected, and reverse mode
    # through it gave NaN although the flight (impact at t = 1.92 s) is finite.
    isp, mdot = jnp.array([263.0, 250.0, 250.0]), jnp.array([1e-3, 30.0, 5.0])

    def out(isp):
        f = fly(Design(isp, mdot))
        return jnp.stack([f.t_s, f.final.x_km, f.orbit.a_km, f.final.r_km])

    flight = fly(Design(isp, mdot))
    assert flight.status == Status.IMPACT and float(flight.t_s) == pytest.approx(1.918, abs=1e-3)
    jac = jax.jacrev(out)(isp)
    assert np.all(np.isfinite(np.asarray(jac)))
    step = jnp.array([0.1, 0.0, 0.0])
    jitted = jax.jit(out)
    fd = (jitted(isp + step) - jitted(isp - step)) / 0.2
    np.testing.assert_allclose(np.asarray(jac[:3, 0]), np.asarray(fd[:3]), rtol=1e-2)


def test_eager_fly_compiles_once_for_new_values(monkeypatch):
    """Called without the user's own jit, `fly` traces (and so compiles) its flight once per
    static configuration: later calls with new values of the design, the vehicle and the
    scenario reuse it. Counted by the calls of the phase body, which run only while tracing."""
    import ascent_jax.flight._fly as fly_module

    traces = []
    phase = fly_module._phase
    monkeypatch.setattr(fly_module, "_phase", lambda *a: traces.append(1) or phase(*a))
    first = fly(study_design(100.0), VEHICLE, Scenario(gamma0_deg=71.0), rtol=1e-9, atol=1e-9,
                max_steps=4095)  # keywords no other test uses: this call must trace
    assert traces  # the first call with these keywords traces
    traces.clear()
    heavier = Vehicle(VEHICLE.propellant_kg, VEHICLE.structure_kg, payload_kg=60.0)
    second = fly(study_design(120.0, 5.0), heavier, Scenario(gamma0_deg=72.5), rtol=1e-9,
                 atol=1e-9, max_steps=4095)
    assert not traces
    assert float(second.final.r_km) != float(first.final.r_km)
    # The same values give the same flight as under the user's own jit, to rounding (XLA then
    # compiles the enclosing program as one, and may round differently: 5e-14 seen).
    again = jax.jit(lambda d: fly(d, heavier, Scenario(gamma0_deg=72.5), rtol=1e-9,
                                  atol=1e-9, max_steps=4095))(study_design(120.0, 5.0))
    np.testing.assert_allclose(np.asarray(again.final.to_array()),
                               np.asarray(second.final.to_array()), rtol=1e-12, atol=0)
