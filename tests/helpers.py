"""Shared test helpers."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


def tree_allclose(x, y, *, rtol=1e-12, atol=0.0):
    """True where two pytrees have the same structure and all leaves are close."""
    xs, xtree = jax.tree_util.tree_flatten(x)
    ys, ytree = jax.tree_util.tree_flatten(y)
    if xtree != ytree:
        return False
    return all(
        np.allclose(np.asarray(a), np.asarray(b), rtol=rtol, atol=atol, equal_nan=False)
        for a, b in zip(xs, ys, strict=True)
    )


def central_difference(f, x, h):
    """Central finite difference of scalar f at scalar x with step h."""
    return (f(x + h) - f(x - h)) / (2.0 * h)


def rel_err(a, b):
    a = jnp.asarray(a)
    b = jnp.asarray(b)
    return float(jnp.max(jnp.abs(a - b) / jnp.maximum(jnp.abs(b), 1e-300)))


# ---- shared compiled flights ------------------------------------------------------------------
# One compiled program per form and shape for the whole test process, shared by every file:
# `fly`'s tolerances are values, so a tight flight and a default one run the same program, and a
# file that wrapped `fly` in its own jit compiled the whole flight again (seconds each).

TIGHT = 1e-12
"""rtol = atol of the reference flights the tests compare against."""


def fly_tight(design, vehicle=None, scenario=None, **kwargs):
    """`aj.fly` at rtol = atol = TIGHT (the one compiled flight of its configuration)."""
    import ascent_jax as aj

    return aj.fly(design, vehicle, scenario, rtol=TIGHT, atol=TIGHT, **kwargs)


@eqx.filter_jit
def _fly_each(design, vehicle, scenario, tol):
    import ascent_jax as aj

    return jax.vmap(lambda d, v, s: aj.fly(d, v, s, rtol=tol, atol=tol))(design, vehicle,
                                                                         scenario)


def fly_each(design, vehicle, scenario, tol=TIGHT):
    """`aj.fly` of every member of a batch (each of design, vehicle and scenario with a leading
    axis n) at rtol = atol = tol: one compiled program per n, whatever the tolerance."""
    return _fly_each(design, vehicle, scenario, jnp.asarray(float(tol)))


def run_cli(capsys, *args):
    """`python -m ascent_jax ARGS` in this process: (exit status, stdout, stderr). In-process
    because a new process pays JAX's import and compiles everything again; the tests whose
    subject is the process itself (signals, a cold cache, several processes) start one."""
    from ascent_jax.cli import main

    try:
        rc = main(list(args))
    except SystemExit as exc:
        rc = exc.code
    out = capsys.readouterr()
    return rc, out.out, out.err
