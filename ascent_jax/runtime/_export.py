"""Traced computations kept on disk, so that a second run skips tracing as well as compiling.

JAX's persistent compilation cache skips XLA compilation but not tracing, and tracing the
simulator inside an optimiser loop takes seconds. `persistent_jit` therefore keeps the traced
and lowered computation itself (`jax.export`, serialized StableHLO) in the cache folder, keyed
by everything that could change it: the package's own source and data files, the versions of
JAX and the libraries it traces through, the platform and device count, and the arguments'
tree structure, static values, shapes and dtypes. A run with the same key loads the
computation and calls it; the compilation cache then supplies the executable.

Only computations made of code that the key covers are stored: the package's and the pinned
libraries' (`_TRUSTED_CODE`). A function, a class (e.g. a user's own `eqx.Module` atmosphere),
a static value or a closure from anywhere else is code the key cannot see (a user edits it and
the key stays the same), so such a call takes the ordinary `equinox.filter_jit` path instead.
The check follows a function into whatever holds it, a library's class included: a
`jax.custom_jvp`'s `fun` and `jvp`, a `jax.custom_vjp`'s `fwd` and `bwd`, a partial's function
and arguments, a bound method's object, a jitted function's `__wrapped__`, any object's
attributes and slots. The key, for its part, refuses to name a function or class from outside
that code by reference (`_KeyPickler`), so each guard alone keeps an edited body out.

An entry is the exported computation's own bytes (no code) behind a JSON header, and the
output's tree structure, read by a restricted unpickler (`_Unpickler`): it resolves only the
tree machinery of JAX (`PyTreeDef`, its default registry), NumPy's scalar and dtype, and data
classes (`equinox.Module`,
`NamedTuple` and `Enum` subclasses) of the package and of equinox, optax, diffrax, optimistix
and lineax modules already imported, and refuses every other global. A refused or damaged
entry is traced afresh and replaced. The cache folder must still be trusted not to hold a
forged computation: a StableHLO entry decides what the call returns (README, "Latency: the
compilation cache").

Off (plain `equinox.filter_jit`) unless the command line or an experiment turns the cache on,
and always off under an outer transformation (a traced argument).
"""

import enum
import functools
import hashlib
import io
import json
import os
import pickle
import sys
import types
import warnings
from importlib import metadata
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _private

__all__ = ["environment_digest", "persistent_jit"]

_STATE = {"folder": None}
_PACKAGE = Path(__file__).resolve().parent.parent
_LIBRARIES = ("jax", "jaxlib", "equinox", "diffrax", "optimistix", "optax", "lineax", "numpy",
              "jaxtyping")

_TRUSTED_CODE = ("ascent_jax", *_LIBRARIES, "builtins")
"""Top-level modules whose code the store's key covers (the package's own files by their
digest, the libraries by their versions): a computation built only from them may be stored."""

_DATA_MODULES = ("ascent_jax", "equinox", "optax", "diffrax", "optimistix", "lineax")
"""Top-level modules whose data classes an entry's output structure may name."""

_MAGIC = b"ascent_jax export 2\n"

# equinox marks absent fields of a module's tree structure with this sentinel; it must survive
# pickling as the same object, or unflattening a loaded structure fails.
_EQX_MISSING = _private.equinox_missing()

# A pickled tree structure names its registry by where JAX defines it, a private module; the
# entry refers to the public object instead (`_Pickler`).
_REGISTRY = jax.tree_util.default_registry

_PYTREEDEF = type(jax.tree_util.tree_structure(0))


def _allowed_globals() -> dict:
    """The globals other than data classes that an entry's output structure may name: JAX's
    tree structure, and NumPy's scalar and dtype (static numbers)."""
    allowed = {(_PYTREEDEF.__module__, _PYTREEDEF.__name__): _PYTREEDEF, ("numpy", "dtype"):
               np.dtype}
    try:
        from numpy._core.multiarray import scalar
    except ImportError:  # NumPy 1
        from numpy.core.multiarray import scalar
    allowed[("numpy._core.multiarray", "scalar")] = scalar
    allowed[("numpy.core.multiarray", "scalar")] = scalar
    return allowed


