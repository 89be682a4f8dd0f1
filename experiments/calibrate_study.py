"""Calibrate the model's uncertain parameters to the study's printed Table 6 (docs/model.md,
"Calibration"): can any parameter set inside physical bounds reproduce the rows, and which?

The data: for 1D+2B+3C and each of the 18 coasts of Table 6, r, V and γ at t_final = 555 s as
restored, with σ = half a unit of each value's last printed digit. Two fits:

    restoration  the parameters the study left uncertain or unstated: reference area, launch
                 speed, stage 1's mass flow (the 380.228 / 308.228 kg/s reading), atmosphere
                 density and scale height;
    all          those and the launch angle, every stage's Isp and mass-flow factor: what the
                 data can identify at all.

    python experiments/calibrate_study.py --out results/calibration

Writes fit.json (both fits), report.md (the verdict, row by row), fig_rp_ra.png (rp and ra
against coast: study, default model, calibrated) and fig_residuals.png, report.md last.
"""

import sys
import time

import numpy as np

import ascent_jax as aj
import ascent_jax.plotting as figs
from ascent_jax.calibration import fitted_flights
from ascent_jax.cli import ScriptParser, run_script
from ascent_jax.io import provenance

# Before any array is made: one XLA host device per core (unless XLA_FLAGS is set).
aj.use_all_cores()

FITS = {
    "restoration": ("reference_area_m2", "v0_kms", "mdot_scale1", "density_scale",
                    "scale_height_km"),
    "all": ("reference_area_m2", "v0_kms", "mdot_scale1", "density_scale", "scale_height_km",
            "gamma0_deg", "isp_scale1", "isp_scale2", "isp_scale3", "mdot_scale2",
            "mdot_scale3"),
}
QUANTITIES = ("r_km", "V_kms", "gamma_deg")
MAX_STEPS = 2000


def parse_args(argv=None):
    p = ScriptParser(description=__doc__)
    p.add_argument("--out", default="results/calibration", help="output folder")
    p.add_argument("--max-steps", type=int, default=MAX_STEPS,
                   help=f"Levenberg-Marquardt step limit of each fit (default {MAX_STEPS}); a "
                        "fit that reaches it is reported as not converged")
    args = p.parse_args(argv)
    if args.max_steps < 1:
        p.error(f"--max-steps = {args.max_steps} is outside the valid range: an integer >= 1")
    return args


def study_observations(catalogue=None):
    """Table 6 as observations: r, V, γ at 555 s per coast, σ from the printed digits."""
    rows = []
    for row in aj.study_table6():
        design = aj.Design.from_catalogue(aj.STUDY_PICKS, row.coast_s, 0.0, catalogue)
        measured = {q: row.values[q] for q in QUANTITIES}
        sigma = {q: aj.printed_sigma(row.printed[q]) for q in QUANTITIES}
        rows.append((design, 555.0, measured, sigma, f"coast {row.coast_s:g} s"))
    return aj.Observations.from_rows(rows)


def main(argv=None) -> int:
    args = parse_args(argv)
    with aj.io.OutputFolder(args.out, result="report.md") as out:
        return _run(args, out)


def _orbit(flights):
    f = flights.final
    o = aj.orbital_elements(f.r_km, f.V_kms, f.gamma_rad)
    return np.asarray(o.rp_km), np.asarray(o.ra_km)


def _worst_row(res, obs, k):
    """(label, value) of the row with the largest |physical residual| in quantity k."""
    col = np.abs(res.residuals_physical[:, k])
    i = int(np.nanargmax(col))
    return obs.labels[int(obs.flight[i])], float(res.residuals_physical[i, k])


def _verdict(res, obs):
    within = np.nanmax(np.abs(res.residuals)) <= 1.0
    med = {q: float(np.nanmedian(np.abs(res.residuals_physical[:, k + 1])))
           for k, q in enumerate(QUANTITIES)}
    worst = {q: float(np.nanmax(np.abs(res.residuals_physical[:, k + 1])))
             for k, q in enumerate(QUANTITIES)}
    converged = res.status != aj.FitStatus.NOT_CONVERGED
    if within and converged:
        text = "reproduced within the printed digits"
    elif within:
        text = (f"within the printed digits, though the fit stopped at its step limit "
                f"({res.iterations} steps) before converging")
    else:
        which = ("the best fit inside the bounds" if converged else
                 f"the fit, which stopped at its step limit ({res.iterations} of "
                 f"{res.max_steps} steps) before converging,")
        text = (f"not reproduced within the printed digits: {which} leaves median "
                f"|residuals| of {med['r_km']:.2f} km in r, {med['V_kms']:.4f} km/s in V and "
                f"{med['gamma_deg']:.2f}° in γ (worst {worst['r_km']:.1f} km, "
                f"{worst['V_kms']:.3f} km/s, {worst['gamma_deg']:.2f}°), against printed "
                "precisions of 0.005 km, 5e-6 km/s and 0.05°")
    return within, med, worst, text


