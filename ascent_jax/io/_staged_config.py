"""Configuration files of a staged vehicle (docs/model.md, "Planet and staged vehicles"): the
vehicle, its stages and boosters, the planet, the launch site, the target orbit and the
solver's knots in one TOML.

    [vehicle]           payload_kg (required), reference_area_m2, drag_coefficient
    [[stage]]           bottom first, 1 to 6: propellant_kg, structure_kg (required), the
                        engine as two of thrust_kN, isp_s, mdot_kgs and burn_s, or as
                        motor = "<catalogue code>" or motor = "<file>.eng" (.csv, .ric,
                        .toml: a motor that really burns, relative to the TOML's folder,
                        whose propellant is the stage's; propellant_kg may then be left
                        out); cutoff ("burnout" | "free"), cutoff_s
                        (with "free"), coast_before_s (from stage 2 on)
    [[stage.boosters]]  count, propellant_kg, structure_kg (required), the engine as above
                        (a catalogue code, not a file), ignition_s (s after the stage's
                        ignition)
    [planet]            mu_km3_s2, radius_km, rotation_rad_s, rho0_kgm3, scale_height_km
    [site]              latitude_deg, longitude_deg, azimuth_deg, v0_kms, gamma0_deg,
                        altitude_km
    [target]            any of a_km, e, inclination_deg, raan_deg, argp_deg, rp_km, ra_km
                        (no section: no target)
    [solver]            n_knots (attitude knots per phase)

A motor code names a motor of the packaged catalogue (`load_catalogue()`), whichever study
stage its code was written for: it gives Isp and ṁ, and as a solid motor burns to depletion it
takes no free cutoff. A missing optional key keeps the library's default. Every error is one
ValueError line naming the file, `[section] key` (`[stage N] key`, `[stage N boosters M] key`,
1-based), the value and the valid range. The range checks are the library constructors';
their messages are rewritten into the file's names here, so that the two never disagree.
"""

import dataclasses
import inspect
import os
import re

from .._util import check_count
from ..model import (
    EARTH,
    MAX_STAGES,
    BoosterGroup,
    Catalogue,
    ElementTarget,
    ExponentialAtmosphere,
    LaunchSite,
    Planet,
    Stage,
    StagedVehicle,
    UnknownMotorError,
    domain_of,
    load_catalogue,
)
from ._config import _finite_float, _is_number, _shown, _suggest, _toml_value, read_toml

__all__ = ["StagedConfig", "load_staged_config"]

DEFAULT_N_KNOTS = 7
"""[solver] n_knots when the file gives none (solve_ascent's default)."""

ENGINE_KEYS = ("thrust_kN", "isp_s", "mdot_kgs", "burn_s")
_ENGINE_HELP = ("two of thrust_kN, isp_s, mdot_kgs and burn_s, or motor = a code of the "
                "packaged catalogue")
# The study's three-stage mass model, which [[stage]] tables replace.
_STUDY_VEHICLE_KEYS = ("total_mass_kg", "stage_shares", "structural_efficiency", "reading")
_SECTIONS = ("vehicle", "stage", "planet", "site", "target", "solver")
_STUDY_SECTIONS = ("scenario", "catalogue", "motors", "steering")


def _in(name):
    return domain_of(name).domain()


def _site_default(name):
    return {f.name: f.default for f in dataclasses.fields(LaunchSite)}[name]


def _vehicle_default(name):
    return inspect.signature(StagedVehicle.__init__).parameters[name].default


# Each number key's valid range, for the message of a value of the wrong type only: the
# ranges themselves are checked by the library's constructors.
_ENGINE = {"thrust_kN": _in("thrust_kN"), "isp_s": _in("isp1_s"),
           "mdot_kgs": _in("mdot1_kgs"), "burn_s": _in("burn_s")}
