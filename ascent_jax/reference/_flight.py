"""The study's reference flight (docs/model.md, "Reference trajectory", study §4.2): the point-mass
equations of motion of
docs/model.md, "Equations of motion" driven by the optimal control u1*(t) of the 2PBVP, with the
reference thrust

    T_ref(t) = m(t) u1*(t) + D(t),

so that V̇ = (T_ref − D)/m − g sin γ = u1* − g sin γ. The mass falls at ṁ = T_ref/(g0 Isp_n)
with Isp_n a guess per stage (default: the mean Isp of the stage's catalogue), and stage n's
structure is dropped when its propellant m_p,n is used up. The reference thrust profile is
what the catalogue motors are later compared against.
"""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Array, Float

from .._util import numeric_repr
from ..flight import drop_structure
from ..model import (
    G0_KMS2,
    R_EARTH_KM,
    OrbitalElements,
    Scenario,
    State,
    Vehicle,
    drag_kN,
    equations_of_motion,
    orbital_elements,
)
from ._shooting import BVPSolution


def catalogue_mean_isp(catalogue=None) -> Float[Array, "3"]:
    """Mean specific impulse of each stage's catalogue motors, s (docs/model.md, "Reference
    trajectory"'s Isp guess)."""
    from ..model import load_catalogue

    catalogue = load_catalogue() if catalogue is None else catalogue
    return jnp.asarray([np.mean([m.isp_s for m in catalogue.stage(n)]) for n in (1, 2, 3)])


class ReferenceFlight(eqx.Module):
    """The reference flight on a time grid (leading axis: time).

    t_s: times, s. state: the docs/model.md, "Equations of motion" state along the flight.
    thrust_kN: T_ref, kN.
    u1_kms2: u1*, km/s². stage: the burning stage (1, 2, 3; 4 once stage 3 is empty).
    burnout_t_s: when each stage's propellant ran out, s (inf if it did not within tf).
    final: the state at tf. orbit: its elements (docs/model.md, "Orbit").
    propellant_exhausted: stage 3 ran out before tf: the vehicle cannot fly the reference to
        the end (see `after_exhaustion` of `reference_flight`).
    negative_thrust: u1* asked for braking somewhere (T_ref < 0), which a solid motor cannot
        give.
    """

    t_s: Float[Array, " n"]
    state: State
    thrust_kN: Float[Array, " n"]
    u1_kms2: Float[Array, " n"]
    stage: Array
    burnout_t_s: Float[Array, "3"]
    final: State
    orbit: OrbitalElements
    propellant_exhausted: Array
    negative_thrust: Array

    def __repr__(self) -> str:
        return numeric_repr(self)

    def altitude_vs_downrange(self) -> tuple[Float[Array, " n"], Float[Array, " n"]]:
        """(downrange km, altitude km): the reference trajectory for motor selection."""
        return self.state.x_km, self.state.r_km - R_EARTH_KM


def reference_flight(
    solution: BVPSolution,
    vehicle: Vehicle | None = None,
    scenario: Scenario | None = None,
    isp_guess_s: Float[Array, "3"] | None = None,
    *,
    n_save: int = 1001,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    after_exhaustion: str = "continue",
) -> ReferenceFlight:
    """Fly the docs/model.md, "Equations of motion" equations with the 2PBVP's u1*(t) from t = 0 to
    tf (docs/model.md, "Reference trajectory").

    The launch state is (x, r, V, γ) = (0, R_E, V0 of the solution, γ(0) of the solution):
    the BVP leaves γ(0) free, and the reference flies the angle it chose. `scenario`
    supplies the atmosphere and downrange option; its launch angle and t_final are ignored.

    after_exhaustion: what happens if stage 3 runs dry before tf. "continue" (default) keeps
    T_ref = m u1* + D with no mass flow, so the flight still ends on the 2PBVP's target, as
    the study's reference did: T_ref is then a requirement the vehicle cannot meet, and
    `propellant_exhausted` says so. "coast" cuts the thrust and flies ballistically.
    """
    if after_exhaustion not in ("continue", "coast"):
        raise ValueError(f"after_exhaustion = {after_exhaustion!r} is not one of "
                         "('continue', 'coast')")
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else scenario
    isp = catalogue_mean_isp() if isp_guess_s is None else jnp.asarray(isp_guess_s, dtype=float)
    control = solution.control_interpolation()
    tf = jnp.asarray(solution.tf, dtype=float)

    def u1(t):
        return control.evaluate(jnp.clip(t, 0.0, tf))[0]

    continue_after = after_exhaustion == "continue"
    pieces, burnouts = _fly_stages(solution, tf, u1, isp, vehicle, scenario, rtol, atol,
                                   continue_after)
    ts = jnp.linspace(0.0, tf, n_save)
    state, stage = _sample_pieces(pieces, ts)
    drag = drag_kN(state.r_km - R_EARTH_KM, state.V_kms, vehicle, scenario)
    u = jax.vmap(u1)(ts)
    thrust = jnp.where((stage <= 3) | continue_after, state.m_kg * u + drag, 0.0)
    final = State.from_array(pieces[-1][2].ys[-1][:5])
    burnout = jnp.stack(burnouts)
    return ReferenceFlight(
        t_s=ts,
        state=state,
        thrust_kN=thrust,
        u1_kms2=u,
        stage=stage,
        burnout_t_s=burnout,
        final=final,
        orbit=orbital_elements(final.r_km, final.V_kms, final.gamma_rad),
        propellant_exhausted=jnp.isfinite(burnout[2]) & (burnout[2] < tf),
        negative_thrust=jnp.any(thrust < 0.0),
    )


