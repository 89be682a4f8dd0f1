"""Projected optax optimisation on the unit box of a design space, and `optimize_design`.

One loop serves every design problem: an objective on u ∈ [0, 1]ⁿ (a `Problem`), minimised by
optax (L-BFGS with a zoom line search by default, or Adam) with the iterate clipped to the box
after every step (projected quasi-Newton; the curvature pairs come from the projected steps).
The loop runs inside jit in chunks of `_CHUNK` steps (a lax.while_loop that stops at the
problem's tolerance), so a step costs one gradient, not a Python round trip; between chunks the
progress bar is updated and a stall is detected. One compiled chunk per method and problem kind
serves every study: the mask, bounds, target, multipliers, vehicle and scenario are arrays.

Problem kinds:
- "orbit": f = `design_objective` (the apsis residual and the impact and late-burnout
  penalties, km²); converged when |ρ| ≤ tol (km) on a flight with status OK.
- "payload": the augmented Lagrangian of "maximise the payload subject to ρ = 0",
  L = −m_u / 1 kg + λ·ρ + μ f (`ascent_jax.design._payload`); converged when the projected
  gradient ‖u − P(u − ∇L)‖∞ ≤ tol.
"""

import dataclasses
import enum
import time
from collections.abc import Sequence
from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
from jaxtyping import Array, Float

from .._util import (
    check_choice,
    check_count,
    check_range,
    check_solver_tolerance,
    close_at_end,
    numeric_repr,
)
from ..flight import Flight, fly
from ..model import (
    TARGET,
    Design,
    OrbitTarget,
    Scenario,
    Status,
    Vehicle,
    reached_target,
)
from ..runtime import persistent_jit
from ._limits import Limits, augmented_term
from ._objective import design_objective
from ._space import (
    STEERING_BOUNDS_DEG,
    DesignBounds,
    DesignSpace,
    _box,
    design_bounds,
    design_space,
    free_mask,
)

__all__ = ["METHODS", "OptimizeResult", "OptimizeStop", "Problem", "minimize",
           "objective_and_gradient", "optimize_design"]

_CHUNK = 25
LIMIT_TOL = 1e-4
"""A limit counts as met at g ≤ 1e-4: the peak within 0.01 % of its limit."""
_STALL_RTOL = 1e-10
_OPTIMIZERS = {
    "adam": optax.scale_by_adam(),
    # L-BFGS with optax's default zoom line search (strong Wolfe): it needs value and gradient
    # at trial points, so the compiled chunk holds two gradient traces.
    "lbfgs": optax.lbfgs(),
    # L-BFGS with an Armijo backtracking line search: trial points need the value only, so it
    # compiles ~1/3 faster, at ~4× the iterations.
    "lbfgs_backtracking": optax.lbfgs(
        linesearch=optax.scale_by_backtracking_linesearch(max_backtracking_steps=20)),
}
METHODS: tuple[str, ...] = tuple(_OPTIMIZERS)


class OptimizeStop(enum.StrEnum):
    """Why a design optimisation stopped (a string: it prints and compares as its value)."""

    TOLERANCE = "tolerance"
    """The problem's tolerance was met (orbit: |ρ| ≤ tol on a flight with status OK;
    payload: a stationary point of the augmented Lagrangian)."""
    STALLED = "stalled"
    """A chunk of 25 steps lowered the objective by less than a relative 1e-10."""
    MAX_ITER = "max_iter"
    """The step limit was reached first."""
    LIMITS_VIOLATED = "limits_violated"
    """With `limits`: the last outer iteration ended with a limit still exceeded (by more than
    1e-4): no design in reach of the free variables honours it, or more outer iterations
    (`max_outer`) are needed."""


def _as_float(x):
    return jnp.asarray(x, dtype=float)


