"""Reproduce the study's selection and coast sweep (SPEC §6, §8, §8a) over the public API.

    python experiments/reproduce_study.py --out DIR [--reference REF.csv]

REF.csv (optional): the reference trajectory, columns downrange_km, altitude_km (e.g. from the
2PBVP). Without it the stage-by-stage selection is not run and the study's picks are used.
"""

import argparse
import csv
import sys

import jax
import numpy as np
from scipy.optimize import minimize_scalar

import ascent_jax as aj
import ascent_jax.plotting as figs
from ascent_jax import STUDY_PICKS, select_motors, sweep
from ascent_jax._study import table6_array

# Before any array is made: one XLA host device per core (unless XLA_FLAGS is set).
aj.use_all_cores()

# The study's Table 6, as restored (ascent_jax/data/study_table6.csv): coast, then COLS.
TABLE6 = [tuple(row) for row in table6_array()]
COLS = ("r_km", "V_kms", "gamma_deg", "h_km2s", "a_km", "e", "rp_km", "ra_km")


def row_of(res, i):
    f, o = res.final, res.orbit
    return (float(f.r_km[i]), float(f.v_kms[i]), float(np.rad2deg(f.gamma_rad[i])),
            float(o.h_km2s[i]), float(o.a_km[i]), float(o.e[i]), float(o.rp_km[i]),
            float(o.ra_km[i]))


def dense(codes, coast1=0.0, n_save=80):
    f = aj.fly(aj.Design.from_catalogue(codes, coast1), aj.Vehicle.from_shares(warn=False),
               n_save=n_save)
    tr = f.trajectory.flat()
    return f, tr


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", required=True)
    ap.add_argument("--reference", default=None, help="CSV with downrange_km, altitude_km")
    args = ap.parse_args(argv)
    # Checked before any work, held for the run: a second run into the folder refuses.
    with aj.OutputFolder(args.out) as out:
        return _run(args, out)


def _read_reference(path):
    try:
        with open(path, encoding="utf-8-sig", newline="") as fh:
            rows = list(csv.DictReader(fh))
        return (np.array([float(r["downrange_km"]) for r in rows]),
                np.array([float(r["altitude_km"]) for r in rows]))
    except OSError as err:
        raise ValueError(f"--reference = {path!r} cannot be read: {err.strerror}") from None
    except (KeyError, ValueError, TypeError, UnicodeDecodeError):
        raise ValueError(f"--reference = {path!r} is not a CSV with numeric downrange_km and "
                         "altitude_km columns (reference_trajectory.py writes one)") from None


