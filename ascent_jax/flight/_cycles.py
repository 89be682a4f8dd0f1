"""A steered burn in guidance cycles (docs/model.md, "Closed-loop steering").

The burn is split at its cycle starts t_k = t_ign + k·cycle_s (at most `max_cycles`; the last
cycle runs to burnout). At each start the law commands (angle_k, rate_k) from the state there,
and the cycle is one solve of its own, so that every command acts on exactly its cycle and the
next is computed from the state the flight really reached. The saves of the phase's sample
grids are taken from the cycle that holds each sample. The commands are written into the
flight's `CycleSteering` record, which then also steers the samples' loads.
"""

import dataclasses

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array

from ..model import CycleSteering, Scenario
from ._phases import BURN_PHASES, N_PHASES

__all__ = ["cycle_end", "cycle_start", "empty_record", "record_cycle", "solve_cycles",
           "steered_scenario", "steered_windows"]


def empty_record(max_cycles: int, base) -> CycleSteering:
    """A record with no cycle yet (every time +inf), over the open-loop steering `base`."""
    inf = jnp.full((2, max_cycles), jnp.inf)
    zero = jnp.zeros((2, max_cycles))
    return CycleSteering(t_s=inf, angle_deg=zero, rate_deg_s=zero, in_plane=zero + 1.0,
                         end_s=jnp.full(2, jnp.inf), base=base)


def steered_windows(guidance) -> Array:
    """Per phase (6,): the record's window of a burn `guidance` steers (0: stage 2, 1: stage
    3), −1 for every other phase."""
    windows = [-1] * N_PHASES
    for stage, window in ((2, 0), (3, 1)):
        if stage in guidance.steer:
            windows[BURN_PHASES[stage - 1]] = window
    return jnp.asarray(windows, jnp.int32)


def steered_scenario(scenario: Scenario, program: CycleSteering) -> Scenario:
    """`scenario` steered by `program` (without the constructor's checks, which a traced
    record cannot pass)."""
    return eqx.tree_at(lambda s: s.steering, scenario, program, is_leaf=lambda x: x is None)


def cycle_end(k, tau, cycle_s, max_cycles, steered):
    """The nominal end of cycle k in the burn's normalised time (the last runs to burnout; a
    phase that is not steered is all in its first)."""
    scale = jnp.where(tau > 0, tau, 1.0)
    return jnp.where(steered & (tau > 0) & (k < max_cycles - 1),
                     jnp.minimum((k.astype(scale.dtype) + 1.0) * cycle_s / scale, 1.0), 1.0)


def cycle_start(k, t_k, prev, base):
    """(angle deg, rate deg/s, cos ψ) that the law corrects from at the start t_k (s) of cycle
    k: the previous command prev = (angle, rate, cos ψ, its t_k) carried to t_k; at ignition
    (k = 0) the open-loop steering `base`'s angle (0 for the gravity turn), in the plane."""
    a_prev, b_prev, c_prev, t_prev = prev
    opened = jnp.zeros(()) if base is None else jnp.rad2deg(base.angle_rad(t_k))
    return (jnp.where(k == 0, opened, a_prev + b_prev * (t_k - t_prev)),
            jnp.where(k == 0, 0.0, b_prev), jnp.where(k == 0, 1.0, c_prev))


def record_cycle(program: CycleSteering, window, k, active, t_k, command, end_s):
    """The program with cycle k of `window` written (nothing where window < 0)."""
    w = jnp.clip(window, 0, 1)
    write = window >= 0
    angle, rate, in_plane = command

    def put(table, value):
        return table.at[w, k].set(jnp.where(write, value, table[w, k]))

    return dataclasses.replace(
        program, t_s=put(program.t_s, jnp.where(active, t_k, jnp.inf)),
        angle_deg=put(program.angle_deg, jnp.where(active, angle, 0.0)),
        rate_deg_s=put(program.rate_deg_s, jnp.where(active, rate, 0.0)),
        in_plane=put(program.in_plane, jnp.where(active, in_plane, 1.0)),
        end_s=program.end_s.at[w].set(jnp.where(write, end_s, program.end_s[w])))


def solve_cycles(solve, command, y, t, tau, ts_list, program, window, *, cycle_s, max_cycles,
                 base, solved_type):
    """The steered burn from the flat state y at t (s) lasting tau (s): returns (the burn's
    `solved_type` (the flight's `_Solved`), the record with its cycles).

    solve(y, t0, tau_k, grids, program, first): one cycle's solve (grids in its normalised
    time; `first`: the first cycle);
    command(y, t_k, remaining_s, start): the law's (angle deg, rate deg/s, cos ψ); ts_list: the
    phase's sample grids, in its normalised time; window: 0 (stage 2), 1 (stage 3) or −1 (a
    phase that is not steered: one solve, no command; may be traced); base:
    the open-loop steering, whose angle at ignition starts the first correction."""
    end = jnp.where(tau > 0, t + tau, jnp.inf)

    def body(carry, k):
        y_k, lo, halted, result, ignition, steps, prev, program = carry
        hi = jnp.where(halted, lo, jnp.maximum(lo, cycle_end(k, tau, cycle_s, max_cycles,
                                                             window >= 0)))
        width = hi - lo
        t_k = t + tau * lo
        active = width > 0
        start = cycle_start(k, t_k, prev, base)
        angle, rate, in_plane = command(y_k, t_k, tau * (1.0 - lo), start)
        program = record_cycle(program, window, k, active, t_k, (angle, rate, in_plane), end)
        grids = [jnp.clip((ts - lo) / jnp.where(active, width, 1.0), 0.0, 1.0) for ts in ts_list]
        sol = solve(y_k, t_k, tau * width, grids, program, k == 0)
        # The first cycle that did not end well (an impact, a failure) ends the burn there.
        bad = active & (sol.result != diffrax.RESULTS.successful)
        result = diffrax.RESULTS.where(halted, result, sol.result)
        carry = (sol.saved[0][-1], lo + width * sol.s_end, halted | bad, result,
                 ignition | (active & sol.ignition), steps + sol.steps,
                 (angle, rate, in_plane, t_k), program)
        return carry, (sol.saved[1:], hi)

    zero = jnp.zeros(())
    init = (y, zero, jnp.array(False), diffrax.RESULTS.successful, jnp.array(False),
            jnp.zeros((), jnp.int32), (zero, zero, zero + 1.0, t), program)
    (y_end, s_end, halted, result, ignition, steps, _, program), (saves, his) = jax.lax.scan(
        body, init, jnp.arange(max_cycles, dtype=jnp.int32))
    merged = [_merge(stack, his, ts, s_end, halted)
              for stack, ts in zip(saves, ts_list, strict=True)]
    return solved_type(saved=[y_end[None, :], *merged], s_end=s_end, result=result,
                       ignition=ignition, steps=steps), program


def _merge(stack, his, ts, s_end, halted):
    """Each sample of the phase grid `ts` from the cycle that holds it (stack: (K, n, size));
    past a halt (an impact), inf, as a solve leaves what it never reached."""
    k = jnp.clip(jnp.sum(his[:, None] < ts[None, :], axis=0), 0, his.shape[0] - 1)
    picked = jnp.take_along_axis(stack, k[None, :, None], axis=0)[0]
    return jnp.where((halted & (ts > s_end))[:, None], jnp.inf, picked)
