"""Loads of a staged vehicle (docs/model.md, "Loads of a staged vehicle"): the peaks of the
dynamic pressure and the axial load against a dense evaluation of the independent scipy
integration (tests/scipy_staged.py); the peak's gradient against finite differences; and
`solve_ascent` under a q limit on the Delta III, re-flown by scipy and checked by a
pinned-cutoff scan."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ascent_jax as aj  # noqa: F401  (float64)
from ascent_jax.design import AscentSolver, solve_ascent
from ascent_jax.flight import StagedDesign, fly_staged
from ascent_jax.model import Attitude

from . import scipy_staged as ref
from .test_staged import vehicle_of

TOL = 1e-12
CASES = {"two_stage": ref.two_stage, "curve_stage": ref.curve_stage,
         "core_with_boosters": ref.core_with_boosters}


@pytest.mark.parametrize("name", CASES)
def test_peaks_match_a_dense_scipy_evaluation(name):
    """At 65 samples a phase (every knot among them): peak q to 2e-6 and its time to 0.05 s,
    the axial load's peak (at a burnout or a thrust curve's knot) to 1e-9 and its time to
    1e-9 s, against 2,001 points a segment of scipy's dense output."""
    spec = CASES[name]()
    vehicle, site, planet = vehicle_of(spec)
    pitch, heading = ref.pitch_program(spec, 4, pitch_start_deg=88.0)
    flight = fly_staged(vehicle, StagedDesign(attitude=Attitude(pitch, heading)), site=site,
                        planet=planet, rtol=TOL, atol=TOL, n_peak=65)
    want = ref.fly(spec, attitude={"pitch_deg": pitch, "heading_deg": heading}, rtol=TOL,
                   loads=True)
    loads = flight.loads
    assert float(loads.max_q_kPa) == pytest.approx(want["max_q_kPa"], rel=2e-6)
    assert float(loads.max_q_t_s) == pytest.approx(want["max_q_t_s"], abs=0.05)
    assert float(loads.max_axial_g) == pytest.approx(want["max_axial_g"], rel=1e-9)
    assert float(loads.max_axial_t_s) == pytest.approx(want["max_axial_t_s"], abs=1e-9)
    assert loads.q_kPa.shape == (len(flight.t_s) - 1,)


@pytest.mark.slow
def test_peak_q_gradient_matches_finite_differences():
    """d(peak q)/d(a pitch knot) of the first phase: reverse mode against a central
    difference (h = 1e-4 deg, rtol 1e-12) to 1e-5."""
    spec = ref.two_stage()
    vehicle, site, planet = vehicle_of(spec)
    pitch, heading = ref.pitch_program(spec, 4, pitch_start_deg=88.0)

    def peak(knot):
        p = jnp.asarray(pitch).at[0, 1].set(knot)
        return fly_staged(vehicle, StagedDesign(attitude=Attitude(p, jnp.asarray(heading))),
                          site=site, planet=planet, rtol=TOL, atol=TOL, n_peak=65).loads.q_kPa[0]

    x = float(pitch[0, 1])
    grad = float(jax.jit(jax.grad(peak))(x))
    f = jax.jit(peak)
    h = 1e-4
    fd = (float(f(x + h)) - float(f(x - h))) / (2 * h)
    assert abs(grad) > 1e-3  # the knot moves the peak
    assert grad == pytest.approx(fd, rel=1e-5)


def test_bad_load_settings_are_refused():
    spec = ref.two_stage()
    vehicle, site, planet = vehicle_of(spec)
    with pytest.raises(ValueError, match="n_peak = 1 is outside the valid range"):
        fly_staged(vehicle, site=site, planet=planet, n_peak=1)
    with pytest.raises(ValueError, match=r"max_q_kPa = 0.0 is outside the valid range \(0, inf\)"):
        AscentSolver(max_q_kPa=0.0)
    with pytest.raises(ValueError, match=r"max_axial_g = inf is outside the valid range"):
        AscentSolver(max_axial_g=float("inf"))
    with pytest.raises(ValueError, match=r"n_peak = 1 is outside the valid range \[2, inf\)"):
        AscentSolver(n_peak=1)


