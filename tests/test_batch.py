"""The batched engine `fly_batch` against `fly`: values, statuses, semantics, batch independence."""

import os
import subprocess
import sys
import textwrap

import equinox as eqx
import jax
import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax import Status

from .helpers import fly_each

# The study-(b) design of the main job (a continuous design that reaches the target orbit).
STUDY_B = aj.Design([272.3286432953248, 256.2533361994807, 279.9937199588445],
                    [220.30767975317565, 625.6046081598739, 119.95316425361928],
                    [138.63762859837982, 130.64503510344122])
VEHICLE = aj.Vehicle.from_shares(warn=False)



def fly_tight(d, v, s):
    return fly_each(d, v, s)


def fly8(d, v, s):
    return fly_each(d, v, s, tol=1e-8)



def dispersed(n, seed=0):
    rng = np.random.default_rng(seed)
    isp = np.asarray(STUDY_B.isp_s) * (1 + 0.005 * rng.standard_normal((n, 3)))
    mdot = np.asarray(STUDY_B.mdot_kgs) * (1 + 0.01 * rng.standard_normal((n, 3)))
    coast = np.asarray(STUDY_B.coast_s) + rng.uniform(-20, 20, (n, 2))
    return aj.Design(isp, mdot, coast)


def members(design, vehicle=VEHICLE, scenario=None):
    from ascent_jax.batch._engine import batch_size, broadcast_members

    scenario = aj.Scenario() if scenario is None else scenario
    n = batch_size(design=design, vehicle=vehicle, scenario=scenario)
    return broadcast_members(n, design=design, vehicle=vehicle, scenario=scenario)


def assert_states_close(got, want, tol):
    """x, r, V, m to `tol` relative; γ to `tol` rad (it passes through 0)."""
    for name in ("x_km", "r_km", "V_kms", "m_kg"):
        assert rel(getattr(got, name), getattr(want, name)) < tol, name
    np.testing.assert_allclose(got.gamma_rad, want.gamma_rad, rtol=0, atol=tol)


def rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))


@pytest.fixture(scope="module")
def sample():
    d = dispersed(24)
    return d, fly_tight(*members(d))


def test_terminal_state_against_tight_fly(sample):
    design, ref = sample
    got = aj.fly_batch(design, chunk_size=16)
    np.testing.assert_array_equal(got.status, np.asarray(ref.status))
    assert np.all(got.status == Status.OK)
    # At rtol 1e-8 the engine is as accurate as `fly` at 1e-8, within a factor 2, member by
    # member: 2e-9 relative above the atmosphere, up to ~1e-6 in V for a member re-entering
    # at t_final (drag then changes V fast), for both.
    f8 = fly8(*members(design))
    for name in ("r_km", "V_kms"):
        truth = np.asarray(getattr(ref.final, name))
        err = np.abs(getattr(got.final, name) - truth) / truth
        err8 = np.abs(np.asarray(getattr(f8.final, name)) - truth) / truth
        assert np.all(err <= 2.0 * err8 + 1e-9), (name, err.max(), err8.max())
    high = got.final.r_km > aj.R_EARTH_KM + 80.0
    assert high.sum() >= 12 and rel(got.final.V_kms[high], ref.final.V_kms[high]) < 1e-8
    np.testing.assert_allclose(got.final.gamma_rad, ref.final.gamma_rad, rtol=0, atol=1e-6)
    np.testing.assert_allclose(got.final.m_kg, ref.final.m_kg, rtol=1e-12)
    np.testing.assert_allclose(got.phase_end_t_s, ref.phase_end_t_s, rtol=1e-12)
    # Peak altitude: the engine takes the Hermite maximum of every step, `fly` refines a
    # 33-sample grid per phase; they agree to tens of metres.
    np.testing.assert_allclose(got.max_alt_km, ref.max_alt_km, rtol=0, atol=0.05)


