"""Capture-like stick-tip tracks generated from the physics of a stroke, with the signatures of real takes.

No capture data may go into the repository, so the tests make their own, with the statistics measured
on real takes (a timpanist's mallet-head tracks at 250 Hz; issue 13):

* in flight the tip moves on an arc about the grip (a stick turning about the hand held ``GRIP``
  behind and above the tip) while the hand carries it sideways 100-200 mm per stroke, so strokes
  arrive partly tangentially;
* in contact the head decelerates the tip along its normal with a half-sine pulse (a compliant felt
  head and mallet): peak deceleration 100-250 m/s², turning the normal approach speed into the
  rebound speed; the tangential velocity carries through;
* between contacts the tip follows the minimum-jerk (quintic) path that joins one contact's exit
  to the next one's entry, positions, velocities and (zero) accelerations matching; a *prepared*
  take (``Style.lift``: a timpanist's 4-8 strokes per 10 s) instead rises from each rebound to rest
  at the stroke's top and starts its down-stroke from there, the hand sweeping sideways from rest
  into each impact and out of it back to rest;
* each stroke's lowest point sits at its own height, spread over ``level_spread`` (head deflection,
  strokes at different spots of a curved head);
* a *bouncing* take (``Style.bounce``) throws the mallet up 2-5 cm after each rebound and brings it back
  toward the head, to rest 1-2 cm above that stroke's lowest point 150-250 ms later (a timpani mallet's
  flexible shaft and the timpanist's wrist), before it rises to the top;
* the marker shakes after each impact (shaft vibration, a decaying 60 Hz wobble of 1 mm: chatter),
  carries 0.3 mm of noise, and loses a few frames away from the impacts (gaps).

Each :class:`Take` also records the truth: impact times, points and approach velocities.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace

import numpy as np

#: The grip relative to the tip at impact [m]: behind (toward the player, -x) and above.
GRIP = np.array([-0.30, 0.0, 0.15])
#: Marker noise [m] (standard deviation per coordinate).
NOISE = 3.0e-4
#: Shaft vibration after an impact: amplitude [m], frequency [Hz], decay time [s].
WOBBLE = (1.0e-3, 60.0, 0.015)


@dataclass(frozen=True)
class Style:
    """Ranges (low, high) a take's strokes are drawn from, uniformly.

    Attributes:
        interval: Time between impacts [s].
        normal_speed: Approach speed along the head normal just before contact [m/s].
        total_speed: Approach speed in any direction [m/s] (at least the normal speed).
        rebound: Rebound speed along the normal just after contact [m/s].
        deceleration: Peak deceleration in contact [m/s²].
        travel: Sideways travel of the hand per stroke [m] (alternating in direction).
        level_spread: Spread of the strokes' lowest points [m] (full width).
        lift: Height of each stroke's top above the head [m], for a prepared take (None: the exit of one
            contact joins the next one's entry directly).
        down_time: Length of a prepared stroke's down-stroke from rest at its top [s].
        bounce: For a prepared take, how far above its lowest point [m] the tip comes back down after each
            rebound (None: it rises straight to the top): the mallet bounces twice, thrown up
            ``bounce_height`` [m] by the head, then back toward it (the shaft's flex, the wrist), at rest
            there ``bounce_time`` [s] after the apex, before it rises to the top (at half the pace of a
            rise straight from the rebound).
        bounce_height: See ``bounce``.
        bounce_time: See ``bounce``.
    """

    interval: tuple[float, float]
    normal_speed: tuple[float, float]
    total_speed: tuple[float, float]
    rebound: tuple[float, float]
    deceleration: tuple[float, float] = (100.0, 250.0)
    travel: tuple[float, float] = (0.10, 0.20)
    level_spread: float = 0.04
    lift: tuple[float, float] | None = None
    down_time: tuple[float, float] = (0.25, 0.4)
    bounce: tuple[float, float] | None = None
    bounce_height: tuple[float, float] = (0.02, 0.05)
    bounce_time: tuple[float, float] = (0.15, 0.25)


#: The staccato take: strokes arrive mostly sideways (vertical 0.15-0.7 m/s, total 1.2-1.9 m/s) and
#: rebound upward at 2.4-3.8 m/s.
STACCATO = Style(interval=(0.30, 0.42), normal_speed=(0.15, 0.7), total_speed=(1.2, 1.9), rebound=(2.4, 3.8))
#: A legato take: captured approach speeds 1.4-1.9 m/s, mostly along the normal, softer rebounds.
LEGATO = Style(interval=(0.36, 0.5), normal_speed=(1.4, 1.9), total_speed=(1.5, 2.1), rebound=(1.2, 2.0),
               travel=(0.04, 0.08), level_spread=0.03)
#: The real takes' own pace (DESIGN §5): 4-8 strokes per 10 s, each prepared from rest 12-25 cm above the
#: head, staccato approach and rebound, lowest points spread over 5 cm.
PREPARED_STACCATO = Style(interval=(1.25, 2.5), normal_speed=(0.15, 0.7), total_speed=(1.2, 1.9), rebound=(2.4, 3.8),
                          level_spread=0.05, lift=(0.12, 0.25))
#: The prepared staccato take whose mallet comes back toward the head after each rebound, to 1-2 cm above the
#: stroke's lowest point (the lowest points spread over 5 cm, so some returns lie below others' level).
PREPARED_BOUNCING = replace(PREPARED_STACCATO, bounce=(0.01, 0.02))
#: A prepared legato take: 1.2-1.9 m/s mostly along the normal (total up to 1.9 m/s), lowest points over 5 cm.
PREPARED_LEGATO = Style(interval=(1.25, 2.5), normal_speed=(1.2, 1.7), total_speed=(1.3, 1.9), rebound=(2.4, 3.8),
                        travel=(0.10, 0.20), level_spread=0.05, lift=(0.12, 0.25))


@dataclass(frozen=True)
class Take:
    """A generated take in world coordinates, z along the head normal.

    Attributes:
        rate: Sampling rate [Hz].
        tip: Marker track [m], shape (frames, 3), noisy, NaN in the gaps.
        clean: The same without noise, wobble or gaps, shape (frames, 3).
        impact_time: Time of each stroke's lowest point [s], shape (strokes,).
        impact_point: Tip at each lowest point [m], shape (strokes, 3).
        approach_velocity: Tip velocity as contact begins [m/s], shape (strokes, 3).
        deceleration: Peak deceleration of each contact [m/s²], shape (strokes,).
    """

    rate: float
    tip: np.ndarray
    clean: np.ndarray
    impact_time: np.ndarray
    impact_point: np.ndarray
    approach_velocity: np.ndarray
    deceleration: np.ndarray

    @property
    def time(self) -> np.ndarray:
        return np.arange(self.tip.shape[0]) / self.rate


def _quintic(t: np.ndarray, t0: float, t1: float, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Minimum-jerk path from (position, velocity) ``start`` at t0 to ``end`` at t1, zero accelerations at both
    ends; ``start``/``end`` shape (2, dims); returns shape (len(t), dims)."""
    h = t1 - t0
    s = ((t - t0) / h)[:, None]
    (p0, v0), (p1, v1) = start, end
    h00, h10 = 1 - 10 * s**3 + 15 * s**4 - 6 * s**5, s - 6 * s**3 + 8 * s**4 - 3 * s**5
    h01, h11 = 10 * s**3 - 15 * s**4 + 6 * s**5, -4 * s**3 + 7 * s**4 - 3 * s**5
    return h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1


def _arc_x(z: np.ndarray, grip_x: float, grip_z: float, radius: float) -> np.ndarray:
    """x of a tip at height z on a circle of ``radius`` about the grip (the stick turning about the hand)."""
    return grip_x + np.sqrt(np.maximum(radius**2 - (z - grip_z) ** 2, 0.0))


def generate_take(style: Style, *, head: np.ndarray, strokes: int = 8, rate: float = 250.0, seed: int = 0,
                  lead_in: float = 0.4, gaps: int = 2) -> Take:
    """A take of ``strokes`` strokes on a head whose contact level (tip centre) is ``head`` [m] (z up).

    The normal (z) motion is built contact by contact (half-sine deceleration pulses) and joined by
    quintics; the hand's sideways (y) travel likewise; x follows the arc about the grip.
    """
    rng = np.random.default_rng(seed)

    def draw(bounds: tuple[float, float]) -> np.ndarray:
        return rng.uniform(*bounds, strokes)

    impacts = lead_in + np.concatenate(([0.0], np.cumsum(draw(style.interval)[1:])))
    v_n, v_up, peak = draw(style.normal_speed), draw(style.rebound), draw(style.deceleration)
    total = np.maximum(draw(style.total_speed), v_n)
    level = head[2] + rng.uniform(-0.5, 0.5, strokes) * style.level_spread
    side = head[1] + 0.5 * np.where(np.arange(strokes) % 2, 1.0, -1.0) * draw(style.travel)  # left, right, ...
    if style.lift is not None:
        top, down = head[2] + draw(style.lift), draw(style.down_time)
    if style.bounce is not None:
        gap, bounce_height, bounce_time = draw(style.bounce), draw(style.bounce_height), draw(style.bounce_time)
    radius = float(np.linalg.norm(GRIP[[0, 2]]))
    grip_z = head[2] + GRIP[2]
    # the arc makes x move with z: dx/dz at the head; the sideways speed takes the rest of the total speed
    slope = (level - grip_z) / np.sqrt(radius**2 - (level - grip_z) ** 2)
    u = np.sqrt(np.maximum(total**2 - v_n**2 * (1.0 + slope**2), 0.0)) * np.sign(np.diff(side, prepend=side[0] - (side[1] - side[0])))

    # contact k: half-sine deceleration of length T from -v_n to +v_up; the lowest point where v = 0
    duration = np.pi * (v_n + v_up) / (2.0 * peak)
    tau_low = duration / np.pi * np.arccos(1.0 - v_n * np.pi / (peak * duration))

    def contact_z(tau, k):  # height relative to contact start
        return -v_n[k] * tau + peak[k] * duration[k] / np.pi * (tau - duration[k] / np.pi * np.sin(np.pi * tau / duration[k]))

    start = impacts - tau_low
    z_start = level - contact_z(tau_low, np.arange(strokes))
    end = start + duration
    z_end = z_start + contact_z(duration, np.arange(strokes))
    frames = int(np.ceil((impacts[-1] + lead_in) * rate)) + 1
    t = np.arange(frames) / rate
    z, y = np.empty(frames), np.empty(frames)

    def _rise(k, height):  # knots from contact k's exit up to rest at ``height`` (bouncing back first)
        knots, t0, z0, speed = [], end[k], z_end[k], v_up[k]
        if style.bounce is not None:
            apex = t0 + 2.0 * bounce_height[k] / speed
            low = (apex + bounce_time[k], level[k] + gap[k])
            knots += [(apex, np.array([z0 + bounce_height[k], 0.0])), (low[0], np.array([low[1], 0.0]))]
            t0, z0 = low
            speed /= 2.0  # from rest, gently (a sharp turn there would be an impact)
        return knots + [(t0 + 2.0 * (height - z0) / speed, np.array([height, 0.0]))]

    rest_z, rest_y = np.array([head[2] + 0.15, 0.0]), np.array([head[1], 0.0])
    z_knots, y_knots = [(0.0, rest_z)], [(0.0, rest_y)]
    for k in range(strokes):
        y_in, y_out = side[k] - u[k] * tau_low[k], side[k] + u[k] * (duration[k] - tau_low[k])
        if style.lift is not None:  # down from rest at the top (risen to after the last rebound); swept in from rest
            if k:
                z_knots += _rise(k - 1, top[k])
            z_knots.append((start[k] - down[k], np.array([top[k], 0.0])))
            sweep = min(0.5 * abs(side[k] - side[k - 1] if k else side[1] - side[0]) / max(abs(u[k]), 1e-9), down[k])
            y_knots.append((start[k] - sweep, np.array([y_in - u[k] * sweep / 2.0, 0.0])))
        z_knots.append((start[k], np.array([z_start[k], -v_n[k]])))
        z_knots.append((end[k], np.array([z_end[k], v_up[k]])))
        y_knots.append((start[k], np.array([y_in, u[k]])))
        y_knots.append((end[k], np.array([y_out, u[k]])))
        if style.lift is not None:  # swept out to rest
            y_knots.append((end[k] + sweep, np.array([y_out + u[k] * sweep / 2.0, 0.0])))
    if style.lift is not None:
        z_knots += _rise(strokes - 1, top[-1])
    z_knots.append((t[-1] + 1.0 / rate, rest_z))
    y_knots.append((t[-1] + 1.0 / rate, rest_y))
    for path, knots in ((z, z_knots), (y, y_knots)):
        for (t0, p0), (t1, p1) in itertools.pairwise(knots):
            span = (t >= t0) & (t < t1)
            path[span] = _quintic(t[span], t0, t1, p0[:, None], p1[:, None])[:, 0]
    for k in range(strokes):  # the contacts themselves (y moves on at the sideways speed)
        span = (t >= start[k]) & (t < end[k])
        z[span] = z_start[k] + contact_z(t[span] - start[k], k)
    x = _arc_x(z, head[0] + GRIP[0], grip_z, radius)  # the hand does not move fore and aft
    clean = np.stack((x, y, z), axis=1)

    points = np.stack([np.interp(impacts, t, clean[:, d]) for d in range(3)], axis=1)
    slope_start = -(z_start - grip_z) / np.sqrt(radius**2 - (z_start - grip_z) ** 2)  # dx/dz on the arc
    velocity = np.stack((-v_n * slope_start, u, -v_n), axis=1)
    wobble = np.zeros(frames)
    amplitude, frequency, decay = WOBBLE
    for k in range(strokes):
        after = np.clip(t - end[k], 0.0, None)
        wobble += np.where(t > end[k], amplitude * np.exp(-after / decay) * np.sin(2 * np.pi * frequency * after), 0.0)
    tip = clean + np.column_stack((np.zeros(frames), np.zeros(frames), wobble)) + rng.normal(0.0, NOISE, clean.shape)
    far = np.flatnonzero(np.abs(t[:, None] - impacts[None, :]).min(axis=1) > 0.05)
    for g in rng.choice(far[(far > 10) & (far < frames - 10)], gaps, replace=False):
        tip[g : g + 4] = np.nan
    return Take(rate, tip, clean, impacts, points, velocity, peak)
