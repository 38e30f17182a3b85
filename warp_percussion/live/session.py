"""The live stepping API: one simulated drummer stepped in real time, notes scheduled into it (docs/live.md).

A :class:`Session` holds one character on one kit (a :class:`~warp_percussion.sim.simulator.Simulator`
of one variant, allocated once) and a planner. Notes arrive (:meth:`Session.schedule`,
:meth:`Session.note`); each becomes a stroke as play's notes do (limb by the sticking rules applied
incrementally over the strokes already planned, target speed from the piece's velocity map, strike
point), and the reference tip path of every limb is rewritten with
:func:`~warp_percussion.performance.strokes.tip_paths` ahead of the simulation clock, never behind it:
frames from the next step on are blended from what was written to the new plan by a quintic that ends
when the new stroke's down-stroke starts or after :data:`BLEND_SHARE` of the time to the stroke, whichever is later,
so the reference stays smooth at the clock; a blend up to a higher piece climbs in its first half (over the piece's
edge, as tip_paths' moves do). The bank holds
:data:`EPOCH` seconds plus a look-ahead window of frames; every :data:`EPOCH` the kernel's clock is moved
back (:meth:`~warp_percussion.sim.simulator.Simulator.rebase`) and the window rolls on.

A strike is reported once its force window is complete (``force_window`` after its onset) and added to
the kit's streaming sound (:class:`~warp_percussion.sound.stream.KitStream`: the kit's modal models
advanced by each step's samples, a constant work per block), so the audio that :meth:`Session.step`
returns lags the clock by :data:`AUDIO_DELAY`: the force window and :data:`SLACK`, in which a real-time
loop may do a step's planning and sounding ahead (:meth:`Session.prepare`) while its audio is ready.
"""

from __future__ import annotations

import bisect
import copy
import math
from dataclasses import dataclass, field, replace

import numpy as np
import warp as wp

from ..bodies.character import PLAYER_IK_GAIN, player_arm
from ..bodies.kit import Kit, Sticking, load_kit
from ..bodies.reference import Reference
from ..core.errors import UserError
from ..gestures.ik import solve_ik
from ..outputs.takes import strike_sounds
from ..performance.sticking import assign_limbs
from ..performance.strokes import REBOUND, Strokes, preparation_height, smoothstep, tip_paths
from ..pipeline.play import (
    INITIAL_DEPTH,
    MERGE_NOTES,
    STRIKE_FIELDS,
    TakeNotes,
    TakeResult,
    kit_pieces,
    match_strikes,
    ready_points,
)
from ..score.notemap import PIECE_ARTICULATIONS
from ..score.notes import LIMBS, Score, TempoMap
from ..sim.io import build_model, build_reference_bank
from ..sim.simulator import SimOptions, Simulator
from ..sound.stream import KitStream

__all__ = ["AUDIO_DELAY", "EPOCH", "FORCE_WINDOW", "MODES", "SLACK", "Session", "StepResult", "session_take"]

MODES = ("lookahead", "immediate")
EPOCH = 1.0
"""Seconds of kernel time between two moves of its clock back (the reference window's roll)."""
CHUNK = 0.05
"""Most steps [s] of one launch (the planner runs between launches)."""
FORCE_WINDOW = 0.02
"""Each strike's force window [s]: it sounds when the window is complete."""
SLACK = 0.01
"""How long [s] a strike reported may wait to be sounded (:meth:`Session.prepare`, or the step that needs it)."""
AUDIO_DELAY = FORCE_WINDOW + SLACK
"""The audio a step returns lags the simulation clock by this [s] (a strike not yet reported starts later)."""
MIN_BLEND = 0.02
"""Shortest blend [s] from the written reference to a new plan."""
BLEND_SHARE = 0.4
"""Least share of the time to a new stroke [×] its blend from the written reference lasts."""
CLIMB_MOVE = 0.05
"""Sideways distance [m] from the written tip to the new plan's over which a blend up to a higher piece climbs
first (a move between pieces; a stroke on the same piece blends as one)."""
MIN_HEIGHT = 0.01
"""Lowest preparation height [m] of a stroke short of time."""
MIN_SPEED = 0.1
"""Lowest target speed [m/s] in a calibration's ``1 / speed``."""
MAX_SHIFT = 0.008
"""Largest calibration shift [s] a stroke is planned with (a fit stretched beyond the speeds it saw stops here)."""
IMMEDIATE_FALL = 0.04
"""Down-stroke time [s] of an immediate-mode stroke (its height is what the speed reaches in it, at most
play's preparation height)."""
LIVE_STICKING = ("min_interval", "double_interval", "far")
"""The sticking rules a live edit may change (``sticking.NAME``); a session starts from its kit's."""
SETTINGS = {"tempo": 1.0, "dynamics": 1.0, "gain": 1.0,
            **{f"sticking.{k}": getattr(Sticking, k) for k in LIVE_STICKING}}
