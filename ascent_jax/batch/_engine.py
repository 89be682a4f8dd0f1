"""`fly_batch`: any batch of flights from liftoff, chunked and sharded over every JAX device.

Every array field of the design, the vehicle and the scenario may carry a leading batch axis
(n,); the others are shared by all members. Each member is flown by the kernel of
`ascent_jax.batch._kernel` with `fly`'s semantics (phases, impact, frozen states, late burnout)
and gets its own status; a failing member never disturbs another.

The batch is cut into chunks of a fixed size (the last one padded with copies of a real
member), and each chunk is sharded over a 1-D `Mesh` of the devices with `shard_map`: members
are independent, so devices never exchange anything, and the straggler rounds of the kernel stay
local to each device.
"""

import dataclasses
import math
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .._util import close_at_end
from ..flight import (
    N_PHASES,
    Flight,
    Loads,
    check_steering,
    flown_vehicle,
    form_of,
    inputs_finite,
    phase_plan,
)
from ..model import R_EARTH_KM, Design, Scenario, Status, Vehicle, orbit_of, static_atmosphere
from ..model.motors import KNOT_FIELDS
from ..runtime import compile_ahead, memo, release_if_crowded
from . import _kernel
from ._forms import kernel_form
from ._options import KernelOptions, KernelValues
from ._window import KernelMotors, kernel_tables, table_stages

__all__ = ["BatchFlight", "BatchTiming", "KernelOptions", "fly_batch"]


@dataclasses.dataclass(frozen=True)
class BatchTiming:
    """Wall times of a batched run, s. `compile_s`: tracing and XLA compilation (0 when the
    executable was cached); `run_s`: the batched calls themselves, without compilation."""

    compile_s: float
    run_s: float
    n_flights: int
    n_devices: int


class BatchFlight(Flight):
    """What `fly` returns, for every member of a batch (leading axis n, NumPy arrays), plus:

    iterations: step attempts of the batched kernel per member.
    timing: the `BatchTiming` of the run.
    """

    iterations: np.ndarray = None
    timing: BatchTiming | None = eqx.field(static=True, default=None)

    def __len__(self) -> int:
        return int(np.shape(self.status)[0])


# --------------------------------------------------------------------------------------------
# Batch shapes


# Fields whose one-member value is a vector (one entry per stage, coast or steering knot), by
# attribute path; every other array field of a Design, Vehicle or Scenario is a scalar per
# member.
_VECTOR_FIELDS = {Design: {("isp_s",), ("mdot_kgs",), ("coast_s",),
                          *(("motors", None, f) for f in KNOT_FIELDS)},
                  Vehicle: {("propellant_kg",), ("structure_kg",)},
                  Scenario: {("steering", "t_s"), ("steering", "angle_deg")}}


def _member_leaves(name: str, tree):
    """(field names, leaves, one member's ndim per leaf, treedef) of a Design/Vehicle/Scenario.
    A scenario's plain-function atmosphere becomes part of the structure (static_atmosphere)."""
    kind = next((k for k in _VECTOR_FIELDS if isinstance(tree, k)), None)
    if kind is None:
        raise TypeError(f"{name} is a {type(tree).__name__}; expected a Design, Vehicle or "
                        "Scenario")
    if kind is Scenario:
        tree = static_atmosphere(tree)
    flat, treedef = jax.tree_util.tree_flatten_with_path(tree)
    names = [name + jax.tree_util.keystr(path) for path, _ in flat]
    core = [1 if tuple(getattr(k, "name", None) for k in path) in _VECTOR_FIELDS[kind] else 0
            for path, _ in flat]
    return names, [leaf for _, leaf in flat], core, treedef


