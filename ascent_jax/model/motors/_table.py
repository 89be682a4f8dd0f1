"""The flight-ready table every motor kind produces, and the pure functions that fly it.

Units: s, N, kg/s, m², Pa, kg.

Thrust, mass flow and the pressure-thrust factor are zero before the first knot and after the
last. Between knots they are linear, or, for a table that carries their rates at the knots (a
grain simulated by internal ballistics), the cubic Hermite through the knots' values and rates:
fourth-order accurate in the knot spacing where the line is second-order, so that a grain needs
fewer knots, and fewer steps in flight, for the same accuracy. At ambient pressure p_a the
thrust is

    F(t, p_a) = max(thrust_N(t) - p_a * exit_area_m2 * pressure_factor(t), 0)

which is exactly how openMotor charges the ambient pressure (motorlib/nozzle.py,
getAdjustedThrustCoeff: the pressure term (p_e - p_a) A_e / (A_t p_c) of the ideal thrust
coefficient is multiplied by the skin, divergence, throat and efficiency factors, and
motor.py calcForce clamps the thrust at 0). `thrust_N` is then the vacuum thrust. Kinds with
no nozzle model (a thrust curve, a constant-thrust motor) have exit_area_m2 = 0: their thrust
is used as given.

Knot times may repeat once (a grain that burns out before another makes the thrust jump; only
the last time may repeat more, as padding); a zero-width interval contributes nothing to an
integral and is never interpolated across.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..._util import hermite
from ._checks import FieldError, check, concrete

__all__ = ["KNOT_FIELDS", "MotorTable", "expended_mass", "mdot_at", "thrust_at", "total_impulse"]

KNOT_FIELDS = ("t_s", "thrust_N", "mdot_kgs", "pressure_factor", "thrust_rate", "mdot_rate",
               "factor_rate")
"""The MotorTable fields with one entry per knot (the others are scalars)."""


def _f64(x):
    return jnp.asarray(x, dtype=jnp.float64)


class MotorTable(eqx.Module):
    """Thrust and mass flow of one motor against time since ignition.

    Attributes:
        t_s: knot times, s, (K,), K >= 2, non-decreasing, t_s[0] = 0 for the kinds here.
        thrust_N: thrust at the knots, N (vacuum thrust where exit_area_m2 > 0), (K,).
        mdot_kgs: propellant mass flow at the knots, kg/s, (K,).
        pressure_factor: the factor on the ambient-pressure thrust p_a A_e (openMotor's
            divergence × throat × efficiency × skin), (K,); irrelevant when exit_area_m2 = 0.
        exit_area_m2: nozzle exit area, m² (scalar); 0 for kinds with no pressure correction.
        propellant_kg: propellant loaded, kg (scalar). A grain motor leaves the sliver under
            openMotor's web threshold unburnt, so ∫ṁ dt (`expended_mass`) can be a little less.
        thrust_rate, mdot_rate, factor_rate: d/dt of thrust_N (N/s), mdot_kgs (kg/s²) and
            pressure_factor (1/s) at the knots, (K,): at a repeated knot, the first copy's is
            the rate before it, the second's the rate after. Zeros where `cubic` is 0.
        cubic: 1 where the table is the cubic Hermite through the knots' values and rates, 0
            where it is linear between knots (scalar).

    `MotorTable(t_s, thrust_N, mdot_kgs, pressure_factor, exit_area_m2, propellant_kg)` is a
    linear table; `rates=(thrust_rate, mdot_rate, factor_rate)` makes it cubic.
    """

    t_s: Float[Array, " K"] = eqx.field(converter=_f64)
    thrust_N: Float[Array, " K"] = eqx.field(converter=_f64)
    mdot_kgs: Float[Array, " K"] = eqx.field(converter=_f64)
    pressure_factor: Float[Array, " K"] = eqx.field(converter=_f64)
    exit_area_m2: Float[Array, ""] = eqx.field(converter=_f64)
    propellant_kg: Float[Array, ""] = eqx.field(converter=_f64)
    thrust_rate: Float[Array, " K"] = eqx.field(converter=_f64)
    mdot_rate: Float[Array, " K"] = eqx.field(converter=_f64)
    factor_rate: Float[Array, " K"] = eqx.field(converter=_f64)
    cubic: Float[Array, ""] = eqx.field(converter=_f64)

    def __init__(self, t_s, thrust_N, mdot_kgs, pressure_factor, exit_area_m2, propellant_kg,
                 rates=None):
        self.t_s, self.thrust_N, self.mdot_kgs = _f64(t_s), _f64(thrust_N), _f64(mdot_kgs)
        self.pressure_factor = _f64(pressure_factor)
        self.exit_area_m2, self.propellant_kg = _f64(exit_area_m2), _f64(propellant_kg)
        if rates is None:
            zeros = jnp.zeros_like(self.t_s)
            rates, self.cubic = (zeros, zeros, zeros), jnp.zeros(())
        else:
            self.cubic = jnp.ones(())
        self.thrust_rate, self.mdot_rate, self.factor_rate = (_f64(r) for r in rates)

    def __check_init__(self):
        k = self.t_s.shape
        for name in KNOT_FIELDS[1:]:
            if getattr(self, name).shape != k:
                raise FieldError("MotorTable", name, f"shape {getattr(self, name).shape}",
                                 f"does not match t_s's shape {k}")
        if len(k) != 1 or k[0] < 2:
            raise FieldError("MotorTable", "t_s", f"shape {k}", "needs shape (K,), K >= 2")
        if concrete(self.t_s):
            t = np.asarray(self.t_s)
            if not np.all(np.diff(t) >= 0):
                raise FieldError("MotorTable", "t_s", self.t_s, "is not non-decreasing")
            # A jump is two knots at one time; only the last time may repeat more (padding).
            inner = t[t < t[-1]]
            if inner.size > 2 and np.any(inner[2:] == inner[:-2]):
                raise FieldError("MotorTable", "t_s", self.t_s, "repeats a time (other than "
                                 "the last) more than twice")
        check("MotorTable", "thrust_N", self.thrust_N, 0.0)
        check("MotorTable", "mdot_kgs", self.mdot_kgs, 0.0)
        check("MotorTable", "exit_area_m2", self.exit_area_m2, 0.0)
        check("MotorTable", "propellant_kg", self.propellant_kg, 0.0)

    @property
    def burn_time_s(self) -> Float[Array, ""]:
        """Time of the last knot, s: thrust and mass flow are zero after it."""
        return self.t_s[-1]


def _interp(table: MotorTable, t, values, rates):
    # Own interpolation: differentiable in the knot times, in the values and in t, and safe
    # (no 0/0) on repeated knots. Right-continuous at a repeated knot.
    ts = table.t_s
    t = jnp.asarray(t, dtype=jnp.float64)
    i = jnp.clip(jnp.searchsorted(ts, t, side="right") - 1, 0, ts.shape[0] - 2)
    t0, t1 = ts[i], ts[i + 1]
    width = t1 - t0
    wide = width > 0
    frac = jnp.where(wide, (t - t0) / jnp.where(wide, width, 1.0), 1.0)
    v = hermite(values[i], values[i + 1], width * rates[i], width * rates[i + 1], frac,
                table.cubic)
    return jnp.where((t >= ts[0]) & (t <= ts[-1]), v, 0.0)


def thrust_at(table: MotorTable, t_s, ambient_Pa=0.0):
    """Thrust, N, at time `t_s` (s, any shape) and ambient pressure `ambient_Pa` (Pa,
    broadcastable): the vacuum thrust less p_a A_e × pressure factor, clamped at 0 as openMotor
    does, and 0 outside [t_s[0], t_s[-1]]. Pure: usable inside jit, vmap and grad."""
    f = _interp(table, t_s, table.thrust_N, table.thrust_rate)
    factor = _interp(table, t_s, table.pressure_factor, table.factor_rate)
    return jnp.maximum(f - jnp.asarray(ambient_Pa, dtype=jnp.float64) * table.exit_area_m2 * factor,
                       0.0)


def mdot_at(table: MotorTable, t_s):
    """Propellant mass flow, kg/s, at time `t_s` (s, any shape); 0 outside the knots. Pure."""
    return _interp(table, t_s, table.mdot_kgs, table.mdot_rate)


def _positive_part_integral(f0, f1, width):
    # Exact ∫ max(f, 0) over an interval where f is linear from f0 to f1.
    both = (f0 >= 0) & (f1 >= 0)
    none = (f0 <= 0) & (f1 <= 0)
    pos = jnp.maximum(f0, f1)
    span = jnp.abs(f0) + jnp.abs(f1)
    crossing = width * pos * pos / (2.0 * jnp.where(span > 0, span, 1.0))
    return jnp.where(both, 0.5 * width * (f0 + f1), jnp.where(none, 0.0, crossing))


def _bend_integral(table: MotorTable, rates):
    # What a cubic piece adds to the trapezoid: ∫ of the bend over an interval of width h is
    # h² (d0 - d1) / 12 for end rates d0, d1 (per s).
    h = jnp.diff(table.t_s)
    return table.cubic * h * h * (rates[:-1] - rates[1:]) / 12.0


def total_impulse(table: MotorTable, ambient_Pa=0.0):
    """Total impulse, N s, of the table at a constant ambient pressure (Pa): the integral of
    `thrust_at` (clamped at 0) over the burn, exact for a linear table, and for a cubic one
    wherever the thrust stays positive over an interval (where it crosses 0, the clamped line
    through the interval's ends)."""
    amb = jnp.asarray(ambient_Pa, dtype=jnp.float64) * table.exit_area_m2
    f = table.thrust_N - amb * table.pressure_factor
    rate = table.thrust_rate - amb * table.factor_rate
    positive = (f[:-1] >= 0) & (f[1:] >= 0)
    return jnp.sum(_positive_part_integral(f[:-1], f[1:], jnp.diff(table.t_s))
                   + jnp.where(positive, _bend_integral(table, rate), 0.0))


def expended_mass(table: MotorTable):
    """Propellant mass the table burns, kg: the exact integral of `mdot_at` (the trapezoid, and
    a cubic table's bends)."""
    return jnp.sum(0.5 * jnp.diff(table.t_s) * (table.mdot_kgs[:-1] + table.mdot_kgs[1:])
                   + _bend_integral(table, table.mdot_rate))
