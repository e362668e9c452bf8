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
    from twin.results import Result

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
    from twin.errors import CaseError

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


# --- the house -----------------------------------------------------------------------

LAYERS = [  # lower layers first; a module may import only its own layer or lower ones
    {"twin.errors", "twin.units", "twin.io", "twin.figures", "twin.report", "twin.kernels"},
    {"twin.case", "twin.signals"},
    {"twin.kinematics", "twin.process", "twin.line_cycle"},
    {"twin.forces", "twin.mjcf", "twin.analytic.linear", "twin.analytic.references"},
    {"twin.trajectory"},
    {"twin.analytic.exact", "twin.analytic.thesis", "twin.simulation", "twin.pencil", "twin.engines"},
    {"surface.heightmap", "surface.turning", "surface.raster", "surface.generate", "surface.prescribed",
     "surface.psd", "surface.metrics", "surface.export", "surface.profile_text", "surface.measured", "surface.iso",
     "surface.spectra",
     "surface.analysis"},
    {"twin.plots", "twin.record", "twin.summary", "twin.run_report", "twin.results", "twin.preflight"},
    {"twin.checks", "twin.prediction", "twin.campbell_diagram", "twin.sweeps", "twin.optimization", "twin.validation",
     "twin.job", "twin.benchmark", "twin.identification", "twin.frequency_response",
     "twin.error_motion",
     "twin.calibration"},
    {"twin.api"},
    {"twin.cli"},
]


def _module_imports() -> dict[str, set[str]]:
    """Every module's imports of the package (module level and inside functions), by AST."""
    found = {}
    for path in [*ROOT.glob("twin/**/*.py"), *ROOT.glob("surface/*.py")]:
        name = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        imports = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] in ("twin", "surface"):
                imports.add(node.module)
            elif isinstance(node, ast.Import):
                imports |= {a.name for a in node.names if a.name.split(".")[0] in ("twin", "surface")}
        found[name] = imports
    return found


def test_every_module_is_placed_in_one_layer():
    placed = set().union(*LAYERS)
    modules = {m for m in _module_imports() if m not in ("twin", "surface", "twin.analytic", "twin.presets")}
    assert modules == placed, (modules - placed, placed - modules)


def test_no_module_imports_a_higher_layer():
    """No backward arrow (hence no import cycle across layers), with imports inside
    functions counted too, and no cycle inside a layer either."""
    level = {m: i for i, layer in enumerate(LAYERS) for m in layer}
    graph = _module_imports()
    backward = [(m, i) for m, imports in graph.items() if m in level
                for i in imports if i in level and level[i] > level[m]]
    assert not backward
    # within a layer: depth-first search for a cycle
    state = {}

    def visit(m, path):
        state[m] = "open"
        for i in graph.get(m, ()):
            if i in level and level[i] == level[m]:
                assert state.get(i) != "open", path + [i]
                if i not in state:
                    visit(i, path + [i])
        state[m] = "done"

    for m in level:
        if m not in state:
            visit(m, [m])


def test_surfaces_import_no_engine_no_plots_no_cli():
    for module, imports in _module_imports().items():
        if module.startswith("surface."):
            assert not imports & {"twin.simulation", "twin.analytic.exact", "twin.analytic.thesis", "twin.plots",
                                  "twin.cli", "twin.engines"}, module


def test_process_type_branches_live_in_the_process_owners():
    pattern = re.compile(r"isinstance\([^)]*\b(Turning|RasterMilling)\b|\.kind\s*[!=]=")
    outside = [f"{path.relative_to(ROOT)}:{n}" for path in [*ROOT.glob("twin/**/*.py"), *ROOT.glob("surface/*.py")]
               if path.name != "process.py"
               for n, line in enumerate(path.read_text().splitlines(), 1) if pattern.search(line)]
    assert len(outside) <= 2, outside
