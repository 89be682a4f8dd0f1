"""Bad input anywhere a user can reach gets a ValueError that names the field, and on the command
line exit status 2 with one line; never another exception type, never a run that goes on.

Property-based: hypothesis draws bad values (non-finite, out of range, wrong type, wrong shape)
for every field of the public constructors and entry points.
"""

import contextlib
import io
import math

import hypothesis.strategies as st
import numpy as np
import pytest
from hypothesis import given, settings

import ascent_jax as aj
from ascent_jax.cli import main as cli_main

SETTINGS = settings(max_examples=40, deadline=None, derandomize=True)

non_finite = st.sampled_from([math.nan, math.inf, -math.inf])
not_a_number = st.sampled_from(["abc", None, b"x", True, object(), {"a": 1}])


def negative(strict=True):
    top = -1e-300 if strict else -1e-12
    return st.floats(min_value=-1e12, max_value=top, allow_nan=False)


def bad_positive():
    """Bad for a field that must be > 0: ≤ 0, non-finite or not a number."""
    return st.one_of(non_finite, not_a_number, negative(), st.just(0.0))


def bad_nonnegative():
    return st.one_of(non_finite, not_a_number, negative())


def assert_names(err, field):
    assert field in str(err.value), (field, str(err.value))
    assert "\n" not in str(err.value)


DESIGN = dict(isp_s=[263.0, 230.0, 260.0], mdot_kgs=[380.228, 625.961, 120.0],
              coast_s=[0.0, 0.0])


# ---- model constructors -------------------------------------------------------------------


@SETTINGS
@given(field=st.sampled_from(["isp_s", "mdot_kgs"]), value=bad_positive(), k=st.integers(0, 2))
def test_design_refuses_bad_motor_values(field, value, k):
    kw = {name: list(v) for name, v in DESIGN.items()}
    kw[field][k] = value
    with pytest.raises(ValueError) as err:
        aj.Design(**kw)
    assert_names(err, field)


@SETTINGS
@given(value=bad_nonnegative(), k=st.integers(0, 1))
def test_design_refuses_bad_coasts(value, k):
    coast = [0.0, 0.0]
    coast[k] = value
    with pytest.raises(ValueError) as err:
        aj.Design(DESIGN["isp_s"], DESIGN["mdot_kgs"], coast)
    assert_names(err, "coast_s")


@SETTINGS
@given(n=st.integers(2, 5), m=st.integers(6, 9))
def test_design_refuses_mismatched_batch_shapes(n, m):
    with pytest.raises(ValueError) as err:
        aj.Design(np.full((n, 3), 250.0), np.full((m, 3), 300.0), np.zeros((n, 2)))
    assert_names(err, "mdot_kgs")
    assert "isp_s" in str(err.value)


@SETTINGS
@given(shape=st.sampled_from([(2,), (4,), (3, 2), ()]))
def test_design_refuses_wrong_shapes(shape):
    with pytest.raises(ValueError) as err:
        aj.Design(np.full(shape, 250.0), DESIGN["mdot_kgs"])
    assert_names(err, "isp_s")


@SETTINGS
@given(field=st.sampled_from(["payload_kg", "total_mass_kg"]), value=bad_positive())
def test_vehicle_from_shares_refuses_bad_masses(field, value):
    with pytest.raises(ValueError) as err:
        aj.Vehicle.from_shares(**{field: value}, warn=False)
    assert_names(err, field)


@SETTINGS
@given(field=st.sampled_from(["reference_area_m2", "drag_coefficient"]),
       value=bad_nonnegative())
def test_vehicle_refuses_bad_aerodynamics(field, value):
    v = aj.Vehicle.from_shares(warn=False)
    with pytest.raises(ValueError) as err:
        aj.Vehicle(v.propellant_kg, v.structure_kg, 50.0, **{field: value})
    assert_names(err, field)


@SETTINGS
@given(field=st.sampled_from(["propellant_kg", "structure_kg"]), k=st.integers(0, 2),
       value=st.one_of(non_finite, negative(), not_a_number))
def test_vehicle_refuses_bad_stage_masses(field, k, value):
    v = aj.Vehicle.from_shares(warn=False)
    masses = dict(propellant_kg=list(np.asarray(v.propellant_kg)),
                  structure_kg=list(np.asarray(v.structure_kg)))
    masses[field][k] = value
    with pytest.raises(ValueError) as err:
        aj.Vehicle(masses["propellant_kg"], masses["structure_kg"], 50.0)
    assert_names(err, field)


