"""A sweep's host work per variant: the character stage, and one whole sweep with its characters not cached.

Run: ``python benchmarks/bench_sweep_host.py [--sweep strikes] [--variants 4096]``; prints JSON:

* ``characters_cpu_s``: CPU seconds of ``batch_groups`` (every variant's character and topology, the
  batch keys) on an empty character cache, the typed scenarios built beforehand; best and median of five.
* ``cold_sweep``: one ``run_sweep`` of the variants into a temporary folder after a two-variant warm-up, the
  character cache emptied first (as in a new process: ``bench --sweep`` reports the best of its repeats,
  and its second repeat finds every character of the first in the cache): ``seconds`` end to end,
  ``cpu_seconds``, CPU and wall seconds of each stage (the stage callbacks, as ``bench --sweep``), and
  ``outside_stages_s``, the wall time outside ``run_scenarios``' stages (a shard's ``batch_groups``,
  its scenarios).

To compare two trees, run it from each in turn (``PYTHONPATH=<tree>``), a few rounds, on one machine
(docs/performance.md, "A sweep of distinct gestures").
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import warp as wp

wp.config.quiet = True

from warp_percussion.cli.bench import resized  # noqa: E402  (after silencing Warp's start-up banner)
from warp_percussion.outputs.dataset import run_sweep  # noqa: E402
from warp_percussion.pipeline import build  # noqa: E402
from warp_percussion.pipeline.sweep import load_sweep  # noqa: E402


def characters_cpu(scenarios: list, repeat: int = 5) -> dict:
    """CPU seconds of ``batch_groups`` on an empty character cache, best and median of ``repeat``."""
    for s in scenarios:
        s.config  # noqa: B018  (the typed scenario, built once: every later stage reads it anyway)
    seconds = []
    for _ in range(repeat):
        build._CHARACTERS.clear()
        start = time.process_time()
        build.batch_groups(scenarios)
        seconds.append(time.process_time() - start)
    return {"best": min(seconds), "median": statistics.median(seconds)}


def cold_sweep(sweep) -> dict:
    """One ``run_sweep`` after a two-variant warm-up, the character cache emptied: seconds by stage."""
    wall: dict[str, float] = {}
    cpu: dict[str, float] = {}
    last = [0.0]

    def stages(name: str, seconds: float) -> None:
        now = time.process_time()
        cpu[name] = cpu.get(name, 0.0) + now - last[0]
        wall[name] = wall.get(name, 0.0) + seconds
        last[0] = now

    with tempfile.TemporaryDirectory() as folder:
        run_sweep(resized(sweep, min(2, sweep.variant_count)), Path(folder) / "warm-up")
        build._CHARACTERS.clear()
        start, start_cpu = time.perf_counter(), time.process_time()
        last[0] = start_cpu
        run_sweep(sweep, Path(folder) / "dataset", stages=stages)
        seconds, cpu_seconds = time.perf_counter() - start, time.process_time() - start_cpu
    return {"seconds": seconds, "cpu_seconds": cpu_seconds, "stage_cpu_s": cpu, "stage_wall_s": wall,
            "outside_stages_s": seconds - sum(wall.values())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", default="strikes")
    parser.add_argument("--variants", type=int, default=4096)
    args = parser.parse_args()
    sweep = resized(load_sweep(args.sweep), args.variants)
    out = {"sweep": args.sweep, "variants": args.variants,
           "characters_cpu_s": characters_cpu(sweep.scenarios(0, sweep.variant_count)),
           "cold_sweep": cold_sweep(sweep), "load_average": os.getloadavg()[0]}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
