"""Stages that burn motor tables (docs/model.md, "Motors in flight"): a thrust curve and a grain
flown by `fly`, against an independent scipy integration of the same 3-D equations with the
tables' thrust (less the ambient pressure thrust) knot interval by knot interval; a stage's
two-knot table against its constant thrust; and the gradient of the final state with respect
to a grain's core diameter against finite differences."""

import json
from pathlib import Path

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.model import OMEGA_EARTH_RAD_S
from ascent_jax.model import motors as M

from .scipy_site import describe, fly_site

VEHICLE = aj.Vehicle.from_shares(warn=False)
PROP = M.Propellant(density_kgm3=1700.0, a=5.0e-5, n=0.35, k=1.2, T_K=3000.0, M_gmol=24.0)
# Stage 2's 768 kg as a thrust curve that peaks early, and stage 3 as one BATES grain of the
# vehicle's 0.5 m with about its 113.6 kg.
CURVE = M.ThrustCurve(t_s=[0.0, 0.1, 0.8, 1.3, 1.4],
                      thrust_N=[0.0, 1.6e6, 1.5e6, 1.2e6, 0.0], propellant_kg=768.0)


def grain(core_m=0.2):
    return M.GrainMotor((M.BatesGrain(0.5, 0.405, core_m, "Neither"),), PROP,
                        M.Nozzle(throat_m=0.05, exit_m=0.15, efficiency=0.95,
                                 divergence_deg=12.0, throat_length_m=0.01))


def design(core_m=0.2):
    return aj.Design.from_motors(["1D", CURVE, grain(core_m)], coast1_s=214.0)


def _numpy(table):
    return {k: np.asarray(getattr(table, k)) for k in
            (*M.KNOT_FIELDS, "exit_area_m2", "propellant_kg", "cubic")}


@pytest.mark.parametrize("omega", [0.0, OMEGA_EARTH_RAD_S], ids=["planar", "turning"])
def test_motor_stages_agree_with_an_independent_scipy_integration(omega):
    d = design()
    scenario = aj.Scenario(latitude_deg=-1.0, longitude_deg=136.0, earth_rotation_rad_s=omega)
    f = aj.fly(d, VEHICLE, scenario, rtol=1e-12, atol=1e-12)
    t, r, v, m, status = fly_site(
        np.asarray(d.isp_s), np.asarray(d.mdot_kgs), np.asarray(d.coast_s),
        np.asarray(VEHICLE.propellant_kg), np.asarray(VEHICLE.structure_kg),
        float(VEHICLE.payload_kg), lat_deg=-1.0, lon_deg=136.0, az_deg=90.0, omega=omega,
        tables=[None] + [_numpy(tab) for tab in d.motors[1:]])
    assert status == aj.status_name(f.status) == "ok"
    rn, vn, gamma, lat, lon, inc = describe(t, r, v, omega)
    np.testing.assert_allclose([float(f.t_s), float(f.final.r_km), float(f.final.V_kms)],
                               [t, rn, vn], rtol=1e-9)
    np.testing.assert_allclose([float(f.final.gamma_rad), float(f.final.latitude_rad),
                                float(f.final.longitude_rad)], [gamma, lat, lon], atol=1e-9)
    # The mass integrates a mass flow with kinks at the knots (diffrax steps across them, scipy
    # stops at each): 1e-9, not the 1e-12 of a constant flow.
    np.testing.assert_allclose(float(f.final.m_kg), m, rtol=1e-9)


def test_two_knot_tables_fly_as_the_constant_thrust_stages():
    d = aj.Design.from_catalogue(["1D", "2B", "3C"], coast1_s=214.0)
    tables = [M.ConstantMotor(d.isp_s[i], d.mdot_kgs[i], VEHICLE.propellant_kg[i]).table()
              for i in range(3)]
    want = aj.fly(d, VEHICLE)
    for motors in (tables, [None, tables[1], None]):
        got = aj.fly(aj.Design(d.isp_s, d.mdot_kgs, d.coast_s, motors=motors), VEHICLE)
        assert int(got.status) == int(want.status)
        np.testing.assert_allclose(got.final.to_array(), want.final.to_array(), rtol=1e-12)
        np.testing.assert_allclose(got.phase_end_t_s, want.phase_end_t_s, rtol=1e-14)