def batch_size(**trees) -> int | None:
    """The common leading batch size of the named pytrees (None when nothing is batched).

    Raises ValueError naming both fields when two batched fields disagree, or a field whose
    shape is neither one member's nor a batch of them.
    """
    n, where = None, None
    for name, tree in trees.items():
        names, leaves, cores, _ = _member_leaves(name, tree)
        for field, leaf, core in zip(names, leaves, cores, strict=True):
            shape = np.shape(leaf)
            if len(shape) == core:
                continue
            if len(shape) != core + 1:
                raise ValueError(f"{field} has shape {shape}; expected one member's shape "
                                 f"({core} dimension(s)) or a batch of them ({core + 1})")
            if shape[0] == 0:
                raise ValueError(f"{field} has batch size 0; a batch needs at least one member")
            if n is None:
                n, where = shape[0], field
            elif shape[0] != n:
                raise ValueError(f"{field} has batch size {shape[0]} but {where} has batch size "
                                 f"{n}; batched fields must agree")
    return n


def broadcast_members(n: int | None, **trees):
    """The pytrees with every array leaf broadcast to a leading axis of n members (NumPy);
    with n None, one member's leaves as NumPy arrays, as the members would have them."""
    out = []
    for name, tree in trees.items():
        _, leaves, cores, treedef = _member_leaves(name, tree)
        new = []
        for leaf, core in zip(leaves, cores, strict=True):
            a = np.asarray(leaf, dtype=float)
            if a.ndim == core and n is not None:
                a = np.broadcast_to(a, (n,) + a.shape)
            new.append(a)
        out.append(jax.tree_util.tree_unflatten(treedef, new))
    return tuple(out)


class Shared(eqx.Module):
    """What every member of a batch flies alike, placed once on every device (replicated)
    instead of once per member in every chunk; None where each member has its own.

    motors: three motor tables (MotorTable | None) of one member (`split_shared_motors`).
    vehicle, scenario: one member's (`broadcast_members(None, ...)`); a chunk then gives None
    for them.
    """

    motors: tuple | None = None
    vehicle: Vehicle | None = None
    scenario: Scenario | None = None
    kernel: KernelValues | None = None
    """The kernel's traced settings (`KernelOptions.values`), set by `run_chunks`."""


def shared_members(n: int, design, vehicle, scenario):
    """(design, vehicle, scenario) of a batch of n with a leading axis where batched and None
    where shared, and the `Shared` they fly: a vehicle or scenario with no batched field is
    shared, and so are motor tables that are one member's."""
    design, motors = split_shared_motors(design)
    trees = {"vehicle": vehicle, "scenario": scenario}
    alike = {k: batch_size(**{k: t}) is None for k, t in trees.items()}
    arrays = {k: broadcast_members(None if alike[k] else n, **{k: t})[0]
              for k, t in trees.items()}
    shared = Shared(motors, **{k: a for k, a in arrays.items() if alike[k]})
    return (broadcast_members(n, design=design)[0],
            *(None if alike[k] else arrays[k] for k in trees)), shared


# --------------------------------------------------------------------------------------------
# Chunks and compilation


def mesh_of(devices) -> Mesh:
    """A 1-D mesh ("batch",) over `devices` (default: every device of `jax.devices()`)."""
    devices = jax.devices() if devices is None else list(devices)
    if not devices:
        raise ValueError("devices = [] is empty; give at least one JAX device (or None for all)")
    return Mesh(np.array(devices), ("batch",))


def chunk_size_for(n: int, chunk_size: int, n_dev: int) -> int:
    """Members per chunk: `chunk_size` (at most what n needs), rounded up to a multiple of
    LANES × the device count, so that every device's share runs in whole vector lanes."""
    size = max(1, min(chunk_size, max(n, 1)))
    unit = _kernel.LANES * n_dev
    return int(math.ceil(size / unit) * unit)


def pad_rows(a, size: int):
    """`a` (NumPy, leading axis ≤ size) padded to `size` rows with copies of its first row: a
    real member, so the padding costs no extra steps and raises no flags."""
    a = np.asarray(a)
    if a.shape[0] == size:
        return a
    return np.concatenate([a, np.repeat(a[:1], size - a.shape[0], axis=0)], axis=0)


