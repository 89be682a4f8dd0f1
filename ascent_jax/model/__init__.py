"""The physics of the model (docs/model.md): constants, atmosphere, vehicle, motor catalogue,
the state, design and scenario of a flight, the one set of equations of motion, orbits, the
target orbit and its reach criterion, and the one registry of named parameters.

Everything here is pure: functions of arrays, usable inside jit, vmap and grad.
"""

from ._atmosphere import ExponentialAtmosphere as ExponentialAtmosphere
from ._atmosphere import FunctionAtmosphere as FunctionAtmosphere
from ._atmosphere import USStandardAtmosphere1976 as USStandardAtmosphere1976
from ._atmosphere import ambient_pressure_Pa as ambient_pressure_Pa
from ._attitude import Attitude as Attitude
from ._attitude import attitude_angles_rad as attitude_angles_rad
from ._attitude import attitude_of as attitude_of
from ._attitude import local_basis as local_basis
from ._attitude import thrust_direction as thrust_direction
from ._catalogue import ISP_RANGE_S as ISP_RANGE_S
from ._catalogue import Catalogue as Catalogue
from ._catalogue import Motor as Motor
from ._catalogue import UnknownMotorError as UnknownMotorError
from ._catalogue import load_catalogue as load_catalogue
from ._constants import G0_KMS2 as G0_KMS2
from ._constants import G0_MS2 as G0_MS2
from ._constants import MU_KM3_S2 as MU_KM3_S2
from ._constants import OMEGA_EARTH_RAD_S as OMEGA_EARTH_RAD_S
from ._constants import P0_PA as P0_PA
from ._constants import R_EARTH_KM as R_EARTH_KM
from ._cycles import CycleSteering as CycleSteering
from ._design import Design as Design
from ._design import require_constant_thrust as require_constant_thrust
from ._dynamics import V_FLOOR_KMS as V_FLOOR_KMS
from ._dynamics import air_velocity as air_velocity
from ._dynamics import cartesian_equations_of_motion as cartesian_equations_of_motion
from ._dynamics import cartesian_phase_vector_field as cartesian_phase_vector_field
from ._dynamics import density_kgm3 as density_kgm3
from ._dynamics import drag_kN as drag_kN
from ._dynamics import dynamic_pressure_kPa as dynamic_pressure_kPa
from ._dynamics import dynamic_pressure_of_density_kPa as dynamic_pressure_of_density_kPa
from ._dynamics import equations_of_motion as equations_of_motion
from ._dynamics import gravity as gravity
from ._dynamics import inertial_equations_of_motion as inertial_equations_of_motion
from ._dynamics import inertial_loads as inertial_loads
from ._dynamics import phase_thrust as phase_thrust
from ._dynamics import phase_vector_field as phase_vector_field
from ._dynamics import polar_equations_of_motion as polar_equations_of_motion
from ._dynamics import specific_forces as specific_forces
from ._dynamics import steered_forces as steered_forces
from ._dynamics import steering_angle as steering_angle
from ._frames import great_circle as great_circle
from ._frames import inclination_rad as inclination_rad
from ._guidance import STEERABLE_STAGES as STEERABLE_STAGES
from ._guidance import TRIGGERS as TRIGGERS
from ._guidance import Guidance as Guidance
from ._guidance import Ignition as Ignition
from ._guidance import trigger_margin as trigger_margin
from ._guidance_law import GUIDANCE_WEIGHT_RA as GUIDANCE_WEIGHT_RA
from ._guidance_law import burn_command as burn_command
from ._guidance_law import predict_burn as predict_burn
from ._guidance_law import predicted_apsides as predicted_apsides
from ._orbit import ClassicalElements as ClassicalElements
from ._orbit import Conic as Conic
from ._orbit import OrbitalElements as OrbitalElements
from ._orbit import classical_elements as classical_elements
from ._orbit import orbit_of as orbit_of
from ._orbit import orbital_elements as orbital_elements
from ._orbit import state_from_elements as state_from_elements
from ._parameters import FIELDS as FIELDS
from ._parameters import GRAIN_PARAMETERS as GRAIN_PARAMETERS
from ._parameters import PARAMETER_NAMES as PARAMETER_NAMES
from ._parameters import PARAMETERS as PARAMETERS
from ._parameters import STAGED_PARAMETERS as STAGED_PARAMETERS
from ._parameters import Parameter as Parameter
from ._parameters import check_field as check_field
from ._parameters import domain_of as domain_of
from ._parameters import nominal as nominal
from ._parameters import parameter as parameter
from ._parameters import set_values as set_values
from ._planet import EARTH as EARTH
from ._planet import LaunchSite as LaunchSite
from ._planet import Planet as Planet
from ._scenario import EQUATIONS as EQUATIONS
from ._scenario import Scenario as Scenario
from ._scenario import static_atmosphere as static_atmosphere
from ._stages import MAX_STAGES as MAX_STAGES
from ._stages import BoosterGroup as BoosterGroup
from ._stages import Engine as Engine
from ._stages import Stage as Stage
from ._stages import StagedVehicle as StagedVehicle
from ._state import State as State
from ._state import relative_velocity as relative_velocity
from ._status import Status as Status
from ._status import solve_status as solve_status
from ._status import status_name as status_name
from ._steering import MAX_STEERING_DEG as MAX_STEERING_DEG
from ._steering import Steering as Steering
from ._target import ELEMENT_NAMES as ELEMENT_NAMES
from ._target import ELEMENT_TOLERANCES as ELEMENT_TOLERANCES
from ._target import INJECTION as INJECTION
from ._target import REACH_RA_TOL_KM as REACH_RA_TOL_KM
from ._target import REACH_RP_MIN_KM as REACH_RP_MIN_KM
from ._target import TARGET as TARGET
from ._target import ElementTarget as ElementTarget
from ._target import OrbitTarget as OrbitTarget
from ._target import element_misses as element_misses
from ._target import element_tolerances as element_tolerances
from ._target import reached as reached
from ._target import reached_elements as reached_elements
from ._target import reached_target as reached_target
from ._vehicle import PAYLOAD_READINGS as PAYLOAD_READINGS
from ._vehicle import RATIO_RANGES as RATIO_RANGES
from ._vehicle import MassRatioWarning as MassRatioWarning
from ._vehicle import StageRatios as StageRatios
from ._vehicle import Vehicle as Vehicle

