"""Hostile and mistaken motor inputs: files the `motor` command must not destroy, keys and
numbers that would read as another motor, YAML that would never finish, motors no chemistry
could deliver. Each is refused in one line naming the file, the line and the field, fast.
"""

import json
import os
import time
from pathlib import Path

import numpy as np
import pytest

from ascent_jax.cli import main as cli_main
from ascent_jax.cli._motor import JSON_KEYS
from ascent_jax.model import motors as M

DATA = Path(__file__).parent / "data" / "motors"
RIC = (DATA / "openmotor" / "simple.ric").read_text()
TOML = (DATA / "simple.toml").read_text()
ENG = (DATA / "sample.eng").read_text()


def run_cli(capsys, *args):
    rc = cli_main([*map(str, args), "--no-cache"])
    out = capsys.readouterr()
    return rc, out.out, out.err


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


def refused(tmp_path, name, text) -> tuple[str, str]:
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(M.MotorFileError) as err:
        M.load_motor(path)
    assert "\n" not in str(err.value)
    return str(path), str(err.value)


# ---- the motor command never writes over its input ----------------------------------------

def _same_folder(tmp_path, monkeypatch, src):
    return src, src.parent


def _relative_dot(tmp_path, monkeypatch, src):
    monkeypatch.chdir(src.parent)
    return Path(src.name), Path(".")


def _symlinked_folder(tmp_path, monkeypatch, src):
    link = tmp_path / "link"
    link.symlink_to(src.parent, target_is_directory=True)
    return src, link


def _relative_detour(tmp_path, monkeypatch, src):
    (src.parent / "sub").mkdir()
    monkeypatch.chdir(src.parent / "sub")
    return Path("..") / src.name, Path("../sub/..")


def _hard_link(tmp_path, monkeypatch, src):
    other = tmp_path / "other"
    other.mkdir()
    os.link(src, other / src.name)
    return src, other


@pytest.mark.parametrize("name, text", [("mine.eng", ENG), ("mine.ric", RIC)])
@pytest.mark.parametrize("where", [_same_folder, _relative_dot, _symlinked_folder,
                                   _relative_detour, _hard_link])
def test_motor_never_writes_over_its_input(capsys, tmp_path, monkeypatch, name, text, where):
    folder = tmp_path / "motors"
    folder.mkdir()
    src = folder / name
    src.write_text(text)
    file_arg, out_arg = where(tmp_path, monkeypatch, src)
    before = sorted(p.name for p in folder.iterdir())
    rc, out, err = run_cli(capsys, "motor", file_arg, "--out", out_arg)
    line = one_line(err)
    assert rc == 2 and f"over the input FILE = '{file_arg}'" in line, line
    assert "never writes over its input" in line
    assert src.read_text() == text  # the comment, the digits, every key: untouched
    assert sorted(p.name for p in folder.iterdir()) == before  # nothing taken, nothing left


def test_motor_writes_beside_an_input_it_does_not_overwrite(capsys, tmp_path):
    src = tmp_path / "sample.csv"
    src.write_text((DATA / "sample.csv").read_text())
    rc, out, err = run_cli(capsys, "motor", src, "--out", tmp_path)
    assert rc == 0, err
    assert (tmp_path / "sample.eng").is_file() and src.read_text() == (DATA / "sample.csv"
                                                                       ).read_text()


# ---- --json: stdout is the JSON document alone ---------------------------------------------

def test_json_with_out_prints_only_the_json_on_stdout(capsys, tmp_path):
    rc, out, err = run_cli(capsys, "motor", DATA / "sample.eng", "--json", "--out",
                           tmp_path / "d")
    assert rc == 0, err
    assert tuple(json.loads(out)) == JSON_KEYS  # the whole of stdout is one document
    assert "wrote" in err and str(tmp_path / "d" / "sample.eng") in err


# ---- a grain TOML refuses keys it does not define ------------------------------------------

