"""A long session must not die of its compiled programs.

Every computation XLA compiles for the CPU holds memory maps of its own (about 1,000 for a
batched flight, 1,500 for a flight's gradient) until it is released, and Linux allows a process
`vm.max_map_count` of them (65,530 by default). A session that compiles some forty large
programs without releasing any (a notebook trying configurations) passes that, and the next
mmap inside XLA's compiler fails: the process dies with SIGSEGV or SIGABRT, not a Python error.

So the package's eager entry points (`fly`, the batched engine, the memo registry) call
`release_if_crowded()` before they may compile: when something was compiled since the last look
and the process holds more than `CROWDED` of its limit, everything compiled is released (the
package's memo, then JAX's caches). The cost is a recompilation later, never a wrong number. The
count is read only after a compilation (JAX's monitoring events say when), so a warm call pays
nothing but a comparison.
"""

import gc
from collections.abc import Callable

import jax

__all__ = ["CROWDED", "map_count", "map_limit", "on_release", "release_if_crowded"]

CROWDED = 0.5
"""The share of `vm.max_map_count` above which `release_if_crowded` releases."""

_RELEASERS: list[Callable[[], None]] = []
_STATE = {"compiles": 0, "seen": 0, "releases": 0}


def _count_compiles(event: str, _seconds: float, **_kwargs) -> None:
    if event == "/jax/core/compile/backend_compile_duration":
        _STATE["compiles"] += 1


jax.monitoring.register_event_duration_secs_listener(_count_compiles)


def map_count() -> int | None:
    """This process's memory maps (Linux), else None."""
    try:
        with open("/proc/self/maps", "rb") as maps:
            return sum(1 for _ in maps)
    except OSError:
        return None


def map_limit() -> int:
    """The most memory maps Linux allows this process (vm.max_map_count; 65,530 if unknown)."""
    try:
        with open("/proc/sys/vm/max_map_count") as f:
            return int(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return 65_530


def on_release(release: Callable[[], None]) -> None:
    """Register `release()`, called when the process is crowded (the memo registry's clear)."""
    if release not in _RELEASERS:
        _RELEASERS.append(release)


def release_if_crowded(fraction: float = CROWDED) -> bool:
    """Release every compiled computation the process holds if it has compiled anything since
    the last look and holds more than `fraction` of its memory-map limit; True if it did."""
    if _STATE["compiles"] == _STATE["seen"]:
        return False
    _STATE["seen"] = _STATE["compiles"]
    count = map_count()
    if count is None or count <= fraction * map_limit():
        return False
    for release in _RELEASERS:
        release()
    jax.clear_caches()
    gc.collect()
    _STATE["releases"] += 1
    return True


def releases() -> int:
    """How many times this process has released its compiled computations."""
    return _STATE["releases"]
