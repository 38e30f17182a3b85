"""The ``warp-percussion`` command. Exit status: 0 success, 2 bad input, 1 internal error."""

from __future__ import annotations

import argparse
import contextlib
import difflib
import errno
import inspect
import json
import logging
import math
import os
import re
import sys
import warnings
import zipfile
from pathlib import Path

from .. import __version__
from ..bodies.character import load_character
from ..bodies.drum import load_drum
from ..bodies.reference import save_reference
from ..core.enums import CaptureFormat, Mode, SampleFormat
from ..core.errors import UserError
from ..core.files import atomic_folder, write_text
from ..core.memory import (
    audio_estimate,
    check_memory,
    image_estimate,
    memory_limit,
    parse_size,
    stage_estimate,
)
from ..mocap.importer import import_mocap_report
from ..outputs.audiofiles import write_run_audio
from ..outputs.dataset import load_variants, run_sweep
from ..outputs.mjcf import character_to_mjcf
from ..outputs.render import ANIMATION_SUFFIXES, STILL_SUFFIXES, render
from ..outputs.report import (
    SIZE_FACTORS,
    SIZED_REFERENCES,
    compare_modes,
    format_table,
    report_target,
    verdict,
    write_report,
)
from ..outputs.rundir import load_run, select_variants
from ..outputs.usd import USD_SUFFIXES, export_usd
from ..pipeline.run import memory_estimate, run_scenario
from ..pipeline.scenario import bundled_scenarios, json_schema, load_scenario, lookup_field, parse_override
from ..pipeline.sweep import bundled_sweeps, load_sweep, sweep_description
from .bench import STARTUP_COMMAND, bench, bench_memory_estimate, bench_sweep, command_startup
from .live import EXAMPLE as LIVE_EXAMPLE
from .live import add_live_command
from .play import EXAMPLE as PLAY_EXAMPLE
from .play import add_play_command

__all__ = [
    "DEVICE",
    "EPILOG",
    "EXAMPLES",
    "MAX_FPS",
    "MAX_PIXELS",
    "Parser",
    "build_parser",
    "check_device",
    "cmd_audio",
    "cmd_bench",
    "cmd_export_model",
    "cmd_export_usd",
    "cmd_import_mocap",
    "cmd_list",
    "cmd_render",
    "cmd_report",
    "cmd_run",
    "cmd_schema",
    "cmd_sweep",
    "device_name",
    "main",
    "number",
    "user_error_message",
    "user_path",
]

log = logging.getLogger("warp_percussion")

EPILOG = """examples:
  warp-percussion list
  warp-percussion run french-legato --out runs/legato
  warp-percussion run french-legato -o control.mode=joint -o sim.dt=5e-4
  warp-percussion export-model --character adult --format mjcf --out adult.xml
  warp-percussion bench --mode hybrid --variants 512 --steps 2000 --against mujoco
  warp-percussion sweep gains --out data/gains
  warp-percussion export-usd runs/legato --out legato.usda --fps 60
  warp-percussion render runs/legato --out legato.mp4
  warp-percussion report french-legato --out reports/french-legato
"""

EXAMPLES = {
    "play": PLAY_EXAMPLE,
    "live": LIVE_EXAMPLE,
    "list": "  warp-percussion list",
    "schema": "  warp-percussion schema --out scenario.schema.json",
    "run": "  warp-percussion run french-legato --out runs/legato\n"
           "  warp-percussion run french-legato -o control.mode=joint -o sim.dt=5e-4 --seed 3\n"
           "  warp-percussion run my-scenario.toml --device cuda:0 --quiet",
    "export-model": "  warp-percussion export-model --character adult --format mjcf --out adult.xml\n"
                    "  warp-percussion export-model --param stature=1.6 --drum none",
    "import-mocap": "  warp-percussion import-mocap take.c3d --tip STICK_TIP --butt STICK_BUTT --out take.npz\n"
                    "  warp-percussion import-mocap take.csv --units mm --rate 250 --tip RT --tip LT --butt RB --butt LB \\\n"
                    "      --tip-offset 0.01 --drum tom --out rudiment.npz\n"
                    "  warp-percussion import-mocap take.bvh --units cm --tip stick:end --butt stick --shoulder 0,-0.2,1.4 \\\n"
                    "      --out take.npz\n"
                    "  warp-percussion import-mocap motive.csv --tip Stick --tip-offset 0,0,0.2 --shoulder-marker Shoulder \\\n"
                    "      --out take.npz     # a Motive or Vicon export says its rate, units and axes",
    "export-usd": "  warp-percussion export-usd runs/legato --out legato.usda            # every variant, 60 fps\n"
                  "  warp-percussion export-usd runs/legato --out legato.usdc --variants 0,3,5-9 --fps 24 --skeleton\n"
                  "  warp-percussion export-usd runs/legato --out take.usd --variants first:8 --layout per-variant",
    "render": "  warp-percussion render runs/legato --out frame.png --time 0.25\n"
              "  warp-percussion render runs/legato --out grid.png --variants first:4\n"
              "  warp-percussion render runs/legato --out legato.mp4 --fps 30      # or .gif\n"
              "  warp-percussion render runs/legato                                # a window (needs a display)",
    "audio": "  warp-percussion audio runs/legato --out runs/legato/audio          # one WAV per variant + audio.json\n"
             "  warp-percussion audio runs/legato --out a --variants 0,3 --rate 44100 --modes 16\n"
             "  warp-percussion audio runs/b --out b --gain 123.4     # the gain of a's audio.json: comparable loudness",
    "report": "  warp-percussion report french-legato --out reports/french-legato   # the paper's comparison\n"
              "  warp-percussion report runs/legato --out reports/legato     # reuse a run, simulate the other mode\n"
              "  warp-percussion report french-legato -o control.ks=300 --no-sizes",
    "bench": "  warp-percussion bench --mode hybrid --variants 512 --steps 2000 --against mujoco\n"
             "  warp-percussion bench --device cuda:0 --variants 65536 --format json\n"
             "  warp-percussion bench --sweep strikes --variants 512      # a sweep end to end, stage by stage",
    "sweep": "  warp-percussion sweep gains --out data/gains          # a bundled sweep (see `list`)\n"
             "  warp-percussion sweep my-sweep.toml --out data/a --seed 7 --batch-size 512\n"
             "  warp-percussion sweep my-sweep.toml --out data/a --resume     # finish an interrupted run\n"
             "  warp-percussion sweep my-sweep.toml --out data/a --executor ray --address 10.0.0.1:6379\n"
             "then, in Python:  table = warp_percussion.load_dataset(\"data/a\")",
}


