"""Calibration: recovery of known parameters from noisy synthetic observations, the Jacobian
against finite differences, identifiability and bounds, the observation file and the CLI."""

import json
import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.calibration._fit import _apply, _layout, _model
from ascent_jax.cli import main as cli_main

V = aj.Vehicle.from_shares(warn=False)
S = aj.Scenario()
FLIGHTS = [aj.Design.from_catalogue(["1D", "2B", "3C"], 50.0),
           aj.Design.from_catalogue(["1D", "2B", "3C"], 150.0),
           aj.Design([272.33, 256.25, 279.99], [220.31, 625.60, 119.95], [138.64, 130.65])]
# Times mid-burn (5, 12, 20 s; stage 1 of 1D burns 24.5 s), at and after staging, mid-coast,
# and in the final coast.
TIMES = [[5.0, 12.0, 20.0, 24.0, 30.0, 60.0, 120.0], [3.0, 15.0, 40.0, 100.0, 180.0, 200.0],
         [10.0, 30.0, 42.0, 80.0, 181.5, 250.0, 400.0]]
SIGMA = dict(r_km=0.1, V_kms=0.001, gamma_deg=0.05)


_EXACT: dict = {}


def _exact(free):
    if free not in _EXACT:
        def one(theta, design, ts):
            d, v, s = _apply(theta, free, design, V, S)
            return aj.fly(d, v, s, rtol=1e-12, atol=1e-12, t_samples_s=ts).samples
        _EXACT[free] = jax.jit(one)
    return _EXACT[free]


def synthetic(truth, seed, quantities=("r_km", "V_kms", "gamma_deg"), times=TIMES,
              flights=FLIGHTS):
    """Observations flown by `fly` at rtol 1e-12 with the parameters `truth`, plus Gaussian
    noise of SIGMA."""
    free = tuple(truth)
    theta = jnp.asarray([truth[n] for n in free])
    rng = np.random.default_rng(seed)
    rows = []
    for k, (design, ts) in enumerate(zip(flights, times, strict=True)):
        st = _exact(free)(theta, design, jnp.asarray(ts))
        exact = dict(r_km=np.asarray(st.r_km), V_kms=np.asarray(st.V_kms),
                     gamma_deg=np.rad2deg(np.asarray(st.gamma_rad)))
        for i, t in enumerate(ts):
            m = {q: float(exact[q][i] + SIGMA[q] * rng.standard_normal()) for q in quantities}
            rows.append((design, t, m, {q: SIGMA[q] for q in m}, f"flight {k}"))
    return aj.Observations.from_rows(rows)


TRUTH = dict(drag_coefficient=0.62, scale_height_km=6.7, isp_scale1=1.02)


@pytest.fixture(scope="module")
def fit():
    obs = synthetic(TRUTH, seed=1)
    return obs, aj.calibrate(obs, tuple(TRUTH))


def test_recovers_known_parameters_within_two_sigma(fit):
    obs, res = fit
    assert res.status == "converged" and res.conditions == ()
    assert obs.n == 20 and res.dof == 60 - 3
    for name, value in TRUTH.items():
        assert abs(res.parameters[name] - value) <= 2.0 * res.sigma[name], name
    # χ² of 57 degrees of freedom: 1 ± 3 √(2/57) covers it at 3σ.
    assert abs(res.chi2_per_dof - 1.0) < 3.0 * np.sqrt(2.0 / res.dof)
    # The starting (default) parameters explain the data far worse.
    assert np.nansum(res.start_residuals**2) > 100 * res.chi2


def test_recovery_across_seeds_is_calibrated():
    """Over 6 noise draws the fitted values land within 2σ in about 95 % of the cases: at
    least 16 of the 18 (parameter, draw) pairs."""
    inside = 0
    for seed in range(2, 8):
        res = aj.calibrate(synthetic(TRUTH, seed), tuple(TRUTH))
        assert res.status == "converged"
        inside += sum(abs(res.parameters[n] - v) <= 2 * res.sigma[n] for n, v in TRUTH.items())
    assert inside >= 16


