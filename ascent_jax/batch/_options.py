"""The batched kernel's settings, one object for `fly_batch`, `monte_carlo` and `sweep`.

Why one object, and why most of it traced: a static setting is part of the compiled program,
so each value of it compiles the whole kernel again (13 to 22 s on two cores). The tolerances
and the step limits only enter arithmetic and loop bounds, so they travel as arrays
(`KernelValues`, placed with the shared inputs) and every value runs in one program. Only
`straggler_div` shapes the kernel's groups, so it alone is static, with one default for every
entry point: the three then share a compiled kernel per chunk shape.
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array

from .._util import check_count, check_solver_tolerance

__all__ = ["KernelOptions", "KernelValues"]


class KernelValues(eqx.Module):
    """The traced part of `KernelOptions`: scalar arrays (float64 tolerances, int32 limits)."""

    rtol: Array
    atol: Array
    max_steps: Array
    first_cap: Array


class KernelOptions(eqx.Module):
    """Settings of the batched kernel; misuse raises at construction.

    rtol, atol: tolerances of the adaptive Dopri8 steps, in normalised phase time as in `fly`
        (each in (1e-14, 1e-2]).
    max_steps: step attempts per flight over all phases (≥ 1); a flight that needs more ends
        with status MAX_STEPS.
    first_cap: attempts each member may take in the first rounds before it waits for the
        straggler rounds (≥ 1; performance only).
    straggler_div: the first rounds step the batch in groups of batch // straggler_div (at most
        256 members; performance only). The only static setting: a new value is a new program.
    """

    rtol: float = 1e-8
    atol: float = 1e-8
    max_steps: int = 4096
    first_cap: int = 64
    straggler_div: int = 16

    def __check_init__(self):
        check_solver_tolerance("rtol", self.rtol)
        check_solver_tolerance("atol", self.atol)
        for name in ("max_steps", "first_cap", "straggler_div"):
            check_count(name, getattr(self, name))

    def values(self) -> KernelValues:
        """The settings that travel as arrays."""
        return KernelValues(rtol=jnp.asarray(float(self.rtol)),
                            atol=jnp.asarray(float(self.atol)),
                            max_steps=jnp.asarray(int(self.max_steps), jnp.int32),
                            first_cap=jnp.asarray(int(self.first_cap), jnp.int32))
