"""Calibration: the model parameters that explain observed trajectory points, by weighted least
squares with optimistix (Levenberg–Marquardt) and a forward-mode Jacobian through the simulator.

An observation is a flight (its motors or design and coasts), a time t anywhere in it, and any of
x (km), r (km), V (km/s), γ (deg) with a standard deviation σ each. The model's state at t comes
from the flight's own solution (`fly(..., t_samples_s=...)`): mid-burn, mid-coast or after a
staging event alike, never from a flight cut short at t.

The free parameters are chosen by name (`CALIBRATION_PARAMETERS`): drag_coefficient,
reference_area_m2, scale_height_km, density_scale, v0_kms, gamma0_deg, isp_scale{n} and
mdot_scale{n} (factors on stage n's Isp and ṁ in every observed flight). Each searches the
default bounds of its entry in the parameter registry (`ascent_jax.PARAMETERS`) and starts at
the model's default. Inside the solver a parameter θ ∈ (lo, hi) is
z = logit((θ − lo)/(hi − lo)), so that every iterate is physical.

    minimise  Σ_i Σ_q ((model_q(t_i; θ) − obs_q,i) / σ_q,i)²

The result gives θ, the residuals (normalised and physical), χ² and its degrees of freedom,
and the covariance (JᵀJ)⁻¹ of θ from the Jacobian J = ∂(residual)/∂θ at the optimum (σ taken as
known; multiply by χ²/dof for the scaled version) with 1σ errors and correlations, every
`FitStatus` condition that holds (`conditions`: not converged, not identifiable, at a bound) and
the worst of them as `status`.
"""

import dataclasses
import enum
import math
import time
from collections.abc import Sequence

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .._util import check_count, check_tolerance, numeric_repr
from ..flight import fly
from ..model import PARAMETERS, Design, Scenario, Vehicle, nominal, set_values
from ..runtime import memo
from ._observations import Observations

__all__ = ["CALIBRATION_PARAMETERS", "SEVERITY", "CalibrationResult", "FitStatus", "calibrate",
           "fitted_flights"]

CALIBRATION_PARAMETERS = {name: PARAMETERS[name] for name in (
    "drag_coefficient", "reference_area_m2", "scale_height_km", "density_scale", "v0_kms",
    "gamma0_deg", "isp_scale1", "isp_scale2", "isp_scale3", "mdot_scale1", "mdot_scale2",
    "mdot_scale3")}
"""The parameters a calibration may free (registry entries; each searches its `bounds`)."""


class FitStatus(enum.StrEnum):
    """How a calibration ended (a string: it prints and compares as its value).

    Several conditions can hold at once (a fit stopped at its step limit with a parameter on a
    bound); `CalibrationResult.conditions` lists every one that holds, worst first, and
    `CalibrationResult.status` is the worst. The order, worst first: not_converged,
    not_identifiable, at_bound; converged only when none holds. A fit that did not converge
    says so first: its parameters are not an optimum, so what the other conditions say of them
    is provisional."""

    CONVERGED = "converged"
    """The solver converged, every parameter is identified and inside its bounds (no other
    condition holds)."""
    NOT_CONVERGED = "not_converged"
    """The solver stopped before converging (its step limit, `max_steps`, or another failure)
    or χ² is not finite."""
    NOT_IDENTIFIABLE = "not_identifiable"
    """The Jacobian is rank-deficient: a parameter named in `unidentifiable` does not move the
    residuals at all (a zero column, e.g. stage 3's Isp with every observation before stage 3
    fires), or moves them only together with the others named there."""
    AT_BOUND = "at_bound"
    """A parameter ends within 1e-4 of its range's width of a bound: its error is then not
    meaningful."""


SEVERITY = (FitStatus.NOT_CONVERGED, FitStatus.NOT_IDENTIFIABLE, FitStatus.AT_BOUND)
"""The conditions a fit can end with, worst first (`CalibrationResult.conditions` is in this
order)."""


