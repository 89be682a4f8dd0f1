"""Module leaves as jit arguments: a number left as a Python float is static to `filter_jit`
(one compilation per value) and a constant to `jax.jit`'s `lower` (baked into the program)."""

import jax
import jax.numpy as jnp

__all__ = ["leaves_as_arrays"]


def leaves_as_arrays(tree, *, numbers_only: bool = False):
    """`tree` with its leaves as float64 JAX arrays, so that one executable serves every value.

    numbers_only: convert only the Python numbers (int, float; never bool) and leave every
        other leaf as it is (a design may hold integer arrays or other modules' arrays);
        otherwise every leaf is converted. Static fields are not leaves and stay as they are.
    """
    def convert(x):
        if numbers_only and not (isinstance(x, int | float) and not isinstance(x, bool)):
            return x
        return jnp.asarray(x, dtype=float)

    return jax.tree_util.tree_map(convert, tree)
