import numpy as np
import pytest

from twin.case import load_case
from twin.simulation import InitialState

IDENTITY = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])


def free_case(preset="updt", **sections):
    """A preset with no cutting force and no unbalance, plus overrides per section."""
    overrides = {"forces": {"model": "none"}, "spindle": {"unbalance_um": 0.0}}
    for section, values in sections.items():
        overrides[section] = {**overrides.get(section, {}), **values}
    return load_case(preset, overrides)


def kicked(qvel, spin=0.0):
    """Rotor at the bearing centre with initial velocities (world linear, body angular)."""
    v = np.asarray(qvel, dtype=float).copy()
    v[5] = spin
    return InitialState(qpos=IDENTITY.copy(), qvel=v, spin_command=spin)


@pytest.fixture
def updt():
    return load_case("updt")


@pytest.fixture
def uprm():
    return load_case("uprm")
