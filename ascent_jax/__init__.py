"""ascent_jax: differentiable, batched ascent simulation and design of small solid launchers.

The layers (docs/architecture.md): `model` (the physics), `flight` (one flight), `batch` (many
flights), `reference` (the study's 2PBVP), `design`, `calibration`, `study` (the study's data),
`io` (configuration, result files), `runtime` (the compile cache, devices, memo), `cli` and
`plotting`. This namespace (`__all__`) is the library's API; plumbing and solver internals stay
in their subpackage (e.g. `ascent_jax.io.OutputFolder`, `ascent_jax.reference.costate_rhs`).

Importing the package enables float64 in JAX: the orbit tests need 1e-10 relative accuracy,
which float32 cannot give.

`python -m ascent_jax` imports the package before its command line: then, and only then, the
namespace is filled on first use, so that `--help` and a mistyped argument answer without
importing JAX (docs/architecture.md, "The command line starts light").
"""

import sys as _sys


def _starting_the_command_line() -> bool:
    """True while `python -m ascent_jax ...` imports the package on its way to __main__: the
    interpreter shows "-m" as argv[0] until it has found the module, then the module's path."""
    given = getattr(_sys, "orig_argv", [])
    return (_sys.argv[:1] == ["-m"] and "-m" in given[:-1]
            and given[given.index("-m") + 1] == __name__)


if _starting_the_command_line():
    import os as _os

    # The command imports the parts of the library it needs, the first of them JAX, which reads
    # this when it is imported: float64 from the start, as below.
    _os.environ["JAX_ENABLE_X64"] = "1"

    def __getattr__(name: str):
        """The library's namespace on first use: this module again, now eagerly (argv[0] is
        no longer "-m")."""
        if name.startswith("_") and name != "__version__":
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
        import importlib

        namespace = vars(importlib.reload(_sys.modules[__name__]))
        if name not in namespace:
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
        return namespace[name]
else:
    globals().pop("__getattr__", None)  # a reload after the light start
    import jax as _jax

    _jax.config.update("jax_enable_x64", True)

    from .io import package_version as _package_version

    __version__ = _package_version()

    # The model: constants, atmosphere, vehicle, motors, the flight's inputs, the equations of
    # motion, orbits, the target, the named parameters.
    from .model import G0_KMS2 as G0_KMS2
    from .model import MU_KM3_S2 as MU_KM3_S2
    from .model import R_EARTH_KM as R_EARTH_KM
    from .model import ExponentialAtmosphere as ExponentialAtmosphere
    from .model import USStandardAtmosphere1976 as USStandardAtmosphere1976
    from .model import RATIO_RANGES as RATIO_RANGES
    from .model import MassRatioWarning as MassRatioWarning
    from .model import StageRatios as StageRatios
    from .model import Vehicle as Vehicle
    from .model import Catalogue as Catalogue
    from .model import Motor as Motor
    from .model import UnknownMotorError as UnknownMotorError
    from .model import load_catalogue as load_catalogue
    from .model import Design as Design
    from .model import Scenario as Scenario
    from .model import State as State
    from .model import Status as Status
    from .model import status_name as status_name
    from .model import density_kgm3 as density_kgm3
    from .model import drag_kN as drag_kN
    from .model import equations_of_motion as equations_of_motion
    from .model import specific_forces as specific_forces
    from .model import Conic as Conic
    from .model import OrbitalElements as OrbitalElements
    from .model import orbital_elements as orbital_elements
    from .model import state_from_elements as state_from_elements
    from .model import INJECTION as INJECTION
    from .model import OrbitTarget as OrbitTarget
    from .model import REACH_RA_TOL_KM as REACH_RA_TOL_KM
    from .model import REACH_RP_MIN_KM as REACH_RP_MIN_KM
    from .model import TARGET as TARGET
    from .model import reached as reached
    from .model import reached_target as reached_target
    from .model import PARAMETER_NAMES as PARAMETER_NAMES
    from .model import PARAMETERS as PARAMETERS
    from .model import Parameter as Parameter
    from .model import Steering as Steering
    from .model import Guidance as Guidance
    from .model import Ignition as Ignition
    from .model import OMEGA_EARTH_RAD_S as OMEGA_EARTH_RAD_S
    from .model import relative_velocity as relative_velocity

    # One flight.
    from .flight import BURN_PHASES as BURN_PHASES
    from .flight import COAST_PHASES as COAST_PHASES
    from .flight import PHASES as PHASES
    from .flight import Flight as Flight
    from .flight import Loads as Loads
    from .flight import PhasePlan as PhasePlan
    from .flight import Trajectory as Trajectory
    from .flight import fly as fly
    from .flight import liftoff_thrust_to_weight as liftoff_thrust_to_weight
    from .flight import phase_plan as phase_plan
    from .flight import phase_warnings as phase_warnings

    # Many flights.
    from .batch import BatchFlight as BatchFlight
    from .batch import BatchTiming as BatchTiming
    from .batch import KernelOptions as KernelOptions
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

    # The study's reference trajectory and motor selection.
    from .reference import BVPSolution as BVPSolution
    from .reference import BVPStatus as BVPStatus
    from .reference import BVPTrajectory as BVPTrajectory
    from .reference import bvp_status_name as bvp_status_name
    from .reference import solve_reference as solve_reference
    from .reference import solve_reference_for_gamma0 as solve_reference_for_gamma0
    from .reference import ReferenceFlight as ReferenceFlight
    from .reference import catalogue_mean_isp as catalogue_mean_isp
    from .reference import reference_flight as reference_flight
    from .reference import SelectionResult as SelectionResult
    from .reference import select_motors as select_motors
    from .reference import trajectory_distance as trajectory_distance

    # Design by gradients.
    from .design import DESIGN_VARIABLES as DESIGN_VARIABLES
    from .design import EXTRA_VARIABLES as EXTRA_VARIABLES
    from .design import METHODS as METHODS
    from .design import PAYLOAD_FREE as PAYLOAD_FREE
    from .design import CatalogueScreen as CatalogueScreen
    from .design import DesignBounds as DesignBounds
    from .design import LIMIT_NAMES as LIMIT_NAMES
    from .design import DesignSpace as DesignSpace
    from .design import GrainFit as GrainFit
    from .design import GrainFitStatus as GrainFitStatus
    from .design import Limits as Limits
    from .design import ObjectiveTerms as ObjectiveTerms
    from .design import OptimizeResult as OptimizeResult
    from .design import OptimizeStop as OptimizeStop
    from .design import PayloadResult as PayloadResult
    from .design import PayloadStop as PayloadStop
    from .design import apsis_residual_km as apsis_residual_km
    from .design import bates_stack as bates_stack
    from .design import catalogue_screen as catalogue_screen
    from .design import delta_v_budget as delta_v_budget
    from .design import design_bounds as design_bounds
    from .design import design_objective as design_objective
    from .design import design_space as design_space
    from .design import fit_grain as fit_grain
    from .design import maximize_payload as maximize_payload
    from .design import objective_and_gradient as objective_and_gradient
    from .design import optimize_design as optimize_design
    from .design import payload_space as payload_space

    # Calibration to observations.
    from .calibration import CALIBRATION_PARAMETERS as CALIBRATION_PARAMETERS
    from .calibration import CalibrationResult as CalibrationResult
    from .calibration import FitStatus as FitStatus
    from .calibration import Observations as Observations
    from .calibration import calibrate as calibrate
    from .calibration import fitted_flights as fitted_flights
    from .calibration import load_observations as load_observations

    # The study's printed data.
    from .study import STUDY_PICKS as STUDY_PICKS
    from .study import StudyRow as StudyRow
    from .study import printed_sigma as printed_sigma
    from .study import study_table6 as study_table6

    # Configuration files and the runtime a library user may want.
    from .io import Config as Config
    from .io import default_config_toml as default_config_toml
    from .io import load_config as load_config
    from .io import use_all_cores as use_all_cores
    from .io import use_compilation_cache as use_compilation_cache

