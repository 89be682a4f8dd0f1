"""Calibration to observations: which model parameters explain observed trajectory points, by
weighted least squares through the simulator (Levenberg–Marquardt, forward-mode Jacobian), with
covariance, correlations and identifiability."""

from ._fit import CALIBRATION_PARAMETERS as CALIBRATION_PARAMETERS
from ._fit import SEVERITY as SEVERITY
from ._fit import CalibrationResult as CalibrationResult
from ._fit import FitStatus as FitStatus
from ._fit import calibrate as calibrate
from ._fit import fitted_flights as fitted_flights
from ._observations import DEFAULT_SIGMA as DEFAULT_SIGMA
from ._observations import OBSERVABLES as OBSERVABLES
from ._observations import OBSERVATION_COLUMNS as OBSERVATION_COLUMNS
from ._observations import Observations as Observations
from ._observations import load_observations as load_observations

__all__ = [
    "CALIBRATION_PARAMETERS", "DEFAULT_SIGMA", "OBSERVABLES", "OBSERVATION_COLUMNS",
    "SEVERITY", "CalibrationResult", "FitStatus", "Observations", "calibrate",
    "fitted_flights", "load_observations",
]
