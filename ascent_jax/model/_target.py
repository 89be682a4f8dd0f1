"""The target orbit and the reach criterion (docs/model.md, "Target orbit").

The design target is the 100 × 200 km orbit: rp = 6478.14 km, ra = 6578.14 km. A flight
*reaches* it when its status is OK at the end of the flight, its orbit is bound,
|ra − ra*| ≤ 1 km and rp ≥ 6477 km (about 99 km altitude). The same criterion judges a design,
a Monte Carlo sample and a payload optimum.
"""

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._util import as_float_numpy, check_range
from ._constants import MU_KM3_S2, R_EARTH_KM
from ._orbit import ClassicalElements, classical_elements
from ._status import Status

__all__ = [
    "ELEMENT_NAMES", "ELEMENT_TOLERANCES", "INJECTION", "REACH_INCLINATION_TOL_DEG",
    "REACH_RA_TOL_KM", "REACH_RP_MIN_KM", "TARGET", "ElementTarget", "InjectionState",
    "OrbitTarget", "element_misses", "element_tolerances", "reached", "reached_elements",
    "reached_target",
]

REACH_RA_TOL_KM = 1.0
"""Reach criterion: |ra − ra*| ≤ 1 km ..."""
REACH_RP_MIN_KM = 6477.0
"""... and rp ≥ 6477 km (about 99 km altitude)."""
REACH_INCLINATION_TOL_DEG = 0.1
"""... and, for a target with an inclination, |i − i*| ≤ 0.1°."""


class OrbitTarget(eqx.Module):
    """A target orbit by its apsis radii, km, both above the Earth's surface (R_E), and
    optionally its inclination, deg in [0, 180] (None: any plane). The inclination is a plain
    number: it decides the length of the design residual.

    The reach criterion's tolerances (docs/model.md, "Target orbit") travel with it:
    ra_tol_km (> 0; default 1 km) on |ra − ra*|, rp_min_km (> R_E; default 6477 km) the least
    periapsis radius, inclination_tol_deg (in (0, 180]; default 0.1°) on |i − i*|. They are
    plain numbers, used only where flights are judged."""

    rp_km: Float[Array, ""]
    ra_km: Float[Array, ""]
    inclination_deg: float | None = eqx.field(static=True)
    ra_tol_km: Float[Array, ""]
    rp_min_km: Float[Array, ""]
    inclination_tol_deg: Float[Array, ""]

    def __init__(self, rp_km: Float[ArrayLike, ""], ra_km: Float[ArrayLike, ""],
                 inclination_deg: float | None = None, *,
                 ra_tol_km: float = REACH_RA_TOL_KM, rp_min_km: float = REACH_RP_MIN_KM,
                 inclination_tol_deg: float = REACH_INCLINATION_TOL_DEG):
        # NumPy for plain numbers, so that building one (TARGET at import) does not start a
        # JAX backend: the command line chooses the number of host devices first.
        self.rp_km = rp_km if isinstance(rp_km, jax.Array) else as_float_numpy("rp_km", rp_km)
        self.ra_km = ra_km if isinstance(ra_km, jax.Array) else as_float_numpy("ra_km", ra_km)
        if inclination_deg is not None:
            check_range("inclination_deg", inclination_deg, 0.0, 180.0)
            inclination_deg = float(inclination_deg)
        self.inclination_deg = inclination_deg
        # Values, not static fields: a target passed to a compiled design problem compiles
        # nothing new for another tolerance (only the judging, in NumPy, reads them).
        for name, value, lo, hi in (("ra_tol_km", ra_tol_km, 0.0, np.inf),
                                    ("rp_min_km", rp_min_km, R_EARTH_KM, np.inf),
                                    ("inclination_tol_deg", inclination_tol_deg, 0.0, 180.0)):
            check_range(name, value, lo, hi, lo_open=True)
            setattr(self, name, value if isinstance(value, jax.Array)
                    else as_float_numpy(name, value))

    def __check_init__(self):
        if isinstance(self.rp_km, jax.core.Tracer) or isinstance(self.ra_km, jax.core.Tracer):
            return
        check_range("rp_km", self.rp_km, R_EARTH_KM, np.inf, lo_open=True)
        check_range("ra_km", self.ra_km, float(self.rp_km))

    def criterion(self) -> dict:
        """The reach criterion it judges by, as plain data (for result files)."""
        out = dict(status="ok", ra_tol_km=float(self.ra_tol_km),
                   rp_min_km=float(self.rp_min_km))
        if self.inclination_deg is not None:
            out["inclination_tol_deg"] = float(self.inclination_tol_deg)
        return out

    def criterion_text(self) -> str:
        """One line: the reach criterion in words, with the model section it is defined in."""
        inc = ("" if self.inclination_deg is None else
               f", |i − {self.inclination_deg:g}°| ≤ {float(self.inclination_tol_deg):g}°")
        return (f"reach criterion: status ok, |ra − {float(self.ra_km):g} km| ≤ "
                f"{float(self.ra_tol_km):g} km, rp ≥ {float(self.rp_min_km):g} km{inc} "
                "(docs/model.md, Target orbit)")

    @property
    def n_residuals(self) -> int:
        """The length of the design residual: (ra, rp), and the plane with an inclination."""
        return 2 if self.inclination_deg is None else 3

    @property
    def a_km(self) -> Float[Array, ""]:
        return 0.5 * (self.rp_km + self.ra_km)

    @property
    def e(self) -> Float[Array, ""]:
        return (self.ra_km - self.rp_km) / (self.ra_km + self.rp_km)

    @property
    def energy_km2s2(self) -> Float[Array, ""]:
        return -MU_KM3_S2 / (2.0 * self.a_km)

    @property
    def h_km2s(self) -> Float[Array, ""]:
        return jnp.sqrt(MU_KM3_S2 * self.a_km * (1.0 - self.e**2))

    def __repr__(self) -> str:
        inc = "" if self.inclination_deg is None else f", inclination_deg={self.inclination_deg:g}"
        tols = "".join(f", {name}={float(getattr(self, name)):g}" for name, default in (
            ("ra_tol_km", REACH_RA_TOL_KM), ("rp_min_km", REACH_RP_MIN_KM),
            ("inclination_tol_deg", REACH_INCLINATION_TOL_DEG))
            if float(getattr(self, name)) != default)
        return (f"OrbitTarget(rp_km={float(self.rp_km):.6g}, ra_km={float(self.ra_km):.6g}{inc}"
                f"{tols})")


