"""Time-indexed reference gestures: what the character is asked to perform.

A :class:`Reference` is what a motion capture (or the synthetic performer) provides: joint angles
for the joint ("ID") mode, stick-tip positions for the hybrid ("IK + ID") mode, and the list of
strikes the performer intended. Frames are uniformly sampled at ``rate`` (250 Hz for the captures
this field uses); the simulator interpolates linearly to its own time step.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..core.errors import UserError
from ..core.files import atomic_write

__all__ = ["REFERENCE_ARRAYS", "IntendedStrikes", "Reference", "load_reference", "sample_frames", "save_reference"]


def sample_frames(values: np.ndarray, rate: float, time) -> np.ndarray:
    """Frames ``values`` (frame_count, ...) sampled at ``rate`` [Hz], linearly interpolated at ``time``
    [s] (scalar or (k,)) and clamped to the first and last frame. Shape ``time.shape + values.shape[1:]``."""
    u = np.asarray(time, dtype=np.float64) * rate
    i0 = np.clip(np.floor(u).astype(int), 0, values.shape[0] - 2)
    blend = np.clip(u - i0, 0.0, 1.0).reshape(u.shape + (1,) * (values.ndim - 1))
    return (1.0 - blend) * values[i0] + blend * values[i0 + 1]


@dataclass(frozen=True)
class IntendedStrikes:
    """The strikes a reference means to play.

    Attributes:
        time: Intended impact times [s], shape (strike_count,), ascending per hand.
        position: Intended impact points in the world frame [m], shape (strike_count, 3).
        hand: Hand index of each strike (0 = right, 1 = left), shape (strike_count,).
        velocity: Intended normal striking speed [m/s] (positive toward the head), shape
            (strike_count,); NaN where unknown.
    """

    time: np.ndarray
    position: np.ndarray
    hand: np.ndarray
    velocity: np.ndarray

    @staticmethod
    def empty() -> IntendedStrikes:
        return IntendedStrikes(
            time=np.zeros(0), position=np.zeros((0, 3)), hand=np.zeros(0, np.int32), velocity=np.zeros(0)
        )

    @property
    def count(self) -> int:
        return int(self.time.shape[0])

    def __repr__(self) -> str:
        span = f", {self.time.min():.3f}-{self.time.max():.3f} s" if self.count else ""
        return f"<IntendedStrikes: {self.count} strike(s){span}>"


@dataclass(frozen=True)
class Reference:
    """A uniformly sampled gesture.

    Attributes:
        rate: Capture rate [Hz].
        q: Joint angles [rad], shape (frame_count, dof_count); passive DOF hold their rest value.
        tip: Stick-tip positions in the world frame [m], shape (frame_count, hand_count, 3).
        butt: Stick-butt positions [m], shape (frame_count, hand_count, 3), or None.
        strikes: The intended strikes.
        name: A label for reports.
        meta: Free-form provenance (performer parameters, importer options, ...).
    """

    rate: float
    q: np.ndarray
    tip: np.ndarray
    butt: np.ndarray | None = None
    strikes: IntendedStrikes = field(default_factory=IntendedStrikes.empty)
    name: str = "reference"
    meta: dict = field(default_factory=dict)

    @property
    def frame_count(self) -> int:
        return int(self.q.shape[0])

    def __repr__(self) -> str:
        """One line, as :class:`~warp_percussion.pipeline.run.RunResult`'s (the arrays are its attributes)."""
        butt = ", butt tracked" if self.butt is not None else ""
        return (f"<Reference {self.name!r}: {self.frame_count} frame(s) at {self.rate:g} Hz ({self.duration:.3f} s), "
                f"{self.hand_count} hand(s), {self.q.shape[1]} DOF, {self.strikes.count} intended strike(s){butt}>")

    @property
    def duration(self) -> float:
        """Time of the last frame [s]."""
        return (self.frame_count - 1) / self.rate

    @property
    def hand_count(self) -> int:
        return int(self.tip.shape[1])

    @property
    def time(self) -> np.ndarray:
        """Frame times [s], shape (frame_count,)."""
        return np.arange(self.frame_count) / self.rate

    def q_at(self, time) -> np.ndarray:
        """Joint angles [rad] at ``time`` [s] (scalar or (k,)) by :func:`sample_frames`: the same rule
        the step kernel uses. Shape (..., dof_count)."""
        return sample_frames(self.q, self.rate, time)

    def with_(self, **changes) -> Reference:
        """A copy with some fields replaced."""
        return replace(self, **changes)

    def validate(self, *, dof_count: int, duration: float, source: str = "reference") -> None:
        """Raise :class:`UserError` unless this reference can drive a run of ``duration`` seconds."""
        if not np.isfinite(self.rate) or self.rate <= 0:
            raise UserError(f"{source}: capture rate must be a positive number of Hz, got {self.rate}")
        if self.q.ndim != 2 or self.q.shape[1] != dof_count:
            raise UserError(
                f"{source}: joint angles must have shape (frames, {dof_count}), got {tuple(self.q.shape)}"
            )
        if self.tip.ndim != 3 or self.tip.shape[0] != self.frame_count or self.tip.shape[2] != 3:
            raise UserError(
                f"{source}: tip positions must have shape ({self.frame_count}, hands, 3), got {tuple(self.tip.shape)}"
            )
        for label, values in (("joint angles", self.q), ("tip positions", self.tip)):
            bad = ~np.isfinite(values.reshape(self.frame_count, -1)).all(axis=1)
            if bad.any():
                frames = np.flatnonzero(bad)
                raise UserError(
                    f"{source}: {label} contain NaN or infinite values at {frames.size} frame(s), "
                    f"first at frame {frames[0]} (t = {frames[0] / self.rate:.4f} s)"
                )
        if self.frame_count < 2 or self.duration + 1e-9 < duration:
            raise UserError(
                f"{source}: reference lasts {max(self.duration, 0.0):.4f} s ({self.frame_count} frames at "
                f"{self.rate:g} Hz) but the run needs {duration:.4f} s; shorten sim.duration (or leave it out "
                f"to play the whole reference) or extend the reference"
            )


