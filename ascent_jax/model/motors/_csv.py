"""CSV thrust curves.

    # name = My motor            <- optional `# key = value` lines before the header
    # propellant_kg = 0.0625     <- required, unless the loader is given propellant_kg
    t_s,thrust_N                 <- the header, required, exactly these two columns
    0.0,0.0
    0.1,25.3
    ...

Units: s, N, kg (diameter_mm and length_mm in mm, as in a RASP header). Other `#` lines and
blank lines are ignored. The optional keys are those of the RASP header: name, diameter_mm,
length_mm, delays, total_kg, manufacturer. As in `.eng`, a curve starting after t = 0 starts
from an implied (0, 0) and the burn ends at the last row.
"""

import numpy as np

from ._checks import FieldError, MotorFileError, fmt
from ._curve import ThrustCurve

__all__ = ["CSV_HEADER", "parse_csv"]

CSV_HEADER = "t_s,thrust_N"
_META_NUMBERS = ("propellant_kg", "diameter_mm", "length_mm", "total_kg")
_META_TEXT = ("name", "delays", "manufacturer")


def _meta(path, line_no, body, meta):
    key, sep, value = body.partition("=")
    key, value = key.strip(), value.strip()
    if not sep or key not in _META_NUMBERS + _META_TEXT:
        return  # an ordinary comment
    if key in _META_TEXT:
        meta[key] = value
        return
    try:
        meta[key] = float(value)
    except ValueError:
        raise MotorFileError(f"{path}:{line_no}: {key} = {value!r} is not a number") from None
    meta[key + "_line"] = line_no


def _row(path, line_no, text, previous_t):
    cells = [c.strip() for c in text.split(",")]
    try:
        t, f = (float(c) for c in cells) if len(cells) == 2 else (None, None)
    except ValueError:
        t = f = None
    if t is None or not (np.isfinite(t) and np.isfinite(f)):
        raise MotorFileError(f"{path}:{line_no}: row: expected two numbers 't_s,thrust_N', "
                             f"got {text!r}")
    if f < 0:
        raise MotorFileError(f"{path}:{line_no}: thrust_N = {fmt(f)} is outside the valid "
                             "range [0, inf)")
    if t < 0 or (previous_t is not None and t <= previous_t):
        low = "[0" if previous_t is None else f"({fmt(previous_t)}"
        raise MotorFileError(f"{path}:{line_no}: t_s = {fmt(t)} is outside the valid range "
                             f"{low}, inf): times must increase")
    return t, f


def parse_csv(text: str, path="<text>", propellant_kg=None) -> ThrustCurve:
    """A ThrustCurve from CSV text (see the module docstring); `path` names it in errors.
    `propellant_kg` (kg) overrides the file's `# propellant_kg = ...`."""
    meta, header_seen, times, thrusts = {}, False, [], []
    line_no = 0
    for line_no, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            if not header_seen:
                _meta(path, line_no, line[1:], meta)
            continue
        if not header_seen:
            if "".join(line.split()) != CSV_HEADER:
                raise MotorFileError(f"{path}:{line_no}: header is missing: expected "
                                     f"'{CSV_HEADER}', got {line!r}")
            header_seen = True
            continue
        t, f = _row(path, line_no, line, times[-1] if times else None)
        times.append(t)
        thrusts.append(f)
    if not header_seen:
        raise MotorFileError(f"{path}:{max(line_no, 1)}: header is missing: expected "
                             f"'{CSV_HEADER}'")
    if times and times[0] > 0:
        times.insert(0, 0.0)
        thrusts.insert(0, 0.0)
    if len(times) < 2:
        raise MotorFileError(f"{path}:{line_no}: rows: a curve needs at least two rows")
    if propellant_kg is not None:
        meta["propellant_kg"] = propellant_kg
    if "propellant_kg" not in meta:
        raise MotorFileError(f"{path}:1: propellant_kg is missing: add a line "
                             "'# propellant_kg = <kg>' before the header")
    lines = {k[:-5]: v for k, v in meta.items() if k.endswith("_line")}
    fields = {k: v for k, v in meta.items() if not k.endswith("_line")}
    try:
        return ThrustCurve(t_s=np.array(times), thrust_N=np.array(thrusts), **fields)
    except FieldError as err:
        line = lines.get(err.field, 1)
        raise MotorFileError(f"{path}:{line}: {err.field} = {err.value} {err.problem}") from None
