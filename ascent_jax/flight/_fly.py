"""Point-mass gravity-turn flight of a three-stage solid launcher (docs/model.md, "Equations of
motion", "Launch site and the rotating Earth" and "Phases and end of flight").

One diffeqsolve per phase (burn 1, coast 1, burn 2, coast 2, burn 3, final coast), chained by a
`lax.scan`. Each phase is integrated in normalised time s ∈ [0, 1] with dy/ds = τ f(y), where τ
is the phase's duration. Two reasons:
- a duration (a coast, or a burn time m_p/ṁ) enters only as a factor of the vector field, so
  its gradient is an ordinary parameter gradient, and a zero-length phase is an ordinary solve;
- every phase has the same shape, so one compiled body serves all six.
A prior experiment found that one solve over all phases with `jump_ts` gives switch-time
gradients 1–7 % off; chained per-phase solves match finite differences.

The state vector is the scenario's form (`_forms`): planar on a non-rotating Earth, Cartesian
3-D on a rotating one; the result is a `State` either way.
"""

from typing import ClassVar, NamedTuple

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Array, Float, Int

from .._util import (
    as_float_numpy,
    check_count,
    check_solver_tolerance,
    is_concrete,
    json_number,
    leaves_as_arrays,
    numeric_repr,
)
from ..model import (
    R_EARTH_KM,
    CycleSteering,
    Design,
    OrbitalElements,
    Scenario,
    State,
    Status,
    Vehicle,
    burn_command,
    orbit_of,
    phase_thrust,
    relative_velocity,
    solve_status,
    status_name,
    steering_angle,
    trigger_margin,
)
from ..model.motors import MotorTable
from ..runtime import persistent_jit, release_if_crowded
from ._cycles import empty_record, solve_cycles, steered_scenario, steered_windows
from ._forms import Form, form_of
from ._limits import loads, phase_samples_and_rates
from ._peaks import sampled_peak
from ._phases import (
    COAST_PHASES,
    drop_structure,
    entry_duration,
    flown_vehicle,
    inputs_finite,
    phase_plan,
    phase_triggers,
)

FLY_KEYS = ("status", "t_s", "x_km", "r_km", "V_kms", "gamma_deg", "m_kg",
            "a_km", "e", "rp_km", "ra_km", "inclination_deg", "V_rel_kms", "gamma_rel_deg",
            "latitude_deg", "longitude_deg", "max_q_kPa", "max_q_t_s", "max_axial_g",
            "max_axial_t_s")
"""Keys of `Flight.record`, in order: V and γ are inertial (what the orbit uses), V_rel and
γ_rel relative to the ground; latitude and longitude are the final position; then the peak
loads and their times."""


class Trajectory(eqx.Module):
    """Dense samples of a flight: `n` points per phase, each array of shape (6, n).

    Samples after an impact or failure repeat the last reached state.
    """

    t_s: Float[Array, "6 n"]
    state: State
    thrust_kN: Float[Array, "6 n"]
    q_kPa: Float[Array, "6 n"] | None = None
    """Dynamic pressure at each sample, kPa."""
    axial_g: Float[Array, "6 n"] | None = None
    """Axial acceleration (T cos δ − D)/m at each sample, g0."""
    steering_deg: Float[Array, "6 n"] | None = None
    """The steering angle δ at each sample while a motor burns (0 in a coast), deg."""

    def flat(self) -> "Trajectory":
        """The same samples with the phase axis merged into time, shape (6 n,)."""
        return jax.tree_util.tree_map(lambda a: a.reshape(a.shape[:-2] + (-1,)), self)


class Loads(eqx.Module):
    """The peak loads of a flight up to its end and when they occur (docs/model.md, "Steering
    and limits"); NaN where the flight was flown without peak samples (n_peak = 0).

    max_q_kPa: the largest dynamic pressure ½ ρ V_rel², kPa; max_q_t_s: its time, s.
    max_axial_g: the largest axial acceleration (T cos δ − D)/m, in g0; max_axial_t_s: its
        time, s.
    """

    max_q_kPa: Float[Array, ""]
    max_q_t_s: Float[Array, ""]
    max_axial_g: Float[Array, ""]
    max_axial_t_s: Float[Array, ""]

    def __repr__(self) -> str:
        return numeric_repr(self)


