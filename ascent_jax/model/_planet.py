"""The planet a vehicle flies from, as data: its gravitational parameter, radius, rotation
rate and atmosphere; and the launch site on it (docs/model.md, "Planet and staged vehicles").

Every field is a value, not a static choice, so a flight can be differentiated with respect to
any of them and one compiled program serves every planet and site.
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._util import check_range, is_concrete, numeric_repr
from ._atmosphere import ExponentialAtmosphere
from ._attitude import local_basis
from ._constants import MU_KM3_S2, OMEGA_EARTH_RAD_S, R_EARTH_KM
from ._dynamics import air_velocity
from ._parameters import check_field

__all__ = ["EARTH", "LaunchSite", "Planet"]


class Planet(eqx.Module):
    """A spherical planet turning about its +z axis.

    mu_km3_s2: gravitational parameter μ, km³/s², ≥ 0 (default `MU_KM3_S2`).
    radius_km: radius R, km, > 0: altitudes are |r| − R (default `R_EARTH_KM`).
    rotation_rad_s: rotation rate ω about +z, rad/s, ≥ 0 (default `OMEGA_EARTH_RAD_S`; 0 for a
        non-rotating planet). The air turns with the planet.
    atmosphere: density ρ(h) in kg/m³ of the altitude in km (default `ExponentialAtmosphere()`,
        ρ0 = 1.225 kg/m³, H = 7.2 km).
    density_scale: a factor on the atmosphere's density, ≥ 0 (default 1; a dispersion's
        density error), as the study's `Scenario.density_scale` (`density_kgm3` takes either).
        The ambient pressure a motor sees is the atmosphere's own.
    """

    mu_km3_s2: Float[Array, ""] = MU_KM3_S2
    radius_km: Float[Array, ""] = R_EARTH_KM
    rotation_rad_s: Float[Array, ""] = OMEGA_EARTH_RAD_S
    atmosphere: eqx.Module = ExponentialAtmosphere()
    density_scale: Float[Array, ""] = 1.0

    def __check_init__(self):
        if not callable(self.atmosphere):
            raise ValueError(f"planet.atmosphere = {self.atmosphere!r} is not an atmosphere "
                             "model (a callable h_km -> kg/m³, e.g. ExponentialAtmosphere())")
        if not is_concrete((self.mu_km3_s2, self.radius_km, self.rotation_rad_s,
                            self.density_scale)):
            return
        check_field("mu_km3_s2", self.mu_km3_s2, "planet.mu_km3_s2")
        check_field("radius_km", self.radius_km, "planet.radius_km")
        check_field("earth_rotation_rad_s", self.rotation_rad_s, "planet.rotation_rad_s")
        check_field("density_scale", self.density_scale, "planet.density_scale")

    def __repr__(self) -> str:
        return numeric_repr(self)


EARTH = Planet()
"""The Earth of docs/model.md's constants: μ, R_E and ω_E, with the exponential atmosphere."""


class LaunchSite(eqx.Module):
    """Where and how a staged vehicle leaves the ground: geocentric latitude and longitude
    (deg) on the planet's sphere, at `altitude_km` above it, with speed `v0_kms` relative to the
    ground (0: at rest on the turning ground) at flight-path angle `gamma0_deg` and azimuth
    `azimuth_deg` (clockwise from north)."""

    latitude_deg: Float[Array, ""] = 0.0
    longitude_deg: Float[Array, ""] = 0.0
    azimuth_deg: Float[Array, ""] = 90.0
    v0_kms: Float[Array, ""] = 0.0
    gamma0_deg: Float[Array, ""] = 90.0
    altitude_km: Float[Array, ""] = 0.0

    def __check_init__(self):
        if not is_concrete(self):
            return
        check_field("latitude_deg", self.latitude_deg, "site.latitude_deg")
        check_field("longitude_deg", self.longitude_deg, "site.longitude_deg")
        check_field("azimuth_deg", self.azimuth_deg, "site.azimuth_deg")
        check_range("site.v0_kms", self.v0_kms, 0.0)
        check_field("gamma0_deg", self.gamma0_deg, "site.gamma0_deg")
        check_range("site.altitude_km", self.altitude_km, 0.0)

    def initial_state(self, planet: Planet, mass_kg) -> Float[Array, "7"]:
        """(r, v, m) at t = 0 in the planet's inertial frame (x through longitude 0)."""
        lat, lon, az, gamma = (jnp.deg2rad(jnp.asarray(a, dtype=float)) for a in
                               (self.latitude_deg, self.longitude_deg, self.azimuth_deg,
                                self.gamma0_deg))
        radius = planet.radius_km + self.altitude_km
        r0 = radius * jnp.stack([jnp.cos(lat) * jnp.cos(lon), jnp.cos(lat) * jnp.sin(lon),
                                 jnp.sin(lat)])
        up, east, north = local_basis(r0)
        ground = self.v0_kms * (jnp.cos(gamma) * (jnp.cos(az) * north + jnp.sin(az) * east)
                                + jnp.sin(gamma) * up)
        v0 = ground - air_velocity(r0, jnp.zeros(3), planet.rotation_rad_s)
        return jnp.concatenate([r0, v0, jnp.reshape(jnp.asarray(mass_kg, dtype=float), (1,))])
