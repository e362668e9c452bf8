"""Synthetic shop-floor records: the MuJoCo twin kicked and left to ring, probed at 50 mm, with
white noise at a chosen signal-to-noise ratio, written as a signal record (TOML + CSV)."""

import csv
import math

import numpy as np

from twin.case import load_case, load_case_like
from twin.mjcf import build_twin
from twin.simulation import InitialState, run_states
from twin.kinematics import rotation_matrices, tilts_and_spin
def tap_record(tmp, speed_rpm=0.0, duration=0.4, snr_db=30.0, seed=0):
    """Write tap.toml/tap.csv into tmp; return the case that rang."""
    case = load_case("updt", {"forces": {"model": "none"}, "spindle": {"unbalance_um": 0.0},
                              "simulation": {"duration_s": duration}})
    omega = 2*math.pi*speed_rpm/60
    start = InitialState(qpos=np.array([0.0,0,0,1,0,0,0]), qvel=np.array([1e-5,0.6e-5,1e-5,1e-4,0.5e-4,omega]), spin_command=omega)
    qpos, _ = run_states(case, build_twin(case), np.zeros((case.n_steps, 6)), start)
    tilt, _ = tilts_and_spin(rotation_matrices(qpos[:, 3:7]), np.zeros(len(qpos)))
    t = case.dt*np.arange(len(qpos))
    h = 0.05  # probe plane 50 mm in front of the bearing midpoint
    x = qpos[:,0] + tilt[:,1]*h; y = qpos[:,1] - tilt[:,0]*h
    rng = np.random.default_rng(seed)
    cols = {}
    for name, sig in (("front_x_um", x), ("front_y_um", y), ("axial_um", qpos[:,2])):
        noise = np.std(sig) / 10**(snr_db/20)
        cols[name] = (sig + rng.normal(0, noise, len(sig)))*1e6
    with open(f"{tmp}/tap.csv","w",newline="") as h_:
        w = csv.writer(h_); w.writerow(["t_s", *cols]); 
        for i in range(len(t)): w.writerow([repr(float(t[i])), *[repr(float(cols[c][i])) for c in cols]])
    open(f"{tmp}/tap.toml","w").write(f'''kind = "free_decay"
speed_rpm = {speed_rpm}
data_file = "tap.csv"
[channels.front_x]
column = "front_x_um"
quantity = "displacement"
direction = "x"
axial_position_mm = 50.0
unit = "um"
[channels.front_y]
column = "front_y_um"
quantity = "displacement"
direction = "y"
axial_position_mm = 50.0
unit = "um"
[channels.axial]
column = "axial_um"
quantity = "displacement"
direction = "z"
unit = "um"
''')
    return case
