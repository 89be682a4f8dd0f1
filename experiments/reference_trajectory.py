"""The study's reference ascent: the minimum-effort 2PBVP, the reference flight that flies its
u1*(t) through the equations of motion, and the reference thrust profile (docs/model.md,
"Reference trajectory").

    python experiments/reference_trajectory.py --out DIR [--tf S | --gamma0 DEG] [--v0 KMS]

Writes into DIR: Figs 6a–d (u1, γ, v, h against time), Fig 8 (reference trajectory), Fig 9
(reference thrust), reference.json (the solution, the reference flight's final state and
orbit, the mode used, and the tf whose γ(0) is the study's 70.1°), reference_trajectory.csv
(downrange_km, altitude_km: the input of `reproduce_study.py --reference`), and
gamma0_vs_tf.csv/.png over tf = 300..800 s with the 70.1° crossing marked.
"""

import sys
import time

import numpy as np

import ascent_jax as aj
import ascent_jax.plotting as figs
from ascent_jax.cli import ScriptParser, run_script

# Before any array is made: one XLA host device per core (unless XLA_FLAGS is set).
aj.use_all_cores()

# Study Table 4: the study's reference flight ends here (docs/model.md, "Orbit").
STUDY_REFERENCE_END = dict(r_km=6580.793, V_kms=7.75276, gamma_deg=0.21)
# The study states that tf = 555 s yields γ(0) = 70.1° (docs/model.md, "Reference trajectory").
STUDY_TF_S, STUDY_GAMMA0_DEG = 555.0, 70.1


def parse_args(argv=None):
    p = ScriptParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="results/reference", help="output folder")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--tf", type=float, default=None, help="final time, s (default 555)")
    mode.add_argument("--gamma0", type=float, default=None,
                      help="solve for the tf whose optimal γ(0) is this, deg (e.g. 70.1)")
    p.add_argument("--v0", type=float, default=None,
                   help="launch speed, km/s (default: [scenario] v0_kms of --config, 0.01)")
    p.add_argument("--tf-grid", default="300:800:25",
                   help="START:STOP:STEP of the γ(0)–tf curve, s (default 300:800:25)")
    args = p.parse_args(argv)
    # Every input is checked before any work (the solve takes seconds).
    args.tf_grid_s = tf_grid(p, args.tf_grid)
    # The 2PBVP has no vehicle, atmosphere or catalogue: of a configuration only the launch
    # speed applies (docs/model.md, "Reference trajectory").
    if args.v0 is None:
        args.v0 = float(args.config.scenario.v0_kms)
    ignored = sorted(k for k in args.config.given if k != "scenario.v0_kms")
    if ignored:
        print(f"note: --config: {', '.join(ignored)} do not apply to the reference problem",
              file=sys.stderr)
    return args


def tf_grid(parser, text):
    """The --tf-grid START:STOP:STEP as its inclusive grid, s; one-line error (exit 2) naming
    the field otherwise."""
    try:
        start, stop, step = (float(v) for v in text.split(":"))
    except ValueError:
        parser.error(f"--tf-grid = {text!r} is not START:STOP:STEP (three numbers, s)")
    if not start > 0:
        parser.error(f"--tf-grid = {text!r}: START {start:g} is outside the valid range "
                     "(0, inf)")
    try:
        return aj.coast_grid(start, stop, step, field="--tf-grid")
    except ValueError as err:
        parser.error(str(err))


def gamma0_curve(tfs, v0):
    """γ(0) at each tf, by continuation: each solve starts from the previous solution."""
    rows, guess = [], None
    for tf in tfs:
        sol = aj.solve_reference(float(tf), v0_kms=v0, guess=guess)
        ok = bool(sol.ok)
        rows.append((float(tf), float(sol.gamma0_deg) if ok else float("nan"),
                     aj.bvp_status_name(sol.status)))
        guess = sol if ok else guess
    return rows


def main(argv=None):
    args = parse_args(argv)
    # Checked before any work, held for the run: a second run into the folder refuses.
    with aj.io.OutputFolder(args.out, result="reference.json") as out:
        return _run(args, out)


def _gamma0_figure(args, sol, out, written):
    """γ(0) against tf over --tf-grid, with the tf whose γ(0) is the study's 70.1°: this run's
    solution in --gamma0 70.1 mode, else solved for (a few seconds)."""
    curve = gamma0_curve(args.tf_grid_s, args.v0)
    out.write_csv("gamma0_vs_tf.csv", ["tf_s", "gamma0_deg", "status"], curve)
    at_study = (sol if args.gamma0 == STUDY_GAMMA0_DEG
                else aj.solve_reference_for_gamma0(STUDY_GAMMA0_DEG, v0_kms=args.v0))
    crossing = float(at_study.tf) if bool(at_study.ok) else None
    with out.open("gamma0_vs_tf.png") as fh:
        written.append(figs.gamma0_vs_tf(
            [r[0] for r in curve], [r[1] for r in curve], fh, target_deg=STUDY_GAMMA0_DEG,
            crossing_tf_s=crossing, used=(float(sol.tf), float(sol.gamma0_deg)),
            study=(STUDY_TF_S, STUDY_GAMMA0_DEG)))
    print(f"gamma(0) = {STUDY_GAMMA0_DEG:g} deg needs tf = "
          + (f"{crossing:.2f} s" if crossing is not None
             else f"(not found: {aj.bvp_status_name(at_study.status)})")
          + f" (V0 = {args.v0:g} km/s); the study states tf = {STUDY_TF_S:g} s")
    return curve, at_study, crossing


