"""Reproduce the study's motor selection and coast sweep, and judge each of its conclusions.

    python experiments/reproduce_study.py --out DIR [--reference REF.csv]

The selection scores the catalogue motors against a reference trajectory: by default the
2PBVP at the study's tf = 555 s (V0 = 0.01 km/s), solved and flown here; REF.csv (optional)
replaces it: columns downrange_km, altitude_km (`reference_trajectory.py` writes one; the
reference flight's burnout times the report quotes are then those of the reference.json beside
it, the numbers of that run's figure 8).
Writes into DIR: report.md (the study's Table 6 beside ours, a verdict on each conclusion of
the study, the discrepancies examined), table6.csv (every coast 0..300 s), Figs 11-21.
The model is described in docs/model.md ("Selection and coast sweep", "The study and its
restoration").
"""

import csv
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np
from scipy.optimize import minimize_scalar

import ascent_jax as aj
import ascent_jax.plotting as figs
from ascent_jax import STUDY_PICKS, select_motors, sweep
from ascent_jax.cli import ScriptParser, run_script
from ascent_jax.study import table6_array

# Before any array is made: one XLA host device per core (unless XLA_FLAGS is set).
aj.use_all_cores()

# The study's Table 6, as restored (ascent_jax/data/study_table6.csv): coast, then COLS.
TABLE6 = [tuple(row) for row in table6_array()]
COLS = ("r_km", "V_kms", "gamma_deg", "h_km2s", "a_km", "e", "rp_km", "ra_km")
# The study's statements (docs/model.md, "Reference trajectory", "Selection and coast sweep").
STUDY_TF_S, STUDY_GAMMA0_DEG, V0_KMS = 555.0, 70.1, 0.01
STUDY_BEST_COAST_S = 214.0
# Rows where drag does not matter, as the independent restoration chose them.
DRAG_FREE_S = (80.0, 205.0)
# The design target's apsis altitudes, km (docs/model.md, "Target orbit").
TARGET_RP_ALT = float(aj.TARGET.rp_km) - aj.R_EARTH_KM
TARGET_RA_ALT = float(aj.TARGET.ra_km) - aj.R_EARTH_KM
# Verdict rules: a number is matched within 1 %; "near" a coast is within 10 s.
MATCH_REL, NEAR_S = 0.01, 10.0


def row_of(res, i):
    f, o = res.final, res.orbit
    return (float(f.r_km[i]), float(f.V_kms[i]), float(np.rad2deg(f.gamma_rad[i])),
            float(o.h_km2s[i]), float(o.a_km[i]), float(o.e[i]), float(o.rp_km[i]),
            float(o.ra_km[i]))


def dense(codes, coast1=0.0, n_save=80):
    f = aj.fly(aj.Design.from_catalogue(codes, coast1), aj.Vehicle.from_shares(warn=False),
               n_save=n_save)
    tr = f.trajectory.flat()
    return f, tr


def main(argv=None):
    ap = ScriptParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--reference", default=None,
                    help="CSV with downrange_km, altitude_km (default: the 2PBVP at tf = 555 s, "
                         "solved here)")
    args = ap.parse_args(argv)
    if args.config.given:
        # The reproduction compares the study's own model with its printed tables; another
        # vehicle would not be a reproduction. Refused, not ignored.
        ap.error(f"--config = {args.config.path}: this experiment reproduces the study with its "
                 "own model and takes no configuration (use fly, sweep or optimize_coast.py "
                 "for other vehicles)")
    # Checked before any work, held for the run: a second run into the folder refuses.
    with aj.io.OutputFolder(args.out, result="report.md") as out:
        return _run(args, out)


def _read_reference(path):
    try:
        with open(path, encoding="utf-8-sig", newline="") as fh:
            rows = list(csv.DictReader(fh))
        ref = {"x": np.array([float(r["downrange_km"]) for r in rows]),
               "h": np.array([float(r["altitude_km"]) for r in rows])}
    except OSError as err:
        raise ValueError(f"--reference = {path!r} cannot be read: {err.strerror}") from None
    except (KeyError, ValueError, TypeError, UnicodeDecodeError):
        raise ValueError(f"--reference = {path!r} is not a CSV with numeric downrange_km and "
                         "altitude_km columns (reference_trajectory.py writes one)") from None
    burnouts = _reference_burnouts(path)
    if burnouts:
        ref["burnouts"] = burnouts
    ref["source"] = f"`{path}` (given with --reference)"
    return ref


