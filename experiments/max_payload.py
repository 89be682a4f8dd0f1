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
    axial_trade  P4 against the axial limit, 6 to 30 g0 (q ≤ 150 kPa).

    python experiments/max_payload.py --out results/max_payload
    python experiments/max_payload.py --studies P1,P2 --out results/max_payload_p12
    python experiments/max_payload.py --config examples/biak.toml --out results/max_payload_biak

They run in the order P1, P2, trade, P4_gravity_turn, P4, axial_trade, P3; --studies runs a
subset, and a study that starts from another's optimum (P2 and trade from P1, P4 from
P4_gravity_turn, axial_trade from P4) brings that one with it.

Each study's result is written as soon as it completes, study_<name>.json: its record, the
inputs it was computed from (the configuration, the catalogue's digest, the package version,
a digest of the package's files and the libraries (an edited file recomputes), the study's own
settings and the study files it starts from) and, for P1, P2 and the P4s, the
optimum's design, vehicle and scenario. The figures follow at the end, and result.json last:
until it is written the folder has no manifest (.ascent_jax-run.json), so it reads as
incomplete (`aj.io.run_complete`).

A rerun into the same folder resumes: a study whose study_<name>.json holds the same inputs is
reused, not computed again (a run stopped after P1 and P2 goes on with trade); one whose
inputs differ is computed again and its file replaced. --fresh computes every study again.

