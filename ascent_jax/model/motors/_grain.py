"""Propellant grains: burning area, volume and web left after a regression depth w.

Units: m, m², m³. Geometry as openMotor defines it (motorlib/grain.py, grains/bates.py,
grains/endBurner.py):

- BATES: a cylinder of diameter D and length L with a cylindrical core of diameter d. The core
  burns outwards, d -> d + 2w; each uninhibited end face burns inwards, L -> L - e w with e
  the number of uninhibited ends (Neither: 2, Top or Bottom: 1, Both: 0). Burning area
  π (d + 2w)(L - e w) + e π/4 (D² - (d + 2w)²). A tube is a BATES with both ends inhibited.
- End burner: a solid cylinder burning from its aft face only: area π D²/4, length L - w.

A grain stops burning when its web left (the wall, (D - d)/2 - w, or, for a BATES with an
end uncovered, the smaller of that and the length left) is no more than the web burnout
threshold: the depth where that happens is `burnout_depth`.

Out of scope: openMotor's fast-marching grains (Finocyl, star, C, D, X, moon burner, custom),
which regress on a pixel map, and its two other analytic grains: rod and tube (a second
burning surface with its own web inside one grain) and conical (a tapered core).
"""

import math

import equinox as eqx
import jax.numpy as jnp

from ._checks import FieldError, check

__all__ = ["INHIBITED_ENDS", "BatesGrain", "EndBurner", "Tube"]

INHIBITED_ENDS = ("Neither", "Top", "Bottom", "Both")
_EXPOSED_ENDS = {"Neither": 2, "Top": 1, "Bottom": 1, "Both": 0}


def _f64(x):
    return jnp.asarray(x, dtype=jnp.float64)


def _circle(d):
    return 0.25 * math.pi * d * d


class BatesGrain(eqx.Module):
    """A cylindrical grain with a cylindrical core (see the module docstring).

    Attributes:
        diameter_m: outer diameter D, m (> 0).
        length_m: length L, m (> 0).
        core_diameter_m: core diameter d, m, in (0, D).
        inhibited_ends: "Neither", "Top", "Bottom" or "Both" (static).
    """

    diameter_m: jnp.ndarray = eqx.field(converter=_f64)
    length_m: jnp.ndarray = eqx.field(converter=_f64)
    core_diameter_m: jnp.ndarray = eqx.field(converter=_f64)
    inhibited_ends: str = eqx.field(static=True, default="Neither")

    def __check_init__(self):
        if self.inhibited_ends not in INHIBITED_ENDS:
            raise FieldError("BatesGrain", "inhibited_ends", self.inhibited_ends,
                             f"is not one of {', '.join(INHIBITED_ENDS)}")
        check("BatesGrain", "diameter_m", self.diameter_m, 0.0, lo_open=True)
        check("BatesGrain", "length_m", self.length_m, 0.0, lo_open=True)
        check("BatesGrain", "core_diameter_m", self.core_diameter_m, 0.0, self.diameter_m,
              lo_open=True, hi_open=True, why="the core must be narrower than diameter_m")

    @property
    def _ends(self) -> int:
        return _EXPOSED_ENDS[self.inhibited_ends]

    def burn_area(self, w):
        """Burning surface, m², after regressing w m (valid before burnout)."""
        core = self.core_diameter_m + 2.0 * w
        length = self.length_m - self._ends * w
        return math.pi * core * length + self._ends * (_circle(self.diameter_m) - _circle(core))

    def volume(self, w):
        """Propellant volume, m³, after regressing w m (valid before burnout)."""
        core = self.core_diameter_m + 2.0 * w
        return (_circle(self.diameter_m) - _circle(core)) * (self.length_m - self._ends * w)

    def burnout_depth(self, threshold):
        """Regression depth, m, where the web left falls to `threshold` m."""
        wall = 0.5 * (self.diameter_m - self.core_diameter_m) - threshold
        if self._ends == 0:
            return wall
        return jnp.minimum(wall, (self.length_m - threshold) / self._ends)

    def port_area(self, w=0.0):
        """Core cross-section, m², after regressing w m."""
        return _circle(self.core_diameter_m + 2.0 * w)


def Tube(diameter_m, length_m, core_diameter_m) -> BatesGrain:
    """A tube: a BATES grain with both ends inhibited, burning on its core only."""
    return BatesGrain(diameter_m, length_m, core_diameter_m, inhibited_ends="Both")


class EndBurner(eqx.Module):
    """A solid cylinder burning on its aft face (see the module docstring).

    Attributes:
        diameter_m: diameter D, m (> 0).
        length_m: length L, m (> 0).
    """

    diameter_m: jnp.ndarray = eqx.field(converter=_f64)
    length_m: jnp.ndarray = eqx.field(converter=_f64)

    def __check_init__(self):
        check("EndBurner", "diameter_m", self.diameter_m, 0.0, lo_open=True)
        check("EndBurner", "length_m", self.length_m, 0.0, lo_open=True)

    def burn_area(self, w):
        """Burning surface, m²: the face, whatever the depth."""
        return _circle(self.diameter_m) + 0.0 * w

    def volume(self, w):
        """Propellant volume, m³, after regressing w m."""
        return _circle(self.diameter_m) * (self.length_m - w)

    def burnout_depth(self, threshold):
        """Regression depth, m, where the length left falls to `threshold` m."""
        return self.length_m - threshold

    def port_area(self, w=0.0):
        """An end burner has no port."""
        return None