def _reference_burnouts(csv_path):
    """The reference flight's own burnout times, s, from the reference.json that
    `reference_trajectory.py` writes beside its CSV (the numbers of that file and of its figure
    8); None without one. Never estimated from the CSV's samples, which would disagree."""
    path = Path(csv_path).with_name("reference.json")
    try:
        times = json.loads(path.read_text(encoding="utf-8"))["reference_flight"]["burnout_t_s"]
        return [float(b) for b in times if b is not None and np.isfinite(float(b))] or None
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _references(args):
    """The selection's reference, and the 2PBVP facts of the launch-angle discrepancy."""
    sol = aj.solve_reference(STUDY_TF_S, v0_kms=V0_KMS, continuation_from=400.0)
    sol_01 = aj.solve_reference(STUDY_TF_S, v0_kms=0.1, continuation_from=400.0)
    at_study = aj.solve_reference_for_gamma0(STUDY_GAMMA0_DEG, v0_kms=V0_KMS)
    facts = {"gamma0_555": float(sol.gamma0_deg) if sol.ok else float("nan"),
             "gamma0_555_v01": float(sol_01.gamma0_deg) if sol_01.ok else float("nan"),
             "tf_701": float(at_study.tf) if at_study.ok else float("nan"), "ref_701": None}
    if at_study.ok:
        x, h = (np.asarray(a) for a in aj.reference_flight(at_study).altitude_vs_downrange())
        facts["ref_701"] = (x, h)
    if args.reference:
        return _read_reference(args.reference), facts
    if not sol.ok:
        raise RuntimeError(f"the 2PBVP at tf = {STUDY_TF_S:g} s did not converge: {sol.message}")
    flight = aj.reference_flight(sol)
    x, h = (np.asarray(a) for a in flight.altitude_vs_downrange())
    return {"x": x, "h": h, "burnouts": [float(b) for b in np.asarray(flight.burnout_t_s)
                                         if np.isfinite(b)],
            "source": f"the 2PBVP at tf = {STUDY_TF_S:g} s, V0 = {V0_KMS:g} km/s, flown with "
                      "the mean catalogue Isp (as `reference_trajectory.py` writes it)"}, facts


def _candidate_figures(out, cat, sel, ref):
    """Figs 11-16: each stage's candidates, the earlier stages at the picks and the later ones
    at the study's, as the selection scored them."""
    for stage in (1, 2, 3):
        traj, thrust, burnout, notes = {}, {}, {}, {}
        for m in cat.stage(stage):
            codes = list(sel.picks[:stage - 1]) + [m.code] + list(STUDY_PICKS[stage:])
            f, tr = dense(tuple(codes))
            traj[m.code] = (np.asarray(tr.state.x_km), np.asarray(tr.state.altitude_km))
            thrust[m.code] = (np.asarray(tr.t_s), np.asarray(tr.thrust_kN))
            k = 2 * (stage - 1)
            if f.status == aj.Status.OK:
                burnout[m.code] = (float(f.phase_end.x_km[k]),
                                   float(f.phase_end.r_km[k]) - aj.R_EARTH_KM)
            else:
                notes[m.code] = f"{aj.status_name(f.status)} at t = {float(f.t_s):.1f} s"
        with out.open(f"fig{10 + stage}_stage{stage}_traj.png") as fh:
            figs.stage_trajectories(traj, stage, fh, picked=sel.picks[stage - 1],
                                    reference=(ref["x"], ref["h"]),
                                    distances=sel.stage_distances[stage], burnouts=burnout,
                                    notes=notes)
        with out.open(f"fig{13 + stage}_stage{stage}_thrust.png") as fh:
            figs.thrust_profiles(thrust, stage, fh, picked=sel.picks[stage - 1], notes=notes)


def _best_coast(res, cat):
    """The coast of the highest periapsis: the grid's best, refined to 1e-6 s."""
    rp = np.asarray(res.orbit.rp_km)
    ok = res.status == aj.Status.OK
    best_grid = float(res.coast1_s[int(np.argmax(np.where(ok, rp, -np.inf)))])
    veh = aj.Vehicle.from_shares(warn=False)
    isp = [cat[p].isp_s for p in STUDY_PICKS]
    mdot = [cat[p].mdot_kgs for p in STUDY_PICKS]
    rp_of = jax.jit(lambda c: aj.fly(
        aj.Design(isp, mdot, jax.numpy.stack([c, jax.numpy.zeros(())])), veh, rtol=1e-11,
        atol=1e-11).orbit.rp_km)
    opt = minimize_scalar(lambda c: -float(rp_of(jax.numpy.asarray(c, dtype=float))),
                          bounds=(max(best_grid - 1.0, 0.0), best_grid + 1.0),
                          method="bounded", options={"xatol": 1e-6})
    return float(opt.x), -float(opt.fun), best_grid


