"""The batched flight kernel: adaptive Dopri8 steps through the six phases of one flight.

One member is one flight. It carries its own phase index, position in the phase, step size and
status, so that a vmapped `while_loop` over many members runs them in lockstep while each one
follows its own adaptive step sequence. Why not `jax.vmap(fly)`: a vmapped while-loop costs
(iterations of the slowest member) × (batch), and `fly` chains six solves, so it pays the sum of
the per-phase maxima; one loop over all phases pays only the maximum of the per-flight totals,
and `_batched_loop` cuts even that to about the typical total (straggler rounds). The Runge–Kutta
stages are unrolled in Python rather than run in an inner loop, which matters on CPU.

The state is integrated in the coordinates of the scenario's kernel form (`_forms`): polar
velocity components on a non-rotating Earth, Cartesian 3-D on a rotating one, in each phase's
normalised time s ∈ [0, 1] with dy/ds = τ f(y), exactly as `fly` does. The semantics are
`fly`'s:

- *impact*: the altitude falling below −1 mm ends the flight with status IMPACT. A step that
  crosses that level is not taken; the crossing is located by re-stepping from the last state
  below which nothing crossed, with step sizes from the cubic Hermite root of r(s) (regula falsi
  on the integrator's own solution), to |Δr| ≤ 1e-9 km;
- *frozen states*: after an impact, a step limit or a non-finite state, every later phase ends
  where the flight stopped, at the time it stopped, and no structure is dropped;
- *late burnout*: the phase plan (`phase_plan`) already gives the final coast zero length when
  the last burnout comes after t_final.
"""

import dataclasses

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .._util import hermite
from ..flight import (
    IMPACT_RADIUS_KM,
    N_PHASES,
    PHASE_STAGE,
    PhasePlan,
    cycle_end,
    cycle_start,
    drop_structure,
    empty_record,
    entry_duration,
    hermite_argmax,
    hermite_max,
    phase_triggers,
    record_cycle,
    steered_windows,
)
from ..model import (
    G0_KMS2,
    R_EARTH_KM,
    CycleSteering,
    Status,
    ambient_pressure_Pa,
    burn_command,
    dynamic_pressure_of_density_kPa,
    trigger_margin,
)
from ._forms import KernelForm
from ._window import KernelMotors, last_knot

# Dormand–Prince 8(7), the tableau of `fly`'s default solver, taken from diffrax.
_TAB = diffrax.Dopri8.tableau
_A = tuple(tuple(float(v) for v in row) for row in _TAB.a_lower)
_B = tuple(float(v) for v in _TAB.b_sol)
_BE = tuple(float(v) for v in _TAB.b_error)
_C = (0.0, *(float(v) for v in _TAB.c))  # stage nodes, the first stage at the step's start
_N_STAGES = 13  # b_sol and b_error vanish on the 14th (FSAL) stage, so it is never computed

# The impact is located to this distance from that level, km (1 µm).
_IMPACT_TOL_KM = 1e-9
# An ignition trigger is located to this time from its margin's zero (|g| ≤ it · |ġ|), s.
_TRIGGER_TOL_S = 1e-11
_STAGE_OF = np.asarray(PHASE_STAGE, np.int32)  # past the last phase: the last stage

_GUESS = 0.01
H_MAX_FIRST = 0.1  # largest first step of a phase, in normalised phase time
_H_MIN = 1e-14  # below this a member whose trial steps stay non-finite is NONFINITE

# Rounds run a multiple of this many members: a group smaller than a vector register, or with
# a ragged tail, makes XLA emit scalar code that rounds differently, and a member's adaptive
# steps would then depend on the size of its batch.
LANES = 8


def _combine(y, h, coeffs, ks):
    out = []
    for i in range(len(ks[0])):
        acc = None
        for c, k in zip(coeffs, ks, strict=False):
            if c != 0.0:
                term = c * k[i]
                acc = term if acc is None else acc + term
        out.append(h * acc if y is None else y[i] + h * acc)
    return tuple(out)


def _rk_step(form: KernelForm, y, h, tau, thrust, mdot, vehicle, scenario, first, rtol, atol,
             t_at=None, window=None, s=None, use_window=None, steering=None):
    """One Dopri8 step of dy/ds = τ f(y) from y: (y_new, error, h).

    The step size is h (normalised time), except on the first step of a phase (`first`), where
    it is at most Hairer's starting guess 0.01·|y|/|f(y)| (scaled norms, from the first stage,
    which needs no h). Why: the step controller can only trust an error estimate from a step
    in the asymptotic regime, and a first step many times the liftoff transient's time scale
    (V0/a ≈ 0.15 s) passes the test with an error 30× beyond the tolerance.

    t_at(c) is the time (s) at stage node c of the step, for the steering program `steering`
    (None: none; a steered member's `_Commanded` also scales the thrust by its cos ψ). window:
    the phase's motor-table `Window` (None: constant thrust and mdot), evaluated at the stage's
    normalised time s + c h and the ambient pressure at its altitude, where `use_window` (else
    the constants).
    """

    def f(z, c, h=h):
        delta = None if t_at is None else steering.angle_rad(t_at(c, h))
        push, flow = thrust, mdot
        if window is not None:
            p_amb = ambient_pressure_Pa(scenario.atmosphere, form.radius(z) - R_EARTH_KM)
            f_table, m_table = window.values(s + c * h, p_amb)
            push = jnp.where(use_window, f_table, thrust)
            flow = jnp.where(use_window, m_table, mdot)
        if isinstance(steering, _Commanded):
            push = push * steering.thrust_factor(t_at(c, h))
        return tuple(tau * d for d in form.rhs(z, push, flow, vehicle, scenario, delta))

    ks = [f(y, 0.0)]
    y_va = form.speed_angle(y, scenario)
    d0 = _scaled_rms(y_va, y_va, y_va, rtol, atol)
    d1 = _scaled_rms(y_va, y_va, form.as_speed_angle(y, ks[0], scenario), rtol, atol)
    guess = _GUESS * d0 / jnp.where(d1 > 0, d1, 1.0)
    h = jnp.where(first, jnp.minimum(h, jnp.where(d1 > 0, guess, h)), h)
    for row, c in zip(_A[: _N_STAGES - 1], _C[1:_N_STAGES], strict=True):
        ks.append(f(_combine(y, h, row, ks), c, h))
    return _combine(y, h, _B, ks), _combine(None, h, _BE, ks), h


