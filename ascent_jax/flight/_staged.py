"""Flight of a staged vehicle (docs/model.md, "Planet and staged vehicles"): the inertial
equations of a `Planet`, one diffeqsolve per phase of its `StagedPlan`, chained by a
`lax.scan` (one compiled body for every phase), in normalised time s ∈ [0, 1] with
dy/ds = τ f(y), so that a phase's duration is an ordinary parameter of its vector field.

The thrust points where the `Attitude` says (pitch and heading in the local frame, knots per
phase), or, without one, along the air-relative velocity (a gravity turn, which needs a launch
speed). The solver steps onto every knot, where the interpolated attitude has a kink.
"""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Array, Float, Int

from .._util import check_range, is_concrete, numeric_repr
from ..model import (
    EARTH,
    Attitude,
    ClassicalElements,
    LaunchSite,
    Planet,
    StagedVehicle,
    Status,
    air_velocity,
    ambient_pressure_Pa,
    attitude_angles_rad,
    check_field,
    classical_elements,
    inertial_equations_of_motion,
    inertial_loads,
    solve_status,
    thrust_direction,
)
from ..model.motors import mdot_at, thrust_at
from ._forms import IMPACT_MARGIN_KM
from ._peaks import hermite_argmax
from ._staged_plan import staged_plan

__all__ = ["StagedDesign", "StagedDeviation", "StagedFlight", "StagedLoads", "fly_staged"]


class StagedDesign(eqx.Module):
    """What a design varies in a staged flight: `free`, the coasts and free cutoffs in the
    order of `StagedPlan.names` (s; None: the vehicle's own), the `attitude` (None: thrust
    along the air-relative velocity) and the `payload_kg` (None: the vehicle's own)."""

    free: Float[Array, "..."] | None = None
    attitude: Attitude | None = None
    payload_kg: Float[Array, ""] | None = None


class StagedDeviation(eqx.Module):
    """How one flown vehicle differs from its nominal data (a dispersion's draw), as values:
    one compiled flight serves every draw.

    isp_scale: (S,) a factor on each stage's specific impulse at its mass flow, so on the
        vacuum thrust of every engine of the stage (its boosters' and a motor table's included;
        a motor's pressure loss p_a A_e is the air's, not scaled); None: 1.
    structure_kg: (S,) kg added to each stage's structure; it is dropped with the stage (the
        last stage's rides to the end); None: 0.
    drag_coefficient: the flown C_D; None: the vehicle's.
    """

    isp_scale: Float[Array, " n_stages"] | None = None
    structure_kg: Float[Array, " n_stages"] | None = None
    drag_coefficient: Float[Array, ""] | None = None

    def check(self, n_stages: int, batch: tuple[int, ...] = ()) -> None:
        """Refuse a deviation of the wrong shape (`batch` + (S,)) or, where concrete, outside
        its domain."""
        for name in ("isp_scale", "structure_kg"):
            value = getattr(self, name)
            if value is not None and np.shape(value) != (*batch, n_stages):
                raise ValueError(f"deviation.{name} has shape {np.shape(value)}; the vehicle "
                                 f"has {n_stages} stages, give one value per stage"
                                 + (f" and member ({(*batch, n_stages)})" if batch else ""))
        if self.isp_scale is not None:
            check_range("deviation.isp_scale", self.isp_scale, 0.0, lo_open=True)
        if self.structure_kg is not None:
            check_range("deviation.structure_kg", self.structure_kg)
        if self.drag_coefficient is not None and is_concrete(self.drag_coefficient):
            check_field("drag_coefficient", self.drag_coefficient, "deviation.drag_coefficient")


class _Aero(eqx.Module):
    """The flown drag data (the vehicle's reference area, a C_D that may be a value)."""

    reference_area_m2: Float[Array, ""]
    drag_coefficient: Float[Array, ""]


