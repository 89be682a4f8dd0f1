"""A grain motor: grains, a propellant, a nozzle and openMotor's simulation settings.

Units: SI (m, kg, s, Pa).
"""

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._checks import FieldError, check, concrete
from ._constants import (
    MAX_GRAIN_ENTRIES,
    P_STANDARD_PA,
    THRUST_BURNOUT_THRESHOLD_PCT,
    TIMESTEP_S,
    WEB_BURNOUT_THRESHOLD_M,
)
from ._grain import BatesGrain, EndBurner
from ._nozzle import Nozzle
from ._propellant import Propellant

__all__ = ["GrainMotor"]


def _f64(x):
    return jnp.asarray(x, dtype=jnp.float64)


class GrainMotor(eqx.Module):
    """A solid motor simulated by internal ballistics (`simulate`, `table`).

    Attributes:
        grains: the grains, forward end first (BatesGrain or EndBurner; an end burner may only
            be the forward-most grain, as in openMotor); at most MAX_GRAIN_ENTRIES (16), since
            the solve's compile time grows with the square of their number.
        propellant: the Propellant of every grain.
        nozzle: the Nozzle.
        counts: how many identical copies of each grain the motor stacks, (E,) whole numbers
            >= 1 (default one each). Identical grains burn out together, so one entry with
            count 4 solves one regression segment where four entries would solve four (three
            of zero length).
        ambient_Pa: the ambient pressure the motor is simulated at unless told otherwise, Pa
            (a `.ric`'s ambPressure; default 101325).
        web_threshold_m: openMotor's web burnout threshold, m: a grain stops burning when less
            web than this is left (default 2.54e-5 m, openMotor's default; >= 0).
        timestep_s: openMotor's time step, s, used only by `simulate_fixed_step` (> 0).
        thrust_threshold_pct: openMotor's thrust burnout threshold, % of peak, used only by
            `simulate_fixed_step` ([0, 100]).
        name: label (static; the simulations drop it, so that motors differing only in name
            share one compilation).
    """

    grains: tuple
    propellant: Propellant
    nozzle: Nozzle
    counts: jnp.ndarray = None
    ambient_Pa: jnp.ndarray = eqx.field(converter=_f64, default=P_STANDARD_PA)
    web_threshold_m: jnp.ndarray = eqx.field(converter=_f64, default=WEB_BURNOUT_THRESHOLD_M)
    timestep_s: jnp.ndarray = eqx.field(converter=_f64, default=TIMESTEP_S)
    thrust_threshold_pct: jnp.ndarray = eqx.field(converter=_f64,
                                                  default=THRUST_BURNOUT_THRESHOLD_PCT)
    name: str = eqx.field(static=True, default="motor")

    def __post_init__(self):
        # A frozen dataclass: defaults and normalised forms go in by object.__setattr__.
        object.__setattr__(self, "grains", tuple(self.grains))
        counts = (1.0,) * len(self.grains) if self.counts is None else self.counts
        # An array, not static: motors that differ only in counts share one compilation.
        object.__setattr__(self, "counts", jnp.asarray(counts, dtype=jnp.float64))

    def __check_init__(self):
        if not self.grains:
            raise FieldError("GrainMotor", "grains", "()", "is empty: a motor needs a grain")
        if len(self.grains) > MAX_GRAIN_ENTRIES:
            raise FieldError("GrainMotor", "grains", len(self.grains),
                             f"entries is more than the {MAX_GRAIN_ENTRIES} different grains a "
                             "motor may have (identical consecutive segments are one entry "
                             "with a count; docs/model.md, \"Motors as they burn\")")
        for i, grain in enumerate(self.grains):
            if not isinstance(grain, BatesGrain | EndBurner):
                raise FieldError("GrainMotor", "grains", type(grain).__name__,
                                 "is not a BatesGrain or EndBurner", index=i)
            if isinstance(grain, EndBurner) and i > 0:
                raise FieldError("GrainMotor", "grains", "EndBurner",
                                 "must be the forward-most grain (index 0)", index=i)
        if self.counts.shape != (len(self.grains),):
            raise FieldError("GrainMotor", "counts", f"shape {self.counts.shape}",
                             f"needs shape ({len(self.grains)},), one per grain")
        check("GrainMotor", "counts", self.counts, 1.0)
        if concrete(self.counts) and np.any(np.asarray(self.counts) % 1 != 0):
            raise FieldError("GrainMotor", "counts", self.counts, "are not whole numbers")
        check("GrainMotor", "ambient_Pa", self.ambient_Pa, 0.0)
        check("GrainMotor", "timestep_s", self.timestep_s, 0.0, lo_open=True)
        check("GrainMotor", "thrust_threshold_pct", self.thrust_threshold_pct, 0.0, 100.0)
        check("GrainMotor", "web_threshold_m", self.web_threshold_m, 0.0)
        if concrete(self.grains, self.web_threshold_m):
            depths = np.asarray(self.burnout_depths_m)
            if np.any(depths <= 0):
                i = int(np.flatnonzero(depths <= 0)[0])
                raise FieldError("GrainMotor", "web_threshold_m", self.web_threshold_m,
                                 f"leaves grain {i} nothing to burn (its web is no thicker)")

    @property
    def burnout_depths_m(self):
        """Regression depth, m, at which each grain burns out, (E,)."""
        return jnp.stack([g.burnout_depth(self.web_threshold_m) for g in self.grains])

    @property
    def propellant_kg(self):
        """Propellant loaded, kg: density × the grains' volume."""
        volume = sum(c * g.volume(0.0) for g, c in zip(self.grains, self.counts, strict=True))
        return self.propellant.density_kgm3 * volume

    def anonymous(self) -> "GrainMotor":
        """The same motor without its labels (motor and propellant name)."""
        prop = dataclasses.replace(self.propellant, name="")
        return dataclasses.replace(self, propellant=prop, name="")

    def simulate(self, ambient_Pa=None, **options):
        """Internal ballistics by the ODE in web distance: a BallisticsResult (see
        `ascent_jax.model.motors.simulate` for the options)."""
        from ._ballistics import simulate

        return simulate(self, ambient_Pa, **options)

    def simulate_fixed_step(self, timestep_s=None, ambient_Pa=None, **options):
        """openMotor's own fixed-time-step scheme (see `simulate_fixed_step`)."""
        from ._ballistics import simulate_fixed_step

        return simulate_fixed_step(self, timestep_s, ambient_Pa, **options)

    def table(self, **options):
        """The flight-ready MotorTable of `simulate` (vacuum thrust, exit area, factor)."""
        return self.simulate(**options).table
