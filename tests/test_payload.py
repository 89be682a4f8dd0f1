"""The largest payload into the target orbit: the design space, the augmented Lagrangian's
optimum (constraint met on re-flight, first-order optimality, its multiplier against finite
differences of the optimum) and a reduced problem against a brute-force scan."""

import jax.numpy as jnp
import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.design import catalogue_screen, maximize_payload, payload_space
from ascent_jax.design._payload import CatalogueScreen
from ascent_jax.design._space import MIN_STAGE_SHARE, _box

STUDY_B = aj.Design([272.3286432953248, 256.2533361994807, 279.9937199588445],
                    [220.30767975317565, 625.6046081598739, 119.95316425361928],
                    [138.63762859837982, 130.64503510344122])


def test_payload_on_top_of_the_stages_as_built_is_the_default_vehicle_at_50_kg():
    v = aj.Vehicle.from_shares(warn=False)
    stage = np.asarray(v.propellant_kg) + np.asarray(v.structure_kg)
    np.testing.assert_allclose(stage, [11_648.0, 960.0, 142.0], rtol=1e-15)
    np.testing.assert_allclose(np.asarray(v.structure_kg) / stage, 0.2, rtol=1e-15)
    assert float(v.payload_kg) == 50.0 and float(v.liftoff_mass_kg) == pytest.approx(12_800.0)
    heavier = aj.Vehicle(v.propellant_kg, v.structure_kg, payload_kg=80.0)
    assert float(heavier.liftoff_mass_kg) == pytest.approx(12_750.0 + 80.0, rel=1e-15)


def test_the_split_coordinates_cover_exactly_the_valid_splits():
    space = payload_space()
    rng = np.random.default_rng(0)
    base = _box(space.to_unit(STUDY_B))
    for _ in range(200):
        u = np.asarray(base).copy()
        u[-2:] = rng.uniform(0.0, 1.0, 2)
        _, v, _ = space.from_unit(jnp.asarray(u))
        stage = np.asarray(v.propellant_kg) + np.asarray(v.structure_kg)
        assert stage.sum() == pytest.approx(12_750.0, rel=1e-14)
        assert stage.min() >= MIN_STAGE_SHARE * 12_750.0 * (1 - 1e-12)
        np.testing.assert_allclose(np.asarray(v.structure_kg), 0.2 * stage, rtol=1e-14)
        # The inverse map returns the same coordinates.
        np.testing.assert_allclose(np.asarray(space.to_unit(STUDY_B, v))[-2:], u[-2:],
                                   rtol=0, atol=1e-12)
    # The as-built split maps to itself.
    _, v, _ = space.from_unit(base)
    np.testing.assert_allclose(np.asarray(v.propellant_kg), [9318.4, 768.0, 113.6], rtol=1e-13)


@pytest.fixture(scope="module")
def p1():
    return maximize_payload(STUDY_B)


@pytest.mark.slow
def test_p1_optimum_meets_the_criterion_when_re_flown(p1):
    assert p1.stop == "converged"
    assert np.max(np.abs(p1.residual_km)) <= 1e-3
    # Re-flown by `fly` at rtol 1e-12, independently of the loop's solver tolerance.
    assert p1.reached and aj.status_name(p1.flight.status) == "ok"
    assert abs(float(p1.flight.orbit.ra_km) - 6578.14) < 1e-2
    assert abs(float(p1.flight.orbit.rp_km) - 6478.14) < 1e-2
    assert float(p1.flight.phase_end_t_s[4]) < 555.0  # the last burnout before t_final
    assert 50.0 <= float(p1.scenario.gamma0_deg) <= 89.0
    assert p1.payload_kg > 50.0  # study b carried 50 kg into the target with the same stages


@pytest.mark.slow
def test_p1_first_order_optimality(p1):
    """∇m_u = λᵀ∇ρ over the free variables inside their bounds, to 1e-4 relative; the bound
    ones (Isp at 320 s) push outward: their payload gradient is positive in u."""
    from ascent_jax.design._payload import payload_gradients

    assert p1.stationarity < 1e-4
    grad_p, grad_c = payload_gradients(_problem(p1), p1.u)
    at_upper = np.asarray(_problem(p1).mask) & (np.asarray(p1.u) >= 1 - 1e-9)
    reduced = grad_p - p1.multiplier_kg_per_km @ grad_c
    assert np.all(reduced[at_upper] > 0)


