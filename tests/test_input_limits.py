"""Inputs at and past their limits (issue 21): huge integers, unbounded sizes, non-finite and
unsorted values, deep nesting, letter case, nonsense tolerances, an interrupt. Each is one
clear line (exit status 2 on a command line, ValueError in the library) naming the field, the
value and the valid range, before any work."""

import json
import os
import signal
import subprocess
import sys
import time
import types

import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.cli import main as cli_main

HUGE = "1" + "0" * 400
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(aj.__file__)))


def one_line(capsys, argv, *needles):
    """Run the command line in-process: exit status 2, one line of stderr naming `needles`."""
    t0 = time.perf_counter()
    rc = cli_main([*argv, "--no-cache"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2, err
    assert len(err) == 1, err
    for needle in needles:
        assert needle in err[0], err[0]
    assert len(err[0]) < 400 and time.perf_counter() - t0 < 10.0  # no compilation
    return err[0]


def dispersion(tmp_path, *extra):
    return ["dispersion", "--out", str(tmp_path / "out"), "--motors", "1D", "2B", "3C",
            "--quiet", *extra]


# ---- item 7: huge integers ------------------------------------------------------------------


def test_a_seed_past_64_bits_is_one_line(tmp_path, capsys):
    # Guards issue 21 item 7: --seed 9223372036854775808 raised an OverflowError traceback.
    one_line(capsys, dispersion(tmp_path, "--seed", "9223372036854775808"), "--seed",
             "9,223,372,036,854,775,807")
    assert not (tmp_path / "out").exists()
    with pytest.raises(ValueError, match=r"^seed = 9223372036854775808 is outside the valid"):
        aj.monte_carlo(aj.Design.from_catalogue(["1D", "2B", "3C"]), seed=2**63)


def test_a_400_digit_integer_in_a_config_is_one_short_line(tmp_path):
    # Guards issue 21 item 7: a 400-digit integer in a TOML file raised OverflowError.
    path = tmp_path / "c.toml"
    path.write_text(f"[vehicle]\ntotal_mass_kg = {HUGE}\n")
    with pytest.raises(ValueError) as err:
        aj.load_config(path)
    text = str(err.value)
    assert "[vehicle] total_mass_kg" in text and "too large" in text and len(text) < 300
    path.write_text(f"[vehicle]\nstage_shares = [0.5, 0.3, {HUGE}]\n")
    with pytest.raises(ValueError, match="stage_shares"):
        aj.load_config(path)


def test_a_400_digit_integer_in_a_dispersion_file_is_one_short_line(tmp_path):
    # Guards issue 21 item 7.
    path = tmp_path / "d.toml"
    path.write_text(f'[isp1_s]\ndistribution = "normal"\nsigma = {HUGE}\n')
    with pytest.raises(ValueError) as err:
        aj.load_dispersions(path)
    assert "isp1_s.sigma" in str(err.value) and len(str(err.value)) < 300


def test_a_400_digit_integer_in_a_design_file_is_one_line(tmp_path, capsys):
    # Guards issue 21 item 7.
    path = tmp_path / "result.json"
    path.write_text('{"studies": {"b": {"isp_s": [' + HUGE + ', 250, 250], "mdot_kgs": '
                    '[200, 600, 100], "coast1_s": 100, "coast2_s": 100}}}')
    one_line(capsys, ["dispersion", "--out", str(tmp_path / "out"), "--design", str(path),
                      "--study", "b"], "--design", "too large")


# ---- item 8: sizes --------------------------------------------------------------------------


def test_a_sample_count_past_the_maximum_is_one_line(tmp_path, capsys):
    # Guards issue 21 item 8: --n 99999999999999999999 raised a memory-error traceback.
    one_line(capsys, dispersion(tmp_path, "--n", "99999999999999999999"), "--n",
             "10,000,000")
    with pytest.raises(ValueError, match=r"^n = .* an integer in \[1, 10,000,000\]$"):
        aj.monte_carlo(aj.Design.from_catalogue(["1D", "2B", "3C"]), n=2**70)


@pytest.mark.parametrize("grid", ["0:1e12:1", "0:1e300:1", "0:1e300:1e-300"])
def test_a_coast_grid_past_the_maximum_is_one_line(tmp_path, capsys, grid):
    # Guards issue 21 item 8: 0:1e12:1 raised MemoryError; 0:1e300:1 did not name the field.
    one_line(capsys, ["sweep", "--coast1", grid, "--out", str(tmp_path / "o"), "--quiet"],
             "--coast1", "1,000,000")
    with pytest.raises(ValueError, match="at most 1,000,000"):
        aj.coast_grid(0.0, 1e12, 1.0)


def test_a_sweep_past_the_flight_maximum_is_refused_before_any_work():
    # Guards issue 21 item 8: the grid of every motor combination has a stated maximum.
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"320 motors|5 x 8 x 8 motors"):
        aj.sweep(coast1_s=np.arange(1000.0), coast2_s=np.arange(100.0))
    assert time.perf_counter() - t0 < 5.0


# ---- item 9: non-finite observations ----------------------------------------------------------


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_a_non_finite_observation_is_one_line(tmp_path, capsys, value):
    # Guards issue 21 item 9: NaN or inf in a measurement column raised a TypeError.
    path = tmp_path / "obs.csv"
    path.write_text("stage1,stage2,stage3,coast1_s,coast2_s,t_s,r_km\n"
                    f"1D,2B,3C,0,0,10,{value}\n")
    with pytest.raises(ValueError, match=r"row 2: field 'r_km' = .* is not finite"):
        aj.load_observations(path)
    one_line(capsys, ["calibrate", "--observations", str(path), "--free", "drag_coefficient",
                      "--out", str(tmp_path / "o")], "r_km", value)


# ---- item 14: sample times ------------------------------------------------------------------


@pytest.mark.parametrize("times, needle", [
    ([10.0, float("nan")], r"t_samples_s\[1\] = nan is not finite"),
    ([10.0, float("inf")], r"t_samples_s\[1\] = inf is not finite"),
    ([30.0, 10.0], r"t_samples_s\[1\] = 10.0 is before t_samples_s\[0\] = 30.0"),
    ([[1.0, 2.0]], r"shape \(1, 2\)"),
])
def test_bad_sample_times_are_one_line(times, needle):
    # Guards issue 21 item 14: NaN was accepted silently, unsorted times dumped an equinox
    # callback.
    with pytest.raises(ValueError, match=needle):
        aj.fly(aj.Design.from_catalogue(["1D", "2B", "3C"]), t_samples_s=times)


# ---- item 16: deep nesting ------------------------------------------------------------------


def test_a_deeply_nested_design_file_is_one_line(tmp_path, capsys):
    # Guards issue 21 item 16: a deeply nested --design JSON raised a RecursionError traceback.
    path = tmp_path / "deep.json"
    path.write_text("[" * 100_000 + "]" * 100_000)
    one_line(capsys, ["dispersion", "--out", str(tmp_path / "o"), "--design", str(path),
                      "--study", "b"], "--design", "nested")
    toml = tmp_path / "deep.toml"
    toml.write_text("a = " + "[" * 100_000 + "]" * 100_000)
    with pytest.raises(ValueError, match="nested too deeply"):
        aj.load_config(toml)
    with pytest.raises(ValueError, match="nested too deeply"):
        aj.load_dispersions(toml)


# ---- item 17: the experiments check before they solve ----------------------------------------


@pytest.mark.parametrize("grid", ["abc", "300:800", "0:800:25", "300:800:0", "300:1e12:1"])
def test_reference_trajectory_checks_its_grid_before_solving(tmp_path, grid):
    # Guards issue 21 item 17: --tf-grid abc solved first, then failed without naming the
    # field, and left a half-written folder.
    out = tmp_path / "ref"
    # A script's own folder comes first on sys.path: this checkout's package must come next.
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([ROOT, os.environ.get("PYTHONPATH", "")]))
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, os.path.join(ROOT, "experiments",
                                                     "reference_trajectory.py"),
                        "--out", str(out), "--tf-grid", grid, "--no-cache"],
                       capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and "--tf-grid" in lines[0], p.stderr
    assert not out.exists()
    assert time.perf_counter() - t0 < 60.0  # importing only; a solve takes minutes here


