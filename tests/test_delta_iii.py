"""Betts' Delta III (docs/model.md, "Optimal ascent of a staged vehicle"): `solve_ascent`'s
optimum against the published final mass (YAPSS's test asserts 7529.712287 kg; GPOPS-II
reports 7529.7123 kg), re-flown by the independent scipy integration (tests/scipy_staged.py,
DOP853 at rtol 1e-12), which must meet the five elements; and the optimiser's claim of an
optimum against a scan of the free cutoff on the orbit."""

import numpy as np
import pytest

import ascent_jax as aj  # noqa: F401  (float64)
from ascent_jax.design import solve_ascent
from ascent_jax.flight import StagedDesign
from ascent_jax.model import ElementTarget, classical_elements

from . import scipy_staged as ref
from .test_staged import vehicle_of

PUBLISHED_KG = 7529.712287
TARGET = ElementTarget(a_km=24361.14, e=0.7308, inclination_deg=28.5, raan_deg=269.8,
                       argp_deg=130.5)


@pytest.fixture(scope="module")
def optimum():
    spec = ref.core_with_boosters()
    vehicle, site, planet = vehicle_of(spec)
    return spec, solve_ascent(vehicle, TARGET, site=site, planet=planet)


def test_final_mass_matches_the_published_optimum(optimum):
    _, res = optimum
    assert res.converged, res.message
    assert res.max_residual < 1e-8
    assert abs(res.final_mass_kg / PUBLISHED_KG - 1.0) < 5e-4  # the 0.05 %
    # What it reaches in fact: within 0.01 kg (the knots' restriction of the steering costs
    # a few grams at 7 knots per phase).
    assert res.final_mass_kg == pytest.approx(PUBLISHED_KG, abs=0.01)


def test_scipy_reflight_meets_the_five_elements(optimum):
    spec, res = optimum
    design = res.design
    cutoff = float(np.asarray(design.free)[0])
    spec = dict(spec)
    spec["stages"] = [dict(s) for s in spec["stages"]]
    spec["stages"][1]["cutoff"] = cutoff
    flown = ref.fly(spec, attitude={"pitch_deg": np.asarray(design.attitude.pitch_deg),
                                    "heading_deg": np.asarray(design.attitude.heading_deg)},
                    rtol=1e-12)
    y = flown["y"]
    el = classical_elements(y[0:3], y[3:6], spec["planet"]["mu_km3_s2"])
    assert abs(float(el.a_km) - 24361.14) < 0.1
    assert abs(float(el.e) - 0.7308) < 1e-5
    for got, want in ((el.inclination_rad, 28.5), (el.raan_rad, 269.8), (el.argp_rad, 130.5)):
        assert abs(float(np.rad2deg(got)) - want) < 1e-3
    assert y[6] == pytest.approx(res.final_mass_kg, rel=1e-9)
    assert flown["min_altitude_km"] > -1e-6  # it never goes below the ground
    # The optimum's own least sampled altitude: liftoff's, on the ground.
    assert abs(res.min_altitude_km) < 1e-9


def test_no_earlier_cutoff_reaches_the_orbit(optimum):
    """A brute-force check of the optimality claim. The final mass falls by ṁ per second of
    burn, so the optimum is the earliest cutoff from which the orbit can be reached: with the
    cutoff pinned (to a microsecond) 3 s later, least squares alone reaches the orbit from the
    optimum's steering; pinned 3 s earlier, it does not."""
    spec, res = optimum
    vehicle, site, planet = vehicle_of(spec)
    cutoff = float(np.asarray(res.design.free)[0])
    for shift, reachable in ((+3.0, True), (-3.0, False)):
        pin = cutoff + shift
        guess = StagedDesign(free=np.array([pin]), attitude=res.design.attitude)
        found = solve_ascent(vehicle, TARGET, site=site, planet=planet, guess=guess,
                             maximize=False, free_bounds=[(pin, pin + 1e-6)])
        # Reached: misses of a few 1e-8 (|h| to 5e-8 relative: a to about 2 m). Not reached:
        # a miss four orders larger at least.
        if reachable:
            assert found.max_residual < 1e-6, found.max_residual
        else:
            assert found.max_residual > 1e-4, found.max_residual
        if reachable:
            assert found.final_mass_kg < res.final_mass_kg


