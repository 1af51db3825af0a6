"""Radau IIA collocation tableau (the stage equations of the transcription)."""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["radau_tableau"]


def radau_tableau(degree: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Butcher tableau (A, b, c) of the ``degree``-stage Radau IIA method.

    The nodes c are CasADi's Radau collocation points (c_s = 1: stiffly accurate);
    A_ij = integral from 0 to c_i of the j-th Lagrange polynomial on the nodes, and
    b = the last row of A. Order 2 degree - 1, L-stable.
    """
    c = np.array(ca.collocation_points(degree, "radau"), float)
    A = np.zeros((degree, degree))
    for j in range(degree):
        others = np.delete(c, j)
        poly = np.poly1d(np.poly(others)) / np.prod(c[j] - others)
        integ = np.polyint(poly)
        A[:, j] = integ(c) - integ(0.0)
    return A, A[-1].copy(), c
