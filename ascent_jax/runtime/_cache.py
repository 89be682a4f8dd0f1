"""JAX's persistent compilation cache, for the command line and the experiments.

Almost all of a command's latency is XLA compilation. With the cache on, a second run loads the
compiled executables from disk instead. JAX refuses to store an executable that embeds a host
callback, and equinox's runtime checks (inside diffrax: the sign of dt0, the order of save
times) are host callbacks by default. The command line and the experiments therefore turn
those checks into NaN (equinox's `EQX_ON_ERROR=nan` mode): every input is checked on the host
before tracing, and a NaN that still appears is reported as the flight's `nonfinite` status.
A user's own `EQX_ON_ERROR` is kept as given.

A cache folder that cannot be made or written turns the cache off for the run, with one
warning (results are the same, only slower). A damaged entry of JAX's cache is replaced: JAX
reads it, fails, warns and compiles afresh, but would never overwrite it, so every later run
would warn and compile again (`_private.ReplacingCache`).
"""

import os
import uuid
import warnings
from pathlib import Path

from . import _private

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
    the user's own EQX_ON_ERROR decides). The environment variable only takes effect when
    equinox is imported, which has already happened, so the switch itself is set
    (`_private.equinox_checks_as_nan`, which says so where this equinox has none)."""
    return "EQX_ON_ERROR" in os.environ or _private.equinox_checks_as_nan()


def _writable(path: Path) -> str | None:
    """None when files can be made in `path` (made if needed), else why not."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        (path / "exports").mkdir(exist_ok=True)
        probe = path / "exports" / f".ascent_jax-tmp-{os.getpid()}-{uuid.uuid4().hex}-probe"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as err:
        return err.strerror or str(err)
    return None


def _point_jax_cache(path: Path | None) -> None:
    """Point JAX's persistent cache at `path`, or stop it (None).

    JAX decides once per process whether its cache is in use, and that answer follows
    `jax_enable_compilation_cache` (True by default), not the folder: with the folder unset it
    still hashes every computation for a key. A change therefore sets both options and resets
    JAX's cache, so that a `--no-cache` run after a cached one in the same process (a test, a
    notebook calling `main`) neither writes the cache nor hashes for it."""
    import jax
    from jax.experimental.compilation_cache import compilation_cache

    folder = None if path is None else str(path)
    on = path is not None
    now = (jax.config.jax_compilation_cache_dir, jax.config.jax_enable_compilation_cache)
    if now == (folder, on):
        return
    jax.config.update("jax_enable_compilation_cache", on)
    jax.config.update("jax_compilation_cache_dir", folder)
    compilation_cache.reset_cache()


def use_compilation_cache(enabled: bool = True) -> Path | None:
    """Turn on JAX's persistent compilation cache in `cache_dir()` (unless `enabled` is False)
    and equinox's NaN mode for runtime checks, so that the executables can be stored. Returns
    the cache folder, or None when the cache stays off: not enabled, or a folder that cannot be
    made or written (then with one warning). Call it before the first compilation.
    """
    import jax

    from . import _export

    _checks_as_nan()
    if not enabled:
        _export.enable(None)
        _point_jax_cache(None)
        return None
    path = cache_dir()
    why = _writable(path)
    if why is not None:
        _export.enable(None)
        _point_jax_cache(None)
        warnings.warn(f"compilation cache folder {str(path)!r} cannot be written ({why}); "
                      f"running without the cache (set {_ENV_DIR} to a writable folder, or "
                      "pass --no-cache)", RuntimeWarning, stacklevel=2)
        return None
    _point_jax_cache(path)
    # Every compiled core is worth keeping: the small ones are the ones a user waits on in
    # `fly`, and their entries are a few hundred kB.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    _private.replace_damaged_cache_entries()
    _export.enable(path / "exports")
    return path
