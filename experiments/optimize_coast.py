"""The main job: tune Isp, ṁ and coasts by gradients through the simulator toward the target
orbit, 100 × 200 km (docs/model.md, "Target orbit" and "Design").

Studies:
    a  coasts only, motors fixed at the catalogue pick 1D+2B+3C;
    b  the full continuous design (Isp, ṁ, coasts) from 1D+2B+3C;
    c  the same from the best catalogue combination of a coarse sweep (ascent_jax.sweep, scored
       by the design objective).

Each optimised design is re-flown by the plain simulator (`fly`, rtol = atol = 1e-12) and
judged by the reach criterion: status ok, |ra − 6578.14 km| ≤ 1 km and rp ≥ 6477 km. Each
study says why it reached the orbit or not from its Δv budget, and a continuous design names
the nearest catalogue motor of each stage. result.json holds the target, the criterion and the
provenance (package version, catalogue digest, tolerances, time) beside the studies.

    python experiments/optimize_coast.py                 # studies a, b (about 30 s the first time
                                                         # on 2 cores, 9-11 s once cached)
    python experiments/optimize_coast.py --studies a,b,c --out results/optimize_coast
"""

import sys
import time

import jax.numpy as jnp
import numpy as np

import ascent_jax as aj
from ascent_jax import (
    METHODS,
    Design,
    Status,
    apsis_residual_km,
    delta_v_budget,
    design_bounds,
    fly,
    optimize_design,
    status_name,
    sweep,
)
from ascent_jax.cli import ScriptParser, run_script
from ascent_jax.io import OutputFolder, provenance
from ascent_jax.plotting import (
    plot_altitude_downrange,
    plot_objective_history,
    plot_thrust_time,
)

# Before any array is made: one XLA host device per core (unless XLA_FLAGS is set).
aj.use_all_cores()

N_SAVE = 121
# Each optimised design is judged by a plain re-flight at this tolerance.
CONFIRM_RTOL = 1e-12
# optimize_design's default tolerance for the flights inside the optimiser.
OPTIMISER_RTOL = 1e-10


def parse_args(argv=None):
    p = ScriptParser(description=__doc__)
    p.add_argument("--studies", default="a,b",
                   help="comma-separated studies among a, b, c (default: a,b)")
    p.add_argument("--out", default="results/optimize_coast",
                   help="output directory for result.json and figures "
                        "(default: results/optimize_coast)")
    p.add_argument("--method", default="lbfgs", choices=METHODS,
                   help="optax method (default: lbfgs, optax L-BFGS with zoom line search)")
    p.add_argument("--max-iter", type=int, default=300,
                   help="optimiser steps per study (default: 300)")
    p.add_argument("--learning-rate", type=float, default=0.02,
                   help="peak Adam step in unit-box coordinates (default: 0.02; adam only)")
    p.add_argument("--tol-km", type=float, default=0.05,
                   help="early stop at apsis residual |ρ| ≤ tol (km, default: 0.05)")
    p.add_argument("--coast1-start", type=float, default=270.0,
                   help="study (a)'s starting t_c1, s (default 270: the best-rp coast of the "
                        "1-D coast sweep, docs/model.md, \"Selection and coast sweep\")")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    args = p.parse_args(argv)
    studies = [s.strip() for s in args.studies.split(",") if s.strip()]
    bad = [s for s in studies if s not in ("a", "b", "c")]
    if bad or not studies:
        p.error(f"--studies = {args.studies!r}: valid studies are a, b, c")
    if args.max_iter < 0:
        p.error(f"--max-iter = {args.max_iter} is outside the valid range [0, inf)")
    args.studies = studies
    return args


def best_catalogue_combination(vehicle, scenario, catalogue, target):
    """The catalogue motors and coasts closest to the target by |ρ| over a coarse grid."""
    coast1 = np.arange(0.0, 301.0, 30.0)
    coast2 = np.arange(0.0, 301.0, 60.0)
    t0 = time.perf_counter()
    res = sweep(coast1, coast2, vehicle=vehicle, scenario=scenario, catalogue=catalogue)
    fin = res.final
    rho = np.asarray(apsis_residual_km(jnp.asarray(fin.r_km), jnp.asarray(fin.V_kms),
                                       jnp.asarray(fin.gamma_rad), target))
    score = np.where(np.asarray(res.status) == Status.OK, np.linalg.norm(rho, axis=-1), np.inf)
    k = int(np.argmin(score))
    codes = (str(res.stage1[k]), str(res.stage2[k]), str(res.stage3[k]))
    c1, c2 = float(res.coast1_s[k]), float(res.coast2_s[k])
    source = "ascent_jax.sweep"
    n = len(res)
    return dict(codes=codes, coast1_s=c1, coast2_s=c2, distance_km=float(score[k]),
                source=source, flights=n, wall_s=time.perf_counter() - t0)


