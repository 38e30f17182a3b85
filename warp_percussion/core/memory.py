"""Memory budgets: what a command will allocate, estimated from its inputs before any work starts.

Every command adds up the large arrays it is about to allocate (simulation state and recording,
strike buffers, references, audio, image frames, stage samples) as an :class:`Estimate` and calls
:func:`check_memory`, which refuses a request over the limit with a :class:`UserError` that names
the keys driving the estimate, so ``-o variants=100000000`` ends at once with exit status 2
instead of in the OOM killer. The figures are upper bounds of the big arrays, not of every byte.
"""

from __future__ import annotations

import math
import os
import re
import sys
from dataclasses import dataclass

from .errors import UserError

__all__ = [
    "DEFAULT_FRACTION",
    "Estimate",
    "FLOAT",
    "REFERENCE_BUILD_COPIES",
    "REFERENCE_RATE",
    "RECORDED_FLOATS_PER_DOF",
    "RECORDED_FLOATS_PER_HAND",
    "RECORDING_COPIES",
    "audio_estimate",
    "available_memory",
    "check_memory",
    "format_bytes",
    "image_estimate",
    "memory_limit",
    "parse_size",
    "recorded_floats",
    "reference_floats",
    "simulation_estimate",
    "stage_estimate",
]

DEFAULT_FRACTION = 0.5
"""Share of the available memory (``MemAvailable``) a command may plan to use by default."""
FLOAT = 4
"""Bytes of a float32, as Warp stores every array [bytes]."""
RECORDING_COPIES = 3
"""A recording lives on the device, as host numpy arrays and in the derived metrics and files."""
RECORDED_FLOATS_PER_DOF = 11
"""q, qd, tau, q_ref (one each), body_pos (3) and body_rot (4) per DOF and frame."""
RECORDED_FLOATS_PER_HAND = 12
"""tip, tip_ref, butt and contact_force (3 each) per hand and frame."""


def recorded_floats(dof: int, hands: int) -> int:
    """Floats a recording holds per variant and frame."""
    return RECORDED_FLOATS_PER_DOF * dof + RECORDED_FLOATS_PER_HAND * hands


def reference_floats(dof: int, hands: int) -> int:
    """Floats a reference holds per frame: joint angles and tips."""
    return dof + 3 * hands


@dataclass(frozen=True)
class Estimate:
    """The big allocations of a request: ``parts`` name -> bytes (floats: a huge request must not
    overflow), and the keys or options that drive them."""

    parts: dict
    drivers: str

    @property
    def total(self) -> float:
        """All parts [bytes], at most the largest float (parts near it must not sum to infinity)."""
        return _capped(sum(self.parts.values()))

    def __add__(self, other: Estimate) -> Estimate:
        parts = dict(self.parts)
        for name, size in other.parts.items():
            parts[name] = _capped(parts.get(name, 0.0) + size)
        drivers = ", ".join(dict.fromkeys(f"{self.drivers}, {other.drivers}".split(", ")))
        return Estimate(parts, drivers)


def _capped(size: float) -> float:
    """``size`` [bytes] as a finite float: sums of huge requests stay comparable and printable."""
    return min(float(size), sys.float_info.max)


