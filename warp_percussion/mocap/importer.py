"""From a capture file to a :class:`~warp_percussion.bodies.reference.Reference`: read, clean, align, retarget.

:func:`import_mocap` reads a C3D, CSV or BVH file with explicit units, axes and rate; takes each
hand's stick-tip track (the tracked point moved by ``tip_offset`` to the tip sphere's centre) and
stick-butt track; filters them without rounding off the impacts; aligns the capture to the
simulated character and drum (:func:`~.alignment.align_capture`); and solves the simulated
character's joint angles for the aligned tip paths (:func:`~warp_percussion.gestures.ik.solve_ik_path`). The
strikes found in the capture become the reference's intended strikes.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..bodies.character import Character, load_character
from ..bodies.drum import Drum, load_drum
from ..bodies.reference import IntendedStrikes, Reference
from ..core.enums import CaptureFormat
from ..core.errors import UserError
from ..gestures.ik import IKSettings, solve_ik_path
from .alignment import AlignmentReport, align_capture
from .bvh import read_bvh
from .c3d import read_c3d
from .captures import RigidBodyCapture
from .cleaning import MocapWarning, smooth_preserving_impacts
from .csv import csv_layout, read_csv, read_motive_csv, read_vicon_csv
from .intent import follow_through

__all__ = ["IK_TOLERANCE", "MAX_CUTOFF_RATIO", "import_mocap", "import_mocap_report", "read_capture", "stick_tracks"]

#: Largest IK miss [m] accepted without a warning (the target is out of the character's reach).
IK_TOLERANCE = 1e-3
#: Highest filter cutoff as a fraction of the capture rate; a higher one (e.g. the default 12 Hz on a
#: 24 Hz BVH) is lowered to it with a warning.
MAX_CUTOFF_RATIO = 0.4


def _names(value, what: str) -> list:
    """One entry per hand from a name or a list of names (None stays None per hand)."""
    if value is None or isinstance(value, str):
        return [value]
    if isinstance(value, Sequence):
        return list(value)
    raise UserError(f"{what} must be a name or a list with one name per hand, got {value!r}")


def _per_hand(value, hands: int, what: str) -> list:
    """Broadcast an option given once (a number, a 3-vector, a name) or per hand to a list per hand."""
    if value is None or isinstance(value, (str, int, float)):
        return [value] * hands
    value = list(value)
    if len(value) == 3 and all(isinstance(x, (int, float)) for x in value):
        return [value] * hands
    if len(value) != hands:
        raise UserError(f"{what}: expected one value or one per hand ({hands}), got {value!r}")
    return value


def read_capture(path, *, format: str | None = None, units: str | None = None, up_axis: str | None = None,
                 handedness: str = "right", rate: float | None = None, columns: Mapping | None = None,
                 time_column: str | None = None, rotation_order: str | None = None, degrees: bool = True,
                 frames=None, max_gap: int = 10, names: Sequence[str] = ()):
    """Read a capture file into a :class:`MarkerCapture` (C3D, marker CSV, BVH joints) or a
    :class:`RigidBodyCapture` (rigid-body CSV). ``names`` are the tracks the import needs: a CSV
    without ``columns`` is read with columns ``<name>_x, <name>_y, <name>_z`` for each."""
    path = Path(path)
    source = str(path)
    if path.is_dir():
        raise UserError(f"capture file {source!r}: expected a capture file, found a folder")
    if not path.is_file():
        raise UserError(f"capture file {source!r} does not exist")
    fmt = (format or path.suffix.lstrip(".")).lower()
    if fmt not in CaptureFormat.values():
        raise UserError(f"{source}: unknown capture format {fmt!r}; pass format= one of {', '.join(CaptureFormat.values())}")
    if fmt == "c3d":
        return read_c3d(path, units=units, rate=rate, up_axis=up_axis or "z", handedness=handedness,
                        frames=frames, max_gap=max_gap)
    layout = csv_layout(path) if fmt == "csv" else "plain"
    if layout == "motive":
        return read_motive_csv(path, up_axis=up_axis or "y", handedness=handedness, frames=frames, max_gap=max_gap,
                               rotation_order=rotation_order)
    if layout == "vicon":
        return read_vicon_csv(path, up_axis=up_axis or "z", handedness=handedness, frames=frames, max_gap=max_gap)
    if units is None:
        raise UserError(f"{source}: {fmt.upper()} files do not say their length units; pass units= one of m, cm, mm, in")
    if fmt == "bvh":
        capture = read_bvh(path, units=units, up_axis=up_axis or "y", handedness=handedness, rate=rate)
        return capture.positions()
    if columns is None:
        columns = {name: (f"{name}_x", f"{name}_y", f"{name}_z") for name in dict.fromkeys(names) if name}
    return read_csv(path, columns=columns, units=units, rate=rate, time_column=time_column,
                    rotation_order=rotation_order or "XYZ", degrees=degrees, up_axis=up_axis or "z",
                    handedness=handedness, frames=frames, max_gap=max_gap)


def stick_tracks(capture, *, tip, butt=None, shoulder=None, tip_offset=0.0, butt_offset=None,
                 source: str = "capture") -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Each hand's tip-centre, butt and shoulder tracks [m], shape (frames, hand_count, 3) (None if absent).

    Markers and BVH joints: ``tip_offset`` is a distance [m] along the stick (from the butt toward
    the tip: positive moves the tracked point toward the tip's centre; needs ``butt``), or a
    3-vector [m] in capture axes. Rigid bodies: ``tip_offset`` and ``butt_offset`` are points in
    the body frame [m] (3-vectors), ``tip`` / ``butt`` name the body. Without a butt, the body's
    orientation gives the stick axis: the direction of ``tip_offset`` in the body frame, the butt
    as far behind the body's origin as the tip is ahead of it (an origin at the stick's middle).
    """
    tips = _names(tip, "tip")
    hands = len(tips)
    butts = _per_hand(butt, hands, "butt")
    shoulders = _per_hand(shoulder, hands, "shoulder marker")
    offsets = _per_hand(tip_offset, hands, "tip_offset")
    butt_offsets = _per_hand(butt_offset, hands, "butt_offset")
    rigid = isinstance(capture, RigidBodyCapture)
    tip_out, butt_out, shoulder_out = [], [], []
    for h in range(hands):
        if rigid:
            offset = np.asarray(offsets[h] if offsets[h] is not None else [0.0, 0.0, 0.0], dtype=np.float64)
            if offset.shape != (3,):
                raise UserError(f"{source}: tip_offset of a rigid body must be a point [x, y, z] in its frame [m], "
                                f"got {offsets[h]!r}")
            tip_out.append(capture.point(tips[h], offset))
            if butts[h] is None and butt_offsets[h] is None and offset.any():
                butt_out.append(capture.point(tips[h], -offset))  # on the body's stick axis, behind its origin
            else:
                body = butts[h] or (tips[h] if butt_offsets[h] is not None else None)
                butt_out.append(None if body is None else capture.point(body, butt_offsets[h] or [0.0, 0.0, 0.0]))
        else:
            point = capture.marker(tips[h])
            back = capture.marker(butts[h]) if butts[h] else None
            offset = np.asarray(offsets[h] if offsets[h] is not None else 0.0, dtype=np.float64)
            if offset.ndim == 0 and offset != 0.0:
                if back is None:
                    raise UserError(f"{source}: tip_offset along the stick needs the stick's butt marker (butt=...)")
                axis = point - back
                point = point + offset * axis / np.linalg.norm(axis, axis=1, keepdims=True)
            elif offset.ndim == 1:
                if offset.shape != (3,):
                    raise UserError(f"{source}: tip_offset must be a number or [x, y, z] [m], got {offsets[h]!r}")
                point = point + offset
            tip_out.append(point)
            butt_out.append(back)
        shoulder_out.append(None if not shoulders[h] else capture.marker(shoulders[h]))
    stack = lambda tracks: None if any(t is None for t in tracks) else np.stack(tracks, axis=1)  # noqa: E731
    return np.stack(tip_out, axis=1), stack(butt_out), stack(shoulder_out)


