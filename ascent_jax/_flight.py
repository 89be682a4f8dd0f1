"""Point-mass gravity-turn flight of a three-stage solid launcher (docs/model.md, "Equations of
motion" and "Phases and end of flight").

One diffeqsolve per phase (burn 1, coast 1, burn 2, coast 2, burn 3, final coast), chained by a
`lax.scan`. Each phase is integrated in normalised time s ∈ [0, 1] with dy/ds = τ f(y), where τ
is the phase's duration. Two reasons:
- a duration (a coast, or a burn time m_p/ṁ) enters only as a factor of the vector field, so
  its gradient is an ordinary parameter gradient, and a zero-length phase is an ordinary solve;
- every phase has the same shape, so one compiled body serves all six.
A prior experiment found that one solve over all phases with `jump_ts` gives switch-time
gradients 1–7 % off; chained per-phase solves match finite differences.
"""

import enum
from typing import ClassVar, Literal

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx
from jaxtyping import Array, ArrayLike, Float, Int

from ._atmosphere import ExponentialAtmosphere
from ._constants import G0_KMS2, MU_KM3_S2, R_EARTH_KM
from ._dynamics import equations_of_motion
from ._orbit import OrbitalElements, orbital_elements
from ._repr import numeric_repr
from ._validation import (
    as_float_array,
    check_batch_shapes,
    check_choice,
    check_count,
    check_range,
    check_shape,
    check_tolerance,
    is_concrete,
)
from ._vehicle import Vehicle

PHASES: tuple[str, ...] = ("burn1", "coast1", "burn2", "coast2", "burn3", "coast_final")
"""Names of the six flight phases, in flight order."""

# Impact is declared 1 mm below the surface, so that the launch state (h = 0 exactly) is not
# itself an event.
_IMPACT_MARGIN_KM = 1e-6


class Status(enum.IntEnum):
    """Outcome of one flight. Batches carry one status per member and never raise."""

    OK = 0
    """Flew to t_final."""
    IMPACT = 1
    """Struck the ground (h < 0 after liftoff); the state is frozen at the impact time."""
    MAX_STEPS = 2
    """A phase hit the solver's step limit; later phases are skipped."""
    NONFINITE = 3
    """A non-finite value appeared in the state."""
    SOLVER_FAILED = 4
    """The ODE solver reported another failure."""


def status_name(status) -> str:
    """Lower-case name of a Status value, e.g. 'ok' or 'impact'."""
    return Status(int(status)).name.lower()


class State(eqx.Module):
    """Point-mass state in the vertical plane. Any leading batch shape.

    x_km: downrange, km. r_km: radius, km. v_kms: speed, km/s.
    gamma_rad: flight-path angle above the local horizontal, rad. m_kg: mass, kg.
    """

    x_km: Float[Array, "..."]
    r_km: Float[Array, "..."]
    v_kms: Float[Array, "..."]
    gamma_rad: Float[Array, "..."]
    m_kg: Float[Array, "..."]

    def __repr__(self) -> str:
        return numeric_repr(self)

    @classmethod
    def from_array(cls, y: Float[Array, "... 5"]) -> "State":
        return cls(y[..., 0], y[..., 1], y[..., 2], y[..., 3], y[..., 4])

    def to_array(self) -> Float[Array, "... 5"]:
        return jnp.stack([self.x_km, self.r_km, self.v_kms, self.gamma_rad, self.m_kg], axis=-1)

    @property
    def altitude_km(self) -> Float[Array, "..."]:
        return self.r_km - R_EARTH_KM


