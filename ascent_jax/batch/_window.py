"""The batched kernel's view of a motor table: the knot intervals just ahead of the flight.

`fly` evaluates a `MotorTable` with `thrust_at` and `mdot_at`, which search all K knots at
every evaluation. In the batched kernel a search per Runge–Kutta stage would cost more than the
stage. So each step of a table phase:

- takes the WINDOW + 1 knots from the member's current knot on (one gather per field);
- ends no later than the window's last knot, or the first knot where the table jumps (two
  knots at one time: a grain burning out), so that the thrust within a step is the window's
  piecewise-linear function, continuous, and a jump falls on a step's end;
- evaluates the thrust at each stage from the window's segments (a select chain when the
  window holds more than one).

WINDOW is 1: every step ends on the next knot, as `fly`'s steps do. Longer windows were
measured and are slower (a step across a kink loses the method's order and the error control
takes more steps; benchmarks/README.md, "Stages that burn motor tables").

Within a step the window gives exactly `thrust_at`'s and `mdot_at`'s values (a test holds them
to 1e-12); at a jump, the step's end sees the value before it, the next step's start the value
after. Units: normalised phase time s, N, kg/s, Pa, m².
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array

from ..model.motors import MotorTable

__all__ = ["WINDOW", "KernelMotors", "Window", "entry_knot", "kernel_tables", "pad_for_window",
           "table_stages", "window_at"]

WINDOW = 1
"""Knot intervals a step may span (see the module docstring for why one)."""


def pad_for_window(tables: MotorTable) -> MotorTable:
    """The tables (knot fields (..., K), as a PhasePlan stacks them) with WINDOW more copies of
    each last knot, so that a window starting at any knot up to the last fits inside."""

    def pad(a):
        return jnp.concatenate([a, jnp.repeat(a[..., -1:], WINDOW, axis=-1)], axis=-1)

    knots = ("t_s", "thrust_N", "mdot_kgs", "pressure_factor")
    return eqx.tree_at(lambda t: [getattr(t, f) for f in knots], tables,
                       [pad(getattr(tables, f)) for f in knots])


class KernelMotors(eqx.Module):
    """The motor tables a batch of flights burns, as the kernel reads them.

    tables: the stage tables (`kernel_tables`), fields (3, K) shared by every member, or
        (n, 3, K), one row per member (`batched`).
    stages: which stages burn a table (static); the others burn at constant thrust.
    """

    tables: MotorTable
    stages: tuple = eqx.field(static=True)
    batched: bool = eqx.field(static=True)

    def phase_mask(self) -> Array:
        """(6,) whether each phase burns a table."""
        return jnp.asarray([self.stages[p // 2] if p % 2 == 0 else False for p in range(6)])

    def window(self, row, stage, knot, tau, s) -> "Window":
        lead = (row, stage) if self.batched else (stage,)
        return window_at(self.tables, lead, knot, tau, s)

    def entry_knots(self, row=None) -> Array:
        """(6,) the knot each phase starts in (0 for a coast or a constant stage)."""
        t = self.tables.t_s if not self.batched else self.tables.t_s[row]
        k = jax.vmap(entry_knot)(t)
        zero = jnp.zeros((), jnp.int32)
        return jnp.stack([k[0], zero, k[1], zero, k[2], zero])


def kernel_tables(motors) -> MotorTable:
    """The stage tables the kernel reads, fields (3, K + WINDOW): a design's `motors` (three
    MotorTable | None, one flight's), padded to one K, with a table of zeros where a stage burns
    at constant thrust (its slot is never read: `table_stages`)."""
    from ..flight._phases import padded_table

    k = max(m.t_s.shape[-1] for m in motors if m is not None)
    zeros = jnp.zeros(k)
    blank = MotorTable(t_s=zeros, thrust_N=zeros, mdot_kgs=zeros, pressure_factor=zeros,
                       exit_area_m2=0.0, propellant_kg=0.0)
    stages = [blank if m is None else padded_table(m, k) for m in motors]
    return pad_for_window(jax.tree_util.tree_map(lambda *a: jnp.stack(a), *stages))


def table_stages(motors) -> tuple[bool, bool, bool]:
    """Which stages of a design's `motors` burn a table (static)."""
    return tuple(m is not None for m in motors)


def entry_knot(t_s) -> Array:
    """The knot a phase starts in: the last knot at or before t = 0 (right-continuous), for a
    padded table's knot times t_s (K,); at most K - 1 - WINDOW."""
    k = t_s.shape[-1]
    return jnp.clip(jnp.sum(t_s <= 0.0) - 1, 0, k - 1 - WINDOW).astype(jnp.int32)


