"""Motor files (.eng, .csv, .ric, .toml) and the `motor` command.

Every bad file is one line `FILE:LINE: field = value problem`; the tests check the file, the
exact line and the field. The `.eng` round trip is exact to the printed digits (6 significant).
"""

import json
import subprocess
import sys
from pathlib import Path

import equinox as eqx
import numpy as np
import pytest

from ascent_jax.cli import main as cli_main
from ascent_jax.cli._motor import JSON_KEYS
from ascent_jax.model import motors as M

DATA = Path(__file__).parent / "data" / "motors"
SIMPLE_RIC = DATA / "openmotor" / "simple.ric"
POINTS = [(0.0, 0.0), (0.05, 4.5), (0.10, 12.0), (0.20, 10.0), (0.50, 9.2), (0.90, 8.8),
          (1.05, 0.0)]


def trapezoid(points):
    t, f = np.array(points).T
    return float(np.sum(0.5 * np.diff(t) * (f[1:] + f[:-1])))


@pytest.mark.parametrize("name", ["sample.eng", "sample.csv"])
def test_thrust_curve_files_read_as_written(name):
    curve = M.load_thrust_curve(DATA / name)
    np.testing.assert_array_equal(curve.t_s, [p[0] for p in POINTS])  # (0, 0) implied
    np.testing.assert_array_equal(curve.thrust_N, [p[1] for p in POINTS])
    assert float(curve.propellant_kg) == 0.0125 and curve.name == "T10"
    assert curve.diameter_mm == 18.0
    table = curve.table()
    impulse = trapezoid(POINTS)
    assert float(M.total_impulse(table)) == pytest.approx(impulse, rel=1e-15)
    assert float(M.expended_mass(table)) == pytest.approx(0.0125, rel=1e-15)
    assert float(table.exit_area_m2) == 0.0 and float(table.burn_time_s) == 1.05
    if name == "sample.eng":
        assert (curve.length_mm, curve.delays, curve.total_kg) == (70.0, "3-5-7", 0.0242)
        assert curve.manufacturer == "ascent_jax_tests"


def test_eng_round_trip_is_exact_to_the_printed_digits(tmp_path):
    # A curve with digits beyond the 6 printed ones.
    t = np.array([0.0, 0.0123456789, 0.5, 1.23456789, 2.0])
    f = np.array([0.0, 101.23456789, 98.7654321, 55.5555555, 0.0])
    curve = M.ThrustCurve(t_s=t, thrust_N=f, propellant_kg=0.123456789, name="R 1",
                          diameter_mm=29.0, length_mm=124.0, delays="P", total_kg=0.25)
    text = M.to_eng_text(curve)
    path = M.write_eng(tmp_path / "r1.eng", curve)
    back = M.load_thrust_curve(path)
    assert M.to_eng_text(back) == text  # writing what was read gives the same text
    np.testing.assert_array_equal(back.t_s, [float(f"{x:.6g}") for x in t])
    np.testing.assert_array_equal(back.thrust_N, [float(f"{x:.6g}") for x in f])
    assert float(back.propellant_kg) == float(f"{0.123456789:.6g}")
    assert (back.name, back.delays, back.diameter_mm, back.length_mm) == ("R_1", "P", 29.0,
                                                                          124.0)
    # A published file reads back to its own numbers.
    sample = M.load_thrust_curve(DATA / "sample.eng")
    again = M.parse_eng(M.to_eng_text(sample))
    assert eqx.tree_equal(sample, again)


def test_ric_and_toml_give_the_same_motor_and_tags_are_plain_data():
    ric = M.load_ric(SIMPLE_RIC)  # carries !!python/tuple and !!python/object/apply tags
    toml = M.load_grain_toml(DATA / "simple.toml")
    assert eqx.tree_equal(ric.anonymous(), toml.anonymous())
    assert float(ric.counts[0]) == 2.0 and len(ric.grains) == 1  # two identical BATES merged
    assert float(ric.ambient_Pa) == 101324.99674500001
    again = M.parse_grain_toml(M.to_toml_text(ric), "again.toml")
    assert eqx.tree_equal(ric.anonymous(), again.anonymous())
    assert isinstance(M.load_motor(DATA / "simple.toml"), M.GrainMotor)
    assert isinstance(M.load_motor(DATA / "sample.eng"), M.ThrustCurve)


def line_of(text: str, needle: str, last: bool = False) -> int:
    lines = [i for i, line in enumerate(text.splitlines(), 1) if needle in line]
    return lines[-1 if last else 0]


