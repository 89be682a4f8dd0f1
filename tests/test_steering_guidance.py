"""Closed-loop steering (docs/model.md, "Closed-loop steering"): a steered flight reaches the
orbit its open-loop twin misses, its record re-flies it open loop, each member of a batch is
its own flight, and its gradient matches finite differences."""

import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.model import CycleSteering, Design, Guidance, Ignition, Scenario, Steering, Vehicle

# P1 as `experiments/max_payload.py --studies P1` found it (an input here), 15 kg lighter.
P1 = Design([320.0, 320.0, 320.0], [125.34536350801454, 624.4042448862034, 119.86661253152144],
            [104.55098348539562, 84.02070612876594])
VEHICLE = Vehicle(propellant_kg=[9318.4, 768.0, 113.6], structure_kg=[2329.6, 192.0, 28.4],
                  payload_kg=148.54158171542414 - 15.0, reference_area_m2=0.23758294442772815,
                  drag_coefficient=0.5)
GAMMA0 = 79.02867941496454
GUIDANCE = Guidance(Ignition("apoapsis_lead", 22.04), Ignition("apoapsis_lead", 10.02),
                    steer=(2, 3))
TOL = 1e-12


def _fly(scenario, design=P1, vehicle=VEHICLE, **kw):
    return aj.fly(design, vehicle, scenario, rtol=TOL, atol=TOL, **kw)


@pytest.fixture(scope="module")
def guided():
    return _fly(Scenario(gamma0_deg=GAMMA0, guidance=GUIDANCE))


def test_steered_flight_reaches_the_orbit_its_open_loop_twin_misses(guided):
    open_loop = _fly(Scenario(gamma0_deg=GAMMA0))
    assert not aj.reached_target(open_loop)  # 15 kg light: it overshoots the apoapsis
    assert float(open_loop.orbit.ra_km) > float(aj.TARGET.ra_km) + 100.0
    assert aj.reached_target(guided)
    assert abs(float(guided.orbit.ra_km) - float(aj.TARGET.ra_km)) < 0.05
    # the energy a solid stage cannot cut off goes out of the plane: stage 3 yaws
    rows = guided.controls.rows()
    assert [r[0] for r in rows] == [2, 2, 3]  # stage 2 burns 1.23 s: two cycles; stage 3 one
    assert rows[-1][4] > 5.0 and all(r[4] == 0.0 for r in rows[:2])
    # the cycles start at the realised ignitions, a cycle apart
    assert rows[0][1] == pytest.approx(float(guided.ignition_t_s[0]), abs=1e-12)
    assert rows[1][1] - rows[0][1] == pytest.approx(1.0, abs=1e-12)
    assert rows[2][1] == pytest.approx(float(guided.ignition_t_s[1]), abs=1e-12)


@pytest.mark.slow
def test_record_re_flies_the_guided_flight_open_loop(guided):
    """The record as an open-loop program (Scenario.steering), with the realised ignitions as
    fixed coasts: one solve per phase that steps onto the cycle starts, against the guided
    flight's one solve per cycle."""
    ends = np.asarray(guided.phase_end_t_s)
    coasts = [ends[1] - ends[0], ends[3] - ends[2]]
    again = _fly(Scenario(gamma0_deg=GAMMA0, steering=guided.controls),
                 design=Design(P1.isp_s, P1.mdot_kgs, coasts))
    assert int(again.status) == aj.Status.OK
    for name in ("r_km", "V_kms", "gamma_rad", "m_kg"):
        a, b = float(getattr(again.final, name)), float(getattr(guided.final, name))
        assert abs(a - b) <= 1e-9 * max(abs(b), 1.0), name
    np.testing.assert_allclose(np.asarray(again.phase_end_t_s), ends, rtol=0, atol=1e-9)


