"""The `python -m ascent_jax fly` command as a user runs it."""

import json
import subprocess
import sys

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
    rc = cli_main(["fly", *args, "--no-cache"])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_fly_flags_a_suborbital_result(capsys):
    # The SPEC default flight ends on an ellipse whose periapsis (878 km) is inside the Earth.
    rc, out, err = fly_cli(capsys, "--motors", "1D", "2B", "3C")
    assert rc == 0 and err == ""
    lines = out.splitlines()
    assert lines[1].startswith("site latitude 0°, longitude 0°, azimuth 90°, non-rotating")
    assert lines[2].startswith("status      ok")  # the simulator's status is kept
    assert ("suborbital: periapsis 878.0 km is below the Earth's surface (R_E 6378.14 km)"
            in lines)
    assert "target orbit rp 6478.14 km, ra 6578.14 km: not reached" in lines
    assert not [ln for ln in lines if ln.startswith("warning")]
    rc, out, _ = fly_cli(capsys, "--motors", "1D", "2B", "3C", "--json")
    record = json.loads(out)
    assert rc == 0 and record["status"] == "ok"
    assert record["suborbital"] is True and record["reached_target"] is False
    assert record["warnings"] == []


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