class Design(eqx.Module):
    """The continuous design: motors and coasts. Any leading batch shape.

    isp_s: specific impulse of each stage's motor, s, shape (..., 3).
    mdot_kgs: mass flow of each stage's motor, kg/s, shape (..., 3).
    coast_s: (t_c1, t_c2), the coasts after stage-1 and stage-2 burnout, s, shape (..., 2).
    """

    isp_s: Float[Array, "... 3"]
    mdot_kgs: Float[Array, "... 3"]
    coast_s: Float[Array, "... 2"]

    def __repr__(self) -> str:
        return numeric_repr(self)

    def __init__(self, isp_s: ArrayLike, mdot_kgs: ArrayLike, coast_s: ArrayLike = (0.0, 0.0)):
        self.isp_s = as_float_array("isp_s", isp_s)
        self.mdot_kgs = as_float_array("mdot_kgs", mdot_kgs)
        self.coast_s = as_float_array("coast_s", coast_s)

    def __check_init__(self):
        check_shape("isp_s", self.isp_s, (3,))
        check_shape("mdot_kgs", self.mdot_kgs, (3,))
        check_shape("coast_s", self.coast_s, (2,))
        check_batch_shapes(dict(isp_s=(self.isp_s, 1), mdot_kgs=(self.mdot_kgs, 1),
                                coast_s=(self.coast_s, 1)))
        if not is_concrete(self):
            return
        check_range("isp_s", self.isp_s, 0.0, lo_open=True)
        check_range("mdot_kgs", self.mdot_kgs, 0.0, lo_open=True)
        check_range("coast_s", self.coast_s, 0.0)

    @classmethod
    def from_catalogue(
        cls,
        codes,
        coast1_s: float = 0.0,
        coast2_s: float = 0.0,
        catalogue=None,
    ) -> "Design":
        """The design that flies catalogue motors `codes` (one per stage, e.g. ("1D","2B","3C"))."""
        from ._catalogue import load_catalogue

        catalogue = load_catalogue() if catalogue is None else catalogue
        codes = tuple(codes)
        if len(codes) != 3:
            raise ValueError(f"motors = {list(codes)} has {len(codes)} codes; expected 3 "
                             "(one per stage)")
        motors = []
        for stage, code in enumerate(codes, start=1):
            motor = catalogue[code]
            if motor.stage != stage:
                raise ValueError(f"motors[{stage - 1}] = {code!r} is a stage-{motor.stage} "
                                 f"motor; stage {stage} takes one of "
                                 f"{[m.code for m in catalogue.stage(stage)]}")
            motors.append(motor)
        return cls(
            isp_s=[m.isp_s for m in motors],
            mdot_kgs=[m.mdot_kgs for m in motors],
            coast_s=[coast1_s, coast2_s],
        )


class Scenario(eqx.Module):
    """Launch state and environment (docs/model.md, "Equations of motion" and "Phases and end of
    flight" defaults).

    v0_kms: launch speed, km/s (0.01; the alternative reading is 0.1).
    gamma0_deg: launch flight-path angle, deg (70).
    t_final_s: end of the flight, s (555). If the last burnout comes later, the flight ends there.
    r0_km: launch radius, km (R_E).
    mu_km3_s2: gravitational parameter, km³/s² (docs/model.md, "Units and constants"; 0 switches
    gravity off, for tests).
    atmosphere: a callable h_km -> density kg/m³ (exponential by default).
    density_scale: a factor on the atmosphere's density (1; dispersions and calibration).
    downrange: "flat" (ẋ = V cos γ, the study) or "round" (ẋ = (R_E/r) V cos γ).
    """

    v0_kms: Float[Array, ""] = 0.01
    gamma0_deg: Float[Array, ""] = 70.0
    t_final_s: Float[Array, ""] = 555.0
    r0_km: Float[Array, ""] = R_EARTH_KM
    mu_km3_s2: Float[Array, ""] = MU_KM3_S2
    atmosphere: eqx.Module = ExponentialAtmosphere()
    density_scale: Float[Array, ""] = 1.0
    downrange: Literal["flat", "round"] = eqx.field(static=True, default="flat")

    def __check_init__(self):
        check_choice("downrange", self.downrange, ("flat", "round"))
        if not callable(self.atmosphere):
            raise ValueError(f"atmosphere = {self.atmosphere!r} is not an atmosphere model (a "
                             "callable h_km -> kg/m³, e.g. ExponentialAtmosphere())")
        fields = dict(v0_kms=self.v0_kms, gamma0_deg=self.gamma0_deg, t_final_s=self.t_final_s,
                      r0_km=self.r0_km, mu_km3_s2=self.mu_km3_s2,
                      density_scale=self.density_scale)
        for name, value in fields.items():
            if not is_concrete(value):
                return
            check_range(name, value)  # a number, finite
        check_batch_shapes({name: (value, 0) for name, value in fields.items()})
        check_range("density_scale", self.density_scale, 0.0)
        check_range("v0_kms", self.v0_kms, 0.0, lo_open=True)
        check_range("gamma0_deg", self.gamma0_deg, -90.0, 90.0)
        check_range("t_final_s", self.t_final_s, 0.0)
        check_range("r0_km", self.r0_km, R_EARTH_KM)
        check_range("mu_km3_s2", self.mu_km3_s2, 0.0)

    def initial_state(self, vehicle: Vehicle) -> State:
        gamma0 = jnp.deg2rad(jnp.asarray(self.gamma0_deg, dtype=float))
        return State(
            x_km=jnp.zeros_like(gamma0),
            r_km=jnp.asarray(self.r0_km, dtype=float) + jnp.zeros_like(gamma0),
            v_kms=jnp.asarray(self.v0_kms, dtype=float) + jnp.zeros_like(gamma0),
            gamma_rad=gamma0,
            m_kg=vehicle.liftoff_mass_kg,
        )