class Flight(eqx.Module):
    """Result of `fly`. Fields are arrays; a vmapped flight gives a leading batch axis.

    status: a Status value (int).
    t_s: time at the end of the flight (t_final, last burnout, or impact), s.
    final: the state at t_s.
    orbit: orbital elements of `final` (docs/model.md, "Orbit").
    phase_end_t_s: time at the end of each phase, shape (6,), s.
    phase_end: state at the end of each phase, before the structure drop, shape (6,).
        Burnouts of stages 1, 2, 3 are indices 0, 2, 4.
    max_alt_km: peak altitude, km, from `n_peak` samples per phase and their rates (the
        largest of the cubic Hermite pieces between them).
    num_steps: accepted solver steps in each phase, shape (6,).
    trajectory: dense samples (None unless `n_save > 0`).
    loads: the peak dynamic pressure and axial acceleration, with their times (`Loads`).
    earth_rotation_rad_s: the scenario's ω (for the velocity relative to the ground).
    """

    status: Int[Array, ""]
    t_s: Float[Array, ""]
    final: State
    orbit: OrbitalElements
    phase_end_t_s: Float[Array, "6"]
    phase_end: State
    max_alt_km: Float[Array, ""]
    num_steps: Int[Array, "6"]
    trajectory: Trajectory | None
    samples: State | None = None
    """The state at the times `t_samples_s` given to `fly`, shape (K,) (None if none)."""
    loads: Loads | None = None
    controls: CycleSteering | None = None
    """A steered guided flight's record: the commands of each cycle of its steered burns over
    its open-loop steering (docs/model.md, "Closed-loop steering"); `fly` flies it as an
    open-loop program. None unless the guidance steers."""
    earth_rotation_rad_s: float = eqx.field(static=True, default=0.0)

    _repr_names: ClassVar[dict] = {"status": status_name}

    def __repr__(self) -> str:
        return numeric_repr(self)

    @property
    def ok(self) -> Array:
        return self.status == Status.OK

    @property
    def ignition_t_s(self) -> Array:
        """The realised ignition times of stages 2 and 3, shape (..., 2), s: the ends of coast 1
        and coast 2 (a flight that stopped before an ignition gives the time it stopped)."""
        return self.phase_end_t_s[..., list(COAST_PHASES)]

    def record(self) -> dict:
        """Plain data (keys FLY_KEYS): the status name, the final state (γ in degrees) and the
        orbit, non-finite numbers as None. One flight, not a batch."""
        f, o = self.final, self.orbit
        v_rel, gamma_rel, _ = relative_velocity(f, self.earth_rotation_rad_s)
        values = dict(t_s=self.t_s, x_km=f.x_km, r_km=f.r_km, V_kms=f.V_kms,
                      gamma_deg=np.rad2deg(np.asarray(f.gamma_rad)), m_kg=f.m_kg,
                      a_km=o.a_km, e=o.e, rp_km=o.rp_km, ra_km=o.ra_km,
                      inclination_deg=np.rad2deg(np.asarray(o.inclination_rad)),
                      V_rel_kms=v_rel, gamma_rel_deg=np.rad2deg(np.asarray(gamma_rel)),
                      latitude_deg=np.rad2deg(np.asarray(f.latitude_rad)),
                      longitude_deg=np.rad2deg(np.asarray(f.longitude_rad)),
                      max_q_kPa=self.loads.max_q_kPa, max_q_t_s=self.loads.max_q_t_s,
                      max_axial_g=self.loads.max_axial_g,
                      max_axial_t_s=self.loads.max_axial_t_s)
        record = {"status": status_name(self.status)}
        record.update({k: json_number(v) for k, v in values.items()})
        return {k: record[k] for k in FLY_KEYS}


def _dense_loads(cfg: "_Solver", y, s, thrust, tau, t0):
    """(q kPa, axial g0, δ deg) of a flat state y at normalised time s of a phase."""
    delta = steering_angle(cfg.scenario, t0, tau, s)
    q, axial = loads(cfg.form, cfg.form.tree(y), thrust, delta, cfg.vehicle, cfg.scenario)
    angle = jnp.zeros(()) if delta is None else jnp.where(thrust > 0, jnp.rad2deg(delta), 0.0)
    return jnp.stack([q, axial, angle])


class _Solver(eqx.Module):
    """What every phase's diffeqsolve shares: the solver, its controller and impact event, the
    counts of its saves (peak samples, dense samples) and the sample times."""

    solver: diffrax.AbstractSolver
    adjoint: diffrax.AbstractAdjoint
    controller: diffrax.PIDController
    event: diffrax.Event
    t_samples: Array | None
    vehicle: Vehicle
    scenario: Scenario
    form: Form = eqx.field(static=True)
    max_steps: int = eqx.field(static=True)
    n_peak: int = eqx.field(static=True)
    n_save: int = eqx.field(static=True)


