"""The inverse-dynamics feed-forward (controller.feedforward) on the real G1 and TALOS models: its contact
wrenches balance the rate of change of the centroidal momentum plus gravity, the double-support split follows
the load shares, and its joint torques are rnea - J^T f.

Everything the feed-forward is checked against is computed another way: the momentum rate by a central
difference of pinocchio's centroidal momentum along the reference (q, v, a), the dynamics by CRBA and the
nonlinear effects (not RNEA), the foot Jacobians by finite differences of the foot placements, the model's
armature set here. The finite differences themselves are checked against pinocchio's analytic derivatives.
"""

import numpy as np
import pinocchio as pin
import pytest

from controller.feedforward import MIN_SHARE, InverseDynamicsFeedForward
from controller.support import Side
from models.robots import load_robot
from models.terrain import Terrain

FOOT_FRAMES = {s: f"{s.value}_foot" for s in Side}
MOMENTUM_STEP = 1e-5  # [s] central difference of the momentum: O(h^2) = 1e-8 relative, rounding 1e-11
JACOBIAN_STEP = 1e-6  # central difference of the foot placement in q (pin.integrate)


class Reference:
    """A robot, its feed-forward and a reference (q, v, a) away from the standing pose, with the quantities the
    checks need computed independently: M a + h by CRBA + nonlinear effects, foot Jacobians by differences."""

    def __init__(self, name: str, seed: int = 1):
        robot = load_robot(name)
        self.robot = robot
        model = robot.placo_robot().model
        self.ff = InverseDynamicsFeedForward(model, FOOT_FRAMES, robot.actuator_v_index, robot.armature)
        self.model = pin.Model(model)
        armature = np.zeros(self.model.nv)
        armature[robot.actuator_v_index] = robot.armature
        self.model.armature = armature
        rng = np.random.default_rng(seed)
        q = robot.standing_placo_q(Terrain("flat"))
        q[robot.actuator_q_index] += rng.uniform(-0.2, 0.2, robot.nu)
        self.q, self.v, self.a = q, 0.5 * rng.normal(size=self.model.nv), 2.0 * rng.normal(size=self.model.nv)
        self.mass = pin.computeTotalMass(self.model)
        self.gravity = self.model.gravity.linear.copy()
        self.frame_id = {s: self.model.getFrameId(f) for s, f in FOOT_FRAMES.items()}

    def generalized_force(self, q, v, a) -> np.ndarray:
        """M(q) a + h(q, v) [N, N m] by CRBA (upper triangle) and the nonlinear effects."""
        data = self.model.createData()
        M = pin.crba(self.model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        return M @ a + pin.nonLinearEffects(self.model, self.model.createData(), q, v)

    def foot_point(self, q, side: Side) -> np.ndarray:
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, q)
        return data.oMf[self.frame_id[side]].translation.copy()

    def foot_jacobian_fd(self, q, side: Side) -> np.ndarray:
        """(6, nv) [linear; angular] velocity of the foot frame, world axes, per unit of each v component."""
        data = self.model.createData()

        def placement(qq):
            pin.framesForwardKinematics(self.model, data, qq)
            return data.oMf[self.frame_id[side]].copy()

        J = np.zeros((6, self.model.nv))
        for i in range(self.model.nv):
            e = np.zeros(self.model.nv)
            e[i] = JACOBIAN_STEP
            plus, minus = placement(pin.integrate(self.model, q, e)), placement(pin.integrate(self.model, q, -e))
            J[:3, i] = (plus.translation - minus.translation) / (2 * JACOBIAN_STEP)
            J[3:, i] = pin.log3(plus.rotation @ minus.rotation.T) / (2 * JACOBIAN_STEP)
        return J

    def centroidal_momentum(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """([linear (kg m/s), angular about the COM (kg m^2/s)], COM [m]), world axes."""
        data = self.model.createData()
        h = pin.computeCentroidalMomentum(self.model, data, q, v)
        return np.concatenate([h.linear, h.angular]), data.com[0].copy()

    def momentum_rate_fd(self) -> np.ndarray:
        """d/dt of the centroidal momentum along q(t) = q (+) (v t + a t^2 / 2), v(t) = v + a t: the tangent of
        that curve is v + a t + O(t^2) (pinocchio's a is the derivative of the local v), so the central
        difference is second-order accurate."""
        h, model, q, v, a = MOMENTUM_STEP, self.model, self.q, self.v, self.a
        plus, _ = self.centroidal_momentum(pin.integrate(model, q, h * v + 0.5 * h * h * a), v + h * a)
        minus, _ = self.centroidal_momentum(pin.integrate(model, q, -h * v + 0.5 * h * h * a), v - h * a)
        return (plus - minus) / (2 * h)

    def total_wrench_about_com(self, wrench: dict) -> np.ndarray:
        """[sum F (N), sum (p - c) x F + M (N m)] of the foot wrenches, about the COM."""
        _, com = self.centroidal_momentum(self.q, self.v)
        total = np.zeros(6)
        for side, w in wrench.items():
            total[:3] += w[:3]
            total[3:] += np.cross(self.foot_point(self.q, side) - com, w[:3]) + w[3:]
        return total


@pytest.fixture(scope="module", params=["g1", "talos"])
def ref(request):
    return Reference(request.param)


SUPPORTS = {"left": {Side.LEFT: 1.0}, "right": {Side.RIGHT: 1.0},
            "double 70/30": {Side.LEFT: 0.7, Side.RIGHT: 0.3}, "double 15/85": {Side.LEFT: 0.15, Side.RIGHT: 0.85}}


# ---- the finite differences the checks rely on --------------------------------------------------------------
def test_the_finite_difference_momentum_rate_is_pinocchios_analytic_one(ref):
    # measured 3.0e-9 (G1) and 1.4e-8 (TALOS) [N] apart: 8e-12 and 1.3e-11 of |dh/dt| + m g
    data = ref.model.createData()
    pin.computeCentroidalMomentumTimeVariation(ref.model, data, ref.q, ref.v, ref.a)
    analytic = np.concatenate([data.dhg.linear, data.dhg.angular])
    fd = ref.momentum_rate_fd()
    assert np.abs(fd - analytic).max() <= 1e-10 * (np.abs(analytic).max() + ref.mass * 9.81)


@pytest.mark.parametrize("side", list(Side))
def test_the_foot_jacobian_the_feed_forward_uses_is_the_derivative_of_the_foot_placement(ref, side):
    # LOCAL_WORLD_ALIGNED: linear velocity of the foot point and angular velocity, world axes (mink-style check)
    data = ref.model.createData()
    pin.computeJointJacobians(ref.model, data, ref.q)
    pin.updateFramePlacements(ref.model, data)
    J = pin.getFrameJacobian(ref.model, data, ref.frame_id[side], pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    assert np.abs(J - ref.foot_jacobian_fd(ref.q, side)).max() <= 1e-9  # measured <= 1.3e-10


# ---- the feed-forward -----------------------------------------------------------------------------------
@pytest.mark.parametrize("support", list(SUPPORTS))
def test_the_contact_wrench_balances_the_momentum_rate_and_gravity(ref, support):
    """sum F_i + m g = dP/dt and sum (p_i - c) x F_i + M_i = dL_c/dt (finite differences): measured residual
    <= 3e-9 N (G1), 1.4e-8 N (TALOS): 8.8e-12 and 1.6e-11 of the contact force (the O(h^2) of the difference)."""
    ff = ref.ff.compute(ref.q, ref.v, ref.a, SUPPORTS[support])
    assert set(ff.wrench) == set(SUPPORTS[support])
    total = ref.total_wrench_about_com(ff.wrench)
    rate = ref.momentum_rate_fd()
    residual = np.concatenate([total[:3] + ref.mass * ref.gravity - rate[:3], total[3:] - rate[3:]])
    assert np.abs(residual).max() <= 1e-10 * np.abs(total[:3]).max()
    assert np.abs(rate).max() > 10.0  # a reference with real accelerations, not a static pose


@pytest.mark.parametrize("support", list(SUPPORTS))
def test_the_joint_torques_are_the_inverse_dynamics_minus_the_contact_wrenches(ref, support):
    """The floating-base dynamics M a + h = S^T tau + sum J_i^T f_i, with M a + h by CRBA and J_i by
    differences: the base rows vanish and the joint rows are tau (measured <= 4.4e-8 N m, |tau| up to 200)."""
    ff = ref.ff.compute(ref.q, ref.v, ref.a, SUPPORTS[support])
    residual = ref.generalized_force(ref.q, ref.v, ref.a)
    for side, f in ff.wrench.items():
        residual -= ref.foot_jacobian_fd(ref.q, side).T @ f
    assert np.abs(residual[:6]).max() <= 3e-7
    assert ff.tau.shape == (ref.robot.nu,)
    assert np.abs(residual[ref.robot.actuator_v_index] - ff.tau).max() <= 3e-7


def test_the_armature_is_in_the_torques(ref):
    # Without the rotor inertia the joint torques would differ by armature * a (the MuJoCo model has it).
    bare = InverseDynamicsFeedForward(ref.robot.placo_robot().model, FOOT_FRAMES, ref.robot.actuator_v_index)
    support = {Side.LEFT: 1.0}
    diff = ref.ff.compute(ref.q, ref.v, ref.a, support).tau - bare.compute(ref.q, ref.v, ref.a, support).tau
    expected = ref.robot.armature * ref.a[ref.robot.actuator_v_index]
    assert np.abs(expected).max() > 0.05
    assert np.abs(diff - expected).max() <= 1e-12  # measured <= 1.6e-14


@pytest.mark.parametrize("left_share", [0.5, 0.7, 0.15, 1.0, 0.0])
def test_the_double_support_split_follows_the_load_shares(ref, left_share):
    """The split is the one minimising sum |f_i|^2 / w_i (w_i the share, floored at MIN_SHARE): equal to the
    pseudo-inverse solution of the base rows in the scaled unknowns f_i / sqrt(w_i) (measured <= 8e-8 N); so
    the foot moments are split exactly in the ratio of the shares, and the vertical forces to within the
    lever-arm term (measured <= 0.0063 of the total)."""
    supports = {Side.LEFT: left_share, Side.RIGHT: 1.0 - left_share}
    ff = ref.ff.compute(ref.q, ref.v, ref.a, supports)
    w = np.array([max(left_share, MIN_SHARE), max(1.0 - left_share, MIN_SHARE)])
    A = np.concatenate([ref.foot_jacobian_fd(ref.q, s)[:, :6].T for s in (Side.LEFT, Side.RIGHT)], axis=1)
    root = np.repeat(np.sqrt(w), 6)
    expected = root * (np.linalg.pinv(A * root) @ ref.generalized_force(ref.q, ref.v, ref.a)[:6])
    f = np.concatenate([ff.wrench[Side.LEFT], ff.wrench[Side.RIGHT]])
    assert np.abs(f - expected).max() <= 3e-7
    m_left, m_right = ff.wrench[Side.LEFT][3:], ff.wrench[Side.RIGHT][3:]
    assert np.abs(m_left / w[0] - m_right / w[1]).max() <= 1e-14 * max(np.abs(m_left).max(), 1.0)
    fz_share = ff.wrench[Side.LEFT][2] / (ff.wrench[Side.LEFT][2] + ff.wrench[Side.RIGHT][2])
    assert fz_share == pytest.approx(w[0] / w.sum(), abs=0.01)


@pytest.mark.parametrize("support", list(SUPPORTS))
def test_the_cop_is_where_the_total_moment_is_vertical(ref, support):
    """The returned multibody ZMP: on the mean foot height, and the total contact wrench has no horizontal
    moment about it (summed here from the foot wrenches; measured <= 4.2e-17 of |F|)."""
    ff = ref.ff.compute(ref.q, ref.v, ref.a, SUPPORTS[support])
    feet = {s: ref.foot_point(ref.q, s) for s in ff.wrench}
    assert ff.cop[2] == pytest.approx(np.mean([p[2] for p in feet.values()]), abs=1e-15)
    F = sum(w[:3] for w in ff.wrench.values())
    M_cop = sum(np.cross(feet[s] - ff.cop, w[:3]) + w[3:] for s, w in ff.wrench.items())
    assert np.abs(M_cop[:2]).max() <= 1e-15 * np.abs(F).max()


def test_gravity_only_holds_the_static_pose_whatever_the_motion(ref):
    static = InverseDynamicsFeedForward(ref.robot.placo_robot().model, FOOT_FRAMES, ref.robot.actuator_v_index,
                                        ref.robot.armature, gravity_only=True)
    support = {Side.LEFT: 0.6, Side.RIGHT: 0.4}
    got = static.compute(ref.q, ref.v, ref.a, support)
    at_rest = ref.ff.compute(ref.q, np.zeros_like(ref.v), np.zeros_like(ref.a), support)
    F = sum(w[:3] for w in got.wrench.values())
    np.testing.assert_allclose(F, -ref.mass * ref.gravity, atol=1e-14 * ref.mass * 9.81)  # measured 2.3e-13 N
    np.testing.assert_allclose(got.tau, at_rest.tau, atol=1e-12)  # measured equal
