"""Drum heads as circular membranes: modes, presets and the host side of the modal kernels.

A :class:`Membrane` describes one drum head (or a sweep of them: its tuning, damping and density
may be arrays over variants). Mode ``(m, n)`` (``m`` nodal diameters, ``n`` nodal circles counting
the rim) has frequency ``f₀₁ · j_mn / j₀₁`` — or ``f₀₁ · ratio`` with measured ratios — and shape
``J_m(j_mn r / R) cos m(θ − θ₀)``; ``j_mn`` is the n-th positive zero of ``J_m``.

:func:`mode_table` turns one membrane or a list of them (one per variant) into per-variant mode
arrays; :func:`step_coefficients` gives the exact discrete-time step of each mode (used by the
audio synthesis at the audio rate and by :class:`MembraneModel` at the simulation step), and
:class:`MembraneModel` holds what the simulator needs to step the head with the contact (two-way
coupling, see :mod:`warp_percussion.kernels.modal`).

Bessel zeros and ``J_m`` on the host come from SciPy, imported lazily.
"""

from __future__ import annotations

import functools
import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import warp as wp

from ..core.errors import UserError
from ..core.units import INCH
from ..kernels import modal

__all__ = [
    "J01",
    "MYLAR_HEAD_DENSITY",
    "Membrane",
    "MembraneModel",
    "ModeTable",
    "PRESETS",
    "TIMPANO_MODES",
    "TIMPANO_RATIOS_TO_PRINCIPAL",
    "TUNING_KEYS",
    "bessel_zero",
    "drum_membrane",
    "lowest_modes",
    "membrane_model",
    "mode_table",
    "snare",
    "step_coefficients",
    "timpano",
    "tom",
]

"""One inch [m]."""

J01 = 2.404825557695773
"""First zero of J₀, ``j₀₁``."""

MYLAR_HEAD_DENSITY = 0.26
"""Areal density of a single-ply 10-mil (0.25 mm) Mylar head [kg/m²]."""


def _scipy_special():
    try:
        import scipy.special
    except ImportError as error:  # pragma: no cover - scipy ships with the test extra
        raise UserError("membrane modes need SciPy for Bessel zeros: pip install scipy") from error
    return scipy.special


@functools.cache
def bessel_zero(order: int, index: int) -> float:
    """The ``index``-th positive zero ``j_mn`` of ``J_order`` (``index`` counts from 1)."""
    return float(_scipy_special().jn_zeros(order, index)[index - 1])


@functools.cache
def lowest_modes(count: int) -> tuple[tuple[int, int], ...]:
    """The ``count`` lowest-frequency modes ``(m, n)`` of an ideal membrane, in frequency order.

    ``j_mn`` grows with both ``m`` and ``n``, so the next mode is always the successor ``(m, n + 1)``
    or ``(m + 1, 1)`` of one already taken: a heap walks them in order.
    """
    if count < 1:
        raise UserError(f"a membrane needs at least one mode, got mode count {count}")
    frontier = [(bessel_zero(0, 1), 0, 1)]
    modes = []
    while len(modes) < count:
        _, m, n = heapq.heappop(frontier)
        modes.append((m, n))
        heapq.heappush(frontier, (bessel_zero(m, n + 1), m, n + 1))
        if n == 1:
            heapq.heappush(frontier, (bessel_zero(m + 1, 1), m + 1, 1))
    return tuple(modes)


_SWEPT_FIELDS = ("fundamental", "decay_time", "areal_density")
"""Membrane fields that may be arrays over variants."""

_PER_MODE_FIELDS = ("frequency_ratios", "decay_scale", "radiation")
"""Membrane fields with one value per mode (or None)."""

TUNING_KEYS = ("fundamental", "tension", "decay_time", "modes")
"""The retuning keywords of :func:`drum_membrane` (a scenario's ``[drum]`` keys and the audio overrides)."""


def _per_variant(value, label: str) -> np.ndarray:
    array = np.atleast_1d(np.asarray(value, dtype=np.float64))
    if array.ndim != 1 or array.size == 0:
        raise UserError(f"membrane {label} must be a number or a 1-D array over variants, got shape {array.shape}")
    if not np.all(np.isfinite(array)) or np.any(array <= 0):
        raise UserError(f"membrane {label} must be positive and finite, got {value}")
    return array


