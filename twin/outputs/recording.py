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
  mjcf                   the case's MJCF as MuJoCo reads it, drawn by rerun.mjcf in the file's
                         metres, its rotor's free joint posed as machine/rotor (same magnification)
  surface/<patch>        height_nm (height image, viridis, its range in the entity) and
                         mesh_um_x<relief> (µm, heights × the relief), each in a view of its own
"""

from __future__ import annotations

import tempfile
from pathlib import Path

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
from twin.model.mjcf import ROTOR_BODY, ROTOR_JOINT, to_xml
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
    right = rrb.Tabs(series, *patches, rrb.Spatial3DView(origin="workpiece", name="tool-tip path (µm)"),
                     rrb.Spatial3DView(origin="mjcf", name=f"MJCF model (m, rerun.mjcf), vibration × {magnification:g}"))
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
    log_mjcf(rec, case, traj.position_m[::k] * magnification, quats, thinned)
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


MODE_FRAMES = 72  # a period in 5° steps
MODE_PEAK_MM = 5.0  # each mode drawn with its largest displacement (of the rotor's ends) this big


def mode_shapes_bytes(case: Case, speed_rpm: float, modes: dict, run_name: str) -> bytes:
    """A .rrd of each mode (name -> RotorMode of twin.engines.exact) at speed_rpm: the rotor
    in mm, displaced by the mode over one damped period, inertial frame and no spin (the
    whirl is the rotor's own motion; the spin would hide it), normalised so its ends move
    MODE_PEAK_MM at most; the ends' paths show the whirl's sense."""
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=run_name)
    stream = rec.binary_stream()
    tabs = []
    for name, mode in modes.items():
        tabs.append(rrb.Spatial3DView(origin=f"modes/{name}", name=f"{name}: {mode.frequency_Hz:.2f} Hz"
                                      f"{', ' + mode.whirl if mode.whirl else ''}, ζ = {mode.damping_ratio:.3g}"))
    rec.send_blueprint(rrb.Blueprint(rrb.Tabs(*tabs), collapse_panels=True))
    solids = machine_meshes(case)
    ends = np.array([[v.vertices[:, 2].min(), v.vertices[:, 2].max()] for v, _ in solids["rotor"].values()])
    z_ends = np.array([ends[:, 0].min(), ends[:, 1].max()])  # mm
    phase = np.arange(MODE_FRAMES) * 2 * np.pi / MODE_FRAMES
    for name, mode in modes.items():
        q = np.real(np.outer(np.exp(1j * phase), mode.shape))  # (frames, 5): x y z α β
        # small-angle R_x(α)·R_y(β) takes the axis point (0, 0, z) to (β·z, −α·z, z)
        paths = [in_unit(np.column_stack([q[:, 0], q[:, 1], q[:, 2]]), "mm")
                 + np.column_stack([q[:, 4] * z, -q[:, 3] * z, np.zeros(len(q))]) for z in z_ends]
        scale = MODE_PEAK_MM / max(np.linalg.norm(np.concatenate(paths), axis=1).max(), 1e-300)
        indexes = [rr.TimeColumn("phase_deg", sequence=np.round(np.degrees(phase)).astype(np.int64)),
                   rr.TimeColumn("mode_time", duration=phase / (2 * np.pi * mode.frequency_Hz))]
        quats = Rotation.from_euler("XYZ", np.column_stack([q[:, 3:5] * scale, np.zeros(len(q))])).as_quat()
        rec.send_columns(f"modes/{name}/rotor", indexes=indexes,
                         columns=rr.Transform3D.columns(translation=in_unit(q[:, :3], "mm") * scale, quaternion=quats))
        for part, (mesh, rgba) in solids["rotor"].items():
            _log_mesh(rec, f"modes/{name}/rotor/{part}", mesh, albedo=rgba)
        housing, rgba = solids["world"]["housing"]
        _log_mesh(rec, f"modes/{name}/housing", housing, albedo=(*rgba[:3], 0.25))
        rec.log(f"modes/{name}/ends", rr.LineStrips3D([np.vstack([p, p[:1]]) * scale + [0, 0, z]
                                                       for p, z in zip(paths, z_ends)], radii=0.3), static=True)
        rec.log(f"modes/{name}/about", rr.TextDocument(
            f"{name} at {speed_rpm:g} rpm: {mode.frequency_Hz:.4g} Hz, whirl {mode.whirl or 'none'}, damping ratio "
            f"{mode.damping_ratio:.3g}, log decrement {mode.log_decrement:.3g}; rotor in mm, the mode scaled so its ends "
            f"move {MODE_PEAK_MM:g} mm at most (× {scale:.3g} on the eigenvector)"), static=True)
    return _stream_bytes(rec, stream)


def log_mjcf(rec, case: Case, displacement_m: np.ndarray, quats_xyzw: np.ndarray, indexes: list) -> None:
    """The case's MJCF through rerun.mjcf under mjcf/ (its geometry and static frames as
    the file has them), and the rotor's free joint at each frame: its rest position plus
    the (magnified) displacement, the rotation as MuJoCo's qpos (w, x, y, z) has it."""
    with tempfile.TemporaryDirectory() as folder:  # rerun.mjcf reads a model from a file only
        path = Path(folder) / f"{case.name}.xml"
        path.write_text(to_xml(case))
        tree = rr.mjcf.MjcfTree.from_file_path(path, "mjcf", static_transform_entity_path="mjcf/tf_static")
    tree.log_to_recording(rec)
    rest = np.array(tree.get_body_by_name(ROTOR_BODY).translation)
    qpos = np.column_stack([rest + displacement_m, quats_xyzw[:, [3, 0, 1, 2]]])
    rec.send_columns(f"mjcf/joints/{ROTOR_JOINT}", indexes=indexes,
                     columns=tree.get_joint_by_name(ROTOR_JOINT).compute_transform_columns(qpos))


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
    return _stream_bytes(rec, stream)


def _stream_bytes(rec, stream) -> bytes:
    rec.flush()
    data = stream.read(flush=True) or b""
    rec.disconnect()
    return data + (stream.read() or b"")
