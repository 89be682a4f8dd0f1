"""The optimal ascent of a staged vehicle to a target orbit (docs/model.md, "Optimal ascent of
a staged vehicle"): direct shooting of `fly_staged` over the attitude's knots and the free
coasts and cutoffs, the largest final mass subject to any subset of the orbit's elements, by
scipy's SLSQP with exact derivatives from JAX.

One compiled program per vehicle, knot count, target and tolerance returns the objective, the
constraints and their Jacobian; a first least-squares pass on the constraints alone reaches the
orbit, and SLSQP then maximises the mass on it.
"""

import dataclasses
import time

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..flight import StagedDesign, StagedFlight, fly_staged, staged_plan
from ..model import EARTH, Attitude, ElementTarget, LaunchSite, Planet, StagedVehicle

__all__ = ["AscentResult", "AscentSolver", "ascent_guess", "clear_ascent_programs",
           "solve_ascent"]

@dataclasses.dataclass(frozen=True)
class AscentResult:
    """The optimum: `design` (a StagedDesign), `flight` (its StagedFlight, with samples),
    `converged`, the solver's `message` and `iterations`, the constraints' largest scaled miss
    `max_residual`, `wall_s` (the solve, compiled), `compile_s` (tracing and compiling, 0
    when the program was already compiled) and `min_altitude_km`."""

    design: StagedDesign
    flight: StagedFlight
    converged: bool
    message: str
    iterations: int
    max_residual: float
    wall_s: float
    compile_s: float
    min_altitude_km: float = float("nan")
    """The least altitude of the optimum's samples (33 a phase), km: below 0 the optimum
    passes through the planet (the solve bounds no altitude; its flights have no ground)."""

    @property
    def final_mass_kg(self) -> float:
        return float(self.flight.final_mass_kg)

    @property
    def payload_kg(self) -> float | None:
        """The payload found with objective="payload" (None with the vehicle's own)."""
        return None if self.design.payload_kg is None else float(self.design.payload_kg)


def ascent_guess(vehicle: StagedVehicle, n_knots: int, *, pitch_start_deg=89.0,
                 pitch_end_deg=0.0, heading_deg=90.0) -> StagedDesign:
    """A first design: the vehicle's own coasts and cutoffs, the pitch falling linearly in
    time from `pitch_start_deg` at liftoff to `pitch_end_deg` at the end, one heading."""
    plan = staged_plan(vehicle)
    t = np.concatenate([[0.0], np.cumsum(np.asarray(plan.durations_s(plan.x_nominal)))])
    s = np.linspace(0.0, 1.0, n_knots)
    knots = t[:-1, None] + np.diff(t)[:, None] * s[None, :]
    pitch = pitch_start_deg + (pitch_end_deg - pitch_start_deg) * knots / t[-1]
    return StagedDesign(free=jnp.asarray(plan.x_nominal),
                        attitude=Attitude(pitch, np.full_like(pitch, heading_deg)))


class _Layout(eqx.Module):
    """The solver's vector z ↔ a StagedDesign: the knots (deg / 10), the free values
    (s / 100), and, when the payload is free, the payload (t), so that every variable is of
    order one."""

    n_phases: int = eqx.field(static=True)
    n_knots: int = eqx.field(static=True)
    n_free: int = eqx.field(static=True)
    payload: bool = eqx.field(static=True, default=False)

    def to_design(self, z) -> StagedDesign:
        n = self.n_phases * self.n_knots
        pitch = 10.0 * z[:n].reshape(self.n_phases, self.n_knots)
        heading = 10.0 * z[n:2 * n].reshape(self.n_phases, self.n_knots)
        free = 100.0 * z[2 * n:2 * n + self.n_free]
        return StagedDesign(free=free, attitude=Attitude(pitch, heading),
                            payload_kg=1000.0 * z[-1] if self.payload else None)

    def to_vector(self, design: StagedDesign, payload_kg: float) -> np.ndarray:
        a = design.attitude
        payload = [payload_kg / 1000.0] if self.payload else []
        return np.concatenate([np.ravel(a.pitch_deg) / 10.0, np.ravel(a.heading_deg) / 10.0,
                               np.asarray(design.free, dtype=float) / 100.0, payload])


