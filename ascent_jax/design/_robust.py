"""The robust largest payload (docs/model.md, "Robust payload"): the most payload that still
reaches the orbit in a fraction p of dispersed, guided flights, with that fraction re-measured
on independent samples.

The insertion probability is estimated on fixed samples (common random numbers: the same draws
at every payload tried) and made differentiable by a smooth surrogate. Each sample's margin to
the reach criterion is

    g_i = min(ra_tol − |ra_i − ra*|, rp_i − rp_min)   (km; positive inside the criterion),

−`FAILED_MARGIN_KM` for a flight that did not end OK or is unbound, and the surrogate is the
mean of a logistic of width w,

    P̃ = mean_i σ(g_i / w),

which tends to the fraction of samples inside the criterion as w → 0 (each term to 1 inside, 0
outside). Its derivative with respect to the payload is forward mode through `jax.vmap(fly)`
(diffrax's ForwardMode adjoint): one tangent for one free variable.

The search (`robust_payload`) finds the upper root of P̃(m_u) = p_fit: it steps down from the
largest payload of the range until P̃ ≥ p_fit, then takes Newton steps kept inside that bracket
(bisection where a step leaves it or gains too little). Then the batched kernel's `monte_carlo`
re-measures the payload on an independent seed: the probability, its Wilson 95 % interval and
the one-sided lower bound at 90 % confidence. Where that bound is below p, p_fit rises by the
shortfall and the search repeats, at most `max_rounds` times, each round verified on samples of
its own; the result says which rounds ran.
"""

import dataclasses
import time

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._util import check_count, check_range
from ..batch import (
    MAX_SAMPLES,
    SEED_MAX,
    MonteCarloResult,
    draw_members,
    monte_carlo,
    wilson_interval,
)
from ..flight import fly
from ..model import TARGET, Design, OrbitTarget, Scenario, Status, Vehicle

__all__ = [
    "FAILED_MARGIN_KM", "ChanceConstraint", "RobustPayloadResult", "insertion_margin_km",
    "insertion_surrogate", "robust_payload", "surrogate_probability",
]

FAILED_MARGIN_KM = 1000.0
"""The margin (km, negated) of a flight that did not end OK or is unbound: far outside."""
_Z90_ONE_SIDED = 1.2815515655446004  # the 90 % quantile of N(0, 1)
_CHUNK = 1024  # fixed samples per vmapped call (one compiled program for every n)


def insertion_margin_km(status, rp_km, ra_km, target: OrbitTarget = TARGET):
    """Each flight's margin to the reach criterion, km (module docstring): positive exactly
    where `reached` holds (for a target without an inclination). Differentiable in rp and ra."""
    ra = jnp.asarray(ra_km, dtype=float)
    good = (jnp.asarray(status) == int(Status.OK)) & jnp.isfinite(ra) & jnp.isfinite(rp_km)
    safe_ra = jnp.where(good, ra, target.ra_km)
    safe_rp = jnp.where(good, rp_km, target.rp_min_km)
    margin = jnp.minimum(target.ra_tol_km - jnp.abs(safe_ra - target.ra_km),
                         safe_rp - target.rp_min_km)
    return jnp.where(good, margin, -FAILED_MARGIN_KM)


def surrogate_probability(margin_km, width_km):
    """σ(g / w) per sample: the smooth stand-in of the indicator g > 0 (mean it for P̃)."""
    return jax.nn.sigmoid(jnp.asarray(margin_km) / width_km)


@dataclasses.dataclass(frozen=True)
class ChanceConstraint:
    """P(insert) ≥ probability, estimated on n fixed samples of `dispersions` (None: the
    default dispersions) drawn at `seed`, through the surrogate of width `width_km` (module
    docstring). ValueError at construction for a value outside its range."""

    probability: float = 0.99
    n: int = 4096
    seed: int = 1
    width_km: float = 0.1
    dispersions: object = None

    def __post_init__(self):
        check_range("probability", self.probability, 0.0, 1.0, lo_open=True, hi_open=True)
        check_count("n", self.n, 16, MAX_SAMPLES)
        check_count("seed", self.seed, 0, SEED_MAX)
        check_range("width_km", self.width_km, 0.0, 100.0, lo_open=True)


