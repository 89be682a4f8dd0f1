import atexit
import gc
import os
import shutil
import tempfile

import jax
import pytest

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_platforms", "cpu")

# Each test process (each xdist worker) has a compilation cache of its own, removed at exit:
# tests that run the CLI in-process turn the cache on, and they must neither read nor write the
# user's cache, nor share a folder with a worker that is writing it at the same moment.
_CACHE = tempfile.mkdtemp(prefix="ascent_jax-test-cache-")
os.environ["ASCENT_JAX_CACHE_DIR"] = _CACHE
atexit.register(shutil.rmtree, _CACHE, ignore_errors=True)


# Every executable XLA compiles for the CPU holds memory maps of its own (about 1,000 for a
# batched flight, 1,500 for a flight's gradient), released only when the executable is. A test
# process keeps every executable its tests compiled (JAX's caches, `memo`), and Linux allows a
# process 65,530 maps (vm.max_map_count): a worker that has run half the suite passes that, and
# the next mmap inside XLA's compiler or its serialiser fails, which kills the worker (SIGSEGV or
# SIGABRT, not a Python error). So every compiled computation is released after a test file
# that leaves the process above a quarter of the limit (a file's tests share what they compile,
# so within a file it is kept), and after any test that leaves it above 60 %.
_MAPS_AFTER_FILE = 16_384
_MAPS_AFTER_TEST = 40_000


def _map_count() -> int | None:
    """This process's memory maps (Linux), else None."""
    try:
        with open("/proc/self/maps", "rb") as maps:
            return sum(1 for _ in maps)
    except OSError:
        return None


def _release_if_above(limit: int) -> None:
    count = _map_count()
    if count is not None and count > limit:
        from ascent_jax.io import clear_memo

        clear_memo()
        jax.clear_caches()
        gc.collect()


@pytest.fixture(autouse=True, scope="module")
def _release_executables_after_a_crowded_file():
    yield
    _release_if_above(_MAPS_AFTER_FILE)


@pytest.fixture(autouse=True)
def _release_executables_after_a_crowded_test():
    yield
    _release_if_above(_MAPS_AFTER_TEST)


@pytest.fixture(autouse=True)
def _cache_off_after_each_test():
    """A test that runs the CLI in-process turns the persistent cache on; it is turned off
    again after it, so that only the tests that ask for the cache compile into it."""
    yield
    from ascent_jax.io import _export
    from ascent_jax.io._cache import _point_jax_cache

    _export.enable(None)
    _point_jax_cache(None)
