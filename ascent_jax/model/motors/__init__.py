"""Solid-motor models for the flight: thrust curves and grains by internal ballistics.

Every kind gives the same flight-ready `MotorTable` (knot times, thrust, mass flow, exit area,
pressure-thrust factor, propellant mass), flown with the pure functions `thrust_at`, `mdot_at`
(and `total_impulse`, `expended_mass`), usable inside jit, vmap and grad. Units: SI throughout
(m, kg, s, N, Pa, K; molar mass g/mol; a RASP header's diameter and length in mm).

Kinds:

- `ConstantMotor(isp_s, mdot_kgs, propellant_kg)`: today's catalogue motor.
- `ThrustCurve`: a table of thrust against time (`load_thrust_curve` reads RASP `.eng` and
  CSV, `to_eng_text` / `write_eng` write `.eng`); ṁ ∝ thrust.
- `GrainMotor`: grains (`BatesGrain`, `Tube`, `EndBurner`), a `Propellant` and a `Nozzle`,
  simulated by internal ballistics as openMotor does it (`simulate`: an ODE in web distance,
  differentiable; `simulate_fixed_step`: openMotor's own time-stepping). `load_ric` reads an
  openMotor `.ric` (`to_ric_text` / `write_ric` write one that openMotor loads),
  `load_grain_toml` the TOML format of `_toml`; `load_motor` reads any of
  the four file kinds.

Physically impossible motors are refused in one line naming the field: a thrust curve with no
thrust, or whose delivered Isp (total impulse / (propellant × g0)) would be above MAX_ISP_S
(1000 s, beyond any chemical propellant), at construction; a grain whose simulation delivers
more, or whose slag closes its throat, at `simulate` (docs/model.md, "Motors as they burn").

Out of scope: openMotor's fast-marching grains (Finocyl, star, C, D, X, moon burner, custom)
and its rod-and-tube and conical grains; erosive burning (openMotor does not model it either:
it only warns about the core mass flux); its warnings (port/throat ratio, mass flux, flow
separation).
"""

from ._ballistics import BallisticsResult, simulate, simulate_fixed_step
from ._checks import FieldError, MotorFileError
from ._constant import ConstantMotor
from ._constants import (
    G0_MS2,
    MAX_GRAIN_ENTRIES,
    MAX_ISP_S,
    MAX_RIC_BYTES,
    MAX_RIC_GRAINS,
    P_STANDARD_PA,
    R_UNIVERSAL,
)
from ._csv import parse_csv
from ._curve import ThrustCurve
from ._eng import parse_eng, to_eng_text, write_eng
from ._grain import BatesGrain, EndBurner, Tube
from ._load import MOTOR_FILE_KINDS, is_motor_file, load_motor, load_thrust_curve
from ._motor import GrainMotor
from ._nozzle import Nozzle, exit_pressure_ratio
from ._propellant import Propellant, burn_rate, chamber_pressure, characteristic_velocity
from ._ric import OPENMOTOR_RANGES, load_ric, parse_ric, ric_data, to_ric_text, write_ric
from ._table import KNOT_FIELDS, MotorTable, expended_mass, mdot_at, thrust_at, total_impulse
from ._toml import load_grain_toml, parse_grain_toml, to_toml_text

__all__ = [
    "G0_MS2", "KNOT_FIELDS", "MAX_GRAIN_ENTRIES", "MAX_ISP_S", "MAX_RIC_BYTES", "MAX_RIC_GRAINS",
    "MOTOR_FILE_KINDS", "OPENMOTOR_RANGES", "P_STANDARD_PA", "R_UNIVERSAL",
    "BallisticsResult", "BatesGrain", "ConstantMotor", "EndBurner", "FieldError", "GrainMotor",
    "MotorFileError", "MotorTable", "Nozzle", "Propellant", "ThrustCurve", "Tube", "burn_rate",
    "chamber_pressure", "characteristic_velocity", "exit_pressure_ratio", "expended_mass",
    "is_motor_file", "load_grain_toml", "load_motor", "load_ric", "load_thrust_curve",
    "mdot_at", "parse_csv", "parse_eng", "parse_grain_toml", "parse_ric", "ric_data", "simulate",
    "simulate_fixed_step", "thrust_at", "to_eng_text", "to_ric_text", "to_toml_text",
    "total_impulse", "write_eng", "write_ric",
]
