"""The largest payload the vehicle puts into the target orbit, with the launch angle and the
stage split as design variables (docs/model.md, "Payload").

Studies (every optimum re-flown by `fly` at rtol 1e-12 and judged by the reach criterion):
    P1  payload, Isp, ṁ, coasts and γ0 free; the stages as built (11,648 / 960 / 142 kg);
    P2  P1 plus the stage split (12,750 kg in all, structure 0.2 of each stage, each ≥ 1 %);
    P3  catalogue motors only: a batched screen of all 320 combinations, then the largest
        payload of the best few, coasts, γ0 and payload free;
    trade  P1 against the target's apoapsis altitude (periapsis 100 km);
    P4_gravity_turn  P1 under the limits q ≤ 150 kPa and axial load ≤ 15 g0, the gravity turn;
    P4  the same with a steering program: the thrust's angle from the velocity at fixed knot
        times, its knot angles free (docs/model.md, "Steering and limits");
    axial trade  P4 against the axial limit, 6 to 30 g0 (q ≤ 150 kPa).

    python experiments/max_payload.py --out results/max_payload
    python experiments/max_payload.py --config biak.toml --out results/max_payload_biak

A [scenario] with a launch site (latitude_deg, longitude_deg, azimuth_deg,
earth_rotation_rad_s) gives P1–P3 from that site on the turning Earth (docs/model.md, "Launch
site and the rotating Earth").
"""

import dataclasses
import sys
import time

import jax
import numpy as np

import ascent_jax as aj
import ascent_jax.plotting as figs
from ascent_jax.cli import ScriptParser, run_script
from ascent_jax.design import PAYLOAD_FREE, Limits, catalogue_screen, maximize_payload
from ascent_jax.io import provenance

# Before any array is made: one XLA host device per core (unless XLA_FLAGS is set).
aj.use_all_cores()

# The continuous 50 kg design that reaches the target (the main job's study b).
STUDY_B = aj.Design([272.3286432953248, 256.2533361994807, 279.9937199588445],
                    [220.30767975317565, 625.6046081598739, 119.95316425361928],
                    [138.63762859837982, 130.64503510344122])
TRADE_RA_ALT_KM = (150.0, 200.0, 300.0, 400.0, 500.0)
SCREEN = dict(gamma0_deg=np.arange(50.0, 89.1, 3.0), coast1_s=np.arange(0.0, 301.0, 25.0),
              coast2_s=np.arange(0.0, 301.0, 60.0))
SCREEN_PAYLOADS_KG = (30.0, 40.0, 50.0, 60.0, 70.0)
SCREEN_NEAR_KM = 100.0
P3_CANDIDATES = 3
N_SAVE = 121
LIMITS = dict(max_q_kPa=150.0, max_axial_g=15.0)
# P4's steering knots, s: fixed times across the burns of a limited ascent (stage 1 until about
# 80 s, stage 2 near 150–200 s, stage 3 after); the angles between are linear, outside constant.
STEERING_KNOTS_S = (0.0, 20.0, 40.0, 80.0, 140.0, 200.0, 260.0, 340.0)
AXIAL_TRADE_G = (6.0, 9.0, 12.0, 15.0, 20.0, 30.0)


def parse_args(argv=None):
    p = ScriptParser(description=__doc__)
    p.add_argument("--out", default="results/max_payload", help="output folder")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    with aj.io.OutputFolder(args.out, result="result.json") as out:
        return _run(args, out)


def _timed(fn):
    t = time.perf_counter()
    res = fn()
    return res, time.perf_counter() - t


def _study(res, wall, label, extra=None):
    rec = dict(label=label, **res.record())
    rec["wall_s"] = wall
    rec.update(extra or {})
    return rec


def _p3(cfg, progress):
    """Screen every combination, then the largest payload of the best few."""
    screen = catalogue_screen(SCREEN_PAYLOADS_KG, **SCREEN, catalogue=cfg.catalogue,
                              target=cfg.target, scenario=cfg.scenario, progress=progress)
    best, tried = None, []
    for codes, level, (g0, c1, c2), dist in screen.candidates(P3_CANDIDATES, SCREEN_NEAR_KM):
        t = time.perf_counter()
        res = maximize_payload(aj.Design.from_catalogue(codes, c1, c2, cfg.catalogue),
                               free=("coast", "gamma0", "payload"), payload_kg=level,
                               target=cfg.target,
                               scenario=dataclasses.replace(cfg.scenario, gamma0_deg=g0),
                               desc="+".join(codes),
                               progress=progress)
        wall = time.perf_counter() - t
        tried.append(dict(motors=list(codes), screen_payload_kg=level, screen_distance_km=dist,
                          payload_kg=res.payload_kg, reached=res.reached, stop=res.stop,
                          wall_s=wall))
        if res.reached and (best is None or res.payload_kg > best[0].payload_kg):
            best = (res, wall, codes)
    return screen, best, tried


