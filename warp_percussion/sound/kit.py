"""The sound of a kit: a modal model per piece, driven by its simulated contacts, mixed in stereo.

Each :class:`PieceSound` becomes one :class:`~warp_percussion.sound.modalbank.ModeBank`:

- drums (kick, snare, toms, timpani): the batter head's membrane modes
  (:class:`~warp_percussion.bodies.membrane.Membrane`, Bessel zeros or measured ratios; a kit drum's up
  to :data:`HEAD_BAND`, the contact's spectrum deciding how much each is struck), a strike
  at ``(ρ, θ)`` driving mode ``(m, n)`` by ``J_m(j_mn ρ) cos m(θ − φ)``; a second (resonant) head's
  ``(0, 1)`` mode coupled to the batter's through the enclosed air (two normal modes, κ); the hoop's
  few short modes, struck by rim shots and cross-sticks; the pitch glide of a hard stroke
  (tension modulation: frequency up by ``δ ∝`` the head's mean square slope, decaying with it);
- the snare's wires: band-passed noise whose level follows the snare-side head's velocity while
  its acceleration outruns the wires' hold;
- cymbals and hi-hat: plates (:mod:`warp_percussion.sound.plates`), a bell's modes struck by zone 2,
  the hi-hat's decay set by its pedal closure, a hand's choke.

A striking body's own radiation (a stick's click, the kick's beater) is a dipole term ``click · dF/dt``.
Levels come from the physics through one fixed gain, :data:`KIT_GAIN`; docs/sound.md gives every
model's sources and parameters.
"""

from __future__ import annotations

import functools
import math
import os
import zlib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

import numpy as np

from ..bodies.membrane import J01, MYLAR_HEAD_DENSITY, Membrane, bessel_zero, lowest_modes, snare, timpano, tom
from ..core.errors import UserError
from ..core.units import INCH
from .mix import limit, pan_from_positions, pan_gains
from .modalbank import BLOCK, ModeBank, _powers, contact_spectrum, render_bank
from .plates import Plate, plate_modes
from .synthesis import DEFAULT_PEAK, SAMPLE_RATE, sample_count

__all__ = [
    "AUDIBLE",
    "KIT_GAIN",
    "KitAudio",
    "KitStrikes",
    "PIECE_SOUNDS",
    "PieceSound",
    "ZONES",
    "force_rate_of_change",
    "glide_coefficient",
    "load_piece_sound",
    "pan_from_positions",
    "piece_signal",
    "render_kit",
    "wire_noise",
]

KIT_GAIN = 0.0125
"""Full-scale units per signal unit [s/m]: the mix is ``KIT_GAIN · Σ`` pieces' radiated velocity."""

AUDIBLE = 10.0 ** (-90.0 / 20.0)
"""Modes below this amplitude after the gain (−90 dB re full scale) are not synthesised."""

ZONES = ("head", "rim", "bell", "cross_stick", "chick")
"""Strike zones (:attr:`KitStrikes.zone`): head or bow, rim or edge, bell, cross-stick (the shaft on
the rim), the hi-hat's pedal chick."""

MYLAR_STIFFNESS = 4.5e9 * 0.25e-3 / (1.0 - 0.38**2)
"""In-plane stiffness ``E h / (1 − ν²)`` of a 10-mil Mylar head [N/m] (E ≈ 4.5 GPa, ν ≈ 0.38)."""

AIR_DENSITY = 1.2
"""Density of air [kg/m³]: a head mode of wavenumber ``k = j_mn / R`` carries ``ρ / k`` of air per
unit area on each face (the near field of a subsonic bending wave; docs/sound.md)."""

GLIDE_MAX = 0.06
"""Largest pitch glide (a semitone): beyond it the small-amplitude tension formula does not hold."""

GLIDE_BLOCKS = 4
"""Blocks between glide updates (21 ms at 48 kHz) but at a strike: each update ends a run of the
block synthesis, and a decaying glide steps down one quantum in a few blocks."""

GLIDE_STEP = 0.003
"""Glide quantum of the per-block poles (5 cents, below the ear's pitch resolution; the phase stays continuous)."""

WIRE_NOISE = 1.0
"""Length of the snare wires' noise table [s]."""

CLOSURE_STEPS = 20
"""Hi-hat closure levels of the per-block poles."""

HEAD_BAND = 5000.0
"""Highest drum head mode [Hz]: a stick's contact of 0.5–3 ms excites the head's modes up to a few kHz
(its spectrum falls as ``f⁻²`` beyond ``1 / contact``); they die within milliseconds but make the attack."""

HEAD_MODES = 150
"""Most modes of a drum head: a low head's modes crowd (density ``∝ f / f₀₁²``), and its slack head's long
contact leaves those above its lowest 150 (1.4 kHz on the 16" floor tom, 2.2 kHz on the 12" tom) barely
excited; a snare's 150 reach 4.8 kHz."""