def _problem(res):
    from ascent_jax.design._optimizer import Problem
    from ascent_jax.design._payload import PAYLOAD_FREE
    from ascent_jax.design._space import free_mask

    return Problem(space=res.space, base_u=res.u, mask=free_mask(PAYLOAD_FREE, res.space.names),
                   target=aj.TARGET, multiplier=jnp.zeros(2), penalty=jnp.zeros(()),
                   rtol=1e-10, atol=1e-10, kind="payload")


@pytest.mark.slow
def test_the_multiplier_is_the_slope_of_the_optimum(p1):
    """dm_u*/d(ra*) by central differences of two more optima (ra* ± 5 km) against λ_ra."""
    pay = []
    for d in (-5.0, 5.0):
        target = aj.OrbitTarget(aj.TARGET.rp_km, float(aj.TARGET.ra_km) + d)
        res = maximize_payload(p1.design, target=target, vehicle=p1.vehicle,
                               scenario=p1.scenario, multiplier=p1.multiplier_kg_per_km)
        assert res.stop == "converged"
        pay.append(res.payload_kg)
    slope = (pay[1] - pay[0]) / 10.0
    assert slope == pytest.approx(float(p1.multiplier_kg_per_km[0]), rel=0.05)


@pytest.mark.slow
def test_reduced_problem_agrees_with_a_brute_force_scan(p1):
    """Payload and coast 1 free, everything else at the P1 optimum: two unknowns, two
    equations. The augmented Lagrangian's answer against the best point of a grid flown by the
    batched engine."""
    start_v = aj.Vehicle(p1.vehicle.propellant_kg, p1.vehicle.structure_kg, payload_kg=140.0)
    start_d = aj.Design(p1.design.isp_s, p1.design.mdot_kgs,
                        [float(p1.design.coast_s[0]) - 2.0, float(p1.design.coast_s[1])])
    res = maximize_payload(start_d, free=("payload", "coast1_s"), vehicle=start_v,
                           scenario=p1.scenario)
    assert res.stop == "converged" and res.reached
    p_star, c_star = res.payload_kg, float(res.design.coast_s[0])
    assert p_star == pytest.approx(p1.payload_kg, abs=0.01)  # P1's own optimum lies on it
    step_p, step_c = 0.01, 0.01
    ps = p_star + step_p * np.arange(-25, 26)
    cs = c_star + step_c * np.arange(-25, 26)
    P, C = (a.ravel() for a in np.meshgrid(ps, cs, indexing="ij"))
    n = P.size
    d = aj.Design(np.broadcast_to(np.asarray(p1.design.isp_s), (n, 3)),
                  np.broadcast_to(np.asarray(p1.design.mdot_kgs), (n, 3)),
                  np.stack([C, np.full(n, float(p1.design.coast_s[1]))], -1))
    v = aj.Vehicle(p1.vehicle.propellant_kg, p1.vehicle.structure_kg, payload_kg=P)
    s = aj.Scenario(gamma0_deg=float(p1.scenario.gamma0_deg))
    f = aj.fly_batch(d, v, s, rtol=1e-11, atol=1e-11)
    rho = np.asarray(aj.apsis_residual_km(f.final.r_km, f.final.V_kms, f.final.gamma_rad,
                                          aj.TARGET))
    k = int(np.argmin(np.linalg.norm(rho, axis=-1)))
    assert abs(P[k] - p_star) <= step_p and abs(C[k] - c_star) <= step_c


