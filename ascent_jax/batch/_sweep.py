"""Sweep over catalogue motor combinations and coast grids, on the batched engine.

The grid is stage-1 × stage-2 × stage-3 motors × coast-1 values × coast-2 values. One fact makes
it cheaper than flying every member from liftoff, and it is exact (no physics is approximated):

*Shared prefix.* Every flight with the same stage-1 motor flies the same burn 1, and the coast 1
of length c is the first c seconds of one long coast. So one tight-tolerance solve per stage-1
motor (rtol 1e-12, diffrax), saved at every coast-1 grid value, gives the state at the start of
burn 2 for all of them. A stage-1 motor that cannot lift the vehicle (1A–1C) strikes the ground
in burn 1, and all of its flights are finished without integrating anything else.

The flights still flying after coast 1 are then run by the engine's kernel (`fly_batch`'s), from
burn 2 on, with `fly`'s semantics and one status each. Burn 2 is shared too: the flights with
the same stage-1 and stage-2 motors and coast 1 fly the same burn 2 whatever their coast 2 and
stage-3 motor, so the kernel flies it once per group, stops there, and goes on with each
member from that state, step and step count, which gives the one-run result bit for bit.
"""

import dataclasses
import math
import time
from collections.abc import Sequence

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Float

from .._util import leaves_as_arrays, numeric_repr
from ..flight import (
    BURN_PHASES,
    COAST_PHASES,
    N_PHASES,
    Loads,
    constant_burn,
    drop_structure,
    form_of,
    hermite_max,
    phase_samples,
)
from ..model import (
    R_EARTH_KM,
    Catalogue,
    Design,
    OrbitalElements,
    Scenario,
    State,
    Status,
    Vehicle,
    load_catalogue,
    solve_status,
    static_atmosphere,
)
from ..runtime import memo
from . import _engine, _kernel

__all__ = ["SweepResult", "SweepTiming", "coast_grid", "sweep"]

# The prefix ends where burn 2 starts: its phases are burn 1 and coast 1.
_BURN1, _BURN2 = BURN_PHASES[:2]
_COAST1, _COAST2 = COAST_PHASES[:2]
# Burn 1 is saved at this many points for the peak altitude of the flights that end in it.
_N_BURN_SAVE = 129


MAX_GRID_POINTS = 1_000_000
"""The most points a coast grid may have."""

MAX_SWEEP_FLIGHTS = 10_000_000
"""The most flights one sweep may fly (motor combinations × coast-1 × coast-2 points): its
results take about 200 bytes per flight."""


def grid_points(start: float, stop: float, step: float) -> int:
    """The number of points of `coast_grid(start, stop, step)` (valid arguments)."""
    return int(math.floor((stop - start) / step + 1e-9)) + 1


def coast_grid(start: float, stop: float, step: float, field: str = "coast grid") -> np.ndarray:
    """Coast values start, start+step, ..., stop (inclusive when stop is on the grid), s; at
    most MAX_GRID_POINTS of them. `field` names the grid in an error."""
    where = f"{field} = {start:g}:{stop:g}:{step:g}"
    if not (math.isfinite(start) and math.isfinite(stop) and math.isfinite(step)):
        raise ValueError(f"{where} is not finite")
    if step <= 0:
        raise ValueError(f"{where}: STEP {step:g} is outside the valid range (0, inf)")
    if start < 0 or stop < start:
        raise ValueError(f"{where} needs 0 <= START <= STOP")
    span = (stop - start) / step
    if not span < MAX_GRID_POINTS:
        raise ValueError(f"{where} has {span + 1:.4g} points; at most {MAX_GRID_POINTS:,} "
                         "(a coarser STEP or a shorter range)")
    return start + step * np.arange(grid_points(start, stop, step), dtype=float)


# --------------------------------------------------------------------------------------------
# Results


@dataclasses.dataclass(frozen=True)
class SweepTiming:
    """Wall times of a sweep, s. `compile_s` is tracing + XLA compilation of the batched calls
    (0 when cached); `run_s` is the batched calls themselves without compilation (the prefix
    and the chunks), excluding the host-side assembly."""

    compile_s: float
    run_s: float
    n_flights: int
    n_integrated: int
    n_devices: int = 1