@dataclass(frozen=True)
class Membrane:
    """A circular drum head, or a sweep of heads that share geometry and mode list.

    Attributes:
        radius: Head radius ``R`` [m].
        fundamental: Frequency of the (0, 1) mode ``f₀₁`` [Hz]; a number, or an array of shape
            (variant_count,) to sweep the tuning.
        modes: The modes ``(m, n)`` to simulate, or a count (the lowest that many ideal modes).
        decay_time: Amplitude decay time ``τ₀₁`` (1/e) of the (0, 1) mode [s]; a number or
            shape (variant_count,).
        decay_exponent: ``p`` in the decay law ``τ_mn = τ₀₁ · (f₀₁ / f_mn)^p · scale_mn``.
        areal_density: Surface density ``σ`` of the head [kg/m²] (with any air loading folded
            in); a number or shape (variant_count,). Sets the modal masses.
        frequency_ratios: Measured ``f_mn / f₀₁`` overriding the ideal ``j_mn / j₀₁``, one per
            mode, or None.
        decay_scale: Per-mode factors on the decay law (e.g. a strongly radiating mode), one
            per mode, or None.
        radiation: Per-mode weights of the modes in the radiated signal, one per mode, or None
            for all 1.
        name: A label for reports.
    """

    radius: float
    fundamental: float | np.ndarray
    modes: int | tuple[tuple[int, int], ...] = 10
    decay_time: float | np.ndarray = 0.5
    decay_exponent: float = 1.0
    areal_density: float | np.ndarray = MYLAR_HEAD_DENSITY
    frequency_ratios: tuple[float, ...] | None = None
    decay_scale: tuple[float, ...] | None = None
    radiation: tuple[float, ...] | None = None
    name: str = "membrane"

    def __post_init__(self):
        if isinstance(self.modes, (int, np.integer)):
            object.__setattr__(self, "modes", lowest_modes(int(self.modes)))
        modes = tuple((int(m), int(n)) for m, n in self.modes)
        if not modes or any(m < 0 or n < 1 for m, n in modes):
            raise UserError(f"membrane {self.name}: modes must be (m >= 0, n >= 1) pairs, got {self.modes}")
        object.__setattr__(self, "modes", modes)
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise UserError(f"membrane {self.name}: radius must be positive [m], got {self.radius}")
        counts = {label: _per_variant(getattr(self, label), label).size for label in _SWEPT_FIELDS}
        swept = {size for size in counts.values() if size > 1}
        if len(swept) > 1:
            raise UserError(f"membrane {self.name}: per-variant arrays differ in length: {counts}")
        for label in _PER_MODE_FIELDS:
            values = getattr(self, label)
            if values is None:
                continue
            values = tuple(float(value) for value in values)
            if len(values) != len(modes) or not all(math.isfinite(value) for value in values):
                raise UserError(
                    f"membrane {self.name}: {label} needs {len(modes)} finite values (one per mode), got {values}"
                )
            if label != "radiation" and min(values) <= 0:
                raise UserError(f"membrane {self.name}: {label} must be positive, got {values}")
            object.__setattr__(self, label, values)

    @classmethod
    def from_tension(
        cls,
        radius: float,
        tension: float | np.ndarray,
        *,
        areal_density: float | np.ndarray = MYLAR_HEAD_DENSITY,
        **fields,
    ) -> Membrane:
        """A head tuned by tension: ``f₀₁ = j₀₁ / (2πR) · sqrt(T / σ)``.

        Args:
            radius: Head radius [m].
            tension: Membrane tension ``T`` [N/m], a number or shape (variant_count,).
            areal_density: ``σ`` [kg/m²], a number or shape (variant_count,).
            **fields: The other :class:`Membrane` fields.
        """
        fundamental = _fundamental_from_tension(radius, tension, areal_density)
        if fundamental.size == 1:
            fundamental = float(fundamental[0])
        return cls(radius=radius, fundamental=fundamental, areal_density=areal_density, **fields)

    @property
    def variant_count(self) -> int:
        """Length of the per-variant arrays (1 when every parameter is a number)."""
        return max(_per_variant(getattr(self, label), label).size for label in _SWEPT_FIELDS)

    @property
    def mode_count(self) -> int:
        return len(self.modes)

    @property
    def tension(self) -> np.ndarray:
        """Membrane tension ``T = σ (2πR f₀₁ / j₀₁)²`` [N/m], shape (variant_count,)."""
        return self._column("areal_density") * (2.0 * math.pi * self.radius * self._column("fundamental") / J01) ** 2

    def mode_ratios(self) -> np.ndarray:
        """``f_mn / f₀₁`` of each mode, shape (mode_count,)."""
        if self.frequency_ratios is not None:
            return np.asarray(self.frequency_ratios)
        return np.array([bessel_zero(m, n) for m, n in self.modes]) / J01

    def mode_frequencies(self) -> np.ndarray:
        """Mode frequencies [Hz] (the damped, audible ones), shape (variant_count, mode_count)."""
        return self._column("fundamental")[:, None] * self.mode_ratios()[None, :]

    def mode_decay_times(self) -> np.ndarray:
        """Amplitude decay times (1/e) of the modes [s], shape (variant_count, mode_count)."""
        scale = np.ones(self.mode_count) if self.decay_scale is None else np.asarray(self.decay_scale)
        law = self.mode_ratios() ** -self.decay_exponent * scale
        return self._column("decay_time")[:, None] * law[None, :]

    def modal_masses(self) -> np.ndarray:
        """Modal masses ``M_mn = σ ∫ φ_mn² dA`` [kg] of the shapes ``J_m(j_mn r/R) cos mθ``.

        ``M_mn = σ R² J_{m+1}(j_mn)² · π / (2 if m ≥ 1 else 1)``; shape (variant_count, mode_count).
        """
        special = _scipy_special()
        per_mode = np.array(
            [
                self.radius**2 * special.jv(m + 1, bessel_zero(m, n)) ** 2 * math.pi / (2.0 if m else 1.0)
                for m, n in self.modes
            ]
        )
        return self._column("areal_density")[:, None] * per_mode[None, :]

    def take(self, variants: np.ndarray) -> Membrane:
        """The sweep restricted (or repeated) to the given variant indices, shape (count,)."""
        variants = np.asarray(variants, dtype=np.int64)
        return replace(self, **{label: self._column(label)[variants] for label in _SWEPT_FIELDS})

    def _column(self, label: str) -> np.ndarray:
        """A per-variant parameter broadcast to shape (variant_count,)."""
        return np.broadcast_to(_per_variant(getattr(self, label), label), (self.variant_count,))


