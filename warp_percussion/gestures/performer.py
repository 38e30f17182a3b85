"""The synthetic performer: mocap-like references of strokes designed in Cartesian space.

A performer (a :class:`~warp_percussion.bodies.character.Character`, whose size may differ from the
simulated one) plays a score of strokes on a drum. Each stroke has four phases — preparation (the
stick waits or lifts at its stroke height), down-stroke (it accelerates onto the head), impact and
rebound — and is designed as a stick-tip path in the drum's head frame:

* in the plane of the head the tip glides smoothly (quintic) from one impact point to the next,
  and as it rises it moves on an arc about the grip (:func:`grip_arc`) and sideways: a stroke
  arrives slanted, travels on sideways through the impact and swings back over the gap
  (:func:`stroke_sway`; the articulation's slant times the grip's sway, :func:`grip_sway`: French
  (forearm-driven) mf strokes loop 68-108 mm sideways, American ones about 0.58 of that, German
  ones, lifted by the wrist and swung by its deviation, a third), as captured strokes do;
* along the head normal its height ``h`` above the contact position is a chain of quintic Hermite
  segments: at an impact ``h = 0`` and the tip arrives at the striking speed ``v`` of the note's
  dynamics, leaves at ``rebound · v``, rises to where the articulation lets it stop, holds, lifts
  to the next note's stroke height and falls onto the head again (a throw of duration ``2H/v``).

At each intended strike the tip centre sits exactly at the surface point plus one tip radius along
the head normal (for the rim: on top of the hoop). Strike times lie on the capture's frame grid,
so a frame holds each contact instant, as in a 250 Hz capture.

The stick's pitch comes from a butt-height path: at impact the butt is ``L·sin(pitch)`` above
the tip (the stick points down at the head at the grip's angle) and, as the tip rises, the butt
rises by a fraction ``pivot`` of it (0: the stick turns about its butt, as in wrist and finger
strokes; near 1: it translates, as in piston strokes). Its heading and roll are left to the grip's
posture, which keeps them on the arm's natural, reachable side. Joint angles for all frames are then
solved by the prioritised IK of :func:`~warp_percussion.gestures.ik.solve_tasks` with grip-dependent joint
weights and a grip posture in the null space (many performances at once: :func:`design_many`, then
:func:`perform_designs`), so each grip moves the joints its own way: German (palms down) with wrist flexion and
elbow, American with wrist and forearm, French (thumbs up) mostly with forearm rotation.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import NamedTuple

import numpy as np

from ..bodies.character import GRIP_FOREARM_ROTATION, Character
from ..bodies.drum import Drum, out_of_reach
from ..bodies.reference import IntendedStrikes, Reference
from ..core.enums import Location
from ..core.errors import UserError
from .ik import REACH_TOLERANCE, PathTask, solve_tasks

__all__ = [
    "ARTICULATIONS",
    "Articulation",
    "DYNAMICS",
    "Design",
    "FLAM_SPACING",
    "GRACE_LEVEL",
    "FRENCH_SWAY",
    "GRIPS",
    "Grip",
    "JOINT_ROLES",
    "LEVEL_HEIGHT",
    "LEVEL_SPEED",
    "LOWEST_LEVEL",
    "MIN_STROKE_INTERVAL",
    "NORMAL_SPOT",
    "PATTERNS",
    "PISTON_PIVOT",
    "PISTON_WEIGHTS",
    "PerformerParams",
    "RIM_AZIMUTH",
    "Score",
    "TAIL",
    "WRIST_DEVIATION_SHARE",
    "contact_points",
    "design",
    "design_many",
    "evaluate_segments",
    "grip_arc",
    "grip_sway",
    "grip_weights_and_posture",
    "height_segment_rows",
    "height_segments",
    "joint_role",
    "level_height_speed",
    "make_score",
    "perform",
    "perform_designs",
    "quintic_hermite",
    "rest_between",
    "rest_between_rows",
    "smootherstep",
    "stroke_sway",
]

# --- dynamics -------------------------------------------------------------------------------

DYNAMICS = {"pp": 0, "p": 1, "mp": 2, "mf": 3, "f": 4, "ff": 5}
"""Dynamic markings and their level index."""

LEVEL_HEIGHT = np.array([0.008, 0.012, 0.02, 0.03, 0.05, 0.09, 0.15, 0.24, 0.38])
"""Stroke height [m] (tip above its contact position at the start of the down-stroke) for levels
−3 … 5 (pp = 0, ff = 5; levels below pp are taps and grace notes)."""
LEVEL_SPEED = np.array([0.5, 0.7, 1.0, 1.5, 2.4, 3.4, 4.6, 6.2, 8.2])
"""Normal striking speed [m/s] for levels −3 … 5 (docs/physics.md §8: about 1–2 m/s at pp, 7–10 at ff)."""
LOWEST_LEVEL = -3


def level_height_speed(level) -> tuple[np.ndarray, np.ndarray]:
    """Stroke height [m] and striking speed [m/s] at a (fractional) dynamic level, clamped to −3 … 5."""
    u = np.clip(np.asarray(level, dtype=np.float64) - LOWEST_LEVEL, 0, LEVEL_HEIGHT.size - 1)
    grid = np.arange(LEVEL_HEIGHT.size)
    return np.interp(u, grid, LEVEL_HEIGHT), np.interp(u, grid, LEVEL_SPEED)


# --- articulations ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Articulation:
    """The shape of a stroke.

    Attributes:
        rebound: Upward tip speed after impact as a fraction of the striking speed [-].
        stop: Height at which the rebound is stopped, as a fraction of the note's own stroke
            height [-] (1: full rebound; a lower next note stops it lower still: a down-stroke).
        late_lift: Lift to the next stroke height just in time (True: the stick waits low) or
            spread over the whole gap (False: one continuous motion).
        accent_level: Dynamic levels added to accented notes.
        tap_level: Dynamic levels added to unaccented notes.
        accents: Accent pattern used when none is given.
        arm_drive: 0 for wrist/forearm strokes, 1 for piston strokes driven by shoulder and elbow.
        slant: Sideways tip speed per unit of speed toward the head as a stroke arrives [-]: the
            tangent of its approach angle from the normal; the tip travels on sideways through the
            impact and swings back over the gap (see :func:`stroke_sway`).
    """

    rebound: float
    stop: float
    late_lift: bool
    accent_level: float
    tap_level: float
    accents: str
    arm_drive: float = 0.0
    slant: float = 0.0


ARTICULATIONS = {
    "legato": Articulation(rebound=0.9, stop=1.0, late_lift=False, accent_level=1.0, tap_level=0.0, accents="",
                           slant=0.4),
    "staccato": Articulation(rebound=0.5, stop=0.2, late_lift=True, accent_level=1.0, tap_level=0.0, accents="",
                             slant=1.0),
    "tenuto": Articulation(rebound=0.35, stop=0.35, late_lift=False, accent_level=1.0, tap_level=0.0, accents="",
                           slant=0.3),
    "accent": Articulation(rebound=0.85, stop=1.0, late_lift=True, accent_level=0.0, tap_level=-2.0,
                           accents="x...", slant=0.4),
    "marcato": Articulation(rebound=0.5, stop=0.25, late_lift=True, accent_level=0.5, tap_level=-2.0,
                            accents="x...", slant=0.7),
    "piston": Articulation(rebound=0.7, stop=1.0, late_lift=False, accent_level=1.0, tap_level=0.0, accents="",
                           arm_drive=1.0, slant=0.2),
}
"""Articulations: legato (full, free rebound), staccato (stopped low after the rebound), tenuto
(pressed: little rebound, slow release), accent (accented notes from full height, the others low
taps), marcato (accent played heavily and stopped low), piston (legato driven by the arm).
Their slants are set from captured takes: legato strokes arrive within about 20° of the normal
(a timpanist's 1.4-1.9 m/s approaches), staccato ones partly sideways (0.15-0.7 m/s down of
1.2-1.9 m/s in all; the performer keeps them at 45° so that a snare stroke still lands on its spot);
the arm-driven piston stroke falls nearly straight."""


# --- grips -----------------------------------------------------------------------------------

JOINT_ROLES = ("shoulder_flexion", "shoulder_abduction", "shoulder_rotation", "elbow_flexion",
               "forearm_rotation", "wrist_flexion", "wrist_deviation")
"""Joint roles the grips know, matched as the end of a joint's name (``r_wrist_flexion`` too)."""