def _run(args, out):
    report = ["# Reproduction of the study (ascent_jax)", ""]

    # ---- selection --------------------------------------------------------------------
    picks = STUDY_PICKS
    if args.reference:
        rx, rh = _read_reference(args.reference)
        sel = select_motors(rx, rh)
        picks = sel.picks
        report += ["## Stage-by-stage selection", "", f"Metric: {sel.metric}.", "",
                   f"Stage-by-stage picks: {'+'.join(sel.picks)} (study: 1D+2B+3C). "
                   f"Best of all combinations under the same metric: "
                   f"{'+'.join(sel.best_overall)} (d = {sel.best_overall_distance:.2f} km).",
                   ""]
    else:
        report += ["## Stage-by-stage selection", "",
                   "No reference trajectory was given (write one with "
                   "`python experiments/reference_trajectory.py` and pass its "
                   "reference_trajectory.csv as --reference), so the reference-based selection "
                   "was not run: the study's picks 1D+2B+3C were used for everything below.", ""]

    # ---- candidate figures (Figs 11-16) ----------------------------------------------------
    cat = aj.load_catalogue()
    for stage in (1, 2, 3):
        traj, thrust = {}, {}
        for m in cat.stage(stage):
            codes = list(picks)
            codes[stage - 1] = m.code
            _, tr = dense(tuple(codes))
            traj[m.code] = (np.asarray(tr.state.x_km), np.asarray(tr.state.altitude_km))
            thrust[m.code] = (np.asarray(tr.t_s), np.asarray(tr.thrust_kN))
        with out.open(f"fig{10 + stage}_stage{stage}_traj.png") as fh:
            figs.stage_trajectories(traj, stage, fh, picked=picks[stage - 1])
        with out.open(f"fig{13 + stage}_stage{stage}_thrust.png") as fh:
            figs.thrust_profiles(thrust, stage, fh)

    # ---- coast sweep (Table 6, Fig 19) ------------------------------------------------------
    # The coast sweep and Table 6 are the study's, for its vehicle 1D+2B+3C, whatever the
    # selection above picked.
    res = sweep(coast1_s=np.arange(301.0), stage1=[STUDY_PICKS[0]], stage2=[STUDY_PICKS[1]],
                stage3=[STUDY_PICKS[2]])
    out.write_csv("table6.csv", ("coast_s",) + COLS + ("status",),
                  [(f"{res.coast1_s[i]:g}",) + tuple(f"{v:.8g}" for v in row_of(res, i))
                   + (aj.status_name(res.status[i]),) for i in range(len(res))])
    rp = np.asarray(res.orbit.rp_km)
    ra = np.asarray(res.orbit.ra_km)
    with out.open("fig19_rp_ra_vs_coast.png") as fh:
        figs.perigee_apogee_vs_coast(res.coast1_s, rp, ra, fh,
                                     study=([r[0] for r in TABLE6], [r[7] for r in TABLE6],
                                            [r[8] for r in TABLE6]))
    ok = res.status == aj.Status.OK
    best_i = int(np.argmax(np.where(ok, rp, -np.inf)))
    best_grid = float(res.coast1_s[best_i])
    veh = aj.Vehicle.from_shares(warn=False)
    isp = [cat[p].isp_s for p in STUDY_PICKS]
    mdot = [cat[p].mdot_kgs for p in STUDY_PICKS]
    rp_of = jax.jit(lambda c: aj.fly(
        aj.Design(isp, mdot, jax.numpy.stack([c, jax.numpy.zeros(())])), veh, rtol=1e-11,
        atol=1e-11).orbit.rp_km)
    opt = minimize_scalar(lambda c: -float(rp_of(jax.numpy.asarray(c, dtype=float))),
                          bounds=(max(best_grid - 1.0, 0.0), best_grid + 1.0),
                          method="bounded", options={"xatol": 1e-6})
    best_c, best_rp = float(opt.x), -float(opt.fun)

    # ---- with and without coast (Figs 17, 18, 20, 21) -------------------------------------
    _, tr0 = dense(STUDY_PICKS, 0.0)
    _, trc = dense(STUDY_PICKS, best_c)
    with out.open("fig17_18_traj_coast.png") as fh:
        figs.with_and_without_coast(
            {"no coast": (np.asarray(tr0.state.x_km), np.asarray(tr0.state.altitude_km)),
             f"coast {best_c:.2f} s": (np.asarray(trc.state.x_km),
                                       np.asarray(trc.state.altitude_km))},
            fh, kind="trajectory")
    with out.open("fig20_21_thrust_coast.png") as fh:
        figs.with_and_without_coast(
            {"no coast": (np.asarray(tr0.t_s), np.asarray(tr0.thrust_kN)),
             f"coast {best_c:.2f} s": (np.asarray(trc.t_s), np.asarray(trc.thrust_kN))},
            fh, kind="thrust")

    # ---- report -----------------------------------------------------------------------
    report += [
        "## How far the study can be reproduced", "",
        "SPEC §8a: an independent restoration found that **no physically plausible setting "
        "reproduces the study's Tables 5 and 6 with the equations as printed** (γ comes out "
        "1.0–1.8° below the study's on the drag-free rows). The numbers below therefore differ; "
        "the comparison is of the conclusions. Study values are the printed (restored) ones.", "",
        "## SPEC §6 check rows and Table 6: study vs ascent_jax (SPEC defaults)", "",
        "| coast (s) | quantity | study | ours | residual |", "|---|---|---|---|---|",
    ]
    for row in TABLE6:
        i = res.index(STUDY_PICKS, row[0])
        ours = row_of(res, i)
        for name, s, o in zip(COLS, row[1:], ours, strict=True):
            report.append(f"| {row[0]} | {name} | {s:g} | {o:.6g} | {o - s:+.4g} |")
    i0 = res.index(STUDY_PICKS, 0.0)
    # Overshoot: apogee far above the 200 km target while the perigee is inside the Earth.
    overshoot = (ra[i0] > aj.R_EARTH_KM + 200.0) and (rp[i0] < aj.R_EARTH_KM)
    # An orbit needs a perigee above the atmosphere: the design target's 100 km (SPEC §9).
    n_orbit = int(np.sum(ok & (rp > aj.R_EARTH_KM + 100.0)))
    report += [
        "", "## Conclusions, one by one", "",
        "1. Stage-by-stage picks: study 1D, 2B, 3C; ours: "
        + ("+".join(picks) if args.reference
           else "not re-derived (no reference); the study's picks were used") + ".",
        f"2. Overshoot without coast: study rp = 722 km, ra = 7087 km; ours rp = "
        f"{rp[i0]:.2f} km, ra = {ra[i0]:.2f} km, peak altitude {res.max_alt_km[i0]:.0f} km, "
        f"overshoots (ra above the 200 km target, rp inside the Earth): "
        f"{'yes, the conclusion holds' if overshoot else 'no, the conclusion fails'}.",
        f"3. Best-perigee coast: study 214 s (rp 3593.32 km); ours {best_c:.3f} s "
        f"(grid {best_grid:g} s), rp = {best_rp:.2f} km (SPEC §8a: about 3766 km near 270 s).",
        f"4. No orbit: study none; ours {n_orbit} coast values of 301 give rp > R_E + 100 km "
        f"({'an orbit' if n_orbit else 'no orbit'}).",
    ]
    report += [
        "", "## Calibration", "",
        "Whether any parameter set inside physical bounds reproduces these rows is answered by "
        "a calibration of the uncertain parameters to them: `python "
        "experiments/calibrate_study.py --out results/calibration` writes its verdict, row by "
        "row, to `results/calibration/report.md`.",
    ]
    # The report last: its presence means the run is complete.
    out.write_text("report.md", "\n".join(report) + "\n")
    print(f"wrote {args.out}/report.md, table6.csv and figures")
    return 0


if __name__ == "__main__":
    sys.exit(aj.run_script(main))
