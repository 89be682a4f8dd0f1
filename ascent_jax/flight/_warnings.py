"""Warnings about a flight's phase timing: stages that never fired, ignitions after t_final
(docs/model.md, "Phases and end of flight")."""

import numpy as np

from ..model import Status, status_name
from ._phases import BURN_PHASES, phase_plan

__all__ = ["phase_warnings"]

_PHASE_LABELS = ("burn 1", "coast 1", "burn 2", "coast 2", "burn 3", "the final coast")


def _t(seconds: float) -> str:
    """A time for a warning: one decimal, or 4 significant digits when that would be long
    (never the 300 digits of `f"{1e300:.1f}"`)."""
    return f"{seconds:.1f}" if abs(seconds) < 1e7 else f"{seconds:.4g}"


def phase_warnings(flight, design, vehicle, scenario) -> list[str]:
    """Warnings about the phase timing of one flight (`fly`'s phase plan and phase end times):
    stages that never fired because the flight stopped first (and, when it was due after
    t_final, why), stages that ignited after t_final, and a last burnout after t_final (the
    flight then runs past t_final to that burnout)."""
    duration = np.asarray(phase_plan(design, vehicle, scenario).duration_s, dtype=float)
    start = np.concatenate([[0.0], np.cumsum(duration)[:-1]])
    end = np.asarray(flight.phase_end_t_s, dtype=float)
    t_end = float(flight.t_s)
    t_final = float(scenario.t_final_s)
    status = int(flight.status)

    def schedule(k: int) -> str:
        parts = [f"{_PHASE_LABELS[i]} {duration[i]:.4g} s" for i in range(k) if duration[i] > 0]
        return " + ".join(parts) or "at liftoff"

    def stages(ns) -> str:
        names = [str(n) for n in ns]
        text = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
        return ("stage " if len(names) == 1 else "stages ") + text

    warnings = []
    # A stage fired if its burn phase lasted: a stopped flight's later phases have length 0.
    never = [n for n, p in enumerate(BURN_PHASES, start=1)
             if not end[p] > (end[p - 1] if p > 0 else 0.0)]
    if never:
        first = never[0]
        k_ign = BURN_PHASES[first - 1]
        ignition = start[k_ign]
        stop = int(np.argmax(end >= t_end))
        why = ("struck the ground" if status == Status.IMPACT
               else f"stopped with status {status_name(status)}")
        due = f"at t = {_t(ignition)} s" if ignition > 0 else "at liftoff"
        text = (f"{stages(never)} never fired: the flight {why} at t = {_t(t_end)} s during "
                f"{_PHASE_LABELS[stop]}, before stage {first}'s ignition {due}")
        if ignition > t_final:
            text += (f", which the coasts and burns put after t_final = {t_final:.6g} s "
                     f"({schedule(k_ign)})")
        warnings.append(text)
    late = [n for n in (2, 3) if n not in never and start[BURN_PHASES[n - 1]] > t_final]
    burnout3 = start[BURN_PHASES[-1]] + duration[BURN_PHASES[-1]]
    if late:
        times = " and ".join(f"stage {n} at t = {_t(start[BURN_PHASES[n - 1]])} s"
                             for n in late)
        warnings.append(f"ignition of {times}, after t_final = {t_final:.6g} s "
                        f"({schedule(BURN_PHASES[late[0] - 1])}): the flight runs past t_final to "
                        f"stage-3 burnout at t = {_t(t_end)} s")
    elif not never and burnout3 > t_final and status == Status.OK:
        warnings.append(f"stage 3 burns out at t = {_t(burnout3)} s, after t_final = "
                        f"{t_final:.6g} s: the flight ends at that burnout, not at t_final")
    return warnings