@dataclass(frozen=True)
class Grip:
    """How a grip holds and moves the stick.

    Attributes:
        weights: Cost of moving each joint role [-] (IK joint weights; heavy = held still).
        posture: Null-space posture offsets from the character's rest per role [rad]; the forearm
            rotation is set to :data:`~warp_percussion.bodies.character.GRIP_FOREARM_ROTATION`.
        pitch: Stick angle below the horizontal at impact [rad].
        pivot: Butt rise per tip rise [-] (0: the stick turns about its butt).
        sway: How much of the articulation's sideways slant the grip plays [-] (:func:`grip_sway`): a
            forearm rotation (French) swings the tip sideways, a wrist flexion (German) lifts it in
            the stick's plane and its deviation swings it a third as far.
    """

    weights: dict
    posture: dict
    pitch: float
    pivot: float
    sway: float


FRENCH_SWAY = 0.65
"""The French grip's sway, set from captured takes (a timpanist's strokes travel 100-200 mm sideways
per stroke): mf legato strokes travel about 68 mm per stroke, mf staccato about 108 mm, ff
staccato about 233 mm (snare, adult; docs/physics.md §8)."""
WRIST_DEVIATION_SHARE = 50.0 / 150.0
"""Range of the wrist's radial + ulnar deviation over its flexion + extension (20° + 30° over
80° + 70°, the AAOS average ranges of motion): how far a palms-down wrist swings the tip sideways
per unit it can lift it."""


def grip_sway(forearm_rotation: float) -> float:
    """The sway [-] of a grip whose forearm rests ``forearm_rotation`` [rad] supinated from palms-down:
    a wrist stroke's plane turns with the forearm, so a share ``sin(rotation)`` of the French grip's
    sideways swing (thumbs up, 85°: forearm-driven strokes that loop sideways) is played, and at
    least the wrist's deviation share (:data:`WRIST_DEVIATION_SHARE`) of it, as palms-down
    (German) strokes swing sideways by radial and ulnar deviation."""
    share = max(math.sin(forearm_rotation) / math.sin(GRIP_FOREARM_ROTATION["french"]), WRIST_DEVIATION_SHARE)
    return FRENCH_SWAY * share


GRIPS = {
    "german": Grip(weights={"shoulder_flexion": 6.0, "shoulder_abduction": 8.0, "shoulder_rotation": 8.0,
                            "elbow_flexion": 1.5, "forearm_rotation": 12.0, "wrist_flexion": 0.4,
                            "wrist_deviation": 1.0},
                   posture={}, pitch=math.radians(12.0), pivot=0.15, sway=grip_sway(GRIP_FOREARM_ROTATION["german"])),
    "american": Grip(weights={"shoulder_flexion": 4.0, "shoulder_abduction": 6.0, "shoulder_rotation": 6.0,
                              "elbow_flexion": 1.5, "forearm_rotation": 1.0, "wrist_flexion": 0.8,
                              "wrist_deviation": 1.0},
                     posture={}, pitch=math.radians(12.0), pivot=0.15,
                     sway=grip_sway(GRIP_FOREARM_ROTATION["american"])),
    "french": Grip(weights={"shoulder_flexion": 3.0, "shoulder_abduction": 5.0, "shoulder_rotation": 5.0,
                            "elbow_flexion": 2.0, "forearm_rotation": 0.25, "wrist_flexion": 3.0,
                            "wrist_deviation": 3.0},
                   posture={"wrist_flexion": 0.4}, pitch=math.radians(20.0), pivot=0.05,
                   sway=grip_sway(GRIP_FOREARM_ROTATION["french"])),
}
"""Grips (docs/physics.md §2): German (palms down; wrist flexion and elbow, shoulder nearly locked, the
sway from the wrist's deviation), American (forearm ≈ 35°; wrist and forearm), French (thumbs up,
≈ 85°; forearm rotation). The wrist's deviation weighs 1 in the German and American grips: at 4 and 2
the IK left their sway to the elbow and shoulder, whose angles then swung 0.14-0.24 rad per 4 ms
frame before each impact."""

PISTON_WEIGHTS = {"shoulder_flexion": 0.1, "shoulder_abduction": 0.5, "shoulder_rotation": 0.5,
                  "elbow_flexion": 0.2, "forearm_rotation": 8.0, "wrist_flexion": 8.0, "wrist_deviation": 8.0}
"""Joint-weight factors of arm-driven (piston) strokes, applied fully at ``arm_drive = 1``."""
PISTON_PIVOT = 0.85
"""Butt rise per tip rise of a piston stroke."""

# --- scores ----------------------------------------------------------------------------------