TARGET = OrbitTarget(rp_km=R_EARTH_KM + 100.0, ra_km=R_EARTH_KM + 200.0)
"""The 100 × 200 km orbit: rp = 6478.14 km, ra = 6578.14 km (a = 6528.14 km, e = 0.0077)."""


class InjectionState(NamedTuple):
    """The state at injection into the target orbit: radius km, speed km/s, flight-path angle
    rad."""

    r_km: float
    V_kms: float
    gamma_rad: float


INJECTION = InjectionState(r_km=float(TARGET.ra_km), V_kms=7.75439, gamma_rad=0.0)
"""Injection at the target's apoapsis (docs/model.md, "Reference trajectory"): r = ra* =
6578.14 km, V = 7.75439 km/s (the study's printed value; the vis-viva speed at ra* is 7.754379),
γ = 0. The 2PBVP's terminal condition."""


def reached(status, rp_km, ra_km, target: OrbitTarget = TARGET, *,
            ra_tol_km: float | None = None, rp_min_km: float | None = None,
            inclination_rad=None):
    """The reach criterion elementwise (NumPy): status OK, bound (finite ra),
    |ra − ra*| ≤ ra_tol_km and rp ≥ rp_min_km (default: the target's); for a target with an
    inclination, also |i − i*| ≤ its inclination_tol_deg (`inclination_rad` is then
    required)."""
    ra_tol_km = float(target.ra_tol_km) if ra_tol_km is None else ra_tol_km
    rp_min_km = float(target.rp_min_km) if rp_min_km is None else rp_min_km
    ra = np.asarray(ra_km, dtype=float)
    ok = ((np.asarray(status) == int(Status.OK)) & np.isfinite(ra)
          & (np.abs(ra - float(target.ra_km)) <= ra_tol_km)
          & (np.asarray(rp_km, dtype=float) >= rp_min_km))
    if target.inclination_deg is not None:
        if inclination_rad is None:
            raise ValueError("the target has an inclination; give the flights' "
                             "inclination_rad to judge them")
        inc = np.rad2deg(np.asarray(inclination_rad, dtype=float))
        ok = ok & (np.abs(inc - target.inclination_deg) <= float(target.inclination_tol_deg))
    return ok