def _on_target(p1, coast1_s, x0):
    """(payload kg, γ0 deg) that put the P1 flight with coast 1 = coast1_s into the target,
    everything else at the P1 optimum: Newton's method on the two apsis residuals, with a
    central-difference Jacobian of `fly` at rtol 1e-12 (independent of the optimiser)."""
    def residual(x):
        d = aj.Design(p1.design.isp_s, p1.design.mdot_kgs, [coast1_s, float(p1.design.coast_s[1])])
        v = aj.Vehicle(p1.vehicle.propellant_kg, p1.vehicle.structure_kg, payload_kg=x[0])
        f = aj.fly(d, v, aj.Scenario(gamma0_deg=x[1]), rtol=1e-12, atol=1e-12)
        rho = aj.apsis_residual_km(f.final.r_km, f.final.V_kms, f.final.gamma_rad, aj.TARGET)
        return np.asarray(rho), f

    x = np.asarray(x0, dtype=float)
    for _ in range(10):
        rho, f = residual(x)
        if np.max(np.abs(rho)) < 1e-7:
            return x, f
        jac = np.stack([(residual(x + e)[0] - residual(x - e)[0]) / 2e-4
                        for e in 1e-4 * np.eye(2)], axis=-1)
        x = x - np.linalg.solve(jac, rho)
    raise AssertionError(f"no root at coast1_s = {coast1_s}")


def _q_limited(p1, **options) -> tuple:
    """(limit, optimum) of P1 under a q limit 8 % below its peak, with payload, coast 1 and γ0
    free (everything else at the P1 optimum)."""
    limit = 0.92 * float(p1.flight.loads.max_q_kPa)
    return limit, maximize_payload(p1.design, free=("payload", "coast1_s", "gamma0"),
                                   vehicle=p1.vehicle, scenario=p1.scenario,
                                   limits=aj.Limits(max_q_kPa=limit), **options)


@pytest.fixture(scope="module")
def q_scan(p1):
    """The brute-force answer to `_q_limited`. Once the orbit is met one degree of freedom is
    left; along it, parameterised by coast 1 (γ0 is not a good parameter: at a given γ0 the
    two residuals have a second root), the payload and the peak q both fall as coast 1 grows
    from P1's. A scan of coast 1 in 1 s steps, each point put on the target by Newton's
    method, and the boundary q = limit located by bisection in the scan's bracket."""
    from scipy.optimize import brentq

    limit = 0.92 * float(p1.flight.loads.max_q_kPa)
    x = np.array([p1.payload_kg, float(p1.scenario.gamma0_deg)])
    scan = []
    for c1 in float(p1.design.coast_s[0]) + np.arange(31.0):
        x, f = _on_target(p1, c1, x)
        scan.append((c1, x[0], x[1], float(f.loads.max_q_kPa)))
    c_s, pay_s, g_s, q_s = (np.array(c) for c in zip(*scan, strict=True))
    assert np.all(np.diff(pay_s) < 0) and np.all(np.diff(q_s) < 0)
    feasible = q_s <= limit
    assert feasible.any() and not feasible.all()

    k = int(np.argmax(feasible))  # the first feasible point; the one before is not
    found = {}

    def excess(c1):
        guess = [np.interp(c1, c_s, pay_s), np.interp(c1, c_s, g_s)]
        found[c1] = _on_target(p1, c1, guess)
        return float(found[c1][1].loads.max_q_kPa) - limit

    edge = brentq(excess, c_s[k - 1], c_s[k], xtol=1e-6)
    pay_edge, g_edge = found[min(found, key=lambda c: abs(c - edge))][0]
    # The limit's price: the optimum is the scan's point at q = limit, so raising the limit by
    # a fraction ε moves it along the scan by Δq = ε · limit; the bracket's secant slope.
    price = limit * (pay_s[k - 1] - pay_s[k]) / (q_s[k - 1] - q_s[k])
    return dict(best_feasible=pay_s[feasible].max(), edge=edge, payload=pay_edge, gamma0=g_edge,
                price=price)


@pytest.fixture(scope="module")
def q_limited_alone(p1):
    """`_q_limited` by the augmented Lagrangian alone (no SLSQP finish)."""
    return _q_limited(p1, finish=None)[1]


