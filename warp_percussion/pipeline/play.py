"""Play music: takes (scores) performed by the simulated drummer on a kit (docs/play.md).

The pipeline, stage by stage:

1. **notes** (:func:`prepare_take`): a score's notes onto the kit's pieces (note map, or pitch for
   timpani), articulations, limbs (:mod:`warp_percussion.performance.sticking`), target impact speeds
   (each piece's velocity map) and strike points; notes of one piece closer than
   :data:`MERGE_NOTES` are one stroke.
2. **segments** (:func:`segments`): every take is cut into windows of ``window`` seconds that run
   side by side as variants of one batch (many takes in one batch), each starting ``warmup`` seconds
   before its window from a posture solved for the planned path (the physics converges from it); a
   segment counts only the strikes whose onset lies in its own window, so no strike is counted
   twice or lost at a seam.
3. **rehearsal** (:func:`play`): the strokes are planned with no correction, played, and each
   note's strike is compared with the note: its stroke's time, speed and depth are corrected
   (iterative learning over repeats of the whole take) for ``passes`` more plays. The times and
   speeds reported are the kernel's contact events of the last play.
4. **tables**: one row per note (its own stroke's strike, timing and speed errors) and one per
   strike (every contact event in a window, extra strikes included), and the take's figures.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import warp as wp

from ..bodies.character import PLAYER_IK_GAIN, player_arm
from ..bodies.kit import Kit, load_kit
from ..bodies.reference import Reference
from ..core.errors import UserError
from ..core.memory import Estimate, reference_floats
from ..core.progress import progress_reporter
from ..gestures.ik import solve_ik
from ..performance.choke import Chokes, plan_chokes
from ..performance.clearance import keep_apart
from ..performance.pedal import HiHatPedal
from ..performance.sticking import MERGE_WINDOW, assign_limbs, merge_strokes
from ..performance.strokes import Footprints, Strokes, preparation_height, tip_paths
from ..score.notelist import find_scores, read_score
from ..score.notemap import load_note_map
from ..score.notes import Score
from ..sim.collisions import StickCollisions, find_stick_collisions
from ..sim.io import build_model, build_reference_bank
from ..sim.kinematics import forward_kinematics
from ..sim.simulator import SimOptions, Simulator
from .take_tables import MATCH_WINDOW, notes_table, per_note, strikes_table, take_summary

__all__ = ["MATCH_WINDOW", "MERGE_NOTES", "PlayOptions", "PlayResult", "STRIKE_FIELDS", "TakeNotes", "TakeResult",
           "kit_pieces", "match_strikes", "memory_estimate", "play", "play_files", "play_scores", "prepare_take",
           "ready_points", "segments"]

MERGE_NOTES = MERGE_WINDOW
"""Notes of one piece closer than this [s] are one stroke (the sticking's window)."""

REFERENCE_RATE = 1000.0
"""Rate [Hz] the planned tip paths are sampled at for the kernel."""

INITIAL_DEPTH = 0.004
"""How far [m] a stroke's first plan aims the tip centre into the surface (the arm's lag keeps it short)."""


@dataclass(frozen=True)
class PlayOptions:
    """How takes are played.

    Attributes:
        window: Segment window [s].
        warmup: Time [s] each segment starts before its window.
        tail: Time [s] each segment runs past its window (so a strike at the window's end completes).
        passes: Rehearsal corrections after the first play (0: play the plan as it is).
        dt: Simulation step [s]; contact sub-steps as ``sim.contact_substeps``.
        contact_substeps: Sub-steps of a step in or near contact.
        merge_gap: Re-contacts within this time [s] are one strike (a stick's chatter).
        batch_size: Segments per batch (None: all of them, up to :data:`DEFAULT_BATCH`).
        ik_gain: DLS gain λ of the hands and feet (the trained player's, :data:`PLAYER_IK_GAIN`).
        motion_rate: Rate [Hz] of the joint angles and tips kept for ``motion.parquet`` (None: none).
        device: Warp device.
        thread_count: CPU threads (default: one per core).
    """

    window: float = 4.0
    warmup: float = 1.0
    tail: float = 0.12
    passes: int = 4
    dt: float = 1.0e-3
    contact_substeps: int = 10
    merge_gap: float = 0.008
    batch_size: int | None = None
    ik_gain: float = PLAYER_IK_GAIN["trained"]
    motion_rate: float | None = None
    device: str | None = None
    thread_count: int | None = None

    def __post_init__(self):
        for key in ("window", "warmup", "tail", "dt", "merge_gap", "ik_gain"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise UserError(f"play {key} must be a positive number, got {value!r}")
        if not (isinstance(self.passes, int) and 0 <= self.passes <= 50):
            raise UserError(f"play passes must be an integer in 0..50, got {self.passes!r}")

    @property
    def duration(self) -> float:
        """Simulated time of one segment [s]."""
        return self.warmup + self.window + self.tail


DEFAULT_BATCH = 512
"""Most segments in one batch by default (≈ 2 GiB of reference and strike buffers)."""


@dataclass
class TakeNotes:
    """One take's notes as the kit plays them, (n,) each, in the score's order (by time).

    Attributes:
        name: The take's name (its output folder, relative to the input folder).
        score: The score.
        map_name: The note map used (``td11``, ``gm``, a file, or ``pitch`` for timpani).
        piece: Kit piece index, −1 where the note cannot be played.
        piece_name: The piece as tables name it (the hi-hat pedal's stop is ``hihat``; None: unmapped).
        articulation: Articulation (object).
        limb: Limb index (:data:`LIMBS`), −1 where no limb plays it.
        reason: Why a note is not played (object; None where it is).
        stroke: Index of the note whose stroke plays this one (itself, or the first of a merged group).
        target_speed: Impact speed the piece's velocity map asks for [m/s].
        point: Strike point on the surface [m], (n, 3).
        normal: The surface's normal there, (n, 3).
        unmapped: Notes of the score the map or kit cannot play, per note number.
        chokes: The score's chokes and the hands that hold them (docs/sticking.md, "Chokes").
    """

    name: str
    score: Score
    map_name: str
    piece: np.ndarray
    piece_name: np.ndarray
    articulation: np.ndarray
    limb: np.ndarray
    reason: np.ndarray
    stroke: np.ndarray
    target_speed: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    unmapped: dict[int, int] = field(default_factory=dict)
    chokes: Chokes = field(default_factory=Chokes.empty)

    @property
    def count(self) -> int:
        return int(self.piece.shape[0])

    @property
    def played(self) -> np.ndarray:
        """Notes that get a stroke (merged ones share their group's), (n,) bool."""
        return self.limb >= 0

    @property
    def leading(self) -> np.ndarray:
        """Notes that start their stroke (not merged into an earlier note's), (n,) bool."""
        return self.stroke == np.arange(self.count)


def kit_pieces(kit: Kit, score: Score, note_map: str) -> tuple[str, np.ndarray, np.ndarray, dict[int, int]]:
    """Map name, piece index (n,) (−1 unmapped), articulation (n,) and unmapped counts of a score on ``kit``."""
    n = len(score)
    if any(p.pitch for p in kit.pieces):  # tuned drums: the note is the pitch; lower pitches to larger drums
        order = sorted(range(kit.piece_count), key=lambda k: -kit.pieces[k].drum.radius)
        piece = np.full(n, -1, np.int64)
        for k in reversed(order):  # the largest drum whose range holds the pitch wins
            low, high = kit.pieces[k].pitch
            piece[(score.note >= low) & (score.note <= high)] = k
        notes, counts = np.unique(score.note[piece < 0], return_counts=True)
        return "pitch", piece, np.full(n, "head", dtype=object), {int(a): int(b) for a, b in zip(notes, counts)}
    mapping = load_note_map(note_map, score.note)
    names, articulation, unmapped = mapping.apply(score.note)
    lookup = {p.name: k for k, p in enumerate(kit.pieces) if p.kind != "stop"}
    stops = {p.reported: k for k, p in enumerate(kit.pieces) if p.kind == "stop"}
    piece = np.full(n, -1, np.int64)
    for name in set(names[names != None]):  # noqa: E711 (object array); a loop over the kit's pieces
        mine = names == name
        piece[mine] = lookup.get(name, -1)
        if name in stops:
            piece[mine & (articulation == "pedal")] = stops[name]
    lost = (piece < 0) & (names != None)  # noqa: E711 (object array): mapped to a piece this kit lacks
    for note, count in zip(*np.unique(score.note[lost], return_counts=True)):
        unmapped[int(note)] = unmapped.get(int(note), 0) + int(count)
    return mapping.name, piece, articulation, unmapped


def prepare_take(score: Score, kit: Kit, *, name: str | None = None, note_map: str = "auto") -> TakeNotes:
    """Stage 1: ``score``'s notes onto ``kit``: pieces, articulations, limbs, target speeds and places."""
    n = len(score)
    map_name, piece, articulation, unmapped = kit_pieces(kit, score, note_map)
    mapped = piece >= 0
    reason = np.full(n, None, dtype=object)
    reason[~mapped] = "unmapped note"
    # notes of one piece closer than MERGE_NOTES are one stroke: each points at its group's first
    # (sticking's rule: the window counts from the stroke's first note; overrides never merge)
    given = np.array([x is not None for x in score.limb], dtype=bool)
    stroke = merge_strokes(score.time, piece, mapped & ~given)
    leader = (stroke == np.arange(n)) & mapped
    points = np.zeros((n, 3))
    normals = np.tile([0.0, 0.0, 1.0], (n, 1))
    if mapped.any():
        points[mapped] = kit.strike_points(piece[mapped], articulation[mapped])
        normals[mapped] = np.stack([p.drum.normal for p in kit.pieces])[piece[mapped]]
    limb = np.full(n, -1, np.int64)
    lead = np.flatnonzero(leader)
    reported = np.array([p.reported for p in kit.pieces] + [None], dtype=object)
    # a note list's limb column wins over the kit's [sticking.limbs]; sticking checks either's reach
    rule = kit.sticking.limb_for(np.array(kit.piece_names, dtype=object)[piece[lead]], articulation[lead])
    override = np.where(given[lead], score.limb[lead], rule)
    limb[lead], lead_reason = assign_limbs(score.time[lead], reported[piece[lead]], articulation[lead], points[lead, 1],
                                           override, allowed=kit.reachable(piece[lead], points[lead]),
                                           rules=kit.sticking)
    reason[lead] = np.where(limb[lead] < 0, lead_reason, None)
    follower = mapped & ~leader
    limb[follower] = limb[stroke[follower]]
    reason[follower] = reason[stroke[follower]]
    speeds = np.zeros(n)
    for k, p in enumerate(kit.pieces):  # a loop over the kit's pieces
        mine = piece == k
        speeds[mine] = p.speeds.speed(score.velocity[mine])
    held = kit_pieces(kit, replace(score, time=score.choke_time, note=score.choke_note),
                      map_name if note_map == "auto" else note_map)[1]  # the notes' own map
    return TakeNotes(name=name or score.source, score=score, map_name=map_name, piece=piece,
                     piece_name=reported[piece], articulation=articulation, limb=limb, reason=reason, stroke=stroke, target_speed=speeds,
                     point=points, normal=normals, unmapped=unmapped, chokes=plan_chokes(score, kit, held, piece, limb))


def segments(durations: np.ndarray, options: PlayOptions) -> tuple[np.ndarray, np.ndarray]:
    """Stage 2: the segments of takes of ``durations`` [s] (t,): each segment's take (s,) and window start (s,) [s]."""
    counts = np.maximum(np.ceil(np.asarray(durations) / options.window).astype(np.int64), 1)
    take = np.repeat(np.arange(len(counts)), counts)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    start = (np.arange(take.shape[0]) - first[take]) * options.window
    return take, start


@dataclass
class _Corrections:
    """What the rehearsal has learned for each note's stroke, (n,) each."""

    time_shift: np.ndarray
    speed_scale: np.ndarray
    depth: np.ndarray

    @staticmethod
    def start(n: int) -> _Corrections:
        return _Corrections(np.zeros(n), np.ones(n), np.full(n, INITIAL_DEPTH))


def _strokes(take: TakeNotes, learned: _Corrections, tip_radius: np.ndarray, ready: np.ndarray) -> Strokes:
    """The planned strokes of a take's played, leading notes (one per stroke), sorted by limb then
    time, the two sticks kept apart (:func:`~warp_percussion.performance.clearance.keep_apart`)."""
    lead = np.flatnonzero(take.played & take.leading)
    lead = lead[np.lexsort((take.score.time[lead], take.limb[lead]))]
    limb = take.limb[lead]
    speed = take.target_speed[lead] * learned.speed_scale[lead]
    normal = take.normal[lead]
    point = take.point[lead] + (tip_radius[limb] - learned.depth[lead])[:, None] * normal
    return keep_apart(Strokes(time=take.score.time[lead] + learned.time_shift[lead], limb=limb, point=point,
                              normal=normal, speed=speed, height=preparation_height(speed, limb >= 2)), ready)


@dataclass
class TakeResult:
    """One played take.

    Attributes:
        take: Its notes as planned.
        strikes: Every strike of the last play in the take's windows, a dict of (k,) arrays (time [s],
            piece, limb, impact_speed [m/s], speed [m/s], x, y, z [m], peak_force [N], duration [s],
            note_index (−1: extra), pedal_angle [rad]: the hi-hat footboard's recorded angle at the
            onset), sorted by time.
        strike_force: Each strike's normal force from its onset [N], (k, window) at ``force_rate``.
        note_strike: Index into ``strikes`` of each note's own stroke's strike (−1: none), (n,).
        passes: The rehearsal's per-pass figures (F1, median |time error|), for the record.
        motion: Joint angles, tips, body poses and the plates' tilt at the motion rate, when asked for.
        stick_crossings: Episodes of the two sticks passing through each other (the kernel does
            not make them push apart: :mod:`warp_percussion.sim.collisions` finds them in the last
            play's recording at :data:`CROSSING_RATE` or the motion rate).
        stick_clearance: The closest approach [m] of the two sticks' surfaces (shafts as capsules)
            in the last play's windows; negative: they overlapped (inf: one stick).
    """

    take: TakeNotes
    strikes: dict
    strike_force: np.ndarray
    force_rate: float
    note_strike: np.ndarray
    passes: list = field(default_factory=list)
    motion: dict | None = None
    stick_crossings: int = 0
    stick_clearance: float = np.inf


def match_strikes(take: TakeNotes, strikes: dict) -> np.ndarray:
    """Each note's own stroke's strike (index into ``strikes``, −1: none), (n,): the strike of the
    note's limb on its piece nearest the note among those between its neighbours on that limb."""
    n = take.count
    out = np.full(n, -1, np.int64)
    lead = np.flatnonzero(take.played & take.leading)
    if not lead.size or not strikes["time"].size:
        return out
    # strokes in (limb, time) order; a strike belongs to the stroke of its limb nearest in time
    lead = lead[np.lexsort((take.score.time[lead], take.limb[lead]))]
    key_limb, key_time = take.limb[lead], take.score.time[lead]
    big = 1.0e6  # separates the limbs on one time axis
    axis = key_limb * big + key_time
    s_axis = strikes["limb"] * big + strikes["time"]
    i = np.clip(np.searchsorted(axis, s_axis), 1, len(axis) - 1) if len(axis) > 1 else np.zeros(len(s_axis), int)
    if len(axis) > 1:
        i = np.where(np.abs(axis[i - 1] - s_axis) <= np.abs(axis[i] - s_axis), i - 1, i)
    note = lead[i]
    same = (take.limb[note] == strikes["limb"]) & (take.piece_name[note] == strikes["piece"])
    error = np.abs(strikes["time"] - take.score.time[note])
    candidates = np.flatnonzero(same)
    order = candidates[np.lexsort((error[candidates], note[candidates]))]
    first = np.unique(note[order], return_index=True)[1]
    out[note[order[first]]] = order[first]
    return out[take.stroke]  # merged notes share their stroke's strike


class _Batch:
    """One batch of segments: the model and simulator allocated once, replayed each pass."""

    def __init__(self, kit: Kit, options: PlayOptions, count: int):
        self.kit, self.options = kit, options
        character = player_arm(kit.character, "trained")
        self.character = character
        self.model = build_model([character] * count, [kit.drums()] * count, ik_gain=options.ik_gain)
        record_rate = options.motion_rate or CROSSING_RATE
        self.sim_options = SimOptions(mode="hybrid", dt=options.dt, duration=options.duration,
                                      record_rate=min(record_rate, 1.0 / options.dt),
                                      thread_count=options.thread_count, contact_substeps=options.contact_substeps,
                                      merge_gap=options.merge_gap, strike_capacity=_capacity(options),
                                      force_window=0.02)
        self.simulator = None

    def play(self, paths: np.ndarray, holds: np.ndarray, progress=None):
        """Play segments whose tip paths are ``paths`` (s, f, limbs, 3) [m] at REFERENCE_RATE, a hand
        holding each plate over ``holds`` (s, pieces, 2) [s on the segment's clock] (``Model.plate_hold``)."""
        self.model.plate_hold.assign(holds)
        c = self.character
        s = paths.shape[0]
        q_rest = np.broadcast_to(c.q_rest, (paths.shape[1], c.dof_count))
        references = [Reference(rate=REFERENCE_RATE, q=q_rest, tip=paths[k]) for k in range(s)]
        bank = build_reference_bank(references, np.arange(s))
        q0 = solve_ik(c, paths[:, 0]).q
        if self.simulator is None:
            self.simulator = Simulator(self.model, bank, self.sim_options, q0)
        else:
            self.simulator.bank = bank
            self.simulator.reset(q0)
        return self.simulator.run(progress=progress)


def memory_estimate(segment_count: int, longest_take: float, kit: Kit, options: PlayOptions,
                    *, sample_rate: int = 48000, stems: bool = False) -> Estimate:
    """What playing ``segment_count`` segments (the longest take ``longest_take`` [s]) allocates at
    once: a batch's references (host paths in float64 and the device bank), strike buffers and force
    windows, and the longest take's audio (mix and stems, float64 while mixing)."""
    batch = options.batch_size or min(DEFAULT_BATCH, max(segment_count, 1))
    c = kit.character
    frames = options.duration * REFERENCE_RATE + 2
    sim = SimOptions(dt=options.dt, duration=options.duration, contact_substeps=options.contact_substeps,
                     strike_capacity=_capacity(options), force_window=0.02)
    reference = batch * frames * (8.0 * 3 * c.hand_count + 4.0 * reference_floats(c.dof_count, c.hand_count))
    strikes = batch * sim.strike_capacity * 4.0 * (sim.window_length + 16) * 2  # device buffers and host copy
    channels = 2 * (1 + (kit.piece_count if stems else 0))
    audio = (longest_take + 2.0) * sample_rate * channels * 8.0 * 2
    return Estimate({"references": reference, "strike buffers": strikes, "audio": audio},
                    "the takes' length, --batch-size" + (", --stems" if stems else ""))


def _plate_holds(takes: list[TakeNotes], take: np.ndarray, start: np.ndarray, options: PlayOptions,
                 kit: Kit) -> np.ndarray:
    """``Model.plate_hold`` of segments of ``take`` (s,) with windows from ``start`` [s] (s,), (s,
    pieces, 2) float32 on each segment's clock (0 at its warm-up's start): per plate, the first held
    choke whose hold overlaps the segment (one interval a plate: a second in one segment is heard,
    not felt); (inf, inf) for none."""
    holds = np.full((take.shape[0], kit.piece_count, 2), np.inf, np.float32)
    begin = start - options.warmup
    for k in np.unique(take):  # a loop over the batch's takes; their segments and chokes at once
        chokes = takes[k].chokes
        mine = np.flatnonzero(take == k)
        held = np.flatnonzero(chokes.held)
        overlap = ((chokes.start[held][None] < begin[mine, None] + options.duration)
                   & (chokes.until[held][None] > begin[mine, None]))
        seg, j = np.nonzero(overlap)  # by segment, then choke in grab order
        piece = chokes.piece[held[j]]
        first = np.unique(seg * kit.piece_count + piece, return_index=True)[1]  # each plate's first choke
        on, j, piece = mine[seg[first]], held[j[first]], piece[first]
        holds[on, piece] = np.stack([chokes.start[j] - begin[on], chokes.until[j] - begin[on]], axis=1)
    return holds


def _capacity(options: PlayOptions) -> int:
    """Strike buffer per segment: 40 strikes a second (four limbs at 10 Hz), with room to spare."""
    return int(np.ceil(40.0 * options.duration)) + 16


def ready_points(kit: Kit) -> np.ndarray:
    """Where each limb waits without strokes [m], (limbs, 3): the drummer's rest posture's tips,
    the hands lifted 0.1 m."""
    tips = forward_kinematics(kit.character, kit.character.q_rest[None]).tip[0]
    return tips + np.array([[0.0, 0.0, 0.1]] * 2 + [[0.0, 0.0, 0.0]] * 2)


def play(takes: list[TakeNotes], kit: Kit, options: PlayOptions = PlayOptions(), *, progress=None) -> list[TakeResult]:
    """Stages 2–4 for ``takes`` on ``kit``: segments in batches, the rehearsal, the tables."""
    durations = np.array([max(t.score.duration, float(t.score.time.max(initial=0.0)) + 0.5) for t in takes])
    seg_take, seg_start = segments(durations, options)
    batch = options.batch_size or min(DEFAULT_BATCH, seg_take.shape[0])
    tip_radius = np.array([s.tip_radius for s in kit.character.sticks])
    ready = ready_points(kit)
    pedal = HiHatPedal.of(kit)  # the left foot follows a score's recorded hi-hat pedal between its strokes
    pieces = Footprints.of(kit, float(tip_radius[:2].max()))  # what a hand moving down keeps its height over
    # each take's smoothed pedal, once: the same for every batch and pass
    pedals = [HiHatPedal.smoothed(t.score.pedal_time, t.score.pedal_value) if pedal and t.score.pedal_time.size
              else None for t in takes]
    frames = int(round(options.duration * REFERENCE_RATE)) + 2
    local_time = np.arange(frames) / REFERENCE_RATE - options.warmup  # relative to the window start
    learned = [_Corrections.start(t.count) for t in takes]
    history = [[] for _ in takes]
    total = (options.passes + 1) * seg_take.shape[0] * int(round(options.duration / options.dt))
    runner = None
    with wp.ScopedDevice(options.device), progress_reporter(progress, total, "variant-steps",
                                                            description="play") as report:
        for rehearsal in range(options.passes + 1):
            planned = [_strokes(t, learned[k], tip_radius, ready) for k, t in enumerate(takes)]
            collected = [[] for _ in takes]
            moving = [[] for _ in takes]
            crossings = np.zeros(len(takes), np.int64)
            clearance = np.full(len(takes), np.inf)
            last = rehearsal == options.passes
            for b0 in range(0, seg_take.shape[0], batch):
                rows = np.arange(b0, min(b0 + batch, seg_take.shape[0]))
                if runner is None or runner.model.variant_count != rows.shape[0]:
                    runner = _Batch(kit, options, rows.shape[0])
                paths = np.empty((rows.shape[0], frames, kit.character.hand_count, 3), np.float32)
                for k in np.unique(seg_take[rows]):  # a loop over the batch's takes; their segments at once
                    mine = np.flatnonzero(seg_take[rows] == k)
                    times = (seg_start[rows[mine], None] + local_time[None, :]).ravel()
                    hold = pedal.hold(takes[k].score, times, pedals[k]) if pedal else None
                    paths[mine] = tip_paths(planned[k], ready, times, hold, pieces).reshape(mine.shape[0], frames, -1, 3)
                out = runner.play(paths, _plate_holds(takes, seg_take[rows], seg_start[rows], options, kit),
                                  progress=report)
                table, force = _batch_strikes(out, seg_start[rows], options, kit)
                take_of = seg_take[rows][table.pop("variant")]
                for k in np.unique(seg_take[rows]):
                    mine = take_of == k
                    collected[k].append(({f: v[mine] for f, v in table.items()}, force[mine]))
                if last:
                    found = _batch_crossings(out, options, runner.sim_options, kit)
                    np.add.at(crossings, seg_take[rows], found.count)
                    np.minimum.at(clearance, seg_take[rows], found.closest)
                if last and options.motion_rate:
                    motion = _batch_motion(out, seg_start[rows], options, runner.sim_options)
                    for k in np.unique(seg_take[rows]):
                        mine = seg_take[rows] == k  # the take's segments, in time order
                        moving[k].append({f: v[mine].reshape((-1,) + v.shape[2:]) for f, v in motion.items()})
            results = []
            for k, t in enumerate(takes):
                strikes, force = _join(collected[k])
                note_strike = match_strikes(t, strikes)
                history[k].append(_pass_figures(t, strikes, note_strike))
                if rehearsal < options.passes:
                    _learn(t, learned[k], strikes, note_strike)
                motion = None
                if moving[k]:
                    motion = {f: np.concatenate([m[f] for m in moving[k]]) for f in moving[k][0]}
                    keep = motion["time"] <= t.score.duration  # the last window runs past the take's end
                    motion = {f: v[keep] for f, v in motion.items()}
                results.append(TakeResult(take=t, strikes=strikes, strike_force=force,
                                          force_rate=runner.sim_options.force_rate, note_strike=note_strike,
                                          passes=history[k], motion=motion, stick_crossings=int(crossings[k]),
                                          stick_clearance=float(clearance[k])))
    return results


STRIKE_FIELDS = ("time", "piece", "limb", "impact_speed", "x", "y", "z", "peak_force", "impulse", "duration",
                 "bounces", "rim")
"""A strike table's columns (a take's ``strikes``, each (k,)), ``variant`` and ``pedal_angle`` aside."""


def _batch_strikes(out, start: np.ndarray, options: PlayOptions, kit: Kit) -> tuple[dict, np.ndarray]:
    """The strikes of a batch's segments (window starts ``start`` [s], (s,)) whose onset lies in their
    own segment's window, in take time, with each one's ``variant``; and their force windows."""
    capacity = out.events.shape[1]
    valid = np.arange(capacity)[None, :] < out.event_count[:, None]
    onset = start[:, None] - options.warmup + out.events["onset"].astype(np.float64)
    keep = valid & (onset >= start[:, None]) & (onset < start[:, None] + options.window)
    variant, slot = np.nonzero(keep)
    e = out.events[variant, slot]
    reported = np.array([p.reported for p in kit.pieces], dtype=object)
    point = e["point"].astype(np.float64).reshape(-1, 3)
    table = {"variant": variant, "time": onset[variant, slot], "piece": reported[e["piece"]],
             "limb": e["hand"].astype(np.int64), "impact_speed": e["velocity"].astype(np.float64),
             "x": point[:, 0], "y": point[:, 1], "z": point[:, 2], "peak_force": e["peak_force"].astype(np.float64),
             "impulse": e["impulse"].astype(np.float64), "duration": e["duration"].astype(np.float64),
             "bounces": e["bounces"].astype(np.int64), "rim": e["surface"].astype(np.int64) == 1,
             "pedal_angle": _pedal_angle(out, variant, e["onset"].astype(np.float64), kit)}
    return table, out.force_window[variant, slot]


def _pedal_angle(out, variant: np.ndarray, onset: np.ndarray, kit: Kit) -> np.ndarray:
    """The hi-hat footboard's recorded angle [rad] at each strike's onset [s from its segment's start]
    (its variant's recording, linearly between frames), (k,); NaN for a player without one."""
    names = kit.character.joint_names
    if "left_foot" not in names:
        return np.full(variant.shape[0], np.nan)
    q = out.recording["q"][:, :, names.index("left_foot")].astype(np.float64)
    frame = np.clip(onset / (out.time[1] - out.time[0]), 0.0, q.shape[1] - 1.0)
    low = np.minimum(frame.astype(np.int64), q.shape[1] - 2)
    w = frame - low
    return (1.0 - w) * q[variant, low] + w * q[variant, low + 1]


CROSSING_RATE = 100.0
"""Rate [Hz] the last play is recorded at to look for sticks passing through each other."""


def _window_frames(out, options: PlayOptions, sim: SimOptions) -> tuple[np.ndarray, np.ndarray]:
    """The recorded frames' times from the window start [s] (f,), and which lie inside the window (f,) bool."""
    frame_time = np.arange(out.recording["q"].shape[1]) * sim.record_every * sim.dt - options.warmup
    return frame_time, (frame_time >= -1e-9) & (frame_time < options.window - 1e-9)


def _batch_crossings(out, options: PlayOptions, sim: SimOptions, kit: Kit) -> StickCollisions:
    """Stick-stick crossing episodes and clearances inside each segment's own window (s,)."""
    frame_time, inside = _window_frames(out, options, sim)
    sticks = [0, 1]  # the hands' sticks; the feet's beater and footboard never meet them
    radius = np.array([kit.character.sticks[h].radius for h in sticks])
    return find_stick_collisions(frame_time[inside], out.recording["tip"][:, inside][:, :, sticks],
                                 out.recording["butt"][:, inside][:, :, sticks], radius)


def _batch_motion(out, start: np.ndarray, options: PlayOptions, sim: SimOptions) -> dict:
    """The batch's recorded frames inside each segment's own window, in take time: ``time`` (s, f)
    [s], ``q`` (s, f, dof) [rad], ``tip`` and ``tip_ref`` (s, f, limbs, 3) [m], ``body_pos`` (s, f, dof, 3)
    [m], ``body_rot`` (s, f, dof, 4) and each piece's ``tilt`` (s, f, pieces, 2) [rad]."""
    frame_time, inside = _window_frames(out, options, sim)
    r = out.recording
    return {"time": start[:, None] + frame_time[None, inside],
            **{f: r[f][:, inside] for f in ("q", "tip", "tip_ref", "body_pos", "body_rot", "tilt")}}


def _join(parts: list) -> tuple[dict, np.ndarray]:
    tables = [p[0] for p in parts]
    strikes = {k: np.concatenate([t[k] for t in tables]) for k in tables[0]}  # STRIKE_FIELDS and pedal_angle
    force = np.concatenate([p[1] for p in parts])
    order = np.lexsort((strikes["limb"], strikes["time"]))
    return {k: v[order] for k, v in strikes.items()}, force[order]


def _pass_figures(take: TakeNotes, strikes: dict, note_strike: np.ndarray) -> dict:
    err = per_note(strikes["time"], note_strike) - take.score.time
    hit = np.isfinite(err) & (np.abs(err) <= MATCH_WINDOW)
    return {"matched": int(hit.sum()), "notes": take.count,
            "median_abs_time_error": float(np.nanmedian(np.abs(err))) if np.isfinite(err).any() else None}


TIME_LEARNING = 0.9
"""Share of a note's timing error its next play corrects."""
SPEED_LEARNING = 0.8
"""Exponent of the speed correction: scale ← scale · (target / simulated) ** SPEED_LEARNING."""
MISS_DEPTH = 0.004
"""A missed stroke aims this much [m] deeper next time (and 15 % faster)."""


def _learn(take: TakeNotes, learned: _Corrections, strikes: dict, note_strike: np.ndarray) -> None:
    """One step of iterative learning for each leading note's stroke."""
    lead = take.played & take.leading
    hit = lead & (note_strike >= 0)
    missed = lead & (note_strike < 0)
    error = strikes["time"][note_strike[hit]] - take.score.time[hit]
    learned.time_shift[hit] -= TIME_LEARNING * np.clip(error, -0.05, 0.05)
    ratio = take.target_speed[hit] / np.maximum(strikes["impact_speed"][note_strike[hit]], 0.05)
    learned.speed_scale[hit] = np.clip(learned.speed_scale[hit] * ratio**SPEED_LEARNING, 0.3, 4.0)
    learned.depth[missed] += MISS_DEPTH
    learned.speed_scale[missed] = np.minimum(learned.speed_scale[missed] * 1.15, 4.0)


@dataclass
class PlayResult:
    """Played takes (what :func:`play_files` returns): per take its :class:`TakeResult`, and every
    take's tables as pandas DataFrames with a ``take`` column."""

    results: list[TakeResult]
    kit: Kit
    wall_time: float

    def __repr__(self) -> str:
        notes = sum(r.take.count for r in self.results)
        return f"<PlayResult: {len(self.results)} take(s), {notes} notes on kit {self.kit.name!r}>"

    def _tables(self, make):
        import pandas as pd

        frames = [make(r).assign(take=r.take.name) for r in self.results]
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()

    @property
    def notes(self):
        """One row per note (``notes.parquet``'s columns and ``take``)."""
        return self._tables(notes_table)

    @property
    def strikes(self):
        """One row per strike (``strikes.parquet``'s columns and ``take``)."""
        return self._tables(strikes_table)

    @property
    def summary(self):
        """One row per take: counts, F1, timing and speed errors (``summary.csv``)."""
        import pandas as pd

        return pd.DataFrame([{k: v for k, v in take_summary(r).items() if not isinstance(v, (dict, list))}
                             for r in self.results])


def play_files(paths, *, kit: str | Kit = "rock", note_map: str = "auto", channel: int | None = 9,
               left_handed: bool = False, progress=None, **options) -> PlayResult:
    """Play MIDI files or note lists (a path, or a list of paths and folders) on ``kit``.

    Args:
        paths: ``.mid``/``.midi``/``.csv``/``.parquet`` files or folders of them.
        kit: A bundled kit name, a kit TOML file or a :class:`~warp_percussion.bodies.kit.Kit`.
        note_map: ``auto``, ``gm``, ``td11`` or a TOML map (docs/score.md).
        channel: MIDI channel of the drums, 0-based (9: General MIDI's channel 10); None: all.
        left_handed: Mirror the kit and the player.
        progress: True for a bar, or a callback (:mod:`warp_percussion.core.progress`).
        **options: Fields of :class:`PlayOptions` (``passes``, ``window``, ``batch_size``, ...).

    Returns:
        A :class:`PlayResult` (``.notes``, ``.strikes``, ``.summary`` as DataFrames).
    """
    items = [paths] if isinstance(paths, (str, Path)) else list(paths)
    scores, names = [], []
    for given in items:
        root = Path(given)
        for path in find_scores(root):
            scores.append(read_score(path, channel=channel))
            names.append(path.with_suffix("").name if root.is_file() else str(path.relative_to(root).with_suffix("")))
    return play_scores(scores, names, kit=kit, note_map=note_map, left_handed=left_handed,
                       options=PlayOptions(**options), progress=progress)


def load_kit_for(kit: str | Kit, left_handed: bool = False) -> Kit:
    """``kit`` itself, or the bundled kit or TOML file it names."""
    return kit if isinstance(kit, Kit) else load_kit(kit, left_handed=left_handed)


def play_scores(scores: list[Score], names: list[str], *, kit: str | Kit = "rock", note_map: str = "auto",
                left_handed: bool = False, options: PlayOptions = PlayOptions(), progress=None) -> PlayResult:
    """Stages 1–4 for ``scores`` (one take each, named ``names``)."""
    start = _time.perf_counter()
    kit = load_kit_for(kit, left_handed)
    takes = [prepare_take(s, kit, name=n, note_map=note_map) for s, n in zip(scores, names)]
    results = play(takes, kit, options, progress=progress)
    return PlayResult(results=results, kit=kit, wall_time=_time.perf_counter() - start)
