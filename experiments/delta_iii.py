"""Betts' Delta III ascent, the field's benchmark of multi-phase trajectory optimisation: nine
strap-on boosters in two groups, a core stage and a second stage with a free cutoff, from
28.5° N at rest on the turning Earth to a 24,361 km × 0.7308 orbit of given plane and
periapsis, with the largest final mass (docs/model.md, "Planet and staged vehicles" and
"Optimal ascent of a staged vehicle").

Reads the problem from a config file (default examples/delta_iii.toml) and writes into --out:
- result.json: final_mass_kg, tf_s, a_km, e, inclination_deg, raan_deg, argp_deg, wall_s
  (the solve, compiled), compile_s, and how the solve went;
- control.csv: t_s, phase, ux, uy, uz: the inertial unit thrust direction flown, at most 0.5 s
  apart and on both sides of every phase boundary (phases 1-4; x through the launch site at
  t = 0, z along the Earth's axis);
- ascent.png: altitude, speed, mass and the steering angles against time.
"""

import math
import sys
from pathlib import Path

import jax
import numpy as np

import ascent_jax  # noqa: F401  (float64)
from ascent_jax.cli import ScriptParser, run_script
from ascent_jax.design import AscentSolver, ascent_guess, solve_ascent
from ascent_jax.flight import fly_staged
from ascent_jax.io import OutputFolder, load_staged_config, provenance
from ascent_jax.plotting import plot_staged_ascent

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
    args = p.parse_args(argv)
    if args.knots is not None and args.knots < 2:
        p.error(f"--knots = {args.knots} is outside the valid range [2, inf)")
    try:
        args.problem = load_staged_config(args.config)
    except (OSError, ValueError) as err:
        p.error(str(err))
    if args.problem.target is None:
        p.error(f"--config = {args.config} has no [target]; the ascent needs an orbit to reach")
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
                       solver=AscentSolver(n_knots=n_knots))
    tau = np.diff(np.asarray(res.flight.t_s))
    n_dense = int(math.ceil(float(np.max(tau)) / CONTROL_SPACING_S)) + 1
    dense = jax.jit(lambda d: fly_staged(cfg.vehicle, d, site=cfg.site, planet=cfg.planet,
                                         rtol=1e-12, atol=1e-12, n_save=n_dense))(res.design)
    el = dense.elements
    document = dict(
        final_mass_kg=float(dense.final_mass_kg), tf_s=float(dense.t_s[-1]),
        a_km=float(el.a_km), e=float(el.e),
        inclination_deg=float(np.rad2deg(el.inclination_rad)),
        raan_deg=float(np.rad2deg(el.raan_rad)), argp_deg=float(np.rad2deg(el.argp_rad)),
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
    path = out.write_json("result.json", document)
    print(f"final mass {document['final_mass_kg']:.4f} kg ({document['relative_to_published']:+.2e}"
          f" against the published {PUBLISHED_FINAL_MASS_KG} kg), tf {document['tf_s']:.3f} s; "
          f"a {document['a_km']:.3f} km, e {document['e']:.7f}, i "
          f"{document['inclination_deg']:.5f}, raan {document['raan_deg']:.5f}, argp "
          f"{document['argp_deg']:.5f} deg")
    print(f"{'converged' if res.converged else 'NOT converged: ' + res.message} in "
          f"{res.iterations} iterations; solve {res.wall_s:.2f} s, compile {res.compile_s:.1f} s;"
          f" wrote {path}, control.csv and ascent.png")
    return 0 if res.converged else 1


if __name__ == "__main__":
    sys.exit(run_script(main))
