"""The last stretch of a limited payload solve by sequential quadratic programming.

With load limits the augmented Lagrangian's inner L-BFGS creeps: near the optimum the payload
rises by grams per hundred steps along a valley that the penalty on ρ makes narrow, and an
inactive limit has no multiplier to guide the step (measured on P4 with δ = 0: 148.04 kg after
3 outer rounds, 148.07 kg after 25 and still moving, 2,500 inner steps). SQP sees the
constraints themselves: each step solves a quadratic model of the payload under the
constraints linearised, so an active set is converged in tens of steps. It needs a start near
the feasible set (from the study-(b) design, 430 g0 at stage-2 burnout, its first linearised
step leaves the vehicle on the pad), so `maximize_payload` hands over once the augmented
Lagrangian is near: |ρ|∞ ≤ `HANDOFF_KM` and every limit within `HANDOFF_G`.

    maximise m_u   subject to   ρ(u) = 0,  g(u) ≤ 0,  (Δt_lost + Δt_late)(u) ≤ 0,  u ∈ [0, 1]ⁿ

by scipy's SLSQP (Kraft's active-set SQP with a BFGS Hessian of the Lagrangian), with the
payload and all constraints and their Jacobian over u from one flight and one reverse-mode
pass per constraint (`values_and_jacobian`, jitted once per problem kind).
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from scipy.optimize import minimize as scipy_minimize

from ..runtime import persistent_jit
from ._objective import design_objective
from ._optimizer import LIMIT_TOL, Problem

__all__ = ["HANDOFF_G", "HANDOFF_KM", "SQPResult", "near_constraints", "sqp_finish",
           "values_and_jacobian"]

HANDOFF_KM = 0.1
"""|ρ|∞ (km) below which the limited payload solve hands over to SQP."""
HANDOFF_G = 0.01
"""Largest limit value g (1 % over) at which the limited payload solve hands over to SQP."""

# SLSQP's objective is −m_u / _SCALE_KG: its first step is the steepest descent of that
# objective (the Hessian model starts as the identity), and with m_u in kg (∂m_u/∂u = 400 kg
# per unit) it would leave the box in one step.
_SCALE_KG = 1e4
# SLSQP stops when the objective moves by less than _FTOL (1e-5 kg) and the constraints'
# violations sum to less than the same _FTOL. So each constraint is scaled to make that its own
# fine tolerance: 1 cm of ρ, 1e-6 of g (a hundredth of LIMIT_TOL), 1e-6 s of lost time. Unscaled,
# ρ would have to fall below 1e-9 km, under the integrator's own noise (about 1e-6 km at
# rtol 1e-10): whether SLSQP then stopped was luck (P4 with δ = 0 converged in 72 steps from
# one hand-over point and ran out of its 300 from another).
_FTOL = 1e-9
_ROW_SCALE = dict(residual=_FTOL / 1e-5, limit=_FTOL / 1e-6, time=_FTOL / 1e-6)


@dataclasses.dataclass(frozen=True)
class SQPResult:
    """Where SLSQP stopped: the point u (n,), its payload (kg), ρ (km) and limit values g,
    the SLSQP steps and status (0 = converged, 9 = its step limit; scipy's other codes), its
    message, and `ok`: converged with |ρ|∞ ≤ tol_km, g ≤ LIMIT_TOL and no lost or late time."""

    u: np.ndarray
    payload_kg: float
    residual_km: np.ndarray
    limit_g: np.ndarray
    steps: int
    status: int
    message: str
    ok: bool

    @property
    def near(self) -> bool:
        """Within the hand-over distance of the constraints (`near_constraints`)."""
        return bool(np.isfinite(self.payload_kg)) and near_constraints(self.residual_km,
                                                                        self.limit_g)


def near_constraints(residual_km, limit_g) -> bool:
    """ρ (km) and the limit values g near enough for SQP: finite, |ρ|∞ ≤ HANDOFF_KM and every
    g ≤ HANDOFF_G."""
    rho, g = np.asarray(residual_km), np.asarray(limit_g)
    return bool(np.all(np.isfinite(rho)) and np.all(np.isfinite(g))
                and np.max(np.abs(rho)) <= HANDOFF_KM and (g.size == 0 or np.max(g) <= HANDOFF_G))


@persistent_jit("payload_sqp")
def values_and_jacobian(problem: Problem, u):
    """([m_u kg, ρ km, g, Δt_lost + Δt_late s], their Jacobian over u) at u."""
    def values(w):
        design, vehicle, scenario = problem.point(w)
        terms = design_objective(design, problem.target, vehicle, scenario, rtol=problem.rtol,
                                 atol=problem.atol, limits=problem.limits)
        return jnp.concatenate([jnp.asarray(vehicle.payload_kg, dtype=float)[None],
                                terms.residual_km, terms.limit_g,
                                (terms.lost_s + terms.late_s)[None]])

    c, pullback = jax.vjp(values, u)
    return c, jax.vmap(pullback)(jnp.eye(c.shape[0], dtype=c.dtype))[0]


def sqp_finish(problem: Problem, u, *, tol_km: float, max_steps: int) -> SQPResult:
    """Maximise the payload of `problem` (kind "payload", its λ, μ and ν unused) from u by
    SLSQP over its free variables (module docstring); deterministic."""
    free = np.flatnonzero(np.asarray(problem.mask))
    base = np.asarray(u, dtype=float).copy()
    k, j = problem.target.n_residuals, problem.n_limits
    memo = {}

    def full(x):
        out = base.copy()
        out[free] = x
        return out

    def at(x):
        # SLSQP asks for the objective and each constraint block apart, at the same x.
        key = x.tobytes()
        if key not in memo:
            c, jac = values_and_jacobian(problem, jnp.asarray(full(x)))
            memo.clear()
            memo[key] = (np.asarray(c), np.asarray(jac)[:, free])
        return memo[key]

    rows_eq, rows_in = slice(1, 1 + k), slice(1 + k, None)
    scale_in = np.concatenate([np.full(j, _ROW_SCALE["limit"]), [_ROW_SCALE["time"]]])
    res = scipy_minimize(
        lambda x: (-at(x)[0][0] / _SCALE_KG, -at(x)[1][0] / _SCALE_KG), base[free], jac=True,
        method="SLSQP", bounds=[(0.0, 1.0)] * free.size,
        constraints=[dict(type="eq", fun=lambda x: _ROW_SCALE["residual"] * at(x)[0][rows_eq],
                          jac=lambda x: _ROW_SCALE["residual"] * at(x)[1][rows_eq]),
                     dict(type="ineq", fun=lambda x: -scale_in * at(x)[0][rows_in],
                          jac=lambda x: -scale_in[:, None] * at(x)[1][rows_in])],
        options=dict(maxiter=max_steps, ftol=_FTOL))
    x = np.clip(res.x, 0.0, 1.0)
    c = at(x)[0]
    rho, g, lost = c[rows_eq], c[1 + k:1 + k + j], c[-1]
    ok = bool(res.status == 0 and np.all(np.isfinite(c)) and np.max(np.abs(rho)) <= tol_km
              and (j == 0 or np.max(g) <= LIMIT_TOL) and lost <= 0.0)
    return SQPResult(u=full(x), payload_kg=float(c[0]), residual_km=rho, limit_g=g,
                     steps=int(res.nit), status=int(res.status), message=str(res.message),
                     ok=ok)
