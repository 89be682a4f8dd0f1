"""Printing results with their numbers.

equinox prints an array field as its dtype and shape (`a_km=f64[]`), which hides the answer.
Result classes use `numeric_repr` instead: scalars as numbers, short arrays as lists, long ones
as dtype[shape] with their range, nested results indented, status codes with their names.
"""

import dataclasses
import math

import numpy as np

__all__ = ["json_number", "numeric_repr"]

_SHORT = 8  # arrays up to this many elements print in full


def _array_text(x) -> str:
    try:
        a = np.asarray(x)
    except Exception:  # noqa: BLE001 - a tracer or an abstract value: its type says enough
        return f"{getattr(x, 'dtype', '?')}{list(getattr(x, 'shape', ()))}"
    if a.dtype.kind not in "biuf":
        return repr(a.tolist()) if a.size <= _SHORT else f"{a.dtype}{list(a.shape)}"
    if a.size <= _SHORT:
        text = np.array2string(a, precision=6, separator=", ", floatmode="maxprec",
                               suppress_small=False, max_line_width=10**6)
        return text if a.ndim else f"{a.item():.7g}" if a.dtype.kind == "f" else str(a.item())
    finite = a[np.isfinite(a)] if a.dtype.kind == "f" else a
    span = f" in [{finite.min():.4g}, {finite.max():.4g}]" if finite.size else " (no finite)"
    return f"{a.dtype.str[1:]}{list(a.shape)}{span}"


def _value_text(value, indent: str) -> str:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return numeric_repr(value, indent=indent)
    if hasattr(value, "shape") and hasattr(value, "dtype"):
        return _array_text(value)
    if isinstance(value, float):
        return f"{value:.7g}"
    if isinstance(value, dict) and len(value) > _SHORT:
        return f"dict({len(value)} keys)"
    if isinstance(value, (list, tuple)) and len(value) > _SHORT:
        return f"{type(value).__name__}({len(value)} items)"
    return repr(value)


def numeric_repr(obj, indent: str = "", names: dict | None = None) -> str:
    """`Class(field=value, ...)` of a dataclass or equinox Module, with numbers shown.

    `names` maps a field to a function giving the name of its integer code (e.g. the status);
    a class can also list them in a `_repr_names` class attribute.
    """
    names = {**getattr(type(obj), "_repr_names", {}), **(names or {})}
    inner = indent + "  "
    lines = []
    for field in dataclasses.fields(obj):
        value = getattr(obj, field.name, None)
        text = _value_text(value, inner)
        if field.name in names and value is not None:
            try:
                text = f"{text} ({names[field.name](value)})"
            except Exception:  # noqa: BLE001 - a batch of codes: the numbers alone
                pass
        lines.append(f"{inner}{field.name}={text}")
    return f"{type(obj).__name__}(\n" + ",\n".join(lines) + f"\n{indent})"


def json_number(x) -> float | None:
    """`x` as a float, or None where it is not finite (JSON has no NaN or Infinity)."""
    x = float(x)
    return x if math.isfinite(x) else None
