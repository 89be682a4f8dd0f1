"""The key of the store of traced computations follows the functions inside wrappers: a user's
function hidden in `jax.custom_jvp`, `jax.custom_vjp`, `functools.partial`, `jax.jit`,
`functools.wraps`, a bound method, a closure or a callable object is code the key cannot see,
so a call holding one is never stored, and an edit of its body gives the new result in the
next process (runtime/_export.py; docs/architecture.md, "Compiled programs")."""

import json
import os
import subprocess
import sys
import textwrap

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.model import static_atmosphere
from ascent_jax.runtime import _export

# A user's module of atmospheres, h_km -> kg/m³, each the exponential one times FACTOR, the
# number written into every body (not a global), so that an edit is an edit of the bodies.
_USER_MODULE = '''
import functools

import jax
import jax.numpy as jnp
import numpy as np


def _rho(h):
    return FACTOR * 1.225 * jnp.exp(-jnp.asarray(h) / 7.2)


custom_jvp = jax.custom_jvp(_rho)


@custom_jvp.defjvp
def _rho_jvp(primals, tangents):
    return _rho(*primals), -_rho(*primals) / 7.2 * tangents[0]


custom_vjp = jax.custom_vjp(_rho)


def _rho_fwd(h):
    return _rho(h), h


def _rho_bwd(h, g):
    return (-_rho(h) / 7.2 * g,)


custom_vjp.defvjp(_rho_fwd, _rho_bwd)
custom_vmap = jax.custom_batching.custom_vmap(_rho)


@custom_vmap.def_vmap
def _rho_vmap(axis_size, in_batched, h):
    return _rho(h), in_batched[0]


def _scaled(h, scale):
    return scale * FACTOR * 1.225 * jnp.exp(-jnp.asarray(h) / 7.2)


partial = functools.partial(_scaled, scale=1.0)
jit = jax.jit(_rho)


@functools.wraps(jnp.exp)
def wraps(h):
    return FACTOR * 1.225 * jnp.exp(-jnp.asarray(h) / 7.2)


def _closure(scale):
    return lambda h: scale * FACTOR * 1.225 * jnp.exp(-jnp.asarray(h) / 7.2)


closure = _closure(1.0)


class _Model:
    def __call__(self, h):
        return FACTOR * 1.225 * jnp.exp(-jnp.asarray(h) / 7.2)

    def density(self, h):
        return FACTOR * 1.225 * jnp.exp(-jnp.asarray(h) / 7.2)

    def __hash__(self):
        return 0

    def __eq__(self, other):
        return isinstance(other, _Model)


instance = _Model()
method = _Model().density
vectorize = np.vectorize(_rho)
tree_partial = jax.tree_util.Partial(_scaled, scale=1.0)
plain = _rho
'''

KINDS = ("custom_jvp", "custom_vjp", "custom_vmap", "partial", "jit", "wraps", "closure",
         "instance", "method", "plain")
"""The wrappers flown in a fresh process; np.vectorize and jax.tree_util.Partial are checked
in-process only (np.vectorize cannot take a traced altitude)."""


@pytest.fixture
def user_module(monkeypatch):
    """`make(factor)`: the user's module with FACTOR = `factor` in every body, in sys.modules
    under one name (as a module is after an edit: its functions are named as before)."""
    import types

    def make(factor: float):
        name = "ck_user_atmospheres"
        module = types.ModuleType(name)
        monkeypatch.setitem(sys.modules, name, module)
        exec(compile(_USER_MODULE.replace("FACTOR", repr(factor)), f"{name}.py", "exec"),
             module.__dict__)
        return module

    return make


def _keys(atmosphere):
    """(storable, key) of `fly`'s persistent_jit call and of the engine's compile_ahead call
    on a scenario with this atmosphere, as the two paths build them."""
    scenario = aj.Scenario(atmosphere=atmosphere)
    dynamic, static = eqx.partition(((scenario,), {}), eqx.is_array)
    leaves, in_tree = jax.tree.flatten(dynamic)
    jit_path = (_export.storable(aj.fly, static, in_tree),
                _export._key("fly", static, in_tree, leaves))
    leaves, in_tree = jax.tree.flatten(jax.device_put((static_atmosphere(scenario),)))
    ahead = (_export.storable(None, None, in_tree),
             _export._key("engine", ("sharding",), in_tree, leaves))
    return jit_path, ahead


