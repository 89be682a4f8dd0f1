"""Latency as a user sees it: each command's wall time in a fresh process, cold (an empty
compilation cache) and warm (a second run with the same cache folder). Compilation, tracing and
imports all count."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

COMMANDS = {
    "main_job": [str(ROOT / "experiments" / "optimize_coast.py"), "--no-progress", "--out",
                 "{out}"],
    "fly": ["-m", "ascent_jax", "fly", "--motors", "1D", "2B", "3C"],
    "sweep": ["-m", "ascent_jax", "sweep", "--quiet", "--out", "{out}"],
    "reference_gamma0": ["-m", "ascent_jax", "reference", "--gamma0", "70.1"],
}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


@pytest.mark.parametrize("state", ["cold", "warm"])
@pytest.mark.parametrize("command", list(COMMANDS))
def test_command_latency(benchmark, command, state, cache, tmp_path):
    if benchmark.disabled:
        pytest.skip("each command runs in a fresh process for seconds; run without "
                    "--benchmark-disable")
    folder = cache / f"{command}-{state}"
    env = dict(os.environ, ASCENT_JAX_CACHE_DIR=str(folder))
    runs = iter(range(10))

    def run():
        out = tmp_path / f"out{next(runs)}"
        args = [a.replace("{out}", str(out)) for a in COMMANDS[command]]
        subprocess.run([sys.executable, *args], check=True, cwd=ROOT, env=env,
                       stdout=subprocess.DEVNULL)

    if state == "warm":
        run()  # the first run fills the cache folder; the measured one is the second
    benchmark.group = f"latency {command}"
    benchmark.pedantic(run, rounds=1, iterations=1)
