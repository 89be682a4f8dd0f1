"""Design cost: the objective's gradient against a forward flight, the largest-payload solve, and
the default main job.

Run: python -m pytest benchmarks/test_bench_design.py --benchmark-group-by=group
CI runs it with --benchmark-disable: the ratio test then times each call once, and the main job
(minutes of compilation and optimisation) is skipped.
"""

import pathlib
import time

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ascent_jax import TARGET, Design, Limits, Scenario, Vehicle, fly
from ascent_jax.design import apsis_residual_km, design_objective
from ascent_jax.design._limits import augmented_term

VEHICLE = Vehicle.from_shares(warn=False)
SCENARIO = Scenario()
DESIGN = Design([263.0, 230.0, 260.0], [380.228, 600.0, 110.0], [150.0, 40.0])
STUDY_B = Design([272.3286432953248, 256.2533361994807, 279.9937199588445],
                 [220.30767975317565, 625.6046081598739, 119.95316425361928],
                 [138.63762859837982, 130.64503510344122])
ROOT = pathlib.Path(__file__).resolve().parents[1]

forward = eqx.filter_jit(lambda d: design_objective(d, TARGET, VEHICLE, SCENARIO).value)
gradient = eqx.filter_jit(jax.value_and_grad(
    lambda d: design_objective(d, TARGET, VEHICLE, SCENARIO).value))


def _interleaved_best(fns, n):
    """Best-of-n time of each function, the calls interleaved so that a change in the
    machine's load hits all of them alike."""
    best = [float("inf")] * len(fns)
    for _ in range(n):
        for k, fn in enumerate(fns):
            t = time.perf_counter()
            jax.block_until_ready(fn(DESIGN))
            best[k] = min(best[k], time.perf_counter() - t)
    return best


@pytest.mark.benchmark(group="design-objective")
def test_forward(benchmark):
    jax.block_until_ready(forward(DESIGN))
    benchmark(lambda: jax.block_until_ready(forward(DESIGN)))


@pytest.mark.benchmark(group="design-objective")
def test_value_and_grad(benchmark):
    jax.block_until_ready(gradient(DESIGN))
    benchmark(lambda: jax.block_until_ready(gradient(DESIGN)))


def _objective_with(adjoint):
    def value(d):
        flight = fly(d, VEHICLE, SCENARIO, rtol=1e-10, atol=1e-10, adjoint=adjoint)
        rho = apsis_residual_km(flight.final.r_km, flight.final.V_kms, flight.final.gamma_rad,
                                TARGET)
        return 0.5 * jnp.sum(rho**2)
    return eqx.filter_jit(jax.value_and_grad(value))


def test_gradient_to_forward_ratio(benchmark):
    """value_and_grad over forward (goal ≤ 4), recorded, not asserted. The profile of where
    the gradient's cost goes: the same objective with diffrax's default reverse mode (binomial
    checkpoints, recomputing the forward steps between them) against the design objective's
    (every step stored)."""
    default_adjoint = _objective_with(diffrax.RecursiveCheckpointAdjoint())
    fns = [forward, gradient, default_adjoint]
    for fn in fns:
        jax.block_until_ready(fn(DESIGN))
    n = 3 if benchmark.disabled else 60
    t_fwd, t_grad, t_default = _interleaved_best(fns, n)
    benchmark.extra_info.update(forward_ms=t_fwd * 1e3, grad_ms=t_grad * 1e3,
                                grad_default_adjoint_ms=t_default * 1e3,
                                grad_over_forward=t_grad / t_fwd,
                                default_adjoint_over_forward=t_default / t_fwd)
    print(f"forward {t_fwd * 1e3:.3f} ms; value_and_grad {t_grad * 1e3:.3f} ms "
          f"({t_grad / t_fwd:.2f}x); with the default checkpointing {t_default * 1e3:.3f} ms "
          f"({t_default / t_fwd:.2f}x)")
    benchmark.pedantic(lambda: None, rounds=1)


LIMITS = Limits(max_q_kPa=150.0, max_axial_g=15.0)


def _limited_value(d):
    terms = design_objective(d, TARGET, VEHICLE, SCENARIO, limits=LIMITS)
    return terms.value + augmented_term(terms.limit_g, jnp.zeros(2), 1e4)


limited_forward = eqx.filter_jit(_limited_value)
limited_gradient = eqx.filter_jit(jax.value_and_grad(_limited_value))


def test_limited_gradient_to_forward_ratio(benchmark):
    """value_and_grad of the objective under both load limits (the augmented-Lagrangian term of
    the peak q and axial load) over a forward flight of the unlimited objective (goal ≤ 5),
    and over the limited objective's own forward pass; recorded, not asserted."""
    fns = [forward, limited_forward, limited_gradient]
    for fn in fns:
        jax.block_until_ready(fn(DESIGN))
    n = 3 if benchmark.disabled else 40
    t_fwd, t_lim, t_grad = _interleaved_best(fns, n)
    benchmark.extra_info.update(forward_ms=t_fwd * 1e3, limited_forward_ms=t_lim * 1e3,
                                limited_grad_ms=t_grad * 1e3,
                                limited_grad_over_forward=t_grad / t_fwd,
                                limited_grad_over_limited_forward=t_grad / t_lim)
    print(f"forward {t_fwd * 1e3:.3f} ms; limited forward {t_lim * 1e3:.3f} ms; limited "
          f"value_and_grad {t_grad * 1e3:.3f} ms ({t_grad / t_fwd:.2f}x the forward flight, "
          f"{t_grad / t_lim:.2f}x the limited forward)")
    benchmark.pedantic(lambda: None, rounds=1)