def _hermite_crossing(r0, r1, d0, d1, level):
    """θ ∈ (0, 1) where the cubic Hermite (values r0 > level > r1, slopes d0, d1) meets
    `level`: regula falsi start, then Newton steps kept inside the bracket."""
    theta = jnp.clip((r0 - level) / jnp.where(r0 == r1, 1.0, r0 - r1), 0.0, 1.0)
    for _ in range(2):
        t2 = theta * theta
        val = hermite(r0, r1, d0, d1, theta) - level
        slope = ((6 * t2 - 6 * theta) * r0 + (3 * t2 - 4 * theta + 1) * d0
                 + (-6 * t2 + 6 * theta) * r1 + (3 * t2 - 2 * theta) * d1)
        step = val / jnp.where(slope == 0, -1.0, slope)
        theta = jnp.clip(theta - step, 0.0, 1.0)
    return jnp.clip(theta, 1e-6, 1.0 - 1e-6)


# --------------------------------------------------------------------------------------------
# One member


def _pick(values, p):
    """values[p] for a per-member index p, as a one-hot sum (XLA's vmapped gathers are slow on
    CPU; this fuses with the surrounding arithmetic)."""
    ids = jnp.arange(values.shape[-1], dtype=jnp.int32)
    return jnp.sum(jnp.where(ids == p, values, 0.0), axis=-1)


def _pick_int(values, p):
    """`_pick` of an integer array (0 past its end)."""
    ids = jnp.arange(values.shape[-1], dtype=jnp.int32)
    return jnp.sum(jnp.where(ids == p, values, 0), axis=-1).astype(jnp.int32)


class Member(eqx.Module):
    """The loop state of one flight in the batched kernel (a vmapped batch of them is the carry
    of the kernel's while-loops).

    y: the state in the kernel form's coordinates (`KernelForm`), a tuple of scalars: polar
        (x, r, v_r, v_t, m, θ) or Cartesian (x, r⃗, v⃗, m) (km, km/s, kg, rad).
    s: position in the current phase, normalised to [0, 1]. h: the next step size,
        normalised. first: the next step is the first of its phase (Hairer's guess caps it).
        phase: the current phase index. stop_phase: the member ends (OK) where it would enter
        this phase or a later one (N_PHASES: at the end of the flight); it then holds the
        state, time (t_start), step h and duration tau of the phase it finished, from which
        `init_member` continues it exactly.
    t_start: time at the start of the current phase, s. ends, ends_t: the state (6, size), in
        the same coordinates, and time (6,) at the end of each phase so far. peak_r: the peak
        radius so far, km.
    iterations: step attempts so far. steps: accepted steps per phase (6,). status: a Status
        code, RUNNING while integrated.
    locating: an impact is being located; bracket_h, bracket_r, bracket_vr: the step, radius
        and radial speed of the trial step that crossed the impact level (relative to y).
    plan: the flight's PhasePlan (without motor tables: those are the batch's `KernelMotors`,
        outside the loop state). tau, thrust, mdot: the current phase's duration s, thrust kN
        and mass flow kg/s (a table phase's averages, unused in its steps). knot, knot0: the
        current knot of a table phase, and each phase's first (6,) (None without tables).
        table_phase: the current phase burns a table. stage: its stage index (0, 1, 2). row:
        the member's row in the batch's tables. vehicle, scenario: the member's own.
    air: (ρ, dρ/dt, V_rel, thrust- and drag-free dV_rel/dt) at y (`KernelForm.air`), for the
        loads. max_q, max_q_t, max_axial, max_axial_t: the peak dynamic pressure (kPa) and
        axial acceleration (g0) so far, and their times (s).
    """

    y: tuple
    s: Array
    h: Array
    first: Array
    phase: Array
    stop_phase: Array
    t_start: Array
    ends: Array
    ends_t: Array
    peak_r: Array
    iterations: Array
    steps: Array
    status: Array
    locating: Array
    bracket_h: Array
    bracket_r: Array
    bracket_vr: Array
    plan: PhasePlan
    tau: Array
    thrust: Array
    mdot: Array
    knot: Array
    knot0: Array | None
    table_phase: Array
    stage: Array
    row: Array
    vehicle: eqx.Module
    scenario: eqx.Module
    air: tuple
    max_q: Array
    max_q_t: Array
    max_axial: Array
    max_axial_t: Array
    firing: Array | None = None
    """A guided member's ignition trigger is being located (None unguided); trig_h, trig_g,
    trig_gd: the step, the trigger's margin and its rate at the trial step that crossed zero."""
    trig_h: Array | None = None
    trig_g: Array | None = None
    trig_gd: Array | None = None
    program: CycleSteering | None = None
    """A steered member's record of its commands so far (`CycleSteering` without its base: the
    scenario's steering holds outside the windows); None unsteered. awaiting: the member waits
    for the law's command before its next step (at a steered burn's ignition and at each
    cycle's start). cycle: the index of that command within the burn. cycle_end: where the
    current cycle ends, in the phase's normalised time (1: burnout). prev: (angle deg,
    rate deg/s, cos ψ, t_k s) of the last command. seg_iter: step attempts at the last
    command; the first rounds after a command count `first_cap` from there."""
    awaiting: Array | None = None
    cycle: Array | None = None
    cycle_end: Array | None = None
    prev: tuple | None = None
    seg_iter: Array | None = None

    def replace(self, **changes) -> "Member":
        return dataclasses.replace(self, **changes)