class SweepResult(eqx.Module):
    """One entry per flight, flat over the grid in the order stage1 × stage2 × stage3 × coast1 ×
    coast2 (coast-2 fastest). All arrays are NumPy arrays.

    stage1, stage2, stage3: motor codes, shape (n,).
    coast1_s, coast2_s: coasts, s, shape (n,).
    status: `Status` value per flight, shape (n,).
    t_s: end time of the flight (t_final, last burnout or impact), s.
    final: terminal `State`; orbit: its `OrbitalElements`.
    phase_end: state at the end of each of the six phases (before the structure drop), shape
        (n, 6); burnouts are indices 0, 2, 4. phase_end_t_s: their times, s, shape (n, 6).
    max_alt_km: peak altitude, km.
    loads: the peak dynamic pressure and axial load with their times (`Loads`): burn 1 and
        coast 1 from the shared prefix's saves, the rest followed step by step.
    iterations: step attempts of the batched kernel (0 where the flight ended in the prefix).
    grid_shape: (n_stage1, n_stage2, n_stage3, n_coast1, n_coast2).
    """

    stage1: np.ndarray
    stage2: np.ndarray
    stage3: np.ndarray
    coast1_s: Float[np.ndarray, " n"]
    coast2_s: Float[np.ndarray, " n"]
    status: np.ndarray
    t_s: Float[np.ndarray, " n"]
    final: State
    orbit: OrbitalElements
    phase_end: State
    phase_end_t_s: Float[np.ndarray, "n 6"]
    max_alt_km: Float[np.ndarray, " n"]
    iterations: np.ndarray
    loads: Loads
    grid_shape: tuple[int, ...] = eqx.field(static=True)
    timing: SweepTiming | None = eqx.field(static=True, default=None)

    def __repr__(self) -> str:
        return numeric_repr(self)

    def __len__(self) -> int:
        return int(self.status.shape[0])

    def grid(self, values) -> np.ndarray:
        """`values` (one per flight) reshaped to grid_shape (stage1, stage2, stage3, c1, c2)."""
        return np.asarray(values).reshape(self.grid_shape + np.shape(values)[1:])

    def index(self, codes: Sequence[str], coast1_s: float = 0.0, coast2_s: float = 0.0) -> int:
        """Flat index of the flight with motors `codes` and the given coasts (nearest coast)."""
        m = (self.stage1 == codes[0]) & (self.stage2 == codes[1]) & (self.stage3 == codes[2])
        idx = np.flatnonzero(m)
        if idx.size == 0:
            raise KeyError(f"motors = {list(codes)} are not in this sweep")
        d = np.abs(self.coast1_s[idx] - coast1_s) + np.abs(self.coast2_s[idx] - coast2_s)
        return int(idx[np.argmin(d)])

    def select(self, mask) -> "SweepResult":
        """The flights that `mask` (boolean or index array) selects; grid_shape becomes (n,)."""
        mask = np.asarray(mask)
        sub = jax.tree_util.tree_map(lambda a: np.asarray(a)[mask], self)
        return dataclasses.replace(sub, grid_shape=(int(sub.status.shape[0]),))


# --------------------------------------------------------------------------------------------
# The prefix: burn 1 and the long coast 1 of each stage-1 motor (few solves, tight tolerance)


