"""Safety limits of the low-level controller: finite inputs, force, torque, velocity and joint limits."""

from __future__ import annotations

import numpy as np


def is_finite(values: np.ndarray) -> bool:
    """Whether every entry is a finite number (no NaN, no ±inf)."""
    return bool(np.isfinite(values).all())


def clamp_norm(vector: np.ndarray, limit: float) -> np.ndarray:
    """``vector`` scaled down so that its Euclidean norm is at most ``limit``."""
    norm = float(np.linalg.norm(vector))
    return vector * (limit / norm) if norm > limit else vector


def clamp_symmetric(values: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Each entry clipped to [−limit, limit]."""
    return values.clip(-limits, limits)


def scale_to_limits(velocities: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Joint velocities [rad/s] scaled uniformly (direction kept) so none exceeds its limit."""
    ratio = float(np.max(np.abs(velocities) / limits))
    return velocities / ratio if ratio > 1.0 else velocities


def velocity_limit_torques(
    velocities: np.ndarray, limits: np.ndarray, mass_matrix: np.ndarray, rate: float
) -> np.ndarray:
    """Braking torque [N·m] on joints faster than their limit [rad/s]: −M k (q̇ − clip(q̇))."""
    excess = velocities - velocities.clip(-limits, limits)
    return -mass_matrix @ (rate * excess)


def joint_limit_torques(
    positions: np.ndarray, lower: np.ndarray, upper: np.ndarray, margin: float, stiffness: float
) -> np.ndarray:
    """Spring torque [N·m] pushing joints out of the ``margin`` [rad] band inside their limits."""
    below = np.maximum(lower + margin - positions, 0.0)
    above = np.maximum(positions - (upper - margin), 0.0)
    return stiffness * (below - above)


def joint_limit_velocities(
    velocities: np.ndarray, positions: np.ndarray, lower: np.ndarray, upper: np.ndarray, margin: float
) -> np.ndarray:
    """Joint velocities [rad/s] with motion further into the ``margin`` band at a limit removed."""
    out = velocities.copy()
    out[(positions <= lower + margin) & (out < 0.0)] = 0.0
    out[(positions >= upper - margin) & (out > 0.0)] = 0.0
    return out
