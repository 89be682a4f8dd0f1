"""Physical constants of the model (docs/model.md, "Units and constants"). Internal units: km, s,
kg."""

MU_KM3_S2 = 398600.4418
"""Earth's gravitational parameter μ, km³/s²."""

R_EARTH_KM = 6378.14
"""Earth radius R_E, km."""

G0_KMS2 = 9.80665e-3
"""Standard gravity g0, km/s² (9.80665 m/s²)."""
