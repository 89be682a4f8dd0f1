"""The launch state and the environment of a flight (docs/model.md, "Equations of motion",
"Launch site and the rotating Earth" and "Phases and end of flight")."""

from typing import Literal

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._util import check_batch_shapes, check_choice, check_range, is_concrete
from ._atmosphere import ExponentialAtmosphere, FunctionAtmosphere
from ._constants import MU_KM3_S2, OMEGA_EARTH_RAD_S, R_EARTH_KM
from ._cycles import CycleSteering
from ._frames import basis
from ._guidance import Guidance
from ._parameters import check_field, domain_of
from ._state import State
from ._steering import Steering
from ._vehicle import Vehicle

__all__ = ["EQUATIONS", "Scenario", "static_atmosphere"]

EQUATIONS = ("auto", "planar", "cartesian")
"""Values of `Scenario.equations`."""


def _rotation_rate(value) -> float:
    # Static (it picks the equations at trace time), so a plain number: refuse anything else
    # here, with the field's name, rather than as an obscure hashing error under jit.
    try:
        if isinstance(value, bool | str) or not float(value) == float(value):
            raise TypeError
        rate = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"earth_rotation_rad_s = {value!r} is not a number; valid range "
                         f"{domain_of('earth_rotation_rad_s').domain()} rad/s "
                         f"({OMEGA_EARTH_RAD_S!r} for the Earth)") from None
    check_field("earth_rotation_rad_s", rate)
    return rate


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
    downrange: "flat" (ẋ = V cos γ, the study) or "round" (ẋ = (R_E/r) V cos γ), with V, γ
        relative to the ground.
    latitude_deg, longitude_deg: the launch site, geocentric, on the sphere of radius R_E
        (0, 0). azimuth_deg: the launch heading, clockwise from north (90: due east).
    earth_rotation_rad_s: the Earth's rotation rate ω, rad/s (0: the study's non-rotating
        Earth; `OMEGA_EARTH_RAD_S` for the real one). A plain number, not an array: it chooses
        the equations. V0 and γ0 are relative to the turning Earth.
    equations: "auto" (default: the planar equations on a non-rotating Earth, the Cartesian
        3-D ones on a rotating Earth), "planar" (only with ω = 0) or "cartesian" (always 3-D,
        e.g. to check the two against each other).
    steering: a `Steering` program δ(t) of the thrust (None: the gravity turn, δ = 0), or a
        guided flight's recorded `CycleSteering`, flown open loop.
    guidance: a `Guidance` (the ignition triggers of stages 2 and 3; None: the design's fixed
        coasts, the default).
    """

    v0_kms: Float[Array, ""] = 0.01
    gamma0_deg: Float[Array, ""] = 70.0
    t_final_s: Float[Array, ""] = 555.0
    r0_km: Float[Array, ""] = R_EARTH_KM
    mu_km3_s2: Float[Array, ""] = MU_KM3_S2
    atmosphere: eqx.Module = ExponentialAtmosphere()
    density_scale: Float[Array, ""] = 1.0
    downrange: Literal["flat", "round"] = eqx.field(static=True, default="flat")
    latitude_deg: Float[Array, ""] = 0.0
    longitude_deg: Float[Array, ""] = 0.0
    azimuth_deg: Float[Array, ""] = 90.0
    earth_rotation_rad_s: float = eqx.field(static=True, default=0.0, converter=_rotation_rate)
    equations: Literal["auto", "planar", "cartesian"] = eqx.field(static=True, default="auto")
    steering: Steering | CycleSteering | None = None
    guidance: Guidance | None = None

    @property
    def cartesian(self) -> bool:
        """True when a flight of this scenario integrates the Cartesian 3-D equations."""
        return self.equations == "cartesian" or (self.equations == "auto"
                                                 and self.earth_rotation_rad_s != 0.0)

    def __check_init__(self):
        check_choice("downrange", self.downrange, ("flat", "round"))
        check_choice("equations", self.equations, EQUATIONS)
        if self.steering is not None and not isinstance(self.steering, Steering | CycleSteering):
            raise ValueError(f"steering = {self.steering!r} is not a Steering (knot times "
                             "t_s and angles angle_deg), a CycleSteering (a guided flight's "
                             "record) or None")
        if self.guidance is not None and not isinstance(self.guidance, Guidance):
            raise ValueError(f"guidance = {self.guidance!r} is not a Guidance or None")
        if self.equations == "planar" and self.earth_rotation_rad_s != 0.0:
            raise ValueError(f"equations = 'planar' needs earth_rotation_rad_s = 0, not "
                             f"{self.earth_rotation_rad_s!r}: a turning Earth takes the flight "
                             "out of its launch plane; use 'auto' or 'cartesian'")
        if not callable(self.atmosphere):
            raise ValueError(f"atmosphere = {self.atmosphere!r} is not an atmosphere model (a "
                             "callable h_km -> kg/m³, e.g. ExponentialAtmosphere())")
        fields = dict(v0_kms=self.v0_kms, gamma0_deg=self.gamma0_deg, t_final_s=self.t_final_s,
                      r0_km=self.r0_km, mu_km3_s2=self.mu_km3_s2,
                      density_scale=self.density_scale, latitude_deg=self.latitude_deg,
                      longitude_deg=self.longitude_deg, azimuth_deg=self.azimuth_deg)
        for name, value in fields.items():
            if not is_concrete(value):
                return
            check_range(name, value)  # a number, finite
        check_batch_shapes({name: (value, 0) for name, value in fields.items()})
        for name, value in fields.items():
            check_field(name, value)

    def site_rad(self):
        """(latitude, longitude, azimuth) of the launch, rad."""
        return tuple(jnp.deg2rad(jnp.asarray(a, dtype=float))
                     for a in (self.latitude_deg, self.longitude_deg, self.azimuth_deg))

    def initial_state(self, vehicle: Vehicle) -> State:
        """The state at t = 0: at the site, at r0, with V0 and γ0 relative to the ground along
        the azimuth, made inertial by adding the ground's own velocity ω × r (east, ω r cos φ)."""
        gamma0 = jnp.deg2rad(jnp.asarray(self.gamma0_deg, dtype=float))
        lat, lon, azimuth = self.site_rad()
        zero = jnp.zeros_like(gamma0 + lat + lon + azimuth)
        r0 = jnp.asarray(self.r0_km, dtype=float) + zero
        v0 = jnp.asarray(self.v0_kms, dtype=float) + zero
        if self.earth_rotation_rad_s == 0.0:
            return State(x_km=zero, r_km=r0, V_kms=v0, gamma_rad=gamma0 + zero,
                         m_kg=vehicle.liftoff_mass_kg, latitude_rad=lat + zero,
                         longitude_rad=lon + zero, heading_rad=azimuth + zero)
        up, east, north = basis(lat, lon)
        horizontal = v0 * jnp.cos(gamma0)
        v_vec = ((horizontal * jnp.cos(azimuth))[..., None] * north
                 + (horizontal * jnp.sin(azimuth)
                    + self.earth_rotation_rad_s * r0 * jnp.cos(lat))[..., None] * east
                 + (v0 * jnp.sin(gamma0))[..., None] * up)
        v_up = jnp.sum(v_vec * up, axis=-1)
        v_north = jnp.sum(v_vec * north, axis=-1)
        v_east = jnp.sum(v_vec * east, axis=-1)
        v_h = jnp.hypot(v_north, v_east)
        return State(x_km=zero, r_km=r0, V_kms=jnp.hypot(v_h, v_up),
                     gamma_rad=jnp.arctan2(v_up, v_h), m_kg=vehicle.liftoff_mass_kg,
                     latitude_rad=lat + zero, longitude_rad=lon + zero,
                     heading_rad=jnp.arctan2(v_east, v_north))


def static_atmosphere(scenario: Scenario) -> Scenario:
    """`scenario` with a plain-function atmosphere (not an equinox.Module) wrapped in a
    `FunctionAtmosphere`, so that every leaf of the scenario is an array; as given otherwise."""
    if isinstance(scenario.atmosphere, eqx.Module):
        return scenario
    import dataclasses

    return dataclasses.replace(scenario, atmosphere=FunctionAtmosphere(scenario.atmosphere))