def compiled(fn, args, name: str | None = None):
    """AOT-compiled `fn` for these argument shapes (cached), and the seconds compiling took.
    With a `name` (which must fix everything static about `fn`), the traced computation is
    also kept in the compilation cache folder when that is on, so a later run skips tracing."""
    key = (id(fn), jax.tree_util.tree_structure(args),
           tuple((np.shape(a), str(getattr(a, "dtype", type(a))), str(getattr(a, "sharding", "")))
                 for a in jax.tree_util.tree_leaves(args)))
    t0 = time.perf_counter()
    built = []

    def build():
        built.append(True)
        # The function itself is kept with its executable, so that its id is never reused.
        return fn, (fn.lower(*args).compile() if name is None else compile_ahead(fn, args, name))

    _, exe = memo("executable", key, build)
    return exe, (time.perf_counter() - t0) if built else 0.0


def _liftoff_start(design, vehicle, scenario):
    """The kernel `Start` of one member at liftoff, and its phase plan."""
    plan = phase_plan(design, vehicle, scenario)
    form = form_of(scenario)
    y0 = form.initial(scenario.initial_state(vehicle), scenario)
    good = inputs_finite(plan, y0, vehicle, scenario)
    status0 = jnp.where(good, Status.RUNNING, Status.NONFINITE)
    none = jnp.full((), -jnp.inf)
    return _kernel.Start(
        y0=y0, t0=jnp.zeros(()), p0=jnp.array(0, jnp.int32),
        ends=jnp.zeros((N_PHASES, form.size)), ends_t=jnp.zeros(N_PHASES),
        peak_r=form.radius(y0), status0=status0,
        loads0=(none, jnp.zeros(()), none, jnp.zeros(()))), plan


def _member_init(design, vehicle, scenario, start, motors=None):
    """The kernel state of one member: from liftoff (start None) or from its given `Start`.
    `motors`: its KernelMotors (not batched), or None for constant-thrust stages."""
    # A stage that burns a motor table carries that motor's propellant, as in `fly`.
    vehicle = flown_vehicle(design, vehicle)
    if start is None:
        start, plan = _liftoff_start(design, vehicle, scenario)
    else:
        plan = phase_plan(design, vehicle, scenario)
    return _kernel.init_member(kernel_form(scenario), start, plan, vehicle, scenario, motors)


def with_motors(design: Design, motors) -> Design:
    """`design` flying `motors` (three MotorTable | None), without Design's input checks (for
    traced values)."""
    return eqx.tree_at(lambda d: d.motors, design, motors, is_leaf=lambda x: x is None)


def split_shared_motors(design: Design):
    """(design without motors, its motors) where the design's motor tables are one member's,
    shared by the whole batch; (design, None) otherwise. Shared tables travel once per chunk,
    replicated, instead of once per member."""
    if design.motors is None:
        return design, None
    tables = [m for m in design.motors if m is not None]
    if any(np.ndim(m.t_s) != 1 or np.ndim(m.exit_area_m2) != 0 for m in tables):
        return design, None
    return with_motors(design, None), design.motors


def _init_batch(design, vehicle, scenario, start, shared: Shared):
    """(the chunk's member states, its KernelMotors or None): `shared` motors for every
    member, or each member's own in design.motors, or none; the vehicle and scenario are each
    member's, or (None) the shared one."""
    axes = (0, None if vehicle is None else 0, None if scenario is None else 0, 0)
    vehicle = shared.vehicle if vehicle is None else vehicle
    scenario = shared.scenario if scenario is None else scenario
    motors = shared.motors if shared.motors is not None else design.motors
    if motors is None:
        return jax.vmap(_member_init, in_axes=axes)(design, vehicle, scenario, start), None
    stages = table_stages(motors)
    if shared.motors is not None:
        own = KernelMotors(kernel_tables(shared.motors), stages, batched=False)
        carry = jax.vmap(lambda d, v, s, st: _member_init(with_motors(d, shared.motors), v, s,
                                                          st, own), in_axes=axes)(
            design, vehicle, scenario, start)
        return carry, own

    # Each member's tables are built once: its init reads its own row of them.
    tables = jax.vmap(kernel_tables)(design.motors)

    def init(d, v, s, st, row):
        return _member_init(d, v, s, st, KernelMotors(row, stages, False))

    return (jax.vmap(init, in_axes=(*axes, 0))(design, vehicle, scenario, start, tables),
            KernelMotors(tables, stages, batched=True))


