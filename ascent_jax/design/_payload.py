"""The largest payload a vehicle puts into a target orbit, by an augmented Lagrangian.

    maximise m_u   over the free variables (motors, coasts, γ0, payload, stage split)
    subject to ρ(x) = 0, inside the design box,

with ρ = (r̂a − ra*, rp − rp*) the design objective's apsis residual (km; `design_objective`):
the flight ends in the target orbit itself, which meets the reach criterion
(|ra − ra*| ≤ 1 km, rp ≥ 6477 km) with the criterion's slack to spare. The multiplier λ says
what that slack is worth: dm_u*/d(ra*) = λ_ra and dm_u*/d(rp*) = λ_rp, in kg per km.

Method (Nocedal & Wright, Numerical Optimization, Algorithm 17.4). The inner problem minimises

    L(x; λ, μ) = −m_u / 1 kg + λ·ρ + μ f,    f = ½|ρ|² + the impact and late-burnout terms,

over the unit box with the design module's projected L-BFGS (`minimize`, problem kind
"payload"); then λ ← λ + μ ρ, and μ grows tenfold whenever |ρ| has not fallen fourfold. The
constraint is enforced, not traded: the loop ends only when |ρ|∞ ≤ tol_km at a stationary
point of L, and the result is re-flown by `fly` at rtol 1e-12 and judged by the reach criterion.

With load limits the loop hands over to SQP (`_sqp`, scipy's SLSQP) once it is near (|ρ|∞ ≤
0.1 km, every limit within 1 %): SLSQP converges the active limits in tens of steps where the
inner L-BFGS creeps. If SLSQP does not converge (its step limit, a failed line search, a point
that misses a constraint), the augmented Lagrangian goes on: from SLSQP's last point where that
is still near the constraints and carries more payload, else from where it handed over.
"""

import dataclasses
import enum
import time
from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._util import (
    as_float_numpy,
    check_choice,
    check_count,
    check_range,
    check_solver_tolerance,
    check_tolerance,
    numeric_repr,
)
from ..flight import BURN_PHASES, Flight
from ..model import (
    TARGET,
    Design,
    OrbitTarget,
    Scenario,
    Status,
    Vehicle,
    check_field,
    reached_target,
    require_constant_thrust,
    status_name,
)
from ._limits import Limits
from ._optimizer import (
    LIMIT_TOL,
    OptimizeStop,
    Problem,
    _check_common,
    confirm,
    evaluate,
    minimize,
)
from ._space import (
    DesignBounds,
    DesignSpace,
    _box,
    _expand,
    design_bounds,
    design_space,
    free_mask,
)
from ._sqp import near_constraints, sqp_finish, values_and_jacobian

__all__ = ["PAYLOAD_FREE", "CatalogueScreen", "PayloadResult", "PayloadStop", "catalogue_screen",
           "maximize_payload", "payload_space"]

PAYLOAD_FREE = ("isp", "mdot", "coast", "gamma0", "payload")
FINISHES = ("slsqp", None)
"""How a limited payload solve may finish: by SLSQP once near, or (None) by the augmented
Lagrangian alone."""

# The outer loop ends when |ρ| ≤ tol_km and the payload moved by less than this (relative)
# since the last outer step: the inner solves are then as stationary as the simulator's
# tolerance lets their gradients be.
_SETTLED_RTOL = 1e-5
_MAX_PENALTY = 1e4
# The limits' penalty μ_g (kg per unit of g²): a peak 10 % over its limit first costs 5 kg.
_LIMIT_PENALTY = 1e3
_MAX_LIMIT_PENALTY = 1e7
"""The variables of the payload problem P1: motors, coasts, launch angle and payload."""


class PayloadStop(enum.StrEnum):
    """Why a payload maximisation stopped (a string: it prints and compares as its value)."""

    CONVERGED = "converged"
    """|ρ| ≤ tol_km at a stationary point of the augmented Lagrangian, the payload settled."""
    MAX_OUTER = "max_outer"
    """The outer (multiplier) iteration limit was reached first."""
    INFEASIBLE = "infeasible"
    """|ρ| stayed large with the largest penalty: the target is out of reach in the box."""


