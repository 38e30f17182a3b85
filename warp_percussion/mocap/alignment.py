"""Place a capture relative to the simulated character and drum: head plane, head centre, shoulders, scale.

A capture from any studio has its own origin, heading and performer. The alignment finds the
similarity transform ``x_world = c_sim + s · R (x_capture − c_capture)`` that lands the captured
strikes on the simulated head:

* **Head plane** (normal ``n``): given, or a least-squares plane through the tip centres at the
  strikes (the stroke minima) when they spread over the head, else the capture's up axis.
* **Contact point** ``c_capture``: the captured head centre (given, on the head surface) raised by
  the captured tip radius, or the mean tip centre at the strikes (the spot the performer played
  maps to the simulated ``target``). It maps to ``c_sim`` = the simulated target point on the head
  raised by the simulated tip radius, so tip centres at impact sit exactly one tip radius above the
  simulated head (heights above the contact plane scale by ``s``).
* **Shoulders**: given (points or marker tracks), or estimated per hand as the centre of the
  least-squares sphere through the stick-butt path (the pivot of the stroke; exact for strokes
  made at the shoulder with a locked elbow and wrist, biased toward the elbow for wrist-and-elbow
  strokes: give the shoulder then).
* **Rotation** ``R``: turns ``n`` onto the drum's normal, then about it so that the directions from
  the contact point to the shoulders match the simulated ones (in-plane Procrustes).
* **Scale** ``s``: given, or the ratio of the simulated to the captured reach at the strikes
  (distance from each shoulder to the contact point, summed over hands).

All positions in metres, capture axes already z up (see :func:`~.cleaning.axes_matrix`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..bodies.character import Character
from ..bodies.drum import Drum
from ..core.errors import UserError
from ..sim.kinematics import forward_kinematics
from .strikes import CaptureStrikes, find_strikes

__all__ = [
    "AlignmentReport",
    "MAX_PLANE_TILT",
    "MIN_PLANE_SPREAD",
    "SPHERE_RADIUS_RANGE",
    "STRIKE_HEIGHT_TOLERANCE",
    "align_capture",
    "fit_plane",
    "fit_sphere",
    "simulated_shoulders",
]

#: Strike points must spread this far [m] (RMS along their second principal axis) for a plane fit.
MIN_PLANE_SPREAD = 0.02
#: A fitted head normal may lean this far from the capture's up axis [rad] before it is refused.
MAX_PLANE_TILT = np.radians(45.0)
#: A strike's tip may sit this far above the fitted contact plane [m] (the second detection pass).
STRIKE_HEIGHT_TOLERANCE = 0.04
#: Plausible radius [m] of a butt path's fitted sphere (shoulder to stick butt).
SPHERE_RADIUS_RANGE = (0.15, 1.5)


@dataclass(frozen=True)
class AlignmentReport:
    """What the alignment estimated (capture coordinates unless said otherwise).

    Attributes:
        head_normal: Captured head normal, shape (3,); ``normal_source`` says how it was found.
        head_center: Captured contact point (tip centre level), shape (3,); ``center_source``.
        shoulders: Captured shoulder of each hand, shape (hand_count, 3); ``shoulder_source``.
        scale: Size ratio ``s`` (simulated / captured) [-]; ``scale_source``.
        rotation: ``R``, capture to world, shape (3, 3).
        translation: ``t`` of ``x_world = s R x_capture + t`` [m], shape (3,).
        plane_residual: RMS distance of the strike tips from the contact plane [m].
        sphere_residual: RMS distance of each butt path from its fitted sphere [m], shape
            (hand_count,); NaN where the shoulder was given.
        shoulder_error: Distance from each mapped captured shoulder to the simulated one [m],
            shape (hand_count,): how differently the two stand at the drum.
        strike_time: Captured strike times [s], shape (strike_count,), in time order.
        strike_hand: Hand of each strike, shape (strike_count,).
        strike_capture: Tip centre at each strike [m], capture coordinates, shape (strike_count, 3).
        strike_world: Point on the simulated head at each strike [m], shape (strike_count, 3).
        strike_speed: Captured approach speed along the head normal at each strike, in the world
            (scaled) [m/s], shape (strike_count,).
        strike_velocity: Captured approach velocity at each strike, in the world [m/s], shape
            (strike_count, 3).
    """

    head_normal: np.ndarray
    normal_source: str
    head_center: np.ndarray
    center_source: str
    shoulders: np.ndarray
    shoulder_source: tuple[str, ...]
    scale: float
    scale_source: str
    rotation: np.ndarray
    translation: np.ndarray
    plane_residual: float
    sphere_residual: np.ndarray
    shoulder_error: np.ndarray
    strike_time: np.ndarray
    strike_hand: np.ndarray
    strike_capture: np.ndarray
    strike_world: np.ndarray
    strike_speed: np.ndarray
    strike_velocity: np.ndarray

    def apply(self, points) -> np.ndarray:
        """Capture points [m], shape (..., 3), in the world frame."""
        return self.scale * np.asarray(points, dtype=np.float64) @ self.rotation.T + self.translation

    def to_dict(self) -> dict:
        """JSON-ready fields (for ``Reference.meta``)."""
        out = {}
        for key, value in self.__dict__.items():
            out[key] = value.tolist() if isinstance(value, np.ndarray) else (list(value) if isinstance(value, tuple) else value)
        return out

    def describe(self) -> str:
        """A few lines for people: what was estimated and the strikes found."""
        deg = np.degrees(np.arccos(np.clip((np.trace(self.rotation) - 1.0) / 2.0, -1.0, 1.0)))
        lines = [
            f"head normal   {_vec(self.head_normal, 3)} ({self.normal_source}); plane RMS {1e3 * self.plane_residual:.2f} mm",
            f"head centre   {_vec(self.head_center)} m ({self.center_source})",
        ]
        for h, (point, source) in enumerate(zip(self.shoulders, self.shoulder_source)):
            fit = "" if np.isnan(self.sphere_residual[h]) else f", sphere RMS {1e3 * self.sphere_residual[h]:.1f} mm"
            lines.append(f"shoulder {h}    {_vec(point)} m ({source}{fit}); "
                         f"{1e3 * self.shoulder_error[h]:.0f} mm from the simulated one after alignment")
        lines.append(f"scale         {self.scale:.4f} ({self.scale_source}); rotation {deg:.1f} deg; "
                     f"translation {_vec(self.translation)} m")
        lines.append(f"strikes       {self.strike_time.size} found")
        for k in range(self.strike_time.size):
            lines.append(f"  {k:3d}  t = {self.strike_time[k]:8.4f} s  hand {self.strike_hand[k]}  "
                         f"head point {_vec(self.strike_world[k])} m  {self.strike_speed[k]:.2f} m/s")
        return "\n".join(lines)


def _vec(v, digits: int = 4) -> str:
    return "(" + ", ".join(f"{x:.{digits}f}" for x in v) + ")"


def fit_plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares plane through ``points`` [m], shape (k, 3).

    Returns:
        centroid (3,), unit normal (3,) (sign arbitrary), singular values / sqrt(k) (3,) [m]
        (the RMS spread along each principal axis, smallest last: the plane's RMS residual).
    """
    centroid = points.mean(axis=0)
    _, spread, vt = np.linalg.svd(points - centroid, full_matrices=False)
    return centroid, vt[-1], spread / np.sqrt(points.shape[0])


