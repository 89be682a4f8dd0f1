"""Sweep (issue #3): members against `fly`, chunking, sharding, CSV and CLI."""

import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.batch import coast_grid, sweep
from ascent_jax.cli import _sweep as _sweep_cli
from ascent_jax.cli import main as cli_main

# One small grid for the whole module, so that every test reuses the same executables.
GRID = dict(coast1_s=[0.0, 50.0, 214.0, 290.0], stage1=["1A", "1D", "1E"],
            stage2=["2B", "2F"], stage3=["3C", "3E"])
CHUNK = 32


@pytest.fixture(scope="module")
def result():
    return sweep(**GRID, chunk_size=CHUNK)


@pytest.fixture(scope="module")
def reference(result):
    """Independent truth: `fly` itself at rtol = atol = 1e-12, one design per member."""
    cat = aj.load_catalogue()
    codes = list(zip(result.stage1, result.stage2, result.stage3, strict=True))
    design = aj.Design(
        isp_s=np.array([[cat[c].isp_s for c in cc] for cc in codes]),
        mdot_kgs=np.array([[cat[c].mdot_kgs for c in cc] for cc in codes]),
        coast_s=np.stack([result.coast1_s, result.coast2_s], -1),
    )
    vehicle = aj.Vehicle.from_shares(warn=False)
    return jax.jit(jax.vmap(lambda d: aj.fly(d, vehicle, rtol=1e-12, atol=1e-12)))(design)


def _rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return np.abs(a - b) / np.maximum(np.abs(b), 1e-300)


def test_grid_layout(result):
    assert len(result) == 3 * 2 * 2 * 4
    assert result.grid_shape == (3, 2, 2, 4, 1)
    i = result.index(("1D", "2F", "3E"), 214.0)
    assert (result.stage1[i], result.stage2[i], result.stage3[i]) == ("1D", "2F", "3E")
    assert result.coast1_s[i] == 214.0
    assert np.all(result.grid(result.coast1_s)[0, 0, 0, :, 0] == GRID["coast1_s"])


def test_members_match_fly(result, reference):
    np.testing.assert_array_equal(result.status, np.asarray(reference.status))
    # The accuracy target of the fast path: terminal r and V within 1e-7 relative.
    assert _rel(result.final.r_km, reference.final.r_km).max() < 1e-7
    assert _rel(result.final.V_kms, reference.final.V_kms).max() < 1e-7
    np.testing.assert_allclose(result.final.gamma_rad, reference.final.gamma_rad, atol=1e-6)
    np.testing.assert_allclose(result.final.m_kg, reference.final.m_kg, rtol=1e-10)
    np.testing.assert_allclose(result.t_s, reference.t_s, rtol=1e-10)
    np.testing.assert_allclose(result.phase_end.to_array(), reference.phase_end.to_array(),
                               rtol=1e-7, atol=1e-6)
    np.testing.assert_allclose(result.phase_end_t_s, reference.phase_end_t_s, rtol=1e-10)
    # `fly` refines its peak from 33 samples per phase; agreement to tens of metres.
    np.testing.assert_allclose(result.max_alt_km, reference.max_alt_km, atol=0.05)
    np.testing.assert_allclose(result.orbit.rp_km, reference.orbit.rp_km, rtol=1e-6)


def test_study_combination_checked_numbers(result):
    """1D+2B+3C, no coast: rp 878.02 km, ra 8579.38 km (an independent scipy flight, SPEC §8a)."""
    i = result.index(("1D", "2B", "3C"), 0.0)
    assert result.status[i] == aj.Status.OK
    assert abs(result.orbit.rp_km[i] - 878.02) < 0.01
    assert abs(result.orbit.ra_km[i] - 8579.38) < 0.01


def test_non_flying_stage1_is_impact(result):
    m = result.stage1 == "1A"
    assert np.all(result.status[m] == aj.Status.IMPACT)
    assert np.all(result.t_s[m] < 20.0)


