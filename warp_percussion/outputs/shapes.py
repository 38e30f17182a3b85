"""Display geometry of a run: the arm's segments, the sticks and the drum as simple solids, and the
resampling of recorded frames to a playback rate. Shared by the USD export and the renders.

Every shape is given in the frame of the body that carries it (body ``i`` is the child of joint
``i``; its long axis is the local −z), so a frame's body pose (``body_pos``, ``body_rot``) places it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..core.errors import UserError
from ..core.rotations import quat_to_matrix

__all__ = [
    "ARM_SEGMENT_NAMES",
    "COLORS",
    "HAND_NAMES",
    "HEAD_THICKNESS",
    "MARKER_RADIUS_AT_100N",
    "Playback",
    "SHELL_RADIUS_SCALE",
    "Shape",
    "body_matrices",
    "character_shapes",
    "drum_pose",
    "marker_radius",
    "plate_poses",
    "playback",
    "playback_at",
    "rim_mesh",
    "rotation_to_axis",
    "solid_mesh",
    "strike_frames",
    "take_motion",
    "take_strike_table",
    "torus_mesh",
]

ARM_SEGMENT_NAMES = {"shoulder_rotation": "UpperArm", "forearm_rotation": "Forearm", "wrist_deviation": "Hand"}
"""Display names of the bodies that carry a limb segment (the others are massless links)."""

HAND_NAMES = ("Right", "Left")
"""Stick hand index → name."""


@dataclass(frozen=True)
class Shape:
    """A solid in its body's frame.

    Attributes:
        name: Display name (a valid USD identifier).
        body: Index of the body that carries it.
        kind: ``"capsule"``, ``"cylinder"`` or ``"sphere"``.
        center: Centre in the body frame [m], shape (3,).
        axis: Unit axis in the body frame, shape (3,) (ignored for spheres).
        length: Length of the cylindrical part [m] (0 for spheres); a capsule adds its caps.
        radius: Radius [m].
        role: ``"arm"``, ``"stick"`` or ``"tip"`` (what colour it gets).
        hand: Stick hand for ``"stick"`` / ``"tip"`` shapes, else -1.
    """

    name: str
    body: int
    kind: str
    center: np.ndarray
    axis: np.ndarray
    length: float
    radius: float
    role: str
    hand: int = -1


def character_shapes(character) -> list[Shape]:
    """The limb segments (capsules), stick shafts (cylinders) and stick tips (spheres) of a character."""
    shapes = []
    stick_bodies = {s.body for s in character.sticks}
    for i, joint in enumerate(character.joints):
        if joint.length > 0 and joint.radius > 0 and i not in stick_bodies:
            name = ARM_SEGMENT_NAMES.get(joint.name, joint.name.title().replace("_", ""))
            shapes.append(Shape(name, i, "capsule", np.array([0.0, 0.0, -0.5 * joint.length]),
                                np.array([0.0, 0.0, 1.0]), joint.length, joint.radius, "arm"))
    for h, stick in enumerate(character.sticks):
        tip, butt = np.asarray(stick.tip, float), np.asarray(stick.butt, float)
        shaft = tip - butt
        length = float(np.linalg.norm(shaft))
        side = HAND_NAMES[stick.hand] if stick.hand < len(HAND_NAMES) else f"Hand{stick.hand}"
        shapes.append(Shape(f"{side}Stick", stick.body, "cylinder", 0.5 * (tip + butt), shaft / length, length,
                            stick.radius, "stick", h))
        shapes.append(Shape(f"{side}Tip", stick.body, "sphere", tip, np.array([0.0, 0.0, 1.0]), 0.0,
                            stick.tip_radius, "tip", h))
    return shapes


def rotation_to_axis(axis) -> np.ndarray:
    """Unit quaternion (x, y, z, w) turning +z onto ``axis``, shape (4,)."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, a))
    if c < -1.0 + 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    v = np.cross(z, a)
    q = np.array([v[0], v[1], v[2], 1.0 + c])
    return q / np.linalg.norm(q)


