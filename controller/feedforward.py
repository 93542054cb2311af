"""Joint-torque feed-forward of a whole-body reference motion (pinocchio; plain numpy otherwise).

Inverse dynamics of the reference (q, v, a) on the floating-base model:

    M(q) a + h(q, v) = S^T tau + sum_i J_i(q)^T f_i

The six floating-base rows have no actuator, so they fix the contact wrenches f_i (force [N] and moment [N m]
at each support foot point, world axes): one foot, 6 equations for 6 unknowns; two feet, the minimum-norm
split weighted by each foot's load share. The joint rows then give tau = rnea(q, v, a) - J_c^T f.

The COP of those wrenches is the reference motion's multibody ZMP: what the real robot's centre of pressure
will be if it follows the reference exactly (`controller.wbc` uses it to compensate the pendulum model).
`gravity_only` keeps v = a = 0 (static gravity compensation with the same contact split).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from controller.support import Side
from controller.wrench import cop_on_plane

MIN_SHARE = 0.02  # [-] floor of a support foot's load share in the double-support split


@dataclass
class FeedForward:
    tau: np.ndarray  # (nu,) [N m] joint torques, actuator order
    wrench: dict  # Side -> (6,) [F (N), M (N m) about the foot point], world axes
    cop: np.ndarray  # (3,) [m] multibody ZMP of the reference (COP of the contact wrenches)


class InverseDynamicsFeedForward:
    """tau_ff of the reference motion. model: pinocchio Model (free flyer, placo's joint order); foot_frames:
    Side -> frame name; actuator_v_index: the v index of each actuator's joint; armature (nu,) [kg m^2]: rotor
    inertia added on those joints (MuJoCo's `dof_armature`)."""

    def __init__(self, model: pin.Model, foot_frames: dict, actuator_v_index: np.ndarray,
                 armature: np.ndarray | None = None, gravity_only: bool = False):
        self.model = pin.Model(model)
        if armature is not None:
            arm = np.array(self.model.armature)
            arm[np.asarray(actuator_v_index)] = armature
            self.model.armature = arm
        self.data = self.model.createData()
        self.frame_id = {s: self.model.getFrameId(name) for s, name in foot_frames.items()}
        self.actuator_v_index = np.asarray(actuator_v_index)
        self.gravity_only = gravity_only
        self._zero = np.zeros(self.model.nv)

    def compute(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, supports: dict) -> FeedForward:
        """q, v, a: reference configuration, velocity [local], acceleration; supports: Side -> load share [-]
        of the feet on the ground (one or two entries)."""
        model, data = self.model, self.data
        if self.gravity_only:
            v = a = self._zero
        tau = pin.rnea(model, data, q, v, a)
        pin.computeJointJacobians(model, data, q)  # forward kinematics too (rnea does not fill data.oMi)
        if len(supports) == 1:
            (side,) = supports
            fid = self.frame_id[side]
            p = pin.updateFramePlacement(model, data, fid).translation
            f = self._single_support_wrench(tau[:6], p)
            tau -= pin.getFrameJacobian(model, data, fid, _LWA).T @ f
            wrench = {side: f}
            # COP of the wrench: force F = f[:3], moment about the origin M = f[3:] + p x F, on the plane z = p_z
            fx, fy, fz, mx, my, _ = f.tolist()
            px, py, pz = p.tolist()
            Mx = mx + (py * fz - pz * fy)
            My = my + (pz * fx - px * fz)
            cop = _cop(fx, fy, fz, Mx, My, pz)
        else:
            left, right = self.frame_id[Side.LEFT], self.frame_id[Side.RIGHT]
            p_left = pin.updateFramePlacement(model, data, left).translation
            p_right = pin.updateFramePlacement(model, data, right).translation
            J_left = pin.getFrameJacobian(model, data, left, _LWA)
            J_right = pin.getFrameJacobian(model, data, right, _LWA)
            A = np.concatenate([J_left[:, :6].T, J_right[:, :6].T], axis=1)  # (6, 12): base rows of J_c^T
            w = np.repeat([max(supports[Side.LEFT], MIN_SHARE), max(supports[Side.RIGHT], MIN_SHARE)], 6)
            f = w * (A.T @ np.linalg.solve((A * w) @ A.T, tau[:6]))
            tau -= J_left.T @ f[:6]
            tau -= J_right.T @ f[6:]
            wrench = {Side.LEFT: f[:6], Side.RIGHT: f[6:]}
            fx, fy, fz, mx, my, _, gx, gy, gz, nx, ny, _ = f.tolist()
            px, py, pz = p_left.tolist()
            rx, ry, rz = p_right.tolist()
            Mx = mx + (py * fz - pz * fy) + nx + (ry * gz - rz * gy)
            My = my + (pz * fx - px * fz) + ny + (rz * gx - rx * gz)
            cop = _cop(fx + gx, fy + gy, fz + gz, Mx, My, 0.5 * (pz + rz))
        return FeedForward(tau[self.actuator_v_index], wrench, cop)

    def _single_support_wrench(self, tau_base: np.ndarray, p_foot: np.ndarray) -> np.ndarray:
        """The foot wrench [F, M about p_foot] (world axes) whose floating-base generalized force is tau_base.

        For the free flyer (base velocity in the base frame) J_base^T [F; M] = [R^T F; R^T (r x F + M)],
        r = p_foot - p_base, R = R_world_base: so F = R tau[:3], M = R tau[3:] - r x F (no 6x6 solve)."""
        base = self.data.oMi[1]
        R = base.rotation
        F = R @ tau_base[:3]
        M = R @ tau_base[3:]
        rx, ry, rz = (p_foot - base.translation).tolist()
        fx, fy, fz = F.tolist()
        mx, my, mz = M.tolist()
        return np.array([fx, fy, fz, mx - (ry * fz - rz * fy), my - (rz * fx - rx * fz), mz - (rx * fy - ry * fx)])


_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _cop(Fx: float, Fy: float, Fz: float, Mx: float, My: float, h: float) -> np.ndarray:
    """`cop_on_plane` about the origin, on plain floats: (3,) [m], NaN when Fz <= 0."""
    if Fz <= 1e-9:
        return np.full(3, np.nan)
    return np.array([(h * Fx - My) / Fz, (h * Fy + Mx) / Fz, h])