def _prefix_solve(isp1, mdot1, coast_max, s_save, *, vehicle, scenario):
    """Burn 1 then one coast of `coast_max` s, saved at normalised times `s_save`, in the
    scenario's flight form (`ascent_jax.flight.form_of`).

    Returns the burn-1 end state, its status, and the (_N_BURN_SAVE + len(s_save)) saves of
    (t, y) with inf after an impact.
    """
    form = form_of(scenario)
    term = diffrax.ODETerm(form.vector_field)
    solver = diffrax.Dopri8()
    controller = diffrax.PIDController(rtol=1e-12, atol=1e-12, norm=form.norm)
    event = diffrax.Event(form.impact_condition,
                          root_finder=optx.Newton(rtol=1e-12, atol=1e-12))
    tb, thrust = constant_burn(isp1, mdot1, vehicle.propellant_kg[0])
    y0 = form.tree(form.initial(scenario.initial_state(vehicle), scenario))
    s_burn = jnp.linspace(0.0, 1.0, _N_BURN_SAVE)

    def samples(s, y, args):
        return phase_samples(form, s, y, args)[1:]

    sol1 = diffrax.diffeqsolve(
        term, solver, 0.0, 1.0, None, y0, args=(tb, thrust, mdot1, vehicle, scenario, 0.0),
        saveat=diffrax.SaveAt(subs=[diffrax.SubSaveAt(t1=True), diffrax.SubSaveAt(ts=s_burn),
                                    diffrax.SubSaveAt(ts=s_burn, fn=samples)]),
        stepsize_controller=controller, event=event, max_steps=16384, throw=False)
    y_b = form.flat(sol1.ys[0])[-1]
    status1 = solve_status(sol1.result, y_b)
    impact1 = status1 == Status.IMPACT
    t_b = tb * sol1.ts[0][-1]
    k = form.mass_index
    y_c0 = form.tree(y_b.at[k].set(drop_structure(y_b[k], vehicle.structure_kg[0], ~impact1)))
    tau_c = jnp.where(status1 != Status.OK, 0.0, coast_max)
    sol2 = diffrax.diffeqsolve(
        term, solver, 0.0, 1.0, None, y_c0, args=(tau_c, 0.0, 0.0, vehicle, scenario, t_b),
        saveat=diffrax.SaveAt(subs=[diffrax.SubSaveAt(t1=True), diffrax.SubSaveAt(ts=s_save),
                                    diffrax.SubSaveAt(ts=s_save, fn=samples)]),
        stepsize_controller=controller, event=event, max_steps=16384, throw=False)
    coast_end_y = form.flat(sol2.ys[0])[-1]
    return dict(
        y_burnout=y_b, t_burnout=t_b, status1=status1,
        burn_t=tb * s_burn, burn_ys=form.flat(sol1.ys[1]), burn_loads=sol1.ys[2],
        coast_ys=form.flat(sol2.ys[1]), coast_loads=sol2.ys[2],
        coast_end_y=coast_end_y,
        coast_end_s=sol2.ts[0][-1] * tau_c,
        status2=solve_status(sol2.result, coast_end_y),
    )


def _running_peak(t, y, form):
    """Peak radius up to each save (inclusive), from Hermite maxima between saves; NumPy."""
    r = np.asarray(form.radius(y))
    rdot = np.asarray(form.radial_rate(y))
    dt = np.diff(t)
    seg = hermite_max(r[:-1], r[1:], dt * rdot[:-1], dt * rdot[1:])
    seg = np.where(np.isfinite(seg), seg, -np.inf)
    return np.maximum.accumulate(np.concatenate([[r[0]], np.maximum(seg, r[1:])]))


def _finite_rows(ys, fill):
    ok = np.all(np.isfinite(ys), axis=1)
    return np.where(ok[:, None], ys, fill)


def _prefix_function():
    return memo("sweep_prefix", None, lambda: jax.jit(jax.vmap(
        lambda vehicle, scenario, i, m, cm, s: _prefix_solve(
            i, m, cm, s, vehicle=vehicle, scenario=scenario),
        in_axes=(None, None, 0, 0, None, None))))


@dataclasses.dataclass
class _Prefix:
    """Per (stage-1 motor, coast-1 value), NumPy: the state at the start of burn 2 (structure 1
    dropped) and its time, or the flight's end where it ended in burn 1 or coast 1."""

    start_y: np.ndarray  # (P, size) in the scenario's flight form
    start_t: np.ndarray  # (P,)
    status: np.ndarray  # (P,)
    final_y: np.ndarray  # (P, size)
    final_t: np.ndarray  # (P,)
    ends: np.ndarray  # (P, 2, size): phase_end[0:2]
    ends_t: np.ndarray  # (P, 2)
    peak_r: np.ndarray  # (P,)
    loads: np.ndarray  # (P, 4): max q kPa, its time, max axial g0, its time