@dataclasses.dataclass(frozen=True)
class CalibrationResult:
    """Outcome of `calibrate` (see the module docstring). Arrays are NumPy.

    status: the worst condition that holds (`conditions[0]`), else converged.
    conditions: every condition that holds, worst first (`SEVERITY`: not_converged,
        not_identifiable, at_bound); empty for a converged fit.
    iterations, max_steps: the solver's steps and its limit.
    """

    status: FitStatus
    conditions: tuple[FitStatus, ...]
    parameters: dict
    sigma: dict
    start: dict
    """The starting values (the model's defaults unless given)."""
    correlation: np.ndarray
    covariance: np.ndarray
    chi2: float
    dof: int
    residuals: np.ndarray
    """(N, 4) normalised residuals (model − obs)/σ, NaN where not measured."""
    residuals_physical: np.ndarray
    """(N, 4) model − obs in x km, r km, V km/s, γ deg."""
    model: np.ndarray
    """(N, 4) the fitted model's values at the observations."""
    start_residuals: np.ndarray
    """(N, 4) normalised residuals of the starting (default) parameters."""
    jacobian: np.ndarray
    """(4N, p) ∂(normalised residual)/∂θ at the fit, rows in (observation, quantity) order
    (zero rows where not measured)."""
    singular_values: np.ndarray
    """Of the whitened Jacobian with each parameter in units of its range's width."""
    unidentifiable: tuple[str, ...]
    at_bound: tuple[str, ...]
    iterations: int
    max_steps: int
    wall_s: float
    free: tuple[str, ...]

    def __repr__(self) -> str:
        return numeric_repr(self)

    @property
    def chi2_per_dof(self) -> float:
        return self.chi2 / self.dof if self.dof > 0 else math.nan

    def record(self) -> dict:
        """The fit as plain data (the CLI's JSON and fit.json)."""
        names = list(self.free)
        return dict(
            status=self.status, conditions=list(self.conditions),
            parameters=dict(self.parameters), sigma=dict(self.sigma),
            start=dict(self.start),
            chi2=self.chi2, dof=self.dof, chi2_per_dof=self.chi2_per_dof,
            correlation={a: {b: float(self.correlation[i, j]) for j, b in enumerate(names)}
                         for i, a in enumerate(names)},
            unidentifiable=list(self.unidentifiable), at_bound=list(self.at_bound),
            iterations=self.iterations, max_steps=self.max_steps, wall_s=self.wall_s,
            bounds={n: list(CALIBRATION_PARAMETERS[n].bounds) for n in names})


def _check_free(free):
    free = (free,) if isinstance(free, str) else tuple(free)
    if not free:
        raise ValueError("free = () frees no parameter; valid names: "
                         f"{', '.join(CALIBRATION_PARAMETERS)}")
    for name in free:
        if name not in CALIBRATION_PARAMETERS:
            raise ValueError(f"free = {name!r} is not a calibration parameter; valid names: "
                             f"{', '.join(CALIBRATION_PARAMETERS)}")
    if len(set(free)) != len(free):
        raise ValueError(f"free = {list(free)} names a parameter twice")
    return free


def _defaults(free, vehicle, scenario):
    return np.asarray([float(np.asarray(nominal(name, Design([1.0] * 3, [1.0] * 3), vehicle,
                                                scenario))) for name in free])


def _apply(theta, free, design, vehicle, scenario):
    """(design, vehicle, scenario) of one flight with the parameters θ (named by `free`)."""
    return set_values({name: theta[k] for k, name in enumerate(free)}, design, vehicle,
                      scenario)


def _model(theta, free, obs_struct, vehicle, scenario, rtol, atol):
    """The model's (x, r, V, γ deg) at every observation, (N, 4)."""
    designs, times, index = obs_struct

    def one(design, ts):
        d, v, s = _apply(theta, free, design, vehicle, scenario)
        f = fly(d, v, s, rtol=rtol, atol=atol, n_peak=0, t_samples_s=ts,
                adjoint=diffrax.ForwardMode())
        st = f.samples
        return jnp.stack([st.x_km, st.r_km, st.V_kms, jnp.rad2deg(st.gamma_rad)], axis=-1)

    per_flight = jax.vmap(one)(designs, times)  # (F, K, 4)
    return per_flight[index[:, 0], index[:, 1]]


def _layout(obs: Observations):
    """Per flight, its observation times sorted (padded to a common K by repeating the last),
    and each observation's (flight, position)."""
    n_f = int(obs.flight.max()) + 1
    per = [np.flatnonzero(obs.flight == f) for f in range(n_f)]
    k_max = max(len(p) for p in per)
    times = np.zeros((n_f, k_max))
    index = np.zeros((obs.n, 2), dtype=np.int32)
    for f, rows in enumerate(per):
        order = rows[np.argsort(obs.t_s[rows], kind="stable")]
        ts = obs.t_s[order]
        times[f, : ts.size] = ts
        times[f, ts.size:] = ts[-1] if ts.size else 0.0
        index[order, 0] = f
        index[order, 1] = np.arange(ts.size)
    return times, index


