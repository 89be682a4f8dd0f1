"""Other libraries' private names: only `runtime/_private.py` reaches them, and each one that is
gone (another JAX or equinox) turns its feature off with a warning instead of failing, with
the same results (docs/architecture.md, "Other libraries' private names"). The devices' and
the registry's public replacements keep their behaviour."""

import ast
import json
import os
import pathlib
import re
import subprocess
import sys
import textwrap
import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.runtime import _export, _private

PACKAGE = pathlib.Path(aj.__file__).parent
ADAPTER = PACKAGE / "runtime" / "_private.py"

# A dotted module path of JAX or equinox with a private component: `jax._src.xla_bridge`.
_PRIVATE_PATH = re.compile(r"(jax|jaxlib|equinox)(\.\w+)*\._\w*(\.\w+)*")


def _private_uses(source: str) -> list[str]:
    """The private modules of JAX and equinox that `source` imports (`import`, `from`, a
    module path as a string, e.g. for `importlib.import_module`)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [a.name for a in node.names if _PRIVATE_PATH.fullmatch(a.name)]
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            found += [f"{node.module}.{a.name}" for a in node.names
                      if _PRIVATE_PATH.fullmatch(f"{node.module}.{a.name}")]
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            if _PRIVATE_PATH.fullmatch(node.value):
                found.append(node.value)
    return found


def test_the_search_finds_every_form_of_private_import():
    source = textwrap.dedent("""
        import jax._src.xla_bridge
        from jax._src import compilation_cache
        from equinox import _errors
        from equinox._module._flatten import MISSING
        importlib.import_module("jax._src.lru_cache")
        import jax.numpy, equinox.nn
        from jax.experimental.compilation_cache import compilation_cache
        from . import _private
        x = "see jax._src for why"
    """)
    assert _private_uses(source) == [
        "jax._src.xla_bridge", "jax._src.compilation_cache", "equinox._errors",
        "equinox._module._flatten.MISSING", "jax._src.lru_cache"]


def test_only_the_adapter_reaches_private_names():
    wrong = {str(path.relative_to(PACKAGE)): uses for path in PACKAGE.rglob("*.py")
             if path != ADAPTER and (uses := _private_uses(path.read_text(encoding="utf-8")))}
    assert not wrong, wrong
    assert _private_uses(ADAPTER.read_text(encoding="utf-8"))  # the search does look


# ---- equinox's check switch (EQX_ON_ERROR) ----------------------------------------------


def test_equinox_check_switch_falls_back_with_a_warning(monkeypatch):
    import equinox._errors as errors

    from ascent_jax.runtime import _cache

    monkeypatch.delenv("EQX_ON_ERROR", raising=False)
    monkeypatch.delattr(errors, "EQX_ON_ERROR")
    with pytest.warns(RuntimeWarning, match="no EQX_ON_ERROR switch"):
        assert _cache._checks_as_nan() is False


def test_equinox_check_switch_sets_nan_mode(monkeypatch):
    import equinox._errors as errors

    from ascent_jax.runtime import _cache

    monkeypatch.delenv("EQX_ON_ERROR", raising=False)
    monkeypatch.setattr(errors, "EQX_ON_ERROR", "raise")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _cache._checks_as_nan() is True
    assert errors.EQX_ON_ERROR == "nan"


@pytest.mark.parametrize("gone", ["module", "another type"])
def test_equinox_check_switch_of_another_shape_is_left_alone(monkeypatch, gone):
    import equinox._errors as errors

    from ascent_jax.runtime import _cache

    monkeypatch.delenv("EQX_ON_ERROR", raising=False)
    monkeypatch.setattr(errors, "EQX_ON_ERROR", 1)
    if gone == "module":
        monkeypatch.setitem(sys.modules, "equinox._errors", None)
    with pytest.warns(RuntimeWarning, match="no EQX_ON_ERROR switch"):
        assert _cache._checks_as_nan() is False
    assert errors.EQX_ON_ERROR == 1


def test_a_users_equinox_setting_is_kept(monkeypatch):
    import equinox._errors as errors

    from ascent_jax.runtime import _cache

    monkeypatch.setenv("EQX_ON_ERROR", "raise")
    monkeypatch.setattr(errors, "EQX_ON_ERROR", "raise")
    assert _cache._checks_as_nan() is True
    assert errors.EQX_ON_ERROR == "raise"


# ---- equinox's MISSING sentinel (the export store) --------------------------------------


def test_the_equinox_sentinel_is_the_one_in_module_structures():
    from equinox._module._flatten import MISSING

    assert _private.equinox_missing() is MISSING
    assert _export._EQX_MISSING is MISSING


@pytest.mark.parametrize("gone", ["module", "name", "another object"])
def test_a_missing_equinox_sentinel_is_none(monkeypatch, gone):
    import equinox._module._flatten as flatten

    if gone == "module":
        monkeypatch.setitem(sys.modules, "equinox._module._flatten", None)
    elif gone == "name":
        monkeypatch.delattr(flatten, "MISSING")
    else:
        monkeypatch.setattr(flatten, "MISSING", object())
    assert _private.equinox_missing() is None


def test_export_store_stays_off_without_the_equinox_sentinel(monkeypatch, tmp_path):
    # The store pickles tree structures that hold equinox's MISSING sentinel; an equinox
    # without it turns the store off (plain jit, same results) instead of failing.
    monkeypatch.setattr(_export, "_EQX_MISSING", None)
    monkeypatch.setitem(_export._STATE, "folder", None)
    with pytest.warns(RuntimeWarning, match="no MISSING sentinel"):
        _export.enable(tmp_path)
    assert _export._STATE["folder"] is None
    scenario = aj.Scenario()
    h = jnp.linspace(0.0, 80.0, 5)
    got = _export.persistent_jit("density")(aj.density_kgm3)(h, scenario)
    np.testing.assert_array_equal(got, eqx.filter_jit(aj.density_kgm3)(h, scenario))
    assert not list(tmp_path.iterdir())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _export.enable(None)  # turning it off says nothing


# ---- JAX's tree registry (the export store): the public object ---------------------------


def test_a_stored_tree_structure_names_no_private_module():
    zero = jnp.zeros(())
    state = aj.State(zero, zero, zero, zero, zero)
    treedef = jax.tree.structure((state, {"a": zero}, [zero, None]))
    data = _export._dumps(treedef)
    assert b"jax._src" not in data  # the registry is held by a persistent id, not its module
    assert _export._loads(data) == treedef


# ---- JAX's compilation cache (replacing a damaged entry) --------------------------------


@pytest.fixture
def jax_cache(monkeypatch, tmp_path):
    """JAX's compilation cache module with a file cache of its own in `tmp_path`, restored
    after the test."""
    from jax._src import compilation_cache as cc
    from jax._src.lru_cache import LRUCache

    monkeypatch.setattr(cc, "_cache", LRUCache(str(tmp_path), max_size=-1))
    return cc


def test_the_damaged_entry_replacement_wraps_jax_cache_once(jax_cache, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _private.replace_damaged_cache_entries() is True
        assert _private.replace_damaged_cache_entries() is True
    cache = jax_cache._cache
    assert isinstance(cache, _private.ReplacingCache)
    assert not isinstance(cache._base, _private.ReplacingCache)
    cache.put("k", b"good")
    (tmp_path / "k-cache").write_bytes(b"damaged")
    assert cache.get("k") == b"damaged"        # JAX reads it, fails, compiles, and offers:
    cache.put("k", b"fresh")
    assert cache.get("k") == b"fresh"


def test_a_cache_of_another_kind_stays_jax_own(monkeypatch, jax_cache):
    from jax._src.compilation_cache import VerificationCache

    checking = VerificationCache(jax_cache._cache)
    monkeypatch.setattr(jax_cache, "_cache", checking)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _private.replace_damaged_cache_entries() is False
    assert jax_cache._cache is checking


@pytest.mark.parametrize("gone", ["module", "LRUCache", "initializer"])
def test_an_unreachable_jax_cache_is_left_alone_with_a_warning(monkeypatch, jax_cache, gone):
    before = jax_cache._cache
    if gone == "module":
        monkeypatch.setitem(sys.modules, "jax._src.compilation_cache", None)
    elif gone == "LRUCache":
        import jax._src.lru_cache as lru

        monkeypatch.delattr(lru, "LRUCache")
    else:
        monkeypatch.setattr(jax_cache, "_cache", None)
        monkeypatch.delattr(jax_cache, "_initialize_cache")
        before = None
    with pytest.warns(RuntimeWarning, match="compilation cache cannot be wrapped"):
        assert _private.replace_damaged_cache_entries() is False
    assert jax_cache._cache is before


_ALL_GONE = """
import json, sys, warnings
import jax, jax.numpy as jnp
import jax.experimental.compilation_cache.compilation_cache
import diffrax, equinox, lineax, optax, optimistix
for name in ("equinox._errors", "equinox._module._flatten", "jax._src.lru_cache"):
    sys.modules[name] = None
