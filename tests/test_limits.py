"""Steering and limits (docs/model.md, "Steering and limits"): the steered equations against an
independent scipy integration, the peak loads against a dense independent evaluation, the
optimum under limits re-flown, and the errors of bad knots."""

import jax
import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.flight._peaks import sampled_peak

from .scipy_site import describe, fly_site

VEHICLE = aj.Vehicle.from_shares(warn=False)
STUDY = aj.Design.from_catalogue(["1D", "2B", "3C"], coast1_s=214.0)
PROGRAM = aj.Steering([0.0, 30.0, 300.0], [0.0, -10.0, 5.0])
BIAK = dict(latitude_deg=-1.0, longitude_deg=136.0, azimuth_deg=90.0,
            earth_rotation_rad_s=aj.OMEGA_EARTH_RAD_S)


def _truth(scenario_kw, steering=None):
    loads = []
    t, r, v, m, status = fly_site(
        np.asarray(STUDY.isp_s), np.asarray(STUDY.mdot_kgs), np.asarray(STUDY.coast_s),
        np.asarray(VEHICLE.propellant_kg), np.asarray(VEHICLE.structure_kg),
        float(VEHICLE.payload_kg), lat_deg=scenario_kw.get("latitude_deg", 0.0),
        lon_deg=scenario_kw.get("longitude_deg", 0.0),
        az_deg=scenario_kw.get("azimuth_deg", 90.0),
        omega=scenario_kw.get("earth_rotation_rad_s", 0.0),
        steering=None if steering is None else (np.asarray(steering.t_s),
                                                np.asarray(steering.angle_deg)),
        loads=loads)
    arr = np.asarray(loads)
    return t, r, v, m, status, arr


@pytest.fixture(scope="module")
def truths():
    return {name: _truth(kw, st) for name, (kw, st) in CASES.items()}


CASES = {"gravity turn": ({}, None), "steered": ({}, PROGRAM), "steered from biak": (BIAK, PROGRAM)}


@pytest.mark.parametrize("case", list(CASES))
def test_steered_flight_agrees_with_scipy(truths, case):
    kw, steering = CASES[case]
    f = aj.fly(STUDY, VEHICLE, aj.Scenario(**kw, steering=steering), rtol=1e-12, atol=1e-12)
    t, r, v, m, status, _ = truths[case]
    assert aj.status_name(f.status) == status
    rn, vn, gamma, lat, lon, inc = describe(t, r, v, kw.get("earth_rotation_rad_s", 0.0))
    np.testing.assert_allclose([float(f.final.r_km), float(f.final.V_kms)], [rn, vn], rtol=1e-9)
    np.testing.assert_allclose([float(f.final.gamma_rad), float(f.final.latitude_rad),
                                float(f.final.longitude_rad)], [gamma, lat, lon], atol=1e-9)


@pytest.mark.parametrize("case", list(CASES))
def test_peak_loads_agree_with_a_dense_evaluation(truths, case):
    kw, steering = CASES[case]
    scenario = aj.Scenario(**kw, steering=steering)
    *_, dense = truths[case]
    i_q, i_a = np.argmax(dense[:, 1]), np.argmax(dense[:, 2])
    f = aj.fly(STUDY, VEHICLE, scenario, rtol=1e-10, atol=1e-10)
    b = aj.fly_batch(STUDY, VEHICLE, scenario)
    # fly's Hermite pieces between 33 samples per phase: within 2e-6 (measured 7.2e-7 for the
    # gravity turn, whose q peaks 16 s into a 24 s burn); the batched kernel's between its
    # own (longer) steps: within 1e-4.
    for loads, rel, dt in ((f.loads, 2e-6, 5e-3),
                           (jax.tree_util.tree_map(lambda a: a[0], b.loads), 1e-4, 0.05)):
        assert float(loads.max_q_kPa) == pytest.approx(dense[i_q, 1], rel=rel)
        assert float(loads.max_axial_g) == pytest.approx(dense[i_a, 2], rel=rel)
        assert abs(float(loads.max_q_t_s) - dense[i_q, 0]) < dt
        # The axial peak is at a burnout: the same instant to 1e-6 s.
        assert abs(float(loads.max_axial_t_s) - dense[i_a, 0]) < 1e-6