def _trade(p1, cfg, progress):
    """P1 at each apoapsis altitude (periapsis as in the target), warm-started from the
    neighbouring solution."""
    points, starts = {}, {200.0: p1}
    order = sorted(TRADE_RA_ALT_KM, key=lambda a: (abs(a - 200.0), a))
    for alt in order:
        if alt == 200.0:
            res = p1
        else:
            near = min(starts, key=lambda a: abs(a - alt))
            s = starts[near]
            target = aj.OrbitTarget(cfg.target.rp_km, aj.R_EARTH_KM + alt,
                                    cfg.target.inclination_deg)
            res = maximize_payload(s.design, target=target, vehicle=s.vehicle,
                                   scenario=s.scenario, multiplier=s.multiplier_kg_per_km,
                                   desc=f"ra {alt:g} km", progress=progress)
            starts[alt] = res
        points[alt] = dict(ra_alt_km=alt, payload_kg=res.payload_kg, reached=res.reached,
                           multiplier_kg_per_km=float(res.multiplier_kg_per_km[0]))
    return [points[a] for a in TRADE_RA_ALT_KM]


def _p4(cfg, progress):
    """P4 under the limits, each solve with its wall time (s): the gravity turn from P1's start
    (the study-(b) design), then with steering from that optimum. Not from P1's optimum: its
    415 g0 burnout is so far outside the limits that the penalty grows to its cap before the
    solve gets near them (measured: stopped infeasible at 33.9 kg and 200 kPa)."""
    limits = Limits(**LIMITS)
    gt, w_gt = _timed(lambda: maximize_payload(STUDY_B, scenario=cfg.scenario,
                                               target=cfg.target, limits=limits,
                                               desc="P4 gravity turn", progress=progress))
    steering = aj.Steering(STEERING_KNOTS_S, np.zeros(len(STEERING_KNOTS_S)))
    steered, w_st = _timed(lambda: maximize_payload(
        gt.design, free=PAYLOAD_FREE + ("steering",), vehicle=gt.vehicle,
        scenario=dataclasses.replace(gt.scenario, steering=steering), target=cfg.target,
        limits=limits, multiplier=gt.multiplier_kg_per_km, desc="P4", progress=progress))
    return (gt, w_gt), (steered, w_st)


def _axial_trade(p4, cfg, progress):
    """P4 at each axial limit (q ≤ 150 kPa), warm-started from the neighbouring solution."""
    points, starts = {}, {LIMITS["max_axial_g"]: p4}
    order = sorted(AXIAL_TRADE_G, key=lambda g: (abs(g - LIMITS["max_axial_g"]), g))
    for g in order:
        if g in starts:
            res = starts[g]
        else:
            s = starts[min(starts, key=lambda a: abs(a - g))]
            res = maximize_payload(s.design, free=PAYLOAD_FREE + ("steering",),
                                   vehicle=s.vehicle, scenario=s.scenario, target=cfg.target,
                                   limits=Limits(max_q_kPa=LIMITS["max_q_kPa"], max_axial_g=g),
                                   multiplier=s.multiplier_kg_per_km, desc=f"axial {g:g} g0",
                                   progress=progress)
            starts[g] = res
        points[g] = dict(max_axial_g_limit=g, payload_kg=res.payload_kg, reached=res.reached,
                         within_limits=res.within_limits, stop=res.stop,
                         max_axial_g=float(res.flight.loads.max_axial_g),
                         max_q_kPa=float(res.flight.loads.max_q_kPa))
    return [points[g] for g in AXIAL_TRADE_G]


