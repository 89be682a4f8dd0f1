"""Continuous design toward a target orbit by gradients through the simulator (SPEC §9, issue #5).

Design variables, in this order (the "unit vector" u ∈ [0, 1]⁸ of `DesignBounds`):

    Isp_1, Isp_2, Isp_3 (s),  ṁ_1, ṁ_2, ṁ_3 (kg/s),  t_c1, t_c2 (s).

Bounds (SPEC §9): Isp ∈ [180, 320] s; ṁ_n inside stage n's catalogue range
(`Catalogue.mdot_range`) unless the user widens it; 0 ≤ t_c ≤ t_final. The upper coast bound is
the whole flight: a coast that long lights the next stage after the orbit is judged, so nothing
useful lies beyond it, and the penalty on a late burnout (below) already steers the optimiser
to designs whose last burnout comes before t_final.

Bounds are kept by *projection* in normalised coordinates: each variable is mapped affinely
to [0, 1] and the iterate is clipped to the unit box after every step. Why projection rather
than a smooth reparametrisation (sigmoid, sin²):
- the catalogue picks sit on the bounds (2B and 3C have the largest ṁ of their stages, and the
  study's coasts are 0), and a sigmoid cannot represent a bound, a sin² map has a zero gradient
  there and would never leave it;
- optima lie on the bounds (Isp = 320 s, t_c2 = 0): projection reaches them exactly, and a
  coast of exactly 0 is a legitimate phase of zero length (SPEC §5);
- the affine map puts all eight variables on the same O(1) scale, which Adam's per-coordinate
  step and L-BFGS's curvature model both need (raw Isp, ṁ and coasts differ by 10³ in range).
L-BFGS (`method="lbfgs"`) uses the same projection after each step (projected quasi-Newton); its
curvature pairs are taken from the projected steps.

Objective (`design_objective`). The terminal orbit's distance from the target, as a residual
vector in km:

    ρ = (r̂a − ra*, rp − rp*),   r̂a = 2â − rp,   â = a*(2 − a*/a) = a* (2 + 2a*ε/μ),

from the terminal specific energy ε = V²/2 − μ/r and angular momentum h = r V cos γ, with
rp = h²/(μ(1 + e)) (`orbital_elements`). rp is exact; â is the tangent of a at a* in 1/a
(so r̂a − ra = 2(a − a*)²/a, 0.3 km at |Δa| = 30 km, zero at the target). Near the target ρ is
the apsis error (Δra, Δrp) in km, and it is finite and smooth for every conic, escape and
impact included (ε and h are polynomials of the state), where ra is infinite. Why not
linearise (ra, rp) in (ε, h): ∂e/∂h ∝ 1/e, so at e* = 0.0077 a linearisation in h is ~100×
too steep a few hundred km away (a 140 km ra error read as 13 000 km). The objective is

    f = ½ |ρ / 1 km|²  +  ½ (w_t · Δt_lost / t_end)²  +  ½ (w_t · Δt_late / t_end)²    (km²)

- Δt_lost = t_end − t_s, the flight time lost to an impact (or a solver stop): 0 for a flight
  that reaches its end, growing smoothly with an earlier impact. The flight is frozen at the
  impact, so the apsis term of an impacted flight is that of its impact state, and the two
  terms meet continuously when the impact time passes t_end.
- Δt_late = max(last burnout − t_final, 0): the orbit must be judged at t_final (SPEC §5–6).
- w_t = 10⁴ km: losing 1 % of the flight costs as much as a 100 km apsis error.
A non-finite final state (never seen in the box, but possible in principle) gives a large
constant `NONFINITE_OBJECTIVE` with zero gradient, not NaN.
"""

import dataclasses
import time
from collections.abc import Sequence
from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
from jaxtyping import Array, ArrayLike, Bool, Float

from ._catalogue import ISP_RANGE_S, Catalogue, load_catalogue
from ._constants import MU_KM3_S2, R_EARTH_KM
from ._flight import Design, Flight, Scenario, Status, fly, phase_plan
from ._orbit import orbital_elements
from ._target import TARGET, OrbitTarget, reached_target
from ._validation import check_choice, check_count, check_range, check_shape, check_tolerance
from ._vehicle import Vehicle

__all__ = [
    "DESIGN_VARIABLES",
    "METHODS",
    "DesignBounds",
    "ObjectiveTerms",
    "OptimizeResult",
    "design_bounds",
    "delta_v_budget",
    "design_objective",
    "objective_and_gradient",
    "apsis_residual_km",
    "free_mask",
    "optimize_design",
]

