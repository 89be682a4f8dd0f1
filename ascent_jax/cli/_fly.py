"""`python -m ascent_jax fly`: one flight of three catalogue motors.

Besides the simulator's status (which is never changed here) it says whether the result is
suborbital (the final orbit's periapsis lies below the Earth's surface, so the vehicle comes back
down without more thrust), whether it reaches the target orbit, and warns when the coasts and
burns push a stage's ignition past t_final or the flight stops before a stage fires.
"""

import contextlib
import dataclasses
import json

from ._common import (
    add_config_option,
    add_design_flags,
    add_quiet_option,
    add_site_options,
    apply_site_options,
    compiling,
    load_config_option,
    motors_or_flows,
    nonnegative,
    site_text,
)


def json_keys() -> tuple[str, ...]:
    """Keys of `fly --json` (`JSON_KEYS`): the flight record (`flight.FLY_KEYS`), then the
    judgements of this command."""
    from ..flight import FLY_KEYS

    return (*FLY_KEYS, "suborbital", "reached_target", "warnings")


def __getattr__(name: str):
    # JSON_KEYS is made on first use: the flight's keys import JAX, which building the parser
    # does not (docs/architecture.md, "The command line starts light").
    if name == "JSON_KEYS":
        return json_keys()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

def suborbital(flight) -> bool | None:
    """True when the flight ends on a path that meets the ground: it struck the ground, or its
    final orbit's periapsis lies below the Earth's surface (bound, or unbound and descending).
    None when the final orbit is not finite (a failed flight)."""
    import numpy as np

    from ..model import R_EARTH_KM, Status

    if int(flight.status) == Status.IMPACT:
        return True
    rp = float(flight.orbit.rp_km)
    if not np.isfinite(rp):
        return None
    bound = bool(np.isfinite(float(flight.orbit.ra_km)))
    descending = float(flight.final.gamma_rad) < 0.0
    return bool(rp < R_EARTH_KM and (bound or descending))


def _cmd_fly(args) -> int:
    from ..flight import fly, phase_warnings
    from ..io import OutputFolder
    from ..model import Design, reached_target

    nonnegative("--coast1", args.coast1)
    nonnegative("--coast2", args.coast2)
    if args.t_final is not None:
        nonnegative("--t-final", args.t_final)
    config = load_config_option(args)
    catalogue = config.catalogue
    if config.motors is not None and not (args.motors or args.isp or args.mdot):
        args.motors = list(config.motors)  # the configuration's [motors]
    base, source = motors_or_flows(args, catalogue)
    design = Design(base.isp_s, base.mdot_kgs, [args.coast1, args.coast2], motors=base.motors)
    codes = source.get("motors")
    scenario = apply_site_options(args, config.scenario)
    if args.t_final is not None:
        scenario = dataclasses.replace(scenario, t_final_s=float(args.t_final))
    # The folder is taken before any work, so a folder in use fails fast.
    with (OutputFolder(args.out, result="flight.json") if args.out is not None
          else contextlib.nullcontext()) as out:
        with compiling(args, "the flight"):
            # `fly` keeps its traced flight in the cache folder: a second `fly` skips the trace.
            flight = fly(design, config.vehicle, scenario)
            record = flight.record()
            record["suborbital"] = suborbital(flight)
            record["reached_target"] = reached_target(flight, config.target)
            record["warnings"] = phase_warnings(flight, design, config.vehicle, scenario)
            if out is not None:
                written = _write_out(out, record, design, config, scenario)
    keys = json_keys()
    if args.json:
        print(json.dumps({k: record[k] for k in keys}))
        return 0
    _print_report(record, args, config, scenario, codes)
    if args.out is not None:
        print(f"wrote {', '.join(written)}")
    return 0


