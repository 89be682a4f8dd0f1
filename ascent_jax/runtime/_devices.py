"""One XLA host device per CPU core, for the command line and the experiments.

XLA shows a single host device however many cores a machine has, and a batched flight runs on
one core per device. The command line and the experiments therefore ask for one host device per
core before JAX starts its backend, unless the user has set `XLA_FLAGS` themselves.
"""

import os

__all__ = ["use_all_cores"]

_FLAG = "--xla_force_host_platform_device_count"


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _backend_started() -> bool:
    """Whether JAX's backends are up. JAX has no public test of this, so its private one is
    asked, guarded: a JAX without it counts as not started, and then the flag set here takes
    effect only if the backend indeed starts later (results are the same either way; only the
    device count differs)."""
    try:
        from jax._src import xla_bridge
    except ImportError:
        return False
    started = getattr(xla_bridge, "backends_are_initialized", None)
    if callable(started):
        return bool(started())
    return bool(getattr(xla_bridge, "_backends", None))


def use_all_cores() -> int | None:
    """Set `XLA_FLAGS` to one host device per core. Returns that count, or None when the
    user's own `XLA_FLAGS` are kept or JAX's backend is already running (too late to change)."""
    if "XLA_FLAGS" in os.environ or _backend_started():
        return None
    n = _cores()
    os.environ["XLA_FLAGS"] = f"{_FLAG}={n}"
    return n
