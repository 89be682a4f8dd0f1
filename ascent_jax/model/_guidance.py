"""Ignition on the vehicle's own state: the triggers that end a coast (docs/model.md,
"Ignition triggers").

A coast before stage 2 or stage 3 either lasts the design's fixed time or ends when a condition
of the flight's state is met. Each condition is a *margin* g(state), positive while the stage
waits and falling through zero when it must ignite:

- `apoapsis_lead`: g = (time to the predicted apoapsis) − lead_s, s. The prediction is the
  Keplerian conic of the current inertial state (no drag, no thrust), so in a vacuum coast g
  falls at exactly 1 s/s and the stage ignites lead_s before the apoapsis it would reach
  (after the apoapsis the time to it is negative: the time since);
- `flight_path_angle`: g = γ − γ*, rad: the inertial flight-path angle has fallen to γ*;
- `altitude`: g = h* − h, km: the vehicle has climbed to h*.

A coast whose margin is already ≤ 0 when it begins has zero length (the stage ignites at the
burnout before it). One whose margin never reaches zero ends at `max_coast_s`, the backup timer
a real sequencer has. The trigger's kind is a traced integer code, so every kind, and every
mix of kinds across the two coasts, runs in one compiled flight.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from .._util import check_choice, check_range, is_concrete, numeric_repr
from ._constants import R_EARTH_KM

__all__ = ["STEERABLE_STAGES", "TRIGGERS", "Guidance", "Ignition", "trigger_margin"]

TRIGGERS: tuple[str, ...] = ("coast", "apoapsis_lead", "flight_path_angle", "altitude")
"""Kinds of `Ignition`, in the order of their codes: "coast" is the design's fixed coast."""

_UNITS = {"coast": "", "apoapsis_lead": "s", "flight_path_angle": "deg", "altitude": "km"}
_RANGES = {"coast": (-np.inf, np.inf), "apoapsis_lead": (0.0, np.inf),
           "flight_path_angle": (-90.0, 90.0), "altitude": (0.0, np.inf)}
_NEVER_S = 1e12  # the lead margin of an unbound (hyperbolic) state: no apoapsis ahead


class Ignition(eqx.Module):
    """When a stage after the first ignites.

    trigger: one of TRIGGERS. "coast": after the design's fixed coast (value unused);
        "apoapsis_lead": `value` s before the predicted apoapsis (≥ 0);
        "flight_path_angle": when the inertial flight-path angle falls to `value` deg
        (−90 < value < 90); "altitude": when the altitude climbs to `value` km (> 0).
    max_coast_s: the longest coast before the ignition, s (> 0): a trigger that has not fired by
        then ignites the stage there.
    """

    code: Int[Array, ""]
    value: Float[Array, ""]
    max_coast_s: Float[Array, ""]

    def __init__(self, trigger: str = "coast", value=0.0, max_coast_s=600.0):
        check_choice("ignition.trigger", trigger, TRIGGERS)
        lo, hi = _RANGES[trigger]
        if is_concrete(value):
            check_range(f"ignition.value ({trigger}, {_UNITS[trigger]})", value, lo, hi,
                        lo_open=trigger != "apoapsis_lead", hi_open=True)
        if is_concrete(max_coast_s):
            check_range("ignition.max_coast_s", max_coast_s, 0.0, lo_open=True)
        self.code = jnp.asarray(TRIGGERS.index(trigger), jnp.int32)
        self.value = jnp.asarray(value, dtype=float)
        self.max_coast_s = jnp.asarray(max_coast_s, dtype=float)

    @property
    def trigger(self) -> str:
        return TRIGGERS[int(self.code)]

    def margin_value(self):
        """The trigger's value in the margin's units (s, rad, km)."""
        return jnp.where(self.code == TRIGGERS.index("flight_path_angle"),
                         jnp.deg2rad(self.value), self.value)

    def record(self) -> dict:
        """Plain data: trigger, value (s, deg or km) and max_coast_s."""
        return {"trigger": self.trigger, "value": float(self.value),
                "max_coast_s": float(self.max_coast_s)}

    def __repr__(self) -> str:
        return (f"Ignition({self.trigger!r}, {float(self.value):g}, "
                f"max_coast_s={float(self.max_coast_s):g})")


STEERABLE_STAGES = (2, 3)
"""The stages whose burns closed-loop steering may guide."""


