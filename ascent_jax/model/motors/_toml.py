"""The TOML grain-motor format of ascent_jax: the `.ric` content with SI units in the key names.

    name = "simple"                         # optional (default: the file name)
    ambient_pressure_Pa = 101325.0          # optional, Pa (default 101325)
    web_burnout_threshold_m = 0.000254      # optional, m (default 2.54e-5, openMotor's)
    thrust_burnout_threshold_pct = 0.1      # optional, % of peak (fixed-step scheme only)
    timestep_s = 0.03                       # optional, s (fixed-step scheme only)

    [propellant]
    name = "MIT - Cherry Limeade"           # optional
    density_kgm3 = 1680.0
    a = 3.517e-5        # burn-rate coefficient, m/(s Pa^n): r = a P^n, P in Pa
    n = 0.3273          # burn-rate exponent, < 1
    k = 1.21            # ratio of specific heats, > 1
    T_K = 3500.0        # flame temperature, K
    M_gmol = 23.67      # exhaust molar mass, g/mol
    # or, instead of a..M_gmol, one table per pressure range (openMotor's tabs):
    # [[propellant.tabs]]
    # min_pressure_Pa = 0.0
    # max_pressure_Pa = 6.895e6
    # a = ...; n = ...; k = ...; T_K = ...; M_gmol = ...   (one key per line)

    [nozzle]
    throat_diameter_m = 0.01397
    exit_diameter_m = 0.034925
    efficiency = 0.9                        # optional (default 1)
    divergence_half_angle_deg = 15.0        # optional (default 0)
    throat_length_m = 0.00381               # optional (default 0)
    erosion_coeff_m_per_s_Pa = 0.0          # optional: d(d_t)/dt += 2 × this × P
    slag_coeff_m_Pa_per_s = 0.0             # optional: d(d_t)/dt -= 2 × this / P

    [[grains]]                              # forward end first
    type = "BATES"                          # "BATES", "Tube" (BATES, both ends inhibited)
                                            # or "End Burner" (forward-most only)
    count = 2                               # optional: identical segments (default 1)
    diameter_m = 0.083058
    length_m = 0.1397
    core_diameter_m = 0.03175               # BATES and Tube
    inhibited_ends = "Neither"              # BATES: Neither | Top | Bottom | Both

Errors name the file, the line of the key and the key (lines are found for the layout above:
one key per line, standard table headers). A key that is not above (a misspelling, a BATES key
on an end burner, a single law beside [[propellant.tabs]]) is refused, naming its section and
the valid keys. At most 16 [[grains]] tables (`MAX_GRAIN_ENTRIES`; `count` stacks identical
segments at no cost).
"""

import json
import math
import os
import re
import tomllib

import numpy as np

from ._checks import MotorFileError
from ._constants import (
    MAX_GRAIN_ENTRIES,
    P_STANDARD_PA,
    THRUST_BURNOUT_THRESHOLD_PCT,
    TIMESTEP_S,
    WEB_BURNOUT_THRESHOLD_M,
)
from ._grain import INHIBITED_ENDS, BatesGrain, EndBurner
from ._motor import GrainMotor
from ._nozzle import Nozzle
from ._propellant import Propellant
from ._source import Source

__all__ = ["load_grain_toml", "parse_grain_toml", "to_toml_text"]

_TAB = ("a", "n", "k", "T_K", "M_gmol")
_NOZZLE = {"throat_m": ("throat_diameter_m", None), "exit_m": ("exit_diameter_m", None),
           "efficiency": ("efficiency", 1.0), "divergence_deg": ("divergence_half_angle_deg", 0.0),
           "throat_length_m": ("throat_length_m", 0.0),
           "erosion_coeff": ("erosion_coeff_m_per_s_Pa", 0.0),
           "slag_coeff": ("slag_coeff_m_Pa_per_s", 0.0)}
_CONFIG = {"ambient_Pa": ("ambient_pressure_Pa", P_STANDARD_PA),
           "web_threshold_m": ("web_burnout_threshold_m", WEB_BURNOUT_THRESHOLD_M),
           "thrust_threshold_pct": ("thrust_burnout_threshold_pct", THRUST_BURNOUT_THRESHOLD_PCT),
           "timestep_s": ("timestep_s", TIMESTEP_S)}
