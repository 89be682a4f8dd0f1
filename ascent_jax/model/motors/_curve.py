"""A measured or published thrust curve (RASP `.eng`, CSV) as a motor.

Units: s, N, kg; the RASP header's diameter and length are in mm, as in the file.

The thrust is used as given (no ambient correction: exit area 0). The mass flow is taken
proportional to thrust, ṁ(t) = F(t) m_p / I_total, with I_total the trapezoid integral of the
table, so that ∫ṁ dt = m_p exactly on the piecewise-linear table.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._checks import FieldError, check, concrete
from ._constants import G0_MS2, MAX_ISP_S
from ._table import MotorTable

__all__ = ["ThrustCurve"]


def _f64(x):
    return jnp.asarray(x, dtype=jnp.float64)


class ThrustCurve(eqx.Module):
    """A thrust-time table with its propellant mass and its RASP header.

    Attributes:
        t_s: times, s, (K,), strictly increasing, t_s[0] >= 0 (the loaders put the implied
            (0, 0) point first when a file starts later).
        thrust_N: thrust, N, (K,), >= 0, used as given, not 0 everywhere.
        propellant_kg: propellant mass, kg (> 0), at least the total impulse / (MAX_ISP_S g0)
            (a delivered Isp of at most 1000 s).
        name, delays, manufacturer: RASP header text (static).
        diameter_mm, length_mm: case diameter and length, mm (static, header only).
        total_kg: loaded motor mass, kg (static, header only).
    """

    t_s: jnp.ndarray = eqx.field(converter=_f64)
    thrust_N: jnp.ndarray = eqx.field(converter=_f64)
    propellant_kg: jnp.ndarray = eqx.field(converter=_f64)
    name: str = eqx.field(static=True, default="motor")
    diameter_mm: float = eqx.field(static=True, default=0.0)
    length_mm: float = eqx.field(static=True, default=0.0)
    delays: str = eqx.field(static=True, default="0")
    total_kg: float = eqx.field(static=True, default=0.0)
    manufacturer: str = eqx.field(static=True, default="ascent_jax")

    def __check_init__(self):
        if self.t_s.ndim != 1 or self.t_s.shape[0] < 2 or self.thrust_N.shape != self.t_s.shape:
            raise FieldError("ThrustCurve", "t_s", f"shape {self.t_s.shape}",
                             f"needs shape (K,), K >= 2, the same as thrust_N's "
                             f"{self.thrust_N.shape}")
        check("ThrustCurve", "t_s", self.t_s[0], 0.0)
        if concrete(self.t_s):
            steps = np.diff(np.asarray(self.t_s))
            if np.any(steps <= 0):
                i = int(np.flatnonzero(steps <= 0)[0]) + 1
                raise FieldError("ThrustCurve", "t_s", float(self.t_s[i]),
                                 f"is not after the previous time {float(self.t_s[i - 1]):g} s",
                                 index=i)
        check("ThrustCurve", "thrust_N", self.thrust_N, 0.0)
        check("ThrustCurve", "propellant_kg", self.propellant_kg, 0.0, lo_open=True)
        for field in ("diameter_mm", "length_mm", "total_kg"):
            check("ThrustCurve", field, getattr(self, field), 0.0)
        if concrete(self.t_s, self.thrust_N, self.propellant_kg):
            self._check_delivered()

    def _check_delivered(self):
        # A curve with no impulse would fly as a 0/0 Isp, and one whose impulse its propellant
        # could not deliver (a mass or a thrust unit off by 1000) as a motor from no chemistry.
        impulse = float(self.total_impulse_Ns)
        if not impulse > 0:
            raise FieldError("ThrustCurve", "thrust_N", 0.0, "at every point: the thrust "
                             "curve has no thrust (its total impulse is 0 N s)")
        isp = impulse / (float(self.propellant_kg) * G0_MS2)
        if isp > MAX_ISP_S:
            raise FieldError("ThrustCurve", "propellant_kg", self.propellant_kg,
                             f"kg is too little for the curve's {impulse:.6g} N s: its "
                             f"delivered Isp would be {isp:.4g} s, above the {MAX_ISP_S:g} s "
                             "no chemical propellant reaches (docs/model.md, \"Motors as they "
                             "burn\")")

    @property
    def total_impulse_Ns(self):
        """Trapezoid integral of the thrust, N s."""
        return jnp.sum(0.5 * jnp.diff(self.t_s) * (self.thrust_N[:-1] + self.thrust_N[1:]))

    @property
    def burn_time_s(self):
        """Time of the last point, s."""
        return self.t_s[-1]

    def table(self) -> MotorTable:
        """The curve as a MotorTable: the same knots, ṁ ∝ thrust, exit area 0."""
        impulse = self.total_impulse_Ns
        mdot = self.thrust_N * self.propellant_kg / jnp.where(impulse > 0, impulse, 1.0)
        return MotorTable(t_s=self.t_s, thrust_N=self.thrust_N, mdot_kgs=mdot,
                          pressure_factor=jnp.ones_like(self.t_s), exit_area_m2=0.0,
                          propellant_kg=self.propellant_kg)

    @classmethod
    def from_table(cls, table: MotorTable, ambient_Pa=0.0, **header) -> "ThrustCurve":
        """The thrust of any MotorTable at a constant ambient pressure (Pa) as a curve, e.g. to
        export a grain motor as `.eng`. Repeated knot times (a grain burning out) keep their
        last value, so times strictly increase. A cubic table (a grain's) is sampled at three
        more points inside each knot interval, so that the curve's lines stay as close to it
        as the knots of a linear table four times as dense. Needs concrete values (not under
        jit)."""
        from ._table import thrust_at

        t = np.asarray(table.t_s)
        if float(table.cubic):
            width = np.diff(t)
            start, wide = t[:-1][width > 0], width[width > 0]
            t = np.sort(np.concatenate([t, *(start + frac * wide for frac in (0.25, 0.5, 0.75))]))
        keep = np.append(np.diff(t) > 0, True)
        f = np.asarray(thrust_at(table, jnp.asarray(t), ambient_Pa))
        return cls(t_s=t[keep], thrust_N=f[keep], propellant_kg=table.propellant_kg, **header)