def study_record(res, budget, target, extra=None):
    d, o = res.design, res.flight.orbit
    rec = dict(
        isp_s=np.asarray(d.isp_s).tolist(),
        mdot_kgs=np.asarray(d.mdot_kgs).tolist(),
        coast1_s=float(d.coast_s[0]),
        coast2_s=float(d.coast_s[1]),
        rp_km=float(o.rp_km),
        ra_km=float(o.ra_km),
        a_km=float(o.a_km),
        e=float(o.e),
        reached=bool(res.reached),
        iterations=int(res.iterations),
        compile_s=float(res.compile_s),
        run_s=float(res.run_s),
        wall_s=float(res.wall_s),
        status=status_name(res.flight.status),
        ra_error_km=float(o.ra_km) - float(target.ra_km),
        rp_error_km=float(o.rp_km) - float(target.rp_km),
        final_residual_km=float(res.distance_history[-1]),
        stop=res.stop,
        method=res.method,
        last_burnout_s=float(res.flight.phase_end_t_s[aj.BURN_PHASES[-1]]),
        delta_v_budget=budget,
    )
    rec.update(extra or {})
    return rec


def budget_sentence(budget, reached) -> str:
    """Why a study reached the target orbit or not, from its Δv budget (km/s)."""
    net = budget["ideal_kms"] - budget["gravity_loss_kms"] - budget["drag_loss_kms"]
    need = budget["min_required_kms"]
    parts = (f"{net:.2f} km/s net ({budget['ideal_kms']:.2f} ideal − "
             f"{budget['gravity_loss_kms']:.2f} gravity − {budget['drag_loss_kms']:.2f} drag)")
    if reached:
        return f"Reached: the burns give {parts}, {net - need:.2f} km/s above the {need:.3f} " \
               "km/s that the target orbit's energy needs."
    if net < need:
        return f"Not reached: the burns give {parts}, short of the " \
               f"{need:.3f} km/s that the target orbit's energy needs."
    return f"Not reached, though the burns give {parts}, above the {need:.3f} km/s the " \
           "target's energy needs: the energy is there but the optimiser did not shape it " \
           "into the target orbit."


def nearest_motors(design, catalogue) -> list[dict]:
    """Per stage, the catalogue motor nearest a continuous design and the distance to it."""
    rows = []
    for n in range(3):
        isp, mdot = float(design.isp_s[n]), float(design.mdot_kgs[n])
        motor, d_isp, d_mdot = catalogue.nearest(n + 1, isp, mdot)
        rows.append(dict(stage=n + 1, code=motor.code, isp_s=motor.isp_s,
                         mdot_kgs=motor.mdot_kgs, isp_difference_s=d_isp,
                         mdot_difference_kgs=d_mdot))
    return rows


def plan_studies(args, cfg) -> dict:
    pick = Design.from_catalogue(aj.STUDY_PICKS, catalogue=cfg.catalogue)
    plans = {}
    if "a" in args.studies:
        plans["a"] = dict(start=Design(pick.isp_s, pick.mdot_kgs, [args.coast1_start, 0.0]),
                          free="coast", label="a: coasts only, 1D+2B+3C", codes=aj.STUDY_PICKS)
    if "b" in args.studies:
        plans["b"] = dict(start=pick, free="all", label="b: full design from 1D+2B+3C",
                          codes=aj.STUDY_PICKS)
    if "c" in args.studies:
        best = best_catalogue_combination(cfg.vehicle, cfg.scenario, cfg.catalogue, cfg.target)
        print(f"best catalogue combination ({best['source']}, {best['flights']} flights, "
              f"{best['wall_s']:.1f} s): {'+'.join(best['codes'])}, t_c = "
              f"({best['coast1_s']:g}, {best['coast2_s']:g}) s, |ρ| = {best['distance_km']:.1f} km")
        plans["c"] = dict(start=Design.from_catalogue(best["codes"], best["coast1_s"],
                                                      best["coast2_s"], cfg.catalogue),
                          free="all", label=f"c: full design from {'+'.join(best['codes'])}",
                          codes=best["codes"], sweep=best)
    return plans


def run_study(plan, common, dense, cfg):
    """Optimise one study, re-fly its start and its result densely; its result record."""
    res = optimize_design(plan["start"], free=plan["free"], desc=plan["desc"], **common)
    fl_opt, fl_start = dense(res.design), dense(res.start)
    budget = delta_v_budget(fl_opt, res.design, cfg.vehicle, cfg.scenario, cfg.target)
    extra = dict(label=plan["label"], motors=list(plan["codes"]),
                 verdict=budget_sentence(budget, bool(res.reached)),
                 start=dict(isp_s=np.asarray(res.start.isp_s).tolist(),
                            mdot_kgs=np.asarray(res.start.mdot_kgs).tolist(),
                            coast_s=np.asarray(res.start.coast_s).tolist(),
                            rp_km=float(fl_start.orbit.rp_km),
                            ra_km=float(fl_start.orbit.ra_km)))
    if plan["free"] != "coast":
        extra["nearest_catalogue_motors"] = nearest_motors(res.design, cfg.catalogue)
    if "sweep" in plan:
        extra["sweep"] = {k: (list(v) if isinstance(v, tuple) else v)
                          for k, v in plan["sweep"].items()}
    return res, study_record(res, budget, cfg.target, extra), (fl_start, fl_opt)