@dataclasses.dataclass(frozen=True)
class PayloadResult:
    """Outcome of `maximize_payload`.

    payload_kg: the largest payload found. design, vehicle, scenario: the optimum.
    flight: the optimum re-flown by `fly` at the confirmation tolerance; reached: the reach
        criterion for it. residual_km: ρ at the optimum (inside the loop's solver).
    multiplier_kg_per_km: (λ_ra, λ_rp), dm_u*/d(ra*) and dm_u*/d(rp*), kg/km: the first-order
        estimate at the optimum, ∇m_u = λᵀ∇ρ by least squares over the free variables that are
        inside their bounds (the augmented-Lagrangian iterate, noisier, is in `history`).
    limit_multiplier_kg: ν (one per set limit, kg per unit of g = peak/limit − 1): the payload
        a limit costs, dm_u*/dε for the limit raised by a fraction ε (1 % more q allowed: about
        0.01 ν kg more payload); 0 for a limit that is not active; None without limits. Fitted
        with λ, ν ≥ 0.
    stationarity: the relative residual |∇m_u − λᵀ∇ρ − νᵀ∇g| / |∇m_u| of that fit.
    iterations: inner optimiser steps in all (L-BFGS's and SLSQP's); outer: augmented-Lagrangian
        rounds.
    stop: a `PayloadStop`: "converged" (|ρ| ≤ tol at a stationary point), "max_outer" or
        "infeasible" (|ρ|
        stays large with a large penalty: the target cannot be reached in the box).
    history: one dict per outer iteration (payload, |ρ|, λ, μ, inner steps), and one for the
        SLSQP finish (`finish`, `finish_steps`, `finish_ok`, `finish_message`) where it ran.
    """

    payload_kg: float
    design: Design
    vehicle: Vehicle
    scenario: Scenario
    flight: Flight | None
    reached: bool
    residual_km: np.ndarray
    multiplier_kg_per_km: np.ndarray
    stationarity: float
    iterations: int
    outer: int
    wall_s: float
    stop: str
    history: list
    space: DesignSpace
    u: jax.Array
    limits: Limits | None = None
    limit_multiplier_kg: np.ndarray | None = None

    @property
    def within_limits(self) -> bool | None:
        """The re-flown optimum's peak loads within its limits (to LIMIT_TOL); None without
        limits or a re-flight."""
        if self.limits is None or self.flight is None:
            return None
        g = np.asarray(self.limits.constraints(self.flight.loads))
        return bool(np.all(g <= LIMIT_TOL))

    def __repr__(self) -> str:
        return numeric_repr(self)

    def record(self) -> dict:
        """Plain data: the study record of the payload experiment."""
        o = self.flight.orbit if self.flight is not None else None
        return dict(
            payload_kg=self.payload_kg,
            isp_s=np.asarray(self.design.isp_s).tolist(),
            mdot_kgs=np.asarray(self.design.mdot_kgs).tolist(),
            coast1_s=float(self.design.coast_s[0]), coast2_s=float(self.design.coast_s[1]),
            gamma0_deg=float(self.scenario.gamma0_deg),
            stage_kg=self.space.stage_kg(self.vehicle).tolist(),
            rp_km=None if o is None else float(o.rp_km),
            ra_km=None if o is None else float(o.ra_km),
            reached=bool(self.reached), iterations=int(self.iterations), outer=int(self.outer),
            wall_s=float(self.wall_s),
            multiplier_kg_per_km=float(self.multiplier_kg_per_km[0]),
            multiplier_rp_kg_per_km=float(self.multiplier_kg_per_km[1]),
            **({} if len(self.multiplier_kg_per_km) < 3 else dict(
                multiplier_plane_kg_per_km=float(self.multiplier_kg_per_km[2]))),
            azimuth_deg=float(self.scenario.azimuth_deg),
            steering=None if self.scenario.steering is None else dict(
                t_s=np.asarray(self.scenario.steering.t_s).tolist(),
                angle_deg=np.asarray(self.scenario.steering.angle_deg).tolist()),
            max_q_kPa=None if self.flight is None else float(self.flight.loads.max_q_kPa),
            max_q_t_s=None if self.flight is None else float(self.flight.loads.max_q_t_s),
            max_axial_g=None if self.flight is None else float(self.flight.loads.max_axial_g),
            max_axial_t_s=None if self.flight is None
            else float(self.flight.loads.max_axial_t_s),
            limits=None if self.limits is None else self.limits.record(),
            limit_multiplier_kg=None if self.limit_multiplier_kg is None else dict(
                zip(self.limits.names, np.asarray(self.limit_multiplier_kg).tolist(),
                    strict=True)),
            within_limits=self.within_limits,
            inclination_deg=None if self.flight is None
            else float(np.rad2deg(self.flight.orbit.inclination_rad)),
            stationarity=float(self.stationarity),
            residual_km=np.asarray(self.residual_km).tolist(), stop=self.stop,
            status=None if self.flight is None else status_name(self.flight.status),
            last_burnout_s=None if self.flight is None
            else float(self.flight.phase_end_t_s[BURN_PHASES[-1]]))


