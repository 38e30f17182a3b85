"""Peak memory of a sweep for N and 10·N variants: it must stay flat, since shards stream to disk.

The bundled ``gains`` sweep (Latin hypercube over the hybrid controller), resized to N variants and
writing trajectories at 50 Hz. Each size runs in its own process (``ru_maxrss`` is a process
high-water mark), with one fixed batch size, so both runs hold one shard at a time and only the
number of shards differs.

    .venv/bin/python benchmarks/bench_sweep_memory.py [--variants 200] [--batch-size 100]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = """
import json, resource, sys, time
from dataclasses import replace
import warp as wp
wp.config.quiet = True
from warp_percussion.outputs.dataset import run_sweep
from warp_percussion.pipeline.sweep import load_sweep
samples, out, batch_size = int(sys.argv[1]), sys.argv[2], int(sys.argv[3])
sweep = load_sweep("gains")
sweep = replace(sweep, variant_count=samples, base=sweep.base.with_overrides(
    {"outputs.trajectories": True, "outputs.trajectory_rate": 50.0}))
start = time.perf_counter()
summary = run_sweep(sweep, out, batch_size=batch_size)
print(json.dumps({"peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "wall_s": time.perf_counter() - start, "strikes": summary["strike_count"],
                  "shards": summary["shard_count"]}))
"""


def measure(samples: int, batch_size: int, folder: Path) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, str(samples), str(folder / f"data-{samples}"), str(batch_size)],
                         check=True, capture_output=True, text=True)
    return {"variants": samples, **json.loads(out.stdout.strip().splitlines()[-1])}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--variants", type=int, default=200, help="N (the second run has 10·N)")
    parser.add_argument("--batch-size", type=int, default=100)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = [measure(n, args.batch_size, Path(tmp)) for n in (args.variants, 10 * args.variants)]
    for r in rows:
        print(f"{r['variants']:7d} variants, {r['shards']:4d} shards: peak RSS {r['peak_rss_mib']:7.1f} MiB, "
              f"{r['wall_s']:6.1f} s ({r['variants'] / r['wall_s']:.0f} variants/s), {r['strikes']} strikes")
    print(f"peak RSS ratio (10·N / N): {rows[1]['peak_rss_mib'] / rows[0]['peak_rss_mib']:.3f}")


if __name__ == "__main__":
    main()
