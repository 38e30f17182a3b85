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
        capture_rate = resolve_rate(None, rate, source, "no time_column")
        grid = values
    else:
        times = _numeric_columns(table, [time_column], first_line, source)[:, 0]
        frame, capture_rate = _time_grid(times, rate, first_line, time_column, source)
        grid = np.full((frame[-1] + 1,) + values.shape[1:], np.nan)
        grid[frame] = values
    grid = grid[frame_slice(frames, grid.shape[0], source)]

    c = axes_matrix(up_axis, handedness)
    translation = to_world(grid[..., :3] * unit_scale(units, source=source), c)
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
    rotation[valid] = nearest_rotation(rotation[valid])  # filled gaps interpolate matrix entries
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

