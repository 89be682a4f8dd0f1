"""Calibration: the model parameters that explain observed trajectory points, by weighted least
squares with optimistix (Levenberg–Marquardt) and a forward-mode Jacobian through the simulator.

An observation is a flight (its motors or design and coasts), a time t anywhere in it, and any of
x (km), r (km), V (km/s), γ (deg) with a standard deviation σ each. The model's state at t comes
from the flight's own solution (`fly(..., t_samples_s=...)`): mid-burn, mid-coast or after a
staging event alike, never from a flight cut short at t.

The free parameters are chosen by name (`CALIBRATION_PARAMETERS`): drag_coefficient,
reference_area_m2, scale_height_km, density_scale, v0_kms, gamma0_deg, isp_scale{n} and
mdot_scale{n} (factors on stage n's Isp and ṁ in every observed flight). Each has physical
bounds and starts at the model's default. Inside the solver a parameter θ ∈ (lo, hi) is
z = logit((θ − lo)/(hi − lo)), so that every iterate is physical.

    minimise  Σ_i Σ_q ((model_q(t_i; θ) − obs_q,i) / σ_q,i)²

The result gives θ, the residuals (normalised and physical), χ² and its degrees of freedom,
and the covariance (JᵀJ)⁻¹ of θ from the Jacobian J = ∂(residual)/∂θ at the optimum (σ taken as
known; multiply by χ²/dof for the scaled version) with 1σ errors and correlations. The status
is "converged", "at_bound" (a parameter within 1e-4 of its range's width of a bound: its error
is then not meaningful), "not_identifiable" (J is rank-deficient: the parameters named in
`unidentifiable` move the residuals only together) or "not_converged".
"""

import dataclasses
import math
import time
from collections.abc import Sequence

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .._flight import Design, Scenario, fly
from .._parameters import set_values
from .._repr import numeric_repr
from .._validation import check_count, check_tolerance
from .._vehicle import Vehicle

__all__ = ["CALIBRATION_PARAMETERS", "DEFAULT_SIGMA", "OBSERVABLES", "OBSERVATION_COLUMNS",
           "CalibrationResult", "Observations", "calibrate", "fitted_flights",
           "load_observations"]

OBSERVABLES = ("x_km", "r_km", "V_kms", "gamma_deg")
"""What an observation may measure, in this order."""

DEFAULT_SIGMA = dict(x_km=0.5, r_km=0.1, V_kms=0.001, gamma_deg=0.05)
"""σ of a measurement that gives none: tracking-radar-like accuracies (km, km, km/s, deg)."""


@dataclasses.dataclass(frozen=True)
class CalibrationParameter:
    name: str
    lower: float
    upper: float
    unit: str
    description: str


def _p(name, lo, hi, unit, text):
    return name, CalibrationParameter(name, lo, hi, unit, text)


CALIBRATION_PARAMETERS = dict([
    _p("drag_coefficient", 0.1, 2.0, "", "drag coefficient C_D"),
    _p("reference_area_m2", 0.05, 1.0, "m²", "reference area S (diameter 0.25–1.13 m)"),
    _p("scale_height_km", 5.0, 10.0, "km", "scale height of the exponential atmosphere"),
    _p("density_scale", 0.3, 3.0, "", "factor on the atmosphere's density"),
    _p("v0_kms", 0.001, 0.3, "km/s", "launch speed"),
    _p("gamma0_deg", 45.0, 89.9, "deg", "launch flight-path angle"),
    *[_p(f"isp_scale{n}", 0.8, 1.2, "", f"factor on stage {n}'s Isp") for n in (1, 2, 3)],
    *[_p(f"mdot_scale{n}", 0.5, 2.0, "", f"factor on stage {n}'s mass flow")
      for n in (1, 2, 3)],
])
"""The parameters a calibration may free, with their physical bounds."""