PATTERNS = {"single": "RL", "double": "RRLL", "paradiddle": "RLRRLRLL", "flam": "RL"}
"""Named sticking patterns; ``flam`` plays alternating flams (a grace note of the other hand
:data:`FLAM_SPACING` before each main note). Any other string of R and L is used as given."""
FLAM_SPACING = 0.032
"""Grace note to main note of a flam [s]."""
GRACE_LEVEL = -3.0
"""Dynamic levels of a flam's grace note relative to the main note."""
"""Impact locations: the head centre, the usual playing spot (off centre toward the player), the
rim (hoop), or the head point ``(x, y)``."""
NORMAL_SPOT = (-0.3, 0.1)
"""The usual playing spot as fractions of the head radius: toward the player, and to the hand's
own side."""
RIM_AZIMUTH = 2.2
"""Rim strikes: azimuth [rad] of the hoop point, from the far side (+u) toward the hand's side: the
hoop in front of the hand, between the player's side and the hand's side."""
MIN_STROKE_INTERVAL = 0.06
"""Shortest time between two strikes of one hand [s]."""
TAIL = 0.25
"""Time after the last strike [s] when the length is set by the number of strokes."""


@dataclass(frozen=True)
class PerformerParams:
    """Everything a synthetic performance depends on (plain values, so a sweep can vary them).

    Attributes:
        tempo: Beats per minute [bpm].
        subdivision: Notes per beat (1: quarters, 2: eighths, 4: sixteenths).
        strokes: Number of notes; None: as many as fit in ``duration``.
        duration: Length of the reference [s]; None: last strike + :data:`TAIL`.
        grip: german, american or french; None: the character's own grip.
        articulation: One of :data:`ARTICULATIONS`.
        dynamics: pp, p, mp, mf, f or ff.
        location: One of :class:`~warp_percussion.core.enums.Location`.
        x: Head coordinate x [m] of ``location = "point"`` (or the rim azimuth's direction).
        y: Head coordinate y [m], as ``x``.
        accents: Accent pattern, repeated: a string of ``x`` (accented) and ``.``, or a list of
            bools; None: the articulation's default.
        jitter: Standard deviation of human timing jitter [s] (clipped to ±30 % of a note).
        scatter: Standard deviation of impact points in the head plane [m].
        pattern: Sticking: R, L, a string of R/L (RLRL, RRLL, …) or a name of :data:`PATTERNS`.
        seed: Seed of jitter and scatter.
        rate: Capture rate [Hz].
        lead_in: Time before the first note [s].
    """

    tempo: float = 110.0
    subdivision: int = 2
    strokes: int | None = 8
    duration: float | None = None
    grip: str | None = None
    articulation: str = "legato"
    dynamics: str = "mf"
    location: str = "normal"
    x: float | None = None
    y: float | None = None
    accents: str | tuple | None = None
    jitter: float = 0.0
    scatter: float = 0.0
    pattern: str = "R"
    seed: int = 0
    rate: float = 250.0
    lead_in: float = 0.4

    def __post_init__(self):
        def number(name, low=None, *, positive=False, optional=False):
            value = getattr(self, name)
            if value is None and optional:
                return
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise UserError(f"performer parameter {name!r} must be a finite number, got {value!r}")
            if positive and value <= 0 or low is not None and value < low:
                raise UserError(f"performer parameter {name!r} must be {'> 0' if positive else f'>= {low}'}, "
                                f"got {value!r}")

        def choice(name, options):
            value = getattr(self, name)
            if value not in options:
                import difflib

                hint = difflib.get_close_matches(str(value), list(options), n=1)
                raise UserError(f"performer parameter {name!r} must be one of {list(options)}, got {value!r}"
                                + (f" (did you mean {hint[0]!r}?)" if hint else ""))

        for name in ("tempo", "rate"):
            number(name, positive=True)
        for name in ("jitter", "scatter", "lead_in"):
            number(name, 0.0)
        number("duration", positive=True, optional=True)
        for name in ("x", "y"):
            number(name, optional=True)
        for name in ("subdivision", "seed") + (("strokes",) if self.strokes is not None else ()):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < (0 if name == "seed" else 1):
                raise UserError(f"performer parameter {name!r} must be an integer >= "
                                f"{0 if name == 'seed' else 1}, got {value!r}")
        if self.strokes is None and self.duration is None:
            raise UserError("performer: give 'strokes' or 'duration'")
        choice("articulation", ARTICULATIONS)
        choice("dynamics", DYNAMICS)
        choice("location", Location.values())
        if self.grip is not None:
            choice("grip", GRIPS)
        if (self.x is None) != (self.y is None):
            raise UserError("performer: give both 'x' and 'y' (head coordinates [m]) or neither")
        if self.location == "point" and self.x is None:
            raise UserError("performer: location = \"point\" needs 'x' and 'y' (head coordinates [m])")
        if self.location in ("center", "normal") and self.x is not None:
            raise UserError(f"performer: 'x', 'y' are only used with location = \"point\" or \"rim\", "
                            f"not {self.location!r}")
        self.accent_flags()
        self.sticking()

    def accent_flags(self) -> tuple[bool, ...]:
        """The accent pattern as bools (empty: no accents)."""
        accents = ARTICULATIONS[self.articulation].accents if self.accents is None else self.accents
        if isinstance(accents, str):
            if set(accents) - set("xX>.-"):
                raise UserError(f"performer parameter 'accents' must use 'x' (accented) and '.' only, got {accents!r}")
            return tuple(ch in "xX>" for ch in accents)
        if not all(isinstance(a, bool) for a in accents):
            raise UserError(f"performer parameter 'accents' must be a string or a list of true/false, got {accents!r}")
        return tuple(accents)

    def sticking(self) -> str:
        """The sticking pattern as a string of R and L."""
        text = PATTERNS.get(self.pattern.lower(), self.pattern.upper()) if isinstance(self.pattern, str) else ""
        if not text or set(text) - set("RL"):
            raise UserError(f"performer parameter 'pattern' must be R/L letters (e.g. \"RLRL\") or one of "
                            f"{sorted(PATTERNS)}, got {self.pattern!r}")
        return text


@dataclass(frozen=True)
class Score:
    """The notes to play, in time order.

    Attributes:
        time: Intended strike times [s] (on the frame grid), shape (note_count,).
        hand: Stick index of each note, shape (note_count,).
        level: Dynamic level of each note (pp = 0 … ff = 5), shape (note_count,).
        accented: Whether each note is accented, shape (note_count,).
        grace: Whether each note is a flam's grace note, shape (note_count,).
        duration: Length of the performance [s].
    """

    time: np.ndarray
    hand: np.ndarray
    level: np.ndarray
    accented: np.ndarray
    grace: np.ndarray
    duration: float


def _hand_of_letter(character: Character) -> dict:
    side = {"R": 0, "L": 1}
    return {letter: next((h for h, s in enumerate(character.sticks) if s.hand == index), None)
            for letter, index in side.items()}


class _Rows(NamedTuple):
    """Performances whose scores share one structure (designed as one set of array operations, see
    :func:`design_many`): the same note count, sticking, accents, flams, articulation, grip, location,
    hand layout and drum geometry. ``members`` index the caller's list; ``drum`` is one of theirs."""

    members: list[int]
    params: list[PerformerParams]
    characters: list[Character]
    drum: Drum
    grip: str
    count: int