def write_figures(out, plans, results, flights):
    for key, (fl_start, fl_opt) in flights.items():
        codes = "+".join(plans[key]["codes"])
        pair = {f"catalogue {codes} (start)": fl_start, "optimised": fl_opt}
        with out.open(f"study_{key}_altitude.png") as fh:
            plot_altitude_downrange(pair, fh,
                                    title=f"study {plans[key]['label']}: altitude vs downrange")
        with out.open(f"study_{key}_thrust.png") as fh:
            plot_thrust_time(pair, fh, title=f"study {plans[key]['label']}: thrust vs time")
    with out.open("objective_history.png") as fh:
        plot_objective_history({plans[k]["label"]: r.distance_history
                                for k, r in results.items()}, fh)


def print_summary(records, target, path, wall_s):
    print(f"\ntarget orbit rp {float(target.rp_km):.2f} km, ra {float(target.ra_km):.2f} km; "
          f"reached when the status is ok, |ra − {float(target.ra_km):.2f}| ≤ "
          f"{float(target.ra_tol_km):g} km and rp ≥ {float(target.rp_min_km):g} km (docs/model.md, "
          "\"Target orbit\")")
    print(f"\n{'study':<6}{'Isp (s)':<22}{'mdot (kg/s)':<24}{'t_c1,t_c2 (s)':<16}"
          f"{'rp (km)':>10}{'ra (km)':>10}{'|ρ| km':>9}{'reached':>9}{'iter':>6}"
          f"{'compile s':>11}{'run s':>7}{'wall s':>8}")
    for key, rec in records.items():
        isp = ",".join(f"{v:.1f}" for v in rec["isp_s"])
        mdot = ",".join(f"{v:.1f}" for v in rec["mdot_kgs"])
        tc = f"{rec['coast1_s']:.1f},{rec['coast2_s']:.1f}"
        print(f"{key:<6}{isp:<22}{mdot:<24}{tc:<16}{rec['rp_km']:>10.2f}{rec['ra_km']:>10.2f}"
              f"{rec['final_residual_km']:>9.3g}{str(rec['reached']):>9}{rec['iterations']:>6}"
              f"{rec['compile_s']:>11.1f}{rec['run_s']:>7.1f}{rec['wall_s']:>8.1f}")
        print(f"      {rec['verdict']} Status {rec['status']}, stop {rec['stop']}.")
        for m in rec.get("nearest_catalogue_motors", []):
            print(f"      stage {m['stage']}: nearest catalogue motor {m['code']} (Isp "
                  f"{m['isp_s']:g} s, ṁ {m['mdot_kgs']:g} kg/s); design − motor: "
                  f"{m['isp_difference_s']:+.1f} s, {m['mdot_difference_kgs']:+.1f} kg/s")
    print("compile s: the optimiser made ready (traced and compiled, or loaded from the cache); "
          "run s: its steps; wall s: the study's whole call, with the confirming re-flight")
    print(f"\nwrote {path} and figures; total wall {wall_s:.1f} s")


def main(argv=None) -> int:
    args = parse_args(argv)
    # Checked before any work, held for the run: a second run into the folder refuses.
    with OutputFolder(args.out, result="result.json") as out:
        return _run(args, out)


def _run(args, out) -> int:
    t_start = time.perf_counter()
    cfg = args.config
    def dense(d):
        # `fly` itself: its traced flight is kept in the cache, so a warm run skips the trace.
        return fly(d, cfg.vehicle, cfg.scenario, rtol=CONFIRM_RTOL, atol=CONFIRM_RTOL,
                   n_save=N_SAVE)

    common = dict(bounds=design_bounds(cfg.catalogue, scenario=cfg.scenario),
                  vehicle=cfg.vehicle, scenario=cfg.scenario, target=cfg.target,
                  method=args.method, max_iter=args.max_iter,
                  learning_rate=args.learning_rate, tol_km=args.tol_km,
                  progress=not args.no_progress)
    plans = plan_studies(args, cfg)
    results, records, flights = {}, {}, {}
    for key, plan in plans.items():
        results[key], records[key], flights[key] = run_study(
            dict(plan, desc=f"study {key}"), common, dense, cfg)
    write_figures(out, plans, results, flights)
    document = dict(
        target=dict(rp_km=float(cfg.target.rp_km), ra_km=float(cfg.target.ra_km)),
        criterion=dict(ra_tol_km=float(cfg.target.ra_tol_km),
                       rp_min_km=float(cfg.target.rp_min_km),
                       status="ok", model="docs/model.md, \"Target orbit\""),
        provenance=provenance(cfg.catalogue, rtol=CONFIRM_RTOL, optimiser_rtol=OPTIMISER_RTOL),
        config=cfg.record(), studies=records)
    # The result file last: its presence means the run is complete.
    path = out.write_json("result.json", document)
    print_summary(records, cfg.target, path, time.perf_counter() - t_start)
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
