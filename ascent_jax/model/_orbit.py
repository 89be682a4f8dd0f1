"""Osculating two-body orbit of a planar state (docs/model.md, "Orbit", study eqs 13–17).

The study writes the elements in the ellipse-only form

    a = 1/(2/r − V²/μ),  h = r V cos γ,  e = sqrt(1 − h²/(μ a)),  rp = a(1 − e),  ra = a(1 + e).

A simulator also meets states for which that form divides by zero or takes the root of a
negative number: escape (a → ∞ or a < 0), a vertical fall (h = 0) and a circular orbit (e = 0,
where the root has an infinite derivative). This module computes the same quantities through
forms that are equal to the study's wherever the study's are defined, but finite everywhere:

    ε  = V²/2 − μ/r                                     specific energy
    e  = |e_vec|,  e cos ν = r v_t²/μ − 1,  e sin ν = r v_t v_r/μ
                                                         (v_t = V cos γ, v_r = V sin γ)
    a  = −μ/(2ε)
    rp = h²/(μ(1 + e))                                    exact even for e → 1
    ra = a(1 + e) for a bound orbit, +inf otherwise

The eccentricity comes from the components of the eccentricity vector rather than from
e² = 1 + 2εh²/μ² because the latter subtracts two numbers close to 1 on a near-circular orbit, so a
state that is circular to the last bit gives e ≈ 1e-8; the component form gives e ≈ 1e-16.

Conventions for the unbound and degenerate cases (see `Conic`):

- hyperbola: a < 0 (a = −μ/(2ε)), e > 1, ra = +inf;
- parabola (|ε| within a relative 1e-12 of zero): a = +inf, e = 1 to rounding, ra = +inf;
- rectilinear (h = 0 to a relative 1e-12, e.g. a vertical fall): e = 1, rp = 0; a = −μ/(2ε)
  (or +inf if ε = 0), and ra = 2a, the radius at which the body stops, when bound, else +inf.

Every branch that is masked by `jnp.where` is fed a harmless value in its masked lanes (the
"double-where" trick), so reverse-mode gradients are finite in every branch, not only forward
values: `jnp.where` selects the cotangent, but a masked lane that computes 1/0 or sqrt'(0) still
multiplies its zero cotangent by inf and poisons the sum with NaN.
"""

import enum
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, Int

from .._util import numeric_repr
from ._constants import MU_KM3_S2

__all__ = ["ClassicalElements", "Conic", "OrbitalElements", "classical_elements", "orbit_of",
           "orbital_elements", "state_from_elements"]

# A state is called parabolic or rectilinear when it is so to within this relative tolerance:
# exact zeros almost never occur in floating point (cos(π/2) is 6e-17), so the classification has
# to allow for rounding, and 1e-12 is ~1e4 ulps, well above rounding but far below any physical
# difference between the classes.
_CLASS_RTOL = 1e-12


class Conic(enum.IntEnum):
    """Kind of two-body trajectory, as stored in `OrbitalElements.conic`.

    ELLIPSE (includes the circle): ε < 0 and h ≠ 0.
    PARABOLA: ε = 0 (to a relative 1e-12 of μ/r) and h ≠ 0.
    HYPERBOLA: ε > 0 and h ≠ 0.
    RECTILINEAR: h = 0 (to a relative 1e-12 of r V), whatever ε: a radial (e.g. vertical) line,
        the degenerate e = 1 limit of all three; bound when ε < 0.
    """

    ELLIPSE = 0
    PARABOLA = 1
    HYPERBOLA = 2
    RECTILINEAR = 3


class OrbitalElements(eqx.Module):
    """In-plane osculating elements; every field broadcasts over the same leading shape.

    Attributes:
        a_km: semi-major axis, km. Negative for a hyperbola, +inf for a parabola.
        e: eccentricity, dimensionless (1 for a rectilinear trajectory).
        h_km2s: specific angular momentum r V cos γ, km²/s.
        energy_km2s2: specific mechanical energy V²/2 − μ/r, km²/s².
        rp_km: periapsis radius, km (0 for a rectilinear trajectory).
        ra_km: apoapsis radius, km; +inf for an unbound trajectory.
        conic: `Conic` code as an int32 array.
        inclination_rad: the orbit's inclination, rad, where the state's place on the globe
            is known (`orbit_of`), else None.
    """

    a_km: Float[Array, "*batch"]
    e: Float[Array, "*batch"]
    h_km2s: Float[Array, "*batch"]
    energy_km2s2: Float[Array, "*batch"]
    rp_km: Float[Array, "*batch"]
    ra_km: Float[Array, "*batch"]
    conic: Int[Array, "*batch"]
    inclination_rad: Float[Array, "*batch"] | None = None

    _repr_names: ClassVar[dict] = {"conic": lambda c: Conic(int(c)).name.lower()}

    def __repr__(self) -> str:
        return numeric_repr(self)

    @property
    def is_bound(self) -> Array:
        """True where the trajectory is closed (ε < 0), i.e. where ra is finite."""
        return jnp.isfinite(self.ra_km)


