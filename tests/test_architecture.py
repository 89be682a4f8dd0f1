"""The package's layout holds: layers import only the layers below them, the public namespace is
the library's API, every status family is named, and the one parameter registry is the one that
dispersions, design and calibration use."""

import ast
import enum
import pathlib
import re

import pytest

import ascent_jax as aj

PACKAGE = pathlib.Path(aj.__file__).parent

# Bottom up; a module may import its own package and any package of a lower rank.
LAYERS = {"_util": 0, "runtime": 1, "model": 2, "study": 2, "flight": 3, "io": 3, "batch": 4,
          "reference": 4, "calibration": 4, "design": 5, "plotting": 6, "cli": 7}


def _package_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "ascent_jax" else None


def _imports(path: pathlib.Path):
    """The ascent_jax modules that `path` imports, as absolute dotted names (lazy imports
    inside functions included)."""
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    here = list(rel.parts[:-1]) if rel.name != "__init__" else list(rel.parts[:-1])
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            elif node.module and node.module.startswith("ascent_jax"):
                module = node.module
            else:
                continue
            yield module
            # `from .. import x`: x may be a module of that package.
            for alias in node.names:
                if (PACKAGE.parent / (module + "." + alias.name).replace(".", "/")).with_suffix(
                        ".py").exists():
                    yield module + "." + alias.name
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("ascent_jax"):
                    yield alias.name


def test_every_package_has_a_layer():
    packages = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists()}
    assert packages == set(LAYERS)
    # No private modules are left at the top level: each concept lives in its layer.
    top = {p.name for p in PACKAGE.glob("*.py")}
    assert top == {"__init__.py", "__main__.py"}


def _names_of(init: pathlib.Path) -> set[str]:
    """The names a package's __init__.py defines or imports."""
    names = set()
    for node in ast.walk(ast.parse(init.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom | ast.Import):
            names.update(a.asname or a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.FunctionDef | ast.ClassDef):
            names.add(node.name)
        elif isinstance(node, ast.Assign):
            names.update(n.id for n in node.targets if isinstance(n, ast.Name))
    return names


def test_every_internal_import_names_a_module_of_the_package():
    # An import of a module that is not in the tree (a leftover of a move) must fail here, not
    # only in a fresh clone: `from .. import _gone` of a package whose __init__ has no `_gone`.
    missing = []
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        here = list(rel.parts[:-1])
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom) or not node.level:
                continue
            base = here[: len(here) - (node.level - 1)] + (node.module.split(".")
                                                           if node.module else [])
            target = PACKAGE.parent.joinpath(*base)
            if target.with_suffix(".py").exists():
                continue
            if not (target / "__init__.py").exists():
                missing.append(f"{rel} imports {'.'.join(base)}")
                continue
            known = _names_of(target / "__init__.py")
            for alias in node.names:
                if not ((target / f"{alias.name}.py").exists() or (target / alias.name).is_dir()
                        or alias.name in known):
                    missing.append(f"{rel} imports {alias.name} from {'.'.join(base)}")
    assert not missing, missing


def test_tests_benchmarks_and_experiments_import_what_the_package_has():
    # A test that imports a private module from where it lived before a move fails at
    # collection in a fresh clone; here it fails by name.
    missing = []
    for folder in ("tests", "benchmarks", "experiments"):
        for path in (PACKAGE.parent / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if not (isinstance(node, ast.ImportFrom) and not node.level and node.module
                        and node.module.split(".")[0] == "ascent_jax"):
                    continue
                target = PACKAGE.parent.joinpath(*node.module.split("."))
                if target.with_suffix(".py").exists():
                    continue
                if not (target / "__init__.py").exists():
                    missing.append(f"{folder}/{path.name} imports {node.module}")
                    continue
                known = _names_of(target / "__init__.py")
                for alias in node.names:
                    if not ((target / f"{alias.name}.py").exists()
                            or (target / alias.name).is_dir() or alias.name in known):
                        missing.append(f"{folder}/{path.name} imports {alias.name} from "
                                       f"{node.module}")
    assert not missing, missing


def test_layers_import_only_downward():
    wrong = []
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE)
        if len(rel.parts) < 2:
            continue
        mine = rel.parts[0]
        for module in _imports(path):
            theirs = _package_of(module)
            if theirs is None or theirs == mine:
                continue
            if LAYERS[theirs] >= LAYERS[mine]:
                wrong.append(f"{rel} imports {module}")
    assert not wrong, wrong


def test_physics_never_imports_plotting_cli_or_matplotlib():
    for layer in ("model", "flight", "batch", "reference", "design", "calibration"):
        for path in (PACKAGE / layer).rglob("*.py"):
            text = path.read_text(encoding="utf-8")
            assert "matplotlib" not in text, path
            assert not any(_package_of(m) in ("plotting", "cli") for m in _imports(path)), path