# ---- item 18: letter case of motor codes ----------------------------------------------------


@pytest.fixture
def lowercase_catalogue(tmp_path):
    import csv
    import importlib.resources

    text = (importlib.resources.files("ascent_jax") / "data" / "motors.csv").read_text()
    rows = list(csv.DictReader(text.splitlines()))
    for row in rows:
        row["code"] = row["code"].lower()
    path = tmp_path / "lower.csv"
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def test_a_catalogue_with_lowercase_codes_can_be_selected(lowercase_catalogue, tmp_path):
    # Guards issue 21 item 18: the command line upper-cased the input, so lowercase codes of
    # a user's catalogue could never be selected.
    from ascent_jax.batch._sweep import _motors
    from ascent_jax.cli._common import motor_codes

    cat = aj.load_catalogue(lowercase_catalogue)
    assert "1d" in cat.codes and cat["1D"] is cat["1d"]
    assert motor_codes("--motors", ["1D", "2b", "3C"], cat) == ["1d", "2b", "3c"]
    want = aj.Design.from_catalogue(["1D", "2B", "3C"], 214.0)
    got = aj.Design.from_catalogue(["1D", "2b", "3c"], 214.0, catalogue=cat)
    np.testing.assert_array_equal(np.asarray(got.isp_s), np.asarray(want.isp_s))
    assert [m.code for m in _motors(cat, 2, ["2B", "2c"])] == ["2b", "2c"]
    assert cat.with_alternative("1D") is cat
    obs = tmp_path / "obs.csv"
    obs.write_text("stage1,stage2,stage3,coast1_s,coast2_s,t_s,r_km\n1D,2B,3c,0,0,10,6380\n")
    assert aj.load_observations(obs, cat).labels[0].startswith("1d+2b+3c")
    config = tmp_path / "c.toml"
    config.write_text(f'[catalogue]\npath = "{lowercase_catalogue}"\n')
    assert set(aj.load_config(config).catalogue.codes) == set(cat.codes)