"""Live edits (:meth:`Session.set`) and their defaults (the sticking ones: a kit without ``[sticking]``'s);
``gain.PIECE`` [×] and ``placement.PIECE`` (an offset [m], three numbers) name a piece."""


@dataclass
class StepResult:
    """What :meth:`Session.step` produced.

    Attributes:
        strikes: The strikes reported in these steps, a dict of (k,) arrays (``time`` [s] on the session
            clock, ``piece``, ``limb``, ``impact_speed`` [m/s], ``x``, ``y``, ``z`` [m], ``peak_force`` [N],
            ``impulse`` [N·s], ``duration`` [s], ``bounces``, ``rim``): the kernel's events.
        audio: Stereo samples of session time ``[t0 − AUDIO_DELAY, t1 − AUDIO_DELAY)``, (samples, 2) float32.
        time: The session clock after the steps [s].
    """

    strikes: dict
    audio: np.ndarray
    time: float


@dataclass
class _Notes:
    """Every note that arrived, (n,) lists (the session's notes table)."""

    arrival: list = field(default_factory=list)
    due: list = field(default_factory=list)
    note: list = field(default_factory=list)
    velocity: list = field(default_factory=list)
    piece: list = field(default_factory=list)
    articulation: list = field(default_factory=list)
    limb: list = field(default_factory=list)
    reason: list = field(default_factory=list)
    stroke: list = field(default_factory=list)
    speed: list = field(default_factory=list)
    point: list = field(default_factory=list)
    normal: list = field(default_factory=list)


@dataclass
class _Planner:
    """The planner's state: notes waiting to arrive, notes, planned strokes and the settings."""

    queued: list = field(default_factory=list)  # (arrival score time, order, note, velocity, piece, articulation)
    notes: _Notes = field(default_factory=_Notes)
    strokes: dict = field(default_factory=lambda: {k: [] for k in ("time", "limb", "point", "normal", "speed",
                                                                   "height", "note", "piece")})
    blend_end: np.ndarray = field(default_factory=lambda: np.full(len(LIMBS), -np.inf))
    settings: dict = field(default_factory=lambda: dict(SETTINGS))
    tempo_anchor: tuple = (0.0, 0.0)  # (session time, score time) where the tempo scale last changed
    moves: list = field(default_factory=list)  # (session time, piece index, offset) placements to apply
    order: int = 0