@pytest.mark.slow
def test_delta_iii_under_a_q_limit():
    """The Delta III with q ≤ 45 kPa (its free optimum peaks at 61 kPa): the optimum meets the
    limit, re-flown by scipy at rtol 1e-12 with a dense evaluation (at most 45 kPa + 2e-6) and
    the five elements (a to 0.1 km, e to 1e-5, the angles to 0.001°); it carries less mass
    than the free optimum. Optimality by a scan: with the cutoff pinned 1 s earlier the orbit
    is reachable, but not within the limit; pinned 1 s later it is, with less mass."""
    from .test_delta_iii import TARGET

    spec = ref.core_with_boosters()
    vehicle, site, planet = vehicle_of(spec)
    solver = AscentSolver(max_q_kPa=45.0)
    free = solve_ascent(vehicle, TARGET, site=site, planet=planet)
    res = solve_ascent(vehicle, TARGET, site=site, planet=planet, solver=solver)
    assert res.converged, res.message
    assert float(res.flight.loads.max_q_kPa) == pytest.approx(45.0, rel=1e-6)
    assert res.final_mass_kg < free.final_mass_kg - 10.0
    attitude = {"pitch_deg": np.asarray(res.design.attitude.pitch_deg),
                "heading_deg": np.asarray(res.design.attitude.heading_deg)}
    member = dict(spec, stages=[dict(s) for s in spec["stages"]])
    cutoff = float(np.asarray(res.design.free)[0])
    member["stages"][1]["cutoff"] = cutoff
    again = ref.fly(member, attitude=attitude, rtol=TOL, loads=True)
    assert again["max_q_kPa"] <= 45.0 * (1 + 2e-6)
    el = aj.model.classical_elements(again["y"][0:3], again["y"][3:6],
                                     spec["planet"]["mu_km3_s2"])
    assert float(el.a_km) == pytest.approx(TARGET.a_km, abs=0.1)
    assert float(el.e) == pytest.approx(TARGET.e, abs=1e-5)
    for got, want in ((el.inclination_rad, TARGET.inclination_deg),
                      (el.raan_rad, TARGET.raan_deg), (el.argp_rad, TARGET.argp_deg)):
        assert float(np.rad2deg(got)) == pytest.approx(want, abs=1e-3)
    # The limit costs propellant: the free optimum cuts off 1.7 s earlier. Pinned 1 s earlier
    # than the limited optimum, the orbit is still reachable without the limit (least squares
    # alone), but no steering reaches it within the limit (SLSQP, 60 iterations); pinned 1 s
    # later, one does.
    assert float(np.asarray(free.design.free)[0]) < cutoff - 1.0
    for shift, reachable in ((+1.0, True), (-1.0, False)):
        pin = cutoff + shift
        guess = StagedDesign(free=np.array([pin]), attitude=res.design.attitude)
        unlimited = solve_ascent(vehicle, TARGET, site=site, planet=planet, guess=guess,
                                 maximize=False, free_bounds=[(pin, pin + 1e-6)])
        assert unlimited.max_residual < 1e-6, unlimited.max_residual
        found = solve_ascent(vehicle, TARGET, site=site, planet=planet, guess=guess,
                             solver=AscentSolver(max_q_kPa=45.0, max_iter=60),
                             free_bounds=[(pin, pin + 1e-6)])
        q = float(found.flight.loads.max_q_kPa)
        met = found.max_residual < 1e-6 and q <= 45.0 * (1 + 1e-6)
        assert met == reachable, (shift, found.max_residual, q, found.message)
        if reachable:
            assert found.final_mass_kg < res.final_mass_kg