@pytest.mark.slow
@pytest.mark.parametrize("finish", ["slsqp", None])
def test_limited_optimum_agrees_with_a_brute_force_scan(p1, q_scan, q_limited_alone, finish):
    """Both ways to finish a limited solve: no feasible point of the scan has more payload
    than the optimiser, and the boundary q = limit is its answer."""
    limit = 0.92 * float(p1.flight.loads.max_q_kPa)
    res = _q_limited(p1)[1] if finish else q_limited_alone
    finishes = [h for h in res.history if "finish" in h]
    if finish:
        # It did hand over, and SLSQP converged (the point is SLSQP's, not the loop's).
        assert len(finishes) == 1 and finishes[0]["finish_ok"]
    else:
        assert not finishes
    assert res.stop == "converged" and res.reached
    assert float(res.flight.loads.max_q_kPa) <= limit * (1.0 + 1e-4)
    assert res.payload_kg >= q_scan["best_feasible"] - 1e-3
    assert res.payload_kg == pytest.approx(q_scan["payload"], abs=2e-3)
    assert float(res.design.coast_s[0]) == pytest.approx(q_scan["edge"], abs=0.05)
    assert float(res.scenario.gamma0_deg) == pytest.approx(q_scan["gamma0"], abs=2e-3)
    # First-order optimality with the limit's multiplier in the fit, and that multiplier the
    # scan's price of the limit.
    assert res.stationarity < 1e-3
    assert float(res.limit_multiplier_kg[0]) == pytest.approx(q_scan["price"], rel=0.05)


@pytest.mark.slow
def test_a_finish_that_does_not_converge_hands_back_to_the_augmented_lagrangian(p1, q_scan):
    # One SLSQP step cannot converge: the augmented Lagrangian goes on (from SLSQP's point or
    # its own) and reaches the scan's answer all the same.
    limit, back = _q_limited(p1, max_finish=1)
    finishes = [h for h in back.history if "finish" in h]
    assert len(finishes) == 1 and not finishes[0]["finish_ok"]
    assert finishes[0]["finish_steps"] == 1
    assert back.stop == "converged" and back.reached
    assert float(back.flight.loads.max_q_kPa) <= limit * (1.0 + 1e-4)
    assert back.payload_kg == pytest.approx(q_scan["payload"], abs=2e-3)


def test_screen_candidates_rank_by_the_largest_payload_within_reach():
    screen = CatalogueScreen(
        codes=np.array([["1D", "2B", "3C"], ["1E", "2H", "3H"], ["1A", "2A", "3A"]]),
        payloads_kg=np.array([30.0, 60.0]),
        distance_km=np.array([[5.0, 500.0], [40.0, 60.0], [np.inf, np.inf]]),
        best=np.zeros((3, 2, 3)), flights=0, wall_s=0.0)
    got = screen.candidates(3, threshold_km=100.0)
    assert [c[0] for c in got] == [("1E", "2H", "3H"), ("1D", "2B", "3C")]
    assert [c[1] for c in got] == [60.0, 30.0]


@pytest.mark.slow
def test_screen_flies_every_combination():
    cat = aj.load_catalogue()
    screen = catalogue_screen([40.0], gamma0_deg=[70.0, 85.0], coast1_s=[0.0, 150.0],
                              coast2_s=[0.0])
    assert screen.codes.shape == (320, 3) and screen.flights == 320 * 4
    i = [tuple(c) for c in screen.codes].index(("1D", "2B", "3C"))
    # The grid point it keeps is the one nearest the target among its four, by fly itself.
    rows = []
    for g0 in (70.0, 85.0):
        for c1 in (0.0, 150.0):
            f = aj.fly(aj.Design.from_catalogue(["1D", "2B", "3C"], c1, 0.0, cat),
                       aj.Vehicle(aj.Vehicle.from_shares(warn=False).propellant_kg,
                                  aj.Vehicle.from_shares(warn=False).structure_kg, 40.0),
                       aj.Scenario(gamma0_deg=g0))
            rho = aj.apsis_residual_km(f.final.r_km, f.final.V_kms, f.final.gamma_rad,
                                       aj.TARGET)
            rows.append(float(jnp.linalg.norm(rho)) if int(f.status) == 0 else np.inf)
    assert screen.distance_km[i, 0] == pytest.approx(min(rows), rel=1e-6)
