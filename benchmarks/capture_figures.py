"""Figures of captured takes played on the timpano: strokes found and struck, tip RMS and speed ratios per mode.

The takes are the test suite's capture-like fixtures (tests/mocap/capture_fixtures.py), imported as C3D
files and played with the defaults, as tests/mocap/test_captured_gestures.py plays two of them::

    python benchmarks/capture_figures.py                   # the four fixtures, seeds 1-4
    python benchmarks/capture_figures.py --seed-offset 10  # the same styles, other takes

Columns: strokes found on import; struck (a head strike within 20 ms); tip RMS against the reference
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

import warp_percussion as wpc  # noqa: E402
from tests.mocap.capture_fixtures import LEGATO, STACCATO, generate_take  # noqa: E402
from tests.mocap.test_captured_gestures import free_rms, imported, played, struck_in_time  # noqa: E402
from warp_percussion.bodies.drum import load_drum  # noqa: E402

FIXTURES = {"staccato-250": (STACCATO, 250.0, 1), "staccato-100": (STACCATO, 100.0, 2),
            "legato-250": (LEGATO, 250.0, 3), "legato-120": (LEGATO, 120.0, 4)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed-offset", type=int, default=0, help="added to each fixture's seed")
    args = parser.parse_args()
    character, drum = wpc.load_character(stick="mallet"), load_drum("timpano")
    target = (-0.12, 0.08)
    print("| fixture | found | mode | struck | tip RMS (mm) | free RMS (mm) | speed ratio |")
    print("|---|---|---|---|---|---|---|")
    for name, (style, rate, seed) in FIXTURES.items():
        with tempfile.TemporaryDirectory() as folder:
            tmp = Path(folder)
            take = generate_take(style, head=drum.head_point(*target) + character.sticks[0].tip_radius * drum.normal,
                                 strokes=8, rate=rate, seed=seed + args.seed_offset)
            reference, captured = imported(tmp, take, character, drum, target)
            for mode in ("hybrid", "joint"):
                result = played(tmp, mode)
                ratio = result.strikes.velocity_ratio.dropna()
                print(f"| {name} | {reference.strikes.count}/{take.impact_time.size} | {mode} | "
                      f"{struck_in_time(result).size}/{take.impact_time.size} | "
                      f"{1e3 * result.metrics['tip_rms_error'][0]:.1f} | {1e3 * free_rms(result, reference, captured):.1f} | "
                      f"{ratio.min():.2f}-{ratio.max():.2f} |", flush=True)


if __name__ == "__main__":
    main()
