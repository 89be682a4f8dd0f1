"""Batched engine and Monte Carlo: 100,000 dispersed flights of the study-(b) design, and the
same batch flown by `jax.vmap(fly)`, by the best diffrax formulations and by scipy.

All on this machine, in one run; the numbers and ratios go to benchmarks/README.md. Under
`--benchmark-disable` (CI) every workload shrinks so that the file only checks that it runs.
"""

import time

import jax
import numpy as np
import pytest
from diffrax_formulations import UnrolledDopri8, single_solve
from scipy_flight import scipy_flight
from timing import timed

import ascent_jax as aj

STUDY_B = aj.Design([272.3286432953248, 256.2533361994807, 279.9937199588445],
                    [220.30767975317565, 625.6046081598739, 119.95316425361928],
                    [138.63762859837982, 130.64503510344122])
VEHICLE = aj.Vehicle.from_shares(warn=False)
SCENARIO = aj.Scenario()
RTOL = 1e-8


@pytest.fixture(scope="module")
def small(request):
    return request.config.getoption("benchmark_disable")


@pytest.fixture(scope="module")
def batch(small):
    """The same dispersed batch for every formulation: the first n Monte Carlo samples."""
    n = 64 if small else 8192
    from ascent_jax.batch._monte_carlo import sample_members

    mc = aj.monte_carlo(STUDY_B, n=n, seed=0)
    d, v, s = sample_members(mc, np.arange(n), STUDY_B)
    return d, v, s, n


def test_bench_monte_carlo_100k(benchmark, small):
    n = 2000 if small else 100_000
    t0 = time.perf_counter()
    first = aj.monte_carlo(STUDY_B, n=n, seed=0)
    first_s = time.perf_counter() - t0
    best, mean = timed(benchmark, lambda: aj.monte_carlo(STUDY_B, n=n, seed=0),
                        1 if small else 5)
    benchmark.extra_info.update(
        flights=n, devices=len(jax.devices()), first_call_s=first_s,
        compile_s=first.compile_s, wall_min_s=best, wall_mean_s=mean,
        us_per_flight_min=best / n * 1e6, probability=first.probability)
    print(f"\nmonte_carlo {n} flights, {len(jax.devices())} devices: first call {first_s:.2f} s "
          f"(compile {first.compile_s:.2f} s); warm min {best:.3f} s, mean {mean:.3f} s "
          f"({best / n * 1e6:.2f} us/flight); insertion {first.probability:.4f}")


@pytest.mark.parametrize("devices", ["all", "one"])
def test_bench_engine(benchmark, batch, devices):
    d, v, s, n = batch
    devs = None if devices == "all" else jax.devices()[:1]
    aj.fly_batch(d, v, s, devices=devs)
    best, mean = timed(benchmark, lambda: aj.fly_batch(d, v, s, devices=devs), 3)
    benchmark.extra_info.update(flights=n, us_per_flight_min=best / n * 1e6,
                                devices=1 if devs else len(jax.devices()))
    print(f"\nfly_batch, {devices} devices: {best / n * 1e6:.2f} us/flight")


FORMULATIONS = {
    "vmap_fly": lambda d, v, s: aj.fly(d, v, s, rtol=RTOL, atol=RTOL).final.to_array(),
    "diffrax_single_solve": lambda d, v, s: single_solve(d, v, s, rtol=RTOL, atol=RTOL)[0],
    "diffrax_single_solve_unrolled": lambda d, v, s: single_solve(
        d, v, s, rtol=RTOL, atol=RTOL, solver=UnrolledDopri8())[0],
}


@pytest.mark.parametrize("name", list(FORMULATIONS))
def test_bench_diffrax(benchmark, batch, name):
    d, v, s, n = batch
    fn = jax.jit(jax.vmap(FORMULATIONS[name]))
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(d, v, s))
    first_s = time.perf_counter() - t0
    best, mean = timed(benchmark, lambda: jax.block_until_ready(fn(d, v, s)), 3)
    ref = jax.jit(jax.vmap(lambda d, v, s: aj.fly(d, v, s, rtol=1e-12, atol=1e-12)))(
        *(jax.tree_util.tree_map(lambda a: a[:64], t) for t in (d, v, s)))
    final = np.asarray(ref.final.to_array())
    err = np.abs(np.asarray(out)[:64, 1:3] - final[:, 1:3]) / np.abs(final[:, 1:3])
    benchmark.extra_info.update(flights=n, us_per_flight_min=best / n * 1e6,
                                first_call_s=first_s, max_rel_err_r_v=float(err.max()))
    print(f"\n{name}: {best / n * 1e6:.1f} us/flight (one device), first call {first_s:.1f} s, "
          f"r and V within {err.max():.1e} of fly at 1e-12 on 64 flights")


def test_bench_scipy_dop853(benchmark, batch, small):
    d, v, s, _ = batch
    k = 4 if small else 50
    cases = [(np.asarray(d.isp_s)[i], np.asarray(d.mdot_kgs)[i], np.asarray(d.coast_s)[i],
              np.asarray(v.structure_kg)[i], float(np.asarray(s.gamma0_deg)[i]),
              float(np.asarray(s.density_scale)[i])) for i in range(k)]
    best, _ = timed(benchmark, lambda: [scipy_flight(*c, rtol=RTOL) for c in cases], 1)
    benchmark.extra_info.update(flights=k, s_per_flight=best / k)
    print(f"\nscipy DOP853: {best / k * 1e3:.2f} ms/flight")


@pytest.mark.parametrize("rtol", [1e-8, 1e-9, 1e-10])
def test_accuracy_of_64_monte_carlo_samples(rtol):
    """Terminal r and V of 64 samples against `fly` at rtol 1e-12, recorded (not asserted)."""
    mc = aj.monte_carlo(STUDY_B, n=64, seed=0, rtol=rtol, atol=rtol)
    from ascent_jax.batch._monte_carlo import sample_members

    ref = jax.jit(jax.vmap(lambda d, v, s: aj.fly(d, v, s, rtol=1e-12, atol=1e-12)))(
        *sample_members(mc, np.arange(64), STUDY_B))
    err = {name: np.abs(getattr(mc.flight.final, name) - np.asarray(getattr(ref.final, name)))
           / np.abs(np.asarray(getattr(ref.final, name))) for name in ("r_km", "V_kms")}
    np.testing.assert_array_equal(mc.flight.status, np.asarray(ref.status))
    print(f"\n64 samples at rtol {rtol:g}: r within {err['r_km'].max():.2e}, V within "
          f"{err['V_kms'].max():.2e} (median {np.median(err['V_kms']):.1e}) of fly at 1e-12")