def test_jacobian_matches_central_differences(fit):
    obs, res = fit
    free = tuple(TRUTH)
    times, index = _layout(obs)
    struct = (obs.designs, jnp.asarray(times), jnp.asarray(index))
    measured = np.isfinite(obs.values)
    inv = np.where(measured, 1.0 / np.where(measured, obs.sigma, 1.0), 0.0)
    target = np.where(measured, obs.values, 0.0)

    def whitened(theta):
        m = np.asarray(_model(jnp.asarray(theta), free, struct, V, S, 1e-12, 1e-12))
        return ((m - target) * inv).reshape(-1)

    theta = np.array([res.parameters[n] for n in free])
    for k, step in enumerate((1e-4, 1e-3, 1e-5)):
        e = np.zeros(3)
        e[k] = step
        fd = (whitened(theta + e) - whitened(theta - e)) / (2 * step)
        col = res.jacobian[:, k]
        assert np.max(np.abs(fd - col)) <= 1e-4 * np.max(np.abs(col)), free[k]


def test_covariance_is_the_inverse_of_the_normal_matrix(fit):
    _, res = fit
    normal = res.jacobian.T @ res.jacobian
    np.testing.assert_allclose(res.covariance @ normal, np.eye(3), atol=1e-8)
    np.testing.assert_allclose(np.diag(res.correlation), 1.0, rtol=1e-12)


# Every time before stage 3 fires (at about 76, 176 and 313 s in FLIGHTS), as many per flight
# as in TIMES (the synthetic flights' compiled samplers are shared).
EARLY = [[5.0, 12.0, 20.0, 24.0, 30.0, 45.0, 60.0], [3.0, 15.0, 25.0, 40.0, 50.0, 60.0],
         [10.0, 20.0, 30.0, 42.0, 50.0, 55.0, 60.0]]


@pytest.mark.slow
def test_a_capped_fit_says_not_converged_first_with_every_condition():
    """Drag depends on C_D S only, and stage 3's Isp moves nothing before stage 3 fires. The fit
    is stopped at 2 steps: its status is not_converged first (it used to say only
    not_identifiable), then not_identifiable, naming all three."""
    obs = synthetic(dict(drag_coefficient=0.6), seed=3, times=EARLY)
    free = ("drag_coefficient", "reference_area_m2", "isp_scale3")
    res = aj.calibrate(obs, free, max_steps=2)
    assert res.iterations == res.max_steps == 2
    assert res.status == "not_converged"
    assert res.conditions[:2] == (aj.FitStatus.NOT_CONVERGED, aj.FitStatus.NOT_IDENTIFIABLE)
    assert np.all(res.jacobian[:, 2] == 0.0)
    assert set(res.unidentifiable) == set(free)
    assert all(np.isinf(res.sigma[n]) for n in res.unidentifiable)
    record = res.record()
    assert record["status"] == "not_converged" and record["conditions"][0] == "not_converged"
    assert record["iterations"] == 2 and record["max_steps"] == 2


@pytest.mark.slow
def test_a_parameter_without_effect_on_the_data_is_not_identifiable():
    """Observations at t = 0 only: the Jacobian of drag_coefficient is exactly zero. A single
    free parameter has no singular-value spread to show it; its column norm does. (It used to
    be `converged` with σ = 1.) The observations have the shapes of the at-bound test's, so
    the compiled fit is shared."""
    obs = synthetic(dict(drag_coefficient=0.6), seed=4, times=[[0.0] * len(t) for t in TIMES])
    res = aj.calibrate(obs, ("drag_coefficient",))
    assert np.all(res.jacobian == 0.0)
    assert res.status == "not_identifiable" and res.conditions == ("not_identifiable",)
    assert res.unidentifiable == ("drag_coefficient",)
    assert np.isinf(res.sigma["drag_coefficient"])


def test_identifiability_by_column_norms_and_by_singular_values():
    from ascent_jax.calibration._fit import identifiability

    rng = np.random.default_rng(0)
    width = np.array([1.0, 0.4, 2.0])
    free = ("a", "b", "c")
    full = rng.standard_normal((12, 3))
    assert identifiability(full, width, free, 1e-8)[0] == ()
    zero = full.copy()
    zero[:, 1] = 0.0  # b moves nothing, whatever the others do
    assert identifiability(zero, width, free, 1e-8)[0] == ("b",)
    tiny = full.copy()
    tiny[:, 2] *= 1e-12  # c moves the residuals 1e-12 as much as the others
    assert identifiability(tiny, width, free, 1e-8)[0] == ("c",)
    together = full.copy()
    together[:, 2] = -0.5 * together[:, 0]  # a and c only together (equal per range width)
    assert identifiability(together, width, free, 1e-8)[0] == ("a", "c")
    assert identifiability(np.zeros((12, 1)), width[:1], ("a",), 1e-8)[0] == ("a",)


