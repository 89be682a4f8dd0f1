"""The Monte Carlo of flights whose guidance steers (docs/model.md, "Closed-loop steering"):
each chunk of dispersed samples flown by `jax.vmap(fly)`.

Why not the batched kernel: it does not steer in cycles yet. `fly`'s steered flight computes
each cycle's command from the member's own state inside its solve, which vmaps as it is; it is
slower per flight than the kernel (benchmarks/README.md, "Closed-loop steering"), and each
sample's outcome is the same whatever its partners (tested). The draws are `monte_carlo`'s:
sample i has the same parameters in a guided and an unguided run of the same seed.
"""

import time

import jax
import jax.numpy as jnp
import numpy as np

from .._util import close_at_end
from ..flight import fly
from . import _engine
from ._dispersions import sample_values

__all__ = ["fly_steered_members"]

GUIDED_CHUNK = 1024
"""Samples per vmapped call of a steered Monte Carlo (power-of-two chunks compile once)."""


@jax.jit
def _fly_members(design, vehicle, scenario, tol):
    return jax.vmap(lambda d, v, s: fly(d, v, s, rtol=tol, atol=tol, n_peak=33))(
        design, vehicle, scenario)


def _to_batch(flight, n, timing) -> _engine.BatchFlight:
    """A vmapped Flight's first n members as a BatchFlight (NumPy)."""
    arrays = jax.tree_util.tree_map(lambda a: np.asarray(a)[:n], flight)
    fields = {name: getattr(arrays, name) for name in (
        "status", "t_s", "final", "orbit", "phase_end_t_s", "phase_end", "max_alt_km",
        "num_steps", "trajectory", "samples", "loads", "controls")}
    return _engine.BatchFlight(**fields, iterations=np.zeros(n, np.int32), timing=timing,
                               earth_rotation_rad_s=flight.earth_rotation_rad_s)


def fly_steered_members(sampled, spec, noms, seed, n, *, rtol: float, progress: bool = False):
    """Fly n dispersed samples of a steered flight: `sampled(values, n)` gives the members'
    (design, vehicle, scenario) of the drawn values (`monte_carlo`'s `_sampled`). Returns
    (BatchFlight, the drawn values by name, compile s, run s)."""
    size = min(GUIDED_CHUNK, 1 << max(int(np.ceil(np.log2(max(n, 1)))), 3))
    tol = jnp.asarray(float(rtol))
    flights, drawn, compile_s, run_s = [], [], 0.0, 0.0
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n, desc="guided samples", unit="sample")
    for lo in range(0, n, size):
        hi = min(lo + size, n)
        values = sample_values(spec, noms, seed, lo, hi)
        drawn.append(values)
        members = _engine.broadcast_members(hi - lo, **dict(zip(
            ("design", "vehicle", "scenario"), sampled(values, hi - lo), strict=True)))
        members = jax.tree_util.tree_map(lambda a: _engine.pad_rows(a, size), members)
        t0 = time.perf_counter()
        if lo == 0:
            lowered = _fly_members.lower(*members, tol)
            compiled = lowered.compile()
            compile_s = time.perf_counter() - t0
            t0 = time.perf_counter()
        out = compiled(*members, tol)
        jax.block_until_ready(out.status)
        run_s += time.perf_counter() - t0
        flights.append(jax.tree_util.tree_map(lambda a, k=hi - lo: np.asarray(a)[:k], out))
        if bar is not None:
            bar.update(hi - lo)
    close_at_end(bar)
    merged = jax.tree_util.tree_map(lambda *a: np.concatenate(a), *flights)
    timing = _engine.BatchTiming(compile_s=compile_s, run_s=run_s, n_flights=n, n_devices=1)
    values = {name: np.concatenate([d[name] for d in drawn]) for name in spec}
    return _to_batch(merged, n, timing), values, compile_s, run_s
