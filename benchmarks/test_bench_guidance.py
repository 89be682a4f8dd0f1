"""Guidance in the batched Monte Carlo: 100,000 dispersed flights of the largest-payload design
P1 (docs/model.md, "Payload"), unguided and guided, in the same run; the ratios go to
benchmarks/README.md. Guided: both upper stages ignite on their Keplerian apoapsis lead
(docs/model.md, "Ignition triggers"), and in the second benchmark also steer in guidance cycles
with 15 kg of payload given up (docs/model.md, "Closed-loop steering"). Under
`--benchmark-disable` (CI) the batch shrinks so that the file only checks that it runs.
"""

import dataclasses
import time

import jax
import numpy as np
import pytest
from timing import timed

import ascent_jax as aj
from ascent_jax.model import Guidance, Ignition, trigger_margin

# P1 as `experiments/max_payload.py --studies P1` found it on 2026-12-25 (an input here).
P1 = aj.Design([320.0, 320.0, 320.0], [125.34536350801454, 624.4042448862034, 119.86661253152144],
               [104.55098348539562, 84.02070612876594])
VEHICLE = aj.Vehicle(propellant_kg=[9318.4, 768.0, 113.6], structure_kg=[2329.6, 192.0, 28.4],
                     payload_kg=148.54158171542414, reference_area_m2=0.23758294442772815,
                     drag_coefficient=0.5)
GAMMA0_DEG = 79.02867941496454


def _nominal_leads():
    """Each upper stage's apoapsis lead at its nominal ignition, s: the triggers then fly the
    nominal flight as it was designed."""
    flight = aj.fly(P1, VEHICLE, aj.Scenario(gamma0_deg=GAMMA0_DEG), rtol=1e-12, atol=1e-12)
    end, leads = flight.phase_end, []
    for i in (1, 3):
        r, v, g = (float(a[i]) for a in (end.r_km, end.V_kms, end.gamma_rad))
        leads.append(float(trigger_margin(1, 0.0, r, v * np.sin(g), v * np.cos(g),
                                          aj.model.MU_KM3_S2)))
    return leads


@pytest.fixture(scope="module")
def small(request):
    return request.config.getoption("benchmark_disable")


def test_bench_guided_monte_carlo_against_unguided(benchmark, small):
    lead2, lead3 = _nominal_leads()
    guidance = Guidance(ignition2=Ignition("apoapsis_lead", lead2),
                        ignition3=Ignition("apoapsis_lead", lead3))
    _against_unguided(benchmark, small, guidance, VEHICLE)


def test_bench_steered_monte_carlo_against_unguided(benchmark, small):
    lead2, lead3 = _nominal_leads()
    guidance = Guidance.for_target(aj.TARGET, Ignition("apoapsis_lead", lead2),
                                   Ignition("apoapsis_lead", lead3), steer=(2, 3))
    vehicle = dataclasses.replace(VEHICLE, payload_kg=VEHICLE.payload_kg - 15.0)
    _against_unguided(benchmark, small, guidance, vehicle)


def _against_unguided(benchmark, small, guidance, vehicle):
    """Time monte_carlo unguided and with `guidance`, cold (the first call, compilation
    included) and warm, on the same samples; print and record both."""
    n = 2000 if small else 100_000
    guided = aj.Scenario(gamma0_deg=GAMMA0_DEG, guidance=guidance)
    runs = {}
    # pytest-benchmark records one workload per test: the guided run; the baseline is timed the
    # same way beside it.
    timers = {"unguided": _timed_plain, "guided": lambda fn, k: timed(benchmark, fn, k)}
    for name, scenario in (("unguided", aj.Scenario(gamma0_deg=GAMMA0_DEG)), ("guided", guided)):
        def run(scenario=scenario):
            return aj.monte_carlo(P1, n=n, seed=0, vehicle=vehicle, scenario=scenario)

        t0 = time.perf_counter()
        first = run()
        cold = time.perf_counter() - t0
        best, mean = timers[name](run, 1 if small else 3)
        runs[name] = dict(cold_s=cold, compile_s=first.compile_s, warm_min_s=best,
                          warm_mean_s=mean, probability=first.probability,
                          interval=first.interval)
    ratio = runs["guided"]["warm_min_s"] / runs["unguided"]["warm_min_s"]
    ratio_cold = runs["guided"]["cold_s"] / runs["unguided"]["cold_s"]
    benchmark.extra_info.update(flights=n, devices=len(jax.devices()), ratio_warm=ratio,
                                ratio_cold=ratio_cold,
                                **{f"{k}_{f}": v for k, r in runs.items() for f, v in r.items()
                                   if f != "interval"})
    for name, r in runs.items():
        print(f"\n{name} monte_carlo {n} flights: cold {r['cold_s']:.2f} s (compile "
              f"{r['compile_s']:.2f} s), warm min {r['warm_min_s']:.3f} s, mean "
              f"{r['warm_mean_s']:.3f} s; insertion {r['probability']:.4f} "
              f"[{r['interval'][0]:.4f}, {r['interval'][1]:.4f}]")
    print(f"guided / unguided: warm {ratio:.2f}, cold {ratio_cold:.2f}")


def _timed_plain(fn, rounds):
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), sum(times) / len(times)
