"""One XLA host device per CPU core, for the command line and the experiments.

XLA shows a single host device however many cores a machine has, and a batched flight runs on
one core per device. The command line and the experiments therefore ask for one host device per
core before JAX starts its backend, unless the user has set `XLA_FLAGS` (or JAX's own
`jax_num_cpu_devices`) themselves.
"""

import os

import jax

__all__ = ["use_all_cores"]

_FLAG = "--xla_force_host_platform_device_count"


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def use_all_cores() -> int | None:
    """Ask for one host device per core (JAX's `jax_num_cpu_devices`, and `XLA_FLAGS` for child
    processes). Returns that count, or None when the user's own `XLA_FLAGS` or
    `jax_num_cpu_devices` are kept or JAX's backend is already running (too late to change)."""
    if "XLA_FLAGS" in os.environ or jax.config.jax_num_cpu_devices >= 0:
        return None
    n = _cores()
    try:
        # JAX refuses this setting once its backend is running: the one public test of that.
        jax.config.update("jax_num_cpu_devices", n)
    except RuntimeError:
        return None
    # The flag as well, as before: a child process (a worker the user starts) inherits it.
    os.environ["XLA_FLAGS"] = f"{_FLAG}={n}"
    return n
