"""Rerun entities of a full-body run (sent inside the recording context of tools.recording.Recording).

- world/robot/<body>/<geom>: the visual meshes of the MuJoCo model, logged once, static, in their body frame;
- world/robot/<body>: the body's world pose, one Transform3D row every `BODY_POSE_DECIMATION` ticks;
- world/contact/{left,right}/cop: the measured centre of pressure of each foot, every tick;
- world/contact/{left,right}/force: the foot's contact force as an arrow from its COP (FORCE_SCALE m/N);
- plots/{x,y}/com_ref and plots/zmp_error: the reference COM and |desired ZMP - measured COP|.
"""

from __future__ import annotations

import mujoco
import numpy as np
import rerun as rr

from controller.support import Side
from tools.recording import COLORS, TIMELINE

FORCE_SCALE = 5e-4  # [m/N] arrow length of a contact force
MESH_COLOR = [180, 180, 190, 255]


class RobotEntities:
    """model: the run's mujoco.MjModel (with its visual meshes); bodies: the plant's BodyPoses (growing)."""

    def __init__(self, model, bodies):
        self.model, self.bodies = model, bodies
        self._logged: set[str] = set()
        self._poses_sent = 0

    def begin(self, rec) -> None:
        self.rec = rec
        self._logged = _meshes(rec, self.model)
        for side in Side:
            base = f"world/contact/{side.value}"
            rec.log(f"{base}/cop", rr.Points3D.from_fields(colors=[COLORS[side.value]], radii=[0.006]), static=True)
            rec.log(f"{base}/force", rr.Arrows3D.from_fields(colors=[COLORS[side.value]], radii=[0.003]), static=True)
        for axis in ("x", "y"):
            rec.log(f"plots/{axis}/com_ref", rr.SeriesLines(names=[f"reference COM {axis}"], colors=[[160, 40, 40]]),
                   static=True)
        rec.log("plots/zmp_error", rr.SeriesLines(names=["|desired ZMP - COP| [m]"], colors=[COLORS["zmp_actual"]]),
               static=True)

    def send(self, trace, a: int, b: int) -> None:
        """Rows [a, b) of the trace, and the body poses recorded since the last call."""
        d, t, rec = trace.data, np.arange(a, b) * trace.dt, self.rec
        for side in Side:
            cop, force = d[f"cop_{side.value}"][a:b], d[f"force_{side.value}"][a:b]
            ok = np.all(np.isfinite(cop), axis=1)
            if not ok.any():
                continue
            index = [rr.TimeColumn(TIMELINE, duration=t[ok])]
            base = f"world/contact/{side.value}"
            rec.send_columns(f"{base}/cop", indexes=index, columns=rr.Points3D.columns(positions=cop[ok]))
            rec.send_columns(f"{base}/force", indexes=index,
                            columns=rr.Arrows3D.columns(origins=cop[ok], vectors=FORCE_SCALE * force[ok]))
        index = [rr.TimeColumn(TIMELINE, duration=t)]
        for axis, i in (("x", 0), ("y", 1)):
            rec.send_columns(f"plots/{axis}/com_ref", indexes=index, columns=rr.Scalars.columns(scalars=d["com_ref"][a:b, i]))
        err = np.linalg.norm(d["zmp_desired"][a:b, :2] - d["zmp_actual"][a:b, :2], axis=1)
        rec.send_columns("plots/zmp_error", indexes=index, columns=rr.Scalars.columns(scalars=err))
        self._send_poses(trace.dt)

    def _send_poses(self, dt: float) -> None:
        bodies, first, rec = self.bodies, self._poses_sent, self.rec
        if len(bodies.ticks) <= first:
            return
        times = rr.TimeColumn(TIMELINE, duration=np.asarray(bodies.ticks[first:]) * dt)
        pos = np.asarray(bodies.pos[first:])  # (rows, nbody, 3)
        quat = np.asarray(bodies.quat_wxyz[first:])[:, :, [1, 2, 3, 0]]  # -> xyzw
        for b, name in enumerate(bodies.names):
            if name in self._logged:
                rec.send_columns(f"world/robot/{name}", indexes=[times],
                                columns=rr.Transform3D.columns(translation=pos[:, b], quaternion=quat[:, b]))
        self._poses_sent = len(bodies.ticks)


def _meshes(rec, model) -> set[str]:
    """Log every visual mesh geom under its body, static; returns the names of the bodies that have one."""
    names = set()
    for g in range(model.ngeom):
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH or model.geom_contype[g] != 0:
            continue
        mesh = model.geom_dataid[g]
        v0, nv = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        f0, nf = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
        body = model.body(model.geom_bodyid[g]).name
        path = f"world/robot/{body}/geom_{g}"
        w, x, y, z = model.geom_quat[g]
        rgba = model.geom_rgba[g]
        color = MESH_COLOR if np.allclose(rgba, [0.5, 0.5, 0.5, 1.0]) else (np.clip(rgba, 0, 1) * 255).astype(np.uint8)
        rec.log(path, rr.Transform3D(translation=model.geom_pos[g], quaternion=[x, y, z, w]), static=True)
        rec.log(path, rr.Mesh3D(vertex_positions=model.mesh_vert[v0:v0 + nv],
                               triangle_indices=model.mesh_face[f0:f0 + nf], albedo_factor=color), static=True)
        names.add(body)
    return names
