"""The compilation cache and the store of traced computations: a cached run gives the same
numbers as an uncached one, a damaged entry is traced afresh, and the compiled cores embed no
host callback (which would keep them out of JAX's persistent cache)."""

import json
import os
import subprocess
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ascent_jax import _export
from ascent_jax.io import cache_dir


class _Box(eqx.Module):
    a: jax.Array
    b: jax.Array
    label: str = eqx.field(static=True)


def _work(box, scale):
    return _Box(jnp.sin(box.a) * scale, jnp.cumsum(box.b) ** 2, box.label + "!")


@pytest.fixture
def store(tmp_path):
    _export.enable(tmp_path)
    yield tmp_path
    _export.enable(None)


def test_store_round_trip_is_bit_identical(store, monkeypatch):
    box = _Box(jnp.linspace(0.0, 3.0, 7), jnp.arange(5.0), "x")
    plain = eqx.filter_jit(_work)(box, 2.5)
    first = _export.persistent_jit("work")(_work)(box, 2.5)
    assert len(list(store.glob("work-*.jaxexport"))) == 1
    # A second run (a fresh wrapper) loads the entry: tracing it again would fail here.
    monkeypatch.setattr(_export, "_export", lambda *a, **k: pytest.fail("traced again"))
    second = _export.persistent_jit("work")(_work)(box, 2.5)
    for out in (first, second):
        assert out.label == "x!"
        np.testing.assert_array_equal(out.a, plain.a)
        np.testing.assert_array_equal(out.b, plain.b)


def test_static_values_and_shapes_get_their_own_entries(store):
    f = _export.persistent_jit("work")(_work)
    box = _Box(jnp.ones(3), jnp.ones(4), "x")
    f(box, 1.0)
    f(box, 2.0)                                    # another static value
    f(_Box(jnp.ones(4), jnp.ones(4), "x"), 1.0)    # another shape
    f(_Box(jnp.ones(3), jnp.ones(4), "y"), 1.0)    # another static field
    assert len(list(store.glob("work-*.jaxexport"))) == 4


def test_damaged_entry_is_traced_afresh(store):
    box = _Box(jnp.ones(3), jnp.arange(3.0), "x")
    _export.persistent_jit("work")(_work)(box, 1.0)
    (entry,) = store.glob("work-*.jaxexport")
    entry.write_bytes(b"not an export")
    out = _export.persistent_jit("work")(_work)(box, 1.0)
    np.testing.assert_array_equal(out.b, jnp.cumsum(box.b) ** 2)
    assert entry.read_bytes() != b"not an export"


def test_traced_arguments_use_the_plain_path(store):
    f = _export.persistent_jit("work")(_work)
    grad = jax.grad(lambda a: f(_Box(a, jnp.ones(2), "x"), 2.0).a.sum())(jnp.zeros(3))
    np.testing.assert_allclose(grad, 2.0 * np.ones(3), rtol=0, atol=1e-15)
    assert not list(store.glob("*.jaxexport"))


def test_cache_folder_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("ASCENT_JAX_CACHE_DIR", str(tmp_path / "a"))
    assert cache_dir() == tmp_path / "a"
    monkeypatch.delenv("ASCENT_JAX_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "ascent_jax"


def _cli(args, cache):
    env = dict(os.environ, ASCENT_JAX_CACHE_DIR=str(cache), JAX_PLATFORMS="cpu")
    env.pop("EQX_ON_ERROR", None)
    return subprocess.run([sys.executable, "-m", "ascent_jax", *args], env=env,
                          capture_output=True, text=True, timeout=300, check=True).stdout


@pytest.mark.slow
def test_cli_fly_cold_warm_and_uncached_agree(tmp_path):
    args = ["fly", "--motors", "1D", "2B", "3C", "--coast1", "214", "--json"]
    cold = json.loads(_cli(args, tmp_path / "c"))
    assert list((tmp_path / "c" / "exports").glob("cli_fly-*.jaxexport"))
    warm = json.loads(_cli(args, tmp_path / "c"))
    bare = json.loads(_cli([*args, "--no-cache"], tmp_path / "none"))
    assert cold == warm == bare
    assert not (tmp_path / "none").exists()


_NO_CALLBACKS = """
import jax, jax.numpy as jnp
import ascent_jax as aj
aj.use_compilation_cache(False)
from ascent_jax.design._optimizer import _run_chunk
d = aj.Design.from_catalogue(["1D", "2B", "3C"], 214.0)
text = jax.jit(lambda d: aj.fly(d, t_samples_s=jnp.array([10.0, 300.0])).final.r_km).lower(
    d).as_text()
print(text.count("callback"))
"""


@pytest.mark.slow
def test_compiled_flight_embeds_no_host_callback():
    # In a fresh process: the NaN mode of equinox's checks is process-wide.
    env = dict(os.environ)
    env.pop("EQX_ON_ERROR", None)
    out = subprocess.run([sys.executable, "-c", _NO_CALLBACKS], env=env, capture_output=True,
                         text=True, timeout=300, check=True).stdout
    assert out.strip().splitlines()[-1] == "0"


def test_ahead_of_time_entries_round_trip(store, monkeypatch):
    fn = jax.jit(lambda t: {"y": t["x"] * 2.0, "n": jnp.sum(t["x"])})
    args = ({"x": jax.device_put(jnp.arange(4.0))},)
    out = _export.compile_ahead(fn, args, "double")(*args)
    assert len(list(store.glob("double-*.jaxexport"))) == 1
    monkeypatch.setattr(jax.export, "export", lambda *a, **k: pytest.fail("traced again"))
    again = _export.compile_ahead(fn, args, "double")(*args)
    for o in (out, again):
        np.testing.assert_array_equal(o["y"], 2.0 * np.arange(4.0))
        assert float(o["n"]) == 6.0
