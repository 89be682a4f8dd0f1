"""Betts' Delta III ascent, the field's benchmark of multi-phase trajectory optimisation: nine
strap-on boosters in two groups, a core stage and a second stage with a free cutoff, from
28.5° N at rest on the turning Earth to a 24,361 km × 0.7308 orbit of given plane and
periapsis, with the largest final mass (docs/model.md, "Planet and staged vehicles" and
"Optimal ascent of a staged vehicle").

Reads the problem from a config file (default examples/delta_iii.toml) and writes into --out:
- result.json: final_mass_kg, tf_s, a_km, e, inclination_deg, raan_deg, argp_deg, the loads'
  peaks (max_q_kPa, max_axial_g and when), wall_s (the solve, compiled), compile_s, and how
  the solve went;
- control.csv: t_s, phase, ux, uy, uz: the inertial unit thrust direction flown, at most 0.5 s
  apart and on both sides of every phase boundary (phases 1-4; x through the launch site at
  t = 0, z along the Earth's axis);
- ascent.png: altitude, speed, mass and the steering angles against time.

--max-q KPA and --max-axial G limit every phase's peak dynamic pressure and axial load
(docs/model.md, "Loads of a staged vehicle"). With --monte-carlo N it then flies N dispersed
copies of the optimum open loop (the same cutoff and attitude program; docs/model.md,
"Dispersions of a staged vehicle") and writes:
- dispersion.json: the insertion probability with its Wilson 95 % interval, the dispersions,
  the tolerances and the 50/95/99th percentiles of each element's miss;
- samples.csv: sample, every dispersed parameter, status, inserted, the five elements;
- dispersion.png: each element's miss, the tolerance band shaded.
"""

import math
import sys
from pathlib import Path

import jax
import numpy as np

import ascent_jax  # noqa: F401  (float64)
from ascent_jax.batch import default_staged_dispersions, load_dispersions, staged_monte_carlo
from ascent_jax.cli import ScriptParser, run_script
from ascent_jax.design import AscentSolver, ascent_guess, solve_ascent
from ascent_jax.flight import fly_staged
from ascent_jax.io import OutputFolder, load_staged_config, provenance
from ascent_jax.model import STAGED_PARAMETERS
from ascent_jax.plotting import plot_staged_ascent, plot_staged_dispersion

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_CONFIG = ROOT / "examples" / "delta_iii.toml"
CONTROL_SPACING_S = 0.5
"""control.csv's samples are at most this far apart, s."""
PUBLISHED_FINAL_MASS_KG = 7529.712287
"""The final mass YAPSS's own test asserts for this problem (GPOPS-II reports 7529.7123 kg)."""


def parse_args(argv=None):
    p = ScriptParser(description=__doc__, study_config=False)
    p.add_argument("--config", default=str(DEFAULT_CONFIG), metavar="FILE",
                   help="the problem: a staged-vehicle TOML (default: examples/delta_iii.toml)")
    p.add_argument("--out", default="results/delta_iii",
                   help="output directory (default: results/delta_iii)")
    p.add_argument("--knots", type=int, default=None, metavar="K",
                   help="attitude knots per phase (default: the config's [solver] n_knots)")
    p.add_argument("--max-q", type=float, default=None, metavar="KPA",
                   help="limit every phase's peak dynamic pressure, kPa (default: none)")
    p.add_argument("--max-axial", type=float, default=None, metavar="G",
                   help="limit every phase's peak axial load, g0 (default: none)")
    p.add_argument("--monte-carlo", type=int, default=0, metavar="N",
                   help="then fly N dispersed copies of the optimum open loop (default 0: none)")
    p.add_argument("--seed", type=int, default=0, help="the dispersions' random seed (0)")
    p.add_argument("--dispersions", default=None, metavar="FILE",
                   help="a dispersion TOML of the staged parameters (isp_scale1, "
                        "structure2_kg, drag_coefficient, density_scale, ...; default: "
                        "docs/model.md's, 'Dispersions of a staged vehicle')")
    args = p.parse_args(argv)
    if args.knots is not None and args.knots < 2:
        p.error(f"--knots = {args.knots} is outside the valid range [2, inf)")
    for flag, value in (("--max-q", args.max_q), ("--max-axial", args.max_axial)):
        if value is not None and not 0 < value < math.inf:
            p.error(f"{flag} = {value:g} is outside the valid range (0, inf)")
    if not 0 <= args.monte_carlo <= 10_000_000:
        p.error(f"--monte-carlo = {args.monte_carlo} is outside the valid range [0, 10000000]")
    if not 0 <= args.seed < 2**63:
        p.error(f"--seed = {args.seed} is outside the valid range [0, 2**63 - 1]")
    try:
        args.problem = load_staged_config(args.config)
    except (OSError, ValueError) as err:
        p.error(str(err))
    if args.problem.target is None:
        p.error(f"--config = {args.config} has no [target]; the ascent needs an orbit to reach")
    try:
        args.spec = (default_staged_dispersions(args.problem.vehicle) if args.dispersions is None
                     else load_dispersions(args.dispersions, STAGED_PARAMETERS))
    except (OSError, ValueError) as err:
        p.error(str(err))
    return args


