"""Dispersions of a staged vehicle (docs/model.md, "Dispersions of a staged vehicle"): a
dispersed member (`StagedDeviation`, a planet's density scale, a payload) against the
independent scipy integration of the vehicle those numbers describe; the staged Monte Carlo's
draws, reproducibility and criterion, and its insertion probability against the exact one of a
one-parameter case (the payload interval found by root-finding, and the normal CDF)."""

import math

import jax
import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.stats import norm

import ascent_jax as aj  # noqa: F401  (float64)
from ascent_jax.batch import Normal, fly_staged_batch, staged_monte_carlo
from ascent_jax.flight import StagedDesign, StagedDeviation, fly_staged
from ascent_jax.model import Attitude, ElementTarget, LaunchSite, Planet

from . import scipy_staged as ref
from .test_staged import vehicle_of

TOL = 1e-12


def _dispersed_spec(spec, isp_scale, structure_kg, drag_coefficient, density_scale, payload):
    """The reference spec of the vehicle a deviation describes: every engine of stage k (its
    boosters' and a thrust curve's) at isp_scale[k] times its thrust at the same flow, the
    structures grown, C_D, ρ0 and the payload replaced."""
    out = dict(spec, drag_coefficient=drag_coefficient, payload_kg=payload,
               planet=dict(spec["planet"], rho0_kgm3=spec["planet"]["rho0_kgm3"]
                           * density_scale))
    stages = []
    for st, f, ds in zip(spec["stages"], isp_scale, structure_kg, strict=True):
        st = dict(st, structure_kg=st["structure_kg"] + ds)
        if "curve" in st:
            st["curve"] = dict(st["curve"], thrust_kN=list(f * np.asarray(
                st["curve"]["thrust_kN"])))
        else:
            st["thrust_kN"] = f * st["thrust_kN"]
        st["boosters"] = [dict(b, thrust_kN=f * b["thrust_kN"]) for b in st.get("boosters", [])]
        stages.append(st)
    out["stages"] = stages
    return out


CASES = {"two_stage": ref.two_stage, "curve_stage": ref.curve_stage,
         "core_with_boosters": lambda: ref.core_with_boosters(v0_kms=0.01, gamma0_deg=89.0)}


@pytest.mark.parametrize("name", CASES)
def test_dispersed_members_match_scipy(name):
    """Two dispersed members in one batch, each against scipy (DOP853, rtol 1e-12) flying the
    vehicle its numbers describe, to 1e-9; the second alone by `fly_staged` as in the batch."""
    spec = CASES[name]()
    vehicle, site, planet = vehicle_of(spec)
    s = vehicle.n_stages
    pitch, heading = ref.pitch_program(spec, 4, pitch_start_deg=88.0)
    attitude = Attitude(pitch, heading)
    isp = np.array([np.linspace(0.99, 1.01, s), np.linspace(1.02, 0.985, s)])
    structure = np.array([np.linspace(5.0, -3.0, s), np.linspace(-2.0, 8.0, s)])
    cd = np.array([0.45, 0.6]) * vehicle.drag_coefficient / 0.5
    density = np.array([0.9, 1.15])
    payload = vehicle.payload_kg + np.array([3.0, -2.0])
    batch = fly_staged_batch(
        vehicle, StagedDesign(attitude=attitude, payload_kg=payload),
        deviations=StagedDeviation(isp, structure, cd), sites=site,
        planet=Planet(planet.mu_km3_s2, planet.radius_km, planet.rotation_rad_s,
                      planet.atmosphere, density_scale=density), rtol=TOL, atol=TOL)
    assert np.all(np.asarray(batch.status) == 0)
    for k in range(2):
        member = _dispersed_spec(spec, isp[k], structure[k], cd[k], density[k], payload[k])
        expected = ref.fly(member, attitude={"pitch_deg": pitch, "heading_deg": heading},
                           rtol=TOL)["y"]
        scale = np.array([*[np.linalg.norm(expected[:3])] * 3,
                          *[np.linalg.norm(expected[3:6])] * 3, expected[6]])
        np.testing.assert_array_less(np.abs(np.asarray(batch.y_final[k]) - expected) / scale,
                                     1e-9)
    alone = fly_staged(vehicle, StagedDesign(attitude=attitude, payload_kg=payload[1]),
                       site=site, rtol=TOL, atol=TOL,
                       planet=Planet(planet.mu_km3_s2, planet.radius_km,
                                     planet.rotation_rad_s, planet.atmosphere,
                                     density_scale=density[1]),
                       deviation=StagedDeviation(isp[1], structure[1], cd[1]))
    np.testing.assert_allclose(np.asarray(alone.y_final), np.asarray(batch.y_final[1]),
                               rtol=1e-11)