def test_conditions_are_listed_worst_first():
    from ascent_jax.calibration._fit import SEVERITY, fit_conditions

    assert SEVERITY == ("not_converged", "not_identifiable", "at_bound")
    assert fit_conditions(True, 1.0, (), ()) == ("converged", ())
    assert fit_conditions(True, 1.0, ("a",), ("b",)) == ("not_identifiable",
                                                         ("not_identifiable", "at_bound"))
    assert fit_conditions(False, 1.0, ("a",), ("a",)) == ("not_converged", SEVERITY)
    assert fit_conditions(True, float("nan"), (), ("b",)) == ("not_converged",
                                                             ("not_converged", "at_bound"))


@pytest.mark.slow
def test_a_parameter_pulled_beyond_its_range_is_at_a_bound():
    # Data made with C_D = 2.6, above the physical range's upper end of 2.0.
    obs = synthetic(dict(drag_coefficient=2.6), seed=4)
    res = aj.calibrate(obs, ("drag_coefficient",))
    assert res.status == "at_bound" and res.at_bound == ("drag_coefficient",)
    assert res.conditions == ("at_bound",)
    assert res.parameters["drag_coefficient"] == pytest.approx(2.0, abs=1e-3)


def test_samples_mid_burn_against_scipy():
    """The state at a time mid-burn and mid-coast from fly's own solution, against an
    independent scipy integration from liftoff to that time."""
    from scipy.integrate import solve_ivp

    design = FLIGHTS[0]
    ts = jnp.asarray([12.0, 60.0])
    st = aj.fly(design, rtol=1e-12, atol=1e-12, t_samples_s=ts).samples
    mp, mc = np.asarray(V.propellant_kg), np.asarray(V.structure_kg)
    isp, md = np.asarray(design.isp_s), np.asarray(design.mdot_kgs)
    area, cd = float(V.reference_area_m2) * 1e-6, float(V.drag_coefficient)

    def rhs(t, y, thrust, mdot):
        _, r, v, g, m = y
        grav = aj.MU_KM3_S2 / r**2
        drag = 0.5 * 1.225e9 * np.exp(-(r - aj.R_EARTH_KM) / 7.2) * v * v * area * cd
        return [v * np.cos(g), v * np.sin(g), (thrust - drag) / m - grav * np.sin(g),
                (v / r - grav / v) * np.cos(g), -mdot]

    burn = mp[0] / md[0]
    y0 = [0.0, aj.R_EARTH_KM, 0.01, np.deg2rad(70.0), float(V.liftoff_mass_kg)]
    thrust = md[0] * aj.G0_KMS2 * isp[0]
    a = solve_ivp(rhs, (0, 12.0), y0, "DOP853", rtol=1e-13, atol=1e-13, args=(thrust, md[0]))
    b = solve_ivp(rhs, (0, burn), y0, "DOP853", rtol=1e-13, atol=1e-13, args=(thrust, md[0]))
    y1 = b.y[:, -1].copy()
    y1[4] -= mc[0]
    c = solve_ivp(rhs, (burn, 60.0), y1, "DOP853", rtol=1e-13, atol=1e-13, args=(0.0, 0.0))
    for k, sol in enumerate((a, c)):
        np.testing.assert_allclose(float(st.r_km[k]), sol.y[1, -1], rtol=1e-10)
        np.testing.assert_allclose(float(st.V_kms[k]), sol.y[2, -1], rtol=1e-9)
        np.testing.assert_allclose(float(st.gamma_rad[k]), sol.y[3, -1], atol=1e-9)


fly_at = jax.jit(lambda d, ts, tf: aj.fly(d, scenario=aj.Scenario(t_final_s=tf), rtol=1e-12,
                                           atol=1e-12, t_samples_s=ts))