def _coast_figures(out, res, best_c, best_rp, ref):
    """Figs 17-21: rp and ra against the coast, and the flights with and without it."""
    with out.open("fig19_rp_ra_vs_coast.png") as fh:
        figs.perigee_apogee_vs_coast(
            res.coast1_s, np.asarray(res.orbit.rp_km), np.asarray(res.orbit.ra_km), fh,
            study=([r[0] for r in TABLE6], [r[7] for r in TABLE6], [r[8] for r in TABLE6]),
            best=(best_c, best_rp), study_best=(STUDY_BEST_COAST_S, _study_row(214.0)[7]))
    f0, tr0 = dense(STUDY_PICKS, 0.0)
    fc, trc = dense(STUDY_PICKS, best_c)
    labels = ("no coast", f"coast {best_c:.2f} s (best periapsis)")
    with out.open("fig17_18_traj_coast.png") as fh:
        figs.with_and_without_coast(
            {lab: (np.asarray(tr.state.x_km), np.asarray(tr.state.altitude_km))
             for lab, tr in zip(labels, (tr0, trc), strict=True)},
            fh, kind="trajectory", reference=(ref["x"], ref["h"]))
    with out.open("fig20_21_thrust_coast.png") as fh:
        figs.with_and_without_coast(
            {lab: (np.asarray(tr.t_s), np.asarray(tr.thrust_kN))
             for lab, tr in zip(labels, (tr0, trc), strict=True)}, fh, kind="thrust")
    return f0


def _say(text):
    """What the run is doing now (each step compiles first: tens of seconds on 2 cores)."""
    print(f"{time.perf_counter() - _T0:6.1f} s  {text} ...", flush=True)


_T0 = time.perf_counter()


def _run(args, out):
    _say("solving the 2PBVP references (tf = 555 s at V0 = 0.01 and 0.1 km/s, and the tf of "
         "gamma(0) = 70.1 deg)")
    ref, facts = _references(args)
    cat = aj.load_catalogue()
    _say("selecting the motors stage by stage against the reference")
    sel = select_motors(ref["x"], ref["h"])
    sel_701 = (select_motors(*facts["ref_701"]) if facts["ref_701"] is not None else None)
    _say("flying each stage's candidates for Figs 11-16")
    _candidate_figures(out, cat, sel, ref)

    # The coast sweep and Table 6 are the study's, for its vehicle 1D+2B+3C, whatever the
    # selection above picked.
    _say("sweeping the coast 0..300 s for 1D+2B+3C (Table 6)")
    res = sweep(coast1_s=np.arange(301.0), stage1=[STUDY_PICKS[0]], stage2=[STUDY_PICKS[1]],
                stage3=[STUDY_PICKS[2]])
    out.write_csv("table6.csv", ("coast_s",) + COLS + ("status",),
                  [(f"{res.coast1_s[i]:g}",) + tuple(f"{v:.8g}" for v in row_of(res, i))
                   + (aj.status_name(res.status[i]),) for i in range(len(res))])
    _say("refining the best-periapsis coast and drawing Figs 17-21")
    best_c, best_rp, best_grid = _best_coast(res, cat)
    f0 = _coast_figures(out, res, best_c, best_rp, ref)
    _say("writing the report")
    arc = _stage1_arc(res)

    report = ["# Reproduction of the study (ascent_jax)", ""]
    report += _preamble(res)
    report += _table(res)
    report += _verdicts(res, sel, f0, best_c, best_rp, best_grid)
    report += _discrepancies(res, sel, sel_701, ref, facts, arc, best_c)
    report += _FIGURES
    report += [
        "## Calibration", "",
        "Whether any parameter set inside physical bounds reproduces these rows is answered by "
        "a calibration of the uncertain parameters to them (docs/model.md, \"Calibration\"): "
        "`python experiments/calibrate_study.py --out results/calibration` writes its verdict, "
        "row by row, to [`results/calibration/report.md`](../calibration/report.md) (the link "
        "assumes this report is in `results/study/`).", ""]
    # The report last: its presence means the run is complete.
    out.write_text("report.md", "\n".join(report))
    print(f"wrote {args.out}/report.md, table6.csv and figures in "
          f"{time.perf_counter() - _T0:.1f} s")
    return 0


# ---- report sections ------------------------------------------------------------------------

