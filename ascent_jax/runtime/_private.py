"""The package's only uses of other libraries' private names, each behind a function that
falls back instead of failing (docs/architecture.md, "Other libraries' private names").

Three jobs have no public API in JAX and equinox:

- equinox's runtime checks read the global `EQX_ON_ERROR` of its module `_errors` each time
  one is traced; the public switch, the environment variable of that name, is read only when
  equinox is imported, which the package itself has done by then;
- equinox marks absent fields in a module's tree structure with its sentinel `MISSING`, which a
  stored tree structure must load as that same object;
- JAX never replaces an entry of its persistent compilation cache that it failed to read; only
  its private file cache object can be wrapped to do so.

Where a name is gone or has another shape (another version), the feature it serves turns off
with one RuntimeWarning, and results are the same. Nothing else in the package imports a
private module of JAX or equinox (tests/test_private_adapters.py checks that).
"""

import importlib
import warnings
from pathlib import Path

__all__ = ["ReplacingCache", "equinox_checks_as_nan", "equinox_missing",
           "replace_damaged_cache_entries"]


def _module(name: str):
    """The module `name`, or None where this version has none."""
    try:
        return importlib.import_module(name)
    except ImportError:
        return None


# ---- equinox ---------------------------------------------------------------------------


def equinox_checks_as_nan() -> bool:
    """Switch equinox's runtime checks to NaN mode for this process; True when they are. Where
    the switch is gone, the checks stay host callbacks: nothing breaks, but JAX then keeps no
    executable that holds one, and this says so."""
    errors = _module("equinox._errors")
    if not isinstance(getattr(errors, "EQX_ON_ERROR", None), str):
        warnings.warn("this equinox has no EQX_ON_ERROR switch: its runtime checks stay host "
                      "callbacks, and executables that contain one are not cached (results "
                      "are unchanged; set EQX_ON_ERROR=nan before starting Python to cache "
                      "them)", RuntimeWarning, stacklevel=4)  # use_compilation_cache's caller
        return False
    errors.EQX_ON_ERROR = "nan"
    return True


def equinox_missing():
    """equinox's sentinel for an absent field, as it appears in a module's tree structure; None
    where this equinox has none, or puts another object there (the export store then stays
    off, `_export.enable`)."""
    import equinox as eqx
    import jax

    missing = getattr(_module("equinox._module._flatten"), "MISSING", None)
    if missing is None:
        return None

    class _Probe(eqx.Module):
        pass

    try:
        _, aux = jax.tree_util.tree_structure(_Probe()).node_data()
    except Exception:  # noqa: BLE001 - another equinox's layout: no sentinel to keep
        return None
    return missing if any(x is missing for x in aux) else None


# ---- JAX -------------------------------------------------------------------------------


class ReplacingCache:
    """JAX's file cache, except that an entry which failed to load is replaced.

    JAX asks the cache for an entry (`get`) and, only when it could not use what it got,
    compiles and offers the new executable (`put`), which its file cache ignores for a key it
    already has. A `put` of a key that this process was served is therefore a damaged entry:
    it is removed first, so the new executable takes its place.
    """

    def __init__(self, base):
        self._base = base
        self._served: set[str] = set()

    def __getattr__(self, name):
        return getattr(self._base, name)

    def get(self, key):
        value = self._base.get(key)
        if value is not None:
            self._served.add(key)
        return value

    def put(self, key, value):
        if key in self._served:
            self._served.discard(key)
            path = Path(self._base.path) / f"{key}-cache"
            try:
                path.unlink(missing_ok=True)
            except OSError:
                pass
        return self._base.put(key, value)


def replace_damaged_cache_entries() -> bool:
    """Wrap JAX's file cache (already pointed at its folder) in `ReplacingCache`; True when it
    is wrapped. False for a cache of another kind that JAX was asked for (one that checks its
    contents): it stays JAX's own. False with a warning where this JAX's cache cannot be
    reached: a damaged entry is then compiled afresh on each run, as JAX does by itself."""
    cc = _module("jax._src.compilation_cache")
    lru = getattr(_module("jax._src.lru_cache"), "LRUCache", None)
    try:
        if cc._cache is None:
            cc._initialize_cache()
        cache = cc._cache
    except Exception:  # noqa: BLE001 - another JAX: its own cache, unchanged
        lru = None
    if not isinstance(lru, type):
        warnings.warn("this JAX's compilation cache cannot be wrapped: an entry that fails to "
                      "load is compiled afresh on every run instead of being replaced (results "
                      "are unchanged)", RuntimeWarning, stacklevel=3)
        return False
    if isinstance(cache, ReplacingCache):
        return True
    if not isinstance(cache, lru):
        return False
    cc._cache = ReplacingCache(cache)
    return True
