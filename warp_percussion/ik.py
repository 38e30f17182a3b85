"""Batched inverse kinematics: joint angles that put each stick tip on a target, for many frames at once.

Every frame is one variant of a batched :func:`~warp_percussion.kinematics.forward_kinematics`
call; each iteration is one Damped-Least-Squares step of eq. 1 per hand (over the actuated joints
of that hand's chain; passive DOF such as the fulcrum stay at rest) plus a null-space pull toward
the rest posture, clamped to the joint limits. Used to give captured or generated tip paths the
joint angles that the joint ("ID") mode tracks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .character import Character
from .errors import UserError
from .kinematics import forward_kinematics


@dataclass(frozen=True)
class IKSolution:
    """Result of :func:`solve_ik`.

    Attributes:
        q: Joint angles [rad], shape (frame_count, dof_count).
        tip: Stick tips reached [m], shape (frame_count, hand_count, 3).
        butt: Stick butts at ``q`` [m], shape (frame_count, hand_count, 3).
        error: Distance from each tip to its target [m], shape (frame_count, hand_count).
        iterations: Iterations run.
    """

    q: np.ndarray
    tip: np.ndarray
    butt: np.ndarray
    error: np.ndarray
    iterations: int


def solve_ik(
    character: Character,
    tip_targets,
    *,
    q_init=None,
    iterations: int = 60,
    damping: float = 0.01,
    posture_gain: float = 0.05,
    tolerance: float = 1.0e-5,
    device=None,
) -> IKSolution:
    """Joint angles that place the stick tips at ``tip_targets``, every frame solved in parallel.

    Args:
        character: The character whose joints are solved for.
        tip_targets: Tip-centre targets [m], shape (frame_count, hand_count, 3).
        q_init: Starting angles [rad], shape (dof_count,) or (frame_count, dof_count); default rest.
        iterations: Most DLS iterations.
        damping: DLS damping μ [m] (eq. 1); small values converge faster, large ones are safer
            near the edge of the reach.
        posture_gain: Null-space pull toward the rest posture per iteration [-] (picks one of the
            redundant arm's solutions: the one nearest rest).
        tolerance: Stop when every tip is this close to its target [m].
        device: Warp device of the forward kinematics.
    """
    targets = np.asarray(tip_targets, dtype=np.float64)
    frames = targets.shape[0]
    if targets.shape[1:] != (character.hand_count, 3):
        raise UserError(f"tip targets must have shape (frames, {character.hand_count}, 3), got {targets.shape}")
    rest = character.q_rest
    q = np.array(np.broadcast_to(rest if q_init is None else q_init, (frames, character.dof_count)), dtype=np.float64)
    lower, upper = character.joint_values("lower"), character.joint_values("upper")
    masks = [np.array(character.topology.hand_dofs(h)) for h in range(character.hand_count)]
    for iteration in range(1, iterations + 1):
        fk = forward_kinematics(character, q, device=device)
        error = targets - fk.tip
        if np.linalg.norm(error, axis=-1).max() < tolerance:
            break
        for h, mask in enumerate(masks):
            jac = fk.tip_jacobian[:, h][:, :, mask]  # (F, 3, m)
            jjt = jac @ np.swapaxes(jac, 1, 2) + damping**2 * np.eye(3)
            pull = posture_gain * (rest[mask] - q[:, mask])
            # ΔΘ = J⁺ e + (I − J⁺ J) pull, with J⁺ = Jᵀ (J Jᵀ + μ² I)⁻¹
            y = np.linalg.solve(jjt, (error[:, h] - np.einsum("fij,fj->fi", jac, pull))[..., None])[..., 0]
            q[:, mask] += np.einsum("fji,fj->fi", jac, y) + pull
        q = np.clip(q, lower, upper)
    fk = forward_kinematics(character, q, device=device)
    return IKSolution(q=q, tip=fk.tip, butt=fk.butt, error=np.linalg.norm(targets - fk.tip, axis=-1),
                      iterations=iteration)