class Guidance(eqx.Module):
    """The closed-loop part of a flight (docs/model.md, "Ignition triggers" and "Closed-loop
    steering").

    ignition2, ignition3: how stage 2 and stage 3 ignite (`Ignition`); None, or
        Ignition("coast"), keeps the design's fixed coast.
    steer: the stages whose burns the guidance steers, a subset of STEERABLE_STAGES (static:
        it shapes the flight; () leaves the steering open loop).
    cycle_s: the major cycle, s (> 0; default 1): a command at ignition and every cycle_s.
    max_cycles: the most cycles of one burn (static, ≥ 1; default 4); a longer burn holds the
        last command to burnout.
    ra_aim_km, rp_aim_km: the orbit the last steered burn aims at, km (default: the target's
        apoapsis, and the middle of [rp_min, ra*] of the default criterion); an earlier steered
        burn aims its coast's apoapsis at ra_aim_km. `Guidance.for_target(target, ...)` takes
        both from a target and its criterion.
    """

    ignition2: Ignition
    ignition3: Ignition
    cycle_s: Float[Array, ""]
    ra_aim_km: Float[Array, ""]
    rp_aim_km: Float[Array, ""]
    steer: tuple[int, ...] = eqx.field(static=True)
    max_cycles: int = eqx.field(static=True)

    def __init__(self, ignition2: Ignition | None = None, ignition3: Ignition | None = None, *,
                 steer=(), cycle_s=1.0, max_cycles: int = 4, ra_aim_km=None, rp_aim_km=None):
        from ._target import TARGET

        for name, value in (("ignition2", ignition2), ("ignition3", ignition3)):
            if value is not None and not isinstance(value, Ignition):
                raise ValueError(f"guidance.{name} = {value!r} is not an Ignition or None")
        steer = tuple(sorted(set(int(s) for s in steer)))
        if any(s not in STEERABLE_STAGES for s in steer):
            raise ValueError(f"guidance.steer = {steer} names a stage outside "
                             f"{STEERABLE_STAGES}; stage 1 flies its open-loop program")
        if isinstance(max_cycles, bool) or not isinstance(max_cycles, int) or max_cycles < 1:
            raise ValueError(f"guidance.max_cycles = {max_cycles!r} is not an integer >= 1")
        if is_concrete(cycle_s):
            check_range("guidance.cycle_s", cycle_s, 0.0, lo_open=True)
        ra = float(TARGET.ra_km) if ra_aim_km is None else ra_aim_km
        rp = 0.5 * (float(TARGET.rp_min_km) + float(TARGET.ra_km)) if rp_aim_km is None \
            else rp_aim_km
        if is_concrete(ra) and is_concrete(rp):
            check_range("guidance.ra_aim_km", ra, R_EARTH_KM, lo_open=True)
            check_range("guidance.rp_aim_km", rp, R_EARTH_KM, float(ra), lo_open=True)
        self.ignition2 = Ignition() if ignition2 is None else ignition2
        self.ignition3 = Ignition() if ignition3 is None else ignition3
        self.steer = steer
        self.cycle_s = jnp.asarray(cycle_s, dtype=float)
        self.max_cycles = max_cycles
        self.ra_aim_km = jnp.asarray(ra, dtype=float)
        self.rp_aim_km = jnp.asarray(rp, dtype=float)

    @classmethod
    def for_target(cls, target, ignition2=None, ignition3=None, **kwargs) -> "Guidance":
        """A Guidance aiming at `target` (an OrbitTarget): its apoapsis, and the middle of its
        criterion's [rp_min, ra*] for the periapsis (the margin on both sides that a solid
        stage's dispersed impulse needs)."""
        ra = float(target.ra_km)
        return cls(ignition2, ignition3, ra_aim_km=ra,
                   rp_aim_km=0.5 * (float(target.rp_min_km) + ra), **kwargs)

    def record(self) -> dict:
        return {"ignition2": self.ignition2.record(), "ignition3": self.ignition3.record(),
                "steer": list(self.steer), "cycle_s": float(self.cycle_s),
                "max_cycles": self.max_cycles, "ra_aim_km": float(self.ra_aim_km),
                "rp_aim_km": float(self.rp_aim_km)}

    def __repr__(self) -> str:
        if not is_concrete(self):
            return numeric_repr(self)
        steer = "" if not self.steer else (f", steer={self.steer}, cycle_s="
                                           f"{float(self.cycle_s):g}")
        return f"Guidance(ignition2={self.ignition2!r}, ignition3={self.ignition3!r}{steer})"


def _time_to_apoapsis_s(r, v_r, v_h, mu):
    """Time to the apoapsis of the Keplerian conic through (r km, radial speed v_r km/s,
    horizontal speed v_h km/s) under μ km³/s², s: negative after it (the time since), so that it
    falls through zero there at 1 s/s instead of jumping to a period ahead, which a long step
    across the apoapsis would not see; _NEVER_S where the conic is unbound.

    From the eccentric anomaly: e cos E = 1 − r/a, e sin E = r v_r / √(μ a), M = E − e sin E,
    t = (±π − M)/n. No eccentricity is formed, so a circular state is no singularity."""
    energy = 0.5 * (v_r * v_r + v_h * v_h) - mu / r
    bound = energy < 0
    a = -mu / (2.0 * jnp.where(bound, energy, -1.0))
    root = jnp.sqrt(mu * a)
    e_sin = r * v_r / root
    ecc_anomaly = jnp.arctan2(e_sin, 1.0 - r / a)
    mean = ecc_anomaly - e_sin
    t = (jnp.where(mean >= 0, jnp.pi, -jnp.pi) - mean) * a * jnp.sqrt(a / mu)
    return jnp.where(bound, t, _NEVER_S)


def trigger_margin(code, value, r, v_r, v_h, mu):
    """The margin g of a trigger (module docstring) at an inertial state: radius r (km), radial
    and horizontal speed v_r, v_h (km/s), μ (km³/s²). code: a TRIGGERS index; value in the
    margin's units (`Ignition.margin_value`: s, rad, km). Positive while the stage waits; 1 for
    "coast" (it never fires)."""
    lead = _time_to_apoapsis_s(r, v_r, v_h, mu) - value
    gamma = jnp.arctan2(v_r, v_h) - value
    altitude = value - (r - R_EARTH_KM)
    return jnp.select([code == 1, code == 2, code == 3], [lead, gamma, altitude], 1.0)