PLUMBING = ("OutputFolder", "FolderInUse", "ScriptParser", "run_script", "bvp_solution_record",
            "flight_record", "provenance", "package_version", "cache_dir", "persistent_jit",
            "memo", "json_safe")
# Solver internals: each is public in its subpackage, none in the library's namespace.
INTERNALS = {"reference": ("costate_rhs", "hamiltonian", "optimal_control", "linear_guess"),
             "model": ("polar_equations_of_motion",),
             "design": ("NONFINITE_OBJECTIVE", "free_mask", "kn_at_pressure")}


def _packages():
    """Every package of the tree as an imported module, the top level first."""
    import importlib

    names = sorted(".".join(p.relative_to(PACKAGE.parent).parent.parts)
                   for p in PACKAGE.rglob("__init__.py"))
    return [importlib.import_module(n) for n in names]


def test_every_package_declares_its_names():
    # `__all__` is each package's door: it lists exactly the public names the package holds
    # (submodules aside), and every name it lists exists.
    import types

    for package in _packages():
        assert hasattr(package, "__all__"), package.__name__
        declared = set(package.__all__)
        assert len(declared) == len(package.__all__), package.__name__  # no name twice
        held = {n for n in dir(package) if not n.startswith("_")
                and not isinstance(getattr(package, n), types.ModuleType)}
        assert declared == held, (package.__name__, sorted(declared ^ held))


def test_public_namespace_is_the_library_api():
    for name in PLUMBING:
        assert not hasattr(aj, name), name
    # ... and the plumbing is reachable under its subpackage.
    assert aj.io.OutputFolder and aj.io.provenance and aj.io.cache_dir
    from ascent_jax.cli import ScriptParser, run_script

    assert ScriptParser and run_script
    for layer, names in INTERNALS.items():
        for name in names:
            assert not hasattr(aj, name), name
            assert name in getattr(aj, layer).__all__, (layer, name)
    # Every name of the library's namespace is one object of one subpackage's door.
    doors = {}
    for package in _packages()[1:]:
        for name in package.__all__:
            doors.setdefault(name, set()).add(id(getattr(package, name)))
    for name in aj.__all__:
        assert id(getattr(aj, name)) in doors.get(name, ()), name