@pytest.mark.parametrize("kind", [*KINDS, "vectorize", "tree_partial"])
def test_a_users_function_in_any_wrapper_is_neither_trusted_nor_keyed(user_module, kind):
    # Guards the store against a stale entry: the trust check took a jax.custom_jvp (and
    # custom_vjp, custom_vmap, np.vectorize, a jitted or functools.wraps'd function) for the
    # library's own code by its class, and the key named the function inside by reference, so
    # an edited body in a fresh process loaded the old computation.
    old = _keys(getattr(user_module(1.0), kind))
    new = _keys(getattr(user_module(50.0), kind))
    for (trusted, key), (trusted_new, key_new) in zip(old, new, strict=True):
        assert not trusted and not trusted_new      # the trust check alone refuses it
        assert key is None and key_new is None      # and so does the key alone


def test_the_package_code_in_the_same_wrappers_is_keyed_by_what_it_holds():
    # The same wrappers around the package's own functions stay stored: one key for identical
    # ones, another where a static value inside differs.
    import functools

    from ascent_jax.model._atmosphere import _at_least, _geopotential_km

    def keys(atmosphere):
        (trusted, key), (trusted_ahead, key_ahead) = _keys(atmosphere)
        assert trusted and trusted_ahead and key is not None and key_ahead is not None
        return key, key_ahead

    assert keys(jax.custom_jvp(_geopotential_km)) == keys(jax.custom_jvp(_geopotential_km))
    clamp = functools.partial(_at_least, low=-5.0)
    assert keys(clamp) == keys(functools.partial(_at_least, low=-5.0))
    assert all(a != b for a, b in zip(keys(clamp), keys(functools.partial(_at_least, low=-4.0)),
                                      strict=True))
    # A module's numbers are static for fly (in the key) and placed arrays for the engine.
    default = keys(aj.ExponentialAtmosphere())
    higher = keys(aj.ExponentialAtmosphere(scale_height_km=8.0))
    assert default[0] != higher[0] and default[1] == higher[1]
    assert _export.storable(jnp.add, None, jax.tree.structure(None))


def test_the_key_alone_refuses_a_users_function_it_would_name_by_reference(user_module):
    # Each guard holds alone: whatever the trust check says, the key refuses a user's
    # function that it would write by its name (its body never enters the key).
    module = user_module(1.0)
    for kind in ("custom_jvp", "custom_vjp", "custom_vmap", "partial", "method", "instance",
                 "plain", "tree_partial", "vectorize"):
        assert _export._key("fly", (getattr(module, kind),), jax.tree.structure(None), []) \
            is None, kind
    assert _export._key("fly", (np.float64(2.0), "x", np.dtype("f8")),
                        jax.tree.structure(None), []) is not None


def test_the_trust_check_follows_attributes_slots_and_c_methods(user_module):
    # A class of trusted code (named here as one of the package's) can still keep a user's
    # function in an attribute or a slot, and a method of a C type keeps its object.
    class Holder:
        pass

    class Slotted:
        __slots__ = ("f",)

        def __init__(self, f):
            self.f = f

    module = user_module(1.0)
    Holder.__module__ = Slotted.__module__ = "ascent_jax.fake"
    holder = Holder()
    holder.fun = module.plain
    assert _export._trusted_object(Holder()) and not _export._trusted_object(holder)
    assert not _export._trusted_object(Slotted(module.plain))
    assert _export._trusted_object(Slotted(jnp.exp))
    assert not _export._trusted_object(module.instance.__ne__)  # a C method hides its object
    assert not _export._trusted_object(sys.modules[module.__name__])
    cyclic = []
    cyclic.append(cyclic)
    assert _export._trusted_object(cyclic)


# ---- two processes, one cache folder, an edited body ---------------------------------------

_RUN = """
import json, sys, warnings
import jax, jax.numpy as jnp
import ascent_jax as aj
from ascent_jax.model import FunctionAtmosphere
from ascent_jax.runtime import _export

sys.path.insert(0, sys.argv[1])
import ck_edited_atmospheres as user

warnings.simplefilter("ignore")
aj.use_compilation_cache()
traced = []
export = _export._export
_export._export = lambda build, specs, name, path: traced.append(name) or export(
    build, specs, name, path)
h = jnp.asarray(0.0)
out = {}
kinds = sys.argv[2].split(",")
for kind in kinds:
    raw = aj.ExponentialAtmosphere() if kind == "package" else getattr(user, kind)
    held = raw if kind == "package" else FunctionAtmosphere(raw)  # as fly_batch holds it
    density = _export.persistent_jit("probe_" + kind)(aj.density_kgm3)
    fn = jax.jit(lambda s: aj.density_kgm3(h, s))
    args = (jax.device_put(aj.Scenario(atmosphere=held)),)
    out[kind] = [float(density(h, aj.Scenario(atmosphere=raw))),
                 float(_export.compile_ahead(fn, args, "probe_ahead_" + kind)(*args))]
print(json.dumps(dict(out=out, traced=traced)))
"""


