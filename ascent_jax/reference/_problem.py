"""The reference trajectory's optimal-control problem (docs/model.md, "Reference trajectory"):
the study's minimum-effort ascent, written once as its Hamiltonian.

States x = (r, v, γ) in (km, km/s, rad), control u1 (net longitudinal acceleration, km/s²):

    ṙ = v sin γ,   v̇ = u1 − (μ/r²) sin γ,   γ̇ = (v/r − μ/(r² v)) cos γ,

cost J = ∫ R u1² dt (km²/s³ for R = 1). The state equations are ∂H/∂λ and the costate
equations λ̇ = −∂H/∂x both come from `jax.grad` of `hamiltonian`, and u1* = −λ_v/(2R) from
∂H/∂u1 = 0. Boundary conditions: r(0) = R_E, v(0) = V0, γ(0) free (so λ_γ(0) = 0); the target's
injection state at tf (`ascent_jax.model.INJECTION`). `ascent_jax.reference._shooting` solves it.
"""

import enum

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from .._util import enum_name
from ..model import MU_KM3_S2

__all__ = ["BVPStatus", "bvp_status_name", "costate_rhs", "dynamics", "hamiltonian",
           "optimal_control", "state_costate_rhs", "status_message"]


class BVPStatus(enum.IntEnum):
    """Outcome of a reference-trajectory solve (an int code in `BVPSolution.status`)."""

    ok = 0
    """Converged: the shooting residual is below tolerance. Named as a flight's success is
    (`Status.OK`, printed "ok"); `success` is the same member under its former name."""
    success = 0
    failed_to_converge = 1
    """The root finder hit max_steps before the residual met tolerance."""
    nonfinite = 2
    """The shooting residual became NaN or inf (e.g. v crossed 0 in a segment)."""
    integration_failed = 3
    """A segment integration failed (diffrax step limit or step too small)."""
    gamma0_not_reached = 4
    """The outer root find on tf did not reach the requested γ(0)."""


_MESSAGES = {
    BVPStatus.ok: "converged: shooting residual below tolerance",
    BVPStatus.failed_to_converge: "the root finder hit max_steps before the residual met "
                                  "tolerance",
    BVPStatus.nonfinite: "the shooting residual became NaN or inf (e.g. v crossed 0 in a "
                         "segment)",
    BVPStatus.integration_failed: "a segment integration failed (diffrax step limit or step "
                                  "too small)",
    BVPStatus.gamma0_not_reached: "the outer root find on tf did not reach the requested "
                                  "gamma(0)",
}


def bvp_status_name(status) -> str:
    """Name of a BVPStatus value, e.g. 'ok'."""
    return enum_name(BVPStatus, status)


def dynamics(x: Float[Array, "3"], u1: Float[ArrayLike, ""], mu: float = MU_KM3_S2):
    """f(x, u1) = (ṙ, v̇, γ̇) for x = (r km, v km/s, γ rad), u1 in km/s²; μ in km³/s²."""
    r, v, gam = x[0], x[1], x[2]
    g = mu / r**2
    return jnp.stack(
        [v * jnp.sin(gam), u1 - g * jnp.sin(gam), (v / r - g / v) * jnp.cos(gam)]
    )


def hamiltonian(
    x: Float[Array, "3"],
    lam: Float[Array, "3"],
    u1: Float[ArrayLike, ""],
    mu: float = MU_KM3_S2,
    R: float = 1.0,
) -> Float[Array, ""]:
    """H = R u1² + λ·f(x, u1). Units: those of R u1², i.e. R·km²/s⁴ in km-s units."""
    return R * u1**2 + jnp.dot(lam, dynamics(x, u1, mu))


def optimal_control(lam: Float[Array, "3"], R: float = 1.0) -> Float[Array, ""]:
    """u1* = −λ_v/(2R), from ∂H/∂u1 = 0 (H is convex in u1 for R > 0)."""
    return -lam[1] / (2.0 * R)


def costate_rhs(
    x: Float[Array, "3"], lam: Float[Array, "3"], mu: float = MU_KM3_S2, R: float = 1.0
) -> Float[Array, "3"]:
    """λ̇ = −∂H/∂x at u1 = u1*(λ), by `jax.grad` of `hamiltonian`.

    u1* depends on λ only, so holding it fixed while differentiating in x is exact.
    """
    u = optimal_control(lam, R)
    return -jax.grad(hamiltonian, argnums=0)(x, lam, u, mu, R)


def state_costate_rhs(
    z: Float[Array, "6"], mu: float = MU_KM3_S2, R: float = 1.0
) -> Float[Array, "6"]:
    """d/dt of z = (r, v, γ, λ_r, λ_v, λ_γ) along the extremal: (∂H/∂λ, −∂H/∂x) at u1*."""
    x, lam = z[:3], z[3:]
    u = optimal_control(lam, R)
    xdot = jax.grad(hamiltonian, argnums=1)(x, lam, u, mu, R)
    return jnp.concatenate([xdot, costate_rhs(x, lam, mu, R)])


def status_message(status) -> str:
    """A sentence saying what a BVPStatus code means."""
    return _MESSAGES[BVPStatus(int(status))]
