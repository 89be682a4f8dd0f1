"""`python -m ascent_jax fly`: one flight of three catalogue motors."""

import json

from ._common import CLIError, motor_codes, nonnegative


def _cmd_fly(args) -> int:
    from .._catalogue import load_catalogue
    from .._flight import Design, Scenario, fly
    from .._records import flight_record
    from .._vehicle import Vehicle

    nonnegative("--coast1", args.coast1)
    nonnegative("--coast2", args.coast2)
    nonnegative("--t-final", args.t_final)
    catalogue = load_catalogue()
    codes = motor_codes("--motors", args.motors, catalogue)
    design = Design.from_catalogue(codes, args.coast1, args.coast2, catalogue)
    flight = fly(design, Vehicle.from_shares(warn=False), Scenario(t_final_s=args.t_final))
    record = flight_record(flight)
    if args.json:
        print(json.dumps(record))
        return 0
    print(f"motors {' + '.join(codes)}, coast1 {args.coast1:g} s, "
          f"coast2 {args.coast2:g} s, t_final {args.t_final:g} s")
    print(f"status      {record['status']} at t = {record['t_s']:.3f} s")
    rows = [("downrange", "x_km", "km"), ("radius", "r_km", "km"), ("speed", "V_kms", "km/s"),
            ("flight-path angle", "gamma_deg", "deg"), ("mass", "m_kg", "kg"),
            ("semi-major axis a", "a_km", "km"), ("eccentricity e", "e", ""),
            ("perigee radius rp", "rp_km", "km"), ("apogee radius ra", "ra_km", "km")]
    for label, key, unit in rows:
        value = record[key]
        text = "inf" if value is None else f"{value:.6g}"
        print(f"{label:<18}  {text} {unit}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("fly", help="fly one motor combination")
    p.add_argument("--motors", nargs="+", required=True, metavar="CODE",
                   help="three catalogue codes, stage 1 first, e.g. 1D 2B 3C")
    p.add_argument("--coast1", type=float, default=0.0, help="coast after stage-1 burnout, s")
    p.add_argument("--coast2", type=float, default=0.0, help="coast after stage-2 burnout, s")
    p.add_argument("--t-final", type=float, default=555.0, help="end of the flight, s")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_fly)


__all__ = ["CLIError", "register"]
