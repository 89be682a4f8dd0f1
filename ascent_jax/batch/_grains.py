"""Dispersed grains: each Monte Carlo sample's grain motor, simulated again with its own
burn-rate coefficient, propellant density and throat (docs/model.md, "Dispersions").

A grain stage's thrust table is the outcome of its internal ballistics, so a dispersed burn
rate is not a factor on the table: the chamber pressure, the burn time and (with throat
erosion) the throat's history all move. Each sample's GrainMotor is the nominal one with its
factors applied (`burn_rate_scale{n}` on every tab's a, `propellant_density_scale{n}` on the
density, `throat_scale{n}` on the throat diameter), simulated by the ODE in web distance
(`ascent_jax.model.motors.simulate`), all of a chunk's samples in one vmapped, jitted call.
A sample whose simulation fails has a NaN table and flies to status `nonfinite`.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import NamedSharding, PartitionSpec

from ..io import memo
from ..model import GRAIN_PARAMETERS, PARAMETERS
from ..model.motors import GrainMotor
from ._engine import compiled

__all__ = ["check_grains", "compile_dispersed", "dispersed_tables", "grain_stages"]


def grain_stages(names) -> dict[int, list[str]]:
    """stage index (0, 1, 2) → the grain parameters among `names` that disperse it."""
    out: dict[int, list[str]] = {}
    for name in names:
        if name in GRAIN_PARAMETERS:
            out.setdefault(PARAMETERS[name].index, []).append(name)
    return out


def check_grains(grains, design, names) -> tuple:
    """`grains` normalised to three (GrainMotor | None); ValueError naming the parameter or
    the entry where a dispersed grain parameter has no grain, or a grain is given for a stage
    that does not burn a table."""
    grains = (None, None, None) if grains is None else tuple(grains)
    if len(grains) != 3:
        raise ValueError(f"grains has {len(grains)} entries; expected 3 (one per stage, None "
                         "where a stage has no grain)")
    for i, g in enumerate(grains):
        if g is not None and not isinstance(g, GrainMotor):
            raise ValueError(f"grains[{i}] is a {type(g).__name__}; expected a GrainMotor or "
                             "None")
        if g is not None and (design.motors is None or design.motors[i] is None):
            raise ValueError(f"grains[{i}]: stage {i + 1} burns at constant thrust in the "
                             "design; a grain stage flies its table (Design.from_motors)")
    for stage, params in grain_stages(names).items():
        if grains[stage] is None:
            raise ValueError(f"dispersions: {params[0]!r} needs stage {stage + 1}'s grain: "
                             f"pass grains= with a GrainMotor at index {stage} (the motor "
                             "its table was simulated from)")
    return grains


def _scaled(grain: GrainMotor, factors):
    """The grain with the factors (burn rate, density, throat) of one sample applied."""
    a, rho, throat = factors
    return eqx.tree_at(
        lambda g: (g.propellant.a, g.propellant.density_kgm3, g.nozzle.throat_m), grain,
        (grain.propellant.a * a, grain.propellant.density_kgm3 * rho,
         grain.nozzle.throat_m * throat))


def _tables_function(static):
    """The jitted simulation of a chunk's grains: the grain's arrays and the (rows, 3) factors
    → the stacked MotorTable. One per grain structure (`static`, from `eqx.partition`)."""
    def tables(dynamic, factors):
        grain = eqx.combine(dynamic, static)
        return jax.vmap(lambda f: _scaled(grain, f).simulate().table)(factors)

    return memo("grain_tables", static, lambda: jax.jit(tables))


def _factors(values, stage, n, rows, mesh):
    """(rows, 3) burn-rate, density and throat factors of stage `stage` (0, 1, 2), 1 where not
    dispersed; the padding repeats the last sample; sharded over `mesh` when it divides."""
    def factor(prefix):
        v = values.get(f"{prefix}{stage + 1}")
        v = np.ones(n) if v is None else np.asarray(v, dtype=float)
        return np.concatenate([v, np.repeat(v[-1:], rows - n)])

    factors = jnp.stack([jnp.asarray(factor(p)) for p in
                         ("burn_rate_scale", "propellant_density_scale", "throat_scale")], axis=-1)
    if mesh is not None and rows % mesh.devices.size == 0:
        factors = jax.device_put(factors, NamedSharding(mesh, PartitionSpec("batch")))
    return factors


def _executable(grain: GrainMotor, factors):
    """(the compiled simulation for these factors' shape and sharding, seconds compiling it:
    0 when it was compiled before)."""
    dynamic, static = eqx.partition(grain.anonymous(), eqx.is_array)
    return (*compiled(_tables_function(static), (dynamic, factors)), dynamic)


def compile_dispersed(grain: GrainMotor, stage: int, rows: int, mesh=None) -> float:
    """Compile `dispersed_tables` for chunks of `rows` samples, without simulating any; the
    seconds it took (0 if already compiled)."""
    _, seconds, _ = _executable(grain, _factors({}, stage, 1, rows, mesh))
    return seconds


def dispersed_tables(grain: GrainMotor, stage: int, values: dict, n: int, rows: int | None = None,
                     mesh=None):
    """The MotorTable (fields (n, K), NumPy) of `grain` for n samples, with the factors of
    stage `stage` (0, 1, 2) in `values` (name → (n,)); 1 for a factor not dispersed. `rows`
    (≥ n): simulate that many (the padding repeats the last sample), so that every chunk of a
    run, the last one too, uses one compiled simulation. `mesh`: a ("batch",) mesh to share
    the samples over (rows a multiple of its size), so that every core simulates."""
    rows = n if rows is None else max(rows, n)
    factors = _factors(values, stage, n, rows, mesh)
    exe, _, dynamic = _executable(grain, factors)
    table = exe(dynamic, factors)
    return jax.tree_util.tree_map(lambda a: np.asarray(a)[:n] if np.ndim(a) else np.asarray(a),
                                  table)