def _gaussian_samples(n, s0, width=0.3):
    s = np.linspace(0.0, 1.0, n)
    f = np.exp(-(((s - s0) / width) ** 2))
    return jax.numpy.asarray(f), jax.numpy.asarray(f * -2.0 * (s - s0) / width**2 / (n - 1))


def test_sampled_peak_converges_at_fourth_order():
    """The largest Hermite piece of samples of exp(−((s − s0)/w)²), whose peak is 1 at s0: the
    worst error over 101 peak positions falls by 2⁴ per halving of the spacing, never
    overshoots, and places the peak to within the spacing's square."""
    worst = []
    for n in (17, 33, 65, 129):
        errors = []
        for s0 in np.linspace(0.3, 0.7, 101):
            value, at = sampled_peak(*_gaussian_samples(n, s0))
            errors.append(1.0 - float(value))
            assert abs(float(at) / (n - 1) - s0) < (1.0 / (n - 1)) ** 2
        assert min(errors) >= 0.0
        worst.append(max(errors))
    order = np.log2(np.asarray(worst[:-1]) / np.asarray(worst[1:]))
    np.testing.assert_allclose(order, 4.0, atol=0.05)
    assert worst[1] < 4e-6  # 33 samples


def test_sampled_peak_skips_samples_that_were_not_saved():
    """Past an impact the solver saves inf: those samples are no candidates, and the pieces
    next to them fall back to their finite end; with none finite the peak is −inf."""
    values, rates = _gaussian_samples(33, 0.8)
    cut = values.at[20:].set(jax.numpy.inf), rates.at[20:].set(jax.numpy.inf)
    value, at = sampled_peak(*cut)
    assert float(value) == float(values[19]) and float(at) == 19.0
    assert float(sampled_peak(values * jax.numpy.nan, rates)[0]) == -np.inf
    grad = jax.grad(lambda v: sampled_peak(v, cut[1])[0])(cut[0])
    assert np.all(np.isfinite(grad)) and float(grad[19]) == 1.0