_ROWS = (("downrange", "x_km", "km"), ("radius", "r_km", "km"), ("speed", "V_kms", "km/s"),
         ("flight-path angle", "gamma_deg", "deg"), ("mass", "m_kg", "kg"),
         ("semi-major axis a", "a_km", "km"), ("eccentricity e", "e", ""),
         ("periapsis radius rp", "rp_km", "km"), ("apoapsis radius ra", "ra_km", "km"),
         ("inclination i", "inclination_deg", "deg"),
         ("speed to ground", "V_rel_kms", "km/s"),
         ("path angle to gnd", "gamma_rel_deg", "deg"),
         ("latitude", "latitude_deg", "deg"), ("longitude", "longitude_deg", "deg"))

# The planar equations place the flight on the globe afterwards, by spherical trigonometry,
# whose round-off leaves e.g. 1.2e-15 deg where the exact latitude is the site's; 1e-9 deg is
# 0.1 mm on the ground, far below anything the flight resolves.
_ROUND_DEG = 9


def _print_report(record, args, config, scenario, codes) -> None:
    """The text report: the inputs, the final state and orbit, the peak loads, the verdicts."""
    if config.path is not None:
        print(f"config {config.path}")
    motors = (" + ".join(codes) if codes else "Isp " + "/".join(f"{v:g}" for v in args.isp)
              + " s, mdot " + "/".join(f"{v:g}" for v in args.mdot) + " kg/s")
    print(f"motors {motors}, coast1 {args.coast1:g} s, coast2 {args.coast2:g} s, t_final "
          f"{float(scenario.t_final_s):g} s")
    print(site_text(scenario))
    print(f"steering    {steering_text(scenario)}")
    t_s = record["t_s"]
    when = "t = ?" if t_s is None else (f"t = {t_s:.3f}" if abs(t_s) < 1e7 else f"t = {t_s:.6g}")
    print(f"status      {record['status']} at {when} s")
    for label, key, unit in _ROWS:
        value = record[key]
        if value is not None and key in ("latitude_deg", "longitude_deg"):
            value = round(value, _ROUND_DEG) + 0.0  # + 0.0: no "-0"
        text = "inf" if value is None else f"{value:.6g}"
        print(f"{label:<18}  {text} {unit}")
    for label, key, unit in (("peak dyn. pressure", "max_q_kPa", "kPa"),
                             ("peak axial load", "max_axial_g", "g0")):
        peak, t_peak = record[key], record[key.rsplit("_", 1)[0] + "_t_s"]
        text = "n/a" if peak is None or t_peak is None else \
            f"{peak:.6g} {unit} at t = {t_peak:.3f} s"
        print(f"{label:<18}  {text}")
    _print_verdicts(record, config.target)


def steering_text(scenario) -> str:
    """How the thrust was pointed: "gravity turn (...)" or the knots of the steering program."""
    import numpy as np

    steering = scenario.steering
    if steering is None:
        return "gravity turn (thrust along the velocity; no [steering] program)"
    t, angle = np.asarray(steering.t_s, dtype=float), np.asarray(steering.angle_deg, dtype=float)
    return (f"program of {t.size} knot{'s' if t.size != 1 else ''}: t = "
            f"{', '.join(f'{v:g}' for v in t.ravel())} s, angle "
            f"{', '.join(f'{v:g}' for v in angle.ravel())} deg (linear between; docs/model.md, "
            "\"Steering and limits\")")


def _print_verdicts(record, target) -> None:
    from ..model import R_EARTH_KM

    rp = record["rp_km"]
    if record["suborbital"]:
        where = (f"periapsis {rp:.1f} km is below the Earth's surface (R_E {R_EARTH_KM:g} km)"
                 if rp is not None and rp < R_EARTH_KM else "the flight struck the ground")
        print(f"suborbital: {where}")
    elif rp is not None and rp < float(target.rp_km):
        print(f"low periapsis: periapsis {rp:.1f} km is below the target periapsis "
              f"{float(target.rp_km):g} km ({rp - R_EARTH_KM:.1f} km altitude)")
    print(f"target orbit rp {float(target.rp_km):g} km, ra {float(target.ra_km):g} km: "
          f"{'reached' if record['reached_target'] else 'not reached'}")
    for warning in record["warnings"]:
        print(f"warning: {warning}")