class Session:
    """One character on one kit, stepped by the caller (docs/live.md).

    Args:
        kit: A bundled kit's name or a :class:`~warp_percussion.bodies.kit.Kit`.
        latency: Look-ahead [s]: a note is struck at its arrival plus this (look-ahead mode).
        mode: ``"lookahead"`` or ``"immediate"`` (each note as soon as the body can).
        sample_rate: Audio rate [Hz].
        dt: Simulation step [s].
        note_map: Note map of :meth:`note` (``gm``, ``td11`` or a TOML file).
        device: Warp device (default: cpu).
        calibration: Kit piece name → ``(a, b)``: the body's lag on it, ``a + b / v`` [s] at target speed ``v``
            [m/s] (:func:`~warp_percussion.live.calibration.calibrate`): a stroke is planned that long before its
            note is due. None: the strokes as planned, unrehearsed.
    """

    def __init__(self, kit: str | Kit = "rock", *, latency: float = 0.15, mode: str = "lookahead",
                 sample_rate: int = 48000, dt: float = 1.0e-3, note_map: str = "gm", device=None,
                 calibration: dict | None = None):
        if mode not in MODES:
            raise UserError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
        if not (isinstance(latency, (int, float)) and 0.0 <= latency <= 2.0):
            raise UserError(f"latency: expected seconds in [0, 2], got {latency!r}")
        if not (isinstance(sample_rate, int) and 8000 <= sample_rate <= 192000):
            raise UserError(f"sample_rate: expected 8000..192000 Hz, got {sample_rate!r}")
        if not (isinstance(dt, float) and 1e-4 <= dt <= 2e-3):
            raise UserError(f"dt: expected a step in [1e-4, 2e-3] s, got {dt!r}")
        self.kit = kit if isinstance(kit, Kit) else load_kit(kit)
        self.latency, self.mode, self.sample_rate, self.dt = float(latency), mode, sample_rate, dt
        self.note_map = note_map
        self.calibration = dict(calibration or {})
        from threadpoolctl import ThreadpoolController

        self._blas = ThreadpoolController()  # one BLAS thread while stepping: its products are small
        self.device = wp.get_device(device)
        self.character = player_arm(self.kit.character, "trained")
        self.epoch_steps = int(round(EPOCH / dt))
        self.chunk_steps = max(1, int(round(CHUNK / dt)))
        self.frame_count = self.epoch_steps + self.chunk_steps + int(math.ceil((self.latency + 1.5) / dt))
        self.ready = ready_points(self.kit)
        self.tip_radius = np.array([s.tip_radius for s in self.kit.character.sticks])
        self._piece_index = {p.name: k for k, p in enumerate(self.kit.pieces) if p.kind != "stop"}
        self._reported = np.array([p.reported for p in self.kit.pieces], dtype=object)
        self._sound_setup()
        with wp.ScopedDevice(self.device):
            self.model = build_model([self.character], [self.kit.drums()], ik_gain=PLAYER_IK_GAIN["trained"],
                                     device=self.device)
            self._centers = self.model.drum_center.numpy().copy()
            self.options = SimOptions(mode="hybrid", dt=dt, duration=self.chunk_steps * dt, record_rate=1.0 / dt,
                                      contact_substeps=10, merge_gap=0.008,
                                      strike_capacity=int(40 * EPOCH + 40 * CHUNK) + 64, force_window=FORCE_WINDOW)
            self._q_rest = np.broadcast_to(self.character.q_rest, (self.frame_count, self.character.dof_count))
            self._frames = np.broadcast_to(self.ready, (self.frame_count,) + self.ready.shape).copy()
            self.simulator = Simulator(self.model, self._bank(), self.options, self._q0())
        self.reset()

    # -- the public API ---------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """The session clock [s]: the time of the next step."""
        return (self._origin + self._step) * self.dt

    def reset(self) -> None:
        """Back to time 0: the drummer at rest at its ready posture, no notes, silence; settings kept."""
        rules = {f"sticking.{k}": getattr(self.kit.sticking, k) for k in LIVE_STICKING}  # the kit's [sticking]
        settings = getattr(self, "_planner", _Planner(settings={**SETTINGS, **rules})).settings
        self._planner = _Planner(settings=settings)
        self._origin, self._step = 0, 0
        self._frames[:] = self.ready
        self._centers[:] = np.stack([p.drum.center for p in self.kit.pieces])[None].astype(np.float32)
        self.model.drum_center.assign(self._centers)
        self._upload()
        self.simulator.reset(self._q0())
        counts = self.simulator.strikes.count
        self._count = counts.numpy() if self.device.is_cpu else None  # a view of the kernel's counts on the CPU
        self._reported_events = np.zeros(self.options.strike_capacity, bool)
        self._stream.reset()
        self._unsounded: list[tuple[dict, np.ndarray]] = []  # strikes reported, not yet added to the sound
        self._strikes: list[dict] = []
        self._forces: list[np.ndarray] = []

    def schedule(self, time: float, piece: str, velocity: int, articulation: str | None = None) -> None:
        """A note on ``piece`` (a kit piece name, e.g. ``snare``) that arrives at ``time`` [s, score time:
        the tempo scale maps it onto the session clock], MIDI ``velocity`` 1..127. It is planned when the
        clock reaches its arrival (as a note played then would be), struck ``latency`` later (look-ahead)
        or as soon as the body can (immediate)."""
        if piece not in self._piece_index:
            raise UserError(f"piece {piece!r}: the kit {self.kit.name!r} has {', '.join(self._piece_index)}")
        articulation = articulation or PIECE_ARTICULATIONS.get(piece, ("head",))[0]
        k = self._piece_index[piece]
        if articulation == "pedal":
            k = next((i for i, p in enumerate(self.kit.pieces) if p.kind == "stop" and p.reported == piece), k)
        self._queue(time, -1, velocity, k, articulation)

    def note(self, note_number: int, velocity: int, time: float | None = None) -> None:
        """A MIDI note through the session's note map (a tuned kit: the note is the pitch), arriving at
        ``time`` [s] (default: now); an unmapped note is recorded as unplayable."""
        if not 0 <= int(note_number) <= 127:
            raise UserError(f"note: expected a MIDI note 0..127, got {note_number!r}")
        score = Score("live", np.zeros(1), np.array([note_number], np.int16), np.array([velocity], np.int16),
                      np.array([None], dtype=object), 0.0, TempoMap.constant(), np.zeros(0), np.zeros(0, np.int16))
        _, piece, articulation, _ = kit_pieces(self.kit, score, self.note_map)
        when = self._score_time(self.time) if time is None else time
        self._queue(when, int(note_number), velocity, int(piece[0]), articulation[0])

    def set(self, key: str, value) -> None:
        """A live edit, taking effect at the next stroke planned (strokes already planned keep theirs):
        ``tempo`` (scale of the schedule's times), ``dynamics`` (scale of impact speeds), ``gain`` and
        ``gain.PIECE`` (sound), ``sticking.min_interval`` / ``double_interval`` / ``far`` [s, s, m]
        (:func:`~warp_percussion.performance.sticking.assign_limbs`), ``placement.PIECE`` (offset [m]
        of the piece from the kit's place, three numbers; the piece moves once its strokes planned before
        the edit are struck)."""
        plan = self._planner
        name, _, piece = key.partition(".")
        if name == "placement" and piece in self._piece_index:
            offset = np.asarray(value, np.float64).reshape(-1)
            if offset.shape != (3,) or not np.all(np.isfinite(offset)) or np.abs(offset).max() > 0.3:
                raise UserError(f"set {key}: expected three offsets [m] within ±0.3, got {value!r}")
            k = self._piece_index[piece]
            plan.settings[key] = offset
            mine = [t for t, p in zip(plan.strokes["time"], plan.strokes["piece"]) if p == k]
            plan.moves.append((max(mine + [self.time]) + 0.03, k, offset))
            return
        if not (key in SETTINGS or (name == "gain" and piece in self._piece_index)):
            known = ", ".join(list(SETTINGS) + ["gain.PIECE", "placement.PIECE"])
            raise UserError(f"set: unknown key {key!r}; known: {known}")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise UserError(f"set {key}: expected a positive number, got {value!r}")
        if key == "tempo":
            plan.tempo_anchor = (self.time, self._score_time(self.time))
        plan.settings[key] = float(value)

    def step(self, n: int = 1) -> StepResult:
        """Advance ``n`` control steps: plan the notes that arrived, launch the step kernel, report the
        strikes whose force windows completed, and return the audio of the same span (lagging
        :data:`AUDIO_DELAY`)."""
        if not (isinstance(n, (int, np.integer)) and n >= 0):
            raise UserError(f"step: expected a number of steps >= 0, got {n!r}")
        done = []
        left = int(n)
        with self._blas.limit(limits=1, user_api="blas"):
            while left:
                m = min(left, self.chunk_steps, self.epoch_steps + self.chunk_steps - self._step)
                self._plan()
                self.simulator.advance(self._step, self._step + m)
                self._step += m
                left -= m
                done += self._collect()
                if self._step >= self.epoch_steps:
                    self._roll()
            end = int(round((self.time - AUDIO_DELAY) * self.sample_rate))
            self._sound(end)
            audio = np.clip(self._stream.render(max(end - self._stream.sample, 0)), -1.0, 1.0).astype(np.float32)
        return StepResult(strikes=_concat(done), audio=audio, time=self.time)

    def prepare(self) -> None:
        """Do now what the next :meth:`step` would begin with: plan the notes that have arrived by the clock
        and add the strikes reported to the sound (a real-time loop calls it while its audio is ready ahead,
        so that the step that follows has only the simulation and its audio to do)."""
        plan = self._planner
        due = plan.queued and self._session_time(plan.queued[0][0]) <= self.time + 1e-9
        if not (due or self._unsounded or (plan.moves and plan.moves[0][0] <= self.time)):
            return
        with self._blas.limit(limits=1, user_api="blas"):
            self._plan()
            self._sound()

    @property
    def state(self) -> dict:
        """Everything the session's future depends on, copied: the clock, the simulation's state and strike
        buffers, the written reference, the planner and the audio still ringing. :meth:`set_state` of it
        replays the same steps bit for bit."""
        s, e = self.simulator.state, self.simulator.strikes
        return {"origin": self._origin, "step": self._step, "sound": self._stream.snapshot(),
                "q": s.q.numpy().copy(), "qd": s.qd.numpy().copy(), "diverged": s.diverged.numpy().copy(),
                "tilt": s.tilt.numpy().copy(),
                "events": e.events.numpy().copy(), "count": e.count.numpy().copy(),
                "overflow": e.overflow.numpy().copy(), "trackers": e.trackers.numpy().copy(),
                "force_window": e.force_window.numpy().copy(), "frames": self._frames.copy(),
                "centers": self._centers.copy(), "reported": self._reported_events.copy(),
                "planner": copy.deepcopy(self._planner), "strikes": copy.deepcopy((self._strikes, self._forces)),
                "unsounded": copy.deepcopy(self._unsounded)}

    def set_state(self, state: dict) -> None:
        """Restore a :attr:`state`."""
        s, e = self.simulator.state, self.simulator.strikes
        for array, key in ((s.q, "q"), (s.qd, "qd"), (s.diverged, "diverged"), (s.tilt, "tilt"), (e.events, "events"),
                           (e.count, "count"), (e.overflow, "overflow"), (e.trackers, "trackers"),
                           (e.force_window, "force_window")):
            array.assign(state[key])
        self._origin, self._step = state["origin"], state["step"]
        self._stream.restore(state["sound"])
        self._frames[:] = state["frames"]
        self._centers = state["centers"].copy()
        self.model.drum_center.assign(self._centers)
        self._reported_events = state["reported"].copy()
        self._planner = copy.deepcopy(state["planner"])
        self._strikes, self._forces = copy.deepcopy(state["strikes"])
        self._unsounded = copy.deepcopy(state["unsounded"])
        self._upload()

    @property
    def settings(self) -> dict:
        return dict(self._planner.settings)

    @property
    def notes(self) -> dict:
        """Every note that arrived, (n,) arrays: ``arrival``, ``due`` [s] (when it was to be struck), ``note``,
        ``velocity``, ``piece`` (kit index, −1 unplayable), ``articulation``, ``limb`` (−1: none), ``reason``,
        ``stroke`` (the note whose stroke plays it), ``speed`` [m/s] (target), ``point``, ``normal`` (n, 3)."""
        n = self._planner.notes
        out = {k: np.array(getattr(n, k), dtype=object if k in ("articulation", "reason") else None)
               for k in n.__dataclass_fields__}
        for k in ("point", "normal"):
            out[k] = np.array(getattr(n, k), np.float64).reshape(-1, 3)
        return out

    @property
    def strokes(self) -> dict:
        """The planned strokes still kept (the last struck one of each limb and those to come), (k,) arrays."""
        return {k: np.array(v) for k, v in self._planner.strokes.items()}

    def recorded_strikes(self) -> tuple[dict, np.ndarray]:
        """Every strike reported since :meth:`reset` (a dict of (k,) arrays) and its force window (k, w) [N]."""
        width = self.options.window_length
        force = np.concatenate(self._forces) if self._forces else np.zeros((0, width))
        return _concat(self._strikes), force

    # -- planning ---------------------------------------------------------------------------------

    def _score_time(self, session_time: float) -> float:
        t0, s0 = self._planner.tempo_anchor
        return s0 + (session_time - t0) * self._planner.settings["tempo"]

    def _session_time(self, score_time: float) -> float:
        t0, s0 = self._planner.tempo_anchor
        return t0 + (score_time - s0) / self._planner.settings["tempo"]

    def _queue(self, time, note, velocity, piece, articulation) -> None:
        if not (isinstance(velocity, (int, np.integer)) and 1 <= velocity <= 127):
            raise UserError(f"velocity: expected 1..127, got {velocity!r}")
        if not (isinstance(time, (int, float)) and math.isfinite(time)):
            raise UserError(f"time: expected seconds, got {time!r}")
        plan = self._planner
        # in order of arrival; ``order`` is unique, so tuples never compare past it
        bisect.insort(plan.queued, (float(time), plan.order, int(note), int(velocity), int(piece), articulation))
        plan.order += 1

    def _plan(self) -> None:
        """Plan the notes that have arrived by the clock, apply placements due, rewrite the reference."""
        plan, now = self._planner, self.time
        arrived = []
        while plan.queued and self._session_time(plan.queued[0][0]) <= now + 1e-9:
            arrived.append(plan.queued.pop(0))
        while plan.moves and plan.moves[0][0] <= now:
            _, k, offset = plan.moves.pop(0)
            self._centers[0, k] = (self.kit.pieces[k].drum.center + offset).astype(np.float32)
            self.model.drum_center.assign(self._centers)
        if not arrived:
            return
        changed = np.zeros(len(LIMBS), bool)
        for when, _, note, velocity, piece, articulation in arrived:
            limb = self._plan_note(self._session_time(when), note, velocity, piece, articulation)
            if limb >= 0:
                changed[limb] = True
        if changed.any():
            self._rewrite(changed)

    def _plan_note(self, arrival: float, note: int, velocity: int, piece: int, articulation) -> int:
        """One note onto a stroke (or merged into one, or unplayable); the stroke's limb, −1 for none."""
        plan, now, rec = self._planner, self.time, self._planner.notes
        index = len(rec.arrival)
        foot = articulation in ("kick", "pedal")
        p = self.kit.pieces[piece] if piece >= 0 else None
        speed = float(p.speeds.speed(velocity)) * plan.settings["dynamics"] if p else 0.0
        a, b = self.calibration.get(p.name, (0.0, 0.0)) if p else (0.0, 0.0)  # the body's lag on the piece at the speed
        shift = min(max(a + b / max(speed, MIN_SPEED), -MAX_SHIFT), MAX_SHIFT)
        earliest = now + MIN_BLEND
        if self.mode == "lookahead":
            due = arrival + self.latency
            height = float(preparation_height(np.array([speed]), np.array([foot]))[0])
            height = min(height, max(0.5 * speed * (due - shift - earliest), 0.0)) if p else height  # lands shift early
            if height < MIN_HEIGHT:
                height, due = MIN_HEIGHT, earliest + 2.0 * MIN_HEIGHT / max(speed, 1e-3)
        else:
            fall = IMMEDIATE_FALL
            height = min(float(preparation_height(np.array([speed]), np.array([foot]))[0]),
                         max(0.5 * speed * fall, MIN_HEIGHT)) if p else MIN_HEIGHT
            due = max(arrival, earliest) + 2.0 * height / max(speed, 1e-3)
        point = normal = np.zeros(3)
        limb, reason, stroke = -1, "unmapped note", index
        if p is not None:
            point = self.kit.strike_points(np.array([piece]), np.array([articulation], dtype=object))[0]
            offset = plan.settings.get(f"placement.{p.name}")
            point = point + (offset if offset is not None else 0.0)
            normal = p.drum.normal
            s = plan.strokes
            same = [i for i, (t, k) in enumerate(zip(s["time"], s["piece"])) if k == piece and abs(t - due) < MERGE_NOTES]
            if same:
                limb, reason, stroke = s["limb"][same[0]], "merged", s["note"][same[0]]
            else:
                limb, reason = self._limb(due, p, articulation, point[1])
        for key, value in (("arrival", arrival), ("due", due), ("note", note), ("velocity", velocity),
                           ("piece", piece), ("articulation", articulation), ("limb", limb),
                           ("reason", None if reason in (None, "merged") else reason), ("stroke", stroke),
                           ("speed", speed), ("point", point), ("normal", normal)):
            getattr(rec, key).append(value)
        if limb < 0 or reason == "merged":
            return -1
        aim = point + (self.tip_radius[limb] - INITIAL_DEPTH) * normal
        fall = 2.0 * height / max(speed, 1e-3)
        when = max(due - shift, earliest + fall)
        s = plan.strokes
        at = int(np.searchsorted([t for t, k in zip(s["time"], s["limb"]) if k == limb], when))
        rows = [i for i, k in enumerate(s["limb"]) if k == limb]
        position = rows[at] if at < len(rows) else len(s["time"])
        for key, value in (("time", when), ("limb", limb), ("point", aim), ("normal", normal), ("speed", speed),
                           ("height", height), ("note", index), ("piece", piece)):
            s[key].insert(position, value)
        plan.blend_end[limb] = max(now + max(MIN_BLEND, BLEND_SHARE * (when - now)), when - fall)
        return limb

    def _limb(self, due: float, piece, articulation, side: float) -> tuple[int, str | None]:
        """The sticking rules over the strokes of the last second and this one: its limb and reason."""
        plan, s = self._planner, self._planner.strokes
        recent = [i for i, t in enumerate(s["time"]) if t > due - 1.0]
        time = np.array([s["time"][i] for i in recent] + [due])
        names = np.array([self._reported[s["piece"][i]] for i in recent] + [piece.reported], dtype=object)
        arts = np.array(["kick" if s["limb"][i] == 2 else "pedal" if s["limb"][i] == 3 else "head"
                         for i in recent] + [articulation], dtype=object)
        sides = np.array([s["point"][i][1] for i in recent] + [side])
        override = np.array([LIMBS[s["limb"][i]] for i in recent] + [None], dtype=object)
        rules = {k.split(".")[1]: v for k, v in plan.settings.items() if k.startswith("sticking.")}
        limb, reason = assign_limbs(time, names, arts, sides, override, rules=replace(self.kit.sticking, **rules))
        limb, reason = int(limb[-1]), reason[-1]
        if limb >= 0 and limb not in piece.limbs:
            return -1, "limb cannot reach the piece"
        return limb, reason

    def _rewrite(self, changed: np.ndarray) -> None:
        """Rewrite the frames after the next step's toward the plan of the ``changed`` limbs: each limb's path
        up to the end of its last stroke's rebound, and its hold from there on (tip_paths holds a limb after
        its last stroke)."""
        first = self._step + 1
        start = self.time
        table = self._stroke_table()
        for limb in np.flatnonzero(changed):
            mine = table.limb == limb
            last = int(np.flatnonzero(mine)[-1])
            rise = 2.0 * table.height[last] / max(REBOUND * table.speed[last], 1.2)
            cut = min(int(math.ceil((table.time[last] + rise) / self.dt)) + 2 - self._origin, self.frame_count)
            times = (self._origin + np.arange(first, cut)) * self.dt
            one = Strokes(**{k: getattr(table, k)[mine] for k in Strokes.__dataclass_fields__})
            planned = tip_paths(one, self.ready, times)[:, limb]
            end = max(self._planner.blend_end[limb], start + MIN_BLEND)
            u = (times - start) / (end - start)
            w = np.repeat(smoothstep(u)[:, None], 3, axis=1)
            written = self._frames[first:cut, limb]
            at_end = min(int(np.searchsorted(times, end)), len(times) - 1)
            if (planned[at_end, 2] > written[0, 2]
                    and np.linalg.norm(planned[at_end, :2] - written[0, :2]) > CLIMB_MOVE):
                w[:, 2] = smoothstep(2.0 * u)  # up to a higher piece: over its edge, as tip_paths' moves climb
            self._frames[first:cut, limb] += w * (planned - written)
            self._frames[cut:, limb] = self._frames[cut - 1, limb]
        self._upload(first)

    def _stroke_table(self) -> Strokes:
        s = self._planner.strokes
        limb = np.array(s["limb"], np.int64)
        order = np.lexsort((np.array(s["time"]), limb))
        return Strokes(time=np.array(s["time"], np.float64)[order], limb=limb[order],
                       point=np.array(s["point"], np.float64).reshape(-1, 3)[order],
                       normal=np.array(s["normal"], np.float64).reshape(-1, 3)[order],
                       speed=np.array(s["speed"], np.float64)[order], height=np.array(s["height"], np.float64)[order])

    def _roll(self) -> None:
        """Move the kernel's clock back by an epoch: the frames shift, the window's new end holds its last frame
        (every stroke planned lies within the look-ahead, its rebound over well before), the strokes struck
        before the last of each limb leave."""
        e = self.epoch_steps
        kept = self.simulator.rebase(e, self._step * self.dt)
        reported = np.zeros_like(self._reported_events)
        reported[: kept.size] = self._reported_events[kept]
        self._reported_events = reported
        self._origin += e
        self._step -= e
        self._frames[:-e] = self._frames[e:]
        self._frames[-e:] = self._frames[-e - 1]
        s, now = self._planner.strokes, self.time
        drop = set()
        for limb in range(len(LIMBS)):
            past = [i for i, (t, k) in enumerate(zip(s["time"], s["limb"])) if k == limb and t < now - 0.5]
            drop.update(past[:-1])
        for key in s:
            s[key] = [v for i, v in enumerate(s[key]) if i not in drop]
        self._upload()

    # -- the simulation and its sound ---------------------------------------------------------------

    def _bank(self):
        return build_reference_bank([Reference(rate=1.0 / self.dt, q=self._q_rest, tip=self._frames)], np.zeros(1),
                                    device=self.device)

    def _upload(self, first: int = 0) -> None:
        """The written reference's frames from ``first`` on into the kernel's bank (in place on the CPU)."""
        tip = self.simulator.bank.tip
        if self.device.is_cpu:
            tip.numpy()[0, first:] = self._frames[first:]  # (variants, frames, limbs, 3)
        else:
            tip.assign(self._frames.astype(np.float32))

    def _q0(self) -> np.ndarray:
        return solve_ik(self.character, self.ready[None]).q

    def _collect(self) -> list[dict]:
        """The events whose force windows are complete, as strike tables; each one's sound into the ring."""
        e = self.simulator.strikes
        count = int((self._count if self._count is not None else e.count.numpy())[0])
        if self._reported_events[:count].all():
            return []
        events = e.events.numpy()[0, :count]
        kernel_now = self._step * self.dt
        ready = np.flatnonzero(~self._reported_events[:count] & (events["onset"] + FORCE_WINDOW <= kernel_now))
        if not ready.size:
            return []
        self._reported_events[ready] = True
        ev = events[ready]
        point = ev["point"].astype(np.float64).reshape(-1, 3)
        table = {"time": ev["onset"].astype(np.float64) + self._origin * self.dt, "piece": self._reported[ev["piece"]],
                 "limb": ev["hand"].astype(np.int64), "impact_speed": ev["velocity"].astype(np.float64),
                 "x": point[:, 0], "y": point[:, 1], "z": point[:, 2],
                 "peak_force": ev["peak_force"].astype(np.float64), "impulse": ev["impulse"].astype(np.float64),
                 "duration": ev["duration"].astype(np.float64), "bounces": ev["bounces"].astype(np.int64),
                 "rim": ev["surface"].astype(np.int64) == 1}
        force = e.force_window.numpy()[0, ready].astype(np.float64)
        self._unsounded.append((table, force))
        self._strikes.append(table)
        self._forces.append(force)
        return [table]

    def _sound_setup(self) -> None:
        """The kit's streaming sound (its models and pans from an empty strike table, as a take's)."""
        none = {k: np.zeros(0) for k in ("time", "x", "y", "z", "impact_speed")}
        none.update(piece=np.zeros(0, dtype=object), limb=np.zeros(0, np.int64), rim=np.zeros(0, bool))
        _, sounds, pan = strike_sounds(none, np.zeros((0, 1)), 1.0, self.kit)
        self._sound_names = list(self.kit.reported_names)
        self._stream = KitStream(sounds, pan, sample_rate=self.sample_rate)

    def _sound(self, end: int | None = None) -> None:
        """Add the strikes reported that start before sample ``end`` (None: all) to the streaming sound, each at
        the gains in force."""
        keep = []
        settings = self._planner.settings
        for table, force in self._unsounded:
            if end is not None and table["time"].min() * self.sample_rate >= end:
                keep.append((table, force))
                continue
            strikes, _, _ = strike_sounds(table, force, self.options.force_rate, self.kit)
            scale = [settings["gain"] * settings.get(f"gain.{self._sound_names[p]}", 1.0) for p in strikes.piece]
            self._stream.add(strikes, np.array(scale))
        self._unsounded = keep


