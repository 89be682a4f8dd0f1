"""Internal ballistics of a grain motor: the quasi-steady chamber and the regression.

Units: SI (m, s, Pa, N, kg).

Quasi-steady chamber, as openMotor (motorlib/motor.py): at regression depth w the burning area
A(w) of the grains that still have web, the throat area A_t and Kn = A / A_t give the chamber
pressure P = (Kn ρ a c*)^(1/(1-n)) (the tab rule of `_propellant`), P gives the burn rate
r = a Pⁿ and the thrust (`_nozzle`). No erosive burning (openMotor computes the core mass flux
only to warn about it), no ignition or tail-off transient: the burn ends when the last grain's
web left reaches the web burnout threshold, and the grains that reach it earlier stop adding
area then. (openMotor also stops when the thrust falls to thrust_threshold_pct % of its peak;
before the last burnout that happens only to a motor whose thrust collapses, so `simulate`
leaves it to `simulate_fixed_step`, which applies it as openMotor does.)

`simulate` solves the regression as an ODE in web distance w, with diffrax (Tsit5, PID step
control): dt/dw = 1/r, d(d_t)/dw = (2 c_e P - 2 c_s / P) / r for the throat erosion and slag
coefficients c_e, c_s, and dI/dw = F/r for the impulse in vacuum and at the ambient pressure.
The grains' burnout depths, sorted, cut [0, w_max] into one segment per grain (entry of
`counts`); each segment is solved in a normalised variable s ∈ [0, 1] and saved at fixed
fractions of it. The knots' times are therefore smooth functions of the geometry, the
propellant and the nozzle, and so is everything derived from them: `jax.grad` through
`simulate` gives the derivative of the burn time or the impulse.

`simulate_fixed_step` is openMotor's own scheme, step for step (motor.py runSimulation): explicit
Euler in time, the burn rate of the previous step's pressure, the thrust recorded 0 at t = 0,
the impulse a right Riemann sum, the run ended at the first step whose thrust is no more than
thrust_threshold_pct % of the peak. It exists to compare with openMotor's published numbers;
its burn time is a multiple of the step, so it is not differentiable in the burn time.
"""

import math

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._checks import FieldError, check, concrete
from ._constants import G0_MS2, MAX_ISP_S
from ._nozzle import (
    exit_pressure_ratio,
    momentum_coefficient,
    nozzle_thrust,
    pressure_factor,
    throat_area,
)
from ._propellant import burn_rate, chamber_pressure, characteristic_velocity, combustion_tab
from ._table import MotorTable

__all__ = ["BallisticsResult", "check_delivered", "simulate", "simulate_fixed_step"]


class BallisticsResult(eqx.Module):
    """What one simulation of a grain motor gives.

    Attributes:
        table: the flight-ready MotorTable (vacuum thrust, exit area, pressure factor).
        pressure_Pa: chamber pressure at the knots, Pa, (K,).
        kn: Kn at the knots, (K,).
        web_m: regression depth at the knots, m, (K,).
        throat_change_m: change of the throat diameter at the knots, m, (K,).
        thrust_N: thrust at the knots at `ambient_Pa`, N, (K,).
        ambient_Pa: the ambient pressure of `thrust_N` and `total_impulse_Ns`, Pa.
        total_impulse_Ns: impulse at `ambient_Pa`, N s (the ODE's quadrature for `simulate`,
            openMotor's right Riemann sum for `simulate_fixed_step`).
        vacuum_impulse_Ns: impulse in vacuum, N s.
        expended_kg: propellant burnt, kg (the loaded mass less the unburnt sliver).
        ok: whether every solve succeeded (if not, the numbers are not to be used).
    """

    table: MotorTable
    pressure_Pa: jnp.ndarray
    kn: jnp.ndarray
    web_m: jnp.ndarray
    throat_change_m: jnp.ndarray
    thrust_N: jnp.ndarray
    ambient_Pa: jnp.ndarray
    total_impulse_Ns: jnp.ndarray
    vacuum_impulse_Ns: jnp.ndarray
    expended_kg: jnp.ndarray
    ok: jnp.ndarray

    @property
    def burn_time_s(self):
        """Burn time, s: ignition to the last grain's burnout."""
        return self.table.burn_time_s

    @property
    def propellant_kg(self):
        """Propellant loaded, kg."""
        return self.table.propellant_kg

    @property
    def peak_pressure_Pa(self):
        """Highest chamber pressure at the knots, Pa."""
        return jnp.max(self.pressure_Pa)

    @property
    def isp_s(self):
        """Delivered specific impulse, s: impulse / (loaded propellant × g0), as openMotor."""
        return self.total_impulse_Ns / (self.propellant_kg * G0_MS2)

    @property
    def average_thrust_N(self):
        """Impulse / burn time, N."""
        return self.total_impulse_Ns / self.burn_time_s


