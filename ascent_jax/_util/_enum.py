"""Names of status codes. The families whose codes live in arrays (`Status`, `BVPStatus`) are
enum.IntEnum, and records and tables print their members' names in lower case; the host-side
families (`OptimizeStop`, `PayloadStop`, `FitStatus`) are enum.StrEnum and print as their values."""

import enum

__all__ = ["enum_name"]


def enum_name(kind: type[enum.IntEnum], code) -> str:
    """The lower-case name of `code` (an int, a 0-d array or a member) in the family `kind`;
    ValueError naming the family when it is not one of its values."""
    try:
        return kind(int(code)).name.lower()
    except (TypeError, ValueError):
        raise ValueError(f"status = {code!r} is not a {kind.__name__} value; valid: "
                         f"{', '.join(f'{m.value} ({m.name.lower()})' for m in kind)}") from None
