"""The live mode's figures (issue 24): the null sink for minutes of a groove in real time.

Run: ``python benchmarks/bench_live.py [--seconds 600] [--block 64] [--rate 48000] [--latency 0.15]
[--mode lookahead] [--midi FILE] [--no-realtime] [--no-calibration]``. Loops the MIDI file (default examples/groove.mid) end to end for
``--seconds`` of audio on the null sink (its real-time clock) and prints the issue's table: xruns, p99
compute per block as a share of the block (the producer makes a 5 ms chunk of blocks at a time; and the producer
thread's CPU time, which the machine's other load does not stretch), the notes struck, look-ahead |strike − (note +
latency)| p95 and its jitter (std), with the stats JSON.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import warp as wp

wp.config.quiet = True

import numpy as np  # noqa: E402

from warp_percussion.live.run import LiveOptions, run_live  # noqa: E402
from warp_percussion.score.midi import write_midi  # noqa: E402
from warp_percussion.score.notelist import read_score  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def looped(path: Path, seconds: float, folder: Path) -> Path:
    """The file's drum notes repeated end to end for ``seconds``, as a MIDI file."""
    score = read_score(path)
    period = max(score.duration, float(score.time.max()) + 0.2)
    repeats = int(np.ceil(seconds / period))
    time = np.concatenate([score.time + k * period for k in range(repeats)])
    keep = time < seconds
    out = folder / "looped.mid"
    write_midi(out, time[keep], np.tile(score.note, repeats)[keep], np.tile(score.velocity, repeats)[keep],
               score.tempo_map)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=600.0)
    parser.add_argument("--block", type=int, default=64)
    parser.add_argument("--rate", type=int, default=48000)
    parser.add_argument("--latency", type=float, default=0.15)
    parser.add_argument("--mode", default="lookahead")
    parser.add_argument("--midi", type=Path, default=ROOT / "examples" / "groove.mid")
    parser.add_argument("--no-realtime", dest="realtime", action="store_false",
                        help="the loop's threads on the normal scheduler")
    parser.add_argument("--no-calibration", dest="calibrate", action="store_false", help="strokes unrehearsed")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        midi = looped(args.midi, args.seconds, Path(tmp))
        stats = run_live(LiveOptions(mode=args.mode, latency=args.latency, block=args.block, rate=args.rate,
                                     seconds=args.seconds, audio_out="null", midi_file=str(midi), channel=None,
                                     realtime=args.realtime, calibrate=args.calibrate),
                         stats_path=Path(tmp) / "stats.json")
    error = stats["time_error_s"] or {}
    print(f"| figure | {args.block} samples at {args.rate} Hz, {stats['seconds']:.0f} s |")
    print("|---|---|")
    print(f"| xruns | {stats['xruns']} of {stats['blocks']} blocks |")
    print(f"| samples made at a time (chunk) | {stats['chunk']} |")
    print(f"| compute per block p99 / block | {stats['block_compute_share_p99'] * 100:.1f} % |")
    print(f"| CPU time per block p99 / block | {stats['block_cpu_s']['p99'] / stats['block_s'] * 100:.1f} % |")
    print(f"| real-time priority | {stats['realtime_priority']} |")
    print(f"| young-garbage collections (producer) | {stats['gc_s']} s |")
    print(f"| notes struck | {stats['struck']} of {stats['notes']} |")
    print(f"| |strike − (note + latency)| p95 | {error.get('p95_abs', float('nan')) * 1e3:.2f} ms |")
    print(f"| jitter (std of that error) | {error.get('std', float('nan')) * 1e3:.2f} ms |")
    print(json.dumps({k: v for k, v in stats.items() if k != "per_note_latency_s"}, indent=1))


if __name__ == "__main__":
    main()
