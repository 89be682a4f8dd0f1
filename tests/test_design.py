"""Design objective and optimiser (issue #5).

Compilation dominates: every evaluation here goes through the optimiser's one compiled chunk
(method "lbfgs_backtracking", the cheapest L-BFGS to compile, at rtol = atol = 1e-12), so the
module compiles it once. (Adam is not used for the recovery: it wanders along the valley in
which the two coasts trade off, and needs > 1000 steps for 10 m.)
"""

import jax.numpy as jnp
import numpy as np
import pytest

from ascent_jax import TARGET, Design, OrbitTarget, Scenario, Status, Vehicle
from ascent_jax.design import (
    DesignBounds,
    design_bounds,
    free_mask,
    objective_and_gradient,
    optimize_design,
)

TOL = 1e-12
METHOD = "lbfgs_backtracking"
VEHICLE = Vehicle.from_shares(warn=False)
SCENARIO = Scenario()
BOUNDS = design_bounds(scenario=SCENARIO)
PICK = Design.from_catalogue(("1D", "2B", "3C"))
# Study (b)'s optimum (L-BFGS, issue #5): |ρ| = 0.003 km from the SPEC §9 target.
FEASIBLE = Design(
    isp_s=[272.3286432953248, 256.2533361994807, 279.9937199588445],
    mdot_kgs=[220.30767975317565, 625.6046081598739, 119.95316425361928],
    coast_s=[138.63762859837982, 130.64503510344122],
)


def evaluate(design, free="all"):
    return objective_and_gradient(design, free=free, bounds=BOUNDS, vehicle=VEHICLE,
                                  scenario=SCENARIO, rtol=TOL, atol=TOL, method=METHOD)


def at_unit(u):
    return BOUNDS.from_unit(jnp.asarray(u))


@pytest.mark.parametrize(
    "design",
    [
        # Near the catalogue pick, inside the box (2B and 3C sit on their ṁ bounds, where a
        # central difference straddles the projection).
        Design(PICK.isp_s, [380.228, 600.0, 110.0], [150.0, 40.0]),
        # Off the optimum (at it f ≈ 5e-6 km² and the gradient is rounding noise).
        Design(FEASIBLE.isp_s, FEASIBLE.mdot_kgs, FEASIBLE.coast_s + jnp.array([20.0, -10.0])),
        # Coast 2 about to vanish: burn 3 follows burn 2 almost at once (phase order change).
        Design([290.0, 300.0, 250.0], [300.0, 200.0, 60.0], [120.0, 0.3]),
    ],
    ids=["catalogue-coasts", "near-feasible", "coast2-near-zero"],
)
def test_gradient_matches_central_differences(design):
    f0, grad, _, status = evaluate(design)
    assert status == Status.OK and np.isfinite(f0)
    u0 = np.asarray(BOUNDS.to_unit(design))
    h = 1e-6
    fd = np.empty(8)
    for k in range(8):
        e = np.zeros(8)
        e[k] = h
        fd[k] = (evaluate(at_unit(u0 + e))[0] - evaluate(at_unit(u0 - e))[0]) / (2 * h)
    # Relative to each component, with a floor of 1e-3 of the largest (components far below
    # it are noise-level in f and carry no information about the gradient).
    scale = np.maximum(np.abs(fd), 1e-3 * np.max(np.abs(fd)))
    np.testing.assert_array_less(np.abs(grad - fd) / scale, 1e-5)


@pytest.mark.parametrize(
    "u",
    [np.zeros(8), np.ones(8), np.r_[np.ones(3), np.zeros(3), np.ones(2)],
     np.r_[np.zeros(3), np.ones(3), np.zeros(2)]],
    ids=["corner-lo", "corner-hi", "hi-isp-lo-mdot", "lo-isp-hi-mdot"],
)
def test_finite_objective_and_gradient_at_box_corners(u):
    f, grad, residual, _ = evaluate(at_unit(u))
    assert np.isfinite(f) and np.all(np.isfinite(grad)) and np.all(np.isfinite(residual))