def _two_stage():
    spec = ref.two_stage()
    vehicle, site, planet = vehicle_of(spec)
    pitch, heading = ref.pitch_program(spec, 4, pitch_start_deg=88.0)
    design = StagedDesign(attitude=Attitude(pitch, heading))
    return vehicle, design, site, planet


@pytest.fixture(scope="module")
def two_stage():
    vehicle, design, site, planet = _two_stage()
    nominal = fly_staged(vehicle, design, site=site, planet=planet)
    target = ElementTarget(a_km=float(nominal.elements.a_km))
    return vehicle, design, site, planet, target


SPEC = {"isp_scale1": Normal(0.002), "isp_scale2": Normal(0.002),
        "payload_kg": Normal(0.01, relative=True), "drag_coefficient": Normal(0.02, relative=True),
        "structure2_kg": Normal(0.5), "azimuth_deg": Normal(0.1)}


@pytest.mark.slow
def test_staged_samples_are_reproducible(two_stage):
    """The first 40 of 80 samples are those of a run of 40, bit for bit, and their outcomes
    agree to 1e-9 whatever the chunk size; a different seed draws different samples."""
    vehicle, design, site, planet, target = two_stage
    kw = dict(site=site, planet=planet, tolerances={"a_km": 15.0})
    short = staged_monte_carlo(vehicle, design, target, SPEC, n=40, seed=3, **kw)
    long = staged_monte_carlo(vehicle, design, target, SPEC, n=80, seed=3, chunk_size=16, **kw)
    for name in SPEC:
        np.testing.assert_array_equal(short.samples[name], long.samples[name][:40])
    np.testing.assert_allclose(np.asarray(short.flight.y_final),
                               np.asarray(long.flight.y_final[:40]), rtol=1e-9)
    np.testing.assert_array_equal(short.misses["a_km"] == 0.0, False)
    assert 0 < np.sum(long.inserted) < 80  # the tolerance cuts inside the spread
    np.testing.assert_array_equal(short.inserted, long.inserted[:40])
    other = staged_monte_carlo(vehicle, design, target, SPEC, n=40, seed=4, **kw)
    assert not np.any(other.samples["payload_kg"] == short.samples["payload_kg"])
    assert short.interval[0] <= short.probability <= short.interval[1]


def test_staged_probability_is_the_exact_one_of_a_payload_dispersion(two_stage):
    """Only the payload dispersed (σ = 3 kg): a sample is inserted exactly when its payload
    lies in the interval where |a − a*| ≤ 10 km, found by root-finding on single flights; the
    Monte Carlo's probability is then Φ(b) − Φ(a) within four binomial standard errors."""
    vehicle, design, site, planet, _ = two_stage
    p0 = vehicle.payload_kg
    nominal = fly_staged(vehicle, design, site=site, planet=planet)
    # A target 2 kg of payload off the nominal: the interval is asymmetric about p0.
    shifted = fly_staged(vehicle, StagedDesign(attitude=design.attitude, payload_kg=p0 + 2.0),
                         site=site, planet=planet)
    target = ElementTarget(a_km=float(shifted.elements.a_km))
    assert float(nominal.elements.a_km) != float(shifted.elements.a_km)
    a_of = jax.jit(lambda p: fly_staged(vehicle, StagedDesign(attitude=design.attitude,
                                                              payload_kg=p),
                                        site=site, planet=planet).elements.a_km)
    tol = 10.0

    def edge(sign):
        return brentq(lambda p: float(a_of(p)) - (target.a_km + sign * tol), p0 - 40.0,
                      p0 + 40.0, xtol=1e-10)

    lo, hi = sorted((edge(+1.0), edge(-1.0)))
    sigma, n = 3.0, 3000
    mc = staged_monte_carlo(vehicle, design, target, {"payload_kg": Normal(sigma)}, n=n,
                            seed=11, site=site, planet=planet, tolerances={"a_km": tol})
    p = mc.samples["payload_kg"]
    clear = (np.abs(p - lo) > 1e-6) & (np.abs(p - hi) > 1e-6)
    np.testing.assert_array_equal(mc.inserted[clear], ((p >= lo) & (p <= hi))[clear])
    exact = norm.cdf((hi - p0) / sigma) - norm.cdf((lo - p0) / sigma)
    assert 0.2 < exact < 0.8
    assert abs(mc.probability - exact) <= 4.0 * math.sqrt(exact * (1 - exact) / n)


