"""The parameter registry is the one home of every domain: the constructors, the configuration
file, the design space, the dispersions, `set_values` and the command line all refuse the same
values with the same valid range, read from it. Payload 0 is decided once: outside."""

import ast
import math
import pathlib
import re

import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.model import FIELDS, domain_of, set_values

PACKAGE = pathlib.Path(aj.__file__).parent
DESIGN = aj.Design.from_catalogue(["1D", "2B", "3C"])
VEHICLE = aj.Vehicle.from_shares(warn=False)


def _outside(p: aj.Parameter) -> float:
    """A value just outside the domain of `p` (below it, or above where it has no lower end)."""
    if math.isinf(p.lower):
        return math.nan if math.isinf(p.upper) else p.upper + 1.0
    return p.lower if p.lower_open else p.lower - 1e-9 * max(1.0, abs(p.lower))


def _inside(p: aj.Parameter) -> float:
    if math.isinf(p.lower):
        return 0.0 if math.isinf(p.upper) else p.upper - 1.0
    edge = p.lower + (1e-6 if p.lower_open else 0.0)
    return min(edge, p.upper - 1e-6) if math.isfinite(p.upper) else edge


SCENARIO_FIELDS = ("v0_kms", "gamma0_deg", "t_final_s", "r0_km", "mu_km3_s2", "density_scale",
                   "latitude_deg")
VEHICLE_FIELDS = ("payload_kg", "reference_area_m2", "drag_coefficient")


@pytest.mark.parametrize("field", SCENARIO_FIELDS)
def test_scenario_refuses_what_the_registry_refuses(field):
    p = domain_of(field)
    aj.Scenario(**{field: _inside(p)})
    with pytest.raises(ValueError, match=field) as err:
        aj.Scenario(**{field: _outside(p)})
    assert f"valid range {p.domain()}" in str(err.value)


@pytest.mark.parametrize("field", VEHICLE_FIELDS)
def test_vehicle_refuses_what_the_registry_refuses(field):
    p = domain_of(field)
    kw = dict(propellant_kg=VEHICLE.propellant_kg, structure_kg=VEHICLE.structure_kg)
    aj.Vehicle(**kw, **{field: _inside(p)})
    with pytest.raises(ValueError, match=field) as err:
        aj.Vehicle(**kw, **{field: _outside(p)})
    assert p.domain() in str(err.value)


@pytest.mark.parametrize("field", ["isp_s", "mdot_kgs", "coast_s"])
def test_design_refuses_what_the_registry_refuses(field):
    p = domain_of(field)
    values = dict(isp_s=[250.0] * 3, mdot_kgs=[100.0] * 3, coast_s=[0.0, 0.0])
    values[field] = [_inside(p)] * len(values[field])
    aj.Design(**values)
    values[field] = [_outside(p)] * len(values[field])
    with pytest.raises(ValueError, match=field) as err:
        aj.Design(**values)
    assert p.domain() in str(err.value)


def test_payload_zero_is_outside_everywhere():
    p = aj.PARAMETERS["payload_kg"]
    assert p.domain() == "(0, inf)" and not p.contains(0.0) and p.contains(1e-9)
    refusals = [
        lambda: aj.Vehicle(VEHICLE.propellant_kg, VEHICLE.structure_kg, payload_kg=0.0),
        lambda: aj.Vehicle.from_shares(payload_kg=0.0, warn=False),
        lambda: aj.design_space(free=("coast", "payload"), payload_kg=(0.0, 10.0)),
        lambda: set_values({"payload_kg": np.array([50.0, 0.0])}, DESIGN, VEHICLE, aj.Scenario()),
        lambda: aj.maximize_payload(DESIGN, payload_kg=0.0),
    ]
    for refuse in refusals:
        with pytest.raises(ValueError, match=r"payload_kg.* \(0, inf\)"):
            refuse()


def test_a_dispersion_that_reaches_payload_zero_is_refused():
    # set_values writes with tree_at, past Vehicle's own check; the spec's domain check and
    # set_values itself must refuse a payload that reaches 0.
    reaching = aj.Dispersions({"payload_kg": aj.Uniform(-50.0, 0.0)})
    with pytest.raises(ValueError, match=r"payload_kg: .* outside the domain \(0, inf\)"):
        reaching.check_domain({"payload_kg": 50.0})
    with pytest.raises(ValueError, match=r"payload_kg: .* outside the domain \(0, inf\)"):
        aj.monte_carlo(DESIGN, {"payload_kg": aj.Uniform(-50.0, 0.0)}, n=8)
    aj.Dispersions({"payload_kg": aj.Uniform(-49.0, 0.0)}).check_domain({"payload_kg": 50.0})