def payload_space(*, bounds: DesignBounds | None = None, vehicle: Vehicle | None = None,
                  scenario: Scenario | None = None, azimuth: bool = False,
                  steering: bool = False, **extras) -> DesignSpace:
    """The design space of every payload problem: the eight motor and coast variables, γ0, the
    payload and the stage split (one space, so one compilation serves P1, P2 and P3; a problem
    frees what it needs), and the launch azimuth when `azimuth`."""
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else scenario
    bounds = design_bounds(scenario=scenario) if bounds is None else bounds
    groups = (("coast", "gamma0", "payload", "split") + (("azimuth",) if azimuth else ())
              + (("steering",) if steering else ()))
    return design_space(free=groups, bounds=bounds, vehicle=vehicle, scenario=scenario,
                        **extras)


def payload_gradients(problem: Problem, u, method: str = "lbfgs"):
    """∇m_u (n,) and ∇ρ (k, n) at u over the unit coordinates (zero for frozen variables).

    With μ = 0 the gradient of L is −∇m_u + λᵀ∇ρ, so k + 1 evaluations of the compiled chunk
    (λ = 0 and each unit vector) give both, without compiling anything else."""
    def grad_at(lam):
        # The limits' term off (ν = 0, a vanishing μ_g): ∇m_u and ∇ρ alone.
        p = eqx.tree_at(lambda q: (q.multiplier, q.penalty, q.limit_multiplier,
                                   q.limit_penalty), problem,
                        (jnp.asarray(lam, dtype=float), jnp.zeros(()),
                         jnp.zeros_like(problem.limit_multiplier), jnp.asarray(1e-12)))
        return evaluate(p, u, method)[1]

    k = problem.target.n_residuals
    g0 = grad_at(np.zeros(k))
    return -g0, np.stack([grad_at(np.eye(k)[i]) - g0 for i in range(k)])


# A limit counts as active in the optimality fit within this much of its bound (g ≥ −_ACTIVE_G):
# at a limited optimum an active limit sits at |g| ≤ LIMIT_TOL, an inactive one far below.
_ACTIVE_G = 1e-3


