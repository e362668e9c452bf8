"""The Python API: the README's examples run as written (read from README.md), a
notebook session works end to end, and the house keeps its layers."""

import ast
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def readme_python_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Python API"):]
    section = section[: section.index("\n## ", 4)]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


@pytest.mark.parametrize("index", range(len(readme_python_blocks())))
def test_readme_python_api_example_runs(index, tmp_path, monkeypatch):
    """Each block runs as written and leaves the result objects it names (no exception,
    and every name it binds to a twin call holds a value)."""
    from twin.core.results import Result

    monkeypatch.chdir(tmp_path)
    block = readme_python_blocks()[index]
    namespace: dict = {}
    exec(compile(block, f"README.md python block {index}", "exec"), namespace)
    bound = re.findall(r"^(\w+) = twin\.", block, flags=re.M)
    assert bound and all(namespace[name] is not None for name in bound)
    results = [namespace[name] for name in bound if isinstance(namespace[name], Result)]
    assert all(isinstance(r.to_dict(), dict) for r in results)


def test_a_notebook_session_from_preset_to_figure():
    import matplotlib.figure
    import pandas as pd

    import twin

    case = twin.Case.preset("updt").with_(process__speed_rpm=4000, simulation__duration_s=0.01)
    assert case.process.speed_rpm == 4000 and case.dt == 1e-5
    run = twin.run(case)
    frame = run.to_dataframe()
    assert isinstance(frame, pd.DataFrame) and list(frame.columns)[-1] == "tilt_beta_urad"
    # nm, not m: the frame is the trajectory scaled once by the DOF table.
    np.testing.assert_array_equal(frame["radial_x_nm"].to_numpy(), run.trajectory.position_m[:, 0] * 1e9)
    surface = run.surfaces["r3mm"]
    sq_ours = run.summary["surfaces"]["r3mm"]["roughness"]["Sq_nm"] * 1e-9
    sq_theirs = surface.to_topography().rms_height_from_area()  # SurfaceTopography's own Sq
    assert sq_theirs == pytest.approx(sq_ours, rel=1e-9)
    back = type(surface).from_topography(surface.to_topography())
    np.testing.assert_array_equal(back.z_m, surface.z_m)
    np.testing.assert_allclose(back.x_m, surface.x_m, rtol=0, atol=1e-15)
    for figure in (run.plot_orbits(), run.plot_spectra(), run.plot_surface("r3mm")):
        assert isinstance(figure, matplotlib.figure.Figure)
    assert "r3mm" in run._repr_html_()


def test_validated_updates_refuse_bad_values():
    import twin
    from twin.core.errors import CaseError

    with pytest.raises(CaseError, match="process.speed_rpm"):
        twin.Case.preset("uprm").with_(process__speed_rpm=1e9)
    with pytest.raises(CaseError, match="spindle.mass_kg"):
        twin.Case.preset("uprm").updated({"spindle": {"mass_kg": -1.0}})


def test_results_round_trip_through_their_folders(tmp_path):
    import twin

    uprm = twin.Case.preset("uprm")
    for result in (twin.predict(uprm, "exact", 4100.0), twin.sweep(uprm, [4000.0, 4100.0]),
                   twin.campbell(uprm, [0.0, 3000.0])):
        folder = result.save(tmp_path / type(result).__name__)
        loaded = twin.load(folder)
        assert type(loaded) is type(result) and loaded.to_dict() == result.to_dict()
    run = twin.run(twin.Case.preset("updt").with_(simulation__duration_s=0.002), surfaces=False)
    loaded = twin.load(run.save(tmp_path / "run"))
    assert loaded.summary == run.summary and loaded.files().keys() == run.files().keys()
    np.testing.assert_array_equal(loaded.trajectory.dofs, run.trajectory.dofs)


def test_the_api_notebook_runs_and_shows_every_figure_inline(tmp_path, monkeypatch):
    """docs/examples/api.ipynb executed in a fresh kernel (nbclient) on this tree: no cell
    fails and every cell tagged "figure" displays a PNG, not `<Figure size …>` text."""
    import os

    import nbformat
    from nbclient import NotebookClient

    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the kernel's own inline backend, as in Jupyter

    notebook = nbformat.read(ROOT / "docs/examples/api.ipynb", as_version=4)
    NotebookClient(notebook, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    figures = [cell for cell in notebook.cells if "figure" in cell.metadata.get("tags", [])]
    assert len(figures) == 3
    for cell in figures:
        shown = [out for out in cell.outputs if out.output_type in ("execute_result", "display_data")]
        assert shown and all("image/png" in out.data for out in shown), cell.source


# --- the house -----------------------------------------------------------------------

# Lower layers first; a module may import only its own layer's modules or lower ones. The
# layers are the folders: a module's layer is the folder its file lies in (surface/ means
# the generators directly in it, twin/ the package root and the API).
LAYER_FOLDERS = ["twin/core", "surface/metrology", "twin/model", "twin/engines", "surface", "twin/outputs",
                 "twin/studies", "twin", "twin/cli"]
DATA_FOLDERS = {"twin/presets"}  # case files read through importlib.resources, no code


def _modules() -> dict[str, Path]:
    paths = [*ROOT.glob("twin/**/*.py"), *ROOT.glob("surface/**/*.py")]
    return {".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__"): p for p in paths
            if p.parent.relative_to(ROOT).as_posix() not in DATA_FOLDERS}


def _layer(module: str, modules: dict[str, Path]) -> str:
    return modules[module].parent.relative_to(ROOT).as_posix()