_NUMBERS = {
    "vehicle": {"payload_kg": _in("payload_kg"), "reference_area_m2": _in("reference_area_m2"),
                "drag_coefficient": _in("drag_coefficient")},
    "stage": {"propellant_kg": _in("propellant_kg"), "structure_kg": _in("structure_kg"),
              **_ENGINE, "cutoff_s": "(0, burn time]", "coast_before_s": _in("coast_before_s")},
    "boosters": {"count": _in("count"), "propellant_kg": _in("propellant_kg"),
                 "structure_kg": _in("structure_kg"), **_ENGINE,
                 "ignition_s": _in("ignition_s")},
    "planet": {"mu_km3_s2": _in("mu_km3_s2"), "radius_km": _in("radius_km"),
               "rotation_rad_s": _in("earth_rotation_rad_s"), "rho0_kgm3": "(0, inf)",
               "scale_height_km": _in("scale_height_km")},
    "site": {"latitude_deg": _in("latitude_deg"), "longitude_deg": _in("longitude_deg"),
             "azimuth_deg": _in("azimuth_deg"), "v0_kms": "[0, inf)",
             "gamma0_deg": _in("gamma0_deg"), "altitude_km": "[0, inf)"},
    # ElementTarget's fields, in ELEMENT_NAMES' order (a test holds the two equal).
    "target": {"a_km": "(0, inf)", "e": "[0, 1)", "inclination_deg": "[0, 180]",
               "raan_deg": "any angle, deg", "argp_deg": "any angle, deg", "rp_km": "(0, inf)",
               "ra_km": "(0, inf)"},
}
_MOTOR = 'a code of the packaged catalogue, e.g. "1D"'
_STRINGS = {"stage": {"motor": _MOTOR, "cutoff": '"burnout" | "free"'},
            "boosters": {"motor": _MOTOR}}


@dataclasses.dataclass(frozen=True, eq=False)
class StagedConfig:
    """A loaded staged-vehicle configuration: the objects the staged flight takes.

    vehicle, planet, site: pass them on (`fly_staged(c.vehicle, site=c.site,
        planet=c.planet)`, `solve_ascent(c.vehicle, c.target, site=c.site, planet=c.planet,
        n_knots=c.n_knots)`).
    target: the [target] section's ElementTarget, or None without one.
    n_knots: [solver] n_knots, the attitude knots per phase.
    path: the TOML file.
    record: the file's values with every default filled in, as plain data for result files
        (the absolute path, then one entry per section; "stage" is a list, bottom first, and
        each stage's and booster group's `engine` holds its four resolved numbers).
    """

    vehicle: StagedVehicle
    planet: Planet
    site: LaunchSite
    target: ElementTarget | None
    n_knots: int
    path: str
    record: dict


def load_staged_config(path: str | os.PathLike) -> StagedConfig:
    """Read a staged-vehicle configuration TOML (see the module docstring).

    Raises ValueError, one line naming the file: a file that cannot be read, a TOML syntax
    error (with its line and column), an unknown section or key (with the nearest valid one),
    a value of the wrong type or out of range (naming `[section] key`, the value and the valid
    range), a missing required key, an empty [[stage]], more than 6 stages, an engine given
    twice or not at all, a free cutoff on a solid motor, or a booster group that outlives its
    stage.
    """
    name = os.fspath(path)
    data = _read(name)
    _check_sections(data, name)
    catalogue = load_catalogue()
    tables = _stage_tables(data, name)
    vehicle_values = _vehicle_values(data.get("vehicle", {}), name)
    folder = os.path.dirname(os.path.abspath(name))
    built = [_stage(n, table, name, catalogue, folder)
             for n, table in enumerate(tables, start=1)]
    try:
        vehicle = StagedVehicle([stage for stage, _ in built], **vehicle_values)
    except ValueError as err:
        raise _stage_error(name, err, section="vehicle") from None
    planet, planet_record = _planet(data.get("planet", {}), name)
    site, site_record = _site(data.get("site", {}), name)
    target = _target(data["target"], name) if "target" in data else None
    n_knots = _n_knots(data.get("solver", {}), name)
    record = {
        "path": os.path.abspath(name),
        "vehicle": {"payload_kg": vehicle.payload_kg,
                    "reference_area_m2": vehicle.reference_area_m2,
                    "drag_coefficient": vehicle.drag_coefficient},
        "stage": [rec for _, rec in built],
        "planet": planet_record, "site": site_record,
        "target": None if target is None else {n: getattr(target, n) for n in target.names},
        "solver": {"n_knots": n_knots},
    }
    return StagedConfig(vehicle=vehicle, planet=planet, site=site, target=target,
                        n_knots=n_knots, path=name, record=record)


# ---- reading ---------------------------------------------------------------------------------

def _read(name: str) -> dict:
    return read_toml(name, "a staged-vehicle configuration")


