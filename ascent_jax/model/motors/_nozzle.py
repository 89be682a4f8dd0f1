"""Nozzle: isentropic exit pressure, thrust coefficient and openMotor's losses.

Units: SI. Diameters and lengths m, areas m², pressures Pa, angles degrees, thrust N; the
erosion coefficient m/(s Pa), the slag coefficient m Pa/s.

As openMotor computes them (motorlib/nozzle.py):

- exit pressure p_e from the expansion ratio ε = (d_exit / d_throat)² of the nominal throat
  (not the eroded one), on the supersonic branch of the area–Mach relation;
- ideal thrust coefficient C_F = sqrt(2k²/(k-1) (2/(k+1))^((k+1)/(k-1)) (1 - (p_e/p_c)^((k-1)/k)))
  + (p_e - p_a) A_e / (A_t p_c), with A_t the current (eroded or slagged) throat area;
- divergence factor λ = (1 + cos α)/2 (α the divergence half angle);
- throat factor 0.99 - 0.0333 L_t/d_t, or 0.95 when L_t/d_t > 0.45 (d_t the current throat);
- skin factor 0.99, a constant, applied as 0.99 C_F + 0.01;
- efficiency η, a plain factor:
  C_F,adjusted = λ × throat × η × (0.99 C_F + (1 - 0.99)),
  thrust F = max(C_F,adjusted A_t p_c, 0) (motor.py calcForce).

So the pressure thrust carries the factor λ × throat × η × 0.99: that is `pressure_factor`.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp

from ._checks import check

__all__ = ["SKIN_FACTOR", "Nozzle", "exit_pressure_ratio", "momentum_coefficient", "nozzle_thrust",
           "pressure_factor", "throat_area", "throat_factor"]

SKIN_FACTOR = 0.99
"""openMotor's skin-friction factor (nozzle.py getSkinLosses), a constant."""

_NEWTON_STEPS = 40


def _f64(x):
    return jnp.asarray(x, dtype=jnp.float64)


class Nozzle(eqx.Module):
    """A conical nozzle.

    Attributes:
        throat_m: throat diameter, m (> 0).
        exit_m: exit diameter, m (>= throat_m).
        efficiency: openMotor's nozzle efficiency factor, in (0, 2] (default 1).
        divergence_deg: divergence half angle, degrees, [0, 90) (default 0: no divergence
            loss; the throat and skin factors apply whatever the geometry, as in openMotor).
        throat_length_m: length of the throat's straight section, m (>= 0, default 0).
        erosion_coeff: throat erosion, m/(s Pa): d(d_t)/dt gains 2 × this × p_c (default 0).
        slag_coeff: slag deposit, m Pa/s: d(d_t)/dt loses 2 × this / p_c (default 0).
    """

    throat_m: jnp.ndarray = eqx.field(converter=_f64)
    exit_m: jnp.ndarray = eqx.field(converter=_f64)
    efficiency: jnp.ndarray = eqx.field(converter=_f64, default=1.0)
    divergence_deg: jnp.ndarray = eqx.field(converter=_f64, default=0.0)
    throat_length_m: jnp.ndarray = eqx.field(converter=_f64, default=0.0)
    erosion_coeff: jnp.ndarray = eqx.field(converter=_f64, default=0.0)
    slag_coeff: jnp.ndarray = eqx.field(converter=_f64, default=0.0)

    def __check_init__(self):
        check("Nozzle", "throat_m", self.throat_m, 0.0, lo_open=True)
        check("Nozzle", "exit_m", self.exit_m, self.throat_m,
              why="the exit may not be narrower than the throat")
        check("Nozzle", "efficiency", self.efficiency, 0.0, 2.0, lo_open=True)
        check("Nozzle", "divergence_deg", self.divergence_deg, 0.0, 90.0, hi_open=True)
        check("Nozzle", "throat_length_m", self.throat_length_m, 0.0)
        check("Nozzle", "erosion_coeff", self.erosion_coeff, 0.0)
        check("Nozzle", "slag_coeff", self.slag_coeff, 0.0)

    @property
    def expansion_ratio(self):
        """ε = A_exit / A_throat of the nominal throat."""
        return (self.exit_m / self.throat_m) ** 2

    @property
    def exit_area_m2(self):
        """Exit area, m²."""
        return 0.25 * math.pi * self.exit_m ** 2