def _structure(character: Character, drum: Drum, params: PerformerParams) -> tuple:
    """The checks of one performance that need no arrays, and the key of its :class:`_Rows`: its grip
    and note count, the hands its sticking uses, the structure of its score and its drum's geometry.

    Raises:
        UserError: An unknown grip, a duration holding no stroke, or a hand the character lacks.
    """
    grip = params.grip or character.params.get("grip", "german")
    if grip not in GRIPS:
        raise UserError(f"performer: character grip {grip!r} is not one of {sorted(GRIPS)}")
    interval = 60.0 / (params.tempo * params.subdivision)
    if params.strokes is not None:
        count = params.strokes
    else:
        count = math.floor((params.duration - TAIL - params.lead_in) / interval + 1e-9) + 1
        if count < 1:
            raise UserError(f"performer: duration {params.duration} s holds no stroke after a lead-in of "
                            f"{params.lead_in} s; lengthen it")
    sticking, hands = params.sticking(), _hand_of_letter(character)
    flam = params.pattern.lower() == "flam"
    for letter in set(sticking) | ({"R", "L"} if flam else set()):
        if hands[letter] is None:
            raise UserError(f"performer: pattern {params.pattern!r} uses the {'right' if letter == 'R' else 'left'} "
                            f"hand, but character {character.name!r} has no such hand; use pattern \"R\"")
    geometry = (drum.name, drum.center.tobytes(), np.asarray(drum.normal).tobytes(), drum.radius, drum.rim_radius,
                drum.rim_height)
    return (grip, count, sticking, params.accent_flags(), flam, params.articulation, params.location,
            params.x is None, tuple(s.hand for s in character.sticks), geometry)


def _score_rows(rows: _Rows, errors: dict) -> Score:
    """The scores of ``rows`` (:func:`make_score`), every field with a leading row axis (duration:
    shape (rows,)); a row's first failed check goes to ``errors[member]``."""
    ps, count = rows.params, rows.count
    first = ps[0]
    art = ARTICULATIONS[first.articulation]
    sticking, accents = first.sticking(), first.accent_flags()
    hands = _hand_of_letter(rows.characters[0])
    flam = first.pattern.lower() == "flam"
    tempo, subdivision, lead_in, rate, spread = (np.array([getattr(p, name) for p in ps], np.float64) for name in
                                                 ("tempo", "subdivision", "lead_in", "rate", "jitter"))
    interval = 60.0 / (tempo * subdivision)
    z = np.zeros((len(ps), count))
    for r, p in enumerate(ps):  # each performance's own seeded draws
        if p.jitter > 0:
            z[r] = np.random.default_rng(p.seed).normal(0.0, 1.0, count)
    jitter = np.clip(z * spread[:, None], -0.3 * interval[:, None], 0.3 * interval[:, None])
    main = lead_in[:, None] + np.arange(count) * interval[:, None] + jitter
    letters = [sticking[k % len(sticking)] for k in range(count)]
    accented = np.array([bool(accents) and accents[k % len(accents)] for k in range(count)], dtype=bool)
    level = (np.array([DYNAMICS[p.dynamics] for p in ps])[:, None]
             + np.where(accented, art.accent_level, art.tap_level))
    time, hand, grace, acc = main, [hands[s] for s in letters], np.zeros(count, bool), accented
    if flam:
        other = {"R": "L", "L": "R"}
        time = np.concatenate([main, main - FLAM_SPACING], axis=1)
        hand = hand + [hands[other[s]] for s in letters]
        grace = np.r_[grace, np.ones(count, bool)]
        level = np.concatenate([level, level + GRACE_LEVEL], axis=1)
        acc = np.r_[accented, np.zeros(count, bool)]
    order = np.argsort(time, axis=1, kind="stable")
    time = np.round(np.take_along_axis(time, order, 1) * rate[:, None]) / rate[:, None]
    hand = np.asarray(hand, dtype=np.int32)[order]

    def fail(bad, message):
        for r in np.flatnonzero(bad):
            errors.setdefault(rows.members[r], message(r))

    fail(time[:, 0] < 0.0, lambda r: f"performer: the first note comes before t = 0; lengthen 'lead_in' (now "
                                     f"{ps[r].lead_in} s)")
    for h in np.unique(hand[0]):
        mine = time[hand == h].reshape(len(ps), -1)
        if mine.shape[1] > 1:
            gaps = np.diff(mine, axis=1).min(axis=1)
            fail(gaps < MIN_STROKE_INTERVAL - 1e-9,
                 lambda r, gaps=gaps: f"performer: strokes of one hand come {gaps[r] * 1e3:.0f} ms apart (tempo "
                 f"{ps[r].tempo} bpm × {ps[r].subdivision}, pattern {ps[r].pattern!r}); at least "
                 f"{MIN_STROKE_INTERVAL * 1e3:.0f} ms are needed: lower the tempo or the subdivision")
    duration = [time[r, -1] + TAIL if p.duration is None else p.duration for r, p in enumerate(ps)]
    fail(time[:, -1] > np.asarray(duration, np.float64) - 0.05,
         lambda r: f"performer: {count} strokes end at {time[r, -1]:.3f} s, too close to the duration "
                   f"{duration[r]} s; give fewer strokes or a longer duration")
    return Score(time=time, hand=hand, level=np.take_along_axis(level, order, 1), accented=acc[order],
                 grace=grace[order], duration=np.asarray(duration, np.float64))


def make_score(params: PerformerParams, character: Character) -> Score:
    """Note times, hands and levels of a performance (jitter included, snapped to the frame grid)."""
    _, count, *_ = _structure(character, out_of_reach(), params)
    errors: dict[int, str] = {}
    score = _score_rows(_Rows([0], [params], [character], out_of_reach(), "", count), errors)
    if errors:
        raise UserError(errors[0])
    return Score(**{**{f.name: getattr(score, f.name)[0] for f in fields(Score)}, "duration": float(score.duration[0])})


# --- where the tip meets the drum -------------------------------------------------------------