def _write_user_module(folder, factor):
    folder.mkdir(exist_ok=True)
    text = _USER_MODULE.replace("FACTOR", repr(factor))
    (folder / "ck_edited_atmospheres.py").write_text(textwrap.dedent(text))
    for cached in (folder / "__pycache__").glob("*"):
        cached.unlink()  # the edit is one second after the first write at most


def _run(folder, cache, kinds):
    env = dict(os.environ, ASCENT_JAX_CACHE_DIR=str(cache), JAX_PLATFORMS="cpu")
    env.pop("EQX_ON_ERROR", None)
    out = subprocess.run([sys.executable, "-c", _RUN, str(folder), ",".join(kinds)], env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def edited_runs(tmp_path_factory):
    """Every kind flown in one process, its bodies edited (density × 50), then again in a
    second process on the same cache folder."""
    root = tmp_path_factory.mktemp("edited")
    kinds = ["package", *KINDS]
    _write_user_module(root / "user", 1.0)
    first = _run(root / "user", root / "cache", kinds)
    _write_user_module(root / "user", 50.0)
    second = _run(root / "user", root / "cache", kinds)
    return first, second


@pytest.mark.parametrize("kind", KINDS)
def test_an_edited_body_in_a_wrapper_gives_the_new_result_in_the_next_process(edited_runs,
                                                                              kind):
    # Guards the stale entry of a user's jax.custom_jvp atmosphere (and the other wrappers):
    # a second process with an edited body got the first one's result from the store.
    first, second = edited_runs
    assert first["out"][kind] == pytest.approx([1.225, 1.225], rel=1e-12)
    assert second["out"][kind] == pytest.approx([50 * 1.225, 50 * 1.225], rel=1e-12)


def test_the_package_atmosphere_is_stored_and_loaded_by_the_next_process(edited_runs):
    # The control of the test above: the store was on, and the second process loaded what
    # the first stored instead of tracing it again.
    first, second = edited_runs
    assert {"probe_package", "probe_ahead_package"} <= set(first["traced"])
    assert not {"probe_package", "probe_ahead_package"} & set(second["traced"])
    assert second["out"]["package"] == pytest.approx([1.225, 1.225], rel=1e-12)


_FLY = """
import json, sys
import jax
import jax.numpy as jnp
import numpy as np
import ascent_jax as aj

factor = float(sys.argv[1])
aj.use_compilation_cache()


def _rho(h):
    return factor * 1.225 * jnp.exp(-jnp.asarray(h) / 7.2)


rho = jax.custom_jvp(_rho)


@rho.defjvp
def _rho_jvp(primals, tangents):
    return _rho(*primals), -_rho(*primals) / 7.2 * tangents[0]


design = aj.Design.from_catalogue(["1D", "2B", "3C"], 214.0)
scenario = aj.Scenario(atmosphere=rho, t_final_s=60.0, density_scale=np.array([1.0, 0.5]))
batch = aj.fly_batch(design, scenario=scenario)
one = aj.fly(design, scenario=aj.Scenario(atmosphere=rho, t_final_s=60.0))
print(json.dumps([*np.asarray(batch.final.r_km).tolist(), float(one.final.r_km)]))
"""


@pytest.mark.slow
def test_an_edited_custom_jvp_atmosphere_flies_anew_in_fly_batch_and_fly(tmp_path):
    # Guards the reported case: fly_batch with a jax.custom_jvp atmosphere whose body was
    # then edited (density × 1e6: the flight falls back at once) returned the first run's
    # final radii (60 s of the study's flight, above 6700 km) from the store, not the ground.
    env = dict(os.environ, ASCENT_JAX_CACHE_DIR=str(tmp_path), JAX_PLATFORMS="cpu")
    env.pop("EQX_ON_ERROR", None)

    def run(factor):
        out = subprocess.run([sys.executable, "-c", _FLY, repr(factor)], env=env,
                             capture_output=True, text=True, timeout=600, check=True)
        return json.loads(out.stdout.strip().splitlines()[-1])

    first = run(1.0)
    assert min(first) > 6600.0
    dense = run(1e6)
    assert max(dense) < 6378.2
