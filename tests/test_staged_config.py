"""Staged-vehicle configuration files (docs/model.md, "Planet and staged vehicles"): the Delta
III example against hand values, two- and four-stage files, catalogue motors, and the one-line
errors of bad files, each naming its field as the file does ([stage N] key,
[stage N boosters M] key)."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

import ascent_jax as aj  # noqa: F401  (float64)
from ascent_jax.flight import staged_plan
from ascent_jax.io import StagedConfig, load_config, load_staged_config
from ascent_jax.model import EARTH, ELEMENT_NAMES, G0_KMS2, LaunchSite, load_catalogue

ROOT = Path(__file__).resolve().parents[1]
DELTA_III = ROOT / "examples" / "delta_iii.toml"

VEHICLE = "[vehicle]\npayload_kg = 100.0\n"
STAGE1 = ("[[stage]]\npropellant_kg = 9000.0\nstructure_kg = 1000.0\nthrust_kN = 250.0\n"
          "burn_s = 100.0\n")
BOOSTER = ("[[stage.boosters]]\ncount = 2\npropellant_kg = 500.0\nstructure_kg = 50.0\n"
           "thrust_kN = 40.0\nburn_s = 50.0\n")
STAGE2 = ("[[stage]]\npropellant_kg = 2000.0\nstructure_kg = 250.0\nisp_s = 320.0\n"
          "mdot_kgs = 10.0\n")
TWO_STAGE = VEHICLE + STAGE1 + STAGE2
WITH_BOOSTER = VEHICLE + STAGE1 + BOOSTER + STAGE2


def write(tmp_path, text, name="staged.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def edit(text, old, new):
    # Each case changes one line of a good file; the line must be there, once.
    assert text.count(old) == 1, old
    return text.replace(old, new)


# ---- good files ------------------------------------------------------------------------------

def test_delta_iii_example_is_betts_vehicle():
    c = load_staged_config(DELTA_III)
    assert isinstance(c, StagedConfig) and c.path == str(DELTA_III)
    v = c.vehicle
    assert v.liftoff_mass_kg == 301454.0  # 4164 + 104380 + 9 × 19290 + 19300
    assert v.payload_kg == 4164.0 and v.reference_area_m2 == 4 * math.pi
    assert v.drag_coefficient == 0.5 and v.n_stages == 2
    core, upper = v.stages
    assert [(g.count, g.ignition_s, g.burnout_s) for g in core.boosters] == [
        (6, 0.0, 75.2), (3, 75.2, 150.4)]
    assert core.engine.thrust_kN == 1083.1 and core.engine.mdot_kgs == 95550.0 / 261.0
    assert core.boosters[0].engine.mdot_kgs == 17010.0 / 75.2
    assert upper.cutoff == "free" and upper.cutoff_s == 690.0 and upper.engine.burn_s == 700.0
    assert upper.engine.isp_s == pytest.approx(110.094 * 700.0 / (16820.0 * G0_KMS2),
                                               rel=1e-14)
    plan = staged_plan(v)
    np.testing.assert_allclose(np.asarray(plan.durations_s(plan.x_nominal)),
                               [75.2, 75.2, 110.6, 690.0], rtol=1e-13)
    assert plan.names == ("cutoff_s[2]",) and plan.stage == (1, 1, 1, 2)
    assert (float(c.planet.mu_km3_s2), float(c.planet.radius_km)) == (3.986012e5, 6378.145)
    assert float(c.planet.rotation_rad_s) == 7.29211585e-5
    assert float(c.planet.atmosphere.rho0_kgm3) == 1.225
    assert float(c.planet.atmosphere.scale_height_km) == 7.2
    assert (c.site.latitude_deg, c.site.longitude_deg, c.site.v0_kms) == (28.5, 0.0, 0.0)
    t = c.target
    assert t.names == ("a_km", "e", "inclination_deg", "raan_deg", "argp_deg")
    assert (t.a_km, t.e, t.inclination_deg, t.raan_deg, t.argp_deg) == (
        24361.14, 0.7308, 28.5, 269.8, 130.5)
    assert c.n_knots == 7


def test_record_is_plain_data_of_every_section():
    c = load_staged_config(DELTA_III)
    r = json.loads(json.dumps(c.record))  # JSON-ready, and unchanged by the trip
    assert r == c.record
    assert r["path"] == str(DELTA_III.resolve())
    assert list(r) == ["path", "vehicle", "stage", "planet", "site", "target", "solver"]
    assert r["stage"][0]["boosters"][1] == {
        "count": 3, "propellant_kg": 17010.0, "structure_kg": 2280.0, "thrust_kN": 628.5,
        "burn_s": 75.2, "engine": r["stage"][0]["boosters"][1]["engine"], "ignition_s": 75.2}
    assert r["stage"][1]["engine"]["mdot_kgs"] == 16820.0 / 700.0
    assert r["stage"][1]["cutoff"] == "free" and r["stage"][1]["cutoff_s"] == 690.0
    assert r["site"]["azimuth_deg"] == 90.0 and r["solver"] == {"n_knots": 7}
    assert r["target"]["e"] == 0.7308


def test_two_stage_file_keeps_the_library_defaults(tmp_path):
    c = load_staged_config(write(tmp_path, TWO_STAGE))
    v = c.vehicle
    assert v.liftoff_mass_kg == 100.0 + 10000.0 + 2250.0
    assert (v.reference_area_m2, v.drag_coefficient) == (1.0, 0.5)  # StagedVehicle's
    s1, s2 = v.stages
    assert s1.engine.mdot_kgs == 90.0 and s1.engine.isp_s == 250.0 / (90.0 * G0_KMS2)
    assert s2.engine.burn_s == 200.0 and s2.engine.thrust_kN == 10.0 * 320.0 * G0_KMS2
    assert s2.cutoff == "burnout" and s2.coast_before_s == 0.0
    plan = staged_plan(v)
    np.testing.assert_allclose(np.asarray(plan.durations_s(plan.x_nominal)), [100.0, 200.0])
    assert c.planet == EARTH
    assert c.site == LaunchSite()
    assert c.target is None and c.record["target"] is None and c.n_knots == 7


def test_four_stage_file_with_boosters_coast_and_free_cutoff(tmp_path):
    text = (VEHICLE + STAGE1 + BOOSTER
            + edit(STAGE2, "mdot_kgs = 10.0\n", "mdot_kgs = 10.0\ncoast_before_s = 30.0\n")
            + "[[stage]]\npropellant_kg = 600.0\nstructure_kg = 80.0\nthrust_kN = 12.0\n"
            "mdot_kgs = 4.0\ncoast_before_s = 0.0\n"
            "[[stage]]\npropellant_kg = 300.0\nstructure_kg = 40.0\nburn_s = 150.0\n"
            "isp_s = 300.0\ncutoff = \"free\"\ncutoff_s = 120.0\n"
            "[site]\nlatitude_deg = -1.0\nlongitude_deg = 136.0\nazimuth_deg = 45.0\n"
            "v0_kms = 0.1\ngamma0_deg = 80.0\naltitude_km = 0.5\n"
            "[planet]\nrotation_rad_s = 0.0\nscale_height_km = 8.0\n"
            "[target]\nrp_km = 6578.0\nra_km = 7000.0\n[solver]\nn_knots = 3\n")
    c = load_staged_config(write(tmp_path, text))
    v = c.vehicle
    assert v.n_stages == 4
    assert v.liftoff_mass_kg == 100.0 + 10000.0 + 2 * 550.0 + 2250.0 + 680.0 + 340.0
    plan = staged_plan(v)
    # Stage 1 with its boosters (2 phases), the coast, stages 2, 3 and 4's free burn.
    np.testing.assert_allclose(np.asarray(plan.durations_s(plan.x_nominal)),
                               [50.0, 50.0, 30.0, 200.0, 150.0, 120.0])
    assert plan.names == ("coast_before_s[2]", "cutoff_s[4]")
    assert plan.coast == (False, False, True, False, False, False)
    assert float(c.planet.rotation_rad_s) == 0.0
    assert float(c.planet.atmosphere.scale_height_km) == 8.0
    assert float(c.planet.mu_km3_s2) == float(EARTH.mu_km3_s2)
    assert (c.site.latitude_deg, c.site.altitude_km, c.site.gamma0_deg) == (-1.0, 0.5, 80.0)
    assert c.target.names == ("rp_km", "ra_km") and c.n_knots == 3


def test_catalogue_motors_give_the_engines(tmp_path):
    cat = load_catalogue()
    text = (VEHICLE + '[[stage]]\npropellant_kg = 9000.0\nstructure_kg = 1000.0\n'
            'motor = "1d"\n'  # codes are looked up whatever their case
            '[[stage.boosters]]\ncount = 2\npropellant_kg = 100.0\nstructure_kg = 20.0\n'
            'motor = "2B"\n' + STAGE2)
    c = load_staged_config(write(tmp_path, text))
    s1 = c.vehicle.stages[0]
    assert (s1.engine.isp_s, s1.engine.mdot_kgs) == (cat["1D"].isp_s, cat["1D"].mdot_kgs)
    assert (s1.engine.isp_s, s1.engine.mdot_kgs) == (263.0, 380.228)
    assert s1.engine.burn_s == 9000.0 / 380.228
    assert s1.engine.thrust_kN == pytest.approx(cat["1D"].thrust_kN, rel=1e-14)
    group = s1.boosters[0]
    assert group.engine.mdot_kgs == cat["2B"].mdot_kgs
    assert group.engine.burn_s == 100.0 / cat["2B"].mdot_kgs
    assert c.record["stage"][0]["motor"] == "1D"
    assert "thrust_kN" not in c.record["stage"][0]
    assert c.record["stage"][0]["boosters"][0]["motor"] == "2B"


# ---- bad files -------------------------------------------------------------------------------

SEVEN = VEHICLE + STAGE1 + STAGE2 * 6
BAD = {
    "empty_stage": (VEHICLE + STAGE1 + "[[stage]]\n",
                    "[stage 2] is empty; give propellant_kg, structure_kg and an engine (two "
                    "of thrust_kN, isp_s, mdot_kgs and burn_s, or motor = a code of the "
                    "packaged catalogue)"),
    "empty_booster": (VEHICLE + STAGE1 + "[[stage.boosters]]\n" + STAGE2,
                      "[stage 1 boosters 1] is empty; give count, propellant_kg"),
    "booster_outlives_stage": (edit(WITH_BOOSTER, "burn_s = 50.0", "burn_s = 150.0"),
                               "[stage 1 boosters 1] burns out at 150 s, after its stage's end "
                               "at 100 s; valid range of its burnout: (0, 100] s"),
    "second_booster_outlives_stage": (
        VEHICLE + STAGE1 + BOOSTER + edit(BOOSTER, "burn_s = 50.0",
                                          "burn_s = 50.0\nignition_s = 60.0") + STAGE2,
        "[stage 1 boosters 2] burns out at 110 s, after its stage's end at 100 s"),
    "seven_stages": (SEVEN, "[stage 7] is one stage too many: the file has 7 [[stage]] "
                            "tables; valid range [1, 6]"),
    "negative_count": (edit(WITH_BOOSTER, "count = 2", "count = -1"),
                       "[stage 1 boosters 1] count = -1.0 is outside the valid range [1, 64]"),
    "fractional_count": (edit(WITH_BOOSTER, "count = 2", "count = 2.5"),
                         "[stage 1 boosters 1] count = 2.5 is not a whole number; valid range "
                         "[1, 64]"),
    "float_count": (edit(WITH_BOOSTER, "count = 2", "count = 2.0"),
                    "[stage 1 boosters 1] count = 2.0 is not a whole number"),
    "string_count": (edit(WITH_BOOSTER, "count = 2", 'count = "2"'),
                     '[stage 1 boosters 1] count = "2" is not a number; valid range [1, 64]'),
    "free_cutoff_on_motor": (
        VEHICLE + '[[stage]]\npropellant_kg = 9000.0\nstructure_kg = 1000.0\nmotor = "1D"\n'
        'cutoff = "free"\ncutoff_s = 10.0\n',
        "[stage 1] cutoff = 'free' needs a liquid engine; motor = \"1D\" is a solid motor, "
        "which burns to depletion"),
    "unknown_stage_key": (edit(TWO_STAGE, "propellant_kg = 2000.0", "propelant_kg = 2000.0"),
                          "unknown key [stage 2] propelant_kg = 2000.0 (did you mean "
                          "propellant_kg?); valid keys: propellant_kg, structure_kg"),
    "unknown_booster_key": (edit(WITH_BOOSTER, "count = 2", "count = 2\nignition = 0.0"),
                            "unknown key [stage 1 boosters 1] ignition = 0.0 (did you mean "
                            "ignition_s?)"),
    "string_propellant": (edit(TWO_STAGE, "propellant_kg = 2000.0", 'propellant_kg = "lots"'),
                          '[stage 2] propellant_kg = "lots" is not a number; valid range '
                          "(0, inf)"),
    "infinite_propellant": (edit(TWO_STAGE, "propellant_kg = 2000.0", "propellant_kg = inf"),
                            "[stage 2] propellant_kg = inf is not finite; valid range (0, inf)"),
    "boolean_thrust": (edit(TWO_STAGE, "thrust_kN = 250.0", "thrust_kN = true"),
                       "[stage 1] thrust_kN = true is not a number; valid range (0, inf)"),
    "number_cutoff": (edit(TWO_STAGE, "mdot_kgs = 10.0", "mdot_kgs = 10.0\ncutoff = 1"),
                      '[stage 2] cutoff = 1 is not a string; valid: "burnout" | "free"'),
    "unknown_cutoff": (edit(TWO_STAGE, "mdot_kgs = 10.0", 'mdot_kgs = 10.0\ncutoff = "late"'),
                       "[stage 2] cutoff = 'late' is not one of ('burnout', 'free')"),
    "negative_propellant": (edit(TWO_STAGE, "propellant_kg = 2000.0", "propellant_kg = -5.0"),
                            "[stage 2] propellant_kg = -5.0 is outside the valid range "
                            "(0, inf)"),
    "negative_booster_structure": (edit(WITH_BOOSTER, "structure_kg = 50.0",
                                        "structure_kg = -50.0"),
                                   "[stage 1 boosters 1] structure_kg = -50.0 is outside the "
                                   "valid range [0, inf)"),
    "one_engine_number": (edit(TWO_STAGE, "isp_s = 320.0\n", ""),
                          "[stage 2] gives ['mdot_kgs']; give exactly two of thrust_kN, isp_s, "
                          "mdot_kgs and burn_s"),
    "no_engine": (edit(edit(TWO_STAGE, "isp_s = 320.0\n", ""), "mdot_kgs = 10.0\n", ""),
                  "[stage 2] gives no engine; give exactly two of thrust_kN"),
    "three_engine_numbers": (edit(TWO_STAGE, "mdot_kgs = 10.0", "mdot_kgs = 10.0\nburn_s = 1.0"),
                             "[stage 2] gives ['burn_s', 'isp_s', 'mdot_kgs']; give exactly "
                             "two of"),
    "booster_one_engine_number": (edit(WITH_BOOSTER, "thrust_kN = 40.0\n", ""),
                                  "[stage 1 boosters 1] gives ['burn_s']; give exactly two of"),
    "motor_and_thrust": (VEHICLE + '[[stage]]\npropellant_kg = 9000.0\nstructure_kg = 1000.0\n'
                         'motor = "1D"\nthrust_kN = 5.0\n',
                         '[stage 1] motor = "1D" gives the engine, and so does thrust_kN; give '
                         "the motor or two of"),
    "unknown_motor": (VEHICLE + '[[stage]]\npropellant_kg = 9000.0\nstructure_kg = 1000.0\n'
                      'motor = "9Z"\n',
                      '[stage 1] motor = "9Z" is not a code of the packaged catalogue; valid '
                      "codes: 1A, 1B,"),
    "number_motor": (edit(WITH_BOOSTER, "thrust_kN = 40.0\nburn_s = 50.0", "motor = 1"),
                     '[stage 1 boosters 1] motor = 1 is not a string; valid: a code of the '
                     'packaged catalogue, e.g. "1D"'),
    "cutoff_s_without_free": (edit(TWO_STAGE, "mdot_kgs = 10.0", "mdot_kgs = 10.0\n"
                                   "cutoff_s = 100.0"),
                              "[stage 2] cutoff_s = 100.0 needs cutoff = 'free'"),
    "cutoff_s_after_burnout": (edit(TWO_STAGE, "mdot_kgs = 10.0", 'mdot_kgs = 10.0\n'
                                    'cutoff = "free"\ncutoff_s = 300.0'),
                               "[stage 2] cutoff_s = 300 is outside the valid range (0, 200]"),
    "coast_on_stage_1": (edit(TWO_STAGE, "burn_s = 100.0", "burn_s = 100.0\n"
                              "coast_before_s = 5.0"),
                         "[stage 1] coast_before_s = 5; stage 1 ignites at liftoff, valid "
                         "range [0, 0]"),
    "negative_coast": (edit(TWO_STAGE, "mdot_kgs = 10.0", "mdot_kgs = 10.0\n"
                            "coast_before_s = -5.0"),
                       "[stage 2] coast_before_s = -5.0 is outside the valid range [0, inf)"),
    "missing_structure": (edit(TWO_STAGE, "structure_kg = 250.0\n", ""),
                          "[stage 2] structure_kg is missing; every stage needs propellant_kg "
                          "and structure_kg"),
    "missing_count": (edit(WITH_BOOSTER, "count = 2\n", ""),
                      "[stage 1 boosters 1] count is missing; a booster group needs count, "
                      "propellant_kg and structure_kg"),
    "boosters_not_tables": (edit(TWO_STAGE, "burn_s = 100.0", "burn_s = 100.0\nboosters = 3"),
                            "[stage 1] boosters = 3 is not an array of tables"),
    "study_mass_key": (edit(TWO_STAGE, "payload_kg = 100.0", "payload_kg = 100.0\n"
                            "total_mass_kg = 13000"),
                       "[vehicle] total_mass_kg = 13000 belongs to the study's three-stage "
                       "vehicle; this file has [[stage]] tables, so the stages give the masses"),
    "study_shares_key": (edit(TWO_STAGE, "payload_kg = 100.0", "stage_shares = [0.5, 0.5]"),
                         "[vehicle] stage_shares = [0.5, 0.5] belongs to the study's"),
    "missing_payload": (STAGE1, "[vehicle] payload_kg is missing; a staged vehicle needs its "
                                "payload, kg, valid range (0, inf)"),
    "negative_payload": (edit(TWO_STAGE, "payload_kg = 100.0", "payload_kg = -1.0"),
                         "[vehicle] payload_kg = -1.0 is outside the valid range (0, inf)"),
    "unknown_vehicle_key": (edit(TWO_STAGE, "payload_kg = 100.0", "payload_kg = 100.0\n"
                                 "drag_coeficient = 0.3"),
                            "unknown key [vehicle] drag_coeficient = 0.3 (did you mean "
                            "drag_coefficient?)"),
    "no_stages": (VEHICLE, "no [[stage]] table; a staged vehicle has 1 to 6 [[stage]] tables"),
    "stage_as_one_table": (VEHICLE + "[stage]\npropellant_kg = 1.0\n",
                           "[stage] is one table; write each stage as [[stage]]"),
    "stage_as_key": ("stage = 3\n" + VEHICLE, "stage = 3 is not an array of tables"),
    "negative_radius": (TWO_STAGE + "[planet]\nradius_km = -1.0\n",
                        "[planet] radius_km = -1.0 is outside the valid range (0, inf)"),
    "zero_density": (TWO_STAGE + "[planet]\nrho0_kgm3 = 0.0\n",
                     "[planet] rho0_kgm3 = 0.0 is outside the valid range (0, inf)"),
    "unknown_planet_key": (TWO_STAGE + "[planet]\nradius = 6000.0\n",
                           "unknown key [planet] radius = 6000.0 (did you mean radius_km?)"),
    "latitude_out_of_range": (TWO_STAGE + "[site]\nlatitude_deg = 100.0\n",
                              "[site] latitude_deg = 100.0 is outside the valid range "
                              "[-90, 90]"),
    "negative_speed": (TWO_STAGE + "[site]\nv0_kms = -1.0\n",
                       "[site] v0_kms = -1.0 is outside the valid range [0, inf)"),
    "string_altitude": (TWO_STAGE + '[site]\naltitude_km = "high"\n',
                        '[site] altitude_km = "high" is not a number; valid range [0, inf)'),
    "eccentricity_out_of_range": (TWO_STAGE + "[target]\ne = 1.2\n",
                                  "[target] e = 1.2 is outside the valid range [0, 1)"),
    "empty_target": (TWO_STAGE + "[target]\n",
                     "[target] constrains nothing; give at least one of a_km, e"),
    "unknown_target_key": (TWO_STAGE + "[target]\ninclination = 28.5\n",
                           "unknown key [target] inclination = 28.5 (did you mean "
                           "inclination_deg?)"),
    "one_knot": (TWO_STAGE + "[solver]\nn_knots = 1\n",
                 "[solver] n_knots = 1 is outside the valid range: an integer >= 2"),
    "fractional_knots": (TWO_STAGE + "[solver]\nn_knots = 2.5\n",
                         "[solver] n_knots = 2.5 is outside the valid range: an integer >= 2"),
    "unknown_solver_key": (TWO_STAGE + "[solver]\nknots = 5\n",
                           "unknown key [solver] knots = 5 (did you mean n_knots?)"),
    "study_section": (TWO_STAGE + "[scenario]\nv0_kms = 0.1\n",
                      "[scenario] belongs to the study's three-stage configuration "
                      "(load_config), not to a staged vehicle's"),
    "unknown_section": (TWO_STAGE + "[planets]\nradius_km = 6000.0\n",
                        "unknown section [planets] (did you mean planet?)"),
    "key_outside_sections": ("payload_kg = 1.0\n" + TWO_STAGE,
                             "unknown key payload_kg = 1.0 outside any section"),
    "section_as_key": ("planet = 3\n" + TWO_STAGE,
                       "planet = 3 is not a section; write it as [planet]"),
    "syntax_error": (TWO_STAGE + "[site\n", "line 13, column 6: not valid TOML (Expected ']'"),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_files_are_one_line_naming_the_field(tmp_path, case):
    text, expected = BAD[case]
    path = write(tmp_path, text)
    with pytest.raises(ValueError) as info:
        load_staged_config(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: "), msg
    assert msg.removeprefix(f"{path}: ").startswith(expected), msg


def test_target_keys_are_the_element_names(tmp_path):
    path = write(tmp_path, TWO_STAGE + "[target]\nperiod_s = 1.0\n")
    with pytest.raises(ValueError) as info:
        load_staged_config(path)
    assert str(info.value).endswith(f"valid keys: {', '.join(ELEMENT_NAMES)}")


def test_an_unreadable_file_is_one_line(tmp_path):
    path = tmp_path / "absent.toml"
    with pytest.raises(ValueError, match=r"absent\.toml: cannot read the configuration"):
        load_staged_config(path)


def test_study_loader_refuses_a_staged_file():
    with pytest.raises(ValueError) as info:
        load_config(DELTA_III)
    assert str(info.value) == (
        f"{DELTA_III}: [[stage]] tables describe a staged vehicle, which the study's "
        "three-stage commands do not fly; load it with load_staged_config (docs/model.md, "
        '"Planet and staged vehicles")')


MOTOR_FILE = Path(__file__).resolve().parent.parent / "examples" / "motors" / "stage2_curve.eng"


def test_a_stage_flies_a_motor_file(tmp_path):
    """`motor = "FILE.eng"`: the stage's propellant and thrust come from the file, flown as
    it burns; the flight's final mass is the plan's, and the file's burn time bounds it."""
    import jax

    from ascent_jax.flight import StagedDesign, fly_staged
    from ascent_jax.model import Attitude
    from ascent_jax.model.motors import load_motor

    path = tmp_path / "curve.toml"
    path.write_text(f"""
[vehicle]
payload_kg = 50.0
[site]
latitude_deg = 0.0
[[stage]]
propellant_kg = 9318.4
structure_kg = 2329.6
isp_s = 250.0
mdot_kgs = 380.0
[[stage]]
structure_kg = 192.0
motor = "{MOTOR_FILE}"
coast_before_s = 30.0
""")
    cfg = load_staged_config(path)
    stage = cfg.vehicle.stages[1]
    table = load_motor(MOTOR_FILE).table()
    assert stage.motor is not None
    assert stage.propellant_kg == pytest.approx(float(table.propellant_kg), rel=1e-12)
    assert stage.engine.burn_s == pytest.approx(float(table.t_s[-1]), rel=1e-12)
    plan = staged_plan(cfg.vehicle)
    attitude = Attitude.constant(plan.n_phases, 3, 60.0, 90.0)
    flight = jax.jit(lambda d: fly_staged(cfg.vehicle, d, site=cfg.site, planet=cfg.planet))(
        StagedDesign(attitude=attitude))
    assert int(flight.status) == 0
    assert float(flight.final_mass_kg) == pytest.approx(
        float(plan.final_mass_kg(plan.x_nominal)), rel=1e-9)
    assert cfg.record["stage"][1]["motor"] == str(MOTOR_FILE)


def test_a_free_cutoff_on_a_motor_file_is_refused(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(f"""
[vehicle]
payload_kg = 50.0
[[stage]]
structure_kg = 192.0
motor = "{MOTOR_FILE}"
cutoff = "free"
""")
    with pytest.raises(ValueError) as info:
        load_staged_config(path)
    message = str(info.value)
    assert "[stage 1] cutoff = 'free' needs a liquid engine" in message
    assert "\n" not in message


def test_a_booster_motor_file_is_refused(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(f"""
[vehicle]
payload_kg = 50.0
[[stage]]
propellant_kg = 1000.0
structure_kg = 100.0
isp_s = 250.0
mdot_kgs = 10.0
[[stage.boosters]]
count = 2
propellant_kg = 100.0
structure_kg = 10.0
motor = "{MOTOR_FILE}"
""")
    with pytest.raises(ValueError) as info:
        load_staged_config(path)
    assert "[stage 1 boosters 1] motor =" in str(info.value)
    assert "boosters burn at constant thrust" in str(info.value)
    assert "\n" not in str(info.value)
