"""Captures in memory: marker tracks, rigid-body poses and BVH skeletons, and what their readers share.

Every reader (:mod:`.c3d`, :mod:`.csv`, :mod:`.bvh`) returns tracks sampled uniformly at the
capture rate, in metres, in the world convention (z up, right-handed; see
:func:`~warp_percussion.mocap.cleaning.axes_matrix`), with short gaps filled and the units
sanity-checked. Frame numbers in messages count from 0 at the first frame read;
``frames=(start, stop)`` uses the same numbering (``stop`` excluded). Writers take the same
``units``, ``up_axis`` and ``handedness`` options and invert them; a file appears under its name
only once it is complete (:func:`~warp_percussion.core.files.atomic_write`).
"""

from __future__ import annotations

import difflib
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..core.errors import UserError

__all__ = [
    "Frames",
    "JointAngleCapture",
    "MarkerCapture",
    "RigidBodyCapture",
    "axis_rotation",
    "euler_to_matrix",
    "frame_slice",
    "lookup",
    "matrix_to_euler",
    "nearest_rotation",
    "resolve_rate",
    "to_world",
]

Frames = tuple[int, int | None]


def lookup(source: str, kind: str, name: str, available: Sequence[str]) -> int:
    """Index of ``name`` in ``available``, or a :class:`UserError` listing them with a suggestion."""
    if name in available:
        return list(available).index(name)
    close = difflib.get_close_matches(name, available, n=1, cutoff=0.5)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    listed = ", ".join(map(repr, available[:40])) + (", ..." if len(available) > 40 else "")
    raise UserError(f"{source}: no {kind} {name!r}.{hint} The file has: {listed}")


# --------------------------------------------------------------------------------------------
# Data model


@dataclass(frozen=True)
class MarkerCapture:
    """Marker tracks sampled at a uniform rate.

    Attributes:
        rate: Capture rate [Hz].
        labels: Marker names, length marker_count.
        positions: Marker positions [m], world axes, shape (frame_count, marker_count, 3); NaN only
            where a reader was told not to fill gaps (``max_gap=None``).
        source: Where the capture came from (file path), for messages.
    """

    rate: float
    labels: tuple[str, ...]
    positions: np.ndarray
    source: str = "capture"

    @property
    def frame_count(self) -> int:
        return int(self.positions.shape[0])

    @property
    def time(self) -> np.ndarray:
        """Frame times [s], shape (frame_count,)."""
        return np.arange(self.frame_count) / self.rate

    def marker(self, label: str) -> np.ndarray:
        """Positions of one marker [m], shape (frame_count, 3)."""
        return self.positions[:, lookup(self.source, "marker", label, self.labels)]


@dataclass(frozen=True)
class RigidBodyCapture:
    """Rigid-body poses sampled at a uniform rate.

    Attributes:
        rate: Capture rate [Hz].
        names: Body names, length body_count.
        translation: Origin of each body frame [m], world axes, shape (frame_count, body_count, 3).
        rotation: Body-to-world rotation matrices, shape (frame_count, body_count, 3, 3), of the body
            axes converted like the world's (z up, right-handed).
        source: Where the capture came from (file path), for messages.
        body_axes: The file's body axes in those converted ones, shape (3, 3): a point fixed to a body
            is written in the body frame as the file defines it (Motive's: y up, like its world; see
            :meth:`point`). Identity for z-up, right-handed files.
    """

    rate: float
    names: tuple[str, ...]
    translation: np.ndarray
    rotation: np.ndarray
    source: str = "capture"
    body_axes: np.ndarray = field(default_factory=lambda: np.eye(3))

    @property
    def frame_count(self) -> int:
        return int(self.translation.shape[0])

    def marker(self, body: str) -> np.ndarray:
        """Track of a body's origin [m], shape (frame_count, 3): a marker in a file of rigid bodies."""
        return self.translation[:, lookup(self.source, "rigid body or marker", body, self.names)]

    def point(self, body: str, offset: Sequence[float]) -> np.ndarray:
        """Track of a point fixed to ``body`` (e.g. the stick tip) [m], shape (frame_count, 3).

        Args:
            body: Body name.
            offset: The point in the body frame of the file [m], shape (3,) (for Motive: y up, as the
                body's axes were when it was made from the room's).
        """
        b = lookup(self.source, "rigid body", body, self.names)
        return self.translation[:, b] + self.rotation[:, b] @ (self.body_axes @ np.asarray(offset, dtype=np.float64))


