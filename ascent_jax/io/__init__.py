"""Input, output and the runtime: configuration files, result folders that never lose or garble
a result, plain-data records, and the compile cache (JAX's persistent compilation cache, the
store of traced computations, one XLA host device per core, and the one registry of memoised
compiled functions). Plumbing for the command line and the experiments; the library's physics
never needs it."""

from ._cache import cache_dir as cache_dir
from ._cache import use_compilation_cache as use_compilation_cache
from ._config import Config as Config
from ._config import default_config_toml as default_config_toml
from ._config import load_config as load_config
from ._devices import use_all_cores as use_all_cores
from ._export import persistent_jit as persistent_jit
from ._memo import clear_memo as clear_memo
from ._memo import memo as memo
from ._output import MANIFEST_NAME as MANIFEST_NAME
from ._output import FolderInUse as FolderInUse
from ._output import OutputFolder as OutputFolder
from ._output import read_manifest as read_manifest
from ._output import run_complete as run_complete
from ._records import json_safe as json_safe
from ._records import package_version as package_version
from ._records import provenance as provenance
