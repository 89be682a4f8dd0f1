"""A long session does not die of its compiled programs (docs/architecture.md, "Compiled
programs"): the knobs a user varies are values of one program, the memo registry is bounded,
and a crowded process releases what it compiled before Linux's memory-map limit kills it."""

import os
import subprocess
import sys
import textwrap

import jax.numpy as jnp
import pytest

from ascent_jax.runtime import _maps, _memo

SESSION = textwrap.dedent("""
    import numpy as np
    import jax
    import ascent_jax as aj
    from ascent_jax.runtime import _maps

    compiles = [0]
    jax.monitoring.register_event_duration_secs_listener(
        lambda e, s, **k: compiles.__setitem__(0, compiles[0] + 1)
        if e == "/jax/core/compile/backend_compile_duration" else None)
    design = aj.Design([272.3286432953248, 256.2533361994807, 279.9937199588445],
                       [220.30767975317565, 625.6046081598739, 119.95316425361928],
                       [138.63762859837982, 130.64503510344122])
    rng = np.random.default_rng(0)
    peak = 0
    for i in range(100):
        tol = float(10.0 ** rng.uniform(-12, -8))
        kw = {}
        if i % 3 == 1:
            kw["steering"] = aj.Steering([30.0, 120.0, 300.0], rng.uniform(-5, 5, 3))
        if i % 4 == 2:
            kw.update(latitude_deg=rng.uniform(-10, 10), longitude_deg=rng.uniform(0, 180),
                      azimuth_deg=rng.uniform(60, 120),
                      earth_rotation_rad_s=aj.OMEGA_EARTH_RAD_S)
        scenario = aj.Scenario(gamma0_deg=rng.uniform(80, 89), **kw)
        flight = aj.fly(design, scenario=scenario, rtol=tol, atol=tol)
        assert int(flight.status) >= 0
        batch = aj.Design(np.asarray(design.isp_s) * (1 + 0.002 * rng.standard_normal((8, 3))),
                          design.mdot_kgs, design.coast_s)
        flights = aj.fly_batch(batch, scenario=scenario, rtol=tol, atol=tol, chunk_size=8)
        assert len(flights.status) == 8
        peak = max(peak, _maps.map_count())
    print("SESSION", compiles[0], peak, _maps.map_limit(), _maps.releases())
""")


@pytest.mark.slow
def test_a_session_of_100_configurations_completes():
    """100 configurations of `fly` and `fly_batch`: tolerances, steering, sites and launch
    angles drawn at random. Before the tolerances were values, every new tolerance compiled
    the flight and the kernel again; here the session compiles a few programs and stays far
    from the process's memory-map limit."""
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=1")
    run = subprocess.run([sys.executable, "-c", SESSION], capture_output=True, text=True,
                         env=env, timeout=1500)
    assert run.returncode == 0, run.stderr[-3000:]
    line = next(x for x in run.stdout.splitlines() if x.startswith("SESSION"))
    compiles, peak, limit, _ = (int(v) for v in line.split()[1:])
    assert peak < _maps.CROWDED * limit, line
    # Four forms (planar or turning Earth, steered or not) of fly and of the kernel, and the
    # small eager programs around them; one program per tolerance would be hundreds.
    assert compiles < 150, line


def test_a_crowded_process_releases_what_it_compiled():
    """Past the share of the memory-map limit, the next look after a compilation releases the
    memo registry and JAX's caches; without a compilation since the last look it reads
    nothing."""
    _memo.memo("test_kind", 1, lambda: object())
    assert _memo.memo_kinds().get("test_kind") == 1
    before = _maps.releases()
    jnp.sin(jnp.arange(7.0) * 1.234567)  # compiles something new
    assert _maps.release_if_crowded(fraction=0.0)
    assert _maps.releases() == before + 1
    assert "test_kind" not in _memo.memo_kinds()
    assert not _maps.release_if_crowded(fraction=0.0)  # nothing compiled since


def test_the_memo_registry_forgets_the_least_recently_used():
    _memo.clear_memo()
    for k in range(_memo.MEMO_BOUND):
        _memo.memo("lru", k, lambda k=k: k)
    _memo.memo("lru", 0, lambda: "rebuilt")  # used again: now the most recent
    _memo.memo("lru", "new", lambda: "new")
    assert _memo.memo_kinds()["lru"] == _memo.MEMO_BOUND
    assert _memo.memo("lru", 0, lambda: "rebuilt") == 0
    assert _memo.memo("lru", 1, lambda: "rebuilt") == "rebuilt"
    _memo.clear_memo()
