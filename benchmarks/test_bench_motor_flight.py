"""A flight whose stages burn motor tables against the same flight with constant-thrust stages,
in one run (target: ≤ 2× warm). The flight: 1D from the catalogue, then the example thrust
curve (examples/motors/stage2_curve.eng, 5 knots) and the example grain
(examples/motors/stage3_bates.toml, one BATES grain simulated to its 129-knot table, which the
flight steps onto), against 1D + 2B + 3C; coast 1 of 214 s, `fly` jitted, default tolerances.
Also the flight with the grain's table computed inside the same jitted call (the ballistics
and the flight together, as a grain design's objective needs them). Numbers in
benchmarks/README.md.
"""

from pathlib import Path

import jax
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
