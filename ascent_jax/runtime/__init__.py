"""The runtime: what a process holds while it computes, directly above `_util` and below the
physics. JAX's persistent compilation cache and the store of traced computations (`jax.export`)
that lets a second run skip tracing, one XLA host device per core, the one registry of memoised
compiled functions, and the guard that releases compiled programs before the process runs out
of memory maps (docs/architecture.md, "Compiled programs"). No physics and no files a user
reads: those are `model/` and `io/`."""

from ._cache import cache_dir as cache_dir
from ._cache import use_compilation_cache as use_compilation_cache
from ._devices import use_all_cores as use_all_cores
from ._export import compile_ahead as compile_ahead
from ._export import environment_digest as environment_digest
from ._export import persistent_jit as persistent_jit
from ._maps import map_count as map_count
from ._maps import map_limit as map_limit
from ._maps import release_if_crowded as release_if_crowded
from ._memo import MEMO_BOUND as MEMO_BOUND
from ._memo import clear_memo as clear_memo
from ._memo import memo as memo
from ._memo import memo_kinds as memo_kinds

__all__ = [
    "MEMO_BOUND", "cache_dir", "clear_memo", "compile_ahead", "environment_digest",
    "map_count", "map_limit", "memo", "memo_kinds", "persistent_jit", "release_if_crowded",
    "use_all_cores", "use_compilation_cache",
]
