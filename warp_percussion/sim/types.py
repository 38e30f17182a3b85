"""Batched simulation data: Model (static per-variant parameters), State, ReferenceBank, Recording.

Arrays are variant-major: the first axis is the variant. ``dof_count`` is the number of joints
(= moving bodies), ``hand_count`` the number of sticks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from ..kernels.articulation import Topology
from ..kernels.events import StrikeEvent, StrikeTracker

__all__ = ["Model", "Recording", "ReferenceBank", "State", "StrikeBuffers"]


@dataclass
class Model:
    """Static parameters of a batch of variants that share one topology."""

    topology: Topology
    """Compile-time tree shape the kernels are built for."""
    variant_count: int
    """Number of variants."""
    gravity: wp.vec3
    """Gravity [m/s²]."""
    root_position: wp.array
    """Root (shoulder) position [m], shape (variant_count,), vec3."""
    joint_offset: wp.array
    """Joint position in the parent body frame [m], shape (variant_count, dof_count), vec3."""
    joint_frame: wp.array
    """Joint frame rotation relative to the parent body, shape (variant_count, dof_count), mat33."""
    body_mass: wp.array
    """Body mass [kg], shape (variant_count, dof_count)."""
    body_com: wp.array
    """Body centre of mass in the body frame [m], shape (variant_count, dof_count), vec3."""
    body_inertia: wp.array
    """Body inertia about its CoM, body axes [kg·m²], shape (variant_count, dof_count), mat33."""
    joint_armature: wp.array
    """Armature [kg·m²], shape (variant_count, dof_count)."""
    joint_damping: wp.array
    """Passive damping [N·m·s/rad], shape (variant_count, dof_count)."""
    joint_lower: wp.array
    """Soft lower limit [rad], shape (variant_count, dof_count)."""
    joint_upper: wp.array
    """Soft upper limit [rad], shape (variant_count, dof_count)."""
    joint_limit_stiffness: wp.array
    """Soft limit stiffness [N·m/rad], shape (variant_count, dof_count)."""
    joint_rest: wp.array
    """Rest posture [rad], shape (variant_count, dof_count)."""
    joint_ks: wp.array
    """Joint spring stiffness ks [N·m/rad], shape (variant_count, dof_count)."""
    joint_kd: wp.array
    """Joint spring damping kd [N·m·s/rad], shape (variant_count, dof_count)."""
    stick_tip: wp.array
    """Stick tip in its body's frame [m], shape (variant_count, hand_count), vec3."""
    stick_butt: wp.array
    """Stick butt in its body's frame [m], shape (variant_count, hand_count), vec3."""
    tip_radius: wp.array
    """Radius of each stick's tip sphere [m], shape (variant_count, hand_count)."""
    drum_center: wp.array
    """Head (plate) centre of each piece [m], shape (variant_count, piece_count), vec3. A single drum
    is one piece; a kit's pieces are :mod:`warp_percussion.bodies.kit`'s."""
    drum_frame: wp.array
    """Head axes u, v, n as rows, shape (variant_count, piece_count), mat33."""
    drum_radius: wp.array
    """Head radius [m], shape (variant_count, piece_count)."""
    rim_radius: wp.array
    """Rim tube radius [m], shape (variant_count, piece_count)."""
    rim_height: wp.array
    """Height of the rim's centre circle above the head [m], shape (variant_count, piece_count)."""
    head_stiffness: wp.array
    """Hunt–Crossley stiffness of head and tip in series [N/m^1.5], shape (variant_count, hand_count, piece_count)."""
    head_damping: wp.array
    """Hunt–Crossley damping of the head [s/m], shape (variant_count, piece_count)."""
    rim_stiffness: wp.array
    """Hunt–Crossley stiffness of rim and tip in series [N/m^1.5], shape (variant_count, hand_count, piece_count)."""
    rim_damping: wp.array
    """Hunt–Crossley damping of the rim [s/m], shape (variant_count, piece_count)."""
    friction: wp.array
    """Coulomb friction coefficient [-], shape (variant_count, piece_count)."""
    friction_velocity: wp.array
    """Friction regularisation speed [m/s], shape (variant_count, piece_count)."""
    two_sided: wp.array
    """1 where a piece is a plate struck from either side (a cymbal), 0 for a drum's one-sided head,
    shape (variant_count, piece_count), int32."""
    plate_inertia: wp.array
    """Moment of inertia [kg·m²] of a plate that tilts on its stand about its centre, about its in-plane
    axes u and v; 0 for a piece fixed in place, shape (variant_count, piece_count)."""
    plate_stiffness: wp.array
    """Restoring stiffness of a plate's tilt [N·m/rad], shape (variant_count, piece_count)."""
    plate_damping: wp.array
    """Damping of a plate's tilt [N·m·s/rad], shape (variant_count, piece_count)."""
    plate_hold: wp.array
    """Interval [s] on the run's clock during which a hand holds each plate (a choke: its tilt's
    rates die within ``kernels.plate.CHOKE_TIME``), (from, until); (inf, inf) for none, shape
    (variant_count, piece_count), vec2."""
    ik_gain: wp.array
    """DLS IK gain λ [-], shape (variant_count,)."""
    ik_damping: wp.array
    """DLS IK damping μ [m], shape (variant_count,)."""
    ik_nullspace_gain: wp.array
    """Null-space pull toward the posture [-] per step, shape (variant_count,)."""
    ik_nullspace_reference: wp.array
    """Blend of the null-space posture from rest (0) to the reference angles (1), shape (variant_count,)."""
    gravity_compensation: wp.array
    """Weight of the gravity feed-forward torque added to eq. 2 (0 = the paper's pure springs, 1 =
    full compensation), shape (variant_count,)."""

    @property
    def dof_count(self) -> int:
        return self.topology.dof_count

    @property
    def hand_count(self) -> int:
        return self.topology.hand_count

    @property
    def piece_count(self) -> int:
        """Contact bodies per variant (1: a drum)."""
        return self.drum_radius.shape[1]

    @property
    def swings(self) -> bool:
        """Whether any piece is a plate that tilts (the step kernel then integrates the tilts)."""
        return bool(np.any(self.plate_inertia.numpy() > 0.0))

    def state(self, q0: np.ndarray) -> State:
        """A state at joint angles ``q0`` [rad], shape (variant_count, dof_count), at rest (the plates level)."""
        q0 = np.ascontiguousarray(q0, dtype=np.float32)
        device = self.root_position.device
        return State(
            q=wp.array(q0, dtype=float, device=device),
            qd=wp.zeros(q0.shape, dtype=float, device=device),
            diverged=wp.zeros(self.variant_count, dtype=int, device=device),
            tilt=wp.zeros((self.variant_count, self.piece_count), dtype=wp.vec4, device=device),
        )