_FIGURES = [
    "## Figures", "",
    "- `fig11_stage1_traj.png`, `fig12_stage2_traj.png`, `fig13_stage3_traj.png`: altitude "
    "against downrange of each stage's candidates with the reference they are scored against, "
    "their distance d, the burnout from which d is measured, and a zoom on the reference.",
    "- `fig14_stage1_thrust.png`, `fig15_stage2_thrust.png`, `fig16_stage3_thrust.png`: thrust "
    "against time of each candidate, one panel per candidate, zoomed on its burn.",
    "- `fig17_18_traj_coast.png`: altitude against downrange of 1D+2B+3C without a coast and "
    "with the best-periapsis coast, with the reference.",
    "- `fig19_rp_ra_vs_coast.png`: periapsis and apoapsis radius against the coast, ours (lines) "
    "and the study's Table 6 (markers), the best-periapsis coasts, R_E.",
    "- `fig20_21_thrust_coast.png`: thrust against time of the same two flights, one panel per "
    "burn.", ""]

def _study_row(coast):
    return next(r for r in TABLE6 if r[0] == coast)


def _residuals(res):
    """{coast: (study row, our row)} for the study's Table 6 coasts."""
    return {row[0]: (row[1:], row_of(res, res.index(STUDY_PICKS, row[0]))) for row in TABLE6}


def _span(values):
    v = np.asarray(values)
    return f"{v.min():+.1f} to {v.max():+.1f}"


def _preamble(res):
    rs = _residuals(res)
    d = {k: np.array([o[i] - s[i] for s, o in rs.values()]) for i, k in enumerate(COLS)}
    free = [c for c in rs if DRAG_FREE_S[0] <= c <= DRAG_FREE_S[1]]
    dg_free = np.array([rs[c][1][2] - rs[c][0][2] for c in free])
    dr_free = np.array([rs[c][1][0] - rs[c][0][0] for c in free])
    n = len(rs)
    return [
        "Our numbers come from the default model (docs/model.md, \"Vehicle\", \"Motor "
        "catalogue\", \"Equations of motion\"), not fitted to the study. The study's are its "
        "printed Table 6 as restored (docs/model.md, \"The study and its restoration\").", "",
        "## How far the study's numbers are reproduced", "",
        f"Against the study's {n} Table 6 rows (coast 0–{max(rs):g} s), our terminal state at "
        f"t_final = 555 s differs by (ours − study): γ {_span(d['gamma_deg'])}° (median "
        f"{np.median(d['gamma_deg']):+.1f}°), r {_span(d['r_km'])} km, V "
        f"{d['V_kms'].min():+.2f} to {d['V_kms'].max():+.2f} km/s, rp {_span(d['rp_km'])} km "
        f"and ra {_span(d['ra_km'])} km. On the {len(free)} rows where drag does not matter "
        f"(coast {DRAG_FREE_S[0]:g}–{DRAG_FREE_S[1]:g} s) our γ is {_span(dg_free)}° off "
        f"and r {_span(dr_free)} km: our flight path is steeper and higher than the study's at "
        "every row, so the numbers are not reproduced and the comparison below is of the "
        "conclusions.", "",
        "That the numbers cannot be reproduced is not only a property of our default model. An "
        "independent restoration of the study (docs/model.md, \"The study and its "
        "restoration\") searched the ambiguous printed digits and the unstated parameters "
        "(reference area, atmosphere, V0, payload reading, flat or round gravity). With "
        "physically plausible settings, its best fits matched r and V on the drag-free rows "
        "(r to 0.1–0.5 km) but left γ 1.0–1.8° *below* the study's; with unphysical fitted "
        "values its median residuals over the coast rows were 2.9 km in r, 0.011 km/s in V, "
        "0.38° in γ and 13 km in ra. Those are the restoration's fitted results, not ours: the "
        "residuals of this report are those of the default model, unfitted.", ""]


def _table(res):
    head = ("| coast (s) | r study (km) | r ours (km) | Δr (km) | V study (km/s) | V ours (km/s) "
            "| ΔV (km/s) | γ study (°) | γ ours (°) | Δγ (°) | rp study (km) | rp ours (km) "
            "| Δrp (km) | ra study (km) | ra ours (km) | Δra (km) |")
    lines = ["## The study's Table 6 against ours (1D+2B+3C, state at t_final = 555 s)", "",
             "Δ = ours − study. Every coast 0–300 s, with h, a and e too, is in `table6.csv`.",
             "", head, "|" + "---|" * 16]
    fmt = ((0, ".2f"), (1, ".4f"), (2, ".2f"), (6, ".2f"), (7, ".2f"))
    for coast, (s, o) in _residuals(res).items():
        cells = [f"{coast:g}"]
        for i, f in fmt:
            cells += [f"{s[i]:g}", format(o[i], f), format(o[i] - s[i], "+" + f)]
        lines.append("| " + " | ".join(cells) + " |")
    return lines + [""]