def calibrate(
    observations: Observations,
    free: str | Sequence[str],
    *,
    vehicle: Vehicle | None = None,
    scenario: Scenario | None = None,
    start: dict | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    tol: float = 1e-10,
    max_steps: int = 100,
    rank_tol: float = 1e-8,
) -> CalibrationResult:
    """Fit the `free` parameters (CALIBRATION_PARAMETERS names) to `observations` by weighted
    least squares (module docstring). start: {name: value} to start from instead of the
    defaults. max_steps: the Levenberg–Marquardt step limit; a fit that reaches it is
    not_converged. rank_tol: in the whitened Jacobian with each parameter in units of its
    range, a column of norm at most rank_tol or below rank_tol × the largest column's, or a
    singular value below rank_tol × the largest, means "not identifiable" (`identifiability`).
    Never raises on a numerical failure: see `status` and `conditions`."""
    free = _check_free(free)
    check_tolerance("rtol", rtol)
    check_tolerance("atol", atol)
    check_tolerance("tol", tol)
    check_tolerance("rank_tol", rank_tol)
    check_count("max_steps", max_steps)
    if not isinstance(observations, Observations):
        raise ValueError(f"observations = {type(observations).__name__} is not Observations")
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else scenario
    t0 = time.perf_counter()
    lo = np.array([CALIBRATION_PARAMETERS[n].bounds[0] for n in free])
    hi = np.array([CALIBRATION_PARAMETERS[n].bounds[1] for n in free])
    theta0 = _defaults(free, vehicle, scenario)
    for k, name in enumerate(free):
        if start and name in start:
            theta0[k] = float(start[name])
        if not lo[k] < theta0[k] < hi[k]:
            raise ValueError(f"start {name} = {theta0[k]!r} is outside the valid range "
                             f"({lo[k]:g}, {hi[k]:g})")
    times, index = _layout(observations)
    struct = (observations.designs, jnp.asarray(times), jnp.asarray(index))
    measured = np.isfinite(observations.values)
    obs_v = jnp.asarray(np.where(measured, observations.values, 0.0))
    inv_sigma = jnp.asarray(np.where(measured, 1.0 / np.where(measured, observations.sigma, 1.0),
                                     0.0))
    fn = _compiled_fit(free, rtol, atol, tol, int(max_steps))
    out = fn(jnp.asarray(theta0), jnp.asarray(lo), jnp.asarray(hi), struct, obs_v, inv_sigma,
             vehicle, scenario)
    theta, model, jac, model0, n_steps, ok = (np.asarray(a) for a in out)
    return _result(theta, model, jac, model0, int(n_steps), bool(ok), observations, measured,
                   free, lo, hi, rank_tol, time.perf_counter() - t0, theta0, int(max_steps))


def _compiled_fit(free, rtol, atol, tol, max_steps):
    return memo("calibration_fit", (free, rtol, atol, tol, max_steps),
                lambda: _build_fit(free, rtol, atol, tol, max_steps))


def _build_fit(free, rtol, atol, tol, max_steps):
    @eqx.filter_jit
    def fit(theta0, lo, hi, struct, obs_v, inv_sigma, vehicle, scenario):
        def theta_of(z):
            return lo + (hi - lo) * jax.nn.sigmoid(z)

        def model_of(theta):
            return _model(theta, free, struct, vehicle, scenario, rtol, atol)

        def residual(z, _):
            return ((model_of(theta_of(z)) - obs_v) * inv_sigma).reshape(-1)

        frac = (theta0 - lo) / (hi - lo)
        z0 = jnp.log(frac) - jnp.log1p(-frac)
        sol = optx.least_squares(residual, optx.LevenbergMarquardt(rtol=tol, atol=tol), z0,
                                 max_steps=max_steps, throw=False, options=dict(jac="fwd"))
        theta = theta_of(sol.value)
        model = model_of(theta)
        # The Jacobian of the whitened residuals in θ itself (not z), by forward mode.
        jac = jax.jacfwd(lambda th: ((model_of(th) - obs_v) * inv_sigma).reshape(-1))(theta)
        return (theta, model, jac, model_of(theta0), sol.stats["num_steps"],
                sol.result == optx.RESULTS.successful)

    return fit


