"""The batched simulator: allocate once, shard the batch across CPU threads, launch the fused step.

On the CPU one Warp launch runs on one core, and launches from separate Python threads run in
parallel (Warp releases the GIL), so the variants are split into one contiguous shard per thread.
Each variant is computed by one kernel thread with the same code whatever the split, so results
are bitwise independent of the shard layout. On CUDA the whole batch is one launch per chunk, and
the chunk sequence is captured once in a CUDA graph.
"""

from __future__ import annotations

import os
import time as _time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields

import numpy as np
import warp as wp

from ..bodies.membrane import MembraneModel
from ..core.enums import Mode
from ..core.errors import UserError
from ..kernels.step import step_kernel
from .launch import kernel_arguments
from .types import Model, Recording, ReferenceBank, StrikeBuffers

__all__ = ["SimOptions", "SimOutput", "Simulator", "thread_shards"]


@dataclass(frozen=True)
class SimOptions:
    """How to step a batch.

    Attributes:
        mode: ``"joint"`` (track reference angles) or ``"hybrid"`` (DLS IK toward reference tips).
        dt: Simulation time step [s].
        duration: Simulated time [s].
        record_rate: Recording rate [Hz]; rounded to a whole number of steps per frame.
        thread_count: CPU threads (shards); default: one per core.
        chunk_count: Launches per shard (more gives a finer progress bar).
        contact_substeps: Sub-steps of a step in or near contact (the force-window rate is
            ``contact_substeps / dt``).
        merge_gap: Re-contacts of a stick within this time [s] of its last contact belong to the
            same strike event (chatter).
        strike_capacity: Strike events kept per variant (more are counted as overflow).
        force_window: Length of each strike's force window [s].
        recorded: The :class:`~warp_percussion.sim.types.Recording` fields kept frame by frame
            (default all); the kernel writes the others all the same, into one frame per variant
            (for a caller that never reads them: the kernel benchmark holds no body poses).
    """

    mode: str = "hybrid"
    dt: float = 1.0e-3
    duration: float = 2.0
    record_rate: float = 250.0
    thread_count: int | None = None
    chunk_count: int = 1
    contact_substeps: int = 10
    merge_gap: float = 0.025
    strike_capacity: int = 64
    force_window: float = 0.02
    recorded: tuple[str, ...] | None = None

    def __post_init__(self):
        unknown = set(self.recorded or ()) - set(Recording.__dataclass_fields__)
        if unknown:
            raise UserError(f"recorded: no recording fields {sorted(unknown)}; expected some of "
                            f"{list(Recording.__dataclass_fields__)}")
        if self.mode not in Mode.values():
            raise UserError(f"control.mode must be one of {list(Mode.values())}, got {self.mode!r}")
        for key, value in (("sim.dt", self.dt), ("sim.duration", self.duration), ("sim.record_rate", self.record_rate)):
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise UserError(f"{key} must be a positive number, got {value!r}")
        for key, value in (("sim.contact_substeps", self.contact_substeps), ("sim.strike_capacity", self.strike_capacity)):
            if not (isinstance(value, int) and value >= 1):
                raise UserError(f"{key} must be a positive integer, got {value!r}")

    @property
    def step_count(self) -> int:
        return int(round(self.duration / self.dt))

    @property
    def record_every(self) -> int:
        """Steps per recorded frame."""
        return max(1, int(round(1.0 / (self.record_rate * self.dt))))

    @property
    def frame_count(self) -> int:
        return self.step_count // self.record_every + 1

    @property
    def force_rate(self) -> float:
        """Sample rate of the strike force windows [Hz]."""
        return self.contact_substeps / self.dt

    @property
    def window_length(self) -> int:
        """Samples per strike force window."""
        return max(1, int(round(self.force_window * self.force_rate)))


@dataclass
class SimOutput:
    """What a batch produced, on the host."""

    time: np.ndarray
    """Frame times [s], shape (frame_count,)."""
    recording: dict[str, np.ndarray]
    """Recorded arrays (see :class:`~warp_percussion.sim.types.Recording`), variant-major: the fields
    ``SimOptions.recorded`` keeps."""
    diverged: np.ndarray
    """Whether each variant diverged (and was frozen), shape (variant_count,) bool."""
    events: np.ndarray
    """Strike events (structured, fields of :class:`~warp_percussion.kernels.events.StrikeEvent`),
    shape (variant_count, strike_capacity); the first ``event_count[v]`` of row v are valid."""
    event_count: np.ndarray
    """Valid events per variant, shape (variant_count,)."""
    event_overflow: np.ndarray
    """Events lost to a full buffer, shape (variant_count,)."""
    force_window: np.ndarray
    """Normal force [N] of each event from its onset, shape (variant_count, strike_capacity, window_length)."""
    wall_time: float = 0.0
    """Seconds spent stepping."""