LOAD_KEYS = ("max_q", "max_q_t", "max_axial", "max_axial_t")
"""The loads a member follows, in `Loads`' order: the peak dynamic pressure (kPa) and axial
acceleration (g0), each with its time (s); `Start.loads0` and `member_outputs` use them."""


class Start(eqx.Module):
    """Where the kernel starts one flight (`init_member`); a chunk's starts carry a leading
    member axis on every field.

    y0: the state at t0, as the flight form's array, any structure of earlier phases already
        dropped; or in the kernel form's coordinates where kernel_y0 (a member that stopped at
        its stop_phase: a round trip through the flight form would round it).
    t0: s. p0: the phase it starts. ends, ends_t: the (6, size) flight-form phase-end states
        and (6,) times known before p0 (the rest are overwritten). peak_r: the peak radius so
        far, km. status0: RUNNING, or a final status for a member that must not be integrated
        (its state is frozen at y0, t0). loads0: the `LOAD_KEYS` of the phases before p0 (−inf
        and 0 at liftoff).
    stop_phase: the member ends (OK) where it would enter this phase (None: N_PHASES, the
        flight's end). h0, tau0, iterations0: to continue a member that stopped, its step and
        the duration of the phase it finished (the first step of p0 is carried over from them,
        as in one run), and its step attempts so far (None: a fresh start).
    """

    y0: Array
    t0: Array
    p0: Array
    ends: Array
    ends_t: Array
    peak_r: Array
    status0: Array
    loads0: tuple
    stop_phase: Array | None = None
    h0: Array | None = None
    tau0: Array | None = None
    iterations0: Array | None = None
    kernel_y0: Array | None = None


def _given(value, default):
    return default if value is None else value


def init_member(form: KernelForm, start: Start, plan: PhasePlan, vehicle, scenario,
                motors: KernelMotors | None = None) -> Member:
    """Loop state of one flight from its `Start`. plan: the flight's phase plan. motors: this
    flight's motor tables (not batched), or None when every stage has constant thrust."""
    # The kernel keeps phase ends in its own form, like its state.
    ends = jnp.stack(form.to_kernel(jnp.asarray(start.ends, dtype=float)), axis=-1)
    zero = jnp.zeros(())
    plan = dataclasses.replace(plan, tables=None)
    knot0 = None if motors is None else motors.entry_knots()
    no = jnp.array(False)
    kernel_y0 = jnp.asarray(_given(start.kernel_y0, False))
    y0 = jnp.asarray(start.y0, dtype=float)
    y = tuple(jnp.where(kernel_y0, a, b) for a, b in
              zip((y0[..., i] for i in range(form.size)), form.to_kernel(y0), strict=True))
    c = Member(
        y=y, s=zero, h=jnp.asarray(_given(start.h0, H_MAX_FIRST), dtype=float),
        first=jnp.array(True), phase=jnp.asarray(start.p0, jnp.int32),
        stop_phase=jnp.asarray(_given(start.stop_phase, N_PHASES), jnp.int32),
        t_start=jnp.asarray(start.t0, dtype=float), ends=ends, ends_t=start.ends_t,
        peak_r=jnp.asarray(start.peak_r, dtype=float),
        iterations=jnp.asarray(_given(start.iterations0, 0), jnp.int32),
        steps=jnp.zeros(N_PHASES, jnp.int32), status=jnp.asarray(start.status0, jnp.int32),
        locating=jnp.array(False), bracket_h=zero, bracket_r=zero, bracket_vr=zero, plan=plan,
        tau=jnp.asarray(_given(start.tau0, 0.0), dtype=float), thrust=zero, mdot=zero,
        knot=jnp.zeros((), jnp.int32), knot0=knot0, table_phase=no,
        stage=jnp.zeros((), jnp.int32), row=jnp.zeros((), jnp.int32), vehicle=vehicle,
        scenario=scenario, air=form.air(y, scenario),
        **{k: jnp.asarray(v, float) for k, v in zip(LOAD_KEYS, start.loads0, strict=True)},
    )
    if scenario.guidance is not None:
        c = c.replace(firing=no, trig_h=zero, trig_g=zero, trig_gd=zero)
    if _steers(scenario):
        int0, one = jnp.zeros((), jnp.int32), jnp.ones(())
        c = c.replace(program=empty_record(scenario.guidance.max_cycles, None), awaiting=no,
                      cycle=int0, cycle_end=one, prev=(zero, zero, one, zero), seg_iter=int0)
    c = _freeze(c, c.status != Status.RUNNING, c.y, c.t_start)
    # Enter the first phase that has a length (phases of zero length end where they start).
    c = _enter(form, c, c.phase - 1, c.y, c.t_start, member_active(c), motors)
    # The loads at the start, with the thrust of the phase it enters (an ignition's jump).
    win = _window(c, motors)
    q, _, ax, _ = _loads_at(form, c, c.air, c.y[form.mass_index], c.t_start,
                            _push(form, c, win, c.y, c.s))
    # A member that goes on from a stop has not taken this look in one run: there the next
    # accepted step's peak includes its start (a member held at its step limit never does).
    run = member_active(c) & ~kernel_y0
    higher_q, higher_ax = run & (q > c.max_q), run & (ax > c.max_axial)
    return c.replace(max_q=jnp.where(higher_q, q, c.max_q),
                     max_q_t=jnp.where(higher_q, c.t_start, c.max_q_t),
                     max_axial=jnp.where(higher_ax, ax, c.max_axial),
                     max_axial_t=jnp.where(higher_ax, c.t_start, c.max_axial_t))


def _steers(scenario) -> bool:
    """The scenario's guidance steers burns in cycles (a static property)."""
    return scenario.guidance is not None and bool(scenario.guidance.steer)


