"""A BATES grain designed to a thrust profile (docs/model.md, "Grain design").

The motor is a stack of `segments` identical BATES grains of outer diameter D (given; the
vehicle's diameter bounds it) in one chamber, one single-law propellant, and a nozzle of given
area ratio. Two numbers are free, each mapped from an unconstrained variable so that every
point the solver tries is a motor that can be built:

- the core fraction f = d/D ∈ (0.05, 0.95);
- the throat: with a chamber-pressure limit P_max, the throat area is the burning area's peak
  over Kn_max times (1 + e^z), with Kn_max the Kn at which the chamber reaches P_max; the peak
  pressure is then below P_max by construction (the area of a BATES grain is quadratic in the
  regression depth, so its peak is exact). Without a limit, the throat diameter is e^z.

Why the area ratio is not free: with the exit free too, core, throat and exit trade against
each other along a valley, and the fit stopped 0.1–2 % off profiles that a known geometry
meets to 1e-13.

With `enforce_port_ratio`, a fit whose throat ends wider than the port allows is fitted again
with the throat's area between the pressure limit's and the port's (docs/model.md, "Grain
design").

The segment length follows from the propellant mass, which is therefore met exactly:
L = m_p / (segments ρ π/4 (D² − d²)).

The fit is least squares of the thrust at the sample times against the profile, scaled by the
profile's peak, by optimistix's Levenberg–Marquardt with a forward-mode Jacobian through
`simulate` (the knots' times, and so the burn time, move smoothly with the geometry).
"""

import dataclasses
import enum
import math

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .._util import check_count, check_range, numeric_repr
from ..model import P0_PA, check_field
from ..model.motors import (
    BatesGrain,
    GrainMotor,
    Nozzle,
    Propellant,
    characteristic_velocity,
    simulate,
    thrust_at,
)

__all__ = ["GrainFit", "GrainFitStatus", "bates_stack", "fit_grain", "kn_at_pressure"]

CORE_FRACTION_RANGE = (0.05, 0.95)
"""Core diameter over outer diameter of a designed grain."""


FOLLOW_LIMIT = 0.5
"""The largest thrust RMS error, as a fraction of the profile's own RMS, of a fit that follows
its profile (docs/model.md, "Grain design"). The profile's own RMS is the error of a motor with
no thrust at all; a fit that removes less than half of that error follows the profile in name
only. Measured: fits that follow nothing score 0.69 to 3.1 of it, the study's grains
(experiments/design_grains.py) 0.04 to 0.41, a recovered known grain 1e-10."""


class GrainFitStatus(enum.StrEnum):
    """How a grain fit ended (a string: it prints and compares as its value)."""

    CONVERGED = "converged"
    """Levenberg–Marquardt met its tolerance, and the thrust follows the profile (RMS error at
    most `FOLLOW_LIMIT` of the profile's own RMS)."""
    MAX_STEPS = "max_steps"
    """The step limit came first: the geometry is the last iterate."""
    RESIDUAL_HIGH = "residual_high"
    """Levenberg–Marquardt met its tolerance, but the best grain it found does not follow the
    profile (RMS error above `FOLLOW_LIMIT` of the profile's own RMS): a profile no BATES stack
    of this propellant, diameter and segment count can follow."""
    PORT_RATIO_LOW = "port_ratio_low"
    """The port keeps the grain from following the profile: typically a profile that burns
    longer than the web allows. Without `enforce_port_ratio`, the fit ended on a throat too
    wide for the port (port-to-throat area ratio below `min_port_ratio`), "following" the
    profile by lowering the chamber pressure toward ambient: not a motor to build. With it,
    the result is the best motor inside the port's bound (its `port_ratio` at least
    `min_port_ratio`), which does not follow the profile (RMS error above `FOLLOW_LIMIT` of
    the profile's own RMS); or, where no core fraction meets both bounds, the fit without the
    bound."""
    FAILED = "failed"
    """The solver failed or the simulation of the last iterate did not succeed."""