@pytest.mark.slow
def test_samples_after_the_end_and_at_phase_ends():
    design = FLIGHTS[2]
    f = fly_at(design, jnp.asarray([0.0]), 555.0)
    ends = np.asarray(f.phase_end_t_s)
    st = fly_at(design, jnp.asarray([0.0, *ends, 900.0]), 555.0).samples
    np.testing.assert_allclose(np.asarray(st.r_km)[1:-1], np.asarray(f.phase_end.r_km),
                               rtol=1e-12)
    assert float(st.r_km[0]) == aj.R_EARTH_KM and float(st.r_km[-1]) == float(f.final.r_km)
    # A time in the final coast is where a flight ending there ends.
    late = fly_at(design, jnp.asarray([0.0]), 400.0)
    st4 = fly_at(design, jnp.asarray([400.0]), 555.0).samples
    np.testing.assert_allclose(float(st4.r_km[0]), float(late.final.r_km), rtol=1e-11)


@pytest.mark.slow
def test_gradient_of_a_sample_matches_central_differences():
    design = FLIGHTS[2]
    r_at = jax.jit(lambda c1: aj.fly(aj.Design(design.isp_s, design.mdot_kgs,
                                               jnp.stack([c1, design.coast_s[1]])),
                                     rtol=1e-12, atol=1e-12,
                                     t_samples_s=jnp.asarray([250.0])).samples.r_km[0])
    g = jax.jit(jax.grad(lambda c1: aj.fly(aj.Design(design.isp_s, design.mdot_kgs,
                                                     jnp.stack([c1, design.coast_s[1]])),
                                           rtol=1e-10, atol=1e-10,
                                           t_samples_s=jnp.asarray([250.0])).samples.r_km[0]))
    c1 = design.coast_s[0]
    fd = (float(r_at(c1 + 1e-3)) - float(r_at(c1 - 1e-3))) / 2e-3
    assert float(g(c1)) == pytest.approx(fd, rel=1e-5)


# ---- the observation file and the command line --------------------------------------------


HEADER = "stage1,stage2,stage3,coast1_s,coast2_s,t_s,r_km,sigma_r_km,V_kms,gamma_deg\n"


def write(tmp_path, text):
    path = tmp_path / "obs.csv"
    path.write_text(text)
    return path


@pytest.mark.parametrize("body, needle", [
    ("1D,2B,3C,0,0,10,6380,0.1,1.0,60\n1D,2B,3Q,0,0,10,6380,0.1,1.0,60\n", "row 3"),
    ("1D,2B,3C,0,0,-5,6380,0.1,1.0,60\n", "'t_s'"),
    ("1D,2B,3C,0,0,10,6380,-0.1,1.0,60\n", "'sigma_r_km'"),
    ("1D,2B,3C,0,0,10,abc,0.1,1.0,60\n", "'r_km'"),
])
def test_bad_observation_rows_are_one_line_naming_row_and_field(tmp_path, body, needle):
    with pytest.raises(ValueError) as err:
        aj.load_observations(write(tmp_path, HEADER + body))
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_missing_column_is_named(tmp_path):
    with pytest.raises(ValueError, match="missing column.*t_s"):
        aj.load_observations(write(tmp_path, "stage1,stage2,stage3,coast1_s,coast2_s,r_km\n"))


def test_observation_file_defaults_and_codes(tmp_path):
    obs = aj.load_observations(write(tmp_path, HEADER + "1d,2b,3c,50,0,10,6380.9,,0.9,\n"
                                     "1D,2B,3C,50,0,20,6390.3,0.2,2.1,50\n"))
    assert obs.n == 2 and len(obs.labels) == 1
    np.testing.assert_array_equal(obs.sigma[:, 1], [aj.calibration.DEFAULT_SIGMA[
        "r_km"], 0.2])
    assert np.isnan(obs.values[0, 3]) and obs.values[1, 3] == 50.0