def kkt_multiplier(problem: Problem, u, method: str = "lbfgs"):
    """(λ (k,), ν (j,), relative residual): the first-order optimality fit ∇m_u ≈ λᵀ∇ρ + νᵀ∇g
    over the free variables strictly inside the box, by least squares with ν ≥ 0, and ν = 0
    for a limit that is not active (g < −_ACTIVE_G). Without limits ν is empty. Why ν in the
    fit: with a limit active, ∇m_u − λᵀ∇ρ is not zero at the optimum, and λ fitted alone would
    absorb the limit's share."""
    from scipy.optimize import lsq_linear

    k, j = problem.target.n_residuals, problem.n_limits
    if j:
        c, jac = (np.asarray(a) for a in values_and_jacobian(problem, jnp.asarray(u)))
        grad_p, grad_c, grad_g, g = jac[0], jac[1:1 + k], jac[1 + k:1 + k + j], c[1 + k:1 + k + j]
    else:
        grad_p, grad_c = payload_gradients(problem, u, method)
        grad_g, g = np.zeros((0, grad_p.size)), np.zeros(0)
    inside = np.asarray(problem.mask) & (np.asarray(u) > 1e-9) & (np.asarray(u) < 1 - 1e-9)
    active = np.flatnonzero(g >= -_ACTIVE_G)
    a = np.concatenate([grad_c, grad_g[active]])[:, inside].T
    b = grad_p[inside]
    lower = np.concatenate([np.full(k, -np.inf), np.zeros(active.size)])
    x = lsq_linear(a, b, bounds=(lower, np.inf), method="bvls").x
    nu = np.zeros(j)
    nu[active] = x[k:]
    return x[:k], nu, float(np.linalg.norm(a @ x - b) / max(np.linalg.norm(b), 1e-300))


def maximize_payload(
    start: Design,
    *,
    free: str | Sequence[str] = PAYLOAD_FREE,
    target: OrbitTarget = TARGET,
    space: DesignSpace | None = None,
    vehicle: Vehicle | None = None,
    scenario: Scenario | None = None,
    payload_kg: float | None = None,
    tol_km: float = 1e-3,
    max_outer: int = 25,
    max_inner: int = 100,
    inner_tol: float = 1e-4,
    penalty: float = 0.01,
    multiplier=None,
    limits: Limits | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    confirm_tol: float | None = 1e-12,
    method: str = "lbfgs",
    finish: str | None = "slsqp",
    max_finish: int = 300,
    progress: bool = False,
    desc: str | None = None,
) -> PayloadResult:
    """The largest payload (kg) that puts the flight into `target`, over the `free` variables.

    start: the starting motors and coasts; vehicle, scenario: the stages as built and the launch
        state (their payload and γ0 are the starting values; default: the study's vehicle, whose
        stages 11,648 / 960 / 142 kg carry 50 kg). payload_kg overrides the starting payload.
    free: groups or names (`free_mask`): "isp", "mdot", "coast", "gamma0", "payload", "split",
        "azimuth" (the launch heading; its space is then made with it).
    space: the design space (default `payload_space()`); its bounds are the design box.
    tol_km: |ρ|∞ at which the constraint counts as met. inner_tol: stationarity of the inner
        problem (projected gradient in unit coordinates, kg per unit). penalty, multiplier:
        the starting μ (kg/km²) and λ (kg/km, one per residual; default 0), e.g. from a
        neighbouring solve.
    limits: a `Limits` on the peak dynamic pressure and axial load, inequality constraints
        of the same augmented Lagrangian (`_limits`); met at g ≤ 1e-4 (within 0.01 %).
    finish: with `limits`, "slsqp" hands the solve over to SLSQP once it is near (module
        docstring), for at most `max_finish` SLSQP steps; None keeps the augmented Lagrangian
        to the end.
    rtol, atol: simulator tolerances in the loop; confirm_tol: those of the re-flight (with
        `limits`, flown with the loop's peak sampling, so that the loads are judged alike).

    Never raises on a numerical failure; `stop` and `reached` say how it ended.
    """
    require_constant_thrust(start, "maximize_payload")
    _check_payload_options(method=method, rtol=rtol, atol=atol, target=target, tol_km=tol_km,
                           inner_tol=inner_tol, penalty=penalty, max_outer=max_outer,
                           max_inner=max_inner, confirm_tol=confirm_tol, limits=limits,
                           finish=finish, max_finish=max_finish)
    lam0 = _starting_multiplier(multiplier, target)
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else scenario
    if payload_kg is not None:
        check_field("payload_kg", payload_kg)
        vehicle = eqx.tree_at(lambda v: v.payload_kg, vehicle, jnp.asarray(payload_kg, float))
    space = _space_for(free, vehicle, scenario) if space is None else space
    t0 = time.perf_counter()
    u = _box(space.to_unit(start, vehicle, scenario))
    loop = _augmented_lagrangian(
        space, u, free_mask(free, space.names), target, lam0,
        float(penalty), tol_km=tol_km, max_outer=max_outer, max_inner=max_inner,
        inner_tol=inner_tol, rtol=rtol, atol=atol, method=method, progress=progress,
        desc=desc, limits=limits, finish=finish, max_finish=max_finish)
    problem, u, c = loop.problem, loop.u, loop.residual
    lam_fit, nu_fit, stationarity = kkt_multiplier(problem, u, method)
    design, vehicle_opt, scenario_opt = space.from_unit(u)
    flight = None
    if confirm_tol is not None:
        flight = confirm(design, vehicle_opt, scenario_opt, confirm_tol)
        jax.block_until_ready(flight)
    return PayloadResult(
        payload_kg=float(vehicle_opt.payload_kg), design=design, vehicle=vehicle_opt,
        scenario=scenario_opt, flight=flight,
        reached=flight is not None and reached_target(flight, target),
        residual_km=c, multiplier_kg_per_km=lam_fit, stationarity=stationarity,
        iterations=loop.iterations, outer=loop.outer,
        wall_s=time.perf_counter() - t0, stop=loop.stop, history=loop.history, space=space, u=u,
        limits=limits, limit_multiplier_kg=nu_fit if limits is not None else None)


