"""Steering: the thrust's angle δ(t) from the air-relative velocity, in the trajectory plane,
positive toward the local vertical (it raises γ) (docs/model.md, "Steering and limits").

δ(t) is piecewise linear in time between knots (t_s, angle_deg) and constant outside them;
δ = 0 everywhere is the study's gravity turn. It matters only while a motor burns: a coast has
no thrust to point.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._util import as_float_array, check_batch_shapes, is_concrete, numeric_repr

__all__ = ["MAX_STEERING_DEG", "Steering"]

MAX_STEERING_DEG = 90.0
"""|δ| at most this: beyond it the thrust would point backwards along the flight."""


class Steering(eqx.Module):
    """Knots of δ(t): times t_s (s, strictly increasing) and angles angle_deg (deg, |δ| ≤ 90),
    each of shape (..., K), K ≥ 1. Any leading batch shape (one program per member of a
    batch)."""

    t_s: Float[Array, "... K"]
    angle_deg: Float[Array, "... K"]

    def __init__(self, t_s: ArrayLike, angle_deg: ArrayLike):
        self.t_s = as_float_array("steering.t_s", t_s)
        self.angle_deg = as_float_array("steering.angle_deg", angle_deg)

    def __check_init__(self):
        t, a = self.t_s, self.angle_deg
        if np.ndim(t) < 1 or np.shape(t)[-1] < 1:
            raise ValueError(f"steering.t_s has shape {np.shape(t)}; expected at least one knot "
                             "(..., K), K >= 1")
        if np.shape(a)[-1:] != np.shape(t)[-1:]:
            raise ValueError(f"steering.angle_deg has {np.shape(a)[-1:]} knots but steering.t_s "
                             f"has {np.shape(t)[-1:]}; give one angle per knot time")
        check_batch_shapes({"steering.t_s": (t, 1), "steering.angle_deg": (a, 1)})
        if not is_concrete(self):
            return
        t_np, a_np = np.asarray(t), np.asarray(a)
        if not np.all(np.isfinite(t_np)):
            raise ValueError(f"steering.t_s = {t_np.tolist()} is not finite")
        if not np.all(np.isfinite(a_np)):
            raise ValueError(f"steering.angle_deg = {a_np.tolist()} is not finite")
        if np.any(np.diff(t_np, axis=-1) <= 0):
            raise ValueError(f"steering.t_s = {t_np.tolist()} is not strictly increasing; the "
                             "knot times must be sorted, each later than the last")
        if np.any(np.abs(a_np) > MAX_STEERING_DEG):
            bad = a_np[np.abs(a_np) > MAX_STEERING_DEG].ravel()[0]
            raise ValueError(f"steering.angle_deg = {bad:g} is outside the valid range "
                             f"[-{MAX_STEERING_DEG:g}, {MAX_STEERING_DEG:g}]")

    def __repr__(self) -> str:
        return numeric_repr(self)

    def angle_rad(self, t_s) -> Float[Array, "..."]:
        """δ at time t_s (s), rad: linear between knots, the end values outside them."""
        return jnp.deg2rad(jnp.interp(t_s, self.t_s, self.angle_deg))

    def rate_rad_s(self, t_s) -> Float[Array, "..."]:
        """dδ/dt at t_s, rad/s (0 outside the knots and between equal angles)."""
        t = jnp.asarray(t_s, dtype=float)
        if self.t_s.shape[-1] < 2:
            return jnp.zeros_like(t)
        slopes = jnp.diff(self.angle_deg) / jnp.diff(self.t_s)
        k = jnp.clip(jnp.searchsorted(self.t_s, t, side="right") - 1, 0, slopes.shape[-1] - 1)
        inside = (t >= self.t_s[0]) & (t < self.t_s[-1])
        return jnp.deg2rad(jnp.where(inside, slopes[k], 0.0))
