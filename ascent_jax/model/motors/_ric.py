"""openMotor `.ric` motor files (YAML).

A `.ric` is the YAML openMotor saves (uilib/fileIO.py): `data` holds `grains` (a list of
`{type, properties}`), `nozzle`, `propellant` (`name`, `density`, `tabs`) and `config`.
openMotor writes Python tags (`!!python/tuple` for the version,
`!!python/object/apply:uilib.fileIO.fileTypes` for the file type); they are read as plain
data, never as Python objects: the loader is a yaml SafeLoader.

Units as openMotor stores them: SI (m, Pa, kg/m³, K, s; a in m/(s Paⁿ); molar mass g/mol).
Keys read, with the default where openMotor's property default would be used (others are
required):

- grains[i].type: "BATES" or "End Burner" (other openMotor grains are out of scope);
  properties: diameter, length, coreDiameter (BATES), inhibitedEnds (BATES, default Neither);
- nozzle: throat, exit, efficiency, divAngle (0), throatLength (0), erosionCoeff (0),
  slagCoeff (0); convAngle is not used by openMotor's simulation either;
- propellant: density, tabs[i]: a, n, k, t, m, minPressure (0), maxPressure (0); a file from
  before openMotor 0.4 with a, n, k, t, m directly under propellant is one tab [0, inf);
- config: ambPressure (101325), burnoutWebThres (2.54e-5), burnoutThrustThres (0.1),
  timestep (0.03); the rest (limits, map size, warnings) does not change the results.

Consecutive identical grains are merged into one entry of GrainMotor.counts.

The YAML is read strictly, so that a file reads as the motor its author meant or not at all:
numbers only in plain decimal as openMotor writes them (`1:30`, `0x1`, `017`, `1_000`, which
YAML 1.1 reads as 90, 1, 15 and 1000, are refused, and so is `1e9`, which YAML 1.1 reads as
text), a key given twice is refused, and so are aliases and anchors (openMotor never writes
them; a few aliases can stand for billions of values), nesting deeper than 32 levels, a file
over MAX_RIC_BYTES (64 KiB) and more than MAX_RIC_GRAINS (64) grains. Each refusal is one line
naming the file, the line and the key.
"""

import os
import re

import numpy as np
import yaml

from ._checks import MotorFileError
from ._constants import (
    MAX_GRAIN_ENTRIES,
    MAX_RIC_BYTES,
    MAX_RIC_GRAINS,
    P_STANDARD_PA,
    THRUST_BURNOUT_THRESHOLD_PCT,
    TIMESTEP_S,
    WEB_BURNOUT_THRESHOLD_M,
)
from ._grain import INHIBITED_ENDS, BatesGrain, EndBurner
from ._motor import GrainMotor
from ._nozzle import Nozzle
from ._propellant import Propellant
from ._source import NotANumber, Source, dotted, read_text

__all__ = ["OPENMOTOR_RANGES", "load_ric", "parse_ric", "ric_data", "to_ric_text", "write_ric"]

SUPPORTED_GRAINS = ("BATES", "End Burner")
_TAB_KEYS = {"a": "a", "n": "n", "k": "k", "T_K": "t", "M_gmol": "m",
             "min_pressure_Pa": "minPressure", "max_pressure_Pa": "maxPressure"}


_RIC_LIMIT = "a .ric may hold (openMotor's are 1-3 KB)"
_MAX_DEPTH = 32  # openMotor's files nest 5 deep; a deeper one is not a motor file
_STRICT_INT = re.compile(r"^[-+]?(?:0|[1-9][0-9]*)$")
_STRICT_FLOAT = re.compile(r"^[-+]?(?:[0-9]+\.[0-9]*|\.[0-9]+)(?:[eE][-+][0-9]+)?$")
_SPECIAL_FLOAT = re.compile(r"^(?:[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$")
# What else looks like a number: YAML 1.1's hexadecimal, octal, binary, base-60 and
# underscored forms, and exponents YAML 1.1 reads as text (1e9, 1.0e9).
_NUMBER_LIKE = re.compile(r"^[-+]?\.?[0-9][0-9a-fA-FxXoObB_:.eE+-]*$")
_NOT_A_NUMBER_TAG = "tag:ascent_jax,2026:not-a-number"
_FORMS = (("0x", "hexadecimal"), ("0b", "binary"), (":", "base 60"), ("_", "underscores"))


class _Refused(yaml.YAMLError):
    """YAML that is valid but not read: an alias or anchor, or nesting too deep."""

    def __init__(self, mark, message: str):
        super().__init__(message)
        self.mark, self.message = mark, message