HEAD_DECAY_EXPONENT = 1.5
"""``p`` of the kit heads' decay law ``τ_mn = τ₀₁ (f₀₁ / f_mn)^p``: the high modes, which carry the
attack, die within milliseconds (2.9 kHz on the 10" tom: 9 ms), faster than at a constant Q (p = 1), so
that a stroke's bright onset does not linger under the strokes after it (an estimate: the kit heads'
high modes are not measured here)."""

STICK_CLICK = 3.5e-6
"""Dipole radiation of a stick [m/N]: the kick beater's (5e-6 m/N) scaled by the rigid body's volume per
mass, ≈ 1.2 cm³/g for hickory against ≈ 1.7 for a felt beater (``p ∝ ρ V / (4π r c m) · dF/dt``)."""

_KINDS = ("head", "rim", "bow", "bell")
_ZONE_WEIGHT = np.array([
    [1.0, 1.0, 1.0, 0.3, 1.0],  # head modes
    [0.0, 1.0, 0.0, 1.0, 0.0],  # rim (hoop) modes
    [1.0, 1.0, 0.3, 1.0, 1.0],  # cymbal bow modes
    [0.15, 0.05, 1.0, 0.0, 0.2],  # cymbal bell modes
])
"""Weight of each kind of mode (row, :data:`_KINDS`) for each zone (column, :data:`ZONES`)."""


@dataclass(frozen=True)
class PieceSound:
    """The sound model of one kit piece (docs/sound.md).

    Attributes:
        name: Preset name (also seeds the piece's noise).
        head: Batter head, or None (cymbals).
        resonant: Second head (its ``(0, 1)`` mode joins the batter's through the air), or None.
        head_coupling: Coupling ``κ`` of the two heads' ``(0, 1)`` modes, in [0, 1): the normal
            modes solve ``ω² ∈ eig [[ω_b², κ ω_b ω_r], [κ ω_b ω_r, ω_r²]]``.
        plate: The cymbal, or None.
        rim: Hoop mode frequencies [Hz] (rim shots, cross-sticks).
        rim_decay_time: Their decay time [s].
        rim_mass: Their modal mass [kg].
        click: Dipole radiation of the striking body [m/N]: ``click · dF/dt`` joins the radiated
            velocity (not weighted by ``level``: it is the stick's or beater's sound, not the piece's).
        wires: Snare wire rattle per snare-side head velocity of the loose wires (0: wires off).
        wire_gate: The wires' hold [m/s²]: the acceleration the strainer's tension gives their mass;
            while the snare-side head accelerates less, they stay on it.
        wire_band: Band of the rattle [Hz] (low, high).
        closed_decay_time: Decay time of the lowest plate mode with the hi-hat fully closed [s]
            (None: no pedal).
        choke_decay_time: Longest decay time [s] of any mode while a hand holds the piece.
        glide: Scale of the tension-modulation glide (1: Mylar's, 0: none).
        air_density: Density of the air loading the heads' modes [kg/m³] (0: a head in vacuum, as
            the Warp membrane kernels model it).
        level: Weight of the piece's radiated velocity in the mix (the kit's balance).
        listener_azimuth: Azimuth of the listener around the piece's axis [rad].
    """

    name: str
    head: Membrane | None = None
    resonant: Membrane | None = None
    head_coupling: float = 0.0
    plate: Plate | None = None
    rim: tuple[float, ...] = ()
    rim_decay_time: float = 0.03
    rim_mass: float = 0.2
    click: float = 0.0
    wires: float = 0.0
    wire_gate: float = 0.0
    wire_band: tuple[float, float] = (2000.0, 12000.0)
    closed_decay_time: float | None = None
    choke_decay_time: float = 0.05
    glide: float = 1.0
    air_density: float = AIR_DENSITY
    level: float = 1.0
    listener_azimuth: float = 0.0

    def __post_init__(self):
        if (self.head is None) == (self.plate is None):
            raise UserError(f"piece sound {self.name}: give a head or a plate")
        if not 0.0 <= self.head_coupling < 1.0:
            raise UserError(f"piece sound {self.name}: head_coupling must lie in [0, 1), got {self.head_coupling}")
        for key in ("rim_decay_time", "rim_mass", "choke_decay_time", "level"):
            if not getattr(self, key) > 0:
                raise UserError(f"piece sound {self.name}: {key} must be positive, got {getattr(self, key)}")
        for key in ("click", "wires", "wire_gate", "glide", "air_density"):
            if not getattr(self, key) >= 0:
                raise UserError(f"piece sound {self.name}: {key} must be ≥ 0, got {getattr(self, key)}")
        if self.closed_decay_time is not None and not self.closed_decay_time > 0:
            raise UserError(f"piece sound {self.name}: closed_decay_time must be positive [s]")

    def modes(self, sample_rate: float = SAMPLE_RATE) -> PieceModes:
        """The piece's modes below 0.45 · ``sample_rate``."""
        return _piece_modes(self, sample_rate)