def test_a_motor_stage_carries_its_own_propellant_and_drops_its_sliver():
    d = design()
    f = aj.fly(d, VEHICLE)
    g = d.motors[2]
    m0 = float(VEHICLE.liftoff_mass_kg) - 768.0 - 113.6 + 768.0 + float(g.propellant_kg)
    burnt = [9318.4, 768.0, float(M.expended_mass(g))]
    ends = np.asarray(f.phase_end.m_kg)
    drops = np.asarray(VEHICLE.structure_kg) + [0.0, 0.0, float(g.propellant_kg) - burnt[2]]
    # Burnout masses: liftoff mass less the propellant burnt and the stages dropped before.
    want = m0 - np.cumsum(burnt) - np.concatenate([[0.0], np.cumsum(drops)[:-1]])
    np.testing.assert_allclose(ends[[0, 2, 4]], want, rtol=1e-12)


@pytest.mark.slow
def test_final_state_gradient_in_the_core_diameter_matches_finite_differences():
    """d(final r, V)/d(core) through the grain's ballistics and the flight, forward mode,
    against central differences of step 1e-5 m (Richardson from h and h/2), 1e-5 relative."""
    def final(core):
        d = aj.Design.from_motors(
            ["1D", CURVE, eqx.tree_at(lambda m: m.grains[0].core_diameter_m, grain(), core)
             .table(adjoint=diffrax.ForwardMode())], coast1_s=214.0)
        f = aj.fly(d, VEHICLE, adjoint=diffrax.ForwardMode(), n_peak=0)
        return jnp.stack([f.final.r_km, f.final.V_kms])

    run = jax.jit(final)
    x0, h = 0.2, 1e-5
    jac = np.asarray(jax.jit(jax.jacfwd(final))(x0))

    def central(step):
        return (np.asarray(run(x0 + step)) - np.asarray(run(x0 - step))) / (2 * step)

    fd = (4 * central(h / 2) - central(h)) / 3
    assert np.all(np.abs(fd) > 0)
    np.testing.assert_allclose(jac, fd, rtol=1e-5)


def test_ambient_pressure_of_each_atmosphere():
    h = jnp.array([0.0, 5.0, 30.0])
    expo = aj.ExponentialAtmosphere()
    np.testing.assert_allclose(aj.model.ambient_pressure_Pa(expo, h),
                               101325.0 * np.exp(-np.asarray(h) / 7.2), rtol=1e-14)
    us76 = aj.USStandardAtmosphere1976()
    # The 1976 table: 101,325 Pa at 0 km, 54,048 Pa at 5 km, 1,197.0 Pa at 30 km.
    np.testing.assert_allclose(aj.model.ambient_pressure_Pa(us76, h),
                               [101325.0, 54048.0, 1197.0], rtol=2e-4)


@pytest.mark.parametrize("motors, needle", [
    (["1D", "2B"], "expected 3"),
    (["1D", 5.0, "3C"], "motors[1] = float is not a motor"),
])
def test_bad_motor_lists_are_one_line_errors(motors, needle):
    with pytest.raises(ValueError, match=needle.replace("[", r"\[").replace("]", r"\]")):
        aj.Design.from_motors(motors)


EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "motors"


