"""The engines, one registry: each takes a Case and returns its Trajectory.

  twin    MuJoCo, fixed-step RK4, the full rigid-body Newton–Euler equations
  exact   the exact small-motion linearization of the same physics, solved exactly
  thesis  the thesis's Eq. 3-21/3-22 (UPDT) and 3-26 (UPRM) as written, solved exactly

`predict`, `sweep`, `optimize` and the CLI's --engine choices all read ENGINES. The
implementations are imported on first use, so that naming the engines costs nothing.
"""

from __future__ import annotations

from importlib import import_module
from typing import Callable

from twin.core.errors import CaseError
from twin.model.case import Case

ENGINES = {"exact": ("twin.engines.exact", "simulate_exact"),
           "twin": ("twin.engines.mujoco_twin", "simulate"),
           "thesis": ("twin.engines.thesis", "simulate_thesis")}


def engine(name: str) -> Callable:
    """The engine's `simulate(case) -> Trajectory`."""
    if name not in ENGINES:
        raise CaseError(f"engine {name!r}: must be one of {', '.join(ENGINES)}")
    module, function = ENGINES[name]
    return getattr(import_module(module), function)


def require_supported(case: Case, name: str) -> None:
    """Refuse (CaseError) a case the engine cannot carry, before any work: the thesis's
    equations have constant force magnitudes and lumped bearings (thesis.unsupported); the
    exact and twin engines carry every case."""
    engine(name)
    if name == "thesis":
        from twin.engines.thesis import require_supported as thesis_supports

        thesis_supports(case)
