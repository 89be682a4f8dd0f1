"""Atmospheric density models (docs/model.md, "Equations of motion"): exponential and U.S. Standard
Atmosphere 1976.

Altitudes are geometric heights above the reference surface, in km (the library's internal
unit). Densities are in kg/m³, temperatures in K and pressures in Pa, as in the 1976 tables;
the caller converts density to kg/km³ (× 1e9) for the drag equation.

Every model is an `equinox.Module` whose `__call__` is pure, branch-free (`jnp.where` /
`jnp.searchsorted` selection), vectorised over any input shape, float64 and differentiable.
"""

import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._util import check_range
from ._constants import G0_MS2, P0_PA

# A flight may be evaluated a few metres under ground just before its impact event fires, and
# an adaptive solver may probe further. Clamping keeps exp(-h/H) and the power laws finite
# (their gradient is zero below the clamp, which is harmless that far from any real state).
H_MIN_KM = -5.0
"""Lowest altitude, km, at which the models are evaluated; lower altitudes are clamped."""


def _at_least(x: Array, low: float) -> Array:
    # Unlike jnp.maximum (which splits the gradient at a tie), the selected side keeps the
    # full unit derivative, so gradients exactly at a clamp point are one-sided and correct.
    return jnp.where(x >= low, x, low)


def _at_most(x: Array, high: float) -> Array:
    return jnp.where(x <= high, x, high)


