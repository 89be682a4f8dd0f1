"""Propellant: density, Saint-Robert's burn-rate law and combustion properties, by pressure range.

Units: SI. Density kg/m³; burn rate r = a Pⁿ in m/s with P in Pa (so a is in m/(s Paⁿ));
flame temperature K; exhaust molar mass g/mol (with R in J/(kmol K), R/M is in J/(kg K));
pressures Pa.

Like openMotor's propellants, a propellant holds one or more "tabs": pressure ranges
[min_pressure_Pa, max_pressure_Pa], each with its own a, n, k, T and M. Which tab applies is
decided exactly as openMotor decides it (motorlib/motor.py calcIdealPressure and
motorlib/propellant.py getCombustionProperties):

- the chamber pressure: each tab in order gives P = (Kn ρ a c*)^(1/(1-n)); the first tab whose
  P falls in its range is used, where the lowest tab's range is open downwards and the highest
  tab's upwards; if none does, the P nearest to its own tab's range;
- the burn rate and the k of the nozzle at a pressure P: the first tab with min < P < max;
  otherwise the tab with the range end nearest P.
"""

import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._checks import FieldError, check, concrete
from ._constants import R_UNIVERSAL

__all__ = ["Propellant", "burn_rate", "chamber_pressure", "characteristic_velocity",
           "combustion_tab"]

_TAB_FIELDS = ("a", "n", "k", "T_K", "M_gmol", "min_pressure_Pa", "max_pressure_Pa")


def _vec(x):
    return jnp.atleast_1d(jnp.asarray(x, dtype=jnp.float64))


class Propellant(eqx.Module):
    """A solid propellant (see the module docstring for units and tabs).

    Attributes:
        density_kgm3: density, kg/m³ (> 0).
        a: burn-rate coefficient per tab, m/(s Paⁿ) (> 0), (T,).
        n: burn-rate exponent per tab (< 1: the chamber pressure needs it), (T,).
        k: ratio of specific heats per tab (> 1), (T,).
        T_K: flame temperature per tab, K (> 0), (T,).
        M_gmol: exhaust molar mass per tab, g/mol (> 0), (T,).
        min_pressure_Pa, max_pressure_Pa: each tab's pressure range, Pa, (T,); a single-law
            propellant has the range [0, inf).
        name: label (static).
    """

    density_kgm3: jnp.ndarray
    a: jnp.ndarray
    n: jnp.ndarray
    k: jnp.ndarray
    T_K: jnp.ndarray
    M_gmol: jnp.ndarray
    min_pressure_Pa: jnp.ndarray
    max_pressure_Pa: jnp.ndarray
    name: str = eqx.field(static=True)

    def __init__(self, density_kgm3, a, n, k, T_K, M_gmol, min_pressure_Pa=0.0,
                 max_pressure_Pa=math.inf, name: str = ""):
        self.density_kgm3 = jnp.asarray(density_kgm3, dtype=jnp.float64)
        values = [_vec(v) for v in (a, n, k, T_K, M_gmol, min_pressure_Pa, max_pressure_Pa)]
        size = max(v.shape[0] for v in values)
        for field, v in zip(_TAB_FIELDS, values, strict=True):
            if v.ndim != 1 or v.shape[0] not in (1, size):
                raise FieldError("Propellant", field, f"shape {v.shape}",
                                 f"does not match the {size} tabs")
            setattr(self, field, jnp.broadcast_to(v, (size,)))
        self.name = name

    def __check_init__(self):
        check("Propellant", "density_kgm3", self.density_kgm3, 0.0, lo_open=True)
        check("Propellant", "a", self.a, 0.0, lo_open=True)
        check("Propellant", "n", self.n, -math.inf, 1.0, lo_open=True, hi_open=True,
              why="the chamber pressure (Kn ρ a c*)^(1/(1-n)) needs n < 1")
        check("Propellant", "k", self.k, 1.0, lo_open=True)
        check("Propellant", "T_K", self.T_K, 0.0, lo_open=True)
        check("Propellant", "M_gmol", self.M_gmol, 0.0, lo_open=True)
        check("Propellant", "min_pressure_Pa", self.min_pressure_Pa, 0.0)
        if concrete(self.min_pressure_Pa, self.max_pressure_Pa):
            _check_ranges(np.asarray(self.min_pressure_Pa), np.asarray(self.max_pressure_Pa))

    @property
    def tabs(self) -> int:
        """Number of pressure ranges."""
        return int(self.a.shape[0])


