"""Pieces shared by the subcommands: the input error, number checks and the help text."""

import math
from pathlib import Path

ALL_CORES_HELP = ("Runs on every CPU core: one XLA host device per core, unless XLA_FLAGS is "
                  "set in the environment (then it is used as given).")


class CLIError(Exception):
    """Bad command-line input; the message names the field and the value."""


def nonnegative(field: str, value: float) -> float:
    if not math.isfinite(value) or value < 0:
        raise CLIError(f"{field} = {value:g} is outside the valid range [0, inf)")
    return value


def positive(field: str, value: float) -> float:
    if not math.isfinite(value) or value <= 0:
        raise CLIError(f"{field} = {value:g} is outside the valid range (0, inf)")
    return value


def integer(field: str, value: int, lo: int, hi: int) -> int:
    """`value` if it is in [lo, hi], else a CLIError naming the field and the range."""
    if not lo <= value <= hi:
        from .._util import short_number

        raise CLIError(f"{field} = {short_number(value)} is outside the valid range: an "
                       f"integer in [{lo}, {hi:,}]")
    return value


def solver_tolerance(field: str, value: float) -> float:
    """`value` if it is a valid ODE tolerance (`SOLVER_TOLERANCE_RANGE`), else a CLIError."""
    from .._util import check_solver_tolerance

    try:
        check_solver_tolerance(field, value)
    except ValueError as err:
        raise CLIError(str(err)) from None
    return value


def stage_code(field: str, code: str, stage: int, catalogue) -> str | None:
    """The catalogue's own spelling of stage-`stage` motor `code` (matched whatever the case
    of either), or None when there is none."""
    for motor in catalogue.stage(stage):
        if motor.code.upper() == code.upper():
            return motor.code
    return None


def motor_codes(field: str, codes, catalogue, stages=(1, 2, 3)) -> list[str]:
    """Catalogue codes, one per stage in `stages`, case-insensitive (returned as the catalogue
    spells them); every wrong one is named."""
    codes = [c.strip() for item in codes for c in item.replace(",", " ").split()]
    if len(codes) != len(stages):
        raise CLIError(f"{field} = {' '.join(codes)} has {len(codes)} codes; expected "
                       f"{len(stages)} (one per stage, e.g. 1D 2B 3C)")
    bad, out = [], []
    for stage, code in zip(stages, codes, strict=True):
        known = stage_code(field, code, stage, catalogue)
        if known is None:
            valid = [m.code for m in catalogue.stage(stage)]
            bad.append(f"{field}[{stage}] = {code!r} is not a stage-{stage} motor "
                       f"(valid: {', '.join(valid)})")
        out.append(known)
    if bad:
        raise CLIError("; ".join(bad))
    return out


class _Later(str):
    """A help text made only when argparse shows it: argparse %-formats every help text it
    shows, and nothing else. Why: a text that reads the model (the parameter registry's
    ranges) imports JAX, which the parser's other commands, its usage errors and a --help of
    another command need not wait for (docs/architecture.md, "The command line starts
    light")."""

    def __new__(cls, make):
        text = super().__new__(cls, "(made when shown)")
        text.make = make
        return text

    def __mod__(self, params):
        return self.make() % params


def later(make) -> str:
    """The help text `make()`, made when argparse shows it (`_Later`)."""
    return _Later(make)


def config_help(applies) -> str:
    """The help of a command's --config option; `applies` (a text, or a `later` one) says
    which sections it uses."""
    def make():
        text = applies.make() if isinstance(applies, _Later) else applies
        return ("a configuration file (TOML; `python -m ascent_jax config --print` writes the "
                f"defaults, every key commented). {text} Flags given explicitly override it.")

    return later(make)


def add_config_option(parser, applies: str) -> None:
    parser.add_argument("--config", metavar="FILE.toml", default=None,
                        help=config_help(applies))


def load_config_option(args):
    """The Config of `--config` (the defaults when none was given); ValueError on a bad file."""
    from ..io import load_config

    return load_config(args.config)


COMPILED_DOC = "docs/architecture.md, \"Compiled programs\""


def add_quiet_option(parser, *, bar: bool = False) -> None:
    """--quiet: no line on stderr while a first run compiles (`compiling`), and no progress
    bar (`bar`: the command draws one)."""
    what = "no progress bar and no" if bar else "no"
    parser.add_argument("--quiet", action="store_true",
                        help=f"{what} 'compiling ...' line on stderr (a run that is not in the "
                             f"compilation cache yet says so before it compiles; "
                             f"{COMPILED_DOC})")