@dataclasses.dataclass
class RobustPayloadResult:
    """Outcome of `robust_payload`.

    payload_kg: the robust payload. vehicle: the vehicle carrying it (design and scenario as
        given). probability, interval, lower_bound_90, n, seed: the last verification's insertion
        fraction, its Wilson 95 % interval, the one-sided lower bound at 90 % confidence, its
        sample count and seed. met: lower_bound_90 ≥ the constraint's probability.
    surrogate: P̃ at the payload on the fixed samples; p_fit: the level the last round solved
        for. rounds: one dict per round (p_fit, payload_kg, surrogate, fraction inside on the
        fixed samples, evaluations, the verification's probability and bound, met).
    stop: "met", "not_met" (after max_rounds), "infeasible" (P̃ < p_fit over the whole range)
        or "at_bound" (P̃ ≥ p_fit at the range's top: the payload may be larger).
    verification: the verification's MonteCarloResult. wall_s: the whole search, s.
    """

    payload_kg: float
    vehicle: Vehicle
    probability: float
    interval: tuple
    lower_bound_90: float
    n: int
    seed: int
    met: bool
    surrogate: float
    p_fit: float
    rounds: list
    stop: str
    verification: MonteCarloResult
    wall_s: float

    def summary(self) -> dict:
        """The numbers of the result, for a result file."""
        return dict(payload_kg=self.payload_kg, probability=self.probability,
                    interval=list(self.interval), lower_bound_90=self.lower_bound_90, n=self.n,
                    seed=self.seed, met=self.met, surrogate=self.surrogate, p_fit=self.p_fit,
                    stop=self.stop, rounds=self.rounds, wall_s=self.wall_s)


class _Surrogate(eqx.Module):
    """P̃(m_u) and dP̃/dm_u on the fixed samples, chunk by chunk (`insertion_surrogate`)."""

    members: tuple
    target: OrbitTarget
    width_km: jax.Array
    tol: jax.Array
    n: int = eqx.field(static=True)
    chunk: int = eqx.field(static=True)

    def __call__(self, payload_kg) -> tuple[float, float, float]:
        """(P̃, dP̃/dm_u per kg, fraction of the samples inside the criterion) at payload_kg."""
        total = slope = inside = 0.0
        m = jnp.asarray(float(payload_kg))
        for lo in range(0, self.n, self.chunk):
            hi = min(lo + self.chunk, self.n)
            chunk = jax.tree_util.tree_map(lambda a, lo=lo, hi=hi: _padded(a[lo:hi], self.chunk),
                                           self.members)
            (p, frac), dp = _surrogate_terms(m, chunk, self.target, self.width_km, self.tol)
            p, dp, frac = (np.asarray(a)[: hi - lo] for a in (p, dp, frac))
            total, slope, inside = total + p.sum(), slope + dp.sum(), inside + frac.sum()
        return total / self.n, slope / self.n, inside / self.n


