"""The `python -m ascent_jax fly` command as a user runs it."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ascent_jax.cli import main as cli_main
from ascent_jax.cli._fly import JSON_KEYS
from ascent_jax.flight import FLY_KEYS

from .helpers import run_cli


def run(*args):
    return subprocess.run([sys.executable, "-m", "ascent_jax", *args],
                          capture_output=True, text=True, timeout=300)


def test_fly_json_prints_the_spec_default_flight():
    out = run("fly", "--motors", "1D", "2B", "3C", "--json")
    assert out.returncode == 0, out.stderr
    record = json.loads(out.stdout)
    assert tuple(record) == JSON_KEYS and JSON_KEYS[:len(FLY_KEYS)] == FLY_KEYS
    assert record["status"] == "ok"
    assert record["t_s"] == 555.0
    # An independent scipy flight with the SPEC defaults (SPEC §8a): ra ≈ 8579 km, rp ≈ 878 km.
    assert abs(record["ra_km"] - 8579) < 1.0
    assert abs(record["rp_km"] - 878) < 1.0
    assert abs(record["m_kg"] - 50.0) < 1e-9


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--motors", "1D", "2B", "3X"], "3X"),
        (["--motors", "1D", "2B"], "--motors"),
        (["--motors", "2B", "1D", "3C"], "--motors[1]"),
        (["--motors", "1D", "2B", "3C", "--coast1", "-4"], "--coast1 = -4"),
        (["--motors", "1D", "2B", "3C", "--coast2", "nan"], "--coast2"),
        (["--motors", "1D", "2B", "3C", "--t-final", "-1"], "--t-final"),
    ],
)
def test_fly_bad_input_is_one_clear_line(capsys, args, needle):
    rc, _, err = run_cli(capsys, "fly", *args)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], err


def fly_cli(capsys, *args):
    # --quiet: the first flight of the process compiles, and says so on stderr.
    rc = cli_main(["fly", *args, "--no-cache", "--quiet"])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_fly_flags_a_suborbital_result(capsys):
    # The SPEC default flight ends on an ellipse whose periapsis (878 km) is inside the Earth.
    rc, out, err = fly_cli(capsys, "--motors", "1D", "2B", "3C")
    assert rc == 0 and err == ""
    lines = out.splitlines()
    assert lines[1].startswith("site latitude 0°, longitude 0°, azimuth 90°, non-rotating")
    assert lines[2].startswith("steering    gravity turn")
    assert lines[3].startswith("status      ok")  # the simulator's status is kept
    assert ("suborbital: periapsis 878.0 km is below the Earth's surface (R_E 6378.14 km)"
            in lines)
    assert "target orbit rp 6478.14 km, ra 6578.14 km: not reached" in lines
    assert not [ln for ln in lines if ln.startswith("warning")]
    rc, out, _ = fly_cli(capsys, "--motors", "1D", "2B", "3C", "--json")
    record = json.loads(out)
    assert rc == 0 and record["status"] == "ok"
    assert record["suborbital"] is True and record["reached_target"] is False
    assert record["warnings"] == []
    # The text has the peak loads and when they come, as the JSON record has them.
    assert (f"peak dyn. pressure  {record['max_q_kPa']:.6g} kPa at t = "
            f"{record['max_q_t_s']:.3f} s") in lines
    assert (f"peak axial load     {record['max_axial_g']:.6g} g0 at t = "
            f"{record['max_axial_t_s']:.3f} s") in lines
    # A planar flight due east from the equator stays on it: its latitude is the site's, 0,
    # not the 1e-15 deg that the spherical trigonometry's round-off leaves.
    assert abs(record["latitude_deg"]) < 1e-12
    assert "latitude            0 deg" in lines


def test_fly_names_the_steering_program_it_flies():
    from ascent_jax.cli._fly import steering_text
    from ascent_jax.model import Scenario, Steering

    assert steering_text(Scenario()).startswith("gravity turn")
    text = steering_text(Scenario(steering=Steering([0.0, 30.0, 60.0], [10.0, 5.5, 0.0])))
    assert text.startswith("program of 3 knots: t = 0, 30, 60 s, angle 10, 5.5, 0 deg")


def test_the_readme_lists_the_keys_of_fly_json():
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    listed = readme.split("prints one JSON object with the keys `", 1)[1].split("`", 1)[0]
    assert tuple(k.strip() for k in listed.split(",")) == JSON_KEYS


def _closed_pipe(args, env=None):
    """`python -m ascent_jax ARGS | head -0`: the reader is gone before the first line."""
    proc = subprocess.Popen([sys.executable, "-m", "ascent_jax", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    return proc.wait(timeout=300), err


@pytest.mark.parametrize("args", [["--help"], ["fly", "--help"], ["config", "--print"],
                                  ["fly", "--motors", "1D", "2B", "3C"]])
def test_a_reader_gone_away_ends_the_command_quietly(args):
    rc, err = _closed_pipe(args)
    assert rc in (0, 141), err
    assert "Traceback" not in err and "BrokenPipe" not in err and "Exception" not in err, err


def test_a_cold_fly_says_on_stderr_that_it_compiles(tmp_path):
    # A cache folder of its own: the first run compiles, the second is served by the cache.
    env = dict(os.environ, ASCENT_JAX_CACHE_DIR=str(tmp_path))
    args = [sys.executable, "-m", "ascent_jax", "fly", "--motors", "1D", "2B", "3C", "--json"]
    cold = subprocess.run(args, capture_output=True, text=True, timeout=300, env=env)
    assert cold.returncode == 0, cold.stderr
    assert json.loads(cold.stdout)["status"] == "ok"  # stdout is the JSON, and only it
    assert "compiling the flight (first run, cached after) ...\n" in cold.stderr
    warm = subprocess.run(args, capture_output=True, text=True, timeout=300, env=env)
    assert warm.returncode == 0 and warm.stdout == cold.stdout
    assert "compiling" not in warm.stderr, warm.stderr
    # The command line starts without JAX and turns float64 on before it: it flies what the
    # library flies.
    import ascent_jax as aj

    library = aj.fly(aj.Design.from_catalogue(["1D", "2B", "3C"]),
                     aj.Vehicle.from_shares(warn=False), aj.Scenario()).record()
    record = json.loads(cold.stdout)
    assert {k: record[k] == pytest.approx(v, rel=1e-12, abs=1e-12) for k, v in library.items()
            if isinstance(v, float)} == {k: True for k, v in library.items()
                                         if isinstance(v, float)}


def test_fly_warns_when_a_coast_runs_past_t_final(capsys):
    rc, out, _ = fly_cli(capsys, "--motors", "1D", "2B", "3C", "--coast1", "600", "--json")
    record = json.loads(out)
    assert rc == 0 and record["status"] == "impact" and record["suborbital"] is True
    [warning] = record["warnings"]
    assert warning.startswith("stages 2 and 3 never fired: the flight struck the ground at t = ")
    assert "during coast 1, before stage 2's ignition at t = 624.5 s" in warning
    assert "after t_final = 555 s (burn 1 24.51 s + coast 1 600 s)" in warning
    rc, out, _ = fly_cli(capsys, "--motors", "1D", "2B", "3C", "--coast1", "600")
    assert rc == 0 and f"warning: {warning}" in out.splitlines()


def test_fly_t_final_overrides_the_config_and_warns_of_late_ignitions(tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text("[scenario]\nt_final_s = 700.0\n", encoding="utf-8")
    rc, out, _ = fly_cli(capsys, "--motors", "1D", "2B", "3C", "--config", str(path),
                         "--t-final", "10", "--json")
    record = json.loads(out)
    assert rc == 0 and record["status"] == "ok"
    # The flight runs past t_final = 10 s to stage-3 burnout.
    assert 26.0 < record["t_s"] < 27.0
    [warning] = record["warnings"]
    assert warning.startswith("ignition of stage 2 at t = 24.5 s and stage 3 at t = ")
    assert "after t_final = 10 s" in warning and "stage-3 burnout" in warning