@dataclass(frozen=True)
class PieceModes:
    """A piece's bank and what its strikes need per mode.

    Attributes:
        bank: Frequencies, decays, masses and readouts (channel 0 radiated, 1 the snare-side head).
        kind: Index into ``("head", "rim", "bow", "bell")``, shape (modes,).
        order: Azimuthal order ``m``, shape (modes,).
        argument: Radial argument of the shape at the rim (``j_mn`` or ``j′_mn``), shape (modes,).
        scale: Factor on the shape (a normal mode's batter share), shape (modes,).
        glide_weight: ``κ² ∫φ² dA`` [1] of each mode's batter motion per unit coordinate squared
            (``∫|∇w|² dA = Σ glide_weight · x²``), shape (modes,).
    """

    bank: ModeBank
    kind: np.ndarray
    order: np.ndarray
    argument: np.ndarray
    scale: np.ndarray
    glide_weight: np.ndarray

    def strike_gains(self, radius: np.ndarray, angle: np.ndarray, zone: np.ndarray, azimuth: float) -> np.ndarray:
        """Gain of each mode for strikes at ``r / R``, ``θ`` [rad], zone; shape (strikes, modes).

        A force pressing the piece drives a mode by ``−shape``; rim shots reach the head at
        ``ρ ≤ 0.92``, cross-sticks at ``ρ ≤ 0.85``, a cymbal's edge and the pedal chick at the rim.
        """
        import scipy.special

        zone = zone.astype(np.int64)[:, None]
        rho = np.clip(radius, 0.0, 1.0)[:, None]
        head = np.where(zone == 1, np.minimum(rho, 0.92), np.where(zone == 3, np.minimum(rho, 0.85), rho))
        bow = np.where((zone == 1) | (zone == 4), 1.0, rho)
        kind = self.kind[None, :]
        rho = np.where(kind == 0, head, np.where(kind == 2, bow, 0.0))
        shape = scipy.special.jv(self.order[None, :], self.argument[None, :] * rho)
        shape = shape * np.cos(self.order[None, :] * (angle[:, None] - azimuth))
        return -_ZONE_WEIGHT[kind, zone] * self.scale[None, :] * shape


def _piece_modes(sound: PieceSound, sample_rate: float) -> PieceModes:
    top = 0.45 * sample_rate
    columns = []  # (kind, order, argument, scale, glide weight, frequency, decay, mass, radiated, snare side)
    if sound.head is not None:
        head = sound.head
        frequency = head.mode_frequencies()[0]
        decay = head.mode_decay_times()[0]
        argument = np.array([bessel_zero(m, n) for m, n in head.modes])
        vacuum_mass = head.modal_masses()[0]
        weight = (argument / head.radius) ** 2 * vacuum_mass / np.ravel(head.areal_density)[0]
        mass = vacuum_mass * _air_loading(sound, head, argument)
        for k, (m, _) in enumerate(head.modes):
            if frequency[k] >= top:
                continue
            if (m, _) == (0, 1) and sound.resonant is not None:
                columns += _coupled_modes(sound, frequency[k], decay[k], mass[k], argument[k], weight[k])
            else:
                columns.append((0, m, argument[k], 1.0, weight[k], frequency[k], decay[k], mass[k], 1.0, 0.0))
        for f in sound.rim:
            columns.append((1, 0, 0.0, 1.0, 0.0, f, sound.rim_decay_time, sound.rim_mass, 1.0, 0.0))
    else:
        plate = sound.plate
        order, argument, frequency = plate_modes(plate, top=top)
        decay = plate.decay_time * (frequency[0] / frequency) ** plate.decay_exponent
        for m, a, f, t in zip(order, argument, frequency, decay):
            columns.append((2, m, a, 1.0, 0.0, f, t, plate.mass / 4.0, 1.0, 0.0))
        for f in plate.bell:
            columns.append((3, 0, 0.0, 1.0, 0.0, f, plate.bell_decay_time, plate.mass / 4.0, 1.0, 0.0))
    table = np.array(columns, dtype=np.float64)
    readout = table[:, 8:10].T * np.array([[sound.level], [1.0]])
    return PieceModes(
        bank=ModeBank(frequency=table[:, 5], decay_time=table[:, 6], modal_mass=table[:, 7],
                      readout=readout if sound.resonant is not None else readout[:1]),
        kind=table[:, 0].astype(np.int64),
        order=table[:, 1].astype(np.int64),
        argument=table[:, 2],
        scale=table[:, 3],
        glide_weight=table[:, 4],
    )


