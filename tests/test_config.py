"""Configuration files: defaults, the objects they build, their errors, and --config."""

import importlib.resources
import json
import os
import re
import textwrap
import tomllib
from pathlib import Path

import equinox as eqx
import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.cli import ScriptParser
from ascent_jax.cli import main as cli_main
from ascent_jax.cli._fly import JSON_KEYS
from ascent_jax.io._config import _SCHEMA

NON_DEFAULT = textwrap.dedent("""\
    [vehicle]
    total_mass_kg = 13000            # an integer: read as 13000.0
    stage_shares = [0.9, 0.08, 0.02]
    structural_efficiency = [0.15, 0.2, 0.25]
    payload_kg = 40.0
    reading = "payload_on_top"
    reference_area_m2 = 0.3
    drag_coefficient = 0.6

    [scenario]
    v0_kms = 0.1
    gamma0_deg = 75.0
    t_final_s = 600.0
    atmosphere = "exponential"
    scale_height_km = 8.0

    [target]
    rp_km = 6500.0
    ra_km = 6700.0
""")


def direct_vehicle():
    return aj.Vehicle.from_shares(total_mass_kg=13000.0, shares=(0.9, 0.08, 0.02),
                                  structural_efficiency=(0.15, 0.2, 0.25), payload_kg=40.0,
                                  reading="payload_on_top", reference_area_m2=0.3,
                                  drag_coefficient=0.6, warn=False)


def direct_scenario():
    return aj.Scenario(v0_kms=0.1, gamma0_deg=75.0, t_final_s=600.0,
                       atmosphere=aj.ExponentialAtmosphere(scale_height_km=8.0))


