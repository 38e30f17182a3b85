"""C3D files: read the 3D points of any C3D (Intel or MIPS, float or scaled 16-bit, with or without
analog channels), write markers as an Intel float or 16-bit C3D that ezc3d and the ``c3d`` package read."""

from __future__ import annotations

import re
import struct
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..core.errors import UserError
from ..core.files import atomic_write
from .captures import Frames, MarkerCapture, frame_slice, lookup, resolve_rate, to_world
from .cleaning import axes_matrix, check_units, fill_gaps, unit_scale

__all__ = ["read_c3d", "write_c3d"]

_C3D_KEY = 0x50
_PROCESSORS = {84: "<", 86: ">"}  # Intel (little endian), MIPS (big endian); 85 = DEC floats
_C3D_TYPES = {-1: "S1", 1: "i1", 2: "i2", 4: "f4"}


def _read_c3d_parameters(data: bytes, start: int, endian: str, source: str) -> dict[str, object]:
    """The parameter section as ``{"GROUP:NAME": value}``; chars give str or list[str], numbers ndarrays."""
    groups: dict[int, str] = {}
    raw: list[tuple[int, str, object]] = []
    pos = start + 4
    while pos + 2 <= len(data):
        try:
            pos = _read_c3d_record(data, pos, endian, source, groups, raw)
        except struct.error:
            raise UserError(f"{source}: the parameter record at byte {pos} runs past the end of the file; the file "
                            "is truncated or its parameter section damaged") from None
        if pos is None:
            break
    return {f"{groups.get(gid, gid)}:{name}": value for gid, name, value in raw}


def _read_c3d_record(data: bytes, pos: int, endian: str, source: str, groups: dict, raw: list) -> int | None:
    """Read the parameter-section record at byte ``pos`` into ``groups`` or ``raw``; the next record's
    byte, or None after the last."""
    length, gid = struct.unpack_from("bb", data, pos)
    if length == 0:
        return None
    name = data[pos + 2 : pos + 2 + abs(length)].decode("latin-1").strip().upper()
    here = pos + 2 + abs(length)
    (step,) = struct.unpack_from(endian + "h", data, here)
    if gid < 0:
        groups[-gid] = name
    else:
        kind, ndim = struct.unpack_from("bB", data, here + 2)
        if kind not in _C3D_TYPES:
            raise UserError(f"{source}: parameter {name!r} has unknown data type {kind}; the file is damaged")
        dims = list(data[here + 4 : here + 4 + ndim])
        count = int(np.prod(dims)) if dims else 1
        width = abs(kind)
        body = data[here + 4 + ndim : here + 4 + ndim + count * width]
        if len(body) < count * width:
            raise struct.error("short parameter data")
        if kind == -1:
            text = body.decode("latin-1")
            if len(dims) >= 2:  # Fortran order: dims[0] characters per string (0: empty strings)
                strings = int(np.prod(dims[1:]))
                value: object = [text[k * dims[0] : (k + 1) * dims[0]].strip() for k in range(strings)]
            else:
                value = text.strip()
        else:
            value = np.frombuffer(body, dtype=endian + _C3D_TYPES[kind]).astype(np.float64)
        raw.append((gid, name, value))
    if step == 0:
        return None
    if here + step <= pos:
        raise UserError(f"{source}: parameter {name!r} at byte {pos} points back to byte {here + step}; expected "
                        "the next record after it (the parameter section is damaged)")
    return here + step


def _c3d_float(params: dict, key: str, default: float) -> float:
    """A scalar parameter, or ``default`` where the file lacks it."""
    value = params.get(key)
    return float(np.ravel(value)[0]) if isinstance(value, np.ndarray) and value.size else float(default)


def _c3d_count(params: dict, key: str, default: int) -> int:
    """A 16-bit count parameter, read as unsigned (C3D counts go beyond 32767)."""
    return int(_c3d_float(params, key, default)) & 0xFFFF


def _c3d_labels(params: dict, count: int) -> list[str]:
    """POINT:LABELS, LABELS2, ... joined; unnamed points are called ``point<n>``."""
    keys = sorted((k for k in params if re.fullmatch(r"POINT:LABELS\d*", k)), key=lambda k: int(k[12:] or 1))
    labels = [label for k in keys for label in (params[k] if isinstance(params[k], list) else [params[k]])]
    return [labels[i] if i < len(labels) and labels[i] else f"point{i + 1}" for i in range(count)]