def reached_target(flight, target: OrbitTarget = TARGET, *,
                   ra_tol_km: float | None = None,
                   rp_min_km: float | None = None) -> bool:
    """The reach criterion for one Flight (see the module docstring)."""
    return bool(reached(flight.status, flight.orbit.rp_km, flight.orbit.ra_km, target,
                        ra_tol_km=ra_tol_km, rp_min_km=rp_min_km,
                        inclination_rad=flight.orbit.inclination_rad))


ELEMENT_NAMES = ("a_km", "e", "inclination_deg", "raan_deg", "argp_deg", "rp_km", "ra_km")
"""The orbit quantities an `ElementTarget` may constrain."""


class ElementTarget(eqx.Module):
    """The orbit to reach: any subset of a_km, e, inclination_deg, raan_deg, argp_deg, rp_km,
    ra_km (None: free). Angles in deg; Ω and ω are compared on the circle."""

    a_km: float | None = None
    e: float | None = None
    inclination_deg: float | None = None
    raan_deg: float | None = None
    argp_deg: float | None = None
    rp_km: float | None = None
    ra_km: float | None = None

    def __check_init__(self):
        if not self.names:
            raise ValueError("target constrains nothing; give at least one of "
                             f"{', '.join(ELEMENT_NAMES)}")
        for name in ("a_km", "rp_km", "ra_km"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise ValueError(f"target.{name} = {value!r} is outside the valid range (0, inf)")
        if self.e is not None and not 0 <= self.e < 1:
            raise ValueError(f"target.e = {self.e!r} is outside the valid range [0, 1)")
        if self.inclination_deg is not None and not 0 <= self.inclination_deg <= 180:
            raise ValueError(f"target.inclination_deg = {self.inclination_deg!r} is outside the "
                             "valid range [0, 180]")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n for n in ELEMENT_NAMES if getattr(self, n) is not None)

    def residuals(self, y: Float[Array, "..."], mu) -> Float[Array, "..."]:
        """The scaled misses of a state y = (r km, v km/s, ...) about a body of μ (km³/s²),
        all zero exactly when the orbit is the target's.

        With all five of a, e, i, Ω, ω the misses are those of the orbit's vectors: the angular
        momentum h − h* over |h*| (3) and the eccentricity vector's components along the
        target's periapsis direction P̂ and its normal Q̂ in the plane, e·P̂ − e* and e·Q̂. They
        fix the same orbit as the elements, but are smooth everywhere: no angle wraps and no
        undefined ω while the orbit is still near circular, as it is early in a solve. Otherwise
        one miss per constrained quantity: relative for a, rp, ra; absolute for e; rad on the
        circle for the angles."""
        if set(self.names) >= {"a_km", "e", "inclination_deg", "raan_deg", "argp_deg"}:
            h_target, p_hat, q_hat = _target_vectors(self, mu)
            r_vec, v_vec = y[0:3], y[3:6]
            h = jnp.cross(r_vec, v_vec)
            e_vec = jnp.cross(v_vec, h) / mu - r_vec / jnp.linalg.norm(r_vec)
            out = [(h - h_target) / jnp.linalg.norm(h_target),
                   jnp.stack([e_vec @ p_hat - self.e, e_vec @ q_hat])]
            rest = [n for n in self.names if n in ("rp_km", "ra_km")]
            if rest:
                out.append(ElementTarget(**{n: getattr(self, n) for n in rest})
                           .residuals(y, mu))
            return jnp.concatenate(out)
        el = classical_elements(y[0:3], y[3:6], mu)
        a, e = el.a_km, el.e
        got = dict(a_km=a, e=e, inclination_deg=el.inclination_rad, raan_deg=el.raan_rad,
                   argp_deg=el.argp_rad, rp_km=a * (1 - e), ra_km=a * (1 + e))
        out = []
        for name in self.names:
            want = getattr(self, name)
            if name in ("a_km", "rp_km", "ra_km"):
                out.append(got[name] / want - 1.0)
            elif name == "e":
                out.append(got[name] - want)
            else:
                d = got[name] - np.deg2rad(want)
                out.append(jnp.arctan2(jnp.sin(d), jnp.cos(d)))
        return jnp.stack(out)