def _cross_package_private(rel: pathlib.PurePath, source: str):
    """The imports in `source` (the module at `rel`, e.g. ascent_jax/batch/_sweep) that reach
    into another package past its __init__: a private module (`from ..flight._peaks import`),
    a private name, or `import ascent_jax.x._y`."""
    here = list(rel.parts[:-1])
    mine = here[1] if len(here) > 1 else None
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - (node.level - 1)] + (node.module.split(".")
                                                               if node.module else [])
            elif node.module and node.module.split(".")[0] == "ascent_jax":
                base = node.module.split(".")
            else:
                continue
            names = [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            hits = [a.name.split(".") for a in node.names if a.name.startswith("ascent_jax.")]
            if not hits:
                continue
            base, names = hits[0], []
        else:
            continue
        if len(base) < 2 or base[1] == mine:
            continue
        # A public subpackage (model.motors) is a door of its own; a private part is not.
        if any(part.startswith("_") for part in base[2:]) or any(
                n.startswith("_") for n in names):
            yield f"{rel}:{node.lineno} imports {names or ''} from {'.'.join(base)}"


def test_cross_package_imports_go_through_the_packages_init():
    wrong = [hit for path in PACKAGE.rglob("*.py") for hit in _cross_package_private(
        path.relative_to(PACKAGE.parent).with_suffix(""), path.read_text(encoding="utf-8"))]
    assert not wrong, wrong


def test_the_import_check_sees_a_private_reach():
    # The check above must fail on each form it exists for, and pass the door and the own
    # package's private modules.
    source = ("from ..flight._peaks import hermite_max\nfrom ..model import _scenario\n"
              "import ascent_jax.io._output\nfrom ascent_jax.reference._shooting import x\n"
              "from ..flight import fly\nfrom ._engine import fly_batch\n"
              "from ..model.motors import MotorTable\n")
    hits = list(_cross_package_private(pathlib.PurePath("ascent_jax/batch/_probe"), source))
    assert len(hits) == 4, hits


FAMILIES = {"Status": enum.IntEnum, "Conic": enum.IntEnum, "BVPStatus": enum.IntEnum,
            "OptimizeStop": enum.StrEnum, "PayloadStop": enum.StrEnum, "FitStatus": enum.StrEnum,
            "GrainFitStatus": enum.StrEnum}


def test_status_families_are_named_enums():
    for name, kind in FAMILIES.items():
        assert issubclass(getattr(aj, name), kind), name
    # Every enumeration in the package is one of the seven, and the architecture document
    # names each.
    found = {node.name for path in PACKAGE.rglob("*.py")
             for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
             if isinstance(node, ast.ClassDef) and any(
                 isinstance(b, ast.Attribute) and b.attr.endswith("Enum") for b in node.bases)}
    assert found == set(FAMILIES), found ^ set(FAMILIES)
    doc = (PACKAGE.parent / "docs" / "architecture.md").read_text(encoding="utf-8")
    assert all(f"`{name}`" in doc for name in FAMILIES)
    assert aj.status_name(0) == "ok" and aj.bvp_status_name(4) == "gamma0_not_reached"
    assert aj.Status.RUNNING < 0  # the kernel's working value is a named member too
    with pytest.raises(ValueError, match="not a Status value"):
        aj.status_name(17)


def test_one_mapping_from_a_solve_to_a_status():
    # Only model/_status.py turns a diffrax result into a Status; the drivers call it.
    readers = []
    for path in PACKAGE.rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        if re.search(r"\b(diffrax|dfx)\.RESULTS\.", text) and re.search(r"\bStatus\.", text):
            readers.append(str(path.relative_to(PACKAGE)))
    assert readers == ["model/_status.py"], readers


def test_solve_status_names_each_outcome():
    import diffrax
    import jax.numpy as jnp

    from ascent_jax.model import solve_status

    R = diffrax.RESULTS
    finite, bad = jnp.ones(3), jnp.array([1.0, jnp.nan, 1.0])
    cases = [(R.successful, finite, aj.Status.OK), (R.event_occurred, finite, aj.Status.IMPACT),
             (R.max_steps_reached, finite, aj.Status.MAX_STEPS),
             (R.singular, finite, aj.Status.SOLVER_FAILED),
             (R.successful, bad, aj.Status.NONFINITE), (R.event_occurred, bad,
                                                         aj.Status.NONFINITE)]
    for result, y, want in cases:
        assert int(solve_status(result, y)) == want, (result, want)


def test_one_parameter_registry():
    registry = aj.PARAMETERS
    for name, p in aj.CALIBRATION_PARAMETERS.items():
        assert registry[name] is p and p.bounds is not None
    from ascent_jax.design._space import design_space

    space = design_space(free=("coast", "gamma0", "payload"))
    assert tuple(map(float, space.extra_lower)) == (registry["gamma0_deg"].bounds[0],
                                                      registry["payload_kg"].bounds[0])
    assert tuple(map(float, space.extra_upper)) == (registry["gamma0_deg"].bounds[1],
                                                      registry["payload_kg"].bounds[1])
    bounds = aj.design_bounds()
    assert float(bounds.lower.isp_s[0]) == registry["isp1_s"].bounds[0]
    # The sample-table order is fixed: the first 22 names, then the factors and the split.
    assert aj.PARAMETER_NAMES[:4] == ("isp1_s", "isp2_s", "isp3_s", "mdot1_kgs")
    assert aj.PARAMETER_NAMES.index("density_scale") == 20


def test_one_definition_of_the_phase_layout():
    from ascent_jax.flight import BURN_PHASES, COAST_PHASES, N_PHASES, PHASES

    assert sorted(BURN_PHASES + COAST_PHASES + (N_PHASES - 1,)) == list(range(len(PHASES)))
    plan = aj.phase_plan(aj.Design.from_catalogue(["1D", "2B", "3C"], 10.0, 20.0),
                         aj.Vehicle.from_shares(warn=False), aj.Scenario())
    for n, p in enumerate(BURN_PHASES):
        assert float(plan.thrust_kN[p]) > 0 and float(plan.drop_kg[p]) > 0, n
    assert [float(plan.duration_s[p]) for p in COAST_PHASES] == [10.0, 20.0]
    # Each phase belongs to the stage that burns in it, a coast to the one that burnt before.
    from ascent_jax.flight import PHASE_STAGE, constant_burn, stage_of_phase

    for p in range(N_PHASES):
        burning = stage_of_phase(p)
        assert PHASE_STAGE[p] == (burning - 1 if burning else PHASE_STAGE[p - 1]), p
    burn, thrust = constant_burn(272.0, 300.0, 8000.0)
    assert float(burn) == 8000.0 / 300.0 and float(thrust) == 300.0 * aj.G0_KMS2 * 272.0


def test_memo_registry_holds_every_compiled_function():
    import jax

    from ascent_jax.runtime import _memo

    design = aj.Design.from_catalogue(["1D", "2B", "3C"])
    aj.fly_batch(design, devices=jax.devices()[:1])
    kinds = _memo.memo_kinds()
    assert kinds.get("engine_chunk", 0) >= 1 and kinds.get("executable", 0) >= 1
