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

from ascent_jax.runtime import _export, cache_dir


class _Box(eqx.Module):
    a: jax.Array
    b: jax.Array
    label: str = eqx.field(static=True)


def _work(box, scale):
    return _Box(jnp.sin(box.a) * scale, jnp.cumsum(box.b) ** 2, box.label + "!")


@pytest.fixture
def store(tmp_path, monkeypatch):
    # The store keeps only computations of code its key covers (the package, the pinned
    # libraries); these tests' own classes and functions count as such here.
    monkeypatch.setattr(_export, "_TRUSTED_CODE", (*_export._TRUSTED_CODE, __name__))
    monkeypatch.setattr(_export, "_DATA_MODULES", (*_export._DATA_MODULES, __name__))
    _export.enable(tmp_path)
    yield tmp_path
    _export.enable(None)


@pytest.fixture
def untrusted_store(tmp_path):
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
    assert list((tmp_path / "c" / "exports").glob("fly-*.jaxexport"))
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


# ---- issue 21 ------------------------------------------------------------------------------


def _user_atmosphere(factor):
    """A user's own atmosphere class, defined anew with the same name (as after an edit)."""

    class UserAtmosphere(eqx.Module):
        rho0: jax.Array

        def __call__(self, h_km):
            return factor * self.rho0 * jnp.exp(-jnp.asarray(h_km) / 7.2)

    UserAtmosphere.__qualname__ = "UserAtmosphere"
    return UserAtmosphere


def test_a_users_atmosphere_class_is_never_stored(untrusted_store):
    # Guards issue 21 item 3: a user's class was keyed by its name, so an edit of its code
    # (density x 50) returned the stored, old result.
    import ascent_jax as aj

    density = _export.persistent_jit("user_density")(aj.density_kgm3)
    old = aj.Scenario(atmosphere=_user_atmosphere(1.0)(jnp.asarray(1.225)))
    new = aj.Scenario(atmosphere=_user_atmosphere(50.0)(jnp.asarray(1.225)))
    assert float(density(jnp.asarray(0.0), old)) == pytest.approx(1.225)
    assert float(density(jnp.asarray(0.0), new)) == pytest.approx(50 * 1.225)
    fn = jax.jit(lambda s: aj.density_kgm3(jnp.asarray(0.0), s))
    for scenario, want in ((old, 1.225), (new, 50 * 1.225)):
        args = (jax.device_put(scenario),)
        assert float(_export.compile_ahead(fn, args, "user_density_aot")(*args)) == \
            pytest.approx(want)
    assert not list(untrusted_store.glob("*.jaxexport"))
    # The package's own classes are stored as before.
    plain = aj.Scenario(atmosphere=aj.ExponentialAtmosphere(jnp.asarray(1.225)))
    assert float(density(jnp.asarray(0.0), plain)) == pytest.approx(1.225)
    assert len(list(untrusted_store.glob("user_density-*.jaxexport"))) == 1


def test_a_users_function_or_static_value_is_never_stored(untrusted_store):
    # Guards issue 21 item 3: code the key cannot see takes the plain path.
    f = _export.persistent_jit("user_fn")(_work)                 # a function outside the package
    f(_Box(jnp.ones(2), jnp.ones(2), "x"), 1.0)
    g = _export.persistent_jit("user_static")(jnp.add)
    g(jnp.ones(2), jnp.ones(2))                                   # trusted: stored
    assert [p.name.split("-")[0] for p in untrusted_store.glob("*.jaxexport")] == ["user_static"]
    assert not _export.storable(jnp.add, (lambda x: x,), jax.tree.structure(None))


def test_the_key_covers_every_layer_of_the_package():
    # Guards issue 21 item 3: the digest covered only io/ (the module's own folder) since the
    # refactor, so an edit of the physics kept the stored computations.
    names = {p.relative_to(_export._PACKAGE).as_posix() for p in _export._digested_files()}
    assert {"flight/_fly.py", "model/_dynamics.py", "batch/_kernel.py", "runtime/_export.py",
            "data/motors.csv"} <= names


class _Evil:
    def __reduce__(self):
        import os

        return os.system, (f"touch {self.marker}",)


def test_an_entry_that_names_another_global_is_refused_and_traced_afresh(store):
    # Guards issue 21 item 6: the store unpickled entries without restriction, so an entry
    # rewritten to call os.system ran it on the next call.
    box = _Box(jnp.ones(3), jnp.arange(3.0), "x")
    _export.persistent_jit("work")(_work)(box, 1.0)
    (entry,) = store.glob("work-*.jaxexport")
    exported, _ = _export._decode(entry.read_bytes())
    evil = _Evil()
    evil.marker = store / "ran"
    import pickle

    entry.write_bytes(_export._encode("work", exported, pickle.dumps(evil)))
    out = _export.persistent_jit("work")(_work)(box, 1.0)
    assert not (store / "ran").exists()
    np.testing.assert_array_equal(out.b, jnp.cumsum(box.b) ** 2)
    assert out.label == "x!"
    assert _export._load(entry) is not None  # replaced by a good entry


@pytest.mark.parametrize("module, name", [
    ("posix", "system"), ("os", "system"), ("builtins", "eval"), ("builtins", "getattr"),
    ("subprocess", "Popen"), ("ascent_jax.io._output", "OutputFolder"),
    ("ascent_jax.runtime._export", "_write"), ("importlib", "import_module"),
    ("equinox", "filter_jit"), ("jax.numpy", "add")])
