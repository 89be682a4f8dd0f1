"""The design objective: the terminal orbit's distance from a target orbit (docs/model.md,
"Design").

The terminal orbit's distance from the target, as a residual vector in km:

    ρ = (r̂a − ra*, rp − rp*),   r̂a = 2â − rp,   â = a*(2 − a*/a) = a* (2 + 2a*ε/μ),

and, for a target with an inclination i*, a third component ra* (i − i*) (the plane's tilt
as a distance at the target's apoapsis, km),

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
- Δt_late = max(last burnout − t_final, 0): the orbit must be judged at t_final.
- w_t = 10⁴ km: losing 1 % of the flight costs as much as a 100 km apsis error.
A non-finite final state (never seen in the box, but possible in principle) gives a large
constant `NONFINITE_OBJECTIVE` with zero gradient, not NaN.
"""

import diffrax
import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._util import numeric_repr
from ..flight import BURN_PHASES, Flight, fly, phase_plan
from ..model import (
    MU_KM3_S2,
    R_EARTH_KM,
    TARGET,
    Design,
    OrbitTarget,
    Scenario,
    Status,
    Vehicle,
    orbital_elements,
)
from ..model import inclination_rad as inclination_of

__all__ = ["NONFINITE_OBJECTIVE", "ObjectiveTerms", "apsis_residual_km", "delta_v_budget",
           "design_objective", "target_residual_km"]

NONFINITE_OBJECTIVE = 1e16
"""Objective (km²) of a flight whose final state is not finite."""

# Weight of the lost-time and late-burnout penalties, km per unit fraction of the flight.
_TIME_WEIGHT_KM = 1e4

# Reverse mode that keeps every solver step (fly's default step limit, 4,096 per phase) instead of
# recomputing between binomial checkpoints, for about 20 MB per flight; with no peak samples
# (below) the gradient costs about 3.4× a forward flight instead of 4.1× (benchmarks/README.md).
_ADJOINT = diffrax.RecursiveCheckpointAdjoint(checkpoints=4096)


def apsis_residual_km(
    r_km: Float[ArrayLike, "..."],
    V_kms: Float[ArrayLike, "..."],
    gamma_rad: Float[ArrayLike, "..."],
    target: OrbitTarget,
) -> Float[Array, "... 2"]:
    """ρ = (r̂a − ra*, rp − rp*), km, of a planar state (module docstring); finite for any conic."""
    o = orbital_elements(r_km, V_kms, gamma_rad, MU_KM3_S2)
    a_star = target.a_km
    a_hat = a_star * (2.0 + 2.0 * a_star * o.energy_km2s2 / MU_KM3_S2)
    ra_hat = 2.0 * a_hat - o.rp_km
    return jnp.stack([ra_hat - target.ra_km, o.rp_km - target.rp_km], axis=-1)


def target_residual_km(state, target: OrbitTarget, inclination_rad=None):
    """ρ of a terminal `State` (km): the apsis residual, and for a target with an inclination
    ra* (i − i*) as well (`inclination_rad` of the final orbit, from the state's latitude and
    heading when not given)."""
    rho = apsis_residual_km(state.r_km, state.V_kms, state.gamma_rad, target)
    if target.inclination_deg is None:
        return rho
    if inclination_rad is None:
        inclination_rad = inclination_of(state.latitude_rad, state.heading_rad)
    plane = target.ra_km * (inclination_rad - jnp.deg2rad(target.inclination_deg))
    return jnp.concatenate([rho, jnp.asarray(plane)[..., None]], axis=-1)


class ObjectiveTerms(eqx.Module):
    """The objective and its parts (see the module docstring). Units: km², km, s."""

    value: Float[Array, ""]
    """f, km²."""
    residual_km: Float[Array, " k"]
    """ρ = (r̂a − ra*, rp − rp*[, ra* (i − i*)]), km: the apsis (and plane) error near the
    target."""
    lost_s: Float[Array, ""]
    """Flight time lost to an impact or a solver stop, s."""
    late_s: Float[Array, ""]
    """Last burnout after t_final, s."""
    flight: Flight
    """The flight (flown without peak samples unless limits are set: its max_alt_km and loads
    are NaN then)."""
    limit_g: Float[Array, " j"]
    """g = peak / limit − 1 of each set limit (empty without limits)."""

    def __repr__(self) -> str:
        return numeric_repr(self)