def write(tmp_path, text, name="config.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def one_error(path) -> str:
    with pytest.raises(ValueError) as info:
        aj.load_config(path)
    message = str(info.value)
    assert "\n" not in message
    return message


# ---- defaults ---------------------------------------------------------------------------------

def test_the_default_toml_loads_as_exactly_the_default_config(tmp_path):
    config = aj.load_config(write(tmp_path, aj.default_config_toml()))
    assert config == aj.load_config()
    assert eqx.tree_equal(config.vehicle, aj.Vehicle.from_shares(warn=False))
    assert eqx.tree_equal(config.scenario, aj.Scenario())
    assert eqx.tree_equal(config.target, aj.TARGET)
    assert dict(config.catalogue) == dict(aj.load_catalogue())
    # An empty file, and no file, are the defaults too.
    assert aj.load_config(write(tmp_path, "", "empty.toml")) == config
    assert aj.load_config().path is None and aj.load_config().given == frozenset()


def test_the_default_toml_lists_every_key_with_a_comment():
    text = aj.default_config_toml()
    data = tomllib.loads(text)
    assert {s: set(keys) for s, keys in data.items()} == {
        s: {k.name for k in keys if k.default is not None} for s, keys in _SCHEMA.items()}
    lines = text.splitlines()
    # A key absent by default (the target's inclination) is listed, commented out.
    for keys in _SCHEMA.values():
        for k in keys:
            if k.default is None:
                assert f"# {k.name} =   (absent by default)" in lines, k.name
    doc = Path(__file__).resolve().parents[1] / "docs" / "model.md"
    headings = (re.findall(r"^## (.+?)\s*$", doc.read_text(encoding="utf-8"), re.M)
                if doc.is_file() else None)
    for i, line in enumerate(lines):
        if line and not line.startswith(("#", "[")):
            comment = lines[i - 1]
            cited = re.search(r'; docs/model\.md, "([^"]+)"$', comment)
            assert comment.startswith("# ") and cited, (line, comment)
            assert headings is None or cited.group(1) in headings, cited.group(1)


# ---- a non-default file -----------------------------------------------------------------------

def test_a_non_default_file_builds_the_library_objects(tmp_path):
    config = aj.load_config(write(tmp_path, NON_DEFAULT))
    vehicle = direct_vehicle()
    assert eqx.tree_equal(config.vehicle, vehicle)
    # payload_on_top: the stages share 13000 kg, the payload is extra.
    stage = np.array([0.9, 0.08, 0.02]) * 13000.0
    se = np.array([0.15, 0.2, 0.25])
    np.testing.assert_array_equal(config.vehicle.propellant_kg, (1 - se) * stage)
    np.testing.assert_array_equal(config.vehicle.structure_kg, se * stage)
    assert float(config.vehicle.liftoff_mass_kg) == pytest.approx(13040.0, rel=1e-14)
    assert float(config.vehicle.drag_coefficient) == 0.6
    assert eqx.tree_equal(config.scenario, direct_scenario())
    assert (float(config.target.rp_km), float(config.target.ra_km)) == (6500.0, 6700.0)
    assert config.given >= {"vehicle.total_mass_kg", "scenario.scale_height_km", "target.ra_km"}
    assert eqx.tree_equal(aj.Vehicle.from_shares(**config.vehicle_kwargs(), warn=False), vehicle)
    heavier = aj.Vehicle.from_shares(**config.vehicle_kwargs(payload_kg=45.0), warn=False)
    assert float(heavier.payload_kg) == 45.0
    assert float(heavier.liftoff_mass_kg) == pytest.approx(13045.0, rel=1e-14)
    # The effective settings written back load as the same configuration.
    assert aj.load_config(write(tmp_path, config.to_toml(), "again.toml")) == config
    json.dumps(config.record())


def test_a_flight_from_the_file_equals_the_flight_from_the_objects_bit_for_bit(tmp_path):
    config = aj.load_config(write(tmp_path, NON_DEFAULT))
    design = aj.Design.from_catalogue(("1D", "2B", "3C"), 20.0)
    direct = aj.fly(design, direct_vehicle(), direct_scenario())
    from_file = aj.fly(design, config.vehicle, config.scenario)
    assert eqx.tree_equal(from_file, direct)
    assert int(direct.status) == aj.Status.OK


def test_fly_config_prints_the_flight_of_the_file(tmp_path, capsys):
    path = write(tmp_path, NON_DEFAULT)
    config = aj.load_config(path)
    design = aj.Design.from_catalogue(("1D", "2B", "3C"), 20.0)
    rc = cli_main(["fly", "--motors", "1D", "2B", "3C", "--coast1", "20", "--config",
                   str(path), "--json", "--no-cache", "--quiet"])
    out = capsys.readouterr()
    assert rc == 0 and out.err == ""  # --quiet: nor the line of a flight that compiles
    record = json.loads(out.out)
    assert tuple(record) == JSON_KEYS
    expected = aj.fly(design, config.vehicle, config.scenario).record()
    # The command flies one jit-compiled flight, the library call here runs op by op: the two
    # may round the last bit differently.
    for key, value in expected.items():
        if isinstance(value, float):
            assert record[key] == pytest.approx(value, rel=1e-13, abs=0.0), key
        else:
            assert record[key] == value, key
    assert record["t_s"] == 600.0


def test_an_atmosphere_by_name(tmp_path):
    config = aj.load_config(write(tmp_path, '[scenario]\natmosphere = "us1976"\n'))
    assert isinstance(config.scenario.atmosphere, aj.USStandardAtmosphere1976)
    assert "scale_height_km" not in config.settings["scenario"]
    assert aj.load_config(write(tmp_path, config.to_toml(), "again.toml")) == config
    config = aj.load_config(write(tmp_path, '[scenario]\natmosphere = "exponential"\n'))
    assert eqx.tree_equal(config.scenario, aj.Scenario())


def test_a_relative_catalogue_path_is_relative_to_the_file(tmp_path, monkeypatch):
    packaged = (importlib.resources.files("ascent_jax") / "data" / "motors.csv").read_text(
        encoding="utf-8")
    lines = packaged.splitlines()
    kept = [lines[0]] + [ln for ln in lines[1:] if not ln.startswith("1A,")]
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "motors.csv").write_text("\n".join(kept) + "\n", encoding="utf-8")
    (tmp_path / "conf").mkdir()
    path = write(tmp_path / "conf", '[catalogue]\npath = "../data/motors.csv"\n')
    monkeypatch.chdir(tmp_path / "data")  # not the file's folder
    config = aj.load_config(path)
    assert "1A" not in config.catalogue and "1D" in config.catalogue
    assert len(config.catalogue) == len(aj.load_catalogue()) - 1
    assert config.settings["catalogue"]["path"] == str(tmp_path / "data" / "motors.csv")
    # A missing catalogue names the key, the value and the resolved file.
    message = one_error(write(tmp_path / "conf", '[catalogue]\npath = "nope.csv"\n', "b.toml"))
    assert message.startswith(f"{tmp_path / 'conf' / 'b.toml'}: [catalogue] path = \"nope.csv\"")
    assert os.path.join(str(tmp_path / "conf"), "nope.csv") in message


# ---- errors -----------------------------------------------------------------------------------

@pytest.mark.parametrize("text, needles", [
    ("[vehicle]\npayload = 50\n",
     ["config.toml: unknown key [vehicle] payload = 50", "did you mean payload_kg",
      "valid keys: total_mass_kg, stage_shares"]),
    ("[vehicles]\ntotal_mass_kg = 1\n",
     ["config.toml: unknown section [vehicles]", "valid sections: [vehicle], [scenario]"]),
    ("[scenario]\ndensity_scale = 1.1\n",
     ["unknown key [scenario] density_scale = 1.1", "valid keys: v0_kms"]),
    ("t_final_s = 555\n", ["unknown key t_final_s = 555 outside any section"]),
    ("[target.orbit]\nrp_km = 1\n", ["unknown key [target] orbit"]),
])
def test_an_unknown_section_or_key_is_named_with_the_valid_ones(tmp_path, text, needles):
    message = one_error(write(tmp_path, text))
    assert message.startswith(str(tmp_path / "config.toml"))
    for needle in needles:
        assert needle in message, message


