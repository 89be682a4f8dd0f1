"""A launch from a site on the turning Earth against the non-rotating Earth, in one run: the
Monte Carlo of 100,000 dispersed flights of the study-(b) design, planar (ω = 0, the default)
and Cartesian 3-D (Biak, ω = ω_E), and a single `fly` of each. Numbers in benchmarks/README.md.
Under `--benchmark-disable` (CI) the workloads shrink so that the file only checks that it runs.
"""

import time

import jax
import pytest
from timing import timed

import ascent_jax as aj

STUDY_B = aj.Design([272.3286432953248, 256.2533361994807, 279.9937199588445],
                    [220.30767975317565, 625.6046081598739, 119.95316425361928],
                    [138.63762859837982, 130.64503510344122])
SITES = {"non-rotating": aj.Scenario(),
         "biak": aj.Scenario(latitude_deg=-1.0, longitude_deg=136.0, azimuth_deg=90.0,
                             earth_rotation_rad_s=aj.model.OMEGA_EARTH_RAD_S)}


@pytest.fixture(scope="module")
def small(request):
    return request.config.getoption("benchmark_disable")


@pytest.mark.parametrize("site", list(SITES))
def test_bench_monte_carlo_site(benchmark, small, site):
    n = 2000 if small else 100_000
    scenario = SITES[site]
    t0 = time.perf_counter()
    first = aj.monte_carlo(STUDY_B, n=n, seed=0, scenario=scenario)
    first_s = time.perf_counter() - t0
    best, mean = timed(benchmark, lambda: aj.monte_carlo(STUDY_B, n=n, seed=0,
                                                          scenario=scenario), 1 if small else 3)
    benchmark.extra_info.update(flights=n, site=site, devices=len(jax.devices()),
                                first_call_s=first_s, compile_s=first.compile_s,
                                wall_min_s=best, wall_mean_s=mean)
    print(f"\nmonte_carlo {site}, {n} flights, {len(jax.devices())} devices: first call "
          f"{first_s:.2f} s (compile {first.compile_s:.2f} s); warm min {best:.3f} s, mean "
          f"{mean:.3f} s; insertion {first.probability:.4f}")


@pytest.mark.parametrize("site", list(SITES))
def test_bench_fly_site(benchmark, site):
    fly = jax.jit(aj.fly)
    vehicle = aj.Vehicle.from_shares(warn=False)
    jax.block_until_ready(fly(STUDY_B, vehicle, SITES[site]))
    best, mean = timed(benchmark, lambda: jax.block_until_ready(
        fly(STUDY_B, vehicle, SITES[site])), 5)
    benchmark.extra_info.update(site=site, wall_min_s=best, wall_mean_s=mean)
    print(f"\nfly {site}: warm min {best * 1e3:.2f} ms, mean {mean * 1e3:.2f} ms")
