"""Traced computations kept on disk, so that a second run skips tracing as well as compiling.

JAX's persistent compilation cache skips XLA compilation but not tracing, and tracing the
simulator inside an optimiser loop takes seconds. `persistent_jit` therefore keeps the traced
and lowered computation itself (`jax.export`, serialized StableHLO) in the cache folder, keyed
by everything that could change it: the package's own source and data files, the versions of
JAX and the libraries it traces through, the platform and device count, and the arguments'
tree structure, static values, shapes and dtypes. A run with the same key loads the
computation and calls it; the compilation cache then supplies the executable.

Off (plain `equinox.filter_jit`) unless the command line or an experiment turns the cache on,
and always off under an outer transformation (a traced argument).
"""

import functools
import hashlib
import io
import os
import pickle
import sys
from importlib import metadata
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["persistent_jit"]

_STATE = {"folder": None}
_PACKAGE = Path(__file__).resolve().parent
_LIBRARIES = ("jax", "jaxlib", "equinox", "diffrax", "optimistix", "optax", "lineax")

try:
    # equinox marks absent fields of a module's tree structure with this sentinel; it must
    # survive pickling as the same object, or unflattening a loaded structure fails.
    from equinox._module._flatten import MISSING as _EQX_MISSING
except ImportError:  # another equinox: the export store stays off, nothing else changes
    _EQX_MISSING = None


def enable(folder: Path | None) -> None:
    """Keep exported computations in `folder` (None: off). Called by `use_compilation_cache`."""
    _STATE["folder"] = None if folder is None or _EQX_MISSING is None else Path(folder)


class _Pickler(pickle.Pickler):
    def persistent_id(self, obj):
        return "eqx.MISSING" if obj is _EQX_MISSING else None


class _Unpickler(pickle.Unpickler):
    def persistent_load(self, pid):
        if pid != "eqx.MISSING":
            raise pickle.UnpicklingError(f"unknown persistent id {pid!r}")
        return _EQX_MISSING


def _dumps(obj) -> bytes:
    buffer = io.BytesIO()
    _Pickler(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(obj)
    return buffer.getvalue()


def _loads(data: bytes):
    return _Unpickler(io.BytesIO(data)).load()


@functools.cache
def _environment_digest() -> str:
    h = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*")):
        if path.is_file() and path.suffix in (".py", ".csv", ".toml", ".json"):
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


def _key(name: str, static, in_tree, leaves) -> str:
    h = hashlib.sha256(_environment_digest().encode())
    h.update(name.encode())
    h.update(_dumps((static, in_tree)))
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
    _write(path, _dumps(dict(name=name, exported=exported.serialize(), tree=out_info["tree"],
                             static=out_info["static"])))
    return exported, out_info["tree"], out_info["static"]


def _write(path: Path, record: bytes) -> None:
    tmp = path.with_name(f".tmp-{os.getpid()}-{path.name}")
    try:
        tmp.write_bytes(record)
        os.replace(tmp, path)  # atomic: a concurrent run reads the old file or the new one
    except OSError:
        tmp.unlink(missing_ok=True)  # a read-only cache only costs the next run its trace


def _load(path: Path):
    try:
        record = _loads(path.read_bytes())
        return (jax.export.deserialize(record["exported"]), record["tree"], record["static"])
    except Exception:  # noqa: BLE001 - a damaged or foreign entry is traced afresh
        return None


def _entry(build, specs, name: str, path: Path):
    """The stored entry at `path`, or a new one traced by `_export`; None when the function
    cannot be exported (the caller then takes its ordinary path, which raises or runs)."""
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
    are traced and whose other leaves are static (as for `filter_jit`).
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
            key = _key(name, static, in_tree, leaves)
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
    Returns a callable with `fn`'s signature and output structure."""
    folder = _STATE["folder"]
    leaves, in_tree = jax.tree.flatten(args)
    if folder is None or not all(isinstance(x, jax.Array) for x in leaves):
        return fn.lower(*args).compile()
    shardings = tuple(str(x.sharding) for x in leaves)
    path = folder / f"{name}-{_key(name, shardings, in_tree, leaves)}.jaxexport"
    specs = [jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=x.sharding) for x in leaves]
    entry = _entry(lambda flat: fn(*jax.tree.unflatten(in_tree, flat)), specs, name, path)
    if entry is None:
        return fn.lower(*args).compile()
    exported, out_tree, _ = entry
    exe = jax.jit(exported.call).lower(*leaves).compile()
    return lambda *a: jax.tree.unflatten(out_tree, exe(*jax.tree.leaves(a)))