def _run_prefix(m1s, c1, vehicle, scenario):
    """Fly the prefix of every stage-1 motor; returns (_Prefix, compile seconds)."""
    coast_max = float(c1.max())
    fine = np.arange(0.0, coast_max, 0.5)
    s_save = np.unique(np.concatenate([c1, fine, [coast_max]]))
    s_norm = s_save / coast_max if coast_max > 0 else np.zeros_like(s_save)
    args = (leaves_as_arrays(vehicle), leaves_as_arrays(scenario),
            jnp.array([m.isp_s for m in m1s]), jnp.array([m.mdot_kgs for m in m1s]),
            jnp.asarray(coast_max), jnp.asarray(s_norm))
    exe, compile_s = _engine.compiled(_prefix_function(), args, "sweep_prefix")
    pre = jax.tree_util.tree_map(np.asarray, exe(*args))
    idx_c1 = np.searchsorted(s_save, c1)
    n1, nc1 = len(m1s), c1.size
    P = n1 * nc1
    form = form_of(scenario)
    k = form.size
    out = _Prefix(np.zeros((P, k)), np.zeros(P), np.full(P, int(Status.OK)), np.zeros((P, k)),
                  np.zeros(P), np.zeros((P, 2, k)), np.zeros((P, 2)), np.zeros(P),
                  np.zeros((P, 4)))
    for i in range(n1):
        _prefix_rows(out, slice(i * nc1, (i + 1) * nc1), jax.tree_util.tree_map(
            lambda a, i=i: a[i], pre), c1, idx_c1, s_save, form)
    return out, compile_s


def _sample_max(values, times):
    """(largest finite value, its time) of samples (−inf, 0 if none is finite)."""
    v = np.where(np.isfinite(values), values, -np.inf)
    j = int(np.argmax(v))
    return float(v[j]), float(times[j])


def _running_max(values, times):
    """Running (max, time of the max) of samples, at each sample."""
    v = np.where(np.isfinite(values), values, -np.inf)
    run = np.maximum.accumulate(v)
    where = np.maximum.accumulate(np.where(v >= run, np.arange(v.size), 0))
    return run, times[where]


def _prefix_loads(pre, tb, valid, s_save, idx_c1):
    """(n_c1, 4) peak loads of burn 1 and coast 1 up to each coast-1 value (sampled: every
    burn-1 save, and the coast's saves every 0.5 s and at each coast value)."""
    bq = _sample_max(pre["burn_loads"][:, 0], pre["burn_t"])
    ba = _sample_max(pre["burn_loads"][:, 1], pre["burn_t"])
    if valid is None:
        return np.tile([bq[0], bq[1], ba[0], ba[1]], (idx_c1.size, 1))
    t = tb + s_save
    q = np.where(valid, pre["coast_loads"][:, 0], -np.inf)
    a = np.where(valid, pre["coast_loads"][:, 1], -np.inf)
    (rq, tq), (ra, ta) = _running_max(q, t), _running_max(a, t)
    rq, tq, ra, ta = rq[idx_c1], tq[idx_c1], ra[idx_c1], ta[idx_c1]
    return np.stack([np.where(rq > bq[0], rq, bq[0]), np.where(rq > bq[0], tq, bq[1]),
                     np.where(ra > ba[0], ra, ba[0]), np.where(ra > ba[0], ta, ba[1])], -1)


