"""Solid-motor catalogue of the study (docs/model.md, "Motor catalogue", Table 2) and loader for
user catalogues.

The study's extracted text lost every digit 0, so each motor keeps the string as printed, the
restored value that ascent_jax uses and the other readings of the same digits. The data are plain
Python (not a pytree): the simulator reads Isp and ṁ out of a `Motor` into arrays itself.

File format (CSV, one row per motor, header required, extra columns ignored):

    code, stage, isp_printed, isp_s, mdot_printed, mdot_kgs, isp_alternatives, mdot_alternatives,
    note

with alternatives as ';'-separated numbers (possibly empty) and the printed values as strings.
"""

import csv
import dataclasses
import hashlib
import importlib.resources
import itertools
import math
import os
from collections.abc import Iterable, Iterator, Mapping

from ._constants import G0_KMS2

__all__ = ["Catalogue", "Motor", "UnknownMotorError", "load_catalogue"]

ISP_RANGE_S = (180.0, 320.0)
"""Physical range of a solid motor's specific impulse, s (docs/model.md, "Motor catalogue" rule for
restoring Isp)."""

STAGES = (1, 2, 3)

REQUIRED_COLUMNS = (
    "code",
    "stage",
    "isp_printed",
    "isp_s",
    "mdot_printed",
    "mdot_kgs",
    "isp_alternatives",
    "mdot_alternatives",
    "note",
)

# Two readings of the same printed digits are "the same" to this relative tolerance, so that a
# user may pass 380.228 typed by hand or computed in float arithmetic.
_MATCH_RTOL = 1e-9


@dataclasses.dataclass(frozen=True)
class Motor:
    """One solid motor: constant thrust T = ṁ g0 Isp while it burns.

    Attributes:
        code: catalogue code, e.g. "1D"; its first character is the stage digit.
        stage: stage the motor belongs to (1, 2 or 3).
        isp_s: specific impulse in use, s.
        mdot_kgs: propellant mass flow in use, kg/s.
        isp_printed: Isp as printed in the study (zero-stripped), a string.
        mdot_printed: ṁ as printed in the study (zero-stripped), a string.
        isp_alternatives: other readings of the printed Isp, s.
        mdot_alternatives: other readings of the printed ṁ, kg/s.
        note: why the value in use was chosen, where the restoration gives a reason.
    """

    code: str
    stage: int
    isp_s: float
    mdot_kgs: float
    isp_printed: str = ""
    mdot_printed: str = ""
    isp_alternatives: tuple[float, ...] = ()
    mdot_alternatives: tuple[float, ...] = ()
    note: str = ""

    @property
    def thrust_kN(self) -> float:
        """Thrust ṁ g0 Isp, kN (= kg·km/s², the simulator's force unit), constant while burning."""
        return self.mdot_kgs * G0_KMS2 * self.isp_s

    def burn_time_s(self, propellant_kg: float) -> float:
        """Burn time m_p/ṁ, s, for a stage holding `propellant_kg` of propellant (docs/model.md,
        "Motor catalogue")."""
        return propellant_kg / self.mdot_kgs


class UnknownMotorError(KeyError, ValueError):
    """A motor code that is not in the catalogue (both a KeyError and a ValueError)."""

    def __str__(self) -> str:
        # KeyError would print the repr of the message, quotes and escapes included.
        return str(self.args[0]) if self.args else ""


