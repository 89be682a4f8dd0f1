"""Benchmarks of the reference-trajectory solver against scipy solve_bvp (same tf, same run).

Run: python -m pytest benchmarks/test_bench_bvp.py --benchmark-only (CI: --benchmark-disable).
Both solvers target tf = 400 s, V0 = 0.01 km/s, from their linear guesses; ascent_jax at its
defaults (20 shooting segments, Dopri8 rtol = atol = 1e-12, Newton tol 1e-11), scipy at
tol = 1e-8, the tightest it reaches here (at 1e-10 it exceeds 200 000 mesh nodes after ~30 s);
the two tolerances are not the same measure, both give γ(0) to ~1e-10°.
"""

import time

import jax
import numpy as np

from ascent_jax.reference import BVPStatus, solve_reference
from tests.scipy_bvp import _scipy_linear_guess, scipy_solve

TF = 400.0
V0 = 0.01


def _scipy_solve():
    tau = np.linspace(0.0, 1.0, 101) ** 2
    return scipy_solve(TF, V0, tau, _scipy_linear_guess(tau, V0), 1e-8)


def _jax_solve():
    return jax.block_until_ready(solve_reference(TF, v0_kms=V0, method="newton"))


def test_bench_bvp_cold(benchmark):
    """Compile included: caches cleared before the single round."""

    def cold():
        jax.clear_caches()
        return _jax_solve()

    sol = benchmark.pedantic(cold, rounds=1, iterations=1, warmup_rounds=0)
    assert sol.status == BVPStatus.success


def test_bench_bvp_warm(benchmark):
    _jax_solve()  # compile outside the timing
    sol = benchmark(_jax_solve)
    assert sol.status == BVPStatus.success


def test_bench_scipy_solve_bvp(benchmark):
    sol = benchmark.pedantic(_scipy_solve, rounds=3, iterations=1)
    assert sol.success


def test_bench_ratio_same_run():
    """Warm ascent_jax vs scipy in the same process; prints the ratio (goal ≥ 10×), and checks
    that the two agree, not the ratio, which depends on the machine."""
    jsol = _jax_solve()
    t = time.perf_counter()
    for _ in range(3):
        jsol = _jax_solve()
    t_jax = (time.perf_counter() - t) / 3
    t = time.perf_counter()
    ssol = _scipy_solve()
    t_scipy = time.perf_counter() - t
    print(f"\nascent_jax warm {t_jax * 1e3:.1f} ms, scipy {t_scipy * 1e3:.1f} ms, "
          f"ratio {t_scipy / t_jax:.2f}x")
    assert ssol.success and jsol.status == BVPStatus.success
    assert abs(float(jsol.gamma0_deg) - np.rad2deg(ssol.y[2, 0])) < 1e-6
