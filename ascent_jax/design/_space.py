"""The design space: which variables the optimiser moves, their bounds, and the unit box.

Design variables, in this order (the "unit vector" u ∈ [0, 1]ⁿ):

    isp1_s, isp2_s, isp3_s (s),  mdot1_kgs, mdot2_kgs, mdot3_kgs (kg/s),  coast1_s, coast2_s (s),

and, when a problem frees them, `gamma0_deg` (launch angle, deg), `payload_kg` (payload on top
of the stages, kg) and `split1`, `split2` (the stage split; below).

Bounds: Isp ∈ [180, 320] s; ṁ_n inside stage n's catalogue range (`Catalogue.mdot_range`)
unless the user widens it; 0 ≤ t_c ≤ t_final (a coast that long lights the next stage after the
orbit is judged; the objective's late-burnout penalty keeps the last burnout before t_final);
γ0 ∈ [50°, 89°]; payload in [0.1, 400] kg.

The stage split keeps the total stage mass M (12,750 kg for the study's vehicle) and each
stage's structural efficiency (0.2): stage n has mass s_n M, structure 0.2 s_n M and
propellant 0.8 s_n M, with every share s_n ≥ m (1 %). Two unit coordinates map onto exactly
that set, so a clipped iterate is always a valid split:

    s1 = m + u1 (1 − 3m),   s2 = m + u2 (1 − s1 − 2m),   s3 = 1 − s1 − s2.

Bounds are kept by *projection* in normalised coordinates: each variable is mapped affinely
to [0, 1] and the iterate is clipped to the unit box after every step. Why projection rather
than a smooth reparametrisation (sigmoid, sin²):
- the catalogue picks sit on the bounds (2B and 3C have the largest ṁ of their stages, and the
  study's coasts are 0), and a sigmoid cannot represent a bound, a sin² map has a zero gradient
  there and would never leave it;
- optima lie on the bounds (Isp = 320 s, t_c2 = 0): projection reaches them exactly, and a
  coast of exactly 0 is a legitimate phase of zero length;
- the affine map puts all variables on the same O(1) scale, which Adam's per-coordinate step
  and L-BFGS's curvature model both need (raw Isp, ṁ and coasts differ by 10³ in range).
"""

from collections.abc import Sequence

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from .._util import check_range, check_shape
from ..model import (
    ISP_RANGE_S,
    MAX_STEERING_DEG,
    PARAMETERS,
    Catalogue,
    Design,
    Scenario,
    Vehicle,
    check_field,
    load_catalogue,
)

__all__ = ["DESIGN_VARIABLES", "EXTRA_VARIABLES", "DesignBounds", "DesignSpace", "design_bounds",
           "design_space", "free_mask"]

DESIGN_VARIABLES: tuple[str, ...] = (
    "isp1_s", "isp2_s", "isp3_s", "mdot1_kgs", "mdot2_kgs", "mdot3_kgs", "coast1_s", "coast2_s",
)
"""Names of the eight motor and coast variables, in the order of the unit vector u."""

EXTRA_VARIABLES: tuple[str, ...] = ("gamma0_deg", "payload_kg", "split1", "split2",
                                     "azimuth_deg")
"""Variables a problem may add after the eight, in this order."""

GAMMA0_BOUNDS_DEG = PARAMETERS["gamma0_deg"].bounds
PAYLOAD_BOUNDS_KG = PARAMETERS["payload_kg"].bounds
AZIMUTH_BOUNDS_DEG = PARAMETERS["azimuth_deg"].bounds
STEERING_BOUNDS_DEG = (-30.0, 30.0)
"""Default bounds of a steering knot's angle as a design variable, deg."""
MIN_STAGE_SHARE = 0.01
STRUCTURAL_EFFICIENCY = 0.2

_GROUPS = {"isp": ("isp1_s", "isp2_s", "isp3_s"),
           "mdot": ("mdot1_kgs", "mdot2_kgs", "mdot3_kgs"),
           "coast": ("coast1_s", "coast2_s"), "gamma0": ("gamma0_deg",),
           "payload": ("payload_kg",), "split": ("split1", "split2"),
           "azimuth": ("azimuth_deg",)}


def _box(u):
    # Projection onto [0, 1] whose derivative is 1 on the closed box (jnp.clip's is ½ at a
    # bound, which would halve the gradient of a catalogue pick that sits on its bound) and 0
    # outside it, so that L-BFGS's line search sees one consistent function f(P(u)).
    return jnp.where(u > 1.0, 1.0, jnp.where(u < 0.0, 0.0, u))