def _setup_warp(quiet: bool) -> None:
    """Warp without its start-up banner and per-module load lines; with ``quiet`` also without the
    warnings its native library prints while starting (e.g. that no CUDA driver was found)."""
    import warp as wp

    wp.config.quiet = True  # no start-up banner
    wp.config.log_level = wp.LOG_ERROR if quiet else wp.LOG_WARNING  # no per-module load lines
    if quiet:
        with _native_stderr_silenced():
            wp.init()


@contextlib.contextmanager
def _native_stderr_silenced():
    """Send file descriptor 2 (what C libraries print to) to the null device for the block."""
    sys.stderr.flush()
    saved = os.dup(2)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(null)
        os.close(saved)


class _PipeGuard:
    """A text stream (``sys.stdout``, ``sys.stderr``) whose reader may go away (``... | head -1``): from
    the first write that finds the pipe closed on, its file descriptor points at the null device, so
    the command carries on and writes its results; nothing it prints can cost them."""

    def __init__(self, stream):
        self._stream = stream

    def _closed(self) -> None:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, self._stream.fileno())  # also what is still buffered goes there, and at exit
        os.close(null)

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._closed()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._closed()
            self._stream.flush()

    def __getattr__(self, name):
        return getattr(self._stream, name)


@contextlib.contextmanager
def _closed_pipes_ignored():
    """``sys.stdout`` and ``sys.stderr`` behind a :class:`_PipeGuard` for the block (SIGPIPE is
    ignored in Python: a closed pipe is a BrokenPipeError on write)."""
    saved = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _PipeGuard(sys.stdout), _PipeGuard(sys.stderr)
    try:
        yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        sys.stdout, sys.stderr = saved


class _LineFormatter(logging.Formatter):
    """``warning: message`` — the level in lower case, one line, as ``error:`` lines are."""

    def format(self, record: logging.LogRecord) -> str:
        return f"{record.levelname.lower()}: {super().format(record)}"


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Python warnings as one ``warning:`` line: our warnings' messages name the file they are
    about; another package's also say where they come from. No source line."""
    text = str(message)
    if not category.__module__.startswith("warp_percussion"):
        text += f" ({category.__name__} in {os.path.basename(filename)}:{lineno})"
    print(f"warning: {text}", file=sys.stderr)


