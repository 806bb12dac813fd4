"""Public seams: no module reaches into another's private names; the old import paths of
moved names still work (re-exports)."""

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
    files = sorted((ROOT / "spherobot_drake").rglob("*.py")) + sorted(
        (ROOT / "benchmarks").rglob("*.py"))
    assert len(files) > 30
    found = [hit for path in files for hit in _private_imports(path)]
    assert found == [], "make these public (with a docstring) or move them:\n" + "\n".join(found)


def test_the_scan_finds_a_private_import(tmp_path):
    sample = tmp_path / "sample.py"
    sample.write_text("from .closed_loop import _resolve\nfrom . import analysis\n"
                      "x = analysis.report._designed_pole_errors\n")
    assert len(_private_imports(sample)) == 2


def test_old_import_paths_still_work():
    from spherobot_drake import closed_loop, scalar_types, simulation, validation
    from spherobot_drake.closed_loop import (
        SimulationResult,
        default_simulator_config,
        saturation_report,
        simulate,
    )
    from spherobot_drake.control.gains import require_positive_finite
    from spherobot_drake.plant import SCALAR_TYPES, NonFiniteStateError, all_finite, check_finite
    assert simulate is simulation.simulate is spherobot_drake.simulate
    assert SimulationResult is simulation.SimulationResult is spherobot_drake.SimulationResult
    assert default_simulator_config is simulation.default_simulator_config
    assert saturation_report is simulation.saturation_report
    assert closed_loop.build_closed_loop is spherobot_drake.build_closed_loop
    assert NonFiniteStateError is validation.NonFiniteSignalError
    assert spherobot_drake.NonFiniteStateError is validation.NonFiniteSignalError
    assert SCALAR_TYPES is scalar_types.SCALAR_TYPES
    assert check_finite is validation.check_finite and all_finite is validation.all_finite
    assert require_positive_finite is validation.require_positive_finite
    try:
        closed_loop.no_such_name  # noqa: B018
    except AttributeError as error:
        assert "no_such_name" in str(error)
    else:
        raise AssertionError("closed_loop.no_such_name should not exist")
