"""Outcome codes of a flight, shared by every integrator (`fly`, the batched kernel, the sweep
prefix) and by the reach criterion (docs/model.md, "Phases and end of flight")."""

import enum

from .._util import enum_name

__all__ = ["Status", "status_name"]


class Status(enum.IntEnum):
    """Outcome of one flight. Batches carry one status per member and never raise."""

    OK = 0
    """Flew to t_final."""
    IMPACT = 1
    """Struck the ground (h < 0 after liftoff); the state is frozen at the impact time."""
    MAX_STEPS = 2
    """A phase hit the solver's step limit; later phases are skipped."""
    NONFINITE = 3
    """A non-finite value appeared in the state."""
    SOLVER_FAILED = 4
    """The ODE solver reported another failure."""
    RUNNING = -1
    """Still being integrated: the batched kernel's working value, never in a result."""


def status_name(status) -> str:
    """Lower-case name of a Status value, e.g. 'ok' or 'impact'."""
    return enum_name(Status, status)
