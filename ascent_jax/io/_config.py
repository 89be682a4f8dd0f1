"""Configuration files: the vehicle, scenario, motor catalogue and target orbit in one TOML.

    [vehicle]    total_mass_kg, stage_shares, structural_efficiency, payload_kg, reading,
                 reference_area_m2, drag_coefficient        (Vehicle.from_shares)
    [scenario]   v0_kms, gamma0_deg, t_final_s, atmosphere ("exponential" | "us1976"),
                 scale_height_km (exponential only), latitude_deg, longitude_deg,
                 azimuth_deg, earth_rotation_rad_s            (Scenario)
    [catalogue]  path (a motor CSV; relative to the TOML file's folder; "" = the packaged one)
    [target]     rp_km, ra_km                                (OrbitTarget)
    [motors]     stage1, stage2, stage3 (each a catalogue code or a motor file, relative to
                 the TOML file's folder; all three or none)   (Design.from_motors)

Every section and key is optional; a missing one keeps the library default, so an empty file
is the default configuration. `default_config_toml()` (`python -m ascent_jax config --print`)
writes every key with its default and a one-line comment. An unknown section or key, a value
of the wrong type, an out-of-range value and a TOML syntax error are each one ValueError line
that names the file, `[section] key`, the value and the valid range.
"""

import dataclasses
import difflib
import inspect
import json
import math
import os
import re
import tomllib
from collections.abc import Mapping

import equinox as eqx

from .._util import short_number
from ..model import (
    MAX_STEERING_DEG,
    OMEGA_EARTH_RAD_S,
    PAYLOAD_READINGS,
    R_EARTH_KM,
    TARGET,
    TRIGGERS,
    Catalogue,
    ExponentialAtmosphere,
    Guidance,
    Ignition,
    OrbitTarget,
    Scenario,
    USStandardAtmosphere1976,
    Vehicle,
    domain_of,
    load_catalogue,
)

__all__ = ["Config", "default_config_toml", "load_config"]

_MODEL_DOC = "docs/model.md"
"""The model document; each key's comment names its section there."""

ATMOSPHERES = ("exponential", "us1976")
"""Values of `[scenario] atmosphere`."""


@dataclasses.dataclass(frozen=True)
class _Key:
    name: str
    kind: str  # "number", "numbers3", "number_or_numbers3", "choice", "path"
    default: object
    valid: str  # the valid range, as error messages and the commented TOML state it
    comment: str  # one line: meaning and unit
    doc: str  # the docs/model.md section
    choices: tuple[str, ...] = ()


def _in(name):
    """The valid range of `name`, from the parameter registry (the one home of domains)."""
    return domain_of(name).domain()


def _from_shares_default(name):
    return inspect.signature(Vehicle.from_shares).parameters[name].default


def _scenario_default(name):
    return {f.name: f.default for f in dataclasses.fields(Scenario)}[name]