def save_reference(reference: Reference, path) -> Path:
    """Write ``reference`` as an ``.npz`` that :func:`load_reference` reads back (whole or not at all;
    like :func:`numpy.savez`, ``.npz`` is appended to a path without it); returns the path written."""
    s = reference.strikes
    arrays = {
        "rate": np.array(reference.rate),
        "q": reference.q,
        "tip": reference.tip,
        "strike_time": s.time,
        "strike_position": s.position,
        "strike_hand": s.hand,
        "strike_velocity": s.velocity,
        "name": np.array(reference.name),
        "meta": np.array(json.dumps(reference.meta)),
    }
    if reference.butt is not None:
        arrays["butt"] = reference.butt
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    return atomic_write(path, lambda f: np.savez_compressed(f, **arrays))


def load_reference(path) -> Reference:
    """Read a reference written by :func:`save_reference` (or ``warp-percussion import-mocap``), its
    arrays checked against each other (:data:`REFERENCE_ARRAYS`: shapes that agree, finite numbers,
    strikes of its hands inside its frames, ascending per hand).

    Raises:
        UserError: A missing file, a folder, a file that is not a ``.npz`` (zip) archive, or arrays
            that are missing or disagree, naming the file and the array.
    """
    path = Path(path)
    shown = f"reference file {str(path)!r}"
    if path.is_dir():
        raise UserError(f"{shown}: expected a .npz file, found a folder")
    if not path.is_file():
        raise UserError(f"{shown} does not exist")
    with open(path, "rb") as f:
        head = f.read(4)
    if head not in (b"PK\x03\x04", b"PK\x05\x06"):
        found = "an empty file" if not head else f"a file starting with {head!r}"
        raise UserError(f"{shown} is not a warp-percussion reference: expected a .npz (zip) archive, found {found}")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
        raise UserError(f"{shown} is not a warp-percussion reference: {exc}") from None
    _check_arrays(arrays, shown)
    try:
        meta = json.loads(str(arrays["meta"]))
    except ValueError:
        meta = None
    if not isinstance(meta, dict):
        raise UserError(f"{shown}: 'meta': expected a JSON object (text), found {str(arrays['meta'])[:40]!r}")
    return Reference(
        rate=float(arrays["rate"]),
        q=arrays["q"],
        tip=arrays["tip"],
        butt=arrays.get("butt"),
        strikes=IntendedStrikes(time=arrays["strike_time"], position=arrays["strike_position"],
                                hand=arrays["strike_hand"], velocity=arrays["strike_velocity"]),
        name=str(arrays["name"]),
        meta=meta,
    )