_TOP_KEYS = ("name", *(k for k, _ in _CONFIG.values()), "propellant", "nozzle", "grains")
_RANGE_KEYS = ("min_pressure_Pa", "max_pressure_Pa")
_GRAIN_KEYS = {"BATES": ("diameter_m", "length_m", "core_diameter_m", "inhibited_ends"),
               "Tube": ("diameter_m", "length_m", "core_diameter_m"),
               "End Burner": ("diameter_m", "length_m")}
_HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\-]+)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"^\s*([A-Za-z0-9_\-]+)\s*=")


def _toml_lines(text: str) -> dict:
    lines, table, arrays = {}, (), {}
    for no, raw in enumerate(text.splitlines(), start=1):
        head = _HEADER.match(raw)
        if head:
            table = tuple(head.group(2).split("."))
            if head.group(1) == "[[":
                arrays[table] = arrays.get(table, -1) + 1
                table = table + (arrays[table],)
            lines[table] = no
            continue
        key = _KEY.match(raw)
        if key:
            lines[table + (key.group(1),)] = no
    return lines


def _number(src, path, default=None):
    return src.number(path, *(() if default is None else (default,)))


def _check_keys(src: Source) -> None:
    """Refuse any key the format does not have (`Source.keys`), section by section, before
    any value is read: a misspelt optional key would otherwise fly as its default."""
    src.keys((), _TOP_KEYS, "the file's top level")
    tabbed = "tabs" in src.mapping(("propellant",))
    law = ("tabs",) if tabbed else _TAB
    src.keys(("propellant",), ("name", "density_kgm3", *law),
             "[propellant] with [[propellant.tabs]]" if tabbed else "[propellant]")
    if tabbed:
        for i in range(len(src.sequence(("propellant", "tabs")))):
            src.keys(("propellant", "tabs", i), _RANGE_KEYS + _TAB, "[[propellant.tabs]]")
    src.keys(("nozzle",), tuple(k for k, _ in _NOZZLE.values()), "[nozzle]")


def _grain(src: Source, i: int):
    base = ("grains", i)
    src.keys(base, ("type", "count", *_GRAIN_KEYS["BATES"]), "[[grains]]")
    kind = src.text(base + ("type",))
    if kind in _GRAIN_KEYS:
        valid = ("type", "count", *_GRAIN_KEYS[kind])
        for key in src.mapping(base):
            if key not in valid:  # a key of another grain type: no spelling to suggest
                kinds = " and ".join(k for k, keys in _GRAIN_KEYS.items() if key in keys)
                raise MotorFileError(f"{src.path}:{src.line(base + (key,))}: grains[{i}].{key} "
                                     f"does not apply to a {kind!r} grain, only to {kinds} "
                                     f"(valid for {kind!r}: {', '.join(valid)})")
    count = src.get(base + ("count",), 1)
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise src.error(base + ("count",), count, "is outside the valid range [1, inf) "
                        "(an integer)")
    fields = {f: base + (f,) for f in ("diameter_m", "length_m", "core_diameter_m",
                                       "inhibited_ends")}
    if kind in ("BATES", "Tube"):
        ends = "Both" if kind == "Tube" else src.text(base + ("inhibited_ends",), "Neither")
        if ends not in INHIBITED_ENDS:
            raise src.error(base + ("inhibited_ends",), ends,
                            f"is not one of {', '.join(INHIBITED_ENDS)}")
        numbers = [src.number(base + (f,)) for f in ("diameter_m", "length_m", "core_diameter_m")]
        return src.build(lambda: BatesGrain(*numbers, ends), fields), count
    if kind == "End Burner":
        numbers = [src.number(base + (f,)) for f in ("diameter_m", "length_m")]
        return src.build(lambda: EndBurner(*numbers), fields), count
    raise src.error(base + ("type",), kind, "is not a supported grain type (supported: BATES, "
                    "Tube, End Burner)")


def _propellant(src: Source):
    base = ("propellant",)
    src.mapping(base)
    name = str(src.get(base + ("name",), ""))
    density = src.number(base + ("density_kgm3",))
    fields = {"density_kgm3": base + ("density_kgm3",)}
    if "tabs" in src.get(base):
        n_tabs = len(src.sequence(base + ("tabs",)))
        keys = _TAB + ("min_pressure_Pa", "max_pressure_Pa")
        cols = {f: [src.number(base + ("tabs", i, f), infinite_ok=f == "max_pressure_Pa")
                    for i in range(n_tabs)] for f in keys}
        fields.update({f"{f}[{i}]": base + ("tabs", i, f) for f in keys for i in range(n_tabs)})
    else:
        cols = {f: src.number(base + (f,)) for f in _TAB}
        fields.update({f: base + (f,) for f in _TAB})
    return src.build(lambda: Propellant(density, **cols, name=name), fields)


