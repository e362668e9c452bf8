"""Rerun recordings of a run, on the `sim_time` timeline.

  rotor                 pose (displacements magnified by `magnification`, recorded in
                        rotor/magnification), geometry meshes (trimesh) beneath it
  orbit/centre_nm       rotor-centre orbit (x, y) and orbit/tilt_urad (β, −α)
  dof/<dof>             the five DOF (nm, µrad); spin/rate_rpm; force/<axis>_N
  workpiece/tool_tip_um the tool-tip path in the workpiece frame
  surface/<patch>       the generated surface: coloured mesh and height image (nm)
"""

from __future__ import annotations

import matplotlib
import numpy as np
import rerun as rr
import trimesh
from scipy.spatial.transform import Rotation

from surface.metrology.export import mesh as surface_mesh
from surface.metrology.heightmap import Heightmap
from twin.core.units import DOF_TABLE, in_unit, rad_per_s_to_rpm
from twin.model.case import Case
from twin.model.process import Part, owner
from twin.model.trajectory import Trajectory

MAX_FRAMES = 4000  # pose and path samples: enough to scrub, small enough to open fast
DEFAULT_MAGNIFICATION = 1e5  # nm-scale motion made visible on a mm-scale rotor
SURFACE_RELIEF = 1000  # nm heights drawn beside µm lateral sizes: the mesh's heights × 1000


def _every(n: int) -> int:
    return max(1, int(np.ceil(n / MAX_FRAMES)))


def _part_mesh(part: Part) -> trimesh.Trimesh:
    if part.shape == "cylinder":
        mesh = trimesh.creation.cylinder(radius=part.size[0], height=2 * part.size[1], sections=48)
    elif part.shape == "box":
        mesh = trimesh.creation.box(extents=[2 * v for v in part.size])
    else:
        mesh = trimesh.creation.icosphere(radius=part.size[0])
    mesh.apply_translation(part.pos)
    return mesh


def rotor_meshes(case: Case) -> dict[str, trimesh.Trimesh]:
    """The rotor's visual solids (shaft, thrust disk, workpiece or fly-cutter), rotor frame, metres."""
    return {part.name: _part_mesh(part) for part in owner(case).parts()["rotor"]}


def _colours(values: np.ndarray) -> np.ndarray:
    span = np.ptp(values) or 1.0
    return (matplotlib.colormaps["viridis"]((values - values.min()) / span)[:, :3] * 255).astype(np.uint8)


def _log_mesh(rec, path: str, mesh: trimesh.Trimesh, colours=None) -> None:
    rec.log(path, rr.Mesh3D(vertex_positions=mesh.vertices, triangle_indices=mesh.faces,
                            vertex_normals=mesh.vertex_normals, vertex_colors=colours), static=True)


def _series(rec, path: str, t: np.ndarray, values: np.ndarray) -> None:
    rec.send_columns(path, indexes=[rr.TimeColumn("sim_time", duration=t)],
                     columns=rr.Scalars.columns(scalars=values))


def log_run(rec, case: Case, traj: Trajectory, surfaces: dict[str, Heightmap],
            magnification: float = DEFAULT_MAGNIFICATION) -> None:
    t = traj.t_s
    for i, dof in enumerate(DOF_TABLE):
        _series(rec, f"dof/{dof.name}_{dof.unit}", t, traj.dofs[:, i] * dof.scale)
    _series(rec, "spin/rate_rpm", t, rad_per_s_to_rpm(traj.spin_rate_rad_per_s))
    for i, axis in enumerate("xyz"):
        _series(rec, f"force/F{axis}_N", t, traj.force_N[:, i])

    k = _every(len(t))
    ts = t[::k]
    rec.send_columns("orbit/centre_nm", indexes=[rr.TimeColumn("sim_time", duration=ts)],
                     columns=rr.Points2D.columns(positions=in_unit(traj.position_m[::k, :2], "nm")))
    tilt = in_unit(np.column_stack([traj.tilt_rad[::k, 1], -traj.tilt_rad[::k, 0]]), "urad")
    rec.send_columns("orbit/tilt_urad", indexes=[rr.TimeColumn("sim_time", duration=ts)],
                     columns=rr.Points2D.columns(positions=tilt))
    rec.log("orbit/centre_nm/path", rr.LineStrips2D([in_unit(traj.position_m[::k, :2], "nm")]), static=True)
    rec.log("orbit/tilt_urad/path", rr.LineStrips2D([tilt]), static=True)
    rec.log("workpiece/tool_tip_um", rr.LineStrips3D([in_unit(traj.tool_tip_wp_m[::k], "um")]), static=True)

    # The rotor: translation and tilt magnified, spin as it is.
    # R = R_x(α)·R_y(β)·R_z(φ): intrinsic x, y, z; quaternions x, y, z, w as Rerun takes them.
    quats = Rotation.from_euler("XYZ", np.column_stack([traj.tilt_rad[::k] * magnification,
                                                        traj.spin_angle_rad[::k]])).as_quat()
    rec.send_columns("rotor", indexes=[rr.TimeColumn("sim_time", duration=ts)],
                     columns=rr.Transform3D.columns(translation=traj.position_m[::k] * magnification,
                                                    quaternion=quats))
    rec.log("rotor/magnification", rr.TextDocument(f"displacements and tilts × {magnification:g}"),
            static=True)
    for name, mesh in rotor_meshes(case).items():
        _log_mesh(rec, f"rotor/geometry/{name}", mesh)

    for name, surface in surfaces.items():
        mesh = surface_mesh(surface)
        shown = mesh.copy()
        shown.vertices[:, 2] = (shown.vertices[:, 2] - shown.vertices[:, 2].mean()) * SURFACE_RELIEF
        _log_mesh(rec, f"surface/{name}/mesh_um_x{SURFACE_RELIEF}", trimesh.Trimesh(in_unit(shown.vertices, "um"), shown.faces,
                                                                        process=False),
                  _colours(mesh.vertices[:, 2]))
        rec.log(f"surface/{name}/height_nm", rr.DepthImage(in_unit(surface.z_m, "nm").astype(np.float32),
                                                           meter=1.0), static=True)


def recording_bytes(case: Case, traj: Trajectory, surfaces: dict[str, Heightmap]) -> bytes:
    """A .rrd of the run, built in memory (Rerun's binary stream): the recording reaches
    the disk only through the output folder, so a full or limited $TMPDIR plays no part."""
    rec = rr.RecordingStream("spindle_twin", recording_id=f"{case.name}")
    stream = rec.binary_stream()
    log_run(rec, case, traj, surfaces)
    rec.flush()
    data = stream.read(flush=True) or b""
    rec.disconnect()
    return data + (stream.read() or b"")
