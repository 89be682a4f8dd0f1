"""The batched kernel's view of a motor table: the knot interval just ahead of the flight.

`fly` evaluates a `MotorTable` with `thrust_at` and `mdot_at`, which search all K knots at
every evaluation. In the batched kernel a search per Runge–Kutta stage would cost more than the
stage. So each member keeps its current knot, and each step of a table phase:

- reads that knot's interval: one gather of three knots (the interval's two, and the next, to
  see a jump coming), each knot's values and rates side by side (`KnotTables`);
- ends no later than the interval's end, so that the thrust within a step is one piece (a
  line, or a grain's cubic) and a jump (two knots at one time: a grain that burns out before
  another) falls on a step's end;
- passes the knot when it lands on the interval's end, and the repeated knot of a jump with it,
  so that the member's knot always starts an interval of positive width (or the table's tail).

A step spans one knot interval, as `fly`'s steps do. Windows of 2, 4 and 8 intervals were
measured and are slower (a step across a kink loses the method's order and the error control
takes more steps; benchmarks/README.md, "Stages that burn motor tables").

Within a step the window gives exactly `thrust_at`'s and `mdot_at`'s values (a test holds them
to 1e-12); at a jump, the step's end sees the value before it, the next step's start the value
after. A knot time may appear at most twice, except the last (`MotorTable`). Units: normalised
phase time, s, N, kg/s, Pa, m².
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array

from .._util import hermite, hermite_slope
from ..flight import N_PHASES, PHASE_STAGE, padded_table, stage_of_phase
from ..model.motors import KNOT_FIELDS, MotorTable

__all__ = ["PAD", "KernelMotors", "KnotTables", "Window", "entry_knot", "kernel_tables",
           "last_knot", "table_stages", "window_at"]

PAD = 2
"""Copies of each table's last knot added at its end, so that the three knots read from any
knot up to the last fit inside (`kernel_tables`)."""


class KnotTables(eqx.Module):
    """Motor tables as the kernel reads them, one per stage.

    knots: (..., 3, K + PAD, 7): each knot's KNOT_FIELDS side by side (t s, vacuum thrust N,
        mass flow kg/s, pressure factor, and their rates per s), so that a step's window is
        one gather of 3 × 7 neighbouring numbers rather than one gather per field.
    scalars: (..., 3, 2): each stage's cubic flag and exit area, m².
    """

    knots: Array
    scalars: Array

    @property
    def t_s(self) -> Array:
        """(..., 3, K + PAD) the knot times, s."""
        return self.knots[..., 0]


def _packed(tables: MotorTable) -> KnotTables:
    """KnotTables of stacked MotorTables (knot fields (..., K))."""
    knots = jnp.stack([getattr(tables, f) for f in KNOT_FIELDS], axis=-1)
    scalars = jnp.stack(jnp.broadcast_arrays(jnp.asarray(tables.cubic, float),
                                             jnp.asarray(tables.exit_area_m2, float)), axis=-1)
    return KnotTables(knots=knots, scalars=scalars)


def last_knot(tables: KnotTables) -> int:
    """The highest knot a member may hold in `tables`: the table's own last."""
    return tables.knots.shape[-2] - 1 - PAD


class KernelMotors(eqx.Module):
    """The motor tables a batch of flights burns, as the kernel reads them.

    tables: the stage tables (`kernel_tables`), knots (3, K, 7) shared by every member, or
        (n, 3, K, 7), one row per member (`batched`).
    stages: which stages burn a table (static); the others burn at constant thrust.
    """

    tables: KnotTables
    stages: tuple = eqx.field(static=True)
    batched: bool = eqx.field(static=True)

    def phase_mask(self) -> Array:
        """(6,) whether each phase burns a table."""
        return jnp.asarray([stage_of_phase(p) is not None and self.stages[PHASE_STAGE[p]]
                            for p in range(N_PHASES)])

    def window(self, row, stage, knot, tau, s) -> "Window":
        lead = (row, stage) if self.batched else (stage,)
        return window_at(self.tables, lead, knot, tau, s)

    def entry_knots(self, row=None) -> Array:
        """(6,) the knot each phase starts in (0 for a coast or a constant stage)."""
        t = self.tables.t_s if not self.batched else self.tables.t_s[row]
        k = jax.vmap(entry_knot)(t)
        zero = jnp.zeros((), jnp.int32)
        return jnp.stack([k[0], zero, k[1], zero, k[2], zero])


def kernel_tables(motors) -> KnotTables:
    """The stage tables the kernel reads, knots (3, K + PAD, 7): a design's `motors` (three
    MotorTable | None, one flight's), each padded to the longest's K and PAD more copies of its
    last knot, with a table of zeros where a stage burns at constant thrust (its slot is never
    read: `table_stages`)."""
    k = max(m.t_s.shape[-1] for m in motors if m is not None) + PAD
    zeros = jnp.zeros(k)
    blank = MotorTable(t_s=zeros, thrust_N=zeros, mdot_kgs=zeros, pressure_factor=zeros,
                       exit_area_m2=0.0, propellant_kg=0.0)
    stages = [blank if m is None else padded_table(m, k) for m in motors]
    return _packed(jax.tree_util.tree_map(lambda *a: jnp.stack(a), *stages))


def table_stages(motors) -> tuple[bool, bool, bool]:
    """Which stages of a design's `motors` burn a table (static)."""
    return tuple(m is not None for m in motors)