def test_max_payload_p1(benchmark):
    """The P1 payload solve after compile (goal ≤ 30 s)."""
    from ascent_jax.design import maximize_payload

    kw = dict(max_outer=1, max_inner=2) if benchmark.disabled else {}
    t0 = time.perf_counter()
    first = maximize_payload(STUDY_B, **kw)
    first_s = time.perf_counter() - t0
    times = []

    def run():
        t = time.perf_counter()
        out = maximize_payload(STUDY_B, **kw)
        times.append(time.perf_counter() - t)
        return out

    res = benchmark.pedantic(run, rounds=1, iterations=1)
    benchmark.extra_info.update(first_call_s=first_s, warm_s=times[0],
                                payload_kg=res.payload_kg, outer=res.outer,
                                iterations=res.iterations)
    print(f"P1: first call {first_s:.1f} s, warm {times[0]:.1f} s, payload "
          f"{res.payload_kg:.2f} kg ({first.stop}, {res.outer} outer, {res.iterations} steps)")


def _finish_against_alone(benchmark, solve):
    """First call of solve("slsqp"), then its warm call and the warm call of solve(None) (the
    augmented Lagrangian alone) in the benchmark's one round: (first s, (result, s) with the
    finish, (result, s) alone)."""
    t = time.perf_counter()
    solve("slsqp")
    first_s = time.perf_counter() - t
    res = {}

    def timed(finish):
        t = time.perf_counter()
        out = solve(finish)
        return out, time.perf_counter() - t

    def run():
        res["slsqp"], res[None] = timed("slsqp"), timed(None)

    benchmark.pedantic(run, rounds=1, iterations=1)
    (sqp, sqp_s), (alm, alm_s) = res["slsqp"], res[None]
    benchmark.extra_info.update(first_call_s=first_s, warm_s=sqp_s, alone_warm_s=alm_s,
                                payload_kg=sqp.payload_kg, alone_payload_kg=alm.payload_kg)
    return first_s, (sqp, sqp_s), (alm, alm_s)


def _report(label, first_s, finished, alone):
    (sqp, sqp_s), (alm, alm_s) = finished, alone
    print(f"{label}: first call {first_s:.1f} s; warm {sqp_s:.1f} s, {sqp.payload_kg:.4f} kg "
          f"({sqp.stop}, {sqp.outer} outer, {sqp.iterations} steps, within limits "
          f"{sqp.within_limits}, ν {np.round(sqp.limit_multiplier_kg, 2)} kg, stationarity "
          f"{sqp.stationarity:.1e}); augmented Lagrangian alone {alm_s:.1f} s, "
          f"{alm.payload_kg:.4f} kg ({alm.stop}, {alm.outer} outer, {alm.iterations} steps, "
          f"within limits {alm.within_limits}); ratio {alm_s / sqp_s:.1f}x")


def test_max_payload_p4_gravity_turn(benchmark):
    """P4 with δ = 0 (P1 under q ≤ 150 kPa and 15 g0, from the study-(b) design): first call,
    then warm with the SLSQP finish and, as the baseline, warm with the augmented Lagrangian
    alone (goal ≤ 60 s warm); recorded, not asserted."""
    from ascent_jax.design import maximize_payload

    kw = dict(max_outer=1, max_inner=2) if benchmark.disabled else {}
    _report("P4 gravity turn", *_finish_against_alone(
        benchmark, lambda finish: maximize_payload(STUDY_B, limits=LIMITS, finish=finish, **kw)))


def test_max_payload_p4_steered(benchmark):
    """P4 (8 steering knots at 0–340 s, their angles free, from the P4 gravity-turn optimum):
    first call, then warm with the SLSQP finish and, as the baseline, with the augmented
    Lagrangian alone (goal ≤ 60 s warm); recorded, not asserted."""
    import dataclasses

    from ascent_jax import Steering
    from ascent_jax.design import PAYLOAD_FREE, maximize_payload

    kw = dict(max_outer=1, max_inner=2) if benchmark.disabled else {}
    gt = maximize_payload(STUDY_B, limits=LIMITS, **kw)
    knots = (0.0, 20.0, 40.0, 80.0, 140.0, 200.0, 260.0, 340.0)
    scenario = dataclasses.replace(gt.scenario, steering=Steering(knots, np.zeros(len(knots))))

    def solve(finish):
        return maximize_payload(gt.design, free=PAYLOAD_FREE + ("steering",),
                                vehicle=gt.vehicle, scenario=scenario, limits=LIMITS,
                                multiplier=gt.multiplier_kg_per_km, finish=finish, **kw)

    _report("P4 steered", *_finish_against_alone(benchmark, solve))