def test_config_states_the_registry_ranges(tmp_path):
    from ascent_jax.io import _config

    stated = 0
    for section, keys in _config._SCHEMA.items():
        for key in keys:
            try:
                p = domain_of(key.name)
            except ValueError:
                continue
            assert key.valid.startswith(p.domain()), (section, key.name, key.valid)
            if key.kind == "number" and not math.isnan(_outside(p)):
                path = tmp_path / f"{key.name}.toml"
                path.write_text(f"[{section}]\n{key.name} = {_outside(p)!r}\n")
                with pytest.raises(ValueError, match=key.name):
                    aj.load_config(path)
            stated += 1
    assert stated >= 12


def test_cli_help_and_errors_read_the_registry(capsys):
    from tests.helpers import run_cli

    latitude = domain_of("latitude_deg").domain()
    status, _, err = run_cli(capsys, "fly", "--motors", "1D", "2B", "3C", "--latitude", "91")
    assert status == 2 and f"--latitude = 91 is outside the valid range {latitude}" in err
    status, out, _ = run_cli(capsys, "fly", "--help")
    assert status == 0 and f"in {latitude}" in " ".join(out.split())


def _literal_domain_checks(source: str):
    """check_range calls that name a registered field and state its bounds as literals."""
    names = {*aj.PARAMETERS, *FIELDS, "isp_s", "mdot_kgs", "coast_s", "structure_kg",
             "propellant_kg"}
    for node in ast.walk(ast.parse(source)):
        if not (isinstance(node, ast.Call) and getattr(node.func, "id", None) == "check_range"
                and node.args and isinstance(node.args[0], ast.Constant)):
            continue
        bounds = node.args[2:4] + [k.value for k in node.keywords if k.arg in ("lo", "hi")]
        name = str(node.args[0].value).split("[")[0]
        if name in names and bounds and all(isinstance(b, ast.Constant | ast.UnaryOp)
                                            for b in bounds):
            yield name, node.lineno


# A narrower range than the parameter's, for one problem, stated where that problem lives.
NARROWER = {("reference/_shooting.py", "gamma0_deg")}


def test_no_module_restates_a_registered_domain():
    found = []
    for path in PACKAGE.rglob("*.py"):
        rel = str(path.relative_to(PACKAGE))
        for name, line in _literal_domain_checks(path.read_text(encoding="utf-8")):
            if (rel, name) not in NARROWER:
                found.append(f"{rel}:{line} {name}")
    assert not found, found
    # ... and the check sees one.
    assert list(_literal_domain_checks('check_range("payload_kg", x, 0.0, lo_open=True)'))


def test_the_model_document_states_the_registry_domains():
    # docs/model.md's table of parameter names gives each domain in words; they are the
    # registry's.
    words = {"> 0": "(0, inf)", "≥ 0": "[0, inf)", "[−90, 90]": "[-90, 90]", "[0, 1]": "[0, 1]",
             "finite": "any finite number", "[−360, 360]": "[-360, 360]"}
    doc = (PACKAGE.parent / "docs" / "model.md").read_text(encoding="utf-8")
    table = doc[doc.index("| name | unit | what | domain |"):]
    table = table[: table.index("\n\n")]
    checked = set()
    for row in table.splitlines()[2:]:
        cells = [c.strip() for c in row.strip("|").split("|")]
        names = [n for n in cells[0].replace("`", " ").replace(",", " ").split()
                 if n in aj.PARAMETERS]
        domains = [d.strip() for d in re.findall(r"\[[^\]]*\]|[^,\[]+", cells[3]) if d.strip()]
        for k, name in enumerate(names):
            stated = domains[k] if len(domains) == len(names) else domains[0]
            assert words[stated] == aj.PARAMETERS[name].domain(), (name, stated)
            checked.add(name)
    assert {"payload_kg", "gamma0_deg", "latitude_deg", "azimuth_deg", "isp1_s"} <= checked
