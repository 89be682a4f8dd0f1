"""Design by gradients through the simulator: the objective, the design space and its bounds,
the projected optax optimiser, the largest-payload problem, and grains designed to a thrust
profile."""

from ._ascent import AscentResult as AscentResult
from ._ascent import AscentSolver as AscentSolver
from ._ascent import ascent_guess as ascent_guess
from ._ascent import clear_ascent_programs as clear_ascent_programs
from ._ascent import solve_ascent as solve_ascent
from ._grain import GrainFit as GrainFit
from ._grain import GrainFitStatus as GrainFitStatus
from ._grain import bates_stack as bates_stack
from ._grain import fit_grain as fit_grain
from ._grain import kn_at_pressure as kn_at_pressure
from ._limits import LIMIT_NAMES as LIMIT_NAMES
from ._limits import Limits as Limits
from ._objective import NONFINITE_OBJECTIVE as NONFINITE_OBJECTIVE
from ._objective import ObjectiveTerms as ObjectiveTerms
from ._objective import apsis_residual_km as apsis_residual_km
from ._objective import delta_v_budget as delta_v_budget
from ._objective import design_objective as design_objective
from ._optimizer import METHODS as METHODS
from ._optimizer import OptimizeResult as OptimizeResult
from ._optimizer import OptimizeStop as OptimizeStop
from ._optimizer import objective_and_gradient as objective_and_gradient
from ._optimizer import optimize_design as optimize_design
from ._payload import PAYLOAD_FREE as PAYLOAD_FREE
from ._payload import CatalogueScreen as CatalogueScreen
from ._payload import PayloadResult as PayloadResult
from ._payload import PayloadStop as PayloadStop
from ._payload import catalogue_screen as catalogue_screen
from ._payload import maximize_payload as maximize_payload
from ._payload import payload_space as payload_space
from ._robust import FAILED_MARGIN_KM as FAILED_MARGIN_KM
from ._robust import ChanceConstraint as ChanceConstraint
from ._robust import RobustPayloadResult as RobustPayloadResult
from ._robust import insertion_margin_km as insertion_margin_km
from ._robust import insertion_surrogate as insertion_surrogate
from ._robust import robust_payload as robust_payload
from ._robust import surrogate_probability as surrogate_probability
from ._space import DESIGN_VARIABLES as DESIGN_VARIABLES
from ._space import EXTRA_VARIABLES as EXTRA_VARIABLES
from ._space import STEERING_BOUNDS_DEG as STEERING_BOUNDS_DEG
from ._space import DesignBounds as DesignBounds
from ._space import DesignSpace as DesignSpace
from ._space import design_bounds as design_bounds
from ._space import design_space as design_space
from ._space import free_mask as free_mask

__all__ = [
    "DESIGN_VARIABLES", "EXTRA_VARIABLES", "FAILED_MARGIN_KM", "LIMIT_NAMES", "METHODS",
    "NONFINITE_OBJECTIVE", "PAYLOAD_FREE", "STEERING_BOUNDS_DEG", "AscentResult", "AscentSolver",
    "CatalogueScreen", "ChanceConstraint", "DesignBounds", "DesignSpace", "GrainFit",
    "GrainFitStatus", "Limits", "ObjectiveTerms", "OptimizeResult", "OptimizeStop",
    "PayloadResult", "PayloadStop", "RobustPayloadResult", "apsis_residual_km", "ascent_guess",
    "bates_stack", "catalogue_screen", "clear_ascent_programs", "delta_v_budget", "design_bounds",
    "design_objective", "design_space", "fit_grain", "free_mask", "insertion_margin_km",
    "insertion_surrogate", "kn_at_pressure", "maximize_payload", "objective_and_gradient",
    "optimize_design", "payload_space", "robust_payload", "solve_ascent", "surrogate_probability",
]
