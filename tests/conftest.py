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


def _release_if_above(limit: int) -> None:
    from ascent_jax.runtime import map_count

    count = map_count()
    if count is not None and count > limit:
        from ascent_jax.runtime import clear_memo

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
    from ascent_jax.runtime import _export
    from ascent_jax.runtime._cache import _point_jax_cache

    _export.enable(None)
    _point_jax_cache(None)


# --compile-report: the programs XLA compiled for each test file, and their seconds, so that a
# change that forks a new compilation per value of a knob shows up (benchmarks/README.md, "The
# suite"). Counted from JAX's own monitoring events in every worker, merged by the controller.
_COMPILES: dict[str, list[float]] = {}
_CURRENT_FILE = ["(collection)"]


def pytest_addoption(parser):
    parser.addoption("--compile-report", action="store_true", default=False,
                     help="print the programs XLA compiled per test file, and their seconds")


def _on_duration(event: str, seconds: float, **_: object) -> None:
    if event == "/jax/core/compile/backend_compile_duration":
        entry = _COMPILES.setdefault(_CURRENT_FILE[0], [0, 0.0])
        entry[0] += 1
        entry[1] += seconds


def pytest_configure(config):
    if config.getoption("--compile-report"):
        jax.monitoring.register_event_duration_secs_listener(_on_duration)


def pytest_runtest_setup(item):
    _CURRENT_FILE[0] = item.location[0]


def pytest_sessionfinish(session):
    if hasattr(session.config, "workeroutput"):
        session.config.workeroutput["compiles"] = _COMPILES


def pytest_testnodedown(node, error):
    for name, (count, seconds) in getattr(node, "workeroutput", {}).get("compiles", {}).items():
        entry = _COMPILES.setdefault(name, [0, 0.0])
        entry[0] += count
        entry[1] += seconds


def pytest_terminal_summary(terminalreporter, config):
    if not config.getoption("--compile-report") or not _COMPILES:
        return
    write = terminalreporter.write_line
    write("")
    write("programs compiled per file (XLA backend compiles, seconds):")
    rows = sorted(_COMPILES.items(), key=lambda kv: -kv[1][1])
    for name, (count, seconds) in rows:
        write(f"  {name:<40} {count:5d} {seconds:9.1f} s")
    write(f"  {'total':<40} {sum(c for c, _ in _COMPILES.values()):5d} "
          f"{sum(s for _, s in _COMPILES.values()):9.1f} s")