def _run(args, out):
    t0 = time.perf_counter()
    print("solving the 2PBVP (compiling first) ...", flush=True)
    if args.gamma0 is not None:
        sol = aj.solve_reference_for_gamma0(args.gamma0, v0_kms=args.v0)
        mode = f"tf for gamma(0) = {args.gamma0:g} deg"
    else:
        tf = 555.0 if args.tf is None else args.tf
        sol = aj.solve_reference(tf, v0_kms=args.v0, continuation_from=400.0 if tf > 400 else None)
        mode = f"given tf = {tf:g} s"
    print(f"2PBVP ({mode}, V0 = {args.v0:g} km/s): {aj.bvp_status_name(sol.status)}, "
          f"tf = {float(sol.tf):.3f} s, gamma(0) = {float(sol.gamma0_deg):.4f} deg, "
          f"residual {float(sol.residual_norm):.2e} ({time.perf_counter() - t0:.1f} s)")
    if not bool(sol.ok):
        print(f"error: the 2PBVP did not converge: {sol.message}", file=sys.stderr)
        return 1

    traj = sol.evaluate(np.linspace(0.0, float(sol.tf), 561))
    flight = aj.reference_flight(sol)
    final, orbit = flight.final, flight.orbit
    written = figs.bvp_histories(traj, out, label=mode)
    with out.open("fig8_reference_trajectory.png") as fh:
        written.append(figs.reference_trajectory(flight, fh))
    with out.open("fig9_reference_thrust.png") as fh:
        written.append(figs.reference_thrust(flight, fh))

    x, h = (np.asarray(a) for a in flight.altitude_vs_downrange())
    rows = [[f"{row[0]:.6f}", f"{row[1]:.6f}", f"{row[2]:.6f}", f"{row[3]:.6f}", int(row[4])]
            for row in zip(np.asarray(flight.t_s), x, h, np.asarray(flight.thrust_kN),
                           np.asarray(flight.stage), strict=True)]
    out.write_csv("reference_trajectory.csv",
                  ["t_s", "downrange_km", "altitude_km", "thrust_kN", "stage"], rows)

    print(f"solving the gamma(0)-tf curve over tf = {args.tf_grid} s, one 2PBVP per tf "
          "...", flush=True)
    curve, at_study, crossing = _gamma0_figure(args, sol, out, written)

    gamma_f = float(np.rad2deg(final.gamma_rad))
    record = {
        "mode": mode,
        "solution": sol.record(),
        "v0_kms": args.v0,
        "reference_flight": {
            "r_km": float(final.r_km), "V_kms": float(final.V_kms), "gamma_deg": gamma_f,
            "m_kg": float(final.m_kg), "x_km": float(final.x_km),
            "a_km": float(orbit.a_km), "e": float(orbit.e), "h_km2s": float(orbit.h_km2s),
            "rp_km": float(orbit.rp_km), "ra_km": float(orbit.ra_km),
            "burnout_t_s": [float(b) if np.isfinite(b) else None
                            for b in np.asarray(flight.burnout_t_s)],
            "propellant_exhausted": bool(flight.propellant_exhausted),
            "negative_thrust": bool(flight.negative_thrust),
            "isp_guess_s": np.asarray(aj.catalogue_mean_isp()).tolist(),
        },
        "study_table4_end": STUDY_REFERENCE_END,
        "tf_for_study_gamma0": dict(gamma0_deg=STUDY_GAMMA0_DEG, tf_s=crossing,
                                    status=aj.bvp_status_name(at_study.status),
                                    study_tf_s=STUDY_TF_S),
        "gamma0_vs_tf": [dict(tf_s=a, gamma0_deg=b if np.isfinite(b) else None, status=c)
                         for a, b, c in curve],
    }
    # The result file last: its presence means the run is complete.
    out.write_json("reference.json", record)
    print(f"reference flight end: r = {float(final.r_km):.3f} km, V = {float(final.V_kms):.5f} "
          f"km/s, gamma = {gamma_f:.4f} deg (study Table 4: 6580.793, 7.75276, 0.21)")
    print(f"orbit: a = {float(orbit.a_km):.3f} km, e = {float(orbit.e):.4f}; burnouts "
          f"{np.round(np.asarray(flight.burnout_t_s), 2).tolist()} s; propellant exhausted: "
          f"{bool(flight.propellant_exhausted)}; braking asked: {bool(flight.negative_thrust)}")
    print(f"wrote {len(written) + 3} files to {args.out} in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    sys.exit(run_script(main))