def test_cycle_steering_program():
    base = Steering([0.0, 100.0], [0.0, 10.0])
    program = CycleSteering(t_s=np.array([[10.0, 11.0], [50.0, np.inf]]),
                            angle_deg=np.array([[1.0, 2.0], [-3.0, 0.0]]),
                            rate_deg_s=np.array([[0.5, -1.0], [2.0, 0.0]]),
                            in_plane=np.array([[1.0, 1.0], [0.5, 1.0]]),
                            end_s=np.array([11.5, 50.8]), base=base)
    t = np.array([5.0, 10.2, 11.3, 20.0, 50.4, 60.0])
    expected = [0.5, 1.1, 1.7, 2.0, -2.2, 6.0]  # base, cycle 1, cycle 2, base, stage 3, base
    np.testing.assert_allclose(np.rad2deg(np.asarray(program.angle_rad(t))), expected,
                               atol=1e-12)
    np.testing.assert_allclose(np.asarray(program.thrust_factor(t)), [1, 1, 1, 1, 0.5, 1])
    rows = program.rows()
    assert [r[0] for r in rows] == [2, 2, 3]
    np.testing.assert_allclose([r[1:] for r in rows], [(10.0, 1.0, 0.5, 0.0),
                                                       (11.0, 2.0, -1.0, 0.0),
                                                       (50.0, -3.0, 2.0, 60.0)], atol=1e-9)
    with pytest.raises(ValueError, match="in_plane"):
        CycleSteering(t_s=np.array([[1.0], [2.0]]), angle_deg=np.zeros((2, 1)),
                      rate_deg_s=np.zeros((2, 1)), in_plane=np.full((2, 1), 1.5),
                      end_s=np.array([3.0, 4.0]))


ISP3 = np.array([316.0, 318.0, 320.0, 322.0, 319.0, 321.0, 317.5, 320.5])


def _isp3_designs(isp3):
    n = len(isp3)
    return Design(np.stack([np.full(n, 320.0), np.full(n, 320.0), isp3], -1),
                  np.tile(np.asarray(P1.mdot_kgs), (n, 1)), np.tile(np.asarray(P1.coast_s),
                                                                   (n, 1)))


def test_batched_kernel_steers_each_member_as_fly_does():
    """The kernel's guidance cycles (steps end on each cycle's start, where the member waits
    for its command) against `fly`'s one solve per cycle, for stage-3 Isp from 316 to 322 s."""
    scenario = Scenario(gamma0_deg=GAMMA0, guidance=GUIDANCE)
    batch = aj.fly_batch(_isp3_designs(ISP3), VEHICLE, scenario, rtol=TOL, atol=TOL)
    assert batch.controls.t_s.shape == (len(ISP3), 2, GUIDANCE.max_cycles)
    for i in (0, 3):
        one = _fly(scenario, design=Design([320.0, 320.0, ISP3[i]], P1.mdot_kgs, P1.coast_s))
        assert int(batch.status[i]) == int(one.status) == aj.Status.OK
        for name in ("r_km", "V_kms", "m_kg"):
            a, b = float(getattr(batch.final, name)[i]), float(getattr(one.final, name))
            assert abs(a - b) <= 1e-9 * abs(b), name
        np.testing.assert_allclose(batch.ignition_t_s[i], np.asarray(one.ignition_t_s),
                                   rtol=0, atol=1e-7)
        used = np.isfinite(np.asarray(one.controls.t_s))
        np.testing.assert_array_equal(np.isfinite(batch.controls.t_s[i]), used)
        np.testing.assert_allclose(batch.controls.t_s[i][used],
                                   np.asarray(one.controls.t_s)[used], rtol=0, atol=1e-7)
        for name in ("angle_deg", "rate_deg_s", "in_plane"):
            np.testing.assert_allclose(getattr(batch.controls, name)[i][used],
                                       np.asarray(getattr(one.controls, name))[used],
                                       rtol=0, atol=1e-6, err_msg=name)
    # Each member is its own flight, to the last bit, whatever its partners.
    alone = aj.fly_batch(_isp3_designs(ISP3[3:4]), VEHICLE, scenario, rtol=TOL, atol=TOL)
    np.testing.assert_array_equal(alone.phase_end.to_array()[0], batch.phase_end.to_array()[3])
    np.testing.assert_array_equal(alone.controls.angle_deg[0], batch.controls.angle_deg[3])