def parse_grain_toml(text: str, path="<text>") -> GrainMotor:
    """A GrainMotor from the text of a TOML motor file (module docstring); `path` names it in
    errors (one line, `FILE:LINE: field = value problem`)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        line = re.search(r"line (\d+)", str(err))
        raise MotorFileError(f"{path}:{line.group(1) if line else 1}: not valid TOML: "
                             f"{str(err).split(' (at')[0]}") from None
    src = Source(path, data, _toml_lines(text))
    _check_keys(src)
    entries = len(src.sequence(("grains",)))
    if entries > MAX_GRAIN_ENTRIES:
        raise MotorFileError(
            f"{path}:{src.line(('grains', MAX_GRAIN_ENTRIES))}: grains[{MAX_GRAIN_ENTRIES}] is "
            f"[[grains]] table number {MAX_GRAIN_ENTRIES + 1}, more than the "
            f"{MAX_GRAIN_ENTRIES} different grains a motor may have (give identical segments "
            "as one table with a count; docs/model.md, \"Motors as they burn\")")
    grains, counts = zip(*(_grain(src, i) for i in range(entries)), strict=True)
    propellant = _propellant(src)
    src.mapping(("nozzle",))
    nozzle_args = {f: _number(src, ("nozzle", k), d) for f, (k, d) in _NOZZLE.items()}
    nozzle = src.build(lambda: Nozzle(**nozzle_args),
                       {f: ("nozzle", k) for f, (k, _) in _NOZZLE.items()})
    config = {f: src.number((k,), d) for f, (k, d) in _CONFIG.items()}
    name = src.text(("name",), os.path.splitext(os.path.basename(str(path)))[0] or "motor")
    fields = {f: (k,) for f, (k, _) in _CONFIG.items()}
    fields.update({f"grains[{i}]": ("grains", i) for i in range(len(grains))})
    return src.build(lambda: GrainMotor(grains, propellant, nozzle, counts=counts, name=name,
                                        **config), fields)


def load_grain_toml(path) -> GrainMotor:
    """A GrainMotor from a TOML motor file (module docstring)."""
    with open(path, "rb") as fh:
        raw = fh.read()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise MotorFileError(f"{os.fspath(path)}:1: not UTF-8 text") from None
    return parse_grain_toml(text, os.fspath(path))


def _value(x) -> str:
    x = float(np.asarray(x))
    return "inf" if x == math.inf else repr(x)


def to_toml_text(motor: GrainMotor, comment: str = "") -> str:
    """The TOML text of a GrainMotor (concrete values; every float printed exactly, so that
    reading it back gives the same motor)."""
    out = [f"# {line}" for line in comment.splitlines()]
    out.append(f"name = {json.dumps(motor.name)}")
    for f, (k, _) in _CONFIG.items():
        out.append(f"{k} = {_value(getattr(motor, f))}")
    prop = motor.propellant
    out += ["", "[propellant]", f"name = {json.dumps(prop.name)}",
            f"density_kgm3 = {_value(prop.density_kgm3)}"]
    for i in range(prop.tabs):
        out += ["", "[[propellant.tabs]]"]
        for f in ("min_pressure_Pa", "max_pressure_Pa") + _TAB:
            out.append(f"{f} = {_value(getattr(prop, f)[i])}")
    out += ["", "[nozzle]"]
    out += [f"{k} = {_value(getattr(motor.nozzle, f))}" for f, (k, _) in _NOZZLE.items()]
    for grain, count in zip(motor.grains, motor.counts, strict=True):
        out += ["", "[[grains]]"]
        count = int(count)
        if isinstance(grain, BatesGrain):
            out += ['type = "BATES"', f"count = {count}",
                    f"diameter_m = {_value(grain.diameter_m)}",
                    f"length_m = {_value(grain.length_m)}",
                    f"core_diameter_m = {_value(grain.core_diameter_m)}",
                    f'inhibited_ends = "{grain.inhibited_ends}"']
        else:
            out += ['type = "End Burner"', f"count = {count}",
                    f"diameter_m = {_value(grain.diameter_m)}",
                    f"length_m = {_value(grain.length_m)}"]
    return "\n".join(out) + "\n"