@pytest.mark.slow
def test_cli_json_and_files(tmp_path, capsys):
    obs = synthetic(dict(drag_coefficient=0.6), seed=5)
    lines = [HEADER.strip()]
    for i in range(obs.n):
        d = FLIGHTS[int(obs.flight[i])]
        if int(obs.flight[i]) == 2:
            continue  # the CSV names catalogue motors; flight 2 is a continuous design
        c1 = float(d.coast_s[0])
        r, v, g = (float(obs.values[i, k]) for k in (1, 2, 3))
        lines.append(f"1D,2B,3C,{c1:g},0,{obs.t_s[i]:g},{r!r},0.1,{v!r},{g!r}")
    path = write(tmp_path, "\n".join(lines) + "\n")
    out = tmp_path / "cal"
    rc = cli_main(["calibrate", "--observations", str(path), "--free", "drag_coefficient",
                   "--out", str(out), "--json"])
    assert rc == 0
    record = json.loads(capsys.readouterr().out)
    assert list(record) == ["status", "conditions", "parameters", "sigma", "chi2", "dof",
                            "correlation", "iterations", "max_steps"]
    assert record["status"] == "converged" and record["conditions"] == []
    assert 0 < record["iterations"] < record["max_steps"] == 100
    assert abs(record["parameters"]["drag_coefficient"] - 0.6) < 3 * record["sigma"][
        "drag_coefficient"]
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".ascent_jax")) == [
        "fit.json", "fit.png", "residuals.png"]
    saved = json.loads((out / "fit.json").read_text())
    assert saved["parameters"] == record["parameters"] and len(saved["observations"]) == 13


def test_cli_unknown_parameter_is_one_line(tmp_path, capsys):
    path = write(tmp_path, HEADER + "1D,2B,3C,0,0,10,6380,0.1,1.0,60\n")
    assert cli_main(["calibrate", "--observations", str(path), "--free", "lift",
                     "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "lift" in err[0] and "drag_coefficient" in err[0]


# The example file of the README: two flights of 1D+2B+3C (coast 1 of 50 and 150 s) observed
# by a tracking radar (SIGMA, Gaussian noise of seed 2026) with a drag coefficient of 0.62 and
# a scale height of 6.7 km, where the model's defaults are 0.5 and 7.2.
EXAMPLE_FILE = pathlib.Path(__file__).parents[1] / "examples" / "observations.csv"
EXAMPLE_TRUTH = dict(drag_coefficient=0.62, scale_height_km=6.7)
EXAMPLE_HEADER = ("stage1,stage2,stage3,coast1_s,coast2_s,t_s,r_km,sigma_r_km,V_kms,"
                  "sigma_V_kms,gamma_deg,sigma_gamma_deg")


def example_lines():
    """The example file's lines, flown again from EXAMPLE_TRUTH."""
    obs = synthetic(EXAMPLE_TRUTH, seed=2026, times=TIMES[:2], flights=FLIGHTS[:2])
    lines = [EXAMPLE_HEADER]
    for i in range(obs.n):
        c1 = float(FLIGHTS[int(obs.flight[i])].coast_s[0])
        r, v, g = (float(obs.values[i, k]) for k in (1, 2, 3))
        lines.append(f"1D,2B,3C,{c1:g},0,{obs.t_s[i]:g},{r:.6f},{SIGMA['r_km']:g},{v:.7f},"
                     f"{SIGMA['V_kms']:g},{g:.5f},{SIGMA['gamma_deg']:g}")
    return lines


def test_the_example_observations_are_the_known_flight():
    # Each number of the shipped file is the known flight's with its noise, rounded to the
    # digits written (far below σ); compared as numbers, so a last digit may round either way.
    shipped = [line.split(",") for line in EXAMPLE_FILE.read_text(encoding="utf-8").splitlines()]
    again = [line.split(",") for line in example_lines()]
    assert shipped[0] == again[0] and len(shipped) == len(again) == 14
    for have, want in zip(shipped[1:], again[1:], strict=True):
        assert have[:6] == want[:6]
        for h, w in zip(have[6:], want[6:], strict=True):
            digits = len(w.split(".")[1]) if "." in w else 0
            assert abs(float(h) - float(w)) <= 1.01 * 10.0 ** -digits, (have, want)


@pytest.mark.slow
def test_the_example_observations_calibrate_back_to_the_truth(tmp_path, capsys):
    rc = cli_main(["calibrate", "--observations", str(EXAMPLE_FILE), "--free",
                   *EXAMPLE_TRUTH, "--out", str(tmp_path / "cal"), "--json"])
    assert rc == 0
    record = json.loads(capsys.readouterr().out)
    assert record["status"] == "converged"
    for name, truth in EXAMPLE_TRUTH.items():
        assert abs(record["parameters"][name] - truth) < 3 * record["sigma"][name], name
