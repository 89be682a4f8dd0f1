"""The experiments' own logic that needs no solve: what their reports quote, and from where."""

import importlib.util
import json
import os
from pathlib import Path

import numpy as np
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
                                  "max_payload", "reference_trajectory", "design_grains",
                                  "guided_insertion"])
def test_experiments_import(name, monkeypatch):
    """Each experiment's imports resolve against the package's layers (calibrate_study once
    imported fitted_flights from the design layer, where it does not live)."""
    assert callable(_experiment(name, monkeypatch).main)


# --------------------------------------------------------------------------------------------
# max_payload.py: each study written as it completes, a rerun resumes


class _Killed(Exception):
    """Stands for the run being stopped inside a study."""


def _fake_payload_solves(calls, fail=()):
    """maximize_payload's stand-in: records each call and returns a PayloadResult at a design
    moved from its start (so that a study started from a restored optimum shows whether it
    got that optimum bit for bit); raises _Killed for a solve named in `fail`."""
    import ascent_jax as aj

    def solve(start, *, vehicle=None, scenario=None, desc=None, **kw):
        calls.append(dict(desc=desc, start=start, vehicle=vehicle, scenario=scenario))
        if desc in fail:
            raise _Killed(desc)
        vehicle = aj.Vehicle.from_shares(warn=False) if vehicle is None else vehicle
        scenario = aj.Scenario() if scenario is None else scenario
        design = aj.Design(np.asarray(start.isp_s) + 1.0 / 3.0, start.mdot_kgs, start.coast_s)
        return aj.PayloadResult(
            payload_kg=100.0 + len(calls) / 7.0, design=design, vehicle=vehicle,
            scenario=scenario, flight=None, reached=True, residual_km=np.zeros(2),
            multiplier_kg_per_km=np.array([-0.026, 0.0125 + len(calls)]), stationarity=0.0,
            iterations=1, outer=1, wall_s=0.0, stop="converged", history=[],
            space=aj.payload_space(), u=None)

    return solve


def _max_payload(monkeypatch, calls, fail=()):
    exp = _experiment("max_payload", monkeypatch)
    monkeypatch.setattr(exp, "maximize_payload", _fake_payload_solves(calls, fail))
    # The figures re-fly every optimum with `fly`; here only the study files are the subject.
    monkeypatch.setattr(exp, "_figures", lambda out, solved, records, cfg: None)
    return exp


def _leaves(tree):
    import jax

    return [(type(x).__name__, np.asarray(x).tolist()) for x in jax.tree_util.tree_leaves(tree)]


def test_max_payload_writes_each_study_and_a_rerun_resumes(tmp_path, monkeypatch, capsys):
    """A run stopped inside P2 leaves P1's study file and a folder that is not complete; the
    same command again reuses P1 (not solved again: its solve would raise) and starts P2 from
    P1's optimum exactly as P1 had it."""
    from ascent_jax.io import load_config, run_complete

    out, argv = tmp_path / "mp", ["--studies", "P2", "--no-progress", "--no-cache"]
    argv += ["--out", str(tmp_path / "mp")]
    first = []
    with pytest.raises(_Killed):
        _max_payload(monkeypatch, first, fail=("P2",)).main(argv)
    assert [c["desc"] for c in first] == ["P1", "P2"]
    assert (out / "study_P1.json").is_file()
    assert not (out / "study_P2.json").exists() and not (out / "result.json").exists()
    assert not run_complete(out)
    err = capsys.readouterr().err
    assert "note: P1 comes too: P2 starts from it" in err
    assert "P1 (1 of 2):" in err and "P1 done in" in err and "P2 (2 of 2):" in err
    stored_p1 = (out / "study_P1.json").read_text()

    again = []
    exp = _max_payload(monkeypatch, again, fail=("P1",))
    assert exp.main(argv) == 0
    assert [c["desc"] for c in again] == ["P2"]
    assert run_complete(out)
    p1 = json.loads(stored_p1)
    start = exp._restore(p1, load_config(None))
    # P2 started from P1's optimum as P1's solve returned it (the fake moved the design).
    assert _leaves(again[0]["start"]) == _leaves(start.design)
    assert np.asarray(start.design.isp_s).tolist() == (np.asarray(exp.STUDY_B.isp_s)
                                                       + 1.0 / 3.0).tolist()
    assert _leaves(again[0]["vehicle"]) == _leaves(start.vehicle)
    assert _leaves(again[0]["scenario"]) == _leaves(start.scenario)
    result = json.loads((out / "result.json").read_text())
    assert result["reused"] == ["P1"] and result["computed"] == ["P2"]
    assert result["P1"] == p1["record"]
    assert result["P2"] == json.loads((out / "study_P2.json").read_text())["record"]
    assert (out / "study_P1.json").read_text() == stored_p1
    assert "P1 (1 of 2): reusing study_P1.json" in capsys.readouterr().err