def _programs(vehicle, layout, target, rtol, n_peak, limited):
    """(values and Jacobian, flight) of z, site, planet and the limits (q kPa, axial g0), to
    be compiled. The objective is the final mass, which with constant-thrust engines follows
    from the phase plan alone (`StagedPlan.final_mass_kg`), so only the constraints need the
    flight; their Jacobian is reverse mode, one pass per constraint (a handful), where forward
    mode would carry one tangent per variable. With `limited`, the constraints also hold each
    phase's peak q and axial load over its limit, less 1 (an absent limit is inf: −1)."""
    plan = staged_plan(vehicle)

    def objective(z):
        design = layout.to_design(z)
        if layout.payload:
            return -design.payload_kg / plan.liftoff_mass_kg * 100.0
        return -plan.final_mass_kg(design.free) / plan.liftoff_mass_kg * 100.0

    def constraints(z, site, planet, caps):
        # Every step kept for the reverse pass (a few hundred states of 7 numbers): none is
        # recomputed, where the default binomial checkpoints recompute most of them.
        # No ground event: an iterate on its way may pass below the ground, and the event
        # would cost a sixth of every evaluation.
        flight = fly_staged(vehicle, layout.to_design(z), site=site, planet=planet, rtol=rtol,
                            atol=rtol, max_steps=MAX_STEPS, n_peak=n_peak if limited else 0,
                            adjoint=diffrax.RecursiveCheckpointAdjoint(checkpoints=MAX_STEPS),
                            ground=False)
        misses = target.residuals(flight.y_final, planet.mu_km3_s2)
        if not limited:
            return misses
        loads = flight.loads
        return jnp.concatenate([misses, loads.q_kPa / caps[0] - 1.0,
                                loads.axial_g / caps[1] - 1.0])

    def with_jacobian(z, site, planet, caps):
        values = jnp.concatenate([jnp.reshape(objective(z), (1,)),
                                  constraints(z, site, planet, caps)])
        jacobian = jnp.concatenate([jax.grad(objective)(z)[None, :],
                                    jax.jacrev(constraints)(z, site, planet, caps)])
        return values, jacobian

    def flight(z, site, planet, caps):
        # Loads only where limited: their sampler would add a third to the cold compile. No
        # ground event either (3 s of compile): the result reports the least sampled altitude.
        return fly_staged(vehicle, layout.to_design(z), site=site, planet=planet, rtol=rtol,
                          atol=rtol, n_save=N_SAMPLES, n_peak=n_peak if limited else 0,
                          ground=False)

    return jax.jit(with_jacobian), jax.jit(flight)


_PROGRAMS: dict = {}

OBJECTIVES = ("final_mass", "payload")
"""What `solve_ascent` maximises."""

N_SAMPLES = 33
"""Samples per phase of the optimum's flight (`StagedFlight.y_samples`)."""

MAX_STEPS = 4096
"""Steps per phase of the optimiser's flights: a few hundred fly a real ascent; an iterate that
dives through the planet would take every step allowed, at the cost of all the tangents."""


@dataclasses.dataclass(frozen=True)
class AscentSolver:
    """How `solve_ascent` works. n_knots: attitude knots per phase (≥ 2). rtol: the flights'
    tolerance (rtol = atol). tol: SLSQP's ftol on the scaled objective. lsq_tol: the
    least-squares pass's xtol and ftol. max_iter: SLSQP's iterations at most. pitch_bounds_deg:
    the knots' pitch range. feasible_first: run the least-squares pass before SLSQP."""

    n_knots: int = 7
    rtol: float = 1e-9
    tol: float = 1e-9
    lsq_tol: float = 1e-6
    max_iter: int = 500
    pitch_bounds_deg: tuple[float, float] = (-90.0, 90.0)
    feasible_first: bool = True
    max_q_kPa: float | None = None
    max_axial_g: float | None = None
    n_peak: int = 65

    @property
    def limited(self) -> bool:
        return self.max_q_kPa is not None or self.max_axial_g is not None

    def caps(self) -> np.ndarray:
        """(q kPa, axial g0) limits, inf where absent."""
        return np.array([np.inf if v is None else float(v)
                         for v in (self.max_q_kPa, self.max_axial_g)])

    def __post_init__(self):
        if not (isinstance(self.n_knots, int) and self.n_knots >= 2):
            raise ValueError(f"n_knots = {self.n_knots!r} is outside the valid range [2, inf)")
        for name in ("rtol", "tol", "lsq_tol"):
            if not 0 < getattr(self, name) < 1:
                raise ValueError(f"{name} = {getattr(self, name)!r} is outside the valid range "
                                 "(0, 1)")
        for name in ("max_q_kPa", "max_axial_g"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(
                    value, int | float) or not 0 < value < np.inf):
                raise ValueError(f"{name} = {value!r} is outside the valid range (0, inf)")
        if not (isinstance(self.n_peak, int) and self.n_peak >= 2):
            raise ValueError(f"n_peak = {self.n_peak!r} is outside the valid range [2, inf)")
        lo, hi = self.pitch_bounds_deg
        if not -90.0 <= lo < hi <= 90.0:
            raise ValueError(f"pitch_bounds_deg = {self.pitch_bounds_deg!r}: valid (lo, hi) with "
                             "-90 <= lo < hi <= 90")


