"""Putting bodies on the device (as mujoco_warp's ``io.put_model``): the batched
:class:`~warp_percussion.sim.types.Model` from per-variant characters and drums, and the
:class:`~warp_percussion.sim.types.ReferenceBank` from references."""

from __future__ import annotations

import numpy as np
import warp as wp

from ..bodies.character import GRAVITY, Character
from ..bodies.drum import Drum, effective_stiffness, out_of_reach
from ..bodies.reference import Reference
from ..core.errors import UserError
from .types import Model, ReferenceBank

__all__ = ["build_model", "build_reference_bank"]


class _Distinct:
    """The distinct objects (by identity) of a per-variant list, and each variant's index among them,
    so that per-variant parameters are computed once per distinct character or drum."""

    def __init__(self, items: list):
        if all(x is items[0] for x in items):  # the common case: one object for every variant
            self.unique, self.index = [items[0]], np.zeros(len(items), dtype=np.int64)
            return
        first: dict[int, int] = {}
        self.index = np.array([first.setdefault(id(x), len(first)) for x in items], dtype=np.int64)
        self.unique = [None] * len(first)
        for x, k in zip(items, self.index):
            self.unique[k] = x

    def stack(self, getter) -> np.ndarray:
        """``getter(x)`` for every variant's object, float32, shape (variant_count, ...)."""
        values = np.stack([np.asarray(getter(x), dtype=np.float32) for x in self.unique])
        return np.ascontiguousarray(values[self.index])


