"""Stroke planning: each note becomes a stroke of its limb that lands on the note's piece at the
note's time and speed; the limbs' tip paths between strokes, in whole arrays (docs/play.md §3).

A stroke k of a limb has an aim point ``Q_k`` (the tip centre at the impact, pressed ``depth_k``
into the surface), the surface normal ``n_k``, an impact time ``t_k`` and a speed ``v_k`` along
``−n_k``. Between two strokes the tip's height above the line between the aim points follows cubic
Hermite pieces in time:

* the rebound rises from the impact at ``u_k = REBOUND · v_k`` to the next stroke's preparation
  height ``H_{k+1} = height(v_{k+1})`` in ``2 H / u_k``, holds it, and the down-stroke falls from rest
  at ``H`` to ``−v_{k+1}`` in ``2 H / v_{k+1}`` (louder strokes start higher and arrive faster);
* when the interval is too short for that, one Hermite piece joins the rebound ``+u_k`` to the next
  impact's ``−v_{k+1}`` (fast runs and doubles: the stroke reuses the rebound).

The lateral move between the pieces (a smooth quintic) ends before the down-stroke, which falls
along the piece's normal; toward a higher piece the tip climbs in the move's first half, so that it
passes over that piece's edge rather than under it; toward a lower one it keeps its height until it
has left the kit's footprints it would pass under, the piece it leaves among them
(:func:`descent_start`), and descends from there. The timing, depth and speed corrections a rehearsal learns
(:mod:`warp_percussion.pipeline.play`) enter as each stroke's ``t_k``, ``depth_k`` and ``v_k``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CLEAR_MARGIN", "DESCENT_SPEED", "LATEST_DESCENT", "REBOUND", "SETTLE", "Footprints", "Strokes",
           "descent_start", "preparation_height", "smoothstep", "tip_paths"]

REBOUND = 1.0
"""Rebound speed of the reference after an impact, as a fraction of the impact speed."""

SETTLE = 0.15
"""Least time [s] a limb with a hold (:func:`tip_paths`) takes from a stroke back to it: the left foot
settling on a closed hi-hat pedal, 3 mm above its stop, without striking it again (in 80 ms, a
rebound's rise, it struck the stop a second time at 0.2–0.9 m/s, 45–65 ms after the chick)."""

CLEAR_MARGIN = 0.02
"""Margin [m] beyond a piece's rim the tip keeps before it descends below the piece's surface (the
arm's lag behind its plan, a few ms at 2–4 m/s)."""

_HEIGHT = {"hand": (0.03, 0.045, 0.40), "foot": (0.02, 0.025, 0.12)}
"""Preparation height [m] ``clip(a + b·v, a, top)`` of a hand's and a foot's stroke for speed v [m/s]."""


def preparation_height(speed, foot) -> np.ndarray:
    """Height [m] a stroke starts from for impact ``speed`` [m/s] (n,), by limb kind ``foot`` (n,) bool."""
    speed = np.asarray(speed, dtype=np.float64)
    out = np.empty_like(speed)
    for kind, mask in (("hand", ~np.asarray(foot)), ("foot", np.asarray(foot))):
        a, b, top = _HEIGHT[kind]
        out[mask] = np.clip(a + b * speed[mask], a, top)
    return out


@dataclass(frozen=True)
class Strokes:
    """The planned strokes of one take (every limb), sorted by limb then time.

    Attributes:
        time: Impact time [s], shape (k,).
        limb: Limb index (0 right hand, 1 left hand, 2 right foot, 3 left foot), shape (k,).
        point: Aim point of the tip centre [m] (on the surface plus the tip radius, minus depth), (k, 3).
        normal: Unit surface normal at the impact, (k, 3).
        speed: Impact speed [m/s] along −normal, shape (k,).
        height: Preparation height [m], shape (k,).
    """

    time: np.ndarray
    limb: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    speed: np.ndarray
    height: np.ndarray

    @property
    def count(self) -> int:
        return int(self.time.shape[0])


@dataclass(frozen=True)
class Footprints:
    """The kit's pieces a hand's path must not pass under: each piece's disc in its own plane.

    Attributes:
        center: Head or plate centre [m], (p, 3).
        normal: Unit surface normal, (p, 3).
        radius: Footprint radius [m]: the piece's radius, its hoop, the tip's radius and :data:`CLEAR_MARGIN`, (p,).
        level: Least height [m] of the tip centre above the piece's plane over its footprint: the hoop's
            top plus the tip's radius, (p,).
    """

    center: np.ndarray
    normal: np.ndarray
    radius: np.ndarray
    level: np.ndarray

    @staticmethod
    def of(kit, tip_radius: float) -> Footprints:
        """The footprints of ``kit``'s pieces that face up (drum heads and plates, not the kick's head
        nor the pedal's stop), for a tip of ``tip_radius`` [m]."""
        drums = [p.drum for p in kit.pieces if p.kind not in ("kick", "stop")]
        return Footprints(center=np.array([d.center for d in drums]).reshape(-1, 3),
                          normal=np.array([d.normal for d in drums]).reshape(-1, 3),
                          radius=np.array([d.radius + d.rim_radius for d in drums]) + tip_radius + CLEAR_MARGIN,
                          level=np.array([d.rim_height + d.rim_radius for d in drums]) + tip_radius)


def descent_start(start: np.ndarray, end: np.ndarray, pieces: Footprints) -> np.ndarray:
    """Fraction of the lateral move from aim point ``start`` to a lower ``end`` (k, 3) [m] before
    which the tip keeps ``start``'s height (k,): where the straight line between them leaves the last
    footprint it passes over below the piece's level (the piece it leaves included), 0 when it
    passes under none or does not go down; ``end`` inside a footprint does not count that piece."""
    d = end - start
    n = pieces.normal[None]  # (1, p, 3)
    a = start[:, None] - pieces.center[None]  # (k, p, 3): from each piece's centre, in its plane below
    a_in, d_in = a - np.sum(a * n, -1, keepdims=True) * n, d[:, None] - np.sum(d[:, None] * n, -1, keepdims=True) * n
    qa, qb = np.sum(d_in * d_in, -1), np.sum(a_in * d_in, -1)
    qc = np.sum(a_in * a_in, -1) - pieces.radius[None] ** 2
    disc = qb * qb - qa * qc
    with np.errstate(invalid="ignore", divide="ignore"):
        root = np.sqrt(np.maximum(disc, 0.0))
        w_in = np.clip((-qb - root) / qa, 0.0, 1.0)
        w_out = np.clip((-qb + root) / qa, 0.0, 1.0)
    crosses = (disc > 0) & (qa > 0) & (w_out > w_in) & (qc + 2 * qb + qa > 0)  # over it, and the end outside
    height = np.sum(a * n, -1)[..., None] + np.stack([w_in, w_out], -1) * np.sum(d[:, None] * n, -1)[..., None]
    under = crosses & (height.min(-1) < pieces.level[None])
    down = d[:, 2] < 0
    return np.where(down, np.max(np.where(under, w_out, 0.0), axis=1, initial=0.0), 0.0)


LATEST_DESCENT = 0.9
"""Latest lateral fraction of a move to a lower piece at which the tip starts down to it."""

DESCENT_SPEED = 8.0
"""Fastest [m/s] a hand's planned path descends to a lower piece (the quintic's peak, 1.875 × its mean)."""

_S = np.linspace(0.0, 1.0, 1025)
"""Time fractions of a move, to invert :func:`smoothstep` by interpolation."""


def _hermite(p0, m0, p1, m1, s, duration):
    """Cubic Hermite at ``s`` ∈ [0, 1] from value p0, slope m0 [per s] to p1, m1 over ``duration`` [s]."""
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * duration * m0 + (-2 * s3 + 3 * s2) * p1
            + (s3 - s2) * duration * m1)