class _Aux(eqx.Module):
    # Per-tab constants, computed once per simulation rather than at every step.
    cstar: jnp.ndarray
    pe_ratio: jnp.ndarray
    momentum: jnp.ndarray


def _aux(motor) -> _Aux:
    prop = motor.propellant
    pe_ratio = exit_pressure_ratio(prop.k, motor.nozzle.expansion_ratio)
    return _Aux(characteristic_velocity(prop), pe_ratio, momentum_coefficient(prop.k, pe_ratio))


def _burning_area(motor, w, mask):
    return sum(jnp.where(m, c * g.burn_area(w), 0.0)
               for g, c, m in zip(motor.grains, motor.counts, mask, strict=True))


def _remaining_volume(motor, w):
    # A burnt-out grain keeps its sliver: its volume stops at the burnout depth.
    depths = motor.burnout_depths_m
    return sum(c * g.volume(jnp.minimum(w, depths[i]))
               for i, (g, c) in enumerate(zip(motor.grains, motor.counts, strict=True)))


def _chamber(motor, aux, w, d_throat, mask, ambient):
    """P, Kn, burn rate, vacuum and ambient thrust at depth w with the grains of `mask`."""
    kn = _burning_area(motor, w, mask) / throat_area(motor.nozzle, d_throat)
    p = chamber_pressure(motor.propellant, kn, aux.cstar)
    i = combustion_tab(motor.propellant, p)
    k, pe, cf = motor.propellant.k[i], aux.pe_ratio[i], aux.momentum[i]
    f_vac = nozzle_thrust(motor.nozzle, p, k, pe, 0.0, d_throat, momentum=cf)
    f_amb = nozzle_thrust(motor.nozzle, p, k, pe, ambient, d_throat, momentum=cf)
    return p, kn, burn_rate(motor.propellant, p, i), f_vac, f_amb


def _throat_rate(nozzle, p):
    # d(d_t)/dt, m/s: erosion grows the throat, slag shrinks it (openMotor, 0 slag at p = 0).
    slag = jnp.where(p > 0, nozzle.slag_coeff / jnp.where(p > 0, p, 1.0), 0.0)
    return 2.0 * nozzle.erosion_coeff * p - 2.0 * slag


def _knot(motor, aux, w, d_throat, mask, ambient):
    """What the table records at one knot (depth w, throat diameter d_throat, the grains of
    `mask` burning): P, Kn, burn rate, vacuum and ambient thrust, mass flow, and the rates in
    time of the vacuum thrust, the mass flow and the pressure factor along the burn (dw/dt = r,
    d(d_t)/dt from erosion and slag), by forward-mode autodiff: a segment's first knot has the
    rates after a burnout, its last the rates before it."""
    def flight_values(w, d):
        p, kn, r, f_vac, _ = _chamber(motor, aux, w, d, mask, ambient)
        mdot = motor.propellant.density_kgm3 * (kn * throat_area(motor.nozzle, d)) * r
        return f_vac, mdot, pressure_factor(motor.nozzle, d)

    p, kn, r, f_vac, f_amb = _chamber(motor, aux, w, d_throat, mask, ambient)
    (_, mdot, _), rates = jax.jvp(flight_values, (w, d_throat),
                                  (r, _throat_rate(motor.nozzle, p)))
    return p, kn, r, f_vac, f_amb, mdot, rates


