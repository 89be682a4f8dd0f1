"""Outcome codes of a flight, shared by every integrator (`fly`, the batched kernel, the sweep
prefix) and by the reach criterion (docs/model.md, "Phases and end of flight"), and the one
mapping from a diffrax solve's result to them (`solve_status`), which every driver that calls
`diffrax.diffeqsolve` uses."""

import enum

import diffrax
import jax.numpy as jnp

from .._util import enum_name

__all__ = ["Status", "solve_status", "status_name"]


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


def solve_status(result, y_end, ignition=None):
    """The Status of one diffrax solve (int32, batched like `result`): NONFINITE when the end
    state `y_end` (last axis: the state) holds a non-finite value, whatever the solver said;
    MAX_STEPS when it ran out of steps; IMPACT when the ground event stopped it; SOLVER_FAILED
    on any other failure; OK otherwise. `ignition`: where the solve's other event, an ignition
    trigger, stopped it (its `event_mask` entry): that is an ordinary end, OK."""
    impact = result == diffrax.RESULTS.event_occurred
    if ignition is not None:
        impact = impact & ~ignition
    steps_out = result == diffrax.RESULTS.max_steps_reached
    other = ~(impact | steps_out | (result == diffrax.RESULTS.successful)
              | (result == diffrax.RESULTS.event_occurred))
    nonfinite = ~jnp.all(jnp.isfinite(y_end), axis=-1)
    return jnp.select([nonfinite, steps_out, other, impact],
                      [Status.NONFINITE, Status.MAX_STEPS, Status.SOLVER_FAILED, Status.IMPACT],
                      Status.OK).astype(jnp.int32)
