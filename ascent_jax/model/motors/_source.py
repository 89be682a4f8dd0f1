"""A parsed motor file with the line of every key, for one-line errors `FILE:LINE: field ...`."""

import difflib
import math
import os

from ._checks import FieldError, MotorFileError, fmt

__all__ = ["REQUIRED", "NotANumber", "Source", "read_text"]

REQUIRED = object()
"""Default of `Source.number` for a key that must be present."""


class NotANumber(str):
    """Text that a file's reader took for text although it looks like a number (a YAML 1.1
    scalar such as `1e9`, `0x1` or `1:30`), with `problem`: why it is not read as one."""

    def __new__(cls, text: str, problem: str):
        self = super().__new__(cls, text)
        self.problem = problem
        return self


def read_text(path, max_bytes: int | None = None, limit: str = "a motor file may hold") -> str:
    """The UTF-8 text of the file at `path`; MotorFileError (one line) when it cannot be read,
    is not UTF-8, or holds more than `max_bytes` bytes (only that much is read to know;
    `limit` ends the message: "the file is over the N bytes <limit>")."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read(-1 if max_bytes is None else max_bytes + 1)
    except OSError as err:
        raise MotorFileError(f"{os.fspath(path)}: cannot be read: {err.strerror}") from None
    if max_bytes is not None and len(raw) > max_bytes:
        raise MotorFileError(f"{os.fspath(path)}:1: the file is over the {max_bytes:,} bytes "
                             f"{limit}")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise MotorFileError(f"{os.fspath(path)}:1: not UTF-8 text") from None


def dotted(path) -> str:
    """('data', 'grains', 0, 'type') -> 'data.grains[0].type'."""
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


class Source:
    """The data of one file (nested dicts and lists) and `lines`: path tuple -> line number."""

    def __init__(self, path, data, lines):
        self.path, self.data, self.lines = str(path), data, lines

    def line(self, path) -> int:
        """The line of `path`, or of its nearest enclosing key that has one (else 1)."""
        path = tuple(path)
        while path and path not in self.lines:
            path = path[:-1]
        return self.lines.get(path, 1)

    def error(self, path, value, problem: str) -> MotorFileError:
        """The error for the value at `path` (a tuple of keys and indices)."""
        shown = "(missing)" if value is REQUIRED else fmt(value)
        return MotorFileError(f"{self.path}:{self.line(path)}: {dotted(path)} = {shown} "
                              f"{problem}")

    def get(self, path, default=REQUIRED):
        """The value at `path`; `default` when it is absent (an error if REQUIRED)."""
        node = self.data
        for i, part in enumerate(path):
            ok = (isinstance(node, dict) and part in node) or (
                isinstance(node, list) and isinstance(part, int) and part < len(node))
            if not ok:
                if default is REQUIRED:
                    raise self.error(path[: i + 1], REQUIRED, "is required but missing")
                return default
            node = node[part]
        return node

    def number(self, path, default=REQUIRED, *, infinite_ok: bool = False) -> float:
        """A number at `path`, finite unless `infinite_ok` (bool is not a number)."""
        value = self.get(path, default)
        if isinstance(value, NotANumber):
            raise self.error(path, str(value), value.problem)
        if isinstance(value, str):
            raise self.error(path, value, "is text, not a number")
        if isinstance(value, bool) or not isinstance(value, int | float):
            shown = value if isinstance(value, bool) or value is None else \
                f"(a {type(value).__name__})"
            raise MotorFileError(f"{self.path}:{self.line(path)}: {dotted(path)} = {shown} is "
                                 "not a number")
        if math.isnan(value) or (math.isinf(value) and not infinite_ok):
            raise self.error(path, value, "is not a finite number")
        return float(value)

    def keys(self, path, valid, section: str) -> None:
        """Refuse a key of the mapping at `path` that is not in `valid`, in one line naming
        the key, `section` (how the file names the mapping) and the valid keys, with the
        nearest valid key when one is close: a misspelt optional key would otherwise be
        ignored and its default used."""
        for key in self.mapping(path):
            if key in valid:
                continue
            close = difflib.get_close_matches(str(key), list(valid), n=1)
            hint = f"; did you mean {close[0]}?" if close else ""
            raise MotorFileError(f"{self.path}:{self.line(tuple(path) + (key,))}: "
                                 f"{dotted(tuple(path) + (key,))} is not a key of {section} "
                                 f"(valid: {', '.join(valid)}){hint}")

    def text(self, path, default=REQUIRED) -> str:
        value = self.get(path, default)
        if not isinstance(value, str):
            raise self.error(path, value, "is not text")
        return value

    def mapping(self, path) -> dict:
        value = self.get(path)
        if not isinstance(value, dict):
            raise self.error(path, type(value).__name__, "is not a mapping of keys to values")
        return value

    def sequence(self, path) -> list:
        value = self.get(path)
        if not isinstance(value, list) or not value:
            raise self.error(path, type(value).__name__, "is not a non-empty list")
        return value

    def build(self, make, fields: dict):
        """`make()`, with a FieldError of the model turned into this file's error: `fields`
        maps a model field name (or name with an index, 'n[1]') to its path in the file."""
        try:
            return make()
        except FieldError as err:
            key = f"{err.field}[{err.index}]" if err.index is not None else err.field
            path = fields.get(key, fields.get(err.field))
            if path is None:
                raise MotorFileError(f"{self.path}: {err}") from None
            raise MotorFileError(f"{self.path}:{self.line(path)}: {dotted(path)} = {err.value} "
                                 f"{err.problem}") from None
