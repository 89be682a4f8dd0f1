"""Dispersions: a declarative spec of how each named parameter varies, and its sampler.

A spec maps parameter names (`ascent_jax.PARAMETER_NAMES`, or a staged vehicle's
`STAGED_PARAMETERS`) to distributions around the nominal value of that parameter:

- `Normal(sigma)`: nominal + σ z, z ~ N(0, 1);
- `TruncatedNormal(sigma, lower, upper)`: the same, z restricted to [lower/σ, upper/σ]
  (default ±3σ), sampled correctly however far in a tail the bounds lie
  (`tail_truncated_normal`);
- `Uniform(lower, upper)`: nominal + u, u ~ U(lower, upper).

σ and the bounds are deviations from the nominal value, in the parameter's unit, or as a
fraction of the nominal value when `relative=True`. A distribution that can leave the
parameter's physical domain by more than a 1e-9 chance (six standard deviations) is refused:
use a truncated normal there.

Sampling is reproducible sample by sample. Sample i uses the key `fold_in(key, i)` and, for
the parameter at position j of its registry, `fold_in(fold_in(key, i), j)`. The samples are
drawn in fixed blocks of `SAMPLE_BLOCK` indices by one compiled function, so sample i is the
same bits whatever n, the chunk size or the device count: the samples of n = 2,000 are the
first 2,000 of n = 100,000.
"""

import dataclasses
import math
import tomllib
from collections.abc import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from .._util import short_number
from ..model import PARAMETERS, parameter
from ..runtime import memo

__all__ = ["DEFAULT_DISPERSIONS", "Dispersions", "Normal", "SAMPLE_BLOCK", "TruncatedNormal",
           "Uniform", "load_dispersions"]

SAMPLE_BLOCK = 4096
"""Samples drawn per call of the compiled sampler."""

_SIX_SIGMA = 6.0


def _as_finite(value) -> float | None:
    """`value` as a finite float, or None (not a number, not finite, or an integer too large
    for a float)."""
    if not isinstance(value, int | float) or isinstance(value, bool):
        return None
    try:
        x = float(value)
    except OverflowError:
        return None
    return x if math.isfinite(x) else None


def _positive(field, value):
    x = _as_finite(value)
    if x is None or not x > 0:
        raise ValueError(f"{field} = {short_number(value)} is outside the valid range (0, inf)")


def _finite(field, value):
    if _as_finite(value) is None:
        raise ValueError(f"{field} = {short_number(value)} is not a finite number")


@dataclasses.dataclass(frozen=True)
class Normal:
    """nominal + σ z, z ~ N(0, 1). σ in the parameter's unit, or a fraction if `relative`."""

    sigma: float
    relative: bool = False
    kind = "normal"

    def check(self, field):
        _positive(f"{field}.sigma", self.sigma)

    def span(self):
        """(lowest, highest) deviation counted as possible (±6σ for an unbounded normal)."""
        return -_SIX_SIGMA * self.sigma, _SIX_SIGMA * self.sigma

    def as_dict(self):
        return dict(distribution=self.kind, sigma=self.sigma, relative=self.relative)


@dataclasses.dataclass(frozen=True)
class TruncatedNormal:
    """nominal + σ z, z ~ N(0, 1) restricted to [lower/σ, upper/σ]; bounds default ±3σ."""

    sigma: float
    lower: float | None = None
    upper: float | None = None
    relative: bool = False
    kind = "truncated_normal"

    @property
    def bounds(self):
        lo = -3.0 * self.sigma if self.lower is None else self.lower
        hi = 3.0 * self.sigma if self.upper is None else self.upper
        return lo, hi

    def check(self, field):
        _positive(f"{field}.sigma", self.sigma)
        lo, hi = self.bounds
        _finite(f"{field}.lower", lo)
        _finite(f"{field}.upper", hi)
        if not lo < hi:
            raise ValueError(f"{field}.upper = {hi!r} must exceed {field}.lower = {lo!r}")

    def span(self):
        return self.bounds

    def as_dict(self):
        lo, hi = self.bounds
        return dict(distribution=self.kind, sigma=self.sigma, lower=lo, upper=hi,
                    relative=self.relative)