class StagedLoads(eqx.Module):
    """The loads' peaks of each phase of a staged flight (docs/model.md, "Loads of a staged
    vehicle"): q_kPa (P,) the dynamic pressure ½ ρ V_rel², q_t_s (P,) when (s); axial_g (P,)
    the axial load (T u·v̂_rel − D)/m in g0, axial_t_s (P,) when."""

    q_kPa: Float[Array, "... n_phases"]
    q_t_s: Float[Array, "... n_phases"]
    axial_g: Float[Array, "... n_phases"]
    axial_t_s: Float[Array, "... n_phases"]

    @property
    def max_q_kPa(self):
        return jnp.max(self.q_kPa, axis=-1)

    @property
    def max_q_t_s(self):
        return _at_peak(self.q_kPa, self.q_t_s)

    @property
    def max_axial_g(self):
        return jnp.max(self.axial_g, axis=-1)

    @property
    def max_axial_t_s(self):
        return _at_peak(self.axial_g, self.axial_t_s)

    def __repr__(self) -> str:
        return numeric_repr(self)


def _at_peak(values, times):
    """The time (..,) of the largest of each row of `values` (..., P)."""
    i = jnp.argmax(values, axis=-1)[..., None]
    return jnp.take_along_axis(times, i, axis=-1)[..., 0]


class StagedFlight(eqx.Module):
    """A staged flight's result.

    t_s: (P + 1,) the phase boundaries as flown, s (after an impact, status IMPACT, the later
    phases have no duration). y_end: (P, 7) each phase's end state (r km, v km/s, m kg) before
    the mass dropped there. y_final: (7,) the end of the flight. status: a
    `Status`. elements: the final state's `ClassicalElements`. t_samples, y_samples,
    direction_samples: (P, n) times, states and unit thrust directions at n points uniform in
    each phase (both ends included), when asked for (n_save > 0), else None. loads: the
    `StagedLoads`, when asked for (n_peak ≥ 2), else None.
    """

    t_s: Float[Array, "..."]
    y_end: Float[Array, "n_phases 7"]
    y_final: Float[Array, "7"]
    status: Int[Array, ""]
    elements: ClassicalElements
    t_samples: Float[Array, "n_phases n"] | None = None
    y_samples: Float[Array, "n_phases n 7"] | None = None
    direction_samples: Float[Array, "n_phases n 3"] | None = None
    loads: StagedLoads | None = None

    @property
    def final_mass_kg(self):
        return self.y_final[6]

    def __repr__(self) -> str:
        return numeric_repr(self)


def _direction(y, s, pitch_row, heading_row, planet, gravity_turn: bool):
    if gravity_turn:
        v_rel = air_velocity(y[0:3], y[3:6], planet.rotation_rad_s)
        return v_rel / jnp.sqrt(jnp.sum(v_rel * v_rel))
    pitch, heading = attitude_angles_rad(pitch_row, heading_row, s)
    return thrust_direction(pitch, heading, y[0:3])


def _thrust_and_flow(s, y, args):
    """(thrust kN, mass flow kg/s) of a phase at normalised time s: its constant engines and
    its stage's motor table at the table's own time since ignition, less the pressure thrust of
    the ambient air (docs/model.md, "Motors in flight"), times a dispersion's Isp factor."""
    tau, thrust, mdot, _, _, planet, _, _, motor, factor = args
    if motor is None:
        return (thrust if factor is None else factor * thrust), mdot
    table, offset = motor
    t = offset + tau * s
    h = jnp.sqrt(jnp.sum(y[0:3] * y[0:3])) - planet.radius_km
    delivered = thrust_at(table, t, ambient_pressure_Pa(planet.atmosphere, h))
    mdot = mdot + mdot_at(table, t)
    if factor is None:
        return thrust + 1e-3 * delivered, mdot
    # An Isp factor scales the exhaust's momentum, the vacuum thrust; the ambient air's
    # pressure on the exit stays what it is.
    vacuum = thrust_at(table, t)
    return factor * (thrust + 1e-3 * vacuum) - 1e-3 * (vacuum - delivered), mdot


def _vector_field(s, y, args):
    tau, _, _, pitch_row, heading_row, planet, vehicle, gravity_turn, _, _ = args
    u = _direction(y, s, pitch_row, heading_row, planet, gravity_turn)
    thrust, mdot = _thrust_and_flow(s, y, args)
    return tau * inertial_equations_of_motion(y, thrust, mdot, u, planet, vehicle)


def _below_ground(t, y, args, **kwargs):
    """The impact event's condition: positive above the ground, km (the study's margin)."""
    planet = args[5]
    return jnp.sqrt(jnp.sum(y[0:3] * y[0:3])) - (planet.radius_km - IMPACT_MARGIN_KM)


