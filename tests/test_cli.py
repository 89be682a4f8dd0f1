"""The `python -m ascent_jax fly` command as a user runs it."""

import json
import subprocess
import sys

import pytest

from ascent_jax._records import FLY_KEYS


def run(*args):
    return subprocess.run([sys.executable, "-m", "ascent_jax", *args],
                          capture_output=True, text=True, timeout=300)


def test_fly_json_prints_the_spec_default_flight():
    out = run("fly", "--motors", "1D", "2B", "3C", "--json")
    assert out.returncode == 0, out.stderr
    record = json.loads(out.stdout)
    assert tuple(record) == FLY_KEYS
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
def test_fly_bad_input_is_one_clear_line(args, needle):
    out = run("fly", *args)
    assert out.returncode != 0
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], out.stderr