class DesignBounds(eqx.Module):
    """Box bounds of the eight design variables: `lower` and `upper` are Designs (units as there).

    Build with `design_bounds`. `to_unit` / `from_unit` map a Design to u ∈ [0, 1]⁸ and back.
    """

    lower: Design
    upper: Design

    def _vectors(self):
        lo = jnp.concatenate([self.lower.isp_s, self.lower.mdot_kgs, self.lower.coast_s])
        hi = jnp.concatenate([self.upper.isp_s, self.upper.mdot_kgs, self.upper.coast_s])
        return lo, hi

    def to_unit(self, design: Design) -> Float[Array, "8"]:
        """Normalised coordinates u = (x − lower)/(upper − lower) of a design."""
        lo, hi = self._vectors()
        x = jnp.concatenate([design.isp_s, design.mdot_kgs, design.coast_s])
        return (x - lo) / (hi - lo)

    def from_unit(self, u: Float[Array, "8"]) -> Design:
        """The design at normalised coordinates u (not clipped)."""
        lo, hi = self._vectors()
        x = lo + (hi - lo) * u
        return Design(isp_s=x[0:3], mdot_kgs=x[3:6], coast_s=x[6:8])

    def clip(self, design: Design) -> Design:
        """The projection of `design` onto the box."""
        return self.from_unit(jnp.clip(self.to_unit(design), 0.0, 1.0))

    def contains(self, design: Design, *, rtol: float = 1e-12) -> bool:
        """True when every variable lies inside the box (to a relative `rtol` of its width)."""
        u = np.asarray(self.to_unit(design))
        return bool(np.all((u >= -rtol) & (u <= 1.0 + rtol)))


def design_bounds(
    catalogue: Catalogue | None = None,
    *,
    isp_s: tuple[float, float] = ISP_RANGE_S,
    mdot_kgs: Sequence[tuple[float, float]] | None = None,
    coast_max_s: float | None = None,
    scenario: Scenario | None = None,
) -> DesignBounds:
    """docs/model.md, "Design" bounds: Isp ∈ `isp_s` (s); ṁ_n ∈ `mdot_kgs[n]` (kg/s; default: stage
    n's
    catalogue range); t_c1, t_c2 ∈ [0, `coast_max_s`] (s; default: the scenario's t_final).

    Raises:
        ValueError: naming the field, its value and the valid range, for an empty or
            non-physical interval.
    """
    catalogue = load_catalogue() if catalogue is None else catalogue
    scenario = Scenario() if scenario is None else scenario
    if mdot_kgs is None:
        mdot_kgs = [catalogue.mdot_range(n) for n in (1, 2, 3)]
    mdot = np.asarray(mdot_kgs, dtype=float)
    check_shape("mdot_kgs", mdot, (3, 2))
    isp = np.asarray(isp_s, dtype=float)
    check_shape("isp_s", isp, (2,))
    check_field("isp_s", isp[0], "isp_s[0]")
    check_range("isp_s[1]", isp[1], float(isp[0]), lo_open=True)
    for n in range(3):
        check_range(f"mdot_kgs[{n}][0]", mdot[n, 0], 0.0, lo_open=True)
        check_range(f"mdot_kgs[{n}][1]", mdot[n, 1], float(mdot[n, 0]), lo_open=True)
    coast_max = float(scenario.t_final_s) if coast_max_s is None else float(coast_max_s)
    check_range("coast_max_s", coast_max, 0.0, lo_open=True)
    return DesignBounds(
        lower=Design(isp_s=np.full(3, isp[0]), mdot_kgs=mdot[:, 0], coast_s=[0.0, 0.0]),
        upper=Design(isp_s=np.full(3, isp[1]), mdot_kgs=mdot[:, 1],
                     coast_s=[coast_max, coast_max]),
    )