SCENARIO_BAD = {
    "v0_kms": bad_positive(),
    "t_final_s": bad_nonnegative(),
    "density_scale": bad_nonnegative(),
    "mu_km3_s2": bad_nonnegative(),
    "gamma0_deg": st.one_of(non_finite, not_a_number, st.floats(90.000001, 1e6),
                            st.floats(-1e6, -90.000001)),
    "r0_km": st.one_of(non_finite, not_a_number, st.floats(-1e6, aj.R_EARTH_KM - 1e-6)),
}


@SETTINGS
@given(data=st.data(), field=st.sampled_from(sorted(SCENARIO_BAD)))
def test_scenario_refuses_bad_values(data, field):
    value = data.draw(SCENARIO_BAD[field])
    with pytest.raises(ValueError) as err:
        aj.Scenario(**{field: value})
    assert_names(err, field)


@SETTINGS
@given(field=st.sampled_from(["rho0_kgm3", "scale_height_km"]), value=bad_positive())
def test_atmosphere_refuses_bad_values(field, value):
    with pytest.raises(ValueError) as err:
        aj.ExponentialAtmosphere(**{field: value})
    assert_names(err, field)


@SETTINGS
@given(rp=st.one_of(non_finite, not_a_number, st.floats(-1e4, aj.R_EARTH_KM)))
def test_orbit_target_refuses_a_perigee_at_or_below_the_surface(rp):
    with pytest.raises(ValueError) as err:
        aj.OrbitTarget(rp, 7000.0)
    assert_names(err, "rp_km")


def test_orbit_target_below_the_surface():
    with pytest.raises(ValueError, match="rp_km"):
        aj.OrbitTarget(6000.0, 6100.0)


# ---- entry points: refused before any work ------------------------------------------------


FLY_BAD = {"rtol": bad_positive(), "atol": bad_positive(),
           "max_steps": st.one_of(st.integers(-5, 0), st.just(1.5), not_a_number),
           "n_save": st.one_of(st.integers(-5, -1), st.just(2.5)),
           "n_peak": st.one_of(st.integers(-5, -1), st.sampled_from([1, 2]), st.just(3.5))}


@SETTINGS
@given(data=st.data(), field=st.sampled_from(sorted(FLY_BAD)))
def test_fly_refuses_bad_options(data, field):
    value = data.draw(FLY_BAD[field])
    with pytest.raises(ValueError) as err:
        aj.fly(aj.Design(**DESIGN), **{field: value})
    assert_names(err, field)


SWEEP_BAD = {"rtol": bad_positive(), "atol": bad_positive(),
             "chunk_size": st.one_of(st.integers(-5, 0), st.just(2.5), not_a_number),
             "max_steps": st.one_of(st.integers(-5, 0), st.just(7.5)),
             "straggler_div": st.one_of(st.integers(-5, 0), st.just(1.5)),
             "first_cap": st.integers(-5, 0),
             "coast1_s": st.one_of(non_finite, negative(), st.just([])),
             "devices": st.just([])}


@SETTINGS
@given(data=st.data(), field=st.sampled_from(sorted(SWEEP_BAD)))
def test_sweep_refuses_bad_options(data, field):
    value = data.draw(SWEEP_BAD[field])
    with pytest.raises(ValueError) as err:
        aj.sweep(**{field: value}, stage1=["1D"], stage2=["2B"], stage3=["3C"])
    assert_names(err, field)


def test_sweep_refuses_a_catalogue_without_a_stage(tmp_path):
    text = open(aj.model._catalogue._default_path(), encoding="utf-8").read().splitlines()
    kept = [line for line in text if not line.startswith("3")]
    path = tmp_path / "no_stage3.csv"
    path.write_text("\n".join(kept) + "\n")
    with pytest.raises(ValueError, match="stage-3"):
        aj.sweep(coast1_s=[0.0], catalogue=aj.load_catalogue(path))


BVP_BAD = {"tf_s": bad_positive(), "v0_kms": bad_positive(),
           "n_segments": st.one_of(st.integers(-3, 0), st.just(2.5)),
           "rtol": bad_positive(), "tol": bad_positive(),
           "max_steps": st.integers(-3, 0), "max_steps_ode": st.integers(-3, 0),
           "node_power": bad_positive(), "R": bad_positive(),
           "method": st.sampled_from(["bfgs", "", "NEWTON"])}