@dataclasses.dataclass(frozen=True)
class Uniform:
    """nominal + u, u ~ U(lower, upper), in the parameter's unit or as fractions."""

    lower: float
    upper: float
    relative: bool = False
    kind = "uniform"

    def check(self, field):
        _finite(f"{field}.lower", self.lower)
        _finite(f"{field}.upper", self.upper)
        if not self.lower < self.upper:
            raise ValueError(f"{field}.upper = {self.upper!r} must exceed {field}.lower = "
                             f"{self.lower!r}")

    def span(self):
        return self.lower, self.upper

    def as_dict(self):
        return dict(distribution=self.kind, lower=self.lower, upper=self.upper,
                    relative=self.relative)


_KINDS = {"normal": Normal, "truncated_normal": TruncatedNormal, "uniform": Uniform}


class Dispersions(Mapping):
    """An immutable mapping parameter name → distribution (see the module docstring).

    `registry` names the parameters a spec may vary, in sample order: the study's
    `PARAMETERS` (default) or a staged vehicle's `STAGED_PARAMETERS`."""

    def __init__(self, spec: Mapping, registry: Mapping | None = None):
        self.registry = PARAMETERS if registry is None else registry
        items = {}
        for name, dist in spec.items():
            if registry is None:
                parameter(name)
            elif name not in self.registry:
                raise ValueError(f"parameter {name!r} is unknown; valid names: "
                                 f"{', '.join(self.registry)}")
            if not isinstance(dist, Normal | TruncatedNormal | Uniform):
                raise ValueError(f"{name} = {dist!r} is not a Normal, TruncatedNormal or "
                                 "Uniform")
            dist.check(name)
            items[name] = dist
        # Canonical order, so that a spec means the same whatever order it was written in.
        self._items = {n: items[n] for n in self.registry if n in items}

    def __getitem__(self, name):
        return self._items[name]

    def __iter__(self):
        return iter(self._items)

    def __len__(self):
        return len(self._items)

    def __repr__(self):
        return f"Dispersions({self._items!r})"

    def as_dict(self) -> dict:
        """The spec as plain data (JSON/TOML-able), in canonical order."""
        return {name: dist.as_dict() for name, dist in self._items.items()}

    def check_domain(self, nominals: Mapping[str, float]) -> None:
        """Refuse a spec that can take a parameter out of its physical domain."""
        for name, dist in self._items.items():
            p = self.registry[name]
            nom = float(np.min(nominals[name])), float(np.max(nominals[name]))
            lo, hi = dist.span()
            scale = (abs(nom[0]), abs(nom[1])) if dist.relative else (1.0, 1.0)
            extremes = (nom[0] + lo * scale[0], nom[1] + hi * scale[1])
            if not np.all(p.contains(np.array(extremes))):
                what = "6σ" if isinstance(dist, Normal) else "its bounds"
                raise ValueError(
                    f"{name}: {dist.kind} around {nom[0]:g} reaches {extremes[0]:g} .. "
                    f"{extremes[1]:g} within {what}, outside the domain {p.domain()}; "
                    "narrow it or use a truncated_normal")


DEFAULT_DISPERSIONS = Dispersions({
    **{f"isp{n}_s": Normal(0.005, relative=True) for n in (1, 2, 3)},
    **{f"mdot{n}_kgs": Normal(0.01, relative=True) for n in (1, 2, 3)},
    **{f"structure{n}_kg": Normal(0.01, relative=True) for n in (1, 2, 3)},
    "gamma0_deg": Normal(0.2),
    "density_scale": TruncatedNormal(0.05, relative=True),
})
"""The default dispersions (the README justifies them): Isp 0.5 %, ṁ 1 % and structure mass
1 % (1σ, relative) per stage, γ0 0.2°, density 5 % (truncated at ±3σ)."""


# --------------------------------------------------------------------------------------------
# TOML


