"""Closed-loop guidance against the default dispersions: how likely is orbit, guided and not?

Starts from the largest-payload design P1 (`maximize_payload` from the study-(b) design, as
`experiments/max_payload.py` computes it) and gives up a payload margin (--margin, kg) so that
the dispersed upper stages have energy to spare. The guidance (docs/model.md, "Ignition
triggers" and "Closed-loop steering"):
- stages 2 and 3 ignite on their Keplerian apoapsis lead, each lead that of P1's own flight
  at its ignition (so the guidance flies P1's nominal flight as designed);
- both burns are steered in 1 s cycles; stage 2 aims its coast's apoapsis at the target's,
  stage 3 the orbit, spending what energy it has beyond it in yaw.

Both runs fly the same --n samples (seed --seed) of the default dispersions. Writes into --out:
- result.json: `design` (the flown design), `guidance`, and for `guided` and `unguided`:
  probability, interval (Wilson 95 %), n, wall_s and the 1 % and 99 % percentiles of rp and ra;
- samples.csv: the guided run's samples (parameters, outcome, ignition2_s, ignition3_s);
- controls.csv: sample, stage, t_s, angle_deg, rate_deg_s, yaw_deg of every guidance cycle of
  the first 1,000 samples and of every sample that missed;
- apsides.png: periapsis against apoapsis of both runs, with the reach box.
"""

import dataclasses
import sys
import time

import numpy as np

import ascent_jax as aj
from ascent_jax.batch import CONTROL_COLUMNS
from ascent_jax.cli import ScriptParser, run_script
from ascent_jax.io import OutputFolder, provenance
from ascent_jax.model import Guidance, Ignition, trigger_margin
from ascent_jax.plotting import plot_guided_apsides

STUDY_B = aj.Design([272.3286432953248, 256.2533361994807, 279.9937199588445],
                    [220.30767975317565, 625.6046081598739, 119.95316425361928],
                    [138.63762859837982, 130.64503510344122])
"""The study-(b) design P1 starts from (as in experiments/max_payload.py)."""
OUTCOMES = ("status", "rp_km", "ra_km", "inserted", "ignition2_s", "ignition3_s")


def parse_args(argv=None):
    p = ScriptParser(description=__doc__)
    p.add_argument("--out", default="results/guided_insertion",
                   help="output directory (default: results/guided_insertion)")
    p.add_argument("--n", type=int, default=100_000, help="samples per run (default 100000)")
    p.add_argument("--seed", type=int, default=0, help="the dispersions' seed (default 0)")
    p.add_argument("--margin", type=float, default=15.0, metavar="KG",
                   help="payload given up from P1, kg (default 15)")
    args = p.parse_args(argv)
    if not 1 <= args.n <= 10_000_000:
        p.error(f"--n = {args.n} is outside the valid range [1, 10000000]")
    if not 0 <= args.seed < 2**63:
        p.error(f"--seed = {args.seed} is outside the valid range [0, 2**63 - 1]")
    if not 0.0 <= args.margin < 140.0:
        p.error(f"--margin = {args.margin:g} is outside the valid range [0, 140) kg")
    return args


def nominal_leads(design, vehicle, scenario) -> tuple[float, float]:
    """The apoapsis lead (s) of stages 2 and 3 at their ignition in the open-loop flight."""
    flight = aj.fly(design, vehicle, scenario, rtol=1e-12, atol=1e-12)
    end, mu = flight.phase_end, float(scenario.mu_km3_s2)
    leads = []
    for i in aj.COAST_PHASES:  # each coast ends at the next stage's ignition
        r, v, g = (float(a[i]) for a in (end.r_km, end.V_kms, end.gamma_rad))
        leads.append(float(trigger_margin(1, 0.0, r, v * np.sin(g), v * np.cos(g), mu)))
    return leads[0], leads[1]


def run_summary(result) -> dict:
    orbit = result.flight.orbit
    rp, ra = (np.asarray(a, dtype=float) for a in (orbit.rp_km, orbit.ra_km))
    # nearest-rank percentiles, so that an unbound orbit (ra = inf) is a value, not a NaN
    pct = {f"{name}_p{q:02d}": float(np.percentile(v, q, method="nearest"))
           for name, v in (("rp_km", rp), ("ra_km", ra)) for q in (1, 99)}
    low, high = result.interval
    return dict(probability=result.probability, interval=[low, high], n=result.n,
                wall_s=result.wall_s, compile_s=result.compile_s, run_s=result.run_s,
                statuses=result.status_counts(), **pct)


