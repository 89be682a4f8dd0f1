"""The point-mass state of a flight (docs/model.md, "Equations of motion" and "Launch site and
the rotating Earth")."""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._util import numeric_repr
from ._constants import R_EARTH_KM
from ._frames import basis, great_circle, heading_of, latitude_longitude

__all__ = ["State", "relative_velocity"]


class State(eqx.Module):
    """Point-mass state of a flight. Any leading batch shape.

    x_km: downrange, km. r_km: radius, km.
    V_kms: inertial speed, km/s. gamma_rad: inertial flight-path angle above the local
        horizontal, rad. (With the Earth's rotation off, the two are also the speed and angle
        relative to the ground; `relative_velocity` gives those in general.)
    m_kg: mass, kg.
    latitude_rad, longitude_rad: where the vehicle is, geocentric, on the turning Earth (the
        longitude is Earth-fixed). heading_rad: the inertial velocity's heading, clockwise from
        north. None where a state carries no position on the globe (the reference flight).
    """

    x_km: Float[Array, "..."]
    r_km: Float[Array, "..."]
    V_kms: Float[Array, "..."]
    gamma_rad: Float[Array, "..."]
    m_kg: Float[Array, "..."]
    latitude_rad: Float[Array, "..."] | None = None
    longitude_rad: Float[Array, "..."] | None = None
    heading_rad: Float[Array, "..."] | None = None

    def __repr__(self) -> str:
        return numeric_repr(self)

    @classmethod
    def from_array(cls, y: Float[Array, "... 5"]) -> "State":
        """The in-plane state (x, r, V, γ, m) with no position on the globe."""
        return cls(y[..., 0], y[..., 1], y[..., 2], y[..., 3], y[..., 4])

    @classmethod
    def from_planar(cls, y: Float[Array, "... 6"], site) -> "State":
        """From (x, r, V, γ, m, θ) of a flight in the launch plane of a non-rotating Earth: θ is
        the central angle flown from the launch site, and `site` = (φ0, λ0, ψ0) rad is the
        launch latitude, longitude and azimuth."""
        lat, lon, head = great_circle(*site, y[..., 5])
        return cls(y[..., 0], y[..., 1], y[..., 2], y[..., 3], y[..., 4], lat, lon, head)

    @classmethod
    def from_cartesian(cls, y: Float[Array, "... 8"], t_s, omega_rad_s) -> "State":
        """From (x, r⃗, v⃗, m) in the inertial frame (km, km/s) at time t (s) on an Earth
        turning at ω (rad/s)."""
        r_vec, v_vec = y[..., 1:4], y[..., 4:7]
        r = jnp.linalg.norm(r_vec, axis=-1)
        v = jnp.linalg.norm(v_vec, axis=-1)
        lat, lon_inertial = latitude_longitude(r_vec)
        v_r = jnp.sum(r_vec * v_vec, axis=-1) / r
        v_h = jnp.sqrt(jnp.maximum(v * v - v_r * v_r, 0.0))
        head = heading_of(r_vec, v_vec)
        lon = _wrap(lon_inertial - omega_rad_s * jnp.asarray(t_s, dtype=float))
        return cls(y[..., 0], r, v, jnp.arctan2(v_r, v_h), y[..., 7], lat, lon, head)

    def to_array(self) -> Float[Array, "... 5"]:
        """(x, r, V, γ, m), the in-plane part."""
        return jnp.stack([self.x_km, self.r_km, self.V_kms, self.gamma_rad, self.m_kg], axis=-1)

    def to_cartesian(self, t_s=0.0, omega_rad_s=0.0) -> Float[Array, "... 8"]:
        """(x, r⃗, v⃗, m) in the inertial frame at time t (s) on an Earth turning at ω."""
        lon_inertial = self.longitude_rad + omega_rad_s * jnp.asarray(t_s, dtype=float)
        up, east, north = basis(self.latitude_rad, lon_inertial)
        cg, sg = jnp.cos(self.gamma_rad)[..., None], jnp.sin(self.gamma_rad)[..., None]
        ch, sh = jnp.cos(self.heading_rad)[..., None], jnp.sin(self.heading_rad)[..., None]
        r_vec = self.r_km[..., None] * up
        v_vec = self.V_kms[..., None] * (cg * (ch * north + sh * east) + sg * up)
        return jnp.concatenate([self.x_km[..., None], r_vec, v_vec, self.m_kg[..., None]],
                               axis=-1)

    @property
    def altitude_km(self) -> Float[Array, "..."]:
        return self.r_km - R_EARTH_KM


def _wrap(angle):
    """An angle in (−π, π]."""
    return jnp.pi - jnp.mod(jnp.pi - angle, 2.0 * jnp.pi)


def relative_velocity(state: State, omega_rad_s):
    """(V_rel km/s, γ_rel rad, ψ_rel rad): the velocity relative to the turning Earth (and its
    atmosphere), v − ω×r, as speed, flight-path angle and heading. With ω = 0 it is the
    state's own (V, γ, heading)."""
    cg, sg = jnp.cos(state.gamma_rad), jnp.sin(state.gamma_rad)
    north = state.V_kms * cg * jnp.cos(state.heading_rad)
    east = (state.V_kms * cg * jnp.sin(state.heading_rad)
            - omega_rad_s * state.r_km * jnp.cos(state.latitude_rad))
    up = state.V_kms * sg
    horizontal = jnp.hypot(north, east)
    return jnp.hypot(horizontal, up), jnp.arctan2(up, horizontal), jnp.arctan2(east, north)
