"""Monte Carlo dispersion analysis: how likely is orbit insertion when everything is a little off?

`monte_carlo` draws n samples of the dispersed parameters around a nominal design (see
`ascent_jax.batch._dispersions` for the spec and the reproducibility of the draws), flies them
all from liftoff with the batched engine, chunk by chunk, and judges each by the reach
criterion (`ascent_jax.reached`). It reports the insertion probability with a Wilson 95 %
interval and percentiles of the orbit and of the burnout states, and can stop early once the
interval is narrow enough.

Sample i's parameters are the same bits whatever n, the chunk size or the device count. Its
outcome is the same to about 1e-9 relative with the same status: XLA may round the same
arithmetic differently for another batch shape or device count (the tests bound it).
"""

import dataclasses
import math
import time
from collections.abc import Mapping

import numpy as np

from .._util import check_count, check_range, json_number, numeric_repr
from ..flight import BURN_PHASES
from ..model import (
    PARAMETERS,
    TARGET,
    Design,
    OrbitTarget,
    Scenario,
    Vehicle,
    nominal,
    reached,
    set_values,
    static_atmosphere,
    status_name,
)
from . import _engine
from ._dispersions import DEFAULT_DISPERSIONS, Dispersions, sample_values
from ._grains import check_grains, compile_dispersed, dispersed_tables, grain_stages

__all__ = [
    "CONTROL_COLUMNS", "CONTROL_SAMPLES", "DESIGN_COLUMNS", "MonteCarloResult", "draw_members",
    "monte_carlo", "wilson_interval",
]

DESIGN_COLUMNS = ("isp1_s", "isp2_s", "isp3_s", "mdot1_kgs", "mdot2_kgs", "mdot3_kgs",
                  "coast1_s", "coast2_s")
"""Sample-table columns that every Monte Carlo run records, dispersed or not."""

PERCENTILES = (1, 5, 25, 50, 75, 95, 99)
"""Percentile levels of the summary, %."""

_Z95 = 1.959963984540054  # the 97.5 % quantile of N(0, 1)

CONTROL_COLUMNS = ("sample", "stage", "t_s", "angle_deg", "rate_deg_s", "yaw_deg")
"""controls.csv's columns: each guidance cycle of a steered sample (docs/model.md,
"Closed-loop steering"; `MonteCarloResult.control_rows`)."""
CONTROL_SAMPLES = 1000
"""controls.csv holds every cycle of the first this many samples and of every failed one."""

MAX_SAMPLES = 10_000_000
"""The most samples one run may draw: its results take about 500 bytes per sample (5 GB)."""

SEED_MAX = 2**63 - 1
"""The largest random seed (a JAX key holds a 64-bit signed seed)."""


def wilson_interval(k: int, n: int, z: float = _Z95) -> tuple[float, float]:
    """Wilson score interval (low, high) of a binomial proportion k/n (95 % for the default z).

    Why Wilson rather than p ± z√(p(1−p)/n): it stays inside [0, 1] and keeps its coverage
    when k is 0 or n, which a good design makes the common case.
    """
    if n <= 0:
        return 0.0, 1.0
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2.0 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


class InsertionTally:
    """The insertion probability of a Monte Carlo result with fields `n` and `inserted` (n,),
    and its Wilson 95 % interval: one home for both, the study's and a staged vehicle's."""

    def __repr__(self) -> str:
        return numeric_repr(self)

    @property
    def probability(self) -> float:
        return float(np.mean(self.inserted)) if self.n else 0.0

    @property
    def interval(self) -> tuple[float, float]:
        """Wilson 95 % interval of the insertion probability."""
        return wilson_interval(int(np.sum(self.inserted)), self.n)


