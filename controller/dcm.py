"""DCM tracking, the baseline the foot-guided law is compared against (pure functions, one axis or x-y).

References:
- J. Englsberger, C. Ott, A. Albu-Schaeffer, "Three-dimensional bipedal walking control based on divergent
  component of motion", IEEE T-RO 31(2), 2015 ("Englsberger 2015" below).
- The stabilizer of S. Caron's lipm_walking_controller (HRP-4), which tracks the DCM with the same law.

Model (Englsberger 2015, restricted to the LIPM; the project's design notes, sec. 6):

    xi = x + x'/omega,   omega = sqrt(g / z)                  (DCM = capture point)          [eq. D1]
    xi' = omega (xi - p)                                      (p the ZMP)                     [eq. D2]

Reference for a fixed footstep plan, planned backward from rest at the last ZMP point (Englsberger 2015):

    xi_eos(N) = p_N,   xi_eos(i) = p_(i+1) + (xi_eos(i+1) - p_(i+1)) e^(-omega T)              [eq. D3]
    xi_ref(t) = p_i + (xi_eos(i) - p_i) e^(omega (t - T)),   t in [0, T] from the start of step i  [eq. D4]

The same backward solution of eq. D2 for a ZMP moving linearly from p_a to p_b over tau (a double-support
transfer; eq. D4 is its slope-0 case), with b = (p_b - p_a) / tau:

    p(t)  = p_a + b t,   xi(t) = p(t) + b/omega + (xi(tau) - p_b - b/omega) e^(omega (t - tau))     [eq. D5]

Continuous double support from a given DCM state (Englsberger 2015's continuous double support: a
3rd-order polynomial in the DCM between two DCM positions and velocities), whose ZMP follows from eq. D2:

    xi(s) = h00 xi_0 + h10 tau xi'_0 + h01 xi_1 + h11 tau xi'_1,  s = t / tau (cubic Hermite)    [eq. D6]
    p = xi - xi' / omega                                                                          [eq. D7]

Tracking (Englsberger 2015's DCM tracking control; lipm_walking_controller's DCM feedback):

    p_cmd = p_ref + (1 + k_xi / omega) (xi - xi_ref),   k_xi > 0 [1/s]                            [eq. D8]

With p = p_cmd in eq. D2 and xi_ref' = omega (xi_ref - p_ref), the error e = xi - xi_ref obeys e' = -k_xi e:
k_xi is the DCM error's convergence rate. Nothing here moves a footstep or a step time.
"""

from __future__ import annotations

import math

import numpy as np


def dcm(p_com, v_com, omega: float):
    """xi = x + x'/omega [m] (eq. D1): COM position [m], velocity [m/s], omega [1/s]."""
    return p_com + v_com / omega


def eos_dcm(zmp_points, omega: float, durations) -> np.ndarray:
    """End-of-step DCMs [m] by the backward recursion (eq. D3), the ZMP constant on each step.

    zmp_points: (N+1, d) ZMP references p_0..p_N [m], p_N the final rest point; durations: (N,) or a float,
    T of steps 0..N-1 [s]. Returns (N+1, d): xi_eos(0..N), xi_eos(N) = p_N (at rest there)."""
    p = np.asarray(zmp_points, dtype=float)
    n = len(p) - 1
    T = np.broadcast_to(np.asarray(durations, dtype=float), (n,))
    xi = np.empty_like(p)
    xi[n] = p[n]
    for i in range(n - 1, -1, -1):
        xi[i] = p[i + 1] + (xi[i + 1] - p[i + 1]) * math.exp(-omega * T[i])
    return xi


def step_dcm(p_i, xi_eos_i, omega: float, t: float, T: float):
    """xi_ref(t) [m] during step i with its ZMP at p_i [m], ending at xi_eos_i [m] at t = T [s] (eq. D4)."""
    return p_i + (xi_eos_i - p_i) * math.exp(omega * (t - T))


def ramp_dcm(p_a, p_b, tau: float, xi_end, omega: float, t: float):
    """(xi(t), p(t)) [m] under a ZMP moving linearly from p_a to p_b over tau [s], the DCM reaching xi_end
    at t = tau (eq. D5). tau = 0 is a jump: p_b and xi_end."""
    if tau <= 0.0:
        return xi_end, p_b
    slope = (p_b - p_a) / tau
    lead = slope / omega
    p_t = p_a + slope * t
    return p_t + lead + (xi_end - p_b - lead) * math.exp(omega * (t - tau)), p_t


def ramp_start_dcm(p_a, p_b, tau: float, xi_end, omega: float):
    """DCM [m] at the start of a linear ZMP ramp p_a -> p_b over tau [s] that ends at xi_end (eq. D5, t = 0)."""
    return ramp_dcm(p_a, p_b, tau, xi_end, omega, 0.0)[0]


def hermite_dcm(xi_0, dxi_0, xi_1, dxi_1, tau: float, t: float):
    """(xi(t), xi'(t)) [m, m/s] of the cubic through DCM state (xi_0, dxi_0) at 0 and (xi_1, dxi_1) at tau [s]
    (eq. D6). Outside [0, tau] it is held at the end states."""
    s = min(max(t / tau, 0.0), 1.0)
    s2, s3 = s * s, s * s * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    d00, d10, d01, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
    xi = h00 * xi_0 + h10 * tau * dxi_0 + h01 * xi_1 + h11 * tau * dxi_1
    dxi = (d00 * xi_0 + d01 * xi_1) / tau + d10 * dxi_0 + d11 * dxi_1
    return xi, dxi


def zmp_of_dcm(xi, dxi, omega: float):
    """The ZMP [m] that makes the DCM move at dxi [m/s] from xi [m] (eq. D7, eq. D2 solved for p)."""
    return xi - dxi / omega


def feedback_zmp(p_ref, xi, xi_ref, omega: float, k_xi: float):
    """DCM feedback (eq. D8): commanded ZMP [m] from the reference ZMP [m], measured and reference DCM [m],
    omega [1/s] and the DCM gain k_xi [1/s] (> 0). Not clipped: the support region is the plant's business."""
    return p_ref + (1.0 + k_xi / omega) * (xi - xi_ref)
