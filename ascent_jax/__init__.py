"""ascent_jax: differentiable, batched ascent simulation and design of small solid launchers.

Importing the package enables float64 in JAX: the orbit tests need 1e-10 relative accuracy,
which float32 cannot give.
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from ._records import package_version as _package_version

__version__ = _package_version()

from ._constants import G0_KMS2 as G0_KMS2
from ._constants import MU_KM3_S2 as MU_KM3_S2
from ._constants import R_EARTH_KM as R_EARTH_KM
from ._atmosphere import ExponentialAtmosphere as ExponentialAtmosphere
from ._atmosphere import USStandardAtmosphere1976 as USStandardAtmosphere1976
from ._catalogue import Catalogue as Catalogue
from ._catalogue import Motor as Motor
from ._catalogue import UnknownMotorError as UnknownMotorError
from ._catalogue import load_catalogue as load_catalogue
from ._flight import PHASES as PHASES
from ._flight import Design as Design
from ._flight import Flight as Flight
from ._flight import PhasePlan as PhasePlan
from ._flight import Scenario as Scenario
from ._flight import State as State
from ._flight import Status as Status
from ._flight import Trajectory as Trajectory
from ._dynamics import density_kgm3 as density_kgm3
from ._dynamics import drag_kN as drag_kN
from ._dynamics import equations_of_motion as equations_of_motion
from ._dynamics import polar_equations_of_motion as polar_equations_of_motion
from ._dynamics import specific_forces as specific_forces
from ._flight import fly as fly
from ._flight import liftoff_thrust_to_weight as liftoff_thrust_to_weight
from ._flight import phase_plan as phase_plan
from ._flight import status_name as status_name
from ._parameters import PARAMETER_NAMES as PARAMETER_NAMES
from ._parameters import PARAMETERS as PARAMETERS
from ._orbit import Conic as Conic
from ._orbit import OrbitalElements as OrbitalElements
from ._orbit import orbital_elements as orbital_elements
from ._orbit import state_from_elements as state_from_elements
from ._vehicle import RATIO_RANGES as RATIO_RANGES
from ._vehicle import MassRatioWarning as MassRatioWarning
from ._vehicle import StageRatios as StageRatios
from ._vehicle import Vehicle as Vehicle
from ._study import printed_sigma as printed_sigma
from ._study import study_table6 as study_table6
from ._study import StudyRow as StudyRow
from ._selection import STUDY_PICKS as STUDY_PICKS
from ._selection import SelectionResult as SelectionResult
from ._selection import select_motors as select_motors
from ._selection import trajectory_distance as trajectory_distance
from .batch import BatchFlight as BatchFlight
from .batch import BatchTiming as BatchTiming
from .batch import fly_batch as fly_batch
from .batch import DEFAULT_DISPERSIONS as DEFAULT_DISPERSIONS
from .batch import Dispersions as Dispersions
from .batch import MonteCarloResult as MonteCarloResult
from .batch import Normal as Normal
from .batch import TruncatedNormal as TruncatedNormal
from .batch import Uniform as Uniform
from .batch import load_dispersions as load_dispersions
from .batch import monte_carlo as monte_carlo
from .batch import wilson_interval as wilson_interval
from .batch import SweepResult as SweepResult
from .batch import SweepTiming as SweepTiming
from .batch import coast_grid as coast_grid
from .batch import sweep as sweep
from ._target import OrbitTarget as OrbitTarget
from ._target import REACH_RA_TOL_KM as REACH_RA_TOL_KM
from ._target import REACH_RP_MIN_KM as REACH_RP_MIN_KM
from ._target import TARGET as TARGET
from ._target import reached as reached
from ._target import reached_target as reached_target
from .design import apsis_residual_km as apsis_residual_km
from .design import calibrate as calibrate
from .design import CALIBRATION_PARAMETERS as CALIBRATION_PARAMETERS
from .design import CalibrationResult as CalibrationResult
from .design import load_observations as load_observations
from .design import Observations as Observations
from .design import delta_v_budget as delta_v_budget
from .design import design_bounds as design_bounds
from .design import design_objective as design_objective
from .design import design_space as design_space
from .design import DESIGN_VARIABLES as DESIGN_VARIABLES
from .design import DesignBounds as DesignBounds
from .design import DesignSpace as DesignSpace
from .design import free_mask as free_mask
from .design import maximize_payload as maximize_payload
from .design import METHODS as METHODS
from .design import objective_and_gradient as objective_and_gradient
from .design import ObjectiveTerms as ObjectiveTerms
from .design import optimize_design as optimize_design
from .design import OptimizeResult as OptimizeResult
from .design import PayloadResult as PayloadResult
from ._bvp import BVPSolution as BVPSolution
from ._bvp import BVPStatus as BVPStatus
from ._bvp import BVPTrajectory as BVPTrajectory
from ._bvp import costate_rhs as costate_rhs
from ._bvp import hamiltonian as hamiltonian
from ._bvp import linear_guess as linear_guess
from ._bvp import optimal_control as optimal_control
from ._bvp import solve_reference as solve_reference
from ._bvp import solve_reference_for_gamma0 as solve_reference_for_gamma0
from ._reference import ReferenceFlight as ReferenceFlight
from ._reference import catalogue_mean_isp as catalogue_mean_isp
from ._reference import reference_flight as reference_flight
from ._devices import use_all_cores as use_all_cores
from ._output import FolderInUse as FolderInUse
from ._output import OutputFolder as OutputFolder
from ._script import ScriptParser as ScriptParser
from ._script import run_script as run_script
from ._cache import cache_dir as cache_dir
from ._cache import use_compilation_cache as use_compilation_cache
from ._bvp import bvp_status_name as bvp_status_name
from ._records import bvp_solution_record as bvp_solution_record
from ._records import flight_record as flight_record
from ._records import package_version as package_version
from ._records import provenance as provenance
from ._config import Config as Config
from ._config import default_config_toml as default_config_toml
from ._config import load_config as load_config
