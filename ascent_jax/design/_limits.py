"""Limits a design must respect: the peak dynamic pressure and the peak axial load of its
flight (docs/model.md, "Steering and limits").

Each limit is an inequality g ≤ 0 with g = peak / limit − 1 (dimensionless: 0.01 is 1 % over),
from the flight's `Loads`. The optimisers treat them by the augmented Lagrangian of
Powell–Hestenes–Rockafellar, ψ = (1/2μ) Σ (max(0, ν + μ g)² − ν²), with the multipliers ν
updated to max(0, ν + μ g) between inner solves: exact at convergence (no penalty weight to
tune against the accuracy), and smooth wherever the peaks are. Why not a smooth max (KS): the
peak is already a smooth function of the samples near its argmax, and a KS bound over a
flight's hundreds of samples overestimates a sharp burnout peak by its log(N)/ρ margin.
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._util import check_range

__all__ = ["LIMIT_NAMES", "Limits", "augmented_term"]

LIMIT_NAMES = ("max_q_kPa", "max_axial_g")
"""The limits a design may have, in the order of the constraint vector."""


class Limits(eqx.Module):
    """Upper limits on a flight's peak loads: `max_q_kPa` (kPa) and `max_axial_g` (g0); None
    leaves that load free. Which limits are set is static (it fixes the constraint vector's
    length); their values are arrays (a trade over them compiles once)."""

    max_q_kPa: Float[Array, ""] | None = None
    max_axial_g: Float[Array, ""] | None = None
    names: tuple[str, ...] = eqx.field(static=True, default=())

    def __init__(self, max_q_kPa=None, max_axial_g=None):
        for name, value in (("max_q_kPa", max_q_kPa), ("max_axial_g", max_axial_g)):
            if value is not None:
                check_range(name, value, 0.0, lo_open=True)
        self.max_q_kPa = None if max_q_kPa is None else jnp.asarray(max_q_kPa, dtype=float)
        self.max_axial_g = None if max_axial_g is None else jnp.asarray(max_axial_g,
                                                                         dtype=float)
        self.names = tuple(n for n, v in zip(LIMIT_NAMES, (max_q_kPa, max_axial_g),
                                             strict=True) if v is not None)

    @property
    def count(self) -> int:
        return len(self.names)

    def constraints(self, loads) -> Float[Array, " k"]:
        """g = peak / limit − 1 for each set limit, from a flight's `Loads`."""
        peaks = dict(max_q_kPa=loads.max_q_kPa, max_axial_g=loads.max_axial_g)
        return jnp.stack([peaks[n] / getattr(self, n) - 1.0 for n in self.names]) \
            if self.names else jnp.zeros(0)

    def record(self) -> dict:
        return {n: float(getattr(self, n)) for n in self.names}


def augmented_term(g, multiplier, penalty):
    """ψ = (1/2μ) Σ (max(0, ν + μ g)² − ν²) of inequalities g ≤ 0 (module docstring)."""
    if g.shape[0] == 0:
        return jnp.zeros(())
    shifted = jnp.maximum(multiplier + penalty * g, 0.0)
    return jnp.sum(shifted**2 - multiplier**2) / (2.0 * penalty)