@pytest.mark.parametrize("old, new, needle, message", [
    ('inhibited_ends = "Neither"', 'inhibited_endz = "Both"', "inhibited_endz",
     "grains[0].inhibited_endz is not a key of [[grains]] (valid: type, count, diameter_m, "
     "length_m, core_diameter_m, inhibited_ends); did you mean inhibited_ends?"),
    ("timestep_s = 0.03", "time_step_s = 0.03", "time_step_s",
     "time_step_s is not a key of the file's top level (valid: name, ambient_pressure_Pa"),
    ("[nozzle]", "[nozle]", "[nozle]", "nozle is not a key of the file's top level"),
    ("efficiency = 0.9", "eficiency = 0.9", "eficiency",
     "nozzle.eficiency is not a key of [nozzle] (valid: throat_diameter_m"),
    ("n = 0.3273", "n = 0.3273\nexponent = 0.3", "exponent",
     "propellant.tabs[0].exponent is not a key of [[propellant.tabs]]"),
    ("name = \"MIT", "a = 1.0\nname = \"MIT", "a = 1.0",
     "propellant.a is not a key of [propellant] with [[propellant.tabs]] (valid: name, "
     "density_kgm3, tabs)"),
    ('type = "BATES"', 'type = "Tube"', "inhibited_ends",
     "grains[0].inhibited_ends does not apply to a 'Tube' grain, only to BATES"),
])
def test_toml_refuses_an_unknown_key(tmp_path, old, new, needle, message):
    text = TOML.replace(old, new, 1)
    assert text != TOML
    path, got = refused(tmp_path, "m.toml", text)
    assert got.startswith(f"{path}:{line_of(text, needle)}: {message}"), got


def test_toml_misspelt_key_no_longer_flies_as_its_default(tmp_path):
    # The probe's case: "Both" misspelt flew as uninhibited ends, another motor.
    path = tmp_path / "typo.toml"
    path.write_text(TOML.replace('inhibited_ends = "Neither"', 'inhibited_endz = "Both"'))
    with pytest.raises(M.MotorFileError, match="did you mean inhibited_ends"):
        M.load_grain_toml(path)


# ---- a .ric reads numbers as openMotor writes them, each key once --------------------------

@pytest.mark.parametrize("old, new, message", [
    ("timestep: 0.03", "timestep: 1:30", "data.config.timestep = '1:30' is not a plain decimal "
     "number: YAML 1.1 reads it as 90 (base 60)"),
    ("efficiency: 0.9", "efficiency: 0x1", "data.nozzle.efficiency = '0x1' is not a plain "
     "decimal number: YAML 1.1 reads it as 1 (hexadecimal)"),
    ("burnoutThrustThres: 0.1", "burnoutThrustThres: 010", "data.config.burnoutThrustThres = "
     "'010' is not a plain decimal number: YAML 1.1 reads it as 8 (octal)"),
    ("t: 3500.0", "t: 3_500.0", "data.propellant.tabs[0].t = '3_500.0' is not a plain decimal "
     "number: YAML 1.1 reads it as 3500.0 (underscores)"),
    ("    throat: 0.013970027940055883", "    throat: 1e9", "data.nozzle.throat = '1e9' is "
     "text, not a number, to YAML 1.1 (openMotor's reader), which reads an exponent only after "
     "a decimal point and with its sign: write 1000000000.0"),
    ("    throat: 0.013970027940055883", "    throat: '0.0139'", "data.nozzle.throat = "
     "'0.0139' is text, not a number"),
])
def test_ric_numbers_are_plain_decimal(tmp_path, old, new, message):
    text = RIC.replace(old, new, 1)
    assert text != RIC
    path, got = refused(tmp_path, "m.ric", text)
    assert got.startswith(f"{path}:{line_of(text, new.strip())}: {message}"), got


def test_ric_numbers_openmotor_writes_still_read():
    # PyYAML's own float forms (signed exponents after a point, .inf) are plain decimal.
    text = RIC.replace("a: 3.517054143255937e-05", "a: 3.517054143255937e-05\n      b: .inf")
    motor = M.parse_ric(text.replace("maxPressure: 6895000.000000001", "maxPressure: .inf"))
    assert float(motor.propellant.a[0]) == 3.517054143255937e-05
    assert float(motor.propellant.max_pressure_Pa[0]) == np.inf


def test_ric_key_given_twice_is_refused(tmp_path):
    text = RIC.replace("    throat: 0.013970027940055883\n",
                       "    throat: 0.013970027940055883\n    throat: 0.02\n")
    path, got = refused(tmp_path, "m.ric", text)
    first = line_of(text, "throat: 0.0139")
    assert got == (f"{path}:{first + 1}: data.nozzle.throat is given twice (lines {first} and "
                   f"{first + 1}): a key may appear once")