def chunk_function(mesh: Mesh, *, straggler_div: int):
    """The jitted, sharded function (live, design, vehicle, scenario, start, shared) → member
    outputs for one chunk. Every argument but `shared` is a pytree of arrays with a leading
    member axis (start may be None, and so may the vehicle and scenario where `shared` has
    them); `live` marks the real members, the others (padding) are never integrated. `shared`:
    the `Shared` inputs every member flies, replicated on every device, with the kernel's
    traced settings. One function per group shape (`straggler_div`) and mesh.
    """
    key = (straggler_div, tuple(mesh.devices.flat))
    return memo("engine_chunk", key, lambda: _chunk_function(mesh, straggler_div=straggler_div))


def _chunk_function(mesh, *, straggler_div):
    spec = PartitionSpec("batch")

    def local(live, design, vehicle, scenario, start, shared):
        carry, motors = _init_batch(design, vehicle, scenario, start, shared)
        # Padding starts finished: the straggler rounds only ever pick pending members,
        # so a chunk that is mostly padding costs about what its real members cost.
        carry = carry.replace(status=jnp.where(live, carry.status, Status.OK).astype(jnp.int32))
        form = kernel_form(shared.scenario if scenario is None else scenario)
        k = shared.kernel
        return _kernel.run_batch(carry, form, first_cap=k.first_cap, max_steps=k.max_steps,
                                 straggler_div=straggler_div, rtol=k.rtol, atol=k.atol,
                                 motors=motors)

    sharded = jax.shard_map(local, mesh=mesh, in_specs=(spec,) * 5 + (PartitionSpec(),),
                            out_specs=spec, check_vma=False)
    return jax.jit(sharded, out_shardings=NamedSharding(mesh, spec))


def run_chunks(make_chunk, n: int, *, mesh, chunk_size, options: KernelOptions,
               progress=False, desc="flights", after_chunk=None, shared=None,
               exact_size=False):
    """Fly `n` members chunk by chunk; `make_chunk(lo, hi)` gives the members lo .. hi − 1 as
    a tuple (design, vehicle, scenario, start) of NumPy pytrees with leading axis hi − lo
    (None for a vehicle or scenario that `shared` has; start: a `_kernel.Start`, or None for
    liftoff).

    Chunk k + 1 is built and dispatched before chunk k is fetched, so the host's work overlaps
    the devices'. `after_chunk(outputs so far, count)`, if given, is called after each fetched
    chunk and may return True to stop there (then nothing is dispatched ahead). `shared`: the
    `Shared` inputs every member flies (None: none), placed once on every device.
    `exact_size`: every chunk has `chunk_size` rows (a multiple of LANES × devices) even where n
    needs fewer, so that a call with fewer members reuses the executable of a larger one.
    `options`: the kernel's settings; all but `straggler_div` travel with `shared` as values.

    Returns (outputs as NumPy arrays with leading axis = members flown, compile seconds, run
    seconds).
    """
    fn = chunk_function(mesh, straggler_div=options.straggler_div)
    name = f"engine_chunk-straggler_div={options.straggler_div}"
    size = chunk_size if exact_size else chunk_size_for(n, chunk_size, mesh.devices.size)
    sharding = NamedSharding(mesh, PartitionSpec("batch"))
    shared = Shared() if shared is None else shared
    shared = jax.device_put(dataclasses.replace(shared, kernel=options.values()),
                            NamedSharding(mesh, PartitionSpec()))

    def place(lo):
        hi = min(lo + size, n)
        live = np.arange(size) < hi - lo
        members = jax.tree_util.tree_map(lambda a: pad_rows(a, size), make_chunk(lo, hi))
        return (*jax.device_put((live, *members), sharding), shared), hi - lo

    def dispatch(lo):
        args, count = first if lo == 0 else place(lo)
        return exe(*args), count

    t0 = time.perf_counter()
    first = place(0)
    release_if_crowded()
    exe, compile_s = compiled(fn, first[0], name)
    starts = list(range(0, n, size))
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(starts), desc=desc, unit="chunk")
    outs, flown = [], 0
    pending = dispatch(0)
    for k in range(len(starts)):
        ahead = None
        if after_chunk is None and k + 1 < len(starts):
            ahead = dispatch(starts[k + 1])
        out, count = pending
        outs.append(jax.tree_util.tree_map(lambda a, c=count: a[:c], to_host(out)))
        flown += count
        if bar is not None:
            bar.update(1)
        if after_chunk is not None and after_chunk(outs, flown):
            break
        pending = ahead if ahead is not None else (
            dispatch(starts[k + 1]) if k + 1 < len(starts) else None)
    close_at_end(bar)
    merged = jax.tree_util.tree_map(lambda *a: np.concatenate(a), *outs)
    return merged, compile_s, time.perf_counter() - t0 - compile_s


