"""Playing scores on the kit: every reported strike is a kernel contact event, notes land at their
times and speeds, louder notes strike faster, segments join without a seam, batches do not change
the numbers, and the take folder opens in other tools (mido, pretty_midi, soundfile, pandas)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import mido
import numpy as np
import pytest

from warp_percussion.bodies.kit import load_kit
from warp_percussion.pipeline.play import PlayOptions, play, prepare_take
from warp_percussion.score import read_score

ROOT = Path(__file__).resolve().parents[2]
GROOVE = ROOT / "examples" / "groove.mid"


def write_midi(path: Path, notes, *, bpm: float = 120.0, ticks_per_beat: int = 480) -> Path:
    """A type-0 drum file (channel 10) of ``notes`` = [(time [s], note, velocity)], written with mido."""
    tempo = mido.bpm2tempo(bpm)
    events = []
    for t, note, velocity in notes:
        tick = int(round(mido.second2tick(t, ticks_per_beat, tempo)))
        events += [(tick, 1, mido.Message("note_on", note=note, velocity=velocity, channel=9)),
                   (tick + 30, 0, mido.Message("note_off", note=note, velocity=0, channel=9))]
    events.sort(key=lambda e: (e[0], e[1]))
    track = mido.MidiTrack([mido.MetaMessage("set_tempo", tempo=tempo, time=0)])
    last = 0
    for tick, _, message in events:
        track.append(message.copy(time=tick - last))
        last = tick
    midi = mido.MidiFile(type=0, ticks_per_beat=ticks_per_beat)
    midi.tracks.append(track)
    midi.save(path)
    return path


@pytest.fixture(scope="module")
def kit():
    return load_kit("rock")


def _play(kit, paths, **options):
    takes = [prepare_take(read_score(p), kit, name=Path(p).stem) for p in paths]
    return play(takes, kit, PlayOptions(**options))


@pytest.fixture(scope="module")
def dynamics(tmp_path_factory, kit):
    """Snare notes from pp to ff, kick and hi-hat pedal together, a 16th-note roll at 200 bpm."""
    folder = tmp_path_factory.mktemp("scores")
    velocities = [20, 45, 70, 95, 120, 127]
    notes = [(0.6 + 0.45 * k, 38, v) for k, v in enumerate(velocities)]
    notes += [(3.6, 36, 90), (3.6, 44, 70), (4.2, 36, 60), (4.2, 44, 60)]
    roll = [(5.0 + k * 60.0 / 200.0 / 4.0, 38, 80) for k in range(16)]
    path = write_midi(folder / "dynamics.mid", notes + roll)
    (result,) = _play(kit, [path], passes=2)
    return result, velocities


def test_every_strike_is_a_kernel_event_at_its_notes_time(dynamics):
    """Every note struck by its own limb on its own piece within 3 ms of its time, each strike a kernel
    contact whose force window starts positive at its onset."""
    result, _ = dynamics
    take, strikes = result.take, result.strikes
    has = result.note_strike >= 0
    assert has.all(), take.score.time[~has]
    error = strikes["time"][result.note_strike] - take.score.time
    assert np.abs(error).max() < 3e-3 and np.median(np.abs(error)) < 1e-3
    # the strike is the kernel's contact: a force window that starts at its onset with a positive force
    first = result.strike_force[result.note_strike, 0]
    assert np.all(first > 0.0)
    # its piece and limb are the note's
    assert np.all(strikes["piece"][result.note_strike] == take.piece_name)
    assert np.all(strikes["limb"][result.note_strike] == take.limb)


def test_louder_notes_strike_faster_and_speeds_follow_the_map(dynamics, kit):
    """Snare notes from velocity 20 to 127 strike faster and faster, each within 20 % of the speed the
    kit's velocity map asks (the TOML's numbers), and the map inverts."""
    result, velocities = dynamics
    take, strikes = result.take, result.strikes
    snare = np.flatnonzero((take.piece_name == "snare") & (take.score.time < 3.5))
    speed = strikes["impact_speed"][result.note_strike[snare]]
    assert np.all(np.diff(speed) > 0), speed
    target = kit.pieces[kit.index("snare")].speeds.speed(velocities)
    assert np.allclose(take.target_speed[snare], target)
    assert np.all(np.abs(speed / target - 1.0) < 0.2), speed / target
    # the map is monotonic and its inverse returns the velocity
    m = kit.pieces[kit.index("snare")].speeds
    v = np.arange(1, 128)
    assert np.all(np.diff(m.speed(v)) > 0) and np.allclose(m.velocity(m.speed(v)), v)


def test_feet_play_kick_and_pedal_together_and_the_roll_alternates(dynamics):
    """Kick and hi-hat pedal at one instant go to the right and left foot; a 16th-note roll at 200 bpm
    alternates the hands and every note of it is struck."""
    result, _ = dynamics
    take = result.take
    feet = np.flatnonzero(take.score.note != 38)
    assert take.limb[feet].tolist() == [2, 3, 2, 3]  # kick: right foot; hi-hat pedal: left foot
    assert list(take.piece_name[feet]) == ["kick", "hihat"] * 2
    roll = np.flatnonzero(take.score.time >= 5.0)
    limbs = take.limb[roll]
    assert np.all(limbs[1:] != limbs[:-1])  # 16ths at 200 bpm (75 ms apart) alternate hands
    assert np.all(result.note_strike[roll] >= 0)


@pytest.fixture(scope="module")
def groove_notes(kit):
    return prepare_take(read_score(GROOVE).clip(0.0, 6.0), kit, name="groove")


def test_segments_join_without_a_seam(kit, groove_notes):
    """The take in 2 s windows (three segments, each warmed up from its own posture) strikes as the
    take in one 8 s window: no strike counted twice or lost at a seam, on the same pieces, every one
    within 0.1 ms (issue 22; onsets are interpolated inside the sub-step). The margin is thin (0.088
    ms at most): what is left is the posture each segment starts from, up to 0.13 rad from the
    one-window run's in the tip task's null space (docs/play.md §3)."""
    split, whole = (play([groove_notes], kit, PlayOptions(passes=0, window=w))[0] for w in (2.0, 8.0))
    assert split.strikes["time"].shape == whole.strikes["time"].shape
    apart = np.abs(split.strikes["time"] - whole.strikes["time"])
    assert apart.max() < 1.0e-4, apart
    assert np.array_equal(split.strikes["piece"], whole.strikes["piece"])
    assert np.allclose(split.strikes["impact_speed"], whole.strikes["impact_speed"], rtol=0.02)


def test_the_numbers_do_not_depend_on_the_batch(kit, groove_notes):
    """One segment per batch or all in one: the same strikes to the last bit (rehearsal included)."""
    a = play([groove_notes], kit, PlayOptions(passes=1, window=2.0, batch_size=1))[0]
    b = play([groove_notes], kit, PlayOptions(passes=1, window=2.0))[0]
    for key in a.strikes:
        assert np.array_equal(a.strikes[key], b.strikes[key]), key
    assert np.array_equal(a.strike_force, b.strike_force)


def test_play_command_writes_a_take_other_tools_read(tmp_path):
    """`play` writes a take folder that pandas, soundfile, mido and pretty_midi read: one note row per
    input note, strike rows pointing back at their notes, stereo 48 kHz audio within full scale, and
    performance.mid with one note per strike at its time, on the input's resolution."""
    import pandas as pd
    import pretty_midi
    import soundfile

    out = tmp_path / "perf"
    run = subprocess.run([sys.executable, "-m", "warp_percussion.cli", "--quiet", "play", str(GROOVE), "--out",
                          str(out), "--passes", "1", "--motion", "1000"], capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    take = out / "groove"
    notes = pd.read_parquet(take / "notes.parquet")
    strikes = pd.read_parquet(take / "strikes.parquet")
    assert len(notes) == len(mido_notes(GROOVE))
    assert {"time", "note", "velocity", "piece", "limb", "played", "strike_time", "time_error", "target_speed",
            "impact_speed", "reason"} <= set(notes.columns)
    assert notes.played.mean() > 0.95
    assert np.allclose(notes.time_error.dropna(), (notes.strike_time - notes.time).dropna())
    # a note's strike time is a row of the strike table, which points back at the note
    own = strikes.dropna(subset=["note_index"])
    assert np.allclose(notes.strike_time.iloc[own.note_index.astype(int)].to_numpy(), own.time.to_numpy())
    audio, rate = soundfile.read(take / "audio.wav")
    assert rate == 48000 and audio.ndim == 2 and audio.shape[1] == 2 and np.abs(audio).max() <= 1.0
    # the sound starts with the first strike: silent before its onset, loud within 20 ms after it
    first = int(strikes.time.min() * rate)
    assert np.abs(audio[: max(first - 48, 0)]).max() < 1e-6 and np.abs(audio[first:first + 960]).max() > 0.01
    midi = pretty_midi.PrettyMIDI(str(take / "performance.mid"))
    played = sorted(n.start for i in midi.instruments for n in i.notes)
    assert len(played) == len(strikes)
    assert np.abs(np.array(played) - np.sort(strikes.time.to_numpy())).max() < 2e-3  # within a tick
    # each strike's MIDI note is its note's number, its velocity the kit TOML's speed map inverted by hand
    import tomllib

    spec = tomllib.loads((ROOT / "scenarios" / "kits" / "rock.toml").read_text())["pieces"]
    events = np.array([(n.start, n.pitch, n.velocity) for i in midi.instruments for n in i.notes])
    for row in strikes.itertuples():
        piece = "hihat_pedal" if row.piece == "hihat" and row.limb == "left_foot" else row.piece
        m = {"slowest": 0.7, "fastest": 8.0, "exponent": 1.3, **spec[piece].get("speed", {})}
        u = (np.clip(row.impact_speed, m["slowest"], m["fastest"]) - m["slowest"]) / (m["fastest"] - m["slowest"])
        velocity = np.clip(round(1 + 126 * u ** (1 / m["exponent"])), 1, 127)
        near = events[np.abs(events[:, 0] - row.time) < 2e-3]  # within a tick: strikes at one instant
        if not pd.isna(row.note_index):
            near = near[near[:, 1] == notes.note.iloc[int(row.note_index)]]
        assert np.any(np.abs(near[:, 2] - velocity) <= 1), (row, near)
    assert mido.MidiFile(take / "performance.mid").ticks_per_beat == mido.MidiFile(GROOVE).ticks_per_beat
    # motion.parquet: at each strike's onset the striking limb's tip is where the strike table says
    # the contact was, one tip radius (a stick's bead, the beater's ball) off the surface
    motion = pd.read_parquet(take / "motion.parquet")
    assert np.allclose(np.diff(motion.time), 1e-3) and motion.time.iloc[-1] <= 9.2
    frame = np.searchsorted(motion.time.to_numpy(), strikes.time.to_numpy() - 5e-4)
    tip = np.stack([motion[[f"{limb}_{a}" for a in "xyz"]].to_numpy()[f] for limb, f in zip(strikes.limb, frame)])
    apart = np.linalg.norm(tip - strikes[["x", "y", "z"]].to_numpy(), axis=1)
    assert np.median(apart) < 0.02 and np.mean(apart < 0.04) > 0.9, apart
    summary = pd.read_csv(out / "summary.csv")
    assert summary["take"].tolist() == ["groove"] and summary["f1"].iloc[0] > 0.9


def mido_notes(path):
    """Note-ons of channel 10 in a file, as mido reads them."""
    return [m for m in mido.MidiFile(path) if m.type == "note_on" and m.velocity > 0 and m.channel == 9]


def test_play_refuses_a_file_that_is_not_midi(tmp_path):
    """A file that is not MIDI: exit 2, one line naming it, no traceback, nothing written."""
    bad = tmp_path / "take.mid"
    bad.write_bytes(b"not a midi file at all")
    run = subprocess.run([sys.executable, "-m", "warp_percussion.cli", "--quiet", "play", str(bad), "--out",
                          str(tmp_path / "perf")], capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "take.mid" in lines[0] and "Traceback" not in run.stderr
    assert not (tmp_path / "perf").exists()


def test_timpani_notes_go_to_the_drum_whose_range_holds_their_pitch(tmp_path):
    """On the timpani the note number is the pitch: each goes to the largest drum whose range holds
    it; a roll of 16 notes 70 ms apart on the 29-inch drum is played by both mallets, every note
    struck on its drum at its time."""
    kit = load_kit("timpani")
    notes = [(0.6, 40, 80), (1.2, 47, 90), (1.8, 52, 70), (2.4, 56, 100)]
    notes += [(3.0 + 0.07 * k, 48, 70) for k in range(16)]
    (result,) = _play(kit, [write_midi(tmp_path / "timpani.mid", notes, bpm=100)], passes=2)
    take = result.take
    assert list(take.piece_name[:4]) == ["timpani_32", "timpani_29", "timpani_26", "timpani_23"]
    roll = take.score.time >= 3.0
    assert set(take.piece_name[roll]) == {"timpani_29"} and set(take.limb[roll]) == {0, 1}
    assert np.all(result.note_strike >= 0)
    error = result.strikes["time"][result.note_strike] - take.score.time
    assert np.abs(error).max() < 3e-3
    assert np.all(result.strikes["piece"][result.note_strike] == take.piece_name)


def test_take_stage_puts_each_strikes_stick_tip_at_its_contact(tmp_path):
    """`play --usd`: pxr opens take.usdc (z up, metres, 60 time codes per second over the take) with
    every kit piece and a marker per strike; composed by pxr, the striking stick's tip sphere at each
    hand strike's frame sits where the strike table puts the contact, a tip radius off the surface."""
    import pandas as pd
    from pxr import Usd, UsdGeom

    out = tmp_path / "perf"
    run = subprocess.run([sys.executable, "-m", "warp_percussion.cli", "--quiet", "play", str(GROOVE), "--out",
                          str(out), "--passes", "0", "--usd"], capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    stage = Usd.Stage.Open(str(out / "groove" / "take.usdc"))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == 60.0 and abs(stage.GetEndTimeCode() / 60.0 - 9.13) < 0.05
    kit = load_kit("rock")
    assert [p.GetName() for p in stage.GetPrimAtPath("/World/Kit").GetChildren()] == list(kit.piece_names)
    strikes = pd.read_parquet(out / "groove" / "strikes.parquet")
    assert len(stage.GetPrimAtPath("/World/Strikes").GetChildren()) == len(strikes)
    cache = UsdGeom.XformCache()
    apart = []
    for _, row in strikes[strikes.limb.isin(["right_hand", "left_hand"])].iterrows():
        side = "Right" if row.limb == "right_hand" else "Left"
        prim = stage.GetPrimAtPath(f"/World/Drummer/{side}StickBody/{side}Tip")
        cache.SetTime(Usd.TimeCode(row.time * 60.0))  # between samples: pxr interpolates the pose
        centre = np.array(cache.GetLocalToWorldTransform(prim).ExtractTranslation())
        apart.append(np.linalg.norm(centre - row[["x", "y", "z"]].to_numpy(float)))
    # the stick tip at the contact's time, between the 60 fps samples pxr interpolates
    assert np.median(apart) < 0.03 and np.max(apart) < 0.08, apart


def test_a_corpus_on_ray_writes_the_tables_a_local_run_writes(tmp_path):
    """`play FOLDER --executor ray` (a local Ray instance, one task per group of takes) writes every
    take's folder with the tables of a local run, and --resume then plays nothing again."""
    import pandas as pd

    corpus = tmp_path / "takes"
    (corpus / "a").mkdir(parents=True)
    for name in ("one.mid", "a/two.mid"):
        (corpus / name).write_bytes(GROOVE.read_bytes())
    runs = {}
    for executor in ("local", "ray"):
        out = tmp_path / executor
        run = subprocess.run([sys.executable, "-m", "warp_percussion.cli", "--quiet", "play", str(corpus), "--out",
                              str(out), "--passes", "0", "--batch-size", "3", "--executor", executor],
                             capture_output=True, text=True, cwd=ROOT)
        assert run.returncode == 0, run.stderr
        runs[executor] = out
    for take in ("one", "a/two"):
        for table in ("notes.parquet", "strikes.parquet"):
            pd.testing.assert_frame_equal(pd.read_parquet(runs["local"] / take / table),
                                          pd.read_parquet(runs["ray"] / take / table))
    written = {p: p.stat().st_mtime_ns for p in runs["local"].rglob("*") if p.is_file()}
    again = subprocess.run([sys.executable, "-m", "warp_percussion.cli", "--quiet", "play", str(corpus), "--out",
                            str(runs["local"]), "--resume"], capture_output=True, text=True, cwd=ROOT)
    assert again.returncode == 0 and "2 take(s)" in again.stdout and "one:" not in again.stdout
    for take in ("one", "a/two"):  # each take's folder left as it was: not played again
        kept = {p: t for p, t in written.items() if p.is_relative_to(runs["local"] / take)}
        assert kept and {p: p.stat().st_mtime_ns for p in (runs["local"] / take).rglob("*") if p.is_file()} == kept


def test_take_video_has_every_frame_and_the_takes_sound(tmp_path, kit, groove_notes):
    """render_take writes an .mp4 that ffmpeg reads with one frame per 1/fps of the take and an AAC
    audio track of the take's sound (muxed from its WAV)."""
    import imageio_ffmpeg
    import soundfile

    from warp_percussion.outputs.render import render_take
    from warp_percussion.outputs.takes import take_audio

    short = prepare_take(read_score(GROOVE).clip(0.0, 2.0), kit, name="short")
    (result,) = play([short], kit, PlayOptions(passes=0, motion_rate=50.0))
    wav = tmp_path / "audio.wav"
    audio = take_audio(result, kit)
    soundfile.write(wav, audio.mix, audio.sample_rate)
    video = render_take(result, kit, tmp_path / "take.mp4", fps=10.0, size=(320, 240), audio=wav)
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(video))
    assert abs(frames - 10.0 * np.ptp(result.motion["time"])) <= 2
    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-i", str(video)], capture_output=True, text=True)
    assert "Video: h264" in probe.stderr and "Audio: aac" in probe.stderr, probe.stderr