def _verdicts(res, sel, f0, best_c, best_rp, best_grid):
    rp, ra = np.asarray(res.orbit.rp_km), np.asarray(res.orbit.ra_km)
    ok = res.status == aj.Status.OK
    i0 = res.index(STUDY_PICKS, 0.0)
    s0 = _study_row(0.0)
    s_best = _study_row(STUDY_BEST_COAST_S)
    lines = ["## The study's conclusions, one by one", "",
             f"Verdicts: **reproduced** (the statement holds and the study's numbers are met "
             f"within {100 * MATCH_REL:g} %), **reproduced in kind** (the statement holds, the "
             "numbers differ), **not reproduced** (the statement fails).", ""]
    # 1. picks
    picks_ok = tuple(sel.picks) == tuple(STUDY_PICKS)
    per_stage = "; ".join(_stage_summary(sel, n) for n in (1, 2, 3))
    lines.append(f"1. **Stage-by-stage picks 1D, 2B, 3C: "
                 f"{'reproduced' if picks_ok else 'not reproduced'}.** Ours: "
                 f"{'+'.join(sel.picks)} ({per_stage}). The best of all "
                 f"{len(sel.all_distances)} combinations under the same metric is "
                 f"{'+'.join(sel.best_overall)} (d = {sel.best_overall_distance:,.1f} km). The "
                 "distances are large; see discrepancy (iii).")
    # 2. overshoot and fall-back without a coast
    holds = ra[i0] > aj.R_EARTH_KM + TARGET_RA_ALT and rp[i0] < aj.R_EARTH_KM
    close = (abs(rp[i0] - s0[7]) <= MATCH_REL * s0[7]
             and abs(ra[i0] - s0[8]) <= MATCH_REL * s0[8])
    verdict = ("reproduced" if holds and close else "reproduced in kind" if holds
               else "not reproduced")
    lines.append(f"2. **Overshoot and fall-back without a coast: {verdict}.** Study rp = "
                 f"{s0[7]:g} km, ra = {s0[8]:g} km; ours rp = {rp[i0]:.2f} km "
                 f"({rp[i0] - s0[7]:+.1f} km), ra = {ra[i0]:.2f} km ({ra[i0] - s0[8]:+.1f} km), "
                 f"peak altitude {float(f0.max_alt_km):,.0f} km against the target's "
                 f"{TARGET_RA_ALT:g} km. The apoapsis overshoots the target by "
                 f"{ra[i0] - aj.R_EARTH_KM - TARGET_RA_ALT:,.0f} km and the periapsis "
                 f"radius is {aj.R_EARTH_KM - rp[i0]:,.0f} km below the surface, so the "
                 "vehicle falls back.")
    # 3. best-periapsis coast near 214 s
    near = abs(best_c - STUDY_BEST_COAST_S) <= NEAR_S
    verdict = ("reproduced" if near and abs(best_rp - s_best[7]) <= MATCH_REL * s_best[7]
               else "reproduced in kind" if near else "not reproduced")
    i214 = res.index(STUDY_PICKS, STUDY_BEST_COAST_S)
    lines.append(f"3. **Best-periapsis coast near {STUDY_BEST_COAST_S:g} s: {verdict}.** Study: "
                 f"rp = {s_best[7]:g} km at {STUDY_BEST_COAST_S:g} s. Ours: the highest rp is "
                 f"{best_rp:.2f} km ({best_rp - s_best[7]:+.1f} km) at a coast of "
                 f"{best_c:.2f} s (grid {best_grid:g} s), {best_c - STUDY_BEST_COAST_S:+.1f} s "
                 f"from the study's (\"near\" taken as within {NEAR_S:g} s); at "
                 f"{STUDY_BEST_COAST_S:g} s our rp is {rp[i214]:.2f} km and still rising. An "
                 "interior best coast exists in both, with rp far inside the Earth; see "
                 "discrepancy (ii) for why ours comes later.")
    # 4. no orbit
    floor = aj.R_EARTH_KM + TARGET_RP_ALT
    n_orbit = int(np.sum(ok & (rp > floor)))
    rp_max = max(float(np.max(np.where(ok, rp, -np.inf))), best_rp)
    lines.append(f"4. **No orbit: {'reproduced' if n_orbit == 0 else 'not reproduced'}.** "
                 f"{n_orbit} of {len(res)} coasts (0–{float(res.coast1_s.max()):g} s) give a "
                 f"periapsis above R_E + {TARGET_RP_ALT:g} km = {floor:g} km; the "
                 f"highest periapsis, {rp_max:.2f} km, is {aj.R_EARTH_KM - rp_max:,.0f} km below "
                 f"the surface (study: {max(r[7] for r in TABLE6):g} km at best).")
    return lines + [""]


