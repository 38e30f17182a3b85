"""``warp-percussion play``: MIDI files or note lists performed on a kit, into take folders (docs/play.md)."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from .. import __version__
from ..bodies.kit import kit_names, load_kit
from ..core.errors import UserError
from ..core.memory import check_memory, memory_limit
from ..core.progress import progress_reporter
from ..outputs.takes import TAKE_MARKER, TakeJob, run_takes, write_overall_summary
from ..pipeline.play import PlayOptions, memory_estimate, prepare_take, segments
from ..score.notelist import find_scores, read_score

__all__ = ["EXAMPLE", "add_play_command", "cmd_play", "parse_channel"]

log = logging.getLogger("warp_percussion")

EXAMPLE = ("  warp-percussion play examples/groove.mid --out perf/                # one take on the rock kit\n"
           "  warp-percussion play takes/ --out perf/ --kit rock --resume        # every .mid/.midi/.csv/.parquet\n"
           "  warp-percussion play part.mid --kit timpani --out perf/            # the note number is the pitch\n"
           "  warp-percussion play groove.mid --out perf/ --map gm --channel all --passes 2")


def add_play_command(add_command, number, device_name) -> None:
    """Register ``play`` with the parser's ``add_command`` (and its ``number`` and ``device_name`` types)."""
    p = add_command("play", "play MIDI files or note lists on a simulated kit: notes, strikes, audio, MIDI")
    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="a .mid/.midi file, a .csv/.parquet note list (time [s], note, velocity[, limb]), or a folder "
                        "of them (searched recursively)")
    p.add_argument("--out", required=True, help="output folder: one take folder per input (OUT/<path without suffix>/), "
                   "summary.json and summary.csv above them")
    p.add_argument("--kit", default="rock", help=f"bundled kit ({', '.join(kit_names())}) or a kit TOML file "
                   "(default: rock)")
    p.add_argument("--map", dest="note_map", default="auto",
                   help="note map: auto (TD-11 for a file that uses a note only it defines, else GM), gm, td11 "
                        "or a TOML file (default: auto; ignored by tuned kits, where the note is the pitch)")
    p.add_argument("--channel", default="10",
                   help="MIDI channel of the drums, 1-16, or all (default: 10, General MIDI's percussion)")
    p.add_argument("--left-handed", action="store_true", help="mirror the kit and the player")
    p.add_argument("--passes", type=number(int, ge=0, le=50), default=PlayOptions.passes,
                   help=f"rehearsal passes after the first play (default {PlayOptions.passes})")
    p.add_argument("--batch-size", type=number(int, ge=1),
                   help="segments simulated side by side; takes are played in groups that fill a batch (default 512)")
    p.add_argument("--executor", choices=("local", "ray"), default="local",
                   help="local: this process; ray: one task per group of takes on a Ray cluster (default: local)")
    p.add_argument("--address", help="Ray cluster address (default: RAY_ADDRESS, else a new local instance)")
    p.add_argument("--resume", action="store_true", help="skip takes whose folder is already complete")
    p.add_argument("--skip-bad", action="store_true",
                   help="play the other inputs when one cannot be read, and list what was skipped and why")
    p.add_argument("--stems", action="store_true", help="also write stems/<piece>.wav per take")
    p.add_argument("--motion", nargs="?", const=100.0, type=number(gt=0, le=1000), metavar="RATE",
                   help="also write motion.parquet: joint angles and tips at RATE Hz (default 100)")
    p.add_argument("--render", action="store_true",
                   help="also write take.mp4: the kit and the drummer at 30 fps with the take's sound (pyvista, ffmpeg)")
    p.add_argument("--usd", action="store_true",
                   help="also write take.usdc: the kit and the drummer animated at 60 fps, a marker per strike "
                        "(Blender, usdview, Houdini, Omniverse)")
    p.add_argument("--rate", type=number(int, ge=8000, le=192000), default=48000, help="audio rate [Hz] (default 48000)")
    p.add_argument("--device", type=device_name, help="Warp device, e.g. cpu or cuda:0 (default: cpu)")
    p.set_defaults(func=cmd_play)


