"""The ``warp-percussion`` command. Exit status: 0 success, 2 bad input, 1 internal error."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from .errors import UserError

log = logging.getLogger("warp_percussion")

EPILOG = """examples:
  warp-percussion list
  warp-percussion run basic-stroke --out runs/basic
  warp-percussion run basic-stroke -o control.mode=joint -o sim.dt=5e-4
  warp-percussion export-model --character adult --format mjcf --out adult.xml
  warp-percussion bench --mode hybrid --variants 512 --steps 2000 --against mujoco
"""


def _setup_warp(quiet: bool) -> None:
    import warp as wp

    wp.config.quiet = True  # no start-up banner
    wp.config.log_level = wp.LOG_ERROR if quiet else wp.LOG_WARNING  # no per-module load lines


def cmd_list(args) -> int:
    from .scenario import bundled_scenarios, load_scenario

    for name, path in sorted(bundled_scenarios().items()):
        print(f"{name:24s} {load_scenario(path).data['description']}")
    return 0


def cmd_schema(args) -> int:
    from .scenario import json_schema

    text = json.dumps(json_schema(), indent=2)
    if args.out:
        Path(args.out).write_text(text + "\n")
    else:
        print(text)
    return 0


def _progress_bar(total: int, quiet: bool):
    if quiet:
        return None, None
    from tqdm import tqdm

    log.info("preparing kernels (compiled on first use, then loaded from Warp's cache)")
    bar = tqdm(total=total, unit="variant-step", unit_scale=True, file=sys.stderr, leave=False)

    def progress(done: int) -> None:
        if done == 0:  # stepping starts: restart the clock so compile time does not skew the ETA
            bar.reset(total)
        else:
            bar.update(done)

    return bar, progress


def cmd_run(args) -> int:
    import numpy as np

    from .run import run_scenario
    from .scenario import load_scenario

    scenario = load_scenario(args.scenario, args.override)  # validate before any work
    total = scenario["variants"] * int(round(scenario["sim.duration"] / scenario["sim.dt"]))
    bar, progress = _progress_bar(total, args.quiet)
    try:
        result = run_scenario(scenario, device=args.device, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    m = result.metrics
    print(f"scenario {result.scenario.name}: {result.variant_count} variant(s), mode {result.info['mode']}, "
          f"dt {result.info['dt']:g} s, {result.trajectories['time'][-1]:.3f} s simulated in {result.wall_time:.3f} s")
    print(f"{'':10s}{'tip RMS [mm]':>14s}{'tip max [mm]':>14s}{'joint RMS [deg]':>17s}{'diverged':>10s}")
    for label, sel in (("mean", slice(None)),) + tuple((f"variant {i}", i) for i in range(min(4, result.variant_count))):
        print(f"{label:10s}{1e3 * np.mean(m['tip_rms_error'][sel]):14.2f}{1e3 * np.mean(m['tip_max_error'][sel]):14.2f}"
              f"{np.degrees(np.mean(m['joint_rms_error'][sel])):17.2f}{int(np.sum(m['diverged'][sel])):10d}")
    if m["diverged"].any():
        log.warning("%d variant(s) diverged and were frozen: %s", int(m["diverged"].sum()),
                    np.flatnonzero(m["diverged"])[:20].tolist())
    if args.out:
        out = result.save(args.out)
        print(f"wrote {out / 'summary.json'} and {out / 'trajectories.npz'}")
    return 0


def cmd_export_model(args) -> int:
    from .character import load_character

    from .scenario import parse_override

    params = dict(parse_override(text) for text in args.param)
    character = load_character(args.character, **params)
    if args.format != "mjcf":
        raise UserError(f"--format: expected 'mjcf', got {args.format!r}")
    drum = None
    if args.drum != "none":
        from .drum import load_drum

        drum = load_drum(args.drum)
    text = character.to_mjcf(drum=drum)
    if args.out:
        Path(args.out).write_text(text)
        print(f"wrote {args.out} ({character.dof_count} DOF)")
    else:
        print(text)
    return 0


def cmd_bench(args) -> int:
    from .bench import bench

    for key in ("variants", "steps"):
        if getattr(args, key) < 1:
            raise UserError(f"--{key} must be at least 1, got {getattr(args, key)}")
    if not args.dt > 0:
        raise UserError(f"--dt must be positive, got {args.dt}")
    result = bench(mode=args.mode, variants=args.variants, steps=args.steps, dt=args.dt, device=args.device,
                   against=args.against, threads=args.threads)
    if args.format == "json":
        print(json.dumps(result, indent=2))
        return 0
    print(f"mode {result['mode']}: {result['variants']} variants x {result['steps']} steps at dt {result['dt']:g} s "
          f"on {result['device']} ({result['threads']} thread(s))")
    print(f"  {result['variant_steps_per_s'] / 1e6:.3f} M variant-steps/s ({result['us_per_variant_step']:.3f} us "
          f"per variant-step), startup to first step {result['startup_to_first_step_s']:.2f} s")
    print(f"  state + parameters {result['state_and_parameters_bytes_per_variant']:.0f} B/variant, "
          f"peak RSS {result['peak_rss_mib']:.0f} MiB")
    if "ratio" in result:
        print(f"  mujoco.rollout: {result['mujoco_variant_steps_per_s'] / 1e6:.3f} M variant-steps/s; "
              f"ratio {result['ratio']:.1f}x")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="warp-percussion",
        description="Batched physics simulation of virtual percussionists (NVIDIA Warp): an arm with joint springs "
        "tracks percussion gestures in joint space (ID) or Cartesian space (hybrid IK + ID).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars or Warp messages")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("list", help="list the bundled scenarios")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("schema", help="print the scenario format as a JSON Schema")
    p.add_argument("--out", help="write to this file instead of standard output")
    p.set_defaults(func=cmd_schema)

    p = sub.add_parser("run", help="run a scenario and print a summary", epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", help="bundled scenario name (see `list`) or a TOML file")
    p.add_argument("--out", help="folder for summary.json and trajectories.npz")
    p.add_argument("--device", help="Warp device, e.g. cpu or cuda:0 (default: the scenario's sim.device)")
    p.add_argument("-o", "--override", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key, e.g. -o control.mode=joint (repeatable)")
    p.add_argument("--quiet", action="store_true", help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("export-model", help="write a character as MJCF (for MuJoCo and Pinocchio)")
    p.add_argument("--character", default="adult", help="character preset (default: adult)")
    p.add_argument("--format", default="mjcf", help="output format (mjcf)")
    p.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                   help="character parameter, e.g. --param stature=1.6 (repeatable)")
    p.add_argument("--drum", default="snare", help="drum preset placed in the model, or 'none' (default: snare)")
    p.add_argument("--out", help="output file (default: standard output)")
    p.set_defaults(func=cmd_export_model)

    p = sub.add_parser("bench", help="measure variant-steps per second (optionally against MuJoCo)")
    p.add_argument("--mode", choices=("joint", "hybrid"), default="joint")
    p.add_argument("--variants", type=int, default=512)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--dt", type=float, default=1.0e-3, help="time step [s]")
    p.add_argument("--device", default=None, help="Warp device (default: cpu)")
    p.add_argument("--threads", type=int, default=None, help="CPU threads (default: one per core)")
    p.add_argument("--against", choices=("mujoco",), default=None, help="also time mujoco.rollout in this run")
    p.add_argument("--format", choices=("text", "json"), default="text")
    p.set_defaults(func=cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(levelname)s: %(message)s")
    parser = build_parser()
    args = parser.parse_args(argv)
    quiet = getattr(args, "quiet", False)
    if quiet:
        logging.getLogger().setLevel(logging.WARNING)
    try:
        _setup_warp(quiet)
        return args.func(args)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # an internal error: say so, with the details for a bug report
        log.exception("internal error: %s", exc)
        return 1


if __name__ == "__main__":
    sys.exit(main())