def control_rows(flight) -> list[tuple]:
    """(t_s, phase, ux, uy, uz) of every sample of a flight flown with samples."""
    t = np.asarray(flight.t_samples)
    u = np.asarray(flight.direction_samples)
    return [(float(t[p, k]), p + 1, *map(float, u[p, k])) for p in range(t.shape[0])
            for k in range(t.shape[1])]


def main(argv=None) -> int:
    args = parse_args(argv)
    with OutputFolder(args.out, result="result.json") as out:
        return _run(args, out)


def _run(args, out) -> int:
    cfg = args.problem
    n_knots = args.knots or cfg.n_knots
    print(f"solving {Path(args.config).name}: {cfg.vehicle.n_stages} stages, {n_knots} attitude "
          "knots per phase (the first run compiles for about 10 s) ...", flush=True)
    guess = ascent_guess(cfg.vehicle, n_knots)
    res = solve_ascent(cfg.vehicle, cfg.target, site=cfg.site, planet=cfg.planet, guess=guess,
                       solver=AscentSolver(n_knots=n_knots, max_q_kPa=args.max_q,
                                           max_axial_g=args.max_axial))
    tau = np.diff(np.asarray(res.flight.t_s))
    n_dense = int(math.ceil(float(np.max(tau)) / CONTROL_SPACING_S)) + 1
    dense = jax.jit(lambda d: fly_staged(cfg.vehicle, d, site=cfg.site, planet=cfg.planet,
                                         rtol=1e-12, atol=1e-12, n_save=n_dense,
                                         n_peak=65))(res.design)
    el = dense.elements
    document = dict(
        final_mass_kg=float(dense.final_mass_kg), tf_s=float(dense.t_s[-1]),
        a_km=float(el.a_km), e=float(el.e),
        inclination_deg=float(np.rad2deg(el.inclination_rad)),
        raan_deg=float(np.rad2deg(el.raan_rad)), argp_deg=float(np.rad2deg(el.argp_rad)),
        max_q_kPa=float(dense.loads.max_q_kPa), max_q_t_s=float(dense.loads.max_q_t_s),
        max_axial_g=float(dense.loads.max_axial_g),
        max_axial_t_s=float(dense.loads.max_axial_t_s),
        limits=dict(max_q_kPa=args.max_q, max_axial_g=args.max_axial),
        min_altitude_km=res.min_altitude_km,
        wall_s=res.wall_s, compile_s=res.compile_s, converged=res.converged,
        message=res.message, iterations=res.iterations, max_residual=res.max_residual,
        n_knots=n_knots, cutoff_s=np.asarray(res.design.free).tolist(),
        published_final_mass_kg=PUBLISHED_FINAL_MASS_KG,
        relative_to_published=float(dense.final_mass_kg) / PUBLISHED_FINAL_MASS_KG - 1.0,
        target={n: getattr(cfg.target, n) for n in cfg.target.names},
        attitude=dict(pitch_deg=np.asarray(res.design.attitude.pitch_deg).tolist(),
                      heading_deg=np.asarray(res.design.attitude.heading_deg).tolist()),
        model='docs/model.md, "Optimal ascent of a staged vehicle"',
        config=cfg.record, provenance=provenance(rtol=1e-12))
    out.write_csv("control.csv", ("t_s", "phase", "ux", "uy", "uz"), control_rows(dense))
    with out.open("ascent.png") as fh:
        plot_staged_ascent(dense, cfg.planet, fh, title=f"Delta III ascent: final mass "
                           f"{document['final_mass_kg']:.3f} kg")
    print(f"final mass {document['final_mass_kg']:.4f} kg ({document['relative_to_published']:+.2e}"
          f" against the published {PUBLISHED_FINAL_MASS_KG} kg), tf {document['tf_s']:.3f} s; "
          f"a {document['a_km']:.3f} km, e {document['e']:.7f}, i "
          f"{document['inclination_deg']:.5f}, raan {document['raan_deg']:.5f}, argp "
          f"{document['argp_deg']:.5f} deg; max q {document['max_q_kPa']:.2f} kPa at "
          f"{document['max_q_t_s']:.1f} s, max axial {document['max_axial_g']:.3f} g0 at "
          f"{document['max_axial_t_s']:.1f} s")
    print(f"{'converged' if res.converged else 'NOT converged: ' + res.message} in "
          f"{res.iterations} iterations; solve {res.wall_s:.2f} s, compile {res.compile_s:.1f} s",
          flush=True)
    if args.monte_carlo:
        document["dispersion"] = _dispersion(args, cfg, res.design, out)
    path = out.write_json("result.json", document)
    print(f"wrote {path}, control.csv, ascent.png"
          f"{', dispersion.json, samples.csv and dispersion.png' if args.monte_carlo else ''}")
    return 0 if res.converged else 1