def test_codes_that_differ_only_in_case_are_refused(tmp_path):
    # Guards issue 21 item 18: "1d" and "1D" would name the same motor.
    m = aj.load_catalogue()["1D"]
    import dataclasses

    with pytest.raises(ValueError, match="duplicate motor code '1d'"):
        aj.Catalogue([m, dataclasses.replace(m, code="1d")])


# ---- soft findings --------------------------------------------------------------------------


@pytest.mark.parametrize("rtol", [1e-300, 1e-15, 1e300, 0.5])
def test_a_nonsense_tolerance_is_refused(tmp_path, capsys, rtol):
    # Guards issue 21 (soft): --rtol 1e300 was accepted, with r off by 2.6 km.
    design = aj.Design.from_catalogue(["1D", "2B", "3C"])
    with pytest.raises(ValueError, match=r"rtol = .* outside the valid range \(1e-14, 0.01\]"):
        aj.fly(design, rtol=rtol)
    with pytest.raises(ValueError, match="rtol"):
        aj.fly_batch(design, rtol=rtol)
    one_line(capsys, ["sweep", "--rtol", str(rtol), "--out", str(tmp_path / "o"), "--quiet"],
             "--rtol", "(1e-14, 0.01]")
    one_line(capsys, dispersion(tmp_path, "--rtol", str(rtol)), "--rtol")


@pytest.mark.parametrize("multiplier", [(float("nan"), 0.0), (0.0, float("inf")), (1.0,)])
def test_a_non_finite_multiplier_is_refused(multiplier):
    # Guards issue 21 (soft): maximize_payload(multiplier=(nan, 0)) was accepted.
    with pytest.raises(ValueError, match="multiplier"):
        aj.maximize_payload(aj.Design.from_catalogue(["1D", "2B", "3C"]), multiplier=multiplier)


