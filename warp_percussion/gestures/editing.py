"""Cartesian gesture editing: change where, how high, how fast and at what tempo a gesture strikes.

An :class:`Edit` is a handful of plain numbers (so a sweep can turn one gesture into hundreds of
variants). :func:`edit_reference` applies it to any :class:`~warp_percussion.bodies.reference.Reference`
— synthetic or captured — in the stick-tip space that the hybrid mode tracks, then re-solves the
joint angles for the character that is to play it (the same batched IK as the synthetic performer),
so the joint mode can play the edited gesture too. Passing a character of another size than the
performer's retargets the gesture: the tip path in the world is kept (the drum does not move) and
only the joint angles change.

The edits, in the order they act:

* **tempo** ``tempo_scale``: a piecewise-linear time warp anchored at the strikes; every strike
  ``t`` moves to ``t / tempo_scale`` (on the frame grid), and each stroke's phases keep their
  fractions of the stroke. The strike count is kept; striking speeds scale with the tempo.
* **striking speed** ``speed_scale``: a local time warp around each strike with slope
  ``speed_scale`` at the impact (heights and strike times kept), fading out within a sixth of the
  gap to the hand's neighbouring strikes.
* **stroke height** ``height_scale``: the tip's (and butt's) height above the head plane, measured
  from its contact height blended between strikes, is scaled (strikes keep touching; the striking
  speed scales with it, as a stroke from higher in the same time is faster).
* **impact point** ``impact_x``/``impact_y`` (every strike to one head point) and/or
  ``offset_x``/``offset_y`` (every strike shifted in the head plane): each strike's displacement is
  blended to the next with a quintic smootherstep (at rest at each strike), so the path between
  strikes stays smooth and each impact stays normal. The stick translates with its tip.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from ..bodies.character import Character
from ..bodies.drum import Drum
from ..bodies.reference import IntendedStrikes, Reference, sample_frames
from ..core.errors import UserError
from .ik import REACH_TOLERANCE, PathTask, solve_tasks
from .performer import (
    ARTICULATIONS,
    GRIPS,
    grip_weights_and_posture,
    rest_between,
)

__all__ = ["Edit", "EditedGesture", "SPEED_WARP_WIDTH", "design_edit", "edit_reference", "solve_edits"]

SPEED_WARP_WIDTH = 1.0 / 6.0
"""Width σ of the speed warp around a strike, as a fraction of the gap to the nearest strike of the
same hand (the warp ``(s − 1)·τ·exp(−(τ/σ)²)`` has died out to 1e-4 at half the gap)."""


@dataclass(frozen=True)
class Edit:
    """A Cartesian edit of a gesture; the defaults change nothing.

    Attributes:
        impact_x: New head coordinate x [m] of every strike (with ``impact_y``); None: keep.
        impact_y: New head coordinate y [m] of every strike; None: keep.
        offset_x: Shift [m] of every strike along the head's x axis (after ``impact_x``).
        offset_y: Shift [m] of every strike along the head's y axis.
        height_scale: Factor on the stroke height above the head [-].
        speed_scale: Factor on the striking speed at each impact [-] (0.25 … 3).
        tempo_scale: Factor on the tempo [-] (2: twice as fast), 0.25 … 4.
    """

    impact_x: float | None = None
    impact_y: float | None = None
    offset_x: float = 0.0
    offset_y: float = 0.0
    height_scale: float = 1.0
    speed_scale: float = 1.0
    tempo_scale: float = 1.0

    def __post_init__(self):
        for name, value in asdict(self).items():
            if value is None and name.startswith("impact"):
                continue
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise UserError(f"edit parameter {name!r} must be a finite number, got {value!r}")
        if (self.impact_x is None) != (self.impact_y is None):
            raise UserError("edit: give both 'impact_x' and 'impact_y' (head coordinates [m]) or neither")
        for name, low, high in (("height_scale", 0.0, 4.0), ("speed_scale", 0.25, 3.0), ("tempo_scale", 0.25, 4.0)):
            value = getattr(self, name)
            if not (low < value <= high if low == 0.0 else low <= value <= high):
                raise UserError(f"edit parameter {name!r} must be in {'(' if low == 0 else '['}{low}, {high}], "
                                f"got {value!r}")

    @property
    def moves_impacts(self) -> bool:
        return self.impact_x is not None or self.offset_x != 0.0 or self.offset_y != 0.0


def _speed_warp(t: np.ndarray, strikes: np.ndarray, scale: float, end: float) -> np.ndarray:
    """Source times of a local warp with slope ``scale`` at each strike time (fixed points)."""
    if scale == 1.0 or strikes.size == 0:
        return t
    edges = np.r_[-np.inf, strikes, np.inf]
    gap = np.minimum(np.minimum(strikes - edges[:-2], edges[2:] - strikes), np.maximum(end, 1e-3))
    sigma = SPEED_WARP_WIDTH * gap
    tau = t[:, None] - strikes[None, :]
    return t + (scale - 1.0) * np.sum(tau * np.exp(-((tau / sigma) ** 2)), axis=1)


@dataclass(frozen=True)
class EditedGesture:
    """An edited gesture before its joint angles are solved: the path to solve and the reference's
    other parts (see :func:`design_edit`)."""

    task: PathTask
    rate: float
    strikes: IntendedStrikes
    name: str
    meta: dict


def edit_reference(reference: Reference, drum: Drum, character: Character, edit: Edit) -> Reference:
    """``reference`` edited by ``edit`` and re-solved for ``character`` (see :func:`design_edit`; many
    at once: :func:`solve_edits`)."""
    return solve_edits([design_edit(reference, drum, character, edit)])[0]


def solve_edits(gestures: list[EditedGesture], *, labels: list[str] | None = None,
                strict: bool = True) -> list[Reference]:
    """The references of edited gestures, their joint angles solved in one batched IK per joint tree;
    each records its largest tip miss as ``meta["ik_tip_error_max"]`` [m].

    Raises:
        UserError: ``strict`` and a path out of its character's reach (see
            :func:`~warp_percussion.gestures.performer.perform_designs`), the message starting with
            the gesture's label (default ``edit``).
    """
    labels = labels or ["edit"] * len(gestures)
    solved = solve_tasks([replace(g.task, label=label) for g, label in zip(gestures, labels)],
                         max_tip_error=REACH_TOLERANCE if strict else None)
    return [Reference(rate=g.rate, q=s.q, tip=g.task.tip, butt=s.butt, strikes=g.strikes, name=g.name,
                      meta={**g.meta, "ik_tip_error_max": float(s.tip_error.max())})
            for g, s in zip(gestures, solved)]


def design_edit(reference: Reference, drum: Drum, character: Character, edit: Edit) -> EditedGesture:
    """``reference`` edited by ``edit``, to be re-solved for ``character`` (:func:`solve_edits`).

    Args:
        reference: Any reference with intended strikes.
        drum: The drum its strikes land on.
        character: Who plays the edited gesture: the performer itself, or a character of another
            size (retargeting). Its joint angles are solved so that its FK reproduces the edited
            tip path within 1 mm (``REACH_TOLERANCE``; typically 0.05 mm).
        edit: The edit.

    Returns:
        The edited gesture: same rate, frames covering the edited gesture (at least the original
        length), intended strikes at their new times, points and speeds; solved, the joint angles
        reproduce the edited tip path within 1 mm (``REACH_TOLERANCE``; typically 0.05 mm).

    Raises:
        UserError: Hand counts differ or a moved strike falls off the head.
    """
    if reference.hand_count != character.hand_count:
        raise UserError(f"edit: the reference has {reference.hand_count} hand(s) but character {character.name!r} "
                        f"has {character.hand_count}")
    rate, strikes = reference.rate, reference.strikes
    n = drum.normal
    f = edit.tempo_scale
    # tempo: anchors at the strikes (on the frame grid), plus the start and the end
    new_times = np.round(strikes.time / f * rate) / rate
    old_end = reference.duration
    anchors_old, keep = np.unique(np.r_[0.0, strikes.time, old_end], return_index=True)
    anchors_new = np.r_[0.0, new_times, old_end / f][keep]
    anchors_new, keep = np.unique(anchors_new, return_index=True)
    anchors_old = anchors_old[keep]
    duration = max(old_end, anchors_new[-1])
    frames = math.ceil(duration * rate - 1e-9) + 1
    t_new = np.arange(frames) / rate
    t_old = np.interp(t_new, anchors_new, anchors_old)
    tip = np.zeros((frames, character.hand_count, 3))
    butt = None if reference.butt is None else np.zeros_like(tip)
    surface = strikes.position.copy()
    for h in range(character.hand_count):
        mine = strikes.hand == h
        times = strikes.time[mine]
        source = _speed_warp(t_old, times, edit.speed_scale, old_end)
        paths = [reference.tip[:, h]] + ([] if butt is None else [reference.butt[:, h]])
        sampled = [sample_frames(p, rate, source) for p in paths]
        if times.size:
            at_strike = [sample_frames(p, rate, times) for p in paths]
            for path, contact in zip(sampled, at_strike):  # stroke height above the blended contact height
                base = rest_between(contact @ n, times, source)
                path += ((edit.height_scale - 1.0) * (path @ n - base))[:, None] * n
            if edit.moves_impacts:
                centres = at_strike[0]
                xy = drum.head_coordinates(strikes.position[mine])[:, :2]
                if edit.impact_x is not None:
                    xy[:] = (edit.impact_x, edit.impact_y)
                xy += (edit.offset_x, edit.offset_y)
                tip_radius = character.sticks[h].tip_radius
                r = np.linalg.norm(xy, axis=1)
                if (r + tip_radius).max() > drum.radius - drum.rim_radius:
                    raise UserError(f"edit: a moved strike lands at r = {r.max():.3f} m, off the head (radius "
                                    f"{drum.radius:.3f} m, tip clear of the rim); move impact_x/impact_y or the "
                                    f"offsets inward")
                surface[mine] = drum.head_point(xy[:, 0], xy[:, 1])
                shift = rest_between(surface[mine] + tip_radius * n - centres, times, source)
                for path in sampled:
                    path += shift
        tip[:, h] = sampled[0]
        if butt is not None:
            butt[:, h] = sampled[1]
    grip = reference.meta.get("grip")
    articulation = ARTICULATIONS.get(reference.meta.get("articulation"))
    if grip in GRIPS:
        weights, posture = grip_weights_and_posture(character, grip, arm_drive=articulation.arm_drive if articulation else 0.0)
    else:
        weights, posture = np.ones(character.dof_count), character.q_rest
    if reference.q.shape[1] == character.dof_count:  # keep the gesture's own joint style
        posture = np.where(character.actuated, sample_frames(reference.q, rate, t_old), character.q_rest)
    speed = edit.height_scale * edit.speed_scale * f
    edited = IntendedStrikes(time=new_times, position=surface, hand=strikes.hand.copy(),
                             velocity=strikes.velocity * speed)
    meta = {**reference.meta, "edit": asdict(edit),
            "edited_for": {"name": character.name, "stature": character.params.get("stature")}}
    task = PathTask(character, tip, butt, n[None], posture, weights, label="edit")
    return EditedGesture(task=task, rate=rate, strikes=edited, name=f"{reference.name}-edited", meta=meta)