@pytest.mark.slow
def test_experiment_writes_result_control_and_figure(tmp_path):
    """`python experiments/delta_iii.py --out D --monte-carlo 300` as a user runs it:
    result.json's keys and values, control.csv at most 0.5 s apart with both sides of every
    phase boundary; samples.csv's inserted column recomputed from its own elements and
    dispersion.json's tolerances, and its mean the reported probability."""
    import csv
    import importlib.util
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "experiments" / "delta_iii.py"
    spec = importlib.util.spec_from_file_location("delta_iii", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--out", str(tmp_path / "d"), "--monte-carlo", "300"]) == 0
    result = json.loads((tmp_path / "d" / "result.json").read_text())
    for key in ("final_mass_kg", "tf_s", "a_km", "e", "inclination_deg", "raan_deg",
                "argp_deg", "wall_s", "compile_s"):
        assert isinstance(result[key], float), key
    assert abs(result["final_mass_kg"] / PUBLISHED_KG - 1) < 5e-4
    assert abs(result["a_km"] - 24361.14) < 0.1 and abs(result["e"] - 0.7308) < 1e-5
    with open(tmp_path / "d" / "control.csv") as fh:
        rows = list(csv.DictReader(fh))
    t = np.array([float(r["t_s"]) for r in rows])
    phase = np.array([int(r["phase"]) for r in rows])
    u = np.array([[float(r[k]) for k in ("ux", "uy", "uz")] for r in rows])
    assert sorted(set(phase)) == [1, 2, 3, 4]
    assert np.all(np.diff(t) <= 0.5 + 1e-12) and np.all(np.diff(t) >= 0)
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0, rtol=1e-12)
    for p in (1, 2, 3):  # the boundary after phase p appears in both phases
        assert t[phase == p][-1] == pytest.approx(t[phase == p + 1][0], abs=1e-9)
    assert t[-1] == pytest.approx(result["tf_s"], rel=1e-12)
    assert (tmp_path / "d" / "ascent.png").stat().st_size > 10_000
    assert (tmp_path / "d" / "dispersion.png").stat().st_size > 10_000
    dispersion = json.loads((tmp_path / "d" / "dispersion.json").read_text())
    with open(tmp_path / "d" / "samples.csv") as fh:
        samples = list(csv.DictReader(fh))
    assert len(samples) == dispersion["n"] == result["dispersion"]["n"] == 300
    want = dict(a_km=24361.14, e=0.7308, inclination_deg=28.5, raan_deg=269.8, argp_deg=130.5)
    for row in samples:
        within = all(abs((float(row[k]) - v + 180.0) % 360.0 - 180.0 if k.endswith("p_deg")
                         or k == "raan_deg" else float(row[k]) - v)
                     <= dispersion["tolerances"][k] for k, v in want.items())
        assert int(row["inserted"]) == int(within and int(row["status"]) == 0)
    inserted = np.mean([int(r["inserted"]) for r in samples])
    assert dispersion["probability"] == pytest.approx(inserted, abs=1e-15)
    assert dispersion["interval"][0] <= inserted <= dispersion["interval"][1]
    assert {"isp_scale1", "isp_scale2", "structure1_kg", "structure2_kg", "drag_coefficient",
            "density_scale"} <= set(samples[0])


@pytest.mark.slow
def test_a_subset_of_elements_two_stage_to_a_circular_orbit():
    """Any subset of the elements: a two-stage vehicle with a free second-stage cutoff to a
    300 km circular orbit by (rp, ra) alone; the optimum re-flown by scipy meets both to
    1e-6 relative, and its final mass is the plan's at its cutoff."""
    spec = ref.two_stage()
    spec["stages"][1]["cutoff"] = 260.0
    vehicle, site, planet = vehicle_of(spec)
    radius = spec["planet"]["radius_km"] + 300.0
    res = solve_ascent(vehicle, ElementTarget(rp_km=radius, ra_km=radius), site=site,
                       planet=planet)
    assert res.converged, res.message
    cutoff = float(np.asarray(res.design.free)[0])
    spec["stages"][1]["cutoff"] = cutoff
    y = ref.fly(spec, attitude={"pitch_deg": np.asarray(res.design.attitude.pitch_deg),
                                "heading_deg": np.asarray(res.design.attitude.heading_deg)},
                rtol=1e-12)["y"]
    el = classical_elements(y[0:3], y[3:6], spec["planet"]["mu_km3_s2"])
    a, e = float(el.a_km), float(el.e)
    assert a * (1 - e) == pytest.approx(radius, rel=1e-6)
    assert a * (1 + e) == pytest.approx(radius, rel=1e-6)
    assert y[6] == pytest.approx(300.0 + 250.0 + 7.5 * (270.0 - cutoff), rel=1e-9)


@pytest.mark.slow
def test_the_largest_payload_matches_a_scan():
    """objective="payload": the largest payload the Delta III takes to the orbit burns stage 2
    out; a brute-force check: with 10 kg less payload the orbit is reached by least squares
    alone, with 10 kg more it is not."""
    from pathlib import Path

    from ascent_jax.io import load_staged_config
    from ascent_jax.model import StagedVehicle

    cfg = load_staged_config(Path(__file__).resolve().parent.parent / "examples"
                             / "delta_iii.toml")
    res = solve_ascent(cfg.vehicle, cfg.target, site=cfg.site, planet=cfg.planet,
                       objective="payload")
    assert res.converged, res.message
    payload = res.payload_kg
    assert float(np.asarray(res.design.free)[0]) == pytest.approx(700.0, abs=1e-6)
    assert res.final_mass_kg == pytest.approx(payload + 2480.0, rel=1e-12)
    assert payload > 4164.0 + 800.0  # more than the spare propellant of the mass optimum
    v = cfg.vehicle
    for shift, reachable in ((-10.0, True), (+10.0, False)):
        vehicle = StagedVehicle(v.stages, payload + shift,
                                reference_area_m2=v.reference_area_m2,
                                drag_coefficient=v.drag_coefficient)
        guess = StagedDesign(free=np.array([700.0]), attitude=res.design.attitude)
        found = solve_ascent(vehicle, cfg.target, site=cfg.site, planet=cfg.planet,
                             guess=guess, maximize=False, free_bounds=[(700.0 - 1e-6, 700.0)])
        if reachable:
            assert found.max_residual < 1e-6, found.max_residual
        else:
            assert found.max_residual > 1e-4, found.max_residual
