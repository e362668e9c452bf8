"""Synthetic shop-floor records: the MuJoCo twin kicked and left to ring, probed in x and y
50 mm in front of the bearing midpoint and axially, with white noise at a chosen
signal-to-noise ratio, written as a signal record (tap.toml + tap.csv)."""

import csv
import math
from pathlib import Path

import numpy as np

from twin.case import Case, load_case
from twin.kinematics import rotation_matrices, tilts_and_spin
from twin.mjcf import build_twin
from twin.simulation import InitialState, run_states

PROBE_PLANE_M = 0.05
KICK = (1e-5, 0.6e-5, 1e-5, 1e-4, 0.5e-4)  # m/s and rad/s: nm-scale ringing

RECORD = """kind = "free_decay"
speed_rpm = {speed_rpm}
data_file = "{data}.csv"

[channels.front_x]
column = "front_x_um"
quantity = "displacement"
direction = "x"
axial_position_mm = {plane_mm}
unit = "um"

[channels.front_y]
column = "front_y_um"
quantity = "displacement"
direction = "y"
axial_position_mm = {plane_mm}
unit = "um"

[channels.axial]
column = "axial_um"
quantity = "displacement"
direction = "z"
unit = "um"
"""


def tap_record(folder, speed_rpm: float = 0.0, duration: float = 0.4, snr_db: float = 30.0, seed: int = 0,
               every: int = 1, spindle: dict | None = None, name: str = "tap") -> Case:
    """Write the record name.toml / name.csv into folder (every `every`-th step of the twin,
    whose spindle takes the `spindle` overrides); return the case that rang."""
    case = load_case("updt", {"forces": {"model": "none"}, "spindle": {"unbalance_um": 0.0, **(spindle or {})},
                              "simulation": {"duration_s": duration}})
    omega = 2 * math.pi * speed_rpm / 60
    start = InitialState(qpos=np.array([0.0, 0, 0, 1, 0, 0, 0]), qvel=np.array([*KICK, omega]), spin_command=omega)
    qpos, _ = run_states(case, build_twin(case), np.zeros((case.n_steps, 6)), start)
    tilt, _ = tilts_and_spin(rotation_matrices(qpos[:, 3:7]), np.zeros(len(qpos)))
    t = case.dt * np.arange(len(qpos))
    # a tilt (α, β) moves the axis point at height h by (β·h, −α·h)
    probes = {"front_x_um": qpos[:, 0] + tilt[:, 1] * PROBE_PLANE_M, "front_y_um": qpos[:, 1] - tilt[:, 0] * PROBE_PLANE_M,
              "axial_um": qpos[:, 2]}
    rng = np.random.default_rng(seed)
    noisy = {name: (signal + rng.normal(0, np.std(signal) / 10 ** (snr_db / 20), len(signal))) * 1e6
             for name, signal in probes.items()}
    folder = Path(folder)
    with open(folder / f"{name}.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["t_s", *noisy])
        for i in range(0, len(t), every):
            writer.writerow([repr(float(t[i])), *(repr(float(noisy[name][i])) for name in noisy)])
    (folder / f"{name}.toml").write_text(RECORD.format(speed_rpm=speed_rpm, plane_mm=PROBE_PLANE_M * 1e3, data=name))
    return case