def parse_channel(text: str) -> int | None:
    """A ``--channel`` value (1-16 or ``all``) as the 0-based channel the score readers take (None: all);
    shared by ``play`` and ``live``."""
    if text == "all":
        return None
    if not text.isdigit() or not 1 <= int(text) <= 16:
        raise UserError(f"--channel: expected 1-16 or all, got {text!r}")
    return int(text) - 1


def _take_names(inputs: list[str]) -> list[tuple[Path, str]]:
    """Every input file and its take name (its path under the folder given, without suffix)."""
    out, seen = [], {}
    for given in inputs:
        root = Path(given)
        if not root.exists():
            raise UserError(f"{given}: no such file or folder")
        for path in find_scores(root):
            name = path.with_suffix("").name if root.is_file() else str(path.relative_to(root).with_suffix(""))
            if name in seen:
                raise UserError(f"{seen[name]} and {path} would share the take folder {name!r}: rename one")
            seen[name] = path
            out.append((path, name))
    return out


def cmd_play(args) -> int:
    channel = parse_channel(args.channel)
    kit = load_kit(args.kit, left_handed=args.left_handed)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {args.out!r}: expected a folder, found a file")
    inputs = _take_names(args.inputs)
    scores, names, paths, skipped = [], [], [], []
    for path, name in inputs:  # every input is read (and refused) before any work
        if args.resume and (out / name / TAKE_MARKER).is_file():
            continue
        try:
            scores.append(read_score(path, channel=channel))
            names.append(name)
            paths.append(path)
        except UserError as exc:
            if not args.skip_bad:
                raise
            skipped.append({"file": str(path), "reason": str(exc)})
    takes = [prepare_take(s, kit, name=n, note_map=args.note_map) for s, n in zip(scores, names)]
    for t in takes:
        if t.map_name != "pitch" and not args.quiet:
            log.info(f"{t.name}: note map {t.map_name}")
    # the stage's 60 fps, the video's 30 fps, at least
    motion_rate = max(args.motion or 0.0, 60.0 if args.usd else 0.0, 30.0 if args.render else 0.0) or None
    options = PlayOptions(passes=args.passes, batch_size=args.batch_size, device=args.device, motion_rate=motion_rate)
    durations = np.array([t.score.duration for t in takes])
    if takes:  # before any work: what the batch and the longest take's sound allocate
        count = segments(durations, options)[0].shape[0]
        check_memory(memory_estimate(count, float(durations.max()), kit, options, sample_rate=args.rate,
                                     stems=args.stems), memory_limit(args.max_memory), "play")
    job = TakeJob(kit=kit, note_map=args.note_map, channel=channel, options=options, sample_rate=args.rate,
                  stems=args.stems, motion=args.motion is not None, usd=args.usd, video=args.render,
                  versions={"warp_percussion": __version__})
    files = [(str(path), name) for path, name in zip(paths, names)]
    summaries = []
    with progress_reporter(not args.quiet and bool(takes), round(float(durations.sum()), 1), "s of music",
                           description="play") as report:
        if report:
            report(0.0)
        for group in run_takes(files, durations, out, job, executor=args.executor, address=args.address,
                               progress=report, takes=takes):
            summaries.extend(group)
    done = [_read_summary(out / name) for _, name in inputs if (out / name / TAKE_MARKER).is_file()]
    overall = write_overall_summary(out, done)
    for s in summaries:
        print(f"{s['take']}: {s['notes']} notes, F1 {s['f1']:.3f} (±10 ms), median |time error| "
              f"{_ms(s['median_abs_time_error'])}, p95 {_ms(s['p95_abs_time_error'])}, "
              f"{s['speed_within_10_percent'] * 100:.1f} % of speeds within 10 %, {s['extra']} extra, "
              f"{s['unplayable_count']} unplayable")
    print(f"{overall['takes']} take(s): F1 {overall['f1']:.3f}; wrote {out}/")
    for s in skipped:
        print(f"skipped {s['file']}: {s['reason']}")
    return 0


def _ms(value) -> str:
    return "-" if value is None else f"{value * 1e3:.2f} ms"


def _read_summary(folder: Path) -> dict:
    return json.loads((folder / TAKE_MARKER).read_text())