def _fundamental_from_tension(radius: float, tension, areal_density) -> np.ndarray:
    """``f₀₁ = j₀₁ / (2πR) · sqrt(T / σ)`` [Hz] for tension ``T`` [N/m] and areal density ``σ``
    [kg/m²], each a number or shape (variant_count,); shape (variant_count,)."""
    tension = _per_variant(tension, "tension")
    density = _per_variant(areal_density, "areal_density")
    return J01 / (2.0 * math.pi * radius) * np.sqrt(tension / density)


def snare(*, fundamental: float | np.ndarray = 330.0, decay_time: float | np.ndarray = 0.3, **fields) -> Membrane:
    """A 14-inch snare batter head (R = 0.1778 m), tuned medium-tight, short decay (no snare wires).

    ``fundamental`` [Hz] and ``decay_time`` [s] may be arrays over variants; ``**fields`` are other
    :class:`Membrane` fields (e.g. ``modes``).
    """
    return Membrane(radius=7 * INCH, fundamental=fundamental, decay_time=decay_time, name="snare", **fields)


def tom(*, fundamental: float | np.ndarray = 150.0, decay_time: float | np.ndarray = 0.6, **fields) -> Membrane:
    """A 12-inch tom head (R = 0.1524 m), ringing longer than the snare; arguments as for :func:`snare`."""
    return Membrane(radius=6 * INCH, fundamental=fundamental, decay_time=decay_time, name="tom", **fields)


TIMPANO_MODES = ((0, 1), (1, 1), (2, 1), (3, 1), (4, 1), (5, 1))
"""The timpano preset's modes: the damped (0, 1) and the five 'preferred' modes."""

TIMPANO_RATIOS_TO_PRINCIPAL = (0.85, 1.0, 1.50, 1.98, 2.44, 2.88)
"""Approximate mode frequencies of a 26-inch kettledrum relative to its principal (1, 1) mode,
after Rossing's measurements: air loading and the kettle bring (1, 1), (2, 1), (3, 1) near 2 : 3 : 4."""


