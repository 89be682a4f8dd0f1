"""Figures of the study and of the designs (matplotlib, written to files).

Import as `import ascent_jax.plotting`; the core package does not import matplotlib.
"""

from ._ascent import plot_staged_ascent as plot_staged_ascent
from ._ascent import plot_staged_dispersion as plot_staged_dispersion
from ._calibration import plot_apsides_against_coast as plot_apsides_against_coast
from ._calibration import plot_calibration_fit as plot_calibration_fit
from ._calibration import plot_calibration_residuals as plot_calibration_residuals
from ._design import plot_altitude_downrange as plot_altitude_downrange
from ._design import plot_axial_trade as plot_axial_trade
from ._design import plot_objective_history as plot_objective_history
from ._design import plot_payload_trade as plot_payload_trade
from ._design import plot_thrust_time as plot_thrust_time
from ._dispersion import plot_apsides as plot_apsides
from ._dispersion import plot_apsis_histograms as plot_apsis_histograms
from ._dispersion import plot_fan as plot_fan
from ._dispersion import plot_guided_apsides as plot_guided_apsides
from ._grain import plot_grain_sections as plot_grain_sections
from ._grain import plot_grain_thrust as plot_grain_thrust
from ._grain import plot_trajectory_against_reference as plot_trajectory_against_reference
from ._ground import plot_ground_track as plot_ground_track
from ._loads import plot_loads as plot_loads
from ._loads import plot_steering as plot_steering
from ._motor import plot_motor as plot_motor
from ._reference import bvp_histories as bvp_histories
from ._reference import gamma0_vs_tf as gamma0_vs_tf
from ._reference import reference_thrust as reference_thrust
from ._reference import reference_trajectory as reference_trajectory
from ._style import new_figure as new_figure
from ._style import save as save
from ._sweep import perigee_apogee_vs_coast as perigee_apogee_vs_coast
from ._sweep import stage_trajectories as stage_trajectories
from ._sweep import thrust_profiles as thrust_profiles
from ._sweep import with_and_without_coast as with_and_without_coast

__all__ = [
    "bvp_histories", "gamma0_vs_tf", "new_figure", "perigee_apogee_vs_coast",
    "plot_altitude_downrange", "plot_apsides", "plot_apsides_against_coast",
    "plot_apsis_histograms", "plot_axial_trade", "plot_calibration_fit",
    "plot_calibration_residuals", "plot_fan", "plot_grain_sections", "plot_grain_thrust",
    "plot_ground_track", "plot_guided_apsides", "plot_loads", "plot_motor",
    "plot_objective_history", "plot_payload_trade", "plot_staged_ascent", "plot_staged_dispersion",
    "plot_steering", "plot_thrust_time", "plot_trajectory_against_reference", "reference_thrust",
    "reference_trajectory", "save", "stage_trajectories", "thrust_profiles",
    "with_and_without_coast",
]
