"""Fuzzing the case input three ways (mutated preset dicts, --set strings, TOML text):
every input is accepted or refused with a message naming a field, nothing else escapes,
and every accepted case passes `check` (its pre-flight: every patch run planned).

CI runs a few hundred examples; `python scripts/fuzz_cases.py 10000` runs more (the
count comes from SPINDLE_TWIN_FUZZ_EXAMPLES) and prints the tally.
"""

import copy
import json
import os
import re
from collections import Counter
from pathlib import Path

from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from nested_edits import apply_edits, paths

from twin.cli import main
from twin.model.case import CaseError, parse_case, read_case_toml
from twin.studies.preflight import plan_run

EXAMPLES = int(os.environ.get("SPINDLE_TWIN_FUZZ_EXAMPLES", "120"))
TALLY = Counter()
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
PRESETS = {name: read_case_toml(name) for name in ("updt", "uprm")}
# A refusal names what to change: a dotted field, a section, an option or the file.
NAMES_A_FIELD = re.compile(r"(\b[a-z_]+\.[A-Za-z0-9_\[\]-]+|\b(spindle|process|forces|simulation|surface|name|"
                           r"description)\b|--set|case '|surface\.patches)")

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(min_value=-10**30, max_value=10**30),
    st.sampled_from([0, -1, 1e-300, 5e-324, 1e300, 1e-9, 1e9, 0.5, 2.0, 1e4, 1e7]))
values = st.one_of(numbers, st.booleans(), st.text(max_size=12),
                   st.lists(numbers, max_size=3), st.dictionaries(st.text(max_size=5), numbers, max_size=2))


def _fuzzed(prop, **fixtures) -> Counter:
    """Run one property over its examples and return its own tally (added to the file
    SPINDLE_TWIN_FUZZ_TALLY names, for scripts/fuzz_cases.py), whatever else runs and in
    what order."""
    TALLY.clear()
    prop(**fixtures)
    found = Counter(TALLY)
    if os.environ.get("SPINDLE_TWIN_FUZZ_TALLY"):
        path = Path(os.environ["SPINDLE_TWIN_FUZZ_TALLY"])
        total = Counter(json.loads(path.read_text())) if path.exists() else Counter()
        path.write_text(json.dumps(dict(total + found)))
    return found


def _record(kind: str, detail: str) -> None:
    TALLY[kind] += 1
    if os.environ.get("SPINDLE_TWIN_FUZZ_LOG"):
        with open(os.environ["SPINDLE_TWIN_FUZZ_LOG"], "a") as log:
            log.write(json.dumps({"kind": kind, "detail": detail[:300]}) + "\n")


def _check_outcome(invoke_args) -> tuple[str, str]:
    """('accepted' | 'refused' | 'crash', what `check` printed); tallied."""
    result = CliRunner().invoke(main, invoke_args)
    crashed = result.exit_code not in (0, 2) or (isinstance(result.exception, Exception)
                                                 and not isinstance(result.exception, SystemExit))
    outcome = "crash" if crashed else ("refused" if result.exit_code == 2 else "accepted")
    _record(outcome, f"{invoke_args}: exit {result.exit_code} {result.exception!r} {result.output[-300:]}")
    return outcome, result.output


@FUZZ
@given(preset=st.sampled_from(sorted(PRESETS)), edits=st.lists(
    st.tuples(st.integers(0, 10**6), st.sampled_from(["set", "delete", "add"]), values, st.text(max_size=8)),
    min_size=1, max_size=3))
def _mutated_case_dicts(preset, edits):
    data = apply_edits(copy.deepcopy(PRESETS[preset]), edits)
    try:
        case = parse_case(data)
    except CaseError as exc:
        assert NAMES_A_FIELD.search(str(exc)), str(exc)
        _record("refused", str(exc).splitlines()[-1])
        return
    except Exception as exc:  # noqa: BLE001 - the property under test
        _record("crash", f"{data!r}: {exc!r}")
        raise
    plan_run(case)  # accepted: the pre-flight of `run` passes
    _record("accepted", "")


keys = st.sampled_from(sorted({".".join(p) for preset in PRESETS.values() for p in paths(preset) if len(p) == 2}
                              | {"spindle.mass_g", "process.kind", "name", "simulation", "name.x", ".x", "x."}))
raw_values = st.one_of(st.sampled_from(["inf", "nan", "-inf", "true", "1e400", "'x'", "[1,2]", "{a=1}", "0",
                                        "-3", "1e-320", "3", "4000", "\"raster_milling\"", "[[[[]]]]", ""]),
                       st.text(max_size=10))


@FUZZ
@given(preset=st.sampled_from(sorted(PRESETS)), assignments=st.lists(st.tuples(keys, raw_values), min_size=1,
                                                                    max_size=3))
def _set_strings(preset, assignments):
    args = ["check", preset]
    for key, raw in assignments:
        args += ["--set", f"{key}={raw}"]
    outcome, output = _check_outcome(args)
    assert outcome != "crash", (assignments, output)
    assert outcome == "accepted" or NAMES_A_FIELD.search(output), output


@FUZZ
@given(preset=st.sampled_from(sorted(PRESETS)), position=st.integers(0, 10**6),
       action=st.sampled_from(["insert", "delete", "replace", "duplicate_line"]),
       text=st.text(max_size=6))
def _mutated_toml_text(preset, position, action, text, tmp_path_factory):
    from importlib import resources

    source = resources.files("twin.presets").joinpath(f"{preset}.toml").read_text()
    at = position % len(source)
    if action == "insert":
        mutated = source[:at] + text + source[at:]
    elif action == "delete":
        mutated = source[:at] + source[at + len(text) + 1:]
    elif action == "replace":
        mutated = source[:at] + text + source[at + len(text):]
    else:
        lines = source.splitlines(keepends=True)
        i = position % len(lines)
        mutated = "".join(lines[: i + 1] + lines[i:])
    path = tmp_path_factory.mktemp("toml") / "case.toml"
    path.write_bytes(mutated.encode("utf-8", errors="replace"))
    outcome, output = _check_outcome(["check", str(path)])
    assert outcome != "crash", (mutated, output)
    assert outcome == "accepted" or NAMES_A_FIELD.search(output), output


# Each property sees inputs accepted and refused, and no crash.

def test_mutated_case_dicts_are_accepted_or_refused_naming_a_field():
    found = _fuzzed(_mutated_case_dicts)
    assert found["crash"] == 0 and found["accepted"] > 0 and found["refused"] > 0, dict(found)


def test_set_strings_are_accepted_or_refused_naming_a_field():
    found = _fuzzed(_set_strings)
    assert found["crash"] == 0 and found["accepted"] > 0 and found["refused"] > 0, dict(found)


def test_mutated_toml_text_is_accepted_or_refused_naming_a_field(tmp_path_factory):
    found = _fuzzed(_mutated_toml_text, tmp_path_factory=tmp_path_factory)
    assert found["crash"] == 0 and found["accepted"] > 0 and found["refused"] > 0, dict(found)