def test_a_nan_state_has_a_nan_eccentricity():
    # Guards issue 21 (soft): orbital_elements(r_km=nan) returned e = 0, a circular orbit.
    o = aj.orbital_elements(float("nan"), 7.5, 0.0)
    assert np.isnan(float(o.e))
    assert float(aj.orbital_elements(7000.0, np.sqrt(aj.MU_KM3_S2 / 7000.0), 0.0).e) < 1e-12


def test_a_warning_never_prints_a_300_digit_time():
    # Guards issue 21 (soft): a warning printed f"{1e300:.1f}", 300 digits.
    design = aj.Design.from_catalogue(["1D", "2B", "3C"], 1e300, 0.0)
    flight = types.SimpleNamespace(phase_end_t_s=np.array([24.5, 555.0, 555.0, 555.0, 555.0,
                                                           555.0]),
                                   t_s=555.0, status=int(aj.Status.OK))
    vehicle, scenario = aj.Vehicle.from_shares(warn=False), aj.Scenario()
    warnings = aj.phase_warnings(flight, design, vehicle, scenario)
    assert warnings and all(len(w) < 400 for w in warnings), warnings
    assert "1e+300" in warnings[0]


def test_sigint_is_one_line_and_exit_130(tmp_path):
    # Guards issue 21 (soft): SIGINT printed a full traceback; and a run that made its folder
    # and wrote nothing leaves no empty folder.
    out = tmp_path / "o"
    env = dict(os.environ, ASCENT_JAX_CACHE_DIR=str(tmp_path / "cache"), JAX_PLATFORMS="cpu")
    # `python -m ascent_jax`, with SIGINT handled as Python does by default (a child of a
    # background job starts with it ignored, and Python then keeps it so).
    main = ("import runpy, signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
            "runpy.run_module('ascent_jax', run_name='__main__', alter_sys=True)")
    p = subprocess.Popen([sys.executable, "-c", main, "sweep", "--stage1", "1D",
                          "--stage2", "2B", "--stage3", "3C", "--out", str(out), "--quiet",
                          "--no-cache"], env=env, cwd=ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while not (out / ".ascent_jax.lock").exists() and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130
    assert err.strip().splitlines() == ["error: interrupted (SIGINT)"]
    assert not out.exists()
    assert json.dumps(err)  # plain text


def test_an_interrupt_dropped_in_a_gc_callback_is_raised_again():
    """Python drops an exception raised in a garbage-collector callback (as JAX's is): a
    SIGINT that lands there must still stop the command (it ended with status 0 and its
    results written, one run in three on a loaded machine)."""
    import gc

    from ascent_jax.cli._script import sticky_interrupt

    fired = []

    def callback(phase, info):
        if phase == "start" and not fired:
            fired.append(True)
            os.kill(os.getpid(), signal.SIGINT)  # its KeyboardInterrupt is raised in here

    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    gc.callbacks.append(callback)
    caught, unraisable = False, []
    hook, sys.unraisablehook = sys.unraisablehook, unraisable.append
    try:
        with sticky_interrupt():
            gc.collect()
            t0 = time.time()
            while time.time() - t0 < 5.0:
                sum(range(1000))
    except KeyboardInterrupt:
        caught = True
    finally:
        gc.callbacks.remove(callback)
        signal.signal(signal.SIGINT, old)
        sys.unraisablehook = hook
    # Raised again within 50 ms; 4 s leaves room for a loaded machine.
    assert fired and caught and time.time() - t0 < 4.0
    assert not unraisable  # and no "Exception ignored" report on stderr


@pytest.mark.parametrize("options, field", [(dict(finish="newton"), "finish"),
                                            (dict(max_finish=0), "max_finish")])
def test_a_bad_finish_of_a_payload_solve_is_refused(options, field):
    with pytest.raises(ValueError, match=field):
        aj.maximize_payload(aj.Design.from_catalogue(["1D", "2B", "3C"]), **options)
