"""Kajita 2003 ZMP preview control: gains, tracking on the cart-table model, closed loop on a COM-ZMP plant."""

import math

import numpy as np
import pytest

from controller.preview import PreviewControl, preview_window

ZETA = math.sqrt(9.8 / 0.3)  # [1/s], z_c = 0.3 m
DT = 0.001  # [s]
STAND_BEFORE = 2.0  # [s] standing before the first step, longer than the preview so the start is quiet
STEP_PERIOD = 0.8  # [s]
N_STEPS = 5
STEP_FORWARD = 0.12  # [m]
STEP_LATERAL = 0.05  # [m]
STAND_AFTER = 3.0  # [s]


@pytest.fixture(scope="module")
def control() -> PreviewControl:
    return PreviewControl(ZETA, DT)


def walking_reference() -> tuple[np.ndarray, int]:
    """(K, 2) world ZMP reference [m] per tick: stand at the origin, 5 steps alternating +-0.05 m laterally and
    advancing 0.12 m each, then stand centred at x = 0.6 m. Also returns the tick where the final standing begins."""
    k_first = round(STAND_BEFORE / DT)
    k_per_step = round(STEP_PERIOD / DT)
    k_stand = k_first + N_STEPS * k_per_step
    ref = np.zeros((k_stand + round(STAND_AFTER / DT), 2))
    for i in range(N_STEPS):
        ref[k_first + i * k_per_step: k_first + (i + 1) * k_per_step] = [STEP_FORWARD * i, STEP_LATERAL * (-1) ** i]
    ref[k_stand:] = [STEP_FORWARD * N_STEPS, 0.0]
    return ref, k_stand


def away_from_jumps(ref: np.ndarray, margin_ticks: int) -> np.ndarray:
    """(K,) mask of ticks at least margin_ticks from any discontinuity of the reference."""
    jumps = np.flatnonzero(np.any(np.diff(ref, axis=0) != 0.0, axis=1)) + 1
    mask = np.ones(len(ref), dtype=bool)
    for k in jumps:
        mask[max(0, k - margin_ticks): k + margin_ticks] = False
    return mask


# ------------------------------------------------------------------------------------------------------------------
def test_gains_stabilise_the_augmented_system(control):
    """Closed loop of the incremental servo system [e, dX] (Kajita 2003, Sec. III) built here from scratch."""
    dt, c_zmp = DT, -1.0 / ZETA**2
    A = np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    B = np.array([dt**3 / 6, dt * dt / 2, dt])
    C = np.array([1.0, 0.0, c_zmp])
    At = np.block([[np.ones((1, 1)), (C @ A)[None, :]], [np.zeros((3, 1)), A]])
    Bt = np.concatenate([[C @ B], B])[:, None]
    K = np.concatenate([[control.gains["Gi"]], control.gains["Gx"]])[None, :]
    spectral_radius = max(abs(np.linalg.eigvals(At - Bt @ K)))
    assert spectral_radius < 1.0
    assert np.allclose(control.closed_loop, At - Bt @ K, rtol=1e-9, atol=1e-12)


def test_preview_gains_shape_and_decay(control):
    Gp = control.gains["Gp"]
    assert control.horizon == 1600 and Gp.shape == (1600,)
    assert Gp[0] == pytest.approx(-control.gains["Gi"], rel=1e-9)
    assert abs(Gp[-1]) < 1e-3 * abs(Gp[0])
    # A constant reference shift equals a COM shift: Gx[0] + sum Gp -> 0 as the horizon grows (truncation here).
    assert abs(control.gains["Gx"][0] + Gp.sum()) < 5e-4 * control.gains["Gx"][0]  # measured 1.1e-4


def test_preview_window_pads_with_the_last_sample():
    ref = np.arange(10.0).reshape(5, 2)
    window = preview_window(ref, 3, 4)
    assert window.shape == (5, 2)
    assert np.array_equal(window[:2], ref[3:5]) and np.all(window[2:] == ref[-1])
    assert np.shares_memory(preview_window(ref, 0, 4), ref)


