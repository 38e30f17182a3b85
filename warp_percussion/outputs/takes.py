"""Take folders: a played take's tables, sound, MIDI and figures on disk (docs/play.md §5).

``OUT/<take>/`` holds ``notes.parquet`` (one row per input note), ``strikes.parquet`` (one row per
contact event of the kernels), ``audio.wav`` (stereo, the kit's sound models), ``performance.mid``
(the strikes as MIDI on the input's tempo map) and ``summary.json``; each folder is written
atomically and replaced whole. ``OUT/summary.json`` and ``OUT/summary.csv`` sum up every take.
"""

from __future__ import annotations

import functools
import json
import platform
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..bodies.kit import Kit
from ..core.errors import UserError
from ..core.files import atomic_folder, json_default, write_text
from ..performance.choke import strike_chokes
from ..performance.pedal import HiHatPedal
from ..pipeline.play import DEFAULT_BATCH, PlayOptions, TakeResult, play, prepare_take, segments
from ..pipeline.take_tables import motion_table, notes_table, strikes_table, take_summary
from ..score.midi import write_midi
from ..score.notelist import read_score
from ..score.notemap import GM
from ..sound.kit import KitStrikes, load_piece_sound, render_kit
from ..sound.mix import pan_from_positions
from .audiofiles import write_kit_audio
from .cluster import ray_session
from .render import render_take
from .usd import export_take_usd

__all__ = ["TAKE_MARKER", "TakeJob", "pedal_closure", "play_into_folders", "run_takes", "strike_sounds", "take_audio",
           "take_chokes", "take_groups", "write_overall_summary", "write_take"]


TAKE_MARKER = "summary.json"
"""The file that marks a folder as a take folder (and a take as complete, for ``--resume``)."""

def take_audio(result: TakeResult, kit, *, sample_rate: int = 48000, stems: bool = False, limiter: bool = False):
    """The take's stereo sound: each strike's kernel force through its piece's sound model."""
    articulation = np.full(result.strikes["time"].shape[0], "", dtype=object)  # "": an extra strike
    has = result.note_strike >= 0
    articulation[result.note_strike[has]] = result.take.articulation[has]
    strikes, sounds, pan = strike_sounds(result.strikes, result.strike_force, result.force_rate, kit,
                                         articulation=articulation, pedal=pedal_closure(result, kit),
                                         choke=take_chokes(result, kit))
    duration = float(result.take.score.duration) + 2.0
    return render_kit(strikes, sounds, pan, duration=duration, sample_rate=sample_rate, stems=stems, limiter=limiter)


def take_chokes(result: TakeResult, kit: Kit) -> np.ndarray:
    """When a hand grabs each strike's piece after it [s], (k,) (inf: never): the take's held chokes
    (docs/sticking.md, "Chokes")."""
    c = result.take.chokes
    reported = np.array([p.reported for p in kit.pieces], dtype=object)
    return strike_chokes(result.strikes["piece"], result.strikes["time"], reported[c.piece[c.held]], c.start[c.held])


def pedal_closure(result: TakeResult, kit: Kit) -> np.ndarray | None:
    """The hi-hat pedal's closure at each strike of a take, 0 (up) .. 1 (down), (k,): where the score
    records the pedal (MIDI controller 4), the simulated left foot follows it, and the closure is its
    footboard's recorded angle at the strike (:class:`~warp_percussion.performance.pedal.HiHatPedal`);
    None where the score records none or the kit has no pedal (the articulations tell open from closed)."""
    pedal = HiHatPedal.of(kit)
    if pedal is None or not result.take.score.pedal_time.size:
        return None
    return pedal.closure(result.strikes["pedal_angle"])