class GrainFit(eqx.Module):
    """A designed grain motor and how closely it follows the profile.

    motor: the GrainMotor. core_fraction: d/D. length_m: each segment's length, m.
    throat_m, exit_m: nozzle diameters, m. burn_time_s: ignition to the last burnout, s.
    peak_pressure_Pa: the largest chamber pressure at the simulation's knots, Pa.
    thrust_rms_N: RMS of (thrust − profile) over the samples, N; relative_rms: that over the
    profile's largest |thrust|. port_ratio: the core's area over the throat's at ignition.
    propellant_kg: the motor's propellant, kg. steps: solver steps.
    status: a GrainFitStatus.
    """

    motor: GrainMotor
    core_fraction: float
    length_m: float
    throat_m: float
    exit_m: float
    burn_time_s: float
    peak_pressure_Pa: float
    thrust_rms_N: float
    relative_rms: float
    port_ratio: float
    propellant_kg: float
    steps: int
    status: GrainFitStatus = eqx.field(static=True)

    def __repr__(self) -> str:
        return numeric_repr(self)


def kn_at_pressure(propellant: Propellant, pressure_Pa):
    """The Kn (burning area / throat area) at which a single-law propellant's chamber reaches
    `pressure_Pa` (Pa): the inverse of P = (Kn ρ a c*)^(1/(1−n))."""
    a, n = propellant.a[0], propellant.n[0]
    cstar = characteristic_velocity(propellant)[0]
    return jnp.asarray(pressure_Pa, dtype=float) ** (1.0 - n) / (propellant.density_kgm3 * a
                                                                  * cstar)


def _segment_length(propellant, propellant_kg, diameter_m, segments, core_m):
    area = 0.25 * math.pi * (diameter_m * diameter_m - core_m * core_m)
    return propellant_kg / (segments * propellant.density_kgm3 * area)


def bates_stack(propellant: Propellant, propellant_kg, *, diameter_m, segments: int,
                core_fraction, throat_m, exit_m, ambient_Pa=P0_PA) -> GrainMotor:
    """`segments` identical BATES grains (ends uncovered) of outer diameter `diameter_m` (m)
    and core `core_fraction` × that, long enough to hold `propellant_kg` (kg), behind a nozzle
    of throat and exit diameters `throat_m`, `exit_m` (m). Differentiable in every number."""
    core = core_fraction * diameter_m
    length = _segment_length(propellant, propellant_kg, diameter_m, segments, core)
    counts = jnp.reshape(jnp.asarray(segments, dtype=float), (1,))
    return GrainMotor((BatesGrain(diameter_m, length, core),), propellant,
                      Nozzle(throat_m, exit_m), counts=counts, ambient_Pa=ambient_Pa)


def _peak_area(grain: BatesGrain, threshold):
    """The largest burning area of a BATES grain over its burn, m²: A(w) is quadratic in w,
    stationary at w* = (L − e d)/(3e) for e uncovered ends."""
    w_end = grain.burnout_depth(threshold)
    e = 2.0  # bates_stack leaves both ends uncovered
    w_star = jnp.clip((grain.length_m - e * grain.core_diameter_m) / (3.0 * e), 0.0, w_end)
    return jnp.maximum(jnp.maximum(grain.burn_area(0.0), grain.burn_area(w_end)),
                       grain.burn_area(w_star))


