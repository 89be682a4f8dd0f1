"""The closed-loop steering law: a predictor–corrector over the rest of a burn (docs/model.md,
"Closed-loop steering").

At the start t_k of each guidance cycle of a guided burn the vehicle knows its state, its
motor's thrust and mass flow and the time its propellant lasts. The law looks for the command
δ(t) = angle + rate (t − t_k), held to burnout, whose predicted burnout state meets the aim:

- the last guided burn (stage 3) aims at the orbit: apoapsis ra* first, then periapsis
  rp_aim with what that leaves free (a short burn has few controls, so the two cannot always
  both be met; the apoapsis tolerance is the tight one, and the periapsis only needs to stay
  above rp_min), spending excess energy in yaw;
- an earlier guided burn (stage 2, before a coast) aims the apoapsis of its coast at ra*, where
  the next stage then burns.

The prediction is `n_steps` classical Runge–Kutta steps of the model's own polar equations of
motion (`polar_equations_of_motion`: gravity, drag, the steered thrust) over the rest of the
burn (for stage 3 the drag of the coast to t_final, once per cycle); the correction is `n_iter`
prioritised Gauss–Newton steps on (angle, rate × remaining time, cos ψ), started from the
previous cycle's command. All are fixed counts, so the law is a smooth function of the state:
the flight's gradient passes through it.

Why a predictor–corrector and not linear-tangent steering or UPFG: the study's upper stages are
solid motors that burn for about a second and cannot be cut off, so the guidance cannot time a
cutoff (the variable UPFG and PEG solve for) and has one useful control per burn, its direction;
a numerical prediction of the short burn is exact enough and makes no small-burn or
flat-Earth assumption.
"""

import jax
import jax.numpy as jnp
import numpy as np

from ._dynamics import polar_equations_of_motion
from ._steering import MAX_STEERING_DEG

__all__ = ["GUIDANCE_WEIGHT_RA", "burn_command", "predict_burn", "predicted_apsides"]

GUIDANCE_WEIGHT_RA = 1.0
"""Scale of the apoapsis residual (km per km) in the law's residual vector."""
_DAMPING = 1e-2  # the periapsis step's damping, relative to |∇rp|² (see burn_command)
_E_MAX = 0.999  # an eccentricity cap that keeps an unbound prediction's apoapsis finite
_COAST_STEPS = 24  # Runge–Kutta steps of the final coast's prediction
# Runge–Kutta steps of a burn's prediction: over the study's 1 s burns, 4 predict the apoapsis
# to 0.02 km of a 64-step prediction (8: 0.001 km), against the criterion's 1 km.
_BURN_STEPS = 4
_IN_PLANE_MIN = float(np.cos(np.deg2rad(80.0)))  # the largest yaw, 80°
# The unknowns' scales, (deg, deg, 1), so that a degree and a tenth of the thrust weigh alike.
_SCALE = np.array([1.0, 1.0, 0.1])


def predict_burn(y, t_k, angle_deg, rate_deg_s, in_plane, duration_s, thrust_kN, mdot_kgs,
                 vehicle, scenario, n_steps: int = 8):
    """The state (x, r, v_r, v_t, m) (km, km/s, kg) after `duration_s` of a burn at constant
    thrust (kN) and mass flow (kg/s) from y, steered δ(t) = angle + rate (t − t_k) with the
    fraction `in_plane` = cos ψ of the thrust in the trajectory plane: `n_steps` classical
    Runge–Kutta steps of `polar_equations_of_motion`."""
    h = duration_s / n_steps
    push = thrust_kN * in_plane

    def f(z, tau):
        delta = jnp.deg2rad(angle_deg + rate_deg_s * tau)
        return polar_equations_of_motion(z, push, mdot_kgs, vehicle, scenario, delta)

    def add(z, k, c):
        return tuple(a + c * b for a, b in zip(z, k, strict=True))

    def step(i, z):
        tau = i.astype(h.dtype) * h
        k1 = f(z, tau)
        k2 = f(add(z, k1, 0.5 * h), tau + 0.5 * h)
        k3 = f(add(z, k2, 0.5 * h), tau + 0.5 * h)
        k4 = f(add(z, k3, h), tau + h)
        return tuple(a + h / 6.0 * (b + 2.0 * c + 2.0 * d + e)
                     for a, b, c, d, e in zip(z, k1, k2, k3, k4, strict=True))

    # A loop, not unrolled: the law is compiled inside every guided flight.
    z = tuple(jnp.asarray(a, dtype=float) for a in y)
    return jax.lax.fori_loop(0, n_steps, step, z)


def predicted_apsides(r_km, v_r, v_t, mu):
    """(rp, ra) km of the conic through (r, v_r, v_t) (km, km/s), the eccentricity capped at
    _E_MAX so that an unbound state gives a large finite apoapsis."""
    h = r_km * v_t
    energy = 0.5 * (v_r * v_r + v_t * v_t) - mu / r_km
    e = jnp.sqrt(jnp.maximum(1.0 + 2.0 * energy * h * h / (mu * mu), 0.0))
    e = jnp.minimum(e, _E_MAX)
    p = h * h / mu
    return p / (1.0 + e), p / (1.0 - e)


def _burnout(z, y, t_k, duration, thrust, mdot, vehicle, scenario):
    """The predicted burnout state of the scaled command z = (angle, rate × duration, cos ψ)."""
    angle, rate = z[0], z[1] / jnp.maximum(duration, 1e-9)
    return predict_burn(y, t_k, angle, rate, z[2], duration, thrust, mdot, vehicle, scenario,
                        n_steps=_BURN_STEPS)