@dataclass(frozen=True)
class Playback:
    """Recorded frames resampled to a playback rate: frame ``k`` is at ``k / fps`` seconds and
    blends recorded frames ``lower[k]`` and ``lower[k] + 1`` with weight ``weight[k]`` on the latter.

    Positions are interpolated linearly and rotations by normalised linear interpolation of the
    quaternions, so where ``fps`` divides the recording rate every playback frame is exactly a
    recorded frame (``weight`` 0). Forces use the same linear blend.

    Attributes:
        fps: Playback rate [Hz].
        time: Playback frame times [s], shape (frame_count,).
        lower: Recorded frame at or before each playback frame, shape (frame_count,).
        weight: Blend weight of the next recorded frame, shape (frame_count,).
    """

    fps: float
    time: np.ndarray
    lower: np.ndarray
    weight: np.ndarray

    @property
    def frame_count(self) -> int:
        return int(self.time.shape[0])

    def positions(self, values: np.ndarray, axis: int = 1) -> np.ndarray:
        """Linear blend of recorded ``values`` along the frame ``axis``."""
        values = np.moveaxis(np.asarray(values, float), axis, 0)
        upper = np.minimum(self.lower + 1, values.shape[0] - 1)
        w = self.weight.reshape((-1,) + (1,) * (values.ndim - 1))
        return np.moveaxis((1.0 - w) * values[self.lower] + w * values[upper], 0, axis)

    def rotations(self, quats: np.ndarray, axis: int = 1) -> np.ndarray:
        """Normalised linear blend of recorded unit quaternions (x, y, z, w) along ``axis``."""
        quats = np.moveaxis(np.asarray(quats, float), axis, 0)
        upper = np.minimum(self.lower + 1, quats.shape[0] - 1)
        a, b = quats[self.lower], quats[upper]
        b = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -b, b)  # the shorter way round
        w = self.weight.reshape((-1,) + (1,) * (quats.ndim - 1))
        q = (1.0 - w) * a + w * b
        return np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), 0, axis)


def playback(time: np.ndarray, *, fps: float | None = None) -> Playback:
    """Resample a recording with frame times ``time`` [s] (uniform) to ``fps`` [Hz] from its start
    (default: the recording rate, i.e. every recorded frame)."""
    time = np.asarray(time, float)
    if time.shape[0] < 2:
        raise UserError(f"a run with {time.shape[0]} recorded frame(s) cannot be played back; need at least 2")
    rate = (time.shape[0] - 1) / (time[-1] - time[0])
    fps = float(rate if fps is None else fps)
    if not np.isfinite(fps) or fps <= 0:
        raise UserError(f"--fps must be a positive number, got {fps!r}")
    count = int(np.floor((time[-1] - time[0]) * fps + 1e-6)) + 1
    return playback_at(time, time[0] + np.arange(count) / fps, fps=fps)


def playback_at(time: np.ndarray, at, *, fps: float = 0.0) -> Playback:
    """A :class:`Playback` of the recording with frame times ``time`` [s] at the instants ``at`` [s]
    (clamped to the recording); ``fps`` is recorded as given."""
    time = np.asarray(time, float)
    at = np.atleast_1d(np.asarray(at, float))
    rate = (time.shape[0] - 1) / (time[-1] - time[0])
    position = np.clip((at - time[0]) * rate, 0.0, time.shape[0] - 1)
    lower = np.minimum(np.floor(position + 1e-9).astype(int), time.shape[0] - 1)
    weight = np.clip(position - lower, 0.0, 1.0)
    weight[weight < 1e-9] = 0.0
    return Playback(fps=fps, time=at, lower=lower, weight=weight)


def body_matrices(body_pos: np.ndarray, body_rot: np.ndarray) -> np.ndarray:
    """4×4 poses ``[[R, p], [0, 1]]`` (column-vector convention) from positions (..., 3) and
    quaternions (..., 4), shape (..., 4, 4)."""
    out = np.zeros(body_pos.shape[:-1] + (4, 4))
    out[..., :3, :3] = quat_to_matrix(body_rot)
    out[..., :3, 3] = body_pos
    out[..., 3, 3] = 1.0
    return out


