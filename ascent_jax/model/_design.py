"""The continuous design: each stage's motor (Isp, mass flow) and the two coasts
(docs/model.md, "Motor catalogue" and "Design")."""

import equinox as eqx
from jaxtyping import Array, ArrayLike, Float

from .._util import (
    as_float_array,
    check_batch_shapes,
    check_shape,
    is_concrete,
    numeric_repr,
)
from ._parameters import check_field

__all__ = ["Design"]


class Design(eqx.Module):
    """The continuous design: motors and coasts. Any leading batch shape.

    isp_s: specific impulse of each stage's motor, s, shape (..., 3).
    mdot_kgs: mass flow of each stage's motor, kg/s, shape (..., 3).
    coast_s: (t_c1, t_c2), the coasts after stage-1 and stage-2 burnout, s, shape (..., 2).
    motors: None (every stage burns at constant thrust, Isp and ṁ above), or one entry per
        stage: None for a constant-thrust stage, or a `MotorTable` (a thrust curve or a grain,
        or any motor with a `table()`, converted) that the stage burns instead, with its own
        propellant mass (docs/model.md, "Motors in flight"). A table stage's Isp and ṁ are
        then its averages, for reports only (`Design.from_motors` sets them).
    """

    isp_s: Float[Array, "... 3"]
    mdot_kgs: Float[Array, "... 3"]
    coast_s: Float[Array, "... 2"]
    motors: tuple | None = None

    def __repr__(self) -> str:
        return numeric_repr(self)

    def __init__(self, isp_s: ArrayLike, mdot_kgs: ArrayLike, coast_s: ArrayLike = (0.0, 0.0),
                 motors=None):
        self.isp_s = as_float_array("isp_s", isp_s)
        self.mdot_kgs = as_float_array("mdot_kgs", mdot_kgs)
        self.coast_s = as_float_array("coast_s", coast_s)
        self.motors = _motor_tables(motors)

    def __check_init__(self):
        check_shape("isp_s", self.isp_s, (3,))
        check_shape("mdot_kgs", self.mdot_kgs, (3,))
        check_shape("coast_s", self.coast_s, (2,))
        check_batch_shapes(dict(isp_s=(self.isp_s, 1), mdot_kgs=(self.mdot_kgs, 1),
                                coast_s=(self.coast_s, 1)))
        if not is_concrete(self):
            return
        for field in ("isp_s", "mdot_kgs", "coast_s"):
            check_field(field, getattr(self, field))

    @property
    def has_tables(self) -> bool:
        """True when a stage burns a MotorTable rather than at constant thrust."""
        return self.motors is not None

    @classmethod
    def from_motors(cls, motors, coast1_s: float = 0.0, coast2_s: float = 0.0,
                    catalogue=None) -> "Design":
        """The design that flies `motors`, one per stage: a catalogue code (e.g. "1D"), or a
        motor (`ThrustCurve`, `GrainMotor`, `MotorTable`, ...). A motor stage's Isp and ṁ
        are its averages: total impulse over (propellant burnt · g0), and that propellant over
        the burn time."""
        from ._catalogue import load_catalogue
        from .motors import G0_MS2, expended_mass, total_impulse

        motors = tuple(motors)
        if len(motors) != 3:
            raise ValueError(f"motors has {len(motors)} entries; expected 3 (one per stage)")
        catalogue = load_catalogue() if catalogue is None else catalogue
        codes = [m if isinstance(m, str) else None for m in motors]
        if all(c is not None for c in codes):
            return cls.from_catalogue(codes, coast1_s, coast2_s, catalogue)
        isp, mdot, tables = [], [], []
        for stage, motor in enumerate(motors, start=1):
            if isinstance(motor, str):
                entry = _catalogue_motor(catalogue, motor, stage)
                isp.append(entry.isp_s)
                mdot.append(entry.mdot_kgs)
                tables.append(None)
                continue
            table = _as_table(motor, f"motors[{stage - 1}]")
            burnt = expended_mass(table)
            isp.append(total_impulse(table) / (burnt * G0_MS2))
            mdot.append(burnt / table.burn_time_s)
            tables.append(table)
        import jax.numpy as jnp

        return cls(isp_s=jnp.stack([jnp.asarray(v, dtype=float) for v in isp]),
                   mdot_kgs=jnp.stack([jnp.asarray(v, dtype=float) for v in mdot]),
                   coast_s=[coast1_s, coast2_s], motors=tables)

    @classmethod
    def from_catalogue(
        cls,
        codes,
        coast1_s: float = 0.0,
        coast2_s: float = 0.0,
        catalogue=None,
    ) -> "Design":
        """The design that flies catalogue motors `codes` (one per stage, e.g. ("1D","2B","3C"))."""
        from ._catalogue import load_catalogue

        catalogue = load_catalogue() if catalogue is None else catalogue
        codes = tuple(codes)
        if len(codes) != 3:
            raise ValueError(f"motors = {list(codes)} has {len(codes)} codes; expected 3 "
                             "(one per stage)")
        motors = [_catalogue_motor(catalogue, code, stage)
                  for stage, code in enumerate(codes, start=1)]
        return cls(
            isp_s=[m.isp_s for m in motors],
            mdot_kgs=[m.mdot_kgs for m in motors],
            coast_s=[coast1_s, coast2_s],
        )


def _catalogue_motor(catalogue, code, stage):
    """The catalogue's motor `code`, which must be a stage-`stage` motor."""
    motor = catalogue[code]
    if motor.stage != stage:
        raise ValueError(f"motors[{stage - 1}] = {code!r} is a stage-{motor.stage} motor; stage "
                         f"{stage} takes one of {[m.code for m in catalogue.stage(stage)]}")
    return motor


def _as_table(motor, field):
    from .motors import MotorTable

    if isinstance(motor, MotorTable):
        return motor
    make = getattr(motor, "table", None)
    if not callable(make):
        raise ValueError(f"{field} = {type(motor).__name__} is not a motor: expected a "
                         "catalogue code, a MotorTable or a motor with a table() (ThrustCurve, "
                         "GrainMotor, ConstantMotor)")
    return make()


def _motor_tables(motors):
    """Design.motors normalised: None, or a tuple of three (MotorTable | None), not all None."""
    if motors is None:
        return None
    motors = tuple(motors)
    if len(motors) != 3:
        raise ValueError(f"motors has {len(motors)} entries; expected 3 (one per stage, None "
                         "for a constant-thrust stage)")
    tables = tuple(None if m is None else _as_table(m, f"motors[{i}]")
                   for i, m in enumerate(motors))
    return None if all(t is None for t in tables) else tables


def require_constant_thrust(design, where: str) -> None:
    """ValueError where `design` has motor-table stages: `where` (a function of the batched
    engine, the design optimisers or calibration) flies constant-thrust stages only."""
    if getattr(design, "motors", None) is not None:
        raise ValueError(f"design.motors: {where} flies constant-thrust stages only; a design "
                         "with thrust-curve or grain stages flies with `fly` (docs/model.md, "
                         "\"Motors in flight\")")