DESIGN_VARIABLES: tuple[str, ...] = (
    "isp1_s", "isp2_s", "isp3_s", "mdot1_kgs", "mdot2_kgs", "mdot3_kgs", "coast1_s", "coast2_s",
)
"""Names of the eight design variables, in the order of the unit vector u."""

NONFINITE_OBJECTIVE = 1e16
"""Objective (km²) of a flight whose final state is not finite."""

# Weight of the lost-time and late-burnout penalties, km per unit fraction of the flight.
_TIME_WEIGHT_KM = 1e4


def apsis_residual_km(
    r_km: Float[ArrayLike, "..."],
    v_kms: Float[ArrayLike, "..."],
    gamma_rad: Float[ArrayLike, "..."],
    target: OrbitTarget,
) -> Float[Array, "... 2"]:
    """ρ = (r̂a − ra*, rp − rp*), km, of a planar state (module docstring); finite for any conic."""
    o = orbital_elements(r_km, v_kms, gamma_rad, MU_KM3_S2)
    a_star = target.a_km
    a_hat = a_star * (2.0 + 2.0 * a_star * o.energy_km2s2 / MU_KM3_S2)
    ra_hat = 2.0 * a_hat - o.rp_km
    return jnp.stack([ra_hat - target.ra_km, o.rp_km - target.rp_km], axis=-1)


class DesignBounds(eqx.Module):
    """Box bounds of the eight design variables: `lower` and `upper` are Designs (units as there).

    Build with `design_bounds`. `to_unit` / `from_unit` map a Design to u ∈ [0, 1]⁸ and back.
    """

    lower: Design
    upper: Design

    def _vectors(self):
        lo = jnp.concatenate([self.lower.isp_s, self.lower.mdot_kgs, self.lower.coast_s])
        hi = jnp.concatenate([self.upper.isp_s, self.upper.mdot_kgs, self.upper.coast_s])
        return lo, hi

    def to_unit(self, design: Design) -> Float[Array, "8"]:
        """Normalised coordinates u = (x − lower)/(upper − lower) of a design."""
        lo, hi = self._vectors()
        x = jnp.concatenate([design.isp_s, design.mdot_kgs, design.coast_s])
        return (x - lo) / (hi - lo)

    def from_unit(self, u: Float[Array, "8"]) -> Design:
        """The design at normalised coordinates u (not clipped)."""
        lo, hi = self._vectors()
        x = lo + (hi - lo) * u
        return Design(isp_s=x[0:3], mdot_kgs=x[3:6], coast_s=x[6:8])

    def clip(self, design: Design) -> Design:
        """The projection of `design` onto the box."""
        return self.from_unit(jnp.clip(self.to_unit(design), 0.0, 1.0))

    def contains(self, design: Design, *, rtol: float = 1e-12) -> bool:
        """True when every variable lies inside the box (to a relative `rtol` of its width)."""
        u = np.asarray(self.to_unit(design))
        return bool(np.all((u >= -rtol) & (u <= 1.0 + rtol)))


def design_bounds(
    catalogue: Catalogue | None = None,
    *,
    isp_s: tuple[float, float] = ISP_RANGE_S,
    mdot_kgs: Sequence[tuple[float, float]] | None = None,
    coast_max_s: float | None = None,
    scenario: Scenario | None = None,
) -> DesignBounds:
    """SPEC §9 bounds: Isp ∈ `isp_s` (s); ṁ_n ∈ `mdot_kgs[n]` (kg/s; default: stage n's
    catalogue range); t_c1, t_c2 ∈ [0, `coast_max_s`] (s; default: the scenario's t_final).

    Raises:
        ValueError: naming the field, its value and the valid range, for an empty or
            non-physical interval.
    """
    catalogue = load_catalogue() if catalogue is None else catalogue
    scenario = Scenario() if scenario is None else scenario
    if mdot_kgs is None:
        mdot_kgs = [catalogue.mdot_range(n) for n in (1, 2, 3)]
    mdot = np.asarray(mdot_kgs, dtype=float)
    check_shape("mdot_kgs", mdot, (3, 2))
    isp = np.asarray(isp_s, dtype=float)
    check_shape("isp_s", isp, (2,))
    check_range("isp_s[0]", isp[0], 0.0, lo_open=True)
    check_range("isp_s[1]", isp[1], float(isp[0]), lo_open=True)
    for n in range(3):
        check_range(f"mdot_kgs[{n}][0]", mdot[n, 0], 0.0, lo_open=True)
        check_range(f"mdot_kgs[{n}][1]", mdot[n, 1], float(mdot[n, 0]), lo_open=True)
    coast_max = float(scenario.t_final_s) if coast_max_s is None else float(coast_max_s)
    check_range("coast_max_s", coast_max, 0.0, lo_open=True)
    return DesignBounds(
        lower=Design(isp_s=np.full(3, isp[0]), mdot_kgs=mdot[:, 0], coast_s=[0.0, 0.0]),
        upper=Design(isp_s=np.full(3, isp[1]), mdot_kgs=mdot[:, 1],
                     coast_s=[coast_max, coast_max]),
    )


