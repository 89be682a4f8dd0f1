"""The phase plan of a flight: six phases (burn 1, coast 1, burn 2, coast 2, burn 3, final
coast), their durations, thrust and mass flow, the structure dropped at each burnout, and the
rule that ends a flight on the ground (docs/model.md, "Phases and end of flight").

Every integrator takes its phases, burn indices and impact level from here.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from ..model import (
    G0_KMS2,
    MU_KM3_S2,
    R_EARTH_KM,
    Design,
    Guidance,
    Scenario,
    Vehicle,
    trigger_margin,
)
from ..model.motors import KNOT_FIELDS, ConstantMotor, MotorTable, expended_mass, total_impulse
from ._forms import IMPACT_MARGIN_KM

__all__ = ["BURN_PHASES", "COAST_PHASES", "IMPACT_RADIUS_KM", "N_PHASES", "PHASES",
           "PHASE_STAGE", "PhasePlan", "PhaseTriggers", "constant_burn", "drop_structure",
           "entry_duration", "flown_vehicle", "inputs_finite", "liftoff_thrust_to_weight",
           "phase_plan", "phase_triggers", "stage_of_phase"]

PHASES: tuple[str, ...] = ("burn1", "coast1", "burn2", "coast2", "burn3", "coast_final")
"""Names of the six flight phases, in flight order."""


N_PHASES = len(PHASES)
BURN_PHASES: tuple[int, int, int] = (0, 2, 4)
"""Indices in PHASES of the burns of stages 1, 2, 3 (their ends are the burnouts)."""
COAST_PHASES: tuple[int, int] = (1, 3)
"""Indices in PHASES of coast 1 and coast 2 (the design's coasts)."""
PHASE_STAGE: tuple[int, ...] = (0, 0, 1, 1, 2, 2)
"""The stage (0-based) each phase belongs to: the stage that burns in it, or, for a coast, the
one that burnt before it (its motor table stays the current one). Every driver maps phases to
stages with this table."""
IMPACT_RADIUS_KM = R_EARTH_KM - IMPACT_MARGIN_KM
"""The flight ends on the ground when r falls below this radius, km."""


def stage_of_phase(p: int) -> int | None:
    """The stage (1, 2, 3) that burns in phase `p`, or None for a coast."""
    return BURN_PHASES.index(p) + 1 if p in BURN_PHASES else None


class PhasePlan(eqx.Module):
    """Per-phase parameters, each of shape (6,), in the order of PHASES."""

    duration_s: Float[Array, "6"]
    thrust_kN: Float[Array, "6"]
    mdot_kgs: Float[Array, "6"]
    drop_kg: Float[Array, "6"]
    """Mass dropped at the end of the phase (the stage structure, at burnout)."""
    tables: MotorTable | None = None
    """Where the design flies motor tables: each phase's MotorTable, fields (6, K) (a burn's
    motor, a constant-thrust stage as its two-knot table, a coast's zero thrust), padded to a
    common K by repeating the last knot; thrust_kN and mdot_kgs are then the burns'
    averages (for reports). None: every burn has constant thrust."""


def _interleave(burns, coasts, final):
    """(6,) in the order of PHASES from the three burn values, the two coast values and the
    final coast's."""
    values = [None] * N_PHASES
    for p, value in zip(BURN_PHASES, burns, strict=True):
        values[p] = value
    for p, value in zip(COAST_PHASES, coasts, strict=True):
        values[p] = value
    values[-1] = final
    return jnp.stack(values)


def flown_vehicle(design: Design, vehicle: Vehicle) -> Vehicle:
    """The vehicle as the design flies it: a stage that burns a motor table carries that
    motor's propellant (its structure stays the vehicle's); otherwise `vehicle` itself."""
    if design.motors is None:
        return vehicle
    loaded = jnp.stack([vehicle.propellant_kg[..., i] if t is None else
                        jnp.broadcast_to(t.propellant_kg, vehicle.propellant_kg.shape[:-1])
                        for i, t in enumerate(design.motors)], axis=-1)
    return eqx.tree_at(lambda v: v.propellant_kg, vehicle, loaded)


def padded_table(table: MotorTable, k: int) -> MotorTable:
    """The same table with k knots: the last knot repeated (a zero-width tail)."""
    extra = k - table.t_s.shape[-1]
    if extra == 0:
        return table

    def pad(a):
        return jnp.concatenate([a, jnp.repeat(a[-1:], extra)])

    return eqx.tree_at(lambda t: [getattr(t, f) for f in KNOT_FIELDS], table,
                       [pad(getattr(table, f)) for f in KNOT_FIELDS])


def _stage_tables(design: Design, vehicle: Vehicle) -> list[MotorTable]:
    """Each stage's MotorTable: its own, or the two-knot table of its constant thrust."""
    tables = []
    for i, table in enumerate(design.motors):
        if table is None:
            table = ConstantMotor(design.isp_s[i], design.mdot_kgs[i],
                                  vehicle.propellant_kg[i]).table()
        tables.append(table)
    return tables


def _table_plan(design: Design, vehicle: Vehicle, scenario: Scenario) -> PhasePlan:
    """The phase plan of a design with motor tables (`phase_plan`)."""
    vehicle = flown_vehicle(design, vehicle)
    stages = _stage_tables(design, vehicle)
    k = max(t.t_s.shape[-1] for t in stages)
    stages = [padded_table(t, k) for t in stages]
    zeros = jnp.zeros(k)
    coast = MotorTable(t_s=zeros, thrust_N=zeros, mdot_kgs=zeros, pressure_factor=zeros,
                       exit_area_m2=0.0, propellant_kg=0.0)
    burn = [t.burn_time_s for t in stages]
    burnt = [expended_mass(t) for t in stages]
    tc1, tc2 = design.coast_s[0], design.coast_s[1]
    final = jnp.maximum(scenario.t_final_s - (burn[0] + tc1 + burn[1] + tc2 + burn[2]), 0.0)
    zero = jnp.zeros(())
    # The sliver a grain leaves unburnt goes with the structure at burnout.
    drop = [vehicle.structure_kg[n] + vehicle.propellant_kg[n] - burnt[n] for n in range(3)]
    by_phase = [stages[0], coast, stages[1], coast, stages[2], coast]
    tables = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *by_phase)
    return PhasePlan(
        duration_s=_interleave(burn, (tc1, tc2), final),
        thrust_kN=_interleave([1e-3 * total_impulse(t) / b for t, b in zip(stages, burn,
                                                                          strict=True)],
                              (zero, zero), zero),
        mdot_kgs=_interleave([m / b for m, b in zip(burnt, burn, strict=True)],
                             (zero, zero), zero),
        drop_kg=_interleave(drop, (zero, zero), zero),
        tables=tables,
    )