class _RicLoader(yaml.SafeLoader):
    """SafeLoader that reads any tag it does not know (openMotor's Python tags) as plain data,
    numbers only in plain decimal (as openMotor writes them), and no aliases or anchors."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        # Refused before anything is built: a billion-laughs file is a few aliases deep, and a
        # recursive alias makes a structure that contains itself.
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            sign = "*" if isinstance(event, yaml.AliasEvent) else "&"
            raise _Refused(event.start_mark, f"YAML {'alias' if sign == '*' else 'anchor'} "
                           f"{sign}{event.anchor} is refused: openMotor never writes aliases "
                           "or anchors, and a few aliases can stand for billions of values")
        if self._depth >= _MAX_DEPTH:
            raise _Refused(event.start_mark, f"the YAML nests more than {_MAX_DEPTH} levels "
                           "deep: not an openMotor .ric")
        self._depth += 1
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def _plain(loader, suffix, node):
    if isinstance(node, yaml.MappingNode):
        return loader.construct_mapping(node, deep=True)
    if isinstance(node, yaml.SequenceNode):
        return loader.construct_sequence(node, deep=True)
    return loader.construct_scalar(node)


def _not_a_number(loader, node):
    text = loader.construct_scalar(node)
    # What openMotor's reader (PyYAML, YAML 1.1) would make of it.
    read = yaml.safe_load(text)
    if isinstance(read, int | float) and not isinstance(read, bool):
        form = next((name for mark, name in _FORMS if mark in text.lower()), "octal")
        return NotANumber(text, f"is not a plain decimal number: YAML 1.1 reads it as {read!r} "
                                f"({form}); write numbers in decimal, as openMotor does")
    try:
        value = float(text)
    except ValueError:
        return text
    return NotANumber(text, "is text, not a number, to YAML 1.1 (openMotor's reader), which "
                            "reads an exponent only after a decimal point and with its sign: "
                            f"write {yaml.safe_dump(value).splitlines()[0]}")


# YAML 1.1's own number forms out, the strict ones in (first match wins, per first character).
_RicLoader.yaml_implicit_resolvers = {
    ch: [(tag, rx) for tag, rx in resolvers if tag not in (
        "tag:yaml.org,2002:int", "tag:yaml.org,2002:float", "tag:yaml.org,2002:merge")]
    for ch, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_RicLoader.add_implicit_resolver("tag:yaml.org,2002:int", _STRICT_INT, list("-+0123456789"))
_RicLoader.add_implicit_resolver("tag:yaml.org,2002:float", _STRICT_FLOAT, list("-+0123456789."))
_RicLoader.add_implicit_resolver("tag:yaml.org,2002:float", _SPECIAL_FLOAT, list("-+."))
_RicLoader.add_implicit_resolver(_NOT_A_NUMBER_TAG, _NUMBER_LIKE, list("-+0123456789."))
_RicLoader.add_constructor(_NOT_A_NUMBER_TAG, _not_a_number)
_RicLoader.add_multi_constructor("", _plain)


def _line_map(node, path, lines, file):
    # The line of a mapping key is the line of the key itself, where the error is to be read.
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            if not isinstance(key, yaml.ScalarNode):
                where = dotted(path) or "the file"
                raise MotorFileError(f"{file}:{key.start_mark.line + 1}: {where} has a key "
                                     "that is not plain text")
            here = path + (key.value,)
            if here in lines:
                raise MotorFileError(f"{file}:{key.start_mark.line + 1}: {dotted(here)} is "
                                     f"given twice (lines {lines[here]} and "
                                     f"{key.start_mark.line + 1}): a key may appear once")
            lines[here] = key.start_mark.line + 1
            _line_map(value, here, lines, file)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            lines[path + (i,)] = item.start_mark.line + 1
            _line_map(item, path + (i,), lines, file)


def _read_yaml(text, path) -> Source:
    size = len(text.encode("utf-8"))
    if size > MAX_RIC_BYTES:
        raise MotorFileError(f"{path}:1: the file is {size:,} bytes, over the {MAX_RIC_BYTES:,} "
                             f"bytes {_RIC_LIMIT}")
    loader = _RicLoader(text)
    try:
        node = loader.get_single_node()
        lines = {}
        if node is not None:
            _line_map(node, (), lines, path)
        data = loader.construct_document(node) if node is not None else None
    except _Refused as err:
        raise MotorFileError(f"{path}:{err.mark.line + 1}: {err.message}") from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = mark.line + 1 if mark is not None else 1
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise MotorFileError(f"{path}:{line}: not valid YAML: {problem}") from None
    finally:
        loader.dispose()
    if not isinstance(data, dict) or "data" not in data:
        raise MotorFileError(f"{path}:1: data = (missing) is required: not an openMotor .ric")
    return Source(path, data, lines)


def _grain(src: Source, i: int):
    base = ("data", "grains", i)
    kind = src.text(base + ("type",))
    p = base + ("properties",)
    src.mapping(p)
    if kind == "BATES":
        ends = src.text(p + ("inhibitedEnds",), "Neither")
        if ends not in INHIBITED_ENDS:
            raise src.error(p + ("inhibitedEnds",), ends,
                            f"is not one of {', '.join(INHIBITED_ENDS)}")
        numbers = tuple(src.number(p + (k,)) for k in ("diameter", "length", "coreDiameter"))
        fields = {"diameter_m": p + ("diameter",), "length_m": p + ("length",),
                  "core_diameter_m": p + ("coreDiameter",)}
        return (kind, numbers, ends), src.build(lambda: BatesGrain(*numbers, ends), fields)
    if kind == "End Burner":
        numbers = tuple(src.number(p + (k,)) for k in ("diameter", "length"))
        fields = {"diameter_m": p + ("diameter",), "length_m": p + ("length",)}
        return (kind, numbers), src.build(lambda: EndBurner(*numbers), fields)
    raise src.error(base + ("type",), kind, "is not a supported grain type (supported: "
                    f"{', '.join(SUPPORTED_GRAINS)}; openMotor's fast-marching grains are out "
                    "of scope)")


def _grains(src: Source):
    """The grain entries, their counts and the file index of each entry's first grain."""
    listed = len(src.sequence(("data", "grains")))
    if listed > MAX_RIC_GRAINS:
        raise src.error(("data", "grains"), listed, f"grains is more than the {MAX_RIC_GRAINS} "
                        "a .ric may list (openMotor's motors have a handful; docs/model.md, "
                        "\"Motors as they burn\")")
    grains, counts, keys, first = [], [], [], []
    for i in range(listed):
        key, grain = _grain(src, i)
        if keys and keys[-1] == key:  # a stack of identical segments burns out together
            counts[-1] += 1
            continue
        if len(keys) == MAX_GRAIN_ENTRIES:
            raise MotorFileError(
                f"{src.path}:{src.line(('data', 'grains', i))}: data.grains[{i}] is different "
                f"grain number {MAX_GRAIN_ENTRIES + 1}, more than the {MAX_GRAIN_ENTRIES} a "
                "motor may have (identical consecutive grains count once; docs/model.md, "
                "\"Motors as they burn\")")
        keys.append(key)
        grains.append(grain)
        counts.append(1)
        first.append(i)
    return tuple(grains), tuple(counts), first