def import_mocap_report(
    path,
    *,
    tip,
    butt=None,
    shoulder_marker=None,
    tip_offset=0.0,
    butt_offset=None,
    format: str | None = None,
    units: str | None = None,
    up_axis: str | None = None,
    handedness: str = "right",
    rate: float | None = None,
    columns: Mapping | None = None,
    time_column: str | None = None,
    rotation_order: str | None = None,
    degrees: bool = True,
    frames=None,
    max_gap: int = 10,
    cutoff: float | None = 12.0,
    character: Character | str | None = None,
    drum: Drum | str | None = None,
    head_normal=None,
    head_center=None,
    shoulder=None,
    scale: float | None = None,
    target=(0.0, 0.0),
    capture_tip_radius: float | None = None,
    min_interval: float = 0.08,
    min_speed: float = 0.3,
    ik_iterations: int = 60,
    name: str | None = None,
) -> tuple[Reference, AlignmentReport]:
    """:func:`import_mocap`, also returning the :class:`~.alignment.AlignmentReport`."""
    source = str(path)
    tips_names = _names(tip, "tip")
    wanted = tips_names + [n for n in (_names(butt, "butt") + _names(shoulder_marker, "shoulder_marker")) if n]
    capture = read_capture(path, format=format, units=units, up_axis=up_axis, handedness=handedness, rate=rate,
                           columns=columns, time_column=time_column, rotation_order=rotation_order, degrees=degrees,
                           frames=frames, max_gap=max_gap, names=wanted)
    tips, butts, shoulder_tracks = stick_tracks(capture, tip=tip, butt=butt, shoulder=shoulder_marker,
                                                tip_offset=tip_offset, butt_offset=butt_offset, source=source)
    hands = tips.shape[1]
    if character is None or isinstance(character, str):
        character = load_character(character or ("adult" if hands == 1 else "adult_two_hands"))
    if drum is None or isinstance(drum, str):
        drum = load_drum(drum or "snare")
    strike_options = {"min_interval": min_interval, "min_speed": min_speed}
    if cutoff is not None and cutoff > MAX_CUTOFF_RATIO * capture.rate:
        clamped = MAX_CUTOFF_RATIO * capture.rate
        warnings.warn(f"{source}: a {capture.rate:g} Hz capture cannot be filtered at cutoff {cutoff:g} Hz (it must stay "
                      f"below half the rate); filtered at {clamped:g} Hz instead (pass --cutoff / cutoff= a lower "
                      f"value, or none)", MocapWarning, stacklevel=2)
        cutoff = clamped
    if cutoff is not None:
        smooth = smooth_preserving_impacts(tips, capture.rate, cutoff=cutoff)  # each hand cut at its own strikes
    else:
        smooth = tips
    shoulders = None
    if shoulder is not None:
        shoulders = np.asarray(_per_hand(shoulder, hands, "shoulder"), dtype=np.float64)
    elif shoulder_tracks is not None:
        shoulders = np.nanmean(shoulder_tracks, axis=0)
    report = align_capture(
        tips, butts, capture.rate, character, drum, head_normal=head_normal, head_center=head_center,
        shoulders=shoulders, scale=scale, target=target, capture_tip_radius=capture_tip_radius,
        strike_options=strike_options, source=source,
    )
    captured_tips = report.apply(smooth)  # the strikes (and their approach speeds) come from the unfiltered tips
    contacts = report.strike_world + character.sticks[0].tip_radius * drum.normal  # one stick size per character
    world_tips = follow_through(captured_tips, capture.rate, times=report.strike_time, hands=report.strike_hand,
                                lowest=report.apply(report.strike_capture), contacts=contacts,
                                velocities=report.strike_velocity, normal=drum.normal, drum=drum)
    ik = solve_ik_path(character, world_tips, settings=IKSettings(first_iterations=ik_iterations), max_tip_error=None)
    worst = float(ik.tip_error.max())
    if worst > IK_TOLERANCE:
        frame, hand = np.unravel_index(int(np.argmax(ik.tip_error)), ik.tip_error.shape)
        warnings.warn(f"{source}: the aligned tip path leaves the reach of character {character.name!r}: the joint "
                      f"angles miss it by up to {1e3 * worst:.1f} mm (hand {hand}, frame {frame}, "
                      f"t = {frame / capture.rate:.3f} s); the hybrid mode still follows the tip path", MocapWarning,
                      stacklevel=2)
    strikes = IntendedStrikes(time=report.strike_time, position=report.strike_world, hand=report.strike_hand,
                              velocity=report.strike_speed)
    reference = Reference(
        rate=capture.rate, q=ik.q, tip=world_tips, butt=ik.butt, strikes=strikes,
        name=name or Path(source).stem,
        meta={"source": source, "character": character.name, "drum": drum.name,
              "ik_tip_error_max": worst, "alignment": report.to_dict()},
    )
    return reference, report