@dataclasses.dataclass(frozen=True, repr=False)
class MonteCarloResult(InsertionTally):
    """The outcome of `monte_carlo`.

    samples: parameter name → values (n,): every DESIGN_COLUMNS entry and every dispersed one.
    flight: the `BatchFlight` of every sample (status, final state, orbit, phase ends, peak).
    inserted: the reach criterion per sample (n,).
    """

    n: int
    seed: int
    dispersions: Dispersions
    samples: dict
    flight: _engine.BatchFlight
    inserted: np.ndarray
    target: OrbitTarget
    compile_s: float
    run_s: float
    wall_s: float
    stopped_early: bool
    n_requested: int

    def percentiles(self) -> dict:
        """Percentiles (PERCENTILES, nearest rank, so that an unbound orbit's ra = inf is a
        value and not a NaN) of the orbit and the burnout states over all samples."""
        f = self.flight
        columns = dict(rp_km=f.orbit.rp_km, ra_km=f.orbit.ra_km, a_km=f.orbit.a_km,
                       e=f.orbit.e, max_q_kPa=f.loads.max_q_kPa, max_axial_g=f.loads.max_axial_g)
        for stage, k in enumerate(BURN_PHASES, start=1):
            ends = f.phase_end
            columns[f"burnout{stage}_r_km"] = ends.r_km[:, k]
            columns[f"burnout{stage}_V_kms"] = ends.V_kms[:, k]
            columns[f"burnout{stage}_gamma_deg"] = np.rad2deg(ends.gamma_rad[:, k])
            columns[f"burnout{stage}_t_s"] = f.phase_end_t_s[:, k]
        out = {}
        for name, values in columns.items():
            q = np.percentile(np.asarray(values, dtype=float), PERCENTILES, method="nearest")
            out[name] = {f"p{p:g}": json_number(v) for p, v in zip(PERCENTILES, q, strict=True)}
        return out

    def control_rows(self, first: int = CONTROL_SAMPLES):
        """(sample, stage, t_s, angle_deg, rate_deg_s, yaw_deg) of every guidance cycle of the
        first `first` samples and of every sample that did not reach the orbit, in sample
        order: the rows of a steered run's controls.csv (CONTROL_COLUMNS); none unsteered."""
        c = self.flight.controls
        if c is None:
            return
        t, a, r, k = (np.asarray(x, dtype=float) for x in (c.t_s, c.angle_deg, c.rate_deg_s,
                                                           c.in_plane))
        yaw = np.rad2deg(np.arccos(np.clip(k, 0.0, 1.0)))
        for i in range(self.n):
            if i < first or not self.inserted[i]:
                for w, j in zip(*np.nonzero(np.isfinite(t[i])), strict=True):
                    yield (i, int(w) + 2, *(float(x[i, w, j]) for x in (t, a, r, yaw)))

    def status_counts(self) -> dict:
        names, counts = np.unique(self.flight.status, return_counts=True)
        return {status_name(s): int(c) for s, c in zip(names, counts, strict=True)}

    def summary(self) -> dict:
        """The run as plain data, as `summary.json` holds it."""
        low, high = self.interval
        return dict(
            n=self.n, n_requested=self.n_requested, stopped_early=self.stopped_early,
            seed=self.seed, inserted=int(np.sum(self.inserted)), probability=self.probability,
            ci_low=low, ci_high=high, ci_level=0.95, wall_s=self.wall_s,
            compile_s=self.compile_s, run_s=self.run_s, statuses=self.status_counts(),
            target=dict(rp_km=float(self.target.rp_km), ra_km=float(self.target.ra_km)),
            criterion=self.target.criterion(),
            percentiles=self.percentiles(), dispersions=self.dispersions.as_dict())


def _nominals(names, design, vehicle, scenario):
    out = {}
    for name in names:
        value = np.asarray(nominal(name, design, vehicle, scenario), dtype=float)
        if value.ndim:
            raise ValueError(f"{name} has a batch shape {value.shape}; monte_carlo takes one "
                             "nominal design, vehicle and scenario")
        out[name] = float(value)
    return out