def _float_dtype():
    # float64 when x64 is enabled (the package enables it on import), float32 otherwise.
    return jnp.result_type(float)


def _as_float(*xs: ArrayLike) -> list[Array]:
    # Cast to one float dtype first: under strict dtype promotion an int or float32 input
    # would otherwise refuse to combine with the float64 constants.
    dtype = _float_dtype()
    return list(jnp.broadcast_arrays(*(jnp.asarray(x, dtype=dtype) for x in xs)))


def _safe_sqrt(x: Array) -> Array:
    """sqrt(max(x, 0)) whose gradient is 0, not inf/NaN, where x ≤ 0; NaN where x is NaN (a
    NaN state has no eccentricity, not a circular orbit).

    At x = 0 the true derivative is infinite (e = |e_vec| is a cone at the circle); 0 is the
    minimum-norm subgradient, which is what an optimiser driving e to 0 wants.
    """
    positive = x > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, x, 1.0)),
                     jnp.where(jnp.isnan(x), jnp.nan, 0.0))


def orbital_elements(
    r_km: ArrayLike,
    V_kms: ArrayLike,
    gamma_rad: ArrayLike,
    mu: ArrayLike = MU_KM3_S2,
) -> OrbitalElements:
    """Two-body elements of a planar state (docs/model.md, "Orbit"), finite for every conic.

    Args:
        r_km: radius from the centre of the Earth, km (> 0).
        V_kms: speed, km/s (≥ 0).
        gamma_rad: flight-path angle above the local horizontal, rad.
        mu: gravitational parameter, km³/s².

    Returns:
        `OrbitalElements` broadcast over the inputs' shape. For an ellipse the values equal the
        the study's formulas; for the other conics see the module docstring and `Conic`.
    """
    r, v, gamma, mu = _as_float(r_km, V_kms, gamma_rad, mu)

    v_t = v * jnp.cos(gamma)
    v_r = v * jnp.sin(gamma)
    h = r * v_t
    energy = 0.5 * v * v - mu / r

    # Eccentricity vector in the frame of the local horizontal: no cancellation at e = 0.
    e_cos = r * v_t * v_t / mu - 1.0
    e_sin = r * v_t * v_r / mu
    e = _safe_sqrt(e_cos * e_cos + e_sin * e_sin)

    rectilinear = jnp.abs(h) <= _CLASS_RTOL * r * v
    parabolic = jnp.abs(energy) <= _CLASS_RTOL * mu / r
    bound = (energy < 0) & ~parabolic

    energy_safe = jnp.where(parabolic, -1.0, energy)
    a = jnp.where(parabolic, jnp.inf, -mu / (2.0 * energy_safe))
    # Valid for every conic (1 + e ≥ 1) and exact as e → 1, unlike a(1 − e).
    rp = h * h / (mu * (1.0 + e))
    a_bound = jnp.where(bound, a, 1.0)
    ra = jnp.where(bound, a_bound * (1.0 + e), jnp.inf)

    conic = jnp.where(
        rectilinear,
        Conic.RECTILINEAR.value,
        jnp.where(
            parabolic,
            Conic.PARABOLA.value,
            jnp.where(bound, Conic.ELLIPSE.value, Conic.HYPERBOLA.value),
        ),
    ).astype(jnp.int32)

    return OrbitalElements(
        a_km=a, e=e, h_km2s=h, energy_km2s2=energy, rp_km=rp, ra_km=ra, conic=conic
    )


