"""RASP `.eng` thrust curves: reading and writing.

The format (as RockSim, OpenRocket and thrustcurve.org use it): `;` starts a comment, anywhere
on a line. The first line that is not blank or a comment is the header, seven fields separated
by blanks:

    name  diameter_mm  length_mm  delays  propellant_kg  total_kg  manufacturer

(`delays` is text such as `0-4-8` or `P`). Every following line holds one point, `time_s
thrust_N`. A curve that starts after t = 0 starts from an implied (0, 0); the burn ends at the
last point. One motor per file.

Writing prints every number with 6 significant digits (`%.6g`), and leaves out a leading
(0, 0) point, which the format implies: reading what was written gives the printed numbers
exactly, and writing them again gives the same text.
"""

import os

import numpy as np

from ._checks import FieldError, MotorFileError, fmt
from ._curve import ThrustCurve

__all__ = ["ENG_HEADER", "parse_eng", "to_eng_text", "write_eng"]

ENG_HEADER = "name diameter_mm length_mm delays propellant_kg total_kg manufacturer"
"""The fields of a RASP header line, in order."""

_HEADER_NUMBERS = {1: "diameter_mm", 2: "length_mm", 4: "propellant_kg", 5: "total_kg"}


def _number(text: str):
    try:
        return float(text)
    except ValueError:
        return None


def _header(path, line_no, tokens):
    if len(tokens) < 7 or any(_number(tokens[i]) is None for i in _HEADER_NUMBERS):
        raise MotorFileError(f"{path}:{line_no}: header is missing or malformed: expected "
                             f"'{ENG_HEADER}', got {' '.join(tokens)!r}")
    values = {}
    for i, field in _HEADER_NUMBERS.items():
        value = float(tokens[i])
        if not np.isfinite(value) or value < 0 or (field == "propellant_kg" and value == 0):
            valid = "(0, inf)" if field == "propellant_kg" else "[0, inf)"
            raise MotorFileError(f"{path}:{line_no}: header {field} = {tokens[i]} is outside "
                                 f"the valid range {valid}")
        values[field] = value
    return dict(name=tokens[0], delays=tokens[3], manufacturer=" ".join(tokens[6:]), **values)


def _point(path, line_no, tokens, previous_t):
    numbers = [_number(tok) for tok in tokens]
    if len(tokens) != 2 or None in numbers or not all(np.isfinite(numbers)):
        raise MotorFileError(f"{path}:{line_no}: point: expected two numbers 'time_s "
                             f"thrust_N', got {' '.join(tokens)!r}")
    t, f = numbers
    if f < 0:
        raise MotorFileError(f"{path}:{line_no}: thrust = {fmt(f)} N is outside the valid "
                             "range [0, inf)")
    if t < 0 or (previous_t is not None and t <= previous_t):
        low = "[0" if previous_t is None else f"({fmt(previous_t)}"
        raise MotorFileError(f"{path}:{line_no}: time = {fmt(t)} s is outside the valid range "
                             f"{low}, inf): times must increase")
    return t, f


def parse_eng(text: str, path="<text>", propellant_kg=None) -> ThrustCurve:
    """A ThrustCurve from the text of a `.eng` file; `path` names it in errors (one line,
    `FILE:LINE: field = value problem`). `propellant_kg` (kg) overrides the header's."""
    header, times, thrusts, lines = None, [], [], {}
    for line_no, raw in enumerate(text.splitlines(), start=1):
        tokens = raw.split(";", 1)[0].split()
        if not tokens:
            continue
        if header is None:
            header = _header(path, line_no, tokens)
            lines["propellant_kg"] = line_no
            continue
        lines.setdefault("thrust_N", line_no)
        t, f = _point(path, line_no, tokens, times[-1] if times else None)
        times.append(t)
        thrusts.append(f)
    if header is None:
        raise MotorFileError(f"{path}:1: header is missing: the file has no header line "
                             f"'{ENG_HEADER}'")
    if not times:
        raise MotorFileError(f"{path}:{line_no}: points: the file has no 'time_s thrust_N' "
                             "points after its header")
    if times[0] > 0:
        times.insert(0, 0.0)
        thrusts.insert(0, 0.0)
    if len(times) < 2:
        raise MotorFileError(f"{path}:{line_no}: points: a curve needs a point after t = 0")
    if propellant_kg is not None:
        header["propellant_kg"] = propellant_kg
    mass = header.pop("propellant_kg")
    try:
        return ThrustCurve(t_s=np.array(times), thrust_N=np.array(thrusts),
                           propellant_kg=mass, **header)
    except FieldError as err:
        if err.field not in lines:
            raise MotorFileError(f"{path}: {err}") from None
        # The header holds the propellant mass; a curve's thrust starts at its first point.
        raise MotorFileError(f"{path}:{lines[err.field]}: {err.field} = {err.value} "
                             f"{err.problem}") from None


def _g(x) -> str:
    return f"{float(x):.6g}"


def to_eng_text(curve: ThrustCurve, comment: str = "written by ascent_jax") -> str:
    """The `.eng` text of a curve (see the module docstring for the number format)."""
    t, f = np.asarray(curve.t_s), np.asarray(curve.thrust_N)
    if t[0] == 0 and f[0] == 0:
        t, f = t[1:], f[1:]
    name = "_".join(curve.name.split()) or "motor"
    delays = "".join(curve.delays.split()) or "0"
    lines = [f"; {line}" for line in comment.splitlines()]
    lines.append(" ".join([name, _g(curve.diameter_mm), _g(curve.length_mm), delays,
                           _g(curve.propellant_kg), _g(curve.total_kg),
                           curve.manufacturer.strip() or "unknown"]))
    printed_t = [_g(x) for x in t]
    if len(set(printed_t)) != len(printed_t):
        raise ValueError("to_eng_text: two times print alike with 6 significant digits; "
                         "thin the curve first")
    lines += [f"   {pt} {_g(y)}" for pt, y in zip(printed_t, f, strict=True)]
    lines.append(";")
    return "\n".join(lines) + "\n"


def write_eng(path, curve: ThrustCurve, comment: str = "written by ascent_jax") -> str:
    """Write `to_eng_text(curve)` to `path`; returns the path."""
    path = os.fspath(path)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(to_eng_text(curve, comment))
    return path