def _check_sections(data: dict, name: str) -> None:
    sections = ", ".join("[[stage]]" if s == "stage" else f"[{s}]" for s in _SECTIONS)
    for section, table in data.items():
        if section in _STUDY_SECTIONS:
            raise ValueError(f"{name}: [{section}] belongs to the study's three-stage "
                             "configuration (load_config), not to a staged vehicle's; valid "
                             f"sections: {sections}")
        if section not in _SECTIONS:
            if isinstance(table, dict):
                raise ValueError(f"{name}: unknown section [{section}]"
                                 f"{_suggest(section, _SECTIONS)}; valid sections: {sections}")
            raise ValueError(f"{name}: unknown key {section} = {_shown(table)} outside any "
                             f"section; valid sections: {sections}")
        if section != "stage" and not isinstance(table, dict):
            raise ValueError(f"{name}: {section} = {_shown(table)} is not a section; write it "
                             f"as [{section}] with its keys below")


def _values(label: str, kind: str, table: dict, name: str, *, tables=()) -> dict:
    """The keys of `table` (the section or stage called `label`, of key set `kind`) as Python
    values: numbers as finite floats (a count as given, for the library to judge whole),
    strings as given; the keys in `tables` are left to the caller."""
    numbers, strings = _NUMBERS.get(kind, {}), _STRINGS.get(kind, {})
    valid = [*numbers, *strings, *tables]
    out = {}
    for key, value in table.items():
        where = f"{name}: {label} {key} = {_shown(value)}"
        if key in numbers:
            if not _is_number(value):
                raise ValueError(f"{where} is not a number; valid range {numbers[key]}")
            out[key] = value if key == "count" else _finite_float(value, where, numbers[key])
        elif key in strings:
            if not isinstance(value, str):
                raise ValueError(f"{where} is not a string; valid: {strings[key]}")
            out[key] = value
        elif key not in tables:
            raise ValueError(f"{name}: unknown key {label} {key} = {_shown(value)}"
                             f"{_suggest(key, valid)}; valid keys: {', '.join(valid)}")
    return out


# ---- the vehicle -----------------------------------------------------------------------------

def _stage_tables(data: dict, name: str) -> list:
    if "stage" not in data:
        raise ValueError(f"{name}: no [[stage]] table; a staged vehicle has 1 to {MAX_STAGES} "
                         "[[stage]] tables, bottom first (a configuration of the study's "
                         "three-stage vehicle is loaded with load_config)")
    tables = data["stage"]
    if isinstance(tables, dict):
        raise ValueError(f"{name}: [stage] is one table; write each stage as [[stage]] (an "
                         "array of tables, bottom first)")
    if not (isinstance(tables, list) and all(isinstance(t, dict) for t in tables)):
        raise ValueError(f"{name}: stage = {_shown(tables)} is not an array of tables; write "
                         "each stage as [[stage]] with its keys below, bottom first")
    if not 1 <= len(tables) <= MAX_STAGES:
        first = f"[stage {MAX_STAGES + 1}] is one stage too many: " if tables else ""
        raise ValueError(f"{name}: {first}the file has {len(tables)} [[stage]] tables; valid "
                         f"range [1, {MAX_STAGES}]")
    return tables


def _vehicle_values(table: dict, name: str) -> dict:
    for key in _STUDY_VEHICLE_KEYS:
        if key in table:
            raise ValueError(f"{name}: [vehicle] {key} = {_shown(table[key])} belongs to the "
                             "study's three-stage vehicle; this file has [[stage]] tables, so "
                             "the stages give the masses (propellant_kg and structure_kg "
                             "each): remove it")
    values = _values("[vehicle]", "vehicle", table, name)
    if "payload_kg" not in values:
        raise ValueError(f"{name}: [vehicle] payload_kg is missing; a staged vehicle needs its "
                         f"payload, kg, valid range {_in('payload_kg')}")
    return {"reference_area_m2": float(_vehicle_default("reference_area_m2")),
            "drag_coefficient": float(_vehicle_default("drag_coefficient")), **values}


def _engine(label: str, values: dict, name: str, catalogue: Catalogue):
    """(the engine's keyword arguments, the motor's code or None) of a stage or booster."""
    given = [k for k in ENGINE_KEYS if k in values]
    if "motor" not in values:
        return {k: values[k] for k in given}, None
    code = values["motor"]
    if given:
        raise ValueError(f"{name}: {label} motor = {_toml_value(code)} gives the engine, and "
                         f"so does {', '.join(given)}; give the motor or two of thrust_kN, "
                         "isp_s, mdot_kgs and burn_s, not both")
    try:
        motor = catalogue[code]
    except UnknownMotorError:
        raise ValueError(f"{name}: {label} motor = {_toml_value(code)} is not a code of the "
                         f"packaged catalogue{_suggest(code.upper(), catalogue.codes)}; valid "
                         f"codes: {', '.join(catalogue.codes)}") from None
    return {"isp_s": motor.isp_s, "mdot_kgs": motor.mdot_kgs}, motor.code