REFERENCE_ARRAYS = {
    "rate": (), "q": ("frames", "dofs"), "tip": ("frames", "hands", 3), "butt": ("frames", "hands", 3),
    "strike_time": ("strikes",), "strike_position": ("strikes", 3), "strike_hand": ("strikes",),
    "strike_velocity": ("strikes",), "name": (), "meta": (),
}
"""The arrays of a reference file and their axes: a count (arrays naming one agree on it) or a
fixed length; ``butt`` is optional, ``name`` and ``meta`` (JSON) are text."""


def _check_arrays(arrays: dict, shown: str) -> None:
    """Refuse reference arrays that :func:`load_reference` cannot trust, naming ``shown`` and the array."""
    missing = [k for k in REFERENCE_ARRAYS if k not in arrays and k != "butt"]
    if missing:
        raise UserError(f"{shown} is not a warp-percussion reference: missing array(s) {', '.join(missing)}; "
                        f"found {', '.join(sorted(arrays)) or 'none'}")
    sizes: dict[str, int] = {}
    for key, axes in REFERENCE_ARRAYS.items():
        value = arrays.get(key)
        if value is None:
            continue
        text = key in ("name", "meta")
        fits = value.ndim == len(axes) and all(a == n if isinstance(a, int) else sizes.setdefault(a, n) == n
                                               for a, n in zip(axes, value.shape))
        if not fits or (value.dtype.kind == "U") != text or (not text and value.dtype.kind not in "biuf"):
            expected = "text" if text else f"numbers of shape ({', '.join(map(str, axes))})"
            raise UserError(f"{shown}: {key!r}: expected {expected}, found {value.dtype} shape {value.shape} "
                            f"(so far {', '.join(f'{a} = {n}' for a, n in sizes.items())})")
    rate = float(arrays["rate"])
    if not (np.isfinite(rate) and rate > 0):
        raise UserError(f"{shown}: 'rate': expected a positive number of Hz, found {rate}")
    if sizes["frames"] < 2:
        raise UserError(f"{shown}: 'q': expected at least 2 frames, found {sizes['frames']}")
    for key in ("q", "tip", "butt", "strike_time", "strike_position", "strike_velocity"):
        value = arrays.get(key)
        bad = None if value is None else np.isinf(value) if key == "strike_velocity" else ~np.isfinite(value)
        if bad is not None and bad.any() and key in ("q", "tip", "butt"):
            frames = np.flatnonzero(bad.reshape(len(bad), -1).any(axis=1))
            raise UserError(f"{shown}: {key!r}: NaN or infinite values at {frames.size} frame(s), first at frame "
                            f"{frames[0]} (t = {frames[0] / rate:.4f} s); expected finite numbers")
        if bad is not None and bad.any():
            where = np.unravel_index(int(np.flatnonzero(bad)[0]), value.shape)
            raise UserError(f"{shown}: {key!r} holds {value[where]} at index {list(map(int, where))}; expected "
                            "finite numbers" + (" (NaN where unknown)" if key == "strike_velocity" else ""))
    hand, time = arrays["strike_hand"], arrays["strike_time"]
    duration = (sizes["frames"] - 1) / rate
    checks = (("strike_hand", (hand >= 0) & (hand < sizes["hands"]) & (hand == np.round(hand)),
               f"a hand index in 0-{sizes['hands'] - 1}"),
              ("strike_time", (time >= 0) & (time <= duration + 1e-9), f"a time inside the take, 0-{duration:g} s"))
    for key, ok, expected in checks:
        if not ok.all():
            k = int(np.flatnonzero(~ok)[0])
            raise UserError(f"{shown}: {key!r} holds {arrays[key][k]} at index {k}; expected {expected}")
    for h in np.unique(hand):
        backward = np.flatnonzero(np.diff(time[hand == h]) < 0)
        if backward.size:
            raise UserError(f"{shown}: 'strike_time' of hand {int(h)} goes back in time after "
                            f"{time[hand == h][backward[0]]:g} s; expected ascending strike times per hand")