_ALLOWED_GLOBALS = _allowed_globals()


def enable(folder: Path | None) -> None:
    """Keep exported computations in `folder` (None: off). Called by `use_compilation_cache`.
    Without equinox's sentinel the store stays off, with one warning: only the tracing is
    repeated."""
    if folder is not None and _EQX_MISSING is None:
        warnings.warn("this equinox has no MISSING sentinel that the store of traced "
                      "computations can keep: each run traces afresh (results are unchanged)",
                      RuntimeWarning, stacklevel=3)
        folder = None
    _STATE["folder"] = None if folder is None else Path(folder)


# ---- what may be stored ------------------------------------------------------------------


def _within(name, modules) -> bool:
    return isinstance(name, str) and any(name == m or name.startswith(m + ".")
                                         for m in modules)


def _trusted_module(name) -> bool:
    return _within(name, _TRUSTED_CODE)


def _trusted_object(x, depth: int = 0, seen: dict | None = None) -> bool:
    """True when `x` (a static value, a pytree node's class or auxiliary data) is made of code
    that the store's key covers, followed through whatever holds a function: a closure, a
    partial, a bound method, a wrapper (`jax.custom_jvp`, `jax.custom_vjp`, `jax.jit`,
    `np.vectorize`, `functools.wraps`) or any other object's attributes."""
    if depth > 64:
        return False
    if x is None or x is _EQX_MISSING or isinstance(x, bool | int | float | complex | str |
                                                     bytes | np.dtype | np.generic):
        return True
    seen = {} if seen is None else seen
    if id(x) in seen:  # on the way already: whatever it holds is being checked
        return True
    seen[id(x)] = x  # held, so that no other object takes its id during the walk
    parts = _parts(x)
    return parts is not None and all(_trusted_object(v, depth + 1, seen) for v in parts)


def _parts(x) -> list | None:
    """What `_trusted_object` must trust for `x` to be trusted: the objects it holds; None when
    `x` is itself code from outside the trusted modules."""
    if isinstance(x, tuple | list | set | frozenset):
        return list(x)
    if isinstance(x, dict):
        return [*x.keys(), *x.values()]
    if isinstance(x, type):
        return [] if _trusted_module(x.__module__) else None
    if isinstance(x, types.ModuleType):
        return [] if _trusted_module(x.__name__) else None
    if isinstance(x, functools.partial):
        kind = [] if type(x) is functools.partial else [type(x)]
        return [*kind, x.func, x.args, x.keywords, *_attributes(x)]
    if isinstance(x, types.MethodType):
        return [x.__func__, x.__self__]
    if isinstance(x, types.FunctionType):
        return _function_parts(x)
    if isinstance(x, _JIT_FUNCTION):
        # What jax.jit compiles is its wrapped function; the rest of a jitted function is
        # its options and a signature object.
        return [x.__wrapped__]
    if isinstance(x, types.BuiltinFunctionType):
        owner = getattr(x, "__self__", None)
        held = [] if owner is None or isinstance(owner, types.ModuleType) else [owner]
        return held if _trusted_module(getattr(x, "__module__", None)) else None
    owner = getattr(x, "__self__", None)  # a method of a C type (`obj.__eq__`) hides its object
    held = [] if owner is None or isinstance(owner, types.ModuleType) else [owner]
    return [type(x), *held, *_attributes(x)]


def _function_parts(f: types.FunctionType) -> list | None:
    # `__module__` alone can be copied from another function (functools.wraps); the globals
    # are those of the module that defined the code.
    defined_in = f.__globals__.get("__name__")
    if not (_trusted_module(f.__module__) and _trusted_module(defined_in)):
        return None
    cells = [c.cell_contents for c in (f.__closure__ or ()) if _cell_full(c)]
    return [*cells, *(f.__defaults__ or ()), *(f.__kwdefaults__ or {}).values(),
            *_attributes(f)]


