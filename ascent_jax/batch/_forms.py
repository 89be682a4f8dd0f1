"""The batched kernel's coordinates (docs/model.md, "Launch site and the rotating Earth"), one
form per `flight` form. Each gives the kernel its tuple state, its right-hand side, the radius
and radial speed (for the impact and the peak altitude), and the map of an error to
(x, r, V, γ, m), in which the step controller measures it as `fly`'s does.

- `POLAR` (with `flight.PLANAR`): (x, r, v_r, v_t, m, θ): `polar_equations_of_motion` and
  θ̇ = v_t / r. No sin, cos or 1/V in the right-hand side.
- `CARTESIAN_KERNEL` (with `flight.CARTESIAN`): (x, r⃗, v⃗, m), `cartesian_equations_of_motion`.
  Its error is measured as the position's error |δr⃗|, the relative speed's and the relative
  velocity's direction: an absolute tolerance on velocity components would allow, at the
  launch speed of 0.01 km/s, an error in the direction of flight that the gravity turn then
  amplifies.
"""

import dataclasses

import jax
import jax.numpy as jnp

from ..model import (
    R_EARTH_KM,
    V_FLOOR_KMS,
    cartesian_equations_of_motion,
    density_kgm3,
    gravity,
    polar_equations_of_motion,
)

__all__ = ["CARTESIAN_KERNEL", "POLAR", "KernelForm", "kernel_form"]


def abs_angle(vr, vt):
    """|atan2(v_r, v_t)| to 0.005 rad, for tolerance scales only (XLA's atan2 costs as much as
    a third of a Runge–Kutta stage on CPU)."""
    ar, at = jnp.abs(vr), jnp.abs(vt)
    big = jnp.maximum(ar, at)
    z = jnp.minimum(ar, at) / jnp.where(big > 0, big, 1.0)
    theta = z * (0.25 * jnp.pi + 0.273 * (1.0 - z))
    theta = jnp.where(ar > at, 0.5 * jnp.pi - theta, theta)
    return jnp.where(vt < 0, jnp.pi - theta, theta)