def load_dispersions(path, registry: Mapping | None = None) -> Dispersions:
    """A Dispersions spec from a TOML file: one table per parameter, e.g.

        [isp1_s]
        distribution = "normal"      # normal | truncated_normal | uniform
        sigma = 0.005
        relative = true              # σ and bounds as fractions of the nominal value

    ValueError (one line, naming the file and the field) on anything else. `registry`: as
    for `Dispersions`.
    """
    known = PARAMETERS if registry is None else registry
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except OSError as err:
        raise ValueError(f"{path}: cannot read the dispersion file ({err.strerror})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"{path}: not a TOML file ({err})") from None
    except RecursionError:
        raise ValueError(f"{path}: nested too deeply to be a dispersion file") from None
    spec = {}
    for name, table in data.items():
        if name not in known:
            raise ValueError(f"{path}: [{name}] is not a parameter; valid names: "
                             f"{', '.join(known)}")
        if not isinstance(table, dict):
            raise ValueError(f"{path}: {name} must be a table ([{name}] with a distribution)")
        table = dict(table)
        kind = table.pop("distribution", None)
        if kind not in _KINDS:
            raise ValueError(f"{path}: {name}.distribution = {kind!r} is not one of "
                             f"{', '.join(_KINDS)}")
        cls = _KINDS[kind]
        allowed = [f.name for f in dataclasses.fields(cls)]
        for key in table:
            if key not in allowed:
                raise ValueError(f"{path}: {name}.{key} is not a field of a {kind} "
                                 f"distribution; valid fields: distribution, "
                                 f"{', '.join(allowed)}")
        missing = [f.name for f in dataclasses.fields(cls)
                   if f.default is dataclasses.MISSING and f.name not in table]
        if missing:
            raise ValueError(f"{path}: {name} ({kind}) needs {', '.join(missing)}")
        relative = table.get("relative", False)
        if not isinstance(relative, bool):
            raise ValueError(f"{path}: {name}.relative = {relative!r} must be true or false")
        try:
            spec[name] = cls(**table)
            spec[name].check(name)
        except ValueError as err:
            raise ValueError(f"{path}: {err}") from None
    if not spec:
        raise ValueError(f"{path}: no dispersions; give at least one [parameter] table")
    return Dispersions(spec, registry)


def dispersions_toml(spec: Dispersions) -> str:
    """`spec` as the TOML that `load_dispersions` reads."""
    lines = []
    for name, d in spec.as_dict().items():
        lines.append(f"[{name}]")
        for key, value in d.items():
            text = f'"{value}"' if isinstance(value, str) else (
                str(value).lower() if isinstance(value, bool) else repr(value))
            lines.append(f"{key} = {text}")
        lines.append("")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# Sampling


_LOG_2PI = math.log(2.0 * math.pi)


def _upper_tail_inverse(log_p):
    """z ≥ 0 with log Φ(−z) = log_p (log_p ≤ log ½), accurate however far in the tail: an
    initial guess (the quantile while Φ(−z) is a normal number, else the asymptote
    log Φ(−z) ≈ −z²/2 − log z − ½ log 2π), then Newton steps on log Φ(−z)."""
    from jax.scipy.special import log_ndtr, ndtri

    representable = log_p > -700.0
    quantile = -ndtri(jnp.exp(jnp.where(representable, log_p, -1.0)))
    t = -2.0 * jnp.where(representable, -1.0, log_p)
    asymptote = jnp.sqrt(t - jnp.log(t) - _LOG_2PI)
    z = jnp.where(representable, quantile, asymptote)
    for _ in range(3):
        log_tail = log_ndtr(-z)
        slope = -jnp.exp(-0.5 * z * z - 0.5 * _LOG_2PI - log_tail)
        z = z - (log_tail - log_p) / slope
    return z


def _tail_truncated_normal(u, a, b):
    """z ~ N(0, 1) on [a, b] with 0 ≤ a < b, by the inverse CDF of the upper tail in log
    space: Φ(−z) runs from Φ(−a) (u = 0) to Φ(−b) (u → 1)."""
    from jax.scipy.special import log_ndtr

    log_a, log_b = log_ndtr(-a), log_ndtr(-b)
    log_p = log_a + jnp.log1p(u * jnp.expm1(log_b - log_a))
    return jnp.clip(_upper_tail_inverse(log_p), a, b)


def tail_truncated_normal(key, a, b):
    """One z ~ N(0, 1) restricted to [a, b] (a < b, finite, both on one side of 0), float64.

    `jax.random.truncated_normal` inverts erf, and erf(10/√2) is 1 in float64: far in a tail
    every draw lands on a bound. This inverts the tail's CDF in log space instead, correct
    however far out the interval lies (e.g. [40, 41]). An interval that holds 0 is drawn by
    `jax.random.truncated_normal`, as before (`draw_deviations` picks the method)."""
    u = jax.random.uniform(key, dtype=jnp.float64)
    right = a >= 0.0
    lo = jnp.where(right, a, -b)
    hi = jnp.where(right, b, -a)
    z = _tail_truncated_normal(u, lo, hi)
    return jnp.where(right, z, -z)


def _draw(key, index, codes, a, b):
    """Standard draws of one sample: per parameter, z ~ N(0,1), or z ~ N(0,1) on [a, b] (an
    interval that holds 0, or one on one side of 0), or u ~ U(a, b) (codes 0, 1, 3, 2)."""
    k = jax.random.fold_in(key, index)
    out = []
    for j, code in codes:
        kj = jax.random.fold_in(k, j)
        if code == 0:
            out.append(jax.random.normal(kj, dtype=jnp.float64))
        elif code == 1:
            out.append(jax.random.truncated_normal(kj, a[j], b[j], dtype=jnp.float64))
        elif code == 3:
            out.append(tail_truncated_normal(kj, a[j], b[j]))
        else:
            out.append(jax.random.uniform(kj, dtype=jnp.float64, minval=a[j], maxval=b[j]))
    return jnp.stack(out) if out else jnp.zeros((0,))


def _sampler(codes):
    return memo("dispersion_sampler", codes, lambda: jax.jit(jax.vmap(
        lambda key, i, a, b: _draw(key, i, codes, a, b), in_axes=(None, 0, None, None))))


def draw_deviations(spec: Dispersions, seed: int, start: int, stop: int,
                    timing: dict | None = None) -> np.ndarray:
    """Deviations (stop − start, len(spec)) of samples start .. stop − 1 from their nominal
    values, in the parameter's unit or as fractions (where `relative`). The seconds spent
    compiling the sampler are added to timing["compile_s"] when `timing` is given."""
    from ._engine import compiled

    names = list(spec)
    order = list(spec.registry)
    codes = []
    a = np.zeros(len(order))
    b = np.zeros(len(order))
    for name in names:
        d, j = spec[name], order.index(name)
        if isinstance(d, Normal):
            codes.append((j, 0))
        elif isinstance(d, TruncatedNormal):
            lo, hi = d.bounds
            a[j], b[j] = lo / d.sigma, hi / d.sigma
            # An interval that holds 0 keeps the draws of earlier versions (bit for bit); one
            # in a tail takes the sampler that is correct there.
            codes.append((j, 1 if a[j] < 0.0 < b[j] else 3))
        else:
            codes.append((j, 2))
            a[j], b[j] = d.lower, d.upper
    key = jax.random.key(seed)
    first = start // SAMPLE_BLOCK * SAMPLE_BLOCK
    blocks = []
    cpu = jax.local_devices(backend="cpu")[0]
    a, b = jax.device_put((a, b), cpu)
    fn = None
    for lo in range(first, stop, SAMPLE_BLOCK):
        idx = jax.device_put(np.arange(lo, lo + SAMPLE_BLOCK, dtype=np.uint32), cpu)
        if fn is None:
            fn, dt = compiled(_sampler(tuple(codes)), (key, idx, a, b))
            if timing is not None:
                timing["compile_s"] = timing.get("compile_s", 0.0) + dt
        blocks.append(np.asarray(fn(key, idx, a, b)))
    z = np.concatenate(blocks)[start - first: stop - first] if blocks else np.zeros((0, 0))
    scale = np.array([1.0 if isinstance(spec[n], Uniform) else spec[n].sigma for n in names])
    return z * scale


def sample_values(spec: Dispersions, nominals: Mapping[str, object], seed: int, start: int,
                  stop: int, timing: dict | None = None) -> dict[str, np.ndarray]:
    """Parameter values of samples start .. stop − 1: nominal + deviation (× |nominal| where
    the spec is relative), per name of the spec."""
    dev = draw_deviations(spec, seed, start, stop, timing)
    out = {}
    for k, name in enumerate(spec):
        nom = np.asarray(nominals[name], dtype=float)
        d = dev[:, k] * (np.abs(nom) if spec[name].relative else 1.0)
        out[name] = nom + d
    return out