def _attributes(x) -> list:
    """The values an object keeps in its `__dict__` and slots (where a wrapper keeps the
    function it wraps: `fun`, `jvp`, `fwd`, `bwd`, `pyfunc`, `__wrapped__`, ...)."""
    held = list(getattr(x, "__dict__", {}).values())
    for cls in type(x).__mro__:
        slots = getattr(cls, "__slots__", ())
        for name in (slots,) if isinstance(slots, str) else slots:
            if name not in ("__dict__", "__weakref__") and hasattr(x, name):
                held.append(getattr(x, name))
    return held


def _cell_full(cell) -> bool:
    try:
        cell.cell_contents  # noqa: B018 - an empty cell raises
    except ValueError:
        return False
    return True


_JIT_FUNCTION = type(jax.jit(abs))


def _trusted_tree(treedef) -> bool:
    """True when every node class and every auxiliary datum of `treedef` is trusted code."""
    stack = [treedef]
    while stack:
        node = stack.pop()
        data = node.node_data()
        if data is not None:
            kind, aux = data
            if not (_trusted_object(kind) and _trusted_object(aux)):
                return False
        stack.extend(node.children())
    return True


def storable(fun, static, in_tree) -> bool:
    """True when the call of `fun` on arguments of this tree structure and static part can be
    kept in the store: all of it is code that the key covers (see the module docstring)."""
    try:
        return (_trusted_object(fun) and _trusted_tree(in_tree)
                and all(_trusted_object(x) for x in jax.tree_util.tree_leaves(static)))
    except Exception:  # noqa: BLE001 - anything unexpected: not stored, the plain path runs
        return False


# ---- the entry's format ------------------------------------------------------------------


class _Pickler(pickle.Pickler):
    def persistent_id(self, obj):
        if obj is _REGISTRY:
            return "jax.default_registry"
        return "eqx.MISSING" if obj is _EQX_MISSING else None


def _data_class(obj) -> bool:
    if not isinstance(obj, type):
        return False
    named_tuple = issubclass(obj, tuple) and hasattr(obj, "_fields")
    return issubclass(obj, eqx.Module | enum.Enum) or named_tuple


class _Unpickler(pickle.Unpickler):
    """Reads an entry's output structure; refuses every global but JAX's tree machinery and
    the data classes of already imported package and library modules (module docstring)."""

    def find_class(self, module, name):
        if (module, name) in _ALLOWED_GLOBALS:
            return _ALLOWED_GLOBALS[(module, name)]
        if _within(module, _DATA_MODULES) and module in sys.modules:
            obj = sys.modules[module]
            for part in name.split("."):
                obj = getattr(obj, part, None)
            if _data_class(obj) and _trusted_module(getattr(obj, "__module__", None)):
                return obj
        raise pickle.UnpicklingError(f"global {module}.{name} is not allowed in an entry")

    def persistent_load(self, pid):
        if pid == "jax.default_registry":
            return _REGISTRY
        if pid != "eqx.MISSING":
            raise pickle.UnpicklingError(f"unknown persistent id {pid!r}")
        return _EQX_MISSING


