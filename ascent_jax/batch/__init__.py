"""Batched flights: the general engine (`fly_batch`), the motor × coast sweep and Monte Carlo
dispersions. Each batch is chunked and sharded over every JAX device."""

from ._dispersions import DEFAULT_DISPERSIONS as DEFAULT_DISPERSIONS
from ._dispersions import Dispersions as Dispersions
from ._dispersions import Normal as Normal
from ._dispersions import TruncatedNormal as TruncatedNormal
from ._dispersions import Uniform as Uniform
from ._dispersions import load_dispersions as load_dispersions
from ._engine import BatchFlight as BatchFlight
from ._engine import BatchTiming as BatchTiming
from ._engine import KernelOptions as KernelOptions
from ._engine import fly_batch as fly_batch
from ._monte_carlo import CONTROL_COLUMNS as CONTROL_COLUMNS
from ._monte_carlo import CONTROL_SAMPLES as CONTROL_SAMPLES
from ._monte_carlo import MAX_SAMPLES as MAX_SAMPLES
from ._monte_carlo import SEED_MAX as SEED_MAX
from ._monte_carlo import MonteCarloResult as MonteCarloResult
from ._monte_carlo import draw_members as draw_members
from ._monte_carlo import monte_carlo as monte_carlo
from ._monte_carlo import sample_members as sample_members
from ._monte_carlo import wilson_interval as wilson_interval
from ._staged import fly_staged_batch as fly_staged_batch
from ._staged_monte_carlo import StagedMonteCarloResult as StagedMonteCarloResult
from ._staged_monte_carlo import default_staged_dispersions as default_staged_dispersions
from ._staged_monte_carlo import staged_monte_carlo as staged_monte_carlo
from ._sweep import MAX_GRID_POINTS as MAX_GRID_POINTS
from ._sweep import MAX_SWEEP_FLIGHTS as MAX_SWEEP_FLIGHTS
from ._sweep import SweepResult as SweepResult
from ._sweep import SweepTiming as SweepTiming
from ._sweep import coast_grid as coast_grid
from ._sweep import sweep as sweep

__all__ = [
    "CONTROL_COLUMNS", "CONTROL_SAMPLES", "DEFAULT_DISPERSIONS", "MAX_GRID_POINTS", "MAX_SAMPLES",
    "MAX_SWEEP_FLIGHTS", "SEED_MAX", "BatchFlight", "BatchTiming", "Dispersions", "KernelOptions",
    "MonteCarloResult", "Normal", "StagedMonteCarloResult", "SweepResult", "SweepTiming",
    "TruncatedNormal", "Uniform", "coast_grid", "default_staged_dispersions", "draw_members",
    "fly_batch", "fly_staged_batch", "load_dispersions", "monte_carlo", "sample_members",
    "staged_monte_carlo", "sweep", "wilson_interval",
]
