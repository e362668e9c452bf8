"""Every command the README shows runs and exits 0 (read from README.md, not copied)."""

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_commands() -> list[str]:
    """spindle-twin command lines in the README's code blocks (after `&&` on the install
    line). The bare main job is test_run_outputs.py's fixture, run there once."""
    blocks = re.findall(r"```(?:bash)?\n(.*?)```", README.read_text(), flags=re.S)
    found = []
    for line in (part.strip() for block in blocks for raw in block.splitlines() for part in raw.split("&&")):
        if line.startswith("spindle-twin ") and line != "spindle-twin run":
            found.append(line)
    return found


def test_readme_shows_runnable_examples_of_every_command():
    shown = {shlex.split(c)[1] for c in readme_commands()}
    assert shown >= {"check", "run", "mjcf", "validate", "campbell", "sweep", "optimize"}


@pytest.mark.parametrize("command", readme_commands())
def test_readme_command_exits_0(command, tmp_path):
    argv = shlex.split(command)
    spindle_twin = Path(sys.executable).parent / "spindle-twin"
    result = subprocess.run([str(spindle_twin), *argv[1:]], cwd=tmp_path, capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "Traceback" not in result.stderr
