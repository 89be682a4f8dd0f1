"""Grains designed to the required thrust profile, the study's future work (docs/model.md,
"Grain design"), flown to the target orbit.

1. The 2PBVP's reference ascent (tf 555 s) gives each stage's required thrust T_ref(t).
2. Each stage becomes a stack of identical BATES segments of the vehicle's diameter (0.55 m)
   in one propellant, holding the stage's propellant exactly, with the chamber under
   --max-pressure and the port at least --min-port-ratio times the throat (openMotor's
   guideline, 2): `fit_grain` fits the core and the throat so that the thrust follows T_ref
   (at the reference's ambient pressure) as closely as that geometry allows. Segments longer
   than openMotor accepts (3 m) are designed again as more segments, an exit wider than the
   grain with a smaller area ratio (8 for stage 1 and 25 above to start from), and of the
   segment counts tried (--counts: the fewest that fit and multiples of it) the buildable
   fit closest to T_ref is kept.
3. The vehicle flies the three grains (`Design.from_motors`), and `optimize_design` moves the
   two coasts, the launch angle and a steering program's angles (docs/model.md, "Steering and
   limits") toward the target orbit by gradients, from no coast, the reference's launch
   angle and no steering; the best design is re-flown at rtol 1e-12 and judged by the reach
   criterion. Each steering angle lies in [-30, 1] deg, so that at the highest launch angle
   (89 deg) the thrust leaves the pad at most vertical.
4. The re-flown flight's heading is checked: a flight-path angle past 90 deg means the vehicle
   flies backwards, which is not a real ascent. The steering angle is measured from the
   velocity, so near the vertical the bound above does not prevent it: the run says so in
   result.json (flies_backwards, max_gamma_deg) and with a warning on stderr. Measured
   2026-12-25: the default run passes 90 deg (95.3 deg at most, from 2.1 s to 29.4 s) and
   reaches the orbit 2,616 km downrange (docs/model.md, "Grain design").

Writes DIR/stage1.ric, stage2.ric, stage3.ric (openMotor files of the grains), the figures
grain_thrust.png, grain_sections.png and trajectory.png, and DIR/result.json (written last:
its presence means the run is complete) with reached, flies_backwards, max_gamma_deg,
downrange_km, coast1_s, coast2_s, gamma0_deg, payload_kg and, per stage, the fit's status,
RMS error and peak chamber pressure.

The default propellant is an assumption (examples/motors/slow_composite.toml): the composite
of the examples with a burn rate an eighth as fast, because at the composite's own rate no
0.55 m grain of stage 1 meets the port guideline (docs/model.md, "Grain design").

    python experiments/design_grains.py --out results/design_grains

Measured on a 2-core machine shared with other work: about 2 min (100 s) with a warm
compilation cache, about 4 min (219 s) with none (--no-cache).
"""

import math
import sys
import time
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np

import ascent_jax as aj
from ascent_jax import Design, fly, optimize_design, status_name
from ascent_jax.cli import ScriptParser, run_script
from ascent_jax.design import STEERING_BOUNDS_DEG
from ascent_jax.io import OutputFolder, provenance
from ascent_jax.model import ambient_pressure_Pa, motors
from ascent_jax.plotting import (
    plot_grain_sections,
    plot_grain_thrust,
    plot_trajectory_against_reference,
)

aj.use_all_cores()

DEFAULT_PROPELLANT = Path(__file__).resolve().parent.parent / "examples" / "motors" / \
    "slow_composite.toml"
# openMotor's longest grain (motorlib's grain length property): a longer segment would load
# as another motor.
MAX_SEGMENT_M = motors.OPENMOTOR_RANGES["grain length"][1]
CONFIRM_RTOL = 1e-12