def compiling(args, what: str):
    """A block that prints "compiling WHAT (first run, cached after) ..." on stderr if it
    compiles (`cli._notice.compile_notice`), unless --quiet. Around the work only, after the
    input checks: an input error is one line, with nothing before it."""
    from ._notice import compile_notice

    return compile_notice(what, enabled=not getattr(args, "quiet", False),
                          cached=getattr(args, "cache_on", True))


SITE_DOC = "docs/model.md, \"Launch site and the rotating Earth\""


def add_site_options(parser) -> None:
    """--latitude, --longitude, --azimuth, --earth-rotation: the launch site, overriding
    [scenario] of --config. The ranges come from the parameter registry when --help is shown."""
    group = parser.add_argument_group(
        "launch site", f"where the vehicle flies from ({SITE_DOC}); each flag overrides "
        "[scenario] of --config; the default is the study's: the equator at longitude 0, due "
        "east, on a non-rotating Earth")
    group.add_argument("--latitude", type=float, default=None, metavar="DEG",
                       help=later(lambda: "geocentric latitude of the site, deg, in "
                                          f"{_domain('latitude_deg')} (Biak: -1.0)"))
    group.add_argument("--longitude", type=float, default=None, metavar="DEG",
                       help=later(lambda: "longitude of the site, deg, east positive, in "
                                          f"{_domain('longitude_deg')} (Biak: 136.0)"))
    group.add_argument("--azimuth", type=float, default=None, metavar="DEG",
                       help=later(lambda: "launch heading, deg clockwise from north, in "
                                          f"{_domain('azimuth_deg')} (90: due east)"))
    group.add_argument("--earth-rotation", default=None, metavar="RAD_S",
                       help=later(_rotation_help))


def _rotation_help() -> str:
    from ..model import OMEGA_EARTH_RAD_S

    return (f"the Earth's rotation rate, rad/s, in {_domain('earth_rotation_rad_s')}, or "
            f"'earth' for {OMEGA_EARTH_RAD_S!r} (default 0: the study's non-rotating Earth)")


def apply_site_options(args, scenario):
    """`scenario` with the site flags of `args` applied (CLIError naming the flag on bad
    input)."""
    import dataclasses

    from ..model import OMEGA_EARTH_RAD_S

    changes = {}
    for flag, field in (("--latitude", "latitude_deg"), ("--longitude", "longitude_deg"),
                        ("--azimuth", "azimuth_deg")):
        value = getattr(args, field.split("_")[0])
        if value is None:
            continue
        _check_flag(flag, field, value)
        changes[field] = value
    if args.earth_rotation is not None:
        text = str(args.earth_rotation).strip().lower()
        try:
            rate = OMEGA_EARTH_RAD_S if text == "earth" else float(text)
        except ValueError:
            raise CLIError(f"--earth-rotation = {args.earth_rotation!r} is not a number or "
                           "'earth'") from None
        _check_flag("--earth-rotation", "earth_rotation_rad_s", rate)
        changes["earth_rotation_rad_s"] = rate
    return dataclasses.replace(scenario, **changes) if changes else scenario


def _check_flag(flag: str, field: str, value) -> None:
    """CLIError naming `flag`, the value and the registry's domain of `field`."""
    from ..model import domain_of

    p = domain_of(field)
    if not p.contains(value):
        raise CLIError(f"{flag} = {value:g} is outside the valid range "
                       f"{p.domain()} {p.unit}".rstrip())


def _domain(field: str) -> str:
    from ..model import domain_of

    return domain_of(field).domain()


def site_text(scenario) -> str:
    """One line: where the flight starts and whether the Earth turns."""
    omega = scenario.earth_rotation_rad_s
    turning = f"Earth turning at {omega:.7g} rad/s" if omega else "non-rotating Earth"
    return (f"site latitude {float(scenario.latitude_deg):g}°, longitude "
            f"{float(scenario.longitude_deg):g}°, azimuth {float(scenario.azimuth_deg):g}°, "
            f"{turning}")