# ---- aliases, size and depth: refused at once ----------------------------------------------

LAUGHS = "".join(f"{b}: &{b} [{', '.join([f'*{a}'] * 9)}]\n"
                 for a, b in zip("abcdefgh", "bcdefghi", strict=True))
LAUGHS = 'a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]\n' + LAUGHS \
    + "data:\n  grains: *i\n"


@pytest.mark.parametrize("text, needle", [
    (LAUGHS, "YAML anchor &a is refused"),
    ("data: &x\n  grains: *x\n", "YAML anchor &x is refused"),
    ("data:\n  grains: *x\n", "YAML alias *x is refused"),
    ("data: " + "[" * 200 + "]" * 200 + "\n", "nests more than 32 levels deep"),
    ("# padding\n" * 7000 + RIC, "over the 65,536 bytes a .ric may hold"),
], ids=["billion-laughs", "recursive-alias", "alias", "deep", "large"])
def test_ric_bombs_are_one_line_exit_2_and_fast(capsys, tmp_path, text, needle):
    path = tmp_path / "bomb.ric"
    path.write_text(text)
    assert len(LAUGHS) < 2000
    for args in (["motor", path], ["fly", "--motors", "1D", path, "3C"]):
        start = time.perf_counter()
        rc, _, err = run_cli(capsys, *args)
        assert time.perf_counter() - start < 5.0
        assert rc == 2 and needle in one_line(err) and str(path) in err, err


def test_ric_over_the_size_limit_from_text_is_refused():
    with pytest.raises(M.MotorFileError, match=r"is 71,447 bytes, over the 65,536 bytes a \.ric"):
        M.parse_ric("# padding\n" * 7000 + RIC, "big.ric")


# ---- grain counts: a stated limit, refused before any simulation ---------------------------

def _ric_grains(n: int, distinct: bool) -> str:
    head, grains_and_rest = RIC.split("  grains:\n")
    one = grains_and_rest[:grains_and_rest.index("  - properties:", 10)]
    rest = grains_and_rest[grains_and_rest.index("  nozzle:"):]
    grains = [one.replace("length: 0.13970027940055882", f"length: {0.1 + 0.001 * i}")
              if distinct else one for i in range(n)]
    return head + "  grains:\n" + "".join(grains) + rest


def test_ric_grain_limits(tmp_path):
    motor = M.parse_ric(_ric_grains(M.MAX_RIC_GRAINS, distinct=False))
    assert float(motor.counts[0]) == M.MAX_RIC_GRAINS and len(motor.grains) == 1
    text = _ric_grains(M.MAX_RIC_GRAINS + 1, distinct=False)
    path, got = refused(tmp_path, "many.ric", text)
    assert got.startswith(f"{path}:{line_of(text, 'grains:')}: data.grains = 65 grains is more "
                          "than the 64 a .ric may list"), got
    text = _ric_grains(M.MAX_GRAIN_ENTRIES + 1, distinct=True)
    path, got = refused(tmp_path, "distinct.ric", text)
    item = [i for i, line in enumerate(text.splitlines(), 1) if line == "  - properties:"][16]
    assert got.startswith(f"{path}:{item}: data.grains[16] is different grain number 17, more "
                          "than the 16 a motor may have"), got


def test_toml_and_library_grain_entry_limit(tmp_path):
    extra = ('\n[[grains]]\ntype = "BATES"\ndiameter_m = 0.08\nlength_m = 0.1\n'
             'core_diameter_m = 0.02\n')
    text = TOML + extra * M.MAX_GRAIN_ENTRIES
    path, got = refused(tmp_path, "many.toml", text)
    header = [i for i, line in enumerate(text.splitlines(), 1) if line == "[[grains]]"][16]
    assert got.startswith(f"{path}:{header}: grains[16] is [[grains]] table number 17, more "
                          "than the 16 different grains"), got
    prop = M.load_grain_toml(DATA / "simple.toml")
    grains = tuple(M.BatesGrain(0.08, 0.1 + 0.001 * i, 0.02) for i in range(17))
    with pytest.raises(M.FieldError, match="GrainMotor.grains = 17 entries is more than the 16"):
        M.GrainMotor(grains, prop.propellant, prop.nozzle)


