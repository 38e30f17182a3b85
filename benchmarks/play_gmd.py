"""The play command's figures on real performances: the Groove MIDI Dataset takes in ``../shared/gmd``.

Run: ``python benchmarks/play_gmd.py [FOLDER] [--takes N] [--passes P] [--no-audio]``. Plays every
``.mid`` under FOLDER (default: the shared GMD subset, 49 takes, 41 minutes) on the rock kit in one
process, writes the take folders into a temporary folder, and prints the issue's figures (F1 of
strikes against notes at ±10 ms, median / p95 |time error|, impact speeds within 10 % and 5 % of the
velocity map's, unplayable notes, the two sticks' crossings and closest approach, the extra strikes of each piece), the wall time of each stage and the peak memory.
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

import numpy as np
import warp as wp

wp.config.quiet = True

from warp_percussion.bodies.kit import load_kit  # noqa: E402
from warp_percussion.outputs.takes import take_summary, write_take  # noqa: E402
from warp_percussion.pipeline.play import PlayOptions, play, prepare_take  # noqa: E402
from warp_percussion.score import read_score  # noqa: E402

SHARED = Path(__file__).resolve().parents[2] / "shared" / "gmd"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", default=str(SHARED))
    parser.add_argument("--takes", type=int, default=None, help="the first N takes (sorted by path)")
    parser.add_argument("--passes", type=int, default=PlayOptions.passes)
    parser.add_argument("--no-audio", action="store_true", help="skip the take folders (tables and sound)")
    args = parser.parse_args()
    paths = sorted(Path(args.folder).rglob("*.mid"))[: args.takes]
    stages = {}
    start = time.perf_counter()
    kit = load_kit("rock")
    scores = [read_score(p) for p in paths]
    takes = [prepare_take(s, kit, name=str(p.relative_to(args.folder).with_suffix(""))) for s, p in zip(scores, paths)]
    stages["read and plan notes"] = time.perf_counter() - start
    t0 = time.perf_counter()
    results = play(takes, kit, PlayOptions(passes=args.passes))
    stages[f"simulate ({args.passes + 1} plays)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    if not args.no_audio:
        with tempfile.TemporaryDirectory() as out:
            summaries = [write_take(r, Path(out) / r.take.name, kit, versions={}, wall_time=0.0) for r in results]
    else:
        summaries = [take_summary(r) for r in results]
    stages["tables, sound and files"] = time.perf_counter() - t0
    wall = time.perf_counter() - start
    music = sum(s.duration for s in scores)
    notes = sum(s["notes"] for s in summaries)
    strokes = sum(s["strokes"] for s in summaries)
    matched = sum(s["matched"] for s in summaries)
    strikes = sum(s["strikes"] for s in summaries)
    precision, recall = matched / max(strikes, 1), matched / max(strokes, 1)
    errors, speeds = [], []
    for r in results:
        t = r.take
        lead = (t.stroke == np.arange(t.count)) & (r.note_strike >= 0)
        errors.append(np.abs(r.strikes["time"][r.note_strike[lead]] - t.score.time[lead]))
        speeds.append(np.abs(r.strikes["impact_speed"][r.note_strike[lead]] / t.target_speed[lead] - 1.0))
    errors, speeds = np.concatenate(errors), np.concatenate(speeds)
    unplayable = sum(s["unplayable_count"] for s in summaries)
    print(f"{len(paths)} takes, {music / 60:.1f} min of music, {notes} notes ({strokes} strokes), {strikes} strikes")
    print(f"F1 (±10 ms, same piece)           {2 * precision * recall / max(precision + recall, 1e-12):.4f} "
          f"(precision {precision:.4f}, recall {recall:.4f})")
    print(f"|strike time - note time|          median {np.median(errors) * 1e3:.2f} ms, "
          f"p95 {np.percentile(errors, 95) * 1e3:.2f} ms")
    print(f"impact speed within 10 % / 5 %     {np.sum(speeds <= 0.10) / strokes * 100:.1f} % / "
          f"{np.sum(speeds <= 0.05) / strokes * 100:.1f} % of strokes")
    print(f"unplayable                         {unplayable / max(strokes, 1) * 100:.2f} % of strokes")
    crossings = [s["stick_crossings"] for s in summaries]
    clearance = [s["stick_clearance"] for s in summaries if s["stick_clearance"] is not None]
    print(f"stick crossings                    {sum(crossings)} in {np.count_nonzero(crossings)} of {len(paths)} takes"
          + (f", closest approach {min(clearance) * 1e3:.1f} mm between the shafts" if clearance else ""))
    print(f"wall time                          {wall:.1f} s ({music / wall:.1f} x real time)")
    for name, seconds in stages.items():
        print(f"  {name:32s} {seconds:7.1f} s")
    extra = {}
    for r in results:  # the strikes no note's stroke made, by piece
        own = np.zeros(r.strikes["time"].shape[0], bool)
        own[r.note_strike[r.note_strike >= 0]] = True
        for piece in r.strikes["piece"][~own]:
            extra[str(piece)] = extra.get(str(piece), 0) + 1
    print("extra strikes per piece            " + ", ".join(f"{k} {v}" for k, v in sorted(extra.items())))
    print(f"peak memory                        {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
