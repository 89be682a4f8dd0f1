"""The planet a vehicle flies from, as data (docs/model.md, "Planet and staged vehicles"): its
gravitational parameter, radius, rotation rate and atmosphere.

Every field is a value, not a static choice, so a flight can be differentiated with respect to
any of them and one compiled program serves every planet.
"""

import equinox as eqx
from jaxtyping import Array, Float

from .._util import is_concrete, numeric_repr
from ._atmosphere import ExponentialAtmosphere
from ._constants import MU_KM3_S2, OMEGA_EARTH_RAD_S, R_EARTH_KM
from ._parameters import check_field

__all__ = ["EARTH", "Planet"]


class Planet(eqx.Module):
    """A spherical planet turning about its +z axis.

    mu_km3_s2: gravitational parameter μ, km³/s², ≥ 0 (default `MU_KM3_S2`).
    radius_km: radius R, km, > 0: altitudes are |r| − R (default `R_EARTH_KM`).
    rotation_rad_s: rotation rate ω about +z, rad/s, ≥ 0 (default `OMEGA_EARTH_RAD_S`; 0 for a
        non-rotating planet). The air turns with the planet.
    atmosphere: density ρ(h) in kg/m³ of the altitude in km (default `ExponentialAtmosphere()`,
        ρ0 = 1.225 kg/m³, H = 7.2 km).
    """

    mu_km3_s2: Float[Array, ""] = MU_KM3_S2
    radius_km: Float[Array, ""] = R_EARTH_KM
    rotation_rad_s: Float[Array, ""] = OMEGA_EARTH_RAD_S
    atmosphere: eqx.Module = ExponentialAtmosphere()

    def __check_init__(self):
        if not callable(self.atmosphere):
            raise ValueError(f"planet.atmosphere = {self.atmosphere!r} is not an atmosphere "
                             "model (a callable h_km -> kg/m³, e.g. ExponentialAtmosphere())")
        if not is_concrete((self.mu_km3_s2, self.radius_km, self.rotation_rad_s)):
            return
        check_field("mu_km3_s2", self.mu_km3_s2, "planet.mu_km3_s2")
        check_field("radius_km", self.radius_km, "planet.radius_km")
        check_field("earth_rotation_rad_s", self.rotation_rad_s, "planet.rotation_rad_s")

    def __repr__(self) -> str:
        return numeric_repr(self)


EARTH = Planet()
"""The Earth of docs/model.md's constants: μ, R_E and ω_E, with the exponential atmosphere."""