def _solve_segment(motor, aux, w0, w1, mask, y0, ambient, knots, rtol, atol, max_steps,
                   adjoint):
    def rhs(s, y, args):
        w = w0 + s * (w1 - w0)
        p, _, r, f_vac, f_amb = _chamber(motor, aux, w, y[1], mask, ambient)
        rates = jnp.stack([jnp.ones_like(p), _throat_rate(motor.nozzle, p), f_vac, f_amb])
        return (w1 - w0) * rates / r

    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(rhs), diffrax.Tsit5(), 0.0, 1.0, None, y0,
        saveat=diffrax.SaveAt(ts=jnp.linspace(0.0, 1.0, knots)),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        max_steps=max_steps, adjoint=adjoint, throw=False)
    w = w0 + jnp.linspace(0.0, 1.0, knots) * (w1 - w0)
    return w, sol.ys, sol.result == diffrax.RESULTS.successful


def _segments(motor):
    """Sorted burnout depths and, per segment, which grains still burn (static count)."""
    depths = motor.burnout_depths_m
    order = jnp.argsort(depths)
    rank = jnp.argsort(order)
    ends = depths[order]
    starts = jnp.concatenate([jnp.zeros(1), ends[:-1]])
    masks = [rank >= j for j in range(len(motor.grains))]
    return starts, ends, masks


def _simulate(motor, ambient, knots, rtol, atol, max_steps, adjoint):
    adjoint = diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint
    aux = _aux(motor)
    starts, ends, masks = _segments(motor)
    y = jnp.zeros(4)
    parts, ok = [], jnp.array(True)
    for j, mask in enumerate(masks):
        w, ys, good = _solve_segment(motor, aux, starts[j], ends[j], mask, y, ambient, knots,
                                     rtol, atol, max_steps, adjoint)
        p, kn, r, f_vac, f_amb, mdot, rates = jax.vmap(
            lambda wi, di, mask=mask: _knot(motor, aux, wi, di, mask, ambient))(w, ys[:, 1])
        parts.append((ys, w, p, kn, f_vac, f_amb, mdot, *rates))
        ok = ok & good
        y = ys[-1]
    ys, w, p, kn, f_vac, f_amb, mdot, *rates = (jnp.concatenate(x)
                                                for x in zip(*parts, strict=True))
    nan = jnp.where(ok, 0.0, jnp.nan)  # a failed solve must not pass for a result
    table = MotorTable(t_s=ys[:, 0] + nan, thrust_N=f_vac + nan, mdot_kgs=mdot + nan,
                       pressure_factor=pressure_factor(motor.nozzle, ys[:, 1]),
                       exit_area_m2=motor.nozzle.exit_area_m2,
                       propellant_kg=motor.propellant_kg, rates=[r + nan for r in rates])
    expended = motor.propellant.density_kgm3 * (_remaining_volume(motor, 0.0)
                                                 - _remaining_volume(motor, w[-1]))
    return BallisticsResult(table=table, pressure_Pa=p + nan, kn=kn + nan, web_m=w,
                            throat_change_m=ys[:, 1] + nan, thrust_N=f_amb + nan,
                            ambient_Pa=ambient, total_impulse_Ns=y[3] + nan,
                            vacuum_impulse_Ns=y[2] + nan, expended_kg=expended, ok=ok)


_simulate_jit = eqx.filter_jit(_simulate)


