"""A flight whose stages burn motor tables against the same flight with constant-thrust stages,
in one run (target: ≤ 2× warm). The flight: 1D from the catalogue, then the example thrust
curve (examples/motors/stage2_curve.eng, 5 knots) and the example grain
(examples/motors/stage3_bates.toml, one BATES grain simulated to its 33-knot cubic table, which
the flight steps onto), against 1D + 2B + 3C; coast 1 of 214 s, `fly` jitted, default tolerances.
Also the flight with the grain's table computed inside the same jitted call (the ballistics
and the flight together, as a grain design's objective needs them). Then the same stages in
`fly_batch` and `monte_carlo` against constant thrust (target: ≤ 2× and ≤ 3×). Numbers in
benchmarks/README.md.
"""

import time
from pathlib import Path

import jax
import numpy as np
import pytest
from timing import timed

import ascent_jax as aj
from ascent_jax.model import motors as M

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "motors"
VEHICLE = aj.Vehicle.from_shares(warn=False)
CURVE = M.load_motor(EXAMPLES / "stage2_curve.eng")
GRAIN = M.load_motor(EXAMPLES / "stage3_bates.toml")


def _designs():
    return {"constant": aj.Design.from_catalogue(["1D", "2B", "3C"], coast1_s=214.0),
            "tables": aj.Design.from_motors(["1D", CURVE, GRAIN], coast1_s=214.0)}


@pytest.mark.parametrize("kind", ["constant", "tables"])
def test_bench_motor_flight(benchmark, kind):
    design = _designs()[kind]
    fly = jax.jit(aj.fly)
    jax.block_until_ready(fly(design, VEHICLE))
    best, mean = timed(benchmark, lambda: jax.block_until_ready(fly(design, VEHICLE)), 20)
    benchmark.extra_info.update(kind=kind, wall_min_s=best, wall_mean_s=mean)
    print(f"\nfly, {kind} stages: warm min {best * 1e3:.2f} ms, mean {mean * 1e3:.2f} ms")


def test_bench_grain_and_flight_in_one_call(benchmark):
    @jax.jit
    def flight(grain):
        design = aj.Design.from_motors(["1D", CURVE, grain], coast1_s=214.0)
        return aj.fly(design, VEHICLE).final.r_km

    jax.block_until_ready(flight(GRAIN))
    best, mean = timed(benchmark, lambda: jax.block_until_ready(flight(GRAIN)), 20)
    benchmark.extra_info.update(wall_min_s=best, wall_mean_s=mean)
    print(f"\nballistics + fly: warm min {best * 1e3:.2f} ms, mean {mean * 1e3:.2f} ms")


# --------------------------------------------------------------------------------------------
# The batched engine and Monte Carlo with motor tables, against constant thrust, interleaved
# in one test so that the ratio is of one machine state (this machine's speed drifts).


def _interleaved(runs, rounds):
    """name → min wall time over `rounds` interleaved calls of each (after one warm-up each)."""
    for fn in runs.values():
        fn()
    best = {name: float("inf") for name in runs}
    for _ in range(rounds):
        for name, fn in runs.items():
            t = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t)
    return best


def _report(benchmark, what, n, best):
    base = best["constant"]
    benchmark.extra_info.update(flights=n, devices=len(jax.devices()),
                                **{f"{k}_s": v for k, v in best.items()},
                                **{f"{k}_ratio": v / base for k, v in best.items()})
    print(f"\n{what}, {n} flights, {len(jax.devices())} devices, warm min: " + ", ".join(
        f"{k} {v:.3f} s ({v / base:.2f}x)" for k, v in best.items()))


def test_bench_fly_batch_motor_tables(benchmark, request):
    """fly_batch of n flights (launch angle 85-89 deg): constant thrust, the curve and grain
    of the `fly` benchmark above (shared tables), and the same grain simulated with 129 knots
    instead of 33 (the table's resolution sets the burn's step count)."""
    n = 64 if request.config.getoption("benchmark_disable") else 16384
    scenario = aj.Scenario(gamma0_deg=np.linspace(85.0, 89.0, n))
    designs = {"constant": _designs()["constant"], "tables": _designs()["tables"],
               "tables_129_knots": aj.Design.from_motors(
                   ["1D", CURVE, GRAIN.table(knots=129)], coast1_s=214.0)}
    runs = {k: (lambda d=d: aj.fly_batch(d, VEHICLE, scenario)) for k, d in designs.items()}
    best = benchmark.pedantic(lambda: _interleaved(runs, 1 if n == 64 else 3), rounds=1,
                              iterations=1)
    _report(benchmark, "fly_batch", n, best)


def test_bench_monte_carlo_motor_tables(benchmark, request):
    """monte_carlo of n samples (launch angle σ 0.1 deg): constant thrust, the tables above,
    and the grain's burn rate dispersed too (σ 3 %), each sample's grain simulated again."""
    n = 64 if request.config.getoption("benchmark_disable") else 16384
    spec = {"gamma0_deg": aj.Normal(0.1)}
    grain_spec = {**spec, "burn_rate_scale3": aj.Normal(0.03, relative=True)}
    d = _designs()
    runs = {"constant": lambda: aj.monte_carlo(d["constant"], spec, n=n),
            "tables": lambda: aj.monte_carlo(d["tables"], spec, n=n),
            "grain_dispersed": lambda: aj.monte_carlo(d["tables"], grain_spec, n=n,
                                                      grains=(None, None, GRAIN))}
    best = benchmark.pedantic(lambda: _interleaved(runs, 1 if n == 64 else 3), rounds=1,
                              iterations=1)
    _report(benchmark, "monte_carlo", n, best)
