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
        pin.updateFramePlacements(model, data)
        sides = list(supports)
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        J = [pin.getFrameJacobian(model, data, self.frame_id[s], lwa) for s in sides]
        if len(sides) == 1:
            f = self._single_support_wrench(tau[:6], data.oMf[self.frame_id[sides[0]]].translation)
            tau_joints = tau - J[0].T @ f
        else:
            A = np.concatenate([J[0][:, :6].T, J[1][:, :6].T], axis=1)  # (6, 12): base rows of J_c^T
            w = np.repeat([max(supports[s], MIN_SHARE) for s in sides], 6)
            f = w * (A.T @ np.linalg.solve((A * w) @ A.T, tau[:6]))
            tau_joints = tau - J[0].T @ f[:6] - J[1].T @ f[6:]
        wrench, F, M, h = {}, np.zeros(3), np.zeros(3), 0.0
        for i, s in enumerate(sides):
            fi = f[6 * i: 6 * i + 6]
            p = data.oMf[self.frame_id[s]].translation
            wrench[s] = fi
            F += fi[:3]
            M += fi[3:]
            M[0] += p[1] * fi[2] - p[2] * fi[1]  # p x F
            M[1] += p[2] * fi[0] - p[0] * fi[2]
            M[2] += p[0] * fi[1] - p[1] * fi[0]
            h += p[2]
        cop = cop_on_plane(np.zeros(3), F, M, h / len(sides))
        return FeedForward(tau_joints[self.actuator_v_index], wrench, cop)

    def _single_support_wrench(self, tau_base: np.ndarray, p_foot: np.ndarray) -> np.ndarray:
        """The foot wrench [F, M about p_foot] (world axes) whose floating-base generalized force is tau_base.

        For the free flyer (base velocity in the base frame) J_base^T [F; M] = [R^T F; R^T (r x F + M)],
        r = p_foot - p_base, R = R_world_base: so F = R tau[:3], M = R tau[3:] - r x F (no 6x6 solve)."""
        base = self.data.oMi[1]
        R = base.rotation
        F = R @ tau_base[:3]
        r = p_foot - base.translation
        M = R @ tau_base[3:] - np.array([r[1] * F[2] - r[2] * F[1], r[2] * F[0] - r[0] * F[2],
                                         r[0] * F[1] - r[1] * F[0]])
        return np.concatenate([F, M])
