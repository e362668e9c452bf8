"""Fuzz the case input at scale: tests/test_fuzz.py with N examples per property.

    python scripts/fuzz_cases.py [N]      (default 10000; prints the tally as JSON)

Every trial is a mutated preset (as a dict, as --set strings, as TOML text); the tally
counts inputs accepted (and then passing `check`), refused with a message naming a field,
and crashes (anything else), which must be 0.
"""

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

if __name__ == "__main__":
    examples = sys.argv[1] if len(sys.argv) > 1 else "10000"
    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as scratch:
        tally = Path(scratch) / "tally.json"
        env = {**os.environ, "SPINDLE_TWIN_FUZZ_EXAMPLES": examples, "SPINDLE_TWIN_FUZZ_TALLY": str(tally)}
        code = subprocess.call([sys.executable, "-m", "pytest", "-q", "-n", "0", str(root / "tests" / "test_fuzz.py")],
                               env=env, cwd=root)
        counts = json.loads(tally.read_text()) if tally.exists() else {}
    print(json.dumps({"examples_per_property": int(examples), **counts}))
    sys.exit(code)
