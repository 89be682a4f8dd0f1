"""Constants of the motor layer (SI). g0 and the standard pressure are the model's own
(model/_constants.py): each constant has one definition."""

from .._constants import G0_MS2 as G0_MS2
from .._constants import P0_PA

R_UNIVERSAL = 8314.462618
"""Universal gas constant, J/(kmol K): the exact SI value (8.314462618 J/(mol K)), the value
openMotor uses (motorlib/constants.py); with a molar mass in g/mol, R/M is in J/(kg K)."""

P_STANDARD_PA = P0_PA
"""Standard sea-level pressure, Pa: the ambient pressure when a file gives none."""

WEB_BURNOUT_THRESHOLD_M = 0.001 / 39.37
"""openMotor's default web burnout threshold, m (0.001 in, uilib/defaults.py): a grain counts as
burnt out when less web than this is left."""

THRUST_BURNOUT_THRESHOLD_PCT = 0.1
"""openMotor's default thrust burnout threshold, % of peak thrust (fixed-step scheme only)."""

TIMESTEP_S = 0.03
"""openMotor's default time step, s (fixed-step scheme only)."""