# The defaults are read from the library, so that the file and the code never disagree.
_SCHEMA: dict[str, tuple[_Key, ...]] = {
    "vehicle": (
        _Key("total_mass_kg", "number", float(_from_shares_default("total_mass_kg")),
             _in("total_mass_kg"),
             f"kg, in {_in('total_mass_kg')}: the mass the stages share (the liftoff mass under "
             "payload_in_stage3)",
             "Vehicle"),
        _Key("stage_shares", "numbers3",
             tuple(float(x) for x in _from_shares_default("shares")),
             "3 numbers, stage 1 first, each in (0, 1), summing to 1",
             "each stage's share of total_mass_kg, stage 1 first; each in (0, 1), sum 1",
             "Vehicle"),
        _Key("structural_efficiency", "number_or_numbers3",
             float(_from_shares_default("structural_efficiency")),
             f"{_in('structural_efficiency')}, one value or 3 (one per stage)",
             f"SE = m_c/(m_c + m_p) in {_in('structural_efficiency')}: one value, or one per "
             "stage [SE1, SE2, SE3]",
             "Vehicle"),
        _Key("payload_kg", "number", float(_from_shares_default("payload_kg")), _in("payload_kg"),
             f"kg, in {_in('payload_kg')}: the payload", "Vehicle"),
        _Key("reading", "choice", _from_shares_default("reading"),
             " | ".join(f'"{r}"' for r in PAYLOAD_READINGS),
             "where the payload sits: " + " | ".join(f'"{r}"' for r in PAYLOAD_READINGS),
             "Vehicle", PAYLOAD_READINGS),
        _Key("reference_area_m2", "number", float(_from_shares_default("reference_area_m2")),
             _in("reference_area_m2"),
             f"m², in {_in('reference_area_m2')}: the drag reference area S (default: 0.55 m "
             "diameter)",
             "Vehicle"),
        _Key("drag_coefficient", "number", float(_from_shares_default("drag_coefficient")),
             _in("drag_coefficient"),
             f"C_D, in {_in('drag_coefficient')}: the drag coefficient", "Vehicle"),
    ),
    "scenario": (
        _Key("v0_kms", "number", float(_scenario_default("v0_kms")), _in("v0_kms"),
             f"km/s, in {_in('v0_kms')}: the launch speed V0", "Equations of motion"),
        _Key("gamma0_deg", "number", float(_scenario_default("gamma0_deg")), _in("gamma0_deg"),
             f"deg, in {_in('gamma0_deg')}: the launch flight-path angle above the horizontal",
             "Equations of motion"),
        _Key("t_final_s", "number", float(_scenario_default("t_final_s")), _in("t_final_s"),
             f"s, in {_in('t_final_s')}: the end of the flight (a later last burnout ends it "
             "instead)",
             "Phases and end of flight"),
        _Key("atmosphere", "choice", "exponential", " | ".join(f'"{a}"' for a in ATMOSPHERES),
             '"exponential" (rho0 exp(-h/H)) | "us1976" (U.S. Standard Atmosphere 1976)',
             "Equations of motion", ATMOSPHERES),
        _Key("scale_height_km", "number", float(ExponentialAtmosphere().scale_height_km),
             _in("scale_height_km"),
             f'km, in {_in("scale_height_km")}: the scale height H (only with atmosphere = '
             '"exponential")',
             "Equations of motion"),
        _Key("latitude_deg", "number", float(_scenario_default("latitude_deg")),
             _in("latitude_deg"),
             f"deg, in {_in('latitude_deg')}: the launch site's geocentric latitude (Biak: -1.0)",
             "Launch site and the rotating Earth"),
        _Key("longitude_deg", "number", float(_scenario_default("longitude_deg")),
             _in("longitude_deg"),
             f"deg, in {_in('longitude_deg')}: the launch site's longitude, east positive "
             "(Biak: 136.0)",
             "Launch site and the rotating Earth"),
        _Key("azimuth_deg", "number", float(_scenario_default("azimuth_deg")),
             _in("azimuth_deg"),
             f"deg, in {_in('azimuth_deg')}: the launch heading, clockwise from north (90 = "
             "due east)",
             "Launch site and the rotating Earth"),
        _Key("earth_rotation_rad_s", "number", float(_scenario_default("earth_rotation_rad_s")),
             _in("earth_rotation_rad_s"),
             f"rad/s, in {_in('earth_rotation_rad_s')}: the Earth's rotation rate (0: the "
             f"study's non-rotating Earth; {OMEGA_EARTH_RAD_S!r}: the real one)",
             "Launch site and the rotating Earth"),
    ),
    "catalogue": (
        _Key("path", "path", "", 'a CSV file, or "" for the packaged catalogue',
             'a motor CSV, relative to this file\'s folder; "" = the packaged restored Table 2',
             "Motor catalogue"),
    ),
    "target": (
        _Key("rp_km", "number", float(TARGET.rp_km), f"({R_EARTH_KM:g}, inf)",
             "km, > R_E: the target orbit's periapsis radius (R_E + 100 km)", "Target orbit"),
        _Key("ra_km", "number", float(TARGET.ra_km), "[rp_km, inf)",
             "km, >= rp_km: the target orbit's apoapsis radius (R_E + 200 km)", "Target orbit"),
        _Key("inclination_deg", "number", None, "[0, 180], or leave it out for any plane",
             "deg, in [0, 180]: the target orbit's inclination (absent: any plane), e.g. 10.0",
             "Target orbit"),
        _Key("ra_tol_km", "number", float(TARGET.ra_tol_km), "(0, inf)",
             "km, > 0: the reach criterion's tolerance on |ra - ra*|", "Target orbit"),
        _Key("rp_min_km", "number", float(TARGET.rp_min_km), f"({R_EARTH_KM:g}, inf)",
             "km, > R_E: the reach criterion's least periapsis radius (about 99 km altitude)",
             "Target orbit"),
        _Key("inclination_tol_deg", "number", float(TARGET.inclination_tol_deg), "(0, 180]",
             "deg: the reach criterion's tolerance on |i - i*| (with an inclination)",
             "Target orbit"),
    ),
    "motors": tuple(
        _Key(f"stage{n}", "path", "", 'a catalogue code (e.g. "1D"), a motor file, or ""',
             f"stage {n}'s motor: a catalogue code, or a .eng/.csv/.ric/.toml file relative to "
             'this file\'s folder ("" = none; give all three or none)', "Motors in flight")
        for n in (1, 2, 3)),
    "steering": (
        _Key("t_s", "numbers", None, "strictly increasing times, s, one per angle",
             "s: the knot times of the thrust's steering angle (absent: the gravity turn)",
             "Steering and limits"),
        _Key("angle_deg", "numbers", None,
             f"angles in [{-MAX_STEERING_DEG:g}, {MAX_STEERING_DEG:g}] deg, one per knot time",
             "deg, + toward the vertical: the steering angle at each knot, linear between",
             "Steering and limits"),
    ),
    "guidance": tuple(
        key for n in (2, 3) for key in (
            _Key(f"ignition{n}", "choice", None, " | ".join(f'"{t}"' for t in TRIGGERS),
                 f"how stage {n} ignites: " + " | ".join(f'"{t}"' for t in TRIGGERS)
                 + " (absent or \"coast\": after the design's fixed coast)",
                 "Ignition triggers", TRIGGERS),
            _Key(f"ignition{n}_value", "number", None,
                 "s >= 0 (apoapsis_lead), deg in (-90, 90) (flight_path_angle), km > 0 "
                 "(altitude)",
                 f"the trigger's value: s before the predicted apoapsis, the flight-path angle "
                 f"(deg) or the altitude (km) at which stage {n} ignites", "Ignition triggers"),
            _Key(f"ignition{n}_max_coast_s", "number", None, "(0, inf) s",
                 f"s: the longest coast before stage {n} (a trigger not met by then ignites it "
                 "there; default 600)", "Ignition triggers"))) + (
        _Key("steer", "numbers", None, "a list of stages from [2, 3]",
             "the stages whose burns the guidance steers in closed loop, e.g. [2, 3] (absent: "
             "open-loop steering)", "Closed-loop steering"),
        _Key("cycle_s", "number", None, "(0, inf) s",
             "s: the guidance's major cycle (default 1)", "Closed-loop steering"),
        _Key("max_cycles", "number", None, "an integer >= 1",
             "the most guidance cycles of one burn (default 4)", "Closed-loop steering"),
        _Key("rp_aim_km", "number", None, "(R_E, ra*] km",
             "km: the periapsis the last steered burn aims at (default: the middle of "
             "[rp_min_km, ra_km] of [target])", "Closed-loop steering"),
    ),
}