class _PhaseEnd(eqx.Module):
    """What one phase leaves: its end state (before the structure drop) and time, the peak
    radius sampled in it, its accepted steps, and the samples it holds (None if not asked)."""

    y_end: Array
    t_end: Array
    peak: Array
    max_q: Array
    max_q_t: Array
    max_axial: Array
    max_axial_t: Array
    steps: Array
    obs: Array | None = None
    obs_in: Array | None = None
    dense: Array | None = None
    dense_t: Array | None = None
    dense_thrust: Array | None = None
    dense_loads: Array | None = None


def _check_inputs(design, vehicle, scenario, *, rtol, atol, max_steps, n_peak, n_save):
    for name, value in (("design", design), ("vehicle", vehicle), ("scenario", scenario)):
        kind = {"design": Design, "vehicle": Vehicle, "scenario": Scenario}[name]
        if not isinstance(value, kind):
            raise ValueError(f"{name} = {type(value).__name__} is not a {kind.__name__}")
    # A traced tolerance (a design problem's, under its jit) was checked where it was made.
    for name, value in (("rtol", rtol), ("atol", atol)):
        if is_concrete(value):
            check_solver_tolerance(name, value)
    check_count("max_steps", max_steps)
    check_count("n_peak", n_peak, 0)
    if 0 < n_peak < 3:
        raise ValueError(f"n_peak = {n_peak} is outside the valid range: 0 (no peak) or an "
                         "integer >= 3")
    check_count("n_save", n_save, 0)
    check_steering(design, scenario)


def check_steering(design, scenario) -> None:
    """Closed-loop steering, and its records, fly the planar equations and constant-thrust
    stages: its law predicts with them (docs/model.md, "Closed-loop steering")."""
    steers = scenario.guidance is not None and scenario.guidance.steer
    record = isinstance(scenario.steering, CycleSteering)
    if not (steers or record):
        return
    what = "scenario.guidance.steer" if steers else "scenario.steering (a CycleSteering)"
    if scenario.cartesian:
        raise ValueError(f"{what}: closed-loop steering flies the planar equations of a "
                         "non-rotating Earth; its yaw turns the trajectory plane, which they do "
                         "not follow, and the Cartesian form does not take it yet")
    if steers and design.motors is not None:
        raise ValueError(f"{what}: the guidance law predicts a burn from its stage's constant "
                         "thrust and mass flow; this design burns motor tables")
    if steers and record:
        raise ValueError(f"{what}: a recorded CycleSteering is flown open loop, without the "
                         "guidance that steers; drop one of them")


def _check_samples(t_samples_s) -> None:
    """t_samples_s: None, or finite times in non-decreasing order (shape (K,)); skipped for
    traced values, which the flight then reports through its status."""
    if t_samples_s is None or not is_concrete(t_samples_s):
        return
    t = as_float_numpy("t_samples_s", t_samples_s)
    if t.ndim > 1:
        raise ValueError(f"t_samples_s has shape {t.shape}; expected a number or a 1-D array")
    t = np.atleast_1d(t)
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise ValueError(f"t_samples_s[{bad[0]}] = {float(t[bad[0]])!r} is not finite; valid: "
                         "finite times in s, in non-decreasing order")
    down = np.flatnonzero(np.diff(t) < 0)
    if down.size:
        i = int(down[0])
        raise ValueError(f"t_samples_s[{i + 1}] = {float(t[i + 1])!r} is before "
                         f"t_samples_s[{i}] = {float(t[i])!r}; valid: times in non-decreasing "
                         "order")


def _make_solver(vehicle, scenario, *, rtol, atol, max_steps, n_peak, n_save, t_samples_s,
                 solver, adjoint) -> _Solver:
    form = form_of(scenario)
    t_samples = None if t_samples_s is None else jnp.atleast_1d(
        jnp.asarray(t_samples_s, dtype=float))
    return _Solver(
        solver=diffrax.Dopri8() if solver is None else solver,
        adjoint=diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint,
        controller=diffrax.PIDController(rtol=rtol, atol=atol, norm=form.norm),
        event=diffrax.Event(form.impact_condition,
                            root_finder=optx.Newton(rtol=rtol, atol=atol)),
        t_samples=t_samples, vehicle=vehicle, scenario=scenario, form=form,
        max_steps=max_steps, n_peak=n_peak, n_save=n_save)


