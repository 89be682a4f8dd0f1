"""Support shared by every layer: input checks that name the field, value and valid range;
results that print with their numbers; names of status codes; progress bars closed at their
real end; module leaves as jit arguments."""

from ._checks import SOLVER_TOLERANCE_RANGE as SOLVER_TOLERANCE_RANGE
from ._checks import as_float_array as as_float_array
from ._checks import as_float_numpy as as_float_numpy
from ._checks import check_batch_shapes as check_batch_shapes
from ._checks import check_choice as check_choice
from ._checks import check_count as check_count
from ._checks import check_range as check_range
from ._checks import check_shape as check_shape
from ._checks import check_solver_tolerance as check_solver_tolerance
from ._checks import check_tolerance as check_tolerance
from ._checks import is_concrete as is_concrete
from ._checks import short_number as short_number
from ._enum import enum_name as enum_name
from ._hermite import hermite as hermite
from ._hermite import hermite_slope as hermite_slope
from ._leaves import leaves_as_arrays as leaves_as_arrays
from ._progress import close_at_end as close_at_end
from ._repr import json_number as json_number
from ._repr import numeric_repr as numeric_repr

__all__ = [
    "SOLVER_TOLERANCE_RANGE", "as_float_array", "as_float_numpy", "check_batch_shapes",
    "check_choice", "check_count", "check_range", "check_shape", "check_solver_tolerance",
    "check_tolerance", "close_at_end", "enum_name", "hermite", "hermite_slope", "is_concrete",
    "json_number", "leaves_as_arrays", "numeric_repr", "short_number",
]