def _propellant(src: Source):
    base = ("data", "propellant")
    src.mapping(base)
    name = str(src.get(base + ("name",), ""))
    if "tabs" not in src.get(base):
        law = {f: src.number(base + (k,)) for f, k in _TAB_KEYS.items() if "pressure" not in f}
        fields = {f: base + (k,) for f, k in _TAB_KEYS.items()}
        return src.build(lambda: Propellant(src.number(base + ("density",)), **law, name=name),
                         dict(fields, density_kgm3=base + ("density",)))
    tabs = src.sequence(base + ("tabs",))
    cols, fields = {}, {"density_kgm3": base + ("density",)}
    for f, k in _TAB_KEYS.items():
        default = 0.0 if "pressure" in f else None
        cols[f] = [src.number(base + ("tabs", i, k), *(() if default is None else (default,)),
                              infinite_ok=f == "max_pressure_Pa") for i in range(len(tabs))]
        fields.update({f"{f}[{i}]": base + ("tabs", i, k) for i in range(len(tabs))})
    density = src.number(base + ("density",))
    return src.build(lambda: Propellant(density, **cols, name=name), fields)


def _nozzle(src: Source):
    base = ("data", "nozzle")
    src.mapping(base)
    keys = {"throat_m": ("throat", None), "exit_m": ("exit", None),
            "efficiency": ("efficiency", None), "divergence_deg": ("divAngle", 0.0),
            "throat_length_m": ("throatLength", 0.0), "erosion_coeff": ("erosionCoeff", 0.0),
            "slag_coeff": ("slagCoeff", 0.0)}
    values = {f: src.number(base + (k,), *(() if d is None else (d,)))
              for f, (k, d) in keys.items()}
    return src.build(lambda: Nozzle(**values), {f: base + (k,) for f, (k, _) in keys.items()})