def _prefix_rows(out, rows, pre, c1, idx_c1, s_save, form):
    """Fill the prefix rows of one stage-1 motor (`pre`: its solve's outputs)."""
    tb_i = float(pre["t_burnout"])
    burn_peak = _running_peak(pre["burn_t"], _finite_rows(pre["burn_ys"], pre["y_burnout"]),
                              form)[-1]
    burn_peak = max(burn_peak, float(form.radius(pre["y_burnout"])))
    if pre["status1"] != Status.OK:
        out.status[rows] = int(pre["status1"])
        out.final_y[rows] = out.ends[rows] = pre["y_burnout"]
        out.final_t[rows] = out.ends_t[rows] = tb_i
        out.peak_r[rows] = burn_peak
        out.loads[rows] = _prefix_loads(pre, tb_i, None, s_save, idx_c1)
        return
    ys = pre["coast_ys"]
    t_imp = float(pre["coast_end_s"])
    hit = pre["status2"] != Status.OK
    valid = np.all(np.isfinite(ys), axis=1) & ((not hit) | (s_save <= t_imp))
    ys_f = np.where(valid[:, None], ys, pre["coast_end_y"])
    t_f = np.where(valid, s_save, t_imp)
    coast_peak = np.maximum(_running_peak(t_f, ys_f, form), burn_peak)
    after = ~valid[idx_c1]
    out.start_y[rows] = ys_f[idx_c1]
    out.start_t[rows] = tb_i + c1
    out.ends[rows, _BURN1] = pre["y_burnout"]
    out.ends_t[rows, _BURN1] = tb_i
    out.ends[rows, _COAST1] = ys_f[idx_c1]
    out.ends_t[rows, _COAST1] = tb_i + np.where(after, t_imp, c1)
    out.peak_r[rows] = coast_peak[idx_c1]
    out.loads[rows] = _prefix_loads(pre, tb_i, valid, s_save, idx_c1)
    # A row the coast did not reach ended with the coast's solve, or, where that solve went
    # through, at a non-finite saved state.
    st = pre["status2"] if hit else Status.NONFINITE
    out.status[rows] = np.where(after, int(st), int(Status.OK))
    out.final_y[rows] = ys_f[idx_c1]
    out.final_t[rows] = tb_i + np.where(after, t_imp, c1)


# --------------------------------------------------------------------------------------------
# The sweep


def _motors(catalogue: Catalogue, stage: int, codes):
    motors = catalogue.stage(stage)
    if not motors:
        raise ValueError(f"catalogue has no stage-{stage} motors; a sweep needs at least one "
                         "per stage")
    if codes is None:
        return list(motors)
    # Codes match whatever their case (the catalogue's own spelling is kept).
    valid = {m.code.upper(): m for m in motors}
    out = []
    for code in codes:
        if not isinstance(code, str) or code.upper() not in valid:
            raise ValueError(f"stage{stage} = {code!r} is not a stage-{stage} motor; "
                             f"valid codes: {', '.join(m.code for m in motors)}")
        out.append(valid[code.upper()])
    if not out:
        raise ValueError(f"stage{stage} = [] is empty; give at least one code")
    return out


def _grid(name, values, default):
    grid = default if values is None else np.atleast_1d(np.asarray(values, dtype=float))
    if grid.ndim != 1 or grid.size == 0:
        raise ValueError(f"{name} has shape {grid.shape}; expected a non-empty 1-D grid")
    if grid.size > MAX_GRID_POINTS:
        raise ValueError(f"{name} has {grid.size:,} points; at most {MAX_GRID_POINTS:,}")
    if not np.all(np.isfinite(grid)) or np.any(grid < 0):
        bad = grid[~(np.isfinite(grid) & (grid >= 0))][0]
        raise ValueError(f"{name} = {bad:g} is outside the valid range [0, inf)")
    return grid


def _live_members(pre, alive, motors, c1, c2, vehicle, scenario):
    """Engine inputs of the flights alive after coast 1, in the order (parent, stage2, coast2,
    stage3), a parent being a (stage-1 motor, coast-1 value) pair: (members, the `Shared`
    vehicle and scenario they all fly), the members' flat grid positions, and the children per
    parent."""
    m1s, m2s, m3s = motors
    nc1 = c1.size
    child = [a.ravel() for a in np.meshgrid(np.arange(len(m2s)), np.arange(c2.size),
                                            np.arange(len(m3s)), indexing="ij")]
    n_child = child[0].size
    par = np.repeat(alive, n_child)
    k2, kc, k3 = (np.tile(a, alive.size) for a in child)
    i1 = par // nc1

    def per_stage(attr):
        return np.stack([np.array([getattr(m, attr) for m in ms])[k]
                         for ms, k in ((m1s, i1), (m2s, k2), (m3s, k3))], -1)

    n = par.size
    design = Design(per_stage("isp_s"), per_stage("mdot_kgs"),
                    np.stack([c1[par % nc1], c2[kc]], -1))
    ends = np.zeros((n, N_PHASES, form_of(scenario).size))
    ends[:, :_BURN2] = pre.ends[par]
    ends_t = np.zeros((n, N_PHASES))
    ends_t[:, :_BURN2] = pre.ends_t[par]
    # Every field given, so that the burn-2 heads and the members that go on from them have
    # one structure (one executable).
    start = _kernel.Start(
        y0=pre.start_y[par], t0=pre.start_t[par], p0=np.full(n, _BURN2, np.int32), ends=ends,
        ends_t=ends_t, peak_r=pre.peak_r[par], status0=np.full(n, int(Status.RUNNING), np.int32),
        loads0=tuple(pre.loads[par, j] for j in range(4)),
        stop_phase=np.full(n, N_PHASES, np.int32), h0=np.full(n, _kernel.H_MAX_FIRST),
        tau0=np.zeros(n), iterations0=np.zeros(n, np.int32), kernel_y0=np.zeros(n, bool))
    veh, scn = _engine.broadcast_members(None, vehicle=vehicle, scenario=scenario)
    members = ((design, None, None, start), _engine.Shared(vehicle=veh, scenario=scn))
    return members, par * n_child + np.arange(n) % n_child, n_child


