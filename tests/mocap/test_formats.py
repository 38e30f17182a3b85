"""Mocap import: C3D / CSV / BVH round trips, cleaning (gaps, units, axes, filtering) and strike detection."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from warp_percussion.core.errors import UserError
from warp_percussion.mocap.bvh import read_bvh, write_bvh
from warp_percussion.mocap.c3d import read_c3d, write_c3d
from warp_percussion.mocap.captures import (
    JointAngleCapture,
    MarkerCapture,
    RigidBodyCapture,
    euler_to_matrix,
    matrix_to_euler,
)
from warp_percussion.mocap.cleaning import MocapWarning, lowpass, smooth_preserving_impacts
from warp_percussion.mocap.csv import read_csv, write_csv
from warp_percussion.mocap.strikes import find_strikes

#: Round-trip tolerance on positions [m] (0.1 mm).
POSITION_TOLERANCE = 1e-4
#: Round-trip tolerance on angles [rad].
ANGLE_TOLERANCE = 0.01
#: How far the filtered stroke minimum may move from the true one [m] (1 mm).
IMPACT_TOLERANCE = 1e-3
#: Least factor by which the filter must reduce noise away from impacts.
NOISE_REDUCTION = 3.0
#: Marker noise of the synthetic captures [m] (0.3 mm, a typical optical system).
NOISE = 3e-4
RATE = 250.0
HEAD_HEIGHT = 0.7


def markers(frames: int = 200, count: int = 3, seed: int = 0) -> MarkerCapture:
    """Smooth, arm-sized marker tracks [m] around a shoulder-height point."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames)[:, None, None] / RATE
    centre = np.array([0.3, 0.1, 1.2]) + rng.uniform(-0.2, 0.2, (1, count, 3))
    amplitude, frequency, phase = (rng.uniform(lo, hi, (1, count, 3)) for lo, hi in ((0.02, 0.2), (0.5, 3.0), (0, 6)))
    positions = centre + amplitude * np.sin(2 * np.pi * frequency * t + phase)
    return MarkerCapture(RATE, tuple(f"M{k}" for k in range(count)), positions, "synthetic")


def rigid_bodies(frames: int = 150, seed: int = 1) -> RigidBodyCapture:
    """Two bodies turning smoothly through large angles, with translations [m]."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames)[:, None, None] / RATE
    angles = rng.uniform(-1.2, 1.2, (1, 2, 3)) * np.sin(2 * np.pi * rng.uniform(0.5, 2, (1, 2, 3)) * t)
    translation = np.array([0.4, -0.1, 1.0]) + 0.1 * np.sin(2 * np.pi * t * rng.uniform(0.5, 2, (1, 2, 3)))
    rotation = Rotation.from_euler("XYZ", angles.reshape(-1, 3)).as_matrix().reshape(frames, 2, 3, 3)
    return RigidBodyCapture(RATE, ("stick", "hand"), translation, rotation, "synthetic")


def arm_skeleton(frames: int = 120, seed: int = 2) -> JointAngleCapture:
    """Shoulder -> elbow -> wrist -> stick chain [m], the stick ending in its tip, with smooth angles."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames)[:, None] / RATE
    channels = (("shoulder", "Z"), ("shoulder", "X"), ("shoulder", "Y"), ("elbow", "Y"), ("wrist", "X"), ("wrist", "Y"))
    angles = rng.uniform(-1.0, 1.0, (1, 6)) * np.sin(2 * np.pi * 2.0 * t + rng.uniform(0, 6, (1, 6)))
    return JointAngleCapture(
        rate=RATE,
        joints=("shoulder", "elbow", "wrist", "stick"),
        parents=(-1, 0, 1, 2),
        offsets=np.array([[0.0, -0.2, 1.4], [0.28, 0.0, 0.0], [0.27, 0.0, 0.0], [0.08, 0.0, 0.0]]),
        channels=channels,
        angles=angles,
        translations={"shoulder": np.array([0.0, -0.2, 1.4]) + 0.01 * np.sin(2 * np.pi * t * np.array([1.0, 0.5, 0.2]))},
        end_sites={"stick": np.array([0.27, 0.0, 0.0])},
        source="synthetic",
    )