def monte_carlo(
    design: Design,
    dispersions: Dispersions | Mapping | None = None,
    n: int = 10_000,
    seed: int = 0,
    *,
    vehicle: Vehicle | None = None,
    scenario: Scenario | None = None,
    target: OrbitTarget = TARGET,
    max_half_width: float | None = None,
    rtol: float = 1e-8,
    atol: float = 1e-8,
    chunk_size: int = 16384,
    first_cap: int = 56,
    straggler_div: int = _engine.KernelOptions.straggler_div,
    devices=None,
    progress: bool = False,
    grains=None,
) -> MonteCarloResult:
    """Fly n dispersed samples of `design` from liftoff and judge each by the reach criterion.

    dispersions: a `Dispersions` spec or a mapping name → distribution (default
        `DEFAULT_DISPERSIONS`). The nominal values are those of design, vehicle and scenario.
    n, seed: sample count (at most MAX_SAMPLES) and random seed (in [0, SEED_MAX]); sample i's
        draws depend only on (seed, i).
    max_half_width: stop after the first chunk at which the Wilson 95 % interval's half-width
        is at most this (a probability, e.g. 0.005); None runs all n.
    rtol, atol, chunk_size, first_cap, straggler_div, devices: as for `fly_batch`.
    grains: three entries (GrainMotor | None): the grain that a table stage of `design` was
        simulated from, needed to disperse its burn_rate_scale{n}, propellant_density_scale{n}
        or throat_scale{n}; each sample's grain is then simulated again (`_grains`).

    A design's motor tables (thrust curves, grains) fly as in `fly_batch`; their stages' Isp,
    mass flow and propellant come from the tables, so dispersing those is refused. A sample's
    numerical failure is its status; the run never raises on one.
    """
    t_start = time.perf_counter()
    vehicle, scenario, spec = _inputs(vehicle, scenario, dispersions)
    options = _check_run(n, seed, max_half_width, rtol=rtol, atol=atol, chunk_size=chunk_size,
                         first_cap=first_cap, straggler_div=straggler_div)
    _check_table_stages(design, spec)
    grains = check_grains(grains, design, spec)
    noms = _checked_nominals(design, vehicle, scenario, spec)
    _engine.check_kernel_steering(design, scenario)
    if scenario.guidance is not None and scenario.guidance.steer:
        _check_steered_target(target)
    # Tables that no sample changes travel once per chunk (`fly_batch`); a dispersed grain's
    # are each sample's own.
    shared = None
    if not grain_stages(spec):
        design, motors = _engine.split_shared_motors(design)
        shared = _engine.Shared(motors=motors)
    mesh = _engine.mesh_of(devices)
    size = _engine.chunk_size_for(n, chunk_size, mesh.devices.size)

    drawn, sampler = [], {}
    # The sampler's compilation counts as compile time, as the engine's does; so does that of
    # a dispersed grain's simulation.
    sample_values(spec, noms, seed, 0, 1, sampler)
    grains_compile_s = sum(compile_dispersed(grains[stage], stage, size, mesh)
                           for stage in grain_stages(spec))

    def make_chunk(lo, hi):
        values = sample_values(spec, noms, seed, lo, hi)
        drawn.append(values)
        d, v, s = _sampled(values, design, vehicle, scenario, grains, hi - lo, size, mesh)
        return (*_engine.broadcast_members(hi - lo, design=d, vehicle=v, scenario=s), None)

    def enough(outs, flown):
        # Without dispatch ahead, chunk k's draws are drawn[k].
        inserted = sum(int(np.sum(_inserted(o, target, _members(
            dv, design, vehicle, scenario, len(o["status"]))))) for o, dv in zip(outs, drawn,
                                                                                  strict=False))
        low, high = wilson_interval(inserted, flown)
        return 0.5 * (high - low) <= max_half_width

    merged, compile_s, run_s = _engine.run_chunks(
        make_chunk, n, mesh=mesh, chunk_size=size, progress=progress, desc="samples",
        after_chunk=None if max_half_width is None else enough, shared=shared, options=options)
    return _result(merged, drawn, spec, noms, design, vehicle, scenario, target, seed=seed,
                   n_requested=n,
                   compile_s=compile_s + sampler.get("compile_s", 0.0) + grains_compile_s,
                   run_s=run_s, t_start=t_start)


