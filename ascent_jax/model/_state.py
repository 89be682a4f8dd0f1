"""The point-mass state of a flight in its vertical plane (docs/model.md, "Equations of
motion")."""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._util import numeric_repr
from ._constants import R_EARTH_KM

__all__ = ["State"]


class State(eqx.Module):
    """Point-mass state in the vertical plane. Any leading batch shape.

    x_km: downrange, km. r_km: radius, km. V_kms: speed, km/s.
    gamma_rad: flight-path angle above the local horizontal, rad. m_kg: mass, kg.
    """

    x_km: Float[Array, "..."]
    r_km: Float[Array, "..."]
    V_kms: Float[Array, "..."]
    gamma_rad: Float[Array, "..."]
    m_kg: Float[Array, "..."]

    def __repr__(self) -> str:
        return numeric_repr(self)

    @classmethod
    def from_array(cls, y: Float[Array, "... 5"]) -> "State":
        return cls(y[..., 0], y[..., 1], y[..., 2], y[..., 3], y[..., 4])

    def to_array(self) -> Float[Array, "... 5"]:
        return jnp.stack([self.x_km, self.r_km, self.V_kms, self.gamma_rad, self.m_kg], axis=-1)

    @property
    def altitude_km(self) -> Float[Array, "..."]:
        return self.r_km - R_EARTH_KM
