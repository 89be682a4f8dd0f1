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
"""

import os

import yaml

from ._checks import MotorFileError
from ._constants import (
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

__all__ = ["load_ric", "parse_ric"]

SUPPORTED_GRAINS = ("BATES", "End Burner")
_TAB_KEYS = {"a": "a", "n": "n", "k": "k", "T_K": "t", "M_gmol": "m",
             "min_pressure_Pa": "minPressure", "max_pressure_Pa": "maxPressure"}


class _RicLoader(yaml.SafeLoader):
    """SafeLoader that reads any tag it does not know (openMotor's Python tags) as plain data."""


def _plain(loader, suffix, node):
    if isinstance(node, yaml.MappingNode):
        return loader.construct_mapping(node, deep=True)
    if isinstance(node, yaml.SequenceNode):
        return loader.construct_sequence(node, deep=True)
    return loader.construct_scalar(node)


_RicLoader.add_multi_constructor("", _plain)


def _line_map(node, path, lines):
    # The line of a mapping key is the line of the key itself, where the error is to be read.
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            lines[path + (key.value,)] = key.start_mark.line + 1
            _line_map(value, path + (key.value,), lines)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            lines[path + (i,)] = item.start_mark.line + 1
            _line_map(item, path + (i,), lines)


def _read_yaml(text, path) -> Source:
    loader = _RicLoader(text)
    try:
        node = loader.get_single_node()
        data = loader.construct_document(node) if node is not None else None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = mark.line + 1 if mark is not None else 1
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise MotorFileError(f"{path}:{line}: not valid YAML: {problem}") from None
    finally:
        loader.dispose()
    lines = {}
    if node is not None:
        _line_map(node, (), lines)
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
    grains, counts, keys, first = [], [], [], []
    for i in range(len(src.sequence(("data", "grains")))):
        key, grain = _grain(src, i)
        if keys and keys[-1] == key:  # a stack of identical segments burns out together
            counts[-1] += 1
        else:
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
    with open(path, encoding="utf-8") as fh:
        return parse_ric(fh.read(), os.fspath(path))

