"""Rerun recordings of a run, with their layout (a blueprint sent with the data), on two
timelines: `sim_time` and the `revolution` sequence (whole turns of the spindle).

  machine                the machine in mm: housing, air films, tool and workpiece (static)
    machine/rotor        the rotor's pose, translation and tilt magnified by `magnification`
                         (the view's name and machine/magnification say by how much), spin as
                         it is; its solids (shaft, thrust disk, chuck and workpiece or
                         fly-cutter) beneath it
  orbit/centre_nm        rotor-centre orbit (x, y); orbit/tilt_urad the spin axis (β, −α)
  dof/translation/<dof>_nm, dof/tilt/<dof>_urad   the five DOF; spin/rate_rpm; force/F<axis>_N
  workpiece/tool_tip_um  the tool-tip path in the workpiece frame
  surface/<patch>        height_nm (height image, viridis, its range in the entity) and
                         mesh_um_x<relief> (µm, heights × the relief), each in a view of its own
"""

from __future__ import annotations

import matplotlib
import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import trimesh
from scipy.spatial.transform import Rotation

from surface.metrology.export import mesh as surface_mesh
from surface.metrology.heightmap import Heightmap
from twin.core.units import DOF_TABLE, in_unit, rad_per_s_to_rpm
from twin.model.case import Case
from twin.model.process import Part, owner
from twin.model.trajectory import Trajectory

APPLICATION_ID = "spindle_twin"  # shared by every run: the viewer shows runs side by side
MAX_FRAMES = 4000  # pose and path samples: enough to scrub, small enough to open fast
DEFAULT_MAGNIFICATION = 1e5  # nm-scale motion made visible on a mm-scale rotor
SURFACE_RELIEF = 1000  # nm heights drawn beside µm lateral sizes: the mesh's heights × 1000
HEIGHT_COLORMAP = "viridis"


def _every(n: int) -> int:
    return max(1, int(np.ceil(n / MAX_FRAMES)))


def _part_mesh(part: Part) -> trimesh.Trimesh:
    """The solid in mm."""
    size = [in_unit(v, "mm") for v in part.size]
    if part.shape == "cylinder":
        mesh = trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=48)
    elif part.shape == "box":
        mesh = trimesh.creation.box(extents=[2 * v for v in size])
    else:
        mesh = trimesh.creation.icosphere(radius=size[0])
    mesh.apply_translation(in_unit(np.array(part.pos), "mm"))
    return mesh


def machine_meshes(case: Case) -> dict[str, dict[str, tuple[trimesh.Trimesh, tuple]]]:
    """The machine's solids in mm, "rotor" (rotor frame) and "world": name -> (mesh, rgba)."""
    return {body: {part.name: (_part_mesh(part), part.rgba) for part in parts}
            for body, parts in owner(case).parts().items()}


def _colours(values: np.ndarray) -> np.ndarray:
    span = np.ptp(values) or 1.0
    return (matplotlib.colormaps[HEIGHT_COLORMAP]((values - values.min()) / span)[:, :3] * 255).astype(np.uint8)


def _log_mesh(rec, path: str, mesh: trimesh.Trimesh, colours=None, albedo=None) -> None:
    rec.log(path, rr.Mesh3D(vertex_positions=mesh.vertices, triangle_indices=mesh.faces,
                            vertex_normals=mesh.vertex_normals, vertex_colors=colours,
                            albedo_factor=None if albedo is None else [int(255 * c) for c in albedo]), static=True)


def _indexes(t: np.ndarray, revolution: np.ndarray) -> list:
    return [rr.TimeColumn("sim_time", duration=t), rr.TimeColumn("revolution", sequence=revolution)]


def _series(rec, path: str, indexes: list, values: np.ndarray) -> None:
    rec.send_columns(path, indexes=indexes, columns=rr.Scalars.columns(scalars=values))


def blueprint(surfaces, magnification: float) -> rrb.Blueprint:
    """The layout: the machine (mm, vibration magnified) above the two orbits, each in an
    equal-aspect view of its own; the time series by DOF family and the forces beside; a
    tab per surface patch with its height image and its mesh."""
    machine = rrb.Spatial3DView(origin="machine", name=f"machine (mm), vibration × {magnification:g}")
    orbits = rrb.Horizontal(rrb.Spatial2DView(origin="orbit/centre_nm", name="rotor-centre orbit (nm)"),
                            rrb.Spatial2DView(origin="orbit/tilt_urad", name="spin-axis tilt orbit (µrad)"))
    series = rrb.Vertical(rrb.TimeSeriesView(origin="dof/translation", name="translations (nm)"),
                          rrb.TimeSeriesView(origin="dof/tilt", name="tilts (µrad)"),
                          rrb.TimeSeriesView(origin="spin", name="spin rate (rpm)"),
                          rrb.TimeSeriesView(origin="force", name="cutting force (N)"))
    patches = [rrb.Vertical(rrb.Spatial2DView(origin=f"surface/{name}/height_nm", name=f"{name}: height (nm)"),
                            rrb.Spatial3DView(origin=f"surface/{name}/mesh", name=f"{name}: mesh (µm, heights × {SURFACE_RELIEF})"),
                            name=name) for name in surfaces]
    right = rrb.Tabs(series, *patches, rrb.Spatial3DView(origin="workpiece", name="tool-tip path (µm)"))
    return rrb.Blueprint(rrb.Horizontal(rrb.Vertical(machine, orbits, row_shares=[3, 2]), right, column_shares=[3, 2]),
                         collapse_panels=True)


