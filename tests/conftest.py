import atexit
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


@pytest.fixture(autouse=True)
def _cache_off_after_each_test():
    """A test that runs the CLI in-process turns the persistent cache on; it is turned off
    again after it, so that only the tests that ask for the cache compile into it (JAX's
    cache writer has crashed a worker while storing a later test's executable)."""
    yield
    from ascent_jax.io import _export
    from ascent_jax.io._cache import _jax_cache_off

    _export.enable(None)
    _jax_cache_off()