def solve_ascent(
    vehicle: StagedVehicle,
    target: ElementTarget,
    *,
    site: LaunchSite | None = None,
    planet: Planet = EARTH,
    guess: StagedDesign | None = None,
    solver: AscentSolver | None = None,
    maximize: bool = True,
    free_bounds=None,
    objective: str = "final_mass",
) -> AscentResult:
    """The largest final mass of `vehicle` that reaches `target` from `site` on `planet`:
    direct shooting over the attitude knots and the free coasts and cutoffs, from `guess`
    (default `ascent_guess`), least squares to the orbit and then SLSQP (`AscentSolver`).
    Bounds: the knots' pitch, the free values within their ranges (`StagedPlan.x_lower` and
    `x_upper`), narrowed by `free_bounds`, a (lo, hi) pair (s) per free value (to pin a
    cutoff, say). With maximize=False only the least-squares pass runs: the orbit is sought,
    the mass not maximised (`converged`: the misses are below 1e-8). objective: "final_mass"
    (the vehicle's payload fixed) or "payload" (the payload free, from the vehicle's: the
    largest that reaches the target; the result's `design.payload_kg`)."""
    from scipy.optimize import least_squares, minimize

    solver = AscentSolver() if solver is None else solver
    if objective not in OBJECTIVES:
        raise ValueError(f"objective = {objective!r} is not one of {OBJECTIVES}")
    if not (maximize or solver.feasible_first):
        raise ValueError("maximize = False with feasible_first = False leaves nothing to do")
    site = LaunchSite() if site is None else site
    guess = ascent_guess(vehicle, solver.n_knots) if guess is None else guess
    plan = staged_plan(vehicle)
    layout = _Layout(plan.n_phases, guess.attitude.n_knots, len(plan.names),
                     payload=objective == "payload")
    site, planet = jax.tree.map(lambda x: jnp.asarray(x, dtype=float), (site, planet))
    z0 = layout.to_vector(guess, vehicle.payload_kg if guess.payload_kg is None
                          else float(guess.payload_kg))
    caps = jnp.asarray(solver.caps())
    (program, fly_final), compile_s = _compiled(vehicle, layout, target, solver, z0, site,
                                                planet, caps)
    start = time.perf_counter()
    evaluate = _evaluator(program, site, planet, caps)
    # The rows of the values: the objective, the orbit's misses, then (with limits) each
    # phase's q and axial load over its limit less 1; an absent limit's rows are left out.
    n_limit = 2 * plan.n_phases if solver.limited else 0
    eq = slice(1, 1 + len(target.names))  # one miss per constrained element (five: h and e)
    active = np.repeat(np.isfinite(np.asarray(caps)), plan.n_phases) if n_limit else []
    ineq = np.arange(eq.stop, eq.stop + n_limit)[active]
    bounds = _bounds(plan, layout, solver, free_bounds)
    lo, hi = (np.array([np.inf * sign if b[i] is None else b[i] for b in bounds])
              for i, sign in ((0, -1), (1, 1)))
    z0 = np.clip(z0, lo, hi)
    if solver.feasible_first:
        # The constraints' linearisation is poor far from the orbit; reach it first by least
        # squares on the misses alone.
        fit = least_squares(lambda z: evaluate(z)[0][eq], z0, jac=lambda z: evaluate(z)[1][eq],
                            bounds=(lo, hi), method="trf", xtol=solver.lsq_tol,
                            ftol=solver.lsq_tol, max_nfev=100)
        z0 = fit.x
    if not maximize:
        return _result(layout, fly_final(z0, site, planet, caps), z0, evaluate, eq, planet,
                       start, compile_s, converged=bool(np.max(np.abs(evaluate(z0)[0][eq])) < 1e-8),
                       message=str(fit.message), iterations=int(fit.nfev))
    result = minimize(lambda z: evaluate(z)[0][0], z0, jac=lambda z: evaluate(z)[1][0],
                      method="SLSQP", bounds=bounds,
                      constraints=[dict(type="eq", fun=lambda z: evaluate(z)[0][eq],
                                        jac=lambda z: evaluate(z)[1][eq]),
                                   # SLSQP's inequalities are fun(z) ≥ 0.
                                   *([dict(type="ineq", fun=lambda z: -evaluate(z)[0][ineq],
                                           jac=lambda z: -evaluate(z)[1][ineq])]
                                     if len(ineq) else [])],
                      options=dict(maxiter=solver.max_iter, ftol=solver.tol))
    return _result(layout, fly_final(result.x, site, planet, caps), result.x, evaluate, eq,
                   planet, start, compile_s, converged=bool(result.success),
                   message=str(result.message), iterations=int(result.nit))