def _coast_drag(burnout, t_end, vehicle, scenario):
    """(Δrp, Δra) km that the coast from a burnout at t_end (s) to t_final loses to drag: the
    apsides of its prediction (`_COAST_STEPS` Runge–Kutta steps) less those of the burnout's
    conic, which a coast in vacuum keeps."""
    coast = jnp.maximum(scenario.t_final_s - t_end, 0.0)
    after = predict_burn(burnout, t_end, 0.0, 0.0, 1.0, coast, 0.0, 0.0, vehicle, scenario,
                         n_steps=_COAST_STEPS)
    mu = scenario.mu_km3_s2
    end = jnp.stack(predicted_apsides(after[1], after[2], after[3], mu))
    return end - jnp.stack(predicted_apsides(burnout[1], burnout[2], burnout[3], mu))


def _residual(z, args, drag):
    """The aim's residual, km: (w (ra − ra*), rp − rp_aim) for the final burn, (w (ra − ra*), 0)
    for an earlier one (its coast's apoapsis); `final` may be traced. drag: the (Δrp, Δra) the
    orbit loses between burnout and t_final (`_coast_drag`; zero before a coast)."""
    burn, aim, final, scenario = args[:-3], args[-3], args[-2], args[-1]
    out = _burnout(z, *burn, scenario)
    rp, ra = predicted_apsides(out[1], out[2], out[3], scenario.mu_km3_s2)
    rp, ra = rp + drag[0], ra + drag[1]
    ra_aim, rp_aim = aim
    return jnp.stack([GUIDANCE_WEIGHT_RA * (ra - ra_aim), jnp.where(final, rp - rp_aim, 0.0)])


def burn_command(y, t_k, start, duration_s, thrust_kN, mdot_kgs, vehicle, scenario, aim, *,
                 final, n_iter: int = 6):
    """(angle deg, rate deg/s, in-plane fraction cos ψ): the command of a guidance cycle at t_k
    from the polar state y = (x, r, v_r, v_t, m), with `duration_s` of burn left; `start` =
    (angle, rate, cos ψ) to correct from (the previous cycle's command, carried to t_k); aim =
    (ra*, rp_aim) km; `final` (a bool, may be traced): the last guided burn (the orbit) or an
    earlier one (its coast's apoapsis) (module docstring). The angle stays within
    ±MAX_STEERING_DEG and the yaw ψ within 80°.

    Each iteration is a prioritised Gauss–Newton step: the least-norm step that meets the
    apoapsis, then the periapsis within what that leaves free. (Broyden's updates of one
    linearisation, which would cost a third, did not converge on stage 3's yaw.) Why the
    second is damped (10⁻² of |∇rp|²): over a short burn the angle and the rate move the
    burnout state almost alike, and an undamped step along their weak difference, driven by a
    periapsis no command can reach, would swing the command by many degrees; damped, that
    direction stays where it
    started."""
    args = (y, t_k, duration_s, thrust_kN, mdot_kgs, vehicle, aim, final, scenario)
    z = jnp.stack([jnp.asarray(start[0], dtype=float),
                   jnp.asarray(start[1], dtype=float) * duration_s,
                   jnp.asarray(start[2], dtype=float)])
    # The orbit is judged at t_final: the final burn's orbit loses what the drag of a low
    # periapsis takes on the coast there (about 2 km of apoapsis over one pass at 100 km),
    # predicted once, from the burnout of the command it starts from (a `final` known to be
    # False, not traced, skips that prediction).
    drag = jnp.zeros(2)
    if final is not False:
        burnout = _burnout(z, *args[:6], scenario)
        drag = jnp.where(final, _coast_drag(burnout, t_k + duration_s, vehicle, scenario), 0.0)
    # Only the last burn yaws: an earlier one that spent its energy out of the plane would
    # leave the last one short.
    scale = _SCALE * jnp.array([1.0, 1.0, jnp.where(final, 1.0, 0.0)])

    # A burn known not to yaw needs no derivative along cos ψ (its column is scaled to zero).
    tangents = jnp.eye(3)[:2] if final is False else jnp.eye(3)

    def iterate(_, z):
        f, jvp = jax.linearize(lambda z_: _residual(z_, args, drag), z)
        jac = jax.vmap(jvp, out_axes=1)(tangents)
        if final is False:
            jac = jnp.concatenate([jac, jnp.zeros((2, 1))], axis=1)
        jac = jac * scale
        # The apoapsis first (the least-norm step that meets it), then the periapsis with what
        # that leaves free (its null space), damped (docstring).
        j_a, j_p = jac[0], jac[1]
        step = -j_a * f[0] / (j_a @ j_a + 1e-30)
        free = jnp.eye(3) - jnp.outer(j_a, j_a) / (j_a @ j_a + 1e-30)
        g = free @ j_p
        damping = _DAMPING * (j_p @ j_p) + 1e-30
        step = step - g * (f[1] + j_p @ step) / (g @ g + damping)
        z = z + scale * step
        # The angle turns by at most 90° over the rest of the burn.
        return jnp.stack([jnp.clip(z[0], -MAX_STEERING_DEG, MAX_STEERING_DEG),
                          jnp.clip(z[1], -MAX_STEERING_DEG, MAX_STEERING_DEG),
                          jnp.clip(z[2], _IN_PLANE_MIN, 1.0)])

    z = jax.lax.fori_loop(0, n_iter, iterate, z)
    return z[0], z[1] / jnp.maximum(duration_s, 1e-9), z[2]