def available_memory() -> int:
    """Memory the system can give without swapping [bytes] (``MemAvailable``, else free pages)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


_SIZE = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:e[+-]?\d+)?)\s*([kmgt]?)(i?b)?\s*$", re.IGNORECASE)


def parse_size(text: str) -> int:
    """``"4G"``, ``"512MiB"``, ``"1.5g"``, ``"1000000"`` -> bytes (K, M, G, T are powers of 1024);
    an ``argparse`` type for ``--max-memory``."""
    import argparse

    match = _SIZE.match(str(text))
    if not match:
        raise argparse.ArgumentTypeError(f"expected a size such as 4G, 512M or 1000000 (bytes), found {text!r}")
    size = float(match.group(1)) * 1024 ** " kmgt".index(match.group(2).lower() or " ")
    if not 0 < size < 2**62:
        raise argparse.ArgumentTypeError(f"expected a size > 0, found {text!r}")
    return int(size)


def memory_limit(max_memory: int | None) -> int:
    """The limit [bytes]: ``max_memory`` if given, else :data:`DEFAULT_FRACTION` of the available memory."""
    return int(max_memory) if max_memory else int(DEFAULT_FRACTION * available_memory())


def check_memory(estimate: Estimate, limit: int, what: str) -> None:
    """Refuse ``estimate`` over ``limit`` [bytes] with a message naming its parts and drivers."""
    if estimate.total <= limit:
        return
    parts = ", ".join(f"{name} {format_bytes(size)}" for name, size in
                      sorted(estimate.parts.items(), key=lambda kv: -kv[1]) if size >= 0.01 * estimate.total)
    raise UserError(f"{what}: would need about {format_bytes(estimate.total)} ({parts}), over the limit of "
                    f"{format_bytes(limit)}; driven by {estimate.drivers}: lower them, or raise --max-memory "
                    f"(default {DEFAULT_FRACTION:.0%} of the available memory)")


def format_bytes(size: float) -> str:
    """``3.2e9`` -> ``"2.98 GiB"``."""
    if not math.isfinite(size):
        return "an unbounded amount"
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if size < 1024:
            return f"{size:.3g} {unit}"
        size /= 1024
    return f"{size:.3g} EiB"


REFERENCE_RATE = 1000.0
"""Sampling rate [Hz] memory is planned for a reference at (references are sampled at up to 1 kHz)."""
REFERENCE_BUILD_COPIES = {"stroke": 40, "performer": 4}
"""Copies of a generated reference's frames (float64) that building it holds at once, by
``reference.kind``, from peak resident memory at 50 and 200 kHz: the built-in stroke's forward
kinematics of every frame about 3 kB a frame for 7 DOF and one hand (37 copies), the performer's
paths and batched IK about 100 B a frame and reference (1.3 copies)."""


def simulation_estimate(variants: float, duration: float, dt: float, record_rate: float, dof: int, hands: int,
                        strike_capacity: float, force_window: float, contact_substeps: int,
                        *, drivers: str = "variants, sim.duration, sim.record_rate", references: float = 1,
                        reference_frames: float | None = None, generated: float = 0, kind: str = "file") -> Estimate:
    """A batch's state, recording, strike buffers and ``references`` distinct references of
    ``reference_frames`` frames each (default: ``duration`` at :data:`REFERENCE_RATE`), ``generated``
    of them built here, of reference ``kind`` (:data:`REFERENCE_BUILD_COPIES`) [bytes], from the scenario's numbers (see
    :class:`~warp_percussion.types.Recording` and ``StrikeBuffers``)."""
    frames = duration * min(record_rate, 1.0 / dt) + 1
    per_frame = recorded_floats(dof, hands)
    window = force_window * contact_substeps / dt
    event_floats = 16  # the fields of one StrikeEvent
    reference_frames = duration * REFERENCE_RATE + 1 if reference_frames is None else reference_frames
    reference_bytes = reference_frames * reference_floats(dof, hands) * 8
    return Estimate({
        "recording": RECORDING_COPIES * variants * frames * per_frame * FLOAT,
        "strike buffers": 2 * variants * hands * strike_capacity * (window + event_floats) * FLOAT,
        "state": variants * (40 * dof + 64 * hands) * FLOAT,
        "references": references * reference_bytes,
        "building references": generated * REFERENCE_BUILD_COPIES.get(kind, 0) * reference_bytes,
    }, drivers)


def audio_estimate(variants: float, seconds: float, sample_rate: float, modes: float, drivers: str) -> Estimate:
    """Synthesised sound [bytes]: each variant's float64 signal, its scaled copy and WAV bytes, and
    one variant's modal responses."""
    samples = seconds * sample_rate
    return Estimate({"audio": variants * samples * (8 + 8 + 4) + modes * samples * 8 * 2}, drivers)


def image_estimate(width: float, height: float, views: float, frames: float, drivers: str) -> Estimate:
    """Rendered images [bytes]: the render window's buffers (RGBA, depth, a few copies) and the
    frames of an animation."""
    pixels = width * height * views
    return Estimate({"images": pixels * 4 * 8 + min(frames, 2.0) * pixels * 3}, drivers)


def stage_estimate(variants: float, frames: float, dof: int, hands: int, drivers: str) -> Estimate:
    """A USD stage of time samples [bytes]: a transform (about 100 bytes as samples, twice as text)
    per body, stick and marker, per frame and variant."""
    return Estimate({"stage": variants * frames * (dof + 4 * hands) * 200}, drivers)