def _check_payload_options(*, method, rtol, atol, target, tol_km, inner_tol, penalty,
                           max_outer, max_inner, confirm_tol, limits, finish,
                           max_finish):
    """ValueError naming the option, its value and the valid range, for any bad option of
    `maximize_payload`."""
    _check_common(method, rtol, atol, target)
    for name, value in (("tol_km", tol_km), ("inner_tol", inner_tol), ("penalty", penalty)):
        check_tolerance(name, value)
    check_count("max_outer", max_outer)
    check_count("max_inner", max_inner)
    check_choice("finish", finish, FINISHES)
    check_count("max_finish", max_finish)
    if confirm_tol is not None:
        check_solver_tolerance("confirm_tol", confirm_tol)
    if limits is not None and not isinstance(limits, Limits):
        raise ValueError(f"limits = {limits!r} is not a Limits (max_q_kPa, max_axial_g)")


def _starting_multiplier(multiplier, target: OrbitTarget) -> np.ndarray:
    """λ to start from, kg/km: one finite number per residual of the target (default 0)."""
    if multiplier is None:
        return np.zeros(target.n_residuals)
    lam0 = as_float_numpy("multiplier", multiplier)
    if lam0.shape != (target.n_residuals,):
        raise ValueError(f"multiplier has shape {lam0.shape}; expected ({target.n_residuals},):"
                         " one λ per residual of the target (ra, rp[, inclination]), kg/km")
    check_range("multiplier", lam0)  # finite numbers
    return lam0


def _space_for(free, vehicle: Vehicle, scenario: Scenario) -> DesignSpace:
    """The payload space that holds the `free` variables: with the launch heading and the
    steering knots when they are among them."""
    n_knots = 0 if scenario.steering is None else int(np.shape(scenario.steering.t_s)[-1])
    names = _expand(free, n_knots)
    return payload_space(vehicle=vehicle, scenario=scenario, azimuth="azimuth_deg" in names,
                         steering=any(n.startswith("steer") for n in names))


@dataclasses.dataclass
class _Outer:
    """Where the augmented-Lagrangian loop ended: the last inner problem, the point, ρ there,
    the inner steps in all, the outer iterations, why it stopped, and one record per outer
    iteration."""

    problem: Problem
    u: jax.Array
    residual: np.ndarray
    iterations: int
    outer: int
    stop: "PayloadStop"
    history: list


