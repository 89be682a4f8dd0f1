"""`python -m ascent_jax motor FILE`: one motor's burn, from a thrust curve or by ballistics.

FILE is a RASP `.eng` or CSV thrust curve, an openMotor `.ric` or an ascent_jax grain-motor
TOML (`ascent_jax.model.motors`). A bad file is one line naming the file, the line and the
field, with exit status 2; the physics lives in `ascent_jax.model.motors`.
"""

import json
import math
import os
import sys

from ._common import CLIError, add_quiet_option, compiling, nonnegative

JSON_KEYS = ("burn_time_s", "total_impulse_Ns", "propellant_kg", "isp_s", "average_thrust_N",
             "peak_pressure_Pa", "t_s", "thrust_N", "pressure_Pa", "mdot_kgs")
"""Keys of `motor --json`: the summary (null where it does not apply), then the traces."""

_SUMMARY = (("burn time", "burn_time_s", "s"), ("total impulse", "total_impulse_Ns", "N s"),
            ("propellant mass", "propellant_kg", "kg"), ("delivered Isp", "isp_s", "s"),
            ("average thrust", "average_thrust_N", "N"),
            ("peak chamber pressure", "peak_pressure_Pa", "Pa"))


def _number(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _trace(x) -> list | None:
    import numpy as np

    return None if x is None else [_number(v) for v in np.asarray(x, dtype=float)]


def _simulated(motor, ambient_Pa, fixed_step: bool, path=None):
    """A GrainMotor's BallisticsResult at `ambient_Pa` (Pa; None: the file's own); a CLIError
    naming the file `path` when the motor is physically impossible."""
    from ..model.motors import FieldError

    try:
        result = (motor.simulate_fixed_step(ambient_Pa=ambient_Pa) if fixed_step
                  else motor.simulate(ambient_Pa))
    except FieldError as err:
        raise CLIError(f"{path or motor.name}: {err}") from None
    if not bool(result.ok):
        raise CLIError(f"{motor.name}: the ballistics solve failed (no result); check the "
                       "grain and nozzle geometry")
    return result


def motor_record(motor, ambient_Pa=None, fixed_step: bool = False, result=None) -> dict:
    """The JSON_KEYS record of one motor: a ThrustCurve's table as given, or a GrainMotor's
    simulation at `ambient_Pa` (Pa; default the file's own), or its `result` when given."""
    from ..model.motors import G0_MS2, GrainMotor, total_impulse

    if not isinstance(motor, GrainMotor):
        table = motor.table()
        impulse = float(total_impulse(table))
        mass, burn = float(table.propellant_kg), float(table.burn_time_s)
        summary = dict(burn_time_s=burn, total_impulse_Ns=impulse, propellant_kg=mass,
                       isp_s=impulse / (mass * G0_MS2), average_thrust_N=impulse / burn,
                       peak_pressure_Pa=None)
        traces = dict(t_s=table.t_s, thrust_N=table.thrust_N, pressure_Pa=None,
                      mdot_kgs=table.mdot_kgs)
    else:
        if result is None:
            result = _simulated(motor, ambient_Pa, fixed_step)
        summary = {key: getattr(result, key) for _, key, _ in _SUMMARY}
        traces = dict(t_s=result.table.t_s, thrust_N=result.thrust_N,
                      pressure_Pa=result.pressure_Pa, mdot_kgs=result.table.mdot_kgs)
    record = {k: None if v is None else _number(v) for k, v in summary.items()}
    record.update({k: _trace(v) for k, v in traces.items()})
    return {k: record[k] for k in JSON_KEYS}


def _outputs(motor, name: str) -> list[str]:
    """The files `--out` writes for `motor` exported as `name`."""
    from ..model.motors import GrainMotor

    ric = [f"{name}.ric"] if isinstance(motor, GrainMotor) else []
    return ["thrust_pressure.png", *ric, f"{name}.eng"]


def _refuse_overwrite(path, out, names) -> None:
    """CLIError (one line naming the file) when a file `names` would write into folder `out`
    is the input file `path`: the folder is taken, and its result file removed, before
    anything is written, and the export is lossy, so writing over the input would lose it.
    The same file is the same entry after symlinks, or the same file by `os.path.samefile`
    (a hard link, a case-insensitive file system)."""
    source = os.path.realpath(path)
    for name in names:
        target = os.path.join(out, name)
        same = os.path.realpath(target) == source
        if not same and os.path.exists(target):
            same = os.path.samefile(target, path)
        if same:
            raise CLIError(f"--out = {os.fspath(out)!r} would write {name} over the input FILE "
                           f"= {os.fspath(path)!r}: motor never writes over its input; give "
                           f"another --out (motor writes {', '.join(names)} there)")


def _write_out(folder, motor, record, name: str, ambient_Pa, result) -> list[str]:
    """Write `_outputs(motor, name)` into `folder`; the lines to report (what was written,
    and why no .ric was, where it was not)."""
    from ..io import OutputFolder
    from ..model.motors import GrainMotor, ThrustCurve, to_eng_text, to_ric_text
    from ..plotting import plot_motor

    if isinstance(motor, GrainMotor):
        length = sum(float(c) * float(g.length_m) for g, c in zip(motor.grains, motor.counts,
                                                                   strict=True))
        # From the table, not the knots: a cubic table is sampled inside its knot intervals too.
        curve = ThrustCurve.from_table(
            result.table, ambient_Pa, name=name, total_kg=record["propellant_kg"],
            manufacturer="ascent_jax", length_mm=1e3 * length,
            diameter_mm=1e3 * max(float(g.diameter_m) for g in motor.grains))
        note = (f"{name}: internal ballistics by ascent_jax as openMotor computes it, thrust at "
                f"ambient {ambient_Pa:g} Pa; total mass = propellant mass (no case)")
    else:
        curve, note = motor, f"{name}: thrust curve re-written by ascent_jax"
    title = f"{name}: {record['total_impulse_Ns']:.5g} N s in {record['burn_time_s']:.4g} s"
    ric, why_not = None, None
    if isinstance(motor, GrainMotor):
        try:
            ric = to_ric_text(motor, f"{name}: written by ascent_jax for openMotor")
        except ValueError as err:
            why_not = str(err)
    # The .eng is written last: it is the result file that marks the run complete.
    with OutputFolder(folder, result=f"{name}.eng") as out:
        written = ["thrust_pressure.png"]
        with out.open("thrust_pressure.png") as fh:
            plot_motor(record, title, fh)
        if ric is not None:
            out.write_text(f"{name}.ric", ric)
            written.append(f"{name}.ric")
        out.write_text(f"{name}.eng", to_eng_text(curve, note))
        written.append(f"{name}.eng")
    report = ["wrote " + ", ".join(os.path.join(out.path, w) for w in written)]
    return report + ([f"no {name}.ric: {why_not}"] if why_not is not None else [])


def _print(record, motor, path, ambient_Pa) -> None:
    from ..model.motors import MOTOR_FILE_KINDS, GrainMotor

    kind = MOTOR_FILE_KINDS[os.path.splitext(path)[1].lower()]
    where = (f", ambient {ambient_Pa:g} Pa" if isinstance(motor, GrainMotor)
             else ", thrust as given")
    print(f"motor {path} ({kind}{where})")
    for label, key, unit in _SUMMARY:
        value = record[key]
        text = "n/a (no chamber model)" if value is None else f"{value:.6g} {unit}"
        if key == "peak_pressure_Pa" and value is not None:
            text += f" ({value / 1e6:.4g} MPa)"
        print(f"{label:<22}  {text}")


def _cmd_motor(args) -> int:
    from ..model.motors import GrainMotor, load_motor

    if args.ambient_pressure is not None:
        nonnegative("--ambient-pressure", args.ambient_pressure)
    if not os.path.isfile(args.file):
        raise CLIError(f"FILE = {args.file!r} is not a file")
    motor = load_motor(args.file)
    name = "_".join(os.path.splitext(os.path.basename(args.file))[0].split()) or "motor"
    if args.out is not None:
        _refuse_overwrite(args.file, args.out, _outputs(motor, name))
    ambient = args.ambient_pressure
    if isinstance(motor, GrainMotor) and ambient is None:
        ambient = float(motor.ambient_Pa)
    with compiling(args, "the motor's internal ballistics"):
        result = _simulated(motor, ambient, args.fixed_step, args.file) \
            if isinstance(motor, GrainMotor) else None
    record = motor_record(motor, ambient, fixed_step=args.fixed_step, result=result)
    report = [] if args.out is None else _write_out(args.out, motor, record, name, ambient,
                                                    result)
    if args.json:
        print(json.dumps(record))
    else:
        _print(record, motor, args.file, ambient if ambient is not None else 0.0)
    # With --json, stdout is the JSON document alone, as for fly and calibrate.
    for line in report:
        print(line, file=sys.stderr if args.json else sys.stdout)
    return 0


def register(sub) -> None:
    p = sub.add_parser("motor", help="simulate one motor (.eng, .csv, .ric, .toml)",
                       description="Burn one motor and print its burn time, total impulse, "
                                   "propellant mass, delivered Isp, average thrust and peak "
                                   "chamber pressure. A thrust curve (.eng, .csv) is used as "
                                   "given; a grain motor (openMotor .ric, ascent_jax .toml) is "
                                   "simulated by internal ballistics as openMotor does it.")
    p.add_argument("file", metavar="FILE", help="the motor file: .eng, .csv, .ric or .toml")
    p.add_argument("--ambient-pressure", type=float, default=None, metavar="PA",
                   help="ambient pressure, Pa, for a grain motor's thrust (default: the "
                        "file's own, a .ric's ambPressure, else 101325)")
    p.add_argument("--fixed-step", action="store_true",
                   help="grain motors: openMotor's own fixed-time-step scheme at the file's "
                        "timestep, instead of the ODE in web distance")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object and nothing else on stdout (messages go to "
                        "stderr): burn_time_s, total_impulse_Ns, propellant_kg, isp_s, "
                        "average_thrust_N, peak_pressure_Pa (null where not applicable), then "
                        "the traces t_s, thrust_N, pressure_Pa, mdot_kgs; SI units, each named "
                        "in its key (thrust in N, where fly's trajectory.csv has thrust_kN)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="write the thrust and chamber-pressure figure (thrust_pressure.png), "
                        "an .eng export of the thrust (NAME.eng, NAME being FILE's name) and, "
                        "for a grain motor, an openMotor .ric of it (NAME.ric) into DIR. Never "
                        "over FILE itself: a DIR where one of these would be FILE (FILE's own "
                        "folder for a .eng or a .ric) is refused; the exports are not copies "
                        "(docs/model.md, \"Motors as they burn\")")
    add_quiet_option(p)
    p.set_defaults(func=_cmd_motor)


__all__ = ["JSON_KEYS", "motor_record", "register"]
