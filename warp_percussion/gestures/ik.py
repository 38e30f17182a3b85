"""Batched, prioritised inverse kinematics: stick tips exactly, stick butts as well as they can.

The one IK of the package. It turns stick-tip paths (designed by the synthetic performer, edited by
Cartesian gesture editing, or captured and aligned by the mocap importer) and, optionally, a
stick-butt path that sets the stick's orientation, into joint angles that the joint ("ID") mode can
track. :func:`solve_ik` solves a batch of independent frames; :func:`solve_ik_path` solves the
frames of one path in time (coarse frames first, then all, kept on one smooth branch). Every frame
is one variant of one batched :func:`~warp_percussion.sim.kinematics.forward_kinematics` call per
iteration.

Each iteration is a three-level task-priority Damped-Least-Squares step in joint coordinates
scaled by per-joint weights (a heavy weight makes a joint expensive to move):

1. all stick tips onto their targets: ``Δz₁ = J̃₁⁺ e₁``;
2. the stick butts toward theirs (optionally along chosen axes only, e.g. the butt's height),
   inside the tips' null space: ``Δz₂ = (J̃₂N₁)⁺ (e₂ − J̃₂ Δz₁)``; skipped without butt targets;
3. a pull toward a posture inside the null space of both: ``N₁₂ · k (z_posture − z)`` (for a path
   in time, optionally blended with the mean of each frame's neighbours, so that the redundant
   joints follow one smooth branch);

with ``J̃ = J W^(-1/2)``, ``J̃⁺ = J̃ᵀ (J̃ J̃ᵀ + μ² I)⁻¹`` and ``Δq = W^(-1/2) (Δz₁ + N₁Δz₂ + Δz₃)``.
Passive DOF (the grip fulcrum) stay at their rest angle; a joint that a step would push past its
limit sits that step out (the others take over), and angles are clamped to the limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..bodies.character import Character
from ..core.errors import UserError
from ..sim.kinematics import forward_kinematics

LIMIT_MARGIN = 0.02
"""Distance [rad] that solved angles keep from the soft joint limits."""


@dataclass(frozen=True)
class IKSolution:
    """Result of :func:`solve_ik` and :func:`solve_ik_path`.

    Attributes:
        q: Joint angles [rad], shape (frame_count, dof_count).
        tip: Stick tips at ``q`` [m], shape (frame_count, hand_count, 3).
        butt: Stick butts at ``q`` [m], shape (frame_count, hand_count, 3).
        tip_error: Distance of each tip from its target [m], shape (frame_count, hand_count).
        butt_error: Distance of each butt from its target along the butt axes [m], same shape
            (zeros without targets).
        iterations: Iterations run.
    """

    q: np.ndarray
    tip: np.ndarray
    butt: np.ndarray
    tip_error: np.ndarray
    butt_error: np.ndarray
    iterations: int


def butt_jacobian(character: Character, fk) -> np.ndarray:
    """∂butt/∂q [m/rad] from the joint axes and joint points of a forward-kinematics result.

    For a revolute joint ``i`` that carries the stick, ``∂p/∂qᵢ = aᵢ × (p − oᵢ)``. Shape
    (..., hand_count, 3, dof_count).
    """
    topology = character.topology
    lead = fk.butt.shape[:-2]
    jac = np.zeros(lead + (character.hand_count, 3, character.dof_count))
    for h, body in enumerate(topology.stick_bodies):
        chain = list(topology.ancestors(body))
        arm = fk.butt[..., h, None, :] - fk.body_pos[..., chain, :]
        jac[..., h, :, chain] = np.moveaxis(np.cross(fk.joint_axis[..., chain, :], arm), -2, -3)
    return jac


def _damped_pinv(jac: np.ndarray, damping: float) -> np.ndarray:
    """``Jᵀ (J Jᵀ + μ² I)⁻¹`` for a batch of matrices (..., rows, cols) → (..., cols, rows)."""
    rows = jac.shape[-2]
    jjt = jac @ np.swapaxes(jac, -1, -2) + damping**2 * np.eye(rows)
    return np.swapaxes(np.linalg.solve(jjt, jac), -1, -2)


def _priority_step(j1, e1, j2, e2, scale, posture_error, damping, butt_damping, posture_gain):
    """One task-priority DLS step Δq for a batch, see the module docstring.

    ``j1``, ``e1``: tip Jacobians (F, r, n) and errors (F, r); ``j2``, ``e2``: the butt's, or None;
    ``scale``: per-frame column scale W^(-1/2) (F, n), zero for joints that must not move;
    ``posture_error``: ``W^(1/2) (q_posture − q)`` (F, n).
    """
    eye = np.eye(scale.shape[1])
    j1 = j1 * scale[:, None, :]
    p1 = _damped_pinv(j1, damping)
    dz = np.einsum("fij,fj->fi", p1, e1)
    stacked = j1
    if j2 is not None:
        j2 = j2 * scale[:, None, :]
        null = eye - p1 @ j1
        dz += np.einsum("fij,fj->fi", null @ _damped_pinv(j2 @ null, butt_damping),
                        e2 - np.einsum("fij,fj->fi", j2, dz))
        stacked = np.concatenate([j1, j2], axis=1)
    null_all = eye - _damped_pinv(stacked, damping) @ stacked
    dz += np.einsum("fij,fj->fi", null_all, posture_gain * np.where(scale > 0, posture_error, 0.0))
    return dz * scale


def solve_ik(
    character: Character,
    tip_targets,
    *,
    butt_targets=None,
    butt_axes=None,
    posture=None,
    weights=None,
    q_init=None,
    iterations: int = 40,
    tolerance: float = 2.0e-5,
    damping: float = 2.0e-3,
    butt_damping: float = 2.0e-2,
    posture_gain: float = 0.5,
    max_step: float = 0.15,
    smoothing: float = 0.0,
    device=None,
) -> IKSolution:
    """Joint angles for a batch of frames, all solved in parallel (each on its own unless ``smoothing``).

    Args:
        character: Whose joints are solved for.
        tip_targets: Tip-centre targets [m], shape (frame_count, hand_count, 3).
        butt_targets: Butt targets [m], same shape, or None (orientation left to the posture).
        butt_axes: Unit directions, shape (k, 3), along which the butt task compares butt and
            target (e.g. only the head normal: the butt's height); default all three axes.
        posture: Null-space posture [rad], shape (dof_count,) or (frame_count, dof_count);
            default the character's rest posture.
        weights: Per-DOF cost of motion [-], shape (dof_count,); default all 1.
        q_init: Starting angles [rad], (dof_count,) or (frame_count, dof_count); default ``posture``.
        iterations: Most iterations.
        tolerance: Stop when every tip is this close to its target [m] and the step is small.
        damping: DLS damping μ of the tip task [m].
        butt_damping: DLS damping of the butt task [m] (larger: the butt yields first).
        posture_gain: Fraction of the posture error removed per iteration (within the null space).
        max_step: Largest change of any joint angle per iteration [rad] (keeps far starts stable).
        smoothing: Weight [0, 1] of the mean of each frame's neighbours in the null-space posture,
            for frames that sample one path in time: keeps the redundant joints on one smooth branch.
        device: Warp device of the forward kinematics.

    Raises:
        UserError: Targets of the wrong shape or non-finite.
    """
    n, hands = character.dof_count, character.hand_count
    tips = np.asarray(tip_targets, dtype=np.float64)
    frames = tips.shape[0]
    if tips.ndim != 3 or tips.shape[1:] != (hands, 3) or not np.all(np.isfinite(tips)):
        raise UserError(f"tip targets must be finite, shape (frames, {hands}, 3), got {tips.shape}")
    butts = None if butt_targets is None else np.asarray(butt_targets, dtype=np.float64)
    if butts is not None and butts.shape != tips.shape:
        raise UserError(f"butt targets must have the tip targets' shape {tips.shape}, got {butts.shape}")
    axes = np.eye(3) if butt_axes is None else np.atleast_2d(np.asarray(butt_axes, dtype=np.float64))
    rest = character.q_rest
    posture = np.broadcast_to(rest if posture is None else np.asarray(posture, np.float64), (frames, n))
    q = np.array(np.broadcast_to(posture if q_init is None else q_init, (frames, n)), dtype=np.float64)
    active = character.actuated
    q[:, ~active] = rest[~active]
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64)
    scale = np.where(active, 1.0 / np.sqrt(w), 0.0)  # W^(-1/2); passive columns drop out
    lower = character.joint_values("lower") + LIMIT_MARGIN
    upper = character.joint_values("upper") - LIMIT_MARGIN
    iteration = 0
    for iteration in range(1, iterations + 1):  # noqa: B007  (reported after the loop)
        fk = forward_kinematics(character, q, device=device)
        e1 = (tips - fk.tip).reshape(frames, 3 * hands)
        j1 = fk.tip_jacobian.reshape(frames, 3 * hands, n)
        e2 = j2 = None
        if butts is not None:
            e2 = np.einsum("kc,fhc->fhk", axes, butts - fk.butt).reshape(frames, -1)
            j2 = np.einsum("kc,fhcn->fhkn", axes, butt_jacobian(character, fk)).reshape(frames, -1, n)
        goal = posture
        if smoothing > 0 and frames > 2:  # pull toward the neighbours' mean too: one smooth branch in time
            neighbours = 0.5 * (np.vstack([q[:1], q[:-1]]) + np.vstack([q[1:], q[-1:]]))
            goal = (1.0 - smoothing) * posture + smoothing * neighbours
        free = np.broadcast_to(scale, (frames, n))
        for _ in range(3):  # joints that a step would push past a limit sit it out; the others take over
            step = _priority_step(j1, e1, j2, e2, free, (goal - q) * np.sqrt(w), damping, butt_damping,
                                  posture_gain)
            step *= np.minimum(1.0, max_step / np.maximum(np.abs(step).max(axis=1, keepdims=True), 1e-12))
            blocked = (q + step < lower) | (q + step > upper)
            if not blocked.any():
                break
            free = np.where(blocked, 0.0, free)
        q = np.clip(q + step, lower, upper)
        q[:, ~active] = rest[~active]
        if np.abs(e1).max() < tolerance and np.abs(step).max() < 1e-4:
            break
    fk = forward_kinematics(character, q, device=device)
    butt_error = (np.zeros((frames, hands)) if butts is None
                  else np.linalg.norm(np.einsum("kc,fhc->fhk", axes, butts - fk.butt), axis=-1))
    return IKSolution(q=q, tip=fk.tip, butt=fk.butt, tip_error=np.linalg.norm(tips - fk.tip, axis=-1),
                      butt_error=butt_error, iterations=iteration)


def solve_ik_path(
    character: Character,
    tip_targets,
    *,
    butt_targets=None,
    butt_axes=None,
    posture=None,
    weights=None,
    coarse_stride: int = 5,
    iterations: int = 60,
    refine_iterations: int = 30,
    smoothing: float = 0.5,
    max_tip_error: float | None = 1.0e-4,
    what: str = "IK",
    device=None,
) -> IKSolution:
    """Joint angles for the frames of one stick path in time, kept on one smooth branch.

    Solves every ``coarse_stride``-th frame (and the last) from the posture first, interpolates the
    angles in between, then refines all frames from there (a few iterations each, since
    neighbouring frames are close). Both passes blend the posture with the neighbours' mean
    (``smoothing``, see :func:`solve_ik`).

    Args:
        character: Whose joints are solved for.
        tip_targets: Tip-centre path [m], shape (frame_count, hand_count, 3), frames in time order.
        butt_targets: Butt path [m], same shape, or None (tip task only).
        butt_axes: Directions (k, 3) along which the butt task acts; default all three.
        posture: Null-space posture [rad], (dof_count,) or (frame_count, dof_count); default rest.
        weights: Per-DOF cost of motion [-], shape (dof_count,); default all 1.
        coarse_stride: Frames between the coarse pass's frames.
        iterations: Most iterations of the coarse pass.
        refine_iterations: Most iterations of the refining pass over all frames.
        smoothing: Weight [0, 1] of the neighbours' mean in the null-space posture.
        max_tip_error: Largest tip miss [m] accepted; None: return whatever was reached.
        what: Who asks (starts the error message).
        device: Warp device of the forward kinematics.

    Raises:
        UserError: Targets of the wrong shape, or (with ``max_tip_error``) some tip target out of
            the character's reach.
    """
    tips = np.asarray(tip_targets, dtype=np.float64)
    frames, n = tips.shape[0], character.dof_count
    coarse = np.unique(np.r_[np.arange(0, frames, coarse_stride), frames - 1])
    posture = np.broadcast_to(character.q_rest if posture is None else np.asarray(posture, np.float64), (frames, n))
    butts = None if butt_targets is None else np.asarray(butt_targets, dtype=np.float64)
    first = solve_ik(character, tips[coarse], butt_targets=None if butts is None else butts[coarse],
                     butt_axes=butt_axes, posture=posture[coarse], weights=weights, iterations=iterations,
                     smoothing=smoothing, device=device)
    q0 = np.stack([np.interp(np.arange(frames), coarse, first.q[:, i]) for i in range(n)], axis=1)
    solution = solve_ik(character, tips, butt_targets=butts, butt_axes=butt_axes, posture=posture, weights=weights,
                        q_init=q0, iterations=refine_iterations, smoothing=smoothing, device=device)
    worst = solution.tip_error.max()
    if max_tip_error is not None and worst > max_tip_error:
        f = int(np.unravel_index(solution.tip_error.argmax(), solution.tip_error.shape)[0])
        raise UserError(f"{what}: character {character.name!r} (stature {character.params.get('stature')} m) cannot "
                        f"reach the stick-tip path: {worst * 1e3:.1f} mm off at frame {f}, tip target "
                        f"{np.round(tips[f], 3).tolist()} m; move the drum closer or change the stature")
    return solution
