"""Motion-capture files in and out: C3D markers, CSV marker or rigid-body tracks, BVH skeletons.

Every reader returns tracks sampled uniformly at the capture rate, in metres, in the world
convention (z up, right-handed; see :func:`~warp_percussion.mocap.cleaning.axes_matrix`), with
short gaps filled and the units sanity-checked. Frame numbers in messages count from 0 at the
first frame read; ``frames=(start, stop)`` uses the same numbering (``stop`` excluded).
Writers take the same ``units``, ``up_axis`` and ``handedness`` options and invert them; a file
appears under its name only once it is complete (:func:`~warp_percussion.core.files.atomic_write`).
"""

from __future__ import annotations

import difflib
import re
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import UserError
from ..core.files import atomic_write, atomic_write_path, read_text
from ..core.rotations import quat_to_matrix
from .cleaning import axes_matrix, check_units, fill_gaps, unit_scale

if TYPE_CHECKING:  # pandas is imported where a table is built (it is slow to import)
    import pandas as pd

Frames = tuple[int, int | None]


def _lookup(source: str, kind: str, name: str, available: Sequence[str]) -> int:
    """Index of ``name`` in ``available``, or a :class:`UserError` listing them with a suggestion."""
    if name in available:
        return list(available).index(name)
    close = difflib.get_close_matches(name, available, n=1, cutoff=0.5)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    listed = ", ".join(map(repr, available[:40])) + (", ..." if len(available) > 40 else "")
    raise UserError(f"{source}: no {kind} {name!r}.{hint} The file has: {listed}")


# --------------------------------------------------------------------------------------------
# Data model


@dataclass(frozen=True)
class MarkerCapture:
    """Marker tracks sampled at a uniform rate.

    Attributes:
        rate: Capture rate [Hz].
        labels: Marker names, length marker_count.
        positions: Marker positions [m], world axes, shape (frame_count, marker_count, 3); NaN only
            where a reader was told not to fill gaps (``max_gap=None``).
        source: Where the capture came from (file path), for messages.
    """

    rate: float
    labels: tuple[str, ...]
    positions: np.ndarray
    source: str = "capture"

    @property
    def frame_count(self) -> int:
        return int(self.positions.shape[0])

    @property
    def time(self) -> np.ndarray:
        """Frame times [s], shape (frame_count,)."""
        return np.arange(self.frame_count) / self.rate

    def marker(self, label: str) -> np.ndarray:
        """Positions of one marker [m], shape (frame_count, 3)."""
        return self.positions[:, _lookup(self.source, "marker", label, self.labels)]


@dataclass(frozen=True)
class RigidBodyCapture:
    """Rigid-body poses sampled at a uniform rate.

    Attributes:
        rate: Capture rate [Hz].
        names: Body names, length body_count.
        translation: Origin of each body frame [m], world axes, shape (frame_count, body_count, 3).
        rotation: Body-to-world rotation matrices, shape (frame_count, body_count, 3, 3). Body axes
            are converted like the world's, so a body offset is written in z-up, right-handed axes.
        source: Where the capture came from (file path), for messages.
    """

    rate: float
    names: tuple[str, ...]
    translation: np.ndarray
    rotation: np.ndarray
    source: str = "capture"

    @property
    def frame_count(self) -> int:
        return int(self.translation.shape[0])

    def point(self, body: str, offset: Sequence[float]) -> np.ndarray:
        """Track of a point fixed to ``body`` (e.g. the stick tip) [m], shape (frame_count, 3).

        Args:
            body: Body name.
            offset: The point in the body frame [m], shape (3,).
        """
        b = _lookup(self.source, "rigid body", body, self.names)
        return self.translation[:, b] + self.rotation[:, b] @ np.asarray(offset, dtype=np.float64)