def _inputs(vehicle, scenario, dispersions):
    """(vehicle, scenario, Dispersions) with `monte_carlo`'s defaults for None."""
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else static_atmosphere(scenario)
    spec = DEFAULT_DISPERSIONS if dispersions is None else (
        dispersions if isinstance(dispersions, Dispersions) else Dispersions(dispersions))
    return vehicle, scenario, spec


def _checked_nominals(design, vehicle, scenario, spec) -> dict:
    """The nominal value of every design column and dispersed name, each checked against the
    spec's domain."""
    noms = _nominals(list(dict.fromkeys([*DESIGN_COLUMNS, *spec])), design, vehicle, scenario)
    spec.check_domain(noms)
    return noms


def _check_steered_target(target) -> None:
    """ValueError for a target a steered Monte Carlo cannot judge."""
    if target.inclination_deg is not None:
        raise ValueError(f"target.inclination_deg = {target.inclination_deg:g}: a steered "
                         "flight's yaw turns its plane, which the planar equations do not "
                         "follow, so its inclination cannot be judged; leave the target's "
                         "inclination out")


_TABLE_SET = ("isp{}_s", "mdot{}_kgs", "isp_scale{}", "mdot_scale{}", "propellant{}_kg")


def _check_table_stages(design, spec) -> None:
    """ValueError where the spec disperses what a table stage takes from its table (Isp, mass
    flow, propellant): the dispersion would change nothing that flies."""
    if design.motors is None:
        return
    for i, table in enumerate(design.motors):
        if table is None:
            continue
        for name in (pattern.format(i + 1) for pattern in _TABLE_SET):
            if name in spec:
                raise ValueError(f"dispersions: {name!r}: stage {i + 1} burns a motor table "
                                 "(its thrust curve or grain sets Isp, mass flow and "
                                 "propellant); disperse a grain's burn_rate_scale, "
                                 "propellant_density_scale or throat_scale instead")


def _sampled(values, design, vehicle, scenario, grains, n, rows=None, mesh=None):
    """(design, vehicle, scenario) of n samples with the drawn `values`: the named parameters
    set, and each dispersed grain stage's tables simulated again (`rows`, `mesh`: as for
    `dispersed_tables`)."""
    stages = grain_stages(values)
    plain = {k: v for k, v in values.items() if not any(k in p for p in stages.values())}
    d, v, s = set_values(plain, design, vehicle, scenario)
    if stages:
        motors = list(d.motors)
        for stage in stages:
            motors[stage] = dispersed_tables(grains[stage], stage, values, n, rows, mesh)
        d = _engine.with_motors(d, tuple(motors))
    return d, v, s


def _check_run(n, seed, max_half_width, **options) -> _engine.KernelOptions:
    """The run's KernelOptions; ValueError naming the argument, its value and the valid
    range."""
    check_count("n", n, 1, MAX_SAMPLES)
    check_count("seed", seed, 0, SEED_MAX)
    if max_half_width is not None:
        check_range("max_half_width", max_half_width, 0.0, 0.5, lo_open=True)
    return _engine.kernel_options(**options)


def _result(merged, drawn, spec, noms, design, vehicle, scenario, target, *, seed, n_requested,
            compile_s, run_s, t_start) -> MonteCarloResult:
    """The MonteCarloResult of the flown members `merged` (NumPy outputs of the engine) and
    their draws, chunk by chunk (`drawn`)."""
    done = int(merged["status"].shape[0])
    values = {name: np.concatenate([dv[name] for dv in drawn])[:done] for name in spec}
    flight = _engine.flight_from_outputs(
        merged, _members(values, design, vehicle, scenario, done), None)
    return _judged(flight, values, spec, noms, target, seed=seed, n_requested=n_requested,
                   compile_s=compile_s, run_s=run_s, t_start=t_start)