import ascent_jax as aj
from ascent_jax.runtime import _export
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    folder = aj.use_compilation_cache()
h = jnp.linspace(0.0, 80.0, 5)
rho = _export.persistent_jit("density")(aj.density_kgm3)(h, aj.Scenario())
y = jax.jit(lambda x: jnp.sin(x) * 3.0 + x ** 2)(jnp.arange(5.0))
print(json.dumps(dict(warnings=sorted(str(w.message).split(":")[0] for w in caught
                                      if w.category is RuntimeWarning),
                      folder=str(folder), rho=rho.tolist(), y=y.tolist())))
"""


def test_without_any_private_name_the_library_runs_with_the_same_results(tmp_path):
    # A fresh process in which all three private modules are gone: the cache is still on
    # (as JAX's own), the store is off, each says so once, and the numbers are the same.
    env = dict(os.environ, ASCENT_JAX_CACHE_DIR=str(tmp_path), JAX_PLATFORMS="cpu")
    env.pop("EQX_ON_ERROR", None)
    run = subprocess.run([sys.executable, "-c", _ALL_GONE], env=env, capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    got = json.loads(run.stdout.strip().splitlines()[-1])
    assert got["warnings"] == ["this JAX's compilation cache cannot be wrapped",
                               "this equinox has no EQX_ON_ERROR switch",
                               "this equinox has no MISSING sentinel that the store of traced "
                               "computations can keep"]
    assert got["folder"] == str(tmp_path)
    assert list(tmp_path.glob("*-cache"))               # JAX's own cache works
    assert not list((tmp_path / "exports").iterdir())   # the store is off
    h = jnp.linspace(0.0, 80.0, 5)
    np.testing.assert_array_equal(got["rho"], aj.density_kgm3(h, aj.Scenario()))
    x = jnp.arange(5.0)
    np.testing.assert_array_equal(got["y"], jnp.sin(x) * 3.0 + x ** 2)


# ---- the devices: JAX's public jax_num_cpu_devices -------------------------------------


_CORES = """
import os, jax
from ascent_jax.runtime import use_all_cores
n = use_all_cores()
flags = os.environ["XLA_FLAGS"]
print(n, len(os.sched_getaffinity(0)), jax.device_count(), flags, use_all_cores())
"""


def test_one_host_device_per_core_before_the_backend_starts():
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    env.pop("XLA_FLAGS", None)
    env.pop("JAX_NUM_CPU_DEVICES", None)
    run = subprocess.run([sys.executable, "-c", _CORES], env=env, capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    n, cores, devices, flags, again = run.stdout.split()
    assert n == cores == devices and again == "None"
    assert flags == f"--xla_force_host_platform_device_count={cores}"


def test_the_device_count_is_left_alone_once_the_backend_runs(monkeypatch):
    jnp.zeros(1).block_until_ready()  # the backend is up
    devices = jax.device_count()
    monkeypatch.delenv("XLA_FLAGS", raising=False)
    assert aj.use_all_cores() is None
    assert "XLA_FLAGS" not in os.environ and jax.device_count() == devices
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_use_thunk_runtime=true")
    assert aj.use_all_cores() is None
    assert os.environ["XLA_FLAGS"] == "--xla_cpu_use_thunk_runtime=true"
