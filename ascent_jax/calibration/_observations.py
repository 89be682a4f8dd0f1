"""Observations of flights for calibration: a flight (its motors or design and coasts), a time
t anywhere in it, and any of x (km), r (km), V (km/s), γ (deg) with a standard deviation σ each
(docs/model.md, "Calibration"). From rows in Python, or from a CSV file."""

import dataclasses
import math

import jax
import numpy as np

from ..model import Design

__all__ = ["DEFAULT_SIGMA", "OBSERVABLES", "OBSERVATION_COLUMNS", "Observations",
           "load_observations"]

OBSERVABLES = ("x_km", "r_km", "V_kms", "gamma_deg")
"""What an observation may measure, in this order."""

DEFAULT_SIGMA = dict(x_km=0.5, r_km=0.1, V_kms=0.001, gamma_deg=0.05)
"""σ of a measurement that gives none: tracking-radar-like accuracies (km, km, km/s, deg)."""


@dataclasses.dataclass(frozen=True)
class Observations:
    """Observed trajectory points of F flights.

    designs: the observed flights' nominal designs, a Design with leading axis F.
    flight: (N,) index of each observation's flight. t_s: (N,) its time, s.
    values: (N, 4) measured x km, r km, V km/s, γ deg (NaN where not measured).
    sigma: (N, 4) their standard deviations (NaN where not measured).
    labels: (F,) a name per flight (e.g. "1D+2B+3C, coast 214 s").
    """

    designs: Design
    flight: np.ndarray
    t_s: np.ndarray
    values: np.ndarray
    sigma: np.ndarray
    labels: tuple[str, ...]

    def __post_init__(self):
        n = self.t_s.shape[0]
        if self.values.shape != (n, 4) or self.sigma.shape != (n, 4):
            raise ValueError(f"values and sigma must have shape ({n}, 4)")
        measured = np.isfinite(self.values)
        if not measured.any():
            raise ValueError("observations measure nothing; give at least one of "
                             f"{', '.join(OBSERVABLES)}")
        bad = measured & ~(np.isfinite(self.sigma) & (self.sigma > 0))
        if bad.any():
            i, q = np.argwhere(bad)[0]
            raise ValueError(f"observation {i}: sigma_{OBSERVABLES[q]} = {self.sigma[i, q]!r} "
                             "is outside the valid range (0, inf)")
        if np.any(~np.isfinite(self.t_s)) or np.any(self.t_s < 0):
            i = int(np.flatnonzero(~np.isfinite(self.t_s) | (self.t_s < 0))[0])
            raise ValueError(f"observation {i}: t_s = {self.t_s[i]!r} is outside the valid "
                             "range [0, inf)")

    @property
    def n(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def n_measurements(self) -> int:
        return int(np.isfinite(self.values).sum())

    @classmethod
    def from_rows(cls, rows) -> "Observations":
        """From rows (design, t_s, {quantity: value}, {quantity: sigma}[, label]); rows with
        equal designs share one flight, named by its first label. A quantity without a σ gets
        DEFAULT_SIGMA."""
        designs, keys, labels, flight, t, values, sigma = [], [], [], [], [], [], []
        for row in rows:
            design, t_s, measured, sig = row[:4]
            key = tuple(np.round(np.concatenate([np.asarray(design.isp_s), np.asarray(
                design.mdot_kgs), np.asarray(design.coast_s)]), 12))
            if key not in keys:
                keys.append(key)
                designs.append(design)
                labels.append(row[4] if len(row) > 4 else f"flight {len(keys) - 1}")
            flight.append(keys.index(key))
            t.append(float(t_s))
            values.append([measured.get(q, np.nan) for q in OBSERVABLES])
            sigma.append([(sig or {}).get(q, DEFAULT_SIGMA[q]) if q in measured else np.nan
                          for q in OBSERVABLES])
        if not designs:
            raise ValueError("observations = [] is empty; give at least one")
        stacked = jax.tree_util.tree_map(lambda *a: np.stack([np.asarray(x) for x in a]),
                                         *designs)
        return cls(designs=stacked, flight=np.asarray(flight), t_s=np.asarray(t, dtype=float),
                   values=np.asarray(values, dtype=float), sigma=np.asarray(sigma, dtype=float),
                   labels=tuple(labels))


OBSERVATION_COLUMNS = ("stage1", "stage2", "stage3", "coast1_s", "coast2_s", "t_s")
"""Required columns of an observation CSV; then any of OBSERVABLES, each with an optional
sigma_<column>."""


def load_observations(path, catalogue=None) -> Observations:
    """Observations from a CSV file (OBSERVATION_COLUMNS, then any of x_km, r_km, V_kms,
    gamma_deg, each with an optional sigma_<column>; DEFAULT_SIGMA where σ is absent or
    empty). Motor codes are case-insensitive. ValueError naming the row and the field on bad
    input (the header is row 1)."""
    import csv

    from ..model import load_catalogue

    catalogue = load_catalogue() if catalogue is None else catalogue
    try:
        with open(path, encoding="utf-8-sig", newline="") as fh:
            text = fh.read()
    except OSError as err:
        raise ValueError(f"{path}: cannot read the observations ({err.strerror})") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a UTF-8 text file; observations are a CSV") from None
    reader = csv.DictReader(text.splitlines())
    columns = [c.strip() for c in (reader.fieldnames or [])]
    missing = [c for c in OBSERVATION_COLUMNS if c not in columns]
    if missing:
        raise ValueError(f"{path}: missing column(s) {', '.join(missing)}; required: "
                         f"{', '.join(OBSERVATION_COLUMNS)}, then any of {', '.join(OBSERVABLES)}")
    known = set(OBSERVATION_COLUMNS) | set(OBSERVABLES) | {f"sigma_{q}" for q in OBSERVABLES}
    unknown = [c for c in columns if c not in known]
    if unknown:
        raise ValueError(f"{path}: column {unknown[0]!r} is not one of {', '.join(sorted(known))}")
    if not any(q in columns for q in OBSERVABLES):
        raise ValueError(f"{path}: no measurement column; give any of {', '.join(OBSERVABLES)}")
    reader.fieldnames = columns
    rows = [_observation_row(row, line, path, catalogue)
            for line, row in enumerate(reader, start=2)]
    if not rows:
        raise ValueError(f"{path}: no observations")
    return Observations.from_rows(rows)


def _number(row, field, line, path, lo=None, lo_open=False, required=True):
    text = (row.get(field) or "").strip()
    if not text:
        if required:
            raise ValueError(f"{path}: row {line}: field {field!r} is empty")
        return None
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{path}: row {line}: field {field!r} = {text!r} is not a "
                         "number") from None
    if not math.isfinite(value):
        valid = "a finite number" if lo is None else \
            f"the valid range {'(' if lo_open else '['}{lo:g}, inf)"
        raise ValueError(f"{path}: row {line}: field {field!r} = {text!r} is not finite; "
                         f"valid: {valid} (leave the field empty where nothing was measured)")
    if lo is not None and (value <= lo if lo_open else value < lo):
        bracket = "(" if lo_open else "["
        raise ValueError(f"{path}: row {line}: field {field!r} = {text!r} is outside the valid "
                         f"range {bracket}{lo:g}, inf)")
    return value


