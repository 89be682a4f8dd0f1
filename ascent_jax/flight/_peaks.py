"""The largest value of a function known by its values and rates at points: the maximum of the
cubic Hermite through each neighbouring pair. One home for it: `fly` refines its peak samples
with it, the batched kernel its steps, the sweep its saves.

Why Hermite and not the parabola through the three largest samples: the parabola's value jumps
by O(spacing³) when the largest sample changes, so an optimiser that limits a peak sees a
discontinuous constraint unless the samples are dense; the largest of the Hermite pieces is
continuous (it is the maximum of one C¹ function), and accurate to O(spacing⁴).
"""

import jax
import jax.numpy as jnp
import numpy as np

from .._util import hermite

__all__ = ["hermite_argmax", "hermite_max", "sampled_peak"]


def hermite_max(r0, r1, d0, d1):
    """Largest value on [0, 1] of the cubic Hermite with values r0, r1 and end slopes d0, d1
    (slopes per unit of the interval). Works on NumPy or JAX arrays of any shape."""
    return hermite_argmax(r0, r1, d0, d1)[0]


def hermite_argmax(r0, r1, d0, d1):
    """(largest value, its θ ∈ [0, 1]) of the cubic Hermite of `hermite_max`."""
    xp = jnp if isinstance(r0, jax.Array) else np
    # p'(θ) = a θ² + b θ + c; an interior maximum needs p'(0) > 0 > p'(1).
    a = 6.0 * (r0 - r1) + 3.0 * (d0 + d1)
    b = 6.0 * (r1 - r0) - 4.0 * d0 - 2.0 * d1
    c = d0
    interior = (d0 > 0) & (d1 < 0)
    disc = b * b - 4.0 * a * c
    # The square root behind a where: its derivative at 0 is infinite, and 0 · inf poisons a
    # reverse pass even where the branch is discarded.
    root_disc = xp.where(disc > 0, xp.sqrt(xp.where(disc > 0, disc, 1.0)), 0.0)
    q = -0.5 * (b + xp.where(b >= 0, 1.0, -1.0) * root_disc)
    safe_q = xp.where(q == 0, 1.0, q)
    safe_a = xp.where(a == 0, 1.0, a)
    root1 = xp.where(a == 0, -c / xp.where(b == 0, 1.0, b), q / safe_a)
    root2 = c / safe_q
    theta = xp.where((root1 >= 0) & (root1 <= 1), root1, root2)
    theta = xp.clip(xp.where(xp.isfinite(theta), theta, 0.0), 0.0, 1.0)
    inner = hermite(r0, r1, d0, d1, theta)
    ends = xp.maximum(r0, r1)
    end_theta = xp.where(r1 > r0, 1.0, 0.0)
    use_inner = interior & (inner > ends)
    return (xp.where(interior, xp.maximum(inner, ends), ends),
            xp.where(use_inner, theta, end_theta))


def sampled_peak(values, rates):
    """(largest value, its fractional index) of equally spaced samples `values` (n,) with their
    `rates` (n,, per sample spacing): the largest of the Hermite pieces between neighbours. A
    non-finite sample (past an impact the solver saves nothing) is no candidate; with none
    finite the value is −inf."""
    ok = jnp.isfinite(values) & jnp.isfinite(rates)
    # Finite stand-ins where a sample is not: the masked branch's cotangent must be finite.
    v = jnp.where(ok, values, 0.0)
    d = jnp.where(ok, rates, 0.0)
    seg, theta = hermite_argmax(v[:-1], v[1:], d[:-1], d[1:])
    left = jnp.where(ok[:-1], v[:-1], -jnp.inf)
    right = jnp.where(ok[1:], v[1:], -jnp.inf)
    pair = ok[:-1] & ok[1:]
    seg = jnp.where(pair, seg, jnp.maximum(left, right))
    theta = jnp.where(pair, theta, jnp.where(right > left, 1.0, 0.0))
    i = jnp.argmax(seg)
    return seg[i], i.astype(values.dtype) + theta[i]