def throat_area(nozzle: Nozzle, d_throat=0.0):
    """Throat area, m², when the throat diameter has changed by `d_throat` m."""
    return 0.25 * math.pi * (nozzle.throat_m + d_throat) ** 2


def exit_pressure_ratio(k, expansion_ratio):
    """p_e / p_c on the supersonic branch for ratio of specific heats k and area ratio ε >= 1.

    Newton's method on g(z) = ln(A/A*(M = e^z)) - ln ε: for M > 1, g is increasing and convex,
    so from M = 2 every iterate after the first lies right of the root and the iteration
    converges monotonically; 40 steps reach machine precision, and differentiating the
    steps gives the implicit derivative."""
    k = jnp.asarray(k, dtype=jnp.float64)
    log_eps = jnp.log(jnp.asarray(expansion_ratio, dtype=jnp.float64))
    half = 0.5 * (k - 1.0)
    power = 0.5 * (k + 1.0) / (k - 1.0)

    def g_and_slope(z):
        m2 = jnp.exp(2.0 * z)
        g = -z + power * jnp.log((1.0 + half * m2) / (1.0 + half)) - log_eps
        return g, -1.0 + power * 2.0 * half * m2 / (1.0 + half * m2)

    def newton(_, z):
        g, slope = g_and_slope(z)
        # Right of the root slope > 0; the floor only guards the sonic limit ε -> 1.
        return jnp.maximum(z - g / jnp.maximum(slope, 1e-300), 0.0)

    z0 = jnp.full(jnp.broadcast_shapes(k.shape, log_eps.shape), math.log(2.0))
    # A loop, not unrolled: 40 inlined steps cost a second of compilation per motor.
    z = jax.lax.fori_loop(0, _NEWTON_STEPS, newton, z0)
    m2 = jnp.exp(2.0 * z)
    return (1.0 + half * m2) ** (-k / (k - 1.0))


def throat_factor(nozzle: Nozzle, d_throat=0.0):
    """openMotor's throat-aspect factor at a throat diameter change `d_throat` (m)."""
    aspect = nozzle.throat_length_m / (nozzle.throat_m + d_throat)
    return jnp.where(aspect > 0.45, 0.95, 0.99 - 0.0333 * aspect)


def pressure_factor(nozzle: Nozzle, d_throat=0.0):
    """The factor openMotor puts on the pressure thrust (p_e - p_a) A_e: divergence × throat ×
    efficiency × skin."""
    divergence = 0.5 * (1.0 + jnp.cos(jnp.deg2rad(nozzle.divergence_deg)))
    return divergence * throat_factor(nozzle, d_throat) * nozzle.efficiency * SKIN_FACTOR


def momentum_coefficient(k, pe_ratio):
    """The momentum part of the ideal thrust coefficient, sqrt(2k²/(k-1) (2/(k+1))^((k+1)/(k-1))
    (1 - (p_e/p_c)^((k-1)/k))), for k and p_e / p_c (`exit_pressure_ratio`)."""
    return jnp.sqrt(2.0 * k * k / (k - 1.0) * (2.0 / (k + 1.0)) ** ((k + 1.0) / (k - 1.0))
                    * (1.0 - pe_ratio ** ((k - 1.0) / k)))


def nozzle_thrust(nozzle: Nozzle, p_c, k, pe_ratio, ambient_Pa=0.0, d_throat=0.0, *,
                  momentum=None):
    """Thrust, N, at chamber pressure `p_c` (Pa) and ambient `ambient_Pa` (Pa), with openMotor's
    losses (module docstring) and its clamp at 0. `pe_ratio` is p_e / p_c for this k;
    `momentum`: `momentum_coefficient(k, pe_ratio)` if already computed (a simulation computes
    it once per tab, not at every step)."""
    a_t = throat_area(nozzle, d_throat)
    momentum = momentum_coefficient(k, pe_ratio) if momentum is None else momentum
    factor = pressure_factor(nozzle, d_throat)
    # λ throat η (0.99 C_F + 0.01) A_t p_c, with C_F's pressure term multiplied out.
    ideal = momentum * a_t * p_c + (pe_ratio * p_c - ambient_Pa) * nozzle.exit_area_m2
    force = factor * ideal + factor / SKIN_FACTOR * (1.0 - SKIN_FACTOR) * a_t * p_c
    return jnp.maximum(force, 0.0)