class DesignSpace(eqx.Module):
    """The eight motor and coast variables (`bounds`) and the `extras` a problem frees, with
    the vehicle and scenario they modify. `from_unit` / `to_unit` map (design, vehicle,
    scenario) to u ∈ [0, 1]ⁿ and back. Build with `design_space`.
    """

    bounds: DesignBounds
    extra_lower: Float[Array, " k"]
    extra_upper: Float[Array, " k"]
    vehicle: Vehicle
    scenario: Scenario
    stage_total_kg: Float[Array, ""]
    extras: tuple[str, ...] = eqx.field(static=True)
    motors: tuple | None = None
    """The motor tables every design of the space flies (`Design.motors`; None: constant
    thrust). A table stage's Isp and ṁ are frozen at `table_isp_s`, `table_mdot_kgs` (its
    averages, for reports): the tables, not they, set its thrust."""
    table_isp_s: Float[Array, "3"] | None = None
    table_mdot_kgs: Float[Array, "3"] | None = None

    @property
    def table_stages(self) -> tuple[int, ...]:
        """The stages (1, 2, 3) that burn a motor table."""
        return () if self.motors is None else tuple(
            i + 1 for i, m in enumerate(self.motors) if m is not None)

    @property
    def names(self) -> tuple[str, ...]:
        return DESIGN_VARIABLES + self.extras

    @property
    def size(self) -> int:
        return len(self.names)

    def _extra(self, u, name):
        k = self.extras.index(name)
        return self.extra_lower[k] + (self.extra_upper[k] - self.extra_lower[k]) * u[8 + k]

    def from_unit(self, u: Float[Array, " n"]):
        """(Design, Vehicle, Scenario) at unit coordinates u (not clipped)."""
        design = self.bounds.from_unit(u[:8])
        if self.motors is not None:
            table = jnp.asarray([m is not None for m in self.motors])
            design = Design(isp_s=jnp.where(table, self.table_isp_s, design.isp_s),
                            mdot_kgs=jnp.where(table, self.table_mdot_kgs, design.mdot_kgs),
                            coast_s=design.coast_s, motors=self.motors)
        vehicle, scenario = self.vehicle, self.scenario
        if "gamma0_deg" in self.extras:
            scenario = eqx.tree_at(lambda s: s.gamma0_deg, scenario,
                                   self._extra(u, "gamma0_deg"))
        if "azimuth_deg" in self.extras:
            scenario = eqx.tree_at(lambda s: s.azimuth_deg, scenario,
                                   self._extra(u, "azimuth_deg"))
        knots = [n for n in self.extras if n.startswith("steer")]
        if knots:
            angles = jnp.stack([self._extra(u, n) for n in knots])
            scenario = eqx.tree_at(lambda s: s.steering.angle_deg, scenario, angles)
        if "payload_kg" in self.extras:
            vehicle = eqx.tree_at(lambda v: v.payload_kg, vehicle, self._extra(u, "payload_kg"))
        if "split1" in self.extras:
            stage = self.stage_total_kg * _shares(self._extra(u, "split1"),
                                                  self._extra(u, "split2"))
            vehicle = eqx.tree_at(lambda v: (v.propellant_kg, v.structure_kg), vehicle,
                                  ((1.0 - STRUCTURAL_EFFICIENCY) * stage,
                                   STRUCTURAL_EFFICIENCY * stage))
        return design, vehicle, scenario

    def to_unit(self, design: Design, vehicle: Vehicle | None = None,
                scenario: Scenario | None = None) -> Float[Array, " n"]:
        """Unit coordinates of a point (the extras from `vehicle` and `scenario`)."""
        vehicle = self.vehicle if vehicle is None else vehicle
        scenario = self.scenario if scenario is None else scenario
        parts = [self.bounds.to_unit(design)]
        lo, hi = self.extra_lower, self.extra_upper
        for k, name in enumerate(self.extras):
            if name == "gamma0_deg":
                x = jnp.asarray(scenario.gamma0_deg, dtype=float)
            elif name == "azimuth_deg":
                x = jnp.asarray(scenario.azimuth_deg, dtype=float)
            elif name.startswith("steer"):
                x = jnp.asarray(scenario.steering.angle_deg, dtype=float)[int(name[5:-4]) - 1]
            elif name == "payload_kg":
                x = jnp.asarray(vehicle.payload_kg, dtype=float)
            else:
                stage = jnp.asarray(vehicle.propellant_kg) + jnp.asarray(vehicle.structure_kg)
                u1, u2 = _unit_shares(stage / jnp.sum(stage))
                parts.append(jnp.atleast_1d(u1 if name == "split1" else u2))
                continue
            parts.append(jnp.atleast_1d((x - lo[k]) / (hi[k] - lo[k])))
        return jnp.concatenate(parts)

    def stage_kg(self, vehicle: Vehicle) -> np.ndarray:
        """Stage masses (structure + propellant) of a vehicle of this space, kg (3,)."""
        return np.asarray(vehicle.propellant_kg) + np.asarray(vehicle.structure_kg)


def _shares(a, b):
    """Stage shares (s1, s2, s3) from the split coordinates in [0, 1] (module docstring)."""
    m = MIN_STAGE_SHARE
    s1 = m + a * (1.0 - 3.0 * m)
    s2 = m + b * (1.0 - s1 - 2.0 * m)
    return jnp.stack([s1, s2, 1.0 - s1 - s2])


def _unit_shares(s):
    m = MIN_STAGE_SHARE
    return (s[0] - m) / (1.0 - 3.0 * m), (s[1] - m) / (1.0 - s[0] - 2.0 * m)


