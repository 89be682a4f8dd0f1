"""`python -m ascent_jax calibrate`: fit model parameters to observed trajectory points.

Writes fit.json last (its presence means the run is complete), after the figures.
"""

import json

from ._common import (
    ALL_CORES_HELP,
    CLIError,
    add_config_option,
    add_quiet_option,
    add_site_options,
    apply_site_options,
    compiling,
    load_config_option,
)

JSON_KEYS = ("status", "conditions", "parameters", "sigma", "chi2", "dof", "correlation",
             "iterations", "max_steps")
"""Keys of `calibrate --json`: the status (the worst condition) and every condition that holds
(worst first; empty when converged), the fit, and the solver's steps against its limit."""


def _cmd_calibrate(args) -> int:
    from ..calibration import (
        CALIBRATION_PARAMETERS,
        FitStatus,
        calibrate,
        fitted_flights,
        load_observations,
    )
    from ..io import OutputFolder, json_safe
    from ..plotting import plot_calibration_fit, plot_calibration_residuals

    free = [n for item in args.free for n in item.replace(",", " ").split()]
    bad = [n for n in free if n not in CALIBRATION_PARAMETERS]
    if bad or not free:
        raise CLIError(f"--free = {' '.join(bad) or '(none)'} is not a calibration parameter; "
                       f"valid names: {', '.join(CALIBRATION_PARAMETERS)}")
    if args.max_steps < 1:
        raise CLIError(f"--max-steps = {args.max_steps} is outside the valid range: an integer "
                       ">= 1")
    config = load_config_option(args)
    scenario = apply_site_options(args, config.scenario)
    obs = load_observations(args.observations, config.catalogue)
    with OutputFolder(args.out, result="fit.json") as out:
        with compiling(args, "the calibration fit"):
            res = calibrate(obs, free, vehicle=config.vehicle, scenario=scenario,
                            max_steps=args.max_steps)
        record = dict(res.record(), observations=observation_records(obs, res),
                      observations_file=str(args.observations), config=config.record(),
                      model="docs/model.md")
        kw = dict(vehicle=config.vehicle, scenario=scenario)
        with compiling(args, "the fitted flights of the figures"):
            fitted = fitted_flights(obs, res, **kw)
            start = fitted_flights(obs, res, start=True, **kw)
        with out.open("fit.png") as fh:
            plot_calibration_fit(obs, fitted, start, fh, title=f"calibration of {', '.join(free)}")
        with out.open("residuals.png") as fh:
            plot_calibration_residuals(res, obs, fh, title="residuals")
        path = out.write_json("fit.json", record)
    if args.json:
        print(json.dumps(json_safe({k: record[k] for k in JSON_KEYS}), allow_nan=False))
    else:
        also = [str(c) for c in res.conditions[1:]]
        print(f"calibration: {res.status}" + (f" (also {', '.join(also)})" if also else "")
              + f"; chi2 {res.chi2:.4g} for {res.dof} degrees of freedom"
              f" (chi2/dof {res.chi2_per_dof:.3g}), {res.iterations} of at most "
              f"{res.max_steps} steps")
        if res.status == FitStatus.NOT_CONVERGED:
            print(f"  the fit did not converge: raise --max-steps (now {res.max_steps}) or "
                  "check the observations; the values below are where it stopped")
        for name in free:
            p = CALIBRATION_PARAMETERS[name]
            print(f"  {name:<18} {res.parameters[name]:.6g} ± {res.sigma[name]:.2g} {p.unit}"
                  f"   (bounds {p.bounds[0]:g} .. {p.bounds[1]:g})")
        if res.unidentifiable:
            print(f"  not identifiable (no effect on the data, or only together): "
                  f"{', '.join(res.unidentifiable)}")
        if res.at_bound:
            print(f"  at a bound: {', '.join(res.at_bound)}")
        print(f"wrote {path} and figures")
    return 0


def observation_records(obs, res) -> list:
    """Per observation: its flight and time, and per measured quantity the observed value, σ,
    the fitted model's value and the residual (physical and normalised)."""
    from ..calibration import OBSERVABLES

    out = []
    for i in range(obs.n):
        rec = dict(flight=obs.labels[int(obs.flight[i])], t_s=float(obs.t_s[i]))
        for k, q in enumerate(OBSERVABLES):
            if obs.values[i, k] == obs.values[i, k]:  # measured (not NaN)
                rec[q] = dict(observed=float(obs.values[i, k]), sigma=float(obs.sigma[i, k]),
                              model=float(res.model[i, k]),
                              residual=float(res.residuals_physical[i, k]),
                              normalised=float(res.residuals[i, k]))
        out.append(rec)
    return out


def register(sub) -> None:
    p = sub.add_parser("calibrate", help="fit model parameters to observed trajectory points",
                       description="Weighted least squares (Levenberg-Marquardt, forward-mode "
                                   "Jacobian through the simulator) of the named parameters "
                                   "to observations; see docs/model.md, Calibration.",
                       epilog=ALL_CORES_HELP)
    p.add_argument("--observations", required=True, metavar="FILE.csv",
                   help="CSV: stage1, stage2, stage3, coast1_s, coast2_s, t_s, then any of "
                        "x_km, r_km, V_kms, gamma_deg, each with an optional sigma_<column> "
                        "(defaults: 0.5 km, 0.1 km, 0.001 km/s, 0.05 deg)")
    p.add_argument("--free", nargs="+", required=True, metavar="NAME",
                   help="parameters to fit, e.g. drag_coefficient scale_height_km isp_scale1")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for fit.json, figures")
    p.add_argument("--max-steps", type=int, default=100, metavar="N",
                   help="Levenberg-Marquardt step limit (default 100); a fit that reaches it "
                        "is not_converged")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object: " + ", ".join(JSON_KEYS) + " (status is the "
                        "worst of conditions: not_converged, not_identifiable, at_bound; "
                        "converged when conditions is empty)")
    add_config_option(p, "calibrate uses [vehicle], [scenario] and [steering] (the model the "
                         "parameters start from, the site, a steering program) and [catalogue] "
                         "(the codes of the observation file); [target] and [motors] do not "
                         "apply (the observation file names each flight's motors).")
    add_quiet_option(p)
    add_site_options(p)
    p.set_defaults(func=_cmd_calibrate)