def fit_sphere(points: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Least-squares sphere through ``points`` [m], shape (k, 3) (algebraic fit, then the RMS residual).

    Solves ``|p|² = 2 p·c + (r² − |c|²)`` for the centre ``c`` in the least-squares sense.

    Returns:
        centre (3,) [m], radius [m], RMS distance of the points from the sphere [m].
    """
    mean = points.mean(axis=0)
    p = points - mean  # centred for conditioning
    design = np.column_stack((2.0 * p, np.ones(len(p))))
    solution, *_ = np.linalg.lstsq(design, np.einsum("ij,ij->i", p, p), rcond=None)
    centre = solution[:3]
    radius = float(np.sqrt(max(solution[3] + centre @ centre, 0.0)))
    residual = float(np.sqrt(np.mean((np.linalg.norm(p - centre, axis=1) - radius) ** 2)))
    return centre + mean, radius, residual


def _skew(v: np.ndarray) -> np.ndarray:
    """The cross-product matrix ``[v]×`` (``[v]× x = v × x``), shape (3, 3)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector ``a`` to unit vector ``b``, shape (3, 3)."""
    v, c = np.cross(a, b), float(a @ b)
    if c < -1.0 + 1e-12:  # opposite: half a turn about any axis normal to a
        axis = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    k = _skew(v)
    return np.eye(3) + k + k @ k / (1.0 + c)


def _rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    k = _skew(axis)
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * k @ k


def _in_frame(points: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    return points @ rotation.T


def simulated_shoulders(character: Character) -> np.ndarray:
    """World position of each hand's shoulder (the first joint of its chain) [m], shape (hand_count, 3)."""
    fk = forward_kinematics(character, character.q_rest[None])
    roots = [character.topology.ancestors(body)[-1] for body in character.topology.stick_bodies]
    return fk.body_pos[0, roots]


def _find_all_strikes(tips: np.ndarray, rate: float, head_height: float | None, options: dict) -> list[CaptureStrikes]:
    return [find_strikes(tips[:, h], rate, head_height=head_height, **options) for h in range(tips.shape[1])]


def align_capture(
    tips: np.ndarray,
    butts: np.ndarray | None,
    rate: float,
    character: Character,
    drum: Drum,
    *,
    head_normal: Sequence[float] | None = None,
    head_center: Sequence[float] | None = None,
    shoulders: np.ndarray | None = None,
    scale: float | None = None,
    target: Sequence[float] = (0.0, 0.0),
    capture_tip_radius: float | None = None,
    strike_options: dict | None = None,
    source: str = "capture",
) -> AlignmentReport:
    """Estimate the capture-to-world transform and the captured strikes.

    Args:
        tips: Tip-centre tracks [m], capture coordinates (z up), shape (frames, hand_count, 3).
        butts: Stick-butt tracks [m], same shape, or None (then ``shoulders`` is required).
        rate: Capture rate [Hz].
        character: The simulated character (its shoulders, tip radius and hand count).
        drum: The simulated drum.
        head_normal: Captured head normal, shape (3,); default: estimated.
        head_center: Captured head centre on the head surface [m], shape (3,); default: estimated.
        shoulders: Captured shoulder of each hand [m], shape (hand_count, 3), with NaN rows for
            the hands to estimate; default: all estimated from the butt paths.
        scale: Size ratio (simulated / captured); default: the ratio of reach at the strikes.
        target: Head coordinates (x, y) [m] of the simulated point the captured centre maps to.
        capture_tip_radius: The captured stick's tip radius [m]; default: the simulated one's.
        strike_options: Extra arguments of :func:`~.strikes.find_strikes` (``min_interval``, ...).
        source: Name for messages.
    """
    tips = np.asarray(tips, dtype=np.float64)
    _, hands, _ = tips.shape
    if hands != character.hand_count:
        raise UserError(f"{source}: the capture has {hands} tracked stick(s) but character {character.name!r} has "
                        f"{character.hand_count} hand(s); pick another character or track")
    strike_options = dict(strike_options or {})
    sim_radius = np.array([s.tip_radius for s in character.sticks])
    cap_radius = sim_radius if capture_tip_radius is None else np.full(hands, float(capture_tip_radius))
    up = np.array([0.0, 0.0, 1.0])

    # 1. head plane: normal from the stroke minima of a first pass (heights along the capture's z)
    first = _find_all_strikes(tips, rate, None, strike_options)
    first_points = np.concatenate([s.positions for s in first])
    if first_points.shape[0] == 0:
        raise UserError(f"{source}: no strikes found in the tip track(s) (no sharp stroke minima); check the tip "
                        f"markers, tip_offset and up_axis, or lower min_speed")
    if head_normal is not None:
        normal, normal_source = np.asarray(head_normal, dtype=np.float64), "given"
        normal = normal / np.linalg.norm(normal)
    else:
        _, fitted, spread = fit_plane(first_points) if first_points.shape[0] >= 3 else (None, up, np.zeros(3))
        fitted = fitted if fitted @ up >= 0 else -fitted
        if first_points.shape[0] >= 3 and spread[1] >= MIN_PLANE_SPREAD:
            if np.arccos(np.clip(fitted @ up, -1, 1)) > MAX_PLANE_TILT:
                raise UserError(f"{source}: the strike points fit a head plane tilted "
                                f"{np.degrees(np.arccos(fitted @ up)):.0f} deg from the up axis; check up_axis or "
                                f"pass head_normal=[x, y, z]")
            normal, normal_source = fitted, "plane fit to the stroke minima"
        else:
            normal, normal_source = up, f"capture up axis (strikes spread {1e3 * spread[1]:.0f} mm, too little for a plane fit)"

    # 2. strikes again, heights along the normal, keeping minima near the contact plane
    to_normal = _rotation_between(normal, up)  # capture -> a frame whose z is the head normal
    local = _in_frame(tips, to_normal)
    first_local = np.concatenate([_in_frame(s.positions, to_normal) for s in first])
    level = float(np.median(first_local[:, 2]))
    strikes = _find_all_strikes(local, rate, level, {"height_tolerance": STRIKE_HEIGHT_TOLERANCE, **strike_options})
    hand = np.concatenate([np.full(s.times.size, h, np.int32) for h, s in enumerate(strikes)])
    times = np.concatenate([s.times for s in strikes])
    order = np.argsort(times, kind="stable")
    hand, times = hand[order], times[order]
    points_local = np.concatenate([s.positions for s in strikes])[order]
    velocities = _in_frame(np.concatenate([s.velocities for s in strikes])[order], to_normal.T)
    if times.size == 0:
        raise UserError(f"{source}: no strikes near the head plane; pass head_normal / head_center")
    points = _in_frame(points_local, to_normal.T)
    plane_residual = float(np.sqrt(np.mean((points_local[:, 2] - np.median(points_local[:, 2])) ** 2)))

    # 3. contact point (tip-centre level) of the captured head
    if head_center is not None:
        contact = np.asarray(head_center, dtype=np.float64) + cap_radius.mean() * normal
        center_source = "given"
    else:
        mean_local = points_local.mean(axis=0)
        mean_local[2] = np.median(points_local[:, 2])
        contact = _in_frame(mean_local, to_normal.T)
        center_source = "mean tip centre at the strikes"

    # 4. shoulders: given, or sphere centres of the butt paths
    given = np.full((hands, 3), np.nan) if shoulders is None else np.asarray(shoulders, dtype=np.float64)
    shoulder = np.empty((hands, 3))
    sphere_residual = np.full(hands, np.nan)
    shoulder_source = []
    for h in range(hands):
        if np.isfinite(given[h]).all():
            shoulder[h] = given[h]
            shoulder_source.append("given")
            continue
        if butts is None:
            raise UserError(f"{source}: hand {h}: the shoulder is neither given nor estimable (no stick-butt track); "
                            f"pass butt=... or shoulder=[x, y, z]")
        centre, radius, residual = fit_sphere(np.asarray(butts, dtype=np.float64)[:, h])
        if not SPHERE_RADIUS_RANGE[0] <= radius <= SPHERE_RADIUS_RANGE[1] or centre[2] < contact[2]:
            raise UserError(
                f"{source}: hand {h}: the stick-butt path does not outline a shoulder (best sphere: centre "
                f"{_vec(centre)} m, radius {radius:.3f} m, expected {SPHERE_RADIUS_RANGE[0]}–{SPHERE_RADIUS_RANGE[1]} m "
                f"above the head); pass shoulder=[x, y, z] (capture coordinates) or a shoulder marker"
            )
        shoulder[h], sphere_residual[h] = centre, residual
        shoulder_source.append("sphere fit to the stick-butt path")

    # 5. rotation: normal onto the drum's, then the in-plane heading of the shoulders
    sim_contact = drum.head_point(target[0], target[1]) + sim_radius.mean() * drum.normal
    sim_shoulder = simulated_shoulders(character)
    tilt = _rotation_between(normal, drum.normal)
    d_cap = (shoulder - contact) @ tilt.T
    d_sim = sim_shoulder - sim_contact
    flat = np.eye(3) - np.outer(drum.normal, drum.normal)
    a, b = d_cap @ flat, d_sim @ flat
    yaw = np.arctan2(np.sum(np.cross(a, b) @ drum.normal), np.sum(np.einsum("ij,ij->i", a, b)))
    rotation = _rotation_about(drum.normal, yaw) @ tilt

    # 6. scale: reach at the strikes
    if scale is None:
        s = float(np.linalg.norm(d_sim, axis=1).sum() / np.linalg.norm(d_cap, axis=1).sum())
        scale_source = "ratio of shoulder-to-head reach"
    else:
        s, scale_source = float(scale), "given"
    translation = sim_contact - s * rotation @ contact
    mapped_shoulder = s * shoulder @ rotation.T + translation

    # strikes on the simulated head: the mapped tip centre, projected onto the head plane
    world_tip = s * points @ rotation.T + translation
    on_head = world_tip - ((world_tip - drum.center) @ drum.normal)[:, None] * drum.normal
    world_velocity = s * velocities @ rotation.T
    return AlignmentReport(
        head_normal=normal, normal_source=normal_source,
        head_center=contact - cap_radius.mean() * normal, center_source=center_source,
        shoulders=shoulder, shoulder_source=tuple(shoulder_source),
        scale=s, scale_source=scale_source, rotation=rotation, translation=translation,
        plane_residual=plane_residual, sphere_residual=sphere_residual,
        shoulder_error=np.linalg.norm(mapped_shoulder - sim_shoulder, axis=1),
        strike_time=times, strike_hand=hand, strike_capture=points, strike_world=on_head,
        strike_speed=-world_velocity @ drum.normal, strike_velocity=world_velocity,
    )