def _coupled_modes(sound: PieceSound, frequency, decay, mass, argument, weight) -> list[tuple]:
    """The batter's and the resonant head's ``(0, 1)`` modes as two normal modes (unit modal mass):
    gain ``v_b / √M_b`` of the batter's shape, radiated ``v_b / √M_b + v_r / √M_r``, snare-side
    ``v_r / √M_r``, decay rate ``v_b² σ_b + v_r² σ_r``."""
    other = sound.resonant
    other_frequency = float(other.mode_frequencies()[0, 0])
    other_mass = float(other.modal_masses()[0, 0] * _air_loading(sound, other, np.array([bessel_zero(0, 1)]))[0])
    other_decay = float(other.mode_decay_times()[0, 0])
    wb, wr = 2.0 * math.pi * frequency, 2.0 * math.pi * other_frequency
    kappa = sound.head_coupling
    omega_sq, vectors = np.linalg.eigh(np.array([[wb**2, kappa * wb * wr], [kappa * wb * wr, wr**2]]))
    columns = []
    for j in range(2):
        vb, vr = vectors[:, j]
        rate = vb**2 / decay + vr**2 / other_decay
        columns.append((0, 0, argument, vb / math.sqrt(mass), weight / mass * vb**2,
                        math.sqrt(omega_sq[j]) / (2.0 * math.pi), 1.0 / rate, 1.0,
                        vb / math.sqrt(mass) + vr / math.sqrt(other_mass), vr / math.sqrt(other_mass)))
    return columns


def _air_loading(sound: PieceSound, head: Membrane, argument: np.ndarray) -> np.ndarray:
    """Factor ``1 + 2ρ / (σ k)`` on a head's modal masses, ``k = j_mn / R`` (air on both faces)."""
    return 1.0 + 2.0 * sound.air_density * head.radius / (np.ravel(head.areal_density)[0] * argument)


@dataclass(frozen=True)
class KitStrikes:
    """Contacts of one take, in time order.

    Attributes:
        piece: Index into the pieces list, shape (k,), int.
        time: Onset [s], shape (k,).
        force: Normal contact force [N] sampled from the onset at ``force_rate`` (sample ``i`` held
            over ``[i, i + 1) / force_rate``), shape (k, w).
        force_rate: [Hz] (10 kHz typically: the contact sub-step rate).
        radius: Strike place ``r / R`` on the piece [0..1] (0 centre, 1 edge), shape (k,).
        angle: Azimuth θ [rad], shape (k,).
        speed: Impact speed [m/s], shape (k,) (for the caller's tables: the force carries it).
        zone: Index into :data:`ZONES`, shape (k,), int8.
        closure: Hi-hat pedal closure at the onset, 0 (open) .. 1 (closed), else 0, shape (k,).
        choke: Time [s] on the onset clock when a hand grabs the piece after the strike (inf:
            never); the grip holds until the piece's next strike, shape (k,).
    """

    piece: np.ndarray
    time: np.ndarray
    force: np.ndarray
    force_rate: float
    radius: np.ndarray
    angle: np.ndarray
    speed: np.ndarray
    zone: np.ndarray
    closure: np.ndarray
    choke: np.ndarray

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "piece", np.asarray(self.piece, dtype=np.int64).reshape(-1))
        set_(self, "zone", np.asarray(self.zone, dtype=np.int8).reshape(-1))
        for key in ("time", "radius", "angle", "speed", "closure", "choke"):
            set_(self, key, np.asarray(getattr(self, key), dtype=np.float64).reshape(-1))
        set_(self, "force", np.asarray(self.force, dtype=np.float64))
        count = self.piece.shape[0]
        if self.force.ndim != 2 or self.force.shape[0] != count:
            raise UserError(f"kit strike forces must have shape ({count}, window), got {self.force.shape}")
        for key in ("time", "radius", "angle", "speed", "zone", "closure", "choke"):
            if getattr(self, key).shape != (count,):
                raise UserError(f"kit strike {key} must have shape ({count},), got {getattr(self, key).shape}")
        for key in ("time", "radius", "angle", "speed", "closure", "force"):
            if not np.all(np.isfinite(getattr(self, key))):
                raise UserError(f"kit strike {key} contains NaN or infinite values")
        if count and (self.time.min() < 0 or self.piece.min() < 0):
            raise UserError("kit strike onsets and piece indices must be ≥ 0")
        if count and (self.zone.min() < 0 or self.zone.max() >= len(ZONES)):
            raise UserError(f"kit strike zones must lie in 0..{len(ZONES) - 1} ({', '.join(ZONES)})")
        if np.any((self.closure < 0) | (self.closure > 1)) or np.any(np.isnan(self.choke) | (self.choke < self.time)):
            raise UserError("kit strike closure must lie in [0, 1] and choke times at or after their onsets")
        if not (math.isfinite(self.force_rate) and self.force_rate > 0):
            raise UserError(f"force_rate must be a positive rate [Hz], got {self.force_rate}")

    @property
    def count(self) -> int:
        return int(self.piece.shape[0])


@dataclass
class KitAudio:
    """A rendered take.

    Attributes:
        mix: Stereo mix, shape (samples, 2), float32, |x| ≤ 1.
        stems: Piece name → its panned stereo signal (same gain, no limiter), or None.
        sample_rate: [Hz].
        clipped: Samples the limiter turned down, or (limiter off) samples clipped at ±1.
    """

    mix: np.ndarray
    stems: dict[str, np.ndarray] | None
    sample_rate: int
    clipped: int