def _fly_stages(solution, tf, u1, isp, vehicle, scenario, rtol, atol, continue_after):
    """The reference flight as pieces (t0, t1, diffrax solution, stage index): stages 1–3 burn
    while their propellant lasts; a fourth piece covers the rest of [0, tf] if stage 3 runs dry
    first, thrusting without mass flow (Isp = inf) or coasting. Also each stage's burnout time
    (inf if it did not run dry)."""

    def field(t, y, args):
        isp_n, thrusting = args
        drag = drag_kN(y[1] - R_EARTH_KM, y[2], vehicle, scenario)
        thrust = jnp.where(thrusting, y[4] * u1(t) + drag, 0.0)
        flow = thrust / (G0_KMS2 * isp_n)
        # The sixth state counts the current stage's propellant used.
        return jnp.concatenate([equations_of_motion(y[:5], thrust, flow, vehicle, scenario),
                                flow[None]])

    term = diffrax.ODETerm(field)
    controller = diffrax.PIDController(rtol=rtol, atol=atol)
    y = jnp.stack([0.0, R_EARTH_KM, solution.v0 + 0.0 * tf, solution.gamma0,
                   vehicle.liftoff_mass_kg, 0.0])
    t = jnp.zeros(())
    pieces, burnouts = [], []
    for n in range(4):
        thrusting = n < 3 or continue_after
        isp_n = isp[n] if n < 3 else jnp.inf
        m_p = vehicle.propellant_kg[n] if n < 3 else jnp.inf
        event = diffrax.Event(lambda t, y, args, m_p=m_p, **kw: y[5] - m_p,
                              root_finder=optx.Newton(rtol=1e-12, atol=1e-12))
        sol = diffrax.diffeqsolve(
            term, diffrax.Dopri8(), t, tf, None, y, args=(isp_n, thrusting),
            saveat=diffrax.SaveAt(t1=True, dense=True), stepsize_controller=controller,
            event=event if n < 3 else None, max_steps=100_000, throw=False,
        )
        t_end = sol.ts[-1]
        pieces.append((t, t_end, sol, n))
        y_end = sol.ys[-1]
        if n < 3:
            ran_out = sol.result == diffrax.RESULTS.event_occurred
            burnouts.append(jnp.where(ran_out, t_end, jnp.inf))
            m = drop_structure(y_end[4], vehicle.structure_kg[n], ran_out)
            y = y_end.at[4].set(m).at[5].set(0.0)
        t = t_end
    return pieces, burnouts


def _sample_pieces(pieces, ts):
    """The state (x, r, V, γ, m) and the burning stage (1–3; 4 after stage 3) at times ts."""
    n_save = ts.shape[0]
    ys = jnp.zeros((n_save, 6))
    stage = jnp.zeros(n_save, dtype=jnp.int32)
    for t0, t1, sol, n in pieces:
        inside = (ts >= t0) & (ts <= t1) & (t1 > t0)
        tq = jnp.clip(ts, t0, jnp.maximum(t1, t0))
        vals = jax.vmap(sol.evaluate)(tq)
        ys = jnp.where(inside[:, None], vals, ys)
        stage = jnp.where(inside, n + 1, stage)
    return State.from_array(ys[:, :5]), stage