def contact_points(params: PerformerParams, drum: Drum, character: Character, hands: np.ndarray,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Surface points [m] the notes strike, and the tip centres [m] there, shapes (note_count, 3).

    A head strike touches ``head_point(x, y)``; the tip centre is one tip radius above it along the
    normal. A rim strike touches the top of the hoop (centre circle of radius ``radius +
    rim_radius``, ``rim_height`` above the head); the tip centre is ``rim_radius + tip_radius``
    above the hoop's centre circle. Many performances at once: :func:`design_many`.
    """
    hands = np.asarray(hands)
    scatter = np.zeros((1, hands.size, 2)) if params.location == "rim" else rng.normal(0.0, 1.0, (1, hands.size, 2))
    errors: dict[int, str] = {}
    tip_radius = np.array([[s.tip_radius for s in character.sticks]])[:, hands]
    surface, centre = _contact_rows([params], drum, character, hands[None], tip_radius, scatter, [0], errors)
    if errors:
        raise UserError(errors[0])
    return surface[0], centre[0]


def _contact_rows(ps: list[PerformerParams], drum: Drum, character: Character, hands: np.ndarray,
                  tip_radius: np.ndarray, scatter: np.ndarray, members: list[int], errors: dict):
    """:func:`contact_points` of rows of one location on one drum geometry: ``hands`` and
    ``tip_radius`` [m] per note, shape (rows, notes); ``scatter``: unit normal draws (rows, notes, 2)
    (scaled by each row's ``scatter``). A row off the head goes to ``errors[members[row]]``."""
    n, location = drum.normal, ps[0].location
    side = np.where(np.array([s.hand for s in character.sticks])[hands] == 0, 1.0, -1.0)
    if location == "rim":
        if ps[0].x is not None:
            azimuth = np.broadcast_to(np.array([math.atan2(p.y, p.x) for p in ps])[:, None], side.shape)
        else:
            azimuth = -RIM_AZIMUTH * side
        ring = drum.radius + drum.rim_radius
        hoop = drum.head_point(ring * np.cos(azimuth), ring * np.sin(azimuth)) + drum.rim_height * n
        return hoop + drum.rim_radius * n, hoop + (drum.rim_radius + tip_radius)[..., None] * n
    if location == "center":
        xy = np.zeros(side.shape + (2,))
    elif location == "normal":
        xy = drum.radius * np.stack([np.full(side.shape, NORMAL_SPOT[0]), -NORMAL_SPOT[1] * side], axis=-1)
    else:
        xy = np.broadcast_to(np.array([[p.x, p.y] for p in ps])[:, None], side.shape + (2,))
    xy = xy + scatter * np.array([p.scatter for p in ps])[:, None, None]
    r = np.linalg.norm(xy, axis=-1)
    for k in np.flatnonzero((r + tip_radius).max(axis=1) > drum.radius - drum.rim_radius):
        errors.setdefault(members[k], f"performer: impact point at r = {r[k].max():.3f} m does not fit on the head "
                                      f"(radius {drum.radius:.3f} m) with the tip clear of the rim; move 'x', 'y' "
                                      f"inward or lower 'scatter'")
    surface = drum.head_point(xy[..., 0], xy[..., 1])
    return surface, surface + tip_radius[..., None] * n


# --- the tip path -------------------------------------------------------------------------------


def quintic_hermite(s, p0, v0, a0, p1, v1, a1):
    """Quintic Hermite interpolation at normalised time ``s`` ∈ [0, 1]; velocities and
    accelerations pre-multiplied by the segment duration (``v·D``, ``a·D²``)."""
    s2, s3 = s * s, s * s * s
    s4, s5 = s3 * s, s3 * s2
    return (p0 * (1 - 10 * s3 + 15 * s4 - 6 * s5) + v0 * (s - 6 * s3 + 8 * s4 - 3 * s5)
            + a0 * (0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5) + a1 * (0.5 * s3 - s4 + 0.5 * s5)
            + v1 * (-4 * s3 + 7 * s4 - 3 * s5) + p1 * (10 * s3 - 15 * s4 + 6 * s5))


def smootherstep(s):
    """``6s⁵ − 15s⁴ + 10s³`` on [0, 1]: from 0 to 1 at rest (zero velocity and acceleration) at both ends."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


_COUNT_BLOCK = 1 << 22
"""Most (row, time, knot) comparisons :func:`_counts_at` holds at once."""


def _counts_at(knots: np.ndarray, t: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """How many of each row's ascending ``knots`` (rows, k) (those ``valid``, same shape) lie at or
    before each time ``t`` (each row's ``searchsorted(knots, t, side="right")``), shape (rows, len(t))."""
    out = np.empty((knots.shape[0], t.size), dtype=np.int64)
    step = max(1, _COUNT_BLOCK // max(1, t.size * knots.shape[1]))
    for a in range(0, knots.shape[0], step):
        at = knots[a:a + step, None, :] <= t[None, :, None]
        out[a:a + step] = (at if valid is None else at & valid[a:a + step, None, :]).sum(axis=-1)
    return out


def evaluate_segments(segments: np.ndarray, t: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """Heights [m] at times ``t`` [s] along chains of quintic Hermite segments, one chain per row,
    shape (rows, len(t)). ``segments`` (rows, k, 8) holds rows ``(t₀, t₁, h₀, ḣ₀, ḧ₀, h₁, ḣ₁, ḧ₁)``,
    those ``valid`` (rows, k) contiguous and ascending (default: all); a chain is held constant
    outside them. At a time where one segment ends and the next begins (an impact), the later
    segment applies."""
    valid = np.ones(segments.shape[:2], bool) if valid is None else valid
    rank = np.clip(_counts_at(segments[..., 0], t, valid) - 1, 0, valid.sum(axis=1, keepdims=True) - 1)
    i = np.take_along_axis(np.argsort(~valid, axis=1, kind="stable"), rank, 1)  # the rank-th valid segment
    t0, t1, p0, v0, a0, p1, v1, a1 = np.moveaxis(np.take_along_axis(segments, i[..., None], 1), -1, 0)
    d = t1 - t0
    s = np.clip((t - t0) / d, 0.0, 1.0)
    return quintic_hermite(s, p0, v0 * d, a0 * d * d, p1, v1 * d, a1 * d * d)


def height_segments(time, height, speed, articulation: Articulation, duration: float) -> np.ndarray:
    """One hand's tip height above its contact positions: quintic segments for :func:`evaluate_segments`.

    Args:
        time: The hand's strike times [s], ascending, shape (k,).
        height: Stroke height of each note [m], shape (k,).
        speed: Striking speed of each note [m/s], shape (k,).
        articulation: The stroke shape.
        duration: End of the performance [s].

    Each gap between two notes is: rebound (leaving the head at ``rebound · v`` and braking to a
    stop at ``min(stop · H, H_next)``), a hold, a lift to ``H_next`` (just in time for
    ``late_lift``, else over the whole gap), and the down-stroke (from rest at ``H_next``, a throw
    of ``2 H_next / v_next`` s onto the head at ``v_next``). Where a gap is too short for that at
    these speeds, its heights shrink together (the player plays lower, not slower).
    Returns shape (segment_count, 8); many hands at once: :func:`height_segment_rows`.
    """
    segments, valid = height_segment_rows(*(np.asarray(x, np.float64)[None] for x in (time, height, speed)),
                                          articulation, np.array([duration], np.float64))
    return segments[0][valid[0]]


def height_segment_rows(time, height, speed, articulation: Articulation, duration) -> tuple[np.ndarray, np.ndarray]:
    """:func:`height_segments` of many hands with ``k`` notes each (``time``, ``height``, ``speed``
    shape (rows, k); ``duration`` (rows,)): the candidate segments (rows, c, 8) and which of them are
    segments (rows, c), for :func:`evaluate_segments`."""
    rows = time.shape[0]
    candidates, valid = [], []
    clock = np.zeros(rows)
    state = (np.zeros(rows),) * 3  # height, velocity, acceleration at `clock`

    def to(t1, h1, v1=0.0, a1=0.0):
        nonlocal state, clock
        valid.append(t1 > clock + 1e-9)
        candidates.append(np.broadcast_arrays(clock, t1, *state, h1, v1, a1))
        clock, state = np.maximum(clock, t1), np.broadcast_arrays(h1, v1, a1, clock)[:3]

    def strike(j, h_from):  # down-stroke of note j: from rest at h_from onto the head at speed[j]
        to(time[:, j] - 2.0 * h_from / speed[:, j], h_from)
        to(time[:, j], 0.0, -speed[:, j], -speed[:, j] ** 2 / (2.0 * h_from))

    h0 = height[:, 0] * np.minimum(1.0, time[:, 0] * speed[:, 0] / (2.0 * height[:, 0]))
    state = np.broadcast_arrays(h0, 0.0, 0.0)
    strike(0, h0)
    k = time.shape[1]
    for j in range(k):
        up = articulation.rebound * speed[:, j]
        last = j == k - 1
        stop = (articulation.stop * height[:, j] if last
                else np.minimum(articulation.stop * height[:, j], height[:, j + 1]))
        target = stop if last else height[:, j + 1]
        lift = 0.0 if last else 3.0 * (target - stop) / speed[:, j + 1]
        need = 2.0 * stop / up + lift + (0.0 if last else 2.0 * target / speed[:, j + 1])
        shrink = np.minimum(1.0, ((duration if last else time[:, j + 1]) - time[:, j]) / need)
        stop, target, lift = stop * shrink, target * shrink, lift * shrink
        state = np.broadcast_arrays(0.0, up, -up * up / (2.0 * stop))
        to(time[:, j] + 2.0 * stop / up, stop)
        if last:
            break
        fall_start = time[:, j + 1] - 2.0 * target / speed[:, j + 1]
        if articulation.late_lift:
            to(fall_start - lift, stop)
        to(fall_start, target)
        strike(j + 1, target)
    to(np.maximum(duration, clock) + 1.0, state[0])
    return np.stack([np.stack(c, axis=-1) for c in candidates], axis=1), np.stack(valid, axis=1)


def stroke_sway(lift: np.ndarray, times: np.ndarray, t: np.ndarray, slant) -> np.ndarray:
    """Sideways tip offsets [m] along each hand's sway direction, one row per hand path, shape
    (rows, len(t)): ``slant · lift`` (``lift`` (rows, len(t)), ``slant`` shared or (rows, 1)) times a
    side that swings from -1 just after each of the row's strike ``times`` (rows, k) to +1 at the
    next. A stroke arrives at ``slant`` times its normal speed sideways and, the head pushing only
    along its normal, goes on sideways as it rebounds, to the other side; over the gap it swings
    back (an arc of ``2 · slant`` times the stroke height per stroke). Before the first strike and
    after the last the side glides from and back to 0 over one mean gap: the hand rests on its line
    (two hands' sticks held at rest stay apart)."""
    i = _counts_at(times, t) - 1
    count = times.shape[1]
    inside = (i >= 0) & (i < count - 1)
    j = np.clip(i, 0, max(count - 2, 0))
    start = np.take_along_axis(times, j, 1)
    gap = np.take_along_axis(times, np.minimum(j + 1, count - 1), 1) - start if count > 1 else 1.0
    mean_gap = np.mean(np.diff(times, axis=1), axis=1, keepdims=True) if count > 1 else TAIL
    first, last = times[:, :1], times[:, -1:]
    s = smootherstep(np.where(inside, (t - start) / gap, np.where(i < 0, first - t, t - last) / mean_gap))
    side = np.where(inside, 2.0 * s - 1.0, np.where(i < 0, 1.0 - s, s - 1.0))
    return slant * lift * side


def grip_arc(lift: np.ndarray, length, pitch, pivot) -> np.ndarray:
    """How far [m] the tip moves away from the player in the head plane as it rises by ``lift``
    [m]: the stick of ``length`` [m], at ``pitch`` below the horizontal at impact, turns about its
    grip, which rises by ``pivot`` of the lift; the tip path is an arc about the grip. ``lift``
    (rows, frames); ``length``, ``pitch`` and ``pivot`` one per row (rows,) or shared."""
    length, pitch, pivot = (np.broadcast_to(np.asarray(x, np.float64), (len(lift),)) for x in (length, pitch, pivot))
    angles, which = np.unique(pitch, return_inverse=True)
    sin, cos = (np.array([f(float(a)) for a in angles])[which] for f in (math.sin, math.cos))
    rise, reach, level = ((x[:, None]) for x in (length * sin, length**2, length * cos))
    drop = rise - (1.0 - pivot[:, None]) * lift  # butt above tip
    return np.sqrt(np.maximum(reach - drop**2, 0.0)) - level


def rest_between(points: np.ndarray, time: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Positions gliding from ``points[k]`` (at ``time[k]``) to the next, at rest at each, shape
    (len(t), ...); held before the first and after the last."""
    return rest_between_rows(np.asarray(points)[None], np.asarray(time)[None], t)[0]


def rest_between_rows(points: np.ndarray, times: np.ndarray, t: np.ndarray) -> np.ndarray:
    """:func:`rest_between` for many rows at once (``points`` (rows, k, ...) at ``times`` (rows, k)),
    shape (rows, len(t), ...)."""
    count = times.shape[1]
    if count == 1:
        return np.repeat(points[:, :1], t.size, axis=1)
    i = np.clip(_counts_at(times, t) - 1, 0, count - 2)
    start = np.take_along_axis(times, i, 1)
    s = smootherstep((t - start) / (np.take_along_axis(times, i + 1, 1) - start))
    s = s.reshape(s.shape + (1,) * (points.ndim - 2))
    gather = i.reshape(i.shape + (1,) * (points.ndim - 2))
    return (1.0 - s) * np.take_along_axis(points, gather, 1) + s * np.take_along_axis(points, gather + 1, 1)


# --- joint angles ---------------------------------------------------------------------------------


def joint_role(name: str) -> str | None:
    """The grip role a joint plays (see :data:`JOINT_ROLES`), from the end of its name."""
    return next((role for role in JOINT_ROLES if name.endswith(role)), None)


def grip_weights_and_posture(character: Character, grip: str, *, arm_drive: float = 0.0):
    """IK joint weights [-] and null-space posture [rad] of a grip, both shape (dof_count,)."""
    style = GRIPS[grip]
    weights, posture = np.ones(character.dof_count), character.q_rest.copy()
    for i, name in enumerate(character.joint_names):
        role = joint_role(name)
        if role is None:
            continue
        weights[i] = style.weights[role] * PISTON_WEIGHTS[role] ** arm_drive
        posture[i] = GRIP_FOREARM_ROTATION[grip] if role == "forearm_rotation" else posture[i]
        posture[i] += style.posture.get(role, 0.0)
    return weights, posture


# --- the performance --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Design:
    """A performance designed in Cartesian space, before its joint angles are solved.

    Attributes:
        character: The performer.
        params: Its parameters.
        grip: The grip played.
        tip: Tip-centre path [m], shape (frame_count, hand_count, 3), at ``params.rate``.
        butt: Butt path [m] (only its height along the head normal is a target), same shape.
        normal: The drum head's normal, shape (3,): the butt task's axis.
        weights: IK joint weights [-], shape (dof_count,).
        posture: IK null-space posture [rad], shape (dof_count,).
        strikes: The intended strikes.
        drum_name: The drum played.
    """

    character: Character
    params: PerformerParams
    grip: str
    tip: np.ndarray
    butt: np.ndarray
    normal: np.ndarray
    weights: np.ndarray
    posture: np.ndarray
    strikes: IntendedStrikes
    drum_name: str


class _HandRows(NamedTuple):
    """One hand of each performance of a :class:`_Rows`: what its tip and butt paths are made of.

    Attributes:
        times: Its strike times [s], shape (rows, k) (one 0 for an idle hand).
        points: Its tip centres at them [m], shape (rows, k, 3).
        segments: Its height segments and which are valid (:func:`height_segment_rows`), or None
            for an idle hand, which waits ``idle_lift`` [m], shape (rows,), above its usual spot.
        length: The stick's length [m], shape (rows,); pitch [rad], pivot [-], sway (slant × grip
            sway) [-] and side (+1 right hand, -1 left) of its strokes; the characters' roots and
            the drum head's normal, shape (rows, 3) each.
    """

    times: np.ndarray
    points: np.ndarray
    segments: tuple[np.ndarray, np.ndarray] | None
    idle_lift: np.ndarray
    length: np.ndarray
    pitch: float
    pivot: float
    sway: float
    side: float
    root: np.ndarray
    normal: np.ndarray


def _hand_paths(hand: _HandRows, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tip-centre and butt paths [m] of one hand of many performances at times ``t`` [s], shapes
    (rows, len(t), 3) each."""
    lift = (np.repeat(hand.idle_lift[:, None], t.size, axis=1) if hand.segments is None
            else evaluate_segments(hand.segments[0], t, hand.segments[1]))
    contact = rest_between_rows(hand.points, hand.times, t)
    n = hand.normal[:, None, :]
    # in the head plane: away from the player along the grip arc, and sideways (the right hand to
    # its right) as the stroke slants in
    away = contact - hand.root[:, None, :]
    away -= np.matmul(away, hand.normal[:, :, None]) * n
    away /= np.linalg.norm(away, axis=-1, keepdims=True)
    right = np.cross(away, n) * hand.side
    tip = (contact + lift[..., None] * n + grip_arc(lift, hand.length, hand.pitch, hand.pivot)[..., None] * away
           + stroke_sway(lift, hand.times, t, hand.sway)[..., None] * right)
    # the butt's height: L·sin(pitch) above the tip at impact, rising by `pivot` of the tip's rise
    rise = (hand.length * math.sin(hand.pitch))[:, None]
    butt = tip + (rise - (1.0 - hand.pivot) * lift)[..., None] * n
    return tip, butt


def design(character: Character, drum: Drum, params: PerformerParams) -> Design:
    """The stick paths, IK weights and posture, and intended strikes of ``character`` playing ``drum``
    as ``params`` say (see the module docstring); many performances at once: :func:`design_many`.

    Raises:
        UserError: A grip the performer does not know, a pattern needing a missing hand, an
            impact point off the head, or a tempo too fast for one hand.
    """
    return design_many([(character, drum, params)])[0]


def design_many(performances: list[tuple[Character, Drum, PerformerParams]], *,
                labels: list[str] | None = None) -> list[Design]:
    """:func:`design` of many ``(character, drum, params)`` performances as whole-array code: the
    performances whose scores share one structure (note count, sticking, accents, articulation, grip,
    location, hands, drum geometry) get their scores, contact points, height segments and the paths
    of all their hands at all frames together, with no loop over performances but to read their
    parameters and draw their seeded jitter and scatter. Each performance's numbers are the same
    whatever else is designed with it.

    Raises:
        UserError: As :func:`design`, for the first performance at fault, the message starting with
            its label.
    """
    labels = labels or [None] * len(performances)
    errors: dict[int, str] = {}
    groups: dict[tuple, list[int]] = {}
    for k, (character, drum, params) in enumerate(performances):
        try:
            key = _structure(character, drum, params)
        except UserError as exc:
            errors[k] = str(exc)
            continue
        groups.setdefault(key, []).append(k)
    designs: list[Design | None] = [None] * len(performances)
    planned = [_plan_rows(_Rows(members, [performances[k][2] for k in members], [performances[k][0] for k in members],
                                performances[members[0]][1], key[0], key[1]), errors)
               for key, members in groups.items()]
    if errors:
        k = min(errors)
        raise UserError(f"{labels[k]}: {errors[k]}" if labels[k] else errors[k])
    for rows, (hands, frames, make) in zip(groups.values(), planned):
        tip = np.zeros((len(rows), int(frames.max()), len(hands), 3))
        butt = np.zeros_like(tip)
        rate = np.array([performances[k][2].rate for k in rows])
        for (f, r), which in _same(frames, rate).items():
            for h, hand in enumerate(hands):
                part = _HandRows(*(x[which] if isinstance(x, np.ndarray) else x for x in hand[:2]),
                                 None if hand.segments is None else tuple(x[which] for x in hand.segments),
                                 *(x[which] if isinstance(x, np.ndarray) else x for x in hand[3:]))
                tip[which, :f, h], butt[which, :f, h] = _hand_paths(part, np.arange(f) / r)
        for row, k in enumerate(rows):
            designs[k] = make(row, tip[row, :frames[row]], butt[row, :frames[row]])
    return designs


def _same(frames: np.ndarray, rate: np.ndarray) -> dict[tuple[int, float], np.ndarray]:
    """Rows by (frame count, rate): the indices of each."""
    keys = {}
    for row, key in enumerate(zip(frames.tolist(), rate.tolist())):
        keys.setdefault(key, []).append(row)
    return {key: np.array(rows) for key, rows in keys.items()}


def _plan_rows(rows: _Rows, errors: dict):
    """The scores, contact points and height segments of ``rows``: ``(hands, frames, make)`` with
    each hand's :class:`_HandRows`, each row's frame count and ``make(row, tip, butt)``, its
    :class:`Design`; a row's first failed check goes to ``errors``."""
    ps, characters, drum = rows.params, rows.characters, rows.drum
    art, style = ARTICULATIONS[ps[0].articulation], GRIPS[rows.grip]
    score = _score_rows(rows, errors)
    scatter = np.zeros(score.time.shape + (2,))
    for r, p in enumerate(ps):  # each performance's own seeded draws
        if p.scatter > 0:
            scatter[r] = np.random.default_rng([p.seed, 1]).normal(0.0, 1.0, scatter.shape[1:])
    tip_radius = np.array([[s.tip_radius for s in c.sticks] for c in characters])
    surface, centre = _contact_rows(ps, drum, characters[0], score.hand, np.take_along_axis(tip_radius, score.hand, 1),
                                    scatter, rows.members, errors)
    height, speed = level_height_speed(score.level)
    pivot = style.pivot + art.arm_drive * (PISTON_PIVOT - style.pivot)
    root = np.array([c.root_position for c in characters], np.float64)
    normal = np.broadcast_to(np.asarray(drum.normal, np.float64), root.shape)
    hands = []
    for h, stick in enumerate(characters[0].sticks):
        mine = score.hand == h
        k = int(mine[0].sum())
        if k:
            times, points = score.time[mine].reshape(-1, k), centre[mine].reshape(-1, k, 3)
            segments = height_segment_rows(times, height[mine].reshape(-1, k), speed[mine].reshape(-1, k), art,
                                           score.duration)
            idle_lift = np.zeros(len(ps))
        else:  # an idle hand waits above its usual spot
            idle = [PerformerParams(**{**asdict(ps[0]), "location": "normal", "x": None, "y": None, "scatter": 0.0})]
            _, points = _contact_rows(idle * len(ps), drum, characters[0], np.full((len(ps), 1), h),
                                      tip_radius[:, h:h + 1], np.zeros((len(ps), 1, 2)), rows.members, errors)
            times, segments = np.zeros((len(ps), 1)), None
            idle_lift = level_height_speed([DYNAMICS[p.dynamics] for p in ps])[0]
        hands.append(_HandRows(times=times, points=points, segments=segments, idle_lift=idle_lift,
                               length=np.array([float(np.linalg.norm(c.sticks[h].tip - c.sticks[h].butt))
                                                for c in characters]),
                               pitch=style.pitch, pivot=pivot, sway=art.slant * style.sway,
                               side=1.0 if stick.hand == 0 else -1.0, root=root, normal=normal))
    frames = np.array([round(d * p.rate) + 1 for d, p in zip(score.duration.tolist(), ps)])
    postures: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}

    def make(row: int, tip: np.ndarray, butt: np.ndarray) -> Design:
        character = characters[row]
        key = (tuple(character.joint_names), character.q_rest.tobytes())
        if key not in postures:
            postures[key] = grip_weights_and_posture(character, rows.grip, arm_drive=art.arm_drive)
        weights, posture = postures[key]
        strikes = IntendedStrikes(time=score.time[row], position=surface[row], hand=score.hand[row].astype(np.int32),
                                  velocity=speed[row])
        return Design(character=character, params=ps[row], grip=rows.grip, tip=tip, butt=butt,
                      normal=np.asarray(drum.normal), weights=weights.copy(), posture=posture.copy(), strikes=strikes,
                      drum_name=drum.name)

    return hands, frames, make


def perform_designs(designs: list[Design], *, labels: list[str] | None = None, strict: bool = True,
                    device=None) -> list[Reference]:
    """The references of many designed performances, their joint angles all solved in one batched IK
    (:func:`~warp_percussion.gestures.ik.solve_tasks`: one launch per joint tree).

    ``strict``: a tip path out of its performer's reach (by more than
    :data:`~warp_percussion.gestures.ik.REACH_TOLERANCE`) is an error; otherwise its reference keeps
    the closest angles the IK found and records the miss as ``meta["ik_tip_error_max"]`` [m].

    Raises:
        UserError: ``strict`` and a tip path out of its performer's reach, the message starting
            with the design's label (default ``performer``).
    """
    labels = labels or ["performer"] * len(designs)
    poses = solve_tasks([PathTask(d.character, d.tip, d.butt, d.normal[None], d.posture, d.weights, label=label)
                         for d, label in zip(designs, labels)], max_tip_error=REACH_TOLERANCE if strict else None,
                        device=device)
    references = []
    for d, solution in zip(designs, poses):
        params = d.params
        meta = {
            "source": "performer",
            **{f.name: getattr(params, f.name) for f in fields(params)},
            "accents": "".join("x" if a else "." for a in params.accent_flags()),
            "grip": d.grip,
            "sticking": params.sticking(),
            "performer": {"name": d.character.name, "stature": d.character.params.get("stature"),
                          "body_mass": d.character.params.get("body_mass")},
            "drum": d.drum_name,
            "ik_tip_error_max": float(solution.tip_error.max()),
            "ik_butt_error_max": float(solution.butt_error.max()),
        }
        name = f"performer-{d.grip}-{params.articulation}-{params.dynamics}"
        references.append(Reference(rate=params.rate, q=solution.q, tip=d.tip, butt=solution.butt,
                                    strikes=d.strikes, name=name, meta=meta))
    return references


def perform(character: Character, drum: Drum, *, params: PerformerParams | None = None, **values) -> Reference:
    """A synthetic reference: ``character`` plays ``drum`` as ``params`` (or keyword values) say.

    Args:
        character: The performer (any size; one or two hands).
        drum: The drum played.
        params: A :class:`PerformerParams`; or give its fields as keywords.

    Returns:
        A :class:`~warp_percussion.bodies.reference.Reference` at ``params.rate``: joint angles ``q``
        (fulcrum at rest), stick tips (designed path; FK of ``q`` within 1 mm, typically 0.05 mm) and butts (FK),
        and the intended strikes (surface point, hand, striking speed); ``meta`` holds every
        parameter. Many performances: :func:`design_many`, then :func:`perform_designs`.

    Raises:
        UserError: Invalid parameters, a pattern needing a missing hand, an impact point off the
            head, a tempo too fast for one hand, or a path out of reach.
    """
    if params is not None and values:
        raise UserError("perform: give either a PerformerParams or keyword parameters, not both")
    return perform_designs([design(character, drum, params or PerformerParams(**values))])[0]