class _Commanded(eqx.Module):
    """A steered member's steering within one step: in a steered burn the command of the
    current cycle, δ(t) = angle + rate (t − t_k) with cos ψ of the thrust in the plane, else
    the open-loop `base` (None: δ = 0). It is the value of the member's `CycleSteering` record
    at every time of the step (steps end on cycle starts; tested against `fly`, which flies
    the record), read from the last command instead of searched in the record at each stage.
    """

    base: eqx.Module | None
    inside: Array
    angle_deg: Array
    rate_deg_s: Array
    in_plane: Array
    t_k: Array

    def angle_rad(self, t_s):
        base = jnp.zeros(()) if self.base is None else self.base.angle_rad(t_s)
        return jnp.where(self.inside,
                         jnp.deg2rad(self.angle_deg + self.rate_deg_s * (t_s - self.t_k)), base)

    def rate_rad_s(self, t_s):
        base = jnp.zeros(()) if self.base is None else self.base.rate_rad_s(t_s)
        return jnp.where(self.inside, jnp.deg2rad(self.rate_deg_s), base)

    def thrust_factor(self, t_s):
        return jnp.where(self.inside, self.in_plane, 1.0)


def _steering(c: Member):
    """The steering the member flies: the scenario's, or for a steered member its current
    command over the scenario's (`_Commanded`)."""
    if c.program is None:
        return c.scenario.steering
    return _Commanded(c.scenario.steering, _steered_window(c, c.phase) >= 0, *c.prev)


def _steered_window(c: Member, phase):
    """The record's window (0: stage 2, 1: stage 3) of a phase the guidance steers, −1 for any
    other (and past the last phase)."""
    windows = steered_windows(c.scenario.guidance) + 1
    return _pick_int(windows, phase) - 1


def _window(c: Member, motors: KernelMotors | None):
    """The current stage's Window of the motor tables from the member's knot (None: every
    stage has constant thrust; in a phase that burns none, a window that is not used)."""
    if motors is None:
        return None
    return motors.window(c.row, c.stage, c.knot, c.tau, c.s)


def _push(form: KernelForm, c: Member, win, y, s):
    """(thrust kN, its rate kN/s, mass flow kg/s) at state y and normalised time s of the
    current phase: its constants, or its table's values in the step's window."""
    if win is None:
        return c.thrust, 0.0, c.mdot
    r, rdot = form.radius(y), form.radial_rate(y)
    p, p_rate = jax.jvp(lambda h: ambient_pressure_Pa(c.scenario.atmosphere, h),
                        (r - R_EARTH_KM,), (rdot,))
    thrust, rate, mdot = win.rates(s, p, p_rate, c.tau)
    use = c.table_phase
    return (jnp.where(use, thrust, c.thrust), jnp.where(use, rate, 0.0),
            jnp.where(use, mdot, c.mdot))


def _loads_at(form: KernelForm, c: Member, air, m, t, push):
    """(q kPa, dq/dt, axial g0, d(axial)/dt) at a state of the current phase with `air`
    (`KernelForm.air`), mass m (kg), time t (s) and `push` = (thrust kN, its rate kN/s, mass
    flow kg/s) (`_push`)."""
    rho, rho_dot, v, g_along = air
    thrust, thrust_rate, mdot = push
    area, cd = c.vehicle.reference_area_m2, c.vehicle.drag_coefficient
    q = dynamic_pressure_of_density_kPa(rho, v)
    drag = q * area * cd
    steering = _steering(c)
    if steering is None:
        along, turn = thrust, thrust_rate
    else:
        delta = steering.angle_rad(t)
        if isinstance(steering, _Commanded):
            # The part of the thrust in the plane (cos ψ holds within a cycle).
            thrust = thrust * steering.thrust_factor(t)
        along = thrust * jnp.cos(delta)
        turn = -thrust * jnp.sin(delta) * steering.rate_rad_s(t)
        if not isinstance(thrust_rate, float):  # a table's thrust changes in time
            turn = turn + thrust_rate * jnp.cos(delta)
    inv_m = 1.0 / m
    a_along = (along - drag) * inv_m
    q_dot = 0.5e3 * rho_dot * v * v + 1e3 * rho * v * (a_along + g_along)
    # The mass falls at ṁ: d(F/m)/dt = Ḟ/m + F ṁ/m².
    axial_dot = (turn - q_dot * area * cd + a_along * mdot) * inv_m
    return q, q_dot, a_along / G0_KMS2, axial_dot / G0_KMS2


def _durations(form: KernelForm, c: Member, y, t):
    """The duration of each phase were it entered at (y, t), s (6,): the plan's, or for a guided
    flight its triggers' (`flight.entry_duration`)."""
    if c.scenario.guidance is None:
        return c.plan.duration_s
    return entry_duration(c.plan.duration_s, phase_triggers(c.scenario.guidance),
                          form.radial_horizontal(y), t, c.scenario)


def _margin(form: KernelForm, c: Member, y):
    """(g, ġ): the current phase's trigger margin at y and its rate along the flight (units of
    `model.trigger_margin` and per s; g = 1 in a phase without a trigger)."""
    triggers = phase_triggers(c.scenario.guidance)
    code, value = _pick_int(triggers.code, c.phase), _pick(triggers.value, c.phase)

    def g(z):
        return trigger_margin(code, value, *form.radial_horizontal(z), c.scenario.mu_km3_s2)

    rate = form.rhs(y, c.thrust, c.mdot, c.vehicle, c.scenario)
    return jax.jvp(g, (y,), (rate,))