@dataclass
class State:
    """Time-varying state of a batch."""

    q: wp.array
    """Joint angles [rad], shape (variant_count, dof_count)."""
    qd: wp.array
    """Joint velocities [rad/s], shape (variant_count, dof_count)."""
    diverged: wp.array
    """1 where the variant's state turned non-finite (then frozen), shape (variant_count,), int32."""
    tilt: wp.array
    """Each plate's tilt on its stand: angles [rad] about its rest axes u and v, then their rates
    [rad/s], shape (variant_count, piece_count), vec4 (zero for a fixed piece)."""


@dataclass
class StrikeBuffers:
    """Strike events detected in the kernel, and the detector's state between launches."""

    events: wp.array
    """Events in onset order, shape (variant_count, strike_capacity), :class:`StrikeEvent`."""
    count: wp.array
    """Events written per variant, shape (variant_count,), int32."""
    overflow: wp.array
    """Events that did not fit the buffer, shape (variant_count,), int32."""
    trackers: wp.array
    """Detector state per stick and piece, shape (variant_count, hand_count · piece_count) (stick-major),
    :class:`StrikeTracker`."""
    force_window: wp.array
    """Normal force [N] of each event from its onset at the sub-step rate, shape
    (variant_count, strike_capacity, window_length)."""

    @staticmethod
    def allocate(variant_count: int, hand_count: int, capacity: int, window_length: int, device,
                 piece_count: int = 1) -> StrikeBuffers:
        trackers = np.zeros((variant_count, hand_count * piece_count), dtype=StrikeTracker.numpy_dtype())
        trackers["slot"] = -1
        trackers["last_contact"] = -1.0e9
        return StrikeBuffers(
            events=wp.zeros((variant_count, capacity), dtype=StrikeEvent, device=device),
            count=wp.zeros(variant_count, dtype=int, device=device),
            overflow=wp.zeros(variant_count, dtype=int, device=device),
            trackers=wp.array(trackers, dtype=StrikeTracker, device=device),
            force_window=wp.zeros((variant_count, capacity, window_length), dtype=float, device=device),
        )