def simulate(motor, ambient_Pa=None, *, knots: int = 33, rtol: float = 1e-10,
             atol: float = 1e-10, max_steps: int = 4096, adjoint=None) -> BallisticsResult:
    """Simulate a GrainMotor by the ODE in web distance (module docstring).

    Args:
        motor: a GrainMotor.
        ambient_Pa: ambient pressure, Pa, for `thrust_N` and `total_impulse_Ns` (default: the
            motor's own, e.g. a `.ric`'s ambPressure). The table is the same at any ambient.
        knots: knots per grain segment (static, >= 2); the table has len(grains) × knots
            knots, the segments' ends repeated (a burnout makes the thrust jump), and is the
            cubic Hermite through their values and rates. The default 33 puts the thrust
            within about 3e-7 of its peak of the converged curve (the test motors; 17 knots:
            5e-6, 65: 2e-8); a flight steps onto every knot, so fewer knots fly faster.
        rtol, atol: diffrax PID tolerances on (t, d_throat, impulses) (static).
        max_steps: diffrax step limit per segment (static).
        adjoint: the diffrax adjoint (static): default RecursiveCheckpointAdjoint (reverse
            mode, jax.grad); diffrax.ForwardMode() for jax.jacfwd / jax.jvp.

    Jitted (equinox.filter_jit); differentiable in every array field of the motor. On concrete
    values a physically impossible result raises FieldError (`check_delivered`).
    """
    if knots < 2:
        raise ValueError(f"knots = {knots} is outside the valid range [2, inf)")
    if ambient_Pa is None:
        ambient_Pa = motor.ambient_Pa
    check("simulate", "ambient_Pa", ambient_Pa, 0.0)
    # Always an array: traced, so that no ambient pressure compiles the solve again.
    ambient_Pa = jnp.asarray(ambient_Pa, dtype=jnp.float64)
    result = _simulate_jit(motor.anonymous(), ambient_Pa, knots, rtol, atol, max_steps, adjoint)
    check_delivered(motor, result)
    return result


def check_delivered(motor, result: BallisticsResult) -> None:
    """Raise FieldError, naming the input to blame, when a successful simulation of `motor`
    is physically impossible: the slag closes the throat (its diameter reaches 0), or the
    delivered Isp is above MAX_ISP_S (1000 s). Skipped on tracers and on a failed solve."""
    if not (concrete(motor, result) and bool(result.ok)):
        return
    slag = float(motor.nozzle.slag_coeff)
    throat = float(motor.nozzle.throat_m) + np.asarray(result.throat_change_m)
    if np.any(throat <= 0):
        t = float(np.asarray(result.table.t_s)[np.flatnonzero(throat <= 0)[0]])
        raise FieldError("Nozzle", "slag_coeff", slag, f"m Pa/s closes the throat (its "
                         f"diameter reaches 0 at t = {t:.4g} s): no motor burns on")
    isp = float(result.isp_s)
    if isp > MAX_ISP_S:
        narrowest = float(np.min(throat)) / float(motor.nozzle.throat_m)
        why = (f"; here the slag (nozzle.slag_coeff = {slag:g} m Pa/s) narrows the throat to "
               f"{100 * narrowest:.3g} % of its diameter, while the exit pressure is that of "
               "the nominal throat, as in openMotor" if narrowest < 0.5 else "")
        raise FieldError("GrainMotor", "isp_s", isp, f"s (delivered: total impulse / "
                         f"(propellant × g0)) is above the {MAX_ISP_S:g} s no chemical "
                         f"propellant reaches (docs/model.md, \"Motors as they burn\"){why}")