@SETTINGS
@given(data=st.data(), field=st.sampled_from(sorted(BVP_BAD)))
def test_solve_reference_refuses_bad_options(data, field):
    value = data.draw(BVP_BAD[field])
    kw = {field: value}
    tf = kw.pop("tf_s", 400.0)
    with pytest.raises(ValueError) as err:
        aj.solve_reference(tf, **kw)
    assert_names(err, field)


@SETTINGS
@given(value=st.one_of(non_finite, not_a_number, st.floats(-1e3, 0.0), st.floats(90.0, 1e3)))
def test_solve_reference_for_gamma0_refuses_bad_angles(value):
    with pytest.raises(ValueError) as err:
        aj.solve_reference_for_gamma0(value)
    assert_names(err, "gamma0_deg")


OPT_BAD = {"max_iter": st.one_of(st.integers(-5, -1), st.just(1.5)),
           "rtol": bad_positive(), "learning_rate": bad_positive(),
           "tol_km": bad_nonnegative(), "method": st.sampled_from(["sgd", "LBFGS"])}


@SETTINGS
@given(data=st.data(), field=st.sampled_from(sorted(OPT_BAD)))
def test_optimize_design_refuses_bad_options_at_once(data, field):
    value = data.draw(OPT_BAD[field])
    with pytest.raises(ValueError) as err:
        aj.optimize_design(aj.Design(**DESIGN), progress=False, **{field: value})
    assert_names(err, field)


# ---- catalogue files ----------------------------------------------------------------------


def test_catalogue_with_a_byte_order_mark_loads(tmp_path):
    text = open(aj.model._catalogue._default_path(), encoding="utf-8").read()
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert aj.load_catalogue(path).codes == aj.load_catalogue().codes


@pytest.mark.parametrize("payload", [bytes(range(256)) * 4, b"\x00\x01\x02PK\x03\x04",
                                     "código,étage\n".encode("latin-1")])
def test_binary_or_undecodable_catalogue_is_one_line_naming_the_file(tmp_path, payload):
    path = tmp_path / "motors.bin"
    path.write_bytes(payload)
    with pytest.raises(ValueError) as err:
        aj.load_catalogue(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


# ---- the command line ---------------------------------------------------------------------


CLI_BAD = [
    (["fly", "--motors", "1D", "2B", "3C", "--coast1"], "--coast1"),
    (["fly", "--motors", "1D", "2B", "3C", "--coast2"], "--coast2"),
    (["fly", "--motors", "1D", "2B", "3C", "--t-final"], "--t-final"),
    (["reference", "--gamma0"], "--gamma0"),
    (["reference", "--v0"], "--v0"),
    (["reference", "--tf"], "--tf"),
    (["sweep", "--stage1", "1D", "--stage2", "2B", "--stage3", "3C", "--rtol"], "--rtol"),
    (["dispersion", "--motors", "1D", "2B", "3C", "--rtol"], "--rtol"),
]


@SETTINGS
@given(case=st.sampled_from(CLI_BAD),
       value=st.one_of(non_finite, st.floats(-1e9, -1e-9), st.just(0.0)))
def test_cli_bad_numbers_exit_2_with_one_line(case, value, tmp_path_factory):
    argv, flag = case
    if flag in ("--coast1", "--coast2", "--t-final") and value == 0.0:
        value = -1.0  # zero is a valid coast or end time
    out = ["--out", str(tmp_path_factory.mktemp("o"))] if argv[0] in ("sweep",
                                                                       "dispersion") else []
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr):
        try:
            rc = cli_main([*argv[:-1], f"{argv[-1]}={value!r}", *out])
        except SystemExit as exit_:  # argparse's own refusals
            rc = exit_.code
    err = stderr.getvalue().strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and flag in err[0], err


@pytest.mark.parametrize("argv, needle", [
    (["fly", "--motors", "1d", "2x", "3q"], "--motors[2] = '2x'"),
    (["sweep", "--out", "/proc/ascent_jax_cannot_write_here"], "--out"),
])
def test_cli_other_bad_input(argv, needle, capsys):
    assert cli_main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