def _fly_live(members, group, *, mesh, chunk_size, progress, options):
    """Fly the members alive after coast 1 (`_live_members`: the members and their `Shared`
    inputs) from burn 2 on; returns the engine's (outputs, compile s, run s).

    Burn 2 depends only on the stage-1 and stage-2 motors and on coast 1, so each `group` of
    consecutive members (their coast-2 and stage-3 choices) flies it once, its first member
    for all: that member stops at the end of burn 2 (`stop_phase`), and every member of the
    group goes on from there as the kernel would have gone on in one run, bit for bit (the
    kernel-form state, the step carried into the next phase, the step count: tested).
    """
    members, shared = members
    n = members[3].t0.shape[0]
    if group == 1:
        return _engine.run_chunks(_engine.slicer(members), n, mesh=mesh, chunk_size=chunk_size,
                                  progress=progress, desc="sweep chunks", shared=shared,
                                  options=options)
    # One chunk size for both calls (one executable): the heads' size; the group's members
    # then fill at most `group` chunks of it.
    size = _engine.chunk_size_for(-(-n // group), chunk_size, mesh.devices.size)
    heads = jax.tree_util.tree_map(lambda a: np.asarray(a)[::group], members)
    n_heads = heads[3].t0.shape[0]
    heads = (*heads[:3], dataclasses.replace(heads[3],
                                             stop_phase=np.full(n_heads, _COAST2, np.int32)))
    burn2, compile_s, run_s = _engine.run_chunks(
        _engine.slicer(heads), n_heads, mesh=mesh, chunk_size=size,
        exact_size=True, progress=progress, desc="sweep burn 2", shared=shared, options=options)
    # Member i's head is i // group (np.repeat gathers those rows several times faster).
    burn2_rows = {k: np.repeat(v, group, axis=0)[:n] for k, v in burn2.items()}
    go = burn2_rows["status"] == int(Status.OK)
    # Every member goes on from its head's burnout; those of a group that ended in burn 2 start
    # with its final status (never integrated) and are given the head's flight below.
    start = dataclasses.replace(
        members[3], y0=burn2_rows["y"], kernel_y0=np.ones(n, bool), t0=burn2_rows["t"],
        p0=np.full(n, _COAST2, np.int32), ends=burn2_rows["ends"],
        ends_t=burn2_rows["ends_t"], peak_r=burn2_rows["peak_r"],
        status0=np.where(go, int(Status.RUNNING), burn2_rows["status"]).astype(np.int32),
        loads0=tuple(burn2_rows[k] for k in _kernel.LOAD_KEYS), h0=burn2_rows["h"],
        tau0=burn2_rows["tau"], iterations0=burn2_rows["iterations"])
    out, dt_compile, dt_run = _engine.run_chunks(
        _engine.slicer((*members[:3], start)), n, mesh=mesh, chunk_size=size, exact_size=True,
        progress=progress, desc="sweep chunks", shared=shared, options=options)
    # The phase ends up to burn 2 as the head's flight gave them (the kernel-form round trip of
    # a second start would round them); its accepted steps, burn 2's.
    out["ends"][:, :_COAST2] = burn2_rows["ends"][:, :_COAST2]
    out["ends_t"][:, :_COAST2] = burn2_rows["ends_t"][:, :_COAST2]
    out["steps"] += burn2_rows["steps"]
    dead = np.flatnonzero(~go)
    for k, v in burn2_rows.items():
        out[k][dead] = v[dead]
    compile_s += dt_compile
    run_s += dt_run
    return out, compile_s, run_s


def sweep(
    coast1_s=None,
    coast2_s=(0.0,),
    stage1: Sequence[str] | None = None,
    stage2: Sequence[str] | None = None,
    stage3: Sequence[str] | None = None,
    *,
    vehicle: Vehicle | None = None,
    scenario: Scenario | None = None,
    catalogue: Catalogue | None = None,
    rtol: float = 1e-8,
    atol: float = 1e-8,
    chunk_size: int = 65536,
    max_steps: int = 4096,
    first_cap: int = 32,
    straggler_div: int = _engine.KernelOptions.straggler_div,
    devices=None,
    progress: bool = False,
) -> SweepResult:
    """Fly every combination of the given motors and coasts (default: all 320 combinations,
    coast 1 = 0, 1, ..., 300 s, coast 2 = 0 s: 96,320 flights).

    coast1_s, coast2_s: coast grids, s (1-D, ≥ 0).
    stage1, stage2, stage3: motor codes per stage (default: every catalogue motor of the stage).
    rtol, atol: tolerances of the adaptive Dopri8 steps (normalised phase time, as in `fly`).
    chunk_size: flights per batched call; bounds memory (about 2 kB per flight).
    max_steps: step attempts per flight from burn 2 on; beyond them a flight is MAX_STEPS.
    first_cap, straggler_div: the kernel's straggler rounds; performance only (`KernelOptions`:
        a new first_cap is a value of the same compiled kernel).
    devices: JAX devices to shard the batch over (default: all).
    progress: show a tqdm bar over chunks.

    Never raises on a numerical failure: each flight has its own `status`.
    """
    if vehicle is not None and not isinstance(vehicle, Vehicle):
        raise ValueError(f"vehicle = {type(vehicle).__name__}: the sweep is the study's motor x "
                         "coast tool and flies only its three-stage Vehicle; fly a staged "
                         "vehicle with fly_staged or solve_ascent (docs/model.md, \"Planet and "
                         "staged vehicles\")")
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else static_atmosphere(scenario)
    if scenario.guidance is not None:
        # The sweep flies the shared prefix up to coast 1 once and its fixed coasts after it.
        raise ValueError("scenario.guidance: the sweep flies the design's fixed coasts; fly a "
                         "guided grid with fly_batch instead")
    catalogue = load_catalogue() if catalogue is None else catalogue
    c1 = _grid("coast1_s", coast1_s, np.arange(301, dtype=float))
    c2 = _grid("coast2_s", coast2_s, None)
    options = _engine.kernel_options(rtol=rtol, atol=atol, max_steps=max_steps,
                                     chunk_size=chunk_size, first_cap=first_cap,
                                     straggler_div=straggler_div)
    motors = tuple(_motors(catalogue, n, codes)
                   for n, codes in ((1, stage1), (2, stage2), (3, stage3)))
    n_flights = math.prod(len(m) for m in motors) * c1.size * c2.size
    if n_flights > MAX_SWEEP_FLIGHTS:
        counts = " x ".join(str(len(m)) for m in motors)
        raise ValueError(f"sweep of {n_flights:,} flights ({counts} motors x {c1.size:,} "
                         f"coast1_s x {c2.size:,} coast2_s) is more than the valid "
                         f"{MAX_SWEEP_FLIGHTS:,}; sweep fewer motors or coarser grids")
    mesh = _engine.mesh_of(devices)

    t0 = time.perf_counter()
    pre, compile_s = _run_prefix(motors[0], c1, vehicle, scenario)
    prefix_s = time.perf_counter() - t0 - compile_s
    alive = np.flatnonzero(pre.status == int(Status.OK))
    members, live_flat, n_child = _live_members(pre, alive, motors, c1, c2, vehicle, scenario)
    n_live = live_flat.size
    loop = None
    run_s = prefix_s
    if n_live:
        loop, dt_compile, dt_run = _fly_live(
            members, n_child // len(motors[1]), mesh=mesh, chunk_size=chunk_size,
            progress=progress, options=options)
        compile_s += dt_compile
        run_s += dt_run
    return _assemble(pre, loop, live_flat, n_child, motors, c1, c2, scenario, SweepTiming(
        compile_s=compile_s, run_s=run_s, n_flights=pre.status.size * n_child,
        n_integrated=n_live, n_devices=int(mesh.devices.size)))


def _assemble(pre, loop, live_flat, n_child, motors, c1, c2, scenario, timing):
    """The SweepResult from the prefix and the engine's outputs, in grid order.

    A flight that ended in the prefix is a copy of its parent's prefix row, so the states, globe
    positions and orbits are computed once per row (the engine's rows, then the prefix's) and
    each flight gathers its row: for the default grid that is 40,033 rows for 96,320 flights.
    """
    P = pre.status.size
    N = P * n_child
    (m1s, m2s, m3s), nc1, nc2 = motors, c1.size, c2.size
    # Computation order (stage1, coast1, stage2, coast2, stage3) → grid order.
    shape_comp = (len(m1s), nc1, len(m2s), nc2, len(m3s))
    perm = (0, 2, 4, 1, 3)

    def reorder(a):
        a = np.asarray(a).reshape(shape_comp + a.shape[1:])
        return a.transpose(perm + tuple(range(5, a.ndim))).reshape((N,) + a.shape[5:])

    n_live = 0 if loop is None else live_flat.size
    row = n_live + np.repeat(np.arange(P), n_child)
    row[live_flat] = np.arange(n_live)
    row = reorder(row)
    rows = _prefix_outputs(pre)
    if loop is not None:
        engine = dict(ends=loop["ends"], ends_t=loop["ends_t"], peak_r=loop["peak_r"],
                      loads=np.stack([loop[k] for k in _kernel.LOAD_KEYS], -1),
                      status=loop["status"], iterations=loop["iterations"])
        rows = {k: np.concatenate([engine[k], v]) for k, v in rows.items()}
    states = _engine.member_states(rows["ends"], rows["ends_t"], scenario)
    # np.take gathers rows of a 2-D array several times faster than a[row].
    final, phase_end, orbit = jax.tree_util.tree_map(lambda a: np.take(a, row, axis=0), states)
    out = {k: np.take(v, row, axis=0) for k, v in rows.items() if k != "ends"}

    g1, g2, g3, gc1, gc2 = np.meshgrid(np.arange(len(m1s)), np.arange(len(m2s)),
                                       np.arange(len(m3s)), np.arange(nc1), np.arange(nc2),
                                       indexing="ij")
    codes = [np.array([m.code for m in ms]) for ms in (m1s, m2s, m3s)]
    return SweepResult(
        stage1=codes[0][g1.ravel()], stage2=codes[1][g2.ravel()], stage3=codes[2][g3.ravel()],
        coast1_s=c1[gc1.ravel()], coast2_s=c2[gc2.ravel()],
        status=out["status"].astype(np.int32), t_s=out["ends_t"][:, -1], final=final,
        orbit=orbit, phase_end=phase_end, phase_end_t_s=out["ends_t"],
        max_alt_km=out["peak_r"] - R_EARTH_KM, iterations=out["iterations"],
        loads=Loads(*(out["loads"][:, j] for j in range(4))),
        grid_shape=(len(m1s), len(m2s), len(m3s), nc1, nc2), timing=timing)


def _prefix_outputs(pre):
    """What the engine outputs, for every prefix row as the flight it ends: its phase ends
    after burn 2's start all repeat its final state."""
    ends = np.repeat(pre.final_y[:, None, :], N_PHASES, axis=1)
    ends[:, :_BURN2] = pre.ends
    ends_t = np.repeat(pre.final_t[:, None], N_PHASES, axis=1)
    ends_t[:, :_BURN2] = pre.ends_t
    return dict(ends=ends, ends_t=ends_t, peak_r=pre.peak_r, loads=pre.loads, status=pre.status,
                iterations=np.zeros(pre.status.size, dtype=np.int32))