class Catalogue(Mapping[str, Motor]):
    """Immutable mapping from motor code to `Motor`, iterated in code order. Codes are looked up
    whatever their case ("1d" is "1D"); two codes that differ only in case are refused."""

    __slots__ = ("_motors", "_folded")

    def __init__(self, motors: Iterable[Motor]):
        by_code: dict[str, Motor] = {}
        folded: dict[str, str] = {}
        for motor in motors:
            key = motor.code.upper()
            if key in folded:
                raise ValueError(f"duplicate motor code {motor.code!r} (codes match whatever "
                                 f"their case; {folded[key]!r} is already in the catalogue)")
            folded[key] = motor.code
            by_code[motor.code] = motor
        object.__setattr__(self, "_motors", dict(sorted(by_code.items())))
        object.__setattr__(self, "_folded", folded)

    def __setattr__(self, name, value):
        raise AttributeError("Catalogue is immutable; use with_alternative() for a new one")

    def __getitem__(self, code: str) -> Motor:
        try:
            return self._motors[code] if code in self._motors else \
                self._motors[self._folded[code.upper()]]
        except (KeyError, AttributeError):
            raise UnknownMotorError(
                f"unknown motor code {code!r}; valid codes: {', '.join(self._motors)}"
            ) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._motors)

    def __len__(self) -> int:
        return len(self._motors)

    def __repr__(self) -> str:
        counts = ", ".join(f"stage {n}: {len(self.stage(n))}" for n in STAGES)
        return f"Catalogue({len(self)} motors; {counts})"

    @property
    def codes(self) -> tuple[str, ...]:
        """All motor codes, in code order."""
        return tuple(self._motors)

    def stage(self, n: int) -> tuple[Motor, ...]:
        """Motors of stage `n`, in code order."""
        return tuple(m for m in self._motors.values() if m.stage == n)

    def combinations(self) -> Iterator[tuple[Motor, Motor, Motor]]:
        """Every (stage 1, stage 2, stage 3) choice; 5 × 8 × 8 = 320 for the study's catalogue."""
        return itertools.product(*(self.stage(n) for n in STAGES))

    def mdot_range(self, stage: int) -> tuple[float, float]:
        """(min, max) of the ṁ in use in `stage`, kg/s: the default design bounds
        (docs/model.md, "Design")."""
        mdots = [m.mdot_kgs for m in self.stage(stage)]
        if not mdots:
            raise ValueError(f"stage {stage} has no motors in this catalogue")
        return min(mdots), max(mdots)

    @property
    def sha256(self) -> str:
        """SHA-256 of the values in use (code, stage, Isp, ṁ of every motor), for provenance:
        two catalogues with the same digest fly the same."""
        rows = "".join(f"{m.code},{m.stage},{m.isp_s!r},{m.mdot_kgs!r}\n"
                       for m in self._motors.values())
        return hashlib.sha256(rows.encode()).hexdigest()

    def nearest(self, stage: int, isp_s: float, mdot_kgs: float) -> tuple[Motor, float, float]:
        """The stage-`stage` motor nearest a continuous (Isp s, ṁ kg/s), and the differences
        (design − motor) in Isp (s) and ṁ (kg/s).

        Nearest in the plane of Isp and ṁ, each divided by the spread of the stage's catalogue
        (max − min), so that neither unit dominates.
        """
        motors = self.stage(stage)
        if not motors:
            raise ValueError(f"stage = {stage} has no motors in this catalogue")
        isp_span = max(m.isp_s for m in motors) - min(m.isp_s for m in motors) or 1.0
        mdot_span = max(m.mdot_kgs for m in motors) - min(m.mdot_kgs for m in motors) or 1.0
        best = min(motors, key=lambda m: math.hypot((isp_s - m.isp_s) / isp_span,
                                                     (mdot_kgs - m.mdot_kgs) / mdot_span))
        return best, isp_s - best.isp_s, mdot_kgs - best.mdot_kgs

    def with_alternative(
        self, code: str, isp_s: float | None = None, mdot_kgs: float | None = None
    ) -> "Catalogue":
        """A new catalogue in which motor `code` uses another reading of its printed digits.

        Each given value must be the value in use or one of that motor's listed alternatives.
        The reading it replaces becomes an alternative, so switching back works.

        Raises:
            UnknownMotorError: `code` is not in the catalogue.
            ValueError: a value is not among the motor's readings.
        """
        motor = self[code]
        changes: dict[str, object] = {}
        for field, value, unit in (("isp", isp_s, "s"), ("mdot", mdot_kgs, "kg/s")):
            if value is None:
                continue
            current = getattr(motor, f"{field}_s" if field == "isp" else "mdot_kgs")
            alternatives = getattr(motor, f"{field}_alternatives")
            if math.isclose(value, current, rel_tol=_MATCH_RTOL):
                continue
            matches = [
                i
                for i, alt in enumerate(alternatives)
                if math.isclose(value, alt, rel_tol=_MATCH_RTOL)
            ]
            if not matches:
                listed = ", ".join(f"{x:g}" for x in (current, *alternatives))
                raise ValueError(
                    f"motor {code}: {field} = {value:g} {unit} is not a reading of the printed "
                    f"{getattr(motor, f'{field}_printed')!r}; valid readings: {listed}"
                )
            i = matches[0]
            new_alternatives = (*alternatives[:i], current, *alternatives[i + 1 :])
            value_field = "isp_s" if field == "isp" else "mdot_kgs"
            changes[value_field] = alternatives[i]
            changes[f"{field}_alternatives"] = new_alternatives
        if not changes:
            return self
        new = dataclasses.replace(motor, **changes)
        return Catalogue(new if m.code == motor.code else m for m in self._motors.values())


def _default_path():
    return importlib.resources.files("ascent_jax") / "data" / "motors.csv"