def parse_ric(text: str, path="<text>", name: str | None = None) -> GrainMotor:
    """A GrainMotor from the text of a `.ric` file; `path` names it in errors (one line,
    `FILE:LINE: field = value problem`)."""
    src = _read_yaml(text, path)
    src.mapping(("data",))
    grains, counts, first = _grains(src)
    propellant, nozzle = _propellant(src), _nozzle(src)
    c = ("data", "config")
    has_config = isinstance(src.get(c, None), dict)
    keys = {"ambient_Pa": ("ambPressure", P_STANDARD_PA),
            "web_threshold_m": ("burnoutWebThres", WEB_BURNOUT_THRESHOLD_M),
            "thrust_threshold_pct": ("burnoutThrustThres", THRUST_BURNOUT_THRESHOLD_PCT),
            "timestep_s": ("timestep", TIMESTEP_S)}
    config = {f: src.number(c + (k,), d) if has_config else d for f, (k, d) in keys.items()}
    if name is None:
        name = os.path.splitext(os.path.basename(str(path)))[0] or "motor"
    fields = {f: c + (k,) for f, (k, _) in keys.items()}
    fields.update({f"grains[{j}]": ("data", "grains", i) for j, i in enumerate(first)})
    return src.build(lambda: GrainMotor(grains, propellant, nozzle, counts=counts, name=name,
                                        **config), fields)


def load_ric(path) -> GrainMotor:
    """A GrainMotor from an openMotor `.ric` file (module docstring)."""
    return parse_ric(read_text(path, MAX_RIC_BYTES, _RIC_LIMIT), os.fspath(path))



# What openMotor 0.5 and 0.6 accept (motorlib's FloatProperty ranges): a value outside is
# silently dropped on loading and the property keeps its default, so a file that breaks them
# would load as another motor. The writer refuses it instead.
OPENMOTOR_RANGES = {
    "grain diameter": (0.0, 1.0), "grain length": (0.0, 3.0), "grain coreDiameter": (0.0, 1.0),
    "nozzle throat": (0.0, 0.5), "nozzle exit": (0.0, 1.0), "nozzle efficiency": (0.0, 2.0),
    "nozzle divAngle": (0.0, 90.0), "nozzle throatLength": (0.0, 0.5),
    "nozzle slagCoeff": (0.0, 1e6), "nozzle erosionCoeff": (0.0, 1e6),
    "propellant density": (1.0, 1e4), "propellant a": (1e-8, 2.0),
    "propellant n": (-0.99, 0.99), "propellant k": (1.0 + 1e-6, 10.0),
    "propellant t": (1.0, 1e4), "propellant m": (1e-6, 100.0),
    "propellant minPressure": (0.0, 7e7), "propellant maxPressure": (0.0, 7e7),
    "config ambPressure": (1e-4, 102000.0), "config burnoutWebThres": (2.54e-5, 3.175e-3),
    "config burnoutThrustThres": (0.01, 10.0), "config timestep": (1e-4, 0.1),
    "config maxPressure": (0.0, 7e7),
}
# The file version written: openMotor 0.5 reads it as is, 0.6 migrates it (adding its
# flow-separation settings); 0.4's migration would need the deprecated igniterPressure.
RIC_VERSION = (0, 5, 0)
# openMotor's defaults for the settings that only drive its warnings (uilib/defaults.py).
_WARNING_DEFAULTS = {"maxMassFlux": 2 / 0.001422, "minPortThroat": 2.0, "mapDim": 750,
                     "sepPressureRatio": 0.4, "flowSeparationWarnPercent": 0.05}


# The unit of each OPENMOTOR_RANGES key, as openMotor stores it (SI), for the messages.
_RANGE_UNITS = {
    "grain diameter": "m", "grain length": "m", "grain coreDiameter": "m", "nozzle throat": "m",
    "nozzle exit": "m", "nozzle efficiency": "", "nozzle divAngle": "deg",
    "nozzle throatLength": "m", "nozzle slagCoeff": "m Pa/s", "nozzle erosionCoeff": "m/(s Pa)",
    "propellant density": "kg/m^3", "propellant a": "m/(s Pa^n)", "propellant n": "",
    "propellant k": "", "propellant t": "K", "propellant m": "g/mol",
    "propellant minPressure": "Pa", "propellant maxPressure": "Pa", "config ambPressure": "Pa",
    "config burnoutWebThres": "m", "config burnoutThrustThres": "% of peak thrust",
    "config timestep": "s", "config maxPressure": "Pa",
}


