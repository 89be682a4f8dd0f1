"""Calibration cost: a 3-parameter fit to 20 observations after compile (goal ≤ 10 s), and the
forward-mode Jacobian per observation against one forward flight."""

import time

import jax
import jax.numpy as jnp
import numpy as np

import ascent_jax as aj
from ascent_jax.calibration._fit import _apply, _layout, _model

V = aj.Vehicle.from_shares(warn=False)
S = aj.Scenario()
FLIGHTS = [aj.Design.from_catalogue(["1D", "2B", "3C"], 50.0),
           aj.Design.from_catalogue(["1D", "2B", "3C"], 150.0),
           aj.Design([272.33, 256.25, 279.99], [220.31, 625.60, 119.95], [138.64, 130.65])]
TIMES = [[5.0, 12.0, 20.0, 24.0, 30.0, 60.0, 120.0], [3.0, 15.0, 40.0, 100.0, 180.0, 200.0],
         [10.0, 30.0, 42.0, 80.0, 181.5, 250.0, 400.0]]
TRUTH = dict(drag_coefficient=0.62, scale_height_km=6.7, isp_scale1=1.02)
FREE = tuple(TRUTH)


def observations():
    theta = jnp.asarray([TRUTH[n] for n in FREE])
    rng = np.random.default_rng(1)
    sigma = dict(r_km=0.1, V_kms=0.001, gamma_deg=0.05)
    rows = []
    for design, ts in zip(FLIGHTS, TIMES, strict=True):
        d, v, s = _apply(theta, FREE, design, V, S)
        st = aj.fly(d, v, s, rtol=1e-12, atol=1e-12, t_samples_s=jnp.asarray(ts)).samples
        exact = dict(r_km=st.r_km, V_kms=st.V_kms, gamma_deg=jnp.rad2deg(st.gamma_rad))
        for i, t in enumerate(ts):
            rows.append((design, t, {q: float(exact[q][i]) + sigma[q] * rng.standard_normal()
                                     for q in sigma}, sigma))
    return aj.Observations.from_rows(rows)


def test_bench_three_parameter_fit(benchmark):
    obs = observations()
    t0 = time.perf_counter()
    first = aj.calibrate(obs, FREE)
    first_s = time.perf_counter() - t0
    times = []

    def run():
        t = time.perf_counter()
        res = aj.calibrate(obs, FREE)
        times.append(time.perf_counter() - t)
        return res

    res = benchmark.pedantic(run, rounds=1 if benchmark.disabled else 5, iterations=1)
    benchmark.extra_info.update(first_call_s=first_s, warm_min_s=min(times),
                                observations=obs.n, steps=res.iterations, status=res.status)
    print(f"\n3-parameter fit, {obs.n} observations ({obs.n_measurements} measurements): first "
          f"call {first_s:.1f} s, warm {min(times):.3f} s, {res.iterations} steps, "
          f"{first.status}")


def test_jacobian_cost_per_observation(benchmark):
    obs = observations()
    times, index = _layout(obs)
    struct = (obs.designs, jnp.asarray(times), jnp.asarray(index))
    theta = jnp.asarray([TRUTH[n] for n in FREE])
    model = jax.jit(lambda th: _model(th, FREE, struct, V, S, 1e-10, 1e-10))
    jac = jax.jit(jax.jacfwd(lambda th: _model(th, FREE, struct, V, S, 1e-10, 1e-10)))
    one = jax.jit(lambda d: aj.fly(d, V, S, rtol=1e-10, atol=1e-10, n_peak=0).final.r_km)
    fns = [lambda: model(theta), lambda: jac(theta), lambda: one(FLIGHTS[2])]
    for fn in fns:
        jax.block_until_ready(fn())
    best = [np.inf] * 3
    for _ in range(3 if benchmark.disabled else 30):
        for k, fn in enumerate(fns):
            t = time.perf_counter()
            jax.block_until_ready(fn())
            best[k] = min(best[k], time.perf_counter() - t)
    t_model, t_jac, t_flight = best
    per_obs = t_jac / obs.n
    benchmark.extra_info.update(model_ms=t_model * 1e3, jacobian_ms=t_jac * 1e3,
                                flight_ms=t_flight * 1e3, jacobian_per_observation_ms=per_obs
                                * 1e3, jacobian_per_observation_over_flight=per_obs / t_flight)
    print(f"\nmodel at {obs.n} observations ({len(FLIGHTS)} flights) {t_model * 1e3:.2f} ms; "
          f"its 3-column Jacobian {t_jac * 1e3:.2f} ms = {per_obs * 1e3:.3f} ms per "
          f"observation = {per_obs / t_flight:.2f} forward flights ({t_flight * 1e3:.2f} ms)")
    benchmark.pedantic(lambda: None, rounds=1)
