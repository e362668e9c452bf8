"""Synthetic shop-floor records: the MuJoCo twin kicked and left to ring, probed in x and y
50 mm in front of the bearing midpoint and axially, with white noise at a chosen
signal-to-noise ratio, written as a signal record (tap.toml + tap.csv)."""

import csv
import math
from pathlib import Path

import numpy as np

from twin.engines.mujoco_twin import InitialState, run_states
from twin.model.case import Case, load_case
from twin.model.kinematics import rotation_matrices, tilts_and_spin
from twin.model.mjcf import build_twin

PROBE_PLANE_M = 0.05
KICK = (1e-5, 0.6e-5, 1e-5, 1e-4, 0.5e-4)  # m/s and rad/s: nm-scale ringing



def displacement(column: str, direction: str, unit: str = "um", axial_position_mm: float | None = None) -> dict:
    """A displacement probe's channel table."""
    return {"column": column, "quantity": "displacement", "direction": direction, "unit": unit,
            **({"axial_position_mm": axial_position_mm} if axial_position_mm is not None else {})}


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return f'"{value}"' if isinstance(value, str) else repr(float(value))


def write_record(folder, name: str, kind: str, columns: dict | None, channels: dict[str, dict],
                 speed_rpm: float | None = None, data: str = "csv", data_text: str | None = None,
                 extra: str = "") -> Path:
    """The one record writer of the tests: name.toml (kind, speed, data file, channel
    tables, `extra` lines) and its data file (columns as CSV with a header row, or NPZ;
    or `data_text` written as it is, for damaged files; neither: none, it lies elsewhere).
    Returns the TOML's path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    data_file = data if "." in data else f"{name}.{data}"
    if data_text is not None:
        (folder / data_file).write_text(data_text)
    elif columns is None:
        pass
    elif data_file.endswith(".npz"):
        np.savez(folder / data_file, **columns)
    else:
        with open(folder / data_file, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(list(columns))
            for row in zip(*columns.values()):
                writer.writerow([repr(float(v)) for v in row])
    lines = [f'kind = "{kind}"', *([f"speed_rpm = {speed_rpm!r}"] if speed_rpm is not None else []),
             f'data_file = "{data_file}"', *([extra] if extra else [])]
    for channel, table in channels.items():
        lines += ["", f"[channels.{channel}]", *(f"{key} = {_toml(value)}" for key, value in table.items())]
    (folder / f"{name}.toml").write_text("\n".join(lines) + "\n")
    return folder / f"{name}.toml"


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
    plane_mm = PROBE_PLANE_M * 1e3
    write_record(folder, name, "free_decay", {"t_s": t[::every], **{k: v[::every] for k, v in noisy.items()}},
                 {"front_x": displacement("front_x_um", "x", axial_position_mm=plane_mm),
                  "front_y": displacement("front_y_um", "y", axial_position_mm=plane_mm),
                  "axial": displacement("axial_um", "z")}, speed_rpm=speed_rpm)
    return case
