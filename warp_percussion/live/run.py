"""The live loop: a :class:`~warp_percussion.live.session.Session` stepped ahead of an audio stream, notes
in from MIDI, a MIDI file or OSC, statistics and a recording (docs/live.md).

Three kinds of thread: the audio callback (the device's, or the null sink's real-time clock) only copies
ready samples out of a preallocated ring, counting an xrun when a block is not ready by its deadline;
the producer plans, steps the session :data:`CHUNK` seconds of audio at a time (whatever the block) and
fills the ring :data:`LEAD` seconds ahead of the callback, and while the ring is full does the next step's
planning and sounding ahead (``Session.prepare``) and the garbage collection of the young objects; the
producer and the null sink ask for real-time priority (:data:`PRIORITY`); the inputs (MIDI, OSC) put notes
and edits on a queue the producer drains. A note's arrival is the audio clock when it came (the samples the
callback has played); a MIDI file's notes arrive at their own times.
"""

from __future__ import annotations

import gc
import json
import os
import queue
import sys
import threading
import time as _time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.errors import UserError
from ..core.files import atomic_folder, check_output_folder, json_default, write_text
from ..outputs.audiofiles import write_kit_audio
from ..outputs.takes import TAKE_MARKER
from ..pipeline.take_tables import notes_table, strikes_table, take_summary
from ..score.notelist import read_score
from ..score.notemap import load_note_map
from ..sound.kit import KitAudio
from .calibration import calibrate
from .session import AUDIO_DELAY, Session, session_take

__all__ = ["LEAD", "LiveOptions", "list_ports", "run_live"]

LEAD = 0.03
"""How far [s] the producer keeps the ring ahead of the audio callback."""
CHUNK = 0.005
"""Audio [s] the producer makes per step of the session, rounded to whole blocks (at least one): a step's
fixed cost (its launch, the strikes' collection, each piece's render call) is paid once per chunk, not per
64-sample block."""
GC_INTERVAL = 1.0
"""Audio [s] between the producer's collections of Python's young garbage (generations 0 and 1) while the
ring is full; the automatic collector is off while live, so that the old generation is never scanned in the
loop (a full collection of this process takes 70-100 ms, longer than :data:`LEAD`; docs/live.md)."""
RING = 1.0
"""Length [s] of the output ring."""
SWITCH_INTERVAL = 2e-4
"""Python's thread switch interval [s] while live (default 5 ms: a long planning step would hold the null sink's
clock that long)."""
PRIORITY = {"null-sink": 20, "live-producer": 10}
"""Real-time (SCHED_FIFO) priorities of the loop's threads where the system grants them (Linux with
CAP_SYS_NICE or an rtprio limit, as audio servers use): other processes on the machine do not preempt them."""


@dataclass(frozen=True)
class LiveOptions:
    """A live run's settings (the ``live`` command's options)."""

    kit: str = "rock"
    mode: str = "lookahead"
    latency: float = 0.15
    block: int = 64
    rate: int = 48000
    seconds: float | None = None
    audio_out: str = "null"
    midi_in: str | None = None
    midi_file: str | None = None
    channel: int | None = 9
    osc_port: int | None = None
    note_map: str = "auto"
    device: str | None = None
    realtime: bool = True
    calibrate: bool = True


class _Ring:
    """Preallocated stereo ring: the producer writes, the callback reads; counters only grow."""

    def __init__(self, samples: int):
        self.data = np.zeros((samples, 2), np.float32)
        self.written = 0
        self.read = 0

    def write(self, audio: np.ndarray) -> None:
        n, size = audio.shape[0], self.data.shape[0]
        a = self.written % size
        first = min(n, size - a)
        self.data[a : a + first] = audio[:first]
        self.data[: n - first] = audio[first:]
        self.written += n

    def read_into(self, out: np.ndarray) -> bool:
        """Fill ``out`` (frames, 2) with the next samples; False (and silence) if they are not ready."""
        n, size = out.shape[0], self.data.shape[0]
        if self.written - self.read < n:
            out.fill(0.0)
            self.read += n  # the clock goes on: a late block is lost, not delayed
            return False
        a = self.read % size
        first = min(n, size - a)
        out[:first] = self.data[a : a + first]
        out[first:] = self.data[: n - first]
        self.read += n
        return True


class _Clock:
    """The audio side: the callback, its xruns and the samples played (the audio clock)."""

    def __init__(self, ring: _Ring, block: int):
        self.ring, self.block = ring, block
        self.xruns = 0
        self.blocks = 0
        self.callback_time = np.zeros(1 << 20)  # preallocated: the callback allocates nothing
        self.last = -1  # the block after which done is set (-1: never)
        self.done = threading.Event()

    def callback(self, out: np.ndarray) -> None:
        start = _time.perf_counter()
        if not self.ring.read_into(out):
            self.xruns += 1
        self.callback_time[self.blocks % self.callback_time.shape[0]] = _time.perf_counter() - start
        self.blocks += 1
        if self.blocks == self.last:
            self.done.set()


