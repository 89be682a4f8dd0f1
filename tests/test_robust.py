"""The robust largest payload (docs/model.md, "Robust payload"): the margin is positive exactly
where the reach criterion holds, the surrogate's payload derivative matches finite differences
at fixed samples, the search finds the upper root a brute-force scan finds, and the
verification is an independent Monte Carlo with its one-sided bound."""

import dataclasses

import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.batch import wilson_interval
from ascent_jax.design import (
    ChanceConstraint,
    insertion_margin_km,
    insertion_surrogate,
    robust_payload,
    surrogate_probability,
)
from ascent_jax.model import Guidance, Ignition, Scenario, Status

from .test_steering_guidance import GAMMA0, P1, VEHICLE

GUIDANCE = Guidance.for_target(aj.TARGET, Ignition("apoapsis_lead", 22.04),
                               Ignition("apoapsis_lead", 10.02), steer=(2, 3))
SCENARIO = Scenario(gamma0_deg=GAMMA0, guidance=GUIDANCE)
P1_VEHICLE = dataclasses.replace(VEHICLE, payload_kg=148.54158171542414)


def test_margin_is_positive_exactly_where_the_criterion_holds():
    t = aj.TARGET
    ra_star, tol, rp_min = float(t.ra_km), float(t.ra_tol_km), float(t.rp_min_km)
    rng = np.random.default_rng(0)
    ra = ra_star + rng.uniform(-3.0, 3.0, 400)
    rp = rp_min + rng.uniform(-30.0, 30.0, 400)
    status = np.where(rng.uniform(size=400) < 0.1, int(Status.IMPACT), int(Status.OK))
    ra[:5] = np.inf  # unbound
    margin = np.asarray(insertion_margin_km(status, rp, ra, t))
    inside = aj.reached(status, rp, ra, t)
    np.testing.assert_array_equal(margin > 0, inside)
    # Inside, the margin is the distance to the nearer edge of the criterion, km.
    good = inside
    np.testing.assert_allclose(margin[good], np.minimum(tol - np.abs(ra[good] - ra_star),
                                                        rp[good] - rp_min), rtol=1e-12)
    # The surrogate tends to the indicator as the width shrinks.
    for width in (1.0, 0.1, 0.01):
        p = np.asarray(surrogate_probability(margin, width))
        far = np.abs(margin) > 20 * width
        np.testing.assert_allclose(p[far], inside[far].astype(float), atol=3e-9)


def test_robust_payload_refuses_a_verification_on_the_fit_s_seed():
    with pytest.raises(ValueError, match="verify_seed = 2"):
        robust_payload(P1, vehicle=P1_VEHICLE, scenario=SCENARIO, chance=ChanceConstraint(seed=3),
                       verify_seed=2, max_rounds=3)


@pytest.mark.parametrize("field, value, needle", [
    ("probability", 1.0, "probability"), ("n", 8, "n = 8"), ("width_km", 0.0, "width_km"),
    ("seed", -1, "seed")])
def test_chance_constraint_refuses_values_outside_their_range(field, value, needle):
    with pytest.raises(ValueError, match=needle):
        ChanceConstraint(**{field: value})


@pytest.mark.slow
def test_surrogate_payload_derivative_matches_finite_differences():
    chance = ChanceConstraint(n=24, seed=3, width_km=0.5)
    surrogate = insertion_surrogate(P1, vehicle=P1_VEHICLE, scenario=SCENARIO, chance=chance,
                                    rtol=1e-10)
    for m in (140.0, 136.0):
        value, slope, _ = surrogate(m)
        h = 0.02
        fd = (surrogate(m + h)[0] - surrogate(m - h)[0]) / (2 * h)
        assert 0.0 < value < 1.0
        assert slope < 0.0  # more payload, fewer flights inside
        np.testing.assert_allclose(slope, fd, rtol=2e-3)


@pytest.mark.slow
def test_robust_payload_is_the_upper_root_and_is_verified_independently():
    chance = ChanceConstraint(probability=0.95, n=64, seed=3, width_km=0.1)
    result = robust_payload(P1, vehicle=P1_VEHICLE, scenario=SCENARIO, chance=chance,
                            payload_range_kg=(125.0, 148.5), verify_n=2048, verify_seed=11,
                            max_rounds=1, tol_kg=0.02)
    first = result.rounds[0]
    assert first["search"] == "converged" and first["p_fit"] == 0.95
    # A brute-force scan of the same surrogate from the top, 0.5 kg apart, then 0.05 kg apart
    # below the last payload under the level: its first payload at or above the level is
    # within the grid and the tolerance of the search's.
    surrogate = insertion_surrogate(P1, vehicle=P1_VEHICLE, scenario=SCENARIO, chance=chance)
    coarse = next(m for m in np.arange(148.5, 125.0, -0.5) if surrogate(m)[0] >= 0.95)
    found = next(m for m in np.arange(coarse + 0.5, coarse - 0.01, -0.05)
                 if surrogate(m)[0] >= 0.95)
    assert abs(found - result.payload_kg) <= 0.05 + 0.02
    # The verification: monte_carlo's samples of its own seed at the robust payload.
    check = aj.monte_carlo(P1, n=2048, seed=11, vehicle=result.vehicle, scenario=SCENARIO)
    assert check.probability == result.probability
    k = int(np.sum(check.inserted))
    assert result.lower_bound_90 == wilson_interval(k, 2048, z=1.2815515655446004)[0]
    assert result.met == (result.lower_bound_90 >= 0.95)
    assert result.stop == ("met" if result.met else "not_met")