class Problem(eqx.Module):
    """An objective on the unit box of `space` (see the module docstring for the kinds).

    base_u: the starting point; frozen variables (mask False) keep its value.
    multiplier, penalty: λ (one per residual: 2, or 3 with a target inclination) and μ of the
        "payload" kind (unused by "orbit").
    limits: the `Limits` on the peak loads (None: none); limit_multiplier, limit_penalty: their
        augmented Lagrangian's ν (one per limit) and μ (`_limits.augmented_term`).
    """

    space: DesignSpace
    base_u: Float[Array, " n"]
    mask: Array
    target: OrbitTarget
    multiplier: Float[Array, " k"]
    penalty: Float[Array, ""]
    rtol: Float[Array, ""] = eqx.field(converter=_as_float)
    """The simulator's tolerances: values, so a new tolerance compiles nothing new."""
    atol: Float[Array, ""] = eqx.field(converter=_as_float)
    kind: str = eqx.field(static=True, default="orbit")
    limits: Limits | None = None
    limit_multiplier: Float[Array, " j"] = eqx.field(default_factory=lambda: jnp.zeros(0))
    limit_penalty: Float[Array, ""] = eqx.field(default_factory=lambda: jnp.ones(()))

    @property
    def n_limits(self) -> int:
        return 0 if self.limits is None else self.limits.count

    def point(self, u):
        """(Design, Vehicle, Scenario) at u, projected, frozen variables from base_u."""
        return self.space.from_unit(jnp.where(self.mask, _box(u), self.base_u))

    def objective(self, u):
        design, vehicle, scenario = self.point(u)
        terms = design_objective(design, self.target, vehicle, scenario, rtol=self.rtol,
                                 atol=self.atol, limits=self.limits)
        payload = jnp.asarray(vehicle.payload_kg, dtype=float)
        if self.kind == "orbit":
            value = terms.value
        else:
            value = (-payload + jnp.dot(self.multiplier, terms.residual_km)
                     + self.penalty * terms.value)
        if self.n_limits:
            value = value + augmented_term(terms.limit_g, self.limit_multiplier,
                                           self.limit_penalty)
        return value, (terms.residual_km, terms.flight.status, payload, terms.limit_g)

    def converged(self, u, grad, residual, status, tol, limit_g=None):
        if self.kind == "orbit":
            ok = (jnp.linalg.norm(residual) <= tol) & (status == Status.OK)
            if self.n_limits:
                ok = ok & (jnp.max(limit_g) <= LIMIT_TOL)
            return ok
        step = jnp.where(self.mask, _box(u - grad) - _box(u), 0.0)
        return jnp.max(jnp.abs(step)) <= tol


def _cosine_lr(step, lr0, total):
    # optax.cosine_decay_schedule with alpha = 1e-3, written on arrays so that lr0 and the
    # horizon are traced, not baked into the compiled chunk.
    frac = jnp.minimum(step / jnp.maximum(total, 1.0), 1.0)
    return lr0 * (1e-3 + (1.0 - 1e-3) * 0.5 * (1.0 + jnp.cos(jnp.pi * frac)))


@eqx.filter_jit
def _objective(problem, u):
    # Jitted on its own so that the flight is traced once: L-BFGS's line search asks for the
    # value and the gradient again in its own branches, and each plain call would retrace the
    # whole simulator (seconds, on every run: a persistent cache skips compilation, not
    # tracing). JAX reuses a jitted function's trace for arguments of the same types.
    return problem.objective(u)


class _Chunk(eqx.Module):
    """The optimiser loop's state inside one compiled chunk (and, at its end, its result):
    the iterate and optax's state, the step in the chunk, whether the problem's test passed,
    the per-step histories of f, |ρ| and status, the best point seen, and the gradient, ρ and
    limit values g at the last evaluated point."""

    u: Array
    opt_state: object
    i: Array
    done: Array
    f: Array
    d: Array
    s: Array
    best_u: Array
    best_f: Array
    grad: Array
    residual: Array
    limit_g: Array


