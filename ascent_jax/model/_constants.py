"""Physical constants of the model (docs/model.md, "Units and constants"). Internal units: km, s,
kg."""

MU_KM3_S2 = 398600.4418
"""Earth's gravitational parameter μ, km³/s²."""

R_EARTH_KM = 6378.14
"""Earth radius R_E, km."""

G0_MS2 = 9.80665
"""Standard gravity g0, m/s²: the Isp convention (Isp = I / (m g0)) and the 1976 standard's
sea-level gravity."""

G0_KMS2 = G0_MS2 / 1000.0
"""Standard gravity g0, km/s² (the same value as G0_MS2, to the bit: 9.80665e-3)."""

P0_PA = 101325.0
"""Standard sea-level pressure, Pa: the 1976 standard's, and a motor's ambient pressure when
its file gives none."""

OMEGA_EARTH_RAD_S = 7.292115e-5
"""The Earth's sidereal rotation rate ω_E, rad/s (the rate a `Scenario` takes with
`earth_rotation_rad_s=OMEGA_EARTH_RAD_S`; 0 by default, the study's non-rotating Earth)."""