def render_kit(
    strikes: KitStrikes,
    sounds: list[PieceSound],
    pan: np.ndarray,
    *,
    duration: float,
    sample_rate: int = SAMPLE_RATE,
    gain: float = KIT_GAIN,
    limiter: bool = False,
    stems: bool = False,
) -> KitAudio:
    """The stereo sound of a take.

    Args:
        strikes: The take's contacts.
        sounds: One sound model per piece.
        pan: Pan of each piece in [−1 (left), +1 (right)], shape (pieces,)
            (e.g. :func:`pan_from_positions`).
        duration: Length [s].
        sample_rate: [Hz].
        gain: Full-scale units per signal unit [s/m] (a kit's fixed gain, so that a take sounds the
            same whatever it is batched with).
        limiter: True: a gain envelope keeps the mix under −1 dBFS (:func:`~.mix.limit`). False:
            samples beyond ±1 are clipped, and counted.
        stems: Also return each piece's panned signal.

    Returns:
        The :class:`KitAudio`.
    """
    if not (math.isfinite(gain) and gain > 0):
        raise UserError(f"kit gain must be a positive number [s/m], got {gain}")
    if strikes.count and strikes.piece.max() >= len(sounds):
        raise UserError(f"a strike names piece {strikes.piece.max()} but the kit has {len(sounds)} piece sound(s)")
    sides = pan_gains(pan)
    if sides.shape[0] != len(sounds):
        raise UserError(f"pan needs one value per piece ({len(sounds)}), got {sides.shape[0]}")
    from threadpoolctl import threadpool_limits

    count = sample_count(duration, sample_rate)
    mix = np.zeros((2, count), dtype=np.float64)  # channel rows: whole-row adds and reductions are fast
    stem_signals = {} if stems else None
    played = [p for p in range(len(sounds)) if stems or np.any(strikes.piece == p)]

    def render(p: int) -> np.ndarray:
        rows = np.flatnonzero(strikes.piece == p)
        return piece_signal(sounds[p], strikes, rows, sample_rate=sample_rate, sample_count=count, floor=AUDIBLE / gain)

    # One piece per core; BLAS kept to one thread each (its own threads contend badly for small products).
    with threadpool_limits(1, user_api="blas"), ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        monos = list(pool.map(render, played))
    for p, mono in zip(played, monos):
        for channel in range(2):
            mix[channel] += gain * sides[p, channel] * mono
        if stems:
            stem_signals[sounds[p].name] = np.clip(gain * mono[:, None] * sides[p][None, :], -1.0, 1.0).astype(np.float32)
    if limiter:
        mix, touched = limit(mix.T, ceiling=DEFAULT_PEAK, sample_rate=sample_rate)
        mix = mix.T
    else:
        touched = int(np.count_nonzero(np.abs(mix).max(axis=0) > 1.0))
    return KitAudio(mix=np.ascontiguousarray(np.clip(mix, -1.0, 1.0).astype(np.float32).T), stems=stem_signals,
                    sample_rate=int(sample_rate), clipped=touched)


