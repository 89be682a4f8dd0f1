"""The coordinates a flight is integrated in (docs/model.md, "Launch site and the rotating
Earth"): the planar form on a non-rotating Earth, the Cartesian 3-D form otherwise. `fly` and the
sweep's prefix take from here the state vector, its vector field, its impact condition, the
error norm and the way back to a `State`; `form_of` picks the form of a scenario.

A form's state is a flat array (..., size) outside the solver; inside diffrax it is the form's
`tree` of it:

- `PLANAR`: flat (x, r, V, γ, m, θ), the study's state and the central angle θ flown from the
  launch site in the launch plane; in diffrax the pair ((x, r, V, γ, m), θ). θ does not feed
  back and the error norm leaves it out, so the study's five follow exactly the steps, and
  the arithmetic, they follow without it (the pair keeps the five in one array of their own).
- `CARTESIAN`: (x, r_x, r_y, r_z, v_x, v_y, v_z, m) in the inertial frame, flat in diffrax too.
"""

import dataclasses

import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ..model import (
    R_EARTH_KM,
    State,
    cartesian_phase_vector_field,
    phase_vector_field,
)

__all__ = ["CARTESIAN", "IMPACT_MARGIN_KM", "PLANAR", "Form", "form_of"]

IMPACT_MARGIN_KM = 1e-6
"""Impact is declared 1 mm below the surface, so that the launch state (h = 0 exactly) is not
itself an event."""


def _xp(y):
    # NumPy for NumPy input (the sweep's host-side peaks keep NumPy's rounding), else JAX.
    return np if isinstance(y, np.ndarray) else jnp


def _planar_field(s, y, args):
    tau = args[0]
    y5, _ = y
    # θ̇ = V cos γ / r, the central angle flown.
    return phase_vector_field(s, y5, args), tau * (y5[2] * jnp.cos(y5[3]) / y5[1])


@dataclasses.dataclass(frozen=True)
class Form:
    """One choice of integration coordinates (see the module docstring)."""

    name: str
    size: int
    mass_index: int

    # ---- flat arrays and the solver's tree ---------------------------------------------------

    def tree(self, y):
        """The solver's state of a flat state vector."""
        return (y[..., :5], y[..., 5]) if self.name == "planar" else y

    def flat(self, y):
        """The flat state vector of the solver's state."""
        if self.name == "planar":
            return jnp.concatenate([y[0], jnp.asarray(y[1])[..., None]], axis=-1)
        return y

    def vector_field(self, s, y, args):
        """dy/ds in a phase's normalised time, on the solver's tree; args = (τ s, thrust kN,
        ṁ kg/s, vehicle, scenario)."""
        if self.name == "planar":
            return _planar_field(s, y, args)
        return cartesian_phase_vector_field(s, y, args)

    def norm(self, scaled_error):
        """The step controller's norm of a scaled error tree (RMS; the planar form's θ left
        out)."""
        if self.name == "planar":
            return optx.rms_norm(scaled_error[0])
        return optx.rms_norm(scaled_error)

    def tree_radius(self, y):
        return y[0][1] if self.name == "planar" else self.radius(y)

    def tree_air(self, y, scenario):
        """(altitude km, speed relative to the air km/s, mass kg) of the solver's state."""
        if self.name == "planar":
            return y[0][1] - R_EARTH_KM, y[0][2], y[0][4]
        omega = scenario.earth_rotation_rad_s
        ux, uy, uz = y[4] + omega * y[2], y[5] - omega * y[1], y[6]
        return (self.radius(y) - R_EARTH_KM, jnp.sqrt(ux * ux + uy * uy + uz * uz), y[7])

    def impact_condition(self, t, y, args, **kwargs):
        """diffrax event condition of a ground impact: the altitude 1 mm below the surface."""
        # The altitude plus the margin (not r minus a precomputed level): the root finder
        # drives this expression to zero, and its rounding fixes the impact time's bits.
        return self.tree_radius(y) - R_EARTH_KM + IMPACT_MARGIN_KM

    # ---- flat state vectors ------------------------------------------------------------------

    def initial(self, state: State, scenario):
        """The flat state vector of `state` at t = 0."""
        if self.name == "planar":
            return jnp.stack([state.x_km, state.r_km, state.V_kms, state.gamma_rad,
                              state.m_kg, jnp.zeros_like(state.x_km)], axis=-1)
        return state.to_cartesian(0.0, scenario.earth_rotation_rad_s)

    def to_state(self, y, t_s, scenario, site=None) -> State:
        """The `State` of flat state vectors y (..., size) at times t_s (broadcast). `site`
        (φ0, λ0, ψ0, rad, broadcastable against y[..., 0]) overrides the scenario's launch
        site, e.g. with a trailing axis for the phases of a batch."""
        if self.name == "planar":
            return State.from_planar(y, scenario.site_rad() if site is None else site)
        return State.from_cartesian(y, t_s, scenario.earth_rotation_rad_s)

    def radius(self, y):
        if self.name == "planar":
            return y[..., 1]
        return _xp(y).sqrt(y[..., 1] ** 2 + y[..., 2] ** 2 + y[..., 3] ** 2)

    def radial_rate(self, y):
        if self.name == "planar":
            return y[..., 2] * _xp(y).sin(y[..., 3])
        return (y[..., 1] * y[..., 4] + y[..., 2] * y[..., 5] + y[..., 3] * y[..., 6]) / \
            self.radius(y)

    def radial_horizontal(self, y):
        """(r km, radial speed km/s, horizontal speed km/s), inertial, of flat state vectors
        (..., size): what an ignition trigger's Keplerian prediction needs."""
        if self.name == "planar":
            return y[..., 1], y[..., 2] * jnp.sin(y[..., 3]), y[..., 2] * jnp.cos(y[..., 3])
        v_r = self.radial_rate(y)
        v2 = y[..., 4] ** 2 + y[..., 5] ** 2 + y[..., 6] ** 2
        return self.radius(y), v_r, jnp.sqrt(jnp.maximum(v2 - v_r * v_r, 0.0))

    def radius_speed_angle(self, y):
        """(r km, V km/s, γ rad), inertial, of flat state vectors (..., size): what the orbit
        needs, without the place on the globe."""
        if self.name == "planar":
            return y[..., 1], y[..., 2], y[..., 3]
        xp = _xp(y)
        r = self.radius(y)
        v = xp.sqrt(y[..., 4] ** 2 + y[..., 5] ** 2 + y[..., 6] ** 2)
        v_r = self.radial_rate(y)
        return r, v, xp.arctan2(v_r, xp.sqrt(xp.maximum(v * v - v_r * v_r, 0.0)))


PLANAR = Form("planar", 6, 4)
CARTESIAN = Form("cartesian", 8, 7)


def form_of(scenario) -> Form:
    """The form a flight of `scenario` integrates in."""
    return CARTESIAN if scenario.cartesian else PLANAR
