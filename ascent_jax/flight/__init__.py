"""One flight: the phase plan (phases, burn indices, durations, thrust, structure drops, the
ground) and `fly`, the differentiable diffrax integration through the six phases."""

from ._cycles import cycle_end as cycle_end
from ._cycles import cycle_start as cycle_start
from ._cycles import empty_record as empty_record
from ._cycles import record_cycle as record_cycle
from ._cycles import steered_scenario as steered_scenario
from ._cycles import steered_windows as steered_windows
from ._fly import FLY_KEYS as FLY_KEYS
from ._fly import Flight as Flight
from ._fly import Loads as Loads
from ._fly import Trajectory as Trajectory
from ._fly import check_steering as check_steering
from ._fly import fly as fly
from ._forms import CARTESIAN as CARTESIAN
from ._forms import PLANAR as PLANAR
from ._forms import Form as Form
from ._forms import form_of as form_of
from ._limits import phase_samples as phase_samples
from ._peaks import hermite_argmax as hermite_argmax
from ._peaks import hermite_max as hermite_max
from ._phases import BURN_PHASES as BURN_PHASES
from ._phases import COAST_PHASES as COAST_PHASES
from ._phases import IMPACT_RADIUS_KM as IMPACT_RADIUS_KM
from ._phases import N_PHASES as N_PHASES
from ._phases import PHASE_STAGE as PHASE_STAGE
from ._phases import PHASES as PHASES
from ._phases import PhasePlan as PhasePlan
from ._phases import PhaseTriggers as PhaseTriggers
from ._phases import constant_burn as constant_burn
from ._phases import drop_structure as drop_structure
from ._phases import entry_duration as entry_duration
from ._phases import flown_vehicle as flown_vehicle
from ._phases import inputs_finite as inputs_finite
from ._phases import liftoff_thrust_to_weight as liftoff_thrust_to_weight
from ._phases import padded_table as padded_table
from ._phases import phase_plan as phase_plan
from ._phases import phase_triggers as phase_triggers
from ._phases import stage_of_phase as stage_of_phase
from ._staged import StagedDesign as StagedDesign
from ._staged import StagedDeviation as StagedDeviation
from ._staged import StagedFlight as StagedFlight
from ._staged import StagedLoads as StagedLoads
from ._staged import fly_staged as fly_staged
from ._staged_plan import StagedPlan as StagedPlan
from ._staged_plan import staged_plan as staged_plan
from ._warnings import phase_warnings as phase_warnings

__all__ = [
    "BURN_PHASES", "CARTESIAN", "COAST_PHASES", "FLY_KEYS", "IMPACT_RADIUS_KM", "N_PHASES",
    "PHASES", "PHASE_STAGE", "PLANAR", "Flight", "Form", "Loads", "PhasePlan", "PhaseTriggers",
    "StagedDesign", "StagedDeviation", "StagedFlight", "StagedLoads", "StagedPlan", "Trajectory",
    "check_steering", "constant_burn", "cycle_end", "cycle_start", "drop_structure",
    "empty_record", "entry_duration", "flown_vehicle", "fly", "fly_staged", "form_of",
    "hermite_argmax", "hermite_max", "inputs_finite", "liftoff_thrust_to_weight", "padded_table",
    "phase_plan", "phase_samples", "phase_triggers", "phase_warnings", "record_cycle",
    "stage_of_phase", "staged_plan", "steered_scenario", "steered_windows",
]