def _stage_summary(sel, stage):
    d = sel.stage_distances[stage]
    pick = sel.picks[stage - 1]
    rest = sorted((v, c) for c, v in d.items() if c != pick and np.isfinite(v))
    unscored = [c for c, v in d.items() if not np.isfinite(v)]
    text = f"stage {stage}: {pick} d = {d[pick]:,.1f} km"
    if rest:
        text += f", next {rest[0][1]} {rest[0][0]:,.1f} km"
    if unscored:
        text += f", {', '.join(unscored)} do not fly"
    return text


def _stage1_arc(res):
    """Our stage-1 ballistic arc, read from the states at stage-2 ignition along the sweep:
    the coast where γ turns negative (the arc's apoapsis) and the altitude there."""
    c = np.asarray(res.coast1_s)
    burn1, coast1 = aj.BURN_PHASES[0], aj.COAST_PHASES[0]
    g = np.rad2deg(np.asarray(res.phase_end.gamma_rad)[:, coast1])
    h = np.asarray(res.phase_end.r_km)[:, coast1] - aj.R_EARTH_KM
    t_bo = float(np.asarray(res.phase_end_t_s)[0, burn1])
    k = int(np.argmax(g < 0.0)) if (g < 0.0).any() else None
    if k is None or k == 0:
        return {"t_bo1": t_bo, "apogee_coast": None, "gamma": g, "h": h, "coast": c}
    c_apo = float(c[k - 1] + (c[k] - c[k - 1]) * g[k - 1] / (g[k - 1] - g[k]))
    return {"t_bo1": t_bo, "apogee_coast": c_apo, "apogee_h": float(np.interp(c_apo, c, h)),
            "gamma": g, "h": h, "coast": c}


def _terminal_speed_kms(h_km, m_kg):
    """Speed at which drag balances weight at altitude h (default drag model), km/s."""
    veh, sc = aj.Vehicle.from_shares(warn=False), aj.Scenario()
    d1 = float(aj.drag_kN(h_km, 1.0, veh, sc))  # drag at 1 km/s, kg·km/s²
    g = aj.MU_KM3_S2 / (aj.R_EARTH_KM + h_km) ** 2
    return float(np.sqrt(m_kg * g / d1))


def _discrepancies(res, sel, sel_701, ref, facts, arc, best_c):
    lines = ["## Discrepancies examined", ""]
    lines += _gamma0_section(sel, sel_701, facts)
    lines += _fall_section(res, arc, best_c)
    lines += _distance_section(sel, ref)
    return lines


def _gamma0_section(sel, sel_701, facts):
    lines = [
        "### (i) The reference launch angle γ(0)", "",
        f"The study says the 2PBVP at tf = {STUDY_TF_S:g} s yields γ(0) = "
        f"{STUDY_GAMMA0_DEG:g}°. Our 2PBVP (docs/model.md, \"Reference trajectory\"; multiple "
        f"shooting in `ascent_jax/reference/_shooting.py`) gives γ(0) = "
        f"{facts['gamma0_555']:.2f}° at "
        f"tf = {STUDY_TF_S:g} s for V0 = {V0_KMS:g} km/s ({facts['gamma0_555_v01']:.2f}° for "
        f"V0 = 0.1 km/s, the other reading of the printed V0). γ(0) = {STUDY_GAMMA0_DEG:g}° "
        f"needs tf = {facts['tf_701']:.2f} s (V0 = {V0_KMS:g} km/s; "
        f"`solve_reference_for_gamma0`). scipy's `solve_bvp` on the same formulation agrees "
        "(`tests/test_bvp.py` checks ours against it at tf = 350–555 s, and the γ(0) = 70.1° "
        "mode), so the study's pairing of tf and γ(0) cannot be obtained from the equations "
        "as printed. `gamma0_vs_tf.png` of `reference_trajectory.py` shows the curve.", ""]
    if sel_701 is not None:
        d = sel_701.stage_distances
        lines += [
            f"Does it matter for the selection? Against the reference with γ(0) = "
            f"{STUDY_GAMMA0_DEG:g}° (tf = {facts['tf_701']:.2f} s) the stage-by-stage picks "
            f"are {'+'.join(sel_701.picks)} (d = "
            + ", ".join(f"{d[n][p]:,.1f}" for n, p in zip((1, 2, 3), sel_701.picks,
                                                           strict=True))
            + f" km; best of all combinations {'+'.join(sel_701.best_overall)}, "
            f"{sel_701.best_overall_distance:,.1f} km), against {'+'.join(sel.picks)} with the "
            "reference used above. The catalogue flights themselves always launch at the "
            "scenario's γ0 = 70° (docs/model.md, \"Phases and end of flight\"), so the "
            "reference's γ(0) changes only what they are scored against.", ""]
    return lines


