"""ZMP preview control with integral action (Kajita et al. 2003), the classic walking-pattern baseline.

Reference: S. Kajita, F. Kanehiro, K. Kaneko, K. Fujiwara, K. Harada, K. Yokoi, H. Hirukawa, "Biped walking
pattern generation by using preview control of zero-moment point", ICRA 2003 ("Kajita 2003" below). The servo
form with the integral of the ZMP error follows Katayama et al., "Design of an optimal controller for a
discrete-time system subject to previewable demand", Int. J. Control 41(3), 1985, as Kajita 2003 does.

Model (Kajita 2003, Sec. II, the cart-table model, and Sec. III, its jerk-input state space), per horizontal
axis of the world frame, both axes sharing one set of gains:

    state   X = [x, x', x'']         COM position [m], velocity [m/s], acceleration [m/s^2]
    input   u = x'''                 COM jerk [m/s^3], held constant over one period dt [s]
    output  p = x - x'' / zeta^2     ZMP [m], zeta^2 = g / z_c [1/s^2]

    X_{k+1} = A X_k + B u_k,   p_k = C X_k                        (exact zero-order-hold discretization)

Preview law (Kajita 2003, Sec. III, the preview controller with integral action):

    u_k = -Gi * sum_{i<=k} (p_i - pref_i) - Gx X_k - sum_{j=1..N} Gp(j) pref_{k+j}

Gains minimise J = sum_k Qe e_k^2 + dX_k' Qx dX_k + R du_k^2 (Qx = 0) for the incremental system with the state
[e_k, dX_k] (e = p - pref, dX_k = X_k - X_{k-1}, du_k = u_k - u_{k-1}); one discrete algebraic Riccati solve.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg


def cart_table_matrices(zeta: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact discrete cart-table model (Kajita 2003, Sec. III), zero-order hold on the jerk.

    zeta [1/s]: sqrt(g / z_c); dt [s]: period. Returns A (3, 3), B (3,), C (3,) with
    X_{k+1} = A X_k + B u_k [m, m/s, m/s^2] and ZMP p_k = C X_k [m].
    """
    A = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    B = np.array([dt**3 / 6.0, 0.5 * dt * dt, dt])
    C = np.array([1.0, 0.0, -1.0 / zeta**2])
    return A, B, C


def preview_gains(zeta: float, dt: float, horizon: int, q_error: float = 1.0, r_jerk: float = 1e-6) -> dict:
    """Gains of the preview servo (Kajita 2003, Sec. III; Katayama et al. 1985) from one Riccati solve.

    Augmented incremental system, state z_k = [e_k, dX_k] with e_k = p_k - pref_k [m], input du_k [m/s^3]:
        z_{k+1} = At z_k + Bt du_k - I1 dpref_{k+1},  At = [[1, C A], [0, A]],  Bt = [C B; B],  I1 = [1, 0, 0, 0].
    With P the stabilising solution of the DARE and s = R + Bt' P Bt, Ac = At - Bt K the closed loop:
        [Gi, Gx] = K = Bt' P At / s
        Gp(j)    = -Bt' (Ac')^(j-1) P I1 / s,   j = 1..horizon    (so Gp(1) = -Gi)

    Returns {"Gi": float [1/s^3, on the tick sum of errors in m], "Gx": (3,) [1/s^3, 1/s^2, 1/s],
    "Gp": (horizon,) [1/s^3], "closed_loop": (4, 4) Ac, "riccati": (4, 4) P}.
    """
    A, B, C = cart_table_matrices(zeta, dt)
    At = np.zeros((4, 4))
    At[0, 0] = 1.0
    At[0, 1:] = C @ A
    At[1:, 1:] = A
    Bt = np.concatenate([[C @ B], B])[:, None]
    Q = np.diag([q_error, 0.0, 0.0, 0.0])
    P = scipy.linalg.solve_discrete_are(At, Bt, Q, np.array([[r_jerk]]))
    s = r_jerk + float(Bt[:, 0] @ P @ Bt[:, 0])
    K = (Bt.T @ P @ At).ravel() / s
    Ac = At - Bt @ K[None, :]

    Gp = np.empty(horizon)
    back = P[:, 0].copy()  # (Ac')^(j-1) P I1
    for j in range(horizon):
        Gp[j] = -float(Bt[:, 0] @ back) / s
        back = Ac.T @ back
    return {"Gi": float(K[0]), "Gx": K[1:].copy(), "Gp": Gp, "closed_loop": Ac, "riccati": P}


