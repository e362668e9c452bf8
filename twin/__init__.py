"""spindle-twin: a MuJoCo digital twin of an aerostatic-bearing ultra-precision spindle and
the surfaces it cuts. The Python API is in twin.api and re-exported here, imported on first
use so that `import twin` (and the CLI's --help) stays instant."""

from importlib import import_module

from twin.core.version import __version__

_API = ("Case", "Patch", "MaterialOffsets", "Machining", "read_measurement", "analyze", "compare", "run", "simulate",
        "cut", "validate", "campbell", "frf", "sweep", "optimize", "predict", "bench", "read_signals", "identify", "calibrate",
        "load", "RunResult", "Validation", "CampbellResult", "SweepResult", "OptimizeResult", "Prediction",
        "BenchResult", "CalibrationResult", "FRFResult", "ErrorMotionResult", "error_motions", "Trajectory",
        "Analysis", "Comparison", "Identification")
__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        return getattr(import_module("twin.api"), name)
    raise AttributeError(f"module 'twin' has no attribute {name!r}")