@dataclass(frozen=True)
class JointAngleCapture:
    """A skeleton's joint angles (BVH) sampled at a uniform rate.

    Each joint's local rotation is the product of its channels' rotations in channel order,
    ``R = R_a1(θ1) R_a2(θ2) ...`` (intrinsic), as in BVH. A joint's origin in its parent's frame
    is its OFFSET, or its position channels where it has them: they replace the OFFSET (as Blender
    writes and reads them: its exporter puts position channels on every unconnected bone).

    Attributes:
        rate: Capture rate [Hz].
        joints: Joint names in file order, length joint_count.
        parents: Parent index of each joint (-1 for the root).
        offsets: Joint origin in its parent's frame [m], world axes, shape (joint_count, 3).
        end_sites: End-site offsets [m] by joint name, each shape (3,).
        channels: The rotation channels in column order, as (joint name, axis "X" | "Y" | "Z").
        angles: Channel angles [rad], shape (frame_count, channel_count).
        translations: Position channels [m] by joint name, world axes, each shape (frame_count, 3)
            (an axis without a channel keeps the OFFSET's value).
        source: Where the capture came from (file path), for messages.
    """

    rate: float
    joints: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    channels: tuple[tuple[str, str], ...]
    angles: np.ndarray
    translations: dict[str, np.ndarray] = field(default_factory=dict)
    end_sites: dict[str, np.ndarray] = field(default_factory=dict)
    source: str = "capture"

    @property
    def frame_count(self) -> int:
        return int(self.angles.shape[0])

    def rotation(self, joint: str) -> np.ndarray:
        """Local rotation of ``joint`` relative to its parent, shape (frame_count, 3, 3)."""
        _lookup(self.source, "joint", joint, self.joints)
        r = np.broadcast_to(np.eye(3), (self.frame_count, 3, 3))
        for column, (name, axis) in enumerate(self.channels):
            if name == joint:
                r = r @ _axis_rotation("XYZ".index(axis), self.angles[:, column])
        return r

    def positions(self) -> MarkerCapture:
        """World positions of every joint and end site (labelled ``"<joint>:end"``), by forward kinematics."""
        frames = self.frame_count
        world_r, world_p, labels, points = [], [], [], []
        for j, (name, parent) in enumerate(zip(self.joints, self.parents)):
            local = self.rotation(name)
            origin = np.broadcast_to(self.translations.get(name, self.offsets[j]), (frames, 3))
            if parent < 0:
                p, r = origin, local
            else:
                p = world_p[parent] + (world_r[parent] @ origin[..., None])[..., 0]
                r = world_r[parent] @ local
            world_r.append(r)
            world_p.append(np.broadcast_to(p, (frames, 3)))
            labels.append(name)
            points.append(world_p[-1])
            if name in self.end_sites:
                labels.append(f"{name}:end")
                points.append(p + r @ self.end_sites[name])
        return MarkerCapture(self.rate, tuple(labels), np.stack(points, axis=1), self.source)


# --------------------------------------------------------------------------------------------
# Rotations