def _judged(flight, values, spec, noms, target, *, seed, n_requested, compile_s, run_s,
            t_start) -> MonteCarloResult:
    """The MonteCarloResult of the flown samples `flight` (a BatchFlight) with their drawn
    `values`, judged by the target's criterion."""
    done = len(flight)
    samples = {name: np.full(done, noms[name]) for name in DESIGN_COLUMNS} | values
    samples = {name: samples[name] for name in PARAMETERS if name in samples}
    return MonteCarloResult(
        n=done, seed=int(seed), dispersions=spec, samples=samples, flight=flight,
        inserted=reached(flight.status, flight.orbit.rp_km, flight.orbit.ra_km, target,
                         inclination_rad=flight.orbit.inclination_rad),
        target=target, compile_s=compile_s, run_s=run_s,
        wall_s=time.perf_counter() - t_start, stopped_early=done < n_requested,
        n_requested=int(n_requested))


def _members(values, design, vehicle, scenario, n):
    """The scenario of n samples (leading axis n) with the drawn `values`."""
    scenario_only = {k: v for k, v in values.items() if PARAMETERS[k].tree == "scenario"}
    _, _, sampled = set_values(scenario_only, design, vehicle, scenario)
    return _engine.broadcast_members(n, scenario=sampled)[0]


def _inserted(out, target, scenario_members):
    flight = _engine.flight_from_outputs(out, scenario_members, None)
    return reached(flight.status, flight.orbit.rp_km, flight.orbit.ra_km, target,
                   inclination_rad=flight.orbit.inclination_rad)


def draw_members(design: Design, dispersions: Dispersions | Mapping | None = None,
                 n: int = 1000, seed: int = 0, *, vehicle: Vehicle | None = None,
                 scenario: Scenario | None = None):
    """(design, vehicle, scenario) of `monte_carlo`'s first n samples of `dispersions`
    (default `DEFAULT_DISPERSIONS`) at `seed`, batched (leading axis n), without flying them:
    the same draws, for `jax.vmap(fly)` (e.g. to differentiate through fixed samples).
    Constant-thrust stages only (a dispersed grain is simulated by `monte_carlo` itself)."""
    vehicle, scenario, spec = _inputs(vehicle, scenario, dispersions)
    check_count("n", n, 1, MAX_SAMPLES)
    check_count("seed", seed, 0, SEED_MAX)
    if design.motors is not None:
        raise ValueError("draw_members: the design burns motor tables; draw_members gives "
                         "constant-thrust stages only (monte_carlo flies tables)")
    noms = _checked_nominals(design, vehicle, scenario, spec)
    values = sample_values(spec, noms, seed, 0, n)
    d, v, s = _sampled(values, design, vehicle, scenario, None, n)
    return _engine.broadcast_members(n, design=d, vehicle=v, scenario=s)


def sample_members(result: MonteCarloResult, indices, design: Design,
                   vehicle: Vehicle | None = None, scenario: Scenario | None = None,
                   grains=None):
    """(design, vehicle, scenario) of the samples `indices`, batched, to re-fly them (e.g. with
    `fly(..., n_save=...)` for their trajectories); `grains` as given to `monte_carlo`."""
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else static_atmosphere(scenario)
    idx = np.asarray(indices)
    values = {name: result.samples[name][idx] for name in result.dispersions}
    grains = check_grains(grains, design, values)
    d, v, s = _sampled(values, design, vehicle, scenario, grains, idx.size)
    return _engine.broadcast_members(idx.size, design=d, vehicle=v, scenario=s)