def _require(label: str, values: dict, keys: tuple, what: str, name: str) -> None:
    for key in keys:
        if key not in values:
            needs = keys[0] if len(keys) == 1 else f"{', '.join(keys[:-1])} and {keys[-1]}"
            raise ValueError(f"{name}: {label} {key} is missing; {what} needs {needs}, and an "
                             f"engine ({_ENGINE_HELP})")


def _engine_record(engine, motor, values) -> dict:
    given = {"motor": motor} if motor else {k: values[k] for k in ENGINE_KEYS if k in values}
    return {**given, "engine": {k: getattr(engine, k) for k in ENGINE_KEYS}}


def _booster(n: int, m: int, table, name: str, catalogue: Catalogue):
    label = f"[stage {n} boosters {m}]"
    if not isinstance(table, dict):
        raise ValueError(f"{name}: {label} = {_shown(table)} is not a table; write each "
                         "booster group as [[stage.boosters]] with its keys below")
    if not table:
        raise ValueError(f"{name}: {label} is empty; give count, propellant_kg, structure_kg "
                         f"and an engine ({_ENGINE_HELP})")
    values = _values(label, "boosters", table, name)
    _require(label, values, ("count", "propellant_kg", "structure_kg"), "a booster group",
             name)
    if _is_file(values.get("motor")):
        raise ValueError(f"{name}: {label} motor = {_toml_value(values['motor'])}: boosters "
                         "burn at constant thrust; give a catalogue code or two of thrust_kN, "
                         "isp_s, mdot_kgs and burn_s (a motor file is for a [[stage]])")
    engine, motor = _engine(label, values, name, catalogue)
    try:
        group = BoosterGroup(values["count"], values["propellant_kg"], values["structure_kg"],
                             **engine, ignition_s=values.get("ignition_s", 0.0),
                             where=f"stage[{n}].boosters[{m - 1}]")
    except ValueError as err:
        raise _stage_error(name, err, motor=motor) from None
    record = {"count": group.count, "propellant_kg": group.propellant_kg,
              "structure_kg": group.structure_kg,
              **_engine_record(group.engine, motor, values), "ignition_s": group.ignition_s}
    return group, record


MOTOR_FILES = (".eng", ".csv", ".ric", ".toml")
"""A stage's `motor` with one of these endings is a motor file (relative to the config's
folder), flown as it burns; otherwise a catalogue code."""


def _is_file(motor) -> bool:
    return isinstance(motor, str) and motor.lower().endswith(MOTOR_FILES)


def _motor_file(label: str, values: dict, name: str, folder: str):
    """(the engine's keyword arguments, the file as given) of a stage whose motor is a file:
    its table, which sets the propellant and the engine."""
    from ..model.motors import load_motor

    given = [k for k in ENGINE_KEYS if k in values]
    if given:
        raise ValueError(f"{name}: {label} motor = {_toml_value(values['motor'])} gives the "
                         f"engine, and so does {', '.join(given)}; give one or the other")
    path = os.path.join(folder, values["motor"])
    try:
        table = load_motor(path).table()
    except (OSError, ValueError) as err:
        raise ValueError(f"{name}: {label} motor = {_toml_value(values['motor'])}: "
                         f"{' '.join(str(err).split())}") from None
    return {"motor": table}, values["motor"]