def session_take(session: Session) -> tuple[TakeResult, np.ndarray]:
    """The session's notes and strikes as a played take (notes sorted by due time; a note due within the force
    window of the clock or after it is not matched: its strike cannot be reported yet), and each note's arrival [s]."""
    notes = session.notes
    order = np.argsort(np.asarray(notes["due"], np.float64), kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    n = order.size
    limb = np.asarray(notes["limb"], np.int64)[order] if n else np.zeros(0, np.int64)
    piece = np.asarray(notes["piece"], np.int64)[order] if n else np.zeros(0, np.int64)
    reported = np.array([p.reported for p in session.kit.pieces] + [None], dtype=object)
    due = np.asarray(notes["due"], np.float64)[order] if n else np.zeros(0)
    strikes, force = session.recorded_strikes()
    score = Score("live", due, np.asarray(notes["note"], np.int16)[order] if n else np.zeros(0, np.int16),
                  np.asarray(notes["velocity"], np.int16)[order] if n else np.zeros(0, np.int16),
                  np.array([LIMBS[k] if k >= 0 else None for k in limb], dtype=object),
                  float(max(session.time, due.max(initial=0.0))), TempoMap.constant(), np.zeros(0),
                  np.zeros(0, np.int16))
    take = TakeNotes(name="live", score=score, map_name=session.note_map, piece=piece, piece_name=reported[piece],
                     articulation=np.asarray(notes["articulation"], dtype=object)[order] if n else np.zeros(0, object),
                     limb=limb, reason=np.asarray(notes["reason"], dtype=object)[order] if n else np.zeros(0, object),
                     stroke=rank[np.asarray(notes["stroke"], np.int64)[order]] if n else np.zeros(0, np.int64),
                     target_speed=np.asarray(notes["speed"], np.float64)[order] if n else np.zeros(0),
                     point=notes["point"][order], normal=notes["normal"][order])
    note_strike = match_strikes(take, strikes)
    note_strike[due > session.time - FORCE_WINDOW] = -1  # not struck yet, or struck and not reported yet
    result = TakeResult(take=take, strikes=strikes, strike_force=force, force_rate=session.options.force_rate,
                        note_strike=note_strike)
    arrival = np.asarray(notes["arrival"], np.float64)[order] if n else np.zeros(0)
    return result, arrival


def _concat(tables: list[dict]) -> dict:
    if not tables:
        out = {k: np.zeros(0) for k in STRIKE_FIELDS}
        out.update(piece=np.zeros(0, dtype=object), limb=np.zeros(0, np.int64), bounces=np.zeros(0, np.int64),
                   rim=np.zeros(0, bool))
        return out
    return {k: np.concatenate([t[k] for t in tables]) for k in STRIKE_FIELDS}