_SECTION_TITLES = {
    "vehicle": "The three-stage vehicle: mass model and aerodynamics (Vehicle.from_shares).",
    "scenario": "Launch site and state, end of flight, atmosphere, Earth's rotation (Scenario).",
    "catalogue": "The solid-motor catalogue that motor codes refer to (load_catalogue).",
    "target": "The target orbit: the reach criterion and the design objective (OrbitTarget).",
    "steering": "A steering program of the thrust, delta(t), during the burns (Steering).",
    "motors": "The motors `fly` flies when no --motors, --isp or --mdot is given "
              "(Design.from_motors).",
    "guidance": "Ignition of stages 2 and 3 on the vehicle's own state (Guidance).",
}

# Library argument names that differ from the file's keys (for error messages).
_LIBRARY_NAMES = {"vehicle": {"shares": "stage_shares"}}


@dataclasses.dataclass(frozen=True, eq=False)
class Config:
    """A loaded configuration: the objects the library takes, and where they came from.

    vehicle, scenario, catalogue, target: pass them on (`fly(design, c.vehicle, c.scenario)`,
        `sweep(..., vehicle=c.vehicle, scenario=c.scenario, catalogue=c.catalogue)`,
        `reached_target(flight, c.target)`, ...).
    path: the TOML file (None: the defaults, no file).
    settings: the effective value of every key, by section then key (the file's names; the
        catalogue path resolved, "" for the packaged one).
    given: the "section.key" names that the file set.

    Two Configs are equal when their vehicle, scenario, catalogue and target are (the path,
    the settings and `given` are not compared).
    """

    vehicle: Vehicle
    scenario: Scenario
    catalogue: Catalogue
    target: OrbitTarget
    path: str | None = None
    settings: Mapping = dataclasses.field(default_factory=dict)
    given: frozenset = frozenset()
    motors: tuple[str, str, str] | None = None
    """[motors]: each stage's catalogue code or motor file (resolved), or None."""

    def __eq__(self, other):
        if not isinstance(other, Config):
            return NotImplemented
        return (bool(eqx.tree_equal(self.vehicle, other.vehicle))
                and bool(eqx.tree_equal(self.scenario, other.scenario))
                and bool(eqx.tree_equal(self.target, other.target))
                and dict(self.catalogue) == dict(other.catalogue)
                and self.motors == other.motors)

    __hash__ = None

    def vehicle_kwargs(self, **overrides) -> dict:
        """The keyword arguments of `Vehicle.from_shares` that give `vehicle`, with `overrides`
        replacing some, e.g. the same vehicle with another payload:
        `Vehicle.from_shares(**c.vehicle_kwargs(payload_kg=80.0), warn=False)`."""
        v = self.settings.get("vehicle")
        if not v:
            raise ValueError("this Config was not made by load_config; its vehicle has no "
                             "from_shares settings")
        kwargs = {("shares" if k == "stage_shares" else k): val for k, val in v.items()}
        kwargs.update(overrides)
        return {k: list(val) if isinstance(val, tuple) else val for k, val in kwargs.items()}

    def record(self) -> dict:
        """A JSON-ready record for result files: the file and every effective setting."""
        return {"path": None if self.path is None else os.path.abspath(self.path),
                **{s: {k: list(v) if isinstance(v, tuple) else v for k, v in keys.items()}
                   for s, keys in self.settings.items()}}

    def to_toml(self) -> str:
        """The effective settings as a commented TOML file (`load_config` of it gives an equal
        Config)."""
        if not self.settings:
            raise ValueError("this Config was not made by load_config; it has no settings to "
                             "write")
        return _render(self.settings, source=self.path)


