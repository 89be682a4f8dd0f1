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

MAX_ISP_S = 1000.0
"""The highest delivered specific impulse, s, a motor may have: no chemical propellant comes
near it (solids deliver about 250-300 s, hydrogen and oxygen about 450 s), so a motor above it
is a wrong input (a propellant mass too small for the curve's impulse, a slag coefficient that
closes the throat), refused in one line rather than flown."""

MAX_GRAIN_ENTRIES = 16
"""The most different grains a GrainMotor may have (entries of `grains`; consecutive identical
segments are one entry with a count). The ballistics solve compiles one regression segment per
entry, each summing every entry's area, so its compile time grows with the square of their
number (measured on 2 cores: 8 entries 39 s, 16 entries 74 s, 32 entries 325 s)."""

MAX_RIC_GRAINS = 64
"""The most grains a `.ric` file may list (openMotor's motors have a handful)."""

MAX_RIC_BYTES = 64 * 1024
"""The largest `.ric` file read, bytes (openMotor's are 1-3 KB; 64 grains take about 12 KB)."""
