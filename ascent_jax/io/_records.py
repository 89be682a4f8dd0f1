"""Plain data for result files: numbers that JSON can hold (a non-finite number, an unbound
orbit's ra, becomes null, never NaN or Infinity, so every record is valid JSON) and where a
result came from (provenance). The results themselves say what they hold (`Flight.record`,
`BVPSolution.record`, `PayloadResult.record`, `CalibrationResult.record`)."""

import datetime
from importlib import metadata

import numpy as np

from .._util import json_number


def json_safe(x):
    """`x` (dicts, lists, tuples, numbers, NumPy scalars and arrays) with every non-finite float
    replaced by None, so that `json.dumps(..., allow_nan=False)` accepts it."""
    if isinstance(x, dict):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_safe(x.tolist())
    if isinstance(x, np.bool_ | bool):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        return json_number(x)
    return x


def package_version() -> str:
    """The installed ascent_jax version ("unknown" when run from a tree that is not installed)."""
    try:
        return metadata.version("ascent_jax")
    except metadata.PackageNotFoundError:
        return "unknown"


def provenance(catalogue=None, **settings) -> dict:
    """Where a result file came from: the package version, the SHA-256 of the catalogue's
    values in use (the study's catalogue by default), the UTC time, and any solver `settings`
    (e.g. rtol=1e-12)."""
    from ..model import load_catalogue

    catalogue = load_catalogue() if catalogue is None else catalogue
    created = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    return dict(version=package_version(), catalogue_sha256=catalogue.sha256, **settings,
                created=created)
