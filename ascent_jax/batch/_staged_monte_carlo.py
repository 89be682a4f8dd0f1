"""Monte Carlo dispersion analysis of a staged vehicle (docs/model.md, "Dispersions of a staged
vehicle"): n draws of the `STAGED_PARAMETERS` a spec disperses, flown open-loop with the
nominal design by `fly_staged_batch`, and judged by the target's elements within their
tolerances (`reached_elements`).

The draws are the study's sampler on the staged registry (`Dispersions(..., registry=
STAGED_PARAMETERS)`): sample i is the same bits whatever n, the chunk size or the device count.
Every member is flown by one program whichever parameters are dispersed (each undispersed one
holds its nominal value), so a new spec compiles nothing.
"""

import dataclasses
import re
import time

import numpy as np

from .._util import check_count
from ..flight import StagedDesign, StagedDeviation, StagedFlight
from ..model import (
    EARTH,
    STAGED_PARAMETERS,
    ElementTarget,
    LaunchSite,
    Planet,
    StagedVehicle,
    element_misses,
    element_tolerances,
    reached_elements,
)
from ._dispersions import Dispersions, Normal, TruncatedNormal, sample_values
from ._monte_carlo import MAX_SAMPLES, SEED_MAX, InsertionTally
from ._staged import fly_staged_batch

__all__ = ["StagedMonteCarloResult", "default_staged_dispersions", "staged_monte_carlo"]

_SITE_FIELDS = ("latitude_deg", "longitude_deg", "azimuth_deg", "v0_kms", "gamma0_deg",
                "altitude_km")


@dataclasses.dataclass(frozen=True, repr=False)
class StagedMonteCarloResult(InsertionTally):
    """The outcome of `staged_monte_carlo`.

    samples: parameter name → values (n,), for every dispersed parameter.
    flight: the `StagedFlight` of every sample. inserted: (n,) the criterion per sample.
    misses: element name → (n,) each constrained element's miss (km, -, deg).
    tolerances: the tolerance on each element. wall_s: seconds, compilation included.
    """

    n: int
    seed: int
    dispersions: Dispersions
    samples: dict
    flight: StagedFlight
    inserted: np.ndarray
    misses: dict
    target: ElementTarget
    tolerances: dict
    wall_s: float


def default_staged_dispersions(vehicle: StagedVehicle) -> Dispersions:
    """The dispersions of docs/model.md, "Dispersions of a staged vehicle", for `vehicle`:
    each stage's Isp 0.5 % (1σ, its boosters' with it) and structure 1 %, C_D 5 % and the
    air's density 5 % (truncated at 3σ), the study's defaults carried over."""
    spec = {}
    for k in range(1, vehicle.n_stages + 1):
        spec[f"isp_scale{k}"] = Normal(0.005)
        spec[f"structure{k}_kg"] = Normal(0.01, relative=True)
    spec["drag_coefficient"] = Normal(0.05, relative=True)
    spec["density_scale"] = TruncatedNormal(0.05, relative=True)
    return Dispersions(spec, STAGED_PARAMETERS)


def _staged_spec(dispersions, vehicle: StagedVehicle) -> Dispersions:
    """`dispersions` on the staged registry, refusing a stage the vehicle does not have."""
    if not isinstance(dispersions, Dispersions) or dispersions.registry is not STAGED_PARAMETERS:
        items = dict(dispersions)
        dispersions = Dispersions(items, STAGED_PARAMETERS)
    for name in dispersions:
        p = STAGED_PARAMETERS[name]
        if p.index is not None and p.index >= vehicle.n_stages:
            raise ValueError(f"dispersions[{name!r}]: the vehicle has {vehicle.n_stages} "
                             f"stages; {re.sub(r'[0-9]', 'k', name)} is valid for k = 1 .. "
                             f"{vehicle.n_stages}")
    return dispersions


