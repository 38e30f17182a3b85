"""The pipeline: scenario → (characters, drums, references) → Model → simulator → :class:`RunResult` → files."""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import warp as wp

from ..bodies.character import Character
from ..bodies.drum import Drum
from ..bodies.membrane import Membrane, membrane_model
from ..bodies.reference import Reference
from ..core.errors import UserError
from ..core.files import atomic_write, json_default
from ..core.memory import Estimate, audio_estimate, simulation_estimate
from ..sim.collisions import find_stick_collisions
from ..sim.io import build_model, build_reference_bank
from ..sim.simulator import SimOptions, SimOutput, Simulator
from ..sim.strikes import match_strikes, strike_table
from .build import SHARED_KEYS, build_variants, scenario_character, scenario_membrane
from .scenario import Scenario, load_scenario

log = logging.getLogger("warp_percussion")

TRAJECTORY_KEYS = (
    "time", "q", "qd", "tau", "q_ref", "tip", "tip_ref", "butt", "contact_force", "body_pos", "body_rot",
)
"""Arrays of ``RunResult.trajectories``: ``time`` (frame_count,) [s]; ``q``, ``qd``, ``tau``,
``q_ref`` (variants, frames, dof_count) [rad, rad/s, N·m, rad]; ``tip``, ``tip_ref``, ``butt``
(variants, frames, hand_count, 3) [m]; ``contact_force`` (variants, frames, hand_count, 3) [N], the
drum's force on each tip at the frame instant; ``body_pos`` (variants, frames, dof_count, 3) [m];
``body_rot`` (variants, frames, dof_count, 4) quaternions (x, y, z, w)."""


METRIC_UNITS = {
    "tip_rms_error": "m", "tip_max_error": "m", "joint_rms_error": "rad", "strike_time_rms": "s",
    "strike_position_rms": "m",
}
"""Units of the physical metrics of :class:`RunResult` (the others are counts or flags)."""


