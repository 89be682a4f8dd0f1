"""Attitude steering in the local frame (docs/model.md, "Planet and staged vehicles"): the
thrust's pitch θ above the local horizontal and its heading ψ clockwise from north, each
piecewise linear between knots uniform in every phase's normalised time s ∈ [0, 1].

    u = cos θ (cos ψ n̂ + sin ψ ê) + sin θ û

with (û, ê, n̂) the local up, east and north at the vehicle's position. Knots per phase keep
their place when a design stretches a phase (a coast, a free cutoff), and every knot value may
be a design variable.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._util import as_float_array, is_concrete, numeric_repr

__all__ = ["Attitude", "attitude_angles_rad", "attitude_of", "local_basis", "thrust_direction"]


class Attitude(eqx.Module):
    """Knots of the thrust's pitch and heading, deg, each of shape (P, K): P phases, K ≥ 2
    knots per phase at s = 0, 1/(K−1), ..., 1 (with leading axes for a batch, `fly_staged_batch`).
    Pitch in [−90, 90]; heading any finite angle."""

    pitch_deg: Float[Array, "n_phases n_knots"]
    heading_deg: Float[Array, "n_phases n_knots"]

    def __init__(self, pitch_deg: ArrayLike, heading_deg: ArrayLike):
        self.pitch_deg = as_float_array("attitude.pitch_deg", pitch_deg)
        self.heading_deg = as_float_array("attitude.heading_deg", heading_deg)

    def __check_init__(self):
        p, h = self.pitch_deg, self.heading_deg
        if np.ndim(p) < 2 or np.shape(p)[-1] < 2:
            raise ValueError(f"attitude.pitch_deg has shape {np.shape(p)}; expected (phases, "
                             "knots) with at least 2 knots per phase (or a batch of them)")
        if np.shape(h) != np.shape(p):
            raise ValueError(f"attitude.heading_deg has shape {np.shape(h)} but "
                             f"attitude.pitch_deg has {np.shape(p)}; give both per knot")
        if not is_concrete(self):
            return
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(h))):
            raise ValueError("attitude.pitch_deg and heading_deg must be finite")
        if np.any(np.abs(np.asarray(p)) > 90.0):
            bad = np.asarray(p)[np.abs(np.asarray(p)) > 90.0].ravel()[0]
            raise ValueError(f"attitude.pitch_deg = {bad:g} is outside the valid range "
                             "[-90, 90]")

    def __repr__(self) -> str:
        return numeric_repr(self)

    @property
    def n_knots(self) -> int:
        return int(np.shape(self.pitch_deg)[-1])

    @classmethod
    def constant(cls, n_phases: int, n_knots: int, pitch_deg, heading_deg) -> "Attitude":
        """The same pitch and heading (deg) at every knot."""
        ones = np.ones((n_phases, n_knots))
        return cls(pitch_deg * ones, heading_deg * ones)


def attitude_angles_rad(pitch_deg_row, heading_deg_row, s):
    """(θ, ψ), rad, at normalised time s of one phase's knot rows (K,)."""
    knots = jnp.linspace(0.0, 1.0, pitch_deg_row.shape[-1])
    return (jnp.deg2rad(jnp.interp(s, knots, pitch_deg_row)),
            jnp.deg2rad(jnp.interp(s, knots, heading_deg_row)))


def local_basis(r_vec):
    """(up, east, north) unit vectors (3,) each, at a position r (3,) off the polar axis, with
    no sin or cos: east = ẑ × û / |ẑ × û|, north = û × east."""
    x, y, z = r_vec[0], r_vec[1], r_vec[2]
    rho = jnp.sqrt(x * x + y * y)
    r = jnp.sqrt(rho * rho + z * z)
    up = r_vec / r
    east = jnp.stack([-y / rho, x / rho, 0.0 * x])
    north = jnp.stack([-z * x / (rho * r), -z * y / (rho * r), rho / r])
    return up, east, north


def thrust_direction(pitch_rad, heading_rad, r_vec):
    """The inertial unit thrust direction (3,) of a pitch above the local horizontal and a
    heading clockwise from north (rad) at the position r (3,) km."""
    up, east, north = local_basis(r_vec)
    c = jnp.cos(pitch_rad)
    return (c * jnp.cos(heading_rad)) * north + (c * jnp.sin(heading_rad)) * east \
        + jnp.sin(pitch_rad) * up


def attitude_of(direction, r_vec):
    """(pitch, heading), rad, of a unit thrust direction (..., 3) at the position r (..., 3):
    the inverse of `thrust_direction` (heading in (−π, π], 0 where the thrust is vertical)."""
    up, east, north = jax.vmap(local_basis)(jnp.reshape(r_vec, (-1, 3)))
    u = jnp.reshape(direction, (-1, 3))
    pitch = jnp.arcsin(jnp.clip(jnp.sum(u * up, axis=-1), -1.0, 1.0))
    heading = jnp.arctan2(jnp.sum(u * east, axis=-1), jnp.sum(u * north, axis=-1))
    shape = jnp.shape(r_vec)[:-1]
    return jnp.reshape(pitch, shape), jnp.reshape(heading, shape)