# diffrax 0.7 chooses a first step of 0.01 of the interval when dt0 is None (it wraps the
# term before its initial-step estimate, which then takes the fallback for non-ODE terms). In
# a phase of normalised time that is 1 % of the phase: harmless for the phases of a real
# flight (seconds), but a burn of millions of seconds (a tiny mass flow) then tries a step of
# hours, whose stages overflow to inf and NaN. The step is rejected, yet reverse mode
# differentiates through it and 0 · NaN poisons the gradient. So the first step is at most
# _FIRST_STEP_S of physical time: the same 0.01 for every phase up to 1,000 s.
_FIRST_STEP_S = 10.0
_FIRST_STEP = 0.01


def _first_step(tau):
    """The first step of a phase of duration `tau` s, in its normalised time (no gradient: the
    step sizes are the controller's choice, as diffrax treats them)."""
    long = tau * _FIRST_STEP > _FIRST_STEP_S
    safe = jnp.where(long, tau, 1.0)
    return jax.lax.stop_gradient(jnp.where(long, _FIRST_STEP_S / safe, _FIRST_STEP))


def _phase_status(result, stopped, status, y_end, ignition=None):
    """The flight's status after a phase: kept if it had already stopped, else from the solve's
    result (`ignition`: where an ignition trigger ended it, `solve_status`)."""
    return jnp.where(stopped, status, solve_status(result, y_end, ignition)).astype(jnp.int32)


def _controller(cfg: _Solver, thrust, tau, t0, scenario):
    """The phase's step controller: a motor table's phase steps onto each knot, where its
    thrust and mass flow have kinks (a linear table) or second-derivative jumps (a cubic one).
    Why: a step across a kink is accurate to its error estimate, but the solution's derivative
    with respect to the knot's time (a grain's geometry moves every knot) is then 0.2 % off,
    and the mass integral off by 1e-8. A recorded `CycleSteering` flown open loop steps onto
    its cycle starts and window ends alike, where δ jumps."""
    scale = jnp.where(tau > 0, tau, 1.0)
    steps = []
    if isinstance(thrust, MotorTable):
        steps.append(jnp.clip(thrust.t_s / scale, 0.0, 1.0))
    if isinstance(scenario.steering, CycleSteering) and scenario.guidance is None:
        jumps = scenario.steering.jump_times()
        steps.append(jnp.clip(jnp.where(jnp.isfinite(jumps), (jumps - t0) / scale, 1.0),
                              0.0, 1.0))
    if not steps:
        return cfg.controller
    return diffrax.ClipStepSizeController(cfg.controller, step_ts=jnp.sort(
        jnp.concatenate(steps)))


# Newton's tolerance on an ignition trigger's time, in the coast's normalised time, and on its
# margin's change: it stops once a step is below it (6e-8 s for a 600 s coast), and with its
# quadratic convergence the time it returns is then off by about that step squared. Tighter,
# the margin's own rounding (1e-13 s of a Keplerian time to apoapsis) can keep a batched
# member from ever meeting the test.
_TRIGGER_TOL = 1e-10


def _guided_event(cfg: _Solver, triggers, armed=True, ground=True):
    """The event of a guided flight's phase: the ground impact (where `ground`), and the phase's
    ignition trigger (its margin falling through zero; a phase without one never fires, nor one
    not `armed`)."""
    form, mu = cfg.form, cfg.scenario.mu_km3_s2

    def impact(t, y, args, **kwargs):
        return jnp.where(ground, form.impact_condition(t, y, args), 1.0)

    def trigger(t, y, args, **kwargs):
        margin = trigger_margin(triggers.code, triggers.value,
                                *form.radial_horizontal(form.flat(y)), mu)
        return jnp.where(armed, margin, 1.0)

    return diffrax.Event((impact, trigger), direction=(None, False),
                         root_finder=optx.Newton(rtol=_TRIGGER_TOL, atol=_TRIGGER_TOL))


class _Solved(NamedTuple):
    """What a phase's solve (one diffeqsolve, or one per guidance cycle) leaves: the saved flat
    states (the end state (1, size), then one array per grid of `ts_list`), the normalised time
    it ended at, the solver's result, where an ignition trigger ended it (None without
    triggers) and its accepted steps."""

    saved: list
    s_end: Array
    result: diffrax.RESULTS
    ignition: Array | None
    steps: Array


