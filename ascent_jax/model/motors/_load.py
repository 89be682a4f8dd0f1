"""Loading any motor file by its extension: `.eng`, `.csv`, `.ric`, `.toml`."""

import os

from ._checks import MotorFileError
from ._csv import parse_csv
from ._curve import ThrustCurve
from ._eng import parse_eng
from ._motor import GrainMotor
from ._ric import load_ric
from ._source import read_text
from ._toml import parse_grain_toml

__all__ = ["MOTOR_FILE_KINDS", "load_motor", "load_thrust_curve"]

MOTOR_FILE_KINDS = {".eng": "RASP thrust curve", ".csv": "CSV thrust curve",
                    ".ric": "openMotor motor", ".toml": "ascent_jax grain motor"}
"""Extensions `load_motor` reads, and what they hold."""


def is_motor_file(name) -> bool:
    """True when `name` (a path or a string) ends in one of MOTOR_FILE_KINDS' extensions: a
    motor file rather than, say, a catalogue code."""
    return any(str(name).lower().endswith(ext) for ext in MOTOR_FILE_KINDS)


def _extension(path) -> str:
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in MOTOR_FILE_KINDS:
        kinds = ", ".join(f"{e} ({k})" for e, k in MOTOR_FILE_KINDS.items())
        raise MotorFileError(f"{os.fspath(path)}: extension {ext or '(none)'!r} is not a motor "
                             f"file kind (valid: {kinds})")
    return ext


def load_thrust_curve(path, propellant_kg=None) -> ThrustCurve:
    """A ThrustCurve from a RASP `.eng` or a CSV file (`t_s,thrust_N`, see `_csv`).
    `propellant_kg` (kg) overrides the file's propellant mass. Errors are one line naming the
    file, the line and the field (MotorFileError, a ValueError)."""
    ext = _extension(path)
    if ext not in (".eng", ".csv"):
        raise MotorFileError(f"{os.fspath(path)}: extension {ext!r} is not a thrust curve "
                             "(valid: .eng, .csv)")
    parse = parse_eng if ext == ".eng" else parse_csv
    return parse(read_text(path), os.fspath(path), propellant_kg)


def load_motor(path) -> ThrustCurve | GrainMotor:
    """The motor in any supported file: a ThrustCurve (.eng, .csv) or a GrainMotor (.ric,
    .toml). Errors as `load_thrust_curve`."""
    ext = _extension(path)
    if ext in (".eng", ".csv"):
        return load_thrust_curve(path)
    if ext == ".ric":
        return load_ric(path)
    return parse_grain_toml(read_text(path), os.fspath(path))