def test_axes_share_gains_and_are_independent(control):
    ref, _ = walking_reference()
    window = preview_window(ref, round(STAND_BEFORE / DT) - 300, control.horizon)
    p, v, a = np.array([0.01, -0.02]), np.array([0.1, 0.05]), np.array([0.3, -0.4])
    control.reset(p, v, a, p - a / ZETA**2)
    zmp, acc = control.step(p, v, a, window)
    control.reset(p[::-1], v[::-1], a[::-1], (p - a / ZETA**2)[::-1])
    zmp_swapped, acc_swapped = control.step(p[::-1], v[::-1], a[::-1], window[:, ::-1])
    assert np.allclose(zmp_swapped, zmp[::-1], rtol=0, atol=1e-15)
    assert np.allclose(acc_swapped, acc[::-1], rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------------------------------------------------------
def test_tracking_on_the_exact_cart_table(control):
    """Integrate the jerk chain exactly, the jerk recovered from the returned acceleration."""
    ref, k_stand = walking_reference()
    x, v, a = np.zeros(2), np.zeros(2), np.zeros(2)
    control.reset(x, v, a, x)
    zmp_model = np.zeros_like(ref)  # [m] model ZMP at tick k+1, against ref[k+1]
    com = np.zeros_like(ref)  # [m] COM at tick k+1
    for k in range(len(ref)):
        zmp_desired, acc_desired = control.step(x, v, a, preview_window(ref, k, control.horizon))
        jerk = (acc_desired - a) / DT
        x, v, a = x + v * DT + a * DT**2 / 2 + jerk * DT**3 / 6, v + a * DT + jerk * DT**2 / 2, acc_desired
        zmp_model[k], com[k] = x - a / ZETA**2, x
        assert np.allclose(zmp_model[k], zmp_desired, rtol=0, atol=1e-12)
    error = zmp_model[:-1] - ref[1:]
    final_zmp = ref[-1]
    # measured: 2.2e-14 m at the end, 2.6e-5 m while walking off the jumps, COM 6.5e-7 m from the final ZMP
    assert np.all(abs(error[-1]) < 1e-12)
    assert np.all(abs(error[away_from_jumps(ref[1:], 100)]) < 1e-4)  # also while walking, off the jumps
    assert np.all(abs(com[k_stand + round(2.0 / DT):] - final_zmp) < 5e-6)
    assert np.allclose(control.jerk, jerk, rtol=1e-9, atol=1e-9)


def simulate_point_mass(control, ref, offset_window=None, offset=np.array([0.01, 0.01])):
    """COM-ZMP plant x'' = zeta^2 (x - zmp) integrated exactly over each tick with the ZMP held (cosh/sinh).

    The actual ZMP is the returned desired ZMP, plus `offset` [m] during ticks offset_window = (start, stop).
    The measured acceleration is that of the ZMP applied over the last tick. Returns (K, 2) actual ZMP at tick k
    minus ref[k] [m]."""
    ch, sh = math.cosh(ZETA * DT), math.sinh(ZETA * DT)
    x, v, zmp_actual = np.zeros(2), np.zeros(2), np.zeros(2)
    control.reset(x, v, np.zeros(2), zmp_actual)
    error = np.zeros_like(ref)
    for k in range(len(ref)):
        error[k] = zmp_actual - ref[k]
        zmp_actual, _ = control.step(x, v, ZETA**2 * (x - zmp_actual), preview_window(ref, k, control.horizon))
        if offset_window is not None and offset_window[0] <= k < offset_window[1]:
            zmp_actual = zmp_actual + offset
        x_rel = x - zmp_actual
        x, v = zmp_actual + x_rel * ch + v / ZETA * sh, x_rel * ZETA * sh + v * ch
    return error


def test_closed_loop_point_mass_tracks(control):
    ref, _ = walking_reference()
    error = simulate_point_mass(control, ref)
    assert np.all(abs(error[away_from_jumps(ref, 50)]) < 2e-3)  # measured 5.7e-4 m
    assert np.all(abs(error[-1]) < 1e-9)  # measured 2.5e-11 m


def test_integral_action_rejects_a_zmp_offset(control):
    ref, k_stand = walking_reference()
    k_start = k_stand + round(1.0 / DT)
    k_stop = k_start + round(0.4 / DT)
    error = simulate_point_mass(control, ref, offset_window=(k_start, k_stop))
    assert np.max(abs(error[k_start:k_stop + 1])) > 5e-3  # the disturbance did show up
    assert np.all(abs(error[k_stop + round(1.5 / DT):]) < 5e-6)  # measured 7.3e-7 m (during: 2.6e-2 m)


# ------------------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["p_com_xy", "v_com_xy", "a_com_xy"])
@pytest.mark.parametrize("bad", [math.nan, math.inf])
@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # inf - inf inside the fast path, before the check
def test_non_finite_state_raises_naming_the_argument(control, name, bad):
    state = {"p_com_xy": np.zeros(2), "v_com_xy": np.zeros(2), "a_com_xy": np.zeros(2)}
    control.reset(state["p_com_xy"], state["v_com_xy"], state["a_com_xy"], np.zeros(2))
    state[name] = np.array([0.0, bad])
    with pytest.raises(ValueError, match=name) as raised:
        control.step(**state, zmp_ref_future_xy=np.zeros((control.horizon + 1, 2)))
    assert str(bad) in str(raised.value)
    assert np.all(control.error_sum == 0.0)  # nothing was committed


def test_non_finite_reference_and_bad_shapes_raise(control):
    zeros = np.zeros(2)
    window = np.zeros((control.horizon + 1, 2))
    window[700, 1] = math.nan
    with pytest.raises(ValueError, match=r"zmp_ref_future_xy\[700, 1\].*nan"):
        control.step(zeros, zeros, zeros, window)
    with pytest.raises(ValueError, match="zmp_ref_future_xy"):
        control.step(zeros, zeros, zeros, np.zeros((control.horizon, 2)))
    with pytest.raises(ValueError, match="v_com_xy"):
        control.step(zeros, np.zeros(3), zeros, np.zeros((control.horizon + 1, 2)))
    with pytest.raises(ValueError, match="zmp_xy"):
        control.reset(zeros, zeros, zeros, [math.inf, 0.0])
    with pytest.raises(ValueError, match="dt"):
        PreviewControl(ZETA, math.nan)