def _fixed_step_loop(motor, ambient, dt, max_steps):
    aux = _aux(motor)
    depths = motor.burnout_depths_m
    rho, noz = motor.propellant.density_kgm3, motor.nozzle

    def chamber(w, d_throat):
        mask = tuple(w < depths[i] for i in range(len(motor.grains)))
        return _chamber(motor, aux, w, d_throat, mask, ambient)

    p0, kn0 = chamber(0.0, 0.0)[:2]
    zeros = jnp.zeros(max_steps + 1)
    bufs = dict(t=zeros, f_vac=zeros, f_amb=zeros, p=zeros.at[0].set(p0),
                kn=zeros.at[0].set(kn0), w=zeros, d_throat=zeros, mdot=zeros,
                factor=zeros + pressure_factor(noz, 0.0))
    state = dict(i=jnp.array(0), t=jnp.zeros(()), w=jnp.zeros(()), d_throat=jnp.zeros(()),
                 p=p0, f=jnp.zeros(()), f_max=jnp.zeros(()), impulse=jnp.zeros(()),
                 vacuum=jnp.zeros(()), bufs=bufs)
    threshold = 0.01 * motor.thrust_threshold_pct

    def cond(s):
        going = (s["i"] == 0) | (s["f"] > threshold * s["f_max"])
        return going & (s["i"] < max_steps)

    def body(s):
        alive = jnp.any(s["w"] < depths)
        w = s["w"] + jnp.where(alive, dt * burn_rate(motor.propellant, s["p"]), 0.0)
        p, kn, _, f_vac, f_amb = chamber(w, s["d_throat"])
        t = s["t"] + dt  # accumulated like openMotor's time channel
        mdot = rho * (_remaining_volume(motor, s["w"]) - _remaining_volume(motor, w)) / dt
        i = s["i"] + 1
        new = dict(t=t, f_vac=f_vac, f_amb=f_amb, p=p, kn=kn, w=w, d_throat=s["d_throat"],
                   mdot=mdot, factor=pressure_factor(noz, s["d_throat"]))
        bufs = {k: v.at[i].set(new[k]) for k, v in s["bufs"].items()}
        d_throat = s["d_throat"] + dt * _throat_rate(noz, p)
        return dict(i=i, t=t, w=w, d_throat=d_throat, p=p, f=f_amb,
                    f_max=jnp.maximum(s["f_max"], f_amb),
                    impulse=s["impulse"] + f_amb * (t - s["t"]),
                    vacuum=s["vacuum"] + f_vac * (t - s["t"]), bufs=bufs)

    return jax.lax.while_loop(cond, body, state)


_fixed_step_jit = eqx.filter_jit(_fixed_step_loop)


def simulate_fixed_step(motor, timestep_s=None, ambient_Pa=None, *,
                        max_steps: int = 200_000) -> BallisticsResult:
    """Simulate a GrainMotor with openMotor's fixed-step scheme (module docstring).

    timestep_s: the step, s (default: the motor's, e.g. a `.ric`'s timestep); ambient_Pa: Pa
    (default: the motor's). The knots are the steps, thrust and pressure recorded as openMotor
    records them (0 thrust at t = 0). Not for use under jit (the step count is data). A
    physically impossible result raises FieldError (`check_delivered`)."""
    dt = float(motor.timestep_s if timestep_s is None else timestep_s)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"timestep_s = {dt:g} is outside the valid range (0, inf)")
    ambient = jnp.asarray(motor.ambient_Pa if ambient_Pa is None else ambient_Pa, jnp.float64)
    check("simulate_fixed_step", "ambient_Pa", ambient, 0.0)
    # dt as an array: traced, so that another step does not compile the loop again.
    s = _fixed_step_jit(motor.anonymous(), ambient, jnp.asarray(dt, jnp.float64), max_steps)
    n = int(s["i"]) + 1
    # Sliced in NumPy: a jnp slice of a new length would compile once per length.
    b = {k: jnp.asarray(np.asarray(v)[:n]) for k, v in s["bufs"].items()}
    still_going = float(s["f"]) > 0.01 * motor.thrust_threshold_pct * float(s["f_max"])
    ok = jnp.array(not (n > max_steps and still_going))
    table = MotorTable(t_s=b["t"], thrust_N=b["f_vac"], mdot_kgs=b["mdot"],
                       pressure_factor=b["factor"], exit_area_m2=motor.nozzle.exit_area_m2,
                       propellant_kg=motor.propellant_kg)
    expended = motor.propellant.density_kgm3 * (_remaining_volume(motor, 0.0)
                                                 - _remaining_volume(motor, s["w"]))
    result = BallisticsResult(table=table, pressure_Pa=b["p"], kn=b["kn"], web_m=b["w"],
                              throat_change_m=b["d_throat"], thrust_N=b["f_amb"],
                              ambient_Pa=ambient, total_impulse_Ns=s["impulse"],
                              vacuum_impulse_Ns=s["vacuum"], expended_kg=expended, ok=ok)
    check_delivered(motor, result)
    return result