@persistent_jit("design_chunk")
def _run_chunk(u, opt_state, step0, problem, hyper, method) -> _Chunk:
    lr0, total, tol, n_max = hyper
    value_and_grad = jax.value_and_grad(lambda w: _objective(problem, w), has_aux=True)

    def cond(c):
        return (c.i < _CHUNK) & ~c.done & (step0 + c.i <= n_max)

    def body(c):
        (value, (residual, status, payload, g)), grad = value_and_grad(c.u)
        grad = jnp.where(problem.mask, grad, 0.0)
        done = (problem.converged(c.u, grad, residual, status, tol, g)
                | (step0 + c.i >= n_max))
        opt = _OPTIMIZERS[method]
        # optax mixes its int32 step count with floats (bias correction), which a caller's
        # strict dtype promotion (the test suite's) would refuse; the physics stays strict.
        with jax.numpy_dtype_promotion("standard"):
            if method == "adam":
                step, new_state = opt.update(grad, c.opt_state, c.u)
                step = -_cosine_lr(step0 + c.i, lr0, total) * step
            else:
                step, new_state = opt.update(
                    grad, c.opt_state, c.u, value=value, grad=grad,
                    value_fn=lambda w: _objective(problem, w)[0],
                )
        new_u = _box(c.u + jnp.where(problem.mask, step, 0.0))

        def keep(old, new):
            return jax.tree_util.tree_map(lambda a, b: jnp.where(done, a, b), old, new)

        better = value < c.best_f
        return _Chunk(
            u=keep(c.u, new_u), opt_state=keep(c.opt_state, new_state), i=c.i + 1, done=done,
            f=c.f.at[c.i].set(value), d=c.d.at[c.i].set(jnp.linalg.norm(residual)),
            s=c.s.at[c.i].set(status), best_u=jnp.where(better, c.u, c.best_u),
            best_f=jnp.where(better, value, c.best_f), grad=grad, residual=residual,
            limit_g=g)

    nan = jnp.full(_CHUNK, jnp.nan)
    init = _Chunk(u=u, opt_state=opt_state, i=jnp.array(0), done=jnp.array(False), f=nan, d=nan,
                  s=jnp.full(_CHUNK, -1, dtype=jnp.int32), best_u=u, best_f=jnp.array(jnp.inf),
                  grad=jnp.zeros_like(u), residual=jnp.zeros(problem.target.n_residuals),
                  limit_g=jnp.zeros(problem.n_limits))
    return jax.lax.while_loop(cond, body, init)


@dataclasses.dataclass(frozen=True)
class MinimizeResult:
    """Outcome of `minimize`: the best point, the histories, and why the loop stopped."""

    u: Array
    value_history: np.ndarray
    distance_history: np.ndarray
    iterations: int
    stop: OptimizeStop


def _hyper(learning_rate, horizon, tol, n_max):
    # Strongly typed, always: a weakly typed scalar would compile the chunk again.
    return (jnp.asarray(learning_rate, dtype=float), jnp.asarray(horizon, dtype=float),
            jnp.asarray(tol, dtype=float), jnp.asarray(n_max, dtype=jnp.int64))


def initial_state(method: str, u):
    """optax's initial state for `method`, with its Python-scalar leaves made strongly typed:
    the states the compiled chunk returns are, and a weakly typed first state would compile the
    chunk a second time."""
    state = _OPTIMIZERS[method].init(u)
    return jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype=jnp.asarray(x).dtype), state)


def minimize(problem: Problem, *, method: str = "lbfgs", max_iter: int = 300,
             learning_rate: float = 0.02, tol: float = 0.05, progress: bool = False,
             desc: str | None = None) -> MinimizeResult:
    """Minimise `problem` from its base point with optax, projected onto the unit box.

    Stops at the problem's tolerance `tol`, at a stall (a chunk of 25 steps lowers the value by
    less than a relative 1e-10), or after `max_iter` steps. Deterministic.
    """
    from tqdm.auto import tqdm

    hyper = _hyper(learning_rate, max_iter, tol, max_iter)
    u = problem.base_u
    opt_state = initial_state(method, u)
    values, distances = [], []
    best_u, best_value = u, np.inf
    stop, step = OptimizeStop.MAX_ITER, 0
    bar = tqdm(total=max_iter, desc=desc or method, disable=not progress)
    while True:
        out = _run_chunk(u, opt_state, jnp.asarray(step, dtype=jnp.int64), problem, hyper,
                         method)
        u, opt_state, done, chunk_best_u = out.u, out.opt_state, out.done, out.best_u
        n = int(out.i)
        f, d, s = np.asarray(out.f)[:n], np.asarray(out.d)[:n], np.asarray(out.s)[:n]
        chunk_best = float(np.min(np.where(np.isfinite(f), f, np.inf)))
        improved = (not np.isfinite(best_value)
                    or chunk_best < best_value - _STALL_RTOL * abs(best_value))
        if chunk_best < best_value:
            best_value, best_u = chunk_best, chunk_best_u
        values.extend(f.tolist())
        distances.extend(d.tolist())
        if bool(done):
            if problem.kind == "orbit":
                converged = d[-1] <= tol and s[-1] == Status.OK
            else:
                converged = step + n - 1 < max_iter
                if converged:
                    best_u = u  # the stationary point itself, not the lowest value seen
            stop = OptimizeStop.TOLERANCE if converged else OptimizeStop.MAX_ITER
            step += n - 1
            bar.update(n - 1)
            break
        step += n
        bar.update(n)
        bar.set_postfix(dist_km=f"{float(d[-1]):.3g}", f=f"{float(f[-1]):.3g}")
        if not improved:
            stop = OptimizeStop.STALLED
            break
    close_at_end(bar, f"stop {stop}")
    return MinimizeResult(u=jnp.where(problem.mask, _box(best_u), problem.base_u),
                          value_history=np.asarray(values), distance_history=np.asarray(distances),
                          iterations=step, stop=stop)