@dataclasses.dataclass(frozen=True)
class KernelForm:
    name: str
    size: int
    mass_index: int

    # ---- between the flight's state vector and the kernel's tuple --------------------------

    def to_kernel(self, y):
        """The flight form's array (..., size) → the kernel's tuple."""
        if self.name == "polar":
            x, r, v, gamma, m, theta = (y[..., i] for i in range(6))
            return (x, r, v * jnp.sin(gamma), v * jnp.cos(gamma), m, theta)
        return tuple(y[..., i] for i in range(self.size))

    def from_kernel(self, y):
        """The kernel's tuple → the flight form's array (..., size)."""
        if self.name == "polar":
            x, r, vr, vt, m, theta = y
            return jnp.stack([x, r, jnp.sqrt(vr * vr + vt * vt), jnp.arctan2(vr, vt), m, theta],
                             axis=-1)
        return jnp.stack(y, axis=-1)

    # ---- the dynamics ----------------------------------------------------------------------

    def rhs(self, y, thrust, mdot, vehicle, scenario, delta=None):
        """dy/dt as a tuple (δ: the steering angle, rad, or None for the gravity turn)."""
        if self.name == "polar":
            d = polar_equations_of_motion(y[:5], thrust, mdot, vehicle, scenario, delta)
            return (*d, y[3] * (1.0 / y[1]))  # 1/r shared with the dynamics' own
        return cartesian_equations_of_motion(y, thrust, mdot, vehicle, scenario, delta)

    def air(self, y, scenario):
        """What the loads need of the state, apart from the thrust: (ρ kg/m³, dρ/dt, V_rel
        km/s, the part of dV_rel/dt that neither thrust nor drag makes, km/s²)."""
        r = self.radius(y)
        rdot = self.radial_rate(y)
        rho, rho_dot = jax.jvp(lambda h: density_kgm3(h, scenario), (r - R_EARTH_KM,), (rdot,))
        g = gravity(r, scenario)
        if self.name == "polar":
            v = jnp.sqrt(y[2] * y[2] + y[3] * y[3])
            return rho, rho_dot, v, -g * y[2] / jnp.maximum(v, V_FLOOR_KMS)
        omega = scenario.earth_rotation_rad_s
        ux, uy, uz = self._relative(y, scenario)
        v = jnp.sqrt(ux * ux + uy * uy + uz * uz)
        # d v_rel/dt = a − ω × v: gravity's part along v_rel, and the frame's.
        along = (-g * (ux * y[1] + uy * y[2] + uz * y[3]) / r
                 - omega * (uy * y[4] - ux * y[5]))
        return rho, rho_dot, v, along / jnp.maximum(v, V_FLOOR_KMS)

    def radius(self, y):
        if self.name == "polar":
            return y[1]
        return jnp.sqrt(y[1] * y[1] + y[2] * y[2] + y[3] * y[3])

    def radial_rate(self, y):
        if self.name == "polar":
            return y[2]
        return (y[1] * y[4] + y[2] * y[5] + y[3] * y[6]) / self.radius(y)

    def radial_horizontal(self, y):
        """(r km, radial speed km/s, horizontal speed km/s), inertial (an ignition trigger's
        inputs, as `flight.Form.radial_horizontal`)."""
        if self.name == "polar":
            return y[1], y[2], y[3]
        v_r = self.radial_rate(y)
        v2 = y[4] * y[4] + y[5] * y[5] + y[6] * y[6]
        return self.radius(y), v_r, jnp.sqrt(jnp.maximum(v2 - v_r * v_r, 0.0))

    # ---- the error as (x, r, V, γ, m) ------------------------------------------------------

    def speed_angle(self, y, scenario):
        """(x, r, V, |γ|, m) of y, as a tuple (|γ| approximate, `abs_angle`), V and γ relative
        to the air."""
        if self.name == "polar":
            return (y[0], y[1], jnp.sqrt(y[2] * y[2] + y[3] * y[3]), abs_angle(y[2], y[3]), y[4])
        r = self.radius(y)
        ux, uy, uz = self._relative(y, scenario)
        v2 = ux * ux + uy * uy + uz * uz
        radial = (ux * y[1] + uy * y[2] + uz * y[3]) / r
        ground = jnp.sqrt(jnp.maximum(v2 - radial * radial, 0.0))
        return (y[0], r, jnp.sqrt(v2), abs_angle(radial, ground), y[7])

    def as_speed_angle(self, y, dy, scenario):
        """A perturbation dy of y, mapped to first order to (x, r, V, γ, m) (for the error
        norm; the Cartesian form takes the position's error |δr⃗| and the velocity's turn as the
        angle)."""
        if self.name == "polar":
            _, _, vr, vt, _, _ = y
            inv_v = 1.0 / jnp.maximum(jnp.sqrt(vr * vr + vt * vt), 1e-30)
            return (dy[0], dy[1], (vr * dy[2] + vt * dy[3]) * inv_v,
                    (vt * dy[2] - vr * dy[3]) * (inv_v * inv_v), dy[4])
        omega = scenario.earth_rotation_rad_s
        ux, uy, uz = self._relative(y, scenario)
        v = jnp.maximum(jnp.sqrt(ux * ux + uy * uy + uz * uz), 1e-30)
        dux, duy, duz = dy[4] + omega * dy[2], dy[5] - omega * dy[1], dy[6]
        along = (ux * dux + uy * duy + uz * duz) / v
        across2 = jnp.maximum(dux * dux + duy * duy + duz * duz - along * along, 0.0)
        return (dy[0], jnp.sqrt(dy[1] * dy[1] + dy[2] * dy[2] + dy[3] * dy[3]), along,
                jnp.sqrt(across2) / v, dy[7])

    @staticmethod
    def _relative(y, scenario):
        omega = scenario.earth_rotation_rad_s
        return y[4] + omega * y[2], y[5] - omega * y[1], y[6]


POLAR = KernelForm("polar", 6, 4)
CARTESIAN_KERNEL = KernelForm("cartesian", 8, 7)


def kernel_form(scenario) -> KernelForm:
    """The kernel form of a scenario's flights."""
    return CARTESIAN_KERNEL if scenario.cartesian else POLAR
