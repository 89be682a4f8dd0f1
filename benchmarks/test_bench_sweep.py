"""Sweep benchmarks (issue #3): the full default grid (96,320 flights, rtol 1e-8) against
scipy DOP853 and a Python loop of jitted single flights, both on samples, both measured here.

Under `--benchmark-disable` (CI) the workload shrinks to a small grid so that it only checks
that the benchmark runs.
"""

import time

import jax
import numpy as np
import pytest
from scipy_flight import scipy_flight

import ascent_jax as aj
from ascent_jax.batch import sweep

RTOL = 1e-8


@pytest.fixture(scope="module")
def small(request):
    return request.config.getoption("benchmark_disable")


def _grid(small):
    if small:
        return dict(coast1_s=[0.0, 214.0], stage1=["1A", "1D"], stage2=["2B"],
                    stage3=["3C", "3E"])
    return {}


def _sample(n, seed=0):
    cat = aj.load_catalogue()
    rng = np.random.default_rng(seed)
    s1, s2, s3 = cat.stage(1), cat.stage(2), cat.stage(3)
    return [(s1[rng.integers(len(s1))].code, s2[rng.integers(len(s2))].code,
             s3[rng.integers(len(s3))].code, float(rng.integers(0, 301))) for _ in range(n)]


def test_bench_sweep_full_grid(benchmark, small):
    grid = _grid(small)
    t0 = time.perf_counter()
    first = sweep(**grid, rtol=RTOL, atol=RTOL)
    first_s = time.perf_counter() - t0
    result = benchmark.pedantic(lambda: sweep(**grid, rtol=RTOL, atol=RTOL), rounds=1 if small
                                else 5, iterations=1, warmup_rounds=0)
    n = len(result)
    run_s = result.timing.run_s
    benchmark.extra_info.update(
        flights=n, first_call_s=first_s, compile_s=first.timing.compile_s, run_s=run_s,
        flights_per_s=n / run_s, us_per_flight=run_s / n * 1e6,
        integrated=result.timing.n_integrated,
        devices=len(jax.devices()))
    print(f"\nsweep: {n} flights, run {run_s:.3f} s ({n / run_s:,.0f} flights/s, "
          f"{run_s / n * 1e6:.2f} us/flight), compile {first.timing.compile_s:.1f} s, "
          f"devices {len(jax.devices())}")


def _scipy_flight(codes, coast1, rtol):
    cat = aj.load_catalogue()
    motors = [cat[c] for c in codes]
    return scipy_flight([m.isp_s for m in motors], [m.mdot_kgs for m in motors], [coast1, 0.0],
                        rtol=rtol)


def _timed_once(benchmark, fn) -> float:
    """One timed call through the fixture; also timed here, because under
    --benchmark-disable the fixture keeps no statistics."""
    elapsed = []

    def run():
        t = time.perf_counter()
        out = fn()
        elapsed.append(time.perf_counter() - t)
        return out

    benchmark.pedantic(run, rounds=1, iterations=1)
    return elapsed[0]


def test_bench_scipy_baseline(benchmark, small):
    sample = _sample(4 if small else 50)

    def run():
        return [_scipy_flight(c[:3], c[3], RTOL) for c in sample]

    per = _timed_once(benchmark, run) / len(sample)
    benchmark.extra_info.update(sample=len(sample), s_per_flight=per,
                                extrapolated_full_grid_s=per * 96320)
    print(f"\nscipy DOP853: {per * 1e3:.2f} ms/flight, full grid extrapolated {per * 96320:.0f} s")


def test_bench_python_loop_of_jitted_flights(benchmark, small):
    cat = aj.load_catalogue()
    veh = aj.Vehicle.from_shares(warn=False)
    one = jax.jit(lambda d: aj.fly(d, veh, rtol=RTOL, atol=RTOL))
    sample = _sample(4 if small else 50, seed=1)
    designs = [aj.Design.from_catalogue(c[:3], c[3], 0.0, cat) for c in sample]
    jax.block_until_ready(one(designs[0]))

    def run():
        return [jax.block_until_ready(one(d).final.r_km) for d in designs]

    per = _timed_once(benchmark, run) / len(sample)
    benchmark.extra_info.update(sample=len(sample), s_per_flight=per,
                                extrapolated_full_grid_s=per * 96320)
    print(f"\nloop of jitted fly: {per * 1e3:.2f} ms/flight, full grid extrapolated "
          f"{per * 96320:.0f} s")


def test_accuracy_sample_against_tight_fly(small):
    """Every sampled flight's terminal r and V within 1e-7 relative of fly at rtol 1e-12."""
    cat = aj.load_catalogue()
    veh = aj.Vehicle.from_shares(warn=False)
    sample = [c for c in _sample(16 if small else 64, seed=2)]
    stage1 = sorted({c[0] for c in sample})
    res = sweep(coast1_s=sorted({c[3] for c in sample}), stage1=stage1, rtol=RTOL, atol=RTOL)
    idx = [res.index(c[:3], c[3]) for c in sample]
    designs = [aj.Design.from_catalogue(c[:3], c[3], 0.0, cat) for c in sample]
    batch = jax.tree_util.tree_map(lambda *a: np.stack(a), *designs)
    ref = jax.jit(jax.vmap(lambda d: aj.fly(d, veh, rtol=1e-12, atol=1e-12)))(batch)
    for name, got, want in (("r", res.final.r_km[idx], ref.final.r_km),
                            ("V", res.final.V_kms[idx], ref.final.V_kms)):
        rel = np.abs(got - np.asarray(want)) / np.abs(np.asarray(want))
        assert rel.max() < 1e-7, (name, rel.max())
