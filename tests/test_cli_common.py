"""What every command of `python -m ascent_jax` shares: its options read as a user types them,
its help names what it reads, and it says so when it compiles."""

import subprocess
import sys

import jax
import jax.numpy as jnp
import pytest

from ascent_jax.cli import build_parser

from .helpers import run_cli

FLY = ["fly", "--motors", "1D", "2B", "3C"]


@pytest.mark.parametrize("given, field, value", [
    (["--latitude", "-1e-1"], "latitude", -0.1), (["--longitude", "-1E2"], "longitude", -100.0),
    (["--azimuth", "-.5"], "azimuth", -0.5), (["--latitude", "-9"], "latitude", -9.0),
    (["--lat", "-2e-1"], "latitude", -0.2), (["--latitude=-3e-1"], "latitude", -0.3),
    (["--coast1", "-1e2"], "coast1", -100.0),
])
def test_a_negative_number_is_the_value_of_a_flag(given, field, value):
    # argparse (Python 3.11) reads only -1 and -0.5 as negative numbers: -1e-1 looked like an
    # option, and the flag was refused as "expected one argument".
    assert getattr(build_parser().parse_args([*FLY, *given]), field) == value


@pytest.mark.parametrize("command", [FLY, ["sweep", "--stage1", "1D", "--out", "unused"]])
def test_a_negative_number_out_of_range_names_the_flag_and_the_range(capsys, command):
    rc, _, err = run_cli(capsys, *command, "--latitude", "-1e3", "--no-cache")
    lines = err.strip().splitlines()
    assert rc == 2 and lines == ["error: --latitude = -1000 is outside the valid range "
                                 "[-90, 90] deg"], err
    rc, _, err = run_cli(capsys, *command, "--azimuth", "-inf", "--no-cache")
    assert rc == 2 and "--azimuth = -inf is outside the valid range [-360, 360]" in err


def _help(capsys, *command) -> str:
    rc, out, _ = run_cli(capsys, *command, "--help")
    assert rc == 0
    return " ".join(out.split())


def test_help_names_the_sections_each_command_reads(capsys):
    from ascent_jax.io._config import _SCHEMA

    sections = [f"[{s}]" for s in _SCHEMA]
    assert {"[motors]", "[steering]"} <= set(sections)
    # fly reads every section; config describes them all, and names every command that takes
    # the file.
    fly, config = _help(capsys, "fly"), _help(capsys, "config")
    assert [s for s in sections if s not in fly] == []
    assert [s for s in sections if s not in config] == []
    for command in ("fly", "sweep", "dispersion", "calibrate", "reference"):
        assert command in config.split("take with")[0], command
    # The others say which sections do not apply to them, among them [motors].
    for command in ("sweep", "calibrate", "reference"):
        text = _help(capsys, command)
        assert "[steering]" in text and "[motors]" in text, command


def test_compile_notice_speaks_on_stderr_only_while_xla_compiles(capsys):
    from ascent_jax.cli._notice import compile_notice

    def program(x):  # this test's own program: nothing else compiles it
        for k in range(40):
            x = jnp.sin(x) * 1.000123 + k
        return x

    fresh = jax.jit(program)
    with compile_notice("a test program", after_s=0.0, cached=False):
        fresh(jnp.ones(3)).block_until_ready()
    out, err = capsys.readouterr()
    assert out == ""
    assert err == "compiling a test program (the cache is off: every run compiles) ...\n"
    # Compiled already: nothing to say. Quiet: nothing said.
    with compile_notice("a test program", after_s=0.0, cached=False):
        fresh(jnp.ones(3)).block_until_ready()
    with compile_notice("a test program", after_s=0.0, enabled=False):
        fresh(jnp.ones(4)).block_until_ready()
    assert capsys.readouterr() == ("", "")
    # A block that ends before `after_s` says nothing, even if it compiled.
    with compile_notice("a test program", after_s=60.0):
        fresh(jnp.ones(5)).block_until_ready()
    assert capsys.readouterr().err == ""


def test_quiet_is_an_option_of_every_command_that_compiles(capsys):
    for command in ("fly", "sweep", "dispersion", "calibrate", "reference", "motor"):
        assert "--quiet" in _help(capsys, command), command


def _imports_of(*args) -> tuple[int, set[str]]:
    """(exit status, the top-level modules imported) of `python -m ascent_jax ARGS`."""
    run = subprocess.run([sys.executable, "-X", "importtime", "-m", "ascent_jax", *args],
                         capture_output=True, text=True, timeout=300)
    names = {line.split("|")[-1].strip().split(".")[0] for line in run.stderr.splitlines()
             if line.startswith("import time:")}
    return run.returncode, names


@pytest.mark.parametrize("args, status", [(["--help"], 0), (["fyl"], 2),
                                          (["fly", "--motorz", "1D"], 2),
                                          (["config", "--help"], 0)])
def test_help_and_usage_errors_answer_without_importing_jax(args, status):
    # They took 4 to 8 s, importing JAX and the whole library; now a fraction of a second.
    rc, names = _imports_of(*args)
    assert rc == status and "ascent_jax" in names
    assert not names & {"jax", "numpy", "equinox", "diffrax"}, sorted(names)


def test_the_light_start_fills_the_namespace_on_first_use():
    # As `python -m ascent_jax` starts: "-m" in argv[0] while the package is imported.
    code = """if True:
        import sys
        sys.argv, sys.orig_argv = ["-m"], [sys.executable, "-m", "ascent_jax"]
        import ascent_jax as aj
        assert "jax" not in sys.modules
        sys.argv = ["ascent_jax/__main__.py"]
        from ascent_jax.model import Scenario  # a part first: JAX comes in with float64
        import jax
        assert jax.config.jax_enable_x64 and Scenario().r0_km == aj.R_EARTH_KM
        assert aj.fly is aj.flight.fly and aj.__version__ and "fly" in dir(aj)
        assert not hasattr(aj, "OutputFolder")
    """
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stderr