def to_host(tree):
    """NumPy copies of the arrays of `tree`. An array sharded over devices of several processes
    (after `jax.distributed.initialize`) is gathered from all of them, so that every process
    holds the whole result."""
    def fetch(a):
        if isinstance(a, jax.Array) and not a.is_fully_addressable:
            from jax.experimental import multihost_utils

            return np.asarray(multihost_utils.process_allgather(a, tiled=True))
        return np.asarray(a)

    return jax.tree_util.tree_map(fetch, tree)


def slicer(members):
    """`make_chunk` for members already built (NumPy pytrees with a leading axis)."""
    return lambda lo, hi: jax.tree_util.tree_map(lambda a: a[lo:hi], members)


END_ROWS = 4096
"""Rows of one call of `_end_states`: every batch is cut into (padded) blocks of this many, so
one compiled program serves every batch size instead of one per n."""


def member_states(ends, ends_t, scenario):
    """(final State (n,), phase-end State (n, 6), final OrbitalElements (n,)) of flight-form
    phase ends (n, 6, size) at times (n, 6), NumPy, for a scenario whose array fields have a
    leading axis n (or none). Computed in blocks of END_ROWS rows, the last one padded with
    copies of a real row, so that every n runs the same compiled program."""
    n = int(np.shape(ends_t)[0])
    (scenario,) = broadcast_members(n, scenario=scenario)
    parts = []
    for lo in range(0, max(n, 1), END_ROWS):
        hi = min(lo + END_ROWS, n)

        def rows(a, lo=lo, hi=hi):
            return pad_rows(np.asarray(a)[lo:hi], END_ROWS)

        out = _end_states(jnp.asarray(rows(ends)), jnp.asarray(rows(ends_t)),
                          jax.tree_util.tree_map(rows, scenario))
        parts.append(jax.tree_util.tree_map(lambda a, k=hi - lo: np.asarray(a)[:k],
                                            jax.device_get(out)))
    return jax.tree_util.tree_map(lambda *a: np.concatenate(a), *parts)


@eqx.filter_jit
def _end_states(ends, ends_t, scenario):
    # One compiled pass: eagerly, the globe positions and elements of every phase end of a
    # 96,320-flight sweep were ~60 separate array operations, a third of the sweep's time.
    n = ends_t.shape[0]
    site = tuple(jnp.broadcast_to(jnp.asarray(a, dtype=float), (n,))[:, None]
                 for a in scenario.site_rad())
    phase_end = form_of(scenario).to_state(ends, ends_t, scenario, site=site)
    final = jax.tree_util.tree_map(lambda a: a[:, -1], phase_end)
    return final, phase_end, orbit_of(final, scenario.mu_km3_s2)


def check_kernel_steering(design, scenario) -> None:
    """ValueError where a scenario's steering cannot fly: closed-loop steering of the Cartesian
    form or of motor tables (`flight.check_steering`, as in `fly`), or a recorded
    `CycleSteering`, which the batched kernel does not step onto (re-fly it with `fly`)."""
    from ..model import CycleSteering

    check_steering(design, scenario)
    if isinstance(scenario.steering, CycleSteering):
        raise ValueError("scenario.steering is a CycleSteering (a guided flight's record): the "
                         "batched kernel does not step onto its cycles; re-fly it with fly")