def read_c3d(
    path: str | Path,
    *,
    units: str | None = None,
    markers: Sequence[str] | None = None,
    rate: float | None = None,
    up_axis: str = "z",
    handedness: str = "right",
    frames: Frames | None = None,
    max_gap: int | None = 10,
    gap_method: str = "cubic",
) -> MarkerCapture:
    """Read the 3D points of a C3D file (Intel or MIPS byte order, float or scaled 16-bit data).

    Points with a negative residual are missing; short gaps are filled (see
    :func:`~warp_percussion.mocap.cleaning.fill_gaps`), longer ones refused.

    Args:
        path: The ``.c3d`` file.
        units: Units of the stored coordinates (``"m"``, ``"cm"``, ``"mm"``, ``"in"``); by default
            the file's POINT:UNITS.
        markers: Labels to keep (default all); other markers' gaps are then not checked.
        rate: Capture rate [Hz], needed only where the file has none.
        up_axis: The file's up axis, ``"z"`` or ``"y"``.
        handedness: ``"right"`` or ``"left"``.
        frames: ``(start, stop)`` frame range to read.
        max_gap: Longest run of missing frames to interpolate; None leaves gaps as NaN.
        gap_method: ``"cubic"`` or ``"linear"``.
    """
    source = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as error:
        raise UserError(f"{source}: cannot read the C3D file ({error.strerror})") from None
    if len(data) < 1024 or data[1] != _C3D_KEY:
        raise UserError(f"{source}: not a C3D file (its second byte must be 0x50)")
    param_start = (data[0] - 1) * 512
    if data[0] < 2 or param_start + 4 > len(data):
        raise UserError(f"{source}: header byte 1 puts the parameter section at block {data[0]}; expected a block "
                        f"from 2 to {len(data) // 512} (the file has {len(data)} bytes)")
    processor = data[param_start + 3]
    if processor not in _PROCESSORS:
        raise UserError(
            f"{source}: processor type {processor} is not supported (84 = Intel and 86 = MIPS are; "
            f"85 = DEC: convert the file to Intel format first)"
        )
    endian = _PROCESSORS[processor]
    words = np.frombuffer(data[:24], dtype=endian + "u2")
    params = _read_c3d_parameters(data, param_start, endian, source)

    point_count = _c3d_count(params, "POINT:USED", words[1])
    analog_words = int(words[2])
    scale = _c3d_float(params, "POINT:SCALE", struct.unpack_from(endian + "f", data, 12)[0])
    data_block = _c3d_count(params, "POINT:DATA_START", words[8])
    file_rate = _c3d_float(params, "POINT:RATE", struct.unpack_from(endian + "f", data, 20)[0])
    if "TRIAL:ACTUAL_END_FIELD" in params and "TRIAL:ACTUAL_START_FIELD" in params:
        lo_hi = [np.ravel(params[f"TRIAL:ACTUAL_{k}_FIELD"]).astype(np.int64) & 0xFFFF for k in ("START", "END")]
        first, last = (int(v[0] + 65536 * v[1]) for v in lo_hi)
    else:
        first, last = int(words[3]), int(words[4])
    frame_count = last - first + 1
    if frame_count < 1:
        raise UserError(f"{source}: first frame {first}, last frame {last} (TRIAL:ACTUAL_START_FIELD/END_FIELD or "
                        "header words 4-5); expected last >= first")
    if point_count < 1:
        raise UserError(f"{source}: POINT:USED is 0; expected a file of 3D points")
    if not np.isfinite(scale) or scale == 0:
        raise UserError(f"{source}: POINT:SCALE is {scale}; expected a negative number (float data) or a positive "
                        "scale of 16-bit integers")
    labels = _c3d_labels(params, point_count)
    repeated = sorted({label for label in labels if labels.count(label) > 1})
    if repeated:
        raise UserError(f"{source}: POINT:LABELS names {repeated[0]!r} more than once; expected one name per point")
    units_hint = f"units={units!r}"
    if units is None:
        units = params.get("POINT:UNITS")
        if not isinstance(units, str) or not units:
            raise UserError(f"{source}: the file has no POINT:UNITS; pass units='mm' (or 'm', 'cm')")
        units_hint = f"POINT:UNITS = {units!r} (override with units=...)"
    metres = unit_scale(units, source=source)
    capture_rate = resolve_rate(file_rate, rate, source, "POINT:RATE")

    is_float = scale < 0
    stride = 4 * point_count + analog_words
    offset = (data_block - 1) * 512
    if data_block < 2 or offset >= len(data):
        raise UserError(f"{source}: POINT:DATA_START (or header word 9) puts the 3D data at block {data_block}; "
                        f"expected a block from 2 to {len(data) // 512} (the file has {len(data)} bytes)")
    available = (len(data) - offset) // (stride * (4 if is_float else 2)) if stride else 0
    if available < frame_count:
        raise UserError(f"{source}: the file declares {frame_count} frames but holds only {available}; it is truncated")
    block = np.frombuffer(data, dtype=endian + ("f4" if is_float else "i2"), count=frame_count * stride, offset=offset)
    points = block.reshape(frame_count, stride)[:, : 4 * point_count].reshape(frame_count, point_count, 4)
    points = points.astype(np.float64)
    xyz = points[..., :3] * (1.0 if is_float else scale)
    xyz[points[..., 3] < 0] = np.nan

    keep = list(range(point_count)) if markers is None else [lookup(source, "marker", m, labels) for m in markers]
    xyz = xyz[frame_slice(frames, frame_count, source)][:, keep]
    kept = tuple(labels[i] for i in keep)
    positions = to_world(xyz * metres, axes_matrix(up_axis=up_axis, handedness=handedness))
    check_units(positions, capture_rate, source=source, units_hint=units_hint)
    if max_gap is not None:
        names = [f"marker {label!r}" for label in kept]
        positions = fill_gaps(positions, capture_rate, names=names, max_gap=max_gap, method=gap_method, source=source)
    return MarkerCapture(capture_rate, kept, positions, source)


