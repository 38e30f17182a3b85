"""Batched forward kinematics and forward dynamics on NumPy arrays (the public query API)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from ..bodies.character import Character
from ..core.errors import UserError
from ..kernels.queries import query_kernels
from .io import build_model
from .launch import kernel_arguments
from .types import Model

__all__ = ["Kinematics", "forward_dynamics", "forward_kinematics", "model_forward_kinematics"]


@dataclass(frozen=True)
class Kinematics:
    """Forward kinematics of a batch (leading axes as the input's ``q`` without its last axis).

    Attributes:
        body_pos: Body origins (joint points) [m], shape (..., dof_count, 3).
        body_rot: Body rotation matrices, shape (..., dof_count, 3, 3).
        joint_axis: Joint axes in the world frame, shape (..., dof_count, 3).
        tip: Stick-tip positions [m], shape (..., hand_count, 3).
        butt: Stick-butt positions [m], shape (..., hand_count, 3).
        tip_jacobian: ∂tip/∂q [m/rad], shape (..., hand_count, 3, dof_count).
    """

    body_pos: np.ndarray
    body_rot: np.ndarray
    joint_axis: np.ndarray
    tip: np.ndarray
    butt: np.ndarray
    tip_jacobian: np.ndarray


_MODEL_CACHE: dict = {}
_MODEL_CACHE_SIZE = 8


def _model(character: Character, variant_count: int):
    """A :class:`~warp_percussion.sim.types.Model` of ``variant_count`` copies of ``character`` on the
    current device, kept for the next calls (iterative IK queries the same character many times)."""
    key = (id(character), variant_count, str(wp.get_device()))
    entry = _MODEL_CACHE.get(key)
    if entry is None or entry[0] is not character:
        if len(_MODEL_CACHE) >= _MODEL_CACHE_SIZE:
            _MODEL_CACHE.pop(next(iter(_MODEL_CACHE)))
        entry = _MODEL_CACHE[key] = (character, build_model([character] * variant_count))
    return entry[1]


def _batch(character: Character, name: str, x) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.shape[-1:] != (character.dof_count,):
        raise UserError(f"{name} must have a last axis of {character.dof_count} (dof_count), got shape {x.shape}")
    return x.reshape(-1, character.dof_count)


def forward_kinematics(character: Character, q, *, device=None) -> Kinematics:
    """Body poses, stick tips and tip Jacobians at joint angles ``q`` [rad], shape (..., dof_count)."""
    lead = np.shape(q)[:-1]
    q2 = _batch(character, "q", q)
    with wp.ScopedDevice(device):
        fk = model_forward_kinematics(_model(character, q2.shape[0]), q2)
    return Kinematics(**{k: getattr(fk, k).reshape(lead + getattr(fk, k).shape[1:]) for k in fk.__dataclass_fields__})


def model_forward_kinematics(model: Model, q: np.ndarray) -> Kinematics:
    """:func:`forward_kinematics` of each variant of a built ``model`` (its own body) at its joint
    angles ``q`` [rad], shape (variant_count, dof_count): one launch for the whole batch."""
    v, n, h = model.variant_count, model.dof_count, model.hand_count
    if np.shape(q) != (v, n):
        raise UserError(f"q must have shape {(v, n)} (variant_count, dof_count), got {np.shape(q)}")
    device = model.root_position.device
    kinematics, _ = query_kernels(model.topology)
    out = {
        "body_pos": wp.zeros((v, n), dtype=wp.vec3, device=device),
        "body_rot": wp.zeros((v, n), dtype=wp.mat33, device=device),
        "joint_axis": wp.zeros((v, n), dtype=wp.vec3, device=device),
        "tip": wp.zeros((v, h), dtype=wp.vec3, device=device),
        "butt": wp.zeros((v, h), dtype=wp.vec3, device=device),
        "tip_jacobian": wp.zeros((v, h, n), dtype=wp.vec3, device=device),
    }
    values = {"q_in": wp.array(np.asarray(q, np.float32), dtype=float, device=device),
              **{f"{k}_out": a for k, a in out.items()}}
    wp.launch(kinematics, dim=v, inputs=kernel_arguments(kinematics, values, model=model), device=device)
    res = {k: a.numpy().astype(np.float64) for k, a in out.items()}
    res["tip_jacobian"] = np.swapaxes(res["tip_jacobian"], -1, -2)
    return Kinematics(**res)


def forward_dynamics(character: Character, q, qd, tau, *, device=None) -> np.ndarray:
    """Rigid-body joint accelerations ``q̈ = (M(q) + A)⁻¹ (τ − c(q, q̇))`` [rad/s²].

    ``q`` [rad], ``qd`` [rad/s] and ``tau`` [N·m] are shaped (variants, dof_count); ``A`` is the
    armature. Springs, passive damping, limits and contact are not included: they are torques the
    simulator adds on top.
    """
    q2 = _batch(character, "q", q)
    qd2, tau2 = _batch(character, "qd", qd), _batch(character, "tau", tau)
    if not q2.shape == qd2.shape == tau2.shape:
        raise UserError(f"q, qd and tau must have the same shape, got {q2.shape}, {qd2.shape}, {tau2.shape}")
    v = q2.shape[0]
    with wp.ScopedDevice(device):
        model = _model(character, v)
        _, dynamics = query_kernels(model.topology)
        qdd = wp.zeros((v, character.dof_count), dtype=float)
        values = {f"{name}_in": wp.array(x.astype(np.float32), dtype=float)
                  for name, x in (("q", q2), ("qd", qd2), ("tau", tau2))}
        wp.launch(dynamics, dim=v, inputs=kernel_arguments(dynamics, {**values, "qdd_out": qdd}, model=model))
    return qdd.numpy().astype(np.float64).reshape(np.shape(q))
