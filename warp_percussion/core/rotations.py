"""Quaternion algebra on NumPy arrays, quaternions stored (x, y, z, w) as the recordings and Warp keep them."""

from __future__ import annotations

import numpy as np


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrices of quaternions (x, y, z, w), shape (..., 4) → (..., 3, 3) (normalised first)."""
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton products ``a ⊗ b`` of quaternions (x, y, z, w), shapes broadcast, (..., 4)."""
    ax, ay, az, aw = np.moveaxis(np.asarray(a, float), -1, 0)
    bx, by, bz, bw = np.moveaxis(np.asarray(b, float), -1, 0)
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], -1)


def quat_conjugate(q) -> np.ndarray:
    """Conjugates (inverse rotations of unit quaternions) (x, y, z, w), shape (..., 4)."""
    q = np.array(q, float)
    q[..., :3] *= -1.0
    return q