def identifiability(jac, width, free, rank_tol):
    """The parameters the Jacobian `jac` (rows: whitened residuals; columns: `free`) cannot
    identify, and the singular values of the Jacobian in units of each parameter's range
    (`width`), which put every parameter on one scale:

    - a column whose norm is at most rank_tol (over the parameter's whole range the residuals
      move by at most rank_tol σ: a zero column, whatever the number of parameters) or below
      rank_tol × the largest column's;
    - the parameters a singular direction below rank_tol × the largest singular value involves
      (components above 0.3 of the direction's largest): they move the residuals only
      together."""
    scaled = jac * width
    if scaled.size == 0:
        return (), np.zeros(0)
    norms = np.linalg.norm(scaled, axis=0)
    weak_col = ~(norms > rank_tol * max(float(norms.max()), 1.0))
    _, sw, vtw = np.linalg.svd(scaled, full_matrices=False)
    weak_dir = ~(sw > rank_tol * sw.max()) if sw.size else np.zeros(0, bool)
    named = {free[j] for j in np.flatnonzero(weak_col)}
    named |= {free[j] for row in vtw[weak_dir]
              for j in np.flatnonzero(np.abs(row) > 0.3 * np.abs(row).max())}
    return tuple(n for n in free if n in named), sw


def _covariance(jac, width, rank_tol):
    """(JᵀJ)⁻¹ by the SVD of J in units of each parameter's range, with the directions whose
    singular value is not above rank_tol × the largest (all of them for a zero J) dropped."""
    _, s, vt = np.linalg.svd(jac * width, full_matrices=False)
    keep = s > rank_tol * s.max() if s.size else np.zeros(0, bool)
    s_inv = np.where(keep, 1.0 / np.where(keep, s, 1.0), 0.0)
    return np.outer(width, width) * ((vt.T * s_inv**2) @ vt)


def fit_conditions(converged: bool, chi2: float, unidentifiable, at_bound):
    """Every condition that holds, worst first (`SEVERITY`), and the status: the worst one,
    else converged."""
    holds = {FitStatus.NOT_CONVERGED: not converged or not math.isfinite(chi2),
             FitStatus.NOT_IDENTIFIABLE: bool(unidentifiable),
             FitStatus.AT_BOUND: bool(at_bound)}
    conditions = tuple(c for c in SEVERITY if holds[c])
    return (conditions[0] if conditions else FitStatus.CONVERGED), conditions


def _result(theta, model, jac, model0, n_steps, ok, obs, measured, free, lo, hi, rank_tol,
            wall, theta0, max_steps):
    resid_phys = np.where(measured, model - obs.values, np.nan)
    resid = np.where(measured, resid_phys / np.where(measured, obs.sigma, 1.0), np.nan)
    resid0 = np.where(measured, (model0 - obs.values) / np.where(measured, obs.sigma, 1.0),
                      np.nan)
    chi2 = float(np.nansum(resid**2))
    dof = int(measured.sum()) - len(free)
    width = hi - lo
    finite = bool(np.isfinite(jac).all())
    if finite:
        unident, sw = identifiability(jac, width, free, rank_tol)
        cov = _covariance(jac, width, rank_tol)
    else:  # a failed flight: neither the rank nor the errors are known
        unident, sw = (), np.full(len(free), np.nan)
        cov = np.full((len(free), len(free)), np.nan)
    bound = tuple(n for n, th, a, b, w in zip(free, theta, lo, hi, width, strict=True)
                  if th - a < 1e-4 * w or b - th < 1e-4 * w)
    err = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(err, err)
    corr[~np.isfinite(corr)] = np.nan
    for k, name in enumerate(free):
        if name in unident:
            err[k] = np.inf
    # `ok`: optimistix's own verdict, false when it stopped at max_steps without converging.
    status, conditions = fit_conditions(ok and finite, chi2, unident, bound)
    return CalibrationResult(
        status=status, conditions=conditions,
        parameters={n: float(v) for n, v in zip(free, theta, strict=True)},
        start={n: float(v) for n, v in zip(free, theta0, strict=True)},
        sigma={n: float(e) for n, e in zip(free, err, strict=True)}, correlation=corr,
        covariance=cov, chi2=chi2, dof=dof, residuals=resid, residuals_physical=resid_phys,
        model=model, start_residuals=resid0, jacobian=jac, singular_values=sw,
        unidentifiable=tuple(unident), at_bound=bound, iterations=n_steps,
        max_steps=int(max_steps), wall_s=wall, free=tuple(free))


def fitted_flights(observations: Observations, result: CalibrationResult, *,
                   vehicle: Vehicle | None = None, scenario: Scenario | None = None,
                   n_save: int = 101, start: bool = False):
    """The observed flights flown with the fitted parameters (or, with `start=True`, with the
    starting ones), with `n_save` dense samples per phase: a batched Flight (leading axis F)."""
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else scenario
    free = result.free
    theta = np.array([(result.start if start else result.parameters)[n] for n in free])

    def one(design):
        d, v, s = _apply(jnp.asarray(theta), free, design, vehicle, scenario)
        return fly(d, v, s, rtol=1e-10, atol=1e-10, n_save=n_save)

    return jax.jit(jax.vmap(one))(observations.designs)