def parse_args(argv=None):
    p = ScriptParser(description=__doc__)
    p.add_argument("--out", default="results/design_grains",
                   help="output directory (default: results/design_grains)")
    p.add_argument("--propellant", default=str(DEFAULT_PROPELLANT), metavar="FILE",
                   help="a grain motor file (.toml or .ric) whose propellant every stage "
                        "burns (default: examples/motors/slow_composite.toml)")
    p.add_argument("--tf", type=float, default=555.0,
                   help="final time of the reference 2PBVP, s (default: 555)")
    p.add_argument("--diameter", type=float, default=0.55,
                   help="the grains' outer diameter, m, at most the vehicle's 0.55 (default)")
    p.add_argument("--max-pressure", type=float, default=7e6,
                   help="chamber-pressure limit, Pa (default: 7e6)")
    p.add_argument("--min-port-ratio", type=float, default=2.0,
                   help="smallest port-to-throat area ratio, enforced (default: 2)")
    p.add_argument("--segments", type=int, nargs=3, default=(10, 2, 1), metavar="N",
                   help="BATES segments of stages 1, 2, 3 to start from (default: 10 2 1; "
                        "more where a segment would be longer than 3 m, openMotor's limit)")
    p.add_argument("--counts", type=int, default=3,
                   help="segment counts tried per stage: the fewest that fit, and its multiples "
                        "up to this many (default: 3)")
    p.add_argument("--samples", type=int, default=60,
                   help="reference thrust samples per stage that the fit follows (default: 60)")
    p.add_argument("--max-iter", type=int, default=300,
                   help="optimiser steps of the orbit closure (default: 300)")
    p.add_argument("--steering-knots", type=float, nargs="+", metavar="T",
                   default=(0.0, 10.0, 25.0, 50.0, 80.0, 110.0),
                   help="knot times of the steering program the closure shapes, s from launch "
                        "(default: 0 10 25 50 80 110; its angles start at 0)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    args = p.parse_args(argv)
    checks = [("--tf", args.tf, 400.0, math.inf), ("--diameter", args.diameter, 0.0, 0.55),
              ("--max-pressure", args.max_pressure, 0.0, math.inf),
              ("--min-port-ratio", args.min_port_ratio, 1.0, math.inf)]
    for flag, value, lo, hi in checks:
        if not (lo < value <= hi) or not math.isfinite(value):
            p.error(f"{flag} = {value:g} is outside the valid range ({lo:g}, {hi:g}]")
    for flag, value, lo in (("--samples", args.samples, 4), ("--max-iter", args.max_iter, 0),
                            ("--counts", args.counts, 1),
                            ("--segments", min(args.segments), 1)):
        if value < lo:
            p.error(f"{flag} = {value} is outside the valid range [{lo}, inf)")
    try:
        aj.Steering(args.steering_knots, np.zeros(len(args.steering_knots)))
    except ValueError as err:
        p.error(f"--steering-knots: {err}")
    try:
        motor = motors.load_motor(args.propellant)
    except (OSError, ValueError) as err:
        p.error(f"--propellant = {args.propellant}: {err}")
    if not isinstance(motor, motors.GrainMotor):
        p.error(f"--propellant = {args.propellant} is a thrust curve; valid: a grain motor "
                "file (.toml or .ric) with a propellant")
    args.propellant_file, args.propellant = args.propellant, motor.propellant
    return args


def stage_profiles(reference, scenario, samples):
    """Per stage: (t from ignition s, T_ref N, ambient Pa) at `samples` points of its burn."""
    stage = np.asarray(reference.stage)
    t, thrust = np.asarray(reference.t_s), 1e3 * np.asarray(reference.thrust_kN)
    h = np.asarray(reference.state.r_km) - aj.R_EARTH_KM
    out = []
    for k in (1, 2, 3):
        idx = np.flatnonzero(stage == k)
        pick = idx[np.unique(np.linspace(0, idx.size - 1, samples).round().astype(int))]
        ambient = np.asarray(ambient_pressure_Pa(scenario.atmosphere, jnp.asarray(h[pick])))
        out.append((t[pick] - t[idx[0]], thrust[pick], ambient))
    return out


def _fit(k, profile, propellant, propellant_kg, segments, args):
    """One fit, again with more segments where one would exceed 3 m and with a smaller area
    ratio where the exit would be wider than the grain."""
    t, thrust, ambient = profile
    expansion = 8.0 if k == 1 else 25.0
    for _ in range(4):
        fit = aj.fit_grain(t, thrust, propellant, propellant_kg, diameter_m=args.diameter,
                           segments=segments, max_pressure_Pa=args.max_pressure,
                           ambient_Pa=ambient, expansion=expansion,
                           min_port_ratio=args.min_port_ratio, enforce_port_ratio=True)
        if fit.length_m > MAX_SEGMENT_M:
            segments = math.ceil(segments * fit.length_m / MAX_SEGMENT_M)
        elif fit.exit_m > args.diameter:
            expansion = max(1.0, expansion * (0.98 * args.diameter / fit.exit_m) ** 2)
        else:
            break
    return fit, segments, expansion


def design_stage(k, profile, propellant, propellant_kg, args):
    """The stage's grain: of the segment counts tried (the fewest whose segments are at most
    3 m long, then multiples of it: shorter segments burn more on their ends), the buildable
    fit that follows T_ref best."""
    fits = []
    segments = args.segments[k - 1]
    for multiple in range(1, args.counts + 1):
        fit, n, expansion = _fit(k, profile, propellant, propellant_kg,
                                 segments * multiple if multiple > 1 else segments, args)
        if multiple == 1:
            segments = n
        # Buildable is inside the limits, whether or not it follows T_ref (residual_high, or
        # port_ratio_low with the port's bound held): the RMS below ranks the buildable.
        buildable = (fit.status != aj.GrainFitStatus.FAILED
                     and fit.port_ratio >= args.min_port_ratio * (1.0 - 1e-9)
                     and fit.length_m <= MAX_SEGMENT_M and fit.exit_m <= args.diameter)
        fits.append((not buildable, fit.relative_rms, n, expansion, fit))
        print(f"  stage {k}, {n} segments: {fit.status}, {100 * fit.relative_rms:.1f} % RMS"
              f"{'' if buildable else ' (not buildable)'}", flush=True)
    _, _, n, expansion, fit = min(fits, key=lambda f: f[:2])
    m = fit.motor
    # The motor file's own ambient pressure (openMotor needs one above 0): the stage's at
    # ignition.
    motor = motors.GrainMotor(m.grains, m.propellant, m.nozzle, counts=m.counts,
                              name=f"stage {k}, designed by ascent_jax",
                              ambient_Pa=max(float(profile[2][0]), 1e-3))
    return fit, motor, n, expansion


def stage_record(k, fit, motor, segments, expansion, profile, ric_error, weight_N):
    """What result.json says of stage k; weight_N: the vehicle's weight when it ignites, N."""
    t, thrust, ambient = profile
    sim = motors.simulate(motor)
    burnt = float(motors.expended_mass(sim.table))
    ignition_N = float(motors.thrust_at(sim.table, 0.0, float(ambient[0])))
    return dict(ignition_thrust_N=ignition_N, thrust_to_weight=ignition_N / weight_N,
        stage=k, status=str(fit.status), relative_rms=fit.relative_rms,
        thrust_rms_N=fit.thrust_rms_N, peak_pressure_Pa=fit.peak_pressure_Pa,
        port_ratio=fit.port_ratio, burn_time_s=fit.burn_time_s,
        reference_burn_s=float(t[-1]), reference_peak_N=float(np.max(thrust)),
        segments=segments, expansion=expansion, diameter_m=float(motor.grains[0].diameter_m),
        core_m=fit.core_fraction * float(motor.grains[0].diameter_m),
        length_m=fit.length_m, throat_m=fit.throat_m, exit_m=fit.exit_m,
        propellant_kg=fit.propellant_kg,
        vacuum_isp_s=float(motors.total_impulse(sim.table)) / (burnt * motors.G0_MS2),
        ric=None if ric_error else f"stage{k}.ric", ric_error=ric_error)


def _weight_at_ignition(vehicle, k):
    """The vehicle's weight at stage k's ignition, N: stages k..3 and the payload."""
    stages = np.asarray(vehicle.propellant_kg) + np.asarray(vehicle.structure_kg)
    return (float(np.sum(stages[k - 1:])) + float(vehicle.payload_kg)) * motors.G0_MS2


def steering_bounds_deg():
    """(lowest, highest) steering knot angle, deg: the thrust may turn up to 30 deg from the
    velocity toward the ground, and toward the vertical no further than the vertical itself
    at the highest launch angle (γ0 + δ ≤ 90 deg). Past the vertical the vehicle flies back
    over its launch site, which the planar model's symmetry lets reach the orbit too: with the
    knots in ±30 deg the closure did, to -2,500 km downrange. The bound holds the thrust
    only at launch (δ is measured from the velocity), so `heading` checks the flight
    (docs/model.md, "Grain design")."""
    return (STEERING_BOUNDS_DEG[0], 90.0 - aj.PARAMETERS["gamma0_deg"].bounds[1])


def heading(flight):
    """(the largest flight-path angle of `flight`'s samples, deg; downrange at its end, km;
    whether it flies backwards: its flight-path angle passed 90 deg)."""
    gamma = np.rad2deg(np.asarray(flight.trajectory.state.gamma_rad, dtype=float))
    top = float(np.max(gamma))
    return top, float(flight.final.x_km), bool(top > 90.0)


def close_orbit(grains, reference, cfg, args):
    """optimize_design over the coasts, the launch angle and the steering angles with the
    grain stages, from no coast, the reference's launch angle and no steering (the knots
    inside `steering_bounds_deg`)."""
    start = Design.from_motors(grains)
    knots = np.asarray(args.steering_knots, dtype=float)
    scenario = eqx.tree_at(lambda s: (s.gamma0_deg, s.steering), cfg.scenario,
                           (jnp.rad2deg(reference.state.gamma_rad[0]),
                            aj.Steering(knots, np.zeros(knots.size))),
                           is_leaf=lambda x: x is None)
    return optimize_design(start, free=("coast", "gamma0", "steering"), vehicle=cfg.vehicle,
                           scenario=scenario, target=cfg.target, max_iter=args.max_iter,
                           progress=not args.no_progress, steering_deg=steering_bounds_deg(),
                           desc="coasts, launch angle, steering")


def thrust_traces(motors_, profiles, records):
    out = []
    for motor, (t, thrust, ambient), rec in zip(motors_, profiles, records, strict=True):
        sim = motors.simulate(motor)
        tt = np.linspace(0.0, max(float(sim.burn_time_s), float(t[-1])) * 1.02, 400)
        amb = np.interp(tt, t, ambient)
        out.append(dict(t_ref_s=t, thrust_ref_kN=thrust / 1e3, t_s=tt,
                        thrust_kN=np.asarray(motors.thrust_at(sim.table, tt, amb)) / 1e3,
                        label=f"{rec['status']}, {100 * rec['relative_rms']:.0f} % RMS, "
                              f"{rec['peak_pressure_Pa'] / 1e6:.2f} MPa"))
    return out


def main(argv=None) -> int:
    args = parse_args(argv)
    with OutputFolder(args.out, result="result.json") as out:
        return _run(args, out)


def _run(args, out) -> int:
    t_start = time.perf_counter()
    cfg = args.config
    print(f"reference: 2PBVP at tf {args.tf:g} s ...", flush=True)
    solution = aj.solve_reference(args.tf, continuation_from=400.0)
    reference = aj.reference_flight(solution)
    profiles = stage_profiles(reference, cfg.scenario, args.samples)
    fits, grains, records = [], [], []
    for k, profile in enumerate(profiles, start=1):
        t0 = time.perf_counter()
        fit, motor, segments, expansion = design_stage(
            k, profile, args.propellant, float(cfg.vehicle.propellant_kg[k - 1]), args)
        try:
            ric, ric_error = motors.to_ric_text(motor, f"stage {k} of the study vehicle, "
                                                "designed by experiments/design_grains.py"), None
        except ValueError as err:
            ric, ric_error = None, str(err)
        if ric is not None:
            out.write_text(f"stage{k}.ric", ric)
        fits.append(fit)
        grains.append(motor)
        records.append(stage_record(k, fit, motor, segments, expansion, profile, ric_error,
                                    _weight_at_ignition(cfg.vehicle, k)))
        print(f"stage {k}: {segments} segments, {fit.status}, {100 * fit.relative_rms:.1f} % "
              f"RMS off T_ref, burn {fit.burn_time_s:.1f} s (reference "
              f"{records[-1]['reference_burn_s']:.1f} s), peak {fit.peak_pressure_Pa / 1e6:.2f}"
              f" MPa, port/throat {fit.port_ratio:.2f}, thrust/weight at ignition "
              f"{records[-1]['thrust_to_weight']:.2f} ({time.perf_counter() - t0:.1f} s)",
              flush=True)
    res = close_orbit(grains, reference, cfg, args)
    flight = fly(res.design, res.vehicle, res.scenario, rtol=CONFIRM_RTOL, atol=CONFIRM_RTOL,
                 n_save=121)
    with out.open("grain_thrust.png") as fh:
        plot_grain_thrust(thrust_traces(grains, profiles, records), fh,
                          title=f"Designed grains against the reference thrust (tf {args.tf:g} s)")
    with out.open("grain_sections.png") as fh:
        plot_grain_sections(records, fh, title=f"BATES grains in {args.propellant.name}")
    with out.open("trajectory.png") as fh:
        plot_trajectory_against_reference(reference, flight, fh, title="Trajectory: designed "
                                          "grains against the reference")
    orbit = res.flight.orbit
    max_gamma, downrange, backwards = heading(flight)
    document = dict(
        reached=bool(res.reached), flies_backwards=backwards, max_gamma_deg=max_gamma,
        downrange_km=downrange, coast1_s=float(res.design.coast_s[0]),
        coast2_s=float(res.design.coast_s[1]), gamma0_deg=float(res.scenario.gamma0_deg),
        steering=dict(t_s=np.asarray(res.scenario.steering.t_s).tolist(),
                      angle_deg=np.asarray(res.scenario.steering.angle_deg).tolist(),
                      bounds_deg=list(steering_bounds_deg())),
        payload_kg=float(cfg.vehicle.payload_kg), rp_km=float(orbit.rp_km),
        ra_km=float(orbit.ra_km), status=status_name(res.flight.status), stop=res.stop,
        iterations=int(res.iterations), final_residual_km=float(res.distance_history[-1]),
        max_q_kPa=float(flight.loads.max_q_kPa), max_axial_g=float(flight.loads.max_axial_g),
        stages=records,
        propellant=dict(file=args.propellant_file, name=args.propellant.name,
                        density_kgm3=float(args.propellant.density_kgm3),
                        a=float(args.propellant.a[0]), n=float(args.propellant.n[0]),
                        k=float(args.propellant.k[0]), T_K=float(args.propellant.T_K[0]),
                        M_gmol=float(args.propellant.M_gmol[0])),
        limits=dict(max_pressure_Pa=args.max_pressure, min_port_ratio=args.min_port_ratio,
                    diameter_m=args.diameter),
        reference=dict(tf_s=args.tf, model="docs/model.md, \"Reference trajectory\""),
        target=dict(rp_km=float(cfg.target.rp_km), ra_km=float(cfg.target.ra_km)),
        provenance=provenance(cfg.catalogue, rtol=CONFIRM_RTOL),
        config=cfg.record(), wall_s=time.perf_counter() - t_start)
    path = out.write_json("result.json", document)
    print(f"orbit: reached {document['reached']}, rp {document['rp_km']:.2f} km, ra "
          f"{document['ra_km']:.2f} km (coasts {document['coast1_s']:.1f} s, "
          f"{document['coast2_s']:.1f} s, launch angle {document['gamma0_deg']:.2f} deg; max q "
          f"{document['max_q_kPa']:.0f} kPa, axial {document['max_axial_g']:.1f} g0)")
    print(f"heading: flight-path angle at most {max_gamma:.2f} deg, downrange "
          f"{downrange:,.0f} km at the end")
    if backwards:
        print(f"warning: the flight-path angle passes 90 deg ({max_gamma:.2f} deg): the vehicle "
              "flies backwards, over its launch site, which is not a real ascent "
              "(docs/model.md, \"Grain design\")", file=sys.stderr)
    print(f"wrote {path}, the stage .ric files and figures; total wall "
          f"{document['wall_s']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