def _fall_section(res, arc, best_c):
    coasts = (STUDY_BEST_COAST_S, 220.0, 230.0, 250.0)
    lines = [
        "### (ii) Coasts of 220–250 s: the study's vehicle falls, ours does not", "",
        "| coast (s) | h study (km) | V study (km/s) | γ study (°) | h ours (km) | "
        "V ours (km/s) | γ ours (°) | our stage-2 ignition t (s) | its h (km) | its γ (°) |",
        "|" + "---|" * 10]
    for c in coasts:
        s = _study_row(c)
        i = res.index(STUDY_PICKS, c)
        o = row_of(res, i)
        t_ign = float(np.asarray(res.phase_end_t_s)[i, aj.COAST_PHASES[0]])
        lines.append(f"| {c:g} | {s[1] - aj.R_EARTH_KM:.1f} | {s[2]:g} | {s[3]:g} | "
                     f"{o[0] - aj.R_EARTH_KM:.1f} | {o[1]:.3f} | {o[2]:.1f} | {t_ign:.1f} | "
                     f"{arc['h'][i]:.1f} | {arc['gamma'][i]:+.1f} |")
    m_end = float(np.asarray(res.final.m_kg)[res.index(STUDY_PICKS, 250.0)])
    m_kept = m_end + float(np.asarray(aj.Vehicle.from_shares(warn=False).structure_kg)[2])
    h_s = {c: _study_row(c)[1] - aj.R_EARTH_KM for c in (230.0, 250.0)}
    vt = {c: (_terminal_speed_kms(h, m_end), _terminal_speed_kms(h, m_kept))
          for c, h in h_s.items()}
    lines += ["", (
        "The study's h in this table is r − R_E at t_final. At coasts of 230 and 250 s its "
        f"vehicle is {h_s[230.0]:.1f} and {h_s[250.0]:.1f} km up at t_final, moving at "
        f"{_study_row(230.0)[2]:g} and {_study_row(250.0)[2]:g} km/s at γ = "
        f"{_study_row(230.0)[3]:g}° and {_study_row(250.0)[3]:g}°. With our drag model, "
        "drag balances weight at those altitudes at "
        f"{vt[230.0][0]:.3f} and {vt[250.0][0]:.3f} km/s for the {m_end:.1f} kg left after "
        f"stage 3 (payload only), or {vt[230.0][1]:.3f} and {vt[250.0][1]:.3f} km/s if the "
        f"stage-3 structure were kept ({m_kept:.1f} kg). So the study's last rows are a "
        "vehicle that has re-entered and is falling near its terminal speed: the atmosphere "
        "has taken its orbital speed before t_final.")]
    if arc["apogee_coast"] is not None:
        apo = arc["apogee_coast"]
        s0, i214 = _study_row(0.0), res.index(STUDY_PICKS, STUDY_BEST_COAST_S)
        ra0 = float(np.asarray(res.orbit.ra_km)[res.index(STUDY_PICKS, 0.0)])
        h214_ours = float(np.asarray(res.final.r_km)[i214])
        h214_study = _study_row(STUDY_BEST_COAST_S)[1]
        h_low = min(float(np.asarray(res.final.r_km)[res.index(STUDY_PICKS, c)])
                    for c in coasts) - aj.R_EARTH_KM
        lines += ["", (
            f"Ours does not re-enter by t_final. Our stage 1 burns out at "
            f"t = {arc['t_bo1']:.2f} s; its ballistic arc peaks at "
            f"{arc['apogee_h']:.0f} km at t = {arc['t_bo1'] + apo:.1f} s, i.e. stage 2 lit "
            f"after a coast of {apo:.1f} s would light at the apoapsis, and our best-periapsis "
            f"coast ({best_c:.2f} s) "
            "is near it, as firing at apoapsis raises the periapsis most. So, in ours, stage 2 "
            f"lights while the vehicle is still climbing for every coast below {apo:.0f} s "
            f"(γ at ignition {arc['gamma'][res.index(STUDY_PICKS, 220.0)]:+.1f}° at 220 s, "
            f"{arc['gamma'][res.index(STUDY_PICKS, 250.0)]:+.1f}° at 250 s), and at t_final "
            f"the vehicle is still at least {h_low:.0f} km up at these coasts (table above), "
            "far above the atmosphere, so drag cannot collapse its speed. If the study's best "
            "coast also sits near its stage-1 "
            "apoapsis, as its statement that past about 220 s stage 2 lights while the vehicle "
            f"already falls implies, its arc peaks about {apo - STUDY_BEST_COAST_S:.0f} s "
            f"earlier than ours, and at a coast of {STUDY_BEST_COAST_S:g} s its vehicle ends "
            f"{h214_ours - h214_study:,.0f} km lower than ours: the study flies a lower, "
            "shorter arc than our default model (without a coast its apoapsis altitude is "
            f"{s0[8] - aj.R_EARTH_KM:,.0f} km, ours {ra0 - aj.R_EARTH_KM:,.0f} km), "
            "consistent with the lower, flatter path its Table 6 shows against ours.")]
    return lines + [""]


