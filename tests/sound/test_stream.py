"""The streaming kit sound (sound.stream.KitStream) against the offline renderer (sound.kit.render_kit)."""

import numpy as np
import pytest

from warp_percussion.sound.kit import KitStrikes, load_piece_sound, render_kit
from warp_percussion.sound.stream import KitStream

RATE = 48000
NAMES = ["kick", "snare", "hihat", "ride", "crash", "tom_high"]


def _strikes(seed=1, count=14):
    """Strikes on every piece: half-sine contacts of 0.8-2.5 ms, a bell and a rim zone, open, closed and half-open
    hi-hat strokes, a crash choked 0.3 s after it is struck."""
    rng = np.random.default_rng(seed)
    piece = np.array([0, 1, 2, 3, 4, 5, 1, 2, 0, 1, 4, 2, 3, 1])[:count]
    force = np.zeros((count, 200))
    for i in range(count):
        d = rng.integers(8, 25)
        force[i, :d] = rng.uniform(50, 400) * np.sin(np.pi * np.arange(d) / d)
    time = np.sort(rng.uniform(0.02, 1.3, count))
    choke = np.full(count, np.inf)
    choke[4] = time[4] + 0.3
    zone = np.zeros(count, np.int8)
    zone[3], zone[6] = 2, 1
    return KitStrikes(piece=piece, time=time, force=force, force_rate=10000.0, radius=rng.uniform(0, 0.8, count),
                      angle=rng.uniform(0, 6, count), speed=np.ones(count), zone=zone,
                      closure=np.where(piece == 2, rng.choice([0.0, 0.5, 1.0], count), 0.0), choke=choke)


def _rows(s: KitStrikes, rows: slice) -> KitStrikes:
    return KitStrikes(**{k: getattr(s, k)[rows] for k in ("piece", "time", "force", "radius", "angle", "speed",
                                                            "zone", "closure", "choke")}, force_rate=s.force_rate)


def _one(s: KitStrikes, i: int) -> KitStrikes:
    return _rows(s, slice(i, i + 1))


def _stream(stream, strikes, samples, rng, ahead=500):
    """Render ``samples`` in random spans of 30-300 samples, each strike added when the stream is within
    ``ahead`` samples of its onset."""
    out, added, n = [], 0, 0
    while n < samples:
        m = min(int(rng.integers(30, 300)), samples - n)
        while added < strikes.count and strikes.time[added] * RATE < n + m + ahead:
            stream.add(_one(strikes, added))
            added += 1
        out.append(stream.render(m))
        n += m
    return np.concatenate(out)


@pytest.fixture(scope="module")
def kit():
    sounds = [load_piece_sound(n) for n in NAMES]
    return sounds, np.linspace(-0.5, 0.5, len(NAMES))


def test_streamed_sound_is_the_offline_sound(kit):
    """Strikes added shortly before their onsets, rendered in spans of 30-300 samples, give render_kit's mix to
    1e-3 of its peak: contacts, free decays, the kick's click, the snare's wires, the hi-hat's closure, a choke,
    the glide."""
    sounds, pan = kit
    strikes = _strikes()
    offline = render_kit(strikes, sounds, pan, duration=2.0, sample_rate=RATE).mix.astype(np.float64)
    live = np.clip(_stream(KitStream(sounds, pan, sample_rate=RATE), strikes, offline.shape[0],
                           np.random.default_rng(2)), -1.0, 1.0)
    peak = np.abs(offline).max()
    assert peak > 0.1
    assert np.abs(live - offline).max() < 1e-3 * peak
    assert np.corrcoef(live[:, 0], offline[:, 0])[0, 1] > 0.99999


def test_a_late_strike_loses_only_its_samples_before_the_stream(kit):
    """A strike added 100 samples after its onset: the mix from the stream's sample on is the offline sound's
    (its free decay joins at the amplitude it has by then), and nothing before it was made."""
    sounds, pan = kit
    tom = _one(_strikes(), 5)
    strikes = KitStrikes(**{**vars(tom), "time": np.array([0.1])})
    offline = render_kit(strikes, sounds, pan, duration=0.5, sample_rate=RATE).mix.astype(np.float64)
    stream = KitStream(sounds, pan, sample_rate=RATE)
    late = int(strikes.time[0] * RATE) + 100
    before = stream.render(late)
    stream.add(strikes)
    after = stream.render(offline.shape[0] - late)
    assert not before.any()
    assert np.abs(after - offline[late:]).max() < 1e-3 * np.abs(offline).max()


def test_snapshot_restores_the_same_samples(kit):
    """A snapshot taken while strikes ring and their events are pending replays bit for bit."""
    sounds, pan = kit
    strikes = _strikes(seed=3)
    stream = KitStream(sounds, pan, sample_rate=RATE)
    for i in range(6):
        stream.add(_one(strikes, i))
    start = int(strikes.time[3] * RATE)
    stream.render(start)
    saved = stream.snapshot()
    first = stream.render(20000)
    stream.restore(saved)
    assert np.array_equal(stream.render(20000), first)
    offline = render_kit(_rows(strikes, slice(0, 6)), sounds, pan, duration=(start + 20000) / RATE + 0.01, sample_rate=RATE).mix[start:]
    peak = np.abs(offline[:20000]).max()
    assert peak > 0.01 and np.abs(first - offline[:20000]).max() < 1e-3 * peak  # what it replays is the sound
