"""The LIPM with jerk input, per horizontal axis, over a (possibly non-uniform) sample grid.

State ``c = (x, xd, xdd)`` [m, m/s, m/s^2], input the jerk ``u`` held over each interval
``d_j`` of the grid, ZMP ``z = x - xdd / zeta^2`` (the cart-table relation with
``zeta^2 = g / h``). Over N intervals the samples are affine in the initial state and the
jerks (Herdt et al. 2010, Kajita et al. 2003)::

    X = Pps c + Ppu U,   Xd = Pvs c + Pvu U,   Z = Pzs c + Pzu U
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np


@dataclass(frozen=True)
class Prediction:
    """Prediction matrices of position, velocity, acceleration and ZMP at the N samples."""

    Pps: np.ndarray  # (N, 3)
    Ppu: np.ndarray  # (N, N)
    Pvs: np.ndarray
    Pvu: np.ndarray
    Pas: np.ndarray
    Pau: np.ndarray
    Pzs: np.ndarray
    Pzu: np.ndarray


def transition(d: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discrete dynamics ``c+ = A c + B u`` over an interval ``d`` [s] of constant jerk."""
    A = np.array([[1.0, d, 0.5 * d * d], [0.0, 1.0, d], [0.0, 0.0, 1.0]])
    B = np.array([d * d * d / 6.0, 0.5 * d * d, d])
    return A, B


@lru_cache(maxsize=256)
def prediction(intervals: tuple[float, ...], zeta: float) -> Prediction:
    """Prediction matrices for the grid of ``intervals`` [s] (cached on the grid).

    Args:
        intervals: durations of the N intervals [s].
        zeta: LIPM natural frequency [1/s].
    """
    n = len(intervals)
    S = np.zeros((n, 3, 3))
    U = np.zeros((n, 3, n))
    phi = np.eye(3)
    gamma = np.zeros((3, n))
    for j, d in enumerate(intervals):
        A, B = transition(d)
        phi = A @ phi
        gamma = A @ gamma
        gamma[:, j] += B
        S[j], U[j] = phi, gamma
    inv = 1.0 / (zeta * zeta)
    result = Prediction(
        Pps=S[:, 0, :], Ppu=U[:, 0, :],
        Pvs=S[:, 1, :], Pvu=U[:, 1, :],
        Pas=S[:, 2, :], Pau=U[:, 2, :],
        Pzs=S[:, 0, :] - inv * S[:, 2, :], Pzu=U[:, 0, :] - inv * U[:, 2, :],
    )  # fmt: skip
    for array in (result.Pps, result.Ppu, result.Pvs, result.Pvu, result.Pzs, result.Pzu):
        array.flags.writeable = False
    return result


def advance(c: tuple[float, float, float], u: float, h: float) -> tuple[float, float, float]:
    """State after ``h`` [s] of constant jerk ``u`` (exact)."""
    x, v, a = c
    return (
        x + v * h + 0.5 * a * h * h + u * h * h * h / 6.0,
        v + a * h + 0.5 * u * h * h,
        a + u * h,
    )