def _load_samples(s, y, args):
    """(2, 2): q (kPa) and the axial load (g0) at normalised time s, and their rates d/ds
    along the solution (forward mode along the vector field, so the attitude's and a motor
    table's own motion count), for `sampled_peak`."""
    _, _, _, pitch_row, heading_row, planet, vehicle, gravity_turn, _, _ = args

    def values(s_, y_):
        u = _direction(y_, s_, pitch_row, heading_row, planet, gravity_turn)
        thrust, _ = _thrust_and_flow(s_, y_, args)
        return jnp.stack(inertial_loads(y_, thrust, u, planet, vehicle))

    dy = _vector_field(s, y, args)
    v, rates = jax.jvp(values, (s, y), (jnp.ones_like(s), dy))
    return jnp.stack([v, rates], axis=-1)


class _Solve(eqx.Module):
    planet: Planet
    vehicle: StagedVehicle | _Aero
    rtol: Float[Array, ""]
    atol: Float[Array, ""]
    n_knots: int = eqx.field(static=True)
    n_save: int = eqx.field(static=True)
    n_peak: int = eqx.field(static=True)
    max_steps: int = eqx.field(static=True)
    gravity_turn: bool = eqx.field(static=True)
    ground: bool = eqx.field(static=True, default=True)
    adjoint: diffrax.AbstractAdjoint = diffrax.RecursiveCheckpointAdjoint()

    def _step_ts(self, tau, motor):
        """The normalised times a step must land on, where the vector field has a kink: the
        attitude's knots and a motor table's (the times outside the phase clipped to its
        ends)."""
        knots = [] if self.gravity_turn else [jnp.linspace(0.0, 1.0, self.n_knots)]
        if motor is not None:
            table, offset = motor
            knots.append(jnp.clip((table.t_s - offset) / jnp.where(tau > 0, tau, 1.0), 0.0,
                                  1.0))
        return jnp.sort(jnp.concatenate(knots)) if knots else None

    def phase(self, carry, row):
        """One phase from `carry` = (state, still flying). After an impact the later phases
        have no duration: the state stays where the vehicle struck, nothing is dropped."""
        y, alive = carry
        tau, thrust, mdot, drop, pitch_row, heading_row, motor, factor = row
        tau = jnp.where(alive, tau, 0.0)
        controller = diffrax.ClipStepSizeController(
            diffrax.PIDController(rtol=self.rtol, atol=self.atol),
            step_ts=self._step_ts(tau, motor))
        subs = [diffrax.SubSaveAt(t1=True)]
        if self.n_save:
            subs.append(diffrax.SubSaveAt(ts=jnp.linspace(0.0, 1.0, self.n_save)))
        if self.n_peak:
            s_peak = self._peak_ts(tau, motor)
            subs.append(diffrax.SubSaveAt(ts=s_peak, fn=_load_samples))
        args = (tau, thrust, mdot, pitch_row, heading_row, self.planet, self.vehicle,
                self.gravity_turn, motor, factor)
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(_vector_field), diffrax.Dopri8(), 0.0, 1.0, None, y, args=args,
            saveat=diffrax.SaveAt(subs=subs), stepsize_controller=controller,
            event=(diffrax.Event(_below_ground, root_finder=optx.Newton(rtol=1e-12, atol=1e-12))
                   if self.ground else None),
            adjoint=self.adjoint, max_steps=self.max_steps, throw=False)
        y_end = sol.ys[0][-1]
        status = solve_status(sol.result, y_end)
        samples = ()
        if self.n_save:
            ys = sol.ys[1]
            s = jnp.linspace(0.0, 1.0, self.n_save)
            dirs = jax.vmap(lambda yy, ss: _direction(yy, ss, pitch_row, heading_row,
                                                      self.planet, self.gravity_turn))(ys, s)
            samples = (ys, dirs)
        peaks = ()
        if self.n_peak:
            peaks = _peaks(s_peak, sol.ys[-1])
        flying = alive & (status != Status.IMPACT)
        y_next = y_end.at[6].add(-jnp.where(flying, drop, 0.0))
        flown_s = tau * sol.ts[0][-1]
        return (y_next, flying), (y_end, status, samples, peaks, tau, flown_s)

    def _peak_ts(self, tau, motor):
        """The normalised times of the loads' samples: n_peak uniform ones and every knot
        (`_step_ts`), where the thrust and the attitude kink."""
        uniform = jnp.linspace(0.0, 1.0, self.n_peak)
        knots = self._step_ts(tau, motor)
        return uniform if knots is None else jnp.sort(jnp.concatenate([uniform, knots]))


