"""Input and output: configuration files, result folders that never lose or garble a result,
plain-data records and provenance. Plumbing for the command line and the experiments; the
library's physics never needs it. The compile cache, devices and memo live in `runtime/`; the
names re-exported here from it are the ones the experiments and the command line use."""

from ..runtime import cache_dir as cache_dir
from ..runtime import clear_memo as clear_memo
from ..runtime import environment_digest as environment_digest
from ..runtime import memo as memo
from ..runtime import persistent_jit as persistent_jit
from ..runtime import use_all_cores as use_all_cores
from ..runtime import use_compilation_cache as use_compilation_cache
from ._config import Config as Config
from ._config import default_config_toml as default_config_toml
from ._config import load_config as load_config
from ._output import MANIFEST_NAME as MANIFEST_NAME
from ._output import FolderInUse as FolderInUse
from ._output import OutputFolder as OutputFolder
from ._output import read_manifest as read_manifest
from ._output import run_complete as run_complete
from ._records import json_safe as json_safe
from ._records import package_version as package_version
from ._records import provenance as provenance
from ._staged_config import StagedConfig as StagedConfig
from ._staged_config import load_staged_config as load_staged_config

__all__ = [
    "MANIFEST_NAME", "Config", "FolderInUse", "OutputFolder", "StagedConfig", "cache_dir",
    "clear_memo", "default_config_toml", "environment_digest", "json_safe", "load_config",
    "load_staged_config", "memo", "package_version", "persistent_jit", "provenance",
    "read_manifest", "run_complete", "use_all_cores", "use_compilation_cache",
]
