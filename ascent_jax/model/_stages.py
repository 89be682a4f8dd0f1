"""A vehicle of 1 to 6 serial stages, each with zero or more groups of strap-on boosters
(docs/model.md, "Planet and staged vehicles").

A stage or a booster has a propellant and a structure mass and a constant-thrust engine, given
by any two of thrust T (kN), specific impulse Isp (s), mass flow ṁ (kg/s) and burn time τ (s),
with T = ṁ Isp g0 and τ = m_p/ṁ. A stage burns from its ignition to its burnout, or, with
`cutoff="free"`, to a cutoff time that is a design value (at most its burnout); a stage after
the first may coast before its ignition. A booster group ignites a fixed time after its stage
and drops its structure at its burnout, which must come no later than the stage's end.

These objects are data: plain numbers, checked at construction. The order of events they imply
(which engine burns in which phase) is fixed by them; the values a design varies, the coasts
and the free cutoffs, are traced (see `flight.staged_plan`).
"""

import math

import equinox as eqx

from ._constants import G0_KMS2, G0_MS2
from ._parameters import MAX_STAGES, check_field
from .motors import MotorTable, expended_mass, total_impulse

__all__ = ["MAX_STAGES", "BoosterGroup", "Engine", "Stage", "StagedVehicle"]


def _number(field: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{field} = {value!r} is not a number") from None
    return float(value)


class Engine(eqx.Module):
    """A constant-thrust engine burning `propellant_kg`: thrust_kN, isp_s, mdot_kgs and burn_s
    (kN, s, kg/s, s), resolved from any two of them (T = ṁ Isp g0, τ = m_p/ṁ)."""

    thrust_kN: float = eqx.field(static=True)
    isp_s: float = eqx.field(static=True)
    mdot_kgs: float = eqx.field(static=True)
    burn_s: float = eqx.field(static=True)

    @classmethod
    def of_table(cls, table: MotorTable) -> "Engine":
        """The averages of a motor that really burns: its burn time, the propellant it burns
        over it, and its vacuum total impulse over that propellant."""
        burn = float(table.t_s[-1] - table.t_s[0])
        burnt = float(expended_mass(table))
        impulse_Ns = float(total_impulse(table))
        return cls(thrust_kN=impulse_Ns / burn / 1e3, isp_s=impulse_Ns / (burnt * G0_MS2),
                   mdot_kgs=burnt / burn, burn_s=burn)

    @classmethod
    def resolve(cls, where: str, propellant_kg: float, *, thrust_kN=None, isp_s=None,
                mdot_kgs=None, burn_s=None) -> "Engine":
        """The engine of a stage or booster called `where` from two of its four numbers;
        ValueError naming the fields unless exactly two are given."""
        given = {name: _number(f"{where}.{name}", value) for name, value in
                 dict(thrust_kN=thrust_kN, isp_s=isp_s, mdot_kgs=mdot_kgs,
                      burn_s=burn_s).items() if value is not None}
        if len(given) != 2:
            raise ValueError(f"{where} gives {sorted(given) or 'no engine'}; give exactly two of "
                             "thrust_kN, isp_s, mdot_kgs and burn_s (e.g. isp_s with mdot_kgs "
                             "or thrust_kN)")
        for name, value in given.items():
            check_field({"isp_s": "isp1_s", "mdot_kgs": "mdot1_kgs"}.get(name, name), value,
                        f"{where}.{name}")
        mdot = given.get("mdot_kgs")
        if mdot is None:
            if "burn_s" in given:
                mdot = propellant_kg / given["burn_s"]
            else:
                mdot = given["thrust_kN"] / (given["isp_s"] * G0_KMS2)
        isp = given.get("isp_s")
        if isp is None:
            thrust = given.get("thrust_kN")
            if thrust is None:
                raise ValueError(f"{where} gives mdot_kgs and burn_s, which fix the same "
                                 "thing; give thrust_kN or isp_s with one of them")
            isp = thrust / (mdot * G0_KMS2)
        thrust = mdot * isp * G0_KMS2 if "thrust_kN" not in given else given["thrust_kN"]
        burn = propellant_kg / mdot
        if "burn_s" in given and not math.isclose(burn, given["burn_s"], rel_tol=1e-12):
            raise ValueError(f"{where}.burn_s = {given['burn_s']:g} disagrees with "
                             f"propellant_kg/mdot_kgs = {burn:g} s")
        return cls(thrust_kN=float(thrust), isp_s=float(isp), mdot_kgs=float(mdot),
                   burn_s=float(burn))


class BoosterGroup(eqx.Module):
    """`count` identical strap-on boosters that ignite together `ignition_s` after their
    stage's ignition and burn out together; each has `propellant_kg` and `structure_kg` and an
    engine given by two of thrust_kN, isp_s, mdot_kgs, burn_s. Their structure is dropped at
    their burnout."""

    count: int = eqx.field(static=True)
    propellant_kg: float = eqx.field(static=True)
    structure_kg: float = eqx.field(static=True)
    engine: Engine
    ignition_s: float = eqx.field(static=True, default=0.0)

    def __init__(self, count, propellant_kg, structure_kg, *, thrust_kN=None, isp_s=None,
                 mdot_kgs=None, burn_s=None, ignition_s=0.0, where="booster"):
        if isinstance(count, bool) or not isinstance(count, int):
            raise ValueError(f"{where}.count = {count!r} is not a whole number; valid range "
                             "[1, 64]")
        check_field("count", count, f"{where}.count")
        self.count = count
        self.propellant_kg = _number(f"{where}.propellant_kg", propellant_kg)
        self.structure_kg = _number(f"{where}.structure_kg", structure_kg)
        check_field("propellant_kg", self.propellant_kg, f"{where}.propellant_kg")
        check_field("structure_kg", self.structure_kg, f"{where}.structure_kg")
        self.ignition_s = _number(f"{where}.ignition_s", ignition_s)
        check_field("ignition_s", self.ignition_s, f"{where}.ignition_s")
        self.engine = Engine.resolve(where, self.propellant_kg, thrust_kN=thrust_kN,
                                     isp_s=isp_s, mdot_kgs=mdot_kgs, burn_s=burn_s)

    @property
    def burnout_s(self) -> float:
        """The group's burnout, s after its stage's ignition."""
        return self.ignition_s + self.engine.burn_s

    @property
    def mass_kg(self) -> float:
        """The group's mass at ignition, kg."""
        return self.count * (self.propellant_kg + self.structure_kg)


class Stage(eqx.Module):
    """One stage: `propellant_kg`, `structure_kg`, an engine given by two of thrust_kN, isp_s,
    mdot_kgs and burn_s, or a `motor` (a `MotorTable`: a thrust curve or a grain that really
    burns; its propellant is the stage's, and its thrust and mass flow follow the table), a
    `cutoff` ("burnout", or "free": the burn ends at a design time, at
    most the burnout, and the unburnt propellant stays on board), `coast_before_s` (s, the
    nominal coast before ignition; stage 1 has none) and its booster groups."""

    propellant_kg: float = eqx.field(static=True)
    structure_kg: float = eqx.field(static=True)
    engine: Engine
    cutoff: str = eqx.field(static=True, default="burnout")
    cutoff_s: float = eqx.field(static=True, default=0.0)
    coast_before_s: float = eqx.field(static=True, default=0.0)
    boosters: tuple[BoosterGroup, ...] = ()
    motor: MotorTable | None = None
    burnt_kg: float = eqx.field(static=True, default=0.0)
    """The propellant the stage burns to its burnout, kg: all of it, or what its motor table
    burns (a grain may leave a sliver)."""

    def __init__(self, propellant_kg, structure_kg, *, thrust_kN=None, isp_s=None,
                 mdot_kgs=None, burn_s=None, cutoff="burnout", cutoff_s=None,
                 coast_before_s=0.0, boosters=(), motor=None, where="stage"):
        self.structure_kg = _number(f"{where}.structure_kg", structure_kg)
        check_field("structure_kg", self.structure_kg, f"{where}.structure_kg")
        self.motor = motor
        if motor is not None:
            self._take_motor(motor, propellant_kg, cutoff, where,
                             dict(thrust_kN=thrust_kN, isp_s=isp_s, mdot_kgs=mdot_kgs,
                                  burn_s=burn_s))
        else:
            self.propellant_kg = _number(f"{where}.propellant_kg", propellant_kg)
            check_field("propellant_kg", self.propellant_kg, f"{where}.propellant_kg")
            self.engine = Engine.resolve(where, self.propellant_kg, thrust_kN=thrust_kN,
                                         isp_s=isp_s, mdot_kgs=mdot_kgs, burn_s=burn_s)
        self.burnt_kg = (self.propellant_kg if motor is None
                         else float(expended_mass(motor)))
        if cutoff not in ("burnout", "free"):
            raise ValueError(f"{where}.cutoff = {cutoff!r} is not one of ('burnout', 'free')")
        self.cutoff = cutoff
        if cutoff == "burnout" and cutoff_s is not None:
            raise ValueError(f"{where}.cutoff_s = {cutoff_s!r} needs cutoff = 'free'")
        self.cutoff_s = (self.engine.burn_s if cutoff_s is None
                         else _number(f"{where}.cutoff_s", cutoff_s))
        check_field("cutoff_s", self.cutoff_s, f"{where}.cutoff_s")
        if self.cutoff_s > self.engine.burn_s * (1 + 1e-12):
            raise ValueError(f"{where}.cutoff_s = {self.cutoff_s:g} is outside the valid range "
                             f"(0, {self.engine.burn_s:g}]: the propellant lasts "
                             f"{self.engine.burn_s:g} s")
        self.coast_before_s = _number(f"{where}.coast_before_s", coast_before_s)
        check_field("coast_before_s", self.coast_before_s, f"{where}.coast_before_s")
        self.boosters = tuple(boosters)
        for j, group in enumerate(self.boosters):
            if not isinstance(group, BoosterGroup):
                raise ValueError(f"{where}.boosters[{j}] = {group!r} is not a BoosterGroup")
            end = self.cutoff_s
            if group.burnout_s > end * (1 + 1e-12) or (cutoff == "free"
                                                       and group.burnout_s >= end):
                raise ValueError(f"{where}.boosters[{j}] burns out at {group.burnout_s:g} s, "
                                 f"after its stage's end at {end:g} s; valid range of its "
                                 f"burnout: (0, {end:g}] s after the stage's ignition")

    def _take_motor(self, motor, propellant_kg, cutoff, where, engine_keys):
        if not isinstance(motor, MotorTable):
            raise ValueError(f"{where}.motor = {type(motor).__name__} is not a MotorTable (a "
                             "motor's .table(), e.g. of model.motors.load_motor(path))")
        given = sorted(k for k, v in engine_keys.items() if v is not None)
        if given:
            raise ValueError(f"{where} gives {given} and a motor; the motor's table sets the "
                             "engine: give one or the other")
        if cutoff == "free":
            raise ValueError(f"{where}.cutoff = 'free' needs a liquid engine; a motor table is "
                             "a solid motor, which burns to depletion")
        loaded = float(motor.propellant_kg)
        if propellant_kg is not None and not math.isclose(_number(
                f"{where}.propellant_kg", propellant_kg), loaded, rel_tol=1e-9):
            raise ValueError(f"{where}.propellant_kg = {propellant_kg:g} disagrees with its "
                             f"motor's {loaded:g} kg; leave it out to take the motor's")
        self.propellant_kg = loaded
        check_field("propellant_kg", self.propellant_kg, f"{where}.propellant_kg")
        self.engine = Engine.of_table(motor)

    @property
    def mass_kg(self) -> float:
        """The stage's mass at liftoff with its boosters, kg."""
        return self.propellant_kg + self.structure_kg + sum(g.mass_kg for g in self.boosters)

    @property
    def earliest_cutoff_s(self) -> float:
        """A free cutoff comes no earlier than this, s after ignition: the last booster
        event (0 without boosters)."""
        return max([0.0, *(g.burnout_s for g in self.boosters)])


class StagedVehicle(eqx.Module):
    """`stages`, bottom first (1 to 6), a payload (kg, > 0) and the aerodynamics of the whole
    vehicle: reference area S (m²) and drag coefficient C_D."""

    stages: tuple[Stage, ...]
    payload_kg: float = eqx.field(static=True)
    reference_area_m2: float = eqx.field(static=True, default=1.0)
    drag_coefficient: float = eqx.field(static=True, default=0.5)

    def __init__(self, stages, payload_kg, *, reference_area_m2=1.0, drag_coefficient=0.5):
        self.stages = tuple(stages)
        if not 1 <= len(self.stages) <= MAX_STAGES:
            raise ValueError(f"stages has {len(self.stages)} stages; valid range "
                             f"[1, {MAX_STAGES}]")
        for k, stage in enumerate(self.stages):
            if not isinstance(stage, Stage):
                raise ValueError(f"stage[{k + 1}] = {stage!r} is not a Stage")
        if self.stages[0].coast_before_s != 0.0:
            raise ValueError(f"stage[1].coast_before_s = {self.stages[0].coast_before_s:g}; "
                             "stage 1 ignites at liftoff, valid range [0, 0]")
        self.payload_kg = _number("payload_kg", payload_kg)
        check_field("payload_kg", self.payload_kg)
        self.reference_area_m2 = _number("reference_area_m2", reference_area_m2)
        check_field("reference_area_m2", self.reference_area_m2)
        self.drag_coefficient = _number("drag_coefficient", drag_coefficient)
        check_field("drag_coefficient", self.drag_coefficient)

    @property
    def n_stages(self) -> int:
        return len(self.stages)

    @property
    def liftoff_mass_kg(self) -> float:
        """Payload plus every stage and booster, kg."""
        return self.payload_kg + sum(s.mass_kg for s in self.stages)