def insertion_surrogate(design: Design, *, vehicle: Vehicle, scenario: Scenario,
                        target: OrbitTarget = TARGET, chance: ChanceConstraint | None = None,
                        rtol: float = 1e-8):
    """The callable payload_kg → (P̃, dP̃/dm_u per kg, fraction inside) of `chance`'s fixed
    samples of `design` flown by `vehicle` (its payload replaced) and `scenario` (module
    docstring). Each call flies the samples by `jax.vmap(fly)` in chunks of at most 1,024,
    with one forward-mode tangent; the target, the width and rtol are values of one compiled
    program per chunk size."""
    chance = ChanceConstraint() if chance is None else chance
    members = draw_members(design, chance.dispersions, chance.n, chance.seed, vehicle=vehicle,
                           scenario=scenario)
    chunk = min(_CHUNK, -(-chance.n // 8) * 8)
    return _Surrogate(tuple(jax.tree_util.tree_map(np.asarray, members)), target,
                      jnp.asarray(float(chance.width_km)), jnp.asarray(float(rtol)), chance.n,
                      chunk)


def _padded(rows, size):
    """rows (k ≤ size) padded to size with copies of the first (dropped afterwards)."""
    extra = size - rows.shape[0]
    return np.concatenate([rows, np.repeat(rows[:1], extra, axis=0)]) if extra else rows


@eqx.filter_jit
def _surrogate_terms(m, members, target, width_km, tol):
    """((σ_i, inside_i), dσ_i/dm_u) of one chunk of samples at payload m (kg)."""

    def terms(m_):
        d, v, s = members
        v = eqx.tree_at(lambda x: x.payload_kg, v, jnp.broadcast_to(m_, v.payload_kg.shape))
        f = jax.vmap(lambda a, b, c: fly(a, b, c, rtol=tol, atol=tol, n_peak=0,
                                         adjoint=diffrax.ForwardMode()))(d, v, s)
        g = insertion_margin_km(f.status, f.orbit.rp_km, f.orbit.ra_km, target)
        return surrogate_probability(g, width_km), (g > 0).astype(float)

    p, dp, inside = jax.jvp(terms, (m,), (jnp.ones(()),), has_aux=True)
    return (p, inside), dp


def _upper_root(evaluate, top_kg, bottom_kg, p_fit, *, step_kg, tol_kg, max_evals):
    """The largest payload in [bottom, top] with P̃ ≥ p_fit: step down from top until P̃ ≥
    p_fit (the bracket), then safeguarded Newton steps inside it. Returns (payload, its
    (P̃, slope, fraction), evaluations, stop)."""
    evals = [0]

    def at(m):
        evals[0] += 1
        return evaluate(m)

    hi, f_hi = top_kg, at(top_kg)
    if f_hi[0] >= p_fit:
        return hi, f_hi, evals[0], "at_bound"
    lo = hi
    while True:
        lo = max(bottom_kg, lo - step_kg)
        f_lo = at(lo)
        if f_lo[0] >= p_fit:
            break
        hi, f_hi = lo, f_lo
        if lo <= bottom_kg or evals[0] >= max_evals:
            return lo, f_lo, evals[0], "infeasible"
    # P̃(lo) ≥ p_fit > P̃(hi): Newton from the bracket's end nearer the level; bisection where
    # a step leaves the bracket or would not shrink it by a tolerance (the local slope is that
    # of the samples crossing nearby: far steeper than the secant's at a crossing, far
    # shallower between crossings).
    m, f = (lo, f_lo) if abs(f_lo[0] - p_fit) < abs(f_hi[0] - p_fit) else (hi, f_hi)
    while hi - lo > tol_kg and evals[0] < max_evals:
        slope = f[1]
        m_new = m - (f[0] - p_fit) / slope if slope < 0 else np.nan
        if not lo + 0.5 * tol_kg < m_new < hi - 0.5 * tol_kg:
            m_new = 0.5 * (lo + hi)
        m, f = m_new, at(m_new)
        if f[0] >= p_fit:
            lo, f_lo = m, f
        else:
            hi, f_hi = m, f
    return lo, f_lo, evals[0], "converged"


def robust_payload(design: Design, *, vehicle: Vehicle, scenario: Scenario,
                   target: OrbitTarget = TARGET, chance: ChanceConstraint | None = None,
                   payload_range_kg: tuple[float, float] | None = None, step_kg: float = 2.5,
                   verify_n: int = 100_000, verify_seed: int | None = None, max_rounds: int = 3,
                   tol_kg: float = 0.05, max_evals: int = 30, rtol: float = 1e-8,
                   progress: bool = False) -> RobustPayloadResult:
    """The largest payload whose insertion probability is at least `chance.probability`
    (module docstring), for `design` flown by `vehicle` and `scenario` (its guidance included)
    against `target`'s criterion. The free variable is the payload.

    payload_range_kg: (low, high) searched (default: the vehicle's payload and 40 kg less);
        the search steps down from `high` by step_kg until the surrogate meets p_fit, then
        refines to tol_kg. verify_n, verify_seed: the verifications' samples, round k at seed
        verify_seed + k (default: chance.seed + 1; never the fit's). max_rounds: searches in
        all (each after a verification whose 90 % bound fell short); max_evals: surrogate
        evaluations per round. rtol: the flights' tolerances (fit and verification)."""
    t0 = time.perf_counter()
    chance = ChanceConstraint() if chance is None else chance
    top = float(vehicle.payload_kg)
    low, high = (top - 40.0, top) if payload_range_kg is None else payload_range_kg
    check_range("payload_range_kg[0]", low, 0.0, high, hi_open=True)
    check_range("step_kg", step_kg, 0.0, high - low, lo_open=True)
    check_count("verify_n", verify_n, 1, MAX_SAMPLES)
    check_count("max_rounds", max_rounds, 1, 20)
    verify_seed = chance.seed + 1 if verify_seed is None else verify_seed
    if verify_seed <= chance.seed < verify_seed + max_rounds:
        raise ValueError(f"verify_seed = {verify_seed}: the verifications (seeds verify_seed "
                         f"to verify_seed + max_rounds - 1) need samples of their own; give a "
                         f"seed range without chance.seed = {chance.seed}")
    check_count("verify_seed", verify_seed, 0, SEED_MAX - max_rounds)
    surrogate = insertion_surrogate(design, vehicle=vehicle, scenario=scenario, target=target,
                                    chance=chance, rtol=rtol)

    def evaluate(m):
        out = surrogate(m)
        if progress:
            print(f"  payload {m:.3f} kg: surrogate {out[0]:.5f}, inside {out[2]:.5f}",
                  flush=True)
        return out

    p_fit, rounds, stop = chance.probability, [], "not_met"
    for k in range(max_rounds):
        # Each round's verification has samples of its own: a round is never judged on the
        # samples that made the previous one tighten.
        seed = verify_seed + k
        m, f, evals, how = _upper_root(evaluate, high, low, p_fit, step_kg=step_kg,
                                       tol_kg=tol_kg, max_evals=max_evals)
        carried = dataclasses.replace(vehicle, payload_kg=m)
        check = monte_carlo(design, chance.dispersions, n=verify_n, seed=seed,
                            vehicle=carried, scenario=scenario, target=target, rtol=rtol,
                            atol=rtol, progress=progress)
        k = int(np.sum(check.inserted))
        bound = wilson_interval(k, check.n, z=_Z90_ONE_SIDED)[0]
        met = bound >= chance.probability
        rounds.append(dict(p_fit=p_fit, payload_kg=m, surrogate=f[0], inside=f[2],
                           evaluations=evals, search=how, probability=check.probability,
                           lower_bound_90=bound, verify_seed=seed, met=met))
        if met or how in ("infeasible", "at_bound"):
            stop = "met" if met and how == "converged" else how
            break
        # Short of p: solve for a level higher by the shortfall (and the fit's resolution).
        p_fit = min(p_fit + (chance.probability - bound) + 0.5 / chance.n,
                    1.0 - 1.0 / chance.n)
        high = m
    return RobustPayloadResult(
        payload_kg=m, vehicle=carried, probability=check.probability,
        interval=check.interval, lower_bound_90=bound, n=check.n, seed=seed, met=met,
        surrogate=f[0], p_fit=p_fit, rounds=rounds, stop=stop, verification=check,
        wall_s=time.perf_counter() - t0)