class PhasePlan(eqx.Module):
    """Per-phase parameters, each of shape (6,), in the order of PHASES."""

    duration_s: Float[Array, "6"]
    thrust_kN: Float[Array, "6"]
    mdot_kgs: Float[Array, "6"]
    drop_kg: Float[Array, "6"]
    """Mass dropped at the end of the phase (the stage structure, at burnout)."""


def phase_plan(design: Design, vehicle: Vehicle, scenario: Scenario) -> PhasePlan:
    """Durations, thrust, mass flow and dropped mass of the six phases (docs/model.md, "Motor
    catalogue" and "Phases and end of flight")."""
    burn = vehicle.propellant_kg / design.mdot_kgs
    thrust = design.mdot_kgs * G0_KMS2 * design.isp_s
    tc1, tc2 = design.coast_s[0], design.coast_s[1]
    end_of_burn3 = burn[0] + tc1 + burn[1] + tc2 + burn[2]
    # An end time before the last burnout means the flight ends at burnout; the max keeps
    # the final coast's duration non-negative and the gradient of everything else intact.
    final = jnp.maximum(scenario.t_final_s - end_of_burn3, 0.0)
    zero = jnp.zeros(())
    return PhasePlan(
        duration_s=jnp.stack([burn[0], tc1, burn[1], tc2, burn[2], final]),
        thrust_kN=jnp.stack([thrust[0], zero, thrust[1], zero, thrust[2], zero]),
        mdot_kgs=jnp.stack([design.mdot_kgs[0], zero, design.mdot_kgs[1], zero,
                            design.mdot_kgs[2], zero]),
        drop_kg=jnp.stack([vehicle.structure_kg[0], zero, vehicle.structure_kg[1], zero,
                           vehicle.structure_kg[2], zero]),
    )


class Trajectory(eqx.Module):
    """Dense samples of a flight: `n` points per phase, each array of shape (6, n).

    Samples after an impact or failure repeat the last reached state.
    """

    t_s: Float[Array, "6 n"]
    state: State
    thrust_kN: Float[Array, "6 n"]

    def flat(self) -> "Trajectory":
        """The same samples with the phase axis merged into time, shape (6 n,)."""
        return jax.tree_util.tree_map(lambda a: a.reshape(a.shape[:-2] + (-1,)), self)


