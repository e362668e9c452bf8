"""Fuzzing the files users hand in besides cases (issue 25): signal records (their TOML and
their CSV), measured surface files, calibration.json and run folders. Every input is
accepted (exit 0) or refused (exit 2, one line naming what is wrong); nothing else escapes.

CI runs a dozen examples of each; SPINDLE_TWIN_FUZZ_EXAMPLES raises the count (a tenth of
it here), as for the case fuzz (tests/test_fuzz.py)."""

import json
import os
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from nested_edits import apply_edits

from twin.cli import main

ROOT = Path(__file__).resolve().parents[1]
MEASURED = ROOT.parent / "shared" / "data" / "measured"
# a tenth of the case fuzz's count: each example here runs a whole command (identify's
# pencil alone takes a second or two)
EXAMPLES = max(6, int(os.environ.get("SPINDLE_TWIN_FUZZ_EXAMPLES", "120")) // 10)
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])


def _outcome(args) -> int:
    result = CliRunner().invoke(main, [str(a) for a in args])
    escaped = isinstance(result.exception, Exception) and not isinstance(result.exception, SystemExit)
    assert not escaped and result.exit_code in (0, 2), (args, result.exit_code, result.output[-400:])
    if result.exit_code == 2:
        assert result.output.count("\n") <= 3 and "error:" in result.output, result.output
    return result.exit_code


def _mutated(data: bytes, edits) -> bytes:
    """Bytes changed as files get damaged: cut short, a run of bytes overwritten, or a
    run deleted."""
    out = bytearray(data)
    for where, action, blob in edits:
        at = where % (len(out) + 1)
        if action == "truncate":
            del out[at:]
        elif action == "overwrite":
            out[at: at + len(blob)] = blob
        else:
            del out[at: at + len(blob) + 1]
    return bytes(out)


EDITS = st.lists(st.tuples(st.integers(0, 10**7), st.sampled_from(["truncate", "overwrite", "delete"]),
                           st.binary(min_size=1, max_size=12)), min_size=1, max_size=3)
TAP = (ROOT / "docs" / "examples" / "tap.toml").read_bytes()
TAP_CSV = (ROOT / "docs" / "examples" / "tap.csv").read_bytes()


@FUZZ
@given(toml_edits=st.one_of(st.just([]), EDITS), csv_edits=st.one_of(st.just([]), EDITS))
def test_damaged_signal_records_are_identified_or_refused(tmp_path, toml_edits, csv_edits):
    folder = tmp_path / f"r{abs(hash((str(toml_edits), str(csv_edits)))) % 10**9}"
    folder.mkdir()
    (folder / "tap.toml").write_bytes(_mutated(TAP, toml_edits))
    (folder / "tap.csv").write_bytes(_mutated(TAP_CSV, csv_edits))
    assert _outcome(["identify", folder / "tap.toml", "--out", folder / "out", "--quiet"]) in (0, 2)


# The text exports our own reader parses (a damaged binary file is SurfaceTopography's to
# read: a header whose sizes a mutation inflates can make its readers allocate for minutes)
SURFACE_FILES = sorted(p.name for p in MEASURED.iterdir() if p.suffix in (".txt", ".csv"))


@FUZZ
@given(name=st.sampled_from(SURFACE_FILES), edits=EDITS)
def test_damaged_instrument_files_are_analysed_or_refused(tmp_path, name, edits):
    folder = tmp_path / f"m{abs(hash((name, str(edits)))) % 10**9}"
    folder.mkdir()
    path = folder / name
    path.write_bytes(_mutated((MEASURED / name).read_bytes(), edits))
    assert _outcome(["analyze", path, "--height-unit", "um", "--out", folder / "out", "--quiet"]) in (0, 2)


@pytest.fixture(scope="module")
def calibration(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cal")
    assert _outcome(["calibrate", "updt", "--signal", ROOT / "docs" / "examples" / "tap.toml", "--out",
                     folder / "cal", "--quiet"]) == 0
    return json.loads((folder / "cal" / "calibration.json").read_text())


json_values = st.recursive(st.one_of(st.none(), st.booleans(), st.floats(allow_nan=False), st.integers(),
                                     st.text(max_size=6)),
                           lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                   st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                           max_leaves=6)


@FUZZ
@given(edits=st.lists(st.tuples(st.integers(0, 10**6), st.sampled_from(["set", "delete", "add"]), json_values,
                                st.text(max_size=6)), min_size=1, max_size=3))
def test_edited_calibrations_are_drawn_from_or_refused(calibration, edits):
    """The spread optimize draws its spindles from: a valid calibration.json gives one, any
    other is refused with CaseError (exit 2 at the CLI), before any sweep."""
    import copy

    from twin.core.errors import CaseError
    from twin.model.case import load_case
    from twin.studies.optimization import Spread

    data = apply_edits(copy.deepcopy(calibration), edits)
    case = load_case("updt", {"uncertainty": {"samples": 2}})
    try:
        spread = Spread.of(case, data)
    except CaseError:
        return
    assert spread is not None and spread.draw(case)[0]


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run") / "r"
    assert _outcome(["run", "updt", "--duration", "0.01", "--no-rrd", "--quiet", "--set",
                     'surface.patches=[{name="p", radius_mm=1.0, feed_mm=0.01, cross_mm=0.01}]', "--out", folder]) == 0
    return folder


@FUZZ
@given(name=st.sampled_from(["summary.json", "trajectory.npz", "surface_p.npz"]), edits=EDITS)
def test_damaged_run_folders_are_read_or_refused(tmp_path, run_folder, name, edits):
    folder = tmp_path / f"f{abs(hash((name, str(edits)))) % 10**9}"
    shutil.copytree(run_folder, folder)
    (folder / name).write_bytes(_mutated((run_folder / name).read_bytes(), edits))
    assert _outcome(["error-motion", folder, "--out", tmp_path / "em", "--quiet"]) in (0, 2)
    if name == "summary.json":
        assert _outcome(["compare", folder, MEASURED / "top-1.top", "--out", tmp_path / "cmp", "--quiet"]) in (0, 2)
