"""The hi-hat pedal: the left foot's footboard angle from the score's recorded pedal position (MIDI
controller 4, as the TD-11 records it), smoothed as a foot moves, and the hi-hat's closure from
the angle the simulated foot reaches (docs/kit.md "The hi-hat pedal").

The footboard turns about the world y axis at its heel hinge, positive toe down (docs/kit.md "The
drummer"). CC4 0 (pedal up) is the footboard's rest angle, 127 (pedal down) the angle that leaves
the toe :data:`CLEARANCE` above its stop, linearly between: the foot holds the hi-hat closed without
striking the stop, and only a chick note's stroke meets it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

__all__ = ["CLEARANCE", "SMOOTHING", "HiHatPedal"]

SMOOTHING = 0.015
"""σ [s] of the Gaussian the recorded pedal position (held from one CC4 event to the next) is smoothed
with. Its 10–90 % rise over a full step is 2.56 σ = 38 ms, the fastest swing of the shared GMD takes
(80 of 127 in 35 ms; 1 % of their swings are faster than 54 ms), and it turns the TD-11's hold
steps (one event each 10–50 ms while the pedal moves) into a ramp."""

CLEARANCE = 0.003
"""Gap [m] between the toe and its stop with the pedal fully down (CC4 127)."""

_GRID = 0.001
"""Step [s] of the grid the held pedal position is smoothed on."""


@dataclass(frozen=True)
class HiHatPedal:
    """The hi-hat pedal's footboard (the drummer's ``left_foot``) and its stop.

    Attributes:
        limb: The footboard's limb (hand) index, 3.
        hinge: The heel hinge, world [m], (3,).
        toe: The toe's centre in the footboard's frame at 0 rad [m], (3,).
        open: Footboard angle [rad] with the pedal up (CC4 0): its rest.
        closed: Footboard angle [rad] with the pedal down (CC4 127): the toe :data:`CLEARANCE` above the stop.
    """

    limb: int
    hinge: np.ndarray
    toe: np.ndarray
    open: float
    closed: float

    @staticmethod
    def of(kit) -> HiHatPedal | None:
        """The pedal of ``kit`` (a :class:`~warp_percussion.bodies.kit.Kit`): its ``left_foot`` and the stop
        that foot strikes; None for a kit without them (snare, timpani) or whose footboard, from its
        rest to its limit, does not come within CLEARANCE of the stop."""
        c = kit.character
        limb = 3
        stop = next((p for p in kit.pieces if p.kind == "stop" and limb in p.limbs), None)
        if stop is None or "left_foot" not in c.joint_names:
            return None
        joint = c.joints[c.joint_names.index("left_foot")]
        stick = c.sticks[limb]
        pedal = HiHatPedal(limb=limb, hinge=c.root_position + joint.offset, toe=np.asarray(stick.tip, np.float64),
                           open=float(joint.rest), closed=float(joint.rest))
        # the angle whose toe lies CLEARANCE above the stop's plane: heights fall as the toe goes down
        angles = np.linspace(joint.rest, joint.upper, 4001)
        height = (pedal.toe_point(angles) - stop.drum.center) @ stop.drum.normal - stick.tip_radius
        if not height[0] > CLEARANCE > height[-1]:
            return None
        return replace(pedal, closed=float(np.interp(CLEARANCE, height[::-1], angles[::-1])))

    def angle(self, value) -> np.ndarray:
        """Footboard angle [rad] of CC4 ``value`` (0 up .. 127 down; any shape, clipped)."""
        u = np.clip(np.asarray(value, np.float64), 0.0, 127.0) / 127.0
        return self.open + (self.closed - self.open) * u

    def closure(self, angle) -> np.ndarray:
        """The hi-hat's closure, 0 (open) .. 1 (closed), at footboard ``angle`` [rad] (any shape)."""
        return np.clip((np.asarray(angle, np.float64) - self.open) / (self.closed - self.open), 0.0, 1.0)

    def toe_point(self, angle) -> np.ndarray:
        """World point [m] of the toe's centre at footboard ``angle`` [rad] (...,): shape (..., 3)."""
        a = np.asarray(angle, np.float64)[..., None]
        x, y, z = self.toe
        c, s = np.cos(a), np.sin(a)  # a turn about +y: x' = x cos + z sin, z' = -x sin + z cos
        return self.hinge + np.concatenate([x * c + z * s, np.broadcast_to(y, c.shape), -x * s + z * c], axis=-1)

    @staticmethod
    def smoothed(pedal_time, pedal_value) -> tuple[np.ndarray, np.ndarray]:
        """The recorded pedal as :meth:`follow` reads it: grid times [s] and the CC4 value there, each
        event's value held to the next (the first one's before it), smoothed by a Gaussian of σ
        :data:`SMOOTHING`. ``pedal_time`` (m,) [s] sorted, ``pedal_value`` (m,) 0..127, m ≥ 1. A take's
        curve: compute it once and pass it to :meth:`hold` for each of its batches."""
        pedal_time, value = np.asarray(pedal_time, np.float64), np.asarray(pedal_value, np.float64)
        half = int(np.ceil(4.0 * SMOOTHING / _GRID))
        # the grid spans the events alone (the curve is flat beyond), so a time's angle does not depend on
        # which other times are asked for (a take's batches give the same paths)
        edges = pedal_time[0] + np.arange(-half - 2, (pedal_time[-1] - pedal_time[0]) / _GRID + half + 3) * _GRID
        # the held value's mean over each grid cell, exactly: differences of its integral (piecewise linear)
        integral = np.concatenate([[0.0], np.cumsum(value[:-1] * np.diff(pedal_time))])
        before = np.maximum(np.searchsorted(pedal_time, edges, side="right") - 1, 0)
        mean = np.diff(integral[before] + value[before] * (edges - pedal_time[before])) / _GRID
        kernel = np.exp(-0.5 * (np.arange(-half, half + 1) * _GRID / SMOOTHING) ** 2)
        smooth = np.convolve(np.pad(mean, half, mode="edge"), kernel / kernel.sum(), mode="valid")
        return 0.5 * (edges[1:] + edges[:-1]), smooth

    def follow(self, pedal_time, pedal_value, time, smoothed=None) -> np.ndarray:
        """The footboard angle [rad] at ``time`` [s] (f,) that follows the recorded pedal (:meth:`smoothed`,
        or its result ``smoothed`` where given), as an angle."""
        grid, smooth = smoothed or self.smoothed(pedal_time, pedal_value)
        return self.angle(np.interp(np.asarray(time, np.float64), grid, smooth))

    def hold(self, score, time, smoothed=None) -> dict | None:
        """Where the footboard's toe waits between strokes at ``time`` [s] (f,), for
        :func:`~warp_percussion.performance.strokes.tip_paths`: ``{limb: (f, 3) points [m]}`` following
        ``score``'s recorded pedal (``smoothed``: its :meth:`smoothed` curve, computed here if not given),
        or None where the score records none."""
        if not score.pedal_time.size:
            return None
        return {self.limb: self.toe_point(self.follow(score.pedal_time, score.pedal_value, time, smoothed))}