def _solve(cfg: _Solver, y, t0, tau, thrust, mdot, event, ts_list, scenario) -> _Solved:
    """One diffeqsolve of a phase (or a cycle of one) of τ s from the flat state y at t0 s, in
    its normalised time [0, 1], saving at the normalised times of each grid in `ts_list`."""
    form = cfg.form
    subs = [diffrax.SubSaveAt(t1=True)] + [diffrax.SubSaveAt(ts=ts) for ts in ts_list]
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(form.vector_field), cfg.solver, 0.0, 1.0, _first_step(tau),
        form.tree(y), args=(tau, thrust, mdot, cfg.vehicle, scenario, t0),
        saveat=diffrax.SaveAt(subs=subs), stepsize_controller=_controller(cfg, thrust, tau, t0,
                                                                          scenario),
        adjoint=cfg.adjoint, event=event, max_steps=cfg.max_steps, throw=False,
    )
    # An ignition ends the coast; only the ground event is an impact.
    ignition = sol.event_mask[1] if isinstance(event.cond_fn, tuple) else None
    return _Solved(saved=[form.flat(ys) for ys in sol.ys], s_end=sol.ts[0][-1],
                   result=sol.result, ignition=ignition,
                   steps=sol.stats["num_accepted_steps"])


def _phase(cfg: _Solver, carry, params):
    """One phase: solve it from `carry` = (state, time, stopped, status[, program]), drop the
    structure at its end; returns the next carry and the phase's `_PhaseEnd`. A guided flight's
    params go on with the phase's `PhaseTriggers`; a steered one's with the phase's window
    (`steered_windows`: 0 for stage 2's burn, 1 for stage 3's, −1 for a phase it does not
    steer), and its carry holds the flight's `CycleSteering` record."""
    y, t, stopped, status = carry[:4]
    program = carry[4] if len(carry) > 4 else None
    tau, thrust, mdot, drop = params[:4]
    triggers = params[4] if len(params) > 4 else None
    window = params[5] if len(params) > 5 else None
    event = cfg.event
    if triggers is not None:
        tau = entry_duration(tau, triggers, cfg.form.radial_horizontal(y), t, cfg.scenario)
        event = _guided_event(cfg, triggers)
    # A stopped flight (impact, failure) stays frozen: zero duration, zero derivative.
    tau_eff = jnp.where(stopped, 0.0, tau)
    ts_list = []
    if cfg.n_peak:
        ts_list.append(jnp.linspace(0.0, 1.0, cfg.n_peak))
    if cfg.n_save:
        ts_list.append(jnp.linspace(0.0, 1.0, cfg.n_save))
    if cfg.t_samples is not None:
        # The sample times in this phase's normalised time (clipped: the others are taken
        # from the phases that hold them).
        ts_list.append(jnp.clip((cfg.t_samples - t) / jnp.where(tau_eff > 0, tau_eff, 1.0),
                                0.0, 1.0))
    if program is not None:
        cfg = eqx.tree_at(lambda c: c.scenario, cfg, steered_scenario(cfg.scenario, program))
    if window is None:
        solved = _solve(cfg, y, t, tau_eff, thrust, mdot, event, ts_list, cfg.scenario)
    else:
        solved, program = _steered_solve(cfg, y, t, tau_eff, thrust, mdot, event, ts_list,
                                         program, window, triggers)
        cfg = eqx.tree_at(lambda c: c.scenario, cfg, steered_scenario(cfg.scenario, program))
    form = cfg.form
    saved = solved.saved
    # A stopped flight's state is its input, whatever the zero-length solve made of it (with a
    # non-finite input, 0 · NaN).
    y_end = jnp.where(stopped, y, saved[0][-1])
    s_end = solved.s_end
    t_end = jnp.where(stopped, t, t + tau_eff * s_end)
    new_status = _phase_status(solved.result, stopped, status, y_end, solved.ignition)
    stopped_now = stopped | (new_status != Status.OK)
    # The structure is dropped at burnout; never after an impact or failure.
    k = form.mass_index
    dropped = y_end.at[k].set(drop_structure(y_end[k], drop, ~stopped_now))
    nan = jnp.full((), jnp.nan)
    peak, max_q, max_q_t, max_ax, max_ax_t = nan, nan, nan, nan, nan
    if cfg.n_peak:
        # (n, 3, 2): radius, q and axial load with their rates per sample spacing. Past an
        # impact the solver saved nothing: those samples are no candidates.
        samples = _peak_samples(cfg, saved[1], y_end,
                                (tau_eff, thrust, mdot, cfg.vehicle, cfg.scenario, t))
        step = tau_eff / (cfg.n_peak - 1)
        peak, _ = sampled_peak(samples[:, 0, 0], samples[:, 0, 1])
        max_q, at = sampled_peak(samples[:, 1, 0], samples[:, 1, 1])
        max_q_t = t + step * at
        max_ax, at = sampled_peak(samples[:, 2, 0], samples[:, 2, 1])
        max_ax_t = t + step * at
        lost = -jnp.inf
        # A stopped flight's (zero-length) phase adds no load.
        max_q, max_ax = jnp.where(stopped, lost, max_q), jnp.where(stopped, lost, max_ax)
    out = _PhaseEnd(y_end=y_end, t_end=t_end, peak=peak, max_q=max_q, max_q_t=max_q_t,
                    max_axial=max_ax, max_axial_t=max_ax_t,
                    steps=solved.steps)
    if cfg.t_samples is not None:
        obs = saved[-1]
        # After an impact inside this phase the solver saved nothing: the frozen state.
        out = eqx.tree_at(lambda o: (o.obs, o.obs_in), out, (
            jnp.where(jnp.all(jnp.isfinite(obs), axis=-1, keepdims=True), obs, y_end),
            (cfg.t_samples > t) & (cfg.t_samples <= t_end)), is_leaf=lambda x: x is None)
    if cfg.n_save:
        grid = jnp.linspace(0.0, 1.0, cfg.n_save)
        dense = saved[2 if cfg.n_peak else 1]
        burning = (grid <= s_end) & (tau_eff > 0)
        dense = jnp.where(jnp.isfinite(dense), dense, y_end)
        s_at = jnp.minimum(grid, s_end)
        dense_thrust = jnp.where(burning, _thrust_at_samples(cfg, dense, s_at, thrust, mdot,
                                                             tau_eff, t), 0.0)
        out = eqx.tree_at(lambda o: (o.dense, o.dense_t, o.dense_thrust, o.dense_loads), out, (
            dense, t + tau_eff * s_at, dense_thrust,
            jax.vmap(lambda y, s, f: _dense_loads(cfg, y, s, f, tau_eff, t))(
                dense, s_at, dense_thrust)), is_leaf=lambda x: x is None)
    carry = (dropped, t_end, stopped_now, new_status)
    return (carry if program is None else (*carry, program)), out


