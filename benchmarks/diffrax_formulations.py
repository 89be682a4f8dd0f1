"""The best diffrax formulations of a whole flight, to measure against the batched kernel.

Not library code: the library flies batches with `ascent_jax.fly_batch`. These exist so that
the benchmark can say how far diffrax itself gets on the same batch.

`single_solve`: one `diffeqsolve` per flight over all six phases, in physical time, with the
state (x, r, V, γ) and the mass an explicit function of t (piecewise linear, with the structure
drops), thrust piecewise constant, and a `ClipStepSizeController(PIDController, jump_ts=...)`
stepping exactly to the phase boundaries. Nominal flights only (no impact event).

`UnrolledDopri8`: diffrax's Dopri8 tableau in a solver whose `step` unrolls the 13 stages in
Python instead of diffrax's inner loop over stages, with linear dense output.
"""

import diffrax
import jax.numpy as jnp
from equinox.internal import ω

import ascent_jax as aj
from ascent_jax.flight import phase_plan

_TAB = diffrax.Dopri8.tableau
_A = [[float(v) for v in row] for row in _TAB.a_lower]
_B = [float(v) for v in _TAB.b_sol]
_BE = [float(v) for v in _TAB.b_error]
_N_STAGES = 13


class UnrolledDopri8(diffrax.AbstractAdaptiveSolver):
    """Dopri8 with its stages unrolled; error estimate as diffrax's, linear interpolation."""

    term_structure = diffrax.AbstractTerm
    interpolation_cls = diffrax.LocalLinearInterpolation

    def order(self, terms):
        return 8

    def init(self, terms, t0, t1, y0, args):
        return None

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        del solver_state, made_jump
        h = t1 - t0
        c = [0.0] + [float(v) for v in _TAB.c]
        ks = [terms.vf(t0, y0, args)]
        for i, row in enumerate(_A[: _N_STAGES - 1]):
            incr = sum(a * k for a, k in zip(row, ks, strict=False) if a != 0.0)
            ks.append(terms.vf(t0 + c[i + 1] * h, (y0**ω + h * incr).ω, args))
        y1 = y0 + h * sum(b * k for b, k in zip(_B, ks, strict=False) if b != 0.0)
        err = h * sum(b * k for b, k in zip(_BE, ks, strict=False) if b != 0.0)
        return y1, err, dict(y0=y0, y1=y1), None, diffrax.RESULTS.successful


def single_solve(design, vehicle, scenario, *, rtol, atol, solver=None, max_steps=4096):
    """Final (x, r, V, γ, m) and the status of one flight, by one diffeqsolve (see above)."""
    plan = phase_plan(design, vehicle, scenario)
    starts = jnp.concatenate([jnp.zeros(1), jnp.cumsum(plan.duration_s)[:-1]])
    ends = starts + plan.duration_s
    m0 = vehicle.liftoff_mass_kg

    def mass(t):
        burnt = jnp.sum(plan.mdot_kgs * jnp.clip(t - starts, 0.0, plan.duration_s))
        dropped = jnp.sum(jnp.where(t >= ends, plan.drop_kg, 0.0))
        return m0 - burnt - dropped

    def field(t, y, args):
        k = jnp.clip(jnp.searchsorted(ends, t, side="right"), 0, 5)
        full = jnp.concatenate([y, mass(t)[None]])
        return aj.equations_of_motion(full, plan.thrust_kN[k], plan.mdot_kgs[k], vehicle,
                                      scenario)[:4]

    y0 = scenario.initial_state(vehicle).to_array()[:4]
    t_end = ends[-1]
    controller = diffrax.ClipStepSizeController(diffrax.PIDController(rtol=rtol, atol=atol),
                                                jump_ts=ends[:-1])
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(field), diffrax.Dopri8() if solver is None else solver, 0.0, t_end,
        None, y0, stepsize_controller=controller, saveat=diffrax.SaveAt(t1=True),
        max_steps=max_steps, throw=False)
    y = sol.ys[-1]
    return jnp.concatenate([y, mass(t_end)[None]]), sol.result