def torus_mesh(major: float, minor: float, *, segments: int = 48, sides: int = 8):
    """A torus about the z axis: points (segments·sides, 3) [m] and quad indices (segments·sides, 4)."""
    u = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    v = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    ring = major + minor * np.cos(vv)
    points = np.stack([ring * np.cos(uu), ring * np.sin(uu), minor * np.sin(vv)], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(segments), np.arange(sides), indexing="ij")
    a = i * sides + j
    b = ((i + 1) % segments) * sides + j
    c = ((i + 1) % segments) * sides + (j + 1) % sides
    d = i * sides + (j + 1) % sides
    return points, np.stack([a, b, c, d], -1).reshape(-1, 4)


@functools.lru_cache(maxsize=256)
def solid_mesh(kind: str, radius: float, *, length: float = 0.0, segments: int = 24, rings: int = 12):
    """A closed mesh of a solid of revolution about the z axis, centred on the origin (for tools
    that need meshes, e.g. to carry materials): ``"sphere"`` of ``radius``, ``"cylinder"`` of
    ``radius`` and height ``length`` (flat caps), or ``"capsule"`` (a cylinder of height ``length``
    with hemispherical caps). Returns points (P, 3) [m], face vertex counts (F,) (3 at the poles,
    else 4) and face vertex indices (sum of counts,), read-only (cached: a batch repeats its solids)."""
    if kind == "cylinder":
        ring_radius = np.array([0.0, radius, radius, 0.0])
        ring_z = np.array([-0.5, -0.5, 0.5, 0.5]) * length
    else:
        angle = np.linspace(0.0, np.pi, rings + 1)
        ring_radius = radius * np.sin(angle)
        ring_z = -radius * np.cos(angle)
        if kind == "capsule":
            ring_radius = np.concatenate([ring_radius[: rings // 2 + 1], ring_radius[rings // 2:]])
            ring_z = np.concatenate([ring_z[: rings // 2 + 1] - 0.5 * length, ring_z[rings // 2:] + 0.5 * length])
        ring_radius[[0, -1]] = 0.0
    u = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    inner = np.stack([np.outer(ring_radius[1:-1], np.cos(u)), np.outer(ring_radius[1:-1], np.sin(u)),
                      np.repeat(ring_z[1:-1, None], segments, 1)], -1).reshape(-1, 3)
    points = np.concatenate([[[0.0, 0.0, ring_z[0]]], inner, [[0.0, 0.0, ring_z[-1]]]])
    top = len(points) - 1

    def ring(i, j):
        """Index of vertex ``j`` (mod segments) of inner ring ``i``."""
        return 1 + i * segments + j % segments

    j = np.arange(segments)
    faces = [np.stack([np.zeros(segments, int), ring(0, j + 1), ring(0, j)], -1)]
    faces += [np.stack([ring(i, j), ring(i, j + 1), ring(i + 1, j + 1), ring(i + 1, j)], -1)
              for i in range(len(ring_z) - 3)]
    faces.append(np.stack([ring(len(ring_z) - 3, j), ring(len(ring_z) - 3, j + 1), np.full(segments, top)], -1))
    counts = np.concatenate([np.full(len(f), f.shape[1]) for f in faces])
    arrays = points, counts, np.concatenate([f.ravel() for f in faces])
    for array in arrays:
        array.setflags(write=False)
    return arrays


HEAD_THICKNESS = 0.002
"""Thickness [m] of the drawn head disk (just below the head plane)."""
SHELL_RADIUS_SCALE = 0.995
"""Radius of the drawn shell over the head's (a little inside it, so the two do not z-fight)."""


def rim_mesh(drum):
    """The drum's rim as a torus mesh in the head frame (see :func:`drum_pose`): points
    (segments·sides, 3) [m] and quad indices (segments·sides, 4)."""
    points, quads = torus_mesh(drum.radius + drum.rim_radius, drum.rim_radius)
    points[:, 2] += drum.rim_height
    return points, quads


def drum_pose(drum) -> np.ndarray:
    """4×4 pose of the drum's head frame (axes u, v, normal; origin the head centre)."""
    out = np.eye(4)
    out[:3, :3] = drum.frame().T
    out[:3, 3] = drum.center
    return out


def plate_poses(drum, tilt: np.ndarray) -> np.ndarray:
    """4×4 poses (..., 4, 4) of a plate's frame (as :func:`drum_pose`) turned about its centre by its
    tilt angles ``tilt`` (..., 2) [rad] about its rest axes u and v: the rotation vector ``a u + b v``
    (``kernels/plate.py``), by Rodrigues' formula."""
    frame = drum.frame()
    turn = np.asarray(tilt, float) @ frame[:2]  # (..., 3)
    angle = np.linalg.norm(turn, axis=-1)[..., None, None]
    k = np.zeros(turn.shape + (3,))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -turn[..., 2], turn[..., 1], -turn[..., 0]
    k = k - np.swapaxes(k, -1, -2)  # the cross-product matrix of the rotation vector
    safe = np.where(angle > 0.0, angle, 1.0)
    rotation = np.eye(3) + np.sin(angle) / safe * k + (1.0 - np.cos(angle)) / safe**2 * (k @ k)
    out = np.broadcast_to(drum_pose(drum), turn.shape[:-1] + (4, 4)).copy()
    out[..., :3, :3] = rotation @ frame.T
    return out


MARKER_RADIUS_AT_100N = 0.012
"""Radius [m] of a strike marker for a 100 N peak force; the marker's area grows with the force."""


def marker_radius(peak_force) -> np.ndarray:
    """Strike marker radius [m] for peak forces [N]: ``0.012 m · sqrt(F / 100 N)``, within 3–40 mm."""
    force = np.maximum(np.asarray(peak_force, float), 0.0)
    return np.clip(MARKER_RADIUS_AT_100N * np.sqrt(force / 100.0), 0.003, 0.04)


def strike_frames(onset, duration, frames: Playback) -> tuple[np.ndarray, np.ndarray]:
    """First and last playback frame of each strike: the frames nearest its onset and its end
    (``onset + duration``), at least one frame; each shaped (strike_count,)."""
    onset = np.asarray(onset, float)
    first = np.clip(np.rint((onset - frames.time[0]) * frames.fps).astype(int), 0, frames.frame_count - 1)
    end = np.rint((onset + np.nan_to_num(np.asarray(duration, float)) - frames.time[0]) * frames.fps).astype(int)
    return first, np.clip(np.maximum(first, end), 0, frames.frame_count - 1)


COLORS = {
    "arm": (0.23, 0.44, 0.84),
    "stick": (0.85, 0.64, 0.25),
    "tip": (0.45, 0.28, 0.10),
    "head": (0.93, 0.91, 0.84),
    "rim": (0.72, 0.74, 0.78),
    "shell": (0.70, 0.15, 0.12),
    "marker": (1.0, 0.85, 0.0),
    "tip_path": (0.10, 0.75, 0.30),
    "reference_path": (0.85, 0.20, 0.75),
}
"""Display colours (linear RGB in [0, 1]) of each kind of geometry, the same in USD and renders."""


def take_motion(result, what: str) -> dict:
    """A played take's recorded motion (:class:`~warp_percussion.pipeline.play.TakeResult`'s ``motion``),
    for ``what`` (the output that needs it, for the message).

    Raises:
        UserError: The take was played without its motion recorded.
    """
    m = result.motion
    if m is None or "body_pos" not in m:
        raise UserError(f"a take's {what} needs its motion: play it with a motion rate")
    return m


def take_strike_table(result):
    """A played take's strikes as a one-variant run's strike table (``variant`` 0, ``time`` from the motion's
    first frame, ``world_x/y/z``): what the stage and the render read."""
    import pandas as pd

    m, s = result.motion, result.strikes
    return pd.DataFrame({"variant": 0, "time": s["time"] - m["time"][0], "duration": s["duration"],
                         "peak_force": s["peak_force"], "world_x": s["x"], "world_y": s["y"], "world_z": s["z"],
                         "piece": s["piece"].astype(str), "limb": s["limb"], "impact_speed": s["impact_speed"]})