def _checked(key: str, value) -> float:
    x = float(np.asarray(value))
    lo, hi = OPENMOTOR_RANGES[key]
    if not lo <= x <= hi:
        unit = f" {_RANGE_UNITS[key]}" if _RANGE_UNITS[key] else ""
        raise ValueError(f"{key.replace(' ', '.')} = {x:g} is outside openMotor's valid range "
                         f"[{lo:g}, {hi:g}]{unit}: openMotor would drop it and load another "
                         "motor")
    return x


def _ric_grain(grain) -> dict:
    if isinstance(grain, EndBurner):
        return {"type": "End Burner", "properties": {
            "diameter": _checked("grain diameter", grain.diameter_m),
            "length": _checked("grain length", grain.length_m)}}
    return {"type": "BATES", "properties": {
        "diameter": _checked("grain diameter", grain.diameter_m),
        "length": _checked("grain length", grain.length_m),
        "coreDiameter": _checked("grain coreDiameter", grain.core_diameter_m),
        "inhibitedEnds": grain.inhibited_ends}}


def _ric_propellant(prop: Propellant) -> dict:
    tabs = []
    for i in range(prop.tabs):
        top = float(np.asarray(prop.max_pressure_Pa[i]))
        # openMotor's pressure range ends at 70 MPa and it falls back to the nearest tab
        # outside every range, so an open last tab is written as ending there.
        tab = {"minPressure": _checked("propellant minPressure", prop.min_pressure_Pa[i]),
               "maxPressure": _checked("propellant maxPressure", min(top, 7e7))}
        for f, k in _TAB_KEYS.items():
            if "pressure" not in f:
                tab[k] = _checked(f"propellant {k}", getattr(prop, f)[i])
        tabs.append(tab)
    return {"name": prop.name, "density": _checked("propellant density", prop.density_kgm3),
            "tabs": tabs}


def _ric_nozzle(nozzle: Nozzle) -> dict:
    keys = {"throat": "throat_m", "exit": "exit_m", "efficiency": "efficiency",
            "divAngle": "divergence_deg", "throatLength": "throat_length_m",
            "slagCoeff": "slag_coeff", "erosionCoeff": "erosion_coeff"}
    out = {k: _checked(f"nozzle {k}", getattr(nozzle, f)) for k, f in keys.items()}
    out["convAngle"] = 35.0  # not used by openMotor's simulation; its default
    return out


def ric_data(motor: GrainMotor, max_pressure_Pa: float = 1500 * 6895) -> dict:
    """The `data` mapping of an openMotor motor file for `motor`: one grain entry per segment
    (forward end first), every number checked against the range openMotor accepts.
    max_pressure_Pa: the pressure above which openMotor warns, Pa (its default 1,500 psi)."""
    segments = [int(round(float(count))) for count in motor.counts]
    if sum(segments) > MAX_RIC_GRAINS:
        raise ValueError(f"counts = {sum(segments)} segments in all is more than the "
                         f"{MAX_RIC_GRAINS} grains a .ric may list (its reader refuses more)")
    grains = []
    for grain, count in zip(motor.grains, segments, strict=True):
        grains += [_ric_grain(grain) for _ in range(count)]
    config = {"ambPressure": _checked("config ambPressure", motor.ambient_Pa),
              "burnoutWebThres": _checked("config burnoutWebThres", motor.web_threshold_m),
              "burnoutThrustThres": _checked("config burnoutThrustThres",
                                             motor.thrust_threshold_pct),
              "timestep": _checked("config timestep", motor.timestep_s),
              "maxPressure": _checked("config maxPressure", max_pressure_Pa)}
    config.update(_WARNING_DEFAULTS)
    return {"grains": grains, "nozzle": _ric_nozzle(motor.nozzle),
            "propellant": _ric_propellant(motor.propellant), "config": config}


def to_ric_text(motor: GrainMotor, comment: str = "", **options) -> str:
    """The text of an openMotor `.ric` file for `motor` (`ric_data`; openMotor's file tags, so
    that its loader accepts it). Raises ValueError naming the first value openMotor would not
    accept. `comment` lines are written first, as YAML comments."""
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    body = yaml.safe_dump({"data": ric_data(motor, **options)}, sort_keys=True)
    version = ", ".join(str(v) for v in RIC_VERSION)
    return (head + body + "type: !!python/object/apply:uilib.fileIO.fileTypes [3]\n"
            f"version: !!python/tuple [{version}]\n")


def write_ric(path, motor: GrainMotor, comment: str = "written by ascent_jax",
              **options) -> str:
    """Write `to_ric_text(motor, comment)` to `path` (atomically: a reader sees the old file
    or the new one); returns the path."""
    text = to_ric_text(motor, comment, **options)
    path = os.fspath(path)
    tmp = f"{path}.{os.getpid()}.tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
    os.replace(tmp, path)
    return path