def test_steering_refusals():
    with pytest.raises(ValueError, match="planar"):
        aj.fly(P1, VEHICLE, Scenario(guidance=GUIDANCE, earth_rotation_rad_s=7.2921159e-5))
    with pytest.raises(ValueError, match="planar"):
        aj.fly_batch(P1, VEHICLE, Scenario(guidance=GUIDANCE, earth_rotation_rad_s=7.2921159e-5))
    with pytest.raises(ValueError, match="re-fly it with fly"):
        aj.fly_batch(P1, VEHICLE, Scenario(steering=CycleSteering(
            t_s=np.array([[200.0], [np.inf]]), angle_deg=np.zeros((2, 1)),
            rate_deg_s=np.zeros((2, 1)), in_plane=np.ones((2, 1)),
            end_s=np.array([201.0, np.inf]))))
    with pytest.raises(ValueError, match="steer"):
        Guidance(steer=(1,))
    with pytest.raises(ValueError, match="max_cycles"):
        Guidance(steer=(3,), max_cycles=0)


@pytest.mark.slow
def test_vmapped_steered_flights_are_each_their_own():
    import jax

    isp3 = ISP3[:4]
    designs = _isp3_designs(isp3)
    scenario = Scenario(gamma0_deg=GAMMA0, guidance=GUIDANCE)
    batch = jax.jit(jax.vmap(lambda d: aj.fly(d, VEHICLE, scenario, rtol=TOL, atol=TOL)))(
        designs)
    for i in range(4):
        one = _fly(scenario, design=Design([320.0, 320.0, isp3[i]], P1.mdot_kgs, P1.coast_s))
        assert int(batch.status[i]) == int(one.status)
        np.testing.assert_allclose(float(batch.final.r_km[i]), float(one.final.r_km),
                                   rtol=1e-12)
        np.testing.assert_allclose(float(batch.orbit.rp_km[i]), float(one.orbit.rp_km),
                                   rtol=1e-11)


@pytest.mark.slow
def test_gradient_of_a_steered_flight_matches_finite_differences():
    import jax
    import jax.numpy as jnp

    scenario = Scenario(gamma0_deg=GAMMA0, guidance=GUIDANCE)

    def out(x):
        d = Design(jnp.stack([320.0, x[0], x[1]]), P1.mdot_kgs, P1.coast_s)
        f = aj.fly(d, VEHICLE, scenario, rtol=TOL, atol=TOL, n_peak=0)
        return jnp.stack([f.orbit.rp_km, f.orbit.ra_km, f.ignition_t_s[1]])

    x0 = np.array([320.0, 320.0])
    jac = np.asarray(jax.jacrev(out)(jnp.asarray(x0)))
    for j in range(2):
        e = np.zeros(2)
        e[j] = 1e-3
        fd = (np.asarray(out(x0 + e)) - np.asarray(out(x0 - e))) / 2e-3
        np.testing.assert_allclose(jac[:, j], fd, rtol=1e-4, atol=1e-5)


@pytest.mark.slow
def test_steered_monte_carlo_has_the_unguided_draws_and_fly_s_outcomes():
    from ascent_jax.batch._monte_carlo import sample_members

    scenario = Scenario(gamma0_deg=GAMMA0, guidance=GUIDANCE)
    mc = aj.monte_carlo(P1, n=12, seed=3, vehicle=VEHICLE, scenario=scenario)
    plain = aj.monte_carlo(P1, n=12, seed=3, vehicle=VEHICLE, scenario=Scenario(
        gamma0_deg=GAMMA0))
    for name, values in plain.samples.items():
        np.testing.assert_array_equal(mc.samples[name], values)
    assert mc.flight.controls.t_s.shape == (12, 2, GUIDANCE.max_cycles)
    d, v, s = sample_members(mc, [5], P1, VEHICLE, scenario)
    import jax

    one = aj.fly(*jax.tree_util.tree_map(lambda a: a[0], (d, v, s)), rtol=1e-8, atol=1e-8)
    # The batched kernel and fly, each at rtol = atol = 1e-8.
    np.testing.assert_allclose(mc.flight.orbit.rp_km[5], float(one.orbit.rp_km), rtol=1e-8)
    assert mc.probability > plain.probability