class _Setup(eqx.Module):
    """What the unconstrained variables z = (core, throat) are mapped with."""

    propellant: Propellant
    propellant_kg: jax.Array
    diameter_m: jax.Array
    kn_max: jax.Array | None
    ambient_Pa: jax.Array
    expansion: jax.Array
    min_port_ratio: jax.Array
    segments: jax.Array  # a number, not static: stacks of any count share one compilation
    enforce_port_ratio: bool = eqx.field(static=True, default=False)
    # (lo, hi) as an array, not static: the bounded fits (each stage's own range) share one
    # compilation instead of compiling the solve again for every range.
    core_range: jax.Array = eqx.field(converter=lambda r: jnp.asarray(r, dtype=float),
                                      default=CORE_FRACTION_RANGE)
    on_port_bound: bool = eqx.field(static=True, default=False)

    def throat_area_bounds(self, f):
        """(lowest, highest) throat area at core fraction f, m²: the pressure limit's (0
        without one) and, when the port ratio is enforced, the port's (None otherwise)."""
        lo = jnp.zeros(())
        if self.kn_max is not None:
            probe = bates_stack(self.propellant, self.propellant_kg, diameter_m=self.diameter_m,
                                segments=self.segments, core_fraction=f, throat_m=1.0,
                                exit_m=1.0)
            lo = self.segments * _peak_area(probe.grains[0], probe.web_threshold_m) / self.kn_max
        if not self.enforce_port_ratio:
            return lo, None
        core = f * self.diameter_m
        return lo, 0.25 * math.pi * core * core / self.min_port_ratio

    def motor(self, z) -> GrainMotor:
        lo, hi = self.core_range[0], self.core_range[1]
        f = lo + (hi - lo) * jax.nn.sigmoid(z[0])
        a_lo, a_hi = self.throat_area_bounds(f)
        if a_hi is not None and self.on_port_bound:
            throat = jnp.sqrt(jnp.maximum(a_hi, a_lo) / (0.25 * math.pi))  # z[1] unused
        elif a_hi is not None:
            # Between the two bounds; where they cross, the pressure limit wins (the port ratio
            # is then below its bound, and the status says so).
            throat_area = a_lo + jnp.maximum(a_hi - a_lo, 0.0) * jax.nn.sigmoid(z[1])
            throat = jnp.sqrt(throat_area / (0.25 * math.pi))
        elif self.kn_max is None:
            throat = jnp.exp(z[1])
        else:
            throat = jnp.sqrt(a_lo * (1.0 + jnp.exp(z[1])) / (0.25 * math.pi))
        exit_m = throat * jnp.sqrt(self.expansion)
        return bates_stack(self.propellant, self.propellant_kg, diameter_m=self.diameter_m,
                           segments=self.segments, core_fraction=f, throat_m=throat,
                           exit_m=exit_m, ambient_Pa=self.ambient_Pa)


_PORT_START = math.log(0.95 / 0.05)


def feasible_cores(setup: _Setup, n: int = 2001):
    """The interval of core fractions at which some throat meets both the pressure limit and
    the port ratio (the one around the best ratio of the two bounds, scanned on `n` points and
    kept 1 % inside its ends), or None where no core fraction has one."""
    lo, hi = CORE_FRACTION_RANGE
    f = np.linspace(lo, hi, n)
    a_lo, a_hi = jax.vmap(setup.throat_area_bounds)(jnp.asarray(f))
    ratio = np.asarray(a_hi) / np.maximum(np.asarray(a_lo), 1e-300)
    ok = ratio > 1.0
    if not ok.any():
        return None
    k = int(np.argmax(ratio))
    i, j = k, k
    while i > 0 and ok[i - 1]:
        i -= 1
    while j < n - 1 and ok[j + 1]:
        j += 1
    f_lo, f_hi = float(f[i]), float(f[j])
    pad = 0.01 * (f_hi - f_lo)
    return (f_lo + pad, f_hi - pad) if f_hi > f_lo else None


def _start(setup: _Setup, core_fraction, throat_m):
    """z of a starting geometry (throat_m None: at the pressure limit's Kn / 2, or D/10; with
    the port ratio enforced, near the port's bound)."""
    lo, hi = (float(v) for v in setup.core_range)
    # (Clipped: a start may be a relaxed fit's core fraction outside the range.)
    x = min(max((core_fraction - lo) / (hi - lo), 1e-9), 1.0 - 1e-9)
    z0 = math.log(x / (1.0 - x))
    if setup.enforce_port_ratio:
        # Fitted only after the relaxed optimum widened the throat past the port: start near
        # the port's bound, 95 % of the way from the lowest throat to the widest.
        return jnp.array([z0, _PORT_START])
    if setup.kn_max is None:
        return jnp.array([z0, math.log(0.1 * float(setup.diameter_m) if throat_m is None
                                       else throat_m)])
    if throat_m is None:
        return jnp.array([z0, 0.0])
    # At z1 = 0 the throat's area is twice the limit's; it scales as 1 + e^z1.
    half = float(setup.motor(jnp.array([z0, 0.0])).nozzle.throat_m)
    ratio = 2.0 * (throat_m / half) ** 2 - 1.0
    if ratio <= 0:
        raise ValueError(f"throat_m = {throat_m} is outside the valid range "
                         f"({half / math.sqrt(2.0):.6g}, inf) m: a narrower throat puts the "
                         "chamber above max_pressure_Pa")
    return jnp.array([z0, math.log(ratio)])