def _first_step(c: Member, p_new, durations):
    """Upper bound of the first step of phase p_new, normalised: the last physical step carried
    over (a short burn after a long coast is then one step), at most H_MAX_FIRST of the phase.
    `_rk_step` lowers it further to Hairer's starting guess."""
    tau_new = _pick(durations, p_new)
    carried = c.h * c.tau / jnp.where(tau_new > 0, tau_new, 1.0)
    # At liftoff there is no previous step (tau = 0): Hairer's guess alone.
    return jnp.where(c.tau > 0, jnp.clip(carried, 1e-12, H_MAX_FIRST), H_MAX_FIRST)


def member_active(c: Member):
    return c.status == Status.RUNNING


def _freeze(c: Member, stop, y, t) -> Member:
    """Where `stop`: phases from the current one on end at (y, t), and the state is y."""
    later = (jnp.arange(N_PHASES, dtype=jnp.int32) >= c.phase) & stop
    ends = jnp.where(later[:, None], jnp.stack(y)[None, :], c.ends)
    ends_t = jnp.where(later, t, c.ends_t)
    return c.replace(ends=ends, ends_t=ends_t,
                     y=tuple(jnp.where(stop, a, b) for a, b in zip(y, c.y, strict=True)))


def _enter(form: KernelForm, c: Member, p_done, y, t, go,
           motors: KernelMotors | None) -> Member:
    """Where `go`: the flight is at (y, t) after phase `p_done` (structure dropped). Enter the
    next phase with a length; the zero-length phases in between end at (y, t). After the last
    phase, or where the next is at or past `stop_phase`, the member is OK and keeps the step
    and duration of the phase it finished. A phase that burns a table starts at its entry
    knot."""
    ids = jnp.arange(N_PHASES, dtype=jnp.int32)
    durations = _durations(form, c, y, t)
    ahead = (ids > p_done) & (durations > 0.0)
    p_new = jnp.where(jnp.any(ahead), jnp.argmax(ahead).astype(jnp.int32), N_PHASES)
    skipped = ((ids > p_done) & (ids < p_new) & go)
    ends = jnp.where(skipped[:, None], jnp.stack(y)[None, :], c.ends)
    ends_t = jnp.where(skipped, t, c.ends_t)
    stop = go & (p_new >= c.stop_phase)
    status = jnp.where(stop, Status.OK, c.status).astype(jnp.int32)
    c = c.replace(y=tuple(jnp.where(go, a, b) for a, b in zip(y, c.y, strict=True)),
                  t_start=jnp.where(go, t, c.t_start))
    go = go & ~stop

    def sel(new, old):
        return jnp.where(go, new, old)

    if c.program is not None:
        # A steered burn waits at its ignition for its first command.
        c = c.replace(awaiting=sel(_steered_window(c, p_new) >= 0, c.awaiting),
                      cycle=sel(0, c.cycle).astype(jnp.int32), cycle_end=sel(1.0, c.cycle_end))
    if motors is not None:
        c = c.replace(knot=sel(_pick_int(c.knot0, p_new), c.knot),
                      table_phase=sel(jnp.any((ids == p_new) & motors.phase_mask()),
                                      c.table_phase),
                      stage=sel(jnp.asarray(_STAGE_OF)[jnp.minimum(p_new, N_PHASES - 1)], c.stage))
    return c.replace(ends=ends, ends_t=ends_t, status=status, phase=sel(p_new, c.phase),
                     s=sel(0.0, c.s), h=sel(_first_step(c, p_new, durations), c.h),
                     first=go | c.first, tau=sel(_pick(durations, p_new), c.tau),
                     thrust=sel(_pick(c.plan.thrust_kN, p_new), c.thrust),
                     mdot=sel(_pick(c.plan.mdot_kgs, p_new), c.mdot))


def _scaled_rms(y, y_new, d, rtol, atol):
    """RMS of d (in (x, r, V, γ, m)) over atol + rtol·max(|y|, |y_new|), as `fly`'s step-size
    controller scales its error; y, y_new are (x, r, V, γ, m) tuples. (Divided, not multiplied
    by reciprocals: XLA then rounded the norm differently on one device and on two.)"""
    sq = [(e / (atol + rtol * jnp.maximum(jnp.abs(a), jnp.abs(b)))) ** 2
          for e, a, b in zip(d, y, y_new, strict=True)]
    return jnp.sqrt((sq[0] + sq[1] + sq[2] + sq[3] + sq[4]) / 5.0)


def _error_norm(form: KernelForm, y, y_new, err, scenario, rtol, atol):
    """The step's error estimate as `fly`'s controller measures it: in the variables
    (x, r, V, γ, m). Why not in velocity components directly: at liftoff V is 0.01 km/s, so an
    absolute tolerance on the components would allow 1e-6 rad of error in the direction of
    flight, which the gravity turn then amplifies; `fly` holds γ to atol itself."""
    return _scaled_rms(form.speed_angle(y, scenario), form.speed_angle(y_new, scenario),
                       form.as_speed_angle(y_new, err, scenario), rtol, atol)