def test_max_payload_recomputes_a_study_whose_inputs_changed(tmp_path, monkeypatch, capsys):
    """The same command again reuses both studies; another configuration makes P1's file
    stale, and with it P2's (which starts from P1); --fresh recomputes both whatever the files
    say."""
    out = tmp_path / "mp"
    argv = ["--studies", "P1,P2", "--no-progress", "--no-cache", "--out", str(out)]
    calls = []
    assert _max_payload(monkeypatch, calls).main(argv) == 0
    calls.clear()
    assert _max_payload(monkeypatch, calls).main(argv) == 0
    assert calls == [] and json.loads((out / "result.json").read_text())["reused"] == ["P1", "P2"]
    config = tmp_path / "site.toml"
    config.write_text("[scenario]\ngamma0_deg = 72.5\n")
    calls.clear()
    assert _max_payload(monkeypatch, calls).main(argv + ["--config", str(config)]) == 0
    assert [c["desc"] for c in calls] == ["P1", "P2"]
    err = capsys.readouterr().err
    assert "P1: not reusing study_P1.json: its inputs differ (config)" in err
    assert "P2: not reusing study_P2.json: its inputs differ (config, starts_from)" in err
    # An edited package file (or another library version) makes every study stale.
    calls.clear()
    exp = _max_payload(monkeypatch, calls)
    monkeypatch.setattr(exp, "environment_digest", lambda: "another tree")
    assert exp.main(argv + ["--config", str(config)]) == 0
    assert [c["desc"] for c in calls] == ["P1", "P2"]
    assert "P1: not reusing study_P1.json: its inputs differ (code)" in capsys.readouterr().err
    calls.clear()
    assert _max_payload(monkeypatch, calls).main(argv + ["--config", str(config),
                                                         "--fresh"]) == 0
    assert [c["desc"] for c in calls] == ["P1", "P2"]
    assert json.loads((out / "result.json").read_text())["reused"] == []


def test_max_payload_refuses_an_unknown_study(tmp_path, monkeypatch, capsys):
    exp = _experiment("max_payload", monkeypatch)
    with pytest.raises(SystemExit) as exc:
        exp.main(["--studies", "P1,P5", "--out", str(tmp_path / "mp")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: ")
    assert "'P5'" in err and "P1, P2, trade, P4_gravity_turn, P4, axial_trade, P3" in err
    assert not (tmp_path / "mp").exists()


@pytest.mark.slow
def test_max_payload_p1_alone_writes_its_study_and_the_result(tmp_path, monkeypatch, capsys):
    """--studies P1, solved for real: its study file, the figures of P1 and result.json (the
    run complete); run again, P1 is reused from its file, which restores to the same optimum
    and stays byte for byte."""
    from ascent_jax.io import read_manifest, run_complete

    out = tmp_path / "mp"
    argv = ["--studies", "P1", "--no-progress", "--out", str(out)]
    exp = _experiment("max_payload", monkeypatch)
    assert exp.main(argv) == 0
    assert run_complete(out)
    stored = json.loads((out / "study_P1.json").read_text())
    result = json.loads((out / "result.json").read_text())
    assert result["P1"] == stored["record"] and stored["record"]["reached"] is True
    assert result["computed"] == ["P1"] and "P2" not in result and "trade" not in result
    assert {"study_P1.json", "trajectories.png", "thrust.png", "result.json"} \
        <= set(read_manifest(out)["files"])
    assert not (out / "loads.png").exists()
    text = (out / "study_P1.json").read_text()
    capsys.readouterr()
    assert exp.main(argv) == 0
    assert "P1 (1 of 1): reusing study_P1.json" in capsys.readouterr().err
    assert (out / "study_P1.json").read_text() == text
    assert json.loads((out / "result.json").read_text())["reused"] == ["P1"]


@pytest.mark.slow
def test_guided_insertion_writes_both_runs(tmp_path, monkeypatch, capsys):
    """A small guided_insertion run, solved and flown for real: both runs on the same samples,
    the guided one far more often in orbit, and its files."""
    import csv

    out = tmp_path / "gi"
    exp = _experiment("guided_insertion", monkeypatch)
    assert exp.main(["--n", "64", "--seed", "2", "--out", str(out)]) == 0
    capsys.readouterr()
    result = json.loads((out / "result.json").read_text())
    for name in ("guided", "unguided"):
        run = result[name]
        assert run["n"] == 64 and set(run) >= {"probability", "interval", "wall_s", "rp_km_p01",
                                               "rp_km_p99", "ra_km_p01", "ra_km_p99"}
    assert result["guided"]["probability"] > result["unguided"]["probability"] + 0.5
    assert result["design"]["payload_kg"] == pytest.approx(result["p1_payload_kg"] - 15.0)
    assert result["guidance"]["steer"] == [2, 3]
    samples = list(csv.DictReader(open(out / "samples.csv")))
    assert len(samples) == 64 and {"ignition2_s", "ignition3_s"} <= set(samples[0])
    controls = list(csv.DictReader(open(out / "controls.csv")))
    assert {r["sample"] for r in controls} == {str(i) for i in range(64)}
    assert (out / "apsides.png").stat().st_size > 10_000