# ---- motors no chemistry could deliver -----------------------------------------------------

def test_thrust_curve_with_too_little_propellant_is_refused_at_load(tmp_path):
    text = ENG.replace("0.0125 0.0242", "0.000001 0.0242")
    path, got = refused(tmp_path, "light.eng", text)
    assert got.startswith(f"{path}:{line_of(text, '0.000001')}: propellant_kg = 1e-06 kg is "
                          "too little for the curve's 8.765 N s: its delivered Isp would be "
                          "8.938e+05 s, above the 1000 s"), got
    csv = (DATA / "sample.csv").read_text().replace("propellant_kg = 0.0125",
                                                    "propellant_kg = 0.0001")
    path, got = refused(tmp_path, "light.csv", csv)
    assert got.startswith(f"{path}:{line_of(csv, 'propellant_kg')}: propellant_kg = 0.0001 kg "
                          "is too little"), got


def _slag(motor, slag):
    import dataclasses

    return dataclasses.replace(motor, nozzle=dataclasses.replace(motor.nozzle, slag_coeff=slag))


def test_grain_with_an_impossible_isp_is_refused_at_simulation(capsys, tmp_path):
    motor = _slag(M.load_grain_toml(DATA / "simple.toml"), 2e6)
    with pytest.raises(M.FieldError) as err:
        motor.simulate()
    message = str(err.value)
    assert message.startswith("GrainMotor.isp_s = 1310") and "above the 1000 s" in message
    assert "the slag (nozzle.slag_coeff = 2e+06 m Pa/s) narrows the throat to 10.6 %" in message
    with pytest.raises(M.FieldError, match="Nozzle.slag_coeff = 2e.06 m Pa/s closes the throat"):
        motor.simulate_fixed_step()
    path = tmp_path / "slag.toml"
    path.write_text(TOML.replace("slag_coeff_m_Pa_per_s = 0.0", "slag_coeff_m_Pa_per_s = 2e6"))
    rc, out, err = run_cli(capsys, "motor", path)
    assert rc == 2 and out == ""
    assert one_line(err).startswith(f"error: {path}: GrainMotor.isp_s = 1310")
    # The bound leaves real motors alone: openMotor's slag test motor flies as before.
    assert float(M.load_ric(DATA / "openmotor" / "nozzleSlag.ric").simulate().isp_s) < 300


def test_thrust_curve_with_no_thrust_says_so(capsys, tmp_path):
    text = "Z 18 70 0 0.01 0.02 x\n 0.5 0\n 1.0 0\n"
    path, got = refused(tmp_path, "zero.eng", text)
    assert got == (f"{path}:2: thrust_N = 0 at every point: the thrust curve has no thrust "
                   "(its total impulse is 0 N s)")
    rc, _, err = run_cli(capsys, "fly", "--motors", "1D", path, "3C")
    line = one_line(err)
    assert rc == 2 and "has no thrust" in line and "nan" not in line


# ---- every reported number names its unit --------------------------------------------------

def test_every_reported_number_names_its_unit(capsys, tmp_path):
    long = TOML.replace("length_m = 0.13970027940055882", "length_m = 3.2")
    (tmp_path / "long.toml").write_text(long)
    rc, out, err = run_cli(capsys, "motor", tmp_path / "long.toml", "--out", tmp_path / "b")
    assert rc == 0, err
    units = {"burn time": " s", "total impulse": " N s", "propellant mass": " kg",
             "delivered Isp": " s", "average thrust": " N", "peak chamber pressure": " MPa)"}
    for label, unit in units.items():
        line = next(x for x in out.splitlines() if x.startswith(label))
        assert line.endswith(unit), line
    why = next(x for x in out.splitlines() if x.startswith("no long.ric"))
    assert "grain.length = 3.2 is outside openMotor's valid range [0, 3] m:" in why
    rc, out, _ = run_cli(capsys, "motor", tmp_path / "long.toml", "--json")
    suffixes = ("_s", "_Ns", "_kg", "_N", "_Pa", "_kgs")
    assert all(key.endswith(suffixes) for key in json.loads(out)), list(json.loads(out))