def free_mask(free: str | Sequence[str] = "all") -> Bool[Array, "8"]:
    """Which of the eight variables the optimiser moves.

    `free` is "all", or names among "isp", "mdot", "coast" (groups) and DESIGN_VARIABLES.
    """
    names = ("isp", "mdot", "coast") if free == "all" else (free,) if isinstance(free, str) \
        else tuple(free)
    groups = {"isp": (0, 1, 2), "mdot": (3, 4, 5), "coast": (6, 7)}
    mask = np.zeros(8, dtype=bool)
    for name in names:
        if name in groups:
            mask[list(groups[name])] = True
        elif name in DESIGN_VARIABLES:
            mask[DESIGN_VARIABLES.index(name)] = True
        else:
            raise ValueError(f"free = {name!r} is not one of {('all', *groups, *DESIGN_VARIABLES)}")
    if not mask.any():
        raise ValueError("free = () frees no variable; the valid values name at least one")
    return jnp.asarray(mask)


class ObjectiveTerms(eqx.Module):
    """The objective and its parts (see the module docstring). Units: km², km, s."""

    value: Float[Array, ""]
    """f, km²."""
    residual_km: Float[Array, "2"]
    """ρ = (r̂a − ra*, rp − rp*), km: the apsis error near the target."""
    lost_s: Float[Array, ""]
    """Flight time lost to an impact or a solver stop, s."""
    late_s: Float[Array, ""]
    """Last burnout after t_final, s."""
    flight: Flight


def design_objective(
    design: Design,
    target: OrbitTarget = TARGET,
    vehicle: Vehicle | None = None,
    scenario: Scenario | None = None,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-10,
) -> ObjectiveTerms:
    """Distance of the terminal orbit of `design` from `target` (module docstring), km².

    Finite with a finite reverse-mode gradient for every status; pure and jit/vmap/grad
    compatible.
    """
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else scenario
    flight = fly(design, vehicle, scenario, rtol=rtol, atol=atol)
    plan = phase_plan(design, vehicle, scenario)
    last_burnout = jnp.sum(plan.duration_s[:5])
    t_end = jnp.maximum(scenario.t_final_s, last_burnout)

    s = flight.final
    finite = jnp.isfinite(s.r_km) & jnp.isfinite(s.v_kms) & jnp.isfinite(s.gamma_rad)
    # Double where: the masked branch must also be fed finite numbers, or its NaN cotangent
    # poisons the gradient even though its value is discarded.
    r = jnp.where(finite, s.r_km, R_EARTH_KM)
    v = jnp.where(finite, s.v_kms, 1.0)
    g = jnp.where(finite, s.gamma_rad, 0.0)
    residual = apsis_residual_km(r, v, g, target)

    stopped = flight.status != Status.OK
    lost = jnp.where(stopped, jnp.maximum(t_end - flight.t_s, 0.0), 0.0)
    late = jnp.maximum(last_burnout - scenario.t_final_s, 0.0)
    w = _TIME_WEIGHT_KM / t_end
    value = 0.5 * (jnp.sum(residual**2) + (w * lost) ** 2 + (w * late) ** 2)
    value = jnp.where(finite, value, NONFINITE_OBJECTIVE)
    return ObjectiveTerms(value=value, residual_km=residual, lost_s=lost, late_s=late,
                          flight=flight)


# ---------------------------------------------------------------------------------------------
# Optimisation. The loop runs inside jit in chunks of `_CHUNK` steps (a lax.while_loop that stops
# at the tolerance), so a step costs one gradient, not a Python round trip; between chunks the
# progress bar is updated and a stall is detected. One compiled chunk per method serves every
# study and test: the mask, bounds, target, vehicle and scenario are array arguments.