def test_fly_cli_takes_motor_files_for_stages(capsys):
    from ascent_jax.cli import main

    files = [str(EXAMPLES / "stage2_curve.eng"), str(EXAMPLES / "stage3_bates.toml")]
    assert main(["fly", "--motors", "1D", *files, "--coast1", "214", "--json",
                 "--no-cache"]) == 0
    record = json.loads(capsys.readouterr().out)
    curve, motor = M.load_motor(files[0]), M.load_motor(files[1])
    want = aj.fly(aj.Design.from_motors(["1D", curve, motor], coast1_s=214.0), VEHICLE)
    assert record["status"] == "ok"
    assert record["r_km"] == pytest.approx(float(want.final.r_km), rel=1e-12)
    assert record["V_kms"] == pytest.approx(float(want.final.V_kms), rel=1e-12)


@pytest.mark.parametrize("stage2, needle", [
    ("missing.eng", "--motors[2] = missing.eng: "),
    ("3C", "--motors[2] = '3C' is not a stage-2 motor"),
])
def test_fly_cli_bad_motor_entries_are_one_line_errors(capsys, stage2, needle):
    from ascent_jax.cli import main

    assert main(["fly", "--motors", "1D", stage2, str(EXAMPLES / "stage3_bates.toml"),
                 "--no-cache"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


def test_optimize_design_refuses_to_free_a_table_stages_isp_or_mdot():
    d = aj.Design.from_motors(["1D", CURVE, "3C"])
    with pytest.raises(ValueError, match="free = 'isp2_s': stage 2 burns a motor table") as e:
        aj.optimize_design(d, progress=False)
    assert "\n" not in str(e.value)


@pytest.mark.slow
def test_optimize_design_flies_motor_tables_and_a_scan_finds_no_better_coast():
    from ascent_jax.design import design_objective

    # Coasts and launch angle free, stage 2 a thrust curve: the optimiser's best design
    # against a brute-force scan of the first coast (the others at the optimum).
    d = aj.Design.from_motors(["1D", CURVE, "3C"], 200.0)
    res = aj.optimize_design(d, free=("coast1_s", "gamma0_deg"), progress=False, max_iter=60)
    assert res.design.motors is not None and res.flight is not None
    # The table stage keeps its averages; the scenario carries the optimum's launch angle.
    assert float(res.design.isp_s[1]) == float(d.isp_s[1])
    assert float(res.scenario.gamma0_deg) != float(aj.Scenario().gamma0_deg)
    best = float(design_objective(res.design, scenario=res.scenario).value)
    coasts = np.linspace(0.0, 600.0, 61)
    scan = jax.jit(jax.vmap(lambda c: design_objective(
        eqx.tree_at(lambda x: x.coast_s, res.design, jnp.stack([c, res.design.coast_s[1]])),
        scenario=res.scenario).value))(jnp.asarray(coasts))
    assert best <= float(np.min(np.asarray(scan))) * (1.0 + 1e-9)


def test_config_motors_section_flies_files_relative_to_it(tmp_path, capsys):
    from ascent_jax.cli import main

    for name in ("stage2_curve.eng", "stage3_bates.toml"):
        (tmp_path / name).write_bytes((EXAMPLES / name).read_bytes())
    path = tmp_path / "vehicle.toml"
    path.write_text('[motors]\nstage1 = "1D"\nstage2 = "stage2_curve.eng"\n'
                    'stage3 = "stage3_bates.toml"\n')
    config = aj.load_config(path)
    assert config.motors == ("1D", str(tmp_path / "stage2_curve.eng"),
                             str(tmp_path / "stage3_bates.toml"))
    assert main(["fly", "--config", str(path), "--coast1", "214", "--json", "--no-cache"]) == 0
    record = json.loads(capsys.readouterr().out)
    want = aj.fly(aj.Design.from_motors(["1D", CURVE, M.load_motor(config.motors[2])],
                                        coast1_s=214.0), VEHICLE)
    assert record["r_km"] == pytest.approx(float(want.final.r_km), rel=1e-12)
    path.write_text('[motors]\nstage3 = "stage3_bates.toml"\n')
    with pytest.raises(ValueError, match=r"\[motors\] stage1, stage2 is missing"):
        aj.load_config(path)
