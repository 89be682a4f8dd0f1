"""Steering commanded in guidance cycles, and the record of a guided flight's control
(docs/model.md, "Closed-loop steering").

Closed-loop guidance commands, at the start t_k of each major cycle of a burn, a steering angle
that is linear in time until the next cycle: δ(t) = angle_k + rate_k (t − t_k). A
`CycleSteering` holds those commands for the guided burns of stages 2 and 3 (one window each,
from the burn's first cycle to its burnout) over an open-loop `Steering` (or the gravity turn)
that holds everywhere else. A guided flight returns it as its record; `fly` flies one as an
ordinary open-loop program, which re-flies the guided flight.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._util import is_concrete, numeric_repr
from ._steering import MAX_STEERING_DEG, Steering

__all__ = ["CycleSteering"]


class CycleSteering(eqx.Module):
    """δ(t) commanded in cycles (module docstring).

    t_s, angle_deg, rate_deg_s: shape (2, K): the start time (s) of each cycle of the guided
        burns of stages 2 and 3, its angle at that time (deg, |δ| ≤ 90) and rate (deg/s);
        +inf times (any angle and rate) for cycles that did not happen. Within a window the
        times increase.
    in_plane: shape (2, K): cos ψ of each cycle's yaw ψ, the thrust turned out of the
        trajectory plane (1: none). The planar equations follow the part of the thrust in the
        plane, T cos ψ; the other part turns the plane, which they do not follow.
    end_s: shape (2,): each window's end, the burnout, s (+inf for an unguided burn).
    base: the open-loop steering outside the windows (None: δ = 0, the gravity turn).
    """

    t_s: Float[Array, "2 K"]
    angle_deg: Float[Array, "2 K"]
    rate_deg_s: Float[Array, "2 K"]
    in_plane: Float[Array, "2 K"]
    end_s: Float[Array, "2"]
    base: Steering | None = None

    def __check_init__(self):
        shapes = [np.shape(a) for a in (self.t_s, self.angle_deg, self.rate_deg_s,
                                        self.in_plane)]
        if shapes[0][-2:-1] != (2,) or any(s != shapes[0] for s in shapes):
            raise ValueError(f"CycleSteering: t_s, angle_deg, rate_deg_s and in_plane have "
                             f"shapes {shapes}; expected one (2, K) each")
        if self.base is not None and not isinstance(self.base, Steering):
            raise ValueError(f"CycleSteering.base = {self.base!r} is not a Steering or None")
        if not is_concrete((self.t_s, self.angle_deg)):
            return
        t, a = np.asarray(self.t_s), np.asarray(self.angle_deg)
        used = np.isfinite(t)
        if np.any(np.diff(np.where(used, t, np.inf), axis=-1) <= 0):
            raise ValueError(f"CycleSteering.t_s = {t.tolist()} does not increase within a "
                             "window (unused cycles are +inf, at the end)")
        if np.any(np.abs(a[used]) > MAX_STEERING_DEG):
            raise ValueError(f"CycleSteering.angle_deg = {a[used].tolist()} is outside the valid "
                             f"range [-{MAX_STEERING_DEG:g}, {MAX_STEERING_DEG:g}]")
        c = np.asarray(self.in_plane)[used]
        if np.any((c < 0) | (c > 1)):
            raise ValueError(f"CycleSteering.in_plane = {c.tolist()} is outside the valid range "
                             "[0, 1] (cos of the yaw)")

    def _window(self, t_s, w):
        """(inside, angle deg, rate deg/s, in-plane factor) of window w at time t_s."""
        starts = self.t_s[..., w, :]
        inside = (t_s >= starts[..., 0]) & (t_s <= self.end_s[..., w])
        # The last cycle that has started: a one-hot pick, which vmaps without a gather.
        count = jnp.sum(starts <= t_s[..., None], axis=-1)
        pick = jnp.arange(starts.shape[-1]) == jnp.maximum(count - 1, 0)[..., None]
        t_k = jnp.sum(jnp.where(pick, jnp.where(jnp.isfinite(starts), starts, 0.0), 0.0), -1)
        angle = jnp.sum(jnp.where(pick, self.angle_deg[..., w, :], 0.0), axis=-1)
        rate = jnp.sum(jnp.where(pick, self.rate_deg_s[..., w, :], 0.0), axis=-1)
        factor = jnp.sum(jnp.where(pick, self.in_plane[..., w, :], 0.0), axis=-1)
        return inside, angle + rate * jnp.where(inside, t_s - t_k, 0.0), rate, factor

    def _at(self, t_s, pick, outside):
        """`pick(angle deg, rate deg/s, cos ψ)` of the window that holds t_s, else `outside`."""
        out = outside
        for w in (1, 0):
            inside, angle, rate, factor = self._window(t_s, w)
            out = jnp.where(inside, pick(angle, rate, factor), out)
        return out

    def angle_rad(self, t_s) -> Float[Array, "..."]:
        """δ at time t_s (s), rad: the cycle's command inside a window, the base outside."""
        t_s = jnp.asarray(t_s, dtype=float)
        base = jnp.zeros_like(t_s) if self.base is None else self.base.angle_rad(t_s)
        return self._at(t_s, lambda a, r, c: jnp.deg2rad(a), base)

    def thrust_factor(self, t_s) -> Float[Array, "..."]:
        """cos ψ at t_s: the part of the thrust in the trajectory plane (1 outside windows)."""
        t_s = jnp.asarray(t_s, dtype=float)
        return self._at(t_s, lambda a, r, c: c, jnp.ones_like(t_s))

    def rate_rad_s(self, t_s) -> Float[Array, "..."]:
        """dδ/dt at t_s, rad/s."""
        t_s = jnp.asarray(t_s, dtype=float)
        base = jnp.zeros_like(t_s) if self.base is None else self.base.rate_rad_s(t_s)
        return self._at(t_s, lambda a, r, c: jnp.deg2rad(r), base)

    def finite(self):
        """True where the commands are finite numbers and no time is NaN (+inf times mark
        cycles that did not happen)."""
        ok = jnp.all(jnp.isfinite(self.angle_deg) & jnp.isfinite(self.rate_deg_s)
                     & jnp.isfinite(self.in_plane))
        return ok & ~jnp.any(jnp.isnan(self.t_s)) & ~jnp.any(jnp.isnan(self.end_s))

    def jump_times(self) -> Float[Array, "... n"]:
        """Every cycle start and window end (s, +inf where unused), flattened: where δ or its
        rate jumps, so that a solver steps onto them."""
        return jnp.concatenate([self.t_s.reshape(self.t_s.shape[:-2] + (-1,)), self.end_s],
                               axis=-1)

    def rows(self) -> list[tuple[int, float, float, float, float]]:
        """(stage, t_s, angle_deg, rate_deg_s, yaw_deg) of every cycle that happened (one
        flight)."""
        t, a, r, c = (np.asarray(x, dtype=float) for x in (self.t_s, self.angle_deg,
                                                           self.rate_deg_s, self.in_plane))
        yaw = np.rad2deg(np.arccos(np.clip(c, 0.0, 1.0)))
        return [(w + 2, float(t[w, k]), float(a[w, k]), float(r[w, k]), float(yaw[w, k]))
                for w in range(2) for k in range(t.shape[-1]) if np.isfinite(t[w, k])]

    def __repr__(self) -> str:
        return numeric_repr(self)
