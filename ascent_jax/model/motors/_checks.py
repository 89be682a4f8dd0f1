"""Construction checks and the one-line errors they raise.

A check runs only on concrete values: under jit, grad or vmap the fields are tracers and the
model is assumed to have been checked where it was built from numbers.
"""

import math

import jax
import numpy as np

__all__ = ["FieldError", "MotorFileError", "check", "concrete", "fmt"]


class FieldError(ValueError):
    """A field of a motor model is outside its valid range. `field` is the field's name,
    `value` its text and `problem` the rest of the sentence, so that a file loader can say the
    same thing under the file's own key and line."""

    def __init__(self, owner: str, field: str, value, problem: str, index: int | None = None):
        self.owner, self.field, self.value, self.problem = owner, field, fmt(value), problem
        self.index = index
        where = field if index is None else f"{field}[{index}]"
        super().__init__(f"{owner}.{where} = {self.value} {problem}")


class MotorFileError(ValueError):
    """A motor file is malformed: the message is one line, `FILE:LINE: field = value problem`."""


def concrete(*values) -> bool:
    """True when no value is a tracer, so it can be compared in Python."""
    leaves = jax.tree_util.tree_leaves(values)
    return not any(isinstance(v, jax.core.Tracer) for v in leaves)


def fmt(value) -> str:
    """A value for an error message: numbers with %g, arrays as lists, strings quoted."""
    if isinstance(value, str):
        return repr(value)
    arr = np.asarray(value)
    if arr.ndim == 0:
        return f"{float(arr):g}" if arr.dtype.kind in "fiu" else str(value)
    return "[" + ", ".join(f"{float(x):g}" for x in arr.ravel()) + "]"


def _range_text(lo, hi, lo_open, hi_open) -> str:
    lo_t = "-inf" if lo == -math.inf else fmt(lo)
    hi_t = "inf" if hi == math.inf else fmt(hi)
    return f"{'(' if lo_open else '['}{lo_t}, {hi_t}{')' if hi_open else ']'}"


def check(owner: str, field: str, value, lo=-math.inf, hi=math.inf, *, lo_open=False,
          hi_open=False, why: str = "") -> None:
    """Raise FieldError unless every element of `value` lies in the range (and is finite where
    the range is). Skipped on tracers."""
    if not concrete(value, lo, hi):
        return
    arr = np.asarray(value, dtype=float)
    lo_f, hi_f = float(lo), float(hi)
    ok = (arr > lo_f if lo_open else arr >= lo_f) & (arr < hi_f if hi_open else arr <= hi_f)
    ok &= ~np.isnan(arr)
    if not np.all(ok):
        index = None if arr.ndim == 0 else int(np.flatnonzero(~ok.ravel())[0])
        bad = arr if index is None else arr.ravel()[index]
        text = f"is outside the valid range {_range_text(lo_f, hi_f, lo_open, hi_open)}"
        raise FieldError(owner, field, bad, text + (f" ({why})" if why else ""), index)