def _step(c: Member, form: KernelForm, rtol, atol, motors: KernelMotors | None = None) -> Member:
    """One step attempt of one member (a no-op once the member is done)."""
    active = member_active(c)
    y, s, ta = c.y, c.s, c.tau
    loc = c.locating
    r, vr = form.radius(y), form.radial_rate(y)
    h_loc = _hermite_crossing(r, c.bracket_r, c.bracket_h * ta * vr,
                              c.bracket_h * ta * c.bracket_vr, IMPACT_RADIUS_KM) * c.bracket_h
    win = _window(c, motors)
    # A table phase's step ends at its window's end at the latest (`_window`).
    reach = 1.0 if win is None else jnp.where(c.table_phase, jnp.minimum(win.end, 1.0), 1.0)
    steered = c.program is not None
    if steered:
        # A guidance cycle's step ends at the cycle's end at the latest, where the next command
        # takes over.
        reach = jnp.minimum(reach, c.cycle_end)
    h = jnp.minimum(c.h, reach - s)
    guided = c.scenario.guidance is not None
    fire = jnp.array(False)
    if guided:
        # Locating an ignition trigger: the same re-stepping as an impact's, on its margin.
        fire = c.firing
        g0, gd0 = _margin(form, c, y)
        h_fire = _hermite_crossing(g0, c.trig_g, c.trig_h * ta * gd0,
                                   c.trig_h * ta * c.trig_gd, 0.0) * c.trig_h
        h = jnp.where(fire, h_fire, h)
    h = jnp.where(loc, h_loc, h)
    steering = _steering(c)
    t_at = None if steering is None else (lambda node, hh: c.t_start + ta * (s + node * hh))
    y_new, err, h = _rk_step(form, y, h, ta, c.thrust, c.mdot, c.vehicle, c.scenario,
                             c.first & ~loc & ~fire, rtol, atol, t_at, win, s, c.table_phase,
                             steering)
    r_new, vr_new = form.radius(y_new), form.radial_rate(y_new)

    err_norm = _error_norm(form, y, y_new, err, c.scenario, rtol, atol)
    finite = jnp.all(jnp.isfinite(jnp.stack(y_new))) & jnp.isfinite(err_norm)
    # While locating an impact or a trigger the steps are shorter than one already accepted.
    ok = active & finite & ((err_norm <= 1.0) | loc | fire)
    crossed = ok & (r_new < IMPACT_RADIUS_KM)
    hit = ok & loc & ((jnp.abs(r_new - IMPACT_RADIUS_KM) <= _IMPACT_TOL_KM)
                      | (crossed & (h <= _H_MIN)))
    # The ground comes first: a trigger crossed on the way to an impact is not an ignition.
    fired = trig_hi = jnp.array(False)
    if guided:
        g1, gd1 = _margin(form, c, y_new)
        trig_crossed = ok & ~loc & ~crossed & (g1 <= 0.0)
        fired = ok & fire & ~crossed & ((jnp.abs(g1) <= _TRIGGER_TOL_S * jnp.abs(gd1))
                                        | (trig_crossed & (h <= _H_MIN)))
        trig_hi = trig_crossed & ~fired
    # An ordinary accepted step (or an advance while locating)
    take = ok & ~crossed & ~hit & ~trig_hi

    # I-controller, as diffrax's PIDController with its defaults for Dopri8 (error order 9,
    # safety 0.9; a kept step never shrinks the next one, a rejected one shrinks it by ≥ 0.9).
    factor = jnp.clip(0.9 * jnp.where(err_norm > 0, err_norm, 1e-10) ** (-1.0 / 9.0),
                      jnp.where(ok, 1.0, 0.2), jnp.where(ok, 10.0, 0.9))
    h_next = jnp.where(finite, h * factor, 0.25 * h)

    seg_peak = hermite_max(r, r_new, h * ta * vr, h * ta * vr_new)
    moved = take | hit
    peak = jnp.where(moved, jnp.maximum(c.peak_r, seg_peak), c.peak_r)
    c = _track_loads(c, form, win, y, y_new, s, h, moved)
    phase_ids = jnp.arange(N_PHASES, dtype=jnp.int32)
    steps = c.steps + ((phase_ids == c.phase) & moved).astype(jnp.int32)
    # The bracket of a crossing: its upper end is the crossing trial, relative to the base.
    new_hi = crossed & ~hit
    h_hi = jnp.where(new_hi, h, jnp.where(take & loc, c.bracket_h - h, c.bracket_h))
    y_acc = tuple(jnp.where(moved, a, b) for a, b in zip(y_new, y, strict=True))
    s_new = s + h
    if win is not None or steered:
        # A step to the window's end lands on its knot exactly, so that the knot is passed (and
        # one to a cycle's end on it, where the next command starts).
        s_new = jnp.where(~loc & ~fire & (h >= reach - s), reach, s_new)
    s_acc = jnp.where(moved, s_new, s)
    locating = (loc | crossed) & ~hit
    firing = (fire | trig_hi) & ~fired & ~locating
    if guided:
        c = c.replace(firing=firing,
                      trig_h=jnp.where(trig_hi, h, jnp.where(take & fire, c.trig_h - h,
                                                             c.trig_h)),
                      trig_g=jnp.where(trig_hi, g1, c.trig_g),
                      trig_gd=jnp.where(trig_hi, gd1, c.trig_gd))
    controlled = take & ~loc & ~fire
    c = c.replace(y=y_acc, s=s_acc, h=jnp.where(controlled, h_next, jnp.where(ok, c.h, h_next)),
                  peak_r=peak, steps=steps, locating=locating, bracket_h=h_hi,
                  first=c.first & ~ok, bracket_r=jnp.where(new_hi, r_new, c.bracket_r),
                  bracket_vr=jnp.where(new_hi, vr_new, c.bracket_vr),
                  iterations=c.iterations + active.astype(jnp.int32))
    if win is not None:
        last = last_knot(motors.tables)
        c = c.replace(knot=jnp.where(moved & c.table_phase,
                                     jnp.minimum(win.advance(c.knot, s_acc), last), c.knot))

    # An impact, or trial steps that stay non-finite down to a vanishing step: stop here.
    bad = active & ~finite & (h_next < _H_MIN)
    c = _freeze(c, hit | bad, y_acc, c.t_start + ta * s_acc)
    status = jnp.where(hit, Status.IMPACT, jnp.where(bad, Status.NONFINITE, c.status))
    c = c.replace(status=status.astype(jnp.int32))

    # The end of the phase (or an ignition's trigger): record it, drop the stage's structure,
    # enter the next phase.
    done = (take & ~locating & ~firing & (s_acc >= 1.0 - 1e-12)) | (fired & ~locating)
    ids = jnp.arange(N_PHASES, dtype=jnp.int32)
    t_end = c.t_start + (jnp.where(fired, ta * s_acc, ta) if guided else ta)
    at_p = (ids == c.phase) & done
    c = c.replace(ends=jnp.where(at_p[:, None], jnp.stack(y_acc)[None, :], c.ends),
                  ends_t=jnp.where(at_p, t_end, c.ends_t))
    if steered:
        # A cycle's end inside the burn: the next step waits for the next command.
        c = c.replace(awaiting=c.awaiting | (controlled & ~locating & ~firing & ~done
                                             & (c.cycle_end < 1.0) & (s_acc >= c.cycle_end)))
    k = form.mass_index
    y_drop = (y_acc[:k] + (drop_structure(y_acc[k], _pick(c.plan.drop_kg, c.phase), True),)
              + y_acc[k + 1:])
    return _enter(form, c, c.phase, y_drop, t_end, done, motors)


