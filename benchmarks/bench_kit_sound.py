"""Time the kit's sound: a 60 s dense groove on 8 pieces (~8 strikes/s) rendered in stereo at 48 kHz.

Run: ``python benchmarks/bench_kit_sound.py [--duration 60] [--repeat 3]``. Prints the best of
``--repeat`` renders (after one warm-up), the ratio of audio seconds to compute seconds, and the
CPU seconds and load beside them (the machine is shared: wall time follows the load).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from warp_percussion.sound import kit
from warp_percussion.sound.synthesis import half_sine_pulse

PIECES = ("kick", "snare", "tom_high", "tom_mid", "tom_floor", "hihat", "crash", "ride")
"""The groove's kit."""

RATES = (1.0, 1.0, 0.3, 0.3, 0.3, 4.0, 0.25, 1.0)
"""Strikes per second of each piece (8.15 in all): hi-hat eighths at 120 bpm, kick and snare on the beats."""

FORCE_RATE = 10000.0
"""Contact sub-step rate [Hz]."""


def groove(duration: float, *, seed: int = 0) -> kit.KitStrikes:
    """Strikes at each piece's rate with ±10 ms jitter, 20–250 N half-sines of 0.8–5 ms, random places;
    hi-hat closure and zones, crash chokes now and then."""
    rng = np.random.default_rng(seed)
    piece, onset = [], []
    for p, rate in enumerate(RATES):
        times = np.arange(0.05 + 0.1 * p / len(RATES), duration - 0.05, 1.0 / rate)
        piece.append(np.full(times.size, p))
        onset.append(times + rng.uniform(-0.01, 0.01, times.size))
    piece, onset = np.concatenate(piece), np.clip(np.concatenate(onset), 0.0, None)
    order = np.argsort(onset)
    piece, onset = piece[order], onset[order]
    count = piece.size
    force = np.stack([half_sine_pulse(peak, length, force_rate=FORCE_RATE, window_length=80)
                      for peak, length in zip(rng.uniform(20.0, 250.0, count), rng.uniform(0.0008, 0.005, count))])
    hihat, crash = PIECES.index("hihat"), PIECES.index("crash")
    zone = np.where(rng.uniform(size=count) < 0.15, 1, 0).astype(np.int8)
    closure = np.where(piece == hihat, rng.choice([0.0, 0.5, 1.0], count), 0.0)
    choke = np.where((piece == crash) & (rng.uniform(size=count) < 0.5), onset + 1.0, np.inf)
    return kit.KitStrikes(piece=piece, time=onset, force=force, force_rate=FORCE_RATE,
                          radius=rng.uniform(0.1, 0.8, count), angle=rng.uniform(-np.pi, np.pi, count),
                          speed=rng.uniform(1.0, 10.0, count), zone=zone, closure=closure, choke=choke)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="groove length [s]")
    parser.add_argument("--repeat", type=int, default=3, help="timed renders")
    args = parser.parse_args()
    strikes = groove(args.duration)
    sounds = [kit.load_piece_sound(name) for name in PIECES]
    pan = np.linspace(-0.8, 0.8, len(PIECES))
    kit.render_kit(strikes, sounds, pan, duration=min(args.duration, 2.0))
    best, cpu = np.inf, np.inf
    for _ in range(args.repeat):
        start, start_cpu = time.perf_counter(), time.process_time()
        audio = kit.render_kit(strikes, sounds, pan, duration=args.duration, limiter=True)
        best, cpu = min(best, time.perf_counter() - start), min(cpu, time.process_time() - start_cpu)
    print(f"{strikes.count} strikes on {len(PIECES)} pieces, {args.duration:g} s of 48 kHz stereo: "
          f"best {best:.3f} s of {args.repeat}, {args.duration / best:.1f}x real time "
          f"({cpu:.3f} s of CPU on {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}); "
          f"peak {np.abs(audio.mix).max():.3f}, limiter touched {audio.clipped} samples")


if __name__ == "__main__":
    main()
