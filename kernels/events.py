"""Strike events, detected inside the step kernel.

A stick's contact with a piece (the drum, or one of a kit's pieces) opens an event in the variant's
fixed-capacity buffer; re-contacts of the same stick and piece within ``merge_gap`` seconds of the
last contact (chatter, a buzz) belong to the same event and are counted as ``bounces``. A full
buffer counts the event in ``overflow`` instead (never silently dropped). While an event is open the normal force is written to its force window at the contact
sub-step rate.

The onset lies inside the sub-step grid: at the first sub-step found in contact, at ``time``, the
tip has penetrated ``δ`` at approach speed ``v_n``, so it crossed the surface ``lead = δ / v_n``
earlier (clamped to one sub-step ``h``; 0 when ``v_n ≤ 0``) and the onset is ``time − lead``
(docs/physics.md §6). The force window stays on the grid: its sample 0 is the force at ``time``,
``onset + lead``.
"""


import warp as wp

from .contact import SURFACE_HEAD, SURFACE_RIM

__all__ = ["StrikeEvent", "StrikeTracker", "track_strike"]

wp.set_module_options({"enable_backward": False})


@wp.struct
class StrikeEvent:
    """One strike. Positions are of the tip at the first contact sub-step (``onset + lead``)."""

    onset: float
    """Time the tip crossed the surface [s], interpolated inside the first contact sub-step."""
    lead: float
    """Time [s] from the onset to the first contact sub-step, in ``[0, h]``: force window sample 0."""
    x: float
    """Head coordinate along the head's u axis [m]."""
    y: float
    """Head coordinate along the head's v axis [m]."""
    point: wp.vec3
    """Contact point in the world frame [m]."""
    velocity: float
    """Tip speed toward the head plane at the first contact sub-step [m/s] (> 0 approaching)."""
    peak_force: float
    """Largest normal force [N]."""
    impulse: float
    """Normal impulse [N·s] over the event."""
    duration: float
    """Length of the first continuous contact [s]."""
    surface: int
    """0: head only, 1: the rim was touched."""
    hand: int
    """Stick (hand) index."""
    piece: int
    """Index of the struck piece (0 for a single drum)."""
    bounces: int
    """Re-contacts merged into this event."""
    first_open: int
    """1 while the first contact lasts (internal)."""


@wp.struct
class StrikeTracker:
    """Detector state of one stick on one piece, kept between launches."""

    slot: int
    """Buffer slot of the open event; −1: none open; −2: open but overflowed."""
    touching: int
    """1 if the stick touched the drum at the previous sub-step."""
    last_contact: float
    """End time of the last contact sub-step [s]."""


@wp.func
def track_strike(
    events: wp.array2d[StrikeEvent],
    event_count: wp.array[int],
    event_overflow: wp.array[int],
    trackers: wp.array2d[StrikeTracker],
    force_window: wp.array3d[float],
    variant: int,
    hand: int,
    piece: int,
    piece_count: int,
    time: float,
    h: float,
    force_rate: float,
    merge_gap: float,
    normal_force: float,
    rim_touched: int,
    local: wp.vec3,
    point: wp.vec3,
    approach_speed: float,
    depth: float,
):
    """Advance the detector of stick ``hand`` on ``piece`` (of ``piece_count``) over one (sub-)step
    ``[time, time + h)`` [s].

    Only needs calling while the tip is close to the drum: an event closes lazily, when the next
    contact comes more than ``merge_gap`` after its last one.

    ``normal_force`` [N] is the piece's force along its normal (> 0: touching), ``local`` the
    tip centre in the piece's coordinates, ``point`` the contact point [m], ``approach_speed`` [m/s]
    and ``depth`` [m] the tip's penetration (both at ``time``; they place a new event's onset).
    """
    index = hand * piece_count + piece
    tracker = trackers[variant, index]
    if normal_force > 0.0:
        if tracker.slot != -1 and time - tracker.last_contact > merge_gap:
            tracker.slot = -1  # the previous event ended merge_gap after its last contact
        if tracker.slot == -1:
            slot = event_count[variant]
            if slot < events.shape[1]:
                lead = float(0.0)
                if approach_speed > 0.0:
                    lead = wp.min(wp.max(depth, 0.0) / approach_speed, h)
                e = StrikeEvent()
                e.onset = time - lead
                e.lead = lead
                e.x = local[0]
                e.y = local[1]
                e.point = point
                e.velocity = approach_speed
                e.peak_force = 0.0
                e.impulse = 0.0
                e.duration = 0.0
                e.surface = SURFACE_HEAD
                e.hand = hand
                e.piece = piece
                e.bounces = 0
                e.first_open = 1
                events[variant, slot] = e
                event_count[variant] = slot + 1
                tracker.slot = slot
            else:
                event_overflow[variant] = event_overflow[variant] + 1
                tracker.slot = -2
        elif tracker.slot >= 0 and tracker.touching == 0:
            e = events[variant, tracker.slot]
            e.bounces = e.bounces + 1
            events[variant, tracker.slot] = e
        if tracker.slot >= 0:
            e = events[variant, tracker.slot]
            e.peak_force = wp.max(e.peak_force, normal_force)
            e.impulse = e.impulse + normal_force * h
            if e.first_open == 1:
                e.duration = e.duration + h
            if rim_touched == 1:
                e.surface = SURFACE_RIM
            sample = int((time - (e.onset + e.lead)) * force_rate + 0.5)
            if sample < force_window.shape[2]:
                force_window[variant, tracker.slot, sample] = normal_force
            events[variant, tracker.slot] = e
        tracker.touching = 1
        tracker.last_contact = time + h
    else:
        if tracker.touching == 1 and tracker.slot >= 0:
            e = events[variant, tracker.slot]
            e.first_open = 0
            events[variant, tracker.slot] = e
        tracker.touching = 0
    trackers[variant, index] = tracker
