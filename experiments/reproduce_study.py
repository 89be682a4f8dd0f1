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

# Before any array is made: one XLA host device per core (unless XLA_FLAGS is set).
aj.use_all_cores()

# The study's printed values, as restored in SPEC §6 and §8 (Table 6).
STUDY_ROWS_6 = {  # case: (r, V, gamma_deg, h, a, e, rp, ra)
    "1D+2B+3C, no coast": (7068.65, 3.27162, -8.7, 22860.59, 3904.92, 0.815, 722.37, 7087.48),
    "1D+2B+3C, coast 214 s": (6457.17, 6.71858, -7.1, 43050.3, 5089.36, 0.2940, 3593.32,
                              6585.4),
}
TABLE6 = [  # coast, r, V, gamma_deg, h, a, e, rp, ra
    (0, 7068.65, 3.27162, -8.7, 22860.59, 3904.92, 0.815, 722.37, 7087.48),
    (10, 8116.16, 4.74713, 26.9, 34345.3, 5266.34, 0.6619, 1780.746, 8751.93),
    (30, 8054.67, 5.03499, 26.1, 36425.83, 5414.11, 0.6206, 2053.99, 8774.22),
    (50, 7885.11, 5.1568, 22.9, 37459.34, 5349.13, 0.5847, 2221.43, 8476.83),
    (80, 7623.65, 5.37042, 17.8, 38976.27, 5263.58, 0.5253, 2498.68, 8028.48),
    (110, 7355.62, 5.62449, 12.5, 40386.7, 5193.84, 0.4606, 2801.64, 7586.04),
    (150, 6995.39, 6.0181, 5.1, 41930.21, 5127.14, 0.3738, 3210.68, 7043.59),
    (200, 6566.79, 6.56428, -4.4, 42978.21, 5090.1, 0.2993, 3566.48, 6613.72),
    (205, 6526.94, 6.61972, -5.4, 43016.41, 5089.43, 0.2964, 3580.86, 6598),
    (210, 6487.86, 6.67496, -6.3, 43041.72, 5089.34, 0.2946, 3590.18, 6588.49),
    (211, 6480.14, 6.68598, -6.5, 43045.22, 5089.39, 0.2943, 3591.43, 6587.35),
    (212, 6472.45, 6.69698, -6.7, 43048.22, 5089.46, 0.2942, 3592.46, 6586.46),
    (213, 6464.8, 6.70797, -6.9, 43050.69, 5089.56, 0.294, 3593.29, 6585.83),
    (214, 6457.17, 6.71858, -7.1, 43050.3, 5089.36, 0.294, 3593.32, 6585.4),
    (215, 6449.59, 6.71828, -7.3, 42979.59, 5079.68, 0.2961, 3575.61, 6583.75),
    (220, 6414.74, 4.67776, -8.7, 29658.44, 3892.77, 0.6581, 1330.9, 6454.64),
    (230, 6393.66, 0.24777, -54.5, 919.6, 3198.4, 0.9997, 1.06, 6395.74),
    (250, 6382.42, 0.14, -89.8, 2.22, 3191.49, 1, 6.18e-6, 6382.98),
]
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
    # The report last: its presence means the run is complete.
    out.write_text("report.md", "\n".join(report) + "\n")
    print(f"wrote {args.out}/report.md, table6.csv and figures")
    return 0


if __name__ == "__main__":
    sys.exit(aj.run_script(main))
