"""Many flights of one staged vehicle (docs/model.md, "Planet and staged vehicles"): a batch
of designs (each member its own coasts, cutoffs and attitude knots), sites and planets, flown
by `fly_staged` under `vmap` in chunks, each chunk's members split over every JAX device.

Every member's adaptive solve takes its own steps (the loop runs until the slowest member of
its chunk is done, the others masked), so a member's result does not depend on its partners,
and a failure is that member's status.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import NamedSharding, PartitionSpec

from ..flight import StagedDesign, StagedFlight, fly_staged
from ..model import EARTH, LaunchSite, Planet, StagedVehicle
from ._engine import mesh_of

__all__ = ["fly_staged_batch"]


def _batch_size(tree) -> int:
    sizes = {np.shape(leaf)[0] for leaf in jax.tree.leaves(tree) if np.ndim(leaf) > 0}
    if len(sizes) > 1:
        raise ValueError(f"the batch's leading sizes differ: {sorted(sizes)}; give every "
                         "batched field the same number of members")
    return sizes.pop() if sizes else 1


def fly_staged_batch(
    vehicle: StagedVehicle,
    designs: StagedDesign,
    *,
    sites: LaunchSite | None = None,
    planet: Planet = EARTH,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    chunk_size: int = 1024,
    devices=None,
) -> StagedFlight:
    """Fly n members of `vehicle`: `designs` with a leading member axis on its arrays (free
    (n, F), attitude knots (n, P, K)), and `sites` batched the same way or one site for all.
    Returns a StagedFlight whose every field has the leading axis n."""
    sites = LaunchSite() if sites is None else sites
    batched = (designs, sites)
    n = _batch_size(batched)
    designs = StagedDesign(
        free=None if designs.free is None else jnp.broadcast_to(
            jnp.asarray(designs.free, dtype=float), (n, *np.shape(designs.free)[-1:])),
        attitude=designs.attitude)
    site_axes = jax.tree.map(lambda x: 0 if np.ndim(x) > 0 else None, sites)
    design_axes = jax.tree.map(lambda x: 0, designs)
    mesh = mesh_of(devices)
    n_dev = mesh.devices.size
    size = max(n_dev, min(chunk_size, n))
    size = -(-size // n_dev) * n_dev

    @eqx.filter_jit
    def run(d, s):
        return jax.vmap(lambda dd, ss: fly_staged(vehicle, dd, site=ss, planet=planet,
                                                  rtol=rtol, atol=atol),
                        in_axes=(design_axes, site_axes))(d, s)

    sharding = NamedSharding(mesh, PartitionSpec("batch"))

    def chunk(start):
        idx = np.minimum(np.arange(start, start + size), n - 1)  # pad with the last member
        d = jax.tree.map(lambda x: jax.device_put(jnp.asarray(x)[idx], sharding), designs)
        s = jax.tree.map(lambda x, ax: x if ax is None else jnp.asarray(x)[idx], sites,
                         site_axes)
        keep = min(size, n - start)
        return jax.tree.map(lambda x: x[:keep], run(d, s))

    out = [chunk(start) for start in range(0, n, size)]
    return jax.tree.map(lambda *xs: jnp.concatenate(xs), *out)
