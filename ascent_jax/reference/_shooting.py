"""Reference trajectory: the 2PBVP of `_problem` (docs/model.md, "Reference trajectory"),
solved by multiple shooting, for a given final time tf or for the tf that yields a given γ(0).

Numerics. The problem is solved by multiple shooting on a uniform grid of the normalised
time s = t/tf ∈ [0, 1], in nondimensional units (length R_E, speed sqrt(μ/R_E), time
R_E/sqrt(μ/R_E), cost R·(μ/R_E²)²·T). In those units μ = 1 and R = 1, the same Hamiltonian
serves, and the unknowns are all O(1) apart from the costates (which `_COSTATE_SCALE`
normalises), so the Newton matrix is well conditioned. Writing the flow in s rather than t
makes tf a parameter of the residual: continuation in tf reuses the node values at the same
fractional times, and dγ(0)/dtf comes from implicit differentiation of the root find.

Each segment is integrated with diffrax's Dopri8 under a PID controller at tight
tolerance: with V0 = 0.01 km/s the γ equation has a time scale of v/g ≈ 1 s at lift-off and
of minutes later on, so a fixed step would either waste work or lose accuracy. The shooting
equations are solved by optimistix (Newton, or Levenberg–Marquardt when asked) with the
Jacobian from forward-mode autodiff through diffrax (`diffrax.ForwardMode`).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx
from jaxtyping import Array, ArrayLike, Float, Int

from .._util import (
    check_choice,
    check_count,
    check_range,
    check_solver_tolerance,
    check_tolerance,
    json_number,
    numeric_repr,
)
from ..model import INJECTION, MU_KM3_S2, R_EARTH_KM, check_field
from ..runtime import persistent_jit
from ._problem import (
    BVPStatus,
    bvp_status_name,
    hamiltonian,
    optimal_control,
    state_costate_rhs,
    status_message,
)

__all__ = [
    "BVPSolution",
    "BVPTrajectory",
    "REFERENCE_KEYS",
    "R_TARGET_KM",
    "V_TARGET_KMS",
    "GAMMA_TARGET_RAD",
    "linear_guess",
    "solve_reference",
    "solve_reference_for_gamma0",
]

R_TARGET_KM, V_TARGET_KMS, GAMMA_TARGET_RAD = INJECTION
# The terminal condition r(tf), v(tf), γ(tf): the target's injection state (km, km/s, rad).

# Nondimensional units: μ = 1 in them, so the same `hamiltonian` serves with mu=1.
_L = R_EARTH_KM  # km
_V = math.sqrt(MU_KM3_S2 / R_EARTH_KM)  # km/s
_T = _L / _V  # s
_A = _V / _T  # km/s², equals μ/R_E²

# The nondimensional costates of the solutions over tf ∈ [300, 800] s are O(1)–O(30) for λ_r
# and O(0.1–1) for λ_v, λ_γ; dividing by these brings every unknown to O(1), which matters for
# the Levenberg–Marquardt damping and for the convergence test (Newton itself is affine
# invariant).
_COSTATE_SCALE = np.array([100.0, 10.0, 10.0])


# --------------------------------------------------------------------------------------------
# Nondimensional multiple shooting.


def _costate_units(R: float) -> np.ndarray:
    """Dimensional value of one nondimensional unit of (λ_r, λ_v, λ_γ) for weight R."""
    j_unit = R * _A**2 * _T
    return np.array([j_unit / _L, j_unit / _V, j_unit])


def _state_units() -> np.ndarray:
    return np.array([_L, _V, 1.0])


def _vector_field(s, z, tf_nd):
    # dz/ds = tf · dz/dt; the 7th component accumulates the nondimensional cost ∫ u² dt.
    zdot = state_costate_rhs(z[:6], 1.0, 1.0)
    u = optimal_control(z[3:6], 1.0)
    out = tf_nd * jnp.concatenate([zdot, u[None] ** 2])
    # A Newton iterate may push v through 0 (γ̇ ∝ 1/v): the solve is then meaningless, so stop
    # the flow there instead of letting the step controller grind to max_steps; the defect
    # stays large and the root finder moves on or reports failure.
    ok = (z[1] > 0.0) & jnp.all(jnp.isfinite(out))
    return jnp.where(ok, out, jnp.zeros_like(out))


class _Numerics(eqx.Module):
    rtol: float = eqx.field(static=True)
    atol: float = eqx.field(static=True)
    max_steps: int = eqx.field(static=True)


def _flow(z0, s0, s1, tf_nd, num: _Numerics):
    """Integrate one segment from s0 to s1; returns (z(s1) with cost, diffrax result, steps)."""
    zz0 = jnp.concatenate([z0, jnp.zeros((1,), z0.dtype)])
    # A nonfinite start (a failed Newton step) would make the controller reject until
    # max_steps; integrate over zero length instead, the NaN still reaches the residual.
    s1 = jnp.where(jnp.all(jnp.isfinite(z0)), s1, s0)
    sol = dfx.diffeqsolve(
        dfx.ODETerm(_vector_field),
        dfx.Dopri8(),
        s0,
        s1,
        None,
        zz0,
        args=tf_nd,
        saveat=dfx.SaveAt(t1=True),
        stepsize_controller=dfx.PIDController(rtol=num.rtol, atol=num.atol),
        max_steps=num.max_steps,
        adjoint=dfx.ForwardMode(),
        throw=False,
    )
    return sol.ys[0], sol.result, sol.stats["num_steps"]


@functools.cache
def _segment_map(num: _Numerics):
    """z(s1) = Φ(z0, s0, s1, tf) for one segment, with a custom JVP.

    Newton needs the Jacobian of all continuity defects with respect to all 6N unknowns;
    jacfwd through the vmapped segments would push all 6N tangents through every segment.
    Each segment depends only on its own 6 node values and tf, so the JVP rule builds the
    segment's 7×7 sensitivity once (forward mode through diffrax) and applies it to
    whatever tangents come in: about N times less integration work.
    """

    @jax.custom_jvp
    def phi(z0, s0, s1, tf_nd):
        return _flow(z0, s0, s1, tf_nd, num)[0]

    @phi.defjvp
    def phi_jvp(primals, tangents):
        z0, s0, s1, tf_nd = primals
        dz0, ds0, ds1, dtf = tangents

        def f(z, t):
            out = _flow(z, s0, s1, t, num)[0]
            return out, out

        (jz, jt), out = jax.jacfwd(f, argnums=(0, 1), has_aux=True)(z0, tf_nd)
        f0 = _vector_field(s0, jnp.concatenate([z0, jnp.zeros((1,))]), tf_nd)
        f1 = _vector_field(s1, out, tf_nd)
        # ∂Φ/∂s1 = F(z(s1)); ∂Φ/∂s0 = −(∂Φ/∂z0) F(z0) − e_J F_J(z0).
        d_s0 = -(jz @ f0[:6]) - jnp.zeros((7,)).at[6].set(f0[6])
        dout = jz @ dz0 + jt * dtf + f1 * ds1 + d_s0 * ds0
        return out, dout

    return phi


class _Problem(eqx.Module):
    """Boundary data in nondimensional units and the node grid in s."""

    x0: Float[Array, "3"]  # (r0, v0, unused)
    xf: Float[Array, "3"]
    s_nodes: Float[Array, " n1"]
    num: _Numerics


def _unpack(y, prob: _Problem):
    """Unknowns → node values z_k (N, 6) at the start of each segment, nondimensional."""
    head, interior = y
    cs = jnp.asarray(_COSTATE_SCALE)
    z0 = jnp.concatenate(
        [prob.x0[:2], head[:1], head[1:2] * cs[0], head[2:3] * cs[1], jnp.zeros((1,))]
    )
    zi = jnp.concatenate([interior[:, :3], interior[:, 3:] * cs], axis=1)
    return jnp.concatenate([z0[None], zi], axis=0)


def _pack(z_nodes):
    """Inverse of `_unpack` (drops the known r0, v0, λ_γ(0))."""
    cs = jnp.asarray(_COSTATE_SCALE)
    z0 = z_nodes[0]
    head = jnp.stack([z0[2], z0[3] / cs[0], z0[4] / cs[1]])
    zi = z_nodes[1:]
    interior = jnp.concatenate([zi[:, :3], zi[:, 3:] / cs], axis=1)
    return head, interior


def _shoot(y, tf_nd, prob: _Problem):
    z = _unpack(y, prob)
    ends, results, steps = jax.vmap(_flow, in_axes=(0, 0, 0, None, None))(
        z, prob.s_nodes[:-1], prob.s_nodes[1:], tf_nd, prob.num
    )
    return z, ends, results, steps


def _residual(y, args):
    tf_nd, prob = args
    z = _unpack(y, prob)
    ends = jax.vmap(_segment_map(prob.num), in_axes=(0, 0, 0, None))(
        z, prob.s_nodes[:-1], prob.s_nodes[1:], tf_nd
    )
    cs = jnp.asarray(_COSTATE_SCALE)
    # Continuity defects in the same scaled variables as the unknowns.
    defect = ends[:-1, :6] - z[1:]
    defect = jnp.concatenate([defect[:, :3], defect[:, 3:] / cs], axis=1)
    # Terminal conditions; v and r defects are O(1) in nondimensional units, r is scaled
    # by its 3 % climb so that a 1e-12 residual means the same thing in every component.
    e = ends[-1]
    term = jnp.stack([(e[0] - prob.xf[0]) / 0.03, e[1] - prob.xf[1], e[2] - prob.xf[2]])
    return (term, defect)


# --------------------------------------------------------------------------------------------
# Results.


REFERENCE_KEYS = ("status", "mode", "tf_s", "gamma0_deg", "J", "residual", "r_final_km",
                  "v_final_kms", "gamma_final_deg", "gamma0_range_deg")
"""Keys of `BVPSolution.record`, in order."""


class BVPTrajectory(eqx.Module):
    """The extremal on a time grid; leading axis is time. Units km, km/s, rad, s, km/s²."""

    t: Float[Array, " n"]
    r: Float[Array, " n"]
    v: Float[Array, " n"]
    gamma: Float[Array, " n"]
    lam: Float[Array, "n 3"]
    u1: Float[Array, " n"]
    hamiltonian: Float[Array, " n"]


class BVPSolution(eqx.Module):
    """A solved (or failed, see `status`) reference trajectory.

    Check `status == BVPStatus.success` (or `.ok`) before use: a failed solve is returned,
    not raised, and says why in `status`.
    """

    status: Int[Array, ""]  # a BVPStatus code
    residual_norm: Float[Array, ""]  # max-norm of the scaled shooting residual (≈ nondim)
    tf: Float[Array, ""]  # s
    gamma0: Float[Array, ""]  # rad
    J: Float[Array, ""]  # R·km²/s³
    t_nodes: Float[Array, " n1"]  # s, segment boundaries (n_segments + 1)
    x_nodes: Float[Array, "n1 3"]  # (r km, v km/s, γ rad) at t_nodes
    lam_nodes: Float[Array, "n1 3"]  # (λ_r, λ_v, λ_γ), dimensional for weight R
    num_steps: Int[Array, ""]  # root-finder iterations
    v0: float = eqx.field(static=True)  # km/s
    R: float = eqx.field(static=True)
    n_segments: int = eqx.field(static=True)
    rtol: float = eqx.field(static=True)
    atol: float = eqx.field(static=True)
    max_steps_ode: int = eqx.field(static=True)
    node_power: float = eqx.field(static=True)
    mode: str = eqx.field(static=True)  # "given tf" or "tf for gamma0"
    gamma0_range_deg: tuple[float, float] | None = eqx.field(static=True, default=None)
    """For mode "tf for gamma0": the γ(0) range (deg) that the tf bracket reaches."""

    def __repr__(self) -> str:
        return numeric_repr(self)

    @property
    def ok(self) -> Array:
        return self.status == BVPStatus.success

    def record(self) -> dict:
        """Plain data (keys REFERENCE_KEYS): status name, mode, tf, γ(0) and the terminal
        state in degrees, non-finite numbers as None."""
        r, v, gamma = np.asarray(self.x_nodes)[-1]
        span = self.gamma0_range_deg
        return {
            "status": bvp_status_name(self.status),
            "mode": self.mode,
            "tf_s": json_number(self.tf),
            "gamma0_deg": json_number(np.rad2deg(float(self.gamma0))),
            "J": json_number(self.J),
            "residual": json_number(self.residual_norm),
            "r_final_km": json_number(r),
            "v_final_kms": json_number(v),
            "gamma_final_deg": json_number(np.rad2deg(gamma)),
            "gamma0_range_deg": None if span is None else [json_number(span[0]),
                                                            json_number(span[1])],
        }

    @property
    def gamma0_deg(self) -> Array:
        return jnp.rad2deg(self.gamma0)

    @property
    def message(self) -> str:
        """Human-readable status (not jittable)."""
        return status_message(self.status)

    def _nd_nodes(self):
        xs = self.x_nodes / jnp.asarray(_state_units())
        ls = self.lam_nodes / jnp.asarray(_costate_units(self.R))
        return jnp.concatenate([xs, ls], axis=1)

    def evaluate(self, ts: Float[ArrayLike, " n"]) -> BVPTrajectory:
        """The extremal at times ts (s, 0 ≤ t ≤ tf, any order), by integrating from the
        nearest node to the left at the solve's tolerance, so it is as accurate as the solve.
        """
        ts = jnp.atleast_1d(jnp.asarray(ts, dtype=jnp.float64))
        tf_nd = self.tf / _T
        s = jnp.clip(ts / self.tf, 0.0, 1.0)
        s_nodes = _node_grid(self.n_segments, self.node_power)
        k = jnp.clip(jnp.searchsorted(s_nodes, s, side="right") - 1, 0, self.n_segments - 1)
        z_nodes = self._nd_nodes()
        num = _Numerics(self.rtol, self.atol, self.max_steps_ode)

        def one(kk, ss):
            z, _, _ = _flow(z_nodes[kk], s_nodes[kk], ss, tf_nd, num)
            return z[:6]

        z = jax.vmap(one)(k, s)
        x = z[:, :3] * jnp.asarray(_state_units())
        lam = z[:, 3:] * jnp.asarray(_costate_units(self.R))
        u = jax.vmap(optimal_control, in_axes=(0, None))(lam, self.R)
        h = jax.vmap(hamiltonian, in_axes=(0, 0, 0, None, None))(x, lam, u, MU_KM3_S2, self.R)
        return BVPTrajectory(ts, x[:, 0], x[:, 1], x[:, 2], lam, u, h)

    def u1(self, t: Float[ArrayLike, ""]) -> Float[Array, ""]:
        """u1*(t) in km/s² at one time t (s); jittable, for use inside an ODE vector field."""
        return self.evaluate(jnp.reshape(jnp.asarray(t, dtype=jnp.float64), (1,))).u1[0]

    def control_interpolation(self, n_points: int = 2001) -> dfx.CubicInterpolation:
        """u1*(t) as a diffrax Hermite cubic on n_points nodes, clustered near t = 0 where the
        control changes fastest; cheap to evaluate inside a flight simulation.
        Evaluate with `.evaluate(t)[0]` (km/s², t in s).
        """
        w = jnp.linspace(0.0, 1.0, n_points)
        ts = self.tf * w**2
        traj = self.evaluate(ts)
        us = traj.u1[:, None]
        coeffs = dfx.backward_hermite_coefficients(ts, us)
        return dfx.CubicInterpolation(ts, coeffs)


# --------------------------------------------------------------------------------------------
# Guesses and solves.

LINEAR_GUESS_COSTATES = (0.0, -4.0, 0.0)


def linear_guess(
    tf_s: float | Float[ArrayLike, ""],
    v0_kms: float = 0.01,
    *,
    n_segments: int = 20,
    node_power: float = 2.0,
    gamma0_deg: float = 70.0,
    lam_nd: tuple[float, float, float] | None = None,
) -> tuple[Float[Array, "n1 3"], Float[Array, "n1 3"]]:
    """The linear initial guess on the node grid: (x_nodes, lam_nodes), nondimensional.

    r and v are linear between their boundary values, γ linear from gamma0_deg to 0, and the
    costates constant. The default nondimensional constants (λ_r, λ_v, λ_γ) = (0, −0.2, 0)
    mean a constant thrust of u1 = 0.1 g (λ_v = −2u1 with R = 1, unit μ/R_E² ≈ 9.8 m/s²),
    roughly what it takes to gain 7.7 km/s in 300–800 s against gravity; zero λ_r and λ_γ say
    nothing about the unknown sensitivities. (Nondimensional: multiply by `_costate_units(R)`
    for km-s units.)
    """
    del tf_s  # the guess lives in normalised time s = t/tf
    s = _node_grid(n_segments, node_power)
    r = (R_EARTH_KM + s * (R_TARGET_KM - R_EARTH_KM)) / _L
    v = (v0_kms + s * (V_TARGET_KMS - v0_kms)) / _V
    g = jnp.deg2rad(gamma0_deg) * (1.0 - s)
    x = jnp.stack([r, v, g], axis=1)
    lam_nd = LINEAR_GUESS_COSTATES if lam_nd is None else lam_nd
    lam = jnp.broadcast_to(jnp.asarray(lam_nd, dtype=jnp.float64), (n_segments + 1, 3))
    return x, lam


def _node_grid(n_segments: int, node_power: float) -> Float[Array, " n1"]:
    """Segment boundaries in s = t/tf, s_k = (k/N)^p: p > 1 crowds nodes near lift-off, where
    the small V0 makes γ̇ ≈ −(g/v) cos γ fast, so that every segment needs a similar number of
    integrator steps (the segments run in lockstep under vmap)."""
    return jnp.linspace(0.0, 1.0, n_segments + 1) ** node_power


def _make_problem(v0_kms, n_segments, rtol, atol, max_steps_ode, node_power):
    x0 = jnp.array([R_EARTH_KM / _L, v0_kms / _V, 0.0])
    xf = jnp.array([R_TARGET_KM / _L, V_TARGET_KMS / _V, GAMMA_TARGET_RAD])
    s_nodes = _node_grid(n_segments, node_power)
    return _Problem(x0, xf, s_nodes, _Numerics(rtol, atol, max_steps_ode))


def _root_solver(method: str, tol: float):
    if method == "newton":
        return optx.Newton(rtol=tol, atol=tol, linear_solver=lx.LU())
    if method == "lm":
        return optx.LevenbergMarquardt(rtol=tol, atol=tol)
    raise ValueError(f"method = {method!r} is not one of ('newton', 'lm', 'auto')")


def _status_from(sol_result, ode_results, res_norm, tol_res):
    ode_ok = jnp.all(ode_results == dfx.RESULTS.successful)
    finite = jnp.isfinite(res_norm)
    conv = (sol_result == optx.RESULTS.successful) & (res_norm <= tol_res)
    status = jnp.select([~finite, ~ode_ok, conv],
                        [BVPStatus.nonfinite, BVPStatus.integration_failed, BVPStatus.success],
                        BVPStatus.failed_to_converge)
    return status.astype(jnp.int32)


def _inner_solve(y0, tf_nd, prob: _Problem, method: str, tol: float, max_steps: int):
    solver = _root_solver(method, tol)
    if method == "newton":
        return optx.root_find(
            _residual, solver, y0, (tf_nd, prob), max_steps=max_steps, throw=False
        )
    return optx.least_squares(
        _residual, solver, y0, (tf_nd, prob), max_steps=max_steps, throw=False
    )


def _finish(y, tf_nd, prob, result, nsteps, R, v0, tol_res, cfg, mode, extra_fail=None):
    z, ends, ode_res, _ = _shoot(y, tf_nd, prob)
    res = _residual(y, (tf_nd, prob))
    res_norm = optx.max_norm(res)
    status = _status_from(result, ode_res, res_norm, tol_res)
    if extra_fail is not None:
        status = jnp.where((status == BVPStatus.success) & extra_fail,
                           BVPStatus.gamma0_not_reached, status).astype(jnp.int32)
    J = jnp.sum(ends[:, 6]) * (R * _A**2 * _T)
    # The node after the last segment is the terminal state from the last flow.
    z_all = jnp.concatenate([z, ends[-1:, :6]], axis=0)
    x_nodes = z_all[:, :3] * jnp.asarray(_state_units())
    lam_nodes = z_all[:, 3:] * jnp.asarray(_costate_units(R))
    tf = tf_nd * _T
    n_seg, rtol, atol, max_ode, power = cfg
    return BVPSolution(
        status=status,
        residual_norm=res_norm,
        tf=tf,
        gamma0=z[0, 2],
        J=J,
        t_nodes=prob.s_nodes * tf,
        x_nodes=x_nodes,
        lam_nodes=lam_nodes,
        num_steps=jnp.asarray(nsteps),
        v0=v0,
        R=R,
        n_segments=n_seg,
        rtol=rtol,
        atol=atol,
        max_steps_ode=max_ode,
        node_power=power,
        mode=mode,
    )


def _guess_from_solution(sol: BVPSolution, n_segments: int, node_power: float):
    """Node values of a previous solution resampled onto a new grid, at the same fractional
    times s = t/tf (this is the time rescaling for continuation in tf)."""
    if sol.n_segments == n_segments and sol.node_power == node_power:
        z = sol._nd_nodes()[:-1]
    else:
        s = _node_grid(n_segments, node_power)[:-1]
        traj = sol.evaluate(s * sol.tf)
        x = jnp.stack([traj.r, traj.v, traj.gamma], axis=1) / jnp.asarray(_state_units())
        lam = traj.lam / jnp.asarray(_costate_units(sol.R))
        z = jnp.concatenate([x, lam], axis=1)
    return _pack(z)


def _guess_from_linear(v0_kms, n_segments, node_power, gamma0_deg, lam_nd):
    x, lam = linear_guess(0.0, v0_kms, n_segments=n_segments, node_power=node_power,
                          gamma0_deg=gamma0_deg, lam_nd=lam_nd)
    return _pack(jnp.concatenate([x, lam], axis=1)[:-1])


@persistent_jit("bvp_solve")
def _solve_many(tfs_s, y0, v0_kms, R, cfg, method, tol, max_steps, tol_res, chain):
    """Solve at each tf in tfs_s. chain=True: continuation, each solve starts from the previous
    one (lax.scan); chain=False: every solve starts from y0 (vmap)."""
    n_seg, rtol, atol, max_ode, power = cfg
    prob = _make_problem(v0_kms, n_seg, rtol, atol, max_ode, power)

    def one(y_start, tf_s):
        tf_nd = tf_s / _T
        sol = _inner_solve(y_start, tf_nd, prob, method, tol, max_steps)
        out = _finish(sol.value, tf_nd, prob, sol.result, sol.stats["num_steps"], R, v0_kms,
                      tol_res, cfg, "given tf")
        return sol.value, out

    if chain:
        def body(y, tf_s):
            y_new, out = one(y, tf_s)
            # A failed step must not poison the rest of the chain.
            y_next = jax.tree.map(lambda a, b: jnp.where(out.ok, a, b), y_new, y)
            return y_next, out

        _, outs = jax.lax.scan(body, y0, tfs_s)
    else:
        _, outs = jax.vmap(one, in_axes=(None, 0))(y0, tfs_s)
    return outs


def _check_tf(tf):
    if np.ndim(tf) > 1:
        raise ValueError(f"tf_s has shape {np.shape(tf)}; expected a number or a 1-D array")
    check_range("tf_s", tf, 0.0, lo_open=True)


def _check_options(*, v0_kms, n_segments, node_power, rtol, atol, R, method, tol, max_steps,
                   max_steps_ode, continuation_steps=1):
    """ValueError naming the field for any option out of its range."""
    check_field("v0_kms", v0_kms)
    check_count("n_segments", n_segments)
    check_range("node_power", node_power, 0.0, lo_open=True)
    check_solver_tolerance("rtol", rtol)
    check_solver_tolerance("atol", atol)
    check_range("R", R, 0.0, lo_open=True)
    check_choice("method", method, ("newton", "lm", "auto"))
    check_tolerance("tol", tol)
    check_count("max_steps", max_steps)
    check_count("max_steps_ode", max_steps_ode)
    check_count("continuation_steps", continuation_steps)


def solve_reference(
    tf_s: float | Float[ArrayLike, " ..."] = 555.0,
    *,
    v0_kms: float = 0.01,
    n_segments: int = 20,
    node_power: float = 2.0,
    rtol: float = 1e-12,
    atol: float = 1e-12,
    R: float = 1.0,
    guess: BVPSolution | None = None,
    continuation_from: float | None = None,
    continuation_steps: int = 4,
    method: str = "auto",
    tol: float = 1e-11,
    max_steps: int = 60,
    max_steps_ode: int = 128,
) -> BVPSolution:
    """Solve the reference-trajectory 2PBVP for a given final time.

    **Arguments:**

    - `tf_s`: final time, s. A 1-D array solves each tf independently (batched, one
      compilation) from the same guess and returns a batched `BVPSolution`.
    - `v0_kms`: launch speed V0, km/s (default 0.01; alternative 0.1).
    - `n_segments`: number of multiple-shooting segments (uniform in t/tf).
    - `rtol`, `atol`: diffrax PID tolerances of each segment integration (nondimensional).
    - `R`: control weight in J = ∫ R u1² dt; scales J and λ, not the path.
    - `guess`: a previous solution to start from (any tf / n_segments: it is rescaled in
      time, s = t/tf). Default: `linear_guess`.
    - `continuation_from`: if given, first solve at this tf (from `guess` or the linear
      guess) and walk to `tf_s` in `continuation_steps` equal steps, each solve starting from
      the last. Only for scalar `tf_s`.
    - `method`: "newton" (optx.Newton, LU), "lm" (optx.LevenbergMarquardt), or "auto"
      (default): Newton, and where it fails Levenberg–Marquardt from the same guess. "auto"
      decides in Python, so it cannot be used under jit; the other two can.
    - `tol`: root-finder rtol/atol on the scaled unknowns; success also needs the scaled
      residual max-norm below 100·tol.
    - `max_steps`: root-finder iteration limit; `max_steps_ode`: per-segment step limit.

    Never raises on non-convergence: check `.status`.
    """
    _check_options(v0_kms=v0_kms, n_segments=n_segments, node_power=node_power, rtol=rtol,
                   atol=atol, R=R, method=method, tol=tol, max_steps=max_steps,
                   max_steps_ode=max_steps_ode, continuation_steps=continuation_steps)
    if continuation_from is not None:
        check_range("continuation_from", continuation_from, 0.0, lo_open=True)
    if guess is not None and not isinstance(guess, BVPSolution):
        raise ValueError(f"guess = {type(guess).__name__} is not a BVPSolution")
    _check_tf(tf_s)
    options = dict(v0_kms=v0_kms, n_segments=n_segments, node_power=node_power, rtol=rtol,
                   atol=atol, R=R, guess=guess, continuation_from=continuation_from,
                   continuation_steps=continuation_steps, tol=tol, max_steps_ode=max_steps_ode)
    if method == "auto":
        return _solve_auto(tf_s, max_steps, options)
    return _solve_with(tf_s, method, max_steps, **options)


def _solve_auto(tf_s, max_steps, options) -> BVPSolution:
    """Newton, and where it fails Levenberg–Marquardt from the same guess, member by member."""
    first = _solve_with(tf_s, "newton", min(max_steps, 20), **options)
    if bool(jnp.all(first.ok)):
        return first
    # Plain Newton has no globalisation; Levenberg–Marquardt's trust region converges
    # from the linear guess where Newton diverges (tf ≳ 500 s), at ~6× the iterations.
    second = _solve_with(tf_s, "lm", max(max_steps, 100), **options)
    ok = first.ok

    def pick(a, b):
        # `ok` has the batch shape; each leaf has it as leading axes.
        return jnp.where(jnp.reshape(ok, ok.shape + (1,) * (jnp.ndim(a) - ok.ndim)), a, b)

    return jax.tree.map(pick, first, second)


def _solve_with(tf_s, method, max_steps, *, v0_kms, n_segments, node_power, rtol, atol, R,
                guess, continuation_from, continuation_steps, tol, max_steps_ode):
    """`solve_reference` with one root finder ("newton" or "lm"); inputs already checked."""
    cfg = (int(n_segments), float(rtol), float(atol), int(max_steps_ode), float(node_power))
    tf_arr = jnp.asarray(tf_s, dtype=jnp.float64)
    y0 = (
        _guess_from_linear(v0_kms, n_segments, node_power, 70.0, LINEAR_GUESS_COSTATES)
        if guess is None
        else _guess_from_solution(guess, n_segments, node_power)
    )
    kw = dict(method=method, tol=float(tol), max_steps=int(max_steps), tol_res=100.0 * tol)
    if continuation_from is not None:
        if tf_arr.ndim != 0:
            raise ValueError("continuation_from needs a scalar tf_s")
        tfs = jnp.linspace(float(continuation_from), tf_arr, int(continuation_steps) + 1)
        outs = _solve_many(tfs, y0, float(v0_kms), float(R), cfg, chain=True, **kw)
        return jax.tree.map(lambda a: a[-1], outs)
    if tf_arr.ndim == 0:
        outs = _solve_many(tf_arr[None], y0, float(v0_kms), float(R), cfg, chain=False, **kw)
        return jax.tree.map(lambda a: a[0], outs)
    return _solve_many(tf_arr, y0, float(v0_kms), float(R), cfg, chain=False, **kw)


GAMMA0_TF_BRACKET_S = (300.0, 800.0)
"""The tf bracket (s) searched for a requested γ(0): γ(0) grows with tf across it."""


def solve_reference_for_gamma0(
    gamma0_deg: float = 70.1,
    *,
    v0_kms: float = 0.01,
    tf_bracket_s: tuple[float, float] = GAMMA0_TF_BRACKET_S,
    n_scan: int = 11,
    n_segments: int = 20,
    node_power: float = 2.0,
    rtol: float = 1e-12,
    atol: float = 1e-12,
    R: float = 1.0,
    tol: float = 1e-11,
    max_steps: int = 60,
    max_steps_ode: int = 128,
    gamma0_tol_deg: float = 1e-9,
    max_refine: int = 40,
) -> BVPSolution:
    """The reference trajectory whose free launch angle γ(0) is `gamma0_deg` (degrees at this
    edge only): the tf inside `tf_bracket_s` (s) that gives it.

    γ(0) is a function of tf through the 2PBVP. The bracket is scanned at `n_scan` values of tf
    by continuation (each solve starts from the previous one); where the requested γ(0) lies
    between two scanned values, a safeguarded regula falsi on tf (Illinois) refines it to
    `gamma0_tol_deg`, each solve starting from the nearest solution.

    Never raises on a reachable input: returns status `gamma0_not_reached` when the bracket
    does not reach the requested angle (`gamma0_range_deg` then says what it does reach) or
    the refinement fails, and the solver's own status otherwise. `gamma0_range_deg` is set in
    every result.
    """
    # Narrower than the parameter's domain [-90, 90]: the 2PBVP's ascent climbs.
    check_range("gamma0_deg", gamma0_deg, 0.0, 90.0, lo_open=True, hi_open=True)
    _check_options(v0_kms=v0_kms, n_segments=n_segments, node_power=node_power, rtol=rtol,
                   atol=atol, R=R, method="auto", tol=tol, max_steps=max_steps,
                   max_steps_ode=max_steps_ode)
    lo, hi = _check_bracket(tf_bracket_s)
    check_count("n_scan", n_scan, 2)
    check_tolerance("gamma0_tol_deg", gamma0_tol_deg)
    check_count("max_refine", max_refine)
    kw = dict(v0_kms=v0_kms, n_segments=n_segments, node_power=node_power, rtol=rtol,
              atol=atol, R=R, tol=tol, max_steps=max_steps, max_steps_ode=max_steps_ode)

    scan = _scan_tf(np.linspace(lo, hi, int(n_scan)), kw)
    ok = [sol for sol in scan if bool(sol.ok)]
    if not ok:
        return _as_gamma0_result(scan[0], None, reached=False)
    angles = np.array([float(sol.gamma0_deg) for sol in ok])
    span = (float(angles.min()), float(angles.max()))
    target = float(gamma0_deg)
    if not span[0] <= target <= span[1]:
        nearest = ok[int(np.argmin(np.abs(angles - target)))]
        return _as_gamma0_result(nearest, span, reached=False)
    k = next((i for i in range(len(ok) - 1)
              if (angles[i] - target) * (angles[i + 1] - target) <= 0.0), None)
    if k is None:  # the target equals one scanned value exactly
        return _as_gamma0_result(ok[int(np.argmin(np.abs(angles - target)))], span, True)
    best = _refine_gamma0(ok[k], ok[k + 1], target, gamma0_tol_deg, max_refine, kw)
    reached = best is not None and abs(float(best.gamma0_deg) - target) <= gamma0_tol_deg
    return _as_gamma0_result(best if best is not None else ok[k], span, reached)


def _check_bracket(bracket):
    try:
        lo, hi = (float(v) for v in bracket)
    except (TypeError, ValueError):
        raise ValueError(f"tf_bracket_s = {bracket!r} is not two numbers (s)") from None
    check_range("tf_bracket_s[0]", lo, 0.0, lo_open=True)
    check_range("tf_bracket_s[1]", hi, lo, lo_open=True)
    return lo, hi


def _scan_tf(tfs, kw):
    """Solutions at each tf of `tfs`, by continuation from the first (which starts from the
    linear guess); a failed point does not break the chain."""
    out, guess = [], None
    for tf in tfs:
        sol = solve_reference(float(tf), guess=guess, method="auto", **kw)
        out.append(sol)
        if bool(sol.ok):
            guess = sol
    return out


def _refine_gamma0(a, b, target, tol_deg, max_refine, kw):
    """Illinois regula falsi on f(tf) = γ(0)(tf) − target between solutions a and b with
    f(a) f(b) ≤ 0; bisection where a solve fails. Returns the best solution found (or None)."""
    fa, fb = float(a.gamma0_deg) - target, float(b.gamma0_deg) - target
    best = a if abs(fa) <= abs(fb) else b
    side = 0
    for _ in range(int(max_refine)):
        ta, tb = float(a.tf), float(b.tf)
        tc = tb - fb * (tb - ta) / (fb - fa) if fb != fa else 0.5 * (ta + tb)
        if not min(ta, tb) < tc < max(ta, tb):
            tc = 0.5 * (ta + tb)
        start = a if abs(tc - ta) <= abs(tc - tb) else b
        c = solve_reference(tc, guess=start, method="auto", **kw)
        if not bool(c.ok):
            c = solve_reference(0.5 * (ta + tb), guess=start, method="auto", **kw)
            if not bool(c.ok):
                return best
        fc = float(c.gamma0_deg) - target
        if abs(fc) < abs(float(best.gamma0_deg) - target):
            best = c
        if abs(fc) <= tol_deg:
            return c
        if fc * fb < 0:
            a, fa = b, fb
            side = 0
        else:
            fa = 0.5 * fa if side == -1 else fa  # Illinois: halve the stale end's value
            side = -1
        b, fb = c, fc
    return best


def _as_gamma0_result(sol: BVPSolution, span, reached: bool) -> BVPSolution:
    # A converged solve at the wrong angle is "not reached"; a failed one keeps its reason.
    status = (jnp.asarray(BVPStatus.gamma0_not_reached, jnp.int32)
              if bool(sol.ok) and not reached else sol.status)
    return dataclasses.replace(sol, status=status, mode="tf for gamma0", gamma0_range_deg=span)