def _steered_solve(cfg: _Solver, y, t, tau, thrust, mdot, event, ts_list, program, window,
                   triggers):
    """A steered burn's solve, one diffeqsolve per guidance cycle, each cycle's command from
    the law (`model.burn_command`) at its start; returns the `_Solved` of the whole burn and the
    program with this burn's commands recorded (`flight._cycles`)."""
    guidance = cfg.scenario.guidance
    aim = (guidance.ra_aim_km, guidance.rp_aim_km)

    def law(y_k, t_k, remaining, start):
        x, r, v, gamma, m = (y_k[..., i] for i in range(5))
        polar = (x, r, v * jnp.sin(gamma), v * jnp.cos(gamma), m)
        return burn_command(polar, t_k, start, remaining, thrust, mdot, cfg.vehicle,
                            cfg.scenario, aim, final=window == 1)

    def command(y_k, t_k, remaining, start):
        # Only a steered burn pays for the law (one compiled body serves all six phases).
        return jax.lax.cond(window >= 0, law, lambda *a: tuple(jnp.asarray(x, dtype=float)
                                                                for x in a[3]),
                            y_k, t_k, remaining, start)

    def solve(y_k, t_k, tau_k, grids, prog, first):
        # Empty cycles (a phase that is not steered runs in its first) watch for nothing: under
        # vmap their masked steps could see a margin that starts on its root (a trigger's, in
        # the cycles after it fired) change sign, and root-find on an interval of no length.
        # The trigger is armed in the first cycle only (a coast, the one phase with one, is
        # never steered).
        armed = _guided_event(cfg, triggers, first & (tau_k > 0), tau_k > 0)
        return _solve(cfg, y_k, t_k, tau_k, thrust, mdot, armed, grids,
                      steered_scenario(cfg.scenario, prog))

    return solve_cycles(solve, command, y, t, tau, ts_list, program, window,
                        cycle_s=guidance.cycle_s, max_cycles=guidance.max_cycles,
                        base=program.base, solved_type=_Solved)