def constant_burn(isp_s, mdot_kgs, propellant_kg):
    """(burn time s, thrust kN) of a stage at constant thrust: its propellant over its mass
    flow, and ṁ g0 Isp. The one formula of both, for `phase_plan` and the sweep's prefix."""
    return propellant_kg / mdot_kgs, mdot_kgs * G0_KMS2 * isp_s


def phase_plan(design: Design, vehicle: Vehicle, scenario: Scenario) -> PhasePlan:
    """Durations, thrust, mass flow and dropped mass of the six phases (docs/model.md, "Motor
    catalogue", "Motors in flight" and "Phases and end of flight")."""
    if design.motors is not None:
        return _table_plan(design, vehicle, scenario)
    burn, thrust = constant_burn(design.isp_s, design.mdot_kgs, vehicle.propellant_kg)
    tc1, tc2 = design.coast_s[0], design.coast_s[1]
    end_of_burn3 = burn[0] + tc1 + burn[1] + tc2 + burn[2]
    # An end time before the last burnout means the flight ends at burnout; the max keeps
    # the final coast's duration non-negative and the gradient of everything else intact.
    final = jnp.maximum(scenario.t_final_s - end_of_burn3, 0.0)
    zero = jnp.zeros(())
    stages = range(3)
    return PhasePlan(
        duration_s=_interleave([burn[n] for n in stages], (tc1, tc2), final),
        thrust_kN=_interleave([thrust[n] for n in stages], (zero, zero), zero),
        mdot_kgs=_interleave([design.mdot_kgs[n] for n in stages], (zero, zero), zero),
        drop_kg=_interleave([vehicle.structure_kg[n] for n in stages], (zero, zero), zero),
    )


