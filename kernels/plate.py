"""A cymbal that swings: a rigid plate tilting on its stand about its centre (docs/kit.md, "Cymbals that swing").

The tilt is two angles ``(a, b)`` [rad] about the plate's rest axes ``u`` and ``v`` (rows 0 and 1 of
its frame; the plate is turned by the rotation vector ``a u + b v``) and their rates. Each axis is
a damped oscillator of the disc's inertia ``I`` about a diameter, driven by the moment of the
sticks' contact forces about the centre, stepped with the arm by semi-implicit (symplectic) Euler,
the damper implicit:

    ω ← (I ω + h (τ − k θ)) / (I + h c),    θ ← θ + h ω,

which keeps a free swing's energy (no numerical damping; stable while ``h √(k / I) < 2``, a
swing frequency below 300 Hz at 1 ms steps) and any damping, a hand's grip included, stable.

with ``τ = ((p − centre) × F) · u`` (and ``· v``) for a force ``F`` on the plate at ``p``. The model
is linear (small tilts, no gyroscopic coupling, no spin about the normal): a hard crash stroke tilts
a 16" crash by a few degrees. A hand holding the plate (a choke) adds the damping ``I / CHOKE_TIME``.
"""


import warp as wp

__all__ = ["CHOKE_TIME", "plate_axes", "plate_step", "plate_surface_velocity", "plate_torque"]

wp.set_module_options({"enable_backward": False})

CHOKE_TIME = 0.01
"""Time constant [s] of a held plate's tilt rates: a hand's grip adds the damping ``I / CHOKE_TIME``,
so a choked plate stops within five of them (50 ms, the choked sound's decay: ``sound.kit``'s
``choke_decay_time``)."""


@wp.func
def _axis(frame: wp.mat33, row: int) -> wp.vec3:
    return wp.vec3(frame[row, 0], frame[row, 1], frame[row, 2])


@wp.func
def plate_axes(frame: wp.mat33, tilt: wp.vec4, inertia: float) -> wp.mat33:
    """The axes (rows u, v, n) of a plate whose axes at rest are ``frame``, turned by its ``tilt``
    (a fixed piece, ``inertia`` 0, keeps ``frame``)."""
    turn = tilt[0] * _axis(frame, 0) + tilt[1] * _axis(frame, 1)
    angle = wp.length(turn)
    if inertia <= 0.0 or angle <= 0.0:
        return frame
    rotation = wp.quat_to_matrix(wp.quat_from_axis_angle(turn / angle, angle))
    return frame * wp.transpose(rotation)


@wp.func
def plate_surface_velocity(frame: wp.mat33, tilt: wp.vec4, arm: wp.vec3) -> wp.vec3:
    """Velocity [m/s] of the plate's point at ``arm`` [m] from its centre: ``ω × arm`` with ``ω``
    the tilt's rates about the rest axes of ``frame``."""
    return wp.cross(tilt[2] * _axis(frame, 0) + tilt[3] * _axis(frame, 1), arm)


@wp.func
def plate_torque(frame: wp.mat33, arm: wp.vec3, force: wp.vec3) -> wp.vec2:
    """Moment [N·m] of ``force`` [N] on the plate at ``arm`` [m] from its centre about its rest axes u and v."""
    moment = wp.cross(arm, force)
    return wp.vec2(wp.dot(moment, _axis(frame, 0)), wp.dot(moment, _axis(frame, 1)))


@wp.func
def plate_step(tilt: wp.vec4, torque: wp.vec2, inertia: float, stiffness: float, damping: float,
               h: float) -> wp.vec4:
    """The tilt (angles [rad], rates [rad/s]) after a step ``h`` [s] under ``torque`` [N·m] (module docstring)."""
    scale = 1.0 / (inertia + h * damping)
    rate_a = scale * (inertia * tilt[2] + h * (torque[0] - stiffness * tilt[0]))
    rate_b = scale * (inertia * tilt[3] + h * (torque[1] - stiffness * tilt[1]))
    return wp.vec4(tilt[0] + h * rate_a, tilt[1] + h * rate_b, rate_a, rate_b)