@pytest.mark.slow
def test_chunked_equals_unchunked_exactly(result):
    chunked = sweep(**GRID, chunk_size=8)
    for a, b in zip(jax.tree_util.tree_leaves(chunked), jax.tree_util.tree_leaves(result),
                    strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("max_steps, first_cap", [(4096, 32), (6, 4), (17, 8)])
def test_shared_burn2_equals_one_run_per_flight(max_steps, first_cap):
    """Burn 2 is flown once per (stage 1, coast 1, stage 2) and each member goes on from its
    end: every output equals flying the member from burn 2 to the end in one kernel run, bit
    for bit, also where members end at their step limit."""
    from ascent_jax.batch import _engine
    from ascent_jax.batch import _sweep as S

    vehicle, scenario = aj.Vehicle.from_shares(warn=False), aj.Scenario()
    cat = aj.load_catalogue()
    motors = tuple(S._motors(cat, k, GRID[f"stage{k}"]) for k in (1, 2, 3))
    c1, c2 = np.asarray(GRID["coast1_s"]), np.array([0.0, 40.0])
    pre, _ = S._run_prefix(motors[0], c1, vehicle, scenario)
    alive = np.flatnonzero(pre.status == int(aj.Status.OK))
    members, _, n_child = S._live_members(pre, alive, motors, c1, c2, vehicle, scenario)
    n = members[0][3].t0.shape[0]
    mesh = _engine.mesh_of(None)
    options = aj.KernelOptions(rtol=1e-8, atol=1e-8, max_steps=max_steps, first_cap=first_cap,
                               straggler_div=16)
    grouped, _, _ = S._fly_live(members, n_child // len(motors[1]), mesh=mesh, chunk_size=CHUNK,
                                progress=False, options=options)
    one, _, _ = _engine.run_chunks(_engine.slicer(members[0]), n, mesh=mesh, chunk_size=CHUNK,
                                   shared=members[1], options=options)
    assert n_child // len(motors[1]) == 4 and n == 64
    assert set(grouped) == set(one)
    for k in one:
        np.testing.assert_array_equal(grouped[k], one[k], err_msg=k)
    # The limits reach what they are meant to: none, all members within burn 2 (6 attempts;
    # some end burn 2 on their last one, the edge a second start must not add a look at), and
    # some members after it (17) while others finish.
    capped = one["status"] == int(aj.Status.MAX_STEPS)
    after = one["steps"][:, 3:].sum(1) > 0  # accepted steps after burn 2
    counts = (int(capped.sum()), int((capped & after).sum()))
    assert {4096: counts == (0, 0), 6: counts == (64, 0),
            17: 0 < counts[0] == counts[1] < 64}[max_steps], counts


@pytest.mark.slow
def test_sharded_equals_single_device(result, tmp_path):
    out = tmp_path / "sharded.npz"
    script = textwrap.dedent(f"""
        import numpy as np, jax
        import ascent_jax
        from ascent_jax.batch import sweep
        assert len(jax.devices()) == 2, jax.devices()
        r = sweep(**{GRID!r}, chunk_size={CHUNK})
        np.savez({str(out)!r}, status=r.status, final=r.final.to_array(),
                 ends=r.phase_end.to_array(), peak=r.max_alt_km, t=r.t_s)
    """)
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2",
               JAX_PLATFORMS="cpu")
    subprocess.run([sys.executable, "-c", script], check=True, env=env, timeout=600)
    got = np.load(out)
    np.testing.assert_array_equal(got["status"], result.status)
    np.testing.assert_array_equal(got["final"], result.final.to_array())
    np.testing.assert_array_equal(got["ends"], result.phase_end.to_array())
    np.testing.assert_array_equal(got["peak"], result.max_alt_km)
    np.testing.assert_array_equal(got["t"], result.t_s)


def test_coast_grid_inclusive():
    g = coast_grid(0, 300, 1)
    assert g.size == 301 and g[0] == 0 and g[-1] == 300
    assert coast_grid(0, 10, 4).tolist() == [0, 4, 8]