def piece_signal(sound: PieceSound, strikes: KitStrikes, rows: np.ndarray, *, sample_rate: float, sample_count: int,
                 floor: float) -> np.ndarray:
    """One piece's radiated velocity [m/s] for the strikes ``rows``, shape (sample_count,), float64.

    ``floor`` [m/s] is the amplitude below which a mode is not synthesised.
    """
    modes = sound.modes(sample_rate)
    bank = modes.bank
    rows = rows[np.argsort(strikes.time[rows], kind="stable")]
    onset = strikes.time[rows]
    force = strikes.force[rows]
    gain = modes.strike_gains(strikes.radius[rows], strikes.angle[rows], strikes.zone[rows], sound.listener_azimuth)
    block_count = -(-sample_count // BLOCK)
    onset_block = np.minimum((onset * sample_rate).astype(np.int64) // BLOCK, block_count - 1)
    decay_level, decay_factor = _damping(sound, modes, strikes, rows, onset_block, block_count, sample_rate)
    rate_level = _glide(sound, modes, gain, onset_block, force, strikes.force_rate, block_count, sample_rate)
    glides = int(rate_level.max(initial=0)) + 1  # (decay level, glide level) as one integer key
    keys, block_state = np.unique((decay_level + 1) * glides + rate_level, return_inverse=True)
    state_poles = np.stack([bank.poles(decay_factor[d], 1.0 + r * GLIDE_STEP)
                            for d, r in zip(keys // glides - 1, keys % glides)])
    loudness = np.abs(bank.readout).max(axis=0)

    def channel(c: int, kept: np.ndarray) -> np.ndarray:
        """Readout ``c`` of the modes ``kept`` (the snare side: the two heads' normal modes, not all)."""
        part = ModeBank(bank.frequency[kept], bank.decay_time[kept], bank.modal_mass[kept], bank.readout[c : c + 1, kept])
        return render_bank(part, gain=gain[:, kept], onset=onset, force=force, force_rate=strikes.force_rate,
                           sample_rate=sample_rate, sample_count=sample_count, block_state=block_state.reshape(-1),
                           state_poles=state_poles[:, kept], floor=floor, loudness=loudness[kept])[0]

    signal = channel(0, np.arange(bank.mode_count))
    if sound.click > 0:
        for start, change in zip(*force_rate_of_change(onset, force, strikes.force_rate, sample_rate)):
            stop = min(start + change.shape[0], sample_count)
            signal[start:stop] += sound.click * change[: stop - start]
    if sound.wires > 0 and bank.readout.shape[0] > 1:
        signal += sound.level * _wires(sound, channel(1, np.flatnonzero(bank.readout[1])), sample_rate)
    return signal


def _damping(sound, modes, strikes, rows, onset_block, block_count, sample_rate):
    """Damping level of each block (0: free; 1..CLOSURE_STEPS + 1: hi-hat closure 0..1; −1: choked)
    and ``{level: decay factor per mode}``."""
    bank = modes.bank
    level = np.zeros(block_count, dtype=np.int64)
    factors = {0: np.ones(bank.mode_count)}
    if rows.size == 0:
        return level, factors
    if sound.closed_decay_time is not None:
        steps = np.rint(strikes.closure[rows] * CLOSURE_STEPS).astype(np.int64)
        level[:] = 1 + np.concatenate([[0], steps])[np.searchsorted(onset_block, np.arange(block_count), side="right")]
        ratio = sound.plate.decay_time / sound.closed_decay_time
        factors.update({1 + c: np.full(bank.mode_count, ratio ** (c / CLOSURE_STEPS)) for c in np.unique(steps)})
        factors.setdefault(1, np.ones(bank.mode_count))
    grab = strikes.choke[rows]
    release = np.concatenate([onset_block[1:], [block_count]])
    for when, until in zip(grab, release):
        if math.isfinite(when):
            level[min(int(math.ceil(when * sample_rate / BLOCK)), block_count):until] = -1
    factors[-1] = np.maximum(1.0, bank.decay_time / sound.choke_decay_time)
    return level, factors


def _glide(sound, modes, gain, onset_block, force, force_rate, block_count, sample_rate):
    """Glide level of each block: ``δ / GLIDE_STEP`` with ``δ = glide · E h / (4 T π R²) ∫|∇w|² dA``
    (``ΔT/T`` of the mean square slope, halved for the frequency), ≤ :data:`GLIDE_MAX`; each mode's
    displacement amplitude is ``|g| |∫F e^{−sτ} dτ| / (M |s|)``, the contact's spectrum at its pole.
    A strike's energy fades by ``e^{−2 L / (fs τ)}`` per block in each mode: its course over the blocks
    (until the slowest mode's has fallen by 1e-12) is one matrix product, added at its block."""
    level = np.zeros(block_count, dtype=np.int64)
    batter = np.flatnonzero(modes.glide_weight > 0)
    if sound.glide == 0 or sound.head is None or batter.size == 0 or onset_block.size == 0:
        return level
    bank = modes.bank
    pole = bank.poles()[batter]
    drive = np.abs(contact_spectrum(pole, force, force_rate))  # |F̂(ω)|: a long contact drives high modes less
    amplitude = np.abs(gain[:, batter]) * drive / (bank.modal_mass[batter] * np.abs(pole))
    coefficient = glide_coefficient(sound)
    fade = np.exp(-2.0 * BLOCK / (sample_rate * bank.decay_time[batter]))
    span = min(int(math.ceil(math.log(1e-12) / math.log(fade.max()))), block_count)
    course = (modes.glide_weight[batter] * 0.5 * amplitude**2) @ _powers(fade, span).T.real  # (strikes, span)
    energy = np.zeros(block_count + span)
    for start, strike in zip(onset_block, course):
        energy[start : start + span] += strike
    level = np.rint(np.minimum(coefficient * energy[:block_count], GLIDE_MAX) / GLIDE_STEP).astype(np.int64)
    changes = np.zeros(block_count, dtype=bool)  # a strike's block, and every GLIDE_BLOCKS-th
    changes[::GLIDE_BLOCKS] = True
    changes[onset_block] = True
    return level[np.maximum.accumulate(np.where(changes, np.arange(block_count), 0))]


def glide_coefficient(sound: PieceSound) -> float:
    """``glide · E h / (4 T π R²)`` [1]: the glide ``δ`` per unit ``∫|∇w|² dA`` of the batter head (its
    tension ``T`` as tuned with its air)."""
    head = sound.head
    tension = float(head.tension[0] * _air_loading(sound, head, np.array([bessel_zero(0, 1)]))[0])
    return sound.glide * MYLAR_STIFFNESS / (4.0 * tension * math.pi * head.radius**2)


def force_rate_of_change(onset, force, force_rate, sample_rate) -> tuple[np.ndarray, np.ndarray]:
    """``dF/dt`` [N/s] of the strikes' forces at the audio rate: differences of each audio sample's
    exact mean of the sample-and-hold force. Returns each strike's first audio sample ``⌊onset · fs⌋``,
    shape (k,) int, and its samples from there, shape (k, span)."""
    window = force.shape[1]
    integral = np.concatenate([np.zeros((force.shape[0], 1)), np.cumsum(force, axis=1) / force_rate], axis=1)
    span = int(np.ceil(window / force_rate * sample_rate)) + 2
    first = np.floor(onset * sample_rate).astype(np.int64)
    times = (first[:, None] + np.arange(span + 1)[None, :]) / sample_rate - onset[:, None]
    position = np.clip(times * force_rate, 0.0, window)  # in force samples: the integral is linear in each
    k = np.minimum(position.astype(np.int64), window - 1)
    rows = np.arange(force.shape[0])[:, None]
    at = integral[rows, k] + (position - k) * force[rows, k] / force_rate
    mean = np.diff(at, axis=1) * sample_rate
    return first, np.diff(mean, axis=1, prepend=0.0) * sample_rate


def _wires(sound: PieceSound, snare_side: np.ndarray, sample_rate: float) -> np.ndarray:
    """Snare wire rattle [m/s]: band-passed unit noise times ``wires · |v| · max(0, 1 − gate / |a|)``
    of the snare-side head's velocity ``v`` and acceleration ``a``, magnitudes smoothed over 1 ms: the
    wires leave a head that accelerates away faster than their hold and strike it back at about its
    speed, for the share of the motion that outruns the hold (docs/sound.md)."""
    from scipy import signal

    smooth = 1.0 - math.exp(-1.0 / (0.001 * sample_rate))
    velocity = snare_side.astype(np.float64)
    acceleration = np.diff(velocity, prepend=0.0) * sample_rate
    envelope = signal.lfilter([smooth], [1.0, smooth - 1.0], np.abs(np.stack([velocity, acceleration])), axis=1)
    drive = envelope[0] * np.maximum(1.0 - sound.wire_gate / np.maximum(envelope[1], 1e-30), 0.0)
    noise = wire_noise(sound.name, sound.wire_band, float(sample_rate))
    return sound.wires * drive * np.resize(noise, drive.shape[0])


@functools.lru_cache(maxsize=16)
def wire_noise(name: str, band: tuple[float, float], sample_rate: float) -> np.ndarray:
    """:data:`WIRE_NOISE` seconds of unit-variance noise band-passed to ``band`` [Hz] (2nd-order
    Butterworth), seeded by the piece's name and repeated along the take (inaudible under the rattle's envelope)."""
    from scipy import signal

    noise = np.random.default_rng(zlib.crc32(name.encode())).standard_normal(int(WIRE_NOISE * sample_rate))
    band_pass = signal.butter(2, band, btype="bandpass", fs=sample_rate, output="sos")
    filtered = signal.sosfilt(band_pass, np.tile(noise, 2))[noise.shape[0] :]  # periodic steady state
    return filtered / filtered.std()


def _head_modes(fundamental: float, band: float = HEAD_BAND) -> int:
    """How many of a head's ideal modes lie below ``band`` [Hz], at most :data:`HEAD_MODES`."""
    ratios = np.array([bessel_zero(m, n) for m, n in lowest_modes(HEAD_MODES)]) / J01
    return max(1, int(np.searchsorted(ratios, band / fundamental)))


def _drum(name, radius, fundamental, decay_time, *, resonant_ratio, coupling=0.3, band=HEAD_BAND, **fields):
    """A two-headed stick-struck drum: batter of ``radius`` [m] at ``fundamental`` [Hz] and ``decay_time``
    [s] (its modes below ``band`` [Hz], :func:`_head_modes`), a thinner resonant head tuned
    ``resonant_ratio`` × it, hoop modes."""
    batter = Membrane(radius=radius, fundamental=fundamental, decay_time=decay_time,
                      modes=_head_modes(fundamental, band), decay_exponent=HEAD_DECAY_EXPONENT, name=name)
    resonant = Membrane(radius=radius, fundamental=fundamental * resonant_ratio, decay_time=1.2 * decay_time,
                        modes=1, areal_density=0.6 * MYLAR_HEAD_DENSITY, name=f"{name} resonant")
    fields.setdefault("rim", (1250.0, 2900.0, 4700.0))
    fields.setdefault("click", STICK_CLICK)
    return PieceSound(name=name, head=batter, resonant=resonant, head_coupling=coupling, **fields)


def kick(**overrides) -> PieceSound:
    """22-inch bass drum: low, short (a pillow inside), felt beater click, ported resonant head; its head's
    modes to 600 Hz (the felt's contact of 5–13 ms hardly excites those above)."""
    return replace(_drum("kick", 11 * INCH, 58.0, 0.18, resonant_ratio=1.08, band=600.0, click=5.0e-6, rim=(),
                         level=0.25), **overrides)


def snare_drum(**overrides) -> PieceSound:
    """14 × 5.5-inch snare: the batter of :func:`~warp_percussion.bodies.membrane.snare`, a thin
    snare-side head under the wires (held at ≈ 50 g: some 10 N of strainer tension on ≈ 20 g of wire)."""
    head = snare(decay_time=0.35)
    base = _drum("snare", head.radius, float(head.fundamental), 0.35, resonant_ratio=1.35, wires=1.0, wire_gate=500.0)
    return replace(base, **overrides)


def snare_solo(**overrides) -> PieceSound:
    """A concert snare: tighter head, crisper, denser wires."""
    fields = dict(head=snare(fundamental=380.0, decay_time=0.25, modes=_head_modes(380.0),
                             decay_exponent=HEAD_DECAY_EXPONENT), wires=1.5, wire_gate=300.0, glide=0.5)
    return replace(snare_drum(), name="snare_solo", **{**fields, **overrides})


def _tom(name, inches, fundamental, decay_time, overrides):
    return replace(_drum(name, inches / 2 * INCH, fundamental, decay_time, resonant_ratio=1.05, level=0.12),
                   **overrides)


def tom_high(**overrides) -> PieceSound:
    """10-inch rack tom."""
    return _tom("tom_high", 10, 200.0, 0.5, overrides)


def tom_mid(**overrides) -> PieceSound:
    """12-inch rack tom (the fundamental of :func:`~warp_percussion.bodies.membrane.tom`)."""
    return _tom("tom_mid", 12, float(tom().fundamental), 0.6, overrides)


def tom_floor(**overrides) -> PieceSound:
    """16-inch floor tom."""
    return _tom("tom_floor", 16, 95.0, 0.8, overrides)


def _timpano(name, inches, principal, overrides):
    head = replace(timpano(principal=principal, decay_time=2.5), radius=inches / 2 * INCH, name=name)
    return replace(PieceSound(name=name, head=head, glide=0.5, level=0.4), **overrides)


def timpani_32(**overrides) -> PieceSound:
    """32-inch timpano at D2 (principal (1, 1) mode)."""
    return _timpano("timpani_32", 32, 73.4, overrides)


def timpani_29(**overrides) -> PieceSound:
    """29-inch timpano at F2."""
    return _timpano("timpani_29", 29, 87.3, overrides)


def timpani_26(**overrides) -> PieceSound:
    """26-inch timpano at A2."""
    return _timpano("timpani_26", 26, 110.0, overrides)


def timpani_23(**overrides) -> PieceSound:
    """23-inch timpano at D3."""
    return _timpano("timpani_23", 23, 146.8, overrides)


def hihat(**overrides) -> PieceSound:
    """14-inch hi-hat: a plate whose decay the pedal sets (open 1.5 s, closed 40 ms)."""
    plate = Plate(radius=7 * INCH, mass=0.9, lowest=420.0, exponent=1.55, mode_count=110, decay_time=1.5,
                  decay_exponent=0.5, seed=14)
    return replace(PieceSound(name="hihat", plate=plate, closed_decay_time=0.04, click=STICK_CLICK, level=60.0), **overrides)


def crash(**overrides) -> PieceSound:
    """18-inch crash: long, dense; a hand chokes it."""
    plate = Plate(radius=9 * INCH, mass=1.4, lowest=230.0, exponent=1.6, mode_count=140, decay_time=3.5,
                  decay_exponent=0.6, bell=(760.0, 1610.0, 2540.0), bell_decay_time=2.5, seed=18)
    return replace(PieceSound(name="crash", plate=plate, click=STICK_CLICK, level=80.0), **overrides)


def ride(**overrides) -> PieceSound:
    """20-inch ride: heavier, longer, with a bright, pitched bell."""
    plate = Plate(radius=10 * INCH, mass=2.4, lowest=190.0, exponent=1.7, mode_count=140, decay_time=6.0,
                  decay_exponent=0.7, bell=(690.0, 1460.0, 2330.0, 3310.0, 4370.0), bell_decay_time=5.0, seed=20)
    return replace(PieceSound(name="ride", plate=plate, click=STICK_CLICK, level=60.0), **overrides)


PIECE_SOUNDS = {
    "kick": kick,
    "snare": snare_drum,
    "tom_high": tom_high,
    "tom_mid": tom_mid,
    "tom_floor": tom_floor,
    "hihat": hihat,
    "crash": crash,
    "ride": ride,
    "timpani_32": timpani_32,
    "timpani_29": timpani_29,
    "timpani_26": timpani_26,
    "timpani_23": timpani_23,
    "snare_solo": snare_solo,
}
"""Piece sound presets by name: each builder takes :class:`PieceSound` fields as overrides."""


def load_piece_sound(preset: str, **overrides) -> PieceSound:
    """The sound preset ``preset`` with some :class:`PieceSound` fields replaced.

    Raises:
        UserError: Unknown preset or field, or a bad value.
    """
    if preset not in PIECE_SOUNDS:
        raise UserError(f"unknown piece sound {preset!r}; available: {', '.join(PIECE_SOUNDS)}")
    unknown = sorted(set(overrides) - set(PieceSound.__dataclass_fields__) - {"name"})
    if unknown or "name" in overrides:
        raise UserError(f"piece sound {preset}: unknown key(s) {', '.join(unknown or ['name'])}; "
                        f"known: {', '.join(k for k in PieceSound.__dataclass_fields__ if k != 'name')}")
    return PIECE_SOUNDS[preset](**overrides)