def test_tight_engine_converges_to_fly(sample):
    design, ref = sample
    got = aj.fly_batch(design, rtol=1e-12, atol=1e-12, chunk_size=16)
    assert_states_close(got.phase_end, ref.phase_end, 1e-9)
    # rp of a near-radial fall (rp ~ 1 km) is ill-conditioned: 1e-6 km absolute there.
    np.testing.assert_allclose(got.orbit.rp_km, ref.orbit.rp_km, rtol=1e-9, atol=1e-6)


def test_per_member_vehicle_and_scenario_fields():
    n = 6
    vehicle = aj.Vehicle(VEHICLE.propellant_kg, VEHICLE.structure_kg,
                         payload_kg=np.linspace(10.0, 80.0, n),
                         drag_coefficient=np.linspace(0.3, 0.8, n))
    scenario = aj.Scenario(gamma0_deg=np.linspace(60.0, 85.0, n),
                           atmosphere=aj.ExponentialAtmosphere(scale_height_km=np.full(n, 7.0)),
                           density_scale=np.linspace(0.8, 1.2, n))
    got = aj.fly_batch(STUDY_B, vehicle, scenario, rtol=1e-11, atol=1e-11)
    ref = fly_tight(*members(STUDY_B, vehicle, scenario))
    np.testing.assert_array_equal(got.status, np.asarray(ref.status))
    assert_states_close(got.phase_end, ref.phase_end, 1e-8)
    # The two flattest launches (60°, 65°) fall back; after the last burnout of the others
    # only the payload flies on.
    assert got.status.tolist() == [Status.IMPACT] * 2 + [Status.OK] * 4
    np.testing.assert_allclose(got.final.m_kg[2:], vehicle.payload_kg[2:], rtol=1e-12)


def mixed_batch():
    """A normal member, a NaN Isp, a non-flying stage 1 (1A) and one that needs many steps."""
    c1a = aj.Design.from_catalogue(["1A", "2B", "3C"])
    isp = np.stack([STUDY_B.isp_s, STUDY_B.isp_s, c1a.isp_s, STUDY_B.isp_s])
    mdot = np.stack([STUDY_B.mdot_kgs, STUDY_B.mdot_kgs, c1a.mdot_kgs, STUDY_B.mdot_kgs])
    design = aj.Design(isp, mdot, np.stack([STUDY_B.coast_s] * 4))
    nan_isp = np.asarray(design.isp_s).copy()
    nan_isp[1, 0] = np.nan
    design = eqx.tree_at(lambda d: d.isp_s, design, nan_isp)
    # A final coast of 2e5 s (about 40 revolutions) needs far more steps than the others.
    scenario = aj.Scenario(t_final_s=np.array([555.0, 555.0, 555.0, 2e5]))
    return design, scenario


@pytest.mark.slow
def test_each_member_gets_its_own_status():
    design, scenario = mixed_batch()
    got = aj.fly_batch(design, scenario=scenario, max_steps=80)
    assert got.status.tolist() == [Status.OK, Status.NONFINITE, Status.IMPACT, Status.MAX_STEPS]
    # NaN input: frozen at the launch state, at t = 0, in every batch.
    assert got.t_s[1] == 0.0 and np.all(got.phase_end_t_s[1] == 0.0)
    np.testing.assert_array_equal(got.final.to_array()[1],
                                  aj.Scenario().initial_state(VEHICLE).to_array())
    # Impact: 1A cannot lift the vehicle; the state is frozen 1 mm below the surface.
    assert abs(got.final.r_km[2] - (aj.R_EARTH_KM - 1e-6)) < 1e-9
    assert np.all(got.phase_end_t_s[2] == got.t_s[2]) and got.t_s[2] < 20.0
    # Step limit: frozen where it stopped, after exactly max_steps attempts.
    assert got.iterations[3] == 80 and got.t_s[3] < 2e5
    # Each member is the same flight alone, to the last bit: the normal one, and the
    # step-limited one freezes at the same point.
    for k in range(4):
        alone = aj.fly_batch(jax.tree_util.tree_map(lambda a, k=k: a[k], design),
                             scenario=aj.Scenario(t_final_s=float(scenario.t_final_s[k])),
                             max_steps=80)
        assert alone.status[0] == got.status[k]
        np.testing.assert_array_equal(got.phase_end.to_array()[k],
                                      alone.phase_end.to_array()[0])
        np.testing.assert_array_equal(got.phase_end_t_s[k], alone.phase_end_t_s[0])


