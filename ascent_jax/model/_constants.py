"""Physical constants of the model (docs/model.md, "Units and constants"). Internal units: km, s,
kg."""

MU_KM3_S2 = 398600.4418
"""Earth's gravitational parameter μ, km³/s²."""

R_EARTH_KM = 6378.14
"""Earth radius R_E, km."""

G0_KMS2 = 9.80665e-3
"""Standard gravity g0, km/s² (9.80665 m/s²)."""

OMEGA_EARTH_RAD_S = 7.292115e-5
"""The Earth's sidereal rotation rate ω_E, rad/s (the rate a `Scenario` takes with
`earth_rotation_rad_s=OMEGA_EARTH_RAD_S`; 0 by default, the study's non-rotating Earth)."""