def load_config(path: str | os.PathLike | None = None) -> Config:
    """Read a configuration TOML (see the module docstring); None gives the defaults.

    Raises ValueError, one line naming the file: a file that cannot be read, a TOML syntax
    error (with its line and column), an unknown section or key (with the valid ones), a value
    of the wrong type or out of range (naming `[section] key`, the value and the valid range),
    `scale_height_km` with the us1976 atmosphere, or a catalogue that does not load.
    """
    if path is None:
        return _build({}, name="(defaults)", folder=os.getcwd(), path=None)
    name = os.fspath(path)
    data = read_toml(name, "a configuration",
                     " (see `python -m ascent_jax config --print`)")
    folder = os.path.dirname(os.path.abspath(name))
    return _build(data, name=name, folder=folder, path=name)


def read_toml(name: str, kind: str, hint: str = "") -> dict:
    """The TOML file `name` as a dict; one ValueError line naming the file otherwise (`kind`:
    what the file should be, e.g. "a configuration"; `hint`: where to look, appended)."""
    try:
        with open(name, "rb") as fh:
            return tomllib.load(fh)
    except OSError as err:
        raise ValueError(f"{name}: cannot read the configuration ({err.strerror or err})") \
            from None
    except UnicodeDecodeError:
        raise ValueError(f"{name}: not a UTF-8 text file; {kind} is TOML{hint}") from None
    except tomllib.TOMLDecodeError as err:
        raise ValueError(_syntax_error(name, err)) from None
    except RecursionError:
        raise ValueError(f"{name}: nested too deeply to be a configuration{hint}") from None


def default_config_toml() -> str:
    """The default configuration as a commented TOML file: every key with its default value
    and a one-line comment (unit, meaning, valid range, docs/model.md section).
    `load_config` of it gives the default Config."""
    settings = {s: {k.name: k.default for k in keys} for s, keys in _SCHEMA.items()}
    return _render(settings, source=None)


