"""Many flights of one staged vehicle (docs/model.md, "Planet and staged vehicles"): a batch
of designs (each member its own coasts, cutoffs, attitude knots and payload), deviations, sites
and planets, flown by `fly_staged` under `vmap` in chunks, each chunk's members split over
every JAX device.

Every member's adaptive solve takes its own steps (the loop runs until the slowest member of
its chunk is done, the others masked), so a member's result does not depend on its partners,
and a failure is that member's status.

The vehicle fixes the phase plan, so it is part of the program; everything else is a value
(the tolerances too). One program per vehicle (equal vehicles share it), batch structure and
chunk size is kept (`runtime.memo`), so a second call with new values compiles nothing.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import NamedSharding, PartitionSpec

from ..flight import StagedDesign, StagedDeviation, StagedFlight, fly_staged, staged_plan
from ..model import EARTH, LaunchSite, Planet, StagedVehicle
from ..runtime import memo
from ._engine import mesh_of

__all__ = ["fly_staged_batch"]


def _batch_size(tree) -> int:
    sizes = {np.shape(leaf)[0] for leaf in jax.tree.leaves(tree) if np.ndim(leaf) > 0}
    if len(sizes) > 1:
        raise ValueError(f"the batch's leading sizes differ: {sorted(sizes)}; give every "
                         "batched field the same number of members")
    return sizes.pop() if sizes else 1


def value_key(tree):
    """A hashable key of a pytree by value: its structure (static fields included) and the
    bytes of every leaf."""
    leaves, treedef = jax.tree.flatten(tree)
    return treedef, tuple((np.asarray(x).dtype.str, np.shape(x), np.asarray(x).tobytes())
                          for x in leaves)


def _as_batch(designs: StagedDesign, n: int, n_free: int) -> StagedDesign:
    """`designs` with its free values (n, F) and payloads (n,) spelled out (the vehicle's own
    where None), so that every member is a row of the same arrays."""
    free = designs.free
    if free is not None:
        free = jnp.broadcast_to(jnp.asarray(free, dtype=float), (n, n_free))
    payload = designs.payload_kg
    if payload is not None:
        payload = jnp.broadcast_to(jnp.asarray(payload, dtype=float), (n,))
    attitude = designs.attitude
    if attitude is not None and np.ndim(attitude.pitch_deg) == 2:  # one program for all
        attitude = jax.tree.map(lambda x: jnp.broadcast_to(x, (n, *np.shape(x))), attitude)
    return StagedDesign(free=free, attitude=attitude, payload_kg=payload)


def _axes(tree):
    """vmap axes of a tree: 0 on every array leaf (it has the member axis), None on a scalar
    (one for all)."""
    return jax.tree.map(lambda x: 0 if np.ndim(x) > 0 else None, tree)


def _program(vehicle, axes):
    """The compiled batch of `vehicle` for the vmap axes `axes` (memoised by value)."""
    def build():
        @eqx.filter_jit
        def run(d, dev, s, p, tol):
            def one(dd, vv, ss, pp):
                return fly_staged(vehicle, dd, site=ss, planet=pp, rtol=tol[0], atol=tol[1],
                                  deviation=vv)
            return jax.vmap(one, in_axes=axes)(d, dev, s, p)
        return run

    return memo("staged_batch", (value_key(vehicle), jax.tree.structure(axes),
                                 tuple(jax.tree.leaves(axes))), build)


def fly_staged_batch(
    vehicle: StagedVehicle,
    designs: StagedDesign,
    *,
    deviations: StagedDeviation | None = None,
    sites: LaunchSite | None = None,
    planet: Planet = EARTH,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    chunk_size: int = 1024,
    devices=None,
    progress=None,
) -> StagedFlight:
    """Fly n members of `vehicle`: `designs` with a leading member axis on its arrays (free
    (n, F) or one (F,) for all, attitude knots (n, P, K) or one (P, K) for all, payload_kg
    (n,)); `deviations`
    with the member axis on each of its arrays (isp_scale (n, S), ...); `sites` and `planet`
    with (n,) arrays or scalars (one for all). rtol and atol are values
    (every tolerance runs the same program). `progress(done, n)`, if given, is called after
    each chunk. Returns a StagedFlight whose every field has the leading axis n."""
    sites = LaunchSite() if sites is None else sites
    deviations = StagedDeviation() if deviations is None else deviations
    attitude = designs.attitude
    free = designs.free if np.ndim(designs.free) == 2 else None  # (F,): one for all
    n = _batch_size((free, designs.payload_kg, deviations, sites, planet,
                     None if attitude is None or np.ndim(attitude.pitch_deg) == 2
                     else attitude))
    designs = _as_batch(designs, n, len(staged_plan(vehicle).names))
    # Under vmap every value is a tracer, which no range check sees: check them here.
    deviations.check(vehicle.n_stages, (n,))
    # Every leaf an array: a Python float would be a static constant of the program, and a new
    # value (another latitude, say) a new compile.
    batched = jax.tree.map(lambda x: jnp.asarray(x, dtype=float) if isinstance(x, float | int)
                           and not isinstance(x, bool) else x,
                           (designs, deviations, sites, planet))
    axes = tuple(_axes(tree) for tree in batched)
    run = _program(vehicle, axes)
    tol = jnp.asarray([rtol, atol], dtype=float)
    mesh = mesh_of(devices)
    n_dev = mesh.devices.size
    # Chunks come in powers of two (at most chunk_size): a handful of shapes, so a handful of
    # compiled programs, serve every n.
    size = min(chunk_size, 1 << max(0, (n - 1).bit_length()))
    size = -(-max(n_dev, size) // n_dev) * n_dev
    sharding = NamedSharding(mesh, PartitionSpec("batch"))

    def chunk(start):
        idx = np.minimum(np.arange(start, start + size), n - 1)  # pad with the last member
        args = jax.tree.map(
            lambda x, ax: x if ax is None else jax.device_put(jnp.asarray(x)[idx], sharding),
            batched, axes)
        keep = min(size, n - start)
        out = jax.tree.map(lambda x: np.asarray(x)[:keep], run(*args, tol))
        if progress is not None:
            progress(start + keep, n)
        return out

    out = [chunk(start) for start in range(0, n, size)]
    return jax.tree.map(lambda *xs: jnp.concatenate(xs), *out)