def _limit_figures(out, p1, p4s, trade):
    dense = jax.jit(lambda d, v, s: aj.fly(d, v, s, rtol=1e-12, atol=1e-12, n_save=N_SAVE))
    flights = {f"{key} ({r.payload_kg:.1f} kg)": dense(r.design, r.vehicle, r.scenario)
               for key, r in (("P1", p1), *p4s.items())}
    with out.open("loads.png") as fh:
        figs.plot_loads(flights, fh, **LIMITS, title="loads: P1 (no limits) and P4 under them")
    with out.open("steering.png") as fh:
        figs.plot_steering({k: v for k, v in flights.items() if k.startswith("P4 ")}, fh,
                           title="P4: steering angle δ(t) while a motor burns")
    with out.open("axial_trade.png") as fh:
        figs.plot_axial_trade(trade, fh)


def _figures(out, results, trade, cfg):
    dense = jax.jit(lambda d, v, s: aj.fly(d, v, s, rtol=1e-12, atol=1e-12, n_save=N_SAVE))
    flights = {"study b (50 kg)": dense(STUDY_B, aj.Vehicle.from_shares(warn=False),
                                        cfg.scenario)}
    for key in ("P1", "P2"):
        r = results[key]
        flights[f"{key} ({r.payload_kg:.1f} kg)"] = dense(r.design, r.vehicle, r.scenario)
    with out.open("trajectories.png") as fh:
        figs.plot_altitude_downrange(flights, fh, title="largest payload: altitude against "
                                                        "downrange")
    with out.open("thrust.png") as fh:
        figs.plot_thrust_time(flights, fh, title="largest payload: thrust against time")
    with out.open("trade.png") as fh:
        figs.plot_payload_trade(trade, fh)


def _summary(records, trade, p3_note, target, scenario):
    rp, ra = float(target.rp_km), float(target.ra_km)
    omega = scenario.earth_rotation_rad_s
    lines = ["", f"launch site: latitude {float(scenario.latitude_deg):g} deg, longitude "
             f"{float(scenario.longitude_deg):g} deg, azimuth {float(scenario.azimuth_deg):g} "
             f"deg, " + (f"Earth turning at {omega:.7g} rad/s" if omega else
                         "non-rotating Earth"),
             f"target orbit: rp = {rp:.2f} km ({rp - aj.R_EARTH_KM:g} km), ra = {ra:.2f} km "
             f"({ra - aj.R_EARTH_KM:g} km); every optimum re-flown by fly at rtol 1e-12 and "
             "judged by the reach criterion:",
             f"status ok, |ra - {ra:.2f} km| <= {aj.REACH_RA_TOL_KM:g} km, rp >= "
             f"{aj.REACH_RP_MIN_KM:g} km (docs/model.md, \"Target orbit\")", "",
             f"{'study':<6}{'payload kg':>11}{'gamma0':>8}{'Isp (s)':>22}{'mdot (kg/s)':>24}"
             f"{'coasts (s)':>16}{'stages (kg)':>22}{'reached':>9}{'dm/dra kg/km':>14}"
             f"{'wall s':>8}"]
    for key, r in records.items():
        if r is None:
            continue
        isp = ",".join(f"{v:.1f}" for v in r["isp_s"])
        mdot = ",".join(f"{v:.1f}" for v in r["mdot_kgs"])
        stages = ",".join(f"{v:.0f}" for v in r["stage_kg"])
        lines.append(f"{key:<6}{r['payload_kg']:>11.2f}{r['gamma0_deg']:>8.2f}{isp:>22}"
                     f"{mdot:>24}{r['coast1_s']:>8.1f},{r['coast2_s']:<7.1f}{stages:>22}"
                     f"{str(r['reached']):>9}{r['multiplier_kg_per_km']:>14.4f}"
                     f"{r['wall_s']:>8.1f}")
    lines += ["", p3_note, "", "trade (P1, periapsis as in the target): " + ", ".join(
        f"ra {t['ra_alt_km']:g} km: {t['payload_kg']:.1f} kg" for t in trade)]
    return "\n".join(lines)


