"""Monte Carlo dispersions: reproducible draws, their distributions, the interval, the CLI."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from scipy import stats

import ascent_jax as aj
from ascent_jax.batch._dispersions import draw_deviations, sample_values
from ascent_jax.cli import main as cli_main

STUDY_B = aj.Design([272.3286432953248, 256.2533361994807, 279.9937199588445],
                    [220.30767975317565, 625.6046081598739, 119.95316425361928],
                    [138.63762859837982, 130.64503510344122])
PICK = aj.Design.from_catalogue(["1D", "2B", "3C"])
SPEC = aj.DEFAULT_DISPERSIONS


@pytest.fixture(scope="module")
def run():
    return aj.monte_carlo(STUDY_B, n=3000, seed=11, chunk_size=1024)


# ---- the interval -------------------------------------------------------------------------


@pytest.mark.parametrize("k, n, low, high", [
    # Newcombe (1998), Stat. Med. 17:857, Table I, Wilson score interval without correction.
    (81, 263, 0.2553, 0.3662),
    (15, 148, 0.0624, 0.1605),
    (0, 10, 0.0000, 0.2775),
    (10, 10, 0.7225, 1.0000),
])
def test_wilson_interval_matches_textbook(k, n, low, high):
    lo, hi = aj.wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=5e-5) and hi == pytest.approx(high, abs=5e-5)


# ---- reproducible draws -------------------------------------------------------------------


def test_draws_are_a_prefix_whatever_n():
    small = draw_deviations(SPEC, 5, 0, 2000)
    large = draw_deviations(SPEC, 5, 0, 100_000)
    np.testing.assert_array_equal(small, large[:2000])
    # Any window of indices draws the same bits as the full run.
    np.testing.assert_array_equal(draw_deviations(SPEC, 5, 4000, 9000), large[4000:9000])
    assert not np.array_equal(draw_deviations(SPEC, 6, 0, 2000), small)


def test_a_parameter_draws_the_same_whatever_the_other_parameters():
    alone = aj.Dispersions({"gamma0_deg": aj.Normal(0.2)})
    a = draw_deviations(alone, 3, 0, 500)[:, 0]
    b = draw_deviations(SPEC, 3, 0, 500)[:, list(SPEC).index("gamma0_deg")]
    np.testing.assert_array_equal(a, b)


def test_distributions_have_their_moments_and_bounds():
    spec = aj.Dispersions({
        "isp1_s": aj.Normal(0.005, relative=True),
        "gamma0_deg": aj.Normal(0.2),
        "density_scale": aj.TruncatedNormal(0.05, lower=-0.05, upper=0.1),
        "payload_kg": aj.Uniform(-10.0, 30.0),
    })
    noms = dict(isp1_s=272.0, gamma0_deg=70.0, density_scale=1.0, payload_kg=50.0)
    n = 100_000
    v = sample_values(spec, noms, 1, 0, n)
    # Kolmogorov–Smirnov against scipy's distributions; a fixed seed makes each a fixed
    # number, and p > 1e-3 is a 3σ-like bar.
    assert stats.kstest(v["isp1_s"], stats.norm(272.0, 272.0 * 0.005).cdf).pvalue > 1e-3
    assert stats.kstest(v["gamma0_deg"], stats.norm(70.0, 0.2).cdf).pvalue > 1e-3
    tn = stats.truncnorm(-1.0, 2.0, loc=1.0, scale=0.05)
    assert stats.kstest(v["density_scale"], tn.cdf).pvalue > 1e-3
    assert stats.kstest(v["payload_kg"], stats.uniform(40.0, 40.0).cdf).pvalue > 1e-3
    assert v["density_scale"].min() >= 0.95 and v["density_scale"].max() <= 1.1
    assert v["payload_kg"].min() >= 40.0 and v["payload_kg"].max() <= 80.0


@pytest.mark.parametrize("sigma, lower, upper", [
    (0.01, 0.4, 0.41),      # 40σ .. 41σ: every sample sat on the upper bound
    (1.0, 10.0, 11.0),      # 10σ .. 11σ: the same
    (1.0, -11.0, -10.0),    # the lower tail
    (0.05, -0.15, 0.15),    # the default ±3σ
    (1.0, 0.0, 1.0),
    (1.0, -1.0, 0.5),
    (1.0, 5.0, 30.0),
    (2.0, -6.0, 16.0),
])
def test_truncated_normal_has_scipys_moments_however_far_in_a_tail(sigma, lower, upper):
    # Guards issue 21 item 5: jax.random.truncated_normal collapses onto a bound far in a tail.
    spec = aj.Dispersions({"density_scale": aj.TruncatedNormal(sigma, lower=lower,
                                                               upper=upper)})
    n = 20_000
    d = draw_deviations(spec, 3, 0, n)[:, 0]
    a, b = lower / sigma, upper / sigma
    mean, var, _, kurt = (float(x) for x in stats.truncnorm.stats(a, b, loc=0.0, scale=sigma,
                                                                   moments="mvsk"))
    assert d.min() >= lower and d.max() <= upper and np.unique(d).size == n
    assert abs(d.mean() - mean) < 5.0 * np.sqrt(var / n)
    assert abs(d.var() - var) < 5.0 * var * np.sqrt((kurt + 2.0) / n)


BEFORE_TAIL_SAMPLER = ['-0x1.4df7f05ed45d2p-4', '-0x1.a68c78433838fp-4', '0x1.00bebde39061fp-5',
                       '0x1.55187b120d4aep-7']


def test_truncated_normal_draws_inside_the_bounds_are_unchanged():
    # Guards issue 21 item 5: an interval that holds 0 (the default ±3σ) draws the same bits as
    # before the tail sampler (the same compiled sampler), so the default dispersions' samples
    # are unchanged; these are the first draws of seed 5 before the change.
    spec = aj.Dispersions({"density_scale": aj.TruncatedNormal(0.05, relative=True)})
    d = draw_deviations(spec, 5, 0, 4)[:, 0]
    assert [float.hex(float(x)) for x in d] == BEFORE_TAIL_SAMPLER


# ---- outcomes -----------------------------------------------------------------------------


@pytest.mark.slow
def test_samples_and_outcomes_are_a_prefix_whatever_n_and_chunk(run):
    small = aj.monte_carlo(STUDY_B, n=700, seed=11, chunk_size=256)
    for name, values in small.samples.items():
        np.testing.assert_array_equal(values, run.samples[name][:700])
    np.testing.assert_array_equal(small.flight.status, run.flight.status[:700])
    # XLA rounds the same arithmetic alike here; the stated bound is 1e-9 relative.
    a, b = small.flight.phase_end.to_array(), run.flight.phase_end.to_array()[:700]
    assert np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)) < 1e-9
    np.testing.assert_array_equal(small.inserted, run.inserted[:700])


def test_every_design_column_is_recorded(run):
    assert list(run.samples)[:8] == list(aj.batch._monte_carlo.DESIGN_COLUMNS)
    np.testing.assert_array_equal(run.samples["coast1_s"], float(STUDY_B.coast_s[0]))
    assert set(SPEC) <= set(run.samples) <= set(aj.PARAMETER_NAMES)


def test_outcome_of_a_sample_is_its_flight(run):
    """Sample 17 re-flown alone with `fly`, from its recorded parameters."""
    i = 17
    d = aj.Design([run.samples[f"isp{n}_s"][i] for n in (1, 2, 3)],
                  [run.samples[f"mdot{n}_kgs"][i] for n in (1, 2, 3)],
                  [run.samples["coast1_s"][i], run.samples["coast2_s"][i]])
    v0 = aj.Vehicle.from_shares(warn=False)
    v = aj.Vehicle(v0.propellant_kg, [run.samples[f"structure{n}_kg"][i] for n in (1, 2, 3)],
                   v0.payload_kg)
    s = aj.Scenario(gamma0_deg=run.samples["gamma0_deg"][i],
                    density_scale=run.samples["density_scale"][i])
    f = aj.fly(d, v, s, rtol=1e-12, atol=1e-12)
    assert int(f.status) == run.flight.status[i]
    assert float(f.final.r_km) == pytest.approx(run.flight.final.r_km[i], rel=1e-7)
    assert float(f.final.V_kms) == pytest.approx(run.flight.final.V_kms[i], rel=1e-7)


@pytest.mark.parametrize("design, expected", [(STUDY_B, 1.0), (PICK, 0.0)])
def test_zero_dispersion_gives_the_nominal_verdict(design, expected):
    res = aj.monte_carlo(design, aj.Dispersions({}), n=64, seed=0)
    nominal = aj.reached_target(aj.fly(design, rtol=1e-12, atol=1e-12))
    assert res.probability == expected == float(nominal)
    assert res.interval[0] <= res.probability <= res.interval[1]


def test_early_stop_is_a_prefix_of_the_full_run(run):
    early = aj.monte_carlo(STUDY_B, n=3000, seed=11, chunk_size=1024, max_half_width=0.01)
    assert early.stopped_early and early.n == 1024
    low, high = early.interval
    assert 0.5 * (high - low) <= 0.01
    np.testing.assert_array_equal(early.inserted, run.inserted[:1024])


def test_summary_percentiles_are_of_the_samples(run):
    s = run.summary()
    rp = run.flight.orbit.rp_km
    assert s["percentiles"]["rp_km"]["p50"] == pytest.approx(np.percentile(rp, 50,
                                                                           method="nearest"))
    assert s["inserted"] == int(run.inserted.sum()) and s["n"] == 3000
    assert s["ci_low"] <= s["probability"] <= s["ci_high"]
    json.dumps(s, allow_nan=False)


# ---- spec errors --------------------------------------------------------------------------


@pytest.mark.parametrize("text, needle", [
    ('[isp9_s]\ndistribution = "normal"\nsigma = 1\n', "isp9_s"),
    ('[gamma0_deg]\ndistribution = "cauchy"\nsigma = 1\n', "distribution"),
    ('[gamma0_deg]\ndistribution = "normal"\nsigma = -1\n', "sigma"),
    ('[gamma0_deg]\ndistribution = "normal"\nsigm = 1\n', "sigm"),
    ('[gamma0_deg]\ndistribution = "uniform"\nlower = 1\n', "upper"),
    ("not toml = = 3", "TOML"),
])
def test_bad_spec_file_is_one_line(tmp_path, text, needle):
    path = tmp_path / "spec.toml"
    path.write_text(text)
    with pytest.raises(ValueError) as err:
        aj.load_dispersions(path)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_spec_that_leaves_the_domain_is_refused():
    spec = aj.Dispersions({"drag_coefficient": aj.Normal(0.2)})  # C_D 0.5 ± 6 × 0.2 < 0
    with pytest.raises(ValueError, match="drag_coefficient.*truncated_normal"):
        aj.monte_carlo(STUDY_B, spec, n=10)


def test_spec_file_round_trip(tmp_path):
    from ascent_jax.batch._dispersions import dispersions_toml

    path = tmp_path / "default.toml"
    path.write_text(dispersions_toml(SPEC))
    assert aj.load_dispersions(path).as_dict() == SPEC.as_dict()


# ---- the command line ---------------------------------------------------------------------


@pytest.mark.slow
def test_cli_writes_samples_summary_and_figures(tmp_path, capsys):
    out = tmp_path / "mc"
    rc = cli_main(["dispersion", "--out", str(out), "--n", "300", "--seed", "2", "--isp",
                   *map(str, np.asarray(STUDY_B.isp_s)), "--mdot",
                   *map(str, np.asarray(STUDY_B.mdot_kgs)), "--coast1",
                   str(float(STUDY_B.coast_s[0])), "--coast2", str(float(STUDY_B.coast_s[1])),
                   "--quiet"])
    assert rc == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("batched call (without compile):")
    assert lines[1].startswith("compile:")
    assert sorted(n for n in os.listdir(out) if not n.startswith(".ascent_jax")) == [
        "apsides.png", "apsis_histograms.png", "fan.png", "ground_tracks.png", "samples.csv",
        "summary.json"]
    rows = (out / "samples.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert header[:8] == list(aj.batch._monte_carlo.DESIGN_COLUMNS)
    outcomes = list(aj.cli._dispersion.OUTCOME_COLUMNS)
    assert outcomes == ["status", "r_km", "V_kms", "gamma_deg", "a_km", "e", "rp_km", "ra_km",
                        "inserted", "inclination_deg", "max_q_kPa", "max_q_t_s", "max_axial_g",
                        "max_axial_t_s"]
    assert header[-len(outcomes):] == outcomes
    assert set(header[:-len(outcomes)]) <= set(aj.PARAMETER_NAMES) and len(rows) == 301
    summary = json.loads((out / "summary.json").read_text())
    for key in ("n", "inserted", "probability", "ci_low", "ci_high", "wall_s", "compile_s",
                "percentiles", "dispersions"):
        assert key in summary
    direct = aj.monte_carlo(STUDY_B, n=300, seed=2)
    assert summary["inserted"] == int(direct.inserted.sum())
    # The result file is written last, and the manifest names it last.
    names = [n for n in os.listdir(out) if not n.startswith(".ascent_jax")]
    assert max(names, key=lambda n: os.stat(out / n).st_mtime_ns) == "summary.json"
    assert aj.io.run_complete(out) and aj.io.read_manifest(out)["files"][-1] == "summary.json"


@pytest.mark.parametrize("argv, needle", [
    (["--n", "10"], "design"),
    (["--motors", "1D", "2B", "3Z", "--n", "10"], "3Z"),
    (["--motors", "1D", "2B", "3C", "--n", "0"], "--n"),
    (["--motors", "1D", "2B", "3C", "--dispersions", "missing.toml"], "missing.toml"),
    (["--design", "nowhere.json", "--study", "b"], "nowhere.json"),
    (["--motors", "1D", "2B", "3C", "--coast1", "-1"], "--coast1"),
])
def test_cli_bad_input_exits_2_with_one_line(argv, needle, tmp_path, capsys):
    assert cli_main(["dispersion", "--out", str(tmp_path / "o"), *argv, "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


@pytest.mark.parametrize("design", [["--motors", "1D", "2B", "3C"],
                                    ["--isp", "260", "250", "280", "--mdot", "380", "90", "20"]])
def test_cli_refuses_study_without_a_design_file(design, tmp_path, capsys):
    """--study names a study of a --design file: with --motors (or --isp/--mdot) it would be
    dropped, so it is a one-line error naming both flags, before any work."""
    out = tmp_path / "o"
    rc = cli_main(["dispersion", "--out", str(out), *design, "--study", "b", "--n", "10",
                   "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert "--study" in err[0] and design[0] in err[0] and "--design" in err[0]
    assert not out.exists()


@pytest.mark.slow
def test_cli_reads_a_design_result(tmp_path, capsys):
    # The layout of the main job's result.json: target, criterion, provenance, studies.
    result = {"target": {"rp_km": 6478.14, "ra_km": 6578.14},
              "studies": {"b": {"isp_s": np.asarray(STUDY_B.isp_s).tolist(),
                                "mdot_kgs": np.asarray(STUDY_B.mdot_kgs).tolist(),
                                "coast1_s": float(STUDY_B.coast_s[0]),
                                "coast2_s": float(STUDY_B.coast_s[1])}}}
    (tmp_path / "result.json").write_text(json.dumps(result))
    rc = cli_main(["dispersion", "--out", str(tmp_path / "o"), "--n", "50", "--design",
                   str(tmp_path / "result.json"), "--study", "b", "--quiet"])
    assert rc == 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["design"]["study"] == "b"
    assert summary["design"]["coast_s"] == pytest.approx(np.asarray(STUDY_B.coast_s).tolist())


@pytest.mark.slow
def test_two_devices_draw_the_same_samples_and_outcomes(run, tmp_path):
    out = tmp_path / "two.npz"
    script = textwrap.dedent(f"""
        import numpy as np, jax
        import ascent_jax as aj
        assert len(jax.devices()) == 2, jax.devices()
        d = aj.Design({np.asarray(STUDY_B.isp_s).tolist()}, {np.asarray(STUDY_B.mdot_kgs).tolist()},
                      {np.asarray(STUDY_B.coast_s).tolist()})
        r = aj.monte_carlo(d, n=3000, seed=11, chunk_size=512)
        np.savez({str(out)!r}, status=r.flight.status, ends=r.flight.phase_end.to_array(),
                 **r.samples)
    """)
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2",
               JAX_PLATFORMS="cpu")
    subprocess.run([sys.executable, "-c", script], check=True, env=env, timeout=600)
    two = np.load(out)
    for name, values in run.samples.items():
        np.testing.assert_array_equal(two[name], values)
    np.testing.assert_array_equal(two["status"], run.flight.status)
    b = run.flight.phase_end.to_array()
    assert np.max(np.abs(two["ends"] - b) / np.maximum(np.abs(b), 1e-300)) < 1e-9
