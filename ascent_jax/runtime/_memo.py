"""The one registry of memoised functions: jitted and compiled computations that a process
builds once per kind and key (the engine's chunk functions and executables, the sweep's prefix,
the dispersion sampler, the calibration fit, the selection's dense flights, the export store's
loaded entries).

Why one registry: a compiled function is a large object tied to the process's devices; keeping
all of them in one place makes "what does this process hold, and under which key" one question,
and `clear_memo` releases them together (the tests use it to start from nothing).
"""

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any

from ._maps import on_release, release_if_crowded

__all__ = ["MEMO_BOUND", "clear_memo", "memo", "memo_kinds"]

MEMO_BOUND = 32
"""The most values the registry keeps; past it the least recently used is dropped. Why a bound:
a compiled executable holds about 1,000 to 1,500 memory maps, and a process may hold 65,530
(`ascent_jax._util._maps`), so a registry that only grows ends a long session."""

_MEMO: OrderedDict[tuple[str, Hashable], Any] = OrderedDict()


def memo(kind: str, key: Hashable, build: Callable[[], Any]) -> Any:
    """The value kept under (kind, key), made by `build()` on the first call; the least
    recently used values past MEMO_BOUND are forgotten (made again when asked for)."""
    slot = (kind, key)
    if slot in _MEMO:
        _MEMO.move_to_end(slot)
        return _MEMO[slot]
    release_if_crowded()
    value = build()
    _MEMO[slot] = value
    while len(_MEMO) > MEMO_BOUND:
        _MEMO.popitem(last=False)
    return value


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


on_release(clear_memo)
