"""The one registry of named model parameters: where each lives in (Design, Vehicle,
Scenario), its unit, its physical domain and its default bounds.

Dispersions, design and calibration address the model by these names, the same names that head
the columns of a Monte Carlo sample table:

    isp{n}_s, mdot{n}_kgs (stage n = 1, 2, 3), coast1_s, coast2_s,
    gamma0_deg, v0_kms, payload_kg, structure{n}_kg, propellant{n}_kg,
    drag_coefficient, reference_area_m2, scale_height_km, density_scale,

then the factors isp_scale{n} and mdot_scale{n} (a factor on stage n's Isp and mass flow), the
design's stage-split coordinates split1, split2, the launch site's azimuth_deg and
latitude_deg, and the factors on a grain stage's motor burn_rate_scale{n},
propellant_density_scale{n} and throat_scale{n} (`GRAIN_PARAMETERS`). The order is fixed: a
Monte Carlo sample draws parameter j with `fold_in(key_i, j)`, j its position here, so new
parameters go at the end.

`bounds` are the default search box of a design or a calibration (docs/model.md, "Design" and
"Calibration"); None where the box depends on the problem (a stage's mass flow: its catalogue
range; a coast: [0, t_final]) or the parameter is not searched.

The registry is the one home of every domain: the constructors of Design, Vehicle and Scenario,
the configuration file's valid ranges, the design space's bounds and the command line's help
read it (`check_field`, `domain_of`). `FIELDS` holds the domains of the inputs that are not
named parameters (a scenario's t_final_s, r0_km, ...; `Vehicle.from_shares`' total mass and
structural efficiency): they are never sampled, so they stay out of the sample-table order.

`set_values` writes a value (or a batch of values, leading axis n) into copies of the three
pytrees, refusing a concrete value outside the domain; `nominal` reads one back. Both work on
NumPy and JAX arrays, inside jit and grad.
`scale_height_km` needs the exponential atmosphere.
"""

import dataclasses
import math
from collections.abc import Mapping

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._util import check_range
from ._atmosphere import ExponentialAtmosphere
from ._catalogue import ISP_RANGE_S
from ._constants import R_EARTH_KM