def test_a_failed_member_is_its_own_status(two_stage):
    """A member that cannot finish (a mass flow that empties the vehicle before its burn
    ends, so its mass goes negative) fails alone: its partners fly as they do without it."""
    vehicle, design, site, planet, _ = two_stage
    s = vehicle.n_stages
    isp = np.ones((3, s))
    structure = np.zeros((3, s))
    structure[1, -1] = -vehicle.stages[-1].structure_kg - vehicle.payload_kg - 5e3
    batch = fly_staged_batch(vehicle, StagedDesign(attitude=design.attitude),
                             deviations=StagedDeviation(isp, structure), sites=site,
                             planet=planet)
    status = np.asarray(batch.status)
    assert status[1] != 0 and status[0] == 0 and status[2] == 0
    alone = fly_staged_batch(vehicle, StagedDesign(attitude=design.attitude),
                             deviations=StagedDeviation(isp[:1], structure[:1]), sites=site,
                             planet=planet)
    np.testing.assert_allclose(np.asarray(alone.y_final[0]), np.asarray(batch.y_final[0]),
                               rtol=1e-11)


@pytest.mark.parametrize("kwargs, message", [
    (dict(dispersions={"isp_scale3": Normal(0.01)}),
     r"dispersions\['isp_scale3'\]: the vehicle has 2 stages; isp_scalek is valid for k = 1 .. 2"),
    (dict(dispersions={"isp1_s": Normal(0.01)}), "parameter 'isp1_s' is unknown; valid names: "),
    (dict(tolerances={"a": 1.0}), r"tolerances\['a'\] is not an element"),
    (dict(tolerances={"a_km": -1.0}), r"tolerances\['a_km'\] = -1.0 is outside the valid range"),
    (dict(n=0), "n = 0 is outside the valid range"),
    (dict(dispersions={"payload_kg": Normal(0.5, relative=True)}), "payload_kg: normal around"),
])
def test_bad_staged_monte_carlo_input_is_refused(two_stage, kwargs, message):
    vehicle, design, site, planet, target = two_stage
    args = dict(dispersions={"payload_kg": Normal(1.0)}, n=4, site=site, planet=planet)
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        staged_monte_carlo(vehicle, design, target, **args)


def test_bad_deviations_are_refused():
    vehicle, design, site, planet = _two_stage()
    with pytest.raises(ValueError, match=r"deviation.isp_scale has shape \(3,\); the vehicle "
                                         "has 2 stages"):
        fly_staged(vehicle, design, site=site, planet=planet,
                   deviation=StagedDeviation(isp_scale=np.ones(3)))
    with pytest.raises(ValueError, match=r"deviation.isp_scale = .* is outside the valid "
                                         r"range \(0, inf\)"):
        fly_staged(vehicle, design, site=site, planet=planet,
                   deviation=StagedDeviation(isp_scale=np.array([1.0, 0.0])))
    with pytest.raises(ValueError, match="planet.density_scale = -1.0 is outside"):
        Planet(density_scale=-1.0)
    with pytest.raises(ValueError, match="site.v0_kms"):
        LaunchSite(v0_kms=-1.0)


def test_a_copy_too_weak_to_climb_strikes_the_ground():
    """A copy at 20 % of the Isp cannot climb: it ends IMPACT where it strikes (radius
    R − 1e-6 km), at the time scipy's own event finds on the reference's equations (1e-8 s),
    its later phases of no duration; its partner in the batch flies on, as it does alone."""
    from scipy.integrate import solve_ivp

    vehicle, design, site, planet = _two_stage()
    spec = ref.two_stage()
    dev = StagedDeviation(isp_scale=np.array([[1.0, 1.0], [0.2, 1.0]]))
    batch = fly_staged_batch(vehicle, design, deviations=dev, sites=site, planet=planet,
                             rtol=TOL, atol=TOL)
    status = np.asarray(batch.status)
    assert status[0] == aj.model.Status.OK and status[1] == aj.model.Status.IMPACT
    y = np.asarray(batch.y_final[1])
    radius = spec["planet"]["radius_km"]
    assert np.linalg.norm(y[:3]) == pytest.approx(radius - 1e-6, abs=1e-9)
    t = np.asarray(batch.t_s[1])
    assert t[2] == t[1]  # the second phase never ran
    # The reference's equations with the scaled thrust, to the same event.
    member = _dispersed_spec(spec, [0.2, 1.0], [0.0, 0.0], spec["drag_coefficient"], 1.0,
                             spec["payload_kg"])
    pitch, heading = (np.asarray(a) for a in (design.attitude.pitch_deg,
                                              design.attitude.heading_deg))
    knot_s = ref.phases(member)[0]["t1_s"] / (pitch.shape[1] - 1)
    phase = ref.phases(member)[0]
    rhs = ref._make_rhs(member, phase["thrust_kN"], phase["mdot_kgs"],
                        ref._pitch_heading(0.0, knot_s, pitch[0, 0], pitch[0, 1],
                                           heading[0, 0], heading[0, 1]))

    def ground(_, yy):
        return np.linalg.norm(yy[:3]) - (radius - 1e-6)

    ground.terminal, ground.direction = True, -1
    sol = solve_ivp(rhs, (0.0, knot_s), ref.initial_state(member), method="DOP853",
                    rtol=TOL, atol=TOL, events=ground)
    assert sol.t_events[0].size == 1 and sol.t_events[0][0] < knot_s
    # Both find the root on their solver's dense interpolant, each good to about 1e-12 of the
    # state: 1e-8 s (measured 1.1e-9 s).
    assert t[1] == pytest.approx(sol.t_events[0][0], abs=1e-8)
    alone = fly_staged(vehicle, design, site=site, planet=planet, rtol=TOL, atol=TOL,
                       deviation=StagedDeviation(isp_scale=np.array([1.0, 1.0])))
    np.testing.assert_allclose(np.asarray(batch.y_final[0]), np.asarray(alone.y_final),
                               rtol=1e-11)