def motors_or_flows(args, catalogue, *, with_grains: bool = False):
    """(Design with zero coasts, its source) from --motors CODES or --isp I1 I2 I3 with --mdot
    M1 M2 M3; CLIError naming the flag on anything else. `args` may lack --design.
    `with_grains`: a third item, `grains_of` the motors loaded (each file is read once)."""
    design, source, specs = _design_of_flags(args, catalogue)
    return (design, source, grains_of(specs)) if with_grains else (design, source)


def _design_of_flags(args, catalogue):
    """(Design, source, the stages' specs: codes or loaded motors, None without files)."""
    from ..model import Design

    given = [name for name, value in (("--motors", args.motors),
                                      ("--isp/--mdot", args.isp or args.mdot),
                                      ("--design", getattr(args, "design", None))) if value]
    if len(given) != 1:
        options = "--motors CODES, or --isp I1 I2 I3 with --mdot M1 M2 M3"
        if hasattr(args, "design"):
            options = "--motors CODES, --isp I1 I2 I3 with --mdot M1 M2 M3, or --design FILE " \
                      "--study NAME"
        raise CLIError(f"give the design as exactly one of {options} (got {given or 'none'})")
    if args.motors:
        from ..model.motors import is_motor_file

        if getattr(args, "motor_files", False) and any(is_motor_file(v) for v in args.motors):
            return _design_with_files(args.motors, catalogue)
        codes = motor_codes("--motors", args.motors, catalogue)
        return Design.from_catalogue(codes, catalogue=catalogue), dict(motors=codes), None
    if given == ["--design"]:
        return None, None, None
    if not (args.isp and args.mdot):
        raise CLIError("--isp and --mdot go together; give three values each")
    for field, values in (("--isp", args.isp), ("--mdot", args.mdot)):
        if len(values) != 3:
            raise CLIError(f"{field} has {len(values)} values; expected 3 (one per stage)")
        for v in values:
            positive(field, v)
    return Design(args.isp, args.mdot), dict(given="--isp/--mdot"), None


def _design_with_files(values, catalogue):
    """(Design, source, the stages' specs) of --motors where some stages are motor files (a
    thrust curve or a grain, docs/model.md "Motors in flight")."""
    from ..model import Design
    from ..model.motors import FieldError, MotorFileError, is_motor_file, load_motor

    if len(values) != 3:
        raise CLIError(f"--motors = {' '.join(values)} has {len(values)} entries; expected 3 "
                       "(one per stage: a catalogue code or a motor file)")
    specs = []
    for stage, value in enumerate(values, start=1):
        if not is_motor_file(value):
            specs.append(motor_codes("--motors", [value], catalogue, stages=(stage,))[0])
            continue
        try:
            specs.append(load_motor(value))
        except (MotorFileError, FieldError, OSError) as err:
            raise CLIError(f"--motors[{stage}] = {value}: {err}".splitlines()[0]) from None
    try:
        design = Design.from_motors(specs, catalogue=catalogue)
    except (ValueError, FieldError) as err:
        raise CLIError(f"--motors: {err}".splitlines()[0]) from None
    labels = [v if isinstance(s, str) else Path(v).name for v, s in zip(values, specs,
                                                                          strict=True)]
    return design, dict(motors=labels), specs


def grains_of(specs) -> tuple | None:
    """The GrainMotor of each stage spec (a catalogue code or a loaded motor) that is a grain,
    None for the others; None when there is none (for dispersions of a grain's burn rate,
    density and throat)."""
    from ..model.motors import GrainMotor

    if not specs:
        return None
    grains = tuple(m if isinstance(m, GrainMotor) else None for m in specs)
    return grains if any(g is not None for g in grains) else None


def add_design_flags(parser, *, motors_required: bool = False, files: bool = False) -> None:
    """--motors, --isp, --mdot (`files`: a stage of --motors may be a motor file)."""
    what = ("three motors, stage 1 first: each a catalogue code (e.g. 1D 2B 3C) or a motor "
            "file (.eng, .csv, .ric, .toml; docs/model.md, \"Motors in flight\")" if files
            else "three catalogue codes, stage 1 first, e.g. 1D 2B 3C")
    parser.add_argument("--motors", nargs="+", required=motors_required, metavar="MOTOR",
                        help=what)
    parser.set_defaults(motor_files=files)
    parser.add_argument("--isp", nargs="+", type=float, metavar="S",
                        help="Isp per stage, s (with --mdot, instead of --motors)")
    parser.add_argument("--mdot", nargs="+", type=float, metavar="KGS",
                        help="mass flow per stage, kg/s (with --isp)")