def _compiled(vehicle, layout, target, solver, z0, site, planet, caps):
    """The compiled programs of this problem, from the store or compiled now, and the seconds
    compiling took (0 from the store). The limits' values are arguments: whether there are
    any, not what they are, makes a new program."""
    key = (vehicle, layout, target, float(solver.rtol),
           solver.n_peak if solver.limited else 0, solver.limited)
    if key in _PROGRAMS:
        return _PROGRAMS[key], 0.0
    start = time.perf_counter()
    programs = tuple(f.lower(z0, site, planet, caps).compile()
                     for f in _programs(vehicle, layout, target, solver.rtol, solver.n_peak,
                                        solver.limited))
    _PROGRAMS[key] = programs
    return programs, time.perf_counter() - start


def clear_ascent_programs() -> None:
    """Forget every compiled ascent program, so that the next solve compiles again (a cold
    start, as in a new process)."""
    _PROGRAMS.clear()


def _evaluator(program, site, planet, caps):
    """z -> (values, Jacobian) as NumPy arrays, evaluated once per distinct z (the solvers
    ask for the values and the Jacobian at the same point separately)."""
    cache = {}

    def evaluate(z):
        k = z.tobytes()
        if k not in cache:
            cache.clear()
            out, jac = program(z, site, planet, caps)
            cache[k] = (np.asarray(out), np.asarray(jac))
        return cache[k]

    return evaluate


def _bounds(plan, layout, solver, free_bounds) -> list:
    """SLSQP's (lo, hi) per scaled variable: the pitch knots, the free headings, the free
    values in their ranges (narrowed by free_bounds)."""
    n = layout.n_phases * layout.n_knots
    free = list(zip(plan.x_lower, plan.x_upper, strict=True))
    if free_bounds is not None:
        free = [(max(lo, a), min(hi, b)) for (lo, hi), (a, b) in
                zip(free, free_bounds, strict=True)]
    pitch = tuple(b / 10 for b in solver.pitch_bounds_deg)
    payload = [(1e-6, None)] if layout.payload else []  # t: more than a gram
    return ([pitch] * n + [(None, None)] * n
            + [(lo / 100, None if not np.isfinite(hi) else hi / 100) for lo, hi in free]
            + payload)


def _result(layout, flight, z, evaluate, eq, planet, start, compile_s, **how) -> AscentResult:
    r = np.linalg.norm(np.asarray(flight.y_samples)[..., 0:3], axis=-1)
    return AscentResult(design=layout.to_design(jnp.asarray(z)), flight=flight,
                        min_altitude_km=float(np.min(r) - float(planet.radius_km)),
                        max_residual=float(np.max(np.abs(evaluate(z)[0][eq]))),
                        wall_s=time.perf_counter() - start, compile_s=compile_s, **how)