def _observation_row(row, line, path, catalogue):
    codes = []
    for stage in (1, 2, 3):
        code = (row.get(f"stage{stage}") or "").strip()
        valid = {m.code.upper(): m.code for m in catalogue.stage(stage)}
        if code.upper() not in valid:
            raise ValueError(f"{path}: row {line}: field 'stage{stage}' = {code!r} is not a "
                             f"stage-{stage} motor; valid codes: {', '.join(valid.values())}")
        codes.append(valid[code.upper()])
    c1 = _number(row, "coast1_s", line, path, lo=0.0)
    c2 = _number(row, "coast2_s", line, path, lo=0.0)
    t = _number(row, "t_s", line, path, lo=0.0)
    measured, sigma = {}, {}
    for q in OBSERVABLES:
        value = _number(row, q, line, path, required=False)
        if value is None:
            continue
        measured[q] = value
        s = _number(row, f"sigma_{q}", line, path, lo=0.0, lo_open=True, required=False)
        if s is not None:
            sigma[q] = s
    if not measured:
        raise ValueError(f"{path}: row {line}: no measurement; give any of "
                         f"{', '.join(OBSERVABLES)}")
    design = Design.from_catalogue(codes, c1, c2, catalogue)
    return design, t, measured, sigma, f"{'+'.join(codes)}, coasts {c1:g} / {c2:g} s"