def _axis_rotation(axis: int, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices about a coordinate axis (0, 1, 2 = x, y, z), shape angle.shape + (3, 3)."""
    angle = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(angle), np.sin(angle)
    r = np.zeros(angle.shape + (3, 3))
    i, j = (axis + 1) % 3, (axis + 2) % 3
    r[..., axis, axis] = 1.0
    r[..., i, i] = r[..., j, j] = c
    r[..., i, j], r[..., j, i] = -s, s
    return r


def _parse_order(order: str) -> tuple[list[int], bool]:
    """Axis indices of a Tait–Bryan order and whether it is intrinsic (upper case)."""
    if len(order) != 3 or sorted(order.upper()) != ["X", "Y", "Z"] or not (order.isupper() or order.islower()):
        raise UserError(
            f"rotation_order must be a permutation of XYZ, upper case for intrinsic (rotating axes) or "
            f"lower case for extrinsic (fixed axes) rotations, got {order!r}"
        )
    return ["XYZ".index(a) for a in order.upper()], order.isupper()


def euler_to_matrix(angles: np.ndarray, order: str = "XYZ") -> np.ndarray:
    """Rotation matrices from Euler angles [rad], shape (..., 3) -> (..., 3, 3).

    ``angles[..., k]`` is the k-th rotation of ``order``: intrinsic ``"XYZ"`` is
    ``Rx(a0) Ry(a1) Rz(a2)``, extrinsic ``"xyz"`` is ``Rz(a2) Ry(a1) Rx(a0)`` (SciPy's convention).
    """
    axes, intrinsic = _parse_order(order)
    angles = np.asarray(angles, dtype=np.float64)
    factors = [_axis_rotation(a, angles[..., k]) for k, a in enumerate(axes)]
    first, second, third = factors if intrinsic else factors[::-1]
    return first @ second @ third


def matrix_to_euler(rotation: np.ndarray, order: str = "XYZ") -> np.ndarray:
    """Euler angles [rad] of rotation matrices, shape (..., 3, 3) -> (..., 3); inverse of :func:`euler_to_matrix`."""
    axes, intrinsic = _parse_order(order)
    if not intrinsic:
        return matrix_to_euler(rotation, order.upper()[::-1])[..., ::-1]
    i, j, k = axes
    sign = 1.0 if (j - i) % 3 == 1 else -1.0  # even (cyclic) or odd permutation
    r = np.asarray(rotation, dtype=np.float64)
    middle = np.arcsin(np.clip(sign * r[..., i, k], -1.0, 1.0))
    first = np.arctan2(-sign * r[..., j, k], r[..., k, k])
    last = np.arctan2(-sign * r[..., i, j], r[..., i, i])
    return np.stack((first, middle, last), axis=-1)


def _nearest_rotation(m: np.ndarray) -> np.ndarray:
    """The rotation closest to each 3×3 matrix (polar decomposition), shape (..., 3, 3)."""
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt))
    return u @ (vt * np.stack((np.ones_like(d), np.ones_like(d), d), axis=-1)[..., :, None])


# --------------------------------------------------------------------------------------------
# Shared steps


def _frame_slice(frames: Frames | None, count: int, source: str) -> slice:
    """The slice for ``frames=(start, stop)`` of a capture of ``count`` frames."""
    if frames is None:
        return slice(0, count)
    start, stop = frames
    stop = count if stop is None else stop
    if not 0 <= start < stop <= count:
        raise UserError(f"{source}: frames={frames} is not a range within the capture's {count} frames")
    return slice(start, stop)


def _resolve_rate(file_rate: float | None, rate: float | None, source: str, where: str) -> float:
    """The capture rate [Hz]: the file's, or ``rate`` where the file has none; they must agree."""
    has_file_rate = file_rate is not None and np.isfinite(file_rate) and file_rate > 0
    if rate is not None and not (np.isfinite(rate) and rate > 0):
        raise UserError(f"{source}: rate must be a positive number of Hz, got {rate}")
    if has_file_rate and rate is not None and abs(rate - file_rate) > 1e-3 * file_rate:
        raise UserError(f"{source}: rate={rate:g} Hz disagrees with the file's {where} of {file_rate:g} Hz")
    if not has_file_rate and rate is None:
        raise UserError(f"{source}: the file gives no capture rate ({where}); pass rate=... in Hz")
    return float(file_rate if has_file_rate else rate)


def _to_world(vectors: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Apply the capture-to-world axes matrix to vectors, shape (..., 3)."""
    return vectors @ c.T


# --------------------------------------------------------------------------------------------
# C3D

_C3D_KEY = 0x50
_PROCESSORS = {84: "<", 86: ">"}  # Intel (little endian), MIPS (big endian); 85 = DEC floats
_C3D_TYPES = {-1: "S1", 1: "i1", 2: "i2", 4: "f4"}


def _read_c3d_parameters(data: bytes, start: int, endian: str, source: str) -> dict[str, object]:
    """The parameter section as ``{"GROUP:NAME": value}``; chars give str or list[str], numbers ndarrays."""
    groups: dict[int, str] = {}
    raw: list[tuple[int, str, object]] = []
    pos = start + 4
    while pos + 2 <= len(data):
        length, gid = struct.unpack_from("bb", data, pos)
        if length == 0:
            break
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
            break
        pos = here + step
    return {f"{groups.get(gid, gid)}:{name}": value for gid, name, value in raw}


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
    labels = _c3d_labels(params, point_count)
    units_hint = f"units={units!r}"
    if units is None:
        units = params.get("POINT:UNITS")
        if not isinstance(units, str) or not units:
            raise UserError(f"{source}: the file has no POINT:UNITS; pass units='mm' (or 'm', 'cm')")
        units_hint = f"POINT:UNITS = {units!r} (override with units=...)"
    metres = unit_scale(units, source=source)
    capture_rate = _resolve_rate(file_rate, rate, source, "POINT:RATE")

    is_float = scale < 0
    stride = 4 * point_count + analog_words
    offset = (data_block - 1) * 512
    available = (len(data) - offset) // (stride * (4 if is_float else 2)) if stride else 0
    if available < frame_count:
        raise UserError(f"{source}: the file declares {frame_count} frames but holds only {available}; it is truncated")
    block = np.frombuffer(data, dtype=endian + ("f4" if is_float else "i2"), count=frame_count * stride, offset=offset)
    points = block.reshape(frame_count, stride)[:, : 4 * point_count].reshape(frame_count, point_count, 4)
    points = points.astype(np.float64)
    xyz = points[..., :3] * (1.0 if is_float else scale)
    xyz[points[..., 3] < 0] = np.nan

    keep = list(range(point_count)) if markers is None else [_lookup(source, "marker", m, labels) for m in markers]
    xyz = xyz[_frame_slice(frames, frame_count, source)][:, keep]
    kept = tuple(labels[i] for i in keep)
    positions = _to_world(xyz * metres, axes_matrix(up_axis, handedness))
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
    xyz = capture.positions @ axes_matrix(up_axis, handedness) / unit_scale(units, source=source)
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


# --------------------------------------------------------------------------------------------
# CSV


def _numeric_columns(table: pd.DataFrame, names: Sequence[str], first_line: int, source: str) -> np.ndarray:
    """The named columns as floats, shape (rows, len(names)); empty cells are NaN, text is an error."""
    import pandas as pd

    out = np.empty((len(table), len(names)))
    for k, name in enumerate(names):
        _lookup(source, "column", name, [str(c) for c in table.columns])
        column = table[name]
        values = pd.to_numeric(column, errors="coerce")
        bad = np.flatnonzero(values.isna().to_numpy() & column.notna().to_numpy())
        if bad.size:
            lines = ", ".join(str(first_line + i) for i in bad[:5])
            raise UserError(
                f"{source}: column {name!r} has non-numeric values at line(s) {lines} "
                f"(first: {column.iloc[bad[0]]!r}); expected numbers or empty cells"
            )
        out[:, k] = values.to_numpy(dtype=np.float64)
    return out


def _time_grid(times: np.ndarray, rate: float | None, first_line: int, column: str, source: str) -> tuple[np.ndarray, float]:
    """Frame number of each row from a time column [s], and the rate; missing frames become gaps."""
    if not np.isfinite(times).all():
        raise UserError(f"{source}: time column {column!r} has empty cells, first at line {first_line + np.flatnonzero(~np.isfinite(times))[0]}")
    steps = np.diff(times)
    if (steps <= 0).any():
        raise UserError(f"{source}: time column {column!r} is not increasing at line {first_line + 1 + np.flatnonzero(steps <= 0)[0]}")
    rate = rate if rate is not None else (1.0 / float(np.median(steps)) if steps.size else None)
    if rate is None:
        raise UserError(f"{source}: a single row gives no capture rate; pass rate=... in Hz")
    position = (times - times[0]) * rate
    frame = np.rint(position).astype(np.int64)
    off = np.flatnonzero(np.abs(position - frame) > 0.25)
    if off.size:
        raise UserError(
            f"{source}: time column {column!r} is not sampled at {rate:g} Hz: line {first_line + off[0]} "
            f"(t = {times[off[0]]:g} s) falls between frames; pass the right rate=..."
        )
    return frame, float(rate)


def read_csv(
    path: str | Path,
    *,
    columns: Mapping[str, Sequence[str]],
    units: str,
    rate: float | None = None,
    time_column: str | None = None,
    rotation_order: str = "XYZ",
    degrees: bool = True,
    up_axis: str = "z",
    handedness: str = "right",
    frames: Frames | None = None,
    max_gap: int | None = 10,
    gap_method: str = "cubic",
    skip_rows: int = 0,
    delimiter: str = ",",
) -> MarkerCapture | RigidBodyCapture:
    """Read marker or rigid-body tracks from a CSV file with one header row.

    ``columns`` names, for each track, its columns; all tracks must be of one kind:

    * 3 columns ``(x, y, z)``: a marker -> :class:`MarkerCapture`;
    * 6 columns ``(x, y, z, a1, a2, a3)``: a rigid body with Euler angles, ``a_k`` the k-th
      rotation of ``rotation_order`` (see :func:`euler_to_matrix`) -> :class:`RigidBodyCapture`;
    * 7 columns ``(x, y, z, qx, qy, qz, qw)``: a rigid body with a quaternion -> :class:`RigidBodyCapture`.

    Args:
        path: The ``.csv`` file.
        columns: Track name -> its column names.
        units: Units of the positions (``"m"``, ``"cm"``, ``"mm"``, ``"in"``).
        rate: Capture rate [Hz]; required without ``time_column``.
        time_column: Column of frame times [s]; frames missing from it become gaps.
        rotation_order: Euler order for 6-column bodies.
        degrees: Whether Euler angles are in degrees (else radians).
        up_axis, handedness: The file's axes (``"z"``/``"y"``, ``"right"``/``"left"``).
        frames: ``(start, stop)`` frame range to read.
        max_gap: Longest run of missing frames (empty cells) to interpolate; None leaves NaN.
        gap_method: ``"cubic"`` or ``"linear"``.
        skip_rows: Lines before the header row (e.g. an exporter's preamble).
        delimiter: Field separator.
    """
    source = str(path)
    widths = {len(cols) for cols in columns.values()}
    if not columns or len(widths) != 1 or not widths <= {3, 6, 7}:
        raise UserError(
            f"{source}: columns must map every track to 3 columns (a marker), 6 (a rigid body with Euler "
            f"angles) or 7 (a rigid body with a quaternion x, y, z, w), all of one kind; got widths {sorted(widths)}"
        )
    (width,) = widths
    import io

    import pandas as pd

    try:
        text = read_text(path, "CSV file")
        table = pd.read_csv(io.StringIO(text), skiprows=skip_rows, sep=delimiter, dtype=str)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as error:
        raise UserError(f"{source}: cannot read the CSV file: {error}") from None
    first_line = skip_rows + 2  # file line of the first data row
    names = list(columns)
    wanted = [c for cols in columns.values() for c in cols]
    values = _numeric_columns(table, wanted, first_line, source).reshape(len(table), len(names), width)

    if time_column is None:
        capture_rate = _resolve_rate(None, rate, source, "no time_column")
        grid = values
    else:
        times = _numeric_columns(table, [time_column], first_line, source)[:, 0]
        frame, capture_rate = _time_grid(times, rate, first_line, time_column, source)
        grid = np.full((frame[-1] + 1,) + values.shape[1:], np.nan)
        grid[frame] = values
    grid = grid[_frame_slice(frames, grid.shape[0], source)]

    c = axes_matrix(up_axis, handedness)
    translation = _to_world(grid[..., :3] * unit_scale(units, source=source), c)
    check_units(translation, capture_rate, source=source, units_hint=f"units={units!r}")
    if width == 3:
        tracks = translation
    else:
        angles = grid[..., 3:]
        if width == 6:
            rotation = euler_to_matrix(np.deg2rad(angles) if degrees else angles, rotation_order)
        else:
            rotation = quat_to_matrix(angles)
        tracks = np.concatenate((translation, (c @ rotation @ c.T).reshape(grid.shape[:2] + (9,))), axis=2)
    if max_gap is not None:
        labels = [f"{name!r} (columns {', '.join(columns[name])})" for name in names]
        tracks = fill_gaps(tracks, capture_rate, names=labels, max_gap=max_gap, method=gap_method, source=source)
    if width == 3:
        return MarkerCapture(capture_rate, tuple(names), tracks, source)
    rotation = tracks[..., 3:].reshape(tracks.shape[:2] + (3, 3))
    valid = np.isfinite(rotation).all(axis=(2, 3))
    rotation[valid] = _nearest_rotation(rotation[valid])  # filled gaps interpolate matrix entries
    return RigidBodyCapture(capture_rate, tuple(names), tracks[..., :3], rotation, source)


def write_csv(
    path: str | Path,
    capture: MarkerCapture | RigidBodyCapture,
    *,
    units: str = "mm",
    rotation_order: str = "XYZ",
    degrees: bool = True,
    up_axis: str = "z",
    handedness: str = "right",
) -> dict[str, tuple[str, ...]]:
    """Write markers (``<name>_x``, ...) or rigid bodies (plus Euler ``<name>_r1``..``_r3``) with a ``time`` column.

    NaN positions are written as empty cells.

    Returns:
        The ``columns`` mapping that :func:`read_csv` needs to read the file back.
    """
    source = str(path)
    c = axes_matrix(up_axis, handedness)
    metres = unit_scale(units, source=source)
    time = np.arange(capture.frame_count) / capture.rate
    frame: dict[str, np.ndarray] = {"time": time}
    columns: dict[str, tuple[str, ...]] = {}
    if isinstance(capture, MarkerCapture):
        items = zip(capture.labels, np.moveaxis(capture.positions, 1, 0))
        rotations = None
    else:
        items = zip(capture.names, np.moveaxis(capture.translation, 1, 0))
        rotations = np.moveaxis(c.T @ capture.rotation @ c, 1, 0)
    for b, (name, track) in enumerate(items):
        cols = [f"{name}_{axis}" for axis in "xyz"]
        block = [track @ c / metres]
        if rotations is not None:
            cols += [f"{name}_r{k}" for k in (1, 2, 3)]
            angles = matrix_to_euler(rotations[b], rotation_order)
            block.append(np.rad2deg(angles) if degrees else angles)
        frame.update(zip(cols, np.concatenate(block, axis=1).T))
        columns[name] = tuple(cols)
    import pandas as pd

    table = pd.DataFrame(frame)
    atomic_write_path(path, lambda tmp: table.to_csv(tmp, index=False, float_format="%.9g"))
    return columns


# --------------------------------------------------------------------------------------------
# BVH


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
        tokens = _Tokens(read_text(path, "BVH file"), source)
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
    frame_count = int(tokens.numbers(1)[0])
    if frame_count < 1:
        raise UserError(f"{source}: 'Frames:': expected at least one frame of motion, found {frame_count}")
    tokens.next("Frame")
    tokens.next("Time:")
    frame_time = float(tokens.numbers(1)[0])
    capture_rate = _resolve_rate(1.0 / frame_time if frame_time > 0 else None, rate, source, "Frame Time")
    values = tokens.numbers(frame_count * len(columns)).reshape(frame_count, len(columns))

    translations: dict[str, np.ndarray] = {}
    for k, (j, channel) in enumerate(columns):
        if channel.endswith("position"):
            track = translations.setdefault(joints[j], np.tile(offsets[j], (frame_count, 1)))
            track[:, "XYZ".index(channel[0])] = values[:, k]
    rotation_columns = [k for k, (j, ch) in enumerate(columns) if ch.endswith("rotation")]
    c = axes_matrix(up_axis, handedness)
    channels, angles = _relabel_channels(
        [(joints[columns[k][0]], columns[k][1][0]) for k in rotation_columns], np.deg2rad(values[:, rotation_columns]), c
    )
    capture = JointAngleCapture(
        rate=capture_rate,
        joints=tuple(joints),
        parents=tuple(parents),
        offsets=_to_world(np.array(offsets) * metres, c),
        channels=channels,
        angles=angles,
        translations={name: _to_world(v * metres, c) for name, v in translations.items()},
        end_sites={name: _to_world(v * metres, c) for name, v in end_sites.items()},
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
    """Write a skeleton and its joint angles as BVH (position channels X, Y, Z first, on the joints that have them)."""
    source = str(path)
    c_inverse = axes_matrix(up_axis, handedness).T
    scale = 1.0 / unit_scale(units, source=source)
    channels, angles = _relabel_channels(capture.channels, capture.angles, c_inverse)

    def vec(v: np.ndarray) -> str:
        return " ".join(f"{x:.6f}" for x in _to_world(v * scale, c_inverse))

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
            motion.append(_to_world(capture.translations[name] * scale, c_inverse))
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
