"""Rerun traces of a trial: scene geometry and motion, contacts, forces, residuals, outcome.

Written after the trial from its per-tick trace, so recording costs the control loop nothing:

    record = run_trial(config, seed)
    write_trace(record, config, "trace.rrd")      # then: rerun trace.rrd

Entities: ``world/<body>/<geom>`` (robot links, object, table as primitives; bodies move on the
``tick`` timeline), ``world/contacts/{sensed,true}_normals`` (arrows), ``world/contacts/
fingertip_forces`` (arrows, sensed), ``world/contacts/commanded_velocities`` (the law's contact
velocities), ``residuals/{eps_f,eps_m}/{sensed,true}`` (time series),
``controller/mode`` and ``controller/outcome`` (text), ``controller/avoidance_rows`` (collision rows
held at their bound, a series). The default blueprint puts the 3D view
beside the time series.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from graspsim.files import write_with
from graspsim.scene import Scene
from graspsim.trial import TrialConfig, TrialRecord, scene_for
from graspsim.trial.run import robot_config
from graspsim.user_objects import COLLISION_GROUP

ARROW_LENGTH = 0.03  # m, drawn length of a unit normal
FORCE_SCALE = 0.02  # m per N
VELOCITY_SCALE = 2.0  # m per m/s: 1 cm/s is drawn 2 cm long


def _xyzw(wxyz: np.ndarray) -> list[float]:
    return [float(wxyz[1]), float(wxyz[2]), float(wxyz[3]), float(wxyz[0])]


def _log_geometry(rec: rr.RecordingStream, scene: Scene, bodies: list[int]) -> None:
    model = scene.model
    for geom in range(model.ngeom):
        body = int(model.geom_bodyid[geom])
        if body not in bodies or model.geom_group[geom] == COLLISION_GROUP:
            continue  # a mesh object's collision pieces: its whole mesh is drawn instead
        path = f"world/{model.body(body).name}/{model.geom(geom).name or f'geom{geom}'}"
        size = model.geom_size[geom]
        colour = (np.clip(model.geom_rgba[geom], 0, 1) * 255).astype(np.uint8)
        kind = model.geom_type[geom]
        rec.log(
            path,
            rr.Transform3D(
                translation=model.geom_pos[geom], quaternion=_xyzw(model.geom_quat[geom])
            ),
            static=True,
        )
        if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            shape = rr.Capsules3D(
                lengths=[2 * size[1]],
                radii=[size[0]],
                translations=[[0, 0, -size[1]]],
                colors=[colour],
            )
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            shape = rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[colour])
        elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            shape = rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[colour], fill_mode="solid")
        elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
            shape = rr.Ellipsoids3D(half_sizes=[size], colors=[colour], fill_mode="solid")
        elif kind == mujoco.mjtGeom.mjGEOM_BOX:
            shape = rr.Boxes3D(half_sizes=[size], colors=[colour], fill_mode="solid")
        elif kind == mujoco.mjtGeom.mjGEOM_MESH:
            mesh = model.geom_dataid[geom]
            vert0, nvert = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
            face0, nface = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
            shape = rr.Mesh3D(
                vertex_positions=model.mesh_vert[vert0 : vert0 + nvert],
                triangle_indices=model.mesh_face[face0 : face0 + nface],
                albedo_factor=colour,
            )
        else:
            continue
        rec.log(path, shape, static=True)


def write_trace(record: TrialRecord, config: TrialConfig, path: str | Path) -> Path:
    """Write the rerun recording of ``record`` (a trial run with ``config``) to ``path``, whole
    or not at all (:func:`graspsim.files.write_with`); returns ``path``."""
    path = Path(path)
    write_with(path, lambda temporary: _record_trace(record, config, temporary))
    return path


def _record_trace(record: TrialRecord, config: TrialConfig, path: Path) -> None:
    scene = scene_for(robot_config(config).object)  # a scaled object's variant, as it ran
    model = scene.model
    data = mujoco.MjData(model)
    moving = sorted({int(b) for b in model.geom_bodyid if b != 0})
    rec = rr.RecordingStream("graspsim", recording_id=f"{record.object}-{record.seed}")
    rec.save(str(path))
    rec.send_blueprint(_blueprint())
    _log_geometry(rec, scene, moving)
    for tick, frame in enumerate(record.trace, start=1):
        rec.set_time("tick", sequence=tick)
        _log_bodies(rec, model, data, moving, frame)
        _log_contacts(rec, frame)
        _log_controller(rec, record, tick, frame)
    rec.set_time("tick", sequence=max(len(record.trace), 1))
    rec.log(
        "controller/outcome",
        rr.TextLog(f"{record.outcome} after {record.ticks} ticks {record.reason}".strip()),
    )
    rec.disconnect()


def _blueprint() -> rrb.Blueprint:
    """The default layout: the 3D view beside the residuals' time series and the controller's
    text log."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="scene"),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="residuals/eps_f", name="ε_f (eq. 1)"),
                rrb.TimeSeriesView(origin="residuals/eps_m", name="ε_m (eq. 2)"),
                rrb.TextLogView(origin="controller", name="controller"),
            ),
            column_shares=[3, 2],
        )
    )


def _log_bodies(
    rec: rr.RecordingStream,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    moving: list[int],
    frame: dict,
) -> None:
    """The moving bodies' poses at one tick's ``frame`` (its ``qpos``, through the kinematics)."""
    data.qpos[:] = frame["qpos"]
    mujoco.mj_kinematics(model, data)
    for body in moving:
        rec.log(
            f"world/{model.body(body).name}",
            rr.Transform3D(translation=data.xpos[body], quaternion=_xyzw(data.xquat[body])),
        )


def _log_contacts(rec: rr.RecordingStream, frame: dict) -> None:
    """One tick's contact arrows: the sensed and true normals, the sensed fingertip forces and
    the law's commanded contact velocities."""
    active, touching = frame["sensed_active"], frame["true_touching"]
    arrows = (
        (
            "sensed_normals",
            frame["sensed_positions"][active],
            ARROW_LENGTH * frame["sensed_normals"][active],
            [255, 140, 0],
        ),
        (
            "true_normals",
            frame["true_positions"][touching],
            ARROW_LENGTH * frame["true_normals"][touching],
            [0, 200, 255],
        ),
        (
            "fingertip_forces",
            frame["sensed_positions"][active],
            FORCE_SCALE * frame["sensed_forces"][active],
            [220, 30, 30],
        ),
        (
            "commanded_velocities",
            frame["sensed_positions"][active],
            VELOCITY_SCALE * frame["commanded_velocities"][active],
            [60, 200, 60],
        ),
    )
    for name, origins, vectors, colour in arrows:
        rec.log(
            f"world/contacts/{name}",
            rr.Arrows3D(origins=origins, vectors=vectors, colors=[colour]),
        )


def _log_controller(rec: rr.RecordingStream, record: TrialRecord, tick: int, frame: dict) -> None:
    """One tick's residuals (sensed and true, where finite), the avoidance rows held, and the
    controller's mode where it changed (``tick`` counts from 1)."""
    history = record.history
    for key in ("eps_f", "eps_m"):
        for source in ("sensed", "true"):
            value = history[f"{key}_{source}"][tick - 1]
            if np.isfinite(value):
                rec.log(f"residuals/{key}/{source}", rr.Scalars([value]))
    rec.log("controller/avoidance_rows", rr.Scalars([frame.get("avoidance_rows", 0)]))
    if tick == 1 or frame["mode"] != record.trace[tick - 2]["mode"]:
        rec.log("controller/mode", rr.TextLog(frame["mode"]))
