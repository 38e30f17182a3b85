"""BVH files: a skeleton's hierarchy and joint angles (read and written)."""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..core.errors import UserError
from ..core.files import atomic_write, read_text
from .captures import JointAngleCapture, resolve_rate, to_world
from .cleaning import axes_matrix, check_units, unit_scale

__all__ = ["read_bvh", "write_bvh"]


def _relabel_channels(
    channels: Sequence[tuple[str, str]], angles: np.ndarray, c: np.ndarray
) -> tuple[tuple[tuple[str, str], ...], np.ndarray]:
    """Express rotation channels in new axes ``v' = C v`` (C a signed permutation).

    ``C R_a(θ) Cᵀ = R_b(det C · s · θ)`` where ``C e_a = s e_b``, so each channel keeps its place
    and only its axis letter and angle sign change.
    """
    det = round(float(np.linalg.det(c)))
    out, signs = [], []
    for joint, axis in channels:
        column = c[:, "XYZ".index(axis)]
        b = int(np.argmax(np.abs(column)))
        out.append((joint, "XYZ"[b]))
        signs.append(det * np.sign(column[b]))
    return tuple(out), angles * np.array(signs)


def _three_axis_rotations(
    channels: Sequence[tuple[str, str]], angles: np.ndarray
) -> tuple[tuple[tuple[str, str], ...], np.ndarray]:
    """Each rotating joint's channels completed to all three axes, the missing ones after its own at zero
    angle (the same rotation): readers such as Blender's take a joint's rotation as three Euler channels
    or none. A joint that repeats an axis (a proper Euler order) keeps its channels."""
    extra = []
    for joint in dict.fromkeys(joint for joint, _ in channels):
        axes = [axis for j, axis in channels if j == joint]
        if len(set(axes)) == len(axes):
            extra += [(joint, axis) for axis in "XYZ" if axis not in axes]
    return tuple(channels) + tuple(extra), np.concatenate([angles, np.zeros((len(angles), len(extra)))], axis=1)


class _Tokens:
    """Whitespace-separated tokens of a BVH file, with their line numbers for messages."""

    def __init__(self, text: str, source: str):
        self.items = [(tok, n) for n, line in enumerate(text.splitlines(), 1) for tok in line.split()]
        self.pos = 0
        self.source = source

    def next(self, expected: str | None = None) -> str:
        if self.pos >= len(self.items):
            raise UserError(f"{self.source}: the file ends early" + (f"; expected {expected!r}" if expected else ""))
        tok, line = self.items[self.pos]
        self.pos += 1
        if expected is not None and tok.upper() != expected.upper():
            raise UserError(f"{self.source}: line {line}: expected {expected!r}, found {tok!r}")
        return tok

    def rows(self, count: int, width: int, frames_line: int) -> np.ndarray:
        """The rest of the file as ``count`` lines of ``width`` finite numbers each, shape (count, width)."""
        lines: dict[int, list[str]] = {}
        for tok, line in self.items[self.pos:]:
            lines.setdefault(line, []).append(tok)
        self.pos = len(self.items)
        if len(lines) != count:
            raise UserError(f"{self.source}: 'Frames:' at line {frames_line} gives {count} frame(s); the motion has "
                            f"{len(lines)} line(s)" + ("; the file ends early" if len(lines) < count else ""))
        values = np.empty((count, width))
        for f, (line, cells) in enumerate(lines.items()):
            if len(cells) != width:
                raise UserError(f"{self.source}: line {line}: expected {width} numbers (one per channel of the "
                                f"hierarchy), found {len(cells)}")
            for k, tok in enumerate(cells):
                try:
                    values[f, k] = float(tok)
                except ValueError:
                    values[f, k] = np.nan
                if not np.isfinite(values[f, k]):
                    raise UserError(f"{self.source}: line {line}, number {k + 1}: expected a finite number, "
                                    f"found {tok!r}")
        return values

    def numbers(self, count: int) -> np.ndarray:
        """The next ``count`` tokens as floats."""
        if self.pos + count > len(self.items):
            raise UserError(f"{self.source}: the file ends early; expected {count} more numbers")
        chunk = self.items[self.pos : self.pos + count]
        self.pos += count
        values = np.empty(count)
        for k, (tok, line) in enumerate(chunk):
            try:
                values[k] = float(tok)
            except ValueError:
                raise UserError(f"{self.source}: line {line}: expected a number, found {tok!r}") from None
        return values