def _peaks(s, saved):
    """Each load's peak in a phase and where (normalised time), from its samples at times s.
    q is C¹ (the thrust and its direction are continuous): the largest of the cubic Hermite
    pieces between neighbouring samples. The axial load follows the thrust, which kinks at a
    motor table's knots and the attitude's, where a Hermite piece would overshoot: the largest
    sample, every knot and the phase's end (a burnout, where it peaks) among them."""
    ok = jnp.isfinite(saved[:, 0, 0]) & jnp.isfinite(saved[:, 0, 1])
    q = jnp.where(ok, saved[:, 0, 0], -jnp.inf)
    rate = jnp.where(ok, saved[:, 0, 1], 0.0)
    h = jnp.diff(s)
    piece, theta = hermite_argmax(jnp.where(ok, q, 0.0)[:-1], jnp.where(ok, q, 0.0)[1:],
                                  rate[:-1] * h, rate[1:] * h)
    piece = jnp.where(ok[:-1] & ok[1:], piece, jnp.maximum(q[:-1], q[1:]))
    theta = jnp.where(ok[:-1] & ok[1:], theta, jnp.where(q[1:] > q[:-1], 1.0, 0.0))
    i = jnp.argmax(piece)
    axial = jnp.where(jnp.isfinite(saved[:, 1, 0]), saved[:, 1, 0], -jnp.inf)
    j = jnp.argmax(axial)
    return (piece[i], s[i] + theta[i] * h[i]), (axial[j], s[j])


def _attitude_rows(attitude, site, n_p: int):
    """(pitch, heading) knot rows (P, K) deg of the attitude; zeros for a gravity turn, which
    needs a launch speed."""
    if attitude is None:
        if is_concrete(site.v0_kms) and not np.all(np.asarray(site.v0_kms) > 0):
            raise ValueError("site.v0_kms = 0 with no attitude: a gravity turn thrusts along the "
                             "air-relative velocity, which needs a launch speed > 0; give an "
                             "Attitude or a launch speed")
        return jnp.zeros((n_p, 2)), jnp.zeros((n_p, 2))
    if attitude.pitch_deg.shape[0] != n_p:
        raise ValueError(f"attitude has {attitude.pitch_deg.shape[0]} phases of knots but "
                         f"the vehicle flies {n_p} phases; give one row per phase")
    return attitude.pitch_deg, attitude.heading_deg


def _structure_drops(plan, n_stages: int) -> np.ndarray:
    """(P, S): 1 where phase p ends with the drop of stage k's structure (its last burn phase,
    for every stage but the last, which rides to the end)."""
    out = np.zeros((plan.n_phases, n_stages))
    for k in range(1, n_stages):
        last = max(p for p in range(plan.n_phases) if plan.stage[p] == k and not plan.coast[p])
        out[last, k - 1] = 1.0
    return out


def _deviate(plan, vehicle, deviation):
    """(each phase's thrust factor or None, the drag data flown, the liftoff mass kg) of the
    vehicle under `deviation`."""
    factor = None
    if deviation.isp_scale is not None:
        factor = jnp.asarray(deviation.isp_scale, dtype=float)[np.asarray(plan.stage) - 1]
    flown = vehicle
    if deviation.drag_coefficient is not None:
        flown = _Aero(jnp.asarray(vehicle.reference_area_m2, dtype=float),
                      jnp.asarray(deviation.drag_coefficient, dtype=float))
    liftoff = plan.liftoff_mass_kg
    if deviation.structure_kg is not None:
        liftoff = liftoff + jnp.sum(jnp.asarray(deviation.structure_kg, dtype=float))
    return factor, flown, liftoff