def state_from_elements(
    a_km: ArrayLike,
    e: ArrayLike,
    true_anomaly_rad: ArrayLike,
    mu: ArrayLike = MU_KM3_S2,
) -> tuple[Float[Array, "*batch"], Float[Array, "*batch"], Float[Array, "*batch"]]:
    """Planar state at a true anomaly of an ellipse or hyperbola (inverse of `orbital_elements`).

    Args:
        a_km: semi-major axis, km; > 0 for an ellipse (0 ≤ e < 1), < 0 for a hyperbola (e > 1).
        e: eccentricity.
        true_anomaly_rad: true anomaly ν, rad. On a hyperbola it must satisfy 1 + e cos ν > 0
            (inside the asymptotes); outside, the returned radius is negative.
        mu: gravitational parameter, km³/s².

    Returns:
        (r_km, V_kms, gamma_rad): radius, speed and flight-path angle above the local horizontal,
        tan γ = e sin ν / (1 + e cos ν), so γ > 0 on the way from periapsis to apoapsis.

    A parabola (a = ∞, e = 1) is not representable through `a`; it gives NaN.
    """
    a, e, nu, mu = _as_float(a_km, e, true_anomaly_rad, mu)
    p = a * (1.0 - e * e)  # semi-latus rectum h²/μ, > 0 for both conics
    denom = 1.0 + e * jnp.cos(nu)
    r = p / denom
    # v_r = (μ/h) e sin ν and v_t = (μ/h)(1 + e cos ν): the state is built from its components
    # so that γ has the right quadrant and V never needs a root of a difference.
    mu_over_h = jnp.sqrt(mu / p)
    v_r = mu_over_h * e * jnp.sin(nu)
    v_t = mu_over_h * denom
    v = jnp.hypot(v_r, v_t)
    gamma = jnp.arctan2(e * jnp.sin(nu), denom)
    return r, v, gamma


def orbit_of(state, mu: ArrayLike = MU_KM3_S2) -> OrbitalElements:
    """The elements of a `State` (its inertial r, V, γ), with the inclination when the state
    carries its place on the globe (latitude and heading): cos i = cos φ sin ψ."""
    elements = orbital_elements(state.r_km, state.V_kms, state.gamma_rad, mu)
    if state.latitude_rad is None:
        return elements
    from ._frames import inclination_rad

    return eqx.tree_at(lambda o: o.inclination_rad, elements,
                       inclination_rad(state.latitude_rad, state.heading_rad),
                       is_leaf=lambda x: x is None)


class ClassicalElements(eqx.Module):
    """The classical elements of an inertial state (3-D), for a bound, inclined, eccentric
    orbit: a_km (km), e, inclination_rad ∈ [0, π], raan_rad (Ω, the ascending node's angle from
    +x, ∈ [0, 2π)), argp_rad (ω, from the node to periapsis in the direction of motion,
    ∈ [0, 2π)). Ω is undefined for i = 0 and ω for e = 0: there they are whatever the rounding
    gives, and a target should not constrain them."""

    a_km: Float[Array, "*batch"]
    e: Float[Array, "*batch"]
    inclination_rad: Float[Array, "*batch"]
    raan_rad: Float[Array, "*batch"]
    argp_rad: Float[Array, "*batch"]

    def __repr__(self) -> str:
        return numeric_repr(self)


def classical_elements(r_vec: ArrayLike, v_vec: ArrayLike,
                       mu: ArrayLike = MU_KM3_S2) -> ClassicalElements:
    """`ClassicalElements` of position r (..., 3) km and velocity v (..., 3) km/s about a body
    of gravitational parameter μ (km³/s²): h = r × v, n = ẑ × h, e_vec = v × h/μ − r̂,
    a = −μ/(2ε); the angles by atan2 of two components (no arccos, so no infinite derivative at
    the ends of its range)."""
    r_vec, v_vec = _as_float(r_vec, v_vec)
    mu = jnp.asarray(mu, dtype=r_vec.dtype)
    r = jnp.linalg.norm(r_vec, axis=-1)
    h_vec = jnp.cross(r_vec, v_vec)
    h_xy = jnp.hypot(h_vec[..., 0], h_vec[..., 1])
    energy = 0.5 * jnp.sum(v_vec * v_vec, axis=-1) - mu / r
    e_vec = jnp.cross(v_vec, h_vec) / mu[..., None] - r_vec / r[..., None]
    inclination = jnp.arctan2(h_xy, h_vec[..., 2])
    raan = jnp.mod(jnp.arctan2(h_vec[..., 0], -h_vec[..., 1]), 2 * jnp.pi)
    # ω: the angle of e_vec from the node line n̂ = (cos Ω, sin Ω, 0), measured about ĥ.
    node = jnp.stack([jnp.cos(raan), jnp.sin(raan), jnp.zeros_like(raan)], axis=-1)
    h_hat = h_vec / jnp.linalg.norm(h_vec, axis=-1, keepdims=True)
    argp = jnp.mod(jnp.arctan2(jnp.sum(jnp.cross(node, e_vec) * h_hat, axis=-1),
                               jnp.sum(node * e_vec, axis=-1)), 2 * jnp.pi)
    return ClassicalElements(a_km=-mu / (2.0 * energy), e=jnp.linalg.norm(e_vec, axis=-1),
                             inclination_rad=inclination, raan_rad=raan, argp_rad=argp)
