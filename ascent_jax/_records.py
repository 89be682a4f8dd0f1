"""JSON records of results, as the command line and the experiments write them.

Degrees appear only here, at the edge; a non-finite number (an unbound orbit's ra) becomes
JSON null, never NaN or Infinity, so every record is valid JSON.
"""

import datetime
import math
from importlib import metadata

import numpy as np

FLY_KEYS = ("status", "t_s", "x_km", "r_km", "V_kms", "gamma_deg", "m_kg",
            "a_km", "e", "rp_km", "ra_km")
"""Keys of `flight_record`, in order."""

REFERENCE_KEYS = ("status", "mode", "tf_s", "gamma0_deg", "J", "residual", "r_final_km",
                  "v_final_kms", "gamma_final_deg", "gamma0_range_deg")
"""Keys of `bvp_solution_record`, in order."""


def json_number(x) -> float | None:
    """`x` as a float, or None where it is not finite."""
    x = float(x)
    return x if math.isfinite(x) else None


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


def flight_record(flight) -> dict:
    """The record of one Flight: status, final state and orbit (keys FLY_KEYS)."""
    from ._flight import status_name

    f = flight.final
    o = flight.orbit
    values = dict(
        t_s=flight.t_s, x_km=f.x_km, r_km=f.r_km, V_kms=f.v_kms,
        gamma_deg=np.rad2deg(np.asarray(f.gamma_rad)), m_kg=f.m_kg,
        a_km=o.a_km, e=o.e, rp_km=o.rp_km, ra_km=o.ra_km,
    )
    record = {"status": status_name(flight.status)}
    record.update({k: json_number(v) for k, v in values.items()})
    return {k: record[k] for k in FLY_KEYS}


def bvp_solution_record(sol) -> dict:
    """The record of a BVPSolution (keys REFERENCE_KEYS)."""
    from ._bvp import bvp_status_name

    r, v, gamma = np.asarray(sol.x_nodes)[-1]
    span = sol.gamma0_range_deg
    return {
        "status": bvp_status_name(sol.status),
        "mode": sol.mode,
        "tf_s": json_number(sol.tf),
        "gamma0_deg": json_number(np.rad2deg(float(sol.gamma0))),
        "J": json_number(sol.J),
        "residual": json_number(sol.residual_norm),
        "r_final_km": json_number(r),
        "v_final_kms": json_number(v),
        "gamma_final_deg": json_number(np.rad2deg(gamma)),
        "gamma0_range_deg": None if span is None else [json_number(span[0]),
                                                        json_number(span[1])],
    }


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
    from ._catalogue import load_catalogue

    catalogue = load_catalogue() if catalogue is None else catalogue
    created = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    return dict(version=package_version(), catalogue_sha256=catalogue.sha256, **settings,
                created=created)