def fly_staged(
    vehicle: StagedVehicle,
    design: StagedDesign | None = None,
    *,
    site: LaunchSite | None = None,
    planet: Planet = EARTH,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    n_save: int = 0,
    n_peak: int = 0,
    max_steps: int = 16384,
    adjoint: diffrax.AbstractAdjoint | None = None,
    deviation: StagedDeviation | None = None,
    ground: bool = True,
) -> StagedFlight:
    """Fly `vehicle` (a StagedVehicle; its plan is built here) with a `StagedDesign` from
    `site` on `planet`; differentiable with respect to every array of the design, site and
    planet. rtol and atol are the solver's tolerances (values: every tolerance runs the same
    program). n_save > 0 also samples each phase at n_save points; n_peak ≥ 2 finds the loads'
    peaks (`StagedFlight.loads`) from n_peak samples a phase. A failed phase sets the
    status; later phases still run from its (frozen) state but do not clear it. `deviation`
    flies the vehicle as a dispersion drew it (None: as given). ground=False flies on through
    the planet instead of ending at the ground (an optimiser's iterates may pass below it on
    their way; the event costs about a sixth of a flight's time)."""
    if not isinstance(vehicle, StagedVehicle):
        raise ValueError(f"vehicle = {type(vehicle).__name__} is not a StagedVehicle")
    if isinstance(n_peak, bool) or not isinstance(n_peak, int) or n_peak < 0 or n_peak == 1:
        raise ValueError(f"n_peak = {n_peak!r} is outside the valid range: 0 (no loads) or "
                         "[2, inf)")
    design = StagedDesign() if design is None else design
    site = LaunchSite() if site is None else site
    adjoint = diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint
    plan = staged_plan(vehicle)
    free = plan.x_nominal if design.free is None else design.free
    check_range("design.free", free)  # a concrete value: finite (tracers pass)
    attitude = design.attitude
    pitch, heading = _attitude_rows(attitude, site, plan.n_phases)
    tau = plan.durations_s(free)
    drops = plan.drops_kg(free)
    # The last phase ends the flight: its end state is the final one, nothing dropped.
    drops = drops.at[-1].set(0.0)
    deviation = StagedDeviation() if deviation is None else deviation
    deviation.check(vehicle.n_stages)
    factor, flown, liftoff = _deviate(plan, vehicle, deviation)
    if deviation.structure_kg is not None:
        drops = drops + jnp.asarray(_structure_drops(plan, vehicle.n_stages)) @ jnp.asarray(
            deviation.structure_kg, dtype=float)
    solve = _Solve(planet=planet, vehicle=flown, rtol=jnp.asarray(rtol, dtype=float),
                   atol=jnp.asarray(atol, dtype=float), n_knots=int(pitch.shape[1]),
                   n_save=int(n_save), n_peak=int(n_peak), max_steps=int(max_steps),
                   gravity_turn=attitude is None, ground=bool(ground), adjoint=adjoint)
    # The payload rides to the end: a change of it shifts every mass by the same amount.
    extra = 0.0 if design.payload_kg is None else design.payload_kg - vehicle.payload_kg
    if design.payload_kg is not None:
        check_field("payload_kg", design.payload_kg, "design.payload_kg")
    y0 = site.initial_state(planet, liftoff + extra)
    motor = (None if plan.tables is None
             else (plan.tables, jnp.asarray(plan.table_offset_s)))
    rows = (tau, jnp.asarray(plan.thrust_kN), jnp.asarray(plan.mdot_kgs), drops, pitch, heading,
            motor, factor)
    _, (y_end, statuses, samples, peaks, tau, flown_s) = jax.lax.scan(
        lambda carry, row: solve.phase(carry, row), (y0, jnp.array(True)), rows)
    failed = statuses != Status.OK
    status = jnp.where(jnp.any(failed), statuses[jnp.argmax(failed)], Status.OK)
    t_s = jnp.concatenate([jnp.zeros(1), jnp.cumsum(flown_s)])
    extra = {}
    if n_save:
        s = jnp.linspace(0.0, 1.0, n_save)
        extra = dict(t_samples=t_s[:-1, None] + tau[:, None] * s[None, :], y_samples=samples[0],
                     direction_samples=samples[1])
    if n_peak:
        (q, q_at), (axial, axial_at) = peaks
        extra["loads"] = StagedLoads(q_kPa=q, q_t_s=t_s[:-1] + tau * q_at, axial_g=axial,
                                     axial_t_s=t_s[:-1] + tau * axial_at)
    y_last = y_end[-1]
    return StagedFlight(t_s=t_s, y_end=y_end, y_final=y_last, status=status.astype(jnp.int32),
                        elements=classical_elements(y_last[0:3], y_last[3:6], planet.mu_km3_s2),
                        **extra)