@pytest.mark.parametrize("text, needles", [
    ("[vehicle]\npayload_kg = -1\n", ["[vehicle] payload_kg = -1.0", "(0, inf)"]),
    ('[vehicle]\npayload_kg = "50"\n', ['[vehicle] payload_kg = "50" is not a number', "(0, inf)"]),
    ("[vehicle]\ndrag_coefficient = true\n", ["[vehicle] drag_coefficient = true", "[0, inf)"]),
    ("[vehicle]\nstage_shares = [0.5, 0.5, 0.5]\n", ["[vehicle] stage_shares = [0.5, 0.5, 0.5]",
                                                     "the valid value is 1"]),
    ("[vehicle]\nstage_shares = [0.5, 0.5]\n", ["[vehicle] stage_shares", "3 numbers"]),
    ("[vehicle]\nstructural_efficiency = [0.1, 1.0, 0.2]\n",
     ["[vehicle] structural_efficiency", "[0, 1)"]),
    ('[vehicle]\nreading = "on_top"\n', ['[vehicle] reading = "on_top"', '"payload_on_top"']),
    ("[scenario]\nv0_kms = 0\n", ["[scenario] v0_kms = 0.0", "(0, inf)"]),
    ("[scenario]\ngamma0_deg = nan\n", ["[scenario] gamma0_deg = nan", "[-90, 90]"]),
    ("[scenario]\ngamma0_deg = 95\n", ["[scenario] gamma0_deg = 95.0", "[-90, 90]"]),
    ("[scenario]\nt_final_s = -1.0\n", ["[scenario] t_final_s = -1.0", "[0, inf)"]),
    ('[scenario]\natmosphere = "us"\n', ['[scenario] atmosphere = "us"', '"us1976"']),
    ("[scenario]\nscale_height_km = 0.0\n", ["[scenario] scale_height_km = 0.0", "(0, inf)"]),
    ('[scenario]\natmosphere = "us1976"\nscale_height_km = 8.0\n',
     ["[scenario] scale_height_km = 8.0", 'only to atmosphere = "exponential"']),
    ("[catalogue]\npath = 3\n", ["[catalogue] path = 3 is not a string"]),
    ("[target]\nrp_km = 6000.0\n", ["[target] rp_km = 6000.0", "(6378.14, inf)"]),
    ("[target]\nra_km = 6400.0\n", ["[target] ra_km = 6400.0", "[6478.14, inf)"]),
])
def test_a_bad_value_names_the_section_key_value_and_range(tmp_path, text, needles):
    message = one_error(write(tmp_path, text))
    assert message.startswith(f"{tmp_path / 'config.toml'}: ")
    for needle in needles:
        assert needle in message, message


def test_a_toml_syntax_error_names_the_file_and_line(tmp_path):
    message = one_error(write(tmp_path, "[vehicle]\n\npayload_kg = \n"))
    assert message.startswith(f"{tmp_path / 'config.toml'}: line 3, column 14: not valid TOML")
    assert "cannot read" in one_error(tmp_path / "missing.toml")
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe")
    assert "not a UTF-8" in one_error(tmp_path / "bin.toml")


# ---- the command line and the experiments' parser ---------------------------------------------

def test_config_print_writes_the_defaults(tmp_path, capsys):
    assert cli_main(["config", "--print", "--no-cache"]) == 0
    text = capsys.readouterr().out
    assert text == aj.default_config_toml()
    tomllib.loads(text)
    # With a file: its effective settings, which load back as the same configuration.
    path = write(tmp_path, NON_DEFAULT)
    assert cli_main(["config", "--print", "--config", str(path), "--no-cache"]) == 0
    again = write(tmp_path, capsys.readouterr().out, "again.toml")
    assert aj.load_config(again) == aj.load_config(path)
    assert cli_main(["config", "--config", str(path), "--no-cache"]) == 0
    assert "a valid configuration" in capsys.readouterr().out


@pytest.mark.parametrize("command", [
    ["fly", "--motors", "1D", "2B", "3C"],
    ["sweep", "--stage1", "1D", "--stage2", "2B", "--stage3", "3C", "--coast1", "0"],
    ["reference"],
    ["config"],
])
def test_a_bad_config_file_is_one_line_and_exit_status_2(tmp_path, capsys, command):
    path = write(tmp_path, "[vehicle]\npayload = 50\n")
    out = ["--out", str(tmp_path / "o")] if command[0] == "sweep" else []
    rc = cli_main([*command, "--config", str(path), *out, "--no-cache"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and "unknown key [vehicle] payload" in err[0] and str(path) in err[0]


def test_script_parser_gives_a_config(tmp_path, capsys):
    parser = ScriptParser(prog="experiment")
    assert parser.parse_args(["--no-cache"]).config == aj.load_config()
    path = write(tmp_path, NON_DEFAULT)
    args = parser.parse_args(["--no-cache", "--config", str(path)])
    assert isinstance(args.config, aj.Config) and args.config.path == str(path)
    assert eqx.tree_equal(args.config.vehicle, direct_vehicle())
    bad = write(tmp_path, "[scenario]\nv0_kms = -1\n", "bad.toml")
    with pytest.raises(SystemExit) as info:
        parser.parse_args(["--no-cache", "--config", str(bad)])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "[scenario] v0_kms = -1.0" in err[0]
