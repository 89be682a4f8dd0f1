"""experiments/design_grains.py as a user runs it: bad flags are one line with exit status 2,
and a run's files give its answer: each stage's .ric simulates to the burn the result
reports, under the limits, and the vehicle flown again from those files and the result's
coasts and launch angle reaches the orbit the result states."""

import json
import os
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