def _run(args, out) -> int:
    t0 = time.perf_counter()
    progress, cfg = not args.no_progress, args.config
    if any(key.startswith("vehicle.") for key in cfg.given):
        print("note: [vehicle] does not apply here: the payload sits on top of the stages as "
              "built and the split is a design variable (docs/model.md, \"Payload\")",
              file=sys.stderr)
    print("P1: the largest payload with Isp, mdot, coasts and gamma0 free (compiling first) ...",
          flush=True)
    p1, w1 = _timed(lambda: maximize_payload(STUDY_B, target=cfg.target, scenario=cfg.scenario,
                                             desc="P1", progress=progress))
    print(f"P1: {p1.payload_kg:.1f} kg ({w1:.1f} s); P2: with the stage split free too ...",
          flush=True)
    p2, w2 = _timed(lambda: maximize_payload(p1.design, free=PAYLOAD_FREE + ("split",),
                                             vehicle=p1.vehicle, scenario=p1.scenario,
                                             target=cfg.target,
                                             multiplier=p1.multiplier_kg_per_km, desc="P2",
                                             progress=progress))
    print(f"P2: {p2.payload_kg:.1f} kg ({w2:.1f} s); the trade against the apoapsis altitude ...",
          flush=True)
    trade, _ = _timed(lambda: _trade(p1, cfg, progress))
    print("P4: under the limits q <= 150 kPa and axial load <= 15 g0, gravity turn and "
          "steered, then the trade against the axial limit ...", flush=True)
    (p4_gt, w4_gt), (p4, w4) = _p4(cfg, progress)
    axial_trade = _axial_trade(p4, cfg, progress)
    print("P3: screening all 320 catalogue combinations, then their best three ...", flush=True)
    (screen, best3, tried), w3 = _timed(lambda: _p3(cfg, progress))
    records = dict(
        P1=_study(p1, w1, "payload, Isp, mdot, coasts and gamma0 free; stages as built"),
        P2=_study(p2, w2, "P1 plus the stage split"),
        P4_gravity_turn=_study(p4_gt, w4_gt, "P1 under q <= 150 kPa and axial load <= 15 g0, "
                                          "gravity turn"),
        P4=_study(p4, w4, "P4_gravity_turn with a steering program (knot angles free)"),
    )
    if best3 is not None:
        r3, _, codes = best3
        records["P3"] = _study(r3, w3, "catalogue motors, coasts, gamma0 and payload free",
                               dict(motors=list(codes), tried=tried,
                                    screen=dict(flights=screen.flights, wall_s=screen.wall_s,
                                                payload_levels_kg=list(SCREEN_PAYLOADS_KG))))
        p3_note = (f"P3: {'+'.join(codes)} carries {r3.payload_kg:.1f} kg, the largest of the "
                   f"{len(tried)} best combinations of a screen of all 320 "
                   f"({screen.flights:,} flights in {screen.wall_s:.1f} s)")
    else:
        d = screen.distance_km.min()
        records["P3"] = dict(label="catalogue motors", payload_kg=None, reached=False,
                             tried=tried, best_miss_km=float(d))
        p3_note = (f"P3: no catalogue combination reaches the target for any payload of the "
                   f"screen; the nearest misses by {d:.1f} km")
    print("drawing the figures ...", flush=True)
    _figures(out, dict(P1=p1, P2=p2), trade, cfg)
    _limit_figures(out, p1, {"P4 gravity turn": p4_gt, "P4 steered": p4}, axial_trade)
    result = dict(
        target=dict(rp_km=float(cfg.target.rp_km), ra_km=float(cfg.target.ra_km),
                    inclination_deg=cfg.target.inclination_deg),
        criterion=dict(status="ok", ra_tol_km=aj.REACH_RA_TOL_KM, rp_min_km=aj.REACH_RP_MIN_KM),
        constraint="the flight ends in the target orbit (rp, ra) = (rp*, ra*); the reach "
                   "criterion then holds with its slack unused (docs/model.md, Payload)",
        provenance=provenance(cfg.catalogue, rtol=1e-12, optimiser_rtol=1e-10),
        site=dict(latitude_deg=float(cfg.scenario.latitude_deg),
                  longitude_deg=float(cfg.scenario.longitude_deg),
                  azimuth_deg=float(cfg.scenario.azimuth_deg),
                  earth_rotation_rad_s=cfg.scenario.earth_rotation_rad_s),
        config=cfg.record(), **records, trade=trade, axial_trade=axial_trade,
        limits=LIMITS, wall_s=time.perf_counter() - t0)
    print(_summary({k: v for k, v in records.items() if v.get("payload_kg") is not None},
                   trade, p3_note, cfg.target, cfg.scenario))
    out.write_json("result.json", result)
    print(f"\nwrote {args.out}/result.json and figures; total wall "
          f"{time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