def _rate_of(frame_time: str, source: str) -> float | None:
    """The rate [Hz] of a written ``Frame Time``: the whole number of Hz it rounds from, where there is one
    (Blender writes 24 Hz as 0.041667 s), else its reciprocal; None for a time that is not positive."""
    try:
        seconds = float(frame_time)
    except ValueError:
        raise UserError(f"{source}: Frame Time must be a number of seconds, found {frame_time!r}") from None
    if not seconds > 0:
        return None
    decimals = len(frame_time.partition(".")[2]) if "e" not in frame_time.lower() else 12
    whole = round(1.0 / seconds)
    return float(whole) if whole > 0 and abs(1.0 / whole - seconds) <= 0.5 * 10.0**-decimals else 1.0 / seconds


def read_bvh(
    path: str | Path,
    *,
    units: str,
    up_axis: str = "y",
    handedness: str = "right",
    rate: float | None = None,
) -> JointAngleCapture:
    """Read a BVH skeleton and its joint angles.

    Args:
        path: The ``.bvh`` file.
        units: Units of offsets and root positions (BVH files are often in ``"cm"``).
        up_axis, handedness: The file's axes (BVH is usually y up, right-handed).
        rate: Capture rate [Hz], only to confirm the file's ``Frame Time``.
    """
    source = str(path)
    try:
        tokens = _Tokens(read_text(path, what="BVH file"), source)
    except OSError as error:
        raise UserError(f"{source}: cannot read the BVH file ({error.strerror})") from None
    metres = unit_scale(units, source=source)
    joints: list[str] = []
    parents: list[int] = []
    offsets: list[np.ndarray] = []
    end_sites: dict[str, np.ndarray] = {}
    columns: list[tuple[int, str]] = []  # (joint index, channel name) in file order

    def parse_joint(parent: int) -> None:
        index = len(joints)
        joints.append(tokens.next())
        parents.append(parent)
        tokens.next("{")
        tokens.next("OFFSET")
        offsets.append(tokens.numbers(3))
        tokens.next("CHANNELS")
        for _ in range(int(tokens.numbers(1)[0])):
            channel = tokens.next()
            if not re.fullmatch(r"[XYZ](position|rotation)", channel, flags=re.IGNORECASE):
                raise UserError(f"{source}: joint {joints[index]!r} has unknown channel {channel!r}")
            columns.append((index, channel[0].upper() + channel[1:].lower()))
        while (tok := tokens.next().upper()) != "}":
            if tok == "JOINT":
                parse_joint(index)
            elif tok == "END":
                tokens.next("Site")
                tokens.next("{")
                tokens.next("OFFSET")
                end_sites[joints[index]] = tokens.numbers(3)
                tokens.next("}")
            else:
                raise UserError(f"{source}: in joint {joints[index]!r}: expected JOINT, End Site or '}}', found {tok!r}")

    tokens.next("HIERARCHY")
    tokens.next("ROOT")
    parse_joint(-1)
    tokens.next("MOTION")
    tokens.next("Frames:")
    count = tokens.next()
    frames_line = tokens.items[tokens.pos - 1][1]
    if not count.isdigit():
        raise UserError(f"{source}: line {frames_line}: 'Frames:': expected a whole number of frames, found {count!r}")
    frame_count = int(count)
    if frame_count < 1:
        raise UserError(f"{source}: 'Frames:': expected at least one frame of motion, found {frame_count}")
    tokens.next("Frame")
    tokens.next("Time:")
    frame_time = tokens.next()
    capture_rate = resolve_rate(_rate_of(frame_time, source), rate, source, "Frame Time")
    values = tokens.rows(frame_count, len(columns), frames_line)

    translations: dict[str, np.ndarray] = {}
    for k, (j, channel) in enumerate(columns):
        if channel.endswith("position"):
            track = translations.setdefault(joints[j], np.tile(offsets[j], (frame_count, 1)))
            track[:, "XYZ".index(channel[0])] = values[:, k]
    rotation_columns = [k for k, (j, ch) in enumerate(columns) if ch.endswith("rotation")]
    c = axes_matrix(up_axis=up_axis, handedness=handedness)
    channels, angles = _relabel_channels(
        [(joints[columns[k][0]], columns[k][1][0]) for k in rotation_columns], np.deg2rad(values[:, rotation_columns]), c
    )
    capture = JointAngleCapture(
        rate=capture_rate,
        joints=tuple(joints),
        parents=tuple(parents),
        offsets=to_world(np.array(offsets) * metres, c),
        channels=channels,
        angles=angles,
        translations={name: to_world(v * metres, c) for name, v in translations.items()},
        end_sites={name: to_world(v * metres, c) for name, v in end_sites.items()},
        source=source,
    )
    check_units(capture.positions().positions, capture_rate, source=source, units_hint=f"units={units!r}")
    return capture


