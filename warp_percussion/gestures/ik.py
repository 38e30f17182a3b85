"""Batched, prioritised inverse kinematics: stick tips exactly, stick butts as well as they can.

The one IK of the package. It turns stick-tip paths (designed by the synthetic performer, edited by
Cartesian gesture editing, or captured and aligned by the mocap importer) and, optionally, a
stick-butt path that sets the stick's orientation, into joint angles that the joint ("ID") mode can
track. :func:`solve_ik_paths` solves many paths in time at once (every variant of a sweep batch,
each with its own character, targets, posture and weights) in one Warp kernel, one thread per
path, every iteration in registers (:mod:`kernels.ik`): the thread solves every few frames, each
warm-started from the one before, fills in the frames between from their interpolation, then sweeps
the path backward and forward with each frame's null-space posture blended with its neighbours'
mean, so that the redundant joints follow one smooth branch in time (Gauss–Seidel on the fixed point
of that blend). :func:`solve_ik_path`
solves one path; :func:`solve_ik` a batch of independent frames.

Each iteration is a three-level task-priority Damped-Least-Squares step in joint coordinates
scaled by per-joint weights (a heavy weight makes a joint expensive to move):

1. all stick tips onto their targets: ``Δz₁ = J̃₁⁺ e₁``;
2. the stick butts toward theirs (optionally along chosen axes only, e.g. the butt's height),
   inside the tips' null space: ``Δz₂ = (J̃₂N₁)⁺ (e₂ − J̃₂ Δz₁)``; skipped without butt targets;
3. a pull toward a posture inside the null space of both: ``N₁₂ · k (z_posture − z)`` (for a path
   in time, blended with the mean of each frame's neighbours);

with ``J̃ = J W^(-1/2)``, ``J̃⁺ = J̃ᵀ (J̃ J̃ᵀ + μ² I)⁻¹`` and ``Δq = W^(-1/2) (Δz₁ + N₁Δz₂ + Δz₃)``.
Passive DOF (the grip fulcrum) stay at their rest angle; a joint that a step would push past its
limit sits that step out (the others take over), and angles are clamped to the limits.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields

import numpy as np
import warp as wp

from ..bodies.character import Character
from ..core.errors import UserError
from ..kernels.ik import ik_path_kernel
from ..sim.io import build_model
from ..sim.launch import kernel_arguments
from ..sim.simulator import thread_shards

__all__ = [
    "IKSettings",
    "IKSolution",
    "LIMIT_MARGIN",
    "PathTask",
    "REACH_TOLERANCE",
    "check_reach",
    "solve_ik",
    "solve_ik_path",
    "solve_ik_paths",
    "solve_tasks",
]

LIMIT_MARGIN = 0.02
"""Distance [rad] that solved angles keep from the soft joint limits."""


@dataclass(frozen=True)
class IKSolution:
    """Result of :func:`solve_ik`, :func:`solve_ik_path` and (one per path) :func:`solve_ik_paths`.

    Attributes:
        q: Joint angles [rad], shape (frame_count, dof_count).
        tip: Stick tips at ``q`` [m], shape (frame_count, hand_count, 3).
        butt: Stick butts at ``q`` [m], shape (frame_count, hand_count, 3).
        tip_error: Distance of each tip from its target [m], shape (frame_count, hand_count).
        butt_error: Distance of each butt from its target along the butt axes [m], same shape
            (zeros without targets).
        iterations: Iterations run over all frames of the path (of all frames, from :func:`solve_ik`).
    """

    q: np.ndarray
    tip: np.ndarray
    butt: np.ndarray
    tip_error: np.ndarray
    butt_error: np.ndarray
    iterations: int


@dataclass(frozen=True)
class IKSettings:
    """How the iterations run (see the module docstring).

    Attributes:
        coarse_stride: Frames between the coarse frames, which are solved first (the first from the
            posture, each next one from the one before).
        first_iterations: Most iterations of a coarse frame.
        frame_iterations: Most iterations of each frame between coarse frames (from the
            interpolation of the coarse frames' angles).
        smoothing_sweeps: Gauss–Seidel sweeps over a path with the neighbours' mean in the posture.
        smoothing: Weight [0, 1] of the neighbours' mean in the null-space posture.
        tolerance: A frame's iterations stop when its last step moved no joint by more than 1e-4
            rad (it is stationary), or, past the coarse frames, when every tip is this close to its
            target [m].
        damping: DLS damping μ of the tip task (and the posture's null space) [m].
        butt_damping: DLS damping of the butt task [m] (larger: the butt yields first).
        posture_gain: Fraction of the posture error removed per iteration (within the null space).
        sweep_gain: The same in the smoothing sweeps but the last: over-relaxed (the fixed point
            does not depend on it; 1.4 converges in about half the sweeps of 1).
        max_step: Largest change of any joint angle per iteration [rad] (keeps far starts stable).
    """

    coarse_stride: int = 5
    first_iterations: int = 60
    frame_iterations: int = 20
    smoothing_sweeps: int = 5
    smoothing: float = 0.5
    tolerance: float = 2.0e-5
    damping: float = 2.0e-3
    butt_damping: float = 2.0e-2
    posture_gain: float = 0.5
    sweep_gain: float = 1.4
    max_step: float = 0.15


def _per_path(value, count: int, what: str) -> list:
    """``value`` for each of ``count`` paths: a list of one per path, or one value for all."""
    if isinstance(value, (list, tuple)):
        if len(value) != count:
            raise UserError(f"{what}: expected one per path ({count}), got {len(value)}")
        return list(value)
    return [value] * count


def solve_ik_paths(
    characters,
    tip_paths,
    *,
    butt_paths=None,
    butt_axes=None,
    postures=None,
    weights=None,
    settings: IKSettings = IKSettings(),
    device=None,
) -> list[IKSolution]:
    """Joint angles along many stick paths at once: one Warp thread per path (see the module docstring).

    Args:
        characters: Whose joints are solved for: one :class:`Character` for all paths, or one per
            path (all with one joint tree).
        tip_paths: Per path, the tip-centre targets [m], shape (frame_count_p, hand_count, 3), frames
            in time order (paths may differ in length).
        butt_paths: Per path, butt targets [m] of the tip path's shape; or None (no butt task).
        butt_axes: Unit directions (k, 3) along which the butt task compares butt and target (e.g.
            the head normal only: the butt's height), one array for all paths or one per path;
            default all three axes.
        postures: Null-space posture [rad], (dof_count,) or (frame_count_p, dof_count), for all
            paths or one per path; default each character's rest posture.
        weights: Per-DOF cost of motion [-], shape (dof_count,), for all paths or one per path;
            default all 1.
        settings: Iteration counts, tolerance and gains.
        device: Warp device; on the CPU the paths are shared among one thread per core.

    Raises:
        UserError: Targets of the wrong shape or non-finite.
    """
    tips = [np.asarray(t, dtype=np.float64) for t in tip_paths]
    count = len(tips)
    if count == 0:
        return []
    characters = _per_path(characters, count, "characters")
    topology = characters[0].topology
    n, hands = characters[0].dof_count, characters[0].hand_count
    for p, (character, path) in enumerate(zip(characters, tips)):
        if character.topology != topology:
            raise UserError(f"IK path {p}: character {character.name!r} has another joint tree than path 0's")
        if path.ndim != 3 or path.shape[1:] != (hands, 3) or not path.shape[0] or not np.all(np.isfinite(path)):
            raise UserError(f"tip targets must be finite, shape (frames, {hands}, 3), got {path.shape} (path {p})")
    butts = None if butt_paths is None else [np.asarray(b, dtype=np.float64) for b in _per_path(butt_paths, count, "butt targets")]
    if butts is not None:
        for p, (b, t) in enumerate(zip(butts, tips)):
            if b.shape != t.shape or not np.all(np.isfinite(b)):
                raise UserError(f"butt targets must be finite with the tip targets' shape {t.shape}, got {b.shape} (path {p})")
    axes = [np.eye(3) if a is None else np.atleast_2d(np.asarray(a, dtype=np.float64))
            for a in _per_path(butt_axes, count, "butt axes")]
    butt_rows = 0 if butts is None else axes[0].shape[0]
    if butts is not None and any(a.shape != (butt_rows, 3) for a in axes):
        raise UserError(f"butt axes must be (k, 3) with one k for all paths, got {sorted({a.shape for a in axes})}")
    frames = np.array([t.shape[0] for t in tips])
    start = np.r_[0, np.cumsum(frames)[:-1]]
    postures = [np.broadcast_to(c.q_rest if x is None else np.asarray(x, np.float64), (f, n))
                for c, x, f in zip(characters, _per_path(postures, count, "postures"), frames)]
    sqrt_weight = np.sqrt([np.ones(n) if w is None else np.asarray(w, dtype=np.float64)
                           for w in _per_path(weights, count, "weights")])
    total = int(frames.sum())
    tip_all = np.concatenate(tips)
    butt_all = np.concatenate(butts) if butts is not None else np.zeros((1, hands, 3))
    s = settings
    device = wp.get_device(device)
    with wp.ScopedDevice(device):
        model = build_model(characters)
        lower = np.stack([c.joint_values("lower") for c in characters]) + LIMIT_MARGIN
        upper = np.stack([c.joint_values("upper") for c in characters]) - LIMIT_MARGIN

        def arr(x, dtype=float):
            return wp.array(np.ascontiguousarray(x, dtype=np.float32), dtype=dtype)

        kernel = ik_path_kernel(topology, butt_rows)
        q_out = wp.zeros((total, n), dtype=float)
        tip_out = wp.zeros((total, hands), dtype=wp.vec3)
        butt_out = wp.zeros((total, hands), dtype=wp.vec3)
        iterations = wp.zeros(count, dtype=int)
        values = {
            "joint_lower": arr(lower),
            "joint_upper": arr(upper),
            "frame_start": wp.array(start.astype(np.int32), dtype=int),
            "frame_count": wp.array(frames.astype(np.int32), dtype=int),
            "tip_target": arr(tip_all, wp.vec3),
            "butt_target": arr(butt_all, wp.vec3),
            "butt_axis": arr(np.stack(axes) if butt_rows else np.zeros((count, 1, 3)), wp.vec3),
            "posture": arr(np.concatenate(postures)),
            "sqrt_weight": arr(sqrt_weight),
            **{f.name: getattr(s, f.name) for f in fields(s)},
            "q_out": q_out,
            "tip_out": tip_out,
            "butt_out": butt_out,
            "iterations_out": iterations,
        }

        def launch(shard):
            offset, size = shard
            wp.launch(kernel, dim=size, inputs=kernel_arguments(kernel, {**values, "path_offset": offset}, model=model))

        shards = thread_shards(count, os.cpu_count() or 1) if device.is_cpu else [(0, count)]
        if len(shards) > 1:
            wp.load_module(kernel.module, device=device)  # compile once, before the threads start
            with ThreadPoolExecutor(max_workers=len(shards)) as pool:
                list(pool.map(launch, shards))
        else:
            launch(shards[0])
        q, tip, butt = (a.numpy().astype(np.float64) for a in (q_out, tip_out, butt_out))
        iterations = iterations.numpy()
    # every frame's errors at once, each along its path's butt axes; then each path's rows (views)
    tip_error = np.linalg.norm(tip_all - tip, axis=-1)
    if butts is None:
        butt_error = np.zeros((total, hands))
    else:
        along = np.matmul((butt_all - butt)[:, :, None, :], np.repeat(np.stack(axes), frames, axis=0)[:, None, :, :]
                          .swapaxes(-1, -2))[:, :, 0, :]
        butt_error = np.linalg.norm(along, axis=-1)
    cuts = np.cumsum(frames)[:-1]
    return [IKSolution(q=q_p, tip=tip_p, butt=butt_p, tip_error=tip_error_p, butt_error=butt_error_p, iterations=int(it))
            for q_p, tip_p, butt_p, tip_error_p, butt_error_p, it in zip(
                *(np.split(x, cuts) for x in (q, tip, butt, tip_error, butt_error)), iterations.tolist())]


def solve_ik(
    character: Character,
    tip_targets,
    *,
    butt_targets=None,
    butt_axes=None,
    posture=None,
    weights=None,
    iterations: int = 40,
    device=None,
) -> IKSolution:
    """Joint angles for a batch of independent frames (each solved from the posture on its own).

    Args:
        character: Whose joints are solved for.
        tip_targets: Tip-centre targets [m], shape (frame_count, hand_count, 3).
        butt_targets: Butt targets [m], same shape, or None (orientation left to the posture).
        butt_axes: Unit directions (k, 3) along which the butt task acts; default all three.
        posture: Null-space posture [rad], (dof_count,) or (frame_count, dof_count); default rest.
        weights: Per-DOF cost of motion [-], shape (dof_count,); default all 1.
        iterations: Most iterations per frame.
        device: Warp device.
    """
    tips = np.asarray(tip_targets, dtype=np.float64)
    frames = tips.shape[0] if tips.ndim == 3 else 0
    if not frames:
        raise UserError(f"tip targets must be finite, shape (frames, {character.hand_count}, 3), got {tips.shape}")
    posture = np.broadcast_to(character.q_rest if posture is None else np.asarray(posture, np.float64),
                              (frames, character.dof_count))
    butts = None if butt_targets is None else list(np.asarray(butt_targets, np.float64)[:, None])
    frames_solved = solve_ik_paths(character, list(tips[:, None]), butt_paths=butts, butt_axes=butt_axes,
                                   postures=list(posture[:, None]), weights=weights,
                                   settings=IKSettings(first_iterations=iterations, smoothing_sweeps=0), device=device)
    return IKSolution(**{f.name: np.concatenate([getattr(s, f.name) for s in frames_solved])
                         for f in fields(IKSolution) if f.name != "iterations"},
                      iterations=sum(s.iterations for s in frames_solved))


REACH_TOLERANCE = 1.0e-3
"""Largest tip miss [m] of a path that counts as within reach: at the edge of the workspace the
iterations may stop a fraction of a millimetre short (the reference keeps the designed tip path)."""


def check_reach(solution: IKSolution, character: Character, tips: np.ndarray, what: str,
                *, max_tip_error: float = REACH_TOLERANCE) -> None:
    """Raise :class:`UserError` naming the worst frame if a tip of ``solution`` misses its target
    ``tips`` [m] by more than ``max_tip_error`` [m]."""
    worst = solution.tip_error.max()
    if worst > max_tip_error:
        f = int(np.unravel_index(solution.tip_error.argmax(), solution.tip_error.shape)[0])
        raise UserError(f"{what}: character {character.name!r} (stature {character.params.get('stature')} m) cannot "
                        f"reach the stick-tip path: {worst * 1e3:.1f} mm off at frame {f}, tip target "
                        f"{np.round(tips[f], 3).tolist()} m; move the drum closer or change the stature")


@dataclass(frozen=True)
class PathTask:
    """One stick path to solve with :func:`solve_tasks` (the arguments of :func:`solve_ik_path`).

    Attributes:
        character: Whose joints are solved for.
        tip: Tip-centre path [m], shape (frame_count, hand_count, 3).
        butt: Butt path [m], same shape, or None (tip task only).
        butt_axes: Directions (k, 3) along which the butt task acts, or None (all three).
        posture: Null-space posture [rad], (dof_count,) or (frame_count, dof_count), or None (rest).
        weights: Per-DOF cost of motion [-], shape (dof_count,), or None (all 1).
        label: Who asks (starts the error message when the path is out of reach).
    """

    character: Character
    tip: np.ndarray
    butt: np.ndarray | None = None
    butt_axes: np.ndarray | None = None
    posture: np.ndarray | None = None
    weights: np.ndarray | None = None
    label: str = "IK"


def solve_tasks(tasks: list[PathTask], *, settings: IKSettings = IKSettings(), max_tip_error: float | None = REACH_TOLERANCE,
                device=None) -> list[IKSolution]:
    """:func:`solve_ik_paths` for paths of any joint trees and butt tasks: one launch for each joint
    tree and butt-task size.

    Raises:
        UserError: With ``max_tip_error`` [m], a path out of its character's reach (the message
            starts with the task's label).
    """
    groups: dict[tuple, list[int]] = {}
    for k, task in enumerate(tasks):
        rows = 0 if task.butt is None else 3 if task.butt_axes is None else np.atleast_2d(task.butt_axes).shape[0]
        groups.setdefault((task.character.topology, rows), []).append(k)
    solutions: list[IKSolution | None] = [None] * len(tasks)
    for (_, rows), members in groups.items():
        group = [tasks[k] for k in members]
        solved = solve_ik_paths([t.character for t in group], [t.tip for t in group],
                                butt_paths=[t.butt for t in group] if rows else None,
                                butt_axes=[t.butt_axes for t in group], postures=[t.posture for t in group],
                                weights=[t.weights for t in group], settings=settings, device=device)
        for k, task, solution in zip(members, group, solved):
            if max_tip_error is not None:
                check_reach(solution, task.character, np.asarray(task.tip), task.label, max_tip_error=max_tip_error)
            solutions[k] = solution
    return solutions


def solve_ik_path(
    character: Character,
    tip_targets,
    *,
    butt_targets=None,
    butt_axes=None,
    posture=None,
    weights=None,
    settings: IKSettings = IKSettings(),
    max_tip_error: float | None = REACH_TOLERANCE,
    what: str = "IK",
    device=None,
) -> IKSolution:
    """Joint angles for the frames of one stick path in time, kept on one smooth branch
    (:func:`solve_ik_paths` for one path; many: :func:`solve_tasks`).

    Args:
        character: Whose joints are solved for.
        tip_targets: Tip-centre path [m], shape (frame_count, hand_count, 3), frames in time order.
        butt_targets: Butt path [m], same shape, or None (tip task only).
        butt_axes: Directions (k, 3) along which the butt task acts; default all three.
        posture: Null-space posture [rad], (dof_count,) or (frame_count, dof_count); default rest.
        weights: Per-DOF cost of motion [-], shape (dof_count,); default all 1.
        settings: Iteration counts, tolerance and gains.
        max_tip_error: Largest tip miss [m] accepted; None: return whatever was reached.
        what: Who asks (starts the error message).
        device: Warp device.

    Raises:
        UserError: Targets of the wrong shape, or (with ``max_tip_error``) some tip target out of
            the character's reach.
    """
    task = PathTask(character, tip_targets, butt_targets, butt_axes, posture, weights, label=what)
    return solve_tasks([task], settings=settings, max_tip_error=max_tip_error, device=device)[0]