def design_objective(
    design: Design,
    target: OrbitTarget = TARGET,
    vehicle: Vehicle | None = None,
    scenario: Scenario | None = None,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    limits=None,
) -> ObjectiveTerms:
    """Distance of the terminal orbit of `design` from `target` (module docstring), km², and
    with `limits` (a `Limits`) the constraint values of the peak loads.

    Finite with a finite reverse-mode gradient for every status; pure and jit/vmap/grad
    compatible.
    """
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else scenario
    # No peak samples (n_peak=0) unless the loads are limited: the objective does not use the
    # peak altitude, and the samples cost the gradient a fifth more. Limited, fly's own
    # sampling: its Hermite peaks are continuous in the design and within 1e-6 of a dense
    # evaluation, and a re-flight (`confirm`) judges the limits the same way.
    peaks = {} if limits is not None and limits.count else dict(n_peak=0)
    flight = fly(design, vehicle, scenario, rtol=rtol, atol=atol, adjoint=_ADJOINT, **peaks)
    plan = phase_plan(design, vehicle, scenario)
    last_burnout = jnp.sum(plan.duration_s[:BURN_PHASES[-1] + 1])
    t_end = jnp.maximum(scenario.t_final_s, last_burnout)

    s = flight.final
    finite = jnp.isfinite(s.r_km) & jnp.isfinite(s.V_kms) & jnp.isfinite(s.gamma_rad)
    # Double where: the masked branch must also be fed finite numbers, or its NaN cotangent
    # poisons the gradient even though its value is discarded.
    r = jnp.where(finite, s.r_km, R_EARTH_KM)
    v = jnp.where(finite, s.V_kms, 1.0)
    g = jnp.where(finite, s.gamma_rad, 0.0)
    residual = apsis_residual_km(r, v, g, target)
    if target.inclination_deg is not None:
        lat = jnp.where(finite, s.latitude_rad, 0.0)
        head = jnp.where(finite, s.heading_rad, 0.5 * jnp.pi)
        plane = target.ra_km * (inclination_of(lat, head) - jnp.deg2rad(target.inclination_deg))
        residual = jnp.concatenate([residual, plane[None]])

    stopped = flight.status != Status.OK
    lost = jnp.where(stopped, jnp.maximum(t_end - flight.t_s, 0.0), 0.0)
    late = jnp.maximum(last_burnout - scenario.t_final_s, 0.0)
    w = _TIME_WEIGHT_KM / t_end
    value = 0.5 * (jnp.sum(residual**2) + (w * lost) ** 2 + (w * late) ** 2)
    value = jnp.where(finite, value, NONFINITE_OBJECTIVE)
    g = jnp.zeros(0) if limits is None else limits.constraints(flight.loads)
    g = jnp.where(jnp.isfinite(g), g, 0.0)
    return ObjectiveTerms(value=value, residual_km=residual, lost_s=lost, late_s=late,
                          flight=flight, limit_g=g)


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
    from ..model import G0_KMS2, drag_kN

    if flight.trajectory is None:
        raise ValueError("flight.trajectory = None; fly the design with n_save > 0")
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else scenario
    traj = flight.trajectory
    m0 = np.asarray(vehicle.sub_rocket_mass_kg)
    mf = m0 - np.asarray(vehicle.propellant_kg)
    ideal = float(np.sum(G0_KMS2 * np.asarray(design.isp_s) * np.log(m0 / mf)))
    grav = drag = gain = 0.0
    for p in BURN_PHASES:
        t = np.asarray(traj.t_s[p])
        r, v = np.asarray(traj.state.r_km[p]), np.asarray(traj.state.V_kms[p])
        gam, m = np.asarray(traj.state.gamma_rad[p]), np.asarray(traj.state.m_kg[p])
        g_sin = float(scenario.mu_km3_s2) / r**2 * np.sin(gam)
        d_m = np.asarray(drag_kN(r - R_EARTH_KM, v, vehicle, scenario)) / m
        grav += float(np.trapezoid(g_sin, t))
        drag += float(np.trapezoid(d_m, t))
        gain += float(v[-1] - v[0])
    launch = scenario.initial_state(vehicle)
    e_launch = 0.5 * float(launch.V_kms) ** 2 - float(scenario.mu_km3_s2) / float(launch.r_km)
    e_target = float(target.energy_km2s2)
    return dict(
        ideal_kms=ideal,
        gravity_loss_kms=grav,
        drag_loss_kms=drag,
        burn_gain_kms=gain,
        min_required_kms=float(np.sqrt(2.0 * (e_target - e_launch))),
        energy_deficit_km2s2=e_target - float(flight.orbit.energy_km2s2),
    )