def timpano(*, principal: float | np.ndarray = 146.8, decay_time: float | np.ndarray = 2.0, **fields) -> Membrane:
    """A 26-inch timpano (R = 0.3302 m) with measured (air-loaded, kettle) mode ratios.

    Args:
        principal: Frequency of the (1, 1) mode, the pitch one hears [Hz] (default D3); a number
            or shape (variant_count,).
        decay_time: ``τ₀₁`` of the decay law before the (0, 1) mode's strong radiation damping
            (its ``decay_scale`` of 0.1) [s].
        **fields: Other :class:`Membrane` fields.
    """
    ratios = np.asarray(TIMPANO_RATIOS_TO_PRINCIPAL) / TIMPANO_RATIOS_TO_PRINCIPAL[0]
    fields.setdefault("decay_exponent", 0.5)
    fields.setdefault("decay_scale", (0.1, 1.0, 1.0, 1.0, 1.0, 1.0))
    return Membrane(
        radius=13 * INCH,
        fundamental=np.multiply(principal, TIMPANO_RATIOS_TO_PRINCIPAL[0]),
        modes=TIMPANO_MODES,
        decay_time=decay_time,
        frequency_ratios=tuple(ratios),
        name="timpano",
        **fields,
    )


PRESETS = {"snare": snare, "tom": tom, "timpano": timpano}
"""Membrane presets by name."""


def drum_membrane(
    preset: str,
    radius: float,
    *,
    fundamental: float | None = None,
    tension: float | None = None,
    decay_time: float | None = None,
    modes: int | None = None,
) -> Membrane:
    """The head of a drum: membrane ``preset`` sized to the drum's ``radius``, optionally retuned.

    Args:
        preset: A key of :data:`PRESETS` (a drum's ``membrane`` field).
        radius: Head radius [m] (the drum's).
        fundamental: Frequency of the (0, 1) mode ``f₀₁`` [Hz]; default: the preset's. For the
            timpano the (1, 1) principal sounds at ``f₀₁ / 0.85``.
        tension: Membrane tension [N/m] instead of ``fundamental``:
            ``f₀₁ = j₀₁ / (2πR) · sqrt(T / σ)`` with the preset's areal density ``σ``.
        decay_time: Decay time ``τ₀₁`` [s] of the decay law; default: the preset's.
        modes: Number of modes: the lowest ideal modes for presets with ideal ratios, the first
            ``modes`` measured ones for the timpano (at most its 6); default: the preset's.

    Raises:
        UserError: Unknown preset, both ``fundamental`` and ``tension``, or a bad value.
    """
    if preset not in PRESETS:
        raise UserError(f"unknown membrane preset {preset!r}; available: {', '.join(PRESETS)}")
    if fundamental is not None and tension is not None:
        raise UserError("give the membrane's fundamental or its tension, not both")
    head = replace(PRESETS[preset](), radius=float(radius))
    if tension is not None:
        fundamental = _fundamental_from_tension(radius, tension, head.areal_density)[0]
    changes = {k: float(v) for k, v in (("fundamental", fundamental), ("decay_time", decay_time)) if v is not None}
    if modes is not None:
        if modes < 1:
            raise UserError(f"membrane {preset}: the mode count must be at least 1, got {modes}")
        if head.frequency_ratios is None:
            changes["modes"] = lowest_modes(int(modes))
            changes.update({k: None for k in _PER_MODE_FIELDS if getattr(head, k) is not None})
        elif modes > head.mode_count:
            raise UserError(f"membrane {preset} has {head.mode_count} measured modes; asked for {modes}")
        else:
            changes["modes"] = head.modes[:modes]
            changes.update({k: getattr(head, k)[:modes] for k in _PER_MODE_FIELDS if getattr(head, k) is not None})
    return replace(head, **changes)


@dataclass(frozen=True)
class ModeTable:
    """Per-variant mode parameters, padded to a common mode count (host side, NumPy).

    Padded entries (variants with fewer modes) have ``frequency = 0`` and ``readout = 0``.

    Attributes:
        order: Azimuthal order ``m``, shape (variant_count, mode_count), int32.
        wavenumber: Radial wavenumber ``κ = j_mn / R`` [1/m], shape (variant_count, mode_count).
        frequency: Mode frequency [Hz], shape (variant_count, mode_count).
        decay_time: Amplitude decay time [s], shape (variant_count, mode_count).
        modal_mass: Modal mass [kg], shape (variant_count, mode_count).
        readout: Weight of each mode in the radiated signal, shape (variant_count, mode_count).
    """

    order: np.ndarray
    wavenumber: np.ndarray
    frequency: np.ndarray
    decay_time: np.ndarray
    modal_mass: np.ndarray
    readout: np.ndarray

    @property
    def variant_count(self) -> int:
        return int(self.order.shape[0])

    @property
    def mode_count(self) -> int:
        return int(self.order.shape[1])

    def take(self, variants: np.ndarray) -> ModeTable:
        """The rows of the given variants, shape (count,)."""
        variants = np.asarray(variants, dtype=np.int64)
        return ModeTable(**{name: getattr(self, name)[variants] for name in self.__dataclass_fields__})

    def padded(self, multiple: int) -> ModeTable:
        """The table with silent modes appended so that ``mode_count`` is a multiple of ``multiple``."""
        extra = -self.mode_count % multiple
        padding = ((0, 0), (0, extra))
        return ModeTable(**{name: np.pad(getattr(self, name), padding) for name in self.__dataclass_fields__})