def _chunk_blocks(block: int, rate: int) -> int:
    """Blocks of ``block`` samples at ``rate`` [Hz] the producer makes at once: :data:`CHUNK`'s worth, at least one."""
    return max(1, int(round(CHUNK * rate / block)))


def _realtime(name: str, granted: dict) -> None:
    """Ask for the calling thread's real-time priority (:data:`PRIORITY`); ``granted[name]`` says whether it came."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(PRIORITY[name]))  # 0: this thread (Linux)
        granted[name] = True
    except (AttributeError, OSError):  # not Linux, or not permitted: the normal scheduler
        granted[name] = False


def _null_sink(clock: _Clock, rate: int, stop: threading.Event, granted: dict | None) -> None:
    """The null sink: the callback every block at the real-time clock, its output dropped."""
    if granted is not None:
        _realtime("null-sink", granted)
    out = np.zeros((clock.block, 2), np.float32)
    period = clock.block / rate
    start = _time.perf_counter()
    k = 0
    while not stop.is_set():
        k += 1
        delay = start + k * period - _time.perf_counter()
        if delay > 0:
            _time.sleep(delay)
        clock.callback(out)


def _device_stream(clock: _Clock, rate: int, device: str):
    """A PortAudio output stream (sounddevice) that runs the callback; underflows count as xruns."""
    import sounddevice as sd

    def callback(outdata, frames, time_info, status):
        if status.output_underflow:
            clock.xruns += 1
        clock.callback(outdata)

    name = None if device == "default" else (int(device) if device.isdigit() else device)
    try:
        return sd.OutputStream(samplerate=rate, blocksize=clock.block, channels=2, dtype="float32", device=name,
                               callback=callback)
    except (sd.PortAudioError, ValueError) as exc:
        raise UserError(f"--audio-out {device!r}: {exc} (see --list-ports)") from None


def list_ports() -> str:
    """MIDI inputs (mido with python-rtmidi) and audio outputs (sounddevice), one per line."""
    lines = []
    try:
        import mido

        lines += ["MIDI inputs:"] + [f"  {name}" for name in mido.get_input_names()]
    except (ImportError, OSError) as exc:
        lines.append(f"MIDI inputs: unavailable ({exc})")
    try:
        import sounddevice as sd

        lines.append("audio outputs:")
        lines += [f"  {k}: {d['name']}" for k, d in enumerate(sd.query_devices()) if d["max_output_channels"] >= 2]
    except (ImportError, OSError) as exc:
        lines.append(f"audio outputs: unavailable ({exc})")
    return "\n".join(lines)


def _midi_input(port: str, inbox: queue.Queue, now):
    """Open MIDI input ``port`` (``virtual``: a new virtual port named warp-percussion) whose note-ons go to ``inbox``."""
    import mido

    def received(message):
        if message.type == "note_on" and message.velocity > 0:
            inbox.put(("note", message.note, message.velocity, now()))

    try:
        if port == "virtual":
            return mido.open_input("warp-percussion", virtual=True, callback=received)
        return mido.open_input(port, callback=received)
    except (OSError, ImportError) as exc:
        raise UserError(f"--midi-in {port!r}: {exc} (see --list-ports)") from None


def _osc_server(port: int, inbox: queue.Queue, now):
    """An OSC server on UDP ``port``: ``/note PIECE VELOCITY``, ``/midi NOTE VELOCITY``, ``/set KEY VALUE...``."""
    from pythonosc import dispatcher, osc_server

    d = dispatcher.Dispatcher()
    d.map("/note", lambda _, piece, velocity: inbox.put(("piece", str(piece), int(velocity), now())))
    d.map("/midi", lambda _, note, velocity: inbox.put(("note", int(note), int(velocity), now())))
    d.map("/set", lambda _, key, *value: inbox.put(("set", str(key), value[0] if len(value) == 1 else list(value))))
    try:
        server = osc_server.ThreadingOSCUDPServer(("127.0.0.1", port), d)
    except OSError as exc:
        raise UserError(f"--osc {port}: {exc}") from None
    threading.Thread(target=server.serve_forever, daemon=True, name="osc").start()
    return server


def _handle(session: Session, message, errors: list) -> None:
    """One input message into the session; a bad one is counted and reported, not fatal."""
    kind = message[0]
    try:
        if kind == "note":
            session.note(message[1], message[2], time=message[3])
        elif kind == "piece":
            session.schedule(message[3], message[1], message[2])
        else:
            session.set(message[1], message[2])
    except UserError as exc:
        errors.append(str(exc))


def run_live(options: LiveOptions, *, stats_path=None, out=None, report=print) -> dict:
    """Run live until ``options.seconds`` of audio (None: until Ctrl-C); the statistics (also written
    to ``stats_path``) and, with ``out``, the session recorded as a take folder."""
    if out is not None:  # refused before any work
        check_output_folder(out, marker=TAKE_MARKER, what="live take")
    score = read_score(options.midi_file, channel=options.channel) if options.midi_file else None
    note_map = options.note_map
    if note_map == "auto":  # TD-11 for a file that uses a note only it defines, else GM (as play)
        note_map = load_note_map("auto", score.note).name if score is not None else "gm"
    calibration = calibrate(options.kit, latency=options.latency, mode=options.mode, device=options.device) \
        if options.calibrate else None
    session = Session(options.kit, latency=options.latency, mode=options.mode, sample_rate=options.rate,
                      note_map=note_map, device=options.device, calibration=calibration)
    if score is not None:
        for t, n, v in zip(score.time, score.note, score.velocity):
            session.note(int(n), int(v), time=float(t))
    sys.setswitchinterval(SWITCH_INTERVAL)
    ring = _Ring(int(RING * options.rate))
    clock = _Clock(ring, options.block)
    if options.seconds is not None:
        clock.last = int(np.ceil(options.seconds * options.rate / options.block))
    inbox: queue.Queue = queue.Queue()

    def audio_time() -> float:
        return ring.read / options.rate

    inputs = []
    if options.midi_in:
        inputs.append(_midi_input(options.midi_in, inbox, audio_time))
    if options.osc_port is not None:
        inputs.append(_osc_server(options.osc_port, inbox, audio_time))
    stop = threading.Event()
    compute: list[float] = []
    cpu: list[float] = []
    ahead: list[float] = []
    collections: list[float] = []
    granted: dict | None = {} if options.realtime else None
    recorded: list[np.ndarray] = []
    errors: list[str] = []
    chunk_blocks = _chunk_blocks(options.block, options.rate)
    steps_per_chunk = chunk_blocks * options.block / options.rate / session.dt
    lead = int(LEAD * options.rate)

    def produce():
        if granted is not None:
            _realtime("live-producer", granted)
        debt = 0.0
        collect_at = 0
        while not stop.is_set():
            if ring.written - ring.read >= lead + chunk_blocks * options.block:  # ready ahead: work done now
                begin = _time.perf_counter()
                session.prepare()
                ahead.append(_time.perf_counter() - begin)
                if ring.read >= collect_at:
                    begin = _time.perf_counter()
                    gc.collect(1)
                    collections.append(_time.perf_counter() - begin)
                    collect_at = ring.read + int(GC_INTERVAL * options.rate)
                _time.sleep(options.block / options.rate / 4)
                continue
            start, start_cpu = _time.perf_counter(), _time.thread_time()
            while True:
                try:
                    _handle(session, inbox.get_nowait(), errors)
                except queue.Empty:
                    break
            debt += steps_per_chunk
            n = int(debt)
            debt -= n
            emit(session.step(n).audio)
            compute.append(_time.perf_counter() - start)
            cpu.append(_time.thread_time() - start_cpu)

    def emit(audio):
        ring.write(audio)
        if out is not None:
            recorded.append(audio)

    while ring.written < lead:  # the ring primed to its lead before the callback starts
        emit(session.step(1).audio)
    producer = threading.Thread(target=produce, daemon=True, name="live-producer")
    collecting = gc.isenabled()
    gc.collect()  # the setup's garbage, before the clock starts
    gc.disable()  # no collection at an allocation's whim: the producer collects the young objects when it can
    stream = None
    interrupted = False
    try:
        producer.start()
        if options.audio_out == "null":
            sink = threading.Thread(target=_null_sink, args=(clock, options.rate, stop, granted), daemon=True,
                                    name="null-sink")
            sink.start()
        else:
            stream = _device_stream(clock, options.rate, options.audio_out)
            stream.start()
        try:
            while not clock.done.wait(0.25):  # seldom awake: this thread has no real-time priority to hold the GIL
                pass
        except KeyboardInterrupt:
            interrupted = True
    finally:
        stop.set()
        if producer.is_alive():
            producer.join()
        if collecting:
            gc.enable()
    if stream is not None:
        stream.stop()
        stream.close()
    for source in inputs:
        (source.shutdown if hasattr(source, "shutdown") else source.close)()
    take = session_take(session)
    stats = _stats(session, take, clock, np.asarray(compute) / chunk_blocks, np.asarray(cpu) / chunk_blocks, options,
                   errors, interrupted)
    stats["chunk"] = chunk_blocks * options.block
    stats["chunk_compute_s"] = _spread(np.asarray(compute))
    stats["prepare_s"] = _spread(np.asarray(ahead))
    stats["gc_s"] = _spread(np.asarray(collections))
    stats["calibration_shift_s"] = session.calibration
    stats["realtime_priority"] = granted
    if stats_path is not None:
        write_text(Path(stats_path), json.dumps(stats, indent=2, default=json_default) + "\n")
    if out is not None:
        _record(session, take, recorded, out, options)
    report(_summary_line(stats))
    return stats


def _stats(session: Session, take: tuple, clock: _Clock, per_block: np.ndarray, per_block_cpu: np.ndarray,
           options: LiveOptions, errors: list[str], interrupted: bool) -> dict:
    """The run's statistics from the session's ``take`` (:func:`~.session.session_take`'s pair) and the producer's
    work [s] (wall and CPU) per audio block of each chunk it made."""
    block = options.block / options.rate
    result, arrival = take
    has = result.note_strike >= 0
    strike = np.full(has.shape, np.nan)
    strike[has] = result.strikes["time"][result.note_strike[has]]
    error = strike - result.take.score.time
    latency = strike - arrival
    played = result.take.limb >= 0

    def figures(values):
        values = values[np.isfinite(values)]
        if not values.size:
            return None
        return {"mean": float(values.mean()), "std": float(values.std()), "p95_abs": float(np.percentile(
            np.abs(values), 95)), "max_abs": float(np.abs(values).max()), "count": int(values.size)}

    callbacks = clock.callback_time[: min(clock.blocks, clock.callback_time.shape[0])]
    stats = {
        "mode": options.mode, "kit": session.kit.name, "block": options.block, "rate": options.rate,
        "block_s": block, "seconds": clock.blocks * block, "blocks": clock.blocks, "xruns": clock.xruns,
        "block_compute_s": _spread(per_block), "block_compute_share_p99": (
            float(np.percentile(per_block, 99)) / block if per_block.size else None),
        "block_cpu_s": _spread(per_block_cpu),
        "callback_s": _spread(callbacks),
        "latency_s": options.latency if options.mode == "lookahead" else None, "audio_delay_s": AUDIO_DELAY,
        "notes": int(result.take.count), "played": int(played.sum()), "struck": int(has.sum()),
        "strikes": int(result.strikes["time"].shape[0]),
        "time_error_s": figures(error[played]),
        "note_latency_s": figures(latency[played]),
        "input_errors": errors[:20], "interrupted": interrupted,
    }
    if options.mode == "immediate":
        stats["per_note_latency_s"] = [None if not np.isfinite(x) else float(x) for x in latency]
        stats["jitter_s"] = stats["note_latency_s"]["std"] if stats["note_latency_s"] else None
    else:
        stats["jitter_s"] = stats["time_error_s"]["std"] if stats["time_error_s"] else None
    return stats


def _spread(values: np.ndarray) -> dict | None:
    if not values.size:
        return None
    return {"mean": float(values.mean()), "p99": float(np.percentile(values, 99)), "max": float(values.max())}


def _summary_line(stats: dict) -> str:
    share = stats["block_compute_share_p99"]
    error = stats["time_error_s"]
    return (f"live {stats['mode']}: {stats['seconds']:.1f} s, {stats['blocks']} blocks of {stats['block']}, "
            f"{stats['xruns']} xruns, compute p99 {share * 100 if share is not None else float('nan'):.1f} % of a block, "
            f"{stats['struck']}/{stats['played']} notes struck"
            + (f", |time error| p95 {error['p95_abs'] * 1e3:.2f} ms, jitter {error['std'] * 1e3:.2f} ms" if error else ""))


def _record(session: Session, take: tuple, recorded: list[np.ndarray], out, options: LiveOptions) -> None:
    """The session as a take folder: notes.parquet (``time``: when each note was due; ``arrival``),
    strikes.parquet, audio.wav (the audio as streamed), summary.json."""
    result, arrival = take
    audio = np.concatenate(recorded) if recorded else np.zeros((0, 2), np.float32)  # sample 0 is time 0
    summary = take_summary(result)
    summary.update({"kit": session.kit.name, "mode": options.mode, "latency_s": options.latency})
    with atomic_folder(out, marker=TAKE_MARKER, what="live take") as tmp:
        notes = notes_table(result)
        notes.insert(1, "arrival", arrival)
        notes.to_parquet(tmp / "notes.parquet", index=False)
        strikes_table(result).to_parquet(tmp / "strikes.parquet", index=False)
        write_kit_audio(tmp / "audio.wav", KitAudio(mix=audio, stems=None, sample_rate=options.rate, clipped=0))
        write_text(tmp / TAKE_MARKER, json.dumps(summary, indent=2, default=json_default) + "\n")