def _target_vectors(target: ElementTarget, mu):
    """The target orbit's angular momentum h* (3, km²/s) and its perifocal unit vectors P̂
    (to periapsis) and Q̂ (90° on in the direction of motion)."""
    i, raan, argp = (np.deg2rad(x) for x in (target.inclination_deg, target.raan_deg,
                                             target.argp_deg))
    co, so, ci, si, cw, sw = (np.cos(raan), np.sin(raan), np.cos(i), np.sin(i), np.cos(argp),
                              np.sin(argp))
    p_hat = np.array([co * cw - so * sw * ci, so * cw + co * sw * ci, sw * si])
    q_hat = np.array([-co * sw - so * cw * ci, -so * sw + co * cw * ci, cw * si])
    w_hat = np.array([so * si, -co * si, ci])
    h = jnp.sqrt(mu * target.a_km * (1.0 - target.e ** 2))
    return h * w_hat, p_hat, q_hat


ELEMENT_TOLERANCES: dict[str, float] = {
    "a_km": 10.0, "e": 1e-3, "inclination_deg": 0.1, "raan_deg": 0.1, "argp_deg": 0.5,
    "rp_km": 10.0, "ra_km": 10.0}
"""The default insertion tolerance on each element of an `ElementTarget` (km, dimensionless,
deg): a dispersed staged flight is inserted when every element the target constrains is within
its tolerance (`reached_elements`)."""


def element_tolerances(given=None) -> dict[str, float]:
    """`ELEMENT_TOLERANCES` with the entries of `given` replaced; ValueError naming a name that
    is not an element or a tolerance that is not a positive finite number."""
    out = dict(ELEMENT_TOLERANCES)
    for name, value in (given or {}).items():
        if name not in out:
            raise ValueError(f"tolerances[{name!r}] is not an element; valid names: "
                             f"{', '.join(ELEMENT_NAMES)}")
        if isinstance(value, bool) or not isinstance(value, int | float) or not (
                np.isfinite(value) and value > 0):
            raise ValueError(f"tolerances[{name!r}] = {value!r} is outside the valid range "
                             "(0, inf)")
        out[name] = float(value)
    return out


def element_misses(elements: ClassicalElements, target: ElementTarget) -> dict[str, np.ndarray]:
    """Each element the target constrains, as the flown orbit misses it: km for a, rp, ra;
    dimensionless for e; deg for the angles, Ω and ω on the circle (in [−180, 180))."""
    a = np.asarray(elements.a_km, dtype=float)
    e = np.asarray(elements.e, dtype=float)
    got = dict(a_km=a, e=e, inclination_deg=np.rad2deg(np.asarray(elements.inclination_rad)),
               raan_deg=np.rad2deg(np.asarray(elements.raan_rad)),
               argp_deg=np.rad2deg(np.asarray(elements.argp_rad)),
               rp_km=a * (1.0 - e), ra_km=a * (1.0 + e))
    out = {}
    for name in target.names:
        d = got[name] - getattr(target, name)
        if name in ("raan_deg", "argp_deg"):
            d = (d + 180.0) % 360.0 - 180.0
        out[name] = d
    return out


def reached_elements(status, elements: ClassicalElements, target: ElementTarget,
                     tolerances=None) -> np.ndarray:
    """True where a flight ended OK on a bound orbit whose every constrained element is within
    its tolerance of the target's (`element_tolerances(tolerances)`)."""
    tol = element_tolerances(tolerances)
    e = np.asarray(elements.e, dtype=float)
    ok = (np.asarray(status) == Status.OK) & np.isfinite(e) & (e < 1.0) & (
        np.asarray(elements.a_km) > 0)
    for name, miss in element_misses(elements, target).items():
        ok &= np.isfinite(miss) & (np.abs(miss) <= tol[name])
    return ok
