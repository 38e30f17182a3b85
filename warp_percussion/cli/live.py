"""``warp-percussion live``: the drummer plays in real time, from MIDI, a MIDI file or OSC, with sound out (docs/live.md)."""

from __future__ import annotations

from ..bodies.kit import kit_names
from ..live.run import LiveOptions, list_ports, run_live
from ..live.session import MODES
from .play import parse_channel

__all__ = ["EXAMPLE", "add_live_command", "cmd_live"]

EXAMPLE = ("  warp-percussion live --kit rock --midi-in \"Port name\"          # a MIDI keyboard, pads, a DAW\n"
           "  warp-percussion live --kit rock --midi-file groove.mid          # a file, played in real time\n"
           "  warp-percussion live --midi-file groove.mid --audio-out null --seconds 60 --stats stats.json\n"
           "  warp-percussion live --osc 9000 --block 64 --rate 48000 --latency 0.15 --out perf/live")


def add_live_command(add_command, number, device_name) -> None:
    """Register ``live`` with the parser's ``add_command`` (and its ``number`` and ``device_name`` types)."""
    p = add_command("live", "play in real time: notes from MIDI in, a MIDI file or OSC, sound out (or a null sink)")
    p.add_argument("--kit", default="rock", help=f"bundled kit ({', '.join(kit_names())}) or a kit TOML file")
    p.add_argument("--midi-in", metavar="PORT", nargs="?", const="virtual",
                   help="MIDI input port (mido + python-rtmidi); without a name a virtual port 'warp-percussion'")
    p.add_argument("--midi-file", metavar="FILE", help="a MIDI file played in real time from time 0")
    p.add_argument("--channel", default="10", help="MIDI channel of the file's drums, 1-16, or all (default 10)")
    p.add_argument("--osc", dest="osc_port", type=number(int, ge=1, le=65535), metavar="PORT",
                   help="listen for OSC on UDP PORT (127.0.0.1): /note PIECE VELOCITY, /midi NOTE VELOCITY, "
                        "/set KEY VALUE")
    p.add_argument("--audio-out", default="default", metavar="default|null|DEVICE",
                   help="PortAudio output (sounddevice), or null: no sound, the real-time clock kept (default: default)")
    p.add_argument("--seconds", type=number(gt=0), help="stop after this much audio [s] (default: at Ctrl-C)")
    p.add_argument("--stats", metavar="FILE", help="write the statistics as JSON (also printed on exit)")
    p.add_argument("--block", type=number(int, ge=16, le=4096), default=64, help="audio block [samples] (default 64)")
    p.add_argument("--rate", type=number(int, ge=8000, le=192000), default=48000, help="audio rate [Hz] (default 48000)")
    p.add_argument("--latency", type=number(ge=0, le=2), default=0.15,
                   help="look-ahead [s]: each note struck this long after it arrives (default 0.15)")
    p.add_argument("--mode", choices=MODES, default="lookahead",
                   help="lookahead (notes at arrival + latency) or immediate (as soon as the body can)")
    p.add_argument("--map", dest="note_map", default="auto",
                   help="note map: auto (a --midi-file's as play chooses, else gm), gm, td11 or a TOML file")
    p.add_argument("--list-ports", action="store_true", help="list MIDI inputs and audio outputs, and exit")
    p.add_argument("--out", help="record the session as a take folder (notes.parquet, strikes.parquet, audio.wav)")
    p.add_argument("--device", type=device_name, help="Warp device (default: cpu)")
    p.add_argument("--no-realtime", dest="realtime", action="store_false",
                   help="leave the loop's threads on the normal scheduler (default: real-time priority where granted)")
    p.add_argument("--no-calibration", dest="calibrate", action="store_false",
                   help="plan the strokes unrehearsed (default: each piece's time shift and speed scale from a short "
                        "offline calibration, docs/live.md)")
    p.set_defaults(func=cmd_live)


def cmd_live(args) -> int:
    if args.list_ports:
        print(list_ports())
        return 0
    options = LiveOptions(kit=args.kit, mode=args.mode, latency=args.latency, block=args.block, rate=args.rate,
                          seconds=args.seconds, audio_out=args.audio_out, midi_in=args.midi_in,
                          midi_file=args.midi_file, channel=parse_channel(args.channel), osc_port=args.osc_port,
                          note_map=args.note_map, device=args.device, realtime=args.realtime,
                          calibrate=args.calibrate)
    run_live(options, stats_path=args.stats, out=args.out)
    return 0