__all__ = ["FIELDS", "GRAIN_PARAMETERS", "PARAMETERS", "PARAMETER_NAMES", "STAGED_PARAMETERS",
           "Parameter", "check_field", "domain_of", "nominal", "parameter", "set_values"]


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One named parameter.

    name: its name (a sample-table column). unit: its unit, for tables and plots.
    tree: "design", "vehicle" or "scenario" (None: a design-space coordinate with no single
        home, the stage split; "grain": a factor on a grain stage's GrainMotor). path:
        attribute path inside that tree.
    index: the stage or coast index for a per-stage field, else None.
    lower, upper: the physical domain (a value outside it is refused; an infinite end means
        no bound, and the value must be finite).
    lower_open, upper_open: whether `lower`, `upper` themselves are outside the domain.
    bounds: the default search box (lo, hi), or None (see the module docstring).
    factor: True when the parameter multiplies the value at `path` instead of replacing it
        (isp_scale{n}, mdot_scale{n}; nominal 1).
    """

    name: str
    unit: str
    description: str
    tree: str | None
    path: tuple[str, ...]
    index: int | None
    lower: float
    upper: float = math.inf
    lower_open: bool = False
    bounds: tuple[float, float] | None = None
    factor: bool = False
    upper_open: bool = False

    def contains(self, value) -> np.ndarray:
        """Elementwise: the value lies in the domain."""
        v = np.asarray(value, dtype=float)
        above = v > self.lower if self.lower_open else v >= self.lower
        below = v < self.upper if self.upper_open else v <= self.upper
        return np.isfinite(v) & above & below

    def domain(self) -> str:
        """The domain as text: "(0, inf)", "[-90, 90]", "any finite number"."""
        if math.isinf(self.lower) and math.isinf(self.upper):
            return "any finite number"
        left = "(" if self.lower_open or math.isinf(self.lower) else "["
        right = ")" if self.upper_open or math.isinf(self.upper) else "]"
        return f"{left}{self.lower:g}, {self.upper:g}{right}"

    def check(self, value, field: str | None = None) -> None:
        """ValueError naming `field` (default: this parameter's name), the value and the
        domain unless every element of a concrete `value` lies in the domain; tracers pass."""
        check_range(field or self.name, value, self.lower, self.upper,
                    lo_open=self.lower_open, hi_open=self.upper_open)


def _stage(prefix, unit, description, tree, path, lower, lower_open, **kw):
    return [Parameter(f"{prefix[0]}{n}{prefix[1]}", unit, f"{description}, stage {n}", tree,
                      path, n - 1, lower, lower_open=lower_open, **kw) for n in (1, 2, 3)]


_ALL = [
    *_stage(("isp", "_s"), "s", "specific impulse", "design", ("isp_s",), 0.0, True,
            bounds=ISP_RANGE_S),
    *_stage(("mdot", "_kgs"), "kg/s", "propellant mass flow", "design", ("mdot_kgs",), 0.0,
            True),
    Parameter("coast1_s", "s", "coast after stage-1 burnout", "design", ("coast_s",), 0, 0.0),
    Parameter("coast2_s", "s", "coast after stage-2 burnout", "design", ("coast_s",), 1, 0.0),
    Parameter("gamma0_deg", "deg", "launch flight-path angle", "scenario", ("gamma0_deg",), None,
              -90.0, 90.0, bounds=(50.0, 89.0)),
    Parameter("v0_kms", "km/s", "launch speed", "scenario", ("v0_kms",), None, 0.0,
              lower_open=True, bounds=(0.001, 0.3)),
    # A payload of 0 kg would leave nothing with mass after the last burnout (see
    # docs/model.md, "Vehicle"): the domain is open at 0, for the vehicle, the dispersions and
    # the design.
    Parameter("payload_kg", "kg", "payload on top of the stages", "vehicle", ("payload_kg",),
              None, 0.0, lower_open=True, bounds=(0.1, 400.0)),
    *_stage(("structure", "_kg"), "kg", "structure mass", "vehicle", ("structure_kg",), 0.0,
            False),
    *_stage(("propellant", "_kg"), "kg", "propellant mass", "vehicle", ("propellant_kg",), 0.0,
            True),
    Parameter("drag_coefficient", "", "drag coefficient C_D", "vehicle", ("drag_coefficient",),
              None, 0.0, bounds=(0.1, 2.0)),
    Parameter("reference_area_m2", "m²", "reference area S (diameter 0.25–1.13 m)", "vehicle",
              ("reference_area_m2",), None, 0.0, bounds=(0.05, 1.0)),
    Parameter("scale_height_km", "km", "scale height of the exponential atmosphere",
              "scenario", ("atmosphere", "scale_height_km"), None, 0.0, lower_open=True,
              bounds=(5.0, 10.0)),
    Parameter("density_scale", "", "factor on the atmosphere's density", "scenario",
              ("density_scale",), None, 0.0, bounds=(0.3, 3.0)),
    *_stage(("isp_scale", ""), "", "factor on the specific impulse", "design", ("isp_s",), 0.0,
            True, bounds=(0.8, 1.2), factor=True),
    *_stage(("mdot_scale", ""), "", "factor on the propellant mass flow", "design",
            ("mdot_kgs",), 0.0, True, bounds=(0.5, 2.0), factor=True),
    Parameter("split1", "", "stage-split coordinate: stage 1's share", None, (), None, 0.0, 1.0,
              bounds=(0.0, 1.0)),
    Parameter("split2", "", "stage-split coordinate: stage 2's share of the rest", None, (),
              None, 0.0, 1.0, bounds=(0.0, 1.0)),
    # One turn either way covers every heading; a value past it would only lose digits (1e20
    # deg keeps none of its fraction of a turn), so it is refused, not reduced.
    Parameter("azimuth_deg", "deg", "launch azimuth, clockwise from north", "scenario",
              ("azimuth_deg",), None, -360.0, 360.0, bounds=(0.0, 180.0)),
    Parameter("latitude_deg", "deg", "launch latitude (geocentric)", "scenario",
              ("latitude_deg",), None, -90.0, 90.0),
    *_stage(("burn_rate_scale", ""), "", "factor on the grain's burn-rate coefficient a",
            "grain", ("propellant", "a"), 0.0, True, bounds=(0.5, 2.0), factor=True),
    *_stage(("propellant_density_scale", ""), "", "factor on the grain's propellant density",
            "grain", ("propellant", "density_kgm3"), 0.0, True, bounds=(0.8, 1.2), factor=True),
    *_stage(("throat_scale", ""), "", "factor on the grain motor's throat diameter", "grain",
            ("nozzle", "throat_m"), 0.0, True, bounds=(0.5, 2.0), factor=True),
]

PARAMETERS: dict[str, Parameter] = {p.name: p for p in _ALL}
"""Every named parameter, by name, in sample-table order."""
PARAMETER_NAMES: tuple[str, ...] = tuple(PARAMETERS)


def parameter(name: str) -> Parameter:
    """The Parameter called `name`; ValueError naming the valid names otherwise."""
    try:
        return PARAMETERS[name]
    except KeyError:
        raise ValueError(f"parameter {name!r} is unknown; valid names: "
                         f"{', '.join(PARAMETER_NAMES)}") from None


FIELDS: dict[str, Parameter] = {p.name: p for p in [
    Parameter("t_final_s", "s", "end of the flight", "scenario", ("t_final_s",), None, 0.0),
    Parameter("r0_km", "km", "launch radius", "scenario", ("r0_km",), None, R_EARTH_KM),
    Parameter("mu_km3_s2", "km³/s²", "gravitational parameter", "scenario", ("mu_km3_s2",),
              None, 0.0),
    Parameter("longitude_deg", "deg", "launch longitude, east positive", "scenario",
              ("longitude_deg",), None, -360.0, 360.0),
    Parameter("earth_rotation_rad_s", "rad/s", "the Earth's rotation rate", "scenario",
              ("earth_rotation_rad_s",), None, 0.0),
    Parameter("total_mass_kg", "kg", "the mass the stages share (Vehicle.from_shares)",
              "from_shares", (), None, 0.0, lower_open=True),
    Parameter("structural_efficiency", "", "SE = m_c/(m_c + m_p) (Vehicle.from_shares)",
              "from_shares", (), None, 0.0, 1.0, upper_open=True),
    # A planet and a staged vehicle (model/_planet.py, model/_stages.py).
    Parameter("radius_km", "km", "the planet's radius", "planet", ("radius_km",), None, 0.0,
              lower_open=True),
    Parameter("thrust_kN", "kN", "an engine's thrust", "stage", ("thrust_kN",), None, 0.0,
              lower_open=True),
    Parameter("burn_s", "s", "an engine's burn time at full thrust", "stage", ("burn_s",), None,
              0.0, lower_open=True),
    Parameter("count", "", "the boosters of a group", "booster", ("count",), None, 1.0, 64.0),
    Parameter("ignition_s", "s", "a booster group's ignition after its stage's", "booster",
              ("ignition_s",), None, 0.0),
    Parameter("coast_before_s", "s", "the coast before a stage's ignition", "stage",
              ("coast_before_s",), None, 0.0),
    Parameter("cutoff_s", "s", "a free cutoff, after the stage's ignition", "stage",
              ("cutoff_s",), None, 0.0, lower_open=True),
]}
"""The domains of inputs that are not named parameters: never sampled, designed or fitted."""

# A pytree's per-stage field has the domain of its stage-1 parameter (all stages share it).
_STAGE_FIELDS = {"isp_s": "isp1_s", "mdot_kgs": "mdot1_kgs", "coast_s": "coast1_s",
                 "structure_kg": "structure1_kg", "propellant_kg": "propellant1_kg"}


def domain_of(field: str) -> Parameter:
    """The Parameter that holds the domain of `field`: a named parameter, an entry of
    `FIELDS`, or a per-stage field of a pytree (Design.isp_s: isp1_s's domain)."""
    name = _STAGE_FIELDS.get(field, field)
    found = PARAMETERS.get(name) or FIELDS.get(name)
    if found is None:
        raise ValueError(f"{field!r} has no domain in the registry; valid names: "
                         f"{', '.join((*PARAMETER_NAMES, *FIELDS, *_STAGE_FIELDS))}")
    return found


def check_field(field: str, value, label: str | None = None) -> None:
    """Refuse a concrete `value` of `field` outside its registered domain (ValueError naming
    `label`, default `field`, the value and the valid range)."""
    domain_of(field).check(value, label or field)


GRAIN_PARAMETERS: tuple[str, ...] = tuple(p.name for p in _ALL if p.tree == "grain")
"""The factors on a grain stage's motor (a GrainMotor's propellant and nozzle): only
`monte_carlo`, given the stage's grain, disperses them (its table is simulated again)."""

MAX_STAGES = 6
"""The most stages a `StagedVehicle` has (model/_stages.py reads it from here)."""


def _moved(like, tree, path, index=None, **kw):
    """The registered parameter `like`, homed in a staged flight's `tree` at `path`."""
    return dataclasses.replace(PARAMETERS[like], tree=tree, path=path, index=index, **kw)


def _staged_stage(prefix, like, tree, path):
    return [_moved(like, tree, path, n - 1, name=f"{prefix[0]}{n}{prefix[1]}",
                   description=f"{PARAMETERS[like].description.rsplit(',', 1)[0]}, stage {n}")
            for n in range(1, MAX_STAGES + 1)]


STAGED_PARAMETERS: dict[str, Parameter] = {p.name: p for p in [
    # isp_scale{k}: on every engine of stage k (its boosters and a motor table included).
    *_staged_stage(("isp_scale", ""), "isp_scale1", "deviation", ("isp_scale",)),
    *_staged_stage(("structure", "_kg"), "structure1_kg", "deviation", ("structure_kg",)),
    _moved("payload_kg", "design", ("payload_kg",)),
    _moved("drag_coefficient", "deviation", ("drag_coefficient",)),
    _moved("density_scale", "planet", ("density_scale",)),
    _moved("gamma0_deg", "site", ("gamma0_deg",)),
    _moved("v0_kms", "site", ("v0_kms",), lower_open=False),
    _moved("azimuth_deg", "site", ("azimuth_deg",)),
    _moved("latitude_deg", "site", ("latitude_deg",)),
]}
"""The parameters a staged vehicle's dispersions vary (`staged_monte_carlo`), in sample order
(a draw of parameter j uses `fold_in(key_i, j)`, j its position here). Their homes: the
`StagedDeviation` (isp_scale{k} a factor, structure{k}_kg the stage's structure), the
`StagedDesign` (payload_kg), the `Planet` (density_scale) and the `LaunchSite`."""


def _get_leaf(trees, p: Parameter):
    if p.tree is None:
        raise ValueError(f"parameter {p.name!r} is a design-space coordinate, not a field of "
                         "the design, vehicle or scenario")
    if p.tree == "grain":
        raise ValueError(f"parameter {p.name!r} is a factor on a grain motor, not a field of "
                         "the design, vehicle or scenario: monte_carlo disperses it, given the "
                         "stage's grain (grains=)")
    node = trees[p.tree]
    for attr in p.path:
        if p.path[-1] == "scale_height_km" and attr == "atmosphere" and not isinstance(
                getattr(node, attr), ExponentialAtmosphere):
            raise ValueError(f"parameter {p.name!r} needs the exponential atmosphere; the "
                             f"scenario has {type(getattr(node, attr)).__name__}")
        node = getattr(node, attr)
    return node


def nominal(name: str, design, vehicle, scenario):
    """The value of parameter `name` in these pytrees (an array, batched if they are); 1 for a
    factor (its nominal value)."""
    p = parameter(name)
    if p.factor:
        return 1.0
    leaf = _get_leaf(dict(design=design, vehicle=vehicle, scenario=scenario), p)
    xp = np if isinstance(leaf, np.ndarray | float | int) else jnp
    leaf = xp.asarray(leaf, dtype=float)
    return leaf if p.index is None else leaf[..., p.index]


def set_values(values: Mapping[str, object], design, vehicle, scenario):
    """Copies of (design, vehicle, scenario) with the named parameters set to `values`.

    A value may be a scalar or an array with a leading batch axis (n,); the pytree leaf it goes
    into is broadcast to that batch. A factor (isp_scale{n}, mdot_scale{n}) multiplies its leaf
    instead of replacing it. NumPy in, NumPy out (for the batched engine); JAX arrays
    and tracers work too (for gradients).
    """
    trees = dict(design=design, vehicle=vehicle, scenario=scenario)
    for name, value in values.items():
        p = parameter(name)
        leaf = _get_leaf(trees, p)
        use_np = isinstance(value, np.ndarray | float | int) and isinstance(
            leaf, np.ndarray | float | int)
        xp = np if use_np else jnp
        value = xp.asarray(value, dtype=float)
        # tree_at skips the constructors' checks: refuse a known value outside the domain
        # here (a tracer passes; inside jit a bad value becomes a status, not an exception).
        p.check(value)
        leaf = xp.asarray(leaf, dtype=float)
        if p.index is None:
            new = value + xp.zeros_like(leaf) if leaf.ndim else value
        else:
            batch = np.broadcast_shapes(value.shape, leaf.shape[:-1])
            full = xp.broadcast_to(leaf, batch + leaf.shape[-1:])
            mask = np.arange(leaf.shape[-1]) == p.index
            if p.factor:
                new = full * xp.where(mask, xp.asarray(value)[..., None], 1.0)
            else:
                new = xp.where(mask, xp.asarray(value)[..., None], full)
        trees[p.tree] = eqx.tree_at(lambda t, path=p.path: _walk(t, path), trees[p.tree], new)
    return trees["design"], trees["vehicle"], trees["scenario"]


def _walk(tree, path):
    for attr in path:
        tree = getattr(tree, attr)
    return tree