def _c3d_item(
    name: str, group: int, kind: int | None = None, dims: Sequence[int] = (), body: bytes = b"", *, last: bool = False
) -> bytes:
    """One parameter-section record, with an empty description: a group (``kind`` None, ``group``
    its id) or a parameter of group ``group``; the ``last`` record points to no next one."""
    encoded = name.encode("ascii")
    rest = (b"" if kind is None else struct.pack("<bB", kind, len(dims)) + bytes(dims) + body) + b"\x00"
    gid = -group if kind is None else group
    return struct.pack("<bb", len(encoded), gid) + encoded + struct.pack("<h", 0 if last else 2 + len(rest)) + rest


def write_c3d(
    path: str | Path,
    capture: MarkerCapture,
    *,
    units: str = "mm",
    integer_scale: float | None = None,
    up_axis: str = "z",
    handedness: str = "right",
) -> None:
    """Write a marker capture as an Intel C3D file; NaN points are written as missing (residual -1).

    Args:
        path: The ``.c3d`` file to write.
        capture: The markers (world axes, metres).
        units: Units of the stored coordinates.
        integer_scale: Store 16-bit integers of this many ``units`` each (e.g. 0.1 for 0.1 mm);
            None stores 32-bit floats.
        up_axis, handedness: Axes of the written file (see :func:`read_c3d`).
    """
    source = str(path)
    if integer_scale is not None and not integer_scale > 0:
        raise UserError(f"{source}: integer_scale must be positive, got {integer_scale}")
    frames, count = capture.positions.shape[:2]
    if frames > 65535 or count > 255:
        raise UserError(f"{source}: write_c3d writes at most 65535 frames and 255 markers, the capture has {frames} and {count}")
    xyz = capture.positions @ axes_matrix(up_axis=up_axis, handedness=handedness) / unit_scale(units, source=source)
    missing = ~np.isfinite(xyz).all(axis=2)
    scale = -1.0 if integer_scale is None else float(integer_scale)
    if integer_scale is not None:
        xyz = np.rint(xyz / integer_scale)
        if np.abs(np.where(missing[..., None], 0.0, xyz)).max(initial=0.0) > 32767:
            raise UserError(f"{source}: coordinates overflow 16-bit integers at integer_scale={integer_scale}; use a larger scale")
    record = np.zeros((frames, count, 4))
    record[..., :3] = np.where(missing[..., None], 0.0, xyz)
    record[..., 3] = np.where(missing, -1.0, 0.0)
    width = max([len(label) for label in capture.labels] + [1])
    labels = "".join(label.ljust(width) for label in capture.labels).encode("ascii")

    def section(data_start: int) -> bytes:
        items = [
            _c3d_item("POINT", 1),
            _c3d_item("USED", 1, 2, (), struct.pack("<h", count)),
            _c3d_item("SCALE", 1, 4, (), struct.pack("<f", scale)),
            _c3d_item("RATE", 1, 4, (), struct.pack("<f", capture.rate)),
            _c3d_item("DATA_START", 1, 2, (), struct.pack("<h", data_start)),
            _c3d_item("FRAMES", 1, 2, (), struct.pack("<H", frames)),
            _c3d_item("UNITS", 1, -1, (len(units),), units.encode("ascii")),
            _c3d_item("LABELS", 1, -1, (width, count), labels),
            _c3d_item("ANALOG", 2),
            _c3d_item("USED", 2, 2, (), struct.pack("<h", 0)),
            _c3d_item("RATE", 2, 4, (), struct.pack("<f", capture.rate), last=True),
        ]
        return b"".join(items)

    blocks = -(-(4 + len(section(0))) // 512)
    data_start = 2 + blocks
    params = struct.pack("<BBBB", 1, _C3D_KEY, blocks, 84) + section(data_start)
    header = np.zeros(256, dtype="<u2")
    header[:6] = [2 | (_C3D_KEY << 8), count, 0, 1, frames, 0]
    header[8], header[9] = data_start, 1  # one analog sample per frame: ANALOG:RATE = POINT:RATE
    header = bytearray(header.tobytes())
    struct.pack_into("<f", header, 12, scale)
    struct.pack_into("<f", header, 20, capture.rate)
    body = record.astype("<f4" if integer_scale is None else "<i2").tobytes()
    atomic_write(path, lambda f: f.write(bytes(header) + params.ljust(blocks * 512, b"\x00") + body))