def entry_knot(t_s) -> Array:
    """The knot a phase starts in: the last knot at or before t = 0 (right-continuous), for a
    padded table's knot times t_s (K + PAD,)."""
    return jnp.clip(jnp.sum(t_s <= 0.0) - 1, 0, t_s.shape[-1] - 1 - PAD).astype(jnp.int32)


class Window(eqx.Module):
    """One knot interval of a table, in a phase's normalised time.

    s0, s1: the interval's start and end; inv_width: 1 / (s1 - s0) (0 for no width). thrust,
    mdot, factor: the piece of the vacuum thrust N, the mass flow kg/s and the pressure factor
    over the interval: (value at s0, value at s1, slope at s0, slope at s1), the slopes per
    unit of the interval (`hermite`). cubic: the table's cubic flag (0: the line between the
    values). end: where a step from inside the interval must end (inf: no limit, as in a
    coast, whose table has no length, or past the table's last knot). jump: the interval ends
    on a jump (its end knot is repeated). exit_area_m2: the nozzle's exit area, m².
    """

    s0: Array
    s1: Array
    inv_width: Array
    thrust: tuple
    mdot: tuple
    factor: tuple
    cubic: Array
    end: Array
    jump: Array
    exit_area_m2: Array

    def _theta(self, s):
        return (s - self.s0) * self.inv_width

    def values(self, s, p_amb_Pa):
        """(thrust kN, mass flow kg/s) at normalised time s in [s0, end] and ambient pressure
        p (Pa): the vacuum thrust less p A_e × factor, clamped at 0 (`thrust_at`)."""
        theta = self._theta(s)
        f, m, pf = (hermite(*piece, theta, self.cubic)
                    for piece in (self.thrust, self.mdot, self.factor))
        return 1e-3 * jnp.maximum(f - p_amb_Pa * self.exit_area_m2 * pf, 0.0), m

    def rates(self, s, p_amb_Pa, p_rate_Pa, tau):
        """(thrust kN, its rate kN/s, mass flow kg/s) at s, with the ambient pressure changing
        at p_rate (Pa/s) in a phase of τ s (for the axial load's peak)."""
        theta = self._theta(s)
        f, m, pf = (hermite(*piece, theta, self.cubic)
                    for piece in (self.thrust, self.mdot, self.factor))
        # Per second: per unit of the interval × (1 / width) per unit of s × (1 / τ).
        per_s = self.inv_width / jnp.where(tau > 0, tau, 1.0)
        fs, ps = (hermite_slope(*piece, theta, self.cubic) * per_s
                  for piece in (self.thrust, self.factor))
        net = f - p_amb_Pa * self.exit_area_m2 * pf
        rate = fs - self.exit_area_m2 * (p_rate_Pa * pf + p_amb_Pa * ps)
        return 1e-3 * jnp.maximum(net, 0.0), jnp.where(net > 0, 1e-3 * rate, 0.0), m

    def advance(self, knot, s_new):
        """The knot index after a step to s_new: past the interval's end when the step reached
        it, and past the end's repeat at a jump."""
        passed = (self.s1 > self.s0) & (s_new >= self.s1)
        return knot + jnp.where(passed, jnp.where(self.jump, 2, 1), 0).astype(jnp.int32)


def window_at(tables: KnotTables, lead, knot, tau, s) -> Window:
    """The Window of knot `knot`'s interval of the table at index `lead` (a tuple: (stage,)
    of one flight's tables, knots (3, K, 7), or (member, stage) of a batch's, (n, 3, K, 7);
    `kernel_tables`), for a step from normalised time s of a phase of τ s."""
    lead = tuple(jnp.asarray(i, jnp.int32) for i in lead)
    ones, zero = (1,) * len(lead), jnp.zeros((), jnp.int32)
    block = jax.lax.dynamic_slice(tables.knots, (*lead, jnp.asarray(knot, jnp.int32), zero),
                                  (*ones, 3, len(KNOT_FIELDS)))
    t, f, m, pf, f_rate, m_rate, pf_rate = block.reshape(3, len(KNOT_FIELDS)).T
    cubic, exit_area = jax.lax.dynamic_slice(tables.scalars, (*lead, zero), (*ones, 2)).reshape(2)
    # The burnout knot is the phase's end, exactly (XLA may divide by multiplying with 1/τ).
    kn = jnp.where(t == tau, 1.0, t / jnp.where(tau > 0, tau, 1.0))
    width = kn[1] - kn[0]
    wide = width > 0
    inv_width = jnp.where(wide, 1.0 / jnp.where(wide, width, 1.0), 0.0)
    # End slopes per unit of the interval: the knots' rates (per s) × its width in s.
    seconds = t[1] - t[0]

    def piece(v, rate):
        return v[0], v[1], seconds * rate[0], seconds * rate[1]

    # A coast's table (all knots at 0) and the tail past the last knot put no limit on a step.
    end = jnp.where(wide & (kn[1] > s), kn[1], jnp.inf)
    return Window(s0=kn[0], s1=kn[1], inv_width=inv_width, thrust=piece(f, f_rate),
                  mdot=piece(m, m_rate), factor=piece(pf, pf_rate), cubic=cubic, end=end,
                  jump=kn[2] == kn[1], exit_area_m2=exit_area)
