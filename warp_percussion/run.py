"""The pipeline: scenario → (characters, reference) → Model → simulator → :class:`RunResult` → files."""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import warp as wp

from .character import Character, load_character
from .errors import UserError
from .reference import Reference, load_reference, smooth_stroke
from .scenario import Scenario, load_scenario
from .simulator import SimOptions, Simulator
from .types import build_model, build_reference_bank

TRAJECTORY_KEYS = ("time", "q", "qd", "tau", "q_ref", "tip", "tip_ref", "body_pos", "body_rot")
"""Arrays of ``RunResult.trajectories``: ``time`` (frame_count,) [s]; ``q``, ``qd``, ``tau``,
``q_ref`` (variants, frames, dof_count) [rad, rad/s, N·m, rad]; ``tip``, ``tip_ref`` (variants,
frames, hand_count, 3) [m]; ``body_pos`` (variants, frames, dof_count, 3) [m]; ``body_rot``
(variants, frames, dof_count, 4) quaternions (x, y, z, w)."""


@dataclass
class RunResult:
    """What a run produced.

    Attributes:
        trajectories: Recorded arrays, see :data:`TRAJECTORY_KEYS`.
        metrics: Per-variant ``tip_rms_error`` [m], ``joint_rms_error`` [rad] (actuated DOF),
            ``tip_max_error`` [m] and ``diverged`` (bool), each shaped (variants,).
        scenario: The validated scenario.
        characters: One character per variant.
        wall_time: Seconds spent stepping.
    """

    trajectories: dict[str, np.ndarray]
    metrics: dict[str, np.ndarray]
    scenario: Scenario
    characters: list[Character]
    wall_time: float = 0.0
    info: dict = field(default_factory=dict)

    @property
    def variant_count(self) -> int:
        return len(self.characters)

    def summary(self) -> dict:
        """JSON-ready summary: scenario, metrics (per variant) and run facts."""
        return {
            "scenario": self.scenario.name,
            "source": self.scenario.source,
            "settings": self.scenario.data,
            "variants": self.variant_count,
            "dof_count": self.characters[0].dof_count,
            "joint_names": list(self.characters[0].joint_names),
            "metrics": {k: np.asarray(v).tolist() for k, v in self.metrics.items()},
            "wall_time_s": self.wall_time,
            **self.info,
        }

    def save(self, out_dir) -> Path:
        """Write ``summary.json`` and ``trajectories.npz`` into ``out_dir``; each file appears whole
        (written under a temporary name, then renamed)."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        _atomic_write(out / "trajectories.npz", lambda f: np.savez_compressed(f, **self.trajectories))
        text = json.dumps(self.summary(), indent=2, default=_json_default)
        _atomic_write(out / "summary.json", lambda f: f.write(text.encode()))
        return out


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _atomic_write(path: Path, write) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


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


def scenario_character(scenario: Scenario) -> Character:
    """The character a scenario describes."""
    c = scenario["character"]
    params = dict(c["params"])
    for key in ("ks", "kd"):
        value = scenario[f"control.{key}"]
        if value is not None:
            params[key] = value
    return load_character(c["preset"], stature=c["stature"], body_mass=c["body_mass"], **params)


def scenario_reference(scenario: Scenario, character: Character) -> Reference:
    """The reference a scenario describes, checked against the character and the run's length."""
    r = scenario["reference"]
    duration = scenario["sim.duration"]
    if r["kind"] == "file":
        if not r["file"]:
            raise UserError(f"{scenario.source}: 'reference.file' is required when reference.kind = \"file\"")
        ref = load_reference(scenario.base_dir / r["file"])
    else:
        ref = smooth_stroke(character, rate=r["rate"], duration=r["duration"] or duration, period=r["period"])
    ref.validate(dof_count=character.dof_count, duration=duration, source=f"{scenario.source}: reference")
    return ref


def simulate(
    characters: list[Character],
    references: list[Reference],
    reference_index: np.ndarray,
    options: SimOptions,
    *,
    control: dict | None = None,
    device=None,
    progress=None,
):
    """Run a batch: one character per variant, each tracking ``references[reference_index[v]]``.

    ``control`` holds the per-variant (or scalar) IK and feed-forward settings of
    :func:`~warp_percussion.types.build_model`. Returns the simulator's
    :class:`~warp_percussion.simulator.SimOutput`.
    """
    control = control or {}
    with wp.ScopedDevice(device):
        model = build_model(characters, **control)
        bank = build_reference_bank(references, reference_index)
        q0 = np.stack([references[k].q[0] for k in reference_index])
        return Simulator(model, bank, options, q0).run(progress=progress)


def run_scenario(name_or_path, overrides=None, device=None, *, progress=None) -> RunResult:
    """Run a bundled scenario (by name) or a scenario file.

    Args:
        name_or_path: Scenario name, TOML path, or an already loaded :class:`Scenario`.
        overrides: ``{"key.path": value}`` or ``["key.path=value", ...]``.
        device: Warp device; default: the scenario's ``sim.device``.
        progress: Optional callback: ``progress(0)`` when stepping starts, then
            ``progress(variant_steps)`` after each chunk.
    """
    scenario = name_or_path if isinstance(name_or_path, Scenario) else load_scenario(name_or_path, overrides)
    character = scenario_character(scenario)
    reference = scenario_reference(scenario, character)
    variants = scenario["variants"]
    characters = [character] * variants
    ctl = scenario["control"]
    sim = scenario["sim"]
    options = SimOptions(
        mode=ctl["mode"], dt=sim["dt"], duration=sim["duration"], record_rate=sim["record_rate"],
        thread_count=sim["threads"], chunk_count=8 if progress else 1,
    )
    control = {k: ctl[k] for k in ("ik_gain", "ik_damping", "ik_nullspace_gain", "ik_nullspace_reference",
                                   "gravity_compensation")}
    out = simulate(
        characters, [reference], np.zeros(variants, np.int32), options, control=control,
        device=device or sim["device"], progress=progress,
    )
    rec = out.recording
    trajectories = {"time": out.time, **{k: rec[k] for k in TRAJECTORY_KEYS if k in rec}}
    metrics = tracking_metrics(trajectories, character.actuated, out.diverged)
    return RunResult(
        trajectories=trajectories,
        metrics=metrics,
        scenario=scenario,
        characters=characters,
        wall_time=out.wall_time,
        info={"mode": ctl["mode"], "dt": sim["dt"], "record_rate": 1.0 / (options.record_every * sim["dt"])},
    )