def _status_line(res):
    """The status, every condition that holds, and the steps against the limit."""
    also = [str(c) for c in res.conditions[1:]]
    conv = ("converged in" if res.status != aj.FitStatus.NOT_CONVERGED
            else "did **not** converge: stopped at its step limit after")
    return (f"Status: **{res.status}**" + (f" (also {', '.join(also)})" if also else "")
            + f"; the solver {conv} {res.iterations} steps (limit {res.max_steps}); χ² = "
            f"{res.chi2:.4g} for {res.dof} degrees of freedom (χ²/dof = "
            f"{res.chi2_per_dof:.3g}).")


def _report(results, obs, defaults):
    lines = ["# Calibration of the model to the study's Table 6", "",
             "Data: the study's Table 6 for 1D+2B+3C (docs/model.md, \"The study and its "
             "restoration\"), r, V and γ at t_final = 555 s for each of 18 coasts, as "
             "restored; σ is half a unit of each value's last printed digit. Method: "
             "weighted least squares by Levenberg–Marquardt with a forward-mode Jacobian "
             "through the simulator, every parameter inside its physical bounds "
             "(docs/model.md, \"Calibration\").", ""]
    for name, res in results.items():
        within, med, worst, text = _verdict(res, obs)
        lines += [f"## Fit \"{name}\": {', '.join(res.free)}", "",
                  _status_line(res), "",
                  f"Verdict: **{text}**.", "",
                  "| parameter | default | fitted | 1σ | bounds | identified |",
                  "|---|---|---|---|---|---|"]
        for p in res.free:
            spec = aj.CALIBRATION_PARAMETERS[p]
            ident = ("no (with " + ", ".join(q for q in res.unidentifiable if q != p) + ")"
                     if p in res.unidentifiable else
                     "at a bound" if p in res.at_bound else "yes")
            lo, hi = spec.bounds
            lines.append(f"| {p} | {defaults[name][p]:.6g} | {res.parameters[p]:.6g} | "
                         f"{res.sigma[p]:.3g} | {lo:g} .. {hi:g} | {ident} |")
        lines += ["", "| coast (s) | r study | r resid. default | r resid. fitted | V resid. "
                  "default | V resid. fitted | γ resid. default | γ resid. fitted |",
                  "|---|---|---|---|---|---|---|---|"]
        for i in range(obs.n):
            d = res.start_residuals[i] * obs.sigma[i]
            f = res.residuals_physical[i]
            lines.append(f"| {obs.labels[i].split()[1]} | {obs.values[i, 1]:.2f} | "
                         f"{d[1]:+.2f} km | {f[1]:+.3f} km | {d[2]:+.4f} | {f[2]:+.5f} | "
                         f"{d[3]:+.2f}° | {f[3]:+.3f}° |")
        lines.append("")
    lines += ["## What the fits say", ""]
    cat = aj.load_catalogue()
    for name, res in results.items():
        for p in res.at_bound:
            spec = aj.CALIBRATION_PARAMETERS[p]
            lo, hi = spec.bounds
            side = "below" if res.parameters[p] - lo < hi - res.parameters[p] else "above"
            edge = lo if side == "below" else hi
            lines.append(f"- Fit \"{name}\": {p} sits on its bound {edge:g}; the data pull it "
                         f"{side} its physical range.")
        if res.unidentifiable:
            why = (" (drag depends on the product ρ S C_D)" if set(res.unidentifiable) <= {
                "density_scale", "reference_area_m2", "drag_coefficient"} else "")
            lines.append(f"- Fit \"{name}\": {', '.join(res.unidentifiable)} move the rows "
                         f"only together{why}: the data fix a combination of them, not each "
                         "one, and their errors are reported as infinite.")
    full = results["all"]
    lines += ["", "Motor values implied by fit \"all\" (catalogue value × fitted factor), "
              "beside the printed digits' other readings:", "",
              "| stage | motor | quantity | catalogue | fitted | other readings |",
              "|---|---|---|---|---|---|"]
    for stage, code in enumerate(aj.STUDY_PICKS, start=1):
        m = cat[code]
        for q, base, alts in (("Isp (s)", m.isp_s, m.isp_alternatives),
                              ("ṁ (kg/s)", m.mdot_kgs, m.mdot_alternatives)):
            key = f"{'isp' if q.startswith('Isp') else 'mdot'}_scale{stage}"
            if key in full.parameters:
                fitted = base * full.parameters[key]
                lines.append(f"| {stage} | {code} | {q} | {base:g} | {fitted:.4g} | "
                             f"{', '.join(f'{a:g}' for a in alts) or '—'} |")
    sigmas = np.abs(full.residuals[:, 1:])
    (r_row, r_val), (g_row, g_val) = _worst_row(full, obs, 1), _worst_row(full, obs, 3)
    converged = full.status != aj.FitStatus.NOT_CONVERGED
    lead = ("No parameter set inside the physical bounds reproduces the rows to their printed "
            "digits: what remains after the fullest fit" if converged else
            f"The fullest fit stopped at its step limit ({full.iterations} steps) before "
            "converging, so this is what remains where it stopped, not a proven best: it")
    lines += ["", "## What it would take", "",
              f"{lead} is {np.nanmin(sigmas):,.0f} to {np.nanmax(sigmas):,.0f} σ (median "
              f"{np.nanmedian(sigmas):,.0f} σ); the largest r residual is {r_val:+.2f} km at "
              f"{r_row}, the largest γ residual {g_val:+.2f}° at {g_row}. A constant-thrust, "
              "zero-lift point mass with these equations cannot bend its trajectory the way "
              "the study's did: reproducing the rows would take a different model (the "
              "study's own simulation rather than its printed equations), not different "
              "parameter values, which is also what the independent restoration concluded "
              "(docs/model.md, \"The study and its restoration\").", ""]
    return "\n".join(lines)


