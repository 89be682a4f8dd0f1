"""experiments/design_grains.py as a user runs it: bad flags are one line with exit status 2,
and a run's files give its answer: each stage's .ric simulates to the burn the result
reports, under the limits, and the vehicle flown again from those files and the result's
coasts and launch angle reaches the orbit the result states."""

import json
import os
import types
from pathlib import Path

import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.model import motors

ROOT = Path(__file__).resolve().parents[1]


def _experiment(monkeypatch):
    import importlib.util

    monkeypatch.setenv("XLA_FLAGS", os.environ.get("XLA_FLAGS", ""))
    spec = importlib.util.spec_from_file_location("_exp_design_grains",
                                                  ROOT / "experiments" / "design_grains.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("args, needle", [
    (["--diameter", "0.6"], "--diameter = 0.6 is outside the valid range (0, 0.55]"),
    (["--min-port-ratio", "0.5"], "--min-port-ratio = 0.5 is outside the valid range"),
    (["--segments", "0", "1", "1"], "--segments = 0 is outside the valid range [1, inf)"),
    (["--steering-knots", "0", "20", "10"], "--steering-knots: steering.t_s"),
    (["--propellant", str(ROOT / "examples" / "motors" / "stage2_curve.eng")],
     "is a thrust curve; valid: a grain motor file"),
])
def test_bad_flags_are_one_line_and_exit_status_2(monkeypatch, capsys, tmp_path, args, needle):
    module = _experiment(monkeypatch)
    with pytest.raises(SystemExit) as stop:
        module.parse_args(["--out", str(tmp_path / "out"), "--no-cache", *args])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


def test_the_closure_keeps_the_thrust_at_launch_below_the_vertical(monkeypatch, tmp_path):
    # The steering knots were bounded by ±30 deg from a launch angle of up to 89 deg: the
    # closure pitched the thrust 16.7 deg past the vertical and flew to -2,500 km downrange.
    module = _experiment(monkeypatch)
    args = module.parse_args(["--out", str(tmp_path / "out"), "--no-cache", "--no-progress"])
    seen = {}
    monkeypatch.setattr(module, "optimize_design", lambda start, **kw: seen.update(kw))
    reference = types.SimpleNamespace(state=types.SimpleNamespace(
        gamma_rad=np.deg2rad([88.9])))
    module.close_orbit(["1D", "2B", "3C"], reference, args.config, args)
    assert "gamma0" in seen["free"] and "steering" in seen["free"]
    # (Without steering_deg, optimize_design bounds the knots by ±30 deg.)
    low, high = seen.get("steering_deg", aj.design._space.STEERING_BOUNDS_DEG)
    assert aj.PARAMETERS["gamma0_deg"].bounds[1] + high <= 90.0
    assert low < 0.0 < high  # the knots may still turn the thrust both ways


def test_a_flight_past_the_vertical_is_flagged_as_flying_backwards(monkeypatch):
    # From 89 deg, 20 deg of steering toward the vertical turns the thrust past it: the flight
    # path angle passes 90 deg and the vehicle flies back over its launch site.
    module = _experiment(monkeypatch)
    design = aj.Design.from_catalogue(["1D", "2B", "3C"])
    heads = []
    for angle in (0.0, 20.0):
        scenario = aj.Scenario(gamma0_deg=89.0, steering=aj.Steering([0.0, 100.0],
                                                                     [angle, angle]))
        heads.append(module.heading(aj.fly(design, None, scenario, n_save=33)))
    (top0, x0, back0), (top20, x20, back20) = heads
    assert not back0 and top0 <= 90.0 and x0 > 0.0
    assert back20 and top20 > 90.0 and x20 < 0.0


@pytest.mark.slow
def test_a_run_writes_grains_that_give_its_answer(monkeypatch, tmp_path):
    module = _experiment(monkeypatch)
    out = tmp_path / "grains"
    # Fewer samples, segment counts and steps than the defaults: the files must give the
    # answer whatever it is. Without the compilation cache: turning it on inside a test worker
    # would leave it on for the worker's later tests (a worker's tests share one process).
    assert module.main(["--out", str(out), "--samples", "20", "--counts", "1",
                        "--max-iter", "60", "--no-progress", "--no-cache"]) == 0
    result = json.loads((out / "result.json").read_text())
    for key in ("reached", "coast1_s", "coast2_s", "gamma0_deg", "payload_kg"):
        assert key in result
    for name in ("grain_thrust.png", "grain_sections.png", "trajectory.png"):
        assert (out / name).stat().st_size > 10_000
    vehicle = aj.Vehicle.from_shares(warn=False)
    grains = []
    for rec in result["stages"]:
        grain = motors.load_ric(out / rec["ric"])
        sim = motors.simulate(grain)
        # The file is the motor the result reports, inside the stated limits.
        assert float(sim.burn_time_s) == pytest.approx(rec["burn_time_s"], rel=1e-9)
        assert float(np.max(sim.pressure_Pa)) <= result["limits"]["max_pressure_Pa"]
        assert rec["port_ratio"] >= result["limits"]["min_port_ratio"] * (1 - 1e-9)
        assert float(grain.propellant_kg) == pytest.approx(
            float(vehicle.propellant_kg[rec["stage"] - 1]), rel=1e-12)
        assert len(grain.grains) == 1 and int(grain.counts[0]) == rec["segments"]
        grains.append(grain)
    design = aj.Design.from_motors(grains, result["coast1_s"], result["coast2_s"])
    steering = aj.Steering(result["steering"]["t_s"], result["steering"]["angle_deg"])
    flight = aj.fly(design, vehicle, aj.Scenario(gamma0_deg=result["gamma0_deg"],
                                                 steering=steering), rtol=1e-12, atol=1e-12)
    assert float(flight.orbit.rp_km) == pytest.approx(result["rp_km"], abs=1e-6)
    assert float(flight.orbit.ra_km) == pytest.approx(result["ra_km"], abs=1e-6)
    assert aj.reached_target(flight) == result["reached"]
    # The heading it reports is the flight's: a flight-path angle past 90 deg is flagged.
    again = aj.fly(design, vehicle, aj.Scenario(gamma0_deg=result["gamma0_deg"],
                                                steering=steering), rtol=1e-12, atol=1e-12,
                   n_save=121)
    gamma = np.rad2deg(np.asarray(again.trajectory.state.gamma_rad))
    assert result["max_gamma_deg"] == pytest.approx(float(np.max(gamma)), abs=1e-6)
    assert result["flies_backwards"] == bool(np.max(gamma) > 90.0)
    assert result["downrange_km"] == pytest.approx(float(again.final.x_km), abs=1e-6)
    assert result["steering"]["bounds_deg"][1] + result["gamma0_deg"] <= 90.0