def test_impact_gives_finite_informative_penalty():
    # 1C's stage 1 (56 kN) cannot lift 12.8 t: the flight falls back and strikes the ground.
    impact = Design([253.0, 230.0, 260.0], [22.71, 625.961, 120.0], [100.0, 0.0])
    f, grad, _, status = evaluate(impact)
    assert status == Status.IMPACT
    assert np.isfinite(f) and np.all(np.isfinite(grad))
    # Informative: more stage-1 thrust (ṁ_1) lowers the penalty, and it exceeds a flying design's.
    assert grad[3] < 0.0
    assert f > evaluate(PICK)[0]


def test_optimiser_respects_bounds():
    # From the catalogue pick, which sits on two ṁ bounds and pushes against them (more
    # thrust is better): every iterate is projected onto the box.
    res = optimize_design(PICK, bounds=BOUNDS, vehicle=VEHICLE, scenario=SCENARIO,
                          method=METHOD, max_iter=10, rtol=TOL, atol=TOL,
                          confirm_tol=None, progress=False)
    assert res.iterations >= 1
    assert BOUNDS.contains(res.design)
    u = np.asarray(BOUNDS.to_unit(res.design))
    assert np.all((u >= 0.0) & (u <= 1.0))


def test_recovers_perturbed_feasible_design():
    # The feasible design is on the target (to 3 m); perturb Isp_3 and recover it. (The coasts
    # are a poor choice here: stage 3 burns near the apex, where t_c2 moves the orbit only at
    # second order, and from t_c2 − 0.5 s L-BFGS lands on another solution, t_c2 = 121.5 s.)
    start = Design(FEASIBLE.isp_s + jnp.array([0.0, 0.0, 2.0]), FEASIBLE.mdot_kgs,
                   FEASIBLE.coast_s)
    res = optimize_design(start, free="isp3_s", bounds=BOUNDS, vehicle=VEHICLE,
                          scenario=SCENARIO, method=METHOD, max_iter=100, tol_km=0.05,
                          rtol=TOL, atol=TOL, confirm_tol=None, progress=False)
    assert res.stop == "tolerance", (res.stop, res.distance_history[-1])
    # Compile and run time apart (the main job prints both), inside the whole call's wall time.
    assert res.compile_s > 0.0 and res.run_s > 0.0
    assert res.compile_s + res.run_s <= res.wall_s
    np.testing.assert_allclose(float(res.design.isp_s[2]), float(FEASIBLE.isp_s[2]), atol=0.01)
    np.testing.assert_array_equal(np.asarray(res.design.coast_s), np.asarray(FEASIBLE.coast_s))


def test_bad_input_names_field_and_range():
    with pytest.raises(ValueError, match=r"isp_s\[1\].*valid range"):
        design_bounds(isp_s=(320.0, 180.0))
    with pytest.raises(ValueError, match=r"mdot_kgs\[2\]\[0\].*valid range"):
        design_bounds(mdot_kgs=[(1.0, 2.0), (1.0, 2.0), (-1.0, 2.0)])
    with pytest.raises(ValueError, match="coast_max_s"):
        design_bounds(coast_max_s=0.0)
    with pytest.raises(ValueError, match="free = 'thrust'"):
        free_mask("thrust")
    with pytest.raises(ValueError, match="method = 'sgd'"):
        optimize_design(PICK, method="sgd")
    with pytest.raises(ValueError, match="ra_km"):
        OrbitTarget(rp_km=6600.0, ra_km=6500.0)


def test_bounds_default_to_spec_and_catalogue():
    lo, hi = BOUNDS.lower, BOUNDS.upper
    np.testing.assert_array_equal(np.asarray(lo.isp_s), [180.0] * 3)
    np.testing.assert_array_equal(np.asarray(hi.isp_s), [320.0] * 3)
    np.testing.assert_allclose(np.asarray(lo.mdot_kgs), [22.71, 12.41, 1.21])
    np.testing.assert_allclose(np.asarray(hi.mdot_kgs), [573.213, 625.961, 120.0])
    np.testing.assert_array_equal(np.asarray(hi.coast_s), [555.0, 555.0])
    assert isinstance(BOUNDS, DesignBounds) and BOUNDS.contains(PICK)
    np.testing.assert_allclose(float(TARGET.a_km), 6528.14)
    np.testing.assert_allclose(float(TARGET.e), 0.0077, atol=5e-5)
