"""Quaternion algebra on NumPy arrays by :class:`scipy.spatial.transform.Rotation`, quaternions stored
(x, y, z, w) as the recordings and Warp keep them (SciPy's scalar-last order)."""

from __future__ import annotations

import numpy as np

__all__ = ["quat_conjugate", "quat_multiply", "quat_to_matrix"]


def _rotations(q):
    from scipy.spatial.transform import Rotation

    q = np.asarray(q, float)
    return Rotation.from_quat(q.reshape(-1, 4)), q.shape[:-1]


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrices of quaternions (x, y, z, w), shape (..., 4) → (..., 3, 3) (normalised first)."""
    r, shape = _rotations(q)
    return r.as_matrix().reshape(*shape, 3, 3)


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton products ``a ⊗ b`` of unit quaternions (x, y, z, w), shapes broadcast, (..., 4)."""
    a, b = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float))
    ra, shape = _rotations(a)
    rb, _ = _rotations(b)
    return (ra * rb).as_quat().reshape(*shape, 4)


def quat_conjugate(q) -> np.ndarray:
    """Inverse rotations of unit quaternions (x, y, z, w) (their conjugates), shape (..., 4)."""
    r, shape = _rotations(q)
    return r.inv().as_quat().reshape(*shape, 4)