@dataclasses.dataclass(frozen=True)
class Observations:
    """Observed trajectory points of F flights.

    designs: the observed flights' nominal designs, a Design with leading axis F.
    flight: (N,) index of each observation's flight. t_s: (N,) its time, s.
    values: (N, 4) measured x km, r km, V km/s, γ deg (NaN where not measured).
    sigma: (N, 4) their standard deviations (NaN where not measured).
    labels: (F,) a name per flight (e.g. "1D+2B+3C, coast 214 s").
    """

    designs: Design
    flight: np.ndarray
    t_s: np.ndarray
    values: np.ndarray
    sigma: np.ndarray
    labels: tuple[str, ...]

    def __post_init__(self):
        n = self.t_s.shape[0]
        if self.values.shape != (n, 4) or self.sigma.shape != (n, 4):
            raise ValueError(f"values and sigma must have shape ({n}, 4)")
        measured = np.isfinite(self.values)
        if not measured.any():
            raise ValueError("observations measure nothing; give at least one of "
                             f"{', '.join(OBSERVABLES)}")
        bad = measured & ~(np.isfinite(self.sigma) & (self.sigma > 0))
        if bad.any():
            i, q = np.argwhere(bad)[0]
            raise ValueError(f"observation {i}: sigma_{OBSERVABLES[q]} = {self.sigma[i, q]!r} "
                             "is outside the valid range (0, inf)")
        if np.any(~np.isfinite(self.t_s)) or np.any(self.t_s < 0):
            i = int(np.flatnonzero(~np.isfinite(self.t_s) | (self.t_s < 0))[0])
            raise ValueError(f"observation {i}: t_s = {self.t_s[i]!r} is outside the valid "
                             "range [0, inf)")

    @property
    def n(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def n_measurements(self) -> int:
        return int(np.isfinite(self.values).sum())

    @classmethod
    def from_rows(cls, rows) -> "Observations":
        """From rows (design, t_s, {quantity: value}, {quantity: sigma}[, label]); rows with
        equal designs share one flight, named by its first label. A quantity without a σ gets
        DEFAULT_SIGMA."""
        designs, keys, labels, flight, t, values, sigma = [], [], [], [], [], [], []
        for row in rows:
            design, t_s, measured, sig = row[:4]
            key = tuple(np.round(np.concatenate([np.asarray(design.isp_s), np.asarray(
                design.mdot_kgs), np.asarray(design.coast_s)]), 12))
            if key not in keys:
                keys.append(key)
                designs.append(design)
                labels.append(row[4] if len(row) > 4 else f"flight {len(keys) - 1}")
            flight.append(keys.index(key))
            t.append(float(t_s))
            values.append([measured.get(q, np.nan) for q in OBSERVABLES])
            sigma.append([(sig or {}).get(q, DEFAULT_SIGMA[q]) if q in measured else np.nan
                          for q in OBSERVABLES])
        if not designs:
            raise ValueError("observations = [] is empty; give at least one")
        stacked = jax.tree_util.tree_map(lambda *a: np.stack([np.asarray(x) for x in a]),
                                         *designs)
        return cls(designs=stacked, flight=np.asarray(flight), t_s=np.asarray(t, dtype=float),
                   values=np.asarray(values, dtype=float), sigma=np.asarray(sigma, dtype=float),
                   labels=tuple(labels))


@dataclasses.dataclass(frozen=True)
class CalibrationResult:
    """Outcome of `calibrate` (see the module docstring). Arrays are NumPy."""

    status: str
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
            status=self.status, parameters=dict(self.parameters), sigma=dict(self.sigma),
            start=dict(self.start),
            chi2=self.chi2, dof=self.dof, chi2_per_dof=self.chi2_per_dof,
            correlation={a: {b: float(self.correlation[i, j]) for j, b in enumerate(names)}
                         for i, a in enumerate(names)},
            unidentifiable=list(self.unidentifiable), at_bound=list(self.at_bound),
            iterations=self.iterations, wall_s=self.wall_s,
            bounds={n: [CALIBRATION_PARAMETERS[n].lower, CALIBRATION_PARAMETERS[n].upper]
                    for n in names})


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
    from .._parameters import nominal

    out = []
    for name in free:
        if name.startswith(("isp_scale", "mdot_scale")):
            out.append(1.0)
        else:
            out.append(float(np.asarray(nominal(name, Design([1.0] * 3, [1.0] * 3), vehicle,
                                                scenario))))
    return np.asarray(out)