def test_statuses_match_fly():
    design, scenario = mixed_batch()
    got = aj.fly_batch(design, scenario=scenario)
    ref = jax.jit(jax.vmap(lambda d, t: aj.fly(d, scenario=aj.Scenario(t_final_s=t))))(
        design, scenario.t_final_s)
    np.testing.assert_array_equal(got.status, np.asarray(ref.status))
    # The long flight re-enters and strikes the ground: both locate the same impact.
    np.testing.assert_allclose(got.t_s[2:], np.asarray(ref.t_s)[2:], rtol=1e-7)
    np.testing.assert_allclose(got.final.to_array()[2:], np.asarray(ref.final.to_array())[2:],
                               rtol=1e-6, atol=1e-6)
    assert got.t_s[1] == float(ref.t_s[1]) == 0.0


def test_late_burnout_ends_the_flight_there():
    scenario = aj.Scenario(t_final_s=100.0)  # before stage 2 lights (burn 1 + coast 1 = 181 s)
    got = aj.fly_batch(STUDY_B, scenario=scenario)
    ref = aj.fly(STUDY_B, scenario=scenario, rtol=1e-12, atol=1e-12)
    assert got.status[0] == ref.status == Status.OK
    np.testing.assert_allclose(got.phase_end_t_s[0], ref.phase_end_t_s, rtol=1e-12)
    assert got.t_s[0] == pytest.approx(float(ref.phase_end_t_s[4]), rel=1e-12)
    assert rel(got.final.r_km, ref.final.r_km) < 1e-8


@pytest.mark.slow
def test_results_do_not_depend_on_batch_or_chunk():
    design = dispersed(300, seed=3)
    a = aj.fly_batch(design, chunk_size=64)
    b = aj.fly_batch(design, chunk_size=1024)
    c = aj.fly_batch(jax.tree_util.tree_map(lambda x: x[137:141], design))
    for x, y in ((a, b), (jax.tree_util.tree_map(lambda v: v[137:141], a), c)):
        for u, v in zip(jax.tree_util.tree_leaves(x), jax.tree_util.tree_leaves(y), strict=True):
            np.testing.assert_array_equal(u, v)




@pytest.mark.slow
def test_a_shared_vehicle_and_scenario_fly_as_per_member_copies():
    """A vehicle or scenario that no member changes travels once per chunk (`Shared`); the
    flights are bit for bit those of the same values given to every member (from a site: the
    sweep's tests cover the planar default)."""
    from ascent_jax.batch._engine import shared_members

    design = dispersed(40, seed=5)
    scenario = aj.Scenario(latitude_deg=-1.0, longitude_deg=136.0,
                           earth_rotation_rad_s=7.292115e-5)
    own, shared = shared_members(40, design, VEHICLE, scenario)
    assert own[1] is None and own[2] is None
    assert shared.vehicle is not None and shared.scenario is not None
    a = aj.fly_batch(design, VEHICLE, scenario, chunk_size=16)
    # One field given per member makes the vehicle and the scenario each member's own.
    vehicle = eqx.tree_at(lambda v: v.payload_kg, VEHICLE, np.full(40, VEHICLE.payload_kg))
    scn = eqx.tree_at(lambda s: s.v0_kms, scenario, np.full(40, scenario.v0_kms))
    own, shared = shared_members(40, design, vehicle, scn)
    assert shared.vehicle is None and shared.scenario is None
    b = aj.fly_batch(design, vehicle, scn, chunk_size=16)
    leaves = jax.tree_util.tree_leaves_with_path(a)
    assert len(leaves) == len(jax.tree_util.tree_leaves(b)) > 20
    for (path, u), v in zip(leaves, jax.tree_util.tree_leaves(b), strict=True):
        np.testing.assert_array_equal(u, v, err_msg=jax.tree_util.keystr(path))