def _version() -> str:
    from importlib import metadata

    try:
        warp_version = metadata.version("warp-lang")
    except metadata.PackageNotFoundError:
        warp_version = "not installed"
    return (f"warp-percussion {__version__} (warp {warp_version}, Python "
            f"{sys.version_info.major}.{sys.version_info.minor}.{sys.version_info.micro})")


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (and exit status 2), like every other bad input."""

    def error(self, message: str):
        self.exit(2, f"error: {message} (see {self.prog} --help)\n")


def number(kind: type = float, *, gt: float | None = None, ge: float | None = None, le: float | None = None,
           key: str | None = None, none: str | None = None):
    """An ``argparse`` type: a finite ``kind`` within bounds; ``key`` takes the bounds of that
    scenario key (the option and the scenario share one range); ``none`` is a word meaning None."""
    if key is not None:
        spec, _ = lookup_field(key)
        gt, ge, le = spec.gt, spec.ge, spec.le

    def parse(text: str):
        if none is not None and text == none:
            return None
        try:
            value = kind(text)
        except ValueError:
            value = None
        bounds = " and ".join(b for b in (f"> {gt:g}" if gt is not None else "", f">= {ge:g}" if ge is not None else "",
                                      f"<= {le:g}" if le is not None else "") if b)
        expected = ("an integer" if kind is int else "a finite number") + (f" {bounds}" if bounds else "") + (
            f" (as the scenario's {key})" if key else "") + (f" or {none!r}" if none else "")
        if value is None or (kind is float and not math.isfinite(value)) or (gt is not None and not value > gt) or (
                ge is not None and not value >= ge) or (le is not None and not value <= le):
            raise argparse.ArgumentTypeError(f"expected {expected}, found {text!r}")
        return value

    parse.__name__ = "integer" if kind is int else "number"
    return parse


DEVICE = re.compile(r"^(cpu|cuda(:\d+)?)$")


def device_name(text: str) -> str:
    """An ``argparse`` type: ``cpu``, ``cuda`` or ``cuda:N`` (whether it exists is checked by :func:`check_device`)."""
    if not DEVICE.match(text):
        raise argparse.ArgumentTypeError(f"expected cpu, cuda or cuda:N, found {text!r}")
    return text


def check_device(name: str, where: str) -> str:
    """``name`` is a Warp device this machine has; ``where`` names the option or key in the error."""
    import warp as wp

    if not DEVICE.match(str(name)):
        raise UserError(f"{where}: expected cpu, cuda or cuda:N, found {name!r}")
    if name.startswith("cuda"):
        count = wp.get_cuda_device_count()
        index = int(name.partition(":")[2] or 0)
        if index >= count:
            raise UserError(f"{where}: {name!r} does not exist: this machine has "
                            + (f"{count} CUDA device(s) (cuda:0-{count - 1})" if count else "no CUDA device; use cpu"))
    return name


def cmd_list(args) -> int:

    print("scenarios (warp-percussion run NAME):")
    for name, path in sorted(bundled_scenarios().items()):
        print(f"  {name:24s} {load_scenario(path).data['description']}")
    print("sweeps (warp-percussion sweep NAME --out DIR):")
    for name, path in sorted(bundled_sweeps().items()):
        print(f"  {name:24s} {sweep_description(path)}")
    return 0


def cmd_schema(args) -> int:

    text = json.dumps(json_schema(), indent=2)
    if args.out:
        write_text(args.out, text + "\n")
    else:
        print(text)
    return 0


def _announce_kernels(quiet: bool) -> None:
    if not quiet:
        log.info("preparing kernels (compiled on first use, then loaded from Warp's cache)")


def cmd_run(args) -> int:

    overrides = list(args.override) + ([("seed", args.seed)] if args.seed is not None else [])
    scenario = load_scenario(args.scenario, overrides=overrides)  # validate before any work
    _check_output_files(scenario)
    device = check_device(args.device, "--device") if args.device else check_device(
        scenario.sim.device, f"{scenario.source}: 'sim.device'")
    check_memory(memory_estimate(scenario), memory_limit(args.max_memory), f"run {scenario.name}")
    with atomic_folder(args.out, marker="summary.json", what="run") if args.out else contextlib.nullcontext() as tmp:
        _announce_kernels(args.quiet)
        result = run_scenario(scenario, device=device, progress=not args.quiet)
        if tmp is not None:
            written = _write_run_folder(result, tmp)
    _print_run_summary(result)  # outputs first: what is printed cannot cost them
    if args.out:
        print(f"wrote {args.out}/: " + ", ".join(written))
    return 0


def _print_run_summary(result) -> None:
    """The tracking table of a run, its strikes and any diverged variants."""
    import numpy as np

    m = result.metrics
    print(f"scenario {result.scenario.name}: {result.variant_count} variant(s), mode {result.info['mode']}, "
          f"dt {result.info['dt']:g} s, {result.trajectories['time'][-1]:.3f} s simulated in {result.wall_time:.3f} s")
    print(f"{'':10s}{'tip RMS [mm]':>14s}{'tip max [mm]':>14s}{'joint RMS [deg]':>17s}{'diverged':>10s}")
    for label, sel in (("mean", slice(None)),) + tuple((f"variant {i}", i) for i in range(min(4, result.variant_count))):
        print(f"{label:10s}{1e3 * np.mean(m['tip_rms_error'][sel]):14.2f}{1e3 * np.mean(m['tip_max_error'][sel]):14.2f}"
              f"{np.degrees(np.mean(m['joint_rms_error'][sel])):17.2f}{int(np.sum(m['diverged'][sel])):10d}")
    _print_strike_summary(result)
    if m["diverged"].any():
        log.warning("%d variant(s) diverged and were frozen: %s", int(m["diverged"].sum()),
                    np.flatnonzero(m["diverged"])[:20].tolist())


def _write_run_folder(result, out: Path) -> list[str]:
    """Save ``result`` and the ``[outputs]`` it asks for into ``out``; returns what was written."""
    result.save(out)
    written = ["summary.json", "trajectories.npz", "strikes.parquet", "strike_forces.npy"]
    if result.scenario.outputs.audio:
        sound = write_run_audio(result, out / "audio")
        written.append(f"audio/ ({len(sound['variants'])} WAV file(s) at {sound['sample_rate']} Hz, "
                       f"gain {sound['gain']:.6g}, audio.json)")
    if result.scenario.outputs.usd:
        stage = export_usd(result, out / result.scenario.outputs.usd)
        written.append(f"{result.scenario['outputs.usd']} ({len(stage.variants)} variant(s), "
                       f"{stage.frame_count} time codes)")
    if result.scenario.outputs.render:
        render(result, out / result.scenario.outputs.render)
        written.append(result.scenario.outputs.render)
    return written


def _check_output_files(scenario) -> None:
    """The ``[outputs]`` file names have suffixes their writers know (checked before the run)."""

    for key, suffixes in (("outputs.usd", USD_SUFFIXES), ("outputs.render", STILL_SUFFIXES + ANIMATION_SUFFIXES)):
        name = scenario[key]
        if name and Path(name).suffix.lower() not in suffixes:
            raise UserError(f"{scenario.source}: {key!r}: expected a file name ending in {', '.join(suffixes)}, "
                            f"found {name!r}")


def _print_strike_summary(result) -> None:
    """Strikes found against intended, their timing/position errors and contact figures."""
    import numpy as np

    m, table = result.metrics, result.strikes
    intended = int(sum(result.references[k].strikes.count for k in result.reference_index))
    matched = table[table["intended"] >= 0]
    print(f"strikes: {len(table)} detected, {intended} intended, {len(matched)} matched, "
          f"{int(m['missed_strikes'].sum())} missed, {int(m['extra_strikes'].sum())} extra"
          + (f", {int(m['strike_overflow'].sum())} lost to full buffers (raise sim.strike_capacity)"
             if m["strike_overflow"].any() else ""))
    if len(table):
        surfaces = ", ".join(f"{n} {k}" for k, n in table["surface"].value_counts().sort_index().items())
        print(f"  impact speed {table['velocity'].mean():.2f} m/s (max {table['velocity'].max():.2f}), "
              f"contact {1e3 * table['duration'].mean():.2f} ms, peak force {table['peak_force'].mean():.1f} N; "
              f"{surfaces}")
    if len(matched):
        print(f"  timing error RMS {1e3 * np.sqrt(np.mean(matched['time_error'] ** 2)):.2f} ms, "
              f"position error RMS {1e3 * np.sqrt(np.mean(matched['position_error'] ** 2)):.2f} mm")
        ratio = matched["velocity_ratio"].dropna()
        if len(ratio):
            within = int((np.abs(ratio - 1.0) <= 0.2).sum())
            print(f"  impact speed / intended speed {ratio.mean():.2f} (range {ratio.min():.2f}-{ratio.max():.2f}), "
                  f"{within} of {len(ratio)} within 20 %"
                  + (f", after {max(result.info['rehearsal']['rehearsals'])} rehearsal(s)" if "rehearsal" in result.info
                     else ""))


def _numbers(text: str, count: int, what: str) -> list[float]:
    """``"x,y,z"`` -> floats, or a UserError naming the option."""
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        values = []
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise UserError(f"{what}: expected {count} comma-separated finite numbers, got {text!r}")
    return values


def cmd_import_mocap(args) -> int:
    options = dict(parse_override(text) for text in args.option)
    known = [name for name, p in inspect.signature(import_mocap_report).parameters.items()
             if p.kind == p.KEYWORD_ONLY and name not in ("character", "drum")]
    for key in options:
        if key not in known:
            hint = difflib.get_close_matches(key, known, n=1)
            raise UserError(f"--option {key}=...: unknown import option" + (f" (did you mean {hint[0]!r}?)" if hint
                            else "") + f"; expected one of: {', '.join(known)}")
    if args.columns:
        options["columns"] = {}
        for text in args.columns:
            track, _, names = text.partition("=")
            if not names:
                raise UserError(f"--columns: expected TRACK=COL1,COL2,COL3, got {text!r}")
            options["columns"][track] = tuple(names.split(","))
    for key in ("format", "units", "up_axis", "rate", "time_column", "max_gap", "scale"):
        if getattr(args, key) is not None:
            options[key] = getattr(args, key)
    if args.tip_offset is not None:
        options["tip_offset"] = (_numbers(args.tip_offset, 1, "--tip-offset")[0] if "," not in args.tip_offset
                                 else _numbers(args.tip_offset, 3, "--tip-offset"))
    if args.cutoff is not None:
        options["cutoff"] = args.cutoff
    for key, count in (("head_normal", 3), ("head_center", 3), ("target", 2)):
        if getattr(args, key) is not None:
            options[key] = _numbers(getattr(args, key), count, "--" + key.replace("_", "-"))
    if options.get("head_normal") is not None and not any(options["head_normal"]):
        raise UserError(f"--head-normal: expected a non-zero direction X,Y,Z, got {args.head_normal!r}")
    if args.shoulder:
        options["shoulder"] = [_numbers(text, 3, "--shoulder") for text in args.shoulder]
    hands = len(args.tip)
    params = dict(parse_override(text) for text in args.param)
    character = load_character(args.character or ("adult" if hands == 1 else "adult_two_hands"), **params)
    reference, report = import_mocap_report(
        args.file, tip=args.tip if hands > 1 else args.tip[0], butt=(args.butt or None) if hands > 1 else
        (args.butt[0] if args.butt else None), shoulder_marker=(args.shoulder_marker or None) if hands > 1 else
        (args.shoulder_marker[0] if args.shoulder_marker else None), handedness=args.handedness,
        character=character, drum=load_drum(args.drum), **options,
    )
    written = save_reference(reference, args.out)  # outputs first: what is printed cannot cost them
    print(f"{args.file}: {reference.frame_count} frames at {reference.rate:g} Hz ({reference.duration:.3f} s), "
          f"{reference.hand_count} hand(s), retargeted to {character.name!r}; joint angles miss the tip path by "
          f"at most {1e3 * reference.meta['ik_tip_error_max']:.2f} mm")
    print(report.describe())
    print(f"wrote {written}")
    return 0


def cmd_report(args) -> int:

    scenario, given = report_target(args.target, overrides=args.override)
    sizes = () if args.no_sizes or scenario.reference.kind not in SIZED_REFERENCES else SIZE_FACTORS
    device = check_device(args.device, "--device") if args.device else None
    check_memory(memory_estimate(scenario, variants=max(scenario.variants, len(sizes))),
                 memory_limit(args.max_memory), f"report {scenario.name}")  # one run at a time
    with atomic_folder(args.out, marker="comparison.json", what="report") if args.out else \
            contextlib.nullcontext() as tmp:
        _announce_kernels(args.quiet)
        comparison = compare_modes(scenario, size_factors=sizes, given=given, device=device,
                                   progress=not args.quiet)
        if tmp is not None:
            paths = write_report(comparison, tmp)
    print(f"scenario {scenario.name}: joint (ID) vs hybrid (IK + ID), same springs")  # outputs first
    print(format_table(comparison.table))
    print(verdict(comparison.table))
    if args.out:
        print(f"wrote {len(paths)} files to {args.out}/: " + ", ".join(p.name for p in paths))
    return 0


def cmd_export_model(args) -> int:


    params = dict(parse_override(text) for text in args.param)
    character = load_character(args.character, **params)
    if args.format != "mjcf":
        raise UserError(f"--format: expected 'mjcf', got {args.format!r}")
    drum = None
    if args.drum != "none":

        drum = load_drum(args.drum)
    text = character_to_mjcf(character, drum=drum)
    if args.out:
        write_text(args.out, text)
        print(f"wrote {args.out} ({character.dof_count} DOF)")
    else:
        print(text)
    return 0


def cmd_bench(args) -> int:

    device = check_device(args.device or "cpu", "--device")
    if args.sweep:
        return _print_sweep_bench(bench_sweep(args.sweep, variants=args.variants, device=device, repeat=args.repeat),
                                  args.format)
    variants = args.variants or 512
    check_memory(bench_memory_estimate(variants, args.steps, args.dt), memory_limit(args.max_memory), "bench")
    result = bench(mode=args.mode, variants=variants, steps=args.steps, dt=args.dt, device=device,
                   against=args.against, threads=args.threads, repeat=args.repeat)
    if args.startup:
        result["command_startup_s"] = command_startup(device)
    if args.format == "json":
        print(json.dumps(result, indent=2))
        return 0
    print(f"mode {result['mode']}: {result['variants']} variants x {result['steps']} steps at dt {result['dt']:g} s "
          f"on {result['device']} ({result['threads']} thread(s), best of {result['repeat']})")
    print(f"  {result['variant_steps_per_s'] / 1e6:.3f} M variant-steps/s ({result['us_per_variant_step']:.3f} us "
          f"per variant-step), startup to first step {result['startup_to_first_step_s']:.2f} s")
    if args.startup:
        print(f"  whole command `warp-percussion {' '.join(STARTUP_COMMAND)}`, warm: {result['command_startup_s']:.2f} s")
    print(f"  state + parameters {result['state_and_parameters_bytes_per_variant']:.0f} B/variant, "
          f"peak RSS {result['peak_rss_mib']:.0f} MiB")
    if "ratio" in result:
        print(f"  mujoco.rollout: {result['mujoco_variant_steps_per_s'] / 1e6:.3f} M variant-steps/s; "
              f"ratio {result['ratio']:.1f}x")
    return 0


def _print_sweep_bench(result: dict, format: str) -> int:
    if format == "json":
        print(json.dumps(result, indent=2))
        return 0
    split = ", ".join(f"{name} {seconds:.2f} s" for name, seconds in result["stage_seconds"].items())
    print(f"sweep {result['sweep']}: {result['variants']} variants in {result['shards']} shard(s), "
          f"{result['steps']} steps each, on {result['device']} (best of {result['repeat']})")
    print(f"  end to end {result['pipeline_seconds']:.2f} s, {result['variants_per_s']:.0f} variants/s ({split})")
    print(f"  kernel alone, same variant-steps: {result['kernel_seconds']:.2f} s; pipeline efficiency "
          f"{result['pipeline_efficiency']:.3f} (kernel / end to end)")
    cpu = ", ".join(f"{name} {seconds:.2f} s" for name, seconds in result["stage_cpu_seconds"].items())
    print(f"  CPU time, every thread: end to end {result['pipeline_cpu_seconds']:.2f} s ({cpu}), kernel alone "
          f"{result['kernel_cpu_seconds']:.2f} s")
    print(f"  peak RSS {result['peak_rss_mib']:.0f} MiB; load average {result['load_average']:.1f} (other work "
          "on the cores)")
    return 0


def cmd_sweep(args) -> int:
    import numpy as np


    sweep = load_sweep(args.sweep, seed=args.seed)  # validate before any work
    if args.device or args.executor == "local":
        check_device(args.device or sweep.base.sim.device,
                     "--device" if args.device else f"{sweep.base.source}: 'sim.device'")
    if not args.quiet:
        log.info("sweep %s: %d variants (%s); kernels compile on first use, then load from Warp's cache",
                 sweep.source, sweep.variant_count, sweep.method)
    summary = run_sweep(sweep, args.out, batch_size=args.batch_size, resume=args.resume, executor=args.executor,
                        address=args.address, device=args.device, progress=not args.quiet,
                        memory_limit=memory_limit(args.max_memory))
    ran = summary["variant_count"] * summary["shards_run"] / max(summary["shard_count"], 1)
    print(f"sweep {Path(sweep.source).stem} ({sweep.method}, seed {sweep.seed}): {summary['variant_count']} variants "
          f"in {summary['shard_count']} shard(s) of {summary['batch_size']} -> {summary['out_dir']}")
    repaired = f", {summary['shards_repaired']} damaged and run again" if summary["shards_repaired"] else ""
    print(f"  ran {summary['shards_run']} shard(s) ({summary['shards_skipped']} already done{repaired}) in "
          f"{summary['wall_time_s']:.1f} s, {ran / max(summary['wall_time_s'], 1e-9):.1f} variants/s, "
          f"{summary['strike_count']} strike(s), executor {args.executor}")
    columns = ["tip_rms_error", "joint_rms_error", "diverged", "strike_count"]
    table = load_variants(args.out, columns=columns)
    print(f"  mean over variants: tip RMS {1e3 * table['tip_rms_error'].mean():.2f} mm, joint RMS "
          f"{np.degrees(table['joint_rms_error'].mean()):.2f} deg, {table['strike_count'].mean():.2f} strike(s); "
          f"{int(table['diverged'].sum())} diverged")
    print(f"  load it: warp_percussion.load_dataset({summary['out_dir']!r})")
    return 0


def cmd_export_usd(args) -> int:

    result = load_run(args.run_dir)
    chosen = select_variants(args.variants, result.variant_count)
    duration = float(result.trajectories["time"][-1])
    frames = duration * (args.fps or result.info.get("record_rate", 250.0)) + 1
    check_memory(stage_estimate(len(chosen), frames, result.characters[0].dof_count, result.characters[0].hand_count,
                                "--variants, --fps"), memory_limit(args.max_memory), "export-usd")
    written = export_usd(result, args.out, variants=chosen, fps=args.fps, layout=args.layout, skeleton=args.skeleton)
    strikes = int(result.strikes["variant"].isin(chosen).sum())
    print(f"{args.run_dir}: {len(chosen)} of {result.variant_count} variant(s), {written.frame_count} time codes at "
          f"{written.fps:g} fps ({(written.frame_count - 1) / written.fps:.3f} s), {strikes} strike marker(s)"
          + (", skeleton" if args.skeleton else ""))
    for path in written.paths[:4]:
        print(f"wrote {path}")
    if len(written.paths) > 4:
        print(f"... and {len(written.paths) - 4} more")
    return 0


def cmd_render(args) -> int:

    result = load_run(args.run_dir)
    views = len(select_variants(args.variants or "0", result.variant_count))
    animated = args.out is not None and Path(args.out).suffix.lower() in ANIMATION_SUFFIXES
    frames = float(result.trajectories["time"][-1]) * (args.fps or 30.0) if animated else 1.0
    check_memory(image_estimate(args.width, args.height, views, frames, "--width, --height, --variants"),
                 memory_limit(args.max_memory), "render")
    out = render(result, args.out, variants=args.variants, time=args.time, fps=args.fps,
                 size=(args.width, args.height))
    if out is not None:
        print(f"wrote {out} ({args.variants or 'variant 0'} of {result.variant_count} variant(s))")
    return 0


def cmd_audio(args) -> int:

    result = load_run(args.run_dir)
    chosen = select_variants(args.variants, result.variant_count)
    seconds = float(result.trajectories["time"][-1]) + (result.scenario.audio.tail if args.tail is None else args.tail)
    estimate = audio_estimate(len(chosen), seconds, args.rate or result.scenario.audio.sample_rate,
                              args.modes or 200, "--variants, --rate, --tail")
    check_memory(estimate, memory_limit(args.max_memory), "audio")
    with atomic_folder(args.out, marker="audio.json", what="audio") as tmp:
        sound = write_run_audio(result, tmp, variants=chosen, sample_rate=args.rate, modes=args.modes,
                                gain=args.gain, tail=args.tail, sample_format=args.format)
    strikes = sum(entry["strike_count"] for entry in sound["variants"])
    print(f"{args.run_dir}: {len(chosen)} of {result.variant_count} variant(s), {strikes} head strike(s), "
          f"{sound['sample_count'] / sound['sample_rate']:.3f} s at {sound['sample_rate']} Hz")
    print(f"wrote {args.out}/: {len(chosen)} WAV file(s) and audio.json; batch gain {sound['gain']:.6g}, "
          f"peak {sound['peak']:.3f} of full scale")
    return 0


MAX_FPS = 1000.0
"""Most frames (time codes) per second of a render or a stage."""
MAX_PIXELS = 16384
"""Largest width or height of a rendered view [px] (the common limit of OpenGL framebuffers)."""


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="warp-percussion",
        description="Batched physics simulation of virtual percussionists (NVIDIA Warp): an arm with joint springs "
        "tracks percussion gestures in joint space (ID) or Cartesian space (hybrid IK + ID).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--quiet", action="store_true",
                        help="no progress bars, logs, or Warp or Ray messages; only results, warnings and errors")
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--quiet", action="store_true", default=argparse.SUPPRESS,
                        help="no progress bars, logs, or Warp or Ray messages; only results, warnings and errors")
    common.add_argument("--max-memory", dest="max_memory", type=parse_size, metavar="SIZE",
                        help="refuse work estimated to need more memory than this, e.g. 8G (default: "
                        "half the available memory)")

    def add_run_folder(p, variants_default: str) -> None:
        """The RUN_DIR argument and its --variants selection, shared by the commands that read a run folder."""
        p.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by `run --out`")
        p.add_argument("--variants", metavar="SEL", help=f"e.g. 0,3,5-9 or first:8 (default: {variants_default})")

    def add_command(name: str, help: str):
        return sub.add_parser(name, help=help, description=help, parents=[common],
                              epilog="examples:\n" + EXAMPLES[name], formatter_class=argparse.RawDescriptionHelpFormatter)

    add_play_command(add_command, number, device_name)
    add_live_command(add_command, number, device_name)

    p = add_command("list", "list the bundled scenarios and sweeps")
    p.set_defaults(func=cmd_list)

    p = add_command("schema", "print the scenario format as a JSON Schema")
    p.add_argument("--out", help="write to this file instead of standard output")
    p.set_defaults(func=cmd_schema)

    p = add_command("run", "run a scenario and print a summary")
    p.add_argument("scenario", help="bundled scenario name (see `list`) or a TOML file")
    p.add_argument("--out", help="folder for summary.json and trajectories.npz; an earlier run folder there is "
                   "replaced whole, any other non-empty folder refused")
    p.add_argument("--device", type=device_name,
                   help="Warp device, e.g. cpu or cuda:0 (default: the scenario's sim.device)")
    p.add_argument("-o", "--override", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key, e.g. -o control.mode=joint (repeatable)")
    p.add_argument("--seed", type=number(int, key="seed"),
                   help="the scenario's seed (same scenario + seed -> same numbers)")
    p.set_defaults(func=cmd_run)

    p = add_command("sweep", "run a sweep's variants in batches and write a strike dataset")
    p.add_argument("sweep", metavar="FILE", help="bundled sweep name (see `list`) or a sweep TOML file")
    p.add_argument("--out", required=True, help="dataset folder (new or empty; with --resume, the interrupted one)")
    p.add_argument("--resume", action="store_true", help="finish the missing shards of an interrupted run")
    p.add_argument("--executor", choices=("local", "ray"), default="local",
                   help="local: this process; ray: one task per shard on a Ray cluster (default: local)")
    p.add_argument("--address", help="Ray cluster address (default: RAY_ADDRESS, else a new local instance)")
    p.add_argument("--batch-size", type=number(int, ge=1),
                   help="variants per shard (default: the sweep's, else sized to the device)")
    p.add_argument("--device", type=device_name, help="Warp device, e.g. cpu or cuda:0 (default: the scenario's sim.device; Ray "
                   "workers use their GPU when they have one)")
    p.add_argument("--seed", type=number(int, ge=0), help="the sweep's seed (default: sweep.seed of the file)")
    p.set_defaults(func=cmd_sweep)

    p = add_command("import-mocap", "import a motion capture (C3D, CSV, BVH) as a reference, aligned to the "
                    "character and drum, and print what was estimated and the strikes found")
    p.add_argument("file", metavar="FILE", help="the capture (.c3d, .csv or .bvh)")
    p.add_argument("--out", required=True, help="the reference to write (.npz; use with reference.kind = \"file\")")
    p.add_argument("--tip", action="append", required=True, metavar="NAME",
                   help="stick-tip marker, rigid body or BVH point (repeat per hand: right first)")
    p.add_argument("--butt", action="append", default=[], metavar="NAME", help="stick-butt marker (per hand)")
    p.add_argument("--shoulder-marker", action="append", default=[], metavar="NAME", help="shoulder marker (per hand)")
    p.add_argument("--tip-offset", metavar="D|X,Y,Z",
                   help="tracked point to tip centre [m]: along the stick, or a vector X,Y,Z (for a rigid body, in "
                   "its own frame as the file defines it: Motive's is y up, like its world)")
    p.add_argument("--format", choices=CaptureFormat.values(), help="default: from the suffix")
    p.add_argument("--units", choices=("m", "cm", "mm", "in"), help="length units (required for plain CSV and BVH; C3D "
                   "files and Motive or Vicon exports say theirs)")
    p.add_argument("--up-axis", dest="up_axis", choices=("z", "y"), help="the file's up axis (default z; BVH and Motive y)")
    p.add_argument("--handedness", choices=("right", "left"), default="right")
    p.add_argument("--rate", type=number(key="mocap.rate"), help="capture rate [Hz] where the file has none")
    p.add_argument("--columns", action="append", default=[], metavar="TRACK=C1,C2,C3",
                   help="CSV columns of a track (default <name>_x, <name>_y, <name>_z)")
    p.add_argument("--time-column", dest="time_column", help="CSV column of frame times [s]")
    p.add_argument("--max-gap", dest="max_gap", type=number(int, key="mocap.max_gap"), help="longest gap interpolated [frames] (default 10)")
    p.add_argument("--cutoff", type=number(key="mocap.cutoff", none="none"), help="impact-preserving filter cutoff [Hz], or 'none' (default 12)")
    p.add_argument("--character", help="character preset (default: adult, or adult_two_hands for two tips)")
    p.add_argument("--param", action="append", default=[], metavar="KEY=VALUE", help="character parameter")
    p.add_argument("--drum", default="snare", help="drum preset (default: snare)")
    p.add_argument("--head-normal", dest="head_normal", metavar="X,Y,Z", help="captured head normal (default: estimated)")
    p.add_argument("--head-center", dest="head_center", metavar="X,Y,Z", help="captured head centre [m]")
    p.add_argument("--shoulder", action="append", metavar="X,Y,Z", help="captured shoulder [m] (per hand)")
    p.add_argument("--scale", type=number(key="mocap.scale"), help="size ratio simulated / captured (default: ratio of reach)")
    p.add_argument("--target", metavar="X,Y", help="head coordinates [m] where the played spot lands (default 0,0)")
    p.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="any other import_mocap option, e.g. --option min_speed=0.5 (repeatable)")
    p.set_defaults(func=cmd_import_mocap)

    p = add_command("export-model", "write a character as MJCF (for MuJoCo and Pinocchio)")
    p.add_argument("--character", default="adult", help="character preset (default: adult)")
    p.add_argument("--format", default="mjcf", help="output format (mjcf)")
    p.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                   help="character parameter, e.g. --param stature=1.6 (repeatable)")
    p.add_argument("--drum", default="snare", help="drum preset placed in the model, or 'none' (default: snare)")
    p.add_argument("--out", help="output file (default: standard output)")
    p.set_defaults(func=cmd_export_model)

    p = add_command("report", "the paper's comparison: joint vs hybrid tracking (and a smaller/larger character), "
                    "figures and a table")
    p.add_argument("target", metavar="RUN_DIR|SCENARIO", help="a run folder (its run reused) or a scenario")
    p.add_argument("--out", help="folder for the figures and comparison.csv/json")
    p.add_argument("--device", type=device_name, help="Warp device, e.g. cpu or cuda:0")
    p.add_argument("-o", "--override", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (scenarios only; repeatable)")
    p.add_argument("--no-sizes", action="store_true", help="skip the smaller/larger character case")
    p.set_defaults(func=cmd_report)

    p = add_command("export-usd", "write a run folder as a time-sampled USD stage (arm, stick, drum, strikes)")
    add_run_folder(p, variants_default="all")
    p.add_argument("--out", required=True, help="the stage: .usda (text), .usdc or .usd (binary)")
    p.add_argument("--fps", type=number(gt=0, le=MAX_FPS), default=60.0,
                   help=f"time codes = frames per second, at most {MAX_FPS:g}; the recording is resampled "
                        "(default 60; give a DCC scene, e.g. Blender's, the same frame rate for real-time playback)")
    p.add_argument("--layout", choices=("grid", "per-variant"), default="grid",
                   help="grid: all variants side by side in one stage; per-variant: one stage each")
    p.add_argument("--skeleton", action="store_true", help="also write a UsdSkel skeleton and its animation")
    p.set_defaults(func=cmd_export_usd)

    p = add_command("audio", "render the sound of a run folder's strikes (modal drum head): one WAV per variant")
    add_run_folder(p, variants_default="all")
    p.add_argument("--out", required=True, help="folder for variant-NNNNN.wav and audio.json")
    p.add_argument("--rate", type=number(int, key="audio.sample_rate"),
                   help="audio rate [Hz] (default: the scenario's audio.sample_rate, 48000)")
    p.add_argument("--modes", type=number(int, key="drum.modes"),
                   help="membrane modes (default: the scenario's drum.modes or the preset's)")
    p.add_argument("--gain", type=number(gt=0), help="fixed gain instead of the batch's own (e.g. another run's, from its "
                   "audio.json), refused if it would clip")
    p.add_argument("--tail", type=number(key="audio.tail"),
                   help="seconds rendered after the run's end (default: audio.tail)")
    p.add_argument("--format", choices=SampleFormat.values(), default="int16", help="WAV sample format")
    p.set_defaults(func=cmd_audio)

    p = add_command("render", "render a run folder with pyvista: a frame (.png, .jpg, .bmp, .tif) or an animation (.mp4, .gif)")
    add_run_folder(p, variants_default="0; several are drawn side by side")
    p.add_argument("--out", help="the image or animation (default: an interactive window)")
    p.add_argument("--time", type=number(ge=0), help="time of a frame [s] (default: the first strike, else 0)")
    p.add_argument("--fps", type=number(gt=0, le=MAX_FPS), help="frames per second of an animation (default 30)")
    p.add_argument("--width", type=number(int, ge=16, le=MAX_PIXELS), default=960,
                   help="width of each view [px] (default 960)")
    p.add_argument("--height", type=number(int, ge=16, le=MAX_PIXELS), default=720,
                   help="height of each view [px] (default 720)")
    p.set_defaults(func=cmd_render)

    p = add_command("bench", "measure variant-steps per second (optionally against MuJoCo), or a sweep end to end")
    p.add_argument("--mode", choices=Mode.values(), default="joint")
    p.add_argument("--variants", type=number(int, key="variants"), default=None,
                   help="variants (default 512; with --sweep: the sweep's own count, or this many samples)")
    p.add_argument("--sweep", metavar="FILE_OR_NAME", default=None,
                   help="run this sweep end to end into a temporary dataset: variants/s, the time of each stage "
                        "(references, model, simulation, results, writing) and the kernel alone for the same "
                        "variant-steps")
    p.add_argument("--steps", type=number(int, ge=1), default=2000)
    p.add_argument("--dt", type=number(key="sim.dt"), default=1.0e-3, help="time step [s]")
    p.add_argument("--device", type=device_name, default=None, help="Warp device (default: cpu)")
    p.add_argument("--threads", type=number(int, key="sim.threads"), default=None,
                   help="CPU threads (default: one per core)")
    p.add_argument("--against", choices=("mujoco",), default=None, help="also time mujoco.rollout in this run")
    p.add_argument("--repeat", type=number(int, ge=1), default=3,
                   help="runs of each side; the best counts (default 3: on shared cores one run in a few is slowed)")
    p.add_argument("--startup", action="store_true",
                   help="also time the whole `warp-percussion run french-legato -o variants=1` command, warm, in "
                        "fresh processes (best of two after one; a few seconds)")
    p.add_argument("--format", choices=("text", "json"), default="text")
    p.set_defaults(func=cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); returns the exit status. A reader of
    its output that goes away early (``| head -1``) costs no result: see :class:`_PipeGuard`."""
    with _closed_pipes_ignored():
        return _command(argv)