@dataclass
class ReferenceBank:
    """The references of a batch, padded to a common length; variants index into it."""

    rate: wp.array
    """Capture rate of each reference [Hz], shape (reference_count,)."""
    frame_count: wp.array
    """Frames of each reference, shape (reference_count,), int32."""
    index: wp.array
    """Reference of each variant, shape (variant_count,), int32."""
    q: wp.array
    """Joint angles [rad], shape (reference_count, max_frames, dof_count)."""
    tip: wp.array
    """Stick-tip positions [m], shape (reference_count, max_frames, hand_count), vec3."""


@dataclass
class Recording:
    """Trajectories written by the step kernel at the recording rate."""

    q: wp.array
    """Joint angles [rad], shape (variant_count, frame_count, dof_count)."""
    qd: wp.array
    """Joint velocities [rad/s], shape (variant_count, frame_count, dof_count)."""
    tau: wp.array
    """Joint spring torques of eq. 2 [N·m], shape (variant_count, frame_count, dof_count)."""
    q_ref: wp.array
    """Reference joint angles [rad], shape (variant_count, frame_count, dof_count)."""
    tip: wp.array
    """Stick-tip positions [m], shape (variant_count, frame_count, hand_count), vec3."""
    tip_ref: wp.array
    """Reference stick-tip positions [m], shape (variant_count, frame_count, hand_count), vec3."""
    butt: wp.array
    """Stick-butt positions [m], shape (variant_count, frame_count, hand_count), vec3."""
    contact_force: wp.array
    """Drum's force on each stick tip [N], world frame, shape (variant_count, frame_count, hand_count), vec3."""
    body_pos: wp.array
    """Body origins [m], shape (variant_count, frame_count, dof_count), vec3."""
    body_rot: wp.array
    """Body orientations (x, y, z, w), shape (variant_count, frame_count, dof_count), quat."""
    tilt: wp.array
    """Each plate's tilt angles [rad] about its rest axes u and v (``State.tilt``'s first two), shape
    (variant_count, frame_count, piece_count), vec2; written by the swinging step kernel only (zero
    for a fixed piece, and for every piece of a model without plates)."""

    @staticmethod
    def allocate(variant_count: int, frame_count: int, dof_count: int, hand_count: int, device,
                 kept: tuple[str, ...] | None = None, piece_count: int = 1) -> Recording:
        """Zeroed buffers of ``frame_count`` frames for the ``kept`` fields (default all). Each other
        field gets one frame per variant that every frame overwrites (a zero frame stride): the kernel
        writes it as usual, nobody holds it (:meth:`numpy` leaves it out)."""
        per_dof, per_hand = (dof_count, float), (hand_count, wp.vec3)
        layout = {"q": per_dof, "qd": per_dof, "tau": per_dof, "q_ref": per_dof, "tip": per_hand,
                  "tip_ref": per_hand, "butt": per_hand, "contact_force": per_hand, "body_pos": (dof_count, wp.vec3),
                  "body_rot": (dof_count, wp.quat), "tilt": (piece_count, wp.vec2)}

        def buffer(name: str, count: int, dtype) -> wp.array:
            if kept is None or name in kept:
                return wp.zeros((variant_count, frame_count, count), dtype=dtype, device=device)
            frame = wp.zeros((variant_count, 1, count), dtype=dtype, device=device)
            sink = wp.array(ptr=frame.ptr, dtype=dtype, shape=(variant_count, frame_count, count),
                            strides=(frame.strides[0], 0, frame.strides[2]), capacity=frame.capacity, device=device)
            sink._ref = frame  # the view keeps its one frame alive
            return sink

        return Recording(**{name: buffer(name, *layout[name]) for name in Recording.__dataclass_fields__})

    def numpy(self) -> dict[str, np.ndarray]:
        """Host arrays in float32 as recorded, keyed by field name (the kept fields only): on the CPU
        views of the recording (no copy: the next run of the same simulator overwrites them), from a
        GPU copies."""
        return {name: getattr(self, name).numpy() for name in self.__dataclass_fields__
                if getattr(self, name).strides[1] != 0}