__all__ = [
    "BURN_PHASES", "CALIBRATION_PARAMETERS", "COAST_PHASES", "DEFAULT_DISPERSIONS",
    "DESIGN_VARIABLES", "EXTRA_VARIABLES", "G0_KMS2", "INJECTION", "LIMIT_NAMES", "METHODS",
    "MU_KM3_S2", "OMEGA_EARTH_RAD_S", "PARAMETERS", "PARAMETER_NAMES", "PAYLOAD_FREE", "PHASES",
    "RATIO_RANGES", "REACH_RA_TOL_KM", "REACH_RP_MIN_KM", "R_EARTH_KM", "STUDY_PICKS", "TARGET",
    "BVPSolution", "BVPStatus", "BVPTrajectory", "BatchFlight", "BatchTiming", "CalibrationResult",
    "Catalogue", "CatalogueScreen", "Config", "Conic", "Design", "DesignBounds", "DesignSpace",
    "Dispersions", "ExponentialAtmosphere", "FitStatus", "Flight", "GrainFit", "GrainFitStatus",
    "Guidance", "Ignition", "KernelOptions", "Limits", "Loads", "MassRatioWarning",
    "MonteCarloResult", "Motor", "Normal", "ObjectiveTerms", "Observations", "OptimizeResult",
    "OptimizeStop", "OrbitTarget", "OrbitalElements", "Parameter", "PayloadResult", "PayloadStop",
    "PhasePlan", "ReferenceFlight", "Scenario", "SelectionResult", "StageRatios", "State",
    "Status", "Steering", "StudyRow", "SweepResult", "SweepTiming", "Trajectory",
    "TruncatedNormal", "USStandardAtmosphere1976", "Uniform", "UnknownMotorError", "Vehicle",
    "apsis_residual_km", "bates_stack", "bvp_status_name", "calibrate", "catalogue_mean_isp",
    "catalogue_screen", "coast_grid", "default_config_toml", "delta_v_budget", "density_kgm3",
    "design_bounds", "design_objective", "design_space", "drag_kN", "equations_of_motion",
    "fit_grain", "fitted_flights", "fly", "fly_batch", "liftoff_thrust_to_weight",
    "load_catalogue", "load_config", "load_dispersions", "load_observations", "maximize_payload",
    "monte_carlo", "objective_and_gradient", "optimize_design", "orbital_elements",
    "payload_space", "phase_plan", "phase_warnings", "printed_sigma", "reached", "reached_target",
    "reference_flight", "relative_velocity", "select_motors", "solve_reference",
    "solve_reference_for_gamma0", "specific_forces", "state_from_elements", "status_name",
    "study_table6", "sweep", "trajectory_distance", "use_all_cores", "use_compilation_cache",
    "wilson_interval",
]
