"""Input checks shared by the modules: clear errors that name the field, value and range."""

import math

import jax
import numpy as np


def is_concrete(value) -> bool:
    """True when `value` holds numbers, not JAX tracers (so it can be checked eagerly)."""
    leaves = jax.tree_util.tree_leaves(value)
    return all(not isinstance(leaf, jax.core.Tracer) for leaf in leaves)


def short_number(value) -> str:
    """`value` for a message: a float as repr (e.g. 1e+300, never 300 digits), an integer in
    full up to 24 digits, a longer one by its leading digits and exponent."""
    if isinstance(value, bool | np.bool_):
        return repr(bool(value))
    if isinstance(value, int | np.integer):
        text = str(int(value))
        digits = text.lstrip("-")
        if len(digits) <= 24:
            return text
        sign = "-" if text.startswith("-") else ""
        return (f"{sign}{digits[0]}.{digits[1:7]}e+{len(digits) - 1} (an integer of "
                f"{len(digits)} digits)")
    if isinstance(value, float | np.floating):
        return repr(float(value))
    text = repr(value)
    return text if len(text) <= 80 else text[:60] + "..."


def _fmt(value) -> str:
    arr = np.asarray(value)
    if arr.ndim == 0:
        return repr(float(arr)) if arr.dtype.kind == "f" else repr(arr.item())
    return np.array2string(arr, precision=6, threshold=8)


def _is_number_like(value) -> bool:
    return not isinstance(value, bool | str | bytes) and value is not None


def check_range(
    field: str,
    value,
    lo: float = -math.inf,
    hi: float = math.inf,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> None:
    """Raise ValueError unless every element of `value` is finite and lies in [lo, hi]
    (open ends where asked). An infinite bound means "no bound", never "inf is allowed".

    Tracers are skipped: under jit the values are unknown, and runtime failures become a
    status on the trajectory instead of an exception.
    """
    if not is_concrete(value):
        return
    try:
        if not _is_number_like(value):
            raise TypeError
        arr = np.asarray(value, dtype=float)
    except OverflowError:
        raise ValueError(f"{field} = {short_number(value)} is outside the valid range: too "
                         "large for a float") from None
    except (TypeError, ValueError):
        raise ValueError(f"{field} = {short_number(value)} is not a number") from None
    ok = np.isfinite(arr)
    ok &= (arr > lo) if lo_open else (arr >= lo)
    ok &= (arr < hi) if hi_open else (arr <= hi)
    if not np.all(ok):
        left = "(" if lo_open or lo == -math.inf else "["
        right = ")" if hi_open or hi == math.inf else "]"
        bad = arr[~ok] if arr.ndim else arr
        raise ValueError(
            f"{field} = {_fmt(bad)} is outside the valid range {left}{lo:g}, {hi:g}{right}"
        )


def check_shape(field: str, value, shape: tuple[int, ...]) -> None:
    """Raise ValueError unless the trailing dimensions of `value` equal `shape`."""
    got = tuple(np.shape(value))
    if got[len(got) - len(shape) :] != shape or len(got) < len(shape):
        raise ValueError(f"{field} has shape {got}; expected trailing shape {shape}")


def check_count(field: str, value, lo: int = 1, hi: int | None = None) -> None:
    """Raise ValueError unless `value` is an integer (not a bool) ≥ lo (and ≤ hi, if given)."""
    if (isinstance(value, bool) or not isinstance(value, int | np.integer) or value < lo
            or (hi is not None and value > hi)):
        valid = f">= {lo}" if hi is None else f"in [{lo}, {hi:,}]"
        raise ValueError(f"{field} = {short_number(value)} is outside the valid range: an "
                         f"integer {valid}")


def check_tolerance(field: str, value) -> None:
    """Raise ValueError unless `value` is a finite number > 0."""
    try:
        if not _is_number_like(value) or np.ndim(value) != 0:
            raise TypeError
        x = float(value)
    except OverflowError:
        x = math.inf
    except (TypeError, ValueError):
        raise ValueError(f"{field} = {short_number(value)} is not a number; valid range "
                         "(0, inf)") from None
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"{field} = {short_number(x)} is outside the valid range (0, inf)")


SOLVER_TOLERANCE_RANGE = (1e-14, 1e-2)
"""Valid ODE solver tolerances (rtol, atol), the interval (lo, hi]: below 1e-14 float64
cannot deliver them, above 1e-2 the solution is too coarse to mean anything."""


def check_solver_tolerance(field: str, value) -> None:
    """Raise ValueError unless `value` is a number in SOLVER_TOLERANCE_RANGE, (1e-14, 1e-2]."""
    check_tolerance(field, value)
    lo, hi = SOLVER_TOLERANCE_RANGE
    x = float(value)
    if not lo < x <= hi:
        raise ValueError(f"{field} = {short_number(x)} is outside the valid range "
                         f"({lo:g}, {hi:g}]")


def check_choice(field: str, value, choices) -> None:
    """Raise ValueError unless `value` is one of `choices`."""
    if value not in tuple(choices):
        raise ValueError(f"{field} = {value!r} is not one of {tuple(choices)}")


def check_batch_shapes(fields: dict) -> tuple[int, ...]:
    """The common batch shape of fields {name: (value, ndim of one member)}.

    Raises ValueError naming both fields when two batch shapes do not broadcast.
    """
    shape, where = (), None
    for name, (value, core) in fields.items():
        s = tuple(np.shape(value))
        batch = s[: len(s) - core] if core else s
        try:
            shape = np.broadcast_shapes(shape, batch)
        except ValueError:
            raise ValueError(f"{name} has batch shape {batch} but {where} has batch shape "
                             f"{shape}; batched fields must have the same shape") from None
        where = where or name
        if len(batch) >= len(shape):
            where = name
    return shape


def as_float_array(field: str, value):
    """`value` as a float64 JAX array; ValueError naming the field if it is not numeric."""
    import jax.numpy as jnp

    if isinstance(value, jax.Array):
        return jnp.asarray(value, dtype=float)
    return jnp.asarray(as_float_numpy(field, value))


def as_float_numpy(field: str, value) -> np.ndarray:
    """`value` as a float64 NumPy array; ValueError naming the field if it is not numeric."""
    try:
        if not _is_number_like(value) or _holds_bool(value):
            raise TypeError
        return np.asarray(value, dtype=float)
    except OverflowError:
        raise ValueError(f"{field} holds an integer too large for a float (valid: finite "
                         "numbers)") from None
    except (TypeError, ValueError, RecursionError):
        raise ValueError(f"{field} = {short_number(value)} is not a number or an array of "
                         "numbers") from None


def _holds_bool(value) -> bool:
    # NumPy reads True as 1.0; a flag where a number belongs is a mistake, not a number.
    if isinstance(value, np.ndarray):
        return value.dtype == bool
    if isinstance(value, list | tuple):
        return any(isinstance(v, bool | np.bool_) or _holds_bool(v) for v in value)
    return isinstance(value, bool | np.bool_)