def _track_loads(c: Member, form: KernelForm, win, y, y_new, s, h, moved) -> Member:
    """The peaks of q and the axial load over the step y → y_new (where `moved`), from the cubic
    Hermite of each through the values and rates at both ends (`win`: the step's Window)."""
    air_new = form.air(y_new, c.scenario)
    k, dt = form.mass_index, c.tau * h
    t0 = c.t_start + c.tau * s
    q0, qd0, a0, ad0 = _loads_at(form, c, c.air, y[k], t0, _push(form, c, win, y, s))
    q1, qd1, a1, ad1 = _loads_at(form, c, air_new, y_new[k], t0 + dt,
                                 _push(form, c, win, y_new, s + h))
    seg_q, th_q = hermite_argmax(q0, q1, dt * qd0, dt * qd1)
    seg_a, th_a = hermite_argmax(a0, a1, dt * ad0, dt * ad1)
    up_q = moved & (seg_q > c.max_q)
    up_a = moved & (seg_a > c.max_axial)
    return c.replace(
        air=tuple(jnp.where(moved, a, b) for a, b in zip(air_new, c.air, strict=True)),
        max_q=jnp.where(up_q, seg_q, c.max_q), max_q_t=jnp.where(up_q, t0 + th_q * dt, c.max_q_t),
        max_axial=jnp.where(up_a, seg_a, c.max_axial),
        max_axial_t=jnp.where(up_a, t0 + th_a * dt, c.max_axial_t))


def run_member(c: Member, form: KernelForm, cap, *, rtol, atol,
               motors: KernelMotors | None = None) -> Member:
    """Step one member until it is done, has made `cap` step attempts in all, or (steered)
    waits for a command (`motors`: the batch's motor tables)."""
    return jax.lax.while_loop(lambda c: member_pending(c) & (c.iterations < cap),
                              lambda c: _step(c, form, rtol, atol, motors), c)


def member_pending(c: Member):
    """The member is to be stepped: running, and not waiting for a guidance command."""
    return member_active(c) if c.awaiting is None else member_active(c) & ~c.awaiting


def _command(c: Member, final: bool) -> Member:
    """The law's command for a member waiting at the start of a cycle of its steered burn
    (`final`: stage 3's, which aims at the orbit; else stage 2's), written into its record, as
    `fly` commands it (`flight._cycles`)."""
    guidance = c.scenario.guidance
    k, t_k = c.cycle, c.t_start + c.tau * c.s
    start = cycle_start(k, t_k, c.prev, c.scenario.steering)
    # The kernel's polar state (x, r, v_r, v_t, m, θ) is the law's, less θ.
    command = burn_command(c.y[:5], t_k, start, c.tau * (1.0 - c.s), c.thrust, c.mdot,
                           c.vehicle, c.scenario, (guidance.ra_aim_km, guidance.rp_aim_km),
                           final=final)
    program = record_cycle(c.program, jnp.asarray(1 if final else 0, jnp.int32), k, True, t_k,
                           command, c.t_start + c.tau)
    return c.replace(program=program, awaiting=jnp.array(False), cycle=k + 1,
                     cycle_end=cycle_end(k, c.tau, guidance.cycle_s, guidance.max_cycles, True),
                     prev=(*command, t_k), seg_iter=c.iterations)


def _member_where(mask, new: Member, old: Member) -> Member:
    """Per member (leading axis), `new` where mask, else `old`."""
    def pick(a, b):
        return jnp.where(mask.reshape(mask.shape + (1,) * (a.ndim - 1)), a, b)

    return jax.tree_util.tree_map(pick, new, old)


