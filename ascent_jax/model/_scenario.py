"""The launch state and the environment of a flight (docs/model.md, "Equations of motion" and
"Phases and end of flight")."""

from typing import Literal

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._util import check_batch_shapes, check_choice, check_range, is_concrete
from ._atmosphere import ExponentialAtmosphere, FunctionAtmosphere
from ._constants import MU_KM3_S2, R_EARTH_KM
from ._state import State
from ._vehicle import Vehicle

__all__ = ["Scenario", "static_atmosphere"]


class Scenario(eqx.Module):
    """Launch state and environment (docs/model.md, "Equations of motion" and "Phases and end of
    flight" defaults).

    v0_kms: launch speed, km/s (0.01; the alternative reading is 0.1).
    gamma0_deg: launch flight-path angle, deg (70).
    t_final_s: end of the flight, s (555). If the last burnout comes later, the flight ends there.
    r0_km: launch radius, km (R_E).
    mu_km3_s2: gravitational parameter, km³/s² (docs/model.md, "Units and constants"; 0 switches
    gravity off, for tests).
    atmosphere: a callable h_km -> density kg/m³ (exponential by default).
    density_scale: a factor on the atmosphere's density (1; dispersions and calibration).
    downrange: "flat" (ẋ = V cos γ, the study) or "round" (ẋ = (R_E/r) V cos γ).
    """

    v0_kms: Float[Array, ""] = 0.01
    gamma0_deg: Float[Array, ""] = 70.0
    t_final_s: Float[Array, ""] = 555.0
    r0_km: Float[Array, ""] = R_EARTH_KM
    mu_km3_s2: Float[Array, ""] = MU_KM3_S2
    atmosphere: eqx.Module = ExponentialAtmosphere()
    density_scale: Float[Array, ""] = 1.0
    downrange: Literal["flat", "round"] = eqx.field(static=True, default="flat")

    def __check_init__(self):
        check_choice("downrange", self.downrange, ("flat", "round"))
        if not callable(self.atmosphere):
            raise ValueError(f"atmosphere = {self.atmosphere!r} is not an atmosphere model (a "
                             "callable h_km -> kg/m³, e.g. ExponentialAtmosphere())")
        fields = dict(v0_kms=self.v0_kms, gamma0_deg=self.gamma0_deg, t_final_s=self.t_final_s,
                      r0_km=self.r0_km, mu_km3_s2=self.mu_km3_s2,
                      density_scale=self.density_scale)
        for name, value in fields.items():
            if not is_concrete(value):
                return
            check_range(name, value)  # a number, finite
        check_batch_shapes({name: (value, 0) for name, value in fields.items()})
        check_range("density_scale", self.density_scale, 0.0)
        check_range("v0_kms", self.v0_kms, 0.0, lo_open=True)
        check_range("gamma0_deg", self.gamma0_deg, -90.0, 90.0)
        check_range("t_final_s", self.t_final_s, 0.0)
        check_range("r0_km", self.r0_km, R_EARTH_KM)
        check_range("mu_km3_s2", self.mu_km3_s2, 0.0)

    def initial_state(self, vehicle: Vehicle) -> State:
        gamma0 = jnp.deg2rad(jnp.asarray(self.gamma0_deg, dtype=float))
        return State(
            x_km=jnp.zeros_like(gamma0),
            r_km=jnp.asarray(self.r0_km, dtype=float) + jnp.zeros_like(gamma0),
            v_kms=jnp.asarray(self.v0_kms, dtype=float) + jnp.zeros_like(gamma0),
            gamma_rad=gamma0,
            m_kg=vehicle.liftoff_mass_kg,
        )


def static_atmosphere(scenario: Scenario) -> Scenario:
    """`scenario` with a plain-function atmosphere (not an equinox.Module) wrapped in a
    `FunctionAtmosphere`, so that every leaf of the scenario is an array; as given otherwise."""
    if isinstance(scenario.atmosphere, eqx.Module):
        return scenario
    import dataclasses

    return dataclasses.replace(scenario, atmosphere=FunctionAtmosphere(scenario.atmosphere))