def tukey_lobe(s: np.ndarray, edge: float) -> np.ndarray:
    """0 at s = 0 and 1, rising as a quarter sine over ``edge`` at each end, flat at 1 between."""
    return np.sin(0.5 * np.pi * np.clip(np.minimum(s, 1.0 - s) / edge, 0.0, 1.0))


def stroke_sequence(seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A clean tip track [m], shape (frames, 3), of strokes on a head at HEAD_HEIGHT, and the impact times [s].

    Strokes of 5-30 cm and 0.15-0.3 s between impacts (so the velocity reverses abruptly, and
    differently on each side), with one 0.8 s held pause in the air.
    """
    rng = np.random.default_rng(seed)
    intervals = rng.uniform(0.15, 0.3, 15)
    intervals[7] = 0.8
    impacts = 0.2 + np.concatenate(([0.0], np.cumsum(intervals)))
    t = np.arange(int((impacts[-1] + 0.2) * RATE)) / RATE
    knots = np.concatenate(([impacts[0] - 0.2], impacts, [impacts[-1] + 0.2]))
    segment = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
    s = (t - knots[segment]) / (knots[segment + 1] - knots[segment])
    lobe = np.where(segment == 8, tukey_lobe(s, 0.15), np.sin(np.pi * s))
    lobe = np.where(segment == 0, np.cos(0.5 * np.pi * s), np.where(segment == len(knots) - 2, np.sin(0.5 * np.pi * s), lobe))
    height = rng.uniform(0.05, 0.3, len(knots) - 1)[segment]
    tip = np.stack((0.35 + 0.02 * np.sin(np.pi * t), 0.05 * np.cos(0.7 * t), HEAD_HEIGHT + height * lobe), axis=1)
    return tip, impacts


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle [rad] of aᵀb for stacks of rotation matrices."""
    cos = (np.trace(np.swapaxes(a, -1, -2) @ b, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(cos, -1.0, 1.0))


# --------------------------------------------------------------------------------------------
# Round trips


def test_c3d_float_round_trip(tmp_path):
    """A float C3D written in mm reads back to the same labels, rate and tracks within 0.1 mm."""
    capture = markers()
    path = tmp_path / "take.c3d"
    write_c3d(path, capture, units="mm")
    back = read_c3d(path)
    assert back.labels == capture.labels and back.rate == pytest.approx(RATE)
    np.testing.assert_allclose(back.positions, capture.positions, atol=POSITION_TOLERANCE)


def test_c3d_int16_scaled_layout_and_values(tmp_path):
    """An int16 C3D (0.1 mm per count) has the spec's layout and reads back within 0.1 mm.

    The bytes are checked against the C3D spec directly (header key, Intel processor byte,
    positive scale, first X as a scaled integer at DATA_START), so reader and writer cannot
    agree on a wrong layout.
    """
    capture = markers(frames=60, count=2)
    path = tmp_path / "int.c3d"
    write_c3d(path, capture, units="mm", integer_scale=0.1)
    data = path.read_bytes()
    assert data[1] == 0x50 and data[(data[0] - 1) * 512 + 3] == 84
    assert struct.unpack_from("<f", data, 12)[0] == pytest.approx(0.1)
    data_start = struct.unpack_from("<H", data, 16)[0]
    first_x = struct.unpack_from("<h", data, (data_start - 1) * 512)[0]
    assert first_x == round(capture.positions[0, 0, 0] * 1000 / 0.1)
    assert len(data) == (data_start - 1) * 512 + 60 * 2 * 4 * 2
    back = read_c3d(path)
    np.testing.assert_allclose(back.positions, capture.positions, atol=POSITION_TOLERANCE)


def test_c3d_negative_residual_points_are_gaps(tmp_path):
    """Points stored with residual -1 are missing: filled when short (with a warning), NaN with max_gap=None."""
    capture = markers(frames=100, count=2)
    holed = capture.positions.copy()
    holed[40:43, 1] = np.nan
    path = tmp_path / "holes.c3d"
    write_c3d(path, MarkerCapture(RATE, capture.labels, holed))
    raw = read_c3d(path, max_gap=None)
    assert np.isnan(raw.positions[40:43, 1]).all() and np.isfinite(raw.positions[:, 0]).all()
    with pytest.warns(MocapWarning, match=r"marker 'M1'.*frames 40–42"):
        filled = read_c3d(path, markers=["M1"])
    assert filled.labels == ("M1",)
    np.testing.assert_allclose(filled.marker("M1"), capture.marker("M1"), atol=POSITION_TOLERANCE)


def test_csv_marker_round_trip_with_time_column(tmp_path):
    """Markers written to CSV (mm, time column) read back within 0.1 mm, the rate taken from the time column."""
    capture = markers()
    path = tmp_path / "markers.csv"
    columns = write_csv(path, capture, units="mm")
    back = read_csv(path, columns=columns, units="mm", time_column="time")
    assert back.rate == pytest.approx(RATE, rel=1e-6)
    np.testing.assert_allclose(back.positions, capture.positions, atol=POSITION_TOLERANCE)


def test_csv_rigid_body_round_trip_and_tip_offset(tmp_path):
    """Rigid bodies written to CSV (Euler XYZ degrees) read back within 0.1 mm / 0.01 rad, and so does a tip offset."""
    capture = rigid_bodies()
    path = tmp_path / "bodies.csv"
    columns = write_csv(path, capture, units="mm", rotation_order="XYZ", degrees=True)
    back = read_csv(path, columns=columns, units="mm", rate=RATE, rotation_order="XYZ")
    np.testing.assert_allclose(back.translation, capture.translation, atol=POSITION_TOLERANCE)
    assert angle_between(back.rotation, capture.rotation).max() < ANGLE_TOLERANCE
    offset = [0.0, 0.0, 0.3]
    np.testing.assert_allclose(back.point("stick", offset), capture.point("stick", offset), atol=POSITION_TOLERANCE)


def test_csv_quaternion_rigid_body_matches_scipy(tmp_path):
    """A hand-made CSV of quaternion (x, y, z, w) columns gives SciPy's rotation matrices."""
    capture = rigid_bodies(frames=40)
    rotations = Rotation.from_matrix(capture.rotation[:, 0])
    table = np.column_stack((capture.translation[:, 0] * 1000, rotations.as_quat()))
    path = tmp_path / "quat.csv"
    np.savetxt(path, table, delimiter=",", header="X,Y,Z,QX,QY,QZ,QW", comments="")
    back = read_csv(path, columns={"stick": ("X", "Y", "Z", "QX", "QY", "QZ", "QW")}, units="mm", rate=RATE)
    assert angle_between(back.rotation[:, 0], rotations.as_matrix()).max() < 1e-6


def test_euler_conventions_match_scipy():
    """Every intrinsic and extrinsic Tait–Bryan order agrees with SciPy and inverts exactly."""
    angles = np.random.default_rng(4).uniform(-1.4, 1.4, (20, 3))
    for order in ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX", "xyz", "xzy", "yxz", "yzx", "zxy", "zyx"):
        matrix = euler_to_matrix(angles, order=order)
        np.testing.assert_allclose(matrix, Rotation.from_euler(order, angles).as_matrix(), atol=1e-12)
        np.testing.assert_allclose(matrix_to_euler(matrix, order=order), angles, atol=1e-9)


def test_bvh_round_trip(tmp_path):
    """A skeleton written as y-up BVH in cm reads back to the same channels, angles (0.01 rad) and joint positions
    (0.1 mm); a joint that turns about one or two axes gets the others at zero (BVH readers such as Blender's
    take three rotation channels or none)."""
    capture = arm_skeleton()
    path = tmp_path / "arm.bvh"
    write_bvh(path, capture, units="cm", up_axis="y")
    back = read_bvh(path, units="cm", up_axis="y")
    assert back.joints == capture.joints and back.parents == capture.parents
    assert back.channels == (("shoulder", "Z"), ("shoulder", "X"), ("shoulder", "Y"), ("elbow", "Y"), ("elbow", "X"),
                             ("elbow", "Z"), ("wrist", "X"), ("wrist", "Y"), ("wrist", "Z"))
    given = [back.channels.index(channel) for channel in capture.channels]
    np.testing.assert_allclose(back.angles[:, given], capture.angles, atol=ANGLE_TOLERANCE)
    assert not np.delete(back.angles, given, axis=1).any()
    np.testing.assert_allclose(back.positions().positions, capture.positions().positions, atol=POSITION_TOLERANCE)


# --------------------------------------------------------------------------------------------
# Axes


def test_y_up_csv_becomes_z_up(tmp_path):
    """A y-up point (x, y, z) lands at world (x, -z, y); a left-handed z-up one at (x, -y, z)."""
    path = tmp_path / "yup.csv"
    path.write_text("px,py,pz\n100,200,300\n110,210,310\n")
    columns = {"p": ("px", "py", "pz")}
    y_up = read_csv(path, columns=columns, units="mm", rate=RATE, up_axis="y")
    np.testing.assert_allclose(y_up.positions[:, 0], [[0.1, -0.3, 0.2], [0.11, -0.31, 0.21]])
    left = read_csv(path, columns=columns, units="mm", rate=RATE, handedness="left")
    np.testing.assert_allclose(left.positions[:, 0], [[0.1, -0.2, 0.3], [0.11, -0.21, 0.31]])


def test_y_up_bvh_rotation_about_vertical(tmp_path):
    """In a y-up BVH, +90° about Y turns a bone along x toward -z; in the world that is about Z, toward +y."""
    path = tmp_path / "yup.bvh"
    path.write_text(
        "HIERARCHY\nROOT hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation\n"
        " End Site\n {\n  OFFSET 10 0 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.004\n1 2 3 0 90 0\n"
    )
    capture = read_bvh(path, units="cm", up_axis="y")
    assert capture.channels == (("hips", "X"), ("hips", "Z"), ("hips", "Y"))
    np.testing.assert_allclose(capture.translations["hips"][0], [0.01, -0.03, 0.02])
    np.testing.assert_allclose(capture.positions().marker("hips:end")[0], [0.01, -0.03 + 0.1, 0.02], atol=1e-12)


# --------------------------------------------------------------------------------------------
# Cleaning and errors


def write_marker_csv(path, capture: MarkerCapture, blank: slice) -> dict:
    """Write ``capture`` to CSV with marker M0's cells emptied over the frames ``blank``."""
    holed = capture.positions.copy()
    holed[blank, 0] = np.nan
    return write_csv(path, MarkerCapture(RATE, capture.labels, holed), units="mm")


def test_short_gap_is_filled_with_a_warning_naming_frames_and_columns(tmp_path):
    """A 3-frame run of empty cells is interpolated within 0.1 mm; the warning names its columns and frames."""
    capture = markers()
    path = tmp_path / "gap.csv"
    columns = write_marker_csv(path, capture, slice(50, 53))
    with pytest.warns(MocapWarning, match=r"M0_x, M0_y, M0_z.*frames 50–52 \(t = 0\.200–0\.208 s\)"):
        back = read_csv(path, columns=columns, units="mm", rate=RATE)
    np.testing.assert_allclose(back.positions, capture.positions, atol=POSITION_TOLERANCE)


def test_long_gap_is_refused_with_its_frame_range(tmp_path):
    """A 30-frame gap beyond max_gap = 10 raises a UserError naming the marker's columns and frames 100–129."""
    path = tmp_path / "long.csv"
    columns = write_marker_csv(path, markers(), slice(100, 130))
    with pytest.raises(UserError, match=r"long\.csv.*'M0' \(columns M0_x, M0_y, M0_z\): 30 frame\(s\), frames 100–129.*max_gap = 10"):
        read_csv(path, columns=columns, units="mm", rate=RATE, max_gap=10)


def test_gap_at_the_start_is_refused_and_frames_option_skips_it(tmp_path):
    """Missing first frames cannot be interpolated: refused with a hint, and readable with frames=(5, None)."""
    path = tmp_path / "edge.csv"
    columns = write_marker_csv(path, markers(), slice(0, 5))
    with pytest.raises(UserError, match=r"frames 0–4.*start of the capture.*frames=\(start, stop\)"):
        read_csv(path, columns=columns, units="mm", rate=RATE)
    assert read_csv(path, columns=columns, units="mm", rate=RATE, frames=(5, None)).frame_count == 195


def test_millimetres_read_as_metres_are_caught(tmp_path):
    """A capture in mm read as m (from units= or a wrong POINT:UNITS) is refused, suggesting units='mm'."""
    capture = markers()
    csv_path = tmp_path / "mm.csv"
    columns = write_csv(csv_path, capture, units="mm")
    with pytest.raises(UserError, match=r"mm\.csv: with units='m'.*look like millimetres: pass units='mm'"):
        read_csv(csv_path, columns=columns, units="m", rate=RATE)
    c3d_path = tmp_path / "mislabelled.c3d"
    write_c3d(c3d_path, MarkerCapture(RATE, capture.labels, capture.positions * 1000), units="m")
    with pytest.raises(UserError, match=r"POINT:UNITS = 'm'.*pass units='mm'"):
        read_c3d(c3d_path)
    np.testing.assert_allclose(read_c3d(c3d_path, units="mm").positions, capture.positions, atol=POSITION_TOLERANCE)


def test_missing_column_is_named_with_a_suggestion(tmp_path):
    """A column that is not in the file raises a UserError naming the file, the column, a close match and the columns present."""
    path = tmp_path / "cols.csv"
    write_csv(path, markers(count=1), units="mm")
    with pytest.raises(UserError, match=r"cols\.csv: no column 'M0_zz'\. Did you mean 'M0_z'\? The file has: 'time', 'M0_x'"):
        read_csv(path, columns={"tip": ("M0_x", "M0_y", "M0_zz")}, units="mm", rate=RATE)


# --------------------------------------------------------------------------------------------
# Filtering and strikes


def test_filter_keeps_impacts_sharp_and_removes_noise():
    """Cut at the impacts, the filter keeps each stroke minimum within 1 mm and cuts noise 3x elsewhere.

    Noise reduction is measured exactly, as the filtered noisy track minus the filtered clean one
    (the filter is linear for fixed cuts), at frames more than 25 ms from any impact. A plain
    low-pass filter, for contrast, rounds some stroke bottom off by more than 1 mm.
    """
    clean, impacts = stroke_sequence()
    noise = np.random.default_rng(5).normal(0.0, NOISE, clean.shape)
    detected = find_strikes(clean + noise, RATE).times
    filtered = smooth_preserving_impacts(clean + noise, RATE, impacts=detected)
    filtered_noise = filtered - smooth_preserving_impacts(clean, RATE, impacts=detected)

    frame = np.arange(clean.shape[0])
    near = np.abs(frame[:, None] - impacts[None, :] * RATE).min(axis=1) <= 0.025 * RATE
    assert noise[~near].std() / filtered_noise[~near].std() >= NOISE_REDUCTION
    windows = [slice(int(t * RATE) - 3, int(t * RATE) + 4) for t in impacts]
    bottom_error = [filtered[w, 2].min() - clean[w, 2].min() for w in windows]
    assert np.abs(bottom_error).max() <= IMPACT_TOLERANCE
    plain = lowpass(clean + noise, RATE, 12.0)
    assert max(plain[w, 2].min() - clean[w, 2].min() for w in windows) > IMPACT_TOLERANCE


def test_find_strikes_on_noisy_strokes():
    """Every stroke of a noisy sequence is found once, within one frame, and a held pause gives none."""
    clean, impacts = stroke_sequence()
    noisy = clean + np.random.default_rng(6).normal(0.0, NOISE, clean.shape)
    times, positions, indices = find_strikes(noisy, RATE, head_height=HEAD_HEIGHT)
    assert times.shape == impacts.shape
    assert np.abs(times - impacts).max() <= 1.0 / RATE
    assert np.abs(indices - impacts * RATE).max() <= 1.0
    assert np.abs(positions[:, 2] - HEAD_HEIGHT).max() < IMPACT_TOLERANCE
    assert find_strikes(noisy, RATE, head_height=HEAD_HEIGHT - 0.1).times.size == 0
