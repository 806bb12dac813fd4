"""Public seams: no module reaches into another's private names; the old import paths of
moved names (re-exported for one session) are gone."""

import ast
import pathlib

import spherobot_drake

ROOT = pathlib.Path(spherobot_drake.__file__).parent.parent


def _private_imports(path: pathlib.Path) -> list[str]:
    """``from m import _x`` and ``m._x`` (``m`` an imported module) in one file."""
    tree = ast.parse(path.read_text())
    modules, found = set(), []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.startswith("__"):
                    found.append(f"{path.name}:{node.lineno}: from {node.module} import "
                                 f"{alias.name}")
                else:
                    modules.add(alias.asname or alias.name)
        elif isinstance(node, ast.Import):
            modules |= {(alias.asname or alias.name).split(".")[0] for alias in node.names}
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and node.attr.startswith("_")
                and not node.attr.startswith("__")):
            root = node.value
            while isinstance(root, ast.Attribute):
                root = root.value
            if isinstance(root, ast.Name) and root.id in modules:
                found.append(f"{path.name}:{node.lineno}: {ast.unparse(node)}")
    return found


def test_no_module_imports_another_modules_private_names():
    files = [path for folder in ("spherobot_drake", "benchmarks", "tests")
             for path in sorted((ROOT / folder).rglob("*.py"))]
    assert len(files) > 30
    found = [hit for path in files for hit in _private_imports(path)]
    assert found == [], "make these public (with a docstring) or move them:\n" + "\n".join(found)


def test_the_scan_finds_a_private_import(tmp_path):
    sample = tmp_path / "sample.py"
    sample.write_text("from .closed_loop import _resolve\nfrom . import analysis\n"
                      "x = analysis.report._designed_pole_errors\n")
    assert len(_private_imports(sample)) == 2


# Names that were re-exported from their old modules for one session (session 3) and are gone:
# each is imported from the module that defines it.
_REMOVED_OLD_PATHS = {
    "closed_loop": ("simulate", "SimulationResult", "default_simulator_config",
                    "saturation_report", "resolve_scenario", "collect_logs", "_resolve"),
    "plant": ("NonFiniteStateError", "NonFiniteSignalError", "all_finite"),
    "dynamics": ("_split",),
    "analysis.report": ("_designed_pole_errors",),
    "analysis.controllability_rank": ("_sparse_basis",),
}


def test_old_import_paths_are_gone():
    import importlib
    left = [f"{module}.{name}" for module, names in _REMOVED_OLD_PATHS.items()
            for name in names
            if hasattr(importlib.import_module(f"spherobot_drake.{module}"), name)]
    assert left == []
    plant = importlib.import_module("spherobot_drake.plant")
    gains = importlib.import_module("spherobot_drake.control.gains")
    assert "SCALAR_TYPES" not in plant.__all__ and "check_finite" not in plant.__all__
    assert "require_positive_finite" not in gains.__all__


def test_moved_names_live_in_their_modules():
    from spherobot_drake import scalar_types, simulation, validation
    assert simulation.simulate is spherobot_drake.simulate
    assert simulation.SimulationResult is spherobot_drake.SimulationResult
    assert spherobot_drake.NonFiniteStateError is validation.NonFiniteSignalError
    assert "SCALAR_TYPES" in scalar_types.__dict__
    assert callable(validation.require_positive_finite) and callable(validation.all_finite)