def _distance_section(sel, ref):
    pick = tuple(sel.picks)
    lines = [
        f"### (iii) A selection distance of {sel.all_distances[pick]:,.0f} km", "",
        f"The reference is {ref['source']}. The metric (`ascent_jax/reference/_selection.py`; "
        f"docs/model.md, \"Selection and coast sweep\"): {sel.metric}. In words, d is the "
        "root-mean-square of (candidate altitude − reference altitude), in km, taken at the "
        "reference's own downrange samples from the candidate's stage-n burnout onwards; the "
        "candidate's altitude is interpolated in downrange and held at its last value beyond "
        "its last downrange.", ""]
    f, tr = dense(pick)
    cx, ch = np.asarray(tr.state.x_km), np.asarray(tr.state.altitude_km)
    x_bo = float(f.phase_end.x_km[aj.BURN_PHASES[0]])
    keep = ref["x"] >= x_bo
    diff = np.interp(ref["x"][keep], np.maximum.accumulate(cx), ch) - ref["h"][keep]
    lines.append(
        f"For the picks {'+'.join(pick)}, d = {sel.all_distances[pick]:,.1f} km. Over the "
        f"{int(keep.sum())} scored reference samples (downrange from the stage-1 burnout at "
        f"{x_bo:.1f} km to {float(ref['x'].max()):,.0f} km) the picked vehicle is on average "
        f"{diff.mean():,.0f} "
        f"km above the reference and at most {diff.max():,.0f} km, while the reference itself "
        f"never climbs above {float(ref['h'].max()):.0f} km; our vehicle's peak is "
        f"{float(ch.max()):,.0f} km. A d of {sel.all_distances[pick]:,.0f} km, "
        f"{sel.all_distances[pick] / float(ref['h'].max()):.1f} times the reference's highest "
        "altitude, therefore does not mean that the "
        "picked motors follow the reference: no catalogue combination comes near it "
        f"(the smallest d of all {len(sel.all_distances)} is "
        f"{sel.best_overall_distance:,.1f} km), and the selection only ranks how far each "
        "candidate misses it.")
    if ref.get("burnouts"):
        cat = aj.load_catalogue()
        bo = ", ".join(f"{b:.2f}" for b in ref["burnouts"])
        thrusts = ", ".join(f"{cat[c].mdot_kgs * aj.G0_KMS2 * cat[c].isp_s:,.0f}" for c in pick)
        lines += ["", (
            f"The cause is the thrust history. The reference flight burns its stages out at "
            f"t = {bo} s on a smoothly falling thrust (`fig9_reference_thrust.png`), while "
            f"{'+'.join(pick)} burns out at t = "
            + ", ".join(f"{float(f.phase_end_t_s[k]):.1f}" for k in aj.BURN_PHASES)
            + f" s at constant thrusts of {thrusts} kN (Figs 14–16): the vehicle is thrown onto "
            "a ballistic arc within the first half minute and cannot bend its path to the "
            "reference's.")]
    return lines + [""]


if __name__ == "__main__":
    sys.exit(run_script(main))