class Window(eqx.Module):
    """WINDOW segments of a table in a phase's normalised time, from the member's knot.

    s0: each segment's start, (W,). thrust, mdot, factor: (value at s0, slope per unit s) of
    the vacuum thrust N, the mass flow kg/s and the pressure factor, each ((W,), (W,)).
    live: (W,) whether the segment is inside the step's reach (before the window's end).
    end: where a step from inside the window must end (normalised time; inf: no limit, as in
    a coast, whose table has no length). knots: the window's knots (W + 1,), normalised.
    exit_area_m2: the nozzle's exit area, m².
    """

    s0: Array
    thrust: tuple
    mdot: tuple
    factor: tuple
    live: Array
    end: Array
    knots: Array
    exit_area_m2: Array

    def values(self, s, p_amb_Pa):
        """(thrust kN, mass flow kg/s) at normalised time s in [s0[0], end] and ambient
        pressure p (Pa): the vacuum thrust less p A_e × factor, clamped at 0 (`thrust_at`)."""
        (f, _), (m, _), (pf, _) = self._at(s)
        return 1e-3 * jnp.maximum(f - p_amb_Pa * self.exit_area_m2 * pf, 0.0), m

    def rates(self, s, p_amb_Pa, p_rate_Pa, tau):
        """(thrust kN, its rate kN/s, mass flow kg/s) at s, with the ambient pressure changing
        at p_rate (Pa/s) in a phase of τ s (for the axial load's peak)."""
        (f, fs), (m, _), (pf, ps) = self._at(s)
        net = f - p_amb_Pa * self.exit_area_m2 * pf
        inv_tau = 1.0 / jnp.where(tau > 0, tau, 1.0)
        rate = fs * inv_tau - self.exit_area_m2 * (p_rate_Pa * pf + p_amb_Pa * ps * inv_tau)
        return 1e-3 * jnp.maximum(net, 0.0), jnp.where(net > 0, 1e-3 * rate, 0.0), m

    def _at(self, s):
        """((value, slope per unit s) of the thrust, the mass flow and the factor) at s."""
        # A select chain rather than an index: it fuses with the stage's arithmetic (a
        # vmapped gather per stage would cost more than the stage).
        use = [self.live[j] & (s >= self.s0[j]) for j in range(1, WINDOW)]
        start = self.s0[0]
        for j, u in enumerate(use, start=1):
            start = jnp.where(u, self.s0[j], start)

        def at(pair):
            v0, slope = pair[0][0], pair[1][0]
            for j, u in enumerate(use, start=1):
                v0 = jnp.where(u, pair[0][j], v0)
                slope = jnp.where(u, pair[1][j], slope)
            return v0 + (s - start) * slope, slope

        return at(self.thrust), at(self.mdot), at(self.factor)

    def advance(self, knot, s_new):
        """The knot index after a step to s_new: past every window knot at or before it (at
        a jump, past both of its knots)."""
        passed = jnp.sum((self.knots[1:] <= s_new) & (self.knots[1:] > self.knots[0]))
        return knot + passed.astype(jnp.int32)


def window_at(tables: MotorTable, lead, knot, tau, s) -> Window:
    """The Window from knot `knot` of the table at index `lead` (a tuple: (phase,) of one
    flight's tables, fields (6, K), or (member, phase) of a batch's, (n, 6, K); padded by
    `pad_for_window`), for a step from normalised time s of a phase of τ s."""
    lead = tuple(lead)

    def take(a):
        return jax.lax.dynamic_slice(a, (*lead, knot), (1,) * len(lead) + (WINDOW + 1,)).reshape(
            WINDOW + 1)

    t, f, m, pf = (take(a) for a in (tables.t_s, tables.thrust_N, tables.mdot_kgs,
                                     tables.pressure_factor))
    # The burnout knot is the phase's end, exactly (XLA may divide by multiplying with 1/τ).
    kn = jnp.where(t == tau, 1.0, t / jnp.where(tau > 0, tau, 1.0))
    width = kn[1:] - kn[:-1]
    wide = width > 0
    safe = jnp.where(wide, width, 1.0)

    def segments(v):
        return v[:-1], jnp.where(wide, (v[1:] - v[:-1]) / safe, 0.0)

    # Segment j is reachable while no earlier segment after the first has zero width (a jump:
    # the step must stop at its start). The first segment is the member's own.
    blocked = jnp.cumsum(~wide[1:]) > 0
    live = jnp.concatenate([jnp.ones(1, bool), ~blocked])
    ends = jnp.where(live, kn[1:], -jnp.inf)
    end = jnp.max(ends)
    # A coast's table (all knots at 0) and the tail past the last knot put no limit on a step.
    end = jnp.where(end > s, end, jnp.inf)
    exit_area = jax.lax.dynamic_slice(tables.exit_area_m2, lead, (1,) * len(lead)).reshape(())
    return Window(s0=kn[:-1], thrust=segments(f), mdot=segments(m), factor=segments(pf),
                  live=live, end=end, knots=kn, exit_area_m2=exit_area)
