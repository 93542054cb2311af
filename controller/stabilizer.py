"""The stabilizer between the law's desired ZMP and the joints' position targets (plain numpy; pinocchio once).

A position-controlled leg does not put its centre of pressure where the whole-body reference's wrench says: its
PD follows the IK's open-loop posture, and with both feet down the legs share the weight as their stiffness
dictates. Two feedbacks close those loops, as lipm_walking_controller's stabilizer does:

- `distribute_zmp`: in double support the desired ZMP is split between the feet (Kajita et al. 2010, "Biped
  walking stabilization based on linear inverted pendulum tracking", sec. III-B): each foot's COP is its sole's
  point closest to the ZMP, and the load share puts their weighted mean nearest it.
- `cop_feedback_torque`: each foot on the ground gets the ankle torque that moves its measured COP toward its
  desired one (the torque about the ankle is what sets the COP of a flat foot: tau_x = -F_z dy, tau_y = F_z dx).
- `force_difference_step`: foot force difference control. The feet's vertical targets move apart by dz,
  dz' = A (df_desired - df_measured) - dz / T_leak with df = f_left - f_right, until the measured normal forces
  share the weight as the split says.

Frames: world, z up; a foot's "level frame" is the world turned by its heading.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def sole_point(T_world_foot: np.ndarray, half_size: tuple[float, float], p_xy) -> tuple[float, float]:
    """(x, y) [m] the point of the rectangular sole of half length and width half_size [m], centred on the foot
    frame T_world_foot (4, 4) (level, heading from its x axis), closest to the point p_xy (2,) [m]."""
    (c, _, _, ox), (s, _, _, oy) = T_world_foot[:2].tolist()  # plain floats: cheaper than numpy scalars
    dx, dy = float(p_xy[0]) - ox, float(p_xy[1]) - oy
    xf = min(max(c * dx + s * dy, -half_size[0]), half_size[0])
    yf = min(max(-s * dx + c * dy, -half_size[1]), half_size[1])
    return ox + c * xf - s * yf, oy + s * xf + c * yf


def distribute_zmp(zmp_xy, T_world_left: np.ndarray, T_world_right: np.ndarray, half_size: tuple[float, float]
                   ) -> tuple[float, tuple[float, float], tuple[float, float]]:
    """Double-support distribution of the desired ZMP (2,) [m] (Kajita et al. 2010): (r, c_left, c_right), each
    foot's desired COP c [m] its sole's point closest to the ZMP and the right foot's load share r in [0, 1] the
    one whose (1 - r) c_left + r c_right lies nearest the ZMP (r = 0 when the ZMP is in the left sole)."""
    cl = sole_point(T_world_left, half_size, zmp_xy)
    cr = sole_point(T_world_right, half_size, zmp_xy)
    dx, dy = cr[0] - cl[0], cr[1] - cl[1]
    d2 = dx * dx + dy * dy
    r = 0.5 if d2 < 1e-12 else ((float(zmp_xy[0]) - cl[0]) * dx + (float(zmp_xy[1]) - cl[1]) * dy) / d2
    return min(max(r, 0.0), 1.0), cl, cr


def cop_feedback_torque(T_world_foot: np.ndarray, cop_desired_xy, cop_measured, load: float, gain: float
                        ) -> tuple[float, float]:
    """(tau_x, tau_y) [N m] in the foot's level frame: gain [-] times the ankle torque that moves a flat foot's COP
    from cop_measured (2+,) [m] to cop_desired_xy (2,) [m] under the normal force load [N]."""
    c, s = T_world_foot[0, 0].item(), T_world_foot[1, 0].item()
    ex = float(cop_desired_xy[0]) - float(cop_measured[0])
    ey = float(cop_desired_xy[1]) - float(cop_measured[1])
    ex, ey = c * ex + s * ey, -s * ex + c * ey  # desired - measured, level frame
    k = gain * load
    return -k * ey, k * ex


def force_difference_step(dz: float, df_desired: float, df_measured: float, gain: float, leak_time: float,
                          dt: float) -> float:
    """dz [m] one tick dt [s] on: dz' = gain [m/(N s)] (df_desired - df_measured) [N] - dz / leak_time [s]."""
    return dz + dt * (gain * (df_desired - df_measured) - dz / leak_time)


def ankle_torque_map(model, q0: np.ndarray, foot_frame: str, q_index: np.ndarray, actuators: np.ndarray
                     ) -> np.ndarray:
    """(n, 2) map from a torque (x, y) [N m] on the foot, in its frame, to the joint torques [N m] of its ankle
    actuators (indices into the actuator order; q_index: actuator -> configuration index): the least-squares
    inverse of the joints' axes, found by finite differences of the foot frame's orientation at q0."""
    if len(actuators) == 0:
        return np.zeros((0, 2))
    data = model.createData()
    fid = model.getFrameId(foot_frame)
    pin.framesForwardKinematics(model, data, q0)
    R0 = data.oMf[fid].rotation.copy()
    h = 1e-6
    axes = []
    for i in actuators:
        q = np.array(q0, dtype=float)
        q[q_index[i]] += h
        pin.framesForwardKinematics(model, data, q)
        axes.append(R0.T @ pin.log3(data.oMf[fid].rotation @ R0.T) / h)
    return np.linalg.pinv(np.array(axes).T[:2])  # torque on the foot per unit joint torque: its axis