@dataclasses.dataclass(frozen=True)
class OptimizeResult:
    """Outcome of `optimize_design`.

    design: the best design found (in the box). start: the starting design (projected).
    flight: `design` re-flown by the plain simulator `fly` at the confirmation tolerance.
    reached: the reach criterion for `flight` (`ascent_jax.reached_target`).
    value_history: objective f (km²) of each evaluated iterate; distance_history: |ρ| (km).
    iterations: optimiser steps taken.
    compile_s: the optimiser's compiled chunk made ready (traced and compiled, or loaded from the
        cache), measured as one call with no step taken (one objective evaluation), s.
    run_s: the optimisation steps themselves, s.
    wall_s: wall time of the whole call, compile, steps and the confirming re-flight (with its
        own compilation) included, s.
    stop: why the loop ended (`OptimizeStop`: "tolerance", "stalled" or "max_iter").
    vehicle, scenario: those `design` flies: the inputs, with the extras `free` named (the
        launch angle, azimuth or steering angles of the scenario; the payload or stage split
        of the vehicle) at the optimum.
    """

    design: Design
    start: Design
    flight: Flight | None
    reached: bool
    value_history: np.ndarray
    distance_history: np.ndarray
    iterations: int
    wall_s: float
    stop: str
    method: str
    compile_s: float = float("nan")
    run_s: float = float("nan")
    vehicle: Vehicle | None = None
    scenario: Scenario | None = None

    def __repr__(self) -> str:
        return numeric_repr(self)

    @property
    def converged(self) -> bool:
        return self.stop == OptimizeStop.TOLERANCE


def _check_common(method, rtol, atol, target):
    check_choice("method", method, METHODS)
    check_solver_tolerance("rtol", rtol)
    check_solver_tolerance("atol", atol)
    if not isinstance(target, OrbitTarget):
        raise ValueError(f"target = {target!r} is not an OrbitTarget")