def build_model(
    characters: list[Character],
    drums: list[Drum | tuple[Drum, ...]] | None = None,
    *,
    ik_gain=1.0,
    ik_damping=0.05,
    ik_nullspace_gain=0.0,
    ik_nullspace_reference=0.0,
    gravity_compensation=0.0,
    device=None,
) -> Model:
    """Stack per-variant characters (same topology) into a batched :class:`Model`.

    Args:
        characters: One character per variant.
        drums: One drum per variant (default: none within reach), or one tuple of pieces per variant
            (a kit's :meth:`~warp_percussion.bodies.kit.Kit.drums`; the same count for every variant).
        ik_gain: DLS gain λ, a scalar or one per variant.
        ik_damping: DLS damping μ [m], a scalar or one per variant.
        ik_nullspace_gain: Null-space pull per step toward the posture, scalar or per variant.
        ik_nullspace_reference: Null-space posture blend, rest (0) to reference angles (1).
        gravity_compensation: Gravity feed-forward weight (0: none, 1: full).
        device: Warp device.
    """
    topology = characters[0].topology
    character_values = _Distinct(characters)
    for k, c in enumerate(character_values.unique):
        if c.topology != topology:
            i = int(np.flatnonzero(character_values.index == k)[0])
            raise UserError(f"variant {i}: character {c.name!r} has a different joint tree than variant 0")
    v = len(characters)
    device = wp.get_device(device)

    drums = drums if drums is not None else [out_of_reach()] * v
    if len(drums) != v:
        raise ValueError(f"expected one drum per variant ({v}), got {len(drums)}")
    drum_values = _Distinct(drums)
    pieces = {len(d) if isinstance(d, tuple) else 1 for d in drum_values.unique}
    if len(pieces) != 1:
        raise ValueError(f"every variant needs the same number of pieces, got {sorted(pieces)}")
    (piece_count,) = pieces

    def arr(values, dtype):
        return wp.array(values, dtype=dtype, device=device)

    def each_piece(getter):
        """``getter(piece)`` for every variant's pieces, float32, shape (variant_count, piece_count, ...)."""
        return drum_values.stack(lambda d: [getter(x) for x in (d if isinstance(d, tuple) else (d,))])

    def per_drum(getter, dtype=float):
        return arr(each_piece(getter), dtype)

    def in_series(surface: str):
        """Surface stiffness in series with each stick's tip, shape (variant_count, hand_count, piece_count)."""
        tips = character_values.stack(lambda c: [s.tip_stiffness for s in c.sticks])
        values = effective_stiffness(each_piece(lambda d: getattr(d, surface))[:, None, :], tips[:, :, None])
        return arr(np.ascontiguousarray(values, dtype=np.float32), float)

    def per_variant(value, name):
        value = np.broadcast_to(np.asarray(value, dtype=np.float32), (v,))
        if not np.all(np.isfinite(value)) or np.any(value < 0):
            raise UserError(f"control.{name} must be finite and non-negative, got {value[:4].tolist()}")
        return arr(np.ascontiguousarray(value), float)

    fields = {}
    for name in ("armature", "damping", "lower", "upper", "limit_stiffness", "rest", "ks", "kd"):
        fields[name] = arr(character_values.stack(lambda c, n=name: c.joint_values(n)), float)
    return Model(
        topology=topology,
        variant_count=v,
        gravity=wp.vec3(*GRAVITY),
        root_position=arr(character_values.stack(lambda c: c.root_position), wp.vec3),
        joint_offset=arr(character_values.stack(lambda c: [j.offset for j in c.joints]), wp.vec3),
        joint_frame=arr(character_values.stack(lambda c: [j.frame for j in c.joints]), wp.mat33),
        body_mass=arr(character_values.stack(lambda c: c.joint_values("mass")), float),
        body_com=arr(character_values.stack(lambda c: [j.com for j in c.joints]), wp.vec3),
        body_inertia=arr(character_values.stack(lambda c: [j.inertia for j in c.joints]), wp.mat33),
        joint_armature=fields["armature"],
        joint_damping=fields["damping"],
        joint_lower=fields["lower"],
        joint_upper=fields["upper"],
        joint_limit_stiffness=fields["limit_stiffness"],
        joint_rest=fields["rest"],
        joint_ks=fields["ks"],
        joint_kd=fields["kd"],
        stick_tip=arr(character_values.stack(lambda c: [s.tip for s in c.sticks]), wp.vec3),
        stick_butt=arr(character_values.stack(lambda c: [s.butt for s in c.sticks]), wp.vec3),
        tip_radius=arr(character_values.stack(lambda c: [s.tip_radius for s in c.sticks]), float),
        drum_center=per_drum(lambda d: d.center, wp.vec3),
        drum_frame=per_drum(lambda d: d.frame(), wp.mat33),
        drum_radius=per_drum(lambda d: d.radius),
        rim_radius=per_drum(lambda d: d.rim_radius),
        rim_height=per_drum(lambda d: d.rim_height),
        head_stiffness=in_series("head_stiffness"),
        head_damping=per_drum(lambda d: d.head_damping),
        rim_stiffness=in_series("rim_stiffness"),
        rim_damping=per_drum(lambda d: d.rim_damping),
        friction=per_drum(lambda d: d.friction),
        friction_velocity=per_drum(lambda d: d.friction_velocity),
        two_sided=arr(each_piece(lambda d: d.two_sided).astype(np.int32), int),
        plate_inertia=per_drum(lambda d: d.plate_inertia),
        plate_stiffness=per_drum(lambda d: d.plate_stiffness),
        plate_damping=per_drum(lambda d: d.plate_damping),
        plate_hold=arr(np.full((v, piece_count, 2), np.inf, np.float32), wp.vec2),
        ik_gain=per_variant(ik_gain, "ik_gain"),
        ik_damping=per_variant(ik_damping, "ik_damping"),
        ik_nullspace_gain=per_variant(ik_nullspace_gain, "ik_nullspace_gain"),
        ik_nullspace_reference=per_variant(ik_nullspace_reference, "ik_nullspace_reference"),
        gravity_compensation=per_variant(gravity_compensation, "gravity_compensation"),
    )


def build_reference_bank(references: list[Reference], index: np.ndarray, *, device=None) -> ReferenceBank:
    """Pad ``references`` (same DOF and hand count, any capture rates) to one bank; ``index`` maps
    variants to them."""
    frames = max(r.frame_count for r in references)
    q = np.zeros((len(references), frames, references[0].q.shape[1]), np.float32)
    tip = np.zeros((len(references), frames, references[0].hand_count, 3), np.float32)
    for k, r in enumerate(references):
        q[k, : r.frame_count] = r.q
        tip[k, : r.frame_count] = r.tip
        q[k, r.frame_count :] = r.q[-1]
        tip[k, r.frame_count :] = r.tip[-1]
    device = wp.get_device(device)
    return ReferenceBank(
        rate=wp.array(np.array([r.rate for r in references], np.float32), dtype=float, device=device),
        frame_count=wp.array(np.array([r.frame_count for r in references], np.int32), dtype=int, device=device),
        index=wp.array(np.ascontiguousarray(index, dtype=np.int32), dtype=int, device=device),
        q=wp.array(q, dtype=float, device=device),
        tip=wp.array(tip, dtype=wp.vec3, device=device),
    )