@dataclass(frozen=True)
class JointAngleCapture:
    """A skeleton's joint angles (BVH) sampled at a uniform rate.

    Each joint's local rotation is the product of its channels' rotations in channel order,
    ``R = R_a1(θ1) R_a2(θ2) ...`` (intrinsic), as in BVH. A joint's origin in its parent's frame
    is its OFFSET, or its position channels where it has them: they replace the OFFSET (as Blender
    writes and reads them: its exporter puts position channels on every unconnected bone).

    Attributes:
        rate: Capture rate [Hz].
        joints: Joint names in file order, length joint_count.
        parents: Parent index of each joint (-1 for the root).
        offsets: Joint origin in its parent's frame [m], world axes, shape (joint_count, 3).
        end_sites: End-site offsets [m] by joint name, each shape (3,).
        channels: The rotation channels in column order, as (joint name, axis "X" | "Y" | "Z").
        angles: Channel angles [rad], shape (frame_count, channel_count).
        translations: Position channels [m] by joint name, world axes, each shape (frame_count, 3)
            (an axis without a channel keeps the OFFSET's value).
        source: Where the capture came from (file path), for messages.
    """

    rate: float
    joints: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    channels: tuple[tuple[str, str], ...]
    angles: np.ndarray
    translations: dict[str, np.ndarray] = field(default_factory=dict)
    end_sites: dict[str, np.ndarray] = field(default_factory=dict)
    source: str = "capture"

    @property
    def frame_count(self) -> int:
        return int(self.angles.shape[0])

    def rotation(self, joint: str) -> np.ndarray:
        """Local rotation of ``joint`` relative to its parent, shape (frame_count, 3, 3)."""
        lookup(self.source, "joint", joint, self.joints)
        r = np.broadcast_to(np.eye(3), (self.frame_count, 3, 3))
        for column, (name, axis) in enumerate(self.channels):
            if name == joint:
                r = r @ axis_rotation("XYZ".index(axis), self.angles[:, column])
        return r

    def positions(self) -> MarkerCapture:
        """World positions of every joint and end site (labelled ``"<joint>:end"``), by forward kinematics."""
        frames = self.frame_count
        world_r, world_p, labels, points = [], [], [], []
        for j, (name, parent) in enumerate(zip(self.joints, self.parents)):
            local = self.rotation(name)
            origin = np.broadcast_to(self.translations.get(name, self.offsets[j]), (frames, 3))
            if parent < 0:
                p, r = origin, local
            else:
                p = world_p[parent] + (world_r[parent] @ origin[..., None])[..., 0]
                r = world_r[parent] @ local
            world_r.append(r)
            world_p.append(np.broadcast_to(p, (frames, 3)))
            labels.append(name)
            points.append(world_p[-1])
            if name in self.end_sites:
                labels.append(f"{name}:end")
                points.append(p + r @ self.end_sites[name])
        return MarkerCapture(self.rate, tuple(labels), np.stack(points, axis=1), self.source)


# --------------------------------------------------------------------------------------------
# Rotations