def optimize_design(
    start: Design,
    *,
    free: str | Sequence[str] = "all",
    target: OrbitTarget = TARGET,
    bounds: DesignBounds | None = None,
    vehicle: Vehicle | None = None,
    scenario: Scenario | None = None,
    method: Literal["adam", "lbfgs", "lbfgs_backtracking"] = "lbfgs",
    max_iter: int = 300,
    learning_rate: float = 0.02,
    tol_km: float = 0.05,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    confirm_tol: float | None = 1e-12,
    progress: bool = True,
    desc: str | None = None,
    limits: Limits | None = None,
    max_outer: int = 15,
    steering_deg: tuple[float, float] = STEERING_BOUNDS_DEG,
) -> OptimizeResult:
    """Tune the `free` variables of `start` toward `target` with optax, inside `bounds`.

    Deterministic: the same inputs give the same iterates (there is no random state).
    Stops at the tolerance, when the residual |ρ| ≤ `tol_km` (km) on a flight with status OK;
    at a stall, when a chunk of 25 steps lowers f by less than a relative 1e-10 (a local
    optimum, e.g. an unreachable target); or after `max_iter` steps.

    free: "all", or groups/names (`free_mask`); the others stay at `start`.
    method: "lbfgs" (optax L-BFGS, zoom line search), "lbfgs_backtracking" (L-BFGS, Armijo
        backtracking) or "adam" (Adam, cosine-decayed from `learning_rate` to 1e-3 of it over
        `max_iter`); all in unit-box coordinates u with the projection P onto [0, 1]ⁿ.
    rtol, atol: simulator tolerances inside the loop. confirm_tol: rtol = atol of the plain
        `fly` that re-flies the best design (None: no re-flight; `flight` is None and
        `reached` False).
    limits: a `Limits` on the peak loads: inequality constraints by an augmented Lagrangian
        (`_limits`), up to `max_outer` multiplier updates, each an inner solve of `max_iter`
        steps; met at g ≤ 1e-4.
    steering_deg: (lowest, highest) angle of a free steering knot, deg (docs/model.md,
        "Steering and limits"; `design_space`).

    A `start` with motor tables (thrust curves, grains: `Design.from_motors`) flies them in
    every iterate; `free` may then move the coasts, the launch angle and the constant-thrust
    stages, not a table stage's Isp or ṁ (ValueError).
    """
    _check_common(method, rtol, atol, target)
    check_count("max_iter", max_iter, 0)
    check_range("learning_rate", learning_rate, 0.0, lo_open=True)
    check_range("tol_km", tol_km, 0.0)
    if confirm_tol is not None:
        check_solver_tolerance("confirm_tol", confirm_tol)
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else scenario
    bounds = design_bounds(scenario=scenario) if bounds is None else bounds
    space = design_space(free=free, bounds=bounds, vehicle=vehicle, scenario=scenario,
                         motors_from=start, steering_deg=steering_deg)
    t0 = time.perf_counter()
    problem = orbit_problem(space, start, free, target, rtol, atol, limits=limits)
    _check_table_stages_frozen(space, problem.mask)
    # The compiled chunk made ready on its own (no step taken), so that compile and run time
    # are reported apart; the loop below reuses it.
    evaluate(problem, problem.base_u, method)
    compile_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    if problem.n_limits:
        check_count("max_outer", max_outer)
        res = _limited(problem, max_outer, method=method, max_iter=max_iter,
                       learning_rate=learning_rate, tol=tol_km, progress=progress, desc=desc)
    else:
        res = minimize(problem, method=method, max_iter=max_iter, learning_rate=learning_rate,
                       tol=tol_km, progress=progress, desc=desc)
    run_s = time.perf_counter() - t1
    design, vehicle, scenario = space.from_unit(res.u)
    flight = None
    if confirm_tol is not None:
        flight = confirm(design, vehicle, scenario, confirm_tol)
        jax.block_until_ready(flight)
    return OptimizeResult(
        design=design, start=space.from_unit(problem.base_u)[0], flight=flight,
        reached=flight is not None and reached_target(flight, target),
        value_history=res.value_history, distance_history=res.distance_history,
        iterations=res.iterations, wall_s=time.perf_counter() - t0, stop=res.stop,
        vehicle=vehicle, scenario=scenario,
        method=method, compile_s=compile_s, run_s=run_s)


def _check_table_stages_frozen(space, mask) -> None:
    """ValueError where `free` moves the Isp or ṁ of a stage that burns a motor table: its
    table sets the thrust, and those are only its averages."""
    chosen = {n for n, m in zip(space.names, np.asarray(mask), strict=True) if m}
    for stage in space.table_stages:
        for name in (f"isp{stage}_s", f"mdot{stage}_kgs"):
            if name in chosen:
                raise ValueError(f"free = {name!r}: stage {stage} burns a motor table (its "
                                 "thrust curve or grain sets Isp and mass flow); free the "
                                 "coasts, gamma0 and the constant-thrust stages only")


def orbit_problem(space, start, free, target, rtol, atol, vehicle=None, scenario=None,
                  limits=None):
    """The "orbit" Problem on `space` from `start` (projected onto the box)."""
    base_u = _box(space.to_unit(start, vehicle, scenario))
    n_lim = 0 if limits is None else limits.count
    return Problem(space=space, base_u=base_u, mask=free_mask(free, space.names),
                   target=target, multiplier=jnp.zeros(target.n_residuals),
                   penalty=jnp.zeros(()), rtol=float(rtol), atol=float(atol), kind="orbit",
                   limits=limits, limit_multiplier=jnp.zeros(n_lim),
                   limit_penalty=jnp.asarray(_ORBIT_LIMIT_PENALTY))


# The limits' starting penalty in the orbit problem (km² per unit of g²): 1 % over a limit
# first costs as much as a 0.7 km apsis error.
_ORBIT_LIMIT_PENALTY = 1e4