class PhaseTriggers(eqx.Module):
    """The ignition triggers of a guided flight, per phase, each of shape (6,) in the order of
    PHASES (docs/model.md, "Ignition triggers"). A phase whose `code` is not 0 (a coast before
    an ignition, `model.TRIGGERS`) lasts until its trigger's margin falls to zero, at most
    `max_coast_s`; the `final` phase lasts until t_final; every other phase keeps the plan's
    duration."""

    code: Int[Array, "6"]
    value: Float[Array, "6"]
    """The trigger's value in its margin's units (s, rad, km)."""
    max_coast_s: Float[Array, "6"]
    final: Bool[Array, "6"]


def phase_triggers(guidance: Guidance) -> PhaseTriggers:
    """The per-phase triggers of `guidance`'s two ignitions (coast 1 ends at stage 2's, coast 2
    at stage 3's)."""
    zero = jnp.zeros(())
    ignitions = (guidance.ignition2, guidance.ignition3)
    # A batch driver may carry the code as a float leaf: it is an exact small integer.
    code = _interleave([jnp.zeros((), jnp.int32)] * 3,
                       [jnp.asarray(i.code).astype(jnp.int32) for i in ignitions],
                       jnp.zeros((), jnp.int32))
    value = _interleave([zero] * 3, [i.margin_value() for i in ignitions], zero)
    cap = _interleave([zero] * 3, [i.max_coast_s for i in ignitions], zero)
    final = jnp.arange(N_PHASES) == N_PHASES - 1
    return PhaseTriggers(code=code, value=value, max_coast_s=cap, final=final)


def entry_duration(duration_s, triggers: PhaseTriggers, state_rvh, t_s, scenario: Scenario):
    """The duration (s) of a guided flight's phase entered at time t_s from the inertial state
    state_rvh = (r km, v_r km/s, v_h km/s) (`Form.radial_horizontal`); elementwise, so a (6,)
    plan and triggers give every phase's duration were it entered there (a phase of zero length
    ends where it starts, so the next one is entered at the same state).

    A triggered coast lasts max_coast_s (its solve stops at the trigger), or 0 when its margin
    is already ≤ 0; the final coast lasts until t_final; other phases keep `duration_s`."""
    margin = trigger_margin(triggers.code, triggers.value, *state_rvh, scenario.mu_km3_s2)
    coast = jnp.where(margin > 0, triggers.max_coast_s, 0.0)
    final = jnp.maximum(scenario.t_final_s - t_s, 0.0)
    return jnp.where(triggers.code > 0, coast, jnp.where(triggers.final, final, duration_s))


def drop_structure(mass_kg, drop_kg, dropped):
    """The mass after the end of a phase: its `drop_kg` (the stage structure at burnout) removed
    where `dropped` (never after an impact or a failure, whose state stays frozen)."""
    return mass_kg - jnp.where(dropped, drop_kg, 0.0)


def inputs_finite(*trees) -> Array:
    """True when every inexact array leaf of `trees` is finite (per member under vmap)."""
    ok = jnp.array(True)
    for leaf in jax.tree_util.tree_leaves(trees):
        if isinstance(leaf, float) or (hasattr(leaf, "dtype")
                                       and jnp.issubdtype(leaf.dtype, jnp.inexact)):
            ok = ok & jnp.all(jnp.isfinite(leaf))
    return ok


def liftoff_thrust_to_weight(design: Design, vehicle: Vehicle) -> Float[Array, "..."]:
    """Stage-1 thrust over liftoff weight (dimensionless); below 1 the vehicle cannot rise."""
    thrust = design.mdot_kgs[..., 0] * G0_KMS2 * design.isp_s[..., 0]
    return thrust / (vehicle.liftoff_mass_kg * MU_KM3_S2 / R_EARTH_KM**2)