def import_mocap(path, **options) -> Reference:
    """Import a motion capture (C3D, CSV or BVH) as a reference for the simulated character and drum.

    Args:
        path: The capture file; the format comes from its suffix unless ``format`` is given.
        **options: Reading: ``units`` (m, cm, mm, in; required for CSV and BVH, C3D files say
            theirs), ``up_axis`` (z, or y; BVH default y), ``handedness``, ``rate`` [Hz],
            ``columns`` (CSV: track -> its 3, 6 or 7 columns; default ``<name>_x/_y/_z``),
            ``time_column``, ``rotation_order``, ``degrees``, ``frames=(start, stop)``, ``max_gap``
            (longest gap filled [frames]). Sticks: ``tip`` (marker, body or BVH point per hand:
            a name or one per hand), ``butt``, ``shoulder_marker``, ``tip_offset`` (tracked point
            to tip centre [m]: along the stick or a vector), ``butt_offset``. Cleaning: ``cutoff``
            [Hz] (None: no filtering), ``min_interval`` [s] and ``min_speed`` [m/s] of strikes.
            Alignment (capture coordinates, metres): ``head_normal``, ``head_center``,
            ``shoulder`` (one point or one per hand), ``scale``, ``target`` (head coordinates
            [m] the played spot maps to), ``capture_tip_radius``. Retargeting: ``character``
            (a :class:`Character` or preset name; default by hand count), ``drum`` (a
            :class:`Drum` or preset name; default snare), ``ik_iterations``, ``name``.

    Returns:
        The :class:`Reference` at the capture rate: joint angles of the simulated character
        (batched DLS IK along the path), the aligned tip paths, the stick butts, and the captured strikes as
        intended strikes; ``meta["alignment"]`` holds the :class:`~.alignment.AlignmentReport`.
    """
    return import_mocap_report(path, **options)[0]
