"""Motor tables in the batched engine and in Monte Carlo (docs/model.md, "Motors in flight"
and "Dispersions"): the kernel's knot window against `thrust_at` and `mdot_at`; `fly_batch` of
thrust-curve and grain stages against an independent scipy integration, against `fly`, with
shared and per-member tables and whatever the partners; dispersed grains against each
sample's grain built and simulated on its own, and the burn-rate law's exact scaling."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.batch._window import kernel_tables, window_at
from ascent_jax.model import OMEGA_EARTH_RAD_S
from ascent_jax.model import motors as M

from .scipy_site import describe, fly_site
from .test_motors_flight import CURVE, EXAMPLES, PROP, VEHICLE, _numpy, grain

SIMPLE = M.load_motor(EXAMPLES.parent.parent / "tests" / "data" / "motors" / "openmotor"
                      / "simple.ric")


def _two_grains():
    """Two BATES grains of different webs: the thinner burns out first, and the thrust jumps
    (the table repeats that knot's time)."""
    return M.GrainMotor((M.BatesGrain(0.5, 0.2, 0.2, "Neither"),
                         M.BatesGrain(0.5, 0.2, 0.3, "Neither")), PROP,
                        M.Nozzle(throat_m=0.05, exit_m=0.15, efficiency=0.95,
                                 divergence_deg=12.0, throat_length_m=0.01))


JUMP = _two_grains()


def _design(core_m=0.2):
    return aj.Design.from_motors(["1D", CURVE, grain(core_m)], coast1_s=214.0)


@pytest.mark.parametrize("motor", [JUMP.table(), SIMPLE.table(), grain().table(), CURVE.table()],
                         ids=["two grains burning out apart (a jump)", "two equal grains",
                              "one grain", "thrust curve"])
def test_the_window_gives_the_tables_own_values(motor):
    """Walking a table window by window, as the kernel steps, the window's thrust (at an
    ambient pressure) and mass flow equal `thrust_at` and `mdot_at` to 1e-12 of their peaks."""
    tables = kernel_tables((None, None, motor))
    tau = float(motor.burn_time_s)
    t_s, table = np.asarray(motor.t_s), _numpy(motor)
    knot, s, p_amb, windows = 0, 0.0, 40e3, 0
    worst = 0.0
    while s < 1.0:
        w = window_at(tables, (2,), knot, tau, s)
        end = min(float(w.end), 1.0)
        assert end > s
        for x in np.linspace(s, end, 9):
            f, m = w.values(x, p_amb)
            want_f = float(M.thrust_at(motor, tau * x, p_amb)) * 1e-3
            want_m = float(M.mdot_at(motor, tau * x))
            if x == end:
                # A step ends on the value before a jump (the first of the knots at that time);
                # `thrust_at` is right-continuous.
                j = int(np.flatnonzero(t_s == t_s[np.argmin(np.abs(t_s - tau * x))])[0])
                want_f = 1e-3 * max(table["thrust_N"][j] - p_amb * table["exit_area_m2"]
                                    * table["pressure_factor"][j], 0.0)
                want_m = table["mdot_kgs"][j]
            worst = max(worst, abs(float(f) - want_f) / (1e-3 * float(jnp.max(motor.thrust_N))),
                        abs(float(m) - want_m) / float(jnp.max(motor.mdot_kgs)))
        knot, s, windows = int(w.advance(knot, end)), end, windows + 1
    assert worst < 1e-12
    # One window per knot interval of positive width: a jump's repeated knot is passed.
    assert windows == int(np.sum(np.diff(np.asarray(motor.t_s)) > 0))


@pytest.mark.parametrize("omega", [0.0, pytest.param(OMEGA_EARTH_RAD_S, marks=pytest.mark.slow)],
                         ids=["planar", "turning"])
def test_fly_batch_of_motor_stages_agrees_with_scipy_and_fly(omega):
    """A thrust-curve and a grain stage in `fly_batch` (rtol 1e-10) against the scipy
    integration of the same 3-D equations at 1e-12, knot interval by knot interval: final
    time, r, V to 1e-9 relative, γ and the site angles to 1e-8 rad, the mass to 1e-9; the peak
    q and axial load (at the default rtol 1e-8) to 1e-4 of scipy's dense evaluation; and `fly`
    at rtol 1e-12 to 1e-9 (γ to 1e-9 rad)."""
    d = _design()
    scenario = aj.Scenario(latitude_deg=-1.0, longitude_deg=136.0, earth_rotation_rad_s=omega)
    b = aj.fly_batch(d, VEHICLE, scenario, rtol=1e-10, atol=1e-10)
    loads = []
    t, r, v, m, status = fly_site(
        np.asarray(d.isp_s), np.asarray(d.mdot_kgs), np.asarray(d.coast_s),
        np.asarray(VEHICLE.propellant_kg), np.asarray(VEHICLE.structure_kg),
        float(VEHICLE.payload_kg), lat_deg=-1.0, lon_deg=136.0, az_deg=90.0, omega=omega,
        tables=[None] + [_numpy(tab) for tab in d.motors[1:]], loads=loads)
    assert status == aj.status_name(int(b.status[0])) == "ok"
    rn, vn, gamma, lat, lon, _ = describe(t, r, v, omega)
    np.testing.assert_allclose([b.t_s[0], b.final.r_km[0], b.final.V_kms[0]], [t, rn, vn],
                               rtol=1e-9)
    np.testing.assert_allclose([b.final.gamma_rad[0], b.final.latitude_rad[0],
                                b.final.longitude_rad[0]], [gamma, lat, lon], atol=1e-8)
    np.testing.assert_allclose(b.final.m_kg[0], m, rtol=1e-9)
    # The peaks of a flight at the default tolerance, as the batch's users fly it.
    dense, peaks = np.asarray(loads), aj.fly_batch(d, VEHICLE, scenario).loads
    np.testing.assert_allclose([peaks.max_q_kPa[0], peaks.max_axial_g[0]],
                               [dense[:, 1].max(), dense[:, 2].max()], rtol=1e-4)
    f = aj.fly(d, VEHICLE, scenario, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b.final.to_array()[0], np.asarray(f.final.to_array()), rtol=1e-9,
                               atol=1e-9)
    np.testing.assert_array_equal(b.phase_end_t_s[0, [0, 2, 4]],
                                  np.asarray(f.phase_end_t_s)[[0, 2, 4]])


@pytest.mark.slow
def test_a_jump_in_the_thrust_flies_in_fly_batch_as_in_fly():
    """A stage whose grains burn out apart (the thrust jumps mid-burn): `fly_batch` at rtol
    1e-10 against `fly` at 1e-12 to 1e-9, and every kilogram of propellant burnt (the stage's
    mass flow stops at its last knot, not at the jump)."""
    table = JUMP.table()
    assert np.any(np.diff(np.asarray(table.t_s)) == 0)
    d = aj.Design.from_motors(["1D", "2B", JUMP], coast1_s=214.0)
    b = aj.fly_batch(d, VEHICLE, rtol=1e-10, atol=1e-10)
    f = aj.fly(d, VEHICLE, rtol=1e-12, atol=1e-12)
    assert aj.status_name(int(b.status[0])) == aj.status_name(int(f.status)) == "ok"
    np.testing.assert_allclose(b.final.to_array()[0], np.asarray(f.final.to_array()), rtol=1e-9,
                               atol=1e-9)
    np.testing.assert_allclose(b.phase_end_t_s[0], np.asarray(f.phase_end_t_s), rtol=1e-12)


def test_a_time_repeated_three_times_inside_a_table_is_refused():
    with pytest.raises(ValueError, match="t_s.*more than twice"):
        M.MotorTable(t_s=[0.0, 1.0, 1.0, 1.0, 2.0], thrust_N=[1.0, 2.0, 1.0, 0.5, 0.0],
                     mdot_kgs=[1.0] * 5, pressure_factor=[1.0] * 5, exit_area_m2=0.0,
                     propellant_kg=1.0)


@pytest.mark.slow
def test_two_knot_tables_in_fly_batch_fly_as_the_constant_stages():
    d = aj.Design.from_catalogue(["1D", "2B", "3C"], coast1_s=214.0)
    tables = [M.ConstantMotor(d.isp_s[i], d.mdot_kgs[i], VEHICLE.propellant_kg[i]).table()
              for i in range(3)]
    want = aj.fly_batch(d, VEHICLE)
    for motors in (tables, [None, tables[1], None]):
        got = aj.fly_batch(aj.Design(d.isp_s, d.mdot_kgs, d.coast_s, motors=motors), VEHICLE)
        np.testing.assert_array_equal(got.status, want.status)
        np.testing.assert_allclose(got.final.to_array(), want.final.to_array(), rtol=1e-11)
        np.testing.assert_allclose(got.loads.max_axial_g, want.loads.max_axial_g, rtol=1e-11)


def _batched_grains(cores):
    tables = jax.vmap(lambda c: eqx.tree_at(lambda m: m.grains[0].core_diameter_m, grain(), c)
                      .table())(jnp.asarray(cores))
    base = _design()
    return aj.Design(base.isp_s, base.mdot_kgs, base.coast_s,
                     motors=(None, CURVE.table(), tables))


@pytest.mark.slow
def test_per_member_tables_fly_as_each_alone_whatever_the_partners():
    """Eight grains of different cores in one batch (rtol 1e-10): each member equals `fly` of
    its own grain (1e-9), is bit for bit the same in a batch of copies of itself, and a shared
    table flies bit for bit as the same table given to every member."""
    cores = np.linspace(0.16, 0.24, 8)
    tol = dict(rtol=1e-10, atol=1e-10)
    mixed = aj.fly_batch(_batched_grains(cores), VEHICLE, **tol)
    assert np.all(mixed.status == 0)
    for i in (0, 5):
        alone = aj.fly(_design(cores[i]), VEHICLE, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(mixed.final.to_array()[i], np.asarray(alone.final.to_array()),
                                   rtol=1e-9, atol=1e-9)
    same = _batched_grains(np.full(8, cores[5]))
    copies = aj.fly_batch(same, VEHICLE, **tol)
    np.testing.assert_array_equal(copies.final.to_array()[3], mixed.final.to_array()[5])
    np.testing.assert_array_equal(copies.loads.max_q_kPa[3], mixed.loads.max_q_kPa[5])
    one = aj.Design(same.isp_s, same.mdot_kgs, same.coast_s, motors=(
        None, same.motors[1], jax.tree_util.tree_map(lambda a: a[3], same.motors[2])))
    shared = aj.fly_batch(one, VEHICLE,
                          aj.Scenario(gamma0_deg=np.full(8, aj.Scenario().gamma0_deg)), **tol)
    np.testing.assert_array_equal(shared.final.to_array()[3], copies.final.to_array()[3])
    # The spread of cores is a spread of orbits: the members were not all flown alike.
    assert np.ptp(mixed.final.r_km) > 1.0


def test_burn_rate_factor_scales_the_table_by_the_burn_law():
    """With no throat erosion, a factor λ on a multiplies the chamber pressure, the burn rate,
    the thrust and the mass flow by s = λ^(1/(1−n)) and divides the times by s (P = (Kn ρ a
    c*)^(1/(1−n))): the dispersed tables against the nominal one, to 1e-9."""
    from ascent_jax.batch._grains import dispersed_tables

    lam = np.array([0.9, 1.0, 1.1])
    tabs = dispersed_tables(grain(), 2, {"burn_rate_scale3": lam}, 3)
    nominal = grain().table()
    s = lam ** (1.0 / (1.0 - float(PROP.n[0])))
    for i in range(3):
        np.testing.assert_allclose(tabs.t_s[i], np.asarray(nominal.t_s) / s[i], rtol=1e-9,
                                   atol=1e-12)
        np.testing.assert_allclose(tabs.thrust_N[i], np.asarray(nominal.thrust_N) * s[i],
                                   rtol=1e-9)
        np.testing.assert_allclose(tabs.mdot_kgs[i], np.asarray(nominal.mdot_kgs) * s[i],
                                   rtol=1e-9)


def test_a_run_compiles_the_dispersed_grains_once_and_reuses_them():
    """`compile_dispersed` (what `monte_carlo` calls before its first chunk) builds the
    simulation of a chunk of rows; the chunk's `dispersed_tables` then compiles nothing more,
    and neither does a second grain of the same structure with other numbers."""
    from ascent_jax.batch._grains import compile_dispersed, dispersed_tables
    from ascent_jax.runtime import memo_kinds

    first = compile_dispersed(grain(0.21), 2, 5)
    assert first > 0.0
    kinds = memo_kinds()
    assert compile_dispersed(grain(0.21), 2, 5) == 0.0
    tabs = dispersed_tables(grain(0.22), 2, {"burn_rate_scale3": np.full(4, 1.0)}, 4, rows=5)
    assert memo_kinds() == kinds
    np.testing.assert_allclose(tabs.t_s[0], np.asarray(grain(0.22).table().t_s), rtol=1e-12)


def _own_grain(values, i):
    """Sample i's grain built from its factors with the public constructors."""
    g = grain()
    prop = M.Propellant(density_kgm3=1700.0 * values["propellant_density_scale3"][i],
                        a=5.0e-5 * values["burn_rate_scale3"][i], n=0.35, k=1.2, T_K=3000.0,
                        M_gmol=24.0)
    nozzle = M.Nozzle(throat_m=0.05 * values["throat_scale3"][i], exit_m=0.15, efficiency=0.95,
                      divergence_deg=12.0, throat_length_m=0.01)
    return M.GrainMotor(g.grains, prop, nozzle)


@pytest.mark.slow
def test_monte_carlo_disperses_a_grain_and_each_sample_flies_as_its_own_grain():
    spec = {"gamma0_deg": aj.Normal(0.2),
            "burn_rate_scale3": aj.Normal(0.05, relative=True),
            "propellant_density_scale3": aj.Normal(0.02, relative=True),
            "throat_scale3": aj.Normal(0.03, relative=True)}
    d = _design()
    res = aj.monte_carlo(d, spec, n=16, seed=3, vehicle=VEHICLE, grains=(None, None, grain()),
                         rtol=1e-10, atol=1e-10)
    assert res.status_counts() == {"ok": 16}
    assert np.ptp(res.samples["burn_rate_scale3"]) > 0.05
    for i in (2, 11):
        motors = ["1D", CURVE, _own_grain(res.samples, i)]
        f = aj.fly(aj.Design.from_motors(motors, coast1_s=214.0), VEHICLE,
                   aj.Scenario(gamma0_deg=res.samples["gamma0_deg"][i]), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose([res.flight.orbit.rp_km[i], res.flight.orbit.ra_km[i],
                                    res.flight.final.m_kg[i]],
                                   [float(f.orbit.rp_km), float(f.orbit.ra_km),
                                    float(f.final.m_kg)], rtol=1e-8)
    # The same draws without the grain factors: the orbits move with the grain.
    plain = aj.monte_carlo(d, {"gamma0_deg": aj.Normal(0.2)}, n=16, seed=3, vehicle=VEHICLE)
    np.testing.assert_array_equal(plain.samples["gamma0_deg"], res.samples["gamma0_deg"])
    assert np.max(np.abs(plain.flight.orbit.rp_km - res.flight.orbit.rp_km)) > 1.0


@pytest.mark.slow
def test_monte_carlo_of_shared_tables_equals_fly_batch():
    d = _design()
    res = aj.monte_carlo(d, {"drag_coefficient": aj.Normal(0.02)}, n=16, vehicle=VEHICLE)
    v = eqx.tree_at(lambda x: x.drag_coefficient, VEHICLE,
                    np.asarray(res.samples["drag_coefficient"]))
    direct = aj.fly_batch(d, v)
    np.testing.assert_array_equal(res.flight.final.to_array(), direct.final.to_array())


@pytest.mark.parametrize("spec, grains, needle", [
    ({"isp_scale3": aj.Normal(0.01)}, None,
     "dispersions: 'isp_scale3': stage 3 burns a motor table"),
    ({"propellant2_kg": aj.Normal(1.0)}, None,
     "dispersions: 'propellant2_kg': stage 2 burns a motor table"),
    ({"burn_rate_scale3": aj.Normal(0.01)}, None,
     "dispersions: 'burn_rate_scale3' needs stage 3's grain"),
    ({"gamma0_deg": aj.Normal(0.1)}, (grain(), None, None),
     "grains[0]: stage 1 burns at constant thrust"),
    ({"gamma0_deg": aj.Normal(0.1)}, (None, None), "grains has 2 entries"),
])
def test_monte_carlo_refuses_what_a_table_stage_cannot_disperse(spec, grains, needle):
    with pytest.raises(ValueError, match=needle.replace("[", r"\[").replace("]", r"\]")) as e:
        aj.monte_carlo(_design(), spec, n=8, grains=grains)
    assert "\n" not in str(e.value)


def test_grain_parameters_are_not_fields_of_the_trees():
    with pytest.raises(ValueError, match="'throat_scale2' is a factor on a grain motor"):
        aj.model.set_values({"throat_scale2": 1.1}, _design(), VEHICLE, aj.Scenario())


@pytest.mark.slow
def test_dispersion_cli_disperses_a_grain_file(tmp_path, capsys):
    from ascent_jax.cli import main

    spec = tmp_path / "grain.toml"
    spec.write_text('[burn_rate_scale3]\ndistribution = "normal"\nsigma = 0.03\n'
                    'relative = true\n')
    files = [str(EXAMPLES / "stage2_curve.eng"), str(EXAMPLES / "stage3_bates.toml")]
    out = tmp_path / "run"
    assert main(["dispersion", "--motors", "1D", *files, "--coast1", "214", "--n", "40",
                 "--dispersions", str(spec), "--out", str(out), "--quiet", "--no-cache"]) == 0
    rows = (out / "samples.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert "burn_rate_scale3" in header and len(rows) == 41
    col = header.index("burn_rate_scale3")
    scales = np.array([float(r.split(",")[col]) for r in rows[1:]])
    assert 0.9 < scales.min() < 1.0 < scales.max() < 1.1
    # Sample 0 re-flown from its grain, built from the file with its factor.
    g = M.load_motor(files[1])
    g = eqx.tree_at(lambda m: m.propellant.a, g, g.propellant.a * scales[0])
    f = aj.fly(aj.Design.from_motors(["1D", M.load_motor(files[0]), g], coast1_s=214.0),
               VEHICLE)
    r_col = header.index("r_km")
    assert float(rows[1].split(",")[r_col]) == pytest.approx(float(f.final.r_km), rel=1e-8)
    capsys.readouterr()


def test_dispersion_cli_refuses_a_table_stages_isp_in_one_line(tmp_path, capsys):
    from ascent_jax.cli import main

    spec = tmp_path / "isp.toml"
    spec.write_text('[isp_scale2]\ndistribution = "normal"\nsigma = 0.01\n')
    assert main(["dispersion", "--motors", "1D", str(EXAMPLES / "stage2_curve.eng"), "3C",
                 "--n", "8", "--dispersions", str(spec), "--out", str(tmp_path / "x"),
                 "--quiet", "--no-cache"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'isp_scale2': stage 2 burns a motor table" in err[0]