def _augmented_lagrangian(space, u, mask, target, lam, mu, *, tol_km, max_outer, max_inner,
                          inner_tol, rtol, atol, method, progress, desc, limits=None,
                          limit_penalty=_LIMIT_PENALTY, finish=None, max_finish=1) -> _Outer:
    """Maximise the payload subject to ρ = 0 (and g ≤ 0 of the `limits`) from u: inner
    projected L-BFGS solves of L = −m_u + λ·ρ + μ f (+ ψ(g; ν, μ_g), `_limits`), then
    λ ← λ + μ ρ and ν ← max(0, ν + μ_g g), and μ (μ_g) × 10 when |ρ| (max g) does not fall
    fourfold; with `finish`, SLSQP from the first outer point near the constraints (module
    docstring)."""
    n_lim = 0 if limits is None else limits.count
    handed_over = finish is None or not n_lim
    nu, mu_g = np.zeros(n_lim), float(limit_penalty)
    history, total, stop = [], 0, PayloadStop.MAX_OUTER
    prev, prev_g, last_payload = np.inf, np.inf, np.inf
    for outer in range(1, max_outer + 1):
        problem = Problem(space=space, base_u=u, mask=mask, target=target,
                          multiplier=jnp.asarray(lam, dtype=float),
                          penalty=jnp.asarray(mu, dtype=float),
                          rtol=float(rtol), atol=float(atol), kind="payload", limits=limits,
                          limit_multiplier=jnp.asarray(nu, dtype=float),
                          limit_penalty=jnp.asarray(mu_g, dtype=float))
        inner = minimize(problem, method=method, max_iter=max_inner, tol=inner_tol,
                         progress=progress, desc=f"{desc or 'payload'} [{outer}]")
        u, total = inner.u, total + inner.iterations
        _, _, c, _, g = evaluate(problem, u, method, limits=True)
        size = float(np.max(np.abs(c)))
        over = float(np.max(g)) if n_lim else -np.inf
        payload = float(space.from_unit(u)[1].payload_kg)
        history.append(dict(payload_kg=payload, residual_km=size, multiplier=lam.tolist(),
                            penalty=mu, inner_steps=inner.iterations, inner_stop=inner.stop,
                            **({} if not n_lim else dict(limit_g=g.tolist(),
                                                         limit_multiplier=nu.tolist(),
                                                         limit_penalty=mu_g))))
        if not handed_over and near_constraints(c, g):
            handed_over = True
            sqp = sqp_finish(problem, u, tol_km=tol_km, max_steps=max_finish)
            total += sqp.steps
            history.append(dict(payload_kg=sqp.payload_kg,
                                residual_km=float(np.max(np.abs(sqp.residual_km))),
                                finish="slsqp", finish_steps=sqp.steps, finish_ok=sqp.ok,
                                finish_message=sqp.message, limit_g=sqp.limit_g.tolist()))
            if sqp.ok:
                u, c, stop = jnp.asarray(sqp.u), sqp.residual_km, PayloadStop.CONVERGED
                break
            if sqp.near and sqp.payload_kg > payload:
                # SLSQP stopped near the constraints with more payload: the augmented Lagrangian
                # goes on from there (P4 steered: 150.34 kg, where from its own point it
                # settles at 149.89 kg).
                u, c, g, payload = jnp.asarray(sqp.u), sqp.residual_km, sqp.limit_g, \
                    sqp.payload_kg
                size, over = float(np.max(np.abs(c))), float(np.max(g))
        lam = lam + mu * c
        nu = np.maximum(nu + mu_g * g, 0.0)
        settled = abs(payload - last_payload) <= _SETTLED_RTOL * max(payload, 1.0)
        if (size <= tol_km and over <= LIMIT_TOL and inner.stop != OptimizeStop.MAX_ITER
                and settled):
            stop = PayloadStop.CONVERGED
            break
        last_payload = payload
        if size > tol_km and size > 0.25 * prev:
            mu = min(10.0 * mu, _MAX_PENALTY)
        if over > LIMIT_TOL and over > 0.25 * prev_g:
            mu_g = min(10.0 * mu_g, _MAX_LIMIT_PENALTY)
        prev, prev_g = size, over
        if ((mu >= _MAX_PENALTY and size > 1e3 * tol_km)
                or (mu_g >= _MAX_LIMIT_PENALTY and over > 1e-2)):
            stop = PayloadStop.INFEASIBLE
            break
    return _Outer(problem=problem, u=u, residual=c, iterations=total, outer=outer, stop=stop,
                  history=history)