A [scenario] with a launch site (latitude_deg, longitude_deg, azimuth_deg,
earth_rotation_rad_s) gives P1–P3 from that site on the turning Earth (docs/model.md, "Launch
site and the rotating Earth").
"""

import dataclasses
import hashlib
import json
import os
import sys
import time
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import ascent_jax as aj
import ascent_jax.plotting as figs
from ascent_jax.cli import ScriptParser, run_script
from ascent_jax.design import PAYLOAD_FREE, Limits, catalogue_screen, maximize_payload
from ascent_jax.io import environment_digest, json_safe, package_version, provenance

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
    p.add_argument("--studies", default=",".join(STUDIES),
                   help=f"comma-separated studies among {', '.join(STUDIES)} (default: all); "
                        "the studies one starts from come with it")
    p.add_argument("--fresh", action="store_true",
                   help="compute every study again, even one whose study_<name>.json in --out "
                        "holds the same inputs (default: reuse it)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    args = p.parse_args(argv)
    asked = [s.strip() for s in args.studies.split(",") if s.strip()]
    bad = [s for s in asked if s not in STUDIES]
    if bad or not asked:
        p.error(f"--studies = {args.studies!r}: "
                + (f"unknown {', '.join(map(repr, bad))}; " if bad else "")
                + f"valid studies are {', '.join(STUDIES)}")
    args.studies = _with_prerequisites(asked)
    args.added = [s for s in args.studies if s not in asked]
    return args


def _with_prerequisites(asked) -> list[str]:
    """The studies `asked` and those they start from, in the order they run."""
    wanted, todo = set(), list(asked)
    while todo:
        name = todo.pop()
        if name not in wanted:
            wanted.add(name)
            todo.extend(STUDIES[name].needs)
    return [s for s in STUDIES if s in wanted]


def main(argv=None) -> int:
    args = parse_args(argv)
    with aj.io.OutputFolder(args.out, result="result.json") as out:
        return _run(args, out)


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
        rec = res.record()
        points[alt] = dict(ra_alt_km=alt, payload_kg=rec["payload_kg"], reached=rec["reached"],
                           multiplier_kg_per_km=rec["multiplier_kg_per_km"])
    return [points[a] for a in TRADE_RA_ALT_KM]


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
        rec = res.record()
        points[g] = dict(max_axial_g_limit=g, payload_kg=rec["payload_kg"],
                         reached=rec["reached"], within_limits=rec["within_limits"],
                         stop=rec["stop"], max_axial_g=rec["max_axial_g"],
                         max_q_kPa=rec["max_q_kPa"])
    return [points[g] for g in AXIAL_TRADE_G]


# ---- the studies: each returns its record and, where others start from it, its optimum ----

def _study_p1(cfg, progress, before):
    res = maximize_payload(STUDY_B, target=cfg.target, scenario=cfg.scenario, desc="P1",
                           progress=progress)
    return res.record(), res


def _study_p2(cfg, progress, before):
    p1 = before["P1"]
    res = maximize_payload(p1.design, free=PAYLOAD_FREE + ("split",), vehicle=p1.vehicle,
                           scenario=p1.scenario, target=cfg.target,
                           multiplier=p1.multiplier_kg_per_km, desc="P2", progress=progress)
    return res.record(), res


def _study_trade(cfg, progress, before):
    return _trade(before["P1"], cfg, progress), None


def _study_p4_gravity_turn(cfg, progress, before):
    """From the study-(b) design, not from P1's optimum: its 415 g0 burnout is so far outside
    the limits that the penalty grows to its cap before the solve gets near them (measured:
    stopped infeasible at 33.9 kg and 200 kPa)."""
    res = maximize_payload(STUDY_B, scenario=cfg.scenario, target=cfg.target,
                           limits=Limits(**LIMITS), desc="P4 gravity turn", progress=progress)
    return res.record(), res


def _study_p4(cfg, progress, before):
    gt = before["P4_gravity_turn"]
    steering = aj.Steering(STEERING_KNOTS_S, np.zeros(len(STEERING_KNOTS_S)))
    res = maximize_payload(gt.design, free=PAYLOAD_FREE + ("steering",), vehicle=gt.vehicle,
                           scenario=dataclasses.replace(gt.scenario, steering=steering),
                           target=cfg.target, limits=Limits(**LIMITS),
                           multiplier=gt.multiplier_kg_per_km, desc="P4", progress=progress)
    return res.record(), res


def _study_axial_trade(cfg, progress, before):
    return _axial_trade(before["P4"], cfg, progress), None


def _study_p3(cfg, progress, before):
    screen, best, tried = _p3(cfg, progress)
    if best is None:
        return dict(payload_kg=None, reached=False, tried=tried,
                    best_miss_km=float(screen.distance_km.min())), None
    res, _, codes = best
    return dict(res.record(), motors=list(codes), tried=tried,
                screen=dict(flights=screen.flights, wall_s=screen.wall_s,
                            payload_levels_kg=list(SCREEN_PAYLOADS_KG))), None


class Study(NamedTuple):
    label: str
    needs: tuple  # the studies whose optimum it starts from
    solve: Callable  # (cfg, progress, {needed name: Solved}) -> (record, PayloadResult | None)
    settings: dict  # the script's own inputs to it, beside the configuration


_START = dict(isp_s=STUDY_B.isp_s.tolist(), mdot_kgs=STUDY_B.mdot_kgs.tolist(),
              coast_s=STUDY_B.coast_s.tolist())
# In the order they run.
STUDIES = {
    "P1": Study("payload, Isp, mdot, coasts and gamma0 free; stages as built", (), _study_p1,
                dict(start=_START, free=list(PAYLOAD_FREE))),
    "P2": Study("P1 plus the stage split", ("P1",), _study_p2,
                dict(free=list(PAYLOAD_FREE + ("split",)))),
    "trade": Study("P1 against the target's apoapsis altitude (periapsis as in the target)",
                   ("P1",), _study_trade, dict(ra_alt_km=list(TRADE_RA_ALT_KM))),
    "P4_gravity_turn": Study("P1 under q <= 150 kPa and axial load <= 15 g0, gravity turn", (),
                             _study_p4_gravity_turn, dict(start=_START, limits=LIMITS)),
    "P4": Study("P4_gravity_turn with a steering program (knot angles free)",
                ("P4_gravity_turn",), _study_p4,
                dict(limits=LIMITS, steering_knots_s=list(STEERING_KNOTS_S))),
    "axial_trade": Study("P4 against the axial limit (q <= 150 kPa)", ("P4",),
                         _study_axial_trade,
                         dict(max_q_kPa=LIMITS["max_q_kPa"], max_axial_g=list(AXIAL_TRADE_G))),
    "P3": Study("catalogue motors, coasts, gamma0 and payload free", (), _study_p3,
                dict(screen={k: v.tolist() for k, v in SCREEN.items()},
                     payload_levels_kg=list(SCREEN_PAYLOADS_KG), near_km=SCREEN_NEAR_KM,
                     candidates=P3_CANDIDATES)),
}


# ---- study files: written as each study completes, reused by a rerun with the same inputs ----

@dataclasses.dataclass(frozen=True)
class Solved:
    """A study's optimum as the studies that start from it and the figures use it: its design,
    vehicle and scenario, (λ_ra, λ_rp) in kg/km, and its record (`record()`, as a
    PayloadResult's)."""

    design: aj.Design
    vehicle: aj.Vehicle
    scenario: aj.Scenario
    multiplier_kg_per_km: np.ndarray
    rec: dict

    @property
    def payload_kg(self) -> float:
        return self.rec["payload_kg"]

    def record(self) -> dict:
        return self.rec


def _study_file(name) -> str:
    return f"study_{name}.json"


def _plain(data):
    """`data` as it reads back from a JSON file, so that a stored study compares equal."""
    return json.loads(json.dumps(json_safe(data), allow_nan=False))


def _digest(stored) -> str:
    return hashlib.sha256(json.dumps(stored, sort_keys=True).encode()).hexdigest()


def _inputs(name, cfg, done) -> dict:
    """What a study's result depends on: a stored study with equal inputs is reused. `code`
    is the digest of the package's files and the libraries (an edited file recomputes). The
    configuration's file name is left out (its settings are in), the digest of each study it
    starts from is in (a recomputed P1 makes P2 stale)."""
    config = {k: v for k, v in cfg.record().items() if k != "path"}
    return _plain(dict(study=name, version=package_version(), code=environment_digest(),
                       catalogue_sha256=cfg.catalogue.sha256, config=config,
                       settings=STUDIES[name].settings,
                       starts_from={n: _digest(done[n]) for n in STUDIES[name].needs}))


def _tree(x) -> dict:
    """A pytree's structure (as text, to check it against) and its leaves, each with its type:
    a Python float stays one, an array keeps its dtype, so a restored optimum runs the same
    compiled programs."""
    leaves, treedef = jax.tree_util.tree_flatten(x)
    return dict(tree=str(treedef), leaves=[
        dict(value=v, type=type(v).__name__) if isinstance(v, bool | int | float)
        else dict(value=np.asarray(v).tolist(), dtype=str(np.asarray(v).dtype)) for v in leaves])


def _untree(stored, like):
    """The pytree of `_tree` on the structure of `like`; ValueError where they differ."""
    treedef = jax.tree_util.tree_structure(like)
    leaves = stored["leaves"]
    if str(treedef) != stored["tree"] or len(leaves) != treedef.num_leaves:
        raise ValueError(f"its structure {stored['tree']} is not {treedef}")
    cast = dict(bool=bool, int=int, float=float)
    return jax.tree_util.tree_unflatten(treedef, [
        cast[v["type"]](v["value"]) if "type" in v
        else jnp.asarray(np.asarray(v["value"], dtype=v["dtype"])) for v in leaves])


def _state(res) -> dict:
    return dict(design=_tree(res.design), vehicle=_tree(res.vehicle),
                scenario=_tree(res.scenario),
                multiplier_kg_per_km=np.asarray(res.multiplier_kg_per_km).tolist())


def _restore(stored, cfg) -> Solved:
    """The optimum of a stored study, bit for bit as it was solved."""
    state, rec = stored["state"], stored["record"]
    like = cfg.scenario
    if rec["steering"] is not None:
        like = dataclasses.replace(like, steering=aj.Steering(rec["steering"]["t_s"],
                                                              rec["steering"]["angle_deg"]))
    return Solved(_untree(state["design"], STUDY_B),
                  _untree(state["vehicle"], aj.Vehicle.from_shares(warn=False)),
                  _untree(state["scenario"], like),
                  np.asarray(state["multiplier_kg_per_km"], dtype=float), rec)


def _reusable(folder, name, inputs, cfg):
    """(the stored study, None) when study_<name>.json in `folder` holds `inputs` (and, for
    a study others start from, an optimum that restores); else (None, why not, or None when
    there is no file)."""
    try:
        with open(os.path.join(folder, _study_file(name)), encoding="utf-8") as fh:
            stored = json.load(fh)
    except FileNotFoundError:
        return None, None
    except (OSError, ValueError, RecursionError) as err:
        return None, f"it cannot be read ({err})"
    if not isinstance(stored, dict) or not isinstance(stored.get("inputs"), dict) \
            or "record" not in stored:
        return None, "it is not a study file of this experiment"
    if stored["inputs"] != inputs:
        keys = sorted(k for k in inputs.keys() | stored["inputs"].keys()
                      if inputs.get(k) != stored["inputs"].get(k))
        return None, f"its inputs differ ({', '.join(keys)})"
    if _keeps_optimum(name):
        try:
            _restore(stored, cfg)
        except (KeyError, TypeError, ValueError, IndexError) as err:
            return None, f"its optimum cannot be restored ({err})"
    return stored, None


def _keeps_optimum(name) -> bool:
    return name in ("P1", "P2", "P4_gravity_turn", "P4")


def _compute(name, cfg, progress, solved, inputs):
    """Run one study; (its stored form, its Solved or None)."""
    study = STUDIES[name]
    t = time.perf_counter()
    record, res = study.solve(cfg, progress, {n: solved[n] for n in study.needs})
    wall = time.perf_counter() - t
    if isinstance(record, dict):
        record = dict(label=study.label, **record)
        record["wall_s"] = wall
    stored = _plain(dict(study=name, label=study.label, wall_s=wall, inputs=inputs,
                         record=record, state=_state(res) if _keeps_optimum(name) else None))
    if not _keeps_optimum(name):
        return stored, None
    return stored, Solved(res.design, res.vehicle, res.scenario,
                          np.asarray(res.multiplier_kg_per_km, dtype=float), stored["record"])


def _run_studies(args, out, cfg, progress):
    """Every study of args.studies in order, each written (or reused) as it completes;
    ({name: stored study}, {name: Solved}, [names reused])."""
    done, solved, reused = {}, {}, []
    n = len(args.studies)
    for k, name in enumerate(args.studies, 1):
        inputs = _inputs(name, cfg, done)
        stored, why = (None, None) if args.fresh else _reusable(out.path, name, inputs, cfg)
        if stored is not None:
            print(f"{name} ({k} of {n}): reusing {_study_file(name)}, computed in "
                  f"{stored.get('wall_s', float('nan')):.1f} s from the same inputs "
                  "(--fresh computes it again)", file=sys.stderr, flush=True)
            reused.append(name)
            if _keeps_optimum(name):
                solved[name] = _restore(stored, cfg)
        else:
            if why:
                print(f"{name}: not reusing {_study_file(name)}: {why}", file=sys.stderr)
            print(f"{name} ({k} of {n}): {STUDIES[name].label} ...", file=sys.stderr,
                  flush=True)
            stored, res = _compute(name, cfg, progress, solved, inputs)
            if res is not None:
                solved[name] = res
            rec = stored["record"]
            got = (f": {rec['payload_kg']:.1f} kg" if isinstance(rec, dict)
                   and rec.get("payload_kg") is not None else "")
            print(f"{name} done in {stored['wall_s']:.1f} s{got}; writing "
                  f"{_study_file(name)}", file=sys.stderr, flush=True)
        # Rewritten when reused too: the manifest then names every study file of the run.
        out.write_json(_study_file(name), stored)
        done[name] = stored
    return done, solved, reused


# ---- figures and the summary --------------------------------------------------------------

_FIGURE_NAMES = {"P1": "P1", "P2": "P2", "P4_gravity_turn": "P4 gravity turn", "P4": "P4 steered"}


def _figures(out, solved, records, cfg):
    """The figures of the studies that ran: trajectories and thrust (P1, P2), the trade, the
    loads and steering (P4s, beside P1), the axial trade."""
    dense = jax.jit(lambda d, v, s: aj.fly(d, v, s, rtol=1e-12, atol=1e-12, n_save=N_SAVE))
    flights = {k: (f"{_FIGURE_NAMES[k]} ({r.payload_kg:.1f} kg)",
                   dense(r.design, r.vehicle, r.scenario)) for k, r in solved.items()}

    def of(*keys):
        return dict(flights[k] for k in keys if k in flights)

    if "P1" in solved or "P2" in solved:
        pair = {"study b (50 kg)": dense(STUDY_B, aj.Vehicle.from_shares(warn=False),
                                         cfg.scenario), **of("P1", "P2")}
        with out.open("trajectories.png") as fh:
            figs.plot_altitude_downrange(pair, fh, title="largest payload: altitude against "
                                                         "downrange")
        with out.open("thrust.png") as fh:
            figs.plot_thrust_time(pair, fh, title="largest payload: thrust against time")
    if "trade" in records:
        with out.open("trade.png") as fh:
            figs.plot_payload_trade(records["trade"], fh)
    if "P4_gravity_turn" in solved:
        with out.open("loads.png") as fh:
            figs.plot_loads(of("P1", "P4_gravity_turn", "P4"), fh, **LIMITS,
                            title="loads: P1 (no limits) and P4 under them")
        with out.open("steering.png") as fh:
            figs.plot_steering(of("P4_gravity_turn", "P4"), fh,
                               title="P4: steering angle δ(t) while a motor burns")
    if "axial_trade" in records:
        with out.open("axial_trade.png") as fh:
            figs.plot_axial_trade(records["axial_trade"], fh)


def _p3_note(r) -> str:
    if r.get("payload_kg") is None:
        return (f"P3: no catalogue combination reaches the target for any payload of the "
                f"screen; the nearest misses by {r['best_miss_km']:.1f} km")
    return (f"P3: {'+'.join(r['motors'])} carries {r['payload_kg']:.1f} kg, the largest of the "
            f"{len(r['tried'])} best combinations of a screen of all 320 "
            f"({r['screen']['flights']:,} flights in {r['screen']['wall_s']:.1f} s)")


def _summary(records, target, scenario):
    rp, ra = float(target.rp_km), float(target.ra_km)
    omega = scenario.earth_rotation_rad_s
    lines = ["", f"launch site: latitude {float(scenario.latitude_deg):g} deg, longitude "
             f"{float(scenario.longitude_deg):g} deg, azimuth {float(scenario.azimuth_deg):g} "
             f"deg, " + (f"Earth turning at {omega:.7g} rad/s" if omega else
                         "non-rotating Earth"),
             f"target orbit: rp = {rp:.2f} km ({rp - aj.R_EARTH_KM:g} km), ra = {ra:.2f} km "
             f"({ra - aj.R_EARTH_KM:g} km); every optimum re-flown by fly at rtol 1e-12 and "
             "judged by the reach criterion:",
             f"status ok, |ra - {ra:.2f} km| <= {float(target.ra_tol_km):g} km, rp >= "
             f"{float(target.rp_min_km):g} km (docs/model.md, \"Target orbit\")", "",
             f"{'study':<6}{'payload kg':>11}{'gamma0':>8}{'Isp (s)':>22}{'mdot (kg/s)':>24}"
             f"{'coasts (s)':>16}{'stages (kg)':>22}{'reached':>9}{'dm/dra kg/km':>14}"
             f"{'wall s':>8}"]
    for key, r in records.items():
        if not isinstance(r, dict) or r.get("payload_kg") is None:
            continue
        isp = ",".join(f"{v:.1f}" for v in r["isp_s"])
        mdot = ",".join(f"{v:.1f}" for v in r["mdot_kgs"])
        stages = ",".join(f"{v:.0f}" for v in r["stage_kg"])
        lines.append(f"{key:<6}{r['payload_kg']:>11.2f}{r['gamma0_deg']:>8.2f}{isp:>22}"
                     f"{mdot:>24}{r['coast1_s']:>8.1f},{r['coast2_s']:<7.1f}{stages:>22}"
                     f"{str(r['reached']):>9}{r['multiplier_kg_per_km']:>14.4f}"
                     f"{r['wall_s']:>8.1f}")
    if "P3" in records:
        lines += ["", _p3_note(records["P3"])]
    if "trade" in records:
        lines += ["", "trade (P1, periapsis as in the target): " + ", ".join(
            f"ra {t['ra_alt_km']:g} km: {t['payload_kg']:.1f} kg" for t in records["trade"])]
    return "\n".join(lines)


def _run(args, out) -> int:
    t0 = time.perf_counter()
    progress, cfg = not args.no_progress, args.config
    if any(key.startswith("vehicle.") for key in cfg.given):
        print("note: [vehicle] does not apply here: the payload sits on top of the stages as "
              "built and the split is a design variable (docs/model.md, \"Payload\")",
              file=sys.stderr)
    for name in args.added:
        print(f"note: {name} comes too: "
              f"{', '.join(s for s in args.studies if name in STUDIES[s].needs)} starts from it",
              file=sys.stderr)
    done, solved, reused = _run_studies(args, out, cfg, progress)
    records = {name: stored["record"] for name, stored in done.items()}
    print("drawing the figures ...", file=sys.stderr, flush=True)
    _figures(out, solved, records, cfg)
    result = dict(
        target=dict(rp_km=float(cfg.target.rp_km), ra_km=float(cfg.target.ra_km),
                    inclination_deg=cfg.target.inclination_deg),
        criterion=cfg.target.criterion(),
        constraint="the flight ends in the target orbit (rp, ra) = (rp*, ra*); the reach "
                   "criterion then holds with its slack unused (docs/model.md, Payload)",
        provenance=provenance(cfg.catalogue, rtol=1e-12, optimiser_rtol=1e-10),
        site=dict(latitude_deg=float(cfg.scenario.latitude_deg),
                  longitude_deg=float(cfg.scenario.longitude_deg),
                  azimuth_deg=float(cfg.scenario.azimuth_deg),
                  earth_rotation_rad_s=cfg.scenario.earth_rotation_rad_s),
        config=cfg.record(), **records, computed=[s for s in done if s not in reused],
        reused=reused, limits=LIMITS, wall_s=time.perf_counter() - t0)
    print(_summary(records, cfg.target, cfg.scenario))
    # The result file last: its presence (with the manifest it brings) marks the run complete.
    out.write_json("result.json", result)
    print(f"\nwrote {args.out}/result.json, the study files and figures; total wall "
          f"{time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