def smoothstep(s):
    """The quintic 10s³ − 15s⁴ + 6s⁵ of ``s`` clipped to [0, 1]: 0 to 1, flat at both ends."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def tip_paths(strokes: Strokes, ready: np.ndarray, time: np.ndarray, hold: dict | None = None,
              pieces: Footprints | None = None) -> np.ndarray:
    """Every limb's tip-centre path [m] at ``time`` [s] (f,): shape (f, limb_count, 3).

    ``ready`` (limb_count, 3) [m] is where a limb without strokes waits. Before its first stroke a
    limb holds that stroke's preparation point; after its last it rebounds and holds. ``hold``
    ``{limb: (f, 3) [m]}``: where such a limb waits at each frame instead (the left foot's recorded
    pedal, :mod:`warp_percussion.performance.pedal`); a stroke's down-stroke blends from it and its
    rebound back to it by a quintic that leaves the impact's position and speed as planned.
    ``pieces``: the kit's footprints over which a hand moving to a lower piece keeps its height
    (:func:`descent_start`); without them it descends with the move.
    """
    time = np.asarray(time, dtype=np.float64)
    limbs = ready.shape[0]
    hold = hold or {}
    out = np.broadcast_to(ready, (time.shape[0], limbs, 3)).copy()
    for limb, points in hold.items():
        out[:, limb] = points
    for limb in range(limbs):  # a loop over the four limbs; every stroke and frame in whole arrays
        mine = strokes.limb == limb
        if not mine.any():
            continue
        t, q, n = strokes.time[mine], strokes.point[mine], strokes.normal[mine]
        v, h = strokes.speed[mine], strokes.height[mine]
        k = np.searchsorted(t, time, side="right") - 1  # the stroke before each frame (−1: none yet)
        before = k < 0
        after = k >= t.shape[0] - 1
        prev = np.clip(k, 0, t.shape[0] - 1)
        nxt = np.clip(k + 1, 0, t.shape[0] - 1)
        nxt = np.where(before, 0, nxt)
        t0 = np.where(before, -np.inf, t[prev])
        t1 = np.where(after, np.inf, t[nxt])
        height = h[nxt]  # the height of the coming stroke (after the last: the last one's)
        rebound = np.maximum(REBOUND * v[prev], 1.2)
        rise = np.where(before, 0.0, 2.0 * height / rebound)
        fall = np.where(after, 0.0, 2.0 * height / v[nxt])
        interval = t1 - t0
        held = interval >= rise + fall  # room to rise, hold and fall
        dt0 = time - t0
        dt1 = t1 - time
        with np.errstate(invalid="ignore", divide="ignore"):
            z_rise = _hermite(0.0, rebound, height, 0.0, np.clip(dt0 / rise, 0, 1), rise)
            z_fall = _hermite(height, 0.0, 0.0, -v[nxt], np.clip(1.0 - dt1 / fall, 0, 1), fall)
            z_held = np.where(dt0 < rise, z_rise, np.where(dt1 < fall, z_fall, height))
            s = np.clip(dt0 / interval, 0.0, 1.0)
            z_quick = _hermite(0.0, rebound, 0.0, -v[nxt], s, interval)
        z = np.where(held | before | after, z_held, z_quick)
        # the lateral move: from the last aim point to the next, done before the down-stroke
        move = np.where(held, np.maximum(interval - fall, 1e-9), 0.7 * interval)
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.where(before, 1.0, np.where(after, 0.0, np.clip(dt0 / move, 0.0, 1.0)))
        # up to a higher piece the tip climbs in the first half of the move: it passes over the
        # higher piece's edge, never under it; down to a lower one, with the kit's footprints, it
        # keeps its height until past those it would pass under (the piece it leaves among them),
        # or as long as DESCENT_SPEED allows, and descends from there to the end of a held stroke's
        # move or a quick stroke's impact (without them: with the move)
        up = q[nxt, 2] > q[prev, 2]
        w = smoothstep(s)[:, None]
        w_height = np.where(up, smoothstep(2.0 * s), w[:, 0])
        if pieces is not None and t.shape[0] > 1:
            lateral = np.zeros(t.shape[0])
            lateral[:-1] = np.minimum(descent_start(q[:-1], q[1:], pieces), LATEST_DESCENT)
            with np.errstate(invalid="ignore", divide="ignore"):
                end = np.where(held, move, interval)  # [s] after the stroke
                begin = np.interp(lateral, smoothstep(_S), _S)[prev] * move
                begin = np.clip(end - 1.875 * (q[prev, 2] - q[nxt, 2]) / DESCENT_SPEED, 0.0, begin)
                down = smoothstep((dt0 - begin) / (end - begin))
            w_height = np.where(up, w_height, np.where(before, 1.0, np.where(after, 0.0, down)))
        base = (1.0 - w) * q[prev] + w * q[nxt]
        base[:, 2] = (1.0 - w_height) * q[prev, 2] + w_height * q[nxt, 2]
        normal = (1.0 - w) * n[prev] + w * n[nxt]
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        out[:, limb] = base + z[:, None] * normal
        if limb in hold:  # the hold replaces the preparation point: fully while held, fading out to each impact
            with np.errstate(invalid="ignore", divide="ignore"):
                w = np.minimum(smoothstep(dt0 / np.maximum(rise, SETTLE)), smoothstep(dt1 / fall))
            w = np.where(held | before | after, w, 0.0)
            out[:, limb] += w[:, None] * (hold[limb] - base - height[:, None] * normal)
    return out