_CHUNK = 25
_STALL_RTOL = 1e-10
_OPTIMIZERS = {
    "adam": optax.scale_by_adam(),
    # L-BFGS with optax's default zoom line search (strong Wolfe): it needs value and gradient
    # at trial points, so the compiled chunk holds two gradient traces.
    "lbfgs": optax.lbfgs(),
    # L-BFGS with an Armijo backtracking line search: trial points need the value only, so it
    # compiles ~1/3 faster, at ~4× the iterations (issue #5 measurement, module docstring).
    "lbfgs_backtracking": optax.lbfgs(
        linesearch=optax.scale_by_backtracking_linesearch(max_backtracking_steps=20)),
}
METHODS: tuple[str, ...] = tuple(_OPTIMIZERS)


def _box(u):
    # Projection onto [0, 1] whose derivative is 1 on the closed box (jnp.clip's is ½ at a
    # bound, which would halve the gradient of a catalogue pick that sits on its bound) and 0
    # outside it, so that L-BFGS's line search sees one consistent function f(P(u)).
    return jnp.where(u > 1.0, 1.0, jnp.where(u < 0.0, 0.0, u))


def _unit_objective(u, problem):
    base_u, mask, bounds, target, vehicle, scenario, rtol, atol = problem
    # Frozen variables come from base_u, so their gradient is exactly zero.
    u = jnp.where(mask, _box(u), base_u)
    terms = design_objective(bounds.from_unit(u), target, vehicle, scenario, rtol=rtol, atol=atol)
    return terms.value, (terms.residual_km, terms.flight.status)


def _cosine_lr(step, lr0, total):
    # optax.cosine_decay_schedule with alpha = 1e-3, written on arrays so that lr0 and the
    # horizon are traced, not baked into the compiled chunk.
    frac = jnp.minimum(step / jnp.maximum(total, 1.0), 1.0)
    return lr0 * (1e-3 + (1.0 - 1e-3) * 0.5 * (1.0 + jnp.cos(jnp.pi * frac)))


@eqx.filter_jit
def _run_chunk(u, opt_state, step0, problem, hyper, method):
    lr0, total, tol_km, n_max = hyper
    mask = problem[1]
    value_and_grad = jax.value_and_grad(_unit_objective, has_aux=True)

    def cond(c):
        return (c["i"] < _CHUNK) & ~c["done"] & (step0 + c["i"] <= n_max)

    def body(c):
        u, opt_state = c["u"], c["opt_state"]
        (value, (residual, status)), grad = value_and_grad(u, problem)
        grad = jnp.where(mask, grad, 0.0)
        dist = jnp.linalg.norm(residual)
        done = ((dist <= tol_km) & (status == Status.OK)) | (step0 + c["i"] >= n_max)
        opt = _OPTIMIZERS[method]
        # optax mixes its int32 step count with floats (bias correction), which a caller's
        # strict dtype promotion (the test suite's) would refuse; the physics stays strict.
        with jax.numpy_dtype_promotion("standard"):
            if method == "adam":
                step, new_state = opt.update(grad, opt_state, u)
                step = -_cosine_lr(step0 + c["i"], lr0, total) * step
            else:
                step, new_state = opt.update(
                    grad, opt_state, u, value=value, grad=grad,
                    value_fn=lambda w: _unit_objective(w, problem)[0],
                )
        new_u = _box(u + jnp.where(mask, step, 0.0))
        keep = lambda old, new: jax.tree_util.tree_map(  # noqa: E731
            lambda a, b: jnp.where(done, a, b), old, new)
        better = value < c["best_f"]
        return dict(
            u=keep(u, new_u), opt_state=keep(opt_state, new_state), i=c["i"] + 1, done=done,
            best_u=jnp.where(better, u, c["best_u"]), best_f=jnp.where(better, value, c["best_f"]),
            f=c["f"].at[c["i"]].set(value), d=c["d"].at[c["i"]].set(dist),
            s=c["s"].at[c["i"]].set(status), grad=grad, residual=residual,
        )

    nan = jnp.full(_CHUNK, jnp.nan)
    init = dict(u=u, opt_state=opt_state, i=jnp.array(0), done=jnp.array(False), f=nan, d=nan,
                s=jnp.full(_CHUNK, -1, dtype=jnp.int32), best_u=u, best_f=jnp.array(jnp.inf),
                grad=jnp.zeros_like(u), residual=jnp.zeros(2))
    out = jax.lax.while_loop(cond, body, init)
    return out["u"], out["opt_state"], out["i"], out["done"], out["f"], out["d"], out["s"], \
        out["best_u"], out["grad"], out["residual"]


