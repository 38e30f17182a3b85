"""CSV files: marker or rigid-body tracks with one header row (read and written)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import UserError
from ..core.files import atomic_write_path, read_text
from ..core.rotations import quat_to_matrix
from .captures import (
    Frames,
    MarkerCapture,
    RigidBodyCapture,
    euler_to_matrix,
    frame_slice,
    lookup,
    matrix_to_euler,
    nearest_rotation,
    resolve_rate,
    to_world,
)
from .cleaning import axes_matrix, check_units, fill_gaps, unit_scale

__all__ = ["EXPORT_LAYOUTS", "csv_layout", "read_csv", "read_motive_csv", "read_vicon_csv", "write_csv"]

if TYPE_CHECKING:  # pandas is imported where a table is built (it is slow to import)
    import pandas as pd


def _numeric_columns(table: pd.DataFrame, names: Sequence[str], first_line: int, source: str) -> np.ndarray:
    """The named columns as floats, shape (rows, len(names)); empty cells are NaN, text is an error."""
    import pandas as pd

    out = np.empty((len(table), len(names)))
    for k, name in enumerate(names):
        lookup(source, "column", name, [str(c) for c in table.columns])
        column = table[name]
        values = pd.to_numeric(column, errors="coerce")
        bad = np.flatnonzero((values.isna().to_numpy() & column.notna().to_numpy()) | np.isinf(values.to_numpy()))
        if bad.size:
            lines = ", ".join(str(first_line + i) for i in bad[:5])
            raise UserError(
                f"{source}: column {name!r} has non-numeric or infinite values at line(s) {lines} "
                f"(first: {column.iloc[bad[0]]!r}); expected finite numbers or empty cells"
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
        text = read_text(path, what="CSV file")
        table = pd.read_csv(io.StringIO(text), skiprows=skip_rows, sep=delimiter, dtype=str)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as error:
        raise UserError(f"{source}: cannot read the CSV file: {error}") from None
    first_line = skip_rows + 2  # file line of the first data row
    if table.empty:
        raise UserError(f"{source}: line {first_line - 1} (the header) is followed by no data rows; expected one row "
                        "per frame")
    names = list(columns)
    wanted = [c for cols in columns.values() for c in cols]
    values = _numeric_columns(table, wanted, first_line, source).reshape(len(table), len(names), width)

    if time_column is None:
        capture_rate = resolve_rate(None, rate, source, "no time_column")
        grid = values
    else:
        times = _numeric_columns(table, [time_column], first_line, source)[:, 0]
        frame, capture_rate = _time_grid(times, rate, first_line, time_column, source)
        grid = np.full((frame[-1] + 1,) + values.shape[1:], np.nan)
        grid[frame] = values
    rotation = None
    if width == 6:
        angles = grid[..., 3:]
        rotation = euler_to_matrix(np.deg2rad(angles) if degrees else angles, order=rotation_order)
    elif width == 7:
        rotation = _quaternion_rotations(grid[..., 3:])
    labels = [f"{name!r} (columns {', '.join(columns[name])})" for name in names]
    return _capture(grid[..., :3], rotation, capture_rate, names, labels, units=units, up_axis=up_axis,
                    handedness=handedness, frames=frames, max_gap=max_gap, gap_method=gap_method, source=source,
                    first_line=first_line if time_column is None else None)


def _quaternion_rotations(quaternion: np.ndarray) -> np.ndarray:
    """Rotation matrices of quaternions (x, y, z, w), shape (..., 4) -> (..., 3, 3); NaN where a quaternion
    is missing (an empty or zero cell: a gap to fill)."""
    out = np.full(quaternion.shape[:-1] + (3, 3), np.nan)
    valid = np.isfinite(quaternion).all(axis=-1) & (np.linalg.norm(np.nan_to_num(quaternion), axis=-1) > 0.0)
    out[valid] = quat_to_matrix(quaternion[valid])
    return out


def _capture(
    position: np.ndarray,
    rotation: np.ndarray | None,
    rate: float,
    names: Sequence[str],
    labels: Sequence[str],
    *,
    units: str,
    up_axis: str,
    handedness: str,
    frames: Frames | None,
    max_gap: int | None,
    gap_method: str,
    source: str,
    first_line: int | None = None,
) -> MarkerCapture | RigidBodyCapture:
    """Tracks in the file's units and axes to a capture in metres and world axes, gaps filled.

    Args:
        position: Track positions in ``units``, file axes, shape (frames, tracks, 3); NaN = missing.
        rotation: Body-to-file rotations, shape (frames, tracks, 3, 3), or None for markers.
        rate: Capture rate [Hz].
        names: Track names; ``labels`` name them in messages (e.g. with their columns).
        first_line: The file line of frame 0, where each frame is a line (for messages).
    """
    window = frame_slice(frames, position.shape[0], source)
    c = axes_matrix(up_axis=up_axis, handedness=handedness)
    translation = to_world(position[window] * unit_scale(units, source=source), c)
    check_units(translation, rate, source=source, units_hint=f"units={units!r}",
                line_of=None if first_line is None else lambda f: first_line + window.start + f)
    tracks = translation
    if rotation is not None:
        world = c @ rotation[window] @ c.T
        tracks = np.concatenate((translation, world.reshape(translation.shape[:2] + (9,))), axis=2)
    if max_gap is not None:
        tracks = fill_gaps(tracks, rate, names=list(labels), max_gap=max_gap, method=gap_method, source=source)
    if rotation is None:
        return MarkerCapture(rate, tuple(names), tracks, source)
    rotation = tracks[..., 3:].reshape(tracks.shape[:2] + (3, 3))
    valid = np.isfinite(rotation).all(axis=(2, 3))
    rotation[valid] = nearest_rotation(rotation[valid])  # filled gaps interpolate matrix entries
    return RigidBodyCapture(rate, tuple(names), tracks[..., :3], rotation, source, body_axes=c)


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
    c = axes_matrix(up_axis=up_axis, handedness=handedness)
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
            angles = matrix_to_euler(rotations[b], order=rotation_order)
            block.append(np.rad2deg(angles) if degrees else angles)
        frame.update(zip(cols, np.concatenate(block, axis=1).T))
        columns[name] = tuple(cols)
    import pandas as pd

    table = pd.DataFrame(frame)
    atomic_write_path(path, lambda tmp: table.to_csv(tmp, index=False, float_format="%.9g"))
    return columns



# --------------------------------------------------------------------------------------------
# Exports of capture systems: OptiTrack Motive and Vicon Nexus

#: Exports recognised by the first cell of their first line: Motive's metadata, or a Vicon Nexus section title.
EXPORT_LAYOUTS = {"motive": ("Format Version",), "vicon": ("Trajectories", "Devices", "Model Outputs", "Segments", "Joints")}
_MOTIVE_UNITS = {"meters": "m", "centimeters": "cm", "millimeters": "mm", "inches": "in"}


def csv_layout(path: str | Path) -> str:
    """``"motive"``, ``"vicon"`` or ``"plain"`` (one header row), from the file's first line."""
    first = read_text(path, what="CSV file").lstrip("\ufeff").partition("\n")[0].strip().split(",")[0]
    return next((layout for layout, cells in EXPORT_LAYOUTS.items() if first in cells), "plain")