def _command(argv: list[str] | None) -> int:
    handler = logging.StreamHandler()
    handler.setFormatter(_LineFormatter("%(message)s"))
    logging.basicConfig(level=logging.INFO, handlers=[handler])
    parser = build_parser()
    args = parser.parse_args(argv)
    quiet = getattr(args, "quiet", False)
    if quiet:
        logging.getLogger().setLevel(logging.WARNING)
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            _setup_warp(quiet)
            return args.func(args)
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # the one boundary: bad input and the environment exit 2, bugs exit 1
        message = user_error_message(exc)
        if message is None:
            log.exception("internal error: %s", exc)
            return 1
        print(f"error: {message}", file=sys.stderr)
        return 2


_TEMPORARY = re.compile(r"^\.(.+)\.[0-9a-f]{12}(\.[^./]*)?$")
"""A temporary sibling of :mod:`warp_percussion.files`: ``.name.<hex>.suffix`` (``.tmp`` for a folder)."""


def user_path(path) -> str:
    """``path`` as the user named it: temporary siblings shown under their final names."""
    parts = []
    for part in Path(str(path)).parts:
        match = _TEMPORARY.match(part)
        if match:
            part = match.group(1) + ("" if match.group(2) in (None, ".tmp") else match.group(2))
        parts.append(part)
    return str(Path(*parts)) if parts else str(path)


def user_error_message(exc: BaseException) -> str | None:
    """The one-line message of an error that comes from the user's input or the environment, or
    None for a bug (an internal error)."""
    if isinstance(exc, UserError):
        return str(exc)
    if isinstance(exc, OSError):  # a file or folder that cannot be read or written, a full or read-only disk
        reason = os.strerror(exc.errno) if exc.errno else str(exc)
        name = f"{user_path(exc.filename)}: " if exc.filename else ""
        hint = {errno.ENOSPC: "; free some space or choose another --out", errno.EROFS: "; choose another --out",
                errno.EACCES: "; check its permissions"}.get(exc.errno, "")
        return f"{name}{reason}{hint}"
    if isinstance(exc, (UnicodeDecodeError, zipfile.BadZipFile, json.JSONDecodeError, EOFError)):
        return f"unreadable input: {type(exc).__name__}: {exc}"
    if isinstance(exc, MemoryError):
        return "out of memory; lower the request (variants, duration, rates) or free memory"
    if isinstance(exc, OverflowError):
        return f"a value is too large to compute with: {exc}"
    return None