def _check_ranges(lo, hi):
    # openMotor refuses reversed, empty and overlapping ranges (propellant.py getErrors).
    for i in range(lo.shape[0]):
        if not hi[i] > lo[i]:
            raise FieldError("Propellant", "max_pressure_Pa", hi[i],
                             f"is outside the valid range ({lo[i]:g}, inf) (above the tab's "
                             "min_pressure_Pa)", index=i)
        for j in range(lo.shape[0]):
            if i != j and lo[j] < hi[i] < hi[j]:
                raise FieldError("Propellant", "max_pressure_Pa", hi[i],
                                 f"overlaps tab {j}'s range [{lo[j]:g}, {hi[j]:g}]", index=i)


def _pow(base, exponent):
    # base ** exponent for base >= 0, 0 at base 0, with finite gradients everywhere.
    positive = base > 0
    return jnp.where(positive, jnp.exp(exponent * jnp.log(jnp.where(positive, base, 1.0))),
                     0.0)


def characteristic_velocity(prop: Propellant):
    """c* = sqrt(R T / (M k)) / (2/(k+1))^((k+1)/(2(k-1))) per tab, m/s, (T,)."""
    k = prop.k
    rt = R_UNIVERSAL / prop.M_gmol * prop.T_K
    return jnp.sqrt(rt / k) / (2.0 / (k + 1.0)) ** ((k + 1.0) / (2.0 * (k - 1.0)))


def chamber_pressure(prop: Propellant, kn, cstar=None):
    """Quasi-steady chamber pressure, Pa, at a Kn (burning area / throat area), by openMotor's
    choice of tab (module docstring). `cstar` (m/s, per tab) may be passed precomputed."""
    cstar = characteristic_velocity(prop) if cstar is None else cstar
    kn = jnp.asarray(kn, dtype=jnp.float64)
    p = _pow(kn[..., None] * prop.density_kgm3 * prop.a * cstar, 1.0 / (1.0 - prop.n))
    lo, hi = prop.min_pressure_Pa, prop.max_pressure_Pa
    ok = (((lo == jnp.min(lo)) & (p < hi)) | ((hi == jnp.max(hi)) & (lo < p))
          | ((lo < p) & (p < hi)))
    miss = jnp.minimum(jnp.abs(lo - p), jnp.abs(p - hi))
    i = jnp.where(jnp.any(ok, axis=-1), jnp.argmax(ok, axis=-1), jnp.argmin(miss, axis=-1))
    return jnp.take_along_axis(p, i[..., None], axis=-1)[..., 0]


def combustion_tab(prop: Propellant, p):
    """Index of the tab that gives the burn rate and k at pressure `p` (Pa)."""
    p = jnp.asarray(p, dtype=jnp.float64)[..., None]
    lo, hi = prop.min_pressure_Pa, prop.max_pressure_Pa
    inside = (lo < p) & (p < hi)
    # openMotor walks the tabs checking min then max: the first nearest end wins.
    ends = jnp.stack(jnp.broadcast_arrays(jnp.abs(p - lo), jnp.abs(p - hi)), axis=-1)
    nearest = jnp.argmin(ends.reshape(*ends.shape[:-2], -1), axis=-1) // 2
    return jnp.where(jnp.any(inside, axis=-1), jnp.argmax(inside, axis=-1), nearest)


def burn_rate(prop: Propellant, p, tab=None):
    """Burn rate r = a Pⁿ, m/s, at pressure `p` (Pa), with the tab openMotor uses; 0 at p = 0.
    `tab`: `combustion_tab(prop, p)` if already computed."""
    i = combustion_tab(prop, p) if tab is None else tab
    return prop.a[i] * _pow(jnp.asarray(p, dtype=jnp.float64), prop.n[i])