def strike_sounds(s: dict, force: np.ndarray, force_rate: float, kit, *, articulation: np.ndarray | None = None,
                  pedal: np.ndarray | None = None, choke: np.ndarray | None = None):
    """What the kit's sound models need of a strike table ``s`` (a take's ``strikes``, (k,) arrays)
    and its force windows ``force`` (k, w) at ``force_rate`` [Hz]: the :class:`KitStrikes` (one piece
    per reported name), the pieces' sound models and their pans. ``articulation`` (k,), each strike's
    note's (None: all closed): ``open`` and ``open_edge`` strike the hi-hat with its pedal up.
    ``pedal`` (k,): the hi-hat pedal's closure at each strike, 0 (up) .. 1 (down), where the score
    records it (MIDI controller 4); it wins over the articulation. ``choke`` (k,): when a hand grabs
    each strike's piece after it [s] (None: never)."""
    names = list(kit.reported_names)
    # each name's first piece that sounds, a stop (the hi-hat's pedal chick) only where no other reports it
    pieces = [min((p for p in kit.pieces if p.reported == name), key=lambda p: p.kind == "stop") for name in names]
    index = {name: k for k, name in enumerate(names)}
    piece = np.array([index[str(x)] for x in s["piece"]], dtype=np.int64)
    local = np.zeros((piece.shape[0], 3))
    for k, p in enumerate(pieces):  # a loop over the kit's pieces
        mine = piece == k
        if mine.any():
            local[mine] = p.drum.head_coordinates(np.stack([s["x"][mine], s["y"][mine], s["z"][mine]], axis=1))
    radius = np.clip(np.hypot(local[:, 0], local[:, 1]) / np.array([p.drum.radius for p in pieces])[piece], 0, 1) \
        if piece.size else np.zeros(0)
    hihat = np.array([str(x) == "hihat" for x in s["piece"]], dtype=bool)
    chick = hihat & (s["limb"] == 3)
    opened = np.array([str(a).startswith("open") for a in articulation], dtype=bool) if articulation is not None \
        else np.zeros(piece.shape[0], dtype=bool)
    zone = np.where(chick, 4, np.where(s["rim"], 1, np.where((radius < 0.2) & np.isin(
        [pieces[k].kind for k in piece] if piece.size else [], ["plate"]), 2, 0))).astype(np.int8)
    strikes = KitStrikes(piece=piece, time=s["time"], force=force, force_rate=force_rate,
                         radius=radius, angle=np.arctan2(local[:, 1], local[:, 0]), speed=s["impact_speed"],
                         zone=zone, closure=np.where(hihat, np.where(opened, 0.0, 1.0) if pedal is None else pedal, 0.0),
                         choke=np.full(piece.shape[0], np.inf) if choke is None else choke)
    sounds = [_piece_sound(p.sound) for p in pieces]
    pan = pan_from_positions(np.array([p.drum.center[1] for p in pieces]))
    return strikes, sounds, pan


def write_take(result: TakeResult, folder, kit, *, versions: dict, wall_time: float, sample_rate: int = 48000,
               stems: bool = False, motion: bool = False, usd: bool = False, video: bool = False) -> dict:
    """Write one take's folder atomically; returns its summary. ``motion``: also ``motion.parquet``,
    ``usd``: also ``take.usdc``, ``video``: also ``take.mp4`` with its sound (all need the take played
    with a motion rate)."""
    summary = take_summary(result)
    summary.update({"kit": kit.name, "wall_time": wall_time, "versions": versions})
    with atomic_folder(folder, marker=TAKE_MARKER, what="take") as tmp:
        notes_table(result).to_parquet(tmp / "notes.parquet", index=False)
        strikes = strikes_table(result)
        strikes.to_parquet(tmp / "strikes.parquet", index=False)
        audio = take_audio(result, kit, sample_rate=sample_rate, stems=stems)
        write_kit_audio(tmp / "audio.wav", audio)
        if stems:
            (tmp / "stems").mkdir()
            for name, signal in audio.stems.items():
                write_kit_audio(tmp / "stems" / f"{name}.wav", type(audio)(mix=signal, stems=None,
                                                                             sample_rate=audio.sample_rate, clipped=0))
        summary["clipped_samples"] = int(audio.clipped)
        if motion:
            motion_table(result, kit).to_parquet(tmp / "motion.parquet", index=False)
        if usd:
            export_take_usd(result, kit, tmp / "take.usdc")
        if video:
            render_take(result, kit, tmp / "take.mp4", audio=tmp / "audio.wav")
        _write_performance_midi(result, kit, tmp / "performance.mid")
        write_text(tmp / TAKE_MARKER, json.dumps(summary, indent=2, default=json_default) + "\n")
    return summary


def _write_performance_midi(result: TakeResult, kit, path: Path) -> None:
    """The strikes as MIDI: each strike's note number is its note's (an extra strike takes the first
    note the score played on that piece, else a tuned drum's lowest pitch or the piece's General MIDI
    note), its velocity the inverse of the
    piece's velocity map of its impact speed; on the input's tempo map and resolution."""
    t, s = result.take, result.strikes
    note = np.zeros(s["time"].shape[0], np.int64)
    has = result.note_strike >= 0
    note[result.note_strike[has]] = t.score.note[has]
    velocity = np.zeros(s["time"].shape[0])
    for p in kit.pieces:  # a loop over the kit's pieces
        mine = np.array([str(x) == p.reported for x in s["piece"]]) & (s["limb"] >= 0)
        if p.kind == "stop":
            mine &= s["limb"] == 3
        elif any(q.kind == "stop" and q.reported == p.reported for q in kit.pieces):
            mine &= s["limb"] != 3
        velocity[mine] = p.speeds.velocity(s["impact_speed"][mine])
        played = t.score.note[t.piece == kit.index(p.name)]
        fallback = (int(played[0]) if played.size else p.pitch[0] if p.pitch
                    else GM.note_for(p.reported, "pedal" if p.kind == "stop" else None) or GM.note_for("snare"))
        note[mine & (note == 0)] = fallback
    write_midi(path, s["time"], note, np.clip(np.rint(velocity), 1, 127).astype(np.int64), t.score.tempo_map)