def _parse_number(text: str, where: str, field: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{where}: field {field!r} = {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{where}: field {field!r} = {text!r} is not a finite number")
    return value


def _check_isp(value: float, text: str, where: str, field: str) -> None:
    lo, hi = ISP_RANGE_S
    if not lo <= value <= hi:
        raise ValueError(
            f"{where}: field {field!r} = {text!r} is outside the valid range [{lo:g}, {hi:g}] s"
        )


def _check_mdot(value: float, text: str, where: str, field: str) -> None:
    if not value > 0:
        raise ValueError(f"{where}: field {field!r} = {text!r} is outside the valid range ṁ > 0")


def _parse_list(text: str, where: str, field: str, check) -> tuple[float, ...]:
    items = [item.strip() for item in text.split(";") if item.strip()]
    values = tuple(_parse_number(item, where, field) for item in items)
    for item, value in zip(items, values, strict=True):
        check(value, item, where, field)
    return values


def _parse_row(row: dict[str, str], where: str) -> Motor:
    code = (row["code"] or "").strip()
    if not code:
        raise ValueError(f"{where}: field 'code' is empty")
    where = f"{where} (motor {code})"
    stage_text = (row["stage"] or "").strip()
    try:
        stage = int(stage_text)
    except ValueError:
        stage = None
    if stage not in STAGES:
        raise ValueError(
            f"{where}: field 'stage' = {stage_text!r} is outside the valid range {{1, 2, 3}}"
        )
    if not code.startswith(str(stage)):
        raise ValueError(
            f"{where}: field 'code' = {code!r} must start with its stage digit {stage}"
        )
    isp_text = (row["isp_s"] or "").strip()
    isp = _parse_number(isp_text, where, "isp_s")
    _check_isp(isp, isp_text, where, "isp_s")
    mdot_text = (row["mdot_kgs"] or "").strip()
    mdot = _parse_number(mdot_text, where, "mdot_kgs")
    _check_mdot(mdot, mdot_text, where, "mdot_kgs")
    return Motor(
        code=code,
        stage=stage,
        isp_s=isp,
        mdot_kgs=mdot,
        isp_printed=(row["isp_printed"] or "").strip(),
        mdot_printed=(row["mdot_printed"] or "").strip(),
        isp_alternatives=_parse_list(
            row["isp_alternatives"] or "", where, "isp_alternatives", _check_isp
        ),
        mdot_alternatives=_parse_list(
            row["mdot_alternatives"] or "", where, "mdot_alternatives", _check_mdot
        ),
        note=(row["note"] or "").strip(),
    )


def load_catalogue(path: str | os.PathLike | None = None) -> Catalogue:
    """Read a motor catalogue CSV (the study's Table 2 by default) and validate every row.

    Args:
        path: a CSV of the format in the module docstring; None for the packaged catalogue.

    Raises:
        ValueError: naming the file, the row and motor, the field, its value and the valid
            range, for a missing column, an unparsable number, Isp outside [180, 320] s,
            ṁ ≤ 0, a stage not in {1, 2, 3}, a code not starting with its stage digit, or a
            duplicate code.
    """
    source = _default_path() if path is None else path
    name = str(source)
    try:
        text = _read_text(source, packaged=path is None)
    except OSError as err:
        raise ValueError(f"{name}: cannot read the catalogue ({err.strerror})") from None
    except UnicodeDecodeError:
        raise ValueError(f"{name}: not a UTF-8 text file; a catalogue is a CSV (see the "
                         "format in ascent_jax._catalogue)") from None
    if "\x00" in text:
        raise ValueError(f"{name}: a binary file, not a CSV catalogue")
    try:
        return _parse(text, name)
    except csv.Error as err:
        raise ValueError(f"{name}: not a readable CSV ({err})") from None


def _parse(text: str, name: str) -> Catalogue:
    import io

    with io.StringIO(text, newline="") as f:
        reader = csv.DictReader(f)
        columns = [c.strip() for c in (reader.fieldnames or [])]
        missing = [c for c in REQUIRED_COLUMNS if c not in columns]
        if missing:
            raise ValueError(
                f"{name}: missing required column(s) {', '.join(missing)}; "
                f"required: {', '.join(REQUIRED_COLUMNS)}"
            )
        reader.fieldnames = columns
        motors: list[Motor] = []
        seen: dict[str, int] = {}
        for row in reader:
            # Line of the record in the file (the header is line 1).
            line = reader.line_num
            if not any((v or "").strip() for k, v in row.items() if k is not None):
                continue  # a blank line
            motor = _parse_row(row, f"{name}: row {line}")
            if motor.code.upper() in seen:
                raise ValueError(
                    f"{name}: row {line}: field 'code' = {motor.code!r} duplicates row "
                    f"{seen[motor.code.upper()]}; codes must be unique (whatever their case)"
                )
            seen[motor.code.upper()] = line
            motors.append(motor)
    if not motors:
        raise ValueError(f"{name}: no motors")
    return Catalogue(motors)


def _read_text(source, *, packaged: bool) -> str:
    # utf-8-sig: a spreadsheet's byte-order mark is not part of the first column's name.
    if packaged:
        return source.read_text(encoding="utf-8-sig")
    with open(source, encoding="utf-8-sig", newline="") as fh:
        return fh.read()