@dataclasses.dataclass(frozen=True)
class OptimizeResult:
    """Outcome of `optimize_design`.

    design: the best design found (in the box). start: the starting design (projected).
    flight: `design` re-flown by the plain simulator `fly` at the confirmation tolerance.
    reached: `reached_target(flight, target)`.
    value_history: objective f (km²) of each evaluated iterate; distance_history: |ρ| (km).
    iterations: optimiser steps taken. wall_s: wall time, compile and confirmation included, s.
    stop: why the loop ended: "tolerance", "stalled" or "max_iter".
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

    @property
    def converged(self) -> bool:
        return self.stop == "tolerance"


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
) -> OptimizeResult:
    """Tune the `free` variables of `start` toward `target` with optax, inside `bounds`.

    Deterministic: the same inputs give the same iterates (there is no random state).
    Stops at the tolerance, when the residual |ρ| ≤ `tol_km` (km) on a flight with status OK;
    at a stall, when a chunk of 25 steps lowers f by less than a relative 1e-10 (a local
    optimum, e.g. an unreachable target); or after `max_iter` steps.

    free: "all", or groups/names (`free_mask`); the others stay at `start`.
    method: "lbfgs" (optax L-BFGS, zoom line search), "lbfgs_backtracking" (L-BFGS, Armijo
        backtracking) or "adam" (Adam, cosine-decayed from `learning_rate` to 1e-3 of it over
        `max_iter`); all in unit-box coordinates u with the projection P onto [0, 1]⁸.
    rtol, atol: simulator tolerances inside the loop. confirm_tol: rtol = atol of the plain
        `fly` that re-flies the best design (None: no re-flight; `flight` is None and
        `reached` False).
    """
    from tqdm.auto import tqdm

    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else scenario
    check_choice("method", method, METHODS)
    check_count("max_iter", max_iter, 0)
    check_range("learning_rate", learning_rate, 0.0, lo_open=True)
    check_range("tol_km", tol_km, 0.0)
    check_tolerance("rtol", rtol)
    check_tolerance("atol", atol)
    if confirm_tol is not None:
        check_tolerance("confirm_tol", confirm_tol)
    if not isinstance(target, OrbitTarget):
        raise ValueError(f"target = {target!r} is not an OrbitTarget")
    bounds = design_bounds(scenario=scenario) if bounds is None else bounds
    mask = free_mask(free)
    t0 = time.perf_counter()

    base_u = _box(bounds.to_unit(start))
    problem = (base_u, mask, bounds, target, vehicle, scenario, rtol, atol)
    hyper = (jnp.asarray(learning_rate, dtype=float), jnp.asarray(max_iter, dtype=float),
             jnp.asarray(tol_km, dtype=float), jnp.asarray(max_iter))
    opt_state = _OPTIMIZERS[method].init(base_u)

    u = base_u
    values, distances = [], []
    best_u, best_value = u, np.inf
    stop = "max_iter"
    step = 0
    bar = tqdm(total=max_iter, desc=desc or method, disable=not progress, leave=False)
    while True:
        u, opt_state, n, done, f, d, s, chunk_best_u, _, _ = _run_chunk(
            u, opt_state, jnp.asarray(step), problem, hyper, method)
        n = int(n)
        f, d, s = np.asarray(f)[:n], np.asarray(d)[:n], np.asarray(s)[:n]
        chunk_best = float(np.min(np.where(np.isfinite(f), f, np.inf)))
        improved = chunk_best < best_value * (1.0 - _STALL_RTOL) if np.isfinite(best_value) \
            else True
        if chunk_best < best_value:
            best_value = chunk_best
            best_u = chunk_best_u
        values.extend(f.tolist())
        distances.extend(d.tolist())
        if bool(done):
            stop = "tolerance" if d[-1] <= tol_km and s[-1] == Status.OK else "max_iter"
            step += n - 1
            bar.update(n - 1)
            break
        step += n
        bar.update(n)
        bar.set_postfix(dist_km=f"{float(d[-1]):.3g}", f=f"{float(f[-1]):.3g}")
        if not improved:
            stop = "stalled"
            break
    bar.close()

    design = bounds.from_unit(jnp.where(mask, best_u, base_u))
    flight = None
    if confirm_tol is not None:
        flight = _confirm(design, vehicle, scenario, confirm_tol)
        jax.block_until_ready(flight)
    return OptimizeResult(
        design=design,
        start=bounds.from_unit(base_u),
        flight=flight,
        reached=flight is not None and reached_target(flight, target),
        value_history=np.asarray(values),
        distance_history=np.asarray(distances),
        iterations=step,
        wall_s=time.perf_counter() - t0,
        stop=stop,
        method=method,
    )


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
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else scenario
    bounds = design_bounds(scenario=scenario) if bounds is None else bounds
    check_choice("method", method, METHODS)
    check_tolerance("rtol", rtol)
    check_tolerance("atol", atol)
    u = _box(bounds.to_unit(design))
    problem = (u, free_mask(free), bounds, target, vehicle, scenario, rtol, atol)
    hyper = (jnp.asarray(1.0), jnp.asarray(1.0), jnp.asarray(0.0), jnp.asarray(0))
    out = _run_chunk(u, _OPTIMIZERS[method].init(u), jnp.asarray(0), problem, hyper, method)
    f, s, grad, residual = out[4], out[6], out[8], out[9]
    return float(f[0]), np.asarray(grad), np.asarray(residual), int(s[0])


_CONFIRM: dict = {}


def _confirm(design, vehicle, scenario, tol):
    if tol not in _CONFIRM:
        _CONFIRM[tol] = eqx.filter_jit(lambda d, v, s: fly(d, v, s, rtol=tol, atol=tol))
    return _CONFIRM[tol](design, vehicle, scenario)


def delta_v_budget(flight: Flight, design: Design, vehicle: Vehicle | None = None,
                   scenario: Scenario | None = None,
                   target: OrbitTarget = TARGET) -> dict[str, float]:
    """Where the Δv of a flight goes, km/s, from its dense trajectory (`fly(..., n_save=N)`).

    ideal_kms: Σ g0 Isp_n ln(m0_n / mf_n), the rocket-equation Δv of the three burns.
    gravity_loss_kms, drag_loss_kms: ∫ g sin γ dt and ∫ D/m dt over the burns (trapezoid on
        the samples, so as accurate as N allows).
    burn_gain_kms: Σ (V at burnout − V at ignition) = ideal − gravity − drag (a check).
    min_required_kms: sqrt(2 (ε* − ε_launch)), the Δv of an impulse at the launch state that
        gives the target orbit's energy: a lower bound for any ascent without losses.
    energy_deficit_km2s2: ε* − ε(final).
    """
    from ._constants import G0_KMS2
    from ._dynamics import drag_kN

    if flight.trajectory is None:
        raise ValueError("flight.trajectory = None; fly the design with n_save > 0")
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else scenario
    traj = flight.trajectory
    m0 = np.asarray(vehicle.sub_rocket_mass_kg)
    mf = m0 - np.asarray(vehicle.propellant_kg)
    ideal = float(np.sum(G0_KMS2 * np.asarray(design.isp_s) * np.log(m0 / mf)))
    grav = drag = gain = 0.0
    for p in (0, 2, 4):
        t = np.asarray(traj.t_s[p])
        r, v = np.asarray(traj.state.r_km[p]), np.asarray(traj.state.v_kms[p])
        gam, m = np.asarray(traj.state.gamma_rad[p]), np.asarray(traj.state.m_kg[p])
        g_sin = float(scenario.mu_km3_s2) / r**2 * np.sin(gam)
        d_m = np.asarray(drag_kN(r - R_EARTH_KM, v, vehicle, scenario)) / m
        grav += float(np.trapezoid(g_sin, t))
        drag += float(np.trapezoid(d_m, t))
        gain += float(v[-1] - v[0])
    launch = scenario.initial_state(vehicle)
    e_launch = 0.5 * float(launch.v_kms) ** 2 - float(scenario.mu_km3_s2) / float(launch.r_km)
    e_target = float(target.energy_km2s2)
    return dict(
        ideal_kms=ideal,
        gravity_loss_kms=grav,
        drag_loss_kms=drag,
        burn_gain_kms=gain,
        min_required_kms=float(np.sqrt(2.0 * (e_target - e_launch))),
        energy_deficit_km2s2=e_target - float(flight.orbit.energy_km2s2),
    )