def _peak_samples(cfg: _Solver, ys, y_end, args):
    """(n, 3, 2): radius, q and axial load at the peak-sampling points, with their rates per
    sample spacing, from the flat states `ys` (n, size) saved there. Evaluated after the solve,
    vectorised, rather than inside diffrax's per-step save loop: a reverse pass through that
    loop pays for its body at every step. Past an impact the solver saved nothing (inf): those
    samples are NaN, no candidates."""
    grid = jnp.linspace(0.0, 1.0, cfg.n_peak)
    finite = jnp.all(jnp.isfinite(ys), axis=-1)
    # Finite stand-ins where nothing was saved: the masked branch's cotangent must be finite.
    safe = jnp.where(finite[:, None], ys, y_end)
    out = jax.vmap(lambda s, y: phase_samples_and_rates(cfg.form, s, cfg.form.tree(y), args))(
        grid, safe)
    out = out * jnp.array([1.0, 1.0 / (cfg.n_peak - 1)])
    return jnp.where(finite[:, None, None], out, jnp.nan)


def _thrust_at_samples(cfg: _Solver, dense, s_at, thrust, mdot, tau, t0):
    """The thrust (kN, in the trajectory plane) at flat states `dense` (n, size) at normalised
    times s_at (n,) of a phase that starts at t0 (s)."""
    def one(y, s):
        h = cfg.form.tree_air(cfg.form.tree(y), cfg.scenario)[0]
        return phase_thrust(thrust, mdot, tau, s, h, cfg.scenario, t0)[0]

    return jax.vmap(one)(dense, s_at)


def _samples(cfg: _Solver, ends: _PhaseEnd, t_samples, y0, t_last) -> State:
    """Each sample time's state from the phase that holds it; at or before t = 0 the launch
    state, after the end of the flight the final state."""
    inside = ends.obs_in
    first = jnp.argmax(inside, axis=0)
    pick = jnp.take_along_axis(ends.obs, first[None, :, None], axis=0)[0]
    pick = jnp.where(jnp.any(inside, axis=0)[:, None], pick,
                     jnp.where((t_samples <= 0.0)[:, None], y0, ends.y_end[-1]))
    # A time past the end of the flight has the final state, and so its time.
    t_at = jnp.clip(t_samples, 0.0, t_last)
    return cfg.form.to_state(pick, t_at, cfg.scenario)


def fly(
    design: Design,
    vehicle: Vehicle | None = None,
    scenario: Scenario | None = None,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    max_steps: int = 4096,
    n_save: int = 0,
    n_peak: int = 33,
    t_samples_s=None,
    solver: diffrax.AbstractSolver | None = None,
    adjoint: diffrax.AbstractAdjoint | None = None,
) -> Flight:
    """Fly one design through the six phases of docs/model.md, "Phases and end of flight".

    Pure and jit/vmap/grad compatible: vmap over `design` (or any array field of `vehicle` /
    `scenario`) to fly a batch. Called eagerly it compiles once per static configuration (the
    keywords below, the scenario's equations, the shapes) and not again for new values. Never
    raises on a numerical failure: the result's `status` says what happened (Status), and the
    state is frozen at the failure.

    rtol, atol: step-size controller tolerances (per phase, in normalised time); values of
        the compiled flight, so a new tolerance compiles nothing new.
    max_steps: step limit per phase (static: diffrax sizes its loop by it).
    n_save: dense samples per phase for plots (0: none).
    n_peak: samples per phase, with their rates, for the peak altitude and loads (≥ 3); 0 skips
        them (max_alt_km and the loads are then NaN), which the unlimited design objective
        does: the samples cost its gradient a fifth more.
    t_samples_s: times (s, shape (K,), non-decreasing) at which to return the state
        (`Flight.samples`), from the flight's own solution (the solver's dense output in the
        phase that holds each time), wherever they fall: mid-burn, mid-coast or after the end
        (the final state) or an impact (the frozen state). Differentiable.
    solver: a diffrax solver (default Dopri8).
    adjoint: a diffrax adjoint (default RecursiveCheckpointAdjoint, reverse mode); pass
        diffrax.ForwardMode() for jax.jvp / jacfwd.
    """
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else scenario
    _check_inputs(design, vehicle, scenario, rtol=rtol, atol=atol, max_steps=max_steps,
                  n_peak=n_peak, n_save=n_save)
    _check_samples(t_samples_s)
    design, vehicle, scenario = (leaves_as_arrays(a, numbers_only=True)
                                  for a in (design, vehicle, scenario))
    if t_samples_s is not None:
        t_samples_s = jnp.asarray(t_samples_s, dtype=float)
    # The tolerances travel as values: one compiled flight serves every tolerance (a static
    # float would compile the whole flight again for each).
    rtol, atol = jnp.asarray(rtol, dtype=float), jnp.asarray(atol, dtype=float)
    release_if_crowded()
    return _fly(design, vehicle, scenario, rtol=rtol, atol=atol, max_steps=max_steps,
                n_save=n_save, n_peak=n_peak, t_samples_s=t_samples_s, solver=solver,
                adjoint=adjoint)