def _module_imports() -> dict[str, set[str]]:
    """Every module's imports of the package, by AST: module level and inside functions,
    and import_module("...") by name (the engine registry, the package root's API)."""
    found, modules = {}, _modules()
    for name, path in modules.items():
        imports = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] in ("twin", "surface"):
                # `from twin.engines import thesis` imports the module twin.engines.thesis
                imports |= {f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in modules else node.module
                            for a in node.names}
            elif isinstance(node, ast.Import):
                imports |= {a.name for a in node.names if a.name.split(".")[0] in ("twin", "surface")}
            elif (isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", None)) == "import_module"
                  and node.args and isinstance(node.args[0], ast.Constant)):
                imports.add(node.args[0].value)
        found[name] = imports
    return found


def layer_report() -> dict:
    """Modules per layer folder, the imports that point to a higher layer and the import
    cycles (explicit imports, the package roots included)."""
    graph, rank, modules = _module_imports(), {folder: i for i, folder in enumerate(LAYER_FOLDERS)}, _modules()
    layer = {m: _layer(m, modules) for m in graph}
    layers = {folder: sorted(m for m in graph if layer[m] == folder) for folder in LAYER_FOLDERS}
    unplaced = sorted(m for m in graph if layer[m] not in rank)
    upward = sorted((m, i) for m, imports in graph.items() for i in imports
                    if i in graph and layer[m] in rank and rank[layer[i]] > rank[layer[m]])
    cycles, state = [], {}

    def visit(m, path):
        state[m] = "open"
        for i in sorted(graph[m] & graph.keys()):
            if state.get(i) == "open":
                cycles.append(path[path.index(i):] + [i])
            elif i not in state:
                visit(i, path + [i])
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    return {"modules_per_layer": {folder: len(found) for folder, found in layers.items()}, "layers": layers,
            "unplaced": unplaced, "upward_imports": upward, "cycles": cycles}


def test_every_module_lies_in_a_layer_folder():
    report = layer_report()
    assert not report["unplaced"]
    assert all(report["modules_per_layer"].values()), report["modules_per_layer"]


def test_no_module_imports_a_higher_layer_and_nothing_imports_in_a_circle():
    """No upward arrow and no cycle anywhere, the package roots (twin/__init__.py,
    surface/__init__.py) and imports inside functions counted."""
    report = layer_report()
    assert not report["upward_imports"]
    assert not report["cycles"]


def test_the_layer_check_sees_an_upward_import_and_a_circle(tmp_path, monkeypatch):
    """The check itself, on a copy of the tree given the circle the package root once had
    (surface export → twin root → api → metrology analysis → export): it must report it."""
    import shutil
    import sys

    for top in ("twin", "surface"):
        shutil.copytree(ROOT / top, tmp_path / top, ignore=shutil.ignore_patterns("__pycache__"))
    export = tmp_path / "surface/metrology/export.py"
    export.write_text(export.read_text() + "\n\ndef _version():\n    from twin import __version__\n")
    init = tmp_path / "twin/__init__.py"
    init.write_text(init.read_text() + "\nimport twin.api\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    report = layer_report()
    assert ("surface.metrology.export", "twin") in report["upward_imports"]
    assert any("surface.metrology.export" in cycle and "twin" in cycle for cycle in report["cycles"])


def test_surfaces_import_no_engine_no_plots_no_cli():
    for module, imports in _module_imports().items():
        if module.startswith("surface."):
            assert not {i for i in imports if i.startswith(("twin.engines", "twin.outputs", "twin.studies", "twin.cli"))}, module


def test_process_type_branches_live_in_the_process_owners():
    pattern = re.compile(r"isinstance\([^)]*\b(Turning|RasterMilling)\b|\.kind\s*[!=]=")
    outside = [f"{path.relative_to(ROOT)}:{n}" for path in [*ROOT.glob("twin/**/*.py"), *ROOT.glob("surface/**/*.py")]
               if path.name != "process.py"
               for n, line in enumerate(path.read_text().splitlines(), 1) if pattern.search(line)]
    assert len(outside) <= 2, outside


# SI <-> display factors (nm, µm, mm and their inverses, the PSD's nm²·mm); a relative
# tolerance is written the other way round (1e-6 * x), which this does not count.
DISPLAY_FACTORS = {1e9, 1e6, 1e3, 1e-3, 1e-6, 1e-9, 1e18, 1e21}


def display_scalings(source: str) -> list[int]:
    """Lines that scale by a display factor or turn rpm into Hz by hand: `x * 1e9`,
    `x / 1e-3`, `n / 60`."""
    lines = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Mult, ast.Div)) \
                and isinstance(node.right, ast.Constant) and isinstance(node.right.value, (int, float)):
            if node.right.value in DISPLAY_FACTORS or (isinstance(node.op, ast.Div) and node.right.value == 60):
                lines.append(node.lineno)
    return lines


def test_display_scaling_lives_in_the_units_module_only():
    assert display_scalings("a = x * 1e9\nb = n / 60\nc = 1e-6 * x\nd = x * 2") == [1, 2]  # what it sees
    found = {f"{p.relative_to(ROOT)}:{n}" for p in [*ROOT.glob("twin/**/*.py"), *ROOT.glob("surface/**/*.py")]
             if p.relative_to(ROOT).as_posix() != "twin/core/units.py" for n in display_scalings(p.read_text())}
    assert not found, sorted(found)


if __name__ == "__main__":  # the import graph, as the layer tests see it
    import json

    found = layer_report()
    print(json.dumps({k: found[k] for k in ("modules_per_layer", "upward_imports", "cycles", "unplaced")}, indent=1))
