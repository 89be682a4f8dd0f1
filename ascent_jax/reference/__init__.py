"""The study's reference: the minimum-effort 2PBVP (its Hamiltonian and its solution by multiple
shooting), the reference flight that follows its optimal control with the reference thrust
profile, and the stage-by-stage motor selection against it."""

from ._flight import ReferenceFlight as ReferenceFlight
from ._flight import catalogue_mean_isp as catalogue_mean_isp
from ._flight import reference_flight as reference_flight
from ._problem import BVPStatus as BVPStatus
from ._problem import bvp_status_name as bvp_status_name
from ._problem import costate_rhs as costate_rhs
from ._problem import dynamics as dynamics
from ._problem import hamiltonian as hamiltonian
from ._problem import optimal_control as optimal_control
from ._problem import state_costate_rhs as state_costate_rhs
from ._selection import METRIC as METRIC
from ._selection import SelectionResult as SelectionResult
from ._selection import select_motors as select_motors
from ._selection import trajectory_distance as trajectory_distance
from ._shooting import R_TARGET_KM as R_TARGET_KM
from ._shooting import REFERENCE_KEYS as REFERENCE_KEYS
from ._shooting import BVPSolution as BVPSolution
from ._shooting import BVPTrajectory as BVPTrajectory
from ._shooting import linear_guess as linear_guess
from ._shooting import solve_reference as solve_reference
from ._shooting import solve_reference_for_gamma0 as solve_reference_for_gamma0

__all__ = [
    "METRIC", "REFERENCE_KEYS", "R_TARGET_KM", "BVPSolution", "BVPStatus", "BVPTrajectory",
    "ReferenceFlight", "SelectionResult", "bvp_status_name", "catalogue_mean_isp",
    "costate_rhs", "dynamics", "hamiltonian", "linear_guess", "optimal_control",
    "reference_flight", "select_motors", "solve_reference", "solve_reference_for_gamma0",
    "state_costate_rhs", "trajectory_distance",
]