_OPEN_ENDED = 2**31 - 1
"""The ``step_total`` of an open-ended run: every step integrates, no final frame is recorded."""


def thread_shards(variant_count: int, thread_count: int) -> list[tuple[int, int]]:
    """Contiguous ``(offset, count)`` shards of nearly equal size."""
    thread_count = max(1, min(thread_count, variant_count))
    bounds = np.linspace(0, variant_count, thread_count + 1).round().astype(int)
    return [(int(a), int(b - a)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


class Simulator:
    """Steps one batch: a :class:`Model`, its :class:`ReferenceBank`, and :class:`SimOptions`.

    Everything the step loop touches is allocated in the constructor; :meth:`run` only launches.
    With a ``head`` (a :class:`~warp_percussion.bodies.membrane.MembraneModel` made for the step sizes
    ``(dt, dt / contact_substeps)``) the drum heads vibrate and the contact meets the moving head
    (two-way coupling, the coupled step kernel); its state ``head_state`` persists between launches.
    """

    def __init__(self, model: Model, bank: ReferenceBank, options: SimOptions, q0: np.ndarray,
                 head: MembraneModel | None = None):
        self.model = model
        self.bank = bank
        self.options = options
        self.device = model.root_position.device
        self.head = head
        if head is not None:
            expected = (options.dt, options.dt / options.contact_substeps)
            if len(head.time_steps) != 2 or not np.allclose(head.time_steps, expected, rtol=1e-12, atol=0.0):
                raise ValueError(f"the coupled head needs coefficients for steps {expected}, got {head.time_steps}")
            self.head_state = head.state()
            self.head_arrays = (head.mode_transition, head.mode_input, head.mode_order, head.mode_wavenumber,
                                self.head_state)
        else:  # the uncoupled kernel never reads these
            self.head_state = None
            self.head_arrays = (wp.zeros((0, 0, 0), dtype=wp.vec4, device=self.device),
                                wp.zeros((0, 0, 0), dtype=wp.vec2, device=self.device),
                                wp.zeros((0, 0), dtype=int, device=self.device),
                                wp.zeros((0, 0), dtype=float, device=self.device),
                                wp.zeros((0, 0), dtype=wp.vec4, device=self.device))
        self.kernel = step_kernel(model.topology, options.mode, coupled=head is not None, pieces=model.piece_count,
                                  swing=model.swings)
        wp.load_module(self.kernel.module, device=self.device)  # compile once, before the threads start
        self.recording = Recording.allocate(
            model.variant_count, options.frame_count, model.dof_count, model.hand_count, self.device,
            kept=options.recorded, piece_count=model.piece_count,
        )
        self._open_arrays = None  # the bank, state and strike buffers :meth:`advance`'s recorded launch uses
        self.reset(q0)

    def reset(self, q0: np.ndarray) -> None:
        """Start over for the next :meth:`run`: the batch at rest at joint angles ``q0`` [rad], shape
        (variant_count, dof_count), no strike events yet, the heads at rest. The recording's buffers
        are kept (a run overwrites every frame)."""
        m, o = self.model, self.options
        self.state = m.state(q0)
        self.strikes = StrikeBuffers.allocate(m.variant_count, m.hand_count, o.strike_capacity, o.window_length,
                                              self.device, m.piece_count)
        if self.head_state is not None:
            self.head_state.zero_()

    def _launch(self, offset: int, count: int, step_begin: int, step_end: int, *, step_total: int | None = None,
                frame_offset: int = 0, record: bool = False):
        b, o, s, r, e = self.bank, self.options, self.state, self.recording, self.strikes
        values = {
            **{f"ref_{f.name}": getattr(b, f.name) for f in fields(b)},
            "dt": float(o.dt),
            "variant_offset": offset,
            "step_begin": step_begin,
            "step_end": step_end,
            "step_total": o.step_count if step_total is None else step_total,
            "record_every": o.record_every,
            "record_frame_offset": frame_offset,
            "contact_substeps": int(o.contact_substeps),
            "merge_gap": float(o.merge_gap),
            **{f"{f.name}_io": getattr(s, f.name) for f in fields(s)},
            "tracker_io": e.trackers,
            "event_io": e.events,
            "event_count_io": e.count,
            "event_overflow_io": e.overflow,
            "force_window_io": e.force_window,
            **dict(zip(("head_transition", "head_input", "head_order", "head_wavenumber", "head_state_io"),
                       self.head_arrays)),
            **{f"{f.name}_out": getattr(r, f.name) for f in fields(r)},
        }
        return wp.launch(self.kernel, dim=count, inputs=kernel_arguments(self.kernel, values, model=self.model),
                         device=self.device, record_cmd=record)

    def advance(self, step_begin: int, step_end: int) -> None:
        """Step ``[step_begin, step_end)`` of an open-ended run (a live session, docs/live.md): the state,
        the strike buffers and the heads carry over from the last call, the reference is read at the
        steps' own times, and the recording holds the frames of these steps from frame 0 (at most
        ``options.step_count`` steps a call). One launch over the whole batch, on the calling thread."""
        if not 0 <= step_end - step_begin <= self.options.step_count:
            raise ValueError(f"advance: {step_end - step_begin} steps, at most {self.options.step_count} a call")
        o = self.options
        arrays = (self.bank, self.state, self.strikes)
        if self._open_arrays is None or any(a is not b for a, b in zip(arrays, self._open_arrays)):
            # recorded once per set of buffers (packing the kernel's 70 arguments costs 30 times its step);
            # the buffers are held, not their ids: a freed buffer's id may come back on a new one
            self._open_launch = self._launch(0, self.model.variant_count, 0, 0, step_total=_OPEN_ENDED, record=True)
            self._open_arrays = arrays
        launch = self._open_launch
        launch.set_param_by_name("step_begin", step_begin)
        launch.set_param_by_name("step_end", step_end)
        launch.set_param_by_name("record_frame_offset", step_begin // o.record_every)
        launch.launch()

    def rebase(self, steps: int, now: float) -> np.ndarray:
        """Move the clock back by ``steps`` steps for an open-ended run at time ``now`` [s] (before the
        move): the strike events still open (a contact within ``merge_gap`` of ``now``) move to the front
        of the buffer with their onsets and their trackers' last contacts shifted by ``−steps · dt``; the
        others leave it. Returns the old buffer index of each kept event, in its new order (shape (k,))."""
        shift, gap = steps * self.options.dt, self.options.merge_gap
        trackers = self.strikes.trackers.numpy().copy()
        events = self.strikes.events.numpy().copy()
        window = self.strikes.force_window.numpy().copy()
        count = self.strikes.count.numpy().copy()
        kept_all = []
        for v in range(self.model.variant_count):  # one variant in a live session
            t = trackers[v]
            recent = now - t["last_contact"] <= gap
            open_ = (t["slot"] >= 0) & recent
            t["slot"][~recent] = -1  # closed: the kernel would reopen at the next contact anyway
            kept = np.unique(t["slot"][open_])
            remap = np.full(max(int(count[v]), 1), -1, np.int64)
            remap[kept] = np.arange(kept.size)
            t["slot"][open_] = remap[t["slot"][open_]]
            t["last_contact"] -= shift
            events[v, : kept.size] = events[v, kept]
            events[v, : kept.size]["onset"] -= shift
            window[v, : kept.size] = window[v, kept]
            window[v, kept.size :] = 0.0
            count[v] = kept.size
            kept_all.append(kept)
        for array, host in ((self.strikes.trackers, trackers), (self.strikes.events, events),
                            (self.strikes.force_window, window), (self.strikes.count, count)):
            array.assign(host)
        return kept_all[0] if len(kept_all) == 1 else kept_all

    def _chunks(self) -> list[tuple[int, int]]:
        steps = self.options.step_count
        bounds = np.linspace(0, steps, max(1, self.options.chunk_count) + 1).round().astype(int)
        return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a] or [(0, 0)]

    def run(self, progress=None) -> SimOutput:
        """Step the whole duration, calling ``progress(0)`` when stepping starts, then
        ``progress(variant_steps)`` after each chunk (the convention of :mod:`warp_percussion.core.progress`)."""
        chunks = self._chunks()
        v = self.model.variant_count
        if progress:
            progress(0)
        start = _time.perf_counter()
        if self.device.is_cuda:
            with wp.ScopedCapture(device=self.device) as capture:
                for a, b in chunks:
                    self._launch(0, v, a, b)
            wp.capture_launch(capture.graph)
            wp.synchronize_device(self.device)
            if progress:
                progress(v * self.options.step_count)
        else:
            threads = self.options.thread_count or os.cpu_count() or 1
            shards = thread_shards(v, threads)

            def run_shard(shard):
                offset, count = shard
                for a, b in chunks:
                    self._launch(offset, count, a, b)
                    if progress:
                        progress(count * (b - a))

            if len(shards) == 1:
                run_shard(shards[0])
            else:
                with ThreadPoolExecutor(max_workers=len(shards)) as pool:
                    list(pool.map(run_shard, shards))
        wall = _time.perf_counter() - start
        o = self.options
        return SimOutput(
            time=np.arange(o.frame_count) * o.record_every * o.dt,
            recording=self.recording.numpy(),
            diverged=self.state.diverged.numpy().astype(bool),
            events=self.strikes.events.numpy(),
            event_count=self.strikes.count.numpy().astype(np.int64),
            event_overflow=self.strikes.overflow.numpy().astype(np.int64),
            force_window=self.strikes.force_window.numpy(),
            wall_time=wall,
        )