def test_no_program_is_the_gravity_turn_and_a_zero_program_agrees():
    fly = jax.jit(aj.fly)
    base = fly(STUDY, VEHICLE, aj.Scenario())
    none = fly(STUDY, VEHICLE, aj.Scenario(steering=None))
    for a, b in zip(jax.tree_util.tree_leaves(base.final), jax.tree_util.tree_leaves(none.final),
                    strict=True):
        np.testing.assert_array_equal(a, b)
    zero = fly(STUDY, VEHICLE, aj.Scenario(steering=aj.Steering([0.0, 100.0], [0.0, 0.0])))
    for a, b in zip(jax.tree_util.tree_leaves(base.final), jax.tree_util.tree_leaves(zero.final),
                    strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


@pytest.mark.slow
def test_batched_steering_per_member():
    programs = aj.Steering(np.tile([0.0, 30.0, 300.0], (3, 1)),
                           [[0.0, 0.0, 0.0], [0.0, -10.0, 5.0], [5.0, 5.0, 5.0]])
    batch = aj.fly_batch(STUDY, VEHICLE, aj.Scenario(steering=programs), rtol=1e-10,
                         atol=1e-10)
    for i in range(3):
        one = aj.Steering(programs.t_s[i], programs.angle_deg[i])
        f = aj.fly(STUDY, VEHICLE, aj.Scenario(steering=one), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(batch.final.r_km[i], f.final.r_km, rtol=1e-8)


@pytest.mark.parametrize("t_s, angle_deg, match", [
    ([10.0, 5.0], [0.0, 1.0], "steering.t_s = .* is not strictly increasing"),
    ([0.0, float("nan")], [0.0, 1.0], "steering.t_s = .* is not finite"),
    ([0.0, 10.0], [0.0, 95.0], r"steering.angle_deg = 95 is outside the valid range \[-90, 90\]"),
    ([0.0, 10.0], [0.0], "steering.angle_deg has .* knots but steering.t_s has"),
])
def test_bad_knots_are_one_line_errors(t_s, angle_deg, match):
    with pytest.raises(ValueError, match=match):
        aj.Steering(t_s, angle_deg)


def test_fly_cli_takes_isp_and_mdot(capsys):
    import json

    from ascent_jax.cli import main

    rc = main(["fly", "--isp", "263", "230", "260", "--mdot", "380.228", "625.961", "120",
               "--coast1", "214", "--json", "--no-cache"])
    record = json.loads(capsys.readouterr().out)
    f = aj.fly(STUDY, VEHICLE)
    assert rc == 0 and record["rp_km"] == pytest.approx(float(f.orbit.rp_km), rel=1e-12)
    assert record["max_q_kPa"] == pytest.approx(float(f.loads.max_q_kPa), rel=1e-12)
    rc = main(["fly", "--isp", "263", "230", "--mdot", "380", "625", "120", "--no-cache"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--isp has 2 values; expected 3" in err[0]


@pytest.mark.slow
def test_gradient_of_a_limited_objective_matches_central_differences():
    from ascent_jax.design import design_objective

    limits = aj.Limits(max_q_kPa=150.0, max_axial_g=15.0)
    scenario = aj.Scenario(steering=PROGRAM)

    def g_of(mdot1):
        d = aj.Design(STUDY.isp_s, STUDY.mdot_kgs.at[0].set(mdot1), STUDY.coast_s)
        return design_objective(d, vehicle=VEHICLE, scenario=scenario, limits=limits,
                                rtol=1e-13, atol=1e-13).limit_g

    x = 300.0
    jac = np.asarray(jax.jacrev(g_of)(x))
    g = jax.jit(g_of)

    def central(h):
        return (np.asarray(g(x + h)) - np.asarray(g(x - h))) / (2 * h)

    # The axial peak (~398 g0) moves by 2.5e-3 g0 per kg/s: at rtol 1e-10 the solver's own
    # error over a step h = 1e-3 is 2e-5 of the difference. Hence rtol 1e-13 and a wide step,
    # with Richardson's extrapolation of two central differences (truncation error O(h⁴)).
    h = 0.2
    fd = (4.0 * central(h / 2) - central(h)) / 3.0
    np.testing.assert_allclose(jac, fd, rtol=1e-6)


@pytest.mark.slow
def test_limited_optimum_honours_its_limits_when_re_flown():
    # The orbit problem of the main job's study (b) from its 50 kg design, which reaches the
    # target, under a q limit 2 % below its own peak: the optimum must reach the target again,
    # with the limit binding and met within 1e-4 when re-flown at rtol 1e-12. At 10 % below,
    # this problem has no feasible point with γ0 fixed (it ends 3.8 % over): the stop says so.
    start = aj.Design([272.3286432953248, 256.2533361994807, 279.9937199588445],
                      [220.30767975317565, 625.6046081598739, 119.95316425361928],
                      [138.63762859837982, 130.64503510344122])
    q_free = float(aj.fly(start, VEHICLE).loads.max_q_kPa)
    limits = aj.Limits(max_q_kPa=0.98 * q_free)
    res = aj.optimize_design(start, limits=limits, progress=False, max_iter=100, max_outer=8)
    assert res.converged and res.reached
    g = float(res.flight.loads.max_q_kPa) / (0.98 * q_free) - 1.0
    assert -1e-3 < g <= 1e-4
    short = aj.optimize_design(start, limits=aj.Limits(max_q_kPa=0.9 * q_free), progress=False,
                               max_iter=20, max_outer=2)
    assert short.stop == "limits_violated" and not short.converged
    assert float(short.flight.loads.max_q_kPa) > 0.9 * q_free * (1.0 + 1e-4)