def log_run(rec, case: Case, traj: Trajectory, surfaces: dict[str, Heightmap],
            magnification: float = DEFAULT_MAGNIFICATION) -> None:
    t = traj.t_s
    revolution = np.floor((traj.spin_angle_rad - traj.spin_angle_rad[0]) / (2 * np.pi)).astype(np.int64)
    every = _indexes(t, revolution)
    families = {"m": "translation", "rad": "tilt"}
    for i, dof in enumerate(DOF_TABLE):
        _series(rec, f"dof/{families[dof.si_unit]}/{dof.name}_{dof.unit}", every, traj.dofs[:, i] * dof.scale)
    _series(rec, "spin/rate_rpm", every, rad_per_s_to_rpm(traj.spin_rate_rad_per_s))
    for i, axis in enumerate("xyz"):
        _series(rec, f"force/F{axis}_N", every, traj.force_N[:, i])

    k = _every(len(t))
    thinned = _indexes(t[::k], revolution[::k])
    rec.send_columns("orbit/centre_nm", indexes=thinned,
                     columns=rr.Points2D.columns(positions=in_unit(traj.position_m[::k, :2], "nm")))
    tilt = in_unit(np.column_stack([traj.tilt_rad[::k, 1], -traj.tilt_rad[::k, 0]]), "urad")
    rec.send_columns("orbit/tilt_urad", indexes=thinned, columns=rr.Points2D.columns(positions=tilt))
    rec.log("orbit/centre_nm/path", rr.LineStrips2D([in_unit(traj.position_m[::k, :2], "nm")]), static=True)
    rec.log("orbit/tilt_urad/path", rr.LineStrips2D([tilt]), static=True)
    rec.log("workpiece/tool_tip_um", rr.LineStrips3D([in_unit(traj.tool_tip_wp_m[::k], "um")]), static=True)

    # The rotor: translation and tilt magnified, spin as it is, in mm.
    # R = R_x(α)·R_y(β)·R_z(φ): intrinsic x, y, z; quaternions x, y, z, w as Rerun takes them.
    quats = Rotation.from_euler("XYZ", np.column_stack([traj.tilt_rad[::k] * magnification,
                                                        traj.spin_angle_rad[::k]])).as_quat()
    rec.send_columns("machine/rotor", indexes=thinned,
                     columns=rr.Transform3D.columns(translation=in_unit(traj.position_m[::k] * magnification, "mm"),
                                                    quaternion=quats))
    rec.log("machine/magnification", rr.TextDocument(f"machine in mm; rotor displacements and tilts × {magnification:g}"),
            static=True)
    solids = machine_meshes(case)
    for body, path in (("rotor", "machine/rotor"), ("world", "machine/frame")):
        for name, (mesh, rgba) in solids[body].items():
            _log_mesh(rec, f"{path}/{name}", mesh, albedo=rgba)

    for name, surface in surfaces.items():
        mesh = surface_mesh(surface)
        shown = mesh.copy()
        shown.vertices[:, 2] = (shown.vertices[:, 2] - shown.vertices[:, 2].mean()) * SURFACE_RELIEF
        _log_mesh(rec, f"surface/{name}/mesh/um_x{SURFACE_RELIEF}",
                  trimesh.Trimesh(in_unit(shown.vertices, "um"), shown.faces, process=False),
                  _colours(mesh.vertices[:, 2]))
        heights = in_unit(surface.levelled().z_m, "nm").astype(np.float32)
        lo, hi = float(np.nanmin(heights)), float(np.nanmax(heights))
        # meter = 1: the image's values are the heights in nm, shown on the named colormap
        rec.log(f"surface/{name}/height_nm", rr.DepthImage(heights - lo, meter=1.0, colormap=HEIGHT_COLORMAP,
                                                           depth_range=[0.0, hi - lo]), static=True)
        rec.log(f"surface/{name}/height_nm/scale", rr.TextDocument(
            f"height above the lowest point, 0 to {hi - lo:.3g} nm ({HEIGHT_COLORMAP}); {surface.z_m.shape[1]} × "
            f"{surface.z_m.shape[0]} points"), static=True)


def recording_bytes(case: Case, traj: Trajectory, surfaces: dict[str, Heightmap], run_name: str | None = None,
                    magnification: float = DEFAULT_MAGNIFICATION) -> bytes:
    """A .rrd of the run with its blueprint, built in memory (Rerun's binary stream): the
    recording reaches the disk only through the output folder, so a full or limited $TMPDIR
    plays no part. Its recording id is the run's name (the output folder's), so two runs
    of one case open side by side; the same run rewritten keeps its id."""
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=run_name or case.name)
    stream = rec.binary_stream()
    rec.send_blueprint(blueprint(surfaces, magnification))
    log_run(rec, case, traj, surfaces, magnification)
    rec.flush()
    data = stream.read(flush=True) or b""
    rec.disconnect()
    return data + (stream.read() or b"")