def axis_rotation(axis: int, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices about a coordinate axis (0, 1, 2 = x, y, z), shape angle.shape + (3, 3)."""
    angle = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(angle), np.sin(angle)
    r = np.zeros(angle.shape + (3, 3))
    i, j = (axis + 1) % 3, (axis + 2) % 3
    r[..., axis, axis] = 1.0
    r[..., i, i] = r[..., j, j] = c
    r[..., i, j], r[..., j, i] = -s, s
    return r


def _parse_order(order: str) -> tuple[list[int], bool]:
    """Axis indices of a Tait–Bryan order and whether it is intrinsic (upper case)."""
    if len(order) != 3 or sorted(order.upper()) != ["X", "Y", "Z"] or not (order.isupper() or order.islower()):
        raise UserError(
            f"rotation_order must be a permutation of XYZ, upper case for intrinsic (rotating axes) or "
            f"lower case for extrinsic (fixed axes) rotations, got {order!r}"
        )
    return ["XYZ".index(a) for a in order.upper()], order.isupper()


def euler_to_matrix(angles: np.ndarray, *, order: str = "XYZ") -> np.ndarray:
    """Rotation matrices from Euler angles [rad], shape (..., 3) -> (..., 3, 3).

    ``angles[..., k]`` is the k-th rotation of ``order``: intrinsic ``"XYZ"`` is
    ``Rx(a0) Ry(a1) Rz(a2)``, extrinsic ``"xyz"`` is ``Rz(a2) Ry(a1) Rx(a0)`` (SciPy's convention).
    """
    axes, intrinsic = _parse_order(order)
    angles = np.asarray(angles, dtype=np.float64)
    factors = [axis_rotation(a, angles[..., k]) for k, a in enumerate(axes)]
    first, second, third = factors if intrinsic else factors[::-1]
    return first @ second @ third


def matrix_to_euler(rotation: np.ndarray, *, order: str = "XYZ") -> np.ndarray:
    """Euler angles [rad] of rotation matrices, shape (..., 3, 3) -> (..., 3); inverse of :func:`euler_to_matrix`."""
    axes, intrinsic = _parse_order(order)
    if not intrinsic:
        return matrix_to_euler(rotation, order=order.upper()[::-1])[..., ::-1]
    i, j, k = axes
    sign = 1.0 if (j - i) % 3 == 1 else -1.0  # even (cyclic) or odd permutation
    r = np.asarray(rotation, dtype=np.float64)
    middle = np.arcsin(np.clip(sign * r[..., i, k], -1.0, 1.0))
    first = np.arctan2(-sign * r[..., j, k], r[..., k, k])
    last = np.arctan2(-sign * r[..., i, j], r[..., i, i])
    return np.stack((first, middle, last), axis=-1)


def nearest_rotation(m: np.ndarray) -> np.ndarray:
    """The rotation closest to each 3×3 matrix (polar decomposition), shape (..., 3, 3)."""
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt))
    return u @ (vt * np.stack((np.ones_like(d), np.ones_like(d), d), axis=-1)[..., :, None])


# --------------------------------------------------------------------------------------------
# Shared steps


def frame_slice(frames: Frames | None, count: int, source: str) -> slice:
    """The slice for ``frames=(start, stop)`` of a capture of ``count`` frames."""
    if frames is None:
        return slice(0, count)
    start, stop = frames
    stop = count if stop is None else stop
    if not 0 <= start < stop <= count:
        raise UserError(f"{source}: frames={frames} is not a range within the capture's {count} frames")
    return slice(start, stop)


def resolve_rate(file_rate: float | None, rate: float | None, source: str, where: str) -> float:
    """The capture rate [Hz]: the file's, or ``rate`` where the file has none; they must agree."""
    has_file_rate = file_rate is not None and np.isfinite(file_rate) and file_rate > 0
    if rate is not None and not (np.isfinite(rate) and rate > 0):
        raise UserError(f"{source}: rate must be a positive number of Hz, got {rate}")
    if has_file_rate and rate is not None and abs(rate - file_rate) > 1e-3 * file_rate:
        raise UserError(f"{source}: rate={rate:g} Hz disagrees with the file's {where} of {file_rate:g} Hz")
    if not has_file_rate and rate is None:
        raise UserError(f"{source}: the file gives no capture rate ({where}); pass rate=... in Hz")
    return float(file_rate if has_file_rate else rate)


def to_world(vectors: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Apply the capture-to-world axes matrix to vectors, shape (..., 3)."""
    return vectors @ c.T

