"""JAX's persistent compilation cache, for the command line and the experiments.

Almost all of a command's latency is XLA compilation. With the cache on, a second run loads the
compiled executables from disk instead. JAX refuses to store an executable that embeds a host
callback, and equinox's runtime checks (inside diffrax: the sign of dt0, the order of save
times) are host callbacks by default. The command line and the experiments therefore turn
those checks into NaN (equinox's `EQX_ON_ERROR=nan` mode): every input is checked on the host
before tracing, and a NaN that still appears is reported as the flight's `nonfinite` status.
A user's own `EQX_ON_ERROR` is kept as given.
"""

import os
import warnings
from pathlib import Path

__all__ = ["cache_dir", "use_compilation_cache"]

_ENV_DIR = "ASCENT_JAX_CACHE_DIR"


def cache_dir() -> Path:
    """Where the cache lives: `$ASCENT_JAX_CACHE_DIR`, else `$XDG_CACHE_HOME/ascent_jax`, else
    `~/.cache/ascent_jax`."""
    if os.environ.get(_ENV_DIR):
        return Path(os.environ[_ENV_DIR]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base).expanduser() / "ascent_jax"


def _checks_as_nan() -> bool:
    """Switch equinox's runtime checks to NaN mode for this process; True when they are (or
    the user's own EQX_ON_ERROR decides). equinox reads the module global `EQX_ON_ERROR` of
    its private `_errors` module each time a check is traced; the environment variable only
    sets it at import, which has already happened. Where that global is gone (another equinox),
    the checks stay host callbacks: nothing breaks, but JAX then keeps no executable that holds
    one, and this says so once."""
    if "EQX_ON_ERROR" in os.environ:
        return True
    try:
        from equinox import _errors
    except ImportError:
        _errors = None
    if _errors is None or not isinstance(getattr(_errors, "EQX_ON_ERROR", None), str):
        warnings.warn("this equinox has no EQX_ON_ERROR switch: its runtime checks stay host "
                      "callbacks, and executables that contain one are not cached (results "
                      "are unchanged; set EQX_ON_ERROR=nan before starting Python to cache "
                      "them)", RuntimeWarning, stacklevel=3)
        return False
    _errors.EQX_ON_ERROR = "nan"
    return True


def use_compilation_cache(enabled: bool = True) -> Path | None:
    """Turn on JAX's persistent compilation cache in `cache_dir()` (unless `enabled` is False)
    and equinox's NaN mode for runtime checks, so that the executables can be stored. Returns
    the cache folder, or None when the cache stays off. Call it before the first compilation.
    """
    import jax

    from . import _export

    _checks_as_nan()
    if not enabled:
        _export.enable(None)
        return None
    path = cache_dir()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ValueError(f"compilation cache folder {str(path)!r} cannot be made ({err}); set "
                         f"{_ENV_DIR} to a writable folder or pass --no-cache") from err
    jax.config.update("jax_compilation_cache_dir", str(path))
    # Every compiled core is worth keeping: the small ones are the ones a user waits on in
    # `fly`, and their entries are a few hundred kB.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    _export.enable(path / "exports")
    (path / "exports").mkdir(exist_ok=True)
    return path
