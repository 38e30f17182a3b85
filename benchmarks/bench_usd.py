"""Time the USD export of a batch: 256 variants × 2 s at 60 fps (issue 4).

Run: ``python benchmarks/bench_usd.py [--variants 256] [--duration 2] [--strokes 6] [--fps 60] [--skeleton]``.
Simulates the ``french-legato`` scenario once (not timed; it strikes the drum, so the strike markers
are part of the export), then prints, for ``.usdc`` and ``.usda``,
the best of ``--repeat`` exports in seconds, the number of time samples written and the file size.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import warp as wp

wp.config.quiet = True

from warp_percussion.outputs.usd import export_usd  # noqa: E402
from warp_percussion.pipeline.run import run_scenario  # noqa: E402  (after silencing Warp's start-up banner)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=256)
    parser.add_argument("--duration", type=float, default=2.0, help="simulated time [s]")
    parser.add_argument("--strokes", type=int, default=6, help="strokes of the performer (6 fit in 2 s)")
    parser.add_argument("--fps", type=float, default=60.0, help="time codes per second")
    parser.add_argument("--skeleton", action="store_true", help="also write the UsdSkel animation")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    result = run_scenario("french-legato", overrides={
        "variants": args.variants, "sim.duration": args.duration, "performer.strokes": args.strokes})
    print(f"{args.variants} variants x {args.duration:g} s at {args.fps:g} fps, {len(result.strikes)} strikes, "
          f"skeleton {args.skeleton}")
    with tempfile.TemporaryDirectory() as folder:
        for suffix in (".usdc", ".usda"):
            path = Path(folder) / f"bench{suffix}"
            best = float("inf")
            for _ in range(args.repeat):
                start = time.perf_counter()
                written = export_usd(result, path, fps=args.fps, skeleton=args.skeleton)
                best = min(best, time.perf_counter() - start)
            print(f"  {suffix}: {best:.3f} s ({written.frame_count} time codes, {path.stat().st_size / 2**20:.1f} MiB)")


if __name__ == "__main__":
    main()