@dataclass
class RunResult:
    """What a run produced.

    Attributes:
        trajectories: Recorded arrays, see :data:`TRAJECTORY_KEYS`.
        metrics: Per-variant arrays (variants,): ``tip_rms_error`` [m], ``tip_max_error`` [m],
            ``joint_rms_error`` [rad] (actuated DOF), ``diverged`` (bool), ``strike_count``,
            ``strike_overflow``, ``missed_strikes`` (intended strikes with no event),
            ``extra_strikes`` (events matching no intended strike), ``strike_time_rms`` [s] and
            ``strike_position_rms`` [m] over the matched strikes (NaN when none).
        scenario: The validated (base) scenario.
        characters: One character per variant.
        drums: One drum per variant.
        references: The distinct references; variant v tracks ``references[reference_index[v]]``.
        reference_index: Shape (variants,).
        strikes: One row per strike event (see :data:`warp_percussion.sim.strikes.STRIKE_COLUMNS`).
        strike_forces: Normal force [N] of each strike row from its onset, sampled at
            ``info["force_rate"]``, shape (strike_count, window_length), float32.
        scenarios: One scenario per variant.
        wall_time: Seconds spent stepping.
    """

    trajectories: dict[str, np.ndarray]
    metrics: dict[str, np.ndarray]
    scenario: Scenario
    characters: list[Character]
    drums: list[Drum]
    references: list[Reference]
    reference_index: np.ndarray
    strikes: object
    strike_forces: np.ndarray
    scenarios: list[Scenario] = field(default_factory=list)
    wall_time: float = 0.0
    info: dict = field(default_factory=dict)

    @property
    def variant_count(self) -> int:
        return len(self.characters)

    def summary(self) -> dict:
        """JSON-ready summary: scenario, metrics (per variant), the drum and run facts."""
        drum = self.drums[0]
        return {
            "scenario": self.scenario.name,
            "source": self.scenario.source,
            "settings": self.scenario.data,
            "variants": self.variant_count,
            "dof_count": self.characters[0].dof_count,
            "joint_names": list(self.characters[0].joint_names),
            "springs": {k: self.characters[0].joint_values(k).tolist() for k in ("ks", "kd")},  # after control.player
            "metrics": {k: np.asarray(v).tolist() for k, v in self.metrics.items()},
            "drum": {k: getattr(drum, k) for k in drum.__dataclass_fields__ if k != "params"},
            **({"variant_settings": [v.data for v in self.scenarios]} if self._variants_differ() else {}),
            "wall_time_s": self.wall_time,
            "info": self.info,
        }

    def _variants_differ(self) -> bool:
        """Whether the variants are more than the scenario's seeded copies (then each one's settings are saved)."""
        if not self.scenarios:
            return False
        return [s.data for s in self.scenarios] != [s.data for s in variant_scenarios(self.scenario)]

    def save(self, out_dir) -> Path:
        """Write ``summary.json``, ``trajectories.npz``, ``strikes.parquet`` and ``strike_forces.npy``
        into ``out_dir``; each file appears whole (written under a temporary name, then renamed)."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write(out / "trajectories.npz", lambda f: np.savez_compressed(f, **self.trajectories))
        atomic_write(out / "strikes.parquet", lambda f: self.strikes.to_parquet(f, index=False))
        atomic_write(out / "strike_forces.npy", lambda f: np.save(f, self.strike_forces))
        text = json.dumps(self.summary(), indent=2, default=json_default)
        atomic_write(out / "summary.json", lambda f: f.write(text.encode()))
        return out


def tracking_metrics(trajectories: dict[str, np.ndarray], actuated: np.ndarray, diverged: np.ndarray) -> dict:
    """Per-variant tracking errors of a recording (see :class:`RunResult`)."""
    tip_error = np.linalg.norm(trajectories["tip"] - trajectories["tip_ref"], axis=-1)  # (V, T, H)
    joint_error = (trajectories["q"] - trajectories["q_ref"])[..., actuated]
    return {
        "tip_rms_error": np.sqrt(np.mean(tip_error**2, axis=(1, 2))),
        "tip_max_error": tip_error.max(axis=(1, 2)),
        "joint_rms_error": np.sqrt(np.mean(joint_error**2, axis=(1, 2))),
        "diverged": np.asarray(diverged, dtype=bool),
    }


def run_scenarios(scenarios: list[Scenario], device=None, *, progress=None) -> RunResult:
    """Run one variant per scenario, all in one batch.

    Each scenario brings its own character, drum, reference (at any capture rate) and control
    gains; they must agree on :data:`SHARED_KEYS` and have characters of one joint tree (split a
    mixed list with :func:`batch_groups`). Characters and references that several scenarios
    describe identically are built once.

    Args:
        scenarios: Validated scenarios, one per variant (their ``variants`` key is ignored).
        device: Warp device; default: the first scenario's ``sim.device``.
        progress: Optional callback: ``progress(0)`` when stepping starts, then
            ``progress(variant_steps)`` after each chunk.
    """
    if not scenarios:
        raise UserError("run_scenarios needs at least one scenario")
    base = scenarios[0]
    for s in scenarios[1:]:
        for key in SHARED_KEYS:
            if s[key] != base[key]:
                raise UserError(
                    f"{s.source}: {key!r} = {s[key]!r} differs from {base[key]!r} of {base.source}; "
                    "variants of one batch must share it (run them as separate batches)"
                )
    characters, drums, references, reference_index = build_variants(scenarios)
    sim = base["sim"]
    intended = max((int(np.bincount(r.strikes.hand, minlength=1).max()) if r.strikes.count else 0)
                   for r in references)
    options = SimOptions(
        mode=base["control.mode"], dt=sim["dt"], duration=sim["duration"], record_rate=sim["record_rate"],
        thread_count=sim["threads"], chunk_count=8 if progress else 1, contact_substeps=sim["contact_substeps"],
        merge_gap=sim["merge_gap"], force_window=sim["force_window"],
        strike_capacity=sim["strike_capacity"] or max(16, 2 * intended * characters[0].hand_count + 8),
    )
    control = {k: np.array([s[f"control.{k}"] for s in scenarios], np.float32) for k in
               ("ik_gain", "ik_damping", "ik_nullspace_gain", "ik_nullspace_reference", "gravity_compensation")}
    membranes = ([scenario_membrane(s, d) for s, d in zip(scenarios, drums)]
                 if base["drum.membrane_coupling"] else None)
    out = simulate(characters, references, reference_index, options, drums=drums, control=control,
                   membranes=membranes, device=device or sim["device"], progress=progress)
    rec = out.recording
    trajectories = {"time": out.time, **{k: rec[k] for k in TRAJECTORY_KEYS if k in rec}}
    metrics = tracking_metrics(trajectories, characters[0].actuated, out.diverged)
    table, forces = strike_table(out, drums)
    table = match_strikes(table, references, reference_index, drums)
    metrics.update(_strike_metrics(table, references, reference_index, out))
    metrics["stick_collisions"] = _stick_collision_count(trajectories, characters)
    return RunResult(
        trajectories=trajectories,
        metrics=metrics,
        scenario=base,
        characters=characters,
        drums=drums,
        references=references,
        reference_index=reference_index,
        strikes=table,
        strike_forces=forces,
        scenarios=list(scenarios),
        wall_time=out.wall_time,
        info={"mode": base["control.mode"], "dt": sim["dt"], "record_rate": 1.0 / (options.record_every * sim["dt"]),
              "force_rate": options.force_rate, "contact_substeps": options.contact_substeps,
              "membrane_coupling": bool(base["drum.membrane_coupling"])},
    )


def _stick_collision_count(trajectories: dict, characters: list[Character]) -> np.ndarray:
    """Stick–stick collision episodes per variant (see :mod:`.collisions`), with a warning naming them."""

    radius = np.array([[s.radius for s in c.sticks] for c in characters])
    found = find_stick_collisions(trajectories["time"], trajectories["tip"], trajectories["butt"], radius)
    if len(found.events):
        first = found.events.iloc[0]
        log.warning(
            "sticks pass through each other (not simulated): %d episode(s) in %d variant(s), the first in variant %d "
            "at t = %.3f–%.3f s", len(found.events), int((found.count > 0).sum()), first["variant"],
            first["start_time"], first["end_time"])
    return found.count


def _strike_metrics(table, references, reference_index, out: SimOutput) -> dict:
    v = len(reference_index)
    counts = np.bincount(table["variant"].to_numpy(), minlength=v) if len(table) else np.zeros(v, int)
    matched = table[table["intended"] >= 0]
    matched_counts = np.bincount(matched["variant"].to_numpy(), minlength=v) if len(matched) else np.zeros(v, int)
    intended = np.array([references[k].strikes.count for k in reference_index])
    time_rms = np.full(v, np.nan)
    position_rms = np.full(v, np.nan)
    for variant, group in matched.groupby("variant"):
        time_rms[variant] = np.sqrt(np.mean(group["time_error"].to_numpy() ** 2))
        position_rms[variant] = np.sqrt(np.mean(group["position_error"].to_numpy() ** 2))
    return {
        "strike_count": counts,
        "strike_overflow": out.event_overflow,
        "missed_strikes": intended - matched_counts,
        "extra_strikes": counts - matched_counts,
        "strike_time_rms": time_rms,
        "strike_position_rms": position_rms,
    }


def simulate(
    characters: list[Character],
    references: list[Reference],
    reference_index: np.ndarray,
    options: SimOptions,
    *,
    drums: list[Drum] | None = None,
    control: dict | None = None,
    membranes: list[Membrane] | None = None,
    device=None,
    progress=None,
) -> SimOutput:
    """Run a batch: one character and drum per variant, each tracking ``references[reference_index[v]]``.

    ``drums`` default to none within reach (no contact). ``control`` holds the per-variant (or
    scalar) IK and feed-forward settings of :func:`~warp_percussion.sim.types.build_model`. ``membranes`` (one per variant) switch on the
    two-way coupling of the contact with the drum heads' membranes.
    """
    control = control or {}
    with wp.ScopedDevice(device):
        model = build_model(characters, drums, **control)
        bank = build_reference_bank(references, reference_index)
        q0 = np.stack([references[k].q[0] for k in reference_index])
        head = None
        if membranes is not None:
            head = membrane_model(membranes, variant_count=len(reference_index),
                                  time_step=(options.dt, options.dt / options.contact_substeps))
        return Simulator(model, bank, options, q0, head=head).run(progress=progress)


STRIKES_PER_SECOND = 20.0
"""Most strikes a hand plays per second, for sizing strike buffers before the reference is built."""


def memory_estimate(scenario: Scenario, variants: int | None = None) -> Estimate:
    """What running ``variants`` (default: the scenario's) of ``scenario`` allocates (see
    :mod:`warp_percussion.memory`), and its sound when ``outputs.audio`` is on."""
    character = scenario_character(scenario)
    sim = scenario["sim"]
    variants = scenario["variants"] if variants is None else variants
    hands = character.hand_count
    capacity = sim["strike_capacity"] or 16 + 2 * STRIKES_PER_SECOND * sim["duration"] * hands
    seeded = scenario["reference.kind"] == "performer" and (scenario["performer.jitter"] or scenario["performer.scatter"])
    estimate = simulation_estimate(variants, sim["duration"], sim["dt"], sim["record_rate"], character.dof_count,
                                   hands, capacity, sim["force_window"], sim["contact_substeps"],
                                   drivers="variants, sim.duration, sim.record_rate"
                                   + (", sim.strike_capacity" if sim["strike_capacity"] else ""),
                                   references=variants if seeded else 1)
    if scenario["outputs.audio"]:
        estimate += audio_estimate(variants, sim["duration"] + scenario["audio.tail"], scenario["audio.sample_rate"],
                                   scenario["drum.modes"] or 200, "outputs.audio, audio.tail, audio.sample_rate")
    return estimate


def variant_scenarios(scenario: Scenario) -> list[Scenario]:
    """The ``variants`` copies of a scenario; copy ``i`` has seed ``seed + i`` (its own jitter)."""
    return [replace(scenario, data={**scenario.data, "seed": scenario["seed"] + i, "variants": 1})
            for i in range(scenario["variants"])]


def run_scenario(name_or_path, overrides=None, device=None, *, progress=None) -> RunResult:
    """Run a bundled scenario (by name) or a scenario file, all its variants in one batch.

    Args:
        name_or_path: Scenario name, TOML path, or an already loaded :class:`Scenario`.
        overrides: ``{"key.path": value}`` or ``["key.path=value", ...]``.
        device: Warp device; default: the scenario's ``sim.device``.
        progress: Optional callback: ``progress(0)`` when stepping starts, then
            ``progress(variant_steps)`` after each chunk.
    """
    scenario = name_or_path if isinstance(name_or_path, Scenario) else load_scenario(name_or_path, overrides)
    result = run_scenarios(variant_scenarios(scenario), device=device, progress=progress)
    result.scenario = scenario
    return result