def test_csv_columns_rows(result, tmp_path):
    with aj.io.OutputFolder(tmp_path) as out:
        path = _sweep_cli.write_csv(result, out)
    lines = open(path).read().splitlines()
    assert lines[0] == ("stage1,stage2,stage3,coast1_s,coast2_s,status,r_km,V_kms,gamma_deg,"
                        "a_km,e,rp_km,ra_km,max_alt_km,inclination_deg,max_q_kPa,max_axial_g")
    assert len(lines) == len(result) + 1
    i = result.index(("1D", "2B", "3C"), 0.0)
    row = lines[i + 1].split(",")
    assert row[:6] == ["1D", "2B", "3C", "0", "0", "ok"]
    assert float(row[11]) == pytest.approx(float(result.orbit.rp_km[i]), rel=1e-15)
    assert [n for n in os.listdir(tmp_path) if not n.startswith(".ascent_jax")] == ["sweep.csv"]


def test_csv_atomic_on_interrupt(result, tmp_path, monkeypatch):
    target = tmp_path / "sweep.csv"

    def boom(_):
        yield ["partial"]
        raise KeyboardInterrupt

    monkeypatch.setattr(_sweep_cli, "csv_rows", boom)
    with pytest.raises(KeyboardInterrupt):
        with aj.io.OutputFolder(tmp_path) as out:
            _sweep_cli.write_csv(result, out)
    assert [n for n in os.listdir(tmp_path) if not n.startswith(".ascent_jax")] == []
    assert not target.exists() and not aj.io.run_complete(tmp_path)


@pytest.mark.parametrize(
    "argv, field",
    [
        (["--coast1", "10:0:1"], "--coast1"),
        (["--coast1", "0:10:0"], "--coast1"),
        (["--coast1=-5:10:1"], "--coast1"),
        (["--coast2", "a:b"], "--coast2"),
        (["--stage1", "2B"], "--stage1"),
        (["--stage3", "3Z"], "--stage3"),
        (["--chunk-size", "0"], "--chunk-size"),
    ],
)
def test_cli_bad_input_exits_2(argv, field, tmp_path, capsys):
    assert cli_main(["sweep", *argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0]
    assert os.listdir(tmp_path) == []


@pytest.mark.slow
def test_cli_writes_csv(tmp_path, capsys):
    rc = cli_main(["sweep", "--coast1", "0:290:290", "--stage1", "1A", "1D",
                   "--stage2", "2B", "--stage3", "3C", "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("batched call (without compile):")
    assert out[1].startswith("compile:")
    assert out[2] == "site latitude 0°, longitude 0°, azimuth 90°, non-rotating Earth"
    assert out[4].startswith("reach the target") and out[4].endswith(": 0 of 4 flights")
    # 1A cannot lift the vehicle (impact): one combination with status ok to rank.
    assert out[5].startswith("the best motor combination by periapsis radius rp")
    assert out[6].split()[0] == "1D+2B+3C" and len(out) == 7
    lines = (tmp_path / "sweep.csv").read_text().splitlines()
    assert len(lines) == 1 + 2 * 2


def test_verdict_counts_reached_flights_and_ranks_combinations(result):
    lines = _sweep_cli.verdict_lines(result, aj.TARGET, best=3)
    n_hit = int(aj.reached(result.status, result.orbit.rp_km, result.orbit.ra_km).sum())
    assert lines[0].endswith(f": {n_hit} of {len(result)} flights")
    ok = np.asarray(result.status) == aj.Status.OK
    rp = np.where(ok, np.asarray(result.orbit.rp_km), -np.inf)
    # Each combination's highest rp, best first.
    per = {}
    for i in range(len(result)):
        key = "+".join((result.stage1[i], result.stage2[i], result.stage3[i]))
        per[key] = max(per.get(key, -np.inf), rp[i])
    expect = sorted(per, key=lambda k: -per[k])[:3]
    assert lines[1].startswith("the best 3 motor combinations by periapsis radius rp")
    assert [ln.split()[0] for ln in lines[2:]] == expect
    for ln, key in zip(lines[2:], expect, strict=True):
        assert f"rp {per[key]:.2f} km" in ln


@pytest.mark.slow
def test_jit_compatible_inputs_are_plain():
    # The fast path is fed NumPy; a JAX array grid is accepted too.
    g = jnp.asarray([0.0])
    r = sweep(coast1_s=g, stage1=["1A"], stage2=["2B"], stage3=["3C"])
    assert r.status.tolist() == [aj.Status.IMPACT]