def _nominals(vehicle, design, site, planet) -> dict:
    """The nominal value of every staged parameter."""
    out = {}
    for name, p in STAGED_PARAMETERS.items():
        if p.tree == "deviation" and p.path == ("isp_scale",):
            out[name] = 1.0
        elif p.path == ("structure_kg",):
            out[name] = (vehicle.stages[p.index].structure_kg if p.index < vehicle.n_stages
                         else 0.0)
        elif name == "payload_kg":
            out[name] = vehicle.payload_kg if design.payload_kg is None else design.payload_kg
        elif name == "drag_coefficient":
            out[name] = vehicle.drag_coefficient
        elif p.tree == "planet":
            out[name] = planet.density_scale
        else:
            out[name] = getattr(site, name)
    return {k: float(np.asarray(v)) for k, v in out.items()}


def _members(values: dict, nominals: dict, vehicle, design, site, planet, n: int):
    """(designs, deviations, sites, planet) of n members: every field a batch of n, the
    sample's value where dispersed and the nominal one elsewhere."""
    def column(name):
        return np.asarray(values.get(name, np.full(n, nominals[name])), dtype=float)

    s = vehicle.n_stages
    isp = np.stack([column(f"isp_scale{k}") for k in range(1, s + 1)], axis=-1)
    structure = np.stack([column(f"structure{k}_kg") - nominals[f"structure{k}_kg"]
                          for k in range(1, s + 1)], axis=-1)
    deviations = StagedDeviation(isp_scale=isp, structure_kg=structure,
                                 drag_coefficient=column("drag_coefficient"))
    designs = StagedDesign(free=design.free, attitude=design.attitude,
                           payload_kg=column("payload_kg"))
    sites = LaunchSite(**{f: column(f) if f in nominals else
                          np.full(n, float(np.asarray(getattr(site, f))))
                          for f in _SITE_FIELDS})
    planets = Planet(planet.mu_km3_s2, planet.radius_km, planet.rotation_rad_s,
                     planet.atmosphere, density_scale=column("density_scale"))
    return designs, deviations, sites, planets


def staged_monte_carlo(
    vehicle: StagedVehicle,
    design: StagedDesign,
    target: ElementTarget,
    dispersions,
    *,
    n: int,
    seed: int = 0,
    site: LaunchSite | None = None,
    planet: Planet = EARTH,
    tolerances: dict | None = None,
    rtol: float = 1e-10,
    chunk_size: int = 1024,
    devices=None,
    progress=None,
) -> StagedMonteCarloResult:
    """Fly n dispersed copies of `vehicle` with the nominal `design` (open loop: the same
    coasts, cutoffs and attitude program) from `site` on `planet`, and judge each by `target`
    within `tolerances` (`element_tolerances`).

    `dispersions`: a `Dispersions` on `STAGED_PARAMETERS`, or a mapping name → distribution.
    rtol is the solver's tolerance (atol the same). `progress(done, n)` is called after each
    chunk."""
    start = time.perf_counter()
    check_count("n", n, 1, MAX_SAMPLES)
    check_count("seed", seed, 0, SEED_MAX)
    site = LaunchSite() if site is None else site
    tol = element_tolerances(tolerances)
    spec = _staged_spec(dispersions, vehicle)
    nominals = _nominals(vehicle, design, site, planet)
    spec.check_domain(nominals)
    values = sample_values(spec, nominals, seed, 0, n)
    members = _members(values, nominals, vehicle, design, site, planet, n)
    designs, deviations, sites, planets = members
    flight = fly_staged_batch(vehicle, designs, deviations=deviations, sites=sites,
                              planet=planets, rtol=rtol, atol=rtol, chunk_size=chunk_size,
                              devices=devices, progress=progress)
    status = np.asarray(flight.status)
    inserted = reached_elements(status, flight.elements, target, tol)
    return StagedMonteCarloResult(
        n=n, seed=seed, dispersions=spec, samples=values, flight=flight, inserted=inserted,
        misses=element_misses(flight.elements, target), target=target, tolerances=tol,
        wall_s=time.perf_counter() - start)
