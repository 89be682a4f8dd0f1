"""Betts' Delta III: `solve_ascent` against YAPSS (pseudospectral collocation with IPOPT, the
`yapss` benchmark extra), in one run (docs/model.md, "Optimal ascent of a staged vehicle").

Run: python -m pytest benchmarks/test_bench_delta_iii.py --benchmark-only -s
(CI: --benchmark-disable). The ratio test prints both warm times and their ratio.

- ascent_jax: examples/delta_iii.toml at its defaults (7 knots per phase, rtol 1e-9); cold is
  the first call in the process (tracing and compiling both programs), warm a later call.
- YAPSS 0.2: its own example, `yapss.examples.delta_iii_ascent.setup()` then `solve()`, print
  level 0; warm is a second solve of a fresh setup in the same process (its CasADi functions
  are built again by each setup, so its "warm" still pays that).
"""

import time
from pathlib import Path

import pytest
from timing import timed

from ascent_jax.design import AscentSolver, clear_ascent_programs, solve_ascent
from ascent_jax.io import load_staged_config

CONFIG = Path(__file__).resolve().parent.parent / "examples" / "delta_iii.toml"
PUBLISHED_KG = 7529.712287


def _ascent():
    cfg = load_staged_config(CONFIG)
    return solve_ascent(cfg.vehicle, cfg.target, site=cfg.site, planet=cfg.planet,
                        solver=AscentSolver(n_knots=cfg.n_knots))


def _yapss():
    yapss_example = pytest.importorskip("yapss.examples.delta_iii_ascent")
    problem = yapss_example.setup()
    problem.ipopt_options.print_level = 0
    return problem.solve()


def test_bench_delta_iii_warm(benchmark):
    _ascent()
    best, _ = timed(benchmark, _ascent, rounds=3)
    res = _ascent()
    assert res.converged and abs(res.final_mass_kg / PUBLISHED_KG - 1) < 5e-4
    benchmark.extra_info.update(best_s=best, solve_s=res.wall_s)


def test_bench_yapss_delta_iii(benchmark):
    best, _ = timed(benchmark, _yapss, rounds=3)
    sol = _yapss()
    assert abs(sol.objective / PUBLISHED_KG - 1) < 1e-6
    benchmark.extra_info.update(best_s=best)


def test_bench_delta_iii_against_yapss(benchmark):
    """Both warm, best of five each, in this process: the ratio the README quotes."""
    clear_ascent_programs()  # the first call compiles again: the user's cold latency
    start = time.perf_counter()
    first = _ascent()
    cold = time.perf_counter() - start
    ours = min(_timed_call(_ascent) for _ in range(5))
    _yapss()
    theirs = min(_timed_call(_yapss) for _ in range(5))
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)
    benchmark.extra_info.update(ascent_jax_cold_s=cold, ascent_jax_warm_s=ours,
                                yapss_warm_s=theirs, ratio=ours / theirs,
                                ascent_jax_kg=first.final_mass_kg)
    print(f"\nDelta III: ascent_jax cold {cold:.2f} s, warm {ours:.3f} s "
          f"({first.final_mass_kg:.4f} kg); YAPSS warm {theirs:.3f} s; ratio "
          f"{ours / theirs:.2f}")


def _timed_call(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def test_bench_delta_iii_dispersion(benchmark):
    """10,000 dispersed copies of the Delta III optimum open loop (`staged_monte_carlo`, the
    default dispersions, rtol 1e-10), cold (the batch program compiled in this call) and warm,
    against the baseline of the same copies flown one at a time by a jitted `fly_staged`
    (200 of them, per flight): the ratio is per flight, in this process."""
    import jax
    import numpy as np

    from ascent_jax.batch import default_staged_dispersions, staged_monte_carlo
    from ascent_jax.flight import StagedDesign, StagedDeviation, fly_staged
    from ascent_jax.runtime import clear_memo

    cfg = load_staged_config(CONFIG)
    res = _ascent()
    spec = default_staged_dispersions(cfg.vehicle)
    n = 10_000

    def run():
        return staged_monte_carlo(cfg.vehicle, res.design, cfg.target, spec, n=n,
                                  site=cfg.site, planet=cfg.planet)

    clear_memo("staged_batch")
    start = time.perf_counter()
    first = run()
    cold = time.perf_counter() - start
    warm, _ = timed(benchmark, run, rounds=3)

    @jax.jit
    def one(isp, structure, cd, density):
        planet = type(cfg.planet)(cfg.planet.mu_km3_s2, cfg.planet.radius_km,
                                  cfg.planet.rotation_rad_s, cfg.planet.atmosphere,
                                  density_scale=density)
        return fly_staged(cfg.vehicle, StagedDesign(free=res.design.free,
                                                    attitude=res.design.attitude),
                          site=cfg.site, planet=planet, rtol=1e-10, atol=1e-10,
                          deviation=StagedDeviation(isp, structure, cd)).y_final

    s = first.samples
    isp = np.stack([s["isp_scale1"], s["isp_scale2"]], axis=-1)
    structure = np.stack([s["structure1_kg"] - cfg.vehicle.stages[0].structure_kg,
                          s["structure2_kg"] - cfg.vehicle.stages[1].structure_kg], axis=-1)
    m = 200
    one(isp[0], structure[0], s["drag_coefficient"][0], s["density_scale"][0]).block_until_ready()
    start = time.perf_counter()
    for i in range(m):
        y = one(isp[i], structure[i], s["drag_coefficient"][i], s["density_scale"][i])
    y.block_until_ready()
    single = (time.perf_counter() - start) / m
    np.testing.assert_allclose(np.asarray(y), np.asarray(first.flight.y_final[m - 1]),
                               rtol=1e-9)
    benchmark.extra_info.update(n=n, cold_s=cold, warm_s=warm, per_flight_batched_s=warm / n,
                                per_flight_single_s=single, ratio=single / (warm / n),
                                probability=first.probability)
    print(f"\nDelta III dispersion, {n} flights: cold {cold:.2f} s, warm {warm:.2f} s "
          f"({1e6 * warm / n:.0f} us a flight); one at a time {1e3 * single:.2f} ms a flight; "
          f"batched {single / (warm / n):.1f}x faster a flight; P(insert) open loop "
          f"{first.probability:.4f}")