class PreviewControl:
    """Kajita 2003 ZMP preview control for both horizontal axes (world x, y), one step per tick of dt [s].

    The state X (3, 2) holds [position [m], velocity [m/s], acceleration [m/s^2]] of the COM, columns x and y.
    """

    def __init__(self, zeta: float, dt: float, preview_time: float = 1.6, q_error: float = 1.0, r_jerk: float = 1e-6):
        for name, value in (("zeta", zeta), ("dt", dt), ("preview_time", preview_time), ("q_error", q_error),
                            ("r_jerk", r_jerk)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        self.zeta = float(zeta)
        self.dt = float(dt)
        self.horizon = max(1, round(preview_time / dt))
        full = preview_gains(self.zeta, self.dt, self.horizon, q_error, r_jerk)
        self.gains = {"Gi": full["Gi"], "Gx": full["Gx"], "Gp": full["Gp"]}
        self.closed_loop = full["closed_loop"]

        A, B, C = cart_table_matrices(self.zeta, self.dt)
        self._B = B
        # One (6, 3) product per tick: measured ZMP (row 0), Gx X (row 1), ZMP drift C A X (row 2), A X (rows 3:6).
        self._rows = np.vstack([C, full["Gx"], C @ A, A])
        self._zmp_per_jerk = float(C @ B)  # [m per m/s^3]
        self._gi = full["Gi"]
        self._gp_window = np.concatenate([[0.0], full["Gp"]])  # weights on pref_k .. pref_{k+N}; pref_k enters via e
        # NaN/inf inputs are caught by checking the jerk only if every gain is non-zero (so nothing gets masked).
        self._jerk_reveals_bad_input = bool(np.all(full["Gp"] != 0.0) and np.all(full["Gx"] != 0.0) and self._gi != 0.0)
        self._window_shape = (self.horizon + 1, 2)

        self._x_meas = np.zeros((3, 2))
        self._error_sum = np.zeros(2)  # sum_{i<=k} (p_i - pref_i) [m]
        self._jerk = np.zeros(2)
        self._state = np.zeros((3, 2))  # model state after the latest tick
        self._desired_zmp = np.zeros(2)

    # ----------------------------------------------------------------------------------------------------------
    def reset(self, p_com_xy, v_com_xy, a_com_xy, zmp_xy) -> None:
        """Set the model state X to the COM position [m], velocity [m/s], acceleration [m/s^2] (each (2,)), the
        desired ZMP to zmp_xy [m] (2,), the jerk to zero and the error integral to zero."""
        for name, value in (("p_com_xy", p_com_xy), ("v_com_xy", v_com_xy), ("a_com_xy", a_com_xy),
                            ("zmp_xy", zmp_xy)):
            _require_finite(name, value, (2,))
        self._state[0], self._state[1], self._state[2] = p_com_xy, v_com_xy, a_com_xy
        self._x_meas[:] = self._state
        self._desired_zmp[:] = zmp_xy
        self._error_sum[:] = 0.0
        self._jerk[:] = 0.0

    def step(self, p_com_xy, v_com_xy, a_com_xy, zmp_ref_future_xy) -> tuple[np.ndarray, np.ndarray]:
        """One tick. State from measurement (position [m], velocity [m/s], acceleration [m/s^2], each (2,));
        zmp_ref_future_xy: (N+1, 2) ZMP reference at ticks k, k+1, ..., k+N [m] (k = now).
        Returns (desired_zmp_xy (2,), desired_com_acc_xy (2,)): the ZMP of the model state after applying the
        jerk over this tick, and that state's COM acceleration [m/s^2]. Updates the error integral with the
        error of the CURRENT measured ZMP (p = x - a/zeta^2 from the measured state) against zmp_ref_future_xy[0]."""
        x_meas = self._x_meas
        try:
            x_meas[0], x_meas[1], x_meas[2] = p_com_xy, v_com_xy, a_com_xy
        except (ValueError, TypeError):
            self._diagnose(p_com_xy, v_com_xy, a_com_xy, np.zeros(self._window_shape), np.zeros(2))
            raise
        window = np.asarray(zmp_ref_future_xy, dtype=float)
        if window.shape != self._window_shape:
            raise ValueError(f"zmp_ref_future_xy must have shape {self._window_shape}, got {window.shape}")

        rows = self._rows @ x_meas  # (6, 2)
        error_sum = self._error_sum + (rows[0] - window[0])
        jerk = -self._gi * error_sum - rows[1] - self._gp_window @ window
        if not (math.isfinite(jerk[0]) and math.isfinite(jerk[1])) or not self._jerk_reveals_bad_input:
            self._diagnose(p_com_xy, v_com_xy, a_com_xy, window, jerk)

        self._error_sum = error_sum
        self._jerk = jerk
        state = rows[3:]
        state += self._B[:, None] * jerk
        self._state = state
        self._desired_zmp = rows[2] + self._zmp_per_jerk * jerk
        return self._desired_zmp.copy(), state[2].copy()

    # ----------------------------------------------------------------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        """(3, 2) model state after the latest tick (or as reset): rows position [m], velocity [m/s], acc [m/s^2]."""
        return self._state.copy()

    @property
    def jerk(self) -> np.ndarray:
        """(2,) COM jerk u_k [m/s^3] applied over the latest tick."""
        return self._jerk.copy()

    @property
    def error_sum(self) -> np.ndarray:
        """(2,) integral sum_{i<=k} (p_i - pref_i) of the measured ZMP error [m] (one term per tick)."""
        return self._error_sum.copy()

    @property
    def desired_zmp(self) -> np.ndarray:
        """(2,) desired ZMP of the latest tick (or as reset) [m]."""
        return self._desired_zmp.copy()

    def measured_zmp(self, p_com_xy, a_com_xy) -> np.ndarray:
        """(2,) cart-table ZMP p = x - x''/zeta^2 [m] (Kajita 2003, Sec. II) of a COM position [m] and acc [m/s^2]."""
        return np.asarray(p_com_xy, dtype=float) - np.asarray(a_com_xy, dtype=float) / self.zeta**2

    def _diagnose(self, p_com_xy, v_com_xy, a_com_xy, window, jerk) -> None:
        """Raise ValueError naming the first non-finite input; also when the jerk itself is not finite."""
        for name, value in (("p_com_xy", p_com_xy), ("v_com_xy", v_com_xy), ("a_com_xy", a_com_xy)):
            _require_finite(name, value, (2,))
        bad = ~np.isfinite(window)
        if bad.any():
            tick, axis = np.argwhere(bad)[0]
            raise ValueError(f"zmp_ref_future_xy[{tick}, {axis}] is not finite: {window[tick, axis]!r}")
        if not np.all(np.isfinite(jerk)):
            raise ValueError(f"preview jerk is not finite: {jerk!r} (inputs too large?)")


def preview_window(zmp_ref_xy: np.ndarray, k: int, horizon: int) -> np.ndarray:
    """(horizon+1, 2) view of a (K, 2) ZMP reference [m] at ticks k..k+horizon; past the end it repeats the last row
    (then a copy)."""
    end = k + horizon + 1
    if end <= len(zmp_ref_xy):
        return zmp_ref_xy[k:end]
    return zmp_ref_xy[np.minimum(np.arange(k, end), len(zmp_ref_xy) - 1)]


def _require_finite(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} is not finite: {array!r}")
    return array