def mode_table(membrane_or_list: Membrane | Sequence[Membrane], variant_count: int) -> ModeTable:
    """Per-variant mode arrays for a batch.

    Args:
        membrane_or_list: One :class:`Membrane` for every variant (its per-variant arrays, if
            any, must have ``variant_count`` entries), or a sequence of ``variant_count``
            single-variant membranes (which may differ in mode list).
        variant_count: Number of variants.
    """
    if isinstance(membrane_or_list, Membrane):
        membrane = membrane_or_list
        if membrane.variant_count not in (1, variant_count):
            raise UserError(
                f"membrane {membrane.name} sweeps {membrane.variant_count} variants but the batch has {variant_count}"
            )
        rows = [membrane.take(np.arange(variant_count) if membrane.variant_count > 1 else np.zeros(variant_count, int))]
    else:
        rows = list(membrane_or_list)
        if len(rows) != variant_count or any(row.variant_count != 1 for row in rows):
            raise UserError(f"a list of membranes needs {variant_count} single-variant membranes, one per variant")
    mode_count = max(row.mode_count for row in rows)
    table = {name: np.zeros((variant_count, mode_count)) for name in ModeTable.__dataclass_fields__}
    start = 0
    for row in rows:
        stop = start + row.variant_count
        k = row.mode_count
        table["order"][start:stop, :k] = [m for m, _ in row.modes]
        table["wavenumber"][start:stop, :k] = [bessel_zero(m, n) / row.radius for m, n in row.modes]
        table["frequency"][start:stop, :k] = row.mode_frequencies()
        table["decay_time"][start:stop, :k] = row.mode_decay_times()
        table["modal_mass"][start:stop, :k] = row.modal_masses()
        table["readout"][start:stop, :k] = 1.0 if row.radiation is None else row.radiation
        start = stop
    table["order"] = table["order"].astype(np.int32)
    return ModeTable(**table)