def test_the_unpickler_allows_only_tree_machinery_and_data_classes(module, name):
    # Guards issue 21 item 6: the explicit set of globals an entry may name.
    import pickle

    data = b"\x80\x04\x8c" + bytes([len(module)]) + module.encode() + b"\x8c" + \
        bytes([len(name)]) + name.encode() + b"\x93."
    with pytest.raises(pickle.UnpicklingError, match="not allowed"):
        _export._loads(data)


def test_the_package_output_structures_load():
    # Guards issue 21 item 6: what the package stores passes the restricted unpickler.
    import optax

    import ascent_jax as aj
    from ascent_jax.reference import BVPStatus

    zero = jnp.zeros(())
    state = aj.State(zero, zero, zero, zero, zero)
    flight = aj.Flight(status=jnp.int32(0), t_s=zero, final=state,
                       orbit=aj.orbital_elements(7000.0, 7.5, 0.0), phase_end_t_s=jnp.zeros(6),
                       phase_end=state, max_alt_km=zero, num_steps=jnp.zeros(6, jnp.int32),
                       trajectory=None)
    trees = [flight, optax.adam(1e-3).init(jnp.zeros(3)), optax.lbfgs().init(jnp.zeros(3)),
             (BVPStatus.success, np.float64(0.01), np.int32(3), "given tf", (1.0, 2.0))]
    for tree in trees:
        dynamic, static = eqx.partition(tree, eqx.is_array)
        treedef = jax.tree.structure(dynamic)
        got_tree, got_static = _export._loads(_export._dumps((treedef, static)))
        assert got_tree == treedef
        assert jax.tree.structure(got_static) == jax.tree.structure(static)


_CACHE_RUN = """
import warnings, jax, jax.numpy as jnp
import ascent_jax as aj
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    aj.use_compilation_cache()
    jax.jit(lambda x: jnp.sin(x) * 3.0 + x ** 2)(jnp.arange(5.0)).block_until_ready()
print(sum("compilation cache" in str(w.message) for w in caught))
"""


def _cache_run(cache):
    env = dict(os.environ, ASCENT_JAX_CACHE_DIR=str(cache), JAX_PLATFORMS="cpu")
    out = subprocess.run([sys.executable, "-c", _CACHE_RUN], env=env, capture_output=True,
                         text=True, timeout=300, check=True)
    return int(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_a_damaged_compilation_cache_entry_is_replaced(tmp_path):
    # Guards issue 21 item 11: JAX never overwrites an entry it failed to read, so every
    # later run warned and compiled again.
    assert _cache_run(tmp_path) == 0
    entries = list(tmp_path.glob("*-cache"))
    assert entries
    for path in entries:
        path.write_bytes(b"damaged")
    assert _cache_run(tmp_path) >= 1          # read, failed, compiled, replaced
    assert all(p.read_bytes() != b"damaged" for p in entries if p.exists())
    assert _cache_run(tmp_path) == 0          # and loads from then on


@pytest.mark.parametrize("kind", ["cannot be made", "read-only"])
def test_an_unwritable_cache_folder_means_no_cache_and_one_warning(tmp_path, kind, monkeypatch):
    # Guards issue 21 item 10: a read-only, empty cache folder made every command raise.
    import ascent_jax as aj

    if kind == "cannot be made":
        folder = "/proc/ascent_jax_cache"
    else:
        if os.geteuid() == 0:
            pytest.skip("root writes into a read-only folder")
        folder = tmp_path / "ro"
        folder.mkdir()
        folder.chmod(0o555)
    monkeypatch.setenv("ASCENT_JAX_CACHE_DIR", str(folder))
    with pytest.warns(RuntimeWarning, match="running without the cache") as caught:
        assert aj.use_compilation_cache() is None
    assert len(caught) == 1
    assert _export._STATE["folder"] is None
    env = dict(os.environ, ASCENT_JAX_CACHE_DIR=str(folder), JAX_PLATFORMS="cpu")
    out = subprocess.run([sys.executable, "-m", "ascent_jax", "config", "--print"], env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.startswith("# ascent_jax configuration")
    assert len([line for line in out.stderr.splitlines() if "cache" in line]) == 1


_ON_THEN_OFF = """
import pathlib, sys, jax, jax.numpy as jnp
import ascent_jax as aj
folder = pathlib.Path(aj.use_compilation_cache())
jax.jit(lambda x: jnp.sin(x) * 3.0)(jnp.arange(5.0)).block_until_ready()
cached = len(list(folder.glob("*-cache")))
assert aj.use_compilation_cache(False) is None
jax.jit(lambda x: jnp.cos(x) * 7.0 + x)(jnp.arange(6.0)).block_until_ready()
after_off = len(list(folder.glob("*-cache")))
assert aj.use_compilation_cache() == folder
jax.jit(lambda x: jnp.tan(x) - 2.0)(jnp.arange(4.0)).block_until_ready()
print(cached, after_off, len(list(folder.glob("*-cache"))))
"""


def test_turning_the_cache_off_stops_a_started_cache_in_the_same_process(tmp_path):
    # JAX keeps using a started cache until it is reset, and decides that it is in use from
    # its enable switch, not its folder: `--no-cache` after a cached call in one process
    # (a notebook calling `main`, a test) must write nothing, and turning it on again writes.
    env = dict(os.environ, ASCENT_JAX_CACHE_DIR=str(tmp_path), JAX_PLATFORMS="cpu")
    out = subprocess.run([sys.executable, "-c", _ON_THEN_OFF], env=env, capture_output=True,
                         text=True, timeout=300, check=True)
    cached, after_off, again = map(int, out.stdout.split()[-3:])
    assert cached >= 1
    assert after_off == cached
    assert again > after_off
