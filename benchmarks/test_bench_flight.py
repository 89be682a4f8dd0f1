"""One warm, jitted flight against scipy DOP853 on the same flight at the same rtol.

Run: python -m pytest benchmarks/test_bench_flight.py --benchmark-group-by=group
"""

import jax
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ascent_jax import Design, Scenario, Vehicle, fly

RTOL = 1e-10
G0, MU, RE = 9.80665e-3, 398600.4418, 6378.14
ISP, MDOT, COASTS = [263.0, 230.0, 260.0], [380.228, 625.961, 120.0], (214.0, 0.0)
VEHICLE = Vehicle.from_shares(warn=False)


def scipy_fly():
    """The same six phases with scipy's DOP853; vector field written in numpy (SPEC §4)."""
    mp, mc = np.asarray(VEHICLE.propellant_kg), np.asarray(VEHICLE.structure_kg)
    area, cd = float(VEHICLE.reference_area_m2) * 1e-6, float(VEHICLE.drag_coefficient)
    y = np.array([0.0, RE, 0.01, np.deg2rad(70.0), float(VEHICLE.liftoff_mass_kg)])
    t = 0.0
    for n in range(3):
        tb = mp[n] / MDOT[n]
        coast = COASTS[n] if n < 2 else max(555.0 - t - tb, 0.0)
        for dur, thrust, md in [(tb, MDOT[n] * G0 * ISP[n], MDOT[n]), (coast, 0.0, 0.0)]:
            def rhs(_, s, thrust=thrust, md=md):
                x, r, v, gam, m = s
                drag = 0.5 * 1.225e9 * np.exp(-(r - RE) / 7.2) * v * v * area * cd
                g = MU / (r * r)
                return [v * np.cos(gam), v * np.sin(gam), (thrust - drag) / m - g * np.sin(gam),
                        (v / r - g / v) * np.cos(gam), -md]
            if dur > 0:
                y = solve_ivp(rhs, (t, t + dur), y, method="DOP853", rtol=RTOL, atol=RTOL).y[:, -1]
            t += dur
            if thrust > 0:
                y[4] -= mc[n]
    return y


@pytest.fixture(scope="module")
def jitted():
    design = Design(ISP, MDOT, COASTS)
    f = jax.jit(lambda d: fly(d, VEHICLE, Scenario(), rtol=RTOL, atol=RTOL))
    jax.block_until_ready(f(design))
    return f, design


@pytest.mark.benchmark(group="single flight")
def test_jax_warm_flight(benchmark, jitted):
    f, design = jitted
    out = benchmark(lambda: jax.block_until_ready(f(design)))
    ref = scipy_fly()
    np.testing.assert_allclose(float(out.final.r_km), ref[1], rtol=1e-7)


@pytest.mark.benchmark(group="single flight")
def test_scipy_dop853_flight(benchmark):
    y = benchmark(scipy_fly)
    assert np.isfinite(y).all()


@pytest.mark.benchmark(group="eager fly")
def test_eager_fly_as_a_user_calls_it(benchmark):
    """`fly` called as the README's tour calls it, without the user's own `jax.jit`, each call
    with a new payload (a scan or a loop does this): the first call compiles, the later ones
    must not. Baseline: before `fly` compiled its own flight, every such call compiled again
    (benchmarks/README.md, "Eager fly")."""
    import time

    design = Design(ISP, MDOT, COASTS)
    payloads = iter(50.0 + 0.01 * np.arange(1, 100))

    def one():
        v = Vehicle(VEHICLE.propellant_kg, VEHICLE.structure_kg, payload_kg=float(next(payloads)))
        return jax.block_until_ready(fly(design, v, rtol=RTOL, atol=RTOL).final.r_km)

    t = time.perf_counter()
    one()
    first = time.perf_counter() - t
    benchmark.extra_info["first_call_s"] = first
    out = benchmark.pedantic(one, rounds=5, iterations=1)
    assert np.isfinite(float(out))