@dataclasses.dataclass(frozen=True)
class CatalogueScreen:
    """A batched screen of every catalogue combination for the payload problem with catalogue
    motors (coasts, γ0 and payload free).

    codes: (n_combos, 3) motor codes. payloads_kg: the payload levels flown.
    distance_km: (n_combos, n_levels) the smallest |ρ| over the (γ0, coast 1, coast 2) grid of a
        flight with status OK (inf if none). best: (n_combos, n_levels, 3) its (γ0 deg, coast1 s,
        coast2 s). flights: flights flown; wall_s: seconds.
    """

    codes: np.ndarray
    payloads_kg: np.ndarray
    distance_km: np.ndarray
    best: np.ndarray
    flights: int
    wall_s: float

    def candidates(self, k: int, threshold_km: float):
        """The k combinations with the largest payload level at which some grid flight comes
        within `threshold_km` of the target (ties by the smaller distance), as tuples
        (codes, payload level, (γ0, coast1, coast2), distance)."""
        near = self.distance_km <= threshold_km
        level = np.where(near.any(1), near.shape[1] - 1 - np.argmax(near[:, ::-1], axis=1), -1)
        order = sorted(range(len(self.codes)), key=lambda i: (-level[i], self.distance_km[
            i, max(level[i], 0)]))
        out = []
        for i in order[:k]:
            if level[i] < 0:
                break
            j = level[i]
            out.append((tuple(self.codes[i]), float(self.payloads_kg[j]),
                        tuple(float(x) for x in self.best[i, j]),
                        float(self.distance_km[i, j])))
        return out


def catalogue_screen(payloads_kg, *, gamma0_deg, coast1_s, coast2_s, catalogue=None,
                     target: OrbitTarget = TARGET, vehicle: Vehicle | None = None,
                     scenario: Scenario | None = None, progress: bool = False) -> CatalogueScreen:
    """Fly every catalogue combination over the grid γ0 × coast 1 × coast 2 at each payload
    level with the batched engine (`fly_batch`), and keep per combination and level the
    flight nearest `target` (|ρ|, the design objective's residual)."""
    from ..batch import fly_batch
    from ..model import load_catalogue
    from ._objective import apsis_residual_km

    catalogue = load_catalogue() if catalogue is None else catalogue
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else scenario
    combos = list(catalogue.combinations())
    grid = [a.ravel() for a in np.meshgrid(np.asarray(gamma0_deg, float),
                                           np.asarray(coast1_s, float),
                                           np.asarray(coast2_s, float), indexing="ij")]
    ng, nc = grid[0].size, len(combos)
    isp = np.repeat([[m.isp_s for m in c] for c in combos], ng, axis=0)
    mdot = np.repeat([[m.mdot_kgs for m in c] for c in combos], ng, axis=0)
    design = Design(isp, mdot, np.stack([np.tile(grid[1], nc), np.tile(grid[2], nc)], -1))
    scen = eqx.tree_at(lambda s: s.gamma0_deg, scenario, np.tile(grid[0], nc))
    levels = np.asarray(payloads_kg, dtype=float)
    dist = np.full((nc, levels.size), np.inf)
    best = np.zeros((nc, levels.size, 3))
    t0 = time.perf_counter()
    for j, p in enumerate(levels):
        veh = eqx.tree_at(lambda v: v.payload_kg, vehicle, jnp.asarray(p))
        f = fly_batch(design, veh, scen, progress=progress)
        rho = np.asarray(apsis_residual_km(f.final.r_km, f.final.V_kms, f.final.gamma_rad,
                                           target))
        d = np.where(f.status == Status.OK, np.linalg.norm(rho, axis=-1), np.inf).reshape(nc, ng)
        k = np.argmin(d, axis=1)
        dist[:, j] = d[np.arange(nc), k]
        best[:, j] = np.stack([grid[0][k], grid[1][k], grid[2][k]], -1)
    codes = np.array([[m.code for m in c] for c in combos])
    return CatalogueScreen(codes=codes, payloads_kg=levels, distance_km=dist, best=best,
                           flights=int(nc * ng * levels.size), wall_s=time.perf_counter() - t0)
