"""Centre of pressure of a contact wrench (plain numpy)."""

from __future__ import annotations

import numpy as np


def cop_on_plane(c: np.ndarray, F: np.ndarray, M: np.ndarray, h: float) -> np.ndarray:
    """COP [m] on the plane z = h of a wrench: force F [N] and moment M [N m] about the point c [m].

    With r = p - c and (p - c) x F + tau_z e_z = M:  p_x = c_x + ((h - c_z) F_x - M_y) / F_z,
    p_y = c_y + ((h - c_z) F_y + M_x) / F_z. NaN when the wrench does not push on the plane (F_z <= 0).
    """
    if F[2] <= 1e-9:
        return np.full(3, np.nan)
    dz = h - c[2]
    return np.array([c[0] + (dz * F[0] - M[1]) / F[2], c[1] + (dz * F[1] + M[0]) / F[2], h])
