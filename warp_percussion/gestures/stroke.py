"""The built-in stroke: a smooth up-and-down joint motion and the stick path it traces."""

from __future__ import annotations

import numpy as np

from ..bodies.reference import Reference
from ..sim.kinematics import forward_kinematics

__all__ = ["smooth_stroke"]


def smooth_stroke(
    character,
    *,
    rate: float = 250.0,
    duration: float = 2.0,
    period: float = 0.5,
    amplitude: tuple[float, ...] | None = None,
) -> Reference:
    """The built-in reference: a smooth, periodic up-and-down stroke around the rest posture.

    Joint angles follow ``q_rest + amplitude · (1 − cos(2π t / period)) / 2`` (raised-cosine
    strokes, zero velocity at the bottom and top); the tip path is the forward kinematics of those
    angles, so both modes are asked for the same motion.

    Args:
        character: The :class:`~warp_percussion.bodies.character.Character` that plays it.
        rate: Capture rate [Hz].
        duration: Length [s].
        period: Time of one up-and-down stroke [s].
        amplitude: Per-DOF excursion from the rest posture [rad], shape (dof_count,); defaults to a
            stroke driven by shoulder flexion, elbow and wrist.
    """

    frames = int(round(duration * rate)) + 1
    t = np.arange(frames) / rate
    if amplitude is None:
        amplitude = character.default_stroke_amplitude()
    amp = np.asarray(amplitude, dtype=np.float64)
    phase = 0.5 * (1.0 - np.cos(2.0 * np.pi * t / period))
    q = character.q_rest[None, :] + phase[:, None] * amp[None, :]
    fk = forward_kinematics(character, q)
    return Reference(
        rate=rate,
        q=q,
        tip=fk.tip,
        butt=fk.butt,
        name="smooth-stroke",
        meta={"period": period, "amplitude": amp.tolist()},
    )