def _limited(problem: Problem, max_outer: int, *, method, max_iter, learning_rate, tol,
             progress, desc) -> MinimizeResult:
    """The orbit problem with limits: inner solves of f + ψ(g; ν, μ), then ν ← max(0, ν + μ g)
    and μ × 10 when max g does not fall fourfold, until |ρ| ≤ tol and max g ≤ LIMIT_TOL."""
    nu, mu, prev = np.zeros(problem.n_limits), float(problem.limit_penalty), np.inf
    values, distances, total, res = [], [], 0, None
    for outer in range(1, max_outer + 1):
        problem = eqx.tree_at(lambda p: (p.limit_multiplier, p.limit_penalty), problem,
                              (jnp.asarray(nu), jnp.asarray(mu)))
        res = minimize(problem, method=method, max_iter=max_iter, learning_rate=learning_rate,
                       tol=tol, progress=progress, desc=f"{desc or method} [{outer}]")
        problem = eqx.tree_at(lambda p: p.base_u, problem, res.u)
        values.extend(res.value_history.tolist())
        distances.extend(res.distance_history.tolist())
        total += res.iterations
        _, _, rho, status, g = evaluate(problem, res.u, method, limits=True)
        over = float(np.max(g))
        if np.linalg.norm(rho) <= tol and over <= LIMIT_TOL and status == Status.OK:
            return dataclasses.replace(res, value_history=np.asarray(values),
                                       distance_history=np.asarray(distances),
                                       iterations=total, stop=OptimizeStop.TOLERANCE)
        nu = np.maximum(nu + mu * g, 0.0)
        if over > LIMIT_TOL and over > 0.25 * prev:
            mu *= 10.0
        prev = over
    stop = OptimizeStop.LIMITS_VIOLATED if over > LIMIT_TOL else OptimizeStop.MAX_ITER
    return dataclasses.replace(res, value_history=np.asarray(values),
                               distance_history=np.asarray(distances), iterations=total,
                               stop=stop)


def evaluate(problem: Problem, u, method: str = "lbfgs", *, limits: bool = False):
    """(value, gradient over u (zero for frozen variables), ρ (km), status) of `problem` at u,
    and with `limits` the limit values g too, by the compiled chunk with no step taken: no
    compilation beyond the optimiser's own."""
    hyper = _hyper(1.0, 1.0, 0.0, 0)
    out = _run_chunk(jnp.asarray(u), initial_state(method, jnp.asarray(u)),
                     jnp.asarray(0, dtype=jnp.int64),
                     problem, hyper, method)
    values = (float(out.f[0]), np.asarray(out.grad), np.asarray(out.residual), int(out.s[0]))
    return (*values, np.asarray(out.limit_g)) if limits else values


def objective_and_gradient(
    design: Design,
    *,
    free: str | Sequence[str] = "all",
    target: OrbitTarget = TARGET,
    bounds: DesignBounds | None = None,
    vehicle: Vehicle | None = None,
    scenario: Scenario | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    method: str = "lbfgs",
) -> tuple[float, np.ndarray, np.ndarray, int]:
    """f (km²), ∂f/∂u over the unit-box coordinates (zero for frozen variables), the residual
    ρ (km) and the status, at `design` (projected onto the box).

    It runs the compiled step of optimiser `method` (METHODS) with no step taken, so it shares
    that compilation with `optimize_design`: ∂f/∂x in physical units is ∂f/∂u / (upper − lower).
    """
    _check_common(method, rtol, atol, target)
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else scenario
    bounds = design_bounds(scenario=scenario) if bounds is None else bounds
    space = design_space(bounds=bounds, vehicle=vehicle, scenario=scenario)
    problem = orbit_problem(space, design, free, target, rtol, atol)
    return evaluate(problem, problem.base_u, method)


@persistent_jit("confirm_flight")
def _confirm_flight(design, vehicle, scenario, tol):
    return fly(design, vehicle, scenario, rtol=tol, atol=tol)


def confirm(design, vehicle, scenario, tol):
    """`design` re-flown by the plain `fly` at rtol = atol = tol (one compiled flight for every
    tol: the tolerance is a value; kept in the store of traced computations when the cache is
    on, so a warm run does not trace it), with its default peak samples: those a limited
    objective uses."""
    return _confirm_flight(design, vehicle, scenario, jnp.asarray(float(tol)))
