"""Cymbals as plates: dense inharmonic bow modes after Chladni's law, and a bell's few modes.

A free circular plate's mode with ``m`` nodal diameters and ``n`` nodal circles sounds near
``f_mn ∝ (m + 2n)^p`` (Chladni's law, ``p = 2`` for a flat plate; a domed cymbal's modes crowd
closer, ``p < 2``; docs/sound.md). Modes sharing ``m + 2n`` coincide in that law; a real cymbal's
doming, hammering and lathing split them, which :func:`plate_modes` reproduces with a fixed,
seeded spread so that every mode has its own frequency. The shapes that weight a strike at
``r / R = ρ`` are the free-edge membrane shapes ``J_m(j′_mn ρ) cos mθ`` (``j′`` the zeros of ``J_m′``):
largest at the edge, as on a plate with a free rim.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Plate", "plate_modes"]


@dataclass(frozen=True)
class Plate:
    """A cymbal: its bow's modes and its bell's.

    Attributes:
        radius: Radius [m].
        mass: Mass [kg]; each mode's modal mass is a quarter of it (the mean square of a unit
            shape over the plate, ≈ 1/4 for these shapes).
        lowest: Frequency of the lowest bow mode, (2, 0) [Hz].
        exponent: ``p`` of Chladni's law ``f_mn = lowest · ((m + 2n) / 2)^p``.
        spread: Relative spread of the split modes (±), dimensionless.
        mode_count: Bow modes kept (the lowest ones).
        decay_time: Amplitude decay time (1/e) of the lowest bow mode [s].
        decay_exponent: ``q`` in ``τ = decay_time · (lowest / f)^q``.
        bell: Bell mode frequencies [Hz] (empty: no bell modes).
        bell_decay_time: Amplitude decay time of the bell modes [s].
        seed: Seed of the mode splitting (a cymbal's own irregularities).
    """

    radius: float
    mass: float
    lowest: float
    exponent: float = 1.6
    spread: float = 0.04
    mode_count: int = 120
    decay_time: float = 3.0
    decay_exponent: float = 0.6
    bell: tuple[float, ...] = ()
    bell_decay_time: float = 4.0
    seed: int = 0


def plate_modes(plate: Plate, *, top: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The bow modes of a plate below ``top`` [Hz], in frequency order.

    Returns:
        ``(order, wavenumber, frequency)``: ``m`` (int), ``j′_mn`` (the shape's radial argument
        at the rim, dimensionless) and frequency [Hz], each shape (modes,), at most
        ``plate.mode_count`` modes.
    """
    import scipy.special

    rng = np.random.default_rng(plate.seed)
    top_index = 2.0 * (top / plate.lowest) ** (1.0 / plate.exponent)
    span = int(math.ceil(top_index)) + 1
    order, circles = np.meshgrid(np.arange(span), np.arange(span // 2 + 1), indexing="ij")
    order, circles = order.ravel(), circles.ravel()
    keep = (order + 2 * circles <= top_index) & ~((circles == 0) & (order < 2))
    order, circles = order[keep], circles[keep]
    split = 1.0 + plate.spread * rng.uniform(-1.0, 1.0, order.shape[0])
    frequency = plate.lowest * ((order + 2 * circles) / 2.0) ** plate.exponent * split
    sort = np.argsort(frequency)
    sort = sort[frequency[sort] < top][: plate.mode_count]
    order, circles, frequency = order[sort], circles[sort], frequency[sort]
    index = circles - (order == 0)  # jnp_zeros(0, ·) leaves out j′ = 0 (the rigid mode): (0, n) takes its n-th
    wavenumber = np.array([scipy.special.jnp_zeros(m, i + 1)[i] for m, i in zip(order, index)])
    return order.astype(np.int64), wavenumber, frequency
