"""One grain-motor simulation (`ascent_jax.model.motors.simulate`, the ODE in web distance):
warm (compiled; target ≤ 20 ms) and cold (first call: tracing and compilation included, caches
cleared), with openMotor's fixed-step scheme (`simulate_fixed_step`, jitted loop) for scale.

Motor: openMotor's regression motor "simple" (two BATES grains, Cherry Limeade, 4.57 s burn),
tests/data/motors/openmotor/simple.ric, the default 33 knots (a cubic table), rtol = atol = 1e-10.

Run: python -m pytest benchmarks/test_bench_motor.py --benchmark-group-by=group
(CI: --benchmark-disable, which times each once and only checks that it runs.)
"""

from pathlib import Path

import jax
import pytest

from ascent_jax.model import motors as M

RIC = Path(__file__).resolve().parents[1] / "tests" / "data" / "motors" / "openmotor" / "simple.ric"


@pytest.fixture(scope="module")
def motor():
    return M.load_ric(RIC)


def _simulate(motor):
    return jax.block_until_ready(M.simulate(motor))


@pytest.mark.benchmark(group="motor simulation")
def test_bench_motor_cold(benchmark, motor):
    def cold():
        jax.clear_caches()
        return _simulate(motor)

    res = benchmark.pedantic(cold, rounds=1, iterations=1, warmup_rounds=0)
    assert bool(res.ok) and abs(float(res.burn_time_s) - 4.5658) < 1e-3


@pytest.mark.benchmark(group="motor simulation")
def test_bench_motor_warm(benchmark, motor):
    _simulate(motor)  # compile outside the timing
    res = benchmark(_simulate, motor)
    assert bool(res.ok) and abs(float(res.total_impulse_Ns) - 4927.1) < 0.1


@pytest.mark.benchmark(group="motor simulation")
def test_bench_motor_fixed_step_warm(benchmark, motor):
    motor.simulate_fixed_step()
    res = benchmark(motor.simulate_fixed_step)
    assert abs(float(res.burn_time_s) - 4.59) < 1e-9


def _profile(motor):
    """A two-segment stack of the motor's propellant and diameter, sampled at 60 times at 1 atm:
    the profile `fit_grain` designs to (the grain test's first case)."""
    import math

    import numpy as np

    import ascent_jax as aj

    d = float(motor.grains[0].diameter_m)
    truth = aj.bates_stack(motor.propellant, float(motor.propellant_kg), diameter_m=d,
                           segments=2, core_fraction=0.35, throat_m=0.012,
                           exit_m=0.012 * math.sqrt(8.0))
    sim = M.simulate(truth, knots=33)
    t = np.linspace(0.0, 1.1 * float(sim.burn_time_s), 60)
    return t, np.asarray(M.thrust_at(sim.table, t, 101325.0)), d


@pytest.mark.benchmark(group="grain design")
@pytest.mark.parametrize("when", ["cold", "warm"])
def test_bench_fit_grain(benchmark, motor, when):
    """`fit_grain` to a known stack's thrust from its default starts (three core fractions,
    one restart each): cold (caches cleared, compilation included) and warm."""
    import ascent_jax as aj

    t, thrust, d = _profile(motor)

    def fit():
        if when == "cold":
            jax.clear_caches()
        return aj.fit_grain(t, thrust, motor.propellant, float(motor.propellant_kg),
                            diameter_m=d, segments=2, ambient_Pa=101325.0)

    if when == "warm":
        fit()
    res = benchmark.pedantic(fit, rounds=1 if when == "cold" else 5, iterations=1,
                             warmup_rounds=0)
    benchmark.extra_info.update(steps=res.steps, relative_rms=res.relative_rms)
    assert res.relative_rms < 1e-10
