"""Tests of the reference-trajectory 2PBVP solver (SPEC §7)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.reference import (
    BVPStatus,
    costate_rhs,
    hamiltonian,
    optimal_control,
    solve_reference,
    solve_reference_for_gamma0,
)
from ascent_jax.reference import _shooting as _bvp

from .scipy_bvp import (
    _A,
    _T,
    MU,
    RE,
    RF,
    VF,
    _scipy_linear_guess,
    hand_costate_rhs,
    scipy_solve,
)


@pytest.fixture(scope="module")
def scipy_refs():
    """scipy references for V0 = 0.01 at tf ∈ {350, 400, 450, 555}, tol 1e-8.

    scipy cannot reach tol 1e-10 here: from its own 1e-8 solution it exceeds 200 000 mesh
    nodes (the lift-off transient with V0 = 0.01 km/s), so the references are at 1e-8.
    Initial guesses: the linear guess at 350 s (scipy converges from it there), then scipy's
    own continuation in tf, each solve starting from the previous solution at the same τ;
    scipy fails from the linear guess beyond ~500 s, so 555 s needs the continuation.
    """
    tau = np.linspace(0.0, 1.0, 201) ** 2
    y = _scipy_linear_guess(tau, 0.01)
    out = {}
    for tf in [350.0, 400.0, 450.0, 500.0, 555.0]:
        sol = scipy_solve(tf, 0.01, tau, y, 1e-8)
        assert sol.success, (tf, sol.message)
        tau, y = sol.x, sol.y
        out[tf] = sol
    return out


# ---------------------------------------------------------------------------------------------


def test_costates_autodiff_match_hand_derivation():
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = np.array([RE + rng.uniform(0, 200), rng.uniform(0.05, 8.0), rng.uniform(-0.5, 1.5)])
        lam = rng.normal(size=3) * np.array([1e-3, 1e-2, 1.0])
        for mu, R in [(MU, 1.0), (1.0, 2.5)]:
            got = np.asarray(costate_rhs(jnp.asarray(x), jnp.asarray(lam), mu, R))
            want = hand_costate_rhs(x, lam, mu, R)
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15 * np.abs(want).max())


def test_optimal_control_stationary():
    x = jnp.array([RE + 50.0, 2.0, 0.7])
    lam = jnp.array([1e-3, -0.03, 0.2])
    u = optimal_control(lam, 3.0)
    dHdu = jax.grad(hamiltonian, argnums=2)(x, lam, u, MU, 3.0)
    assert abs(float(dHdu)) < 1e-15


@pytest.fixture(scope="module")
def sol555():
    return solve_reference(555.0, v0_kms=0.01, continuation_from=350.0, continuation_steps=4)


def test_spec_gamma0_at_555(sol555):
    # SPEC §7: scipy solve_bvp gives γ(0) = 88.92° (V0 = 0.01) and 80.49° (V0 = 0.1).
    assert sol555.status == BVPStatus.success
    assert abs(float(sol555.gamma0_deg) - 88.92) < 0.005
    s01 = solve_reference(555.0, v0_kms=0.1, continuation_from=350.0, continuation_steps=4)
    assert s01.status == BVPStatus.success
    assert abs(float(s01.gamma0_deg) - 80.49) < 0.005


def test_against_scipy(scipy_refs, sol555):
    prev = None
    for tf in [350.0, 400.0, 450.0, 555.0]:
        ref = scipy_refs[tf]
        sol = sol555 if tf == 555.0 else solve_reference(tf, v0_kms=0.01, guess=prev)
        prev = sol
        assert sol.status == BVPStatus.success, (tf, sol.message)
        g_ref = np.rad2deg(ref.y[2, 0])
        print(f"tf={tf}: dgamma0={float(sol.gamma0_deg) - g_ref:.2e} deg, "
              f"dJ/J={float(sol.J) / (ref.y[6, -1] * _A**2 * _T) - 1:.2e}")
        assert abs(float(sol.gamma0_deg) - g_ref) < 1e-6, (tf, float(sol.gamma0_deg), g_ref)
        J_ref = ref.y[6, -1] * _A**2 * _T
        assert abs(float(sol.J) / J_ref - 1.0) < 1e-8, (tf, float(sol.J), J_ref)
        # u1 on a grid, relative to max |u1|.
        ts = np.linspace(0.0, tf, 301)
        u_ref = -ref.sol(ts / tf)[4] / 2.0 * _A
        u = np.asarray(sol.evaluate(jnp.asarray(ts)).u1)
        du = np.max(np.abs(u - u_ref)) / np.max(np.abs(u_ref))
        print(f"tf={tf}: max|du1|/max|u1| = {du:.2e}")
        assert du < 1e-6


def test_necessary_conditions(sol555):
    ts = jnp.linspace(0.0, 555.0, 401)
    tr = sol555.evaluate(ts)
    x = jnp.stack([tr.r, tr.v, tr.gamma], axis=1)
    dHdu = jax.vmap(jax.grad(hamiltonian, argnums=2), in_axes=(0, 0, 0, None, None))(
        x, tr.lam, tr.u1, MU, 1.0
    )
    scale = float(jnp.max(jnp.abs(tr.u1)))
    assert float(jnp.max(jnp.abs(dHdu))) < 1e-12 * scale
    # Autonomous problem: H is constant along the extremal. Tolerance 1e-8 relative to the
    # size of the R u1² term.
    h = np.asarray(tr.hamiltonian)
    assert np.ptp(h) < 1e-8 * scale**2
    # Boundary conditions.
    np.testing.assert_allclose(float(tr.r[0]), RE, rtol=1e-14)
    np.testing.assert_allclose(float(tr.r[-1]), RF, rtol=1e-11)
    np.testing.assert_allclose(float(tr.v[-1]), VF, rtol=1e-11)
    assert abs(float(tr.gamma[-1])) < 1e-10
    assert abs(float(tr.lam[0, 2])) == 0.0


def test_gamma0_mode():
    sol = solve_reference_for_gamma0(70.1, v0_kms=0.01)
    assert sol.status == BVPStatus.success, sol.message
    assert abs(float(sol.gamma0_deg) - 70.1) < 1e-8
    # SPEC §7: near 345 s for V0 = 0.01 km/s.
    assert 335.0 < float(sol.tf) < 355.0
    check = solve_reference(float(sol.tf), v0_kms=0.01, guess=sol)
    assert abs(float(check.gamma0_deg) - 70.1) < 1e-8


def test_failure_is_reported_not_raised():
    sol = solve_reference(555.0, v0_kms=0.01, max_steps=2, method="newton")
    assert sol.status != BVPStatus.success
    assert not bool(sol.ok)


@pytest.mark.slow
def test_linear_guess_robust_300_to_800():
    """tf across 300–800 s converges from the linear guess: one batched call, each tf solved
    independently from the same guess. Five of the grid 300:25:800 (all 21 pass too, but take
    five minutes of the suite on a 2-core machine)."""
    tfs = np.array([300.0, 425.0, 550.0, 675.0, 800.0])
    sol = solve_reference(tfs, v0_kms=0.01)
    ok = np.asarray(sol.ok)
    assert ok.shape == tfs.shape
    assert ok.all(), tfs[~ok]
    assert float(np.max(np.asarray(sol.residual_norm))) < 1e-9


def test_scipy_fails_from_linear_guess_at_long_tf():
    """Recorded fact (SPEC §7): from the same linear guess scipy solve_bvp (tol 1e-8) converges
    for tf ≤ 500 s and fails for tf = 525 … 800 s. Checked here at 550 s with a node cap so
    that the failure is quick; ascent_jax converges there from the same guess."""
    tau = np.linspace(0.0, 1.0, 101) ** 2
    sol = scipy_solve(550.0, 0.01, tau, _scipy_linear_guess(tau, 0.01), 1e-8, max_nodes=5000)
    assert not sol.success
    ours = solve_reference(550.0, v0_kms=0.01)
    assert ours.status == BVPStatus.success


def test_module_constants():
    assert _bvp.R_TARGET_KM == RF and _bvp.V_TARGET_KMS == VF


@pytest.mark.parametrize("gamma0", [0.5, 30.0, 60.0, 89.99])
def test_an_unreachable_launch_angle_is_a_status_with_the_reached_range(gamma0):
    sol = solve_reference_for_gamma0(gamma0, v0_kms=0.01)
    assert aj.bvp_status_name(sol.status) == "gamma0_not_reached"
    lo, hi = sol.gamma0_range_deg
    # The bracket 300–800 s reaches 62.3°–89.0° (V0 = 0.01 km/s), monotone in tf.
    assert 62.0 < lo < 62.6 and 88.8 < hi < 89.1
    assert not lo <= gamma0 <= hi
    # The solution returned is the scanned one nearest the request, and it converged.
    assert float(sol.gamma0_deg) == pytest.approx(lo if gamma0 < lo else hi, abs=1e-9)


def test_reachable_angles_are_hit_inside_the_bracket():
    for gamma0 in (65.0, 85.0):
        sol = solve_reference_for_gamma0(gamma0, v0_kms=0.01)
        assert sol.status == BVPStatus.success, (gamma0, sol.message)
        assert abs(float(sol.gamma0_deg) - gamma0) < 1e-8
        assert 300.0 <= float(sol.tf) <= 800.0