@persistent_jit("fly")
def _fly(design, vehicle, scenario, *, rtol, atol, max_steps, n_save, n_peak, t_samples_s,
         solver, adjoint) -> Flight:
    """`fly` after its input checks, compiled once per static configuration (rtol and atol are
    arrays, so not part of it), and kept in the store of traced computations when the cache is
    on (a second process skips the trace). Why jit here:
    called eagerly, the `lax.scan` over the phases is traced with a fresh body each time, so
    every call would compile the flight again (seconds on a laptop); under a caller's jit,
    vmap or grad this is an ordinary nested call."""
    # A stage that burns a motor table carries that motor's propellant.
    vehicle = flown_vehicle(design, vehicle)
    cfg = _make_solver(vehicle, scenario, rtol=rtol, atol=atol, max_steps=max_steps,
                       n_peak=n_peak, n_save=n_save, t_samples_s=t_samples_s, solver=solver,
                       adjoint=adjoint)
    plan = phase_plan(design, vehicle, scenario)
    y0 = cfg.form.initial(scenario.initial_state(vehicle), scenario)
    # A non-finite input (a NaN Isp, an inf drag coefficient) gives NONFINITE at t = 0 with the
    # launch state frozen, in every batch: the solver never sees it, so its step control cannot
    # turn it into a status that depends on the other members of a vmapped batch.
    bad_input = ~_inputs_finite(plan, y0, vehicle, scenario)
    init = (y0, jnp.zeros(()), bad_input,
            jnp.where(bad_input, Status.NONFINITE, Status.OK).astype(jnp.int32))
    thrust = plan.thrust_kN if plan.tables is None else plan.tables
    params = (plan.duration_s, thrust, plan.mdot_kgs, plan.drop_kg)
    guidance = scenario.guidance
    if guidance is not None:
        params = (*params, phase_triggers(guidance))
    controls = None
    if guidance is None or not guidance.steer:
        (_, t_last, _, status), ends = jax.lax.scan(lambda c, p: _phase(cfg, c, p), init,
                                                    params)
    else:
        init = (*init, empty_record(guidance.max_cycles, cfg.scenario.steering))
        params = (*params, steered_windows(guidance))
        (_, t_last, _, status, controls), ends = jax.lax.scan(lambda c, p: _phase(cfg, c, p),
                                                              init, params)

    form = cfg.form
    final = form.to_state(ends.y_end[-1], t_last, scenario)
    trajectory = None
    if n_save:
        trajectory = Trajectory(t_s=ends.dense_t,
                                state=form.to_state(ends.dense, ends.dense_t, scenario),
                                thrust_kN=ends.dense_thrust, q_kPa=ends.dense_loads[..., 0],
                                axial_g=ends.dense_loads[..., 1],
                                steering_deg=ends.dense_loads[..., 2])
    return Flight(
        status=status,
        t_s=t_last,
        final=final,
        orbit=orbit_of(final, scenario.mu_km3_s2),
        phase_end_t_s=ends.t_end,
        phase_end=form.to_state(ends.y_end, ends.t_end, scenario),
        max_alt_km=jnp.max(ends.peak) - R_EARTH_KM,
        num_steps=ends.steps,
        trajectory=trajectory,
        samples=None if cfg.t_samples is None else _samples(cfg, ends, cfg.t_samples, y0,
                                                            t_last),
        loads=_flight_loads(ends),
        controls=controls,
        earth_rotation_rad_s=scenario.earth_rotation_rad_s,
    )



def _inputs_finite(plan, y0, vehicle, scenario):
    """`inputs_finite` of the flight's inputs; a recorded CycleSteering's +inf times mark
    cycles that did not happen, and are no bad input."""
    steering = scenario.steering
    if not isinstance(steering, CycleSteering):
        return inputs_finite(plan, y0, vehicle, scenario)
    plain = eqx.tree_at(lambda s: s.steering, scenario, steering.base,
                        is_leaf=lambda x: x is None)
    return inputs_finite(plan, y0, vehicle, plain) & steering.finite()


def _flight_loads(ends: _PhaseEnd) -> Loads:
    """The flight's peaks from each phase's (NaN without samples)."""
    iq, ia = jnp.argmax(ends.max_q), jnp.argmax(ends.max_axial)
    return Loads(max_q_kPa=ends.max_q[iq], max_q_t_s=ends.max_q_t[iq],
                 max_axial_g=ends.max_axial[ia], max_axial_t_s=ends.max_axial_t[ia])