def _check(t_s, thrust_N, propellant, propellant_kg, diameter_m, segments, max_pressure_Pa,
           core_fraction):
    t = np.asarray(t_s, dtype=float)
    f = np.asarray(thrust_N, dtype=float)
    if t.ndim != 1 or t.size < 4 or f.shape != t.shape:
        raise ValueError(f"t_s and thrust_N have shapes {t.shape} and {f.shape}; valid: one "
                         "dimension, the same length, at least 4 samples")
    check_range("t_s", t, 0.0)
    if np.any(np.diff(t) <= 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise ValueError(f"t_s[{i}] = {t[i]:g} is not after t_s[{i - 1}] = {t[i - 1]:g}; "
                         "valid: increasing times")
    check_range("thrust_N", f, 0.0)
    if not np.any(f > 0):
        raise ValueError("thrust_N is zero everywhere; valid: a profile with some thrust")
    if propellant.tabs != 1:
        raise ValueError(f"propellant has {propellant.tabs} burn-rate tabs; valid: 1 (the "
                         "pressure limit inverts a single law)")
    check_field("propellant_kg", propellant_kg)
    check_range("diameter_m", diameter_m, 0.0, lo_open=True)
    check_count("segments", segments)
    if max_pressure_Pa is not None:
        check_range("max_pressure_Pa", max_pressure_Pa, 0.0, lo_open=True)
    if np.size(core_fraction) == 0:
        raise ValueError("core_fraction = () is empty; valid: one or more starting core "
                         f"fractions in {CORE_FRACTION_RANGE}")
    check_range("core_fraction", np.asarray(core_fraction, dtype=float), *CORE_FRACTION_RANGE,
                lo_open=True, hi_open=True)


def fit_grain(t_s, thrust_N, propellant: Propellant, propellant_kg, *, diameter_m,
              segments: int = 1, max_pressure_Pa=None, ambient_Pa=0.0,
              core_fraction=(0.25, 0.45, 0.65), restarts: int = 1,
              throat_m=None, expansion=8.0, min_port_ratio=2.0,
              enforce_port_ratio: bool = False, knots: int = 33,
              max_steps: int = 200,
              tol: float = 1e-10) -> GrainFit:
    """The BATES stack (module docstring) whose thrust best follows `thrust_N` (N) at `t_s`
    (s from ignition) in least squares.

    propellant: a single-law Propellant. propellant_kg: the mass to hold, kg (met exactly).
    diameter_m: the grains' outer diameter, m. segments: grains in the stack.
    max_pressure_Pa: the chamber-pressure limit, Pa (None: none). ambient_Pa: the ambient
        pressure of the thrust, Pa (a number, or one per sample; 0: vacuum).
    expansion: the nozzle's exit-to-throat area ratio (given, not fitted: with it free, core,
        throat and exit trade against each other along a valley the fit cannot resolve).
    core_fraction, throat_m: the starting geometry: one or several core fractions (a fit from
        each, the best kept: a BATES thrust curve has more than one basin) and the throat
        (default: twice the limit's throat area with a pressure limit, D/10 without one).
    min_port_ratio: the smallest port-to-throat area ratio at ignition (the core's area over
        the throat's) a result may have; below it the status is `port_ratio_low`. Reported,
        not enforced by default: bounding the throat by the port in the fit's variables made
        the fit lose known geometries.
    enforce_port_ratio: bound the throat by the port as well (its area at most the core's over
        `min_port_ratio`), so that a profile the grain cannot follow gets the best motor that
        can be built instead of `port_ratio_low` (`_bounded_fit`). Where that motor does not
        follow the profile (`FOLLOW_LIMIT`) its status is `port_ratio_low`; where no core
        fraction has a throat that meets both the port and the pressure limit, the result is
        the unbounded fit with the status `port_ratio_low`.
    restarts: Levenberg–Marquardt runs again from where it stopped this many times.
    knots: simulation knots per grain segment. max_steps, tol: Levenberg–Marquardt's limit and
        its relative and absolute tolerance.

    Raises ValueError naming the argument, its value and the valid range. A fit that does not
    converge, or converges on a grain that does not follow the profile (`residual_high`: RMS
    error above `FOLLOW_LIMIT` of the profile's own RMS), is a status, not an error.
    """
    _check(t_s, thrust_N, propellant, propellant_kg, diameter_m, segments, max_pressure_Pa,
           core_fraction)
    check_range("expansion", expansion, 1.0)
    check_range("min_port_ratio", min_port_ratio, 1.0)
    check_count("restarts", restarts, 0)
    check_count("knots", knots, 2)
    check_count("max_steps", max_steps)
    setup = _Setup(propellant=propellant, propellant_kg=jnp.asarray(propellant_kg, float),
                   diameter_m=jnp.asarray(diameter_m, float),
                   kn_max=None if max_pressure_Pa is None else kn_at_pressure(propellant,
                                                                             max_pressure_Pa),
                   ambient_Pa=jnp.asarray(np.max(ambient_Pa), float),
                   expansion=jnp.asarray(expansion, float),
                   min_port_ratio=jnp.asarray(min_port_ratio, float),
                   segments=jnp.asarray(float(segments)),
                   enforce_port_ratio=bool(enforce_port_ratio))
    t = jnp.asarray(t_s, dtype=float)
    target = jnp.asarray(thrust_N, dtype=float)
    ambient = jnp.broadcast_to(jnp.asarray(ambient_Pa, dtype=float), t.shape)
    relaxed = dataclasses.replace(setup, enforce_port_ratio=False)
    sol, steps = _best_solve(relaxed, core_fraction, throat_m, restarts, t, target, ambient,
                             knots, max_steps, tol)
    fit = _fit_result(relaxed, sol, t, target, ambient, knots, steps)
    if setup.enforce_port_ratio and fit.status == GrainFitStatus.PORT_RATIO_LOW:
        fit = _bounded_fit(setup, fit, core_fraction, restarts, t, target, ambient, knots,
                           max_steps, tol)
    return fit


def _bounded_fit(setup, relaxed_fit, core_fraction, restarts, t, target, ambient, knots,
                 max_steps, tol) -> GrainFit:
    """The fit again inside the port's bound, the relaxed optimum being past it. (Where the
    relaxed optimum meets the bound it is the bounded optimum too, and a known geometry is
    recovered as without the bound.)"""
    cores = feasible_cores(setup)
    if cores is None:
        return relaxed_fit  # no core has a throat that meets both bounds: port_ratio_low
    starts = np.append(np.clip(np.atleast_1d(core_fraction), *cores), relaxed_fit.core_fraction)
    # The bounded optimum is typically on the port's bound (the relaxed one is past it): fit on
    # the bound (the core alone free) and between the bounds, and keep the better.
    fits, steps = [], relaxed_fit.steps
    for on_bound in (True, False):
        bounded = dataclasses.replace(setup, core_range=cores, on_port_bound=on_bound)
        sol, more = _best_solve(bounded, starts, None, restarts, t, target, ambient, knots,
                                max_steps, tol)
        steps += more
        fits.append((bounded, sol))
    costs = [float(_cost_of(b, sol.value, t, target, ambient, knots)) for b, sol in fits]
    bounded, sol = fits[int(np.nanargmin(costs))]
    fit = _fit_result(bounded, sol, t, target, ambient, knots, steps)
    if fit.status == GrainFitStatus.RESIDUAL_HIGH:
        # The port's bound keeps the best motor that can be built off the profile (without the
        # bound the throat widened past the port): the motor is returned, as promised, with
        # the status that names the obstacle.
        return dataclasses.replace(fit, status=GrainFitStatus.PORT_RATIO_LOW)
    return fit


def _best_solve(setup, core_fraction, throat_m, restarts, t, target, ambient, knots,
                max_steps, tol):
    """The best Levenberg–Marquardt solution over the starting core fractions, and the steps
    taken in all."""
    best, steps = None, 0
    for f0 in np.atleast_1d(core_fraction):
        z = _start(setup, float(f0), throat_m)
        for _ in range(restarts + 1):
            sol, cost = _solve(setup, z, t, target, ambient, knots, max_steps, tol)
            steps += int(sol.stats["num_steps"])
            z = sol.value
            cost = float(cost)
            if best is None or (np.isfinite(cost) and not cost >= best[0]):
                best = (cost, sol)
    return best[1], steps


@eqx.filter_jit
def _cost_of(setup, z, t, target, ambient, knots):
    scale = jnp.max(jnp.abs(target))
    result = simulate(setup.motor(z), knots=knots)
    r = (thrust_at(result.table, t, ambient) - target) / scale
    return jnp.sum(r * r)


@eqx.filter_jit
def _solve(setup, z0, t, target, ambient, knots, max_steps, tol):
    scale = jnp.max(jnp.abs(target))

    def residuals(z, _):
        result = simulate(setup.motor(z), knots=knots, adjoint=diffrax.ForwardMode())
        return (thrust_at(result.table, t, ambient) - target) / scale

    solver = optx.LevenbergMarquardt(rtol=tol, atol=tol)
    sol = optx.least_squares(residuals, solver, z0, max_steps=max_steps, throw=False,
                             options={"jac": "fwd"})
    return sol, jnp.sum(residuals(sol.value, None) ** 2)


def _fit_result(setup, sol, t, target, ambient, knots, steps) -> GrainFit:
    motor = setup.motor(sol.value)
    result = simulate(motor, knots=knots)
    error = thrust_at(result.table, t, ambient) - target
    rms = float(jnp.sqrt(jnp.mean(error * error)))
    grain = motor.grains[0]
    port_ratio = float((grain.core_diameter_m / motor.nozzle.throat_m) ** 2)
    converged = bool(sol.result == optx.RESULTS.successful)
    # A least-squares solve that runs out of steps says so as the *nonlinear* solver's limit
    # (optimistix's max_steps_reached is its linear solvers').
    stopped = bool((sol.result == optx.RESULTS.nonlinear_max_steps_reached)
                   | (sol.result == optx.RESULTS.max_steps_reached))
    # Levenberg–Marquardt converges on a local optimum whatever its residual (a 1,000 s profile
    # was "met" by a 5.4 s motor, 3.1 times the profile's RMS off): converged must also follow.
    follows = rms <= FOLLOW_LIMIT * float(jnp.sqrt(jnp.mean(target * target)))
    if not bool(result.ok) or not (converged or stopped):
        status = GrainFitStatus.FAILED
    elif port_ratio < float(setup.min_port_ratio) * (1.0 - 1e-9):
        status = GrainFitStatus.PORT_RATIO_LOW
    elif not converged:
        status = GrainFitStatus.MAX_STEPS
    elif follows:
        status = GrainFitStatus.CONVERGED
    else:
        status = GrainFitStatus.RESIDUAL_HIGH
    return GrainFit(
        motor=motor, core_fraction=float(grain.core_diameter_m / grain.diameter_m),
        length_m=float(grain.length_m), throat_m=float(motor.nozzle.throat_m),
        exit_m=float(motor.nozzle.exit_m), burn_time_s=float(result.burn_time_s),
        peak_pressure_Pa=float(jnp.max(result.pressure_Pa)), thrust_rms_N=rms,
        relative_rms=rms / float(jnp.max(jnp.abs(target))), port_ratio=port_ratio,
        propellant_kg=float(motor.propellant_kg), steps=steps,
        status=status)
