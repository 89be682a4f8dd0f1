"""The constant-thrust motor of today's catalogue: T = ṁ g0 Isp for m_p / ṁ seconds.

Units: s, kg/s, kg, N.
"""

import equinox as eqx
import jax.numpy as jnp

from ._checks import check
from ._constants import G0_MS2
from ._table import MotorTable

__all__ = ["ConstantMotor"]


def _f64(x):
    return jnp.asarray(x, dtype=jnp.float64)


class ConstantMotor(eqx.Module):
    """Constant thrust ṁ g0 Isp and mass flow ṁ from ignition until the propellant is gone.

    Attributes:
        isp_s: specific impulse, s (> 0).
        mdot_kgs: mass flow, kg/s (> 0).
        propellant_kg: propellant mass, kg (> 0).
    """

    isp_s: jnp.ndarray = eqx.field(converter=_f64)
    mdot_kgs: jnp.ndarray = eqx.field(converter=_f64)
    propellant_kg: jnp.ndarray = eqx.field(converter=_f64)

    def __check_init__(self):
        check("ConstantMotor", "isp_s", self.isp_s, 0.0, lo_open=True)
        check("ConstantMotor", "mdot_kgs", self.mdot_kgs, 0.0, lo_open=True)
        check("ConstantMotor", "propellant_kg", self.propellant_kg, 0.0, lo_open=True)

    @property
    def thrust_N(self):
        """Thrust, N: ṁ g0 Isp."""
        return self.mdot_kgs * G0_MS2 * self.isp_s

    @property
    def burn_time_s(self):
        """Burn time, s: m_p / ṁ."""
        return self.propellant_kg / self.mdot_kgs

    def table(self) -> MotorTable:
        """Two knots, at 0 and at burnout, with the same thrust and mass flow."""
        two = jnp.ones(2)
        return MotorTable(t_s=jnp.stack([jnp.zeros(()), self.burn_time_s]),
                          thrust_N=self.thrust_N * two, mdot_kgs=self.mdot_kgs * two,
                          pressure_factor=two, exit_area_m2=0.0,
                          propellant_kg=self.propellant_kg)