__all__ = [
    "EARTH", "ELEMENT_NAMES", "ELEMENT_TOLERANCES", "EQUATIONS", "FIELDS", "G0_KMS2", "G0_MS2",
    "GRAIN_PARAMETERS", "GUIDANCE_WEIGHT_RA", "INJECTION", "ISP_RANGE_S", "MAX_STAGES",
    "MAX_STEERING_DEG", "MU_KM3_S2", "OMEGA_EARTH_RAD_S", "P0_PA", "PARAMETERS", "PARAMETER_NAMES",
    "PAYLOAD_READINGS", "RATIO_RANGES", "REACH_RA_TOL_KM", "REACH_RP_MIN_KM", "R_EARTH_KM",
    "STAGED_PARAMETERS", "STEERABLE_STAGES", "TARGET", "TRIGGERS", "V_FLOOR_KMS", "Attitude",
    "BoosterGroup", "Catalogue", "ClassicalElements", "Conic", "CycleSteering", "Design",
    "ElementTarget", "Engine", "ExponentialAtmosphere", "FunctionAtmosphere", "Guidance",
    "Ignition", "LaunchSite", "MassRatioWarning", "Motor", "OrbitTarget", "OrbitalElements",
    "Parameter", "Planet", "Scenario", "Stage", "StageRatios", "StagedVehicle", "State", "Status",
    "Steering", "USStandardAtmosphere1976", "UnknownMotorError", "Vehicle", "air_velocity",
    "ambient_pressure_Pa", "attitude_angles_rad", "attitude_of", "burn_command",
    "cartesian_equations_of_motion", "cartesian_phase_vector_field", "check_field",
    "classical_elements", "density_kgm3", "domain_of", "drag_kN", "dynamic_pressure_kPa",
    "dynamic_pressure_of_density_kPa", "element_misses", "element_tolerances",
    "equations_of_motion", "gravity", "great_circle", "inclination_rad",
    "inertial_equations_of_motion", "inertial_loads", "load_catalogue", "local_basis", "nominal",
    "orbit_of", "orbital_elements", "parameter", "phase_thrust", "phase_vector_field",
    "polar_equations_of_motion", "predict_burn", "predicted_apsides", "reached",
    "reached_elements", "reached_target", "relative_velocity", "require_constant_thrust",
    "set_values", "solve_status", "specific_forces", "state_from_elements", "static_atmosphere",
    "status_name", "steered_forces", "steering_angle", "thrust_direction", "trigger_margin",
]
