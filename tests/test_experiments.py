"""The experiments' own logic that needs no solve: what their reports quote, and from where."""

import importlib.util
import json
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _experiment(name, monkeypatch):
    # An experiment asks for one host device per core at import, unless XLA_FLAGS is set: keep
    # this process's devices as they are.
    monkeypatch.setenv("XLA_FLAGS", os.environ.get("XLA_FLAGS", ""))
    spec = importlib.util.spec_from_file_location(f"_exp_{name}", ROOT / "experiments"
                                                  / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _reference_folder(tmp_path, burnouts):
    """A reference_trajectory.py folder: its CSV, sampled every 2.5 s, and reference.json."""
    rows = ["t_s,downrange_km,altitude_km,thrust_kN,stage"]
    for k in range(201):
        t = 2.5 * k
        stage = 1 + sum(t > b for b in burnouts)
        rows.append(f"{t:.6f},{2.0 * t:.6f},{0.4 * t:.6f},{10.0:.6f},{min(stage, 3)}")
    (tmp_path / "reference_trajectory.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / "reference.json").write_text(json.dumps(
        {"reference_flight": {"burnout_t_s": burnouts}}))
    return tmp_path / "reference_trajectory.csv"


def test_reproduction_quotes_the_reference_flights_own_burnouts(tmp_path, monkeypatch):
    """report.md quotes the burnouts of reference.json (and its figure 8), not an estimate
    from the CSV's samples, which gave 135.7 / 256.1 / 400.4 s beside 135.66 / 256.35 /
    400.31 s."""
    exp = _experiment("reproduce_study", monkeypatch)
    burnouts = [135.66, 256.35, 400.31]
    ref = exp._read_reference(str(_reference_folder(tmp_path, burnouts)))
    assert ref["burnouts"] == burnouts
    assert ref["x"].size == 201


def test_reproduction_without_reference_json_quotes_no_burnouts(tmp_path, monkeypatch):
    exp = _experiment("reproduce_study", monkeypatch)
    path = _reference_folder(tmp_path, [135.66, 256.35, 400.31])
    (tmp_path / "reference.json").unlink()
    assert "burnouts" not in exp._read_reference(str(path))


@pytest.mark.parametrize("name", ["calibrate_study", "reproduce_study", "optimize_coast",
                                  "max_payload", "reference_trajectory", "design_grains"])
def test_experiments_import(name, monkeypatch):
    """Each experiment's imports resolve against the package's layers (calibrate_study once
    imported fitted_flights from the design layer, where it does not live)."""
    assert callable(_experiment(name, monkeypatch).main)