def _write_out(out, record, design, config, scenario) -> list[str]:
    """flight.json (the JSON record), trajectory.csv and ground_track.png, atomically; the
    record last: its presence means the folder is complete."""
    import numpy as np

    from ..flight import fly
    from ..model import R_EARTH_KM
    from ..plotting import plot_ground_track

    dense = fly(design, config.vehicle, scenario, n_save=61)
    traj = dense.trajectory.flat()
    rows = zip(*(np.asarray(a) for a in (
        traj.t_s, traj.state.x_km, traj.state.r_km, traj.state.r_km - R_EARTH_KM,
        traj.state.V_kms,
        np.rad2deg(traj.state.gamma_rad), traj.state.m_kg,
        np.rad2deg(traj.state.latitude_rad), np.rad2deg(traj.state.longitude_rad),
        traj.thrust_kN)), strict=True)
    out.write_csv("trajectory.csv", ("t_s", "x_km", "r_km", "h_km", "V_kms", "gamma_deg", "m_kg",
                                     "latitude_deg", "longitude_deg", "thrust_kN"),
                  ([repr(float(v)) for v in row] for row in rows))
    with out.open("ground_track.png") as fh:
        plot_ground_track(dense, fh, site=(float(scenario.latitude_deg),
                                           float(scenario.longitude_deg)))
    path = out.write_json("flight.json", {k: record[k] for k in json_keys()})
    return [path, "trajectory.csv", "ground_track.png"]


def register(sub) -> None:
    p = sub.add_parser("fly", help="fly one motor combination",
                       description="Fly three catalogue motors (or given Isp and mass flows) "
                                   "from liftoff and print the steering it flies, the final "
                                   "state and orbit, the peak dynamic pressure and axial load "
                                   "and when they come, whether it is suborbital "
                                   "(periapsis below the Earth's surface) and whether it "
                                   "reaches the target orbit, and warnings about stages that "
                                   "fire late or never.")
    add_design_flags(p, files=True)
    p.add_argument("--coast1", type=float, default=0.0,
                   help="coast after stage-1 burnout, s (default 0: stage 2 fires at once)")
    p.add_argument("--coast2", type=float, default=0.0,
                   help="coast after stage-2 burnout, s (default 0: stage 3 fires at once)")
    p.add_argument("--t-final", type=float, default=None,
                   help="end of the flight, s (default: [scenario] t_final_s of --config, "
                        "else 555)")
    add_config_option(p, "fly uses every section: [vehicle], [scenario], [steering] (the "
                         "steering program it flies; without one, the gravity turn), "
                         "[catalogue] (the motor codes), [motors] (the motors it flies when no "
                         "--motors, --isp or --mdot is given), [target] (the reach verdict) "
                         "and [guidance] (ignition triggers and closed-loop steering).")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object: the final state and orbit (V and gamma "
                        "inertial; V_rel, gamma_rel to the ground; the inclination, the final "
                        "latitude and longitude), the peak dynamic pressure and axial load "
                        "and their times, then suborbital (true/false; null for a "
                        "failed flight), reached_target and warnings (a list of strings)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="also write DIR/flight.json (the JSON object), trajectory.csv (dense "
                        "samples: t_s, x_km, r_km (radius, the name calibrate's observations "
                        "use), h_km, V_kms and gamma_deg (inertial, as in the JSON), m_kg, "
                        "latitude_deg, longitude_deg, thrust_kN) and ground_track.png "
                        "(latitude against longitude)")
    add_site_options(p)
    add_quiet_option(p)
    p.set_defaults(func=_cmd_fly)


__all__ = ["json_keys", "register", "steering_text", "suborbital"]  # and JSON_KEYS