def write_bvh(
    path: str | Path,
    capture: JointAngleCapture,
    *,
    units: str = "cm",
    up_axis: str = "y",
    handedness: str = "right",
) -> None:
    """Write a skeleton and its joint angles as BVH (position channels X, Y, Z first, on the joints that have them;
    three rotation channels on each joint that rotates, see :func:`_three_axis_rotations`)."""
    source = str(path)
    c_inverse = axes_matrix(up_axis=up_axis, handedness=handedness).T
    scale = 1.0 / unit_scale(units, source=source)
    channels, angles = _three_axis_rotations(*_relabel_channels(capture.channels, capture.angles, c_inverse))

    def vec(v: np.ndarray) -> str:
        return " ".join(f"{x:.6f}" for x in to_world(v * scale, c_inverse))

    lines = ["HIERARCHY"]
    motion: list[np.ndarray] = []  # motion columns follow the hierarchy, depth first

    def emit(j: int, depth: int) -> None:
        pad = "  " * depth
        name = capture.joints[j]
        lines.append(f"{pad}{'ROOT' if capture.parents[j] < 0 else 'JOINT'} {name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {vec(capture.offsets[j])}")
        names = (["Xposition", "Yposition", "Zposition"] if name in capture.translations else []) + [
            f"{axis}rotation" for joint, axis in channels if joint == name
        ]
        lines.append(f"{pad}  CHANNELS {' '.join([str(len(names))] + names)}")
        if name in capture.translations:
            motion.append(to_world(capture.translations[name] * scale, c_inverse))
        motion.append(np.rad2deg(angles[:, [k for k, (joint, _) in enumerate(channels) if joint == name]]))
        for child in (k for k, p in enumerate(capture.parents) if p == j):
            emit(child, depth + 1)
        if name in capture.end_sites:
            lines.extend((f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {vec(capture.end_sites[name])}", f"{pad}  }}"))
        lines.append(f"{pad}}}")

    emit(capture.parents.index(-1), 0)
    lines += ["MOTION", f"Frames: {capture.frame_count}", f"Frame Time: {1.0 / capture.rate:.9f}"]
    lines += [" ".join(f"{x:.6f}" for x in row) for row in np.concatenate(motion, axis=1)]
    text = "\n".join(lines) + "\n"
    atomic_write(path, lambda f: f.write(text.encode()))