def sample_rows(result):
    f = result.flight
    names = [aj.status_name(s) for s in range(5)]
    cols = [np.asarray(v) for v in result.samples.values()]
    rp, ra = np.asarray(f.orbit.rp_km), np.asarray(f.orbit.ra_km)
    ign = np.asarray(f.ignition_t_s)
    for i in range(result.n):
        yield [str(i), *(repr(float(c[i])) for c in cols), names[int(f.status[i])],
               repr(float(rp[i])), repr(float(ra[i])), str(bool(result.inserted[i])).lower(),
               repr(float(ign[i, 0])), repr(float(ign[i, 1]))]


def main(argv=None) -> int:
    args = parse_args(argv)
    with OutputFolder(args.out, result="result.json") as out:
        return _run(args, out)


def _run(args, out) -> int:
    cfg = args.config
    print("P1: the largest payload of the study-(b) design ...", flush=True)
    p1 = aj.maximize_payload(STUDY_B, target=cfg.target, scenario=cfg.scenario, desc="P1")
    vehicle = dataclasses.replace(p1.vehicle, payload_kg=p1.vehicle.payload_kg - args.margin)
    lead2, lead3 = nominal_leads(p1.design, p1.vehicle, p1.scenario)
    guidance = Guidance.for_target(cfg.target, Ignition("apoapsis_lead", lead2),
                                   Ignition("apoapsis_lead", lead3), steer=(2, 3))
    guided_scenario = dataclasses.replace(p1.scenario, guidance=guidance)
    print(f"P1 {float(p1.payload_kg):.2f} kg; flying {float(vehicle.payload_kg):.2f} kg "
          f"(margin {args.margin:g} kg), leads {lead2:.3f} s and {lead3:.3f} s", flush=True)
    runs = {}
    for name, scenario in (("unguided", p1.scenario), ("guided", guided_scenario)):
        t0 = time.perf_counter()
        runs[name] = aj.monte_carlo(p1.design, n=args.n, seed=args.seed, vehicle=vehicle,
                                    scenario=scenario, target=cfg.target, progress=True)
        r = runs[name]
        print(f"{name}: P(insert) {r.probability:.5f} (95 % {r.interval[0]:.5f} .. "
              f"{r.interval[1]:.5f}) in {time.perf_counter() - t0:.1f} s", flush=True)
    guided = runs["guided"]
    out.write_csv("samples.csv", ("sample", *guided.samples, *OUTCOMES), sample_rows(guided))
    out.write_csv("controls.csv", CONTROL_COLUMNS, guided.control_rows())
    with out.open("apsides.png") as fh:
        plot_guided_apsides(runs, fh, title=f"P1 less {args.margin:g} kg, {args.n:,} dispersed "
                            "samples: unguided and guided")
    steering = p1.scenario.steering
    document = dict(
        design=dict(isp_s=np.asarray(p1.design.isp_s).tolist(),
                    mdot_kgs=np.asarray(p1.design.mdot_kgs).tolist(),
                    coast1_s=float(p1.design.coast_s[0]), coast2_s=float(p1.design.coast_s[1]),
                    gamma0_deg=float(p1.scenario.gamma0_deg),
                    payload_kg=float(vehicle.payload_kg),
                    stage_kg=(np.asarray(vehicle.propellant_kg)
                              + np.asarray(vehicle.structure_kg)).tolist(),
                    steering=None if steering is None else dict(
                        t_s=np.asarray(steering.t_s).tolist(),
                        angle_deg=np.asarray(steering.angle_deg).tolist())),
        p1_payload_kg=float(p1.payload_kg), margin_kg=args.margin,
        guidance=guidance.record(), seed=args.seed,
        guided=run_summary(guided), unguided=run_summary(runs["unguided"]),
        target=dict(rp_km=float(cfg.target.rp_km), ra_km=float(cfg.target.ra_km)),
        criterion=cfg.target.criterion(), config=cfg.record(), provenance=provenance(rtol=1e-8),
        model='docs/model.md, "Ignition triggers" and "Closed-loop steering"')
    path = out.write_json("result.json", document)
    print(f"wrote {path}, samples.csv, controls.csv, apsides.png")
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
