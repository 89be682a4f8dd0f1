import atexit
import os
import shutil
import tempfile

import jax

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_platforms", "cpu")

# Each test process (each xdist worker) has a compilation cache of its own, removed at exit:
# tests that run the CLI in-process turn the cache on, and they must neither read nor write the
# user's cache, nor share a folder with a worker that is writing it at the same moment.
_CACHE = tempfile.mkdtemp(prefix="ascent_jax-test-cache-")
os.environ["ASCENT_JAX_CACHE_DIR"] = _CACHE
atexit.register(shutil.rmtree, _CACHE, ignore_errors=True)