def bad(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(M.MotorFileError) as err:
        M.load_motor(path)
    message = str(err.value)
    assert "\n" not in message
    return str(path), message


ENG = (DATA / "sample.eng").read_text()
CSV = (DATA / "sample.csv").read_text()
RIC = SIMPLE_RIC.read_text()
TOML = (DATA / "simple.toml").read_text()


@pytest.mark.parametrize("name, text, needle, field", [
    ("neg.eng", ENG.replace("0.20 10.0", "0.20 -10.0"), "0.20 -10.0", "thrust = -10"),
    ("order.eng", ENG.replace("0.50 9.2", "0.15 9.2"), "0.15 9.2", "time = 0.15"),
    ("nohead.eng", ENG.replace("T10 18 70 3-5-7 0.0125 0.0242 ascent_jax_tests\n", ""),
     "0.05 4.5", "header is missing"),
    ("nohead.csv", CSV.replace("t_s,thrust_N\n", ""), "0.05,4.5", "header is missing"),
    ("neg.csv", CSV.replace("0.20,10.0", "0.20,-10.0"), "0.20,-10.0", "thrust_N = -10"),
    ("order.csv", CSV.replace("0.50,9.2", "0.20,9.2"), "0.20,9.2", "t_s = 0.2"),
    ("nomass.csv", CSV.replace("# propellant_kg = 0.0125\n", ""), "# A made-up",
     "propellant_kg is missing"),
])
def test_bad_thrust_curve_names_file_line_and_field(tmp_path, name, text, needle, field):
    path, message = bad(tmp_path, name, text)
    assert message.startswith(f"{path}:{line_of(text, needle)}: {field}"), message


def test_bad_ric_names_file_line_and_field(tmp_path):
    cases = [
        (RIC.replace("type: BATES", "type: Finocyl"), "type: Finocyl",
         "data.grains[0].type = 'Finocyl' is not a supported grain type"),
        (RIC.replace("coreDiameter: 0.031750063500127004", "coreDiameter: 0.09"),
         "coreDiameter: 0.09", "data.grains[0].properties.coreDiameter = 0.09 is outside the "
         "valid range (0, 0.0830582)"),
        (RIC.replace("n: 0.3273", "n: 1.0"), "n: 1.0",
         "data.propellant.tabs[0].n = 1 is outside the valid range (-inf, 1)"),
        (RIC.replace("    throat: 0.013970027940055883\n", ""), "  nozzle:",
         "data.nozzle.throat = (missing) is required"),
        (RIC.replace("inhibitedEnds: Neither", "inhibitedEnds: Sides", 1), "Sides",
         "data.grains[0].properties.inhibitedEnds = 'Sides' is not one of"),
        (RIC.replace("  grains:", "  grains: [", 1), "grains: [", "not valid YAML"),
    ]
    for text, needle, field in cases:
        path, message = bad(tmp_path, "m.ric", text)
        line = line_of(text, needle)
        if "not valid YAML" not in field:
            assert message.startswith(f"{path}:{line}: {field}"), message
        else:
            assert message.startswith(f"{path}:") and field in message, message


def test_bad_toml_names_file_line_and_field(tmp_path):
    tab = TOML.replace("[[propellant.tabs]]\nmin_pressure_Pa = 0.0\nmax_pressure_Pa = "
                       "6895000.000000001\n", "")
    cases = [
        (TOML.replace('type = "BATES"', 'type = "Finocyl"'), 'type = "Finocyl"',
         "grains[0].type = 'Finocyl' is not a supported grain type"),
        (TOML.replace("core_diameter_m = 0.031750063500127004", "core_diameter_m = 0.0831"),
         "core_diameter_m = 0.0831", "grains[0].core_diameter_m = 0.0831 is outside the valid "
         "range (0, 0.0830582)"),
        (TOML.replace("n = 0.3273", "n = 1.5"), "n = 1.5",
         "propellant.tabs[0].n = 1.5 is outside the valid range (-inf, 1)"),
        (tab.replace("n = 0.3273", "n = 1.0"), "n = 1.0",
         "propellant.n = 1 is outside the valid range (-inf, 1)"),
        (TOML + '\n[[grains]]\ntype = "End Burner"\ndiameter_m = 0.08\nlength_m = 0.1\n',
         ("[[grains]]", True), "grains[1] = 'EndBurner' must be the forward-most grain"),
        (TOML.replace("web_burnout_threshold_m = 0.00025400050800101603",
                      "web_burnout_threshold_m = 0.03"), "web_burnout_threshold_m = 0.03",
         "web_burnout_threshold_m = 0.03 leaves grain 0 nothing to burn"),
    ]
    for text, needle, field in cases:
        path, message = bad(tmp_path, "m.toml", text)
        line = line_of(text, *needle) if isinstance(needle, tuple) else line_of(text, needle)
        assert message.startswith(f"{path}:{line}: {field}"), message


def run_cli(capsys, *args):
    rc = cli_main(["motor", *map(str, args), "--no-cache"])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_cli_json_of_a_grain_motor(capsys):
    rc, out, err = run_cli(capsys, SIMPLE_RIC, "--json")
    assert rc == 0, err
    record = json.loads(out)
    assert tuple(record) == JSON_KEYS
    res = M.load_ric(SIMPLE_RIC).simulate()
    assert record["burn_time_s"] == float(res.burn_time_s)
    assert record["total_impulse_Ns"] == float(res.total_impulse_Ns)
    assert record["peak_pressure_Pa"] == float(res.peak_pressure_Pa)
    assert record["isp_s"] == pytest.approx(record["total_impulse_Ns"] / (
        record["propellant_kg"] * 9.80665), rel=1e-15)
    assert len(record["t_s"]) == len(record["pressure_Pa"]) == len(record["mdot_kgs"]) == 33


def test_cli_json_of_a_thrust_curve_has_null_pressure(capsys):
    rc, out, _ = run_cli(capsys, DATA / "sample.eng", "--json")
    record = json.loads(out)
    assert rc == 0 and tuple(record) == JSON_KEYS
    assert record["peak_pressure_Pa"] is None and record["pressure_Pa"] is None
    assert record["total_impulse_Ns"] == pytest.approx(trapezoid(POINTS), rel=1e-15)
    assert record["isp_s"] == pytest.approx(trapezoid(POINTS) / (0.0125 * 9.80665), rel=1e-15)


def test_cli_prints_units_and_writes_figure_and_eng(capsys, tmp_path):
    rc, out, _ = run_cli(capsys, SIMPLE_RIC, "--ambient-pressure", "0", "--out", tmp_path)
    assert rc == 0
    for label in ("burn time", "total impulse", "propellant mass", "delivered Isp",
                  "average thrust", "peak chamber pressure"):
        assert label in out
    assert " N s" in out and " Pa" in out and "ambient 0 Pa" in out
    assert (tmp_path / "thrust_pressure.png").stat().st_size > 10_000
    exported = M.load_thrust_curve(tmp_path / "simple.eng")
    res = M.load_ric(SIMPLE_RIC).simulate(0.0)
    assert float(exported.burn_time_s) == pytest.approx(float(res.burn_time_s), abs=5e-6)
    assert float(exported.total_impulse_Ns) == pytest.approx(float(res.vacuum_impulse_Ns),
                                                            rel=1e-4)
    # A grain motor is also written as an openMotor file, the same motor read back.
    ric = M.load_ric(tmp_path / "simple.ric")
    assert eqx.tree_equal(ric.grains, M.load_ric(SIMPLE_RIC).grains)
    assert "simple.ric" in out


def test_cli_toml_motor_gets_a_ric_and_an_unwritable_one_says_why(capsys, tmp_path):
    rc, out, _ = run_cli(capsys, DATA / "simple.toml", "--out", tmp_path / "a")
    assert rc == 0 and (tmp_path / "a" / "simple.ric").is_file()
    long = (DATA / "simple.toml").read_text().replace("length_m = 0.13970027940055882",
                                                      "length_m = 3.2")
    (tmp_path / "long.toml").write_text(long)
    rc, out, _ = run_cli(capsys, tmp_path / "long.toml", "--out", tmp_path / "b")
    assert rc == 0 and not (tmp_path / "b" / "long.ric").exists()
    assert "no long.ric: grain.length = 3.2 is outside openMotor's valid range [0, 3]" in out


def test_cli_bad_file_is_exit_status_2_and_one_line(tmp_path):
    path = tmp_path / "bad.ric"
    path.write_text(RIC.replace("n: 0.3273", "n: 1.2"))
    out = subprocess.run([sys.executable, "-m", "ascent_jax", "motor", str(path)],
                         capture_output=True, text=True, timeout=120)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1, out.stderr
    assert f"{path}:{line_of(path.read_text(), 'n: 1.2')}: data.propellant.tabs[0].n = 1.2" \
        in lines[0]


@pytest.mark.parametrize("args, needle", [
    (["--ambient-pressure", "-5"], "--ambient-pressure = -5"),
    (["--ambient-pressure", "nan"], "--ambient-pressure"),
])
def test_cli_bad_option_is_exit_status_2(capsys, args, needle):
    rc, _, err = run_cli(capsys, SIMPLE_RIC, *args)
    assert rc == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_cli_missing_file_and_unknown_kind(capsys, tmp_path):
    rc, _, err = run_cli(capsys, tmp_path / "nothing.ric")
    assert rc == 2 and "nothing.ric" in err
    other = tmp_path / "motor.txt"
    other.write_text("x")
    rc, _, err = run_cli(capsys, other)
    assert rc == 2 and "'.txt' is not a motor file kind" in err


OPENMOTOR_FILES = sorted((DATA / "openmotor").glob("*.ric"))


@pytest.mark.parametrize("path", OPENMOTOR_FILES, ids=lambda p: p.name)
def test_ric_written_reads_back_to_the_same_motor(path):
    motor = M.load_ric(path)
    text = M.to_ric_text(motor, "a comment\non two lines")
    assert text.startswith("# a comment\n# on two lines\n")
    again = M.parse_ric(text, "again.ric", name=motor.name)
    # Every number is written exactly (the open last tab as openMotor's 70 MPa, outside any
    # chamber here), so the motor is the same one.
    assert eqx.tree_equal(motor.nozzle, again.nozzle)
    assert eqx.tree_equal(motor.grains, again.grains) and motor.counts == again.counts
    for f in ("ambient_Pa", "web_threshold_m", "thrust_threshold_pct", "timestep_s"):
        assert float(getattr(motor, f)) == float(getattr(again, f))
    a, b = M.simulate(motor), M.simulate(again)
    assert float(b.burn_time_s) == float(a.burn_time_s)
    assert float(M.total_impulse(b.table)) == float(M.total_impulse(a.table))


def test_ric_written_is_what_openmotors_loader_reads(monkeypatch):
    # openMotor loads with yaml.Loader, which builds its tags as Python objects: its file-type
    # enum (uilib/fileIO.py, reproduced here) and a version tuple it can migrate from.
    import enum
    import types

    import yaml

    class fileTypes(enum.Enum):  # noqa: N801 (openMotor's name)
        PREFERENCES = 1
        PROPELLANTS = 2
        MOTOR = 3

    uilib = types.ModuleType("uilib")
    file_io = types.ModuleType("uilib.fileIO")
    file_io.fileTypes = fileTypes
    uilib.fileIO = file_io
    monkeypatch.setitem(sys.modules, "uilib", uilib)
    monkeypatch.setitem(sys.modules, "uilib.fileIO", file_io)
    stack = M.GrainMotor((M.BatesGrain(0.5, 0.8, 0.2),), M.load_ric(SIMPLE_RIC).propellant,
                         M.Nozzle(0.06, 0.17), counts=(3.0,))
    loaded = yaml.load(M.to_ric_text(stack), Loader=yaml.Loader)  # noqa: S506 (openMotor's)
    assert loaded["type"] is fileTypes.MOTOR and loaded["version"] == (0, 5, 0)
    data = loaded["data"]
    assert [g["type"] for g in data["grains"]] == ["BATES"] * 3  # one entry per segment
    assert data["grains"][0]["properties"] == {"diameter": 0.5, "length": 0.8,
                                               "coreDiameter": 0.2, "inhibitedEnds": "Neither"}
    assert data["nozzle"]["throat"] == 0.06 and data["nozzle"]["exit"] == 0.17
    assert {"ambPressure", "burnoutWebThres", "burnoutThrustThres", "timestep", "maxPressure",
            "maxMassFlux", "minPortThroat", "mapDim"} <= set(data["config"])


@pytest.mark.parametrize("change, needle", [
    (dict(length_m=3.5), "grain.length = 3.5 is outside openMotor's valid range [0, 3]"),
    (dict(throat_m=0.6), "nozzle.throat = 0.6 is outside openMotor's valid range [0, 0.5]"),
    (dict(ambient_Pa=0.0), "config.ambPressure = 0 is outside openMotor's valid range"),
])
def test_ric_writer_refuses_what_openmotor_would_drop(change, needle):
    # openMotor silently keeps its default for a value outside a property's range: the file
    # would load as another motor, so the writer refuses it, in one line.
    grain = M.BatesGrain(0.5, change.get("length_m", 0.8), 0.2)
    motor = M.GrainMotor((grain,), M.load_ric(SIMPLE_RIC).propellant,
                         M.Nozzle(change.get("throat_m", 0.06), 0.9),
                         ambient_Pa=change.get("ambient_Pa", 101325.0))
    with pytest.raises(ValueError) as err:
        M.to_ric_text(motor)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_write_ric_writes_the_file_atomically(tmp_path):
    motor = M.load_ric(SIMPLE_RIC)
    path = M.write_ric(tmp_path / "out.ric", motor)
    assert path == str(tmp_path / "out.ric")
    assert [p.name for p in tmp_path.iterdir()] == ["out.ric"]  # no temporary left behind
    again = M.load_ric(path)
    assert eqx.tree_equal(again.nozzle, motor.nozzle) and again.counts == motor.counts
