"""The phase plan of a staged vehicle (docs/model.md, "Planet and staged vehicles"): every
ignition, booster burnout and stage end bounds a phase.

The order of the events is fixed by the vehicle's numbers. Within a stage the booster events
come at fixed offsets from its ignition; what a design varies moves whole blocks:
- the coast before stage k (k ≥ 2) is a phase of its own, present when the vehicle's nominal
  coast is positive, whose duration is the design's value;
- a free cutoff sets the length of the stage's last phase (after its last booster event), and
  the unburnt propellant it leaves, which is dropped with the structure unless the stage is the
  last.

So each phase's duration and the mass dropped at its end are affine in the design's free
values x = (coasts, cutoffs): duration = base + A x, drop = base + B x, with A and B fixed
matrices. Every driver of a staged flight reads its phases from `StagedPlan`.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..model import StagedVehicle
from ..model.motors import MotorTable
from ._phases import padded_table

__all__ = ["StagedPlan", "staged_plan"]


@dataclasses.dataclass(frozen=True, eq=False)
class StagedPlan:
    """The phases of a `StagedVehicle`, in flight order (P of them).

    thrust_kN, mdot_kgs: (P,) the sums over the engines burning in each phase.
    stage: (P,) the 1-based stage each phase belongs to (a coast: the stage that burnt before
        it, as in the study's `PHASE_STAGE`).
    coast: (P,) True for a coast.
    duration_base_s, duration_map: duration = base + map @ x, (P,) and (P, F).
    drop_base_kg, drop_map: the mass dropped at the end of each phase, likewise.
    x_nominal: (F,) the vehicle's own coasts and cutoffs; x_lower, x_upper: (F,) their range.
    names: (F,) what each free value is ("coast_before_s[2]", "cutoff_s[3]").

    Plain data (NumPy), fixed by the vehicle: never traced.
    """

    thrust_kN: np.ndarray
    mdot_kgs: np.ndarray
    stage: tuple[int, ...]
    coast: tuple[bool, ...]
    duration_base_s: np.ndarray
    duration_map: np.ndarray
    drop_base_kg: np.ndarray
    drop_map: np.ndarray
    x_nominal: np.ndarray
    x_lower: np.ndarray
    x_upper: np.ndarray
    names: tuple[str, ...]
    liftoff_mass_kg: float
    tables: object = None
    """Where a stage flies a motor table: each phase's `MotorTable` stacked (fields (P, K)), the
    burning stage's in its phases and a zero table elsewhere; thrust_kN and mdot_kgs then hold
    the rest (constant engines). None: every engine has constant thrust."""
    table_offset_s: np.ndarray | None = None
    """(P,) each phase's start after its stage's ignition: where in its table it begins."""
    motor_burnt_kg: float = 0.0
    """The propellant the motor tables burn in all, kg."""

    @property
    def n_phases(self) -> int:
        return len(self.stage)

    def durations_s(self, x: Float[Array, "..."]) -> Float[Array, "..."]:
        """Each phase's duration (s) for the free values x (clamped into their range)."""
        return jnp.asarray(self.duration_base_s) + jnp.asarray(self.duration_map) @ self.clamp(x)

    def drops_kg(self, x: Float[Array, "..."]) -> Float[Array, "..."]:
        """The mass (kg) dropped at the end of each phase for the free values x."""
        return jnp.asarray(self.drop_base_kg) + jnp.asarray(self.drop_map) @ self.clamp(x)

    def final_mass_kg(self, x: Float[Array, "..."]) -> Float[Array, ""]:
        """The mass at the end of the flight (kg) for the free values x: the liftoff mass less
        every phase's propellant and every drop before the last phase's end. Exact: with
        constant-thrust engines the mass history does not depend on the path."""
        tau = self.durations_s(x)
        drops = self.drops_kg(x)[:-1]
        return (self.liftoff_mass_kg - self.motor_burnt_kg
                - jnp.sum(jnp.asarray(self.mdot_kgs) * tau) - jnp.sum(drops))

    def clamp(self, x):
        x = jnp.asarray(x, dtype=float).reshape(len(self.names))
        return jnp.clip(x, self.x_lower, self.x_upper)

    def free_values(self, **given) -> np.ndarray:
        """x with the nominal values, and those named in `given` (coast_before_s={2: 30.0},
        cutoff_s={2: 600.0}, 1-based stages) replaced."""
        x = self.x_nominal.copy()
        for kind, values in given.items():
            for k, value in values.items():
                name = f"{kind}[{k}]"
                if name not in self.names:
                    raise ValueError(f"{name} is not a free value of this vehicle; its free "
                                     f"values are {list(self.names) or 'none'}")
                x[self.names.index(name)] = value
        return x


def _burn_segments(stage):
    """The stage's burn phases: (start, end, thrust, mdot, drop at end) with times after its
    ignition, the last ending at its (nominal) cutoff, drop excluding the stage's own."""
    events = {0.0}
    for g in stage.boosters:
        events |= {g.ignition_s, g.burnout_s}
    end = stage.cutoff_s
    # A free cutoff moves only the last phase, so every booster event bounds a phase before it.
    times = sorted(t for t in events if t < end or stage.cutoff == "free") + [end]
    out = []
    for t0, t1 in zip(times[:-1], times[1:], strict=True):
        mid = 0.5 * (t0 + t1)
        active = [g for g in stage.boosters if g.ignition_s <= mid < g.burnout_s]
        # A motor table's own thrust and flow are added in flight (`StagedPlan.tables`).
        core = stage.motor is None
        thrust = core * stage.engine.thrust_kN + sum(g.count * g.engine.thrust_kN
                                                     for g in active)
        mdot = core * stage.engine.mdot_kgs + sum(g.count * g.engine.mdot_kgs for g in active)
        drop = sum(g.count * g.structure_kg for g in stage.boosters
                   if abs(g.burnout_s - t1) <= 1e-12 * max(1.0, t1))
        out.append((t0, t1, thrust, mdot, drop))
    return out


def staged_plan(vehicle: StagedVehicle) -> StagedPlan:
    """The phase plan of `vehicle` (see the module docstring)."""
    names, nominal, lower, upper = [], [], [], []
    rows = []  # (stage, coast, thrust, mdot, base duration, {free: coef}, base drop, {free: coef})
    motors = []  # (the phase's motor table or None, its start after the stage's ignition)
    n = vehicle.n_stages
    for k, stage in enumerate(vehicle.stages, start=1):
        if k > 1 and stage.coast_before_s > 0.0:
            names.append(f"coast_before_s[{k}]")
            nominal.append(stage.coast_before_s)
            lower.append(0.0)
            upper.append(np.inf)
            rows.append((k - 1, True, 0.0, 0.0, 0.0, {len(names) - 1: 1.0}, 0.0, {}))
            motors.append((None, 0.0))
        segments = _burn_segments(stage)
        free = None
        if stage.cutoff == "free":
            names.append(f"cutoff_s[{k}]")
            nominal.append(stage.cutoff_s)
            lower.append(max(stage.earliest_cutoff_s, segments[-1][0]))
            upper.append(stage.engine.burn_s)
            free = len(names) - 1
        for j, (t0, t1, thrust, mdot, drop) in enumerate(segments):
            last = j == len(segments) - 1
            duration, duration_map = t1 - t0, {}
            drop_map = {}
            if last:
                unburnt = stage.propellant_kg - stage.engine.mdot_kgs * stage.cutoff_s
                if k < n:
                    drop += stage.structure_kg + unburnt
                if free is not None:
                    duration, duration_map = -t0, {free: 1.0}
                    if k < n:
                        drop -= unburnt - stage.propellant_kg
                        drop_map = {free: -stage.engine.mdot_kgs}
            rows.append((k, False, thrust, mdot, duration, duration_map, drop, drop_map))
            motors.append((stage.motor, t0))
    f = len(names)

    def matrix(index):
        out = np.zeros((len(rows), f))
        for p, row in enumerate(rows):
            for i, c in row[index].items():
                out[p, i] = c
        return out

    return StagedPlan(
        thrust_kN=np.array([r[2] for r in rows]), mdot_kgs=np.array([r[3] for r in rows]),
        stage=tuple(r[0] for r in rows), coast=tuple(r[1] for r in rows),
        duration_base_s=np.array([r[4] for r in rows]), duration_map=matrix(5),
        drop_base_kg=np.array([r[6] for r in rows]), drop_map=matrix(7),
        x_nominal=np.array(nominal, dtype=float), x_lower=np.array(lower, dtype=float),
        x_upper=np.array(upper, dtype=float), names=tuple(names),
        liftoff_mass_kg=vehicle.liftoff_mass_kg, **_tables(motors, vehicle))


def _tables(motors, vehicle) -> dict:
    """The plan's motor-table fields (see StagedPlan.tables), empty without a motor."""
    if all(table is None for table, _ in motors):
        return {}
    zero = MotorTable(np.array([0.0, 1.0]), np.zeros(2), np.zeros(2), np.zeros(2), 0.0, 0.0)
    each = [zero if table is None else table for table, _ in motors]
    k = max(t.t_s.shape[-1] for t in each)
    tables = jax.tree.map(lambda *a: jnp.stack(a), *[padded_table(t, k) for t in each])
    return dict(tables=tables, table_offset_s=np.array([t0 for _, t0 in motors]),
                motor_burnt_kg=sum(s.burnt_kg for s in vehicle.stages if s.motor is not None))