def flight_from_outputs(out, scenario, timing: BatchTiming | None) -> BatchFlight:
    """Assemble the kernel's member outputs (NumPy) into a BatchFlight; `scenario` has the
    members' fields (leading axis n, or shared)."""
    final, phase_end, orbit = member_states(out["ends"], out["ends_t"], scenario)
    controls = out.get("controls")
    if controls is not None and scenario.steering is not None:
        # The record's base: the open-loop steering outside its windows, as `fly` returns it.
        controls = eqx.tree_at(lambda p: p.base, controls, scenario.steering,
                               is_leaf=lambda x: x is None)
    return BatchFlight(
        status=out["status"].astype(np.int32), t_s=out["ends_t"][:, -1], final=final,
        orbit=orbit, phase_end_t_s=out["ends_t"], phase_end=phase_end,
        max_alt_km=out["peak_r"] - R_EARTH_KM, num_steps=out["steps"], trajectory=None,
        loads=Loads(*(out[k] for k in _kernel.LOAD_KEYS)),
        iterations=out["iterations"], timing=timing, controls=controls,
        earth_rotation_rad_s=scenario.earth_rotation_rad_s)


# --------------------------------------------------------------------------------------------
# The public entry


def fly_batch(
    design: Design,
    vehicle: Vehicle | None = None,
    scenario: Scenario | None = None,
    *,
    rtol: float = 1e-8,
    atol: float = 1e-8,
    max_steps: int = 4096,
    chunk_size: int = 32768,
    first_cap: int = KernelOptions.first_cap,
    straggler_div: int = KernelOptions.straggler_div,
    devices=None,
    progress: bool = False,
) -> BatchFlight:
    """Fly a batch of flights from liftoff to t_final (or impact), each with its own status.

    design, vehicle, scenario: as for `fly`; any array field may have a leading axis (n,)
        (e.g. `Vehicle(..., payload_kg=np.linspace(0, 80, n))`), the others are shared.
    rtol, atol: tolerances of the adaptive Dopri8 steps, in normalised phase time as in `fly`.
    max_steps: step attempts per flight over all phases; a flight that needs more ends with
        status MAX_STEPS, frozen where it stopped.
    chunk_size: members per batched call (memory about 2 kB per member).
    first_cap, straggler_div: the kernel's straggler rounds (performance only); see
        `KernelOptions`. Tolerances, step limits and first_cap are values of one compiled
        kernel; only a new straggler_div or chunk shape compiles another.
    devices: JAX devices to shard each chunk over (default: all).
    progress: show a tqdm bar over chunks.

    Returns a `BatchFlight`: `fly`'s `Flight` with a leading axis n (NumPy), the kernel's
    iteration counts and the run's timing. Never raises on a numerical failure.
    """
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else static_atmosphere(scenario)
    check_kernel_steering(design, scenario)
    options = kernel_options(rtol=rtol, atol=atol, max_steps=max_steps, chunk_size=chunk_size,
                             first_cap=first_cap, straggler_div=straggler_div)
    n = batch_size(design=design, vehicle=vehicle, scenario=scenario) or 1
    members, shared = shared_members(n, design, vehicle, scenario)
    mesh = mesh_of(devices)
    out, compile_s, run_s = run_chunks(
        slicer((*members, None)), n, mesh=mesh, chunk_size=chunk_size, options=options,
        progress=progress, shared=shared, desc="flights")
    timing = BatchTiming(compile_s=compile_s, run_s=run_s, n_flights=n,
                         n_devices=int(mesh.devices.size))
    return flight_from_outputs(out, broadcast_members(n, scenario=scenario)[0], timing)


def kernel_options(*, chunk_size, **options) -> KernelOptions:
    """The `KernelOptions` of an entry point's keywords, with `chunk_size` checked beside them
    (ValueError naming the keyword, its value and the valid range)."""
    from .._util import check_count

    check_count("chunk_size", chunk_size)
    return KernelOptions(**options)