def _rows(path: str | Path) -> list[list[str]]:
    """The file's rows as lists of stripped cells (trailing empty cells dropped)."""
    import csv as stdlib_csv
    import io

    text = read_text(path, what="CSV file").lstrip("\ufeff")
    rows = [[cell.strip() for cell in row] for row in stdlib_csv.reader(io.StringIO(text, newline=""))]
    for row in rows:
        while row and not row[-1]:
            row.pop()
    return rows


def _table(rows: list[list[str]], first: int, stop: int, columns: Sequence[int], source: str) -> np.ndarray:
    """Cells ``rows[first:stop]`` of ``columns`` as floats, shape (stop - first, len(columns)); empty = NaN."""
    out = np.full((stop - first, len(columns)), np.nan)
    for i, row in enumerate(rows[first:stop]):
        for k, column in enumerate(columns):
            cell = row[column] if column < len(row) else ""
            if cell:
                try:
                    out[i, k] = float(cell)
                except ValueError:
                    raise UserError(f"{source}: line {first + i + 1}, column {column + 1}: expected a number or an "
                                    f"empty cell, found {cell!r}") from None
    return out


def _header_row(rows: list[list[str]], first_cell: str, source: str, start: int = 0) -> int:
    """Index of the first row from ``start`` whose first cell is ``first_cell``."""
    for i in range(start, len(rows)):
        if rows[i] and rows[i][0] == first_cell:
            return i
    raise UserError(f"{source}: no header row starting with {first_cell!r}; is this an unedited export?")