def _apply(theta, free, design, vehicle, scenario):
    """(design, vehicle, scenario) of one flight with the parameters θ (named by `free`)."""
    isp, mdot = design.isp_s, design.mdot_kgs
    named = {}
    for k, name in enumerate(free):
        if name.startswith("isp_scale"):
            isp = isp * jnp.where(jnp.arange(3) == int(name[-1]) - 1, theta[k], 1.0)
        elif name.startswith("mdot_scale"):
            mdot = mdot * jnp.where(jnp.arange(3) == int(name[-1]) - 1, theta[k], 1.0)
        else:
            named[name] = theta[k]
    design = eqx.tree_at(lambda d: (d.isp_s, d.mdot_kgs), design, (isp, mdot))
    return set_values(named, design, vehicle, scenario)


def _model(theta, free, obs_struct, vehicle, scenario, rtol, atol):
    """The model's (x, r, V, γ deg) at every observation, (N, 4)."""
    designs, times, index = obs_struct

    def one(design, ts):
        d, v, s = _apply(theta, free, design, vehicle, scenario)
        f = fly(d, v, s, rtol=rtol, atol=atol, n_peak=0, t_samples_s=ts,
                adjoint=diffrax.ForwardMode())
        st = f.samples
        return jnp.stack([st.x_km, st.r_km, st.v_kms, jnp.rad2deg(st.gamma_rad)], axis=-1)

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
    defaults. rank_tol: a singular value of the whitened Jacobian below rank_tol × the
    largest means "not identifiable". Never raises on a numerical failure: see `status`."""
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
    lo = np.array([CALIBRATION_PARAMETERS[n].lower for n in free])
    hi = np.array([CALIBRATION_PARAMETERS[n].upper for n in free])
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
                   free, lo, hi, rank_tol, time.perf_counter() - t0, theta0)


_FITS: dict = {}


def _compiled_fit(free, rtol, atol, tol, max_steps):
    key = (free, rtol, atol, tol, max_steps)
    if key in _FITS:
        return _FITS[key]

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

    _FITS[key] = fit
    return fit


def _result(theta, model, jac, model0, n_steps, ok, obs, measured, free, lo, hi, rank_tol,
            wall, theta0):
    resid_phys = np.where(measured, model - obs.values, np.nan)
    resid = np.where(measured, resid_phys / np.where(measured, obs.sigma, 1.0), np.nan)
    resid0 = np.where(measured, (model0 - obs.values) / np.where(measured, obs.sigma, 1.0),
                      np.nan)
    chi2 = float(np.nansum(resid**2))
    dof = int(measured.sum()) - len(free)
    width = hi - lo
    # Rank and null directions of the Jacobian in units of each parameter's range, so that
    # the parameters a weak direction involves are compared on one scale.
    _, sw, vtw = np.linalg.svd(jac * width, full_matrices=False)
    weak_w = sw < rank_tol * sw.max() if sw.size else np.zeros(0, bool)
    unident = sorted({free[j] for row in vtw[weak_w] for j in np.flatnonzero(
        np.abs(row) > 0.3 * np.abs(row).max())})
    u, s, vt = np.linalg.svd(jac, full_matrices=False)
    weak = s < rank_tol * s.max() if s.size else np.zeros(0, bool)
    bound = tuple(n for n, th, a, b, w in zip(free, theta, lo, hi, width, strict=True)
                  if th - a < 1e-4 * w or b - th < 1e-4 * w)
    s_inv = np.where(weak, 0.0, 1.0 / np.where(s > 0, s, 1.0))
    cov = (vt.T * s_inv**2) @ vt
    err = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(err, err)
    corr[~np.isfinite(corr)] = np.nan
    if unident:
        status = "not_identifiable"
        for k, name in enumerate(free):
            if name in unident:
                err[k] = np.inf
    elif bound:
        status = "at_bound"
    elif not ok or not np.isfinite(chi2):
        status = "not_converged"
    else:
        status = "converged"
    return CalibrationResult(
        status=status, parameters={n: float(v) for n, v in zip(free, theta, strict=True)},
        start={n: float(v) for n, v in zip(free, theta0, strict=True)},
        sigma={n: float(e) for n, e in zip(free, err, strict=True)}, correlation=corr,
        covariance=cov, chi2=chi2, dof=dof, residuals=resid, residuals_physical=resid_phys,
        model=model, start_residuals=resid0, jacobian=jac, singular_values=sw,
        unidentifiable=tuple(unident),
        at_bound=bound, iterations=n_steps, wall_s=wall, free=tuple(free))


OBSERVATION_COLUMNS = ("stage1", "stage2", "stage3", "coast1_s", "coast2_s", "t_s")
"""Required columns of an observation CSV; then any of OBSERVABLES, each with an optional
sigma_<column>."""


def load_observations(path, catalogue=None) -> Observations:
    """Observations from a CSV file (OBSERVATION_COLUMNS, then any of x_km, r_km, V_kms,
    gamma_deg, each with an optional sigma_<column>; DEFAULT_SIGMA where σ is absent or
    empty). Motor codes are case-insensitive. ValueError naming the row and the field on bad
    input (the header is row 1)."""
    import csv

    from .._catalogue import load_catalogue

    catalogue = load_catalogue() if catalogue is None else catalogue
    try:
        with open(path, encoding="utf-8-sig", newline="") as fh:
            text = fh.read()
    except OSError as err:
        raise ValueError(f"{path}: cannot read the observations ({err.strerror})") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a UTF-8 text file; observations are a CSV") from None
    reader = csv.DictReader(text.splitlines())
    columns = [c.strip() for c in (reader.fieldnames or [])]
    missing = [c for c in OBSERVATION_COLUMNS if c not in columns]
    if missing:
        raise ValueError(f"{path}: missing column(s) {', '.join(missing)}; required: "
                         f"{', '.join(OBSERVATION_COLUMNS)}, then any of {', '.join(OBSERVABLES)}")
    known = set(OBSERVATION_COLUMNS) | set(OBSERVABLES) | {f"sigma_{q}" for q in OBSERVABLES}
    unknown = [c for c in columns if c not in known]
    if unknown:
        raise ValueError(f"{path}: column {unknown[0]!r} is not one of {', '.join(sorted(known))}")
    if not any(q in columns for q in OBSERVABLES):
        raise ValueError(f"{path}: no measurement column; give any of {', '.join(OBSERVABLES)}")
    reader.fieldnames = columns
    rows = [_observation_row(row, line, path, catalogue)
            for line, row in enumerate(reader, start=2)]
    if not rows:
        raise ValueError(f"{path}: no observations")
    return Observations.from_rows(rows)


def _number(row, field, line, path, lo=None, lo_open=False, required=True):
    text = (row.get(field) or "").strip()
    if not text:
        if required:
            raise ValueError(f"{path}: row {line}: field {field!r} is empty")
        return None
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{path}: row {line}: field {field!r} = {text!r} is not a "
                         "number") from None
    if not math.isfinite(value) or (lo is not None and (value <= lo if lo_open else value < lo)):
        bracket = "(" if lo_open else "["
        raise ValueError(f"{path}: row {line}: field {field!r} = {text!r} is outside the valid "
                         f"range {bracket}{lo:g}, inf)")
    return value


def _observation_row(row, line, path, catalogue):
    codes = []
    for stage in (1, 2, 3):
        code = (row.get(f"stage{stage}") or "").strip().upper()
        valid = [m.code for m in catalogue.stage(stage)]
        if code not in valid:
            raise ValueError(f"{path}: row {line}: field 'stage{stage}' = {code!r} is not a "
                             f"stage-{stage} motor; valid codes: {', '.join(valid)}")
        codes.append(code)
    c1 = _number(row, "coast1_s", line, path, lo=0.0)
    c2 = _number(row, "coast2_s", line, path, lo=0.0)
    t = _number(row, "t_s", line, path, lo=0.0)
    measured, sigma = {}, {}
    for q in OBSERVABLES:
        value = _number(row, q, line, path, required=False)
        if value is None:
            continue
        measured[q] = value
        s = _number(row, f"sigma_{q}", line, path, lo=0.0, lo_open=True, required=False)
        if s is not None:
            sigma[q] = s
    if not measured:
        raise ValueError(f"{path}: row {line}: no measurement; give any of "
                         f"{', '.join(OBSERVABLES)}")
    design = Design.from_catalogue(codes, c1, c2, catalogue)
    return design, t, measured, sigma, f"{'+'.join(codes)}, coasts {c1:g} / {c2:g} s"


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