# ---- reading ---------------------------------------------------------------------------------

def _syntax_error(name: str, err: Exception) -> str:
    msg = " ".join(str(err).split())
    m = re.search(r"\s*\(at line (\d+), column (\d+)\)$", msg)
    if m:
        return (f"{name}: line {m.group(1)}, column {m.group(2)}: not valid TOML "
                f"({msg[:m.start()]})")
    return f"{name}: not valid TOML ({msg})"


def _toml_value(value) -> str:
    """`value` as TOML writes it (for messages and the rendered file)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + "}"
    return repr(value)


def _suggest(word: str, options) -> str:
    close = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _shown(value) -> str:
    """`value` as TOML writes it, with an integer of more than 24 digits shortened."""
    if isinstance(value, int) and not isinstance(value, bool) and len(str(abs(value))) > 24:
        return short_number(value)
    if isinstance(value, list):
        return "[" + ", ".join(_shown(v) for v in value) + "]"
    text = _toml_value(value)
    return text if len(text) <= 200 else text[:120] + "..."


def _finite_float(value, where: str, valid: str) -> float:
    """A TOML number as a finite float; an integer too large for a float, or inf/nan, is a
    ValueError naming the key and the valid range."""
    try:
        x = float(value)
    except OverflowError:
        raise ValueError(f"{where} is too large for a float; valid range {valid}") from None
    if not math.isfinite(x):
        raise ValueError(f"{where} is not finite; valid range {valid}")
    return x


def _convert(section: str, key: _Key, value, name: str):
    where = f"{name}: [{section}] {key.name} = {_shown(value)}"
    if key.kind == "number":
        if not _is_number(value):
            raise ValueError(f"{where} is not a number; valid range {key.valid}")
        return _finite_float(value, where, key.valid)
    if key.kind in ("numbers3", "number_or_numbers3"):
        if key.kind == "number_or_numbers3" and _is_number(value):
            return _finite_float(value, where, key.valid)
        if not (isinstance(value, list) and len(value) == 3 and all(map(_is_number, value))):
            what = ("a number or a list of 3 numbers" if key.kind == "number_or_numbers3"
                    else "a list of 3 numbers")
            raise ValueError(f"{where} is not {what}; valid: {key.valid}")
        return tuple(_finite_float(v, where, key.valid) for v in value)
    if key.kind == "numbers":
        if not (isinstance(value, list) and value and all(map(_is_number, value))):
            raise ValueError(f"{where} is not a list of numbers; valid: {key.valid}")
        return tuple(_finite_float(v, where, key.valid) for v in value)
    if key.kind == "choice":
        if value not in key.choices:
            raise ValueError(f"{where} is not one of {key.valid}")
        return value
    if key.kind == "path":
        if not isinstance(value, str):
            raise ValueError(f"{where} is not a string; valid: {key.valid}")
        return value
    raise AssertionError(key.kind)


def _check_layout(data: dict, name: str) -> None:
    if "stage" in data:
        raise ValueError(f"{name}: [[stage]] tables describe a staged vehicle, which the "
                         "study's three-stage commands do not fly; load it with "
                         'load_staged_config (docs/model.md, "Planet and staged vehicles")')
    sections = ", ".join(f"[{s}]" for s in _SCHEMA)
    for section, table in data.items():
        if section not in _SCHEMA:
            if isinstance(table, dict):
                raise ValueError(f"{name}: unknown section [{section}]"
                                 f"{_suggest(section, _SCHEMA)}; valid sections: {sections}")
            raise ValueError(f"{name}: unknown key {section} = {_toml_value(table)} outside "
                             f"any section; valid sections: {sections}")
        if not isinstance(table, dict):
            raise ValueError(f"{name}: {section} = {_toml_value(table)} is not a section; "
                             f"write it as [{section}] with its keys below")
        valid = [k.name for k in _SCHEMA[section]]
        for key, value in table.items():
            if key not in valid:
                raise ValueError(f"{name}: unknown key [{section}] {key} = "
                                 f"{_toml_value(value)}{_suggest(key, valid)}; valid keys: "
                                 f"{', '.join(valid)}")


def _library_error(name: str, section: str, err: Exception, prefix: str = "") -> ValueError:
    msg = " ".join(str(err).split())
    for lib, key in _LIBRARY_NAMES.get(section, {}).items():
        if msg.startswith(lib + " ") or msg.startswith(lib + "["):
            msg = key + msg[len(lib):]
    return ValueError(f"{name}: [{section}] {prefix}{msg}")


def _steering(values: dict, name: str) -> dict:
    """{"steering": Steering} of a [steering] section (empty without one)."""
    if not values:
        return {}
    if set(values) != {"t_s", "angle_deg"}:
        missing = "t_s" if "t_s" not in values else "angle_deg"
        raise ValueError(f"{name}: [steering] {missing} is missing; a steering program needs "
                         "both t_s and angle_deg, one angle per knot time")
    from ..model import Steering

    try:
        return {"steering": Steering(values["t_s"], values["angle_deg"])}
    except ValueError as err:
        raise ValueError(f"{name}: [steering] {err}") from None


def _guidance(values: dict, name: str, target) -> dict:
    """{"guidance": Guidance} of a [guidance] section (empty without one), aimed at `target`."""
    if not values:
        return {}
    ignitions = {}
    for n in (2, 3):
        trigger = values.get(f"ignition{n}", "coast")
        value = values.get(f"ignition{n}_value")
        if trigger != "coast" and value is None:
            raise ValueError(f"{name}: [guidance] ignition{n}_value is missing; the trigger "
                             f"{trigger!r} needs its value")
        try:
            ignitions[f"ignition{n}"] = Ignition(
                trigger, 0.0 if value is None else value,
                max_coast_s=values.get(f"ignition{n}_max_coast_s", 600.0))
        except ValueError as err:
            raise ValueError(f"{name}: [guidance] ignition{n}: {err}") from None
    cycles = values.get("max_cycles", 4.0)
    if cycles != int(cycles) or cycles < 1:
        raise ValueError(f"{name}: [guidance] max_cycles = {_shown(cycles)} is not an integer "
                         ">= 1")
    steer = values.get("steer", ())
    if any(s not in (2.0, 3.0) for s in steer):
        raise ValueError(f"{name}: [guidance] steer = {[_shown(s) for s in steer]} names a "
                         "stage outside [2, 3]; valid: a list of stages from [2, 3]")
    try:
        guidance = Guidance.for_target(target, **ignitions, steer=[int(s) for s in steer],
                                       cycle_s=values.get("cycle_s", 1.0),
                                       max_cycles=int(cycles))
        if "rp_aim_km" in values:
            guidance = Guidance(guidance.ignition2, guidance.ignition3, steer=guidance.steer,
                                cycle_s=guidance.cycle_s, max_cycles=guidance.max_cycles,
                                ra_aim_km=guidance.ra_aim_km, rp_aim_km=values["rp_aim_km"])
    except ValueError as err:
        raise ValueError(f"{name}: [guidance] {err}") from None
    return {"guidance": guidance}


def _build(data: dict, *, name: str, folder: str, path: str | None) -> Config:
    _check_layout(data, name)
    given = frozenset(f"{s}.{k}" for s, table in data.items() for k in table)
    values = {s: {k.name: _convert(s, k, data[s][k.name], name)
                  for k in keys if k.name in data.get(s, {})}
              for s, keys in _SCHEMA.items()}
    settings = {s: {k.name: values[s].get(k.name, k.default) for k in keys}
                for s, keys in _SCHEMA.items()}

    # [vehicle]: only the given keys, so that an empty section is exactly the default vehicle.
    kwargs = {("shares" if k == "stage_shares" else k): v for k, v in values["vehicle"].items()}
    try:
        vehicle = Vehicle.from_shares(**kwargs, warn=False)
    except ValueError as err:
        raise _library_error(name, "vehicle", err) from None

    sc = values["scenario"]
    atmosphere = sc.get("atmosphere", "exponential")
    if atmosphere == "us1976":
        if "scale_height_km" in sc:
            raise ValueError(f"{name}: [scenario] scale_height_km = "
                             f"{_toml_value(sc['scale_height_km'])} applies only to atmosphere "
                             '= "exponential", not "us1976"; remove it')
        del settings["scenario"]["scale_height_km"]
    kw = {k: sc[k] for k in ("v0_kms", "gamma0_deg", "t_final_s", "latitude_deg",
                             "longitude_deg", "azimuth_deg", "earth_rotation_rad_s") if k in sc}
    tg = values["target"]
    if tg:
        try:
            target = OrbitTarget(rp_km=tg.get("rp_km", float(TARGET.rp_km)),
                                 ra_km=tg.get("ra_km", float(TARGET.ra_km)),
                                 inclination_deg=tg.get("inclination_deg"),
                                 **{k: tg[k] for k in ("ra_tol_km", "rp_min_km",
                                                       "inclination_tol_deg") if k in tg})
        except ValueError as err:
            raise _library_error(name, "target", err) from None
    else:
        target = TARGET
    kw.update(_steering(values["steering"], name))
    kw.update(_guidance(values["guidance"], name, target))
    try:
        if atmosphere == "us1976":
            kw["atmosphere"] = USStandardAtmosphere1976()
        elif "scale_height_km" in sc:
            kw["atmosphere"] = ExponentialAtmosphere(scale_height_km=sc["scale_height_km"])
        elif "atmosphere" in sc:
            kw["atmosphere"] = ExponentialAtmosphere()
        scenario = Scenario(**kw)
    except ValueError as err:
        raise _library_error(name, "scenario", err) from None

    cat_path = settings["catalogue"]["path"]
    if cat_path:
        resolved = os.path.expanduser(cat_path)
        if not os.path.isabs(resolved):
            resolved = os.path.join(folder, resolved)
        resolved = os.path.normpath(resolved)
        try:
            catalogue = load_catalogue(resolved)
        except ValueError as err:
            raise _library_error(name, "catalogue", err,
                                 prefix=f"path = {_toml_value(cat_path)}: ") from None
        settings["catalogue"]["path"] = resolved
    else:
        catalogue = load_catalogue()


    return Config(vehicle=vehicle, scenario=scenario, catalogue=catalogue, target=target,
                  path=path, settings=settings, given=given,
                  motors=_motors(settings["motors"], folder, name))


def _motors(values: dict, folder: str, name: str) -> tuple[str, str, str] | None:
    """[motors] resolved: codes as given, motor files relative to the TOML file's folder."""
    from ..model.motors import is_motor_file

    given = [values[f"stage{n}"].strip() for n in (1, 2, 3)]
    if not any(given):
        return None
    if not all(given):
        missing = ", ".join(f"stage{n}" for n, v in zip((1, 2, 3), given, strict=True) if not v)
        raise ValueError(f"{name}: [motors] {missing} is missing; give all three stages (a "
                         "catalogue code or a motor file each) or none")
    out = []
    for n, value in zip((1, 2, 3), given, strict=True):
        if is_motor_file(value):
            resolved = os.path.expanduser(value)
            if not os.path.isabs(resolved):
                resolved = os.path.normpath(os.path.join(folder, resolved))
            values[f"stage{n}"] = resolved
            value = resolved
        out.append(value)
    return tuple(out)


# ---- writing ---------------------------------------------------------------------------------

def _render(settings: Mapping, *, source: str | None) -> str:
    lines = [
        "# ascent_jax configuration (TOML). Every section and key is optional: a missing one",
        "# keeps the library default. Use it with `python -m ascent_jax fly|sweep|reference",
        "# --config FILE.toml` or an experiment's --config; flags given on the command line",
        "# override the file. The model is described in docs/model.md.",
    ]
    if source is None:
        lines.append("# These are the defaults (python -m ascent_jax config --print).")
    else:
        lines.append(f"# The effective settings of {os.path.abspath(source)}.")
    for section, keys in _SCHEMA.items():
        lines += ["", f"# {_SECTION_TITLES[section]}", f"[{section}]"]
        for key in keys:
            lines.append(f'# {key.comment}; {_MODEL_DOC}, "{key.doc}"')
            value = settings.get(section, {}).get(key.name)
            if value is not None:
                lines.append(f"{key.name} = {_toml_value(value)}")
            elif key.default is None:
                lines.append(f"# {key.name} =   (absent by default)")
            else:
                lines.append(f"# {key.name} = {_toml_value(key.default)}")
    return "\n".join(lines) + "\n"