def read_motive_csv(
    path: str | Path,
    *,
    up_axis: str = "y",
    handedness: str = "right",
    rotation_order: str | None = None,
    frames: Frames | None = None,
    max_gap: int | None = 10,
    gap_method: str = "cubic",
) -> MarkerCapture | RigidBodyCapture:
    """Read an OptiTrack Motive CSV export: rate, units and rotation type come from its first line.

    The header rows (type, name, ID, Rotation/Position, axis) name each column; every rigid body
    and every marker (``Marker``, ``Rigid Body Marker``) becomes a track under its name. With
    rigid bodies the result is a :class:`RigidBodyCapture` whose markers are bodies without
    rotation (:meth:`RigidBodyCapture.marker` gives either); with markers only, a
    :class:`MarkerCapture`.

    Args:
        path: The export.
        up_axis, handedness: Motive's world is y up, right-handed.
        rotation_order: Euler order of ``Rotation Type`` = XYZ, ... exports, default the header's
            (read as intrinsic; lower case for extrinsic, see :func:`euler_to_matrix`); Motive
            writes the angle columns by axis (X, Y, Z), in degrees.
        frames, max_gap, gap_method: As :func:`read_csv`.
    """
    source = str(path)
    rows = _rows(path)
    meta = dict(zip(rows[0][0::2], rows[0][1::2]))
    units = _MOTIVE_UNITS.get(meta.get("Length Units", "").lower())
    if units is None:
        raise UserError(f"{source}: 'Length Units' in the first line is {meta.get('Length Units')!r}; expected one of "
                        f"{', '.join(u.title() for u in _MOTIVE_UNITS)}")
    field = "Export Frame Rate" if meta.get("Export Frame Rate") else "Capture Frame Rate"
    try:
        rate = float(meta[field])
    except (KeyError, ValueError):
        raise UserError(f"{source}: line 1: no 'Export Frame Rate' (or 'Capture Frame Rate'); expected the rate "
                        "in Hz") from None
    if not (np.isfinite(rate) and rate > 0):
        raise UserError(f"{source}: line 1: {field!r} is {meta[field]!r}; expected a rate > 0 Hz")
    rotation_type = meta.get("Rotation Type", "Quaternion")
    quaternion = rotation_type.lower() == "quaternion"
    order = rotation_order or rotation_type
    axis_row = _header_row(rows, "Frame", source)
    if axis_row < 5:
        raise UserError(f"{source}: expected the type, name, ID and Rotation/Position rows above the 'Frame' row")
    kinds, names, quantities, axes = rows[axis_row - 4], rows[axis_row - 3], rows[axis_row - 1], rows[axis_row]
    def cell(row: list[str], k: int) -> str:
        return row[k] if k < len(row) else ""

    tracks: dict[str, dict[tuple[str, str], int]] = {}
    body_names: set[str] = set()
    for k in range(2, len(axes)):
        kind, name, quantity = cell(kinds, k), cell(names, k), cell(quantities, k)
        if kind == "Rigid Body":
            body_names.add(name)
        if quantity in ("Rotation", "Position") and name:
            tracks.setdefault(name, {})[(quantity, axes[k].upper())] = k
    if not tracks:
        raise UserError(f"{source}: the header names no rigid body or marker with Position columns")
    time_row = axis_row + 1
    frame_numbers = _table(rows, time_row, len(rows), [0], source)[:, 0]
    stop = time_row + int(np.flatnonzero(np.isfinite(frame_numbers)).max(initial=-1)) + 1
    track_names = list(tracks)
    position = np.stack([_table(rows, time_row, stop, [tracks[n][("Position", a)] for a in "XYZ"], source)
                         for n in track_names], axis=1)
    if not body_names:
        return _capture(position, None, rate, track_names, [repr(n) for n in track_names], units=units,
                        up_axis=up_axis, handedness=handedness, frames=frames, max_gap=max_gap,
                        gap_method=gap_method, source=source)
    rotation = np.broadcast_to(np.eye(3), position.shape + (3,)).copy()
    for b, name in enumerate(track_names):
        if name not in body_names:
            continue
        if quaternion:
            quaternion = _table(rows, time_row, stop, [tracks[name][("Rotation", a)] for a in "XYZW"], source)
            rotation[:, b] = _quaternion_rotations(quaternion)
        else:
            angle_axes = order.upper()
            angles = _table(rows, time_row, stop, [tracks[name][("Rotation", a)] for a in angle_axes], source)
            rotation[:, b] = euler_to_matrix(np.deg2rad(angles), order=order)
    return _capture(position, rotation, rate, track_names, [repr(n) for n in track_names], units=units,
                    up_axis=up_axis, handedness=handedness, frames=frames, max_gap=max_gap,
                    gap_method=gap_method, source=source)