def write_overall_summary(out, summaries: list[dict]) -> dict:
    """``OUT/summary.json`` and ``OUT/summary.csv`` over all the takes' summaries."""
    import pandas as pd

    out = Path(out)
    rows = pd.DataFrame([{k: v for k, v in s.items() if not isinstance(v, (dict, list))} for s in summaries])
    strikes = sum(s["strikes"] for s in summaries)
    strokes = sum(s["strokes"] for s in summaries)
    matched = sum(s["matched"] for s in summaries)
    precision = matched / strikes if strikes else 0.0
    recall = matched / strokes if strokes else 0.0
    overall = {
        "takes": len(summaries), "notes": int(sum(s["notes"] for s in summaries)), "strokes": strokes,
        "strikes": strikes, "matched": matched, "precision": precision, "recall": recall,
        "f1": 2 * precision * recall / (precision + recall) if precision + recall else 0.0,
        "unplayable_count": int(sum(s["unplayable_count"] for s in summaries)),
        "python": platform.python_version(),
        "per_take": [{k: v for k, v in s.items() if k != "rehearsal"} for s in summaries],
    }
    write_text(out / "summary.json", json.dumps(overall, indent=2, default=json_default) + "\n")
    write_text(out / "summary.csv", rows.to_csv(index=False))
    return overall


@dataclass(frozen=True)
class TakeJob:
    """How a group of takes is played into its folders (what a worker needs besides the files)."""

    kit: Kit
    note_map: str = "auto"
    channel: int | None = 9
    options: PlayOptions = PlayOptions()
    sample_rate: int = 48000
    stems: bool = False
    motion: bool = False
    usd: bool = False
    video: bool = False
    versions: dict | None = None


def play_into_folders(files: list[tuple[str, str]], out, job: TakeJob, takes: list | None = None) -> list[dict]:
    """Play the takes ``files`` ((path, take name) pairs) together and write each one's folder under
    ``out``; returns their summaries. ``takes``: the files already read and prepared (a local run has
    them); without them each file is read here (a Ray worker)."""
    if takes is None:
        takes = [prepare_take(read_score(path, channel=job.channel), job.kit, name=name, note_map=job.note_map)
                 for path, name in files]
    start = time.perf_counter()
    results = play(takes, job.kit, job.options)
    share = (time.perf_counter() - start) / max(len(results), 1)  # the group's wall time, shared by its takes
    return [write_take(r, Path(out) / r.take.name, job.kit, versions=job.versions or {}, wall_time=share,
                       sample_rate=job.sample_rate, stems=job.stems, motion=job.motion, usd=job.usd, video=job.video)
            for r in results]


def take_groups(durations: np.ndarray, options: PlayOptions) -> list[np.ndarray]:
    """Consecutive takes whose segments fill one batch (``options.batch_size`` or :data:`DEFAULT_BATCH`
    segments; a longer take is a group of its own): the takes' indices of each group."""
    counts = np.bincount(segments(np.asarray(durations), options)[0], minlength=len(durations))
    batch = options.batch_size or DEFAULT_BATCH
    groups, current, filled = [], [], 0
    for k, count in enumerate(counts):  # a loop over the takes (not their notes or segments)
        if current and filled + count > batch:
            groups.append(np.array(current))
            current, filled = [], 0
        current.append(k)
        filled += int(count)
    if current:
        groups.append(np.array(current))
    return groups


def run_takes(files: list[tuple[str, str]], durations: np.ndarray, out, job: TakeJob, *, executor: str = "local",
              address: str | None = None, progress=None, takes: list | None = None):
    """Play ``files`` group by group (:func:`take_groups`), in this process or as Ray tasks, writing
    each take's folder when its group ends; yields each group's summaries as it finishes.
    ``progress(seconds)`` is called with the seconds of music each group played. ``takes``: the files
    already prepared, used by a local run (Ray workers read their own files)."""
    groups = take_groups(durations, job.options)
    if executor == "local":
        for g in groups:
            yield play_into_folders([files[k] for k in g], out, job, None if takes is None else [takes[k] for k in g])
            if progress:
                progress(float(np.sum(durations[g])))
        return
    if executor != "ray":
        raise UserError(f"--executor: expected 'local' or 'ray', found {executor!r}")
    with ray_session(address) as ray:
        one_core = replace(job, options=replace(job.options, thread_count=1))  # Ray gives each task a core
        task = ray.remote(play_into_folders).options(num_cpus=1)
        job_ref = ray.put(one_core)
        pending = {task.remote([files[k] for k in g], str(out), job_ref): g for g in groups}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            g = pending.pop(ready[0])
            yield ray.get(ready[0])
            if progress:
                progress(float(np.sum(durations[g])))


@functools.cache
def _piece_sound(preset: str):
    """A sound preset's model, built once (frozen; a live session maps each strike as it comes)."""
    return load_piece_sound(preset)