def _dumps(obj) -> bytes:
    buffer = io.BytesIO()
    _Pickler(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(obj)
    return buffer.getvalue()


def _loads(data: bytes):
    return _Unpickler(io.BytesIO(data)).load()


def _encode(name: str, exported: bytes, structure: bytes) -> bytes:
    header = json.dumps(dict(name=name, exported=len(exported), structure=len(structure),
                             sha256=hashlib.sha256(exported + structure).hexdigest()))
    return _MAGIC + header.encode() + b"\n" + exported + structure


def _decode(data: bytes):
    """(exported bytes, structure bytes) of an entry; ValueError when it is not one."""
    if not data.startswith(_MAGIC):
        raise ValueError("not an entry")
    head, _, body = data[len(_MAGIC):].partition(b"\n")
    header = json.loads(head)
    n_exp, n_str = int(header["exported"]), int(header["structure"])
    if len(body) != n_exp + n_str or hashlib.sha256(body).hexdigest() != header["sha256"]:
        raise ValueError("a damaged entry")
    return body[:n_exp], body[n_exp:]


def _digested_files() -> list[Path]:
    """The package's source and data files, every layer's: the key covers all of them."""
    return [p for p in sorted(_PACKAGE.rglob("*"))
            if p.is_file() and p.suffix in (".py", ".csv", ".toml", ".json")]


def environment_digest() -> str:
    """SHA-256 of what a computed result depends on besides its inputs: every source and data
    file of the package, the numerical libraries' versions, Python's, float64, the backend and
    the device count. A stored result with another digest is stale (an edited file, an
    upgraded library)."""
    return _environment_digest()


@functools.cache
def _environment_digest() -> str:
    h = hashlib.sha256()
    for path in _digested_files():
        h.update(str(path.relative_to(_PACKAGE)).encode())
        h.update(path.read_bytes())
    for name in _LIBRARIES:
        try:
            h.update(f"{name}={metadata.version(name)}".encode())
        except metadata.PackageNotFoundError:
            h.update(f"{name}=absent".encode())
    h.update(sys.version.encode())
    h.update(repr((jax.config.jax_enable_x64, jax.default_backend(), jax.device_count(),
                   os.environ.get("EQX_ON_ERROR"))).encode())
    return h.hexdigest()


_KEY_STDLIB = ("functools", "copyreg", "collections")
"""Modules besides the trusted code whose functions and classes the key may name by reference:
the standard library's reconstructors (`functools.partial`, `copyreg`), fixed by the Python
version in the key."""


class _KeyPickler(_Pickler):
    """Pickles the key's static part, refusing any function or class it would write by name
    from outside the trusted code and `_KEY_STDLIB`: the key holds only such a global's name,
    never its body, so an edit of the body would keep the key."""

    def reducer_override(self, obj):
        if isinstance(obj, type | types.FunctionType | types.BuiltinFunctionType):
            module = getattr(obj, "__module__", None)
            if not (_trusted_module(module) or _within(module, _KEY_STDLIB)):
                raise pickle.PicklingError(f"{module}.{getattr(obj, '__qualname__', obj)} "
                                           "is code the key cannot see")
        return NotImplemented


def _key_bytes(obj) -> bytes:
    buffer = io.BytesIO()
    _KeyPickler(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(obj)
    return buffer.getvalue()


def _key(name: str, static, in_tree, leaves) -> str | None:
    """The entry's key, or None when the static part cannot be keyed (then nothing is stored):
    a lambda, or a function or class named by reference from outside the trusted modules."""
    h = hashlib.sha256(_environment_digest().encode())
    h.update(name.encode())
    try:
        h.update(_key_bytes((static, in_tree)))
    except Exception:  # noqa: BLE001 - not keyed, the plain path runs
        return None
    for x in leaves:
        h.update(repr((x.shape, str(x.dtype), getattr(x, "weak_type", False))).encode())
    return h.hexdigest()[:32]


def _export(build, specs, name: str, path: Path):
    """Trace `build(leaves) -> outputs` over the argument `specs` and store it; returns
    (exported, output tree structure, output static part)."""
    out_info = {}

    def flat(*flat_leaves):
        out_dynamic, out_info["static"] = eqx.partition(build(flat_leaves), eqx.is_array)
        out_leaves, out_info["tree"] = jax.tree.flatten(out_dynamic)
        return out_leaves

    exported = jax.export.export(jax.jit(flat))(*specs)
    structure = _dumps((out_info["tree"], out_info["static"]))
    _write(path, _encode(name, bytes(exported.serialize()), structure))
    return exported, out_info["tree"], out_info["static"]


def _write(path: Path, record: bytes) -> None:
    tmp = path.with_name(f".ascent_jax-tmp-{os.getpid()}-{path.name}")
    try:
        tmp.write_bytes(record)
        os.replace(tmp, path)  # atomic: a concurrent run reads the old file or the new one
    except OSError:
        tmp.unlink(missing_ok=True)  # a read-only cache only costs the next run its trace


def _load(path: Path):
    """The entry at `path` as (exported, output tree, output static part); None when it is
    missing, damaged, of another format, or names a global that is not allowed."""
    try:
        exported, structure = _decode(path.read_bytes())
        tree, static = _loads(structure)
        if not isinstance(tree, _PYTREEDEF):
            return None
        return jax.export.deserialize(bytearray(exported)), tree, static
    except Exception:  # noqa: BLE001 - a damaged, foreign or refused entry is traced afresh
        return None


def _entry(build, specs, name: str, path: Path):
    """The stored entry at `path`, or a new one traced by `_export` (which replaces a damaged
    or refused one); None when the function cannot be exported (the caller then takes its
    ordinary path, which raises or runs)."""
    entry = _load(path) if path.exists() else None
    if entry is None:
        try:
            entry = _export(build, specs, name, path)
        except Exception:  # noqa: BLE001 - not exportable
            return None
    return entry


def persistent_jit(name: str):
    """Decorator: `equinox.filter_jit`, plus the export store when the cache is on.

    `name` identifies the function in the store; its arguments are pytrees whose array leaves
    are traced and whose other leaves are static (as for `filter_jit`). Only a function of the
    package (or of the pinned libraries) called on arguments made of their classes is stored
    (module docstring); any other call is a plain `filter_jit` call.
    """

    def wrap(fun):
        jitted = eqx.filter_jit(fun)
        calls = {}

        @functools.wraps(fun)
        def call(*args, **kwargs):
            folder = _STATE["folder"]
            dynamic, static = eqx.partition((args, kwargs), eqx.is_array)
            leaves, in_tree = jax.tree.flatten(dynamic)
            if folder is None or any(isinstance(x, jax.core.Tracer) for x in leaves):
                return jitted(*args, **kwargs)
            if not storable(fun, static, in_tree):
                return jitted(*args, **kwargs)
            key = _key(name, static, in_tree, leaves)
            if key is None:
                return jitted(*args, **kwargs)
            if key not in calls:
                def build(flat_leaves):
                    positional, keyword = eqx.combine(jax.tree.unflatten(in_tree, flat_leaves),
                                                      static)
                    return fun(*positional, **keyword)

                specs = [jax.ShapeDtypeStruct(x.shape, x.dtype) for x in leaves]
                entry = _entry(build, specs, name, folder / f"{name}-{key}.jaxexport")
                calls[key] = None if entry is None else (jax.jit(entry[0].call), *entry[1:])
            if calls[key] is None:
                return jitted(*args, **kwargs)
            run, out_tree, out_static = calls[key]
            # Uncommitted arrays in and out, as on the plain path (they are small): a loaded
            # computation returns arrays committed to its device, and a mix of committed and
            # uncommitted arguments compiles the same computation twice, here and in whatever
            # jitted code takes the outputs next.
            out_leaves = run(*[np.asarray(x) for x in leaves])
            out = jax.tree.unflatten(out_tree, [jnp.asarray(np.asarray(x)) for x in out_leaves])
            return eqx.combine(out, out_static)

        return call

    return wrap


def compile_ahead(fn, args, name: str):
    """`fn.lower(*args).compile()` for a jitted `fn` whose arguments are placed arrays (any
    sharding), with the traced computation taken from, or put in, the store when it is on.
    `name` must fix everything about `fn` that its arguments do not; arguments whose tree
    structure names code outside the package and the pinned libraries (a user's atmosphere
    class) are never stored. Returns a callable with `fn`'s signature and output structure."""
    folder = _STATE["folder"]
    leaves, in_tree = jax.tree.flatten(args)
    if (folder is None or not all(isinstance(x, jax.Array) for x in leaves)
            or not storable(None, None, in_tree)):
        return fn.lower(*args).compile()
    shardings = tuple(str(x.sharding) for x in leaves)
    key = _key(name, shardings, in_tree, leaves)
    if key is None:
        return fn.lower(*args).compile()
    path = folder / f"{name}-{key}.jaxexport"
    specs = [jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=x.sharding) for x in leaves]
    entry = _entry(lambda flat: fn(*jax.tree.unflatten(in_tree, flat)), specs, name, path)
    if entry is None:
        return fn.lower(*args).compile()
    exported, out_tree, _ = entry
    exe = jax.jit(exported.call).lower(*leaves).compile()
    return lambda *a: jax.tree.unflatten(out_tree, exe(*jax.tree.leaves(a)))