def test_a_batch_checks_its_values_and_compiles_once():
    """A batch refuses a deviation out of its domain, naming it (under vmap no check would see
    it), and a new value of a one-for-all input (the latitude) compiles nothing."""
    vehicle, design, site, planet = _two_stage()
    with pytest.raises(ValueError, match=r"deviation.drag_coefficient = \[-3\.\] is outside the "
                                         r"valid range \[0, inf\)"):
        fly_staged_batch(vehicle, design, sites=site, planet=planet,
                         deviations=StagedDeviation(drag_coefficient=np.array([0.5, -3.0])))
    with pytest.raises(ValueError, match=r"deviation.isp_scale has shape \(2,\); .* and member"):
        fly_staged_batch(vehicle, design, sites=site, planet=planet,
                         deviations=StagedDeviation(isp_scale=np.ones(2)))
    compiles = []
    jax.monitoring.register_event_duration_secs_listener(
        lambda e, _s, **_k: compiles.append(e)
        if e == "/jax/core/compile/backend_compile_duration" else None)
    kw = dict(latitude_deg=float(site.latitude_deg), longitude_deg=float(site.longitude_deg),
              azimuth_deg=float(site.azimuth_deg), v0_kms=float(site.v0_kms),
              gamma0_deg=float(site.gamma0_deg))
    dev = StagedDeviation(isp_scale=np.ones((2, 2)))
    first = fly_staged_batch(vehicle, design, planet=planet, sites=LaunchSite(**kw),
                             deviations=dev)
    before = len(compiles)
    kw["latitude_deg"] += 1.0
    second = fly_staged_batch(vehicle, design, planet=planet, sites=LaunchSite(**kw),
                              deviations=dev)
    assert len(compiles) == before
    assert not np.allclose(np.asarray(first.y_final), np.asarray(second.y_final))


def test_an_isp_factor_scales_a_motors_vacuum_thrust_not_the_airs_pressure():
    """A motor table with an exit area: the Isp factor f flies as the same table with f times
    its vacuum thrust (the pressure loss p_a A_e unscaled), to 1e-11."""
    from ascent_jax.model import Stage, StagedVehicle
    from ascent_jax.model.motors import MotorTable

    spec = ref.curve_stage()
    c = spec["stages"][0]["curve"]
    t = np.asarray(c["t_s"])

    def vehicle(scale):
        table = MotorTable(t, 1e3 * scale * np.asarray(c["thrust_kN"]), np.asarray(c["mdot_kgs"]),
                           np.ones(len(t)), 0.05, spec["stages"][0]["propellant_kg"])
        second = spec["stages"][1]
        return StagedVehicle([Stage(None, spec["stages"][0]["structure_kg"], motor=table),
                              Stage(second["propellant_kg"], second["structure_kg"],
                                    thrust_kN=second["thrust_kN"],
                                    mdot_kgs=second["mdot_kgs"])],
                             spec["payload_kg"], reference_area_m2=spec["reference_area_m2"],
                             drag_coefficient=spec["drag_coefficient"])

    _, site, planet = vehicle_of(spec)
    pitch, heading = ref.pitch_program(spec, 4, pitch_start_deg=88.0)
    design = StagedDesign(attitude=Attitude(pitch, heading))
    scaled = fly_staged(vehicle(1.0), design, site=site, planet=planet, rtol=TOL, atol=TOL,
                        deviation=StagedDeviation(isp_scale=np.array([1.03, 1.0])))
    rebuilt = fly_staged(vehicle(1.03), design, site=site, planet=planet, rtol=TOL, atol=TOL)
    np.testing.assert_allclose(np.asarray(scaled.y_final), np.asarray(rebuilt.y_final),
                               rtol=1e-11)