def _stage(n: int, table: dict, name: str, catalogue: Catalogue, folder: str = "."):
    label = f"[stage {n}]"
    if not table:
        raise ValueError(f"{name}: {label} is empty; give propellant_kg, structure_kg and an "
                         f"engine ({_ENGINE_HELP})")
    values = _values(label, "stage", table, name, tables=("boosters",))
    from_file = _is_file(values.get("motor"))
    _require(label, values, ("structure_kg",) if from_file else ("propellant_kg",
                                                                  "structure_kg"),
             "every stage", name)
    if from_file:
        engine, motor = _motor_file(label, values, name, folder)
    else:
        engine, motor = _engine(label, values, name, catalogue)
    cutoff = values.get("cutoff", "burnout")
    if motor and cutoff == "free":
        raise ValueError(f"{name}: {label} cutoff = 'free' needs a liquid engine; motor = "
                         f"{_toml_value(motor)} is a solid motor, which burns to depletion: "
                         "give the engine as two of thrust_kN, isp_s, mdot_kgs and burn_s, or "
                         "leave cutoff out")
    groups = table.get("boosters", [])
    if not isinstance(groups, list):
        raise ValueError(f"{name}: {label} boosters = {_shown(groups)} is not an array of "
                         "tables; write each booster group as [[stage.boosters]] below its "
                         "[[stage]]")
    built = [_booster(n, m, g, name, catalogue) for m, g in enumerate(groups, start=1)]
    try:
        stage = Stage(values.get("propellant_kg"), values["structure_kg"], **engine, cutoff=cutoff,
                      cutoff_s=values.get("cutoff_s"),
                      coast_before_s=values.get("coast_before_s", 0.0),
                      boosters=[g for g, _ in built], where=f"stage[{n}]")
    except ValueError as err:
        raise _stage_error(name, err, motor=motor) from None
    record = {"propellant_kg": stage.propellant_kg, "structure_kg": stage.structure_kg,
              **_engine_record(stage.engine, motor, values), "cutoff": stage.cutoff,
              "cutoff_s": stage.cutoff_s, "coast_before_s": stage.coast_before_s,
              "boosters": [rec for _, rec in built]}
    return stage, record


# The labels the constructors are given (`stage[2]`, `stage[1].boosters[0]`, 0-based groups as
# the library counts them), with the field after them.
_LABEL = re.compile(r"\bstage\[(\d+)\](?:\.boosters\[(\d+)\])?(?:\.(\w+))?")


def _rewrite(match: re.Match) -> str:
    n, j, key = match.groups()
    label = f"[stage {n}" + (f" boosters {int(j) + 1}" if j is not None else "") + "]"
    return label + (f" {key}" if key else "")


def _stage_error(name: str, err: Exception, *, motor=None, section=None) -> ValueError:
    """A constructor's message in the file's names: `stage[2].propellant_kg` becomes
    `[stage 2] propellant_kg`, `stage[1].boosters[0]` `[stage 1 boosters 1]`; a message with no
    stage label is about `section`'s own keys."""
    msg = " ".join(str(err).split())
    if not _LABEL.match(msg):
        return ValueError(f"{name}: [{section}] {msg}")
    msg = _LABEL.sub(_rewrite, msg)
    if motor is None and "give exactly two of" in msg:
        msg += "; or motor = a code of the packaged catalogue"
    return ValueError(f"{name}: {msg}")


# ---- planet, site, target, solver ------------------------------------------------------------

def _section_error(name: str, section: str, err: Exception) -> ValueError:
    # "planet.mu_km3_s2 = ..." and "target constrains nothing" name the section themselves.
    msg = re.sub(rf"^{section}[. ]", "", " ".join(str(err).split()))
    return ValueError(f"{name}: [{section}] {msg}")


def _planet(table: dict, name: str):
    values = {"mu_km3_s2": float(EARTH.mu_km3_s2), "radius_km": float(EARTH.radius_km),
              "rotation_rad_s": float(EARTH.rotation_rad_s),
              "rho0_kgm3": float(ExponentialAtmosphere().rho0_kgm3),
              "scale_height_km": float(ExponentialAtmosphere().scale_height_km),
              **_values("[planet]", "planet", table, name)}
    try:
        atmosphere = ExponentialAtmosphere(values["rho0_kgm3"], values["scale_height_km"])
        planet = Planet(values["mu_km3_s2"], values["radius_km"], values["rotation_rad_s"],
                        atmosphere)
    except ValueError as err:
        raise _section_error(name, "planet", err) from None
    return planet, values


def _site(table: dict, name: str):
    values = {key: float(_site_default(key)) for key in _NUMBERS["site"]}
    values.update(_values("[site]", "site", table, name))
    try:
        return LaunchSite(**values), values
    except ValueError as err:
        raise _section_error(name, "site", err) from None


def _target(table: dict, name: str) -> ElementTarget:
    values = _values("[target]", "target", table, name)
    try:
        return ElementTarget(**values)
    except ValueError as err:
        raise _section_error(name, "target", err) from None


def _n_knots(table: dict, name: str) -> int:
    for key, value in table.items():
        if key != "n_knots":
            raise ValueError(f"{name}: unknown key [solver] {key} = {_shown(value)}"
                             f"{_suggest(key, ['n_knots'])}; valid keys: n_knots")
    value = table.get("n_knots", DEFAULT_N_KNOTS)
    try:
        check_count("n_knots", value, lo=2)
    except ValueError as err:
        raise _section_error(name, "solver", err) from None
    return value