class ExponentialAtmosphere(eqx.Module):
    """Isothermal exponential atmosphere, ρ(h) = ρ0 · exp(−h / H) (docs/model.md, "Equations of
    motion" default).

    **Fields:**

    - `rho0_kgm3`: density at h = 0, kg/m³, in (0, inf). Default 1.225.
    - `scale_height_km`: scale height H, km, in (0, inf). Default 7.2.

    Both fields may be JAX arrays, so the model can be differentiated with respect to them
    or batched over them.
    """

    rho0_kgm3: Float[ArrayLike, "..."] = 1.225
    scale_height_km: Float[ArrayLike, "..."] = 7.2

    def __check_init__(self):
        check_range("rho0_kgm3", self.rho0_kgm3, 0.0, lo_open=True)
        from ._parameters import check_field  # the registry imports this module

        check_field("scale_height_km", self.scale_height_km)

    def __call__(self, h_km: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Density in kg/m³ at geometric altitude `h_km` (km); h is clamped at -5 km."""
        h = _at_least(jnp.asarray(h_km, dtype=jnp.float64), H_MIN_KM)
        # h · (1/H): one division per flight, not one per Runge–Kutta stage (compiled, the
        # reciprocal of the flight's H is shared by every evaluation of a step).
        return self.rho0_kgm3 * jnp.exp(-h * (1.0 / self.scale_height_km))


# --------------------------------------------------------------------------------------
# U.S. Standard Atmosphere 1976: defining constants (NOAA-S/T 76-1562, NASA-TM-X-74335).
# --------------------------------------------------------------------------------------

R0_KM = 6356.766
"""Effective Earth radius for the geometric → geopotential conversion, km."""
R_STAR = 8.31432e3
"""Universal gas constant as defined by the 1976 standard, J/(kmol·K)."""
M0_KGKMOL = 28.9644
"""Sea-level mean molecular weight, kg/kmol."""
T0_K = 288.15
"""Sea-level temperature, K."""

# g0·M0/R* in K per geopotential km: the exponent scale of the hydrostatic equation.
_GMR = G0_MS2 * M0_KGKMOL / R_STAR * 1e3

_H_BASE = np.array([0.0, 11.0, 20.0, 32.0, 47.0, 51.0, 71.0])
"""Layer bases, geopotential km'; the last layer ends at 84.852 km' (86 km geometric)."""
_LAPSE = np.array([-6.5, 0.0, 1.0, 2.8, 0.0, -2.8, -2.0])
"""Molecular-scale temperature gradients, K/km'."""
_H_TOP = 84.852
"""Top of the piecewise-linear molecular-temperature region, geopotential km'."""
Z_86_KM = 86.0
"""Geometric altitude, km, where the standard leaves the hydrostatic mixed-gas region."""


def _lower_bases():
    """Base molecular-scale temperatures (K) and pressures (Pa) from the hydrostatic equation."""
    t_base = [T0_K]
    p_base = [P0_PA]
    for b in range(len(_H_BASE) - 1):
        dh = _H_BASE[b + 1] - _H_BASE[b]
        tb, lb = t_base[-1], _LAPSE[b]
        t_next = tb + lb * dh
        if lb == 0.0:
            p_next = p_base[-1] * math.exp(-_GMR * dh / tb)
        else:
            p_next = p_base[-1] * (tb / t_next) ** (_GMR / lb)
        t_base.append(t_next)
        p_base.append(p_next)
    return np.array(t_base), np.array(p_base)


_T_BASE, _P_BASE = _lower_bases()


def _geopotential_km(z_km):
    return R0_KM * z_km / (R0_KM + z_km)


def _lower_state(z_km: Array) -> tuple[Array, Array]:
    """Molecular-scale temperature (K) and pressure (Pa) for -5 km ≤ z ≤ 86 km (geometric)."""
    hp = _geopotential_km(z_km)
    h_base = jnp.asarray(_H_BASE)
    b = jnp.clip(jnp.searchsorted(h_base, hp, side="right") - 1, 0, len(_H_BASE) - 1)
    hb = h_base[b]
    lb = jnp.asarray(_LAPSE)[b]
    tb = jnp.asarray(_T_BASE)[b]
    pb = jnp.asarray(_P_BASE)[b]
    dh = hp - hb
    t_m = tb + lb * dh
    isothermal = lb == 0.0
    # Double where: the power law's exponent GMR/L is inf in isothermal layers, and even an
    # unselected inf/NaN poisons the gradient through jnp.where, so feed it a harmless L.
    l_safe = jnp.where(isothermal, 1.0, lb)
    t_safe = jnp.where(isothermal, tb + dh, t_m)
    ln_p_gradient = jnp.log(pb) - (_GMR / l_safe) * jnp.log(t_safe / tb)
    ln_p_isothermal = jnp.log(pb) - _GMR * dh / tb
    ln_p = jnp.where(isothermal, ln_p_isothermal, ln_p_gradient)
    return t_m, jnp.exp(ln_p)


def _lower_log_slopes_at_86() -> tuple[float, float, float, float]:
    """ln ρ, d ln ρ/dz, ln p, d ln p/dz (z geometric km) of the lower model at 86 km."""
    hp = R0_KM * Z_86_KM / (R0_KM + Z_86_KM)
    dh = hp - _H_BASE[-1]
    t_m = _T_BASE[-1] + _LAPSE[-1] * dh
    ln_p = math.log(_P_BASE[-1]) - (_GMR / _LAPSE[-1]) * math.log(t_m / _T_BASE[-1])
    ln_rho = ln_p + math.log(M0_KGKMOL / (R_STAR * t_m))
    dhp_dz = (R0_KM / (R0_KM + Z_86_KM)) ** 2
    dlnp = -_GMR / t_m * dhp_dz
    dlnrho = dlnp - _LAPSE[-1] / t_m * dhp_dz
    return ln_rho, dlnrho, ln_p, dlnp


# Ratio M/M0 of the kinetic to the molecular-scale temperature between 80 and 86 km
# (Table 8 of the standard); below 80 km it is 1. The last entry (0.9995788 in the table) is
# replaced by the value that makes T continuous with the 186.8673 K of the 86–91 km layer.
_MRATIO_Z = np.arange(80.0, 86.01, 0.5)
_T_86_K = 186.8673
_MRATIO = np.array(
    [1.0, 0.999996, 0.999989, 0.999971, 0.999941, 0.999909, 0.999870,
     0.999829, 0.999786, 0.999741, 0.999694, 0.999641, np.nan]
)  # fmt: skip
_MRATIO[-1] = _T_86_K / (
    _T_BASE[-1] + _LAPSE[-1] * (R0_KM * Z_86_KM / (R0_KM + Z_86_KM) - _H_BASE[-1])
)

# Above 86 km the 1976 density and pressure come from diffusive equilibrium of the separate
# species, which is not reproduced here. Instead ln ρ and ln p are interpolated by a monotone
# piecewise-cubic Hermite (PCHIP) through the published 1976 table values below. The first
# knot is the lower model's own value and slope at 86 km, so ρ and p are C¹ there.
_Z_UP_RHO = np.array(
    [86.0, 90.0, 100.0, 110.0, 115.0, 120.0, 130.0, 140.0, 150.0, 175.0, 180.0, 200.0,
     250.0, 300.0, 350.0, 400.0, 450.0, 500.0, 600.0, 700.0, 800.0, 900.0, 1000.0]
)  # fmt: skip
_RHO_UP = np.array(
    [np.nan, 3.416e-6, 5.604e-7, 9.708e-8, 4.289e-8, 2.222e-8, 8.152e-9, 3.831e-9,
     2.076e-9, 6.339e-10, 5.194e-10, 2.541e-10, 6.073e-11, 1.916e-11, 7.014e-12,
     2.803e-12, 1.184e-12, 5.215e-13, 1.137e-13, 3.070e-14, 1.136e-14, 5.759e-15,
     3.561e-15]
)  # fmt: skip
_Z_UP_P = np.array(
    [86.0, 90.0, 100.0, 110.0, 115.0, 120.0, 130.0, 150.0, 175.0, 200.0, 250.0, 300.0, 400.0,
     500.0, 600.0, 700.0, 800.0, 900.0, 1000.0]
)  # fmt: skip
_P_UP = np.array(
    [np.nan, 1.8359e-1, 3.2011e-2, 7.1042e-3, 4.0096e-3, 2.5381e-3, 1.2505e-3, 4.5422e-4,
     1.7936e-4, 8.4736e-5, 2.4767e-5, 8.7704e-6, 1.4518e-6, 3.0236e-7, 8.2130e-8,
     3.1908e-8, 1.7036e-8, 1.0873e-8, 7.5138e-9]
)  # fmt: skip
Z_TOP_KM = 1000.0
"""Top of the tabulated 1976 atmosphere, km; above it ln ρ and ln p continue linearly."""


def _pchip_slopes(x: np.ndarray, y: np.ndarray, d_first: float) -> np.ndarray:
    """Fritsch–Carlson (scipy PCHIP) knot slopes, with the first slope given."""
    h = np.diff(x)
    secant = np.diff(y) / h
    d = np.empty_like(y)
    d[0] = d_first
    for k in range(1, len(x) - 1):
        if secant[k - 1] * secant[k] <= 0.0:
            d[k] = 0.0
        else:
            w1 = 2.0 * h[k] + h[k - 1]
            w2 = h[k] + 2.0 * h[k - 1]
            d[k] = (w1 + w2) / (w1 / secant[k - 1] + w2 / secant[k])
    # One-sided three-point end slope; it keeps the sign of the last secant for this data.
    d[-1] = ((2.0 * h[-1] + h[-2]) * secant[-1] - h[-1] * secant[-2]) / (h[-1] + h[-2])
    if d[-1] * secant[-1] <= 0.0:
        d[-1] = 0.0
    return d


def _hermite(x: np.ndarray, y: np.ndarray, d: np.ndarray, z: Array) -> Array:
    """Cubic Hermite interpolant through (x, y) with slopes d; linear beyond the last knot."""
    n = len(x)
    xs, ys, ds = jnp.asarray(x), jnp.asarray(y), jnp.asarray(d)
    zc = _at_most(_at_least(z, float(x[0])), float(x[-1]))
    i = jnp.clip(jnp.searchsorted(xs, zc, side="right") - 1, 0, n - 2)
    x0, x1 = xs[i], xs[i + 1]
    h = x1 - x0
    t = (zc - x0) / h
    t2 = t * t
    t3 = t2 * t
    inner = (
        (2.0 * t3 - 3.0 * t2 + 1.0) * ys[i]
        + (t3 - 2.0 * t2 + t) * h * ds[i]
        + (-2.0 * t3 + 3.0 * t2) * ys[i + 1]
        + (t3 - t2) * h * ds[i + 1]
    )
    return inner + ds[-1] * jnp.where(z > x[-1], z - x[-1], 0.0)


def _upper_knots():
    ln_rho86, dlnrho86, ln_p86, dlnp86 = _lower_log_slopes_at_86()
    y_rho = np.log(_RHO_UP)
    y_rho[0] = ln_rho86
    y_p = np.log(_P_UP)
    y_p[0] = ln_p86
    return (
        (_Z_UP_RHO, y_rho, _pchip_slopes(_Z_UP_RHO, y_rho, dlnrho86)),
        (_Z_UP_P, y_p, _pchip_slopes(_Z_UP_P, y_p, dlnp86)),
    )


_UPPER_RHO, _UPPER_P = _upper_knots()

# Kinetic temperature above 86 km, defined analytically by the standard (its §1.2.5).
_T_INF_K = 1000.0
_T_120_K = 360.0
_LAMBDA_PER_KM = 0.01875
_TC_K = 263.1905
_A_ELLIPSE_K = -76.3232
_A_ELLIPSE_KM = -19.9429


def _upper_temperature(z: Array) -> Array:
    """Kinetic temperature, K, for z ≥ 86 km geometric (valid to 1000 km and beyond)."""
    # Each branch gets an argument clamped to its own interval, so the sqrt and exp of the
    # unselected branches stay finite and so do their (discarded) gradients.
    z_ell = _at_most(_at_least(z, 91.0), 110.0)
    ell = _TC_K + _A_ELLIPSE_K * jnp.sqrt(1.0 - ((z_ell - 91.0) / _A_ELLIPSE_KM) ** 2)
    lin = 240.0 + 12.0 * (_at_most(_at_least(z, 110.0), 120.0) - 110.0)
    z_exp = _at_least(z, 120.0)
    xi = (z_exp - 120.0) * (R0_KM + 120.0) / (R0_KM + z_exp)
    expo = _T_INF_K - (_T_INF_K - _T_120_K) * jnp.exp(-_LAMBDA_PER_KM * xi)
    return jnp.where(z < 91.0, _T_86_K, jnp.where(z < 110.0, ell, jnp.where(z < 120.0, lin, expo)))


class USStandardAtmosphere1976(eqx.Module):
    """U.S. Standard Atmosphere 1976, density in kg/m³ at geometric altitude in km.

    **Below 86 km** (84.852 km' geopotential) the model is implemented from its defining
    constants: the seven linear molecular-scale-temperature layers, with base temperatures
    and base pressures integrated from the hydrostatic equation (r0 = 6356.766 km,
    g0 = 9.80665 m/s², R* = 8314.32 J/(kmol·K), M0 = 28.9644 kg/kmol). It agrees with the
    1976 / ICAO formulae to round-off (better than 1e-12 relative against `ambiance`).

    **Above 86 km** density and pressure are a monotone piecewise-cubic Hermite (PCHIP)
    interpolation of ln ρ and ln p through the published 1976 table values (23 levels for ρ:
    86, 90, 100, 110, 115, 120, 130, 140, 150, 175, 180, 200, 250, …, 1000 km; 19 for p),
    starting from the lower model's own value and logarithmic slope at 86 km, so both are C¹
    there and strictly decreasing everywhere. The table values are hit exactly (they carry 4
    significant figures for ρ and 5 for p). Between them, the same interpolation applied to
    a smooth 1976 profile (package `ussa1976`) reproduces that profile to 1.2 % for ρ and
    1.1 % for p (worst between 90 and 110 km) and to 0.95 % / 0.5 % above 150 km. The
    `ussa1976` package itself departs from the printed tables by up to ~7 % in this region.
    Above 1000 km ln ρ and ln p continue linearly (exponential decay with the 1000 km scale
    height, about 270 km for ρ). Drag there is negligible for launch trajectories anyway.

    The kinetic temperature above 86 km follows the standard's analytic definition
    (isothermal to 91 km, elliptical to 110 km, linear to 120 km, exponential approach to
    1000 K above).

    Below -5 km the altitude is clamped. The model has no parameters.
    """

    def __call__(self, h_km: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Mass density, kg/m³, at geometric altitude `h_km` (km)."""
        z = self._clamped(h_km)
        t_m, p = _lower_state(_at_most(z, Z_86_KM))
        ln_rho_low = jnp.log(p) + jnp.log(M0_KGKMOL / R_STAR) - jnp.log(t_m)
        ln_rho_up = _hermite(*_UPPER_RHO, _at_least(z, Z_86_KM))
        return jnp.exp(jnp.where(z <= Z_86_KM, ln_rho_low, ln_rho_up))

    def pressure_Pa(self, h_km: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Pressure, Pa, at geometric altitude `h_km` (km)."""
        z = self._clamped(h_km)
        _, p = _lower_state(_at_most(z, Z_86_KM))
        p_up = jnp.exp(_hermite(*_UPPER_P, _at_least(z, Z_86_KM)))
        return jnp.where(z <= Z_86_KM, p, p_up)

    def molecular_temperature_K(self, h_km: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Molecular-scale temperature T_M = T·M0/M, K, for geometric `h_km` (km) ≤ 86 km.

        This is the temperature that ICAO-style implementations report below 86 km; above
        86 km it is held at its 86 km value (it is not defined there by the standard).
        """
        z = self._clamped(h_km)
        t_m, _ = _lower_state(_at_most(z, Z_86_KM))
        return t_m

    def temperature_K(self, h_km: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Kinetic temperature, K, at geometric altitude `h_km` (km).

        Below 80 km it equals the molecular-scale temperature; between 80 and 86 km it is
        T_M·M/M0 with the standard's tabulated M/M0 (a ≤ 4.2e-4 correction); above 86 km it
        follows the standard's analytic definition up to 1000 K at great height.
        """
        z = self._clamped(h_km)
        t_m, _ = _lower_state(_at_most(z, Z_86_KM))
        ratio = jnp.interp(z, jnp.asarray(_MRATIO_Z), jnp.asarray(_MRATIO))
        t_up = _upper_temperature(_at_least(z, Z_86_KM))
        return jnp.where(z <= Z_86_KM, t_m * ratio, t_up)

    @staticmethod
    def _clamped(h_km) -> Array:
        return _at_least(jnp.asarray(h_km, dtype=jnp.float64), H_MIN_KM)


class FunctionAtmosphere(eqx.Module):
    """A plain function h_km -> density kg/m³ as an atmosphere model, the function held as a
    static field: a batch then carries it in its structure instead of as a leaf (a leaf must be
    an array to be batched, sharded or looped over). `fly` takes the function itself;
    `fly_batch`, `sweep` and `monte_carlo` wrap it in this."""

    function: object = eqx.field(static=True)

    def __check_init__(self):
        if not callable(self.function):
            raise ValueError(f"atmosphere = {self.function!r} is not callable")
        try:
            hash(self.function)
        except TypeError:
            raise ValueError(f"atmosphere = {type(self.function).__name__} object is not "
                             "hashable; a plain-function atmosphere must be (a function is), "
                             "or make it an equinox.Module") from None

    def __call__(self, h_km):
        return self.function(h_km)


def ambient_pressure_Pa(atmosphere, h_km: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
    """Ambient pressure, Pa, at geometric altitude `h_km` (km), for a motor's pressure thrust
    (docs/model.md, "Motors in flight"). A model with its own pressure (U.S. 1976) gives it;
    any other (the exponential atmosphere, a user's density function) gives the sea-level
    pressure scaled by density, 101,325 Pa · ρ(h)/ρ(0): exact for an isothermal atmosphere,
    which is what the exponential model is."""
    own = getattr(atmosphere, "pressure_Pa", None)
    if own is not None:
        return own(h_km)
    return P0_PA * atmosphere(h_km) / atmosphere(jnp.zeros(()))