def step_coefficients(table: ModeTable, time_step: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold step of every mode over ``time_step`` [s] (float64).

    For ``x'' + 2σx' + ω₀²x = Q/M`` with ``σ = 1/τ`` and damped frequency ``ω_d = 2πf``
    (``ω₀² = ω_d² + σ²``): ``A = e^{−σh} [[c + σs/ω_d, s/ω_d], [−ω₀² s/ω_d, c − σs/ω_d]]`` with
    ``c, s = cos ω_d h, sin ω_d h``, and
    ``B = (∫₀ʰ e^{At} dt)(0, 1/M) = ((1 − a11 − 2σ a01)/ω₀², a01) / M``.

    Returns:
        ``(transition, input)``: ``A`` row-major, shape (variant_count, mode_count, 4), and ``B``
        [m/N, m/(N·s)], shape (variant_count, mode_count, 2); zeros for padded modes.
    """
    active = table.frequency > 0
    omega = 2.0 * math.pi * np.where(active, table.frequency, 1.0)
    sigma = 1.0 / np.where(active, table.decay_time, 1.0)
    omega0_sq = omega**2 + sigma**2
    envelope = np.exp(-sigma * time_step)
    cos, sin = np.cos(omega * time_step), np.sin(omega * time_step)
    a00 = envelope * (cos + sigma * sin / omega)
    a01 = envelope * sin / omega
    a10 = -envelope * omega0_sq * sin / omega
    a11 = envelope * (cos - sigma * sin / omega)
    inverse_mass = np.where(active, 1.0 / np.where(active, table.modal_mass, 1.0), 0.0)
    b0 = (1.0 - a11 - 2.0 * sigma * a01) / omega0_sq * inverse_mass
    b1 = a01 * inverse_mass
    mask = active[..., None]
    transition = np.where(mask, np.stack([a00, a01, a10, a11], axis=-1), 0.0)
    return transition, np.stack([b0, b1], axis=-1)


@dataclass
class MembraneModel:
    """What the simulator needs to step the drum head with the contact (two-way coupling).

    Allocate once with :func:`membrane_model`; each simulation step, call :meth:`step` (or the
    ``membrane_step`` Warp function from a fused step kernel) with the contact force, and use
    :meth:`displacement` (``membrane_motion`` in kernels) for the head's height under the tip.
    The coefficients exist for each step size the simulator uses (e.g. ``dt`` and the contact
    sub-step ``dt / contact_substeps``), along the first axis of ``mode_transition`` and ``mode_input``.

    Attributes:
        time_steps: Step sizes ``h`` the coefficients were made for [s], shape (step_size_count,).
        mode_transition: ``A`` at each ``h``, shape (step_size_count, variant_count, mode_count), ``wp.vec4``.
        mode_input: ``B`` at each ``h`` [m/N, m/(N·s)], same shape, ``wp.vec2``.
        mode_order: Azimuthal order ``m``, shape (variant_count, mode_count), int.
        mode_wavenumber: Radial wavenumber ``κ`` [1/m], shape (variant_count, mode_count).
        table: The host-side mode parameters.
    """

    time_steps: tuple[float, ...]
    mode_transition: wp.array3d[wp.vec4]
    mode_input: wp.array3d[wp.vec2]
    mode_order: wp.array2d[int]
    mode_wavenumber: wp.array2d[float]
    table: ModeTable

    def state(self) -> wp.array2d[wp.vec4]:
        """A head at rest: ``(x_cos, v_cos, x_sin, v_sin)`` [m, m/s] per mode, shape (variant_count, mode_count)."""
        return wp.zeros(self.mode_order.shape, dtype=wp.vec4, device=self.mode_order.device)

    def step(
        self,
        state: wp.array2d[wp.vec4],
        force: wp.array[float],
        r: wp.array[float],
        theta: wp.array[float],
        *,
        step_size: int = 0,
    ) -> None:
        """One step of ``time_steps[step_size]`` with a normal force [N] pressing each head at
        ``(r [m], θ [rad])``, shapes (variant_count,); ``state`` is updated in place."""
        wp.launch(
            modal.step_membrane,
            dim=state.shape[0],
            inputs=[self.mode_transition[step_size], self.mode_input[step_size], self.mode_order,
                    self.mode_wavenumber, force, r, theta],
            outputs=[state],
            device=state.device,
        )

    def displacement(
        self, state: wp.array2d[wp.vec4], r: wp.array[float], theta: wp.array[float], out: wp.array[float]
    ) -> None:
        """Head displacement along +z [m] at one point ``(r, θ)`` per variant into ``out``, shape (variant_count,)."""
        wp.launch(
            modal.evaluate_displacement,
            dim=state.shape[0],
            inputs=[self.mode_order, self.mode_wavenumber, state, r, theta],
            outputs=[out],
            device=state.device,
        )


def membrane_model(
    membrane_or_list: Membrane | Sequence[Membrane],
    *,
    variant_count: int,
    time_step: float | Sequence[float],
    device=None,
) -> MembraneModel:
    """Device arrays for stepping the heads of ``variant_count`` variants at ``time_step`` [s]
    (one step size, or several: see :attr:`MembraneModel.time_steps`)."""
    steps = tuple(float(h) for h in np.atleast_1d(time_step))
    if not steps or not all(math.isfinite(h) and h > 0 for h in steps):
        raise UserError(f"membrane time steps must be positive [s], got {time_step}")
    table = mode_table(membrane_or_list, variant_count)
    coefficients = [step_coefficients(table, h) for h in steps]
    return MembraneModel(
        time_steps=steps,
        mode_transition=wp.array(np.stack([a for a, _ in coefficients]).astype(np.float32), dtype=wp.vec4,
                                 device=device),
        mode_input=wp.array(np.stack([b for _, b in coefficients]).astype(np.float32), dtype=wp.vec2, device=device),
        mode_order=wp.array(table.order, dtype=int, device=device),
        mode_wavenumber=wp.array(table.wavenumber.astype(np.float32), dtype=float, device=device),
        table=table,
    )