def read_vicon_csv(
    path: str | Path,
    *,
    up_axis: str = "z",
    handedness: str = "right",
    frames: Frames | None = None,
    max_gap: int | None = 10,
    gap_method: str = "cubic",
) -> MarkerCapture:
    """Read the ``Trajectories`` section of a Vicon Nexus CSV export (rate and units from its header).

    The section is: its title, the rate [Hz], a row of ``Subject:Marker`` names (each over its X, Y,
    Z columns), the ``Frame, Sub Frame, X, Y, Z, ...`` row, a units row, then one row per frame
    (empty cells where a marker is missing); it ends at a blank line or the file's end. Markers
    are named as in the file (``Subject:Marker``).
    """
    source = str(path)
    rows = _rows(path)
    title = _header_row(rows, "Trajectories", source)
    try:
        rate = float(rows[title + 1][0])
    except (IndexError, ValueError):
        raise UserError(f"{source}: line {title + 2}: expected the capture rate [Hz] under 'Trajectories'") from None
    names_row, axes_row, units_row = rows[title + 2 : title + 5]
    starts = [k for k in range(2, len(names_row)) if names_row[k]]
    if not starts or axes_row[:2] != ["Frame", "Sub Frame"]:
        raise UserError(f"{source}: lines {title + 3}-{title + 4}: expected marker names over 'Frame, Sub Frame, X, Y, Z'")
    units = {units_row[k] for k in starts if k < len(units_row)}
    if len(units) != 1:
        raise UserError(f"{source}: line {title + 5}: expected one length unit for every marker, found {sorted(units)}")
    first = title + 5
    stop = next((i for i in range(first, len(rows)) if not rows[i]), len(rows))
    position = np.stack([_table(rows, first, stop, [k, k + 1, k + 2], source) for k in starts], axis=1)
    names = [names_row[k] for k in starts]
    return _capture(position, None, rate, names, [repr(n) for n in names], units=units.pop(), up_axis=up_axis,
                    handedness=handedness, frames=frames, max_gap=max_gap, gap_method=gap_method, source=source)
