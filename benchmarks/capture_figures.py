"""Figures of captured takes played on the timpano: strokes found and struck, tip RMS and speed ratios per mode.

The takes are the test suite's capture-like fixtures (tests/mocap/capture_fixtures.py), imported as C3D
files and played with the defaults (hybrid mode: three rehearsals, pipeline/rehearsal.py), as
tests/mocap/test_captured_gestures.py plays them (tests/mocap/played_takes.py)::

    python benchmarks/capture_figures.py                   # the four fixtures, seeds 1-4
    python benchmarks/capture_figures.py --seed-offset 10  # the same styles, other takes

The last three takes are prepared at the real takes' pace (``PREPARED``: 4-8 strokes per 10 s; the bouncing one's
mallet comes back toward the head after each rebound), imported as the real ones were, with the shoulder guessed
(10 cm off, the scale estimated from it).

Columns: strokes found on import; struck (a head strike within 20 ms); extra (strike events the capture
does not have: matched to no captured stroke, or a second for one); tip RMS against the reference
over the whole take (the run's ``tip_rms_error``); free RMS against the captured path away from the
approach lines through the head (the level shift counts as error); the simulated-to-captured normal
speed ratio of the matched strikes (min-max).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.mocap.played_takes import (  # noqa: E402
    FIXTURES,
    PREPARED,
    SHOULDER_GUESS,
    extra_strikes,
    free_rms,
    play_take,
    struck_in_time,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed-offset", type=int, default=0, help="added to each fixture's seed")
    args = parser.parse_args()
    print("| fixture | found | mode | struck | extra | tip RMS (mm) | free RMS (mm) | speed ratio |")
    print("|---|---|---|---|---|---|---|---|")
    takes = [(name, fixture, None) for name, fixture in FIXTURES.items()]
    takes += [(name, fixture, SHOULDER_GUESS) for name, fixture in PREPARED.items()]
    for name, (style, rate, seed), shoulder_error in takes:
        with tempfile.TemporaryDirectory() as folder:
            run = play_take(Path(folder), style, rate, seed + args.seed_offset, shoulder_error)
            for mode, result in (("hybrid", run.hybrid), ("joint", run.joint)):
                ratio = result.strikes.velocity_ratio.dropna()
                total = run.take.impact_time.size
                print(f"| {name} | {run.reference.strikes.count}/{total} | {mode} | {struck_in_time(result).size}/{total} | {extra_strikes(result)} | "
                      f"{1e3 * result.metrics['tip_rms_error'][0]:.1f} | "
                      f"{1e3 * free_rms(result, run.reference, run.captured):.1f} | "
                      f"{ratio.min():.2f}-{ratio.max():.2f} |", flush=True)


if __name__ == "__main__":
    main()
