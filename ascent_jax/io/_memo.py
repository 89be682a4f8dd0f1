"""The one registry of memoised functions: jitted and compiled computations that a process
builds once per kind and key (the engine's chunk functions and executables, the sweep's prefix,
the dispersion sampler, the calibration fit, the selection's dense flights, the export store's
loaded entries).

Why one registry: a compiled function is a large object tied to the process's devices; keeping
all of them in one place makes "what does this process hold, and under which key" one question,
and `clear_memo` releases them together (the tests use it to start from nothing).
"""

from collections.abc import Callable, Hashable
from typing import Any

__all__ = ["clear_memo", "memo", "memo_kinds"]

_MEMO: dict[tuple[str, Hashable], Any] = {}


def memo(kind: str, key: Hashable, build: Callable[[], Any]) -> Any:
    """The value kept under (kind, key), made by `build()` on the first call."""
    slot = (kind, key)
    if slot not in _MEMO:
        _MEMO[slot] = build()
    return _MEMO[slot]


def memo_kinds() -> dict[str, int]:
    """How many values each kind holds."""
    counts: dict[str, int] = {}
    for kind, _ in _MEMO:
        counts[kind] = counts.get(kind, 0) + 1
    return counts


def clear_memo(kind: str | None = None) -> None:
    """Forget every value (of one kind, if given)."""
    for slot in [s for s in _MEMO if kind is None or s[0] == kind]:
        del _MEMO[slot]