def _commands(carry: Member, m) -> Member:
    """Every waiting member's command, m members at a time. Each block runs the law of stage 2
    and that of stage 3 only where one of its members waits for it (a scalar `cond`, so that a
    block pays for the law it needs: stage 3's predicts the coast to t_final as well)."""
    n = carry.s.shape[0]

    def block(b, carry):
        lo = jnp.minimum(b * m, n - m)
        sub = jax.tree_util.tree_map(lambda a: jax.lax.dynamic_slice_in_dim(a, lo, m), carry)
        waiting = sub.awaiting & jax.vmap(member_active)(sub)
        final = jax.vmap(lambda c: _steered_window(c, c.phase) == 1)(sub)
        for flag, mask in ((True, waiting & final), (False, waiting & ~final)):
            sub = jax.lax.cond(
                jnp.any(mask),
                lambda x, flag=flag, mask=mask: _member_where(
                    mask, jax.vmap(lambda c: _command(c, flag))(x), x),
                lambda x: x, sub)
        moving = jax.tree_util.tree_map(
            lambda a, part: jax.lax.dynamic_update_slice_in_dim(a, part, lo, 0), _moving(carry),
            _moving(sub))
        return _with_fixed(moving, carry)

    return jax.lax.fori_loop(0, -(-n // m), block, carry)


def stop_at_cap(c: Member, max_steps) -> Member:
    """A member still running after `max_steps` attempts becomes MAX_STEPS, frozen where it is."""
    stop = member_active(c) & (c.iterations >= max_steps)
    c = _freeze(c, stop, c.y, c.t_start + c.tau * c.s)
    return c.replace(status=jnp.where(stop, Status.MAX_STEPS, c.status).astype(jnp.int32))


def member_outputs(c: Member, form: KernelForm):
    """The flight of one finished member: ends (6, size) in the flight form's coordinates,
    their times (6,), the peak radius (km), the status, accepted steps per phase and step
    attempts; and what `init_member` needs to continue a member that stopped at its
    stop_phase: its kernel-form state y (size,), time t, step h and phase duration tau."""
    ends = form.from_kernel(tuple(c.ends[:, i] for i in range(form.size)))
    out = dict(ends=ends, ends_t=c.ends_t, peak_r=c.peak_r, status=c.status,
               steps=c.steps, iterations=c.iterations, y=jnp.stack(c.y), t=c.t_start, h=c.h,
               tau=c.tau, **{k: getattr(c, k) for k in LOAD_KEYS})
    if c.program is not None:
        out["controls"] = c.program
    return out


# --------------------------------------------------------------------------------------------
# A batch of members


def _lanes(m, n):
    """m rounded up to a multiple of LANES, at most n (itself a multiple of LANES)."""
    return min(n, max(LANES, -(-m // LANES) * LANES))


LAW_GROUP = 8192
"""Most members whose guidance commands are computed together: the law's loops are long
enough that wide vectors pay (in groups of 256 it cost 1.5× as much per member as in 8,192)."""

GROUP = 256
"""Most members stepped together in the first rounds. Why a cap: every step of a group reads
and writes each of its intermediate values once per member, so a group whose intermediates
outgrow the CPU's caches runs from memory; 256 members is what measured best."""

_FIXED = ("plan", "vehicle", "scenario", "knot0", "row", "stop_phase")
"""Member fields that a step never changes."""


def _moving(c: Member) -> Member:
    """The member without what a step never changes (`_FIXED`): for a grain's tables that is
    most of the state, and it need not be written back."""
    return c.replace(**{name: None for name in _FIXED})


def _with_fixed(moving: Member, carry: Member) -> Member:
    return moving.replace(**{name: getattr(carry, name) for name in _FIXED})


def _first_rounds(carry, run, m):
    """Every member once, m at a time in order: blocks of the batch, no search for the members
    still to fly (in the first rounds that is all of them). The last block ends at the batch's
    end and may overlap the one before: a member it runs again has used its attempts or is
    done, so it does not move."""
    n = carry.s.shape[0]

    def block(b, carry):
        lo = jnp.minimum(b * m, n - m)
        sub = run(jax.tree_util.tree_map(lambda a: jax.lax.dynamic_slice_in_dim(a, lo, m),
                                         carry))
        moving = jax.tree_util.tree_map(
            lambda a, part: jax.lax.dynamic_update_slice_in_dim(a, part, lo, 0), _moving(carry),
            _moving(sub))
        return _with_fixed(moving, carry)

    return jax.lax.fori_loop(0, -(-n // m), block, carry)


def _late_rounds(carry, run, m, eligible):
    """The members still `eligible`, m at a time, until none is."""

    def body(carry):
        # The eligible members first (they are returned as is if fewer than m remain).
        idx = jnp.argsort(~eligible(carry), stable=True)[:m]
        sub = run(jax.tree_util.tree_map(lambda a: a[idx], carry))
        moving = jax.tree_util.tree_map(lambda a, b: a.at[idx].set(b), _moving(carry),
                                        _moving(sub))
        return _with_fixed(moving, carry)

    return jax.lax.while_loop(lambda c: jnp.any(eligible(c)), body, carry)


def run_batch(carry, form: KernelForm, *, first_cap, max_steps, straggler_div, rtol, atol,
              motors: KernelMotors | None = None):
    """Run a batch of member states to completion in rounds.

    A vmapped while-loop costs (iterations of the slowest member) × (batch). So the batch runs
    in rounds: first every member, in groups of `batch // straggler_div` (at most `GROUP`),
    each allowed `first_cap` step attempts (enough for most); then the few still flying, in
    rounds a quarter that size, allowed up to `max_steps`. Stragglers so run together instead
    of holding up everyone. Each member's arithmetic is the same whichever round it runs in:
    the rounds change the time, not the result.
    """
    n = carry.s.shape[0]
    if motors is not None and motors.batched:
        carry = carry.replace(row=jnp.arange(n, dtype=jnp.int32))
    m_fresh = _lanes(min(n // straggler_div, GROUP), n)
    m_late = _lanes(m_fresh // 4, n)

    steered = carry.program is not None

    def runner(cap, since_command=False):
        def run(c):
            limit = jnp.minimum(c.seg_iter + cap, max_steps) if since_command else cap
            return run_member(c, form, limit, rtol=rtol, atol=atol, motors=motors)

        return jax.vmap(run)

    def pending(c):
        return jax.vmap(member_pending)(c) & (c.iterations < max_steps)

    def rounds(carry):
        carry = _first_rounds(carry, runner(first_cap, steered), m_fresh)
        return _late_rounds(carry, runner(max_steps), m_late, pending)

    if steered:
        # Guidance cycles: the waiting members get their commands (none in the first pass),
        # then every member flies on to its next cycle's start or its end; as many passes as
        # any member has cycles, plus one. (One loop, so that the step compiles once per round
        # kind.)
        def waiting(c):
            return jnp.any(c.awaiting & jax.vmap(member_active)(c))

        _, carry = jax.lax.while_loop(
            lambda state: (state[0] == 0) | waiting(state[1]),
            lambda state: (state[0] + 1, rounds(_commands(state[1], _lanes(LAW_GROUP, n)))),
            (jnp.zeros((), jnp.int32), carry))
    else:
        carry = rounds(carry)
    carry = jax.vmap(lambda c: stop_at_cap(c, max_steps))(carry)
    return jax.vmap(lambda c: member_outputs(c, form))(carry)