@pytest.mark.slow
def test_two_devices_agree_with_one(tmp_path):
    design = dispersed(300, seed=4)
    out = tmp_path / "two.npz"
    script = textwrap.dedent(f"""
        import numpy as np, jax
        import ascent_jax as aj
        assert len(jax.devices()) == 2, jax.devices()
        d = aj.Design(np.load({str(tmp_path / 'in.npz')!r})["isp"],
                      np.load({str(tmp_path / 'in.npz')!r})["mdot"],
                      np.load({str(tmp_path / 'in.npz')!r})["coast"])
        r = aj.fly_batch(d, chunk_size=128)
        np.savez({str(out)!r}, status=r.status, ends=r.phase_end.to_array(), peak=r.max_alt_km)
    """)
    np.savez(tmp_path / "in.npz", isp=design.isp_s, mdot=design.mdot_kgs, coast=design.coast_s)
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2",
               JAX_PLATFORMS="cpu")
    subprocess.run([sys.executable, "-c", script], check=True, env=env, timeout=600)
    two = np.load(out)
    one = aj.fly_batch(design, chunk_size=128)
    np.testing.assert_array_equal(two["status"], one.status)
    # Stated bound: 1e-9 relative (XLA may round another device layout differently).
    assert rel(two["ends"], one.phase_end.to_array()) < 1e-9
    np.testing.assert_allclose(two["peak"], one.max_alt_km, rtol=1e-9)


def test_batch_shape_mismatch_names_both_fields():
    design = dispersed(5)
    vehicle = aj.Vehicle(VEHICLE.propellant_kg, VEHICLE.structure_kg,
                         payload_kg=np.full(7, 50.0))
    with pytest.raises(ValueError, match=r"vehicle\.payload_kg.*7.*design\.isp_s.*5"):
        aj.fly_batch(design, vehicle)


@pytest.mark.parametrize("kw, field", [(dict(rtol=-1.0), "rtol"), (dict(atol=0.0), "atol"),
                                       (dict(max_steps=0), "max_steps"),
                                       (dict(chunk_size=1.5), "chunk_size"),
                                       (dict(straggler_div=0), "straggler_div"),
                                       (dict(devices=[]), "devices")])
def test_bad_options_name_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        aj.fly_batch(STUDY_B, **kw)


def _denser_air(h_km):
    # A plain-function atmosphere: twice the default exponential (2 × 1.225 is exact).
    import jax.numpy as jnp

    return 2.45 * jnp.exp(-jnp.maximum(jnp.asarray(h_km), -5.0) / 7.2)


def test_fly_batch_takes_a_plain_function_atmosphere_as_fly_does():
    # Guards issue 21 item 12: fly_batch refused a plain-function atmosphere that fly takes.
    design = aj.Design.from_catalogue(["1D", "2B", "3C"], 214.0)
    as_function = aj.Scenario(atmosphere=_denser_air)
    as_module = aj.Scenario(atmosphere=aj.ExponentialAtmosphere(rho0_kgm3=2.45))
    batch = aj.fly_batch(design, scenario=as_function)
    single = aj.fly(design, scenario=as_function, rtol=1e-8, atol=1e-8)
    assert int(batch.status[0]) == int(single.status)
    assert rel(batch.final.r_km[0], single.final.r_km) < 1e-6
    module = aj.fly_batch(design, scenario=as_module)  # the same density, as a module
    np.testing.assert_allclose(batch.final.r_km, module.final.r_km, rtol=1e-12)


def test_an_empty_batch_is_one_line_naming_the_field():
    # Guards issue 21 item 13: an empty batch gave a multi-line JAX error.
    empty = aj.Design(np.full((0, 3), 250.0), np.full((0, 3), 100.0))
    with pytest.raises(ValueError, match=r"^design\.isp_s has batch size 0; a batch needs at "
                                         r"least one member$"):
        aj.fly_batch(empty)