def _dispersion(args, cfg, design, out) -> dict:
    """Fly the dispersed copies, write dispersion.json and samples.csv, and return the
    summary for result.json."""
    n = args.monte_carlo

    def progress(done, total):
        print(f"  {done}/{total} dispersed flights", flush=True)

    print(f"flying {n} dispersed copies open loop (seed {args.seed}) ...", flush=True)
    mc = staged_monte_carlo(cfg.vehicle, design, cfg.target, args.spec, n=n, seed=args.seed,
                            site=cfg.site, planet=cfg.planet, progress=progress)
    lo, hi = mc.interval
    el = mc.flight.elements
    elements = dict(a_km=np.asarray(el.a_km), e=np.asarray(el.e),
                    inclination_deg=np.rad2deg(np.asarray(el.inclination_rad)),
                    raan_deg=np.rad2deg(np.asarray(el.raan_rad)),
                    argp_deg=np.rad2deg(np.asarray(el.argp_rad)))
    names = list(mc.samples)
    status = np.asarray(mc.flight.status)
    rows = [(i, *(float(mc.samples[k][i]) for k in names), int(status[i]),
             int(mc.inserted[i]), *(float(v[i]) for v in elements.values())) for i in range(n)]
    out.write_csv("samples.csv", ("sample", *names, "status", "inserted", *elements), rows)
    with out.open("dispersion.png") as fh:
        plot_staged_dispersion(mc, fh, title=f"Delta III, {n} dispersed copies open loop: "
                               f"P(insert) = {mc.probability:.4f}")
    summary = dict(n=n, seed=args.seed, probability=mc.probability, interval=[lo, hi])
    out.write_json("dispersion.json", dict(
        **summary,
        open_loop=True, dispersions=mc.dispersions.as_dict(),
        tolerances={k: mc.tolerances[k] for k in cfg.target.names},
        miss_percentiles={k: dict(zip(("p50", "p95", "p99"),
                                      np.percentile(np.abs(v), [50, 95, 99]).tolist(),
                                      strict=True))
                          for k, v in mc.misses.items()},
        wall_s=mc.wall_s, model='docs/model.md, "Dispersions of a staged vehicle"'))
    print(f"inserted {int(np.sum(mc.inserted))} of {n} open loop: P = {mc.probability:.4f} "
          f"(95 % {lo:.4f} .. {hi:.4f}) in {mc.wall_s:.2f} s")
    return summary


if __name__ == "__main__":
    sys.exit(run_script(main))
