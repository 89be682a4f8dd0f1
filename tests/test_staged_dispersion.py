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
