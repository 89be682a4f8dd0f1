"""The study's printed data, as restored (docs/model.md, "The study and its restoration"): its
motor picks and its Table 6, the coast sweep of 1D+2B+3C."""

from ._table6 import STUDY_PICKS as STUDY_PICKS
from ._table6 import TABLE6_COLUMNS as TABLE6_COLUMNS
from ._table6 import StudyRow as StudyRow
from ._table6 import printed_sigma as printed_sigma
from ._table6 import study_table6 as study_table6
from ._table6 import table6_array as table6_array

__all__ = [
    "STUDY_PICKS", "TABLE6_COLUMNS", "StudyRow", "printed_sigma", "study_table6",
    "table6_array",
]
