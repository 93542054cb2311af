"""The inverse-dynamics feed-forward (controller.feedforward) against the textbook computation and physics."""

import numpy as np
import pinocchio as pin
import pytest

from controller.feedforward import MIN_SHARE, InverseDynamicsFeedForward
from controller.support import Side

SUPPORTS = [{Side.LEFT: 1.0}, {Side.RIGHT: 1.0}, {Side.LEFT: 0.3, Side.RIGHT: 0.7}, {Side.LEFT: 0.0, Side.RIGHT: 1.0}]


@pytest.fixture(scope="module", params=["talos", "g1"])
def feedforward(request):
    from models.robots import load_robot

    robot = load_robot(request.param)
    model = robot.placo_robot().model
    return InverseDynamicsFeedForward(model, {s: f"{s.value}_foot" for s in Side}, robot.actuator_v_index,
                                      robot.armature)


def _states(model, count: int, seed: int = 3):
    rng = np.random.default_rng(seed)
    for i in range(count):
        q = pin.neutral(model)
        q[:3] = rng.uniform(-1.0, 1.0, 3)
        quat = rng.standard_normal(4)
        q[3:7] = quat / np.linalg.norm(quat)
        q[7:] = rng.uniform(-0.5, 0.5, model.nq - 7)
        yield q, rng.standard_normal(model.nv), rng.standard_normal(model.nv), SUPPORTS[i % len(SUPPORTS)]


def _reference(ff, q, v, a, supports):
    """The textbook formula: all frame Jacobians, the contact wrench from the 6 base rows (a 6x6 solve in single
    support, the load-weighted minimum-norm split in double support), tau = rnea - J_c^T f."""
    model, data = ff.model, ff.model.createData()
    tau = pin.rnea(model, data, q, v, a)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    sides = list(supports)
    J = np.vstack([pin.getFrameJacobian(model, data, ff.frame_id[s], pin.LOCAL_WORLD_ALIGNED) for s in sides])
    A = J[:, :6].T
    if len(sides) == 1:
        f = np.linalg.solve(A, tau[:6])
    else:
        w = np.repeat([max(supports[s], MIN_SHARE) for s in sides], 6)
        f = w * (A.T @ np.linalg.solve((A * w) @ A.T, tau[:6]))
    return (tau - J.T @ f)[ff.actuator_v_index], {s: f[6 * i: 6 * i + 6] for i, s in enumerate(sides)}, \
        [data.oMf[ff.frame_id[s]].translation.copy() for s in sides]


def test_torques_and_wrenches_match_the_textbook_formula(feedforward):
    for q, v, a, supports in _states(feedforward.model, 40):
        out = feedforward.compute(q, v, a, supports)
        tau, wrench, points = _reference(feedforward, q, v, a, supports)
        scale = max(1.0, float(np.abs(tau).max()))
        np.testing.assert_allclose(out.tau, tau, rtol=0, atol=1e-9 * scale)
        for s in supports:
            np.testing.assert_allclose(out.wrench[s], wrench[s], rtol=0, atol=1e-9 * max(1.0, np.abs(wrench[s]).max()))
        # COP on the mean sole plane of the supports, from the total wrench about the origin
        F = sum(wrench[s][:3] for s in supports)
        M = sum(wrench[s][3:] + np.cross(p, wrench[s][:3]) for s, p in zip(supports, points))
        h = float(np.mean([p[2] for p in points]))
        if F[2] > 1e-9:
            cop = np.array([(h * F[0] - M[1]) / F[2], (h * F[1] + M[0]) / F[2], h])
            np.testing.assert_allclose(out.cop, cop, rtol=0, atol=1e-9 * max(1.0, np.abs(cop).max()))
        else:
            assert np.isnan(out.cop).all()


def test_contact_wrench_is_the_momentum_rate_minus_gravity(feedforward):
    """Newton-Euler of the whole robot: sum F = dp/dt - m g and sum (M + p x F) = dL_c/dt + c x sum F (the
    rate of the centroidal momentum of the reference motion; the rotor armature is not in it)."""
    model = feedforward.model
    data = model.createData()
    mass = pin.computeTotalMass(model)
    g = model.gravity.linear
    for q, v, a, supports in _states(model, 20, seed=5):
        out = feedforward.compute(q, v, a, supports)
        pin.computeCentroidalMomentumTimeVariation(model, data, q, v, a)
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        c = data.com[0]
        F_expected = data.dhg.linear - mass * g
        M_expected = data.dhg.angular + np.cross(c, F_expected)
        F = sum(out.wrench[s][:3] for s in supports)
        M = sum(out.wrench[s][3:] + np.cross(data.oMf[feedforward.frame_id[s]].translation, out.wrench[s][:3])
                for s in supports)
        np.testing.assert_allclose(F, F_expected, rtol=0, atol=1e-9 * np.abs(F_expected).max())
        np.testing.assert_allclose(M, M_expected, rtol=0, atol=1e-9 * max(np.abs(M_expected).max(), mass))


def test_momentum_rate_by_finite_difference(feedforward):
    """The same balance against a central finite difference of the centroidal momentum along the motion."""
    model = feedforward.model
    data = model.createData()
    mass = pin.computeTotalMass(model)
    q, v, a, supports = next(_states(model, 1, seed=7))
    eps = 1e-5

    def momentum(sign):
        qe = pin.integrate(model, q, sign * eps * v + 0.5 * eps * eps * a)
        ve = v + sign * eps * a
        pin.computeCentroidalMomentum(model, data, qe, ve)
        return data.hg.linear.copy(), data.hg.angular.copy(), data.com[0].copy()

    (p1, L1, c1), (p0, L0, c0) = momentum(1.0), momentum(-1.0)
    c = 0.5 * (c0 + c1)
    F_expected = (p1 - p0) / (2 * eps) - mass * model.gravity.linear
    out = feedforward.compute(q, v, a, supports)
    F = sum(out.wrench[s][:3] for s in supports)
    np.testing.assert_allclose(F, F_expected, rtol=0, atol=1e-5 * np.abs(F_expected).max())
    # angular momentum about the origin: L_O = L_c + c x p; its rate is the total moment about the origin
    LO1, LO0 = L1 + np.cross(c1, p1), L0 + np.cross(c0, p0)
    M_expected = (LO1 - LO0) / (2 * eps) - np.cross(c, mass * model.gravity.linear)
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    M = sum(out.wrench[s][3:] + np.cross(data.oMf[feedforward.frame_id[s]].translation, out.wrench[s][:3])
            for s in supports)
    np.testing.assert_allclose(M, M_expected, rtol=0, atol=1e-5 * max(np.abs(M_expected).max(), mass))
