"""Time the modal synthesis of a batch: 256 variants × 2 s at 48 kHz, four strikes each.

Run: ``python benchmarks/bench_audio.py [--variants 256] [--modes 10] [--threads N] [--device cpu]``;
``--run RUN_DIR`` uses the simulated head strikes of a run folder (``warp-percussion run ... --out``)
instead of half-sine pulses, each variant getting the strikes of run variant ``v mod run_variants``.
Prints the warm-up time (kernel compile or cache load), then the best of ``--repeat`` runs in seconds,
output samples per second and mode-samples per second (one oscillator advanced by one sample).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import warp as wp

wp.config.quiet = True

from warp_percussion.bodies import membrane  # noqa: E402  (after silencing Warp's start-up banner)
from warp_percussion.outputs import audiofiles
from warp_percussion.sound import synthesis


def make_strikes(variant_count: int, *, strikes_per_variant: int, duration: float, force_rate: float, seed: int = 0):
    """Half-sine strikes (3–8 ms, 10–200 N) at random points and times, ``strikes_per_variant`` per variant."""
    rng = np.random.default_rng(seed)
    count = variant_count * strikes_per_variant
    contact = rng.uniform(0.003, 0.008, count)
    window = int(np.ceil(0.008 * force_rate)) + 1
    force = np.stack(
        [
            synthesis.half_sine_pulse(peak, length, force_rate=force_rate, window_length=window)
            for peak, length in zip(rng.uniform(10.0, 200.0, count), contact)
        ]
    )
    return synthesis.HeadStrikes(
        variant=np.repeat(np.arange(variant_count), strikes_per_variant),
        time=rng.uniform(0.0, 0.8 * duration, count),
        r=rng.uniform(0.0, 0.9 * membrane.snare().radius, count),
        theta=rng.uniform(-np.pi, np.pi, count),
        force_window=force,
        force_rate=force_rate,
        variant_count=variant_count,
    )


def run_strikes(run_dir: str, variant_count: int):
    """The head strikes (simulated force windows and positions) of a run folder, cycled over ``variant_count``."""
    from warp_percussion.outputs.rundir import load_run

    strikes, _ = audiofiles.run_strikes(load_run(run_dir))
    if strikes.count == 0:
        raise SystemExit(f"{run_dir}: the run has no head strikes")
    source = np.arange(variant_count) % strikes.variant_count
    picks = [np.flatnonzero(strikes.variant == s) for s in source]
    rows = np.concatenate(picks)
    return synthesis.HeadStrikes(
        variant=np.repeat(np.arange(variant_count), [len(p) for p in picks]), time=strikes.time[rows],
        r=strikes.r[rows], theta=strikes.theta[rows], force_window=strikes.force_window[rows],
        force_rate=strikes.force_rate, variant_count=variant_count,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=256)
    parser.add_argument("--duration", type=float, default=2.0, help="signal length [s]")
    parser.add_argument("--strikes", type=int, default=4, help="strikes per variant")
    parser.add_argument("--modes", type=int, default=10)
    parser.add_argument("--sample-rate", type=float, default=48000.0)
    parser.add_argument("--force-rate", type=float, default=10000.0, help="simulation rate of the force windows [Hz]")
    parser.add_argument("--threads", type=int, default=None, help="CPU threads (default: all cores)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--run", metavar="RUN_DIR", help="use a run folder's simulated strikes")
    args = parser.parse_args()

    head = membrane.snare(fundamental=np.linspace(250.0, 400.0, args.variants), modes=args.modes)
    if args.run:
        strikes = run_strikes(args.run, variants=args.variants)
    else:
        strikes = make_strikes(
            args.variants, strikes_per_variant=args.strikes, duration=args.duration, force_rate=args.force_rate
        )
    options = dict(
        sample_rate=args.sample_rate, duration=args.duration, device=args.device, thread_count=args.threads
    )
    start = time.perf_counter()
    synthesis.synthesize(head, strikes, **options)
    warmup = time.perf_counter() - start
    best = float("inf")
    for _ in range(args.repeat):
        start = time.perf_counter()
        signal = synthesis.synthesize(head, strikes, **options)
        best = min(best, time.perf_counter() - start)
    samples = signal.size
    _, gain = synthesis.normalize(signal)
    print(
        f"modal synthesis on {wp.get_device(args.device).alias}: {args.variants} variants x {args.duration:g} s at "
        f"{args.sample_rate:g} Hz, {args.modes} modes, {strikes.count / args.variants:g} strikes each "
        f"({'simulated: ' + args.run if args.run else 'half-sine'}), threads={args.threads or 'all'}"
    )
    print(f"  warm-up (compile or cache load + first run): {warmup:.3f} s")
    print(f"  best of {args.repeat}: {best:.3f} s")
    print(f"  {samples / best / 1e6:.1f} M output samples/s, {samples * args.modes / best / 1e6:.1f} M mode-samples/s")
    print(f"  batch normalisation gain: {gain:.4g}")


if __name__ == "__main__":
    main()