class Flight(eqx.Module):
    """Result of `fly`. Fields are arrays; a vmapped flight gives a leading batch axis.

    status: a Status value (int).
    t_s: time at the end of the flight (t_final, last burnout, or impact), s.
    final: the state at t_s.
    orbit: orbital elements of `final` (docs/model.md, "Orbit").
    phase_end_t_s: time at the end of each phase, shape (6,), s.
    phase_end: state at the end of each phase, before the structure drop, shape (6,).
        Burnouts of stages 1, 2, 3 are indices 0, 2, 4.
    max_alt_km: peak altitude, km, from `n_peak` samples per phase refined by a parabola.
    num_steps: accepted solver steps in each phase, shape (6,).
    trajectory: dense samples (None unless `n_save > 0`).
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

    _repr_names: ClassVar[dict] = {"status": status_name}

    def __repr__(self) -> str:
        return numeric_repr(self)

    @property
    def ok(self) -> Array:
        return self.status == Status.OK


def _vector_field(s, y, args):
    tau, thrust, mdot, vehicle, scenario = args
    return tau * equations_of_motion(y, thrust, mdot, vehicle, scenario)


def impact_condition(t, y, args, **kwargs):
    """diffrax event condition of a ground impact: the altitude 1 mm below the surface."""
    return y[1] - R_EARTH_KM + _IMPACT_MARGIN_KM


def _peak(r: Float[Array, " n"]) -> Float[Array, ""]:
    """Largest value of equally spaced samples, refined by the parabola through its neighbours."""
    i = jnp.argmax(r)
    n = r.shape[0]
    lo, mid, hi = r[jnp.clip(i - 1, 0, n - 1)], r[i], r[jnp.clip(i + 1, 0, n - 1)]
    interior = (i > 0) & (i < n - 1)
    curvature = lo - 2.0 * mid + hi
    ok = interior & (curvature < 0.0)
    safe_curv = jnp.where(ok, curvature, -1.0)
    delta = jnp.clip((lo - hi) / (2.0 * safe_curv), -1.0, 1.0)
    return jnp.where(ok, mid - 0.25 * (lo - hi) * delta, mid)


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
    `scenario`) to fly a batch. Never raises on a numerical failure: the result's `status` says
    what happened (Status), and the state is frozen at the failure.

    rtol, atol: step-size controller tolerances (per phase, in normalised time).
    max_steps: step limit per phase (static).
    n_save: dense samples per phase for plots (0: none).
    n_peak: samples per phase for the peak altitude (≥ 3); 0 skips it (max_alt_km is then
        NaN), which the design objective does: it saves the dense output in every phase.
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
    solver = diffrax.Dopri8() if solver is None else solver
    adjoint = diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint
    for name, value in (("design", design), ("vehicle", vehicle), ("scenario", scenario)):
        kind = {"design": Design, "vehicle": Vehicle, "scenario": Scenario}[name]
        if not isinstance(value, kind):
            raise ValueError(f"{name} = {type(value).__name__} is not a {kind.__name__}")
    check_tolerance("rtol", rtol)
    check_tolerance("atol", atol)
    check_count("max_steps", max_steps)
    check_count("n_peak", n_peak, 0)
    if 0 < n_peak < 3:
        raise ValueError(f"n_peak = {n_peak} is outside the valid range: 0 (no peak) or an "
                         "integer >= 3")
    check_count("n_save", n_save, 0)

    plan = phase_plan(design, vehicle, scenario)
    term = diffrax.ODETerm(_vector_field)
    controller = diffrax.PIDController(rtol=rtol, atol=atol)
    event = diffrax.Event(impact_condition, root_finder=optx.Newton(rtol=rtol, atol=atol))
    subs = [diffrax.SubSaveAt(t1=True)]
    if n_peak:
        subs.append(diffrax.SubSaveAt(ts=jnp.linspace(0.0, 1.0, n_peak),
                                      fn=lambda t, y, args: y[1]))
    if n_save:
        subs.append(diffrax.SubSaveAt(ts=jnp.linspace(0.0, 1.0, n_save)))
    t_samples = None if t_samples_s is None else jnp.atleast_1d(
        jnp.asarray(t_samples_s, dtype=float))
    y0 = scenario.initial_state(vehicle).to_array()

    def phase(carry, params):
        y, t, stopped, status = carry
        tau, thrust, mdot, drop = params
        # A stopped flight (impact, failure) stays frozen: zero duration, zero derivative.
        tau_eff = jnp.where(stopped, 0.0, tau)
        phase_subs = list(subs)
        if t_samples is not None:
            # The sample times in this phase's normalised time (clipped: the others are
            # taken from the phases that hold them).
            s_obs = jnp.clip((t_samples - t) / jnp.where(tau_eff > 0, tau_eff, 1.0), 0.0, 1.0)
            phase_subs.append(diffrax.SubSaveAt(ts=s_obs))
        sol = diffrax.diffeqsolve(
            term, solver, 0.0, 1.0, None, y,
            args=(tau_eff, thrust, mdot, vehicle, scenario),
            saveat=diffrax.SaveAt(subs=phase_subs), stepsize_controller=controller,
            adjoint=adjoint, event=event, max_steps=max_steps, throw=False,
        )
        # A stopped flight's state is its input, whatever the zero-length solve made of it
        # (with a non-finite input, 0 · NaN).
        y_end = jnp.where(stopped, y, sol.ys[0][-1])
        s_end = sol.ts[0][-1]
        t_end = jnp.where(stopped, t, t + tau_eff * s_end)
        impact = sol.result == diffrax.RESULTS.event_occurred
        steps_out = sol.result == diffrax.RESULTS.max_steps_reached
        other = ~(impact | steps_out | (sol.result == diffrax.RESULTS.successful))
        nonfinite = ~jnp.all(jnp.isfinite(y_end))
        new_status = jnp.select(
            [stopped, nonfinite, steps_out, other, impact],
            [status, Status.NONFINITE, Status.MAX_STEPS, Status.SOLVER_FAILED, Status.IMPACT],
            Status.OK,
        )
        stopped_now = stopped | (new_status != Status.OK)
        # The structure is dropped at burnout; never after an impact or failure.
        dropped = y_end.at[4].add(-jnp.where(stopped_now, 0.0, drop))
        if n_peak:
            r_samples = jnp.where(jnp.isfinite(sol.ys[1]), sol.ys[1], y_end[1])
            peak = _peak(r_samples)
        else:
            peak = jnp.full((), jnp.nan)
        out = dict(y_end=y_end, t_end=t_end, peak=peak, steps=sol.stats["num_accepted_steps"])
        if t_samples is not None:
            obs = sol.ys[-1]
            # After an impact inside this phase the solver saved nothing: the frozen state.
            out["obs"] = jnp.where(jnp.all(jnp.isfinite(obs), axis=-1, keepdims=True), obs,
                                   y_end)
            out["obs_in"] = (t_samples > t) & (t_samples <= t_end)
        if n_save:
            dense = sol.ys[2 if n_peak else 1]
            dense = jnp.where(jnp.isfinite(dense), dense, y_end)
            out["dense"] = dense
            out["dense_t"] = t + tau_eff * jnp.minimum(jnp.linspace(0.0, 1.0, n_save), s_end)
            burning = (jnp.linspace(0.0, 1.0, n_save) <= s_end) & (tau_eff > 0)
            out["dense_thrust"] = jnp.where(burning, thrust, 0.0)
        return (dropped, t_end, stopped_now, new_status.astype(jnp.int32)), out

    # A non-finite input (a NaN Isp, an inf drag coefficient) gives NONFINITE at t = 0 with the
    # launch state frozen, in every batch: the solver never sees it, so its step control cannot
    # turn it into a status that depends on the other members of a vmapped batch.
    bad_input = ~inputs_finite(plan, y0, vehicle, scenario)
    init = (y0, jnp.zeros(()), bad_input,
            jnp.where(bad_input, Status.NONFINITE, Status.OK).astype(jnp.int32))
    params = (plan.duration_s, plan.thrust_kN, plan.mdot_kgs, plan.drop_kg)
    (_, t_last, _, status), out = jax.lax.scan(phase, init, params)

    final = State.from_array(out["y_end"][-1])
    samples = None
    if t_samples is not None:
        # Each time from the phase that holds it; at or before t = 0 the launch state, after
        # the end of the flight the final state.
        inside = out["obs_in"]
        first = jnp.argmax(inside, axis=0)
        pick = jnp.take_along_axis(out["obs"], first[None, :, None], axis=0)[0]
        pick = jnp.where(jnp.any(inside, axis=0)[:, None], pick,
                         jnp.where((t_samples <= 0.0)[:, None], y0, out["y_end"][-1]))
        samples = State.from_array(pick)
    trajectory = None
    if n_save:
        trajectory = Trajectory(
            t_s=out["dense_t"],
            state=State.from_array(out["dense"]),
            thrust_kN=out["dense_thrust"],
        )
    return Flight(
        status=status,
        t_s=t_last,
        final=final,
        orbit=orbital_elements(final.r_km, final.v_kms, final.gamma_rad, scenario.mu_km3_s2),
        phase_end_t_s=out["t_end"],
        phase_end=State.from_array(out["y_end"]),
        max_alt_km=jnp.max(out["peak"]) - R_EARTH_KM,
        num_steps=out["steps"],
        trajectory=trajectory,
        samples=samples,
    )


def inputs_finite(*trees) -> Array:
    """True when every inexact array leaf of `trees` is finite (per member under vmap)."""
    ok = jnp.array(True)
    for leaf in jax.tree_util.tree_leaves(trees):
        if isinstance(leaf, float) or (hasattr(leaf, "dtype")
                                       and jnp.issubdtype(leaf.dtype, jnp.inexact)):
            ok = ok & jnp.all(jnp.isfinite(leaf))
    return ok


def liftoff_thrust_to_weight(design: Design, vehicle: Vehicle) -> Float[Array, "..."]:
    """Stage-1 thrust over liftoff weight (dimensionless); below 1 the vehicle cannot rise."""
    thrust = design.mdot_kgs[..., 0] * G0_KMS2 * design.isp_s[..., 0]
    return thrust / (vehicle.liftoff_mass_kg * MU_KM3_S2 / R_EARTH_KM**2)


__all__ = [
    "PHASES",
    "Design",
    "Flight",
    "PhasePlan",
    "Scenario",
    "State",
    "Status",
    "Trajectory",
    "fly",
    "liftoff_thrust_to_weight",
    "phase_plan",
    "status_name",
]