def _run(args, out) -> int:
    t0 = time.perf_counter()
    cfg = args.config
    obs = study_observations(cfg.catalogue)
    results, defaults = {}, {}
    for name, free in FITS.items():
        t = time.perf_counter()
        print(f"fitting {name!r} ({len(free)} parameters, at most {args.max_steps} steps; "
              "compiling, then fitting: a minute or more) ...", flush=True)
        res = aj.calibrate(obs, free, max_steps=args.max_steps, vehicle=cfg.vehicle,
                           scenario=cfg.scenario)
        results[name] = res
        defaults[name] = res.start
        also = "".join(f", {c}" for c in res.conditions[1:])
        print(f"fit {name!r}: {res.status}{also}; {res.iterations} of at most "
              f"{res.max_steps} steps, chi2 {res.chi2:.4g} (chi2/dof {res.chi2_per_dof:.3g}), "
              f"{time.perf_counter() - t:.1f} s")
        print(f"  {_verdict(res, obs)[3]}")
    print("flying the fitted flights and drawing the figures ...", flush=True)
    coasts = np.array([r.coast_s for r in aj.study_table6()])
    study = np.array([[r.values["rp_km"], r.values["ra_km"]] for r in aj.study_table6()])
    curves = {"study (Table 6)": (study[:, 0], study[:, 1])}
    model = dict(vehicle=cfg.vehicle, scenario=cfg.scenario, n_save=2)
    curves["default model"] = _orbit(fitted_flights(obs, results["all"], start=True, **model))
    for name, res in results.items():
        curves[f"calibrated ({name})"] = _orbit(fitted_flights(obs, res, **model))
    with out.open("fig_rp_ra.png") as fh:
        figs.plot_apsides_against_coast(coasts, curves, fh)
    with out.open("fig_residuals.png") as fh:
        figs.plot_calibration_residuals(results["all"], obs, fh,
                                        title="Table 6, fit \"all\"")
    record = {name: dict(res.record(), verdict=_verdict(res, obs)[3],
                         within_printed_digits=bool(_verdict(res, obs)[0]),
                         residuals_km_kms_deg=[dict(zip(QUANTITIES, map(float, r[1:]),
                                                        strict=True))
                                               for r in res.residuals_physical])
              for name, res in results.items()}
    out.write_json("fit.json", dict(record, data="the study's Table 6 (docs/model.md)",
                                    provenance=provenance(cfg.catalogue),
                                    config=cfg.record(), wall_s=time.perf_counter() - t0))
    out.write_text("report.md", _report(results, obs, defaults))
    print(f"wrote {args.out}/report.md, fit.json and figures in "
          f"{time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