def design_space(
    *,
    free: str | Sequence[str] = "all",
    bounds: DesignBounds | None = None,
    vehicle: Vehicle | None = None,
    scenario: Scenario | None = None,
    gamma0_deg: tuple[float, float] = GAMMA0_BOUNDS_DEG,
    payload_kg: tuple[float, float] = PAYLOAD_BOUNDS_KG,
    azimuth_deg: tuple[float, float] = AZIMUTH_BOUNDS_DEG,
    steering_deg: tuple[float, float] = STEERING_BOUNDS_DEG,
    motors_from: Design | None = None,
) -> DesignSpace:
    """The space of the variables named by `free` (see `free_mask`), with every extra
    (gamma0, payload, split, azimuth, steering) that `free` names; the eight motor and coast
    variables are always part of it (frozen unless freed). The extras' bounds default to the
    parameter registry's (`ascent_jax.PARAMETERS`); a steering program's knot angles (its
    times stay fixed) to `steering_deg`. motors_from: a design with motor tables
    (`Design.motors`) that every design of the space flies (None: constant thrust)."""
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else scenario
    bounds = design_bounds(scenario=scenario) if bounds is None else bounds
    n_knots = 0 if scenario.steering is None else int(np.shape(scenario.steering.t_s)[-1])
    names = _expand(free, n_knots)
    extras = tuple(n for n in EXTRA_VARIABLES + steering_names(n_knots) if n in names)
    lo, hi = [], []
    for name in extras:
        if name in ("gamma0_deg", "payload_kg", "azimuth_deg"):
            pair = dict(gamma0_deg=gamma0_deg, payload_kg=payload_kg,
                        azimuth_deg=azimuth_deg)[name]
            # The box lies inside the parameter's domain (its upper end is checked below).
            check_field(name, pair[0], f"{name}[0]")
            check_field(name, pair[1], f"{name}[1]")
        elif name.startswith("steer"):
            pair = steering_deg
            check_range("steering_deg[0]", pair[0], -MAX_STEERING_DEG, MAX_STEERING_DEG)
            check_range("steering_deg[1]", pair[1], -MAX_STEERING_DEG, MAX_STEERING_DEG)
        else:
            pair = (0.0, 1.0)
        check_range(f"{name}[1]", pair[1], float(pair[0]), lo_open=True)
        lo.append(float(pair[0]))
        hi.append(float(pair[1]))
    total = float(np.sum(np.asarray(vehicle.propellant_kg) + np.asarray(vehicle.structure_kg)))
    tables = {}
    if motors_from is not None and motors_from.motors is not None:
        tables = dict(motors=motors_from.motors, table_isp_s=jnp.asarray(motors_from.isp_s),
                      table_mdot_kgs=jnp.asarray(motors_from.mdot_kgs))
    return DesignSpace(bounds=bounds, extra_lower=jnp.asarray(lo, dtype=float).reshape(-1),
                       extra_upper=jnp.asarray(hi, dtype=float).reshape(-1), vehicle=vehicle,
                       scenario=scenario, stage_total_kg=jnp.asarray(total), extras=extras,
                       **tables)


def steering_names(n_knots: int) -> tuple[str, ...]:
    """The design variables of a steering program's knot angles, deg: steer1_deg, ..."""
    return tuple(f"steer{k + 1}_deg" for k in range(n_knots))


def _expand(free, n_knots: int = 0) -> tuple[str, ...]:
    names = tuple(_GROUPS) if free == "all" else (free,) if isinstance(free, str) else tuple(free)
    if free == "all":
        names = ("isp", "mdot", "coast")
    groups = dict(_GROUPS, steering=steering_names(n_knots))
    out = []
    valid = ("all", *groups, *DESIGN_VARIABLES, *EXTRA_VARIABLES, *groups["steering"])
    for name in names:
        if name in groups:
            if name == "steering" and not n_knots:
                raise ValueError("free = 'steering' needs a scenario with a steering program "
                                 "(Scenario(steering=Steering(t_s, angle_deg))): its knot "
                                 "times stay fixed, its angles are the variables")
            out.extend(groups[name])
        elif name in DESIGN_VARIABLES or name in EXTRA_VARIABLES or name in groups["steering"]:
            out.append(name)
        else:
            raise ValueError(f"free = {name!r} is not one of {valid}")
    if not out:
        raise ValueError("free = () frees no variable; the valid values name at least one")
    return tuple(out)


def free_mask(free: str | Sequence[str] = "all",
              names: Sequence[str] = DESIGN_VARIABLES) -> Bool[Array, " n"]:
    """Which of the variables `names` (a space's order) the optimiser moves.

    `free` is "all" (the eight motor and coast variables), or names among the groups "isp",
    "mdot", "coast", "gamma0", "payload", "split", "azimuth", "steering" and single variable
    names.
    """
    chosen = _expand(free, sum(n.startswith("steer") for n in names))
    missing = [n for n in chosen if n not in names]
    if missing:
        raise ValueError(f"free = {missing[0]!r} is not a variable of this design space "
                         f"({', '.join(names)})")
    return jnp.asarray(np.array([n in chosen for n in names]))
