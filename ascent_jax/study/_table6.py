"""The study's printed results, as restored (docs/model.md, "The study and its restoration"):
its Table 6, the coast sweep of 1D+2B+3C, kept as a data file with the values as printed."""

import csv
import dataclasses
import importlib.resources

import numpy as np

__all__ = ["STUDY_PICKS", "TABLE6_COLUMNS", "StudyRow", "printed_sigma", "study_table6",
           "table6_array"]

STUDY_PICKS = ("1D", "2B", "3C")
"""The study's vehicle: its stage-by-stage picks (study §4.3)."""

TABLE6_COLUMNS = ("r_km", "V_kms", "gamma_deg", "h_km2s", "a_km", "e", "rp_km", "ra_km")


@dataclasses.dataclass(frozen=True)
class StudyRow:
    """One row of Table 6: the coast (s) and, per column of TABLE6_COLUMNS, the value and the
    text as printed."""

    coast_s: float
    values: dict
    printed: dict


def printed_sigma(text: str) -> float:
    """Half a unit of the last printed digit of `text` ("6457.17" → 0.005, "6598" → 0.5,
    "6.18e-6" → 5e-9): the rounding a printed value hides. A value whose trailing zeros the
    extraction stripped gets the coarser σ of what is left."""
    mantissa, _, exponent = text.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 0.5 * 10.0 ** (-decimals + (int(exponent) if exponent else 0))


def study_table6() -> list[StudyRow]:
    """The study's Table 6 (1D+2B+3C at t_final = 555 s, one row per coast), as restored."""
    path = importlib.resources.files("ascent_jax") / "data" / "study_table6.csv"
    lines = [line for line in path.read_text(encoding="utf-8").splitlines()
             if line and not line.startswith("#")]
    rows = []
    for rec in csv.DictReader(lines):
        rows.append(StudyRow(coast_s=float(rec["coast_s"]),
                             values={c: float(rec[c]) for c in TABLE6_COLUMNS},
                             printed={c: rec[c] for c in TABLE6_COLUMNS}))
    return rows


def table6_array() -> np.ndarray:
    """Table 6 as an array (rows, 9): coast_s, then TABLE6_COLUMNS."""
    return np.array([[r.coast_s, *(r.values[c] for c in TABLE6_COLUMNS)]
                     for r in study_table6()])
