"""The pipeline: scenario → (characters, drums, references) → Model → simulator → :class:`RunResult` → files."""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import warp as wp

from ..bodies.character import Character
from ..bodies.drum import Drum
from ..bodies.membrane import Membrane, membrane_model
from ..bodies.reference import Reference
from ..core.errors import UserError
from ..core.files import atomic_write, json_default
from ..core.memory import REFERENCE_BUILD_COPIES, Estimate, audio_estimate, simulation_estimate
from ..core.progress import progress_reporter
from ..gestures.ik import REACH_TOLERANCE, solve_ik
from ..sim.collisions import find_stick_collisions
from ..sim.io import build_model, build_reference_bank
from ..sim.kinematics import forward_kinematics, model_forward_kinematics
from ..sim.simulator import SimOptions, SimOutput, Simulator
from ..sim.strikes import match_strikes, strike_table
from ..sim.types import Model
from .build import SHARED_KEYS, build_variants, reference_is_seeded, scenario_character, scenario_membrane
from .rehearsal import Rehearsal, rehearses
from .scenario import Scenario, load_scenario

__all__ = [
    "METRIC_UNITS",
    "RESULT_KEYS",
    "RunResult",
    "STRIKES_PER_SECOND",
    "TRAJECTORY_KEYS",
    "memory_estimate",
    "run_scenario",
    "run_scenarios",
    "simulate",
    "start_postures",
    "tracking_metrics",
    "variant_scenarios",
]

if TYPE_CHECKING:
    import pandas as pd

log = logging.getLogger("warp_percussion")

TRAJECTORY_KEYS = (
    "time", "q", "qd", "tau", "q_ref", "tip", "tip_ref", "butt", "contact_force", "body_pos", "body_rot",
)
"""Arrays of ``RunResult.trajectories``: ``time`` (frame_count,) [s]; ``q``, ``qd``, ``tau``,
``q_ref`` (variants, frames, dof_count) [rad, rad/s, N·m, rad]; ``tip``, ``tip_ref``, ``butt``
(variants, frames, hand_count, 3) [m]; ``contact_force`` (variants, frames, hand_count, 3) [N], the
drum's force on each tip at the frame instant; ``body_pos`` (variants, frames, dof_count, 3) [m];
``body_rot`` (variants, frames, dof_count, 4) quaternions (x, y, z, w)."""


RESULT_KEYS = ("q", "q_ref", "tip", "tip_ref", "butt")
"""Recorded arrays a run's results read whatever it keeps: the tracking metrics (``q``, ``q_ref``, ``tip``,
``tip_ref``) and the stick collisions (``tip``, ``butt``); a rehearsed batch also reads ``contact_force``
(:meth:`~.rehearsal.Rehearsal.update`)."""


METRIC_UNITS = {
    "tip_rms_error": "m", "tip_max_error": "m", "joint_rms_error": "rad", "strike_time_rms": "s",
    "strike_position_rms": "m", "reach_error": "m",
}
"""Units of the physical metrics of :class:`RunResult` (the others are counts or flags)."""


@dataclass
class RunResult:
    """What a run produced.

    Attributes:
        trajectories: Recorded arrays, see :data:`TRAJECTORY_KEYS`.
        metrics: A table (pandas DataFrame), one row per variant (index ``variant``), one column
            per metric (``result.metrics["tip_rms_error"]`` is that column, shape (variants,)):
            ``tip_rms_error`` [m], ``tip_max_error`` [m],
            ``joint_rms_error`` [rad] (actuated DOF), ``diverged`` (bool), ``strike_count``,
            ``strike_overflow``, ``missed_strikes`` (intended strikes with no event),
            ``extra_strikes`` (events matching no intended strike), ``strike_time_rms`` [s] and
            ``strike_position_rms`` [m] over the matched strikes (NaN when none), ``stick_collisions``,
            ``reach_error`` [m] (how far the reference's joint angles miss its tip path; over
            :data:`~warp_percussion.gestures.ik.REACH_TOLERANCE`: out of reach, NaN: not solved here).
        scenario: The validated (base) scenario.
        characters: One character per variant.
        drums: One drum per variant.
        references: The distinct references; variant v tracks ``references[reference_index[v]]``.
        reference_index: Shape (variants,).
        strikes: One row per strike event (see :data:`warp_percussion.sim.strikes.STRIKE_COLUMNS`).
        strike_forces: Normal force [N] of each strike row from its onset, sampled at
            ``info["force_rate"]``, shape (strike_count, window_length), float32.
        scenarios: One scenario per variant.
        wall_time: Seconds spent stepping (every play, rehearsals included).
        info: Run facts: ``mode``, ``dt`` [s], ``record_rate`` [Hz], ``force_rate`` [Hz], …, and for a rehearsed
            batch ``rehearsal`` (see :meth:`~.rehearsal.Rehearsal.final`).
        folder: The run folder it was saved to or loaded from, else None.
    """

    trajectories: dict[str, np.ndarray]
    metrics: pd.DataFrame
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
    folder: Path | None = None

    def __post_init__(self):
        import pandas as pd  # where a table is built, not when the package loads

        if not isinstance(self.metrics, pd.DataFrame):  # {name: (variants,) array}, as the pipeline builds them
            self.metrics = pd.DataFrame({k: np.asarray(v) for k, v in self.metrics.items()},
                                        index=pd.RangeIndex(len(self.characters), name="variant"))

    @property
    def variant_count(self) -> int:
        return len(self.characters)

    def __repr__(self) -> str:
        time = self.trajectories.get("time")
        duration = f"{time[-1] - time[0]:.3f} s" if time is not None and len(time) else "no frames"
        diverged = int(self.metrics["diverged"].sum()) if "diverged" in self.metrics else 0
        files = f"saved in {str(self.folder)!r}" if self.folder else "not saved (.save(folder))"
        return (f"<RunResult {self.scenario.name!r}: {self.variant_count} variant(s), mode {self.info.get('mode', '?')}, "
                f"{duration}, {len(self.strikes)} strike(s), {diverged} diverged; {files}>")

    def summary(self) -> dict:
        """JSON-ready summary: scenario, metrics (per variant), the drum and run facts."""
        drum = self.drums[0]
        return {
            "scenario": self.scenario.name,
            "source": self.scenario.source,
            "settings": self._as_recorded(self.scenario.data),
            "variants": self.variant_count,
            "dof_count": self.characters[0].dof_count,
            "joint_names": list(self.characters[0].joint_names),
            "springs": {k: self.characters[0].joint_values(k).tolist() for k in ("ks", "kd")},  # after control.player
            "metrics": {k: np.asarray(v).tolist() for k, v in self.metrics.items()},
            "drum": {k: getattr(drum, k) for k in drum.__dataclass_fields__ if k != "params"},
            **({"variant_settings": [self._as_recorded(v.data) for v in self.scenarios]} if self._variants_differ()
               else {}),
            "wall_time_s": self.wall_time,
            "info": self.info,
        }

    def _as_recorded(self, data: dict) -> dict:
        """Scenario settings ``data`` with ``sim.record_rate`` as recorded (a whole number of steps per frame,
        at most one frame per step), not as asked."""
        rate = self.info.get("record_rate", data["sim"]["record_rate"])
        return {**data, "sim": {**data["sim"], "record_rate": rate}}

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
        self.folder = out
        return out


def tracking_metrics(trajectories: dict[str, np.ndarray], actuated: np.ndarray, diverged: np.ndarray) -> dict:
    """Per-variant tracking errors of a recording (see :class:`RunResult`), in float64, one variant at
    a time: a reduction over a whole batch sums in an order its size sets, and the whole batch's
    float64 tips, angles and differences took another third of its recording (136 B a variant and
    frame at 8 DOF and one hand; ``tests/pipeline/test_tracking_metrics.py``)."""
    tip, tip_ref, q, q_ref = (trajectories[k] for k in ("tip", "tip_ref", "q", "q_ref"))
    tip_rms, tip_max, joint_rms = (np.empty(len(q)) for _ in range(3))
    for v in range(len(q)):
        tip_error = np.linalg.norm(tip[v].astype(np.float64) - tip_ref[v].astype(np.float64), axis=-1)  # (T, H)
        joint_error = (q[v].astype(np.float64) - q_ref[v].astype(np.float64))[:, actuated]
        tip_rms[v], tip_max[v] = np.sqrt(np.mean(tip_error**2)), tip_error.max()
        joint_rms[v] = np.sqrt(np.mean(joint_error**2))
    return {
        "tip_rms_error": tip_rms,
        "tip_max_error": tip_max,
        "joint_rms_error": joint_rms,
        "diverged": np.asarray(diverged, dtype=bool),
    }


def run_scenarios(scenarios: list[Scenario], *, device=None, progress=None, stages=None,
                  strict_reach: bool = True, recorded: tuple[str, ...] | None = None) -> RunResult:
    """Run one variant per scenario, all in one batch.

    Each scenario brings its own character, drum, reference (at any capture rate) and control
    gains; they must agree on :data:`SHARED_KEYS` and have characters of one joint tree (split a
    mixed list with :func:`batch_groups`). Characters and references that several scenarios
    describe identically are built once.

    Args:
        scenarios: Validated scenarios, one per variant (their ``variants`` key is ignored).
        device: Warp device; default: the first scenario's ``sim.device``.
        progress: ``True`` for a progress bar, or a callback ``progress(variant_steps)`` (see
            :mod:`warp_percussion.core.progress`); a rehearsed batch's plays each report their share,
            so the calls add up to variants × steps.
        stages: Optional callback ``stages(name, seconds)`` as each stage ends: ``"references"``
            (characters, drums, references), ``"model"``, ``"simulation"``, ``"results"`` (strike
            tables, metrics).
        strict_reach: A synthetic performance or edit out of its body's reach is an error
            (:class:`UserError`); otherwise (a sweep) it is simulated from the closest angles, flagged
            in the ``reach_error`` metric and named in a warning, and the other variants carry on.
        recorded: The trajectories to keep (keys of :data:`TRAJECTORY_KEYS`; default all): the batch
            records only these and :data:`RESULT_KEYS` frame by frame (``SimOptions.recorded``), and
            ``RunResult.trajectories`` holds those and ``time``; ``()`` for a caller that writes no
            trajectories (a dataset's shard). The metrics and strikes are the same bits either way.
    """
    clock = _StageClock(stages)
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
    characters, drums, references, reference_index = build_variants(scenarios, strict_reach=strict_reach)
    clock.done("references")
    sim = base.sim
    intended = max((int(np.bincount(r.strikes.hand, minlength=1).max()) if r.strikes.count else 0)
                   for r in references)
    counts = _rehearsal_counts(scenarios, references, reference_index)
    rehearsals = int(counts.max())
    recorded = TRAJECTORY_KEYS[1:] if recorded is None else recorded  # default: the trajectories (no tilt)
    recorded = tuple(dict.fromkeys(RESULT_KEYS + (("contact_force",) if rehearsals else ()) + tuple(recorded)))
    options = SimOptions(
        mode=base.control.mode, dt=sim.dt, duration=sim.duration, record_rate=sim.record_rate,
        thread_count=sim.threads, chunk_count=8 if progress else 1, contact_substeps=sim.contact_substeps,
        merge_gap=sim.merge_gap, force_window=sim.force_window,
        strike_capacity=sim.strike_capacity or max(16, 2 * intended * characters[0].hand_count + 8),
        recorded=recorded,
    )
    recorded_rate = 1.0 / (options.record_every * sim.dt)
    if abs(recorded_rate - sim.record_rate) > 1e-6 * sim.record_rate:
        log.warning("%s: 'sim.record_rate' %g Hz is recorded at %g Hz, every %d step(s) of sim.dt %g s",
                    base.source, sim.record_rate, recorded_rate, options.record_every, sim.dt)
    control = {k: np.array([s[f"control.{k}"] for s in scenarios], np.float32) for k in
               ("ik_gain", "ik_damping", "ik_nullspace_gain", "ik_nullspace_reference", "gravity_compensation")}
    membranes = ([scenario_membrane(s, d) for s, d in zip(scenarios, drums)]
                 if base.drum.membrane_coupling else None)
    plays = rehearsals + 1
    with progress_reporter(progress, len(scenarios) * options.step_count, "variant-step",
                           description=base.name) as report:
        stepping = []  # seconds each play spent stepping
        # each play reports its share, so that a caller's total (a sweep's included) is the run's steps
        per_play = (lambda variant_steps: report(variant_steps / plays)) if report else None

        def play(played, index):
            out = simulate(characters, played, index, options, drums=drums, control=control, membranes=membranes,
                           device=device or sim.device, progress=per_play, clock=clock)
            stepping.append(out.wall_time)
            table, forces = strike_table(out, drums)
            return out, match_strikes(table, references, reference_index, drums), forces

        out, table, forces = play(references, reference_index)
        rehearsal = Rehearsal.start(out.time, references, reference_index, drums, counts) if rehearsals else None
        for _ in range(rehearsals):
            out, table, forces = play(*rehearsal.update(out.recording, table))
    rec = out.recording
    trajectories = {"time": out.time, **{k: rec[k] for k in TRAJECTORY_KEYS if k in rec}}
    if rehearsal:  # a rehearsed variant is tracked against what was asked, not its rehearsed command
        tip_ref = trajectories["tip_ref"] = np.array(rec["tip_ref"])
        rehearsed = counts > 0  # the others keep the recorded reference: each variant as it plays alone
        tip_ref[rehearsed] = rehearsal.intended[rehearsed].astype(tip_ref.dtype)
    metrics = tracking_metrics(trajectories, characters[0].actuated, out.diverged)
    metrics.update(_strike_metrics(table, references, reference_index, out))
    metrics["stick_collisions"] = _stick_collision_count(trajectories, characters)
    metrics["reach_error"] = _reach_errors(references, reference_index)
    clock.done("results")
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
        wall_time=sum(stepping),
        info={"mode": base.control.mode, "dt": sim.dt, "record_rate": recorded_rate,
              "force_rate": options.force_rate, "contact_substeps": options.contact_substeps,
              "membrane_coupling": bool(base.drum.membrane_coupling),
              **({"rehearsal": rehearsal.final(table)} if rehearsal else {})},
    )


def _rehearsal_counts(scenarios: list[Scenario], references: list[Reference],
                      reference_index: np.ndarray) -> np.ndarray:
    """Rehearsals of each variant (:mod:`.rehearsal`), shape (variants,): its ``control.rehearsals`` where it
    :func:`~.rehearsal.rehearses` and its own reference has intended strikes with known speeds, else 0 (as it
    would alone, whatever else the batch holds)."""
    known = [bool(np.isfinite(r.strikes.velocity).any()) for r in references]
    return np.array([int(s["control.rehearsals"]) if known[k] and rehearses(s) else 0
                     for s, k in zip(scenarios, reference_index)])


class _StageClock:
    """Reports ``stages(name, seconds)`` for each stage of a run as it ends (nothing without ``stages``)."""

    def __init__(self, stages):
        self.stages = stages
        self.last = time.perf_counter()

    def done(self, name: str) -> None:
        now = time.perf_counter()
        if self.stages:
            self.stages(name, now - self.last)
        self.last = now


def _reach_errors(references: list[Reference], reference_index: np.ndarray) -> np.ndarray:
    """Each variant's reference's largest tip miss by its joint angles [m] (NaN: not solved here), with a
    warning naming the variants whose gesture is out of reach."""
    miss = np.array([references[k].meta.get("ik_tip_error_max", np.nan) for k in reference_index], dtype=np.float64)
    far = np.flatnonzero(miss > REACH_TOLERANCE)
    if far.size:
        named = ", ".join(map(str, far[:10])) + (" ..." if far.size > 10 else "")
        log.warning("variant(s) %s: the gesture is out of the body's reach (up to %.1f mm); simulated from the "
                    "closest angles, flagged in reach_error", named, 1e3 * miss[far].max())
    return miss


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
    def rms(column):  # per variant over its matched strikes, NaN without any
        squares = np.bincount(matched["variant"].to_numpy(), matched[column].to_numpy() ** 2, minlength=v)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(matched_counts > 0, np.sqrt(squares / matched_counts), np.nan)

    time_rms, position_rms = rms("time_error"), rms("position_error")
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
    clock: _StageClock | None = None,
) -> SimOutput:
    """Run a batch: one character and drum per variant, each tracking ``references[reference_index[v]]``.

    ``drums`` default to none within reach (no contact). ``control`` holds the per-variant (or
    scalar) IK and feed-forward settings of :func:`~warp_percussion.sim.io.build_model`. ``membranes`` (one per variant) switch on the
    two-way coupling of the contact with the drum heads' membranes. ``clock`` times the
    ``"model"`` and ``"simulation"`` stages.
    """
    control = control or {}
    clock = clock or _StageClock(None)
    with wp.ScopedDevice(device):
        model = build_model(characters, drums, **control)
        bank = build_reference_bank(references, reference_index)
        q0 = start_postures(model, characters, references, reference_index, drums)
        head = None
        if membranes is not None:
            head = membrane_model(membranes, variant_count=len(reference_index),
                                  time_step=(options.dt, options.dt / options.contact_substeps))
        clock.done("model")
        out = Simulator(model, bank, options, q0, head=head).run(progress=progress)
        clock.done("simulation")
        return out


STRIKES_PER_SECOND = 20.0
"""Most strikes a hand plays per second, for sizing strike buffers before the reference is built."""


def memory_estimate(scenario: Scenario, *, variants: int | None = None) -> Estimate:
    """What running ``variants`` (default: the scenario's) of ``scenario`` allocates (see
    :mod:`warp_percussion.memory`), and its sound when ``outputs.audio`` is on."""
    character = scenario_character(scenario)
    sim = scenario.sim
    variants = scenario.variants if variants is None else variants
    hands = character.hand_count
    capacity = sim.strike_capacity or 16 + 2 * STRIKES_PER_SECOND * sim.duration * hands
    seeded, rehearsed = reference_is_seeded(scenario), rehearses(scenario)  # either: a reference per variant
    r = scenario.reference
    generated = r.kind in REFERENCE_BUILD_COPIES  # built here at reference.rate, as long as reference.duration
    frames = (r.duration or sim.duration) * r.rate + 1 if generated else None
    estimate = simulation_estimate(variants, sim.duration, sim.dt, sim.record_rate, character.dof_count,
                                   hands, capacity, sim.force_window, sim.contact_substeps,
                                   drivers="variants, sim.duration, sim.record_rate"
                                   + (", sim.strike_capacity" if sim.strike_capacity else "")
                                   + (", control.rehearsals" if rehearsed else "")
                                   + (", reference.rate" + (", reference.duration" if r.duration else "")
                                      if generated else ""),
                                   references=variants if seeded or rehearsed else 1, reference_frames=frames,
                                   generated=(variants if seeded else 1) if generated else 0, kind=r.kind)
    if scenario.outputs.audio:
        estimate += audio_estimate(variants, sim.duration + scenario.audio.tail, scenario.audio.sample_rate,
                                   scenario.drum.modes or 200, "outputs.audio, audio.tail, audio.sample_rate")
    return estimate


def start_postures(model: Model, characters: list[Character], references: list[Reference],
                   reference_index: np.ndarray, drums: list[Drum] | None) -> np.ndarray:
    """Each variant's joint angles at t = 0 [rad], shape (variants, dof_count): no run starts in contact.

    A variant starts at its reference's first frame, unless those angles put a stick inside the
    drum's head or rim (a reference recorded on another body: a smaller character given the
    performer's angles reaches lower). Then it starts from the posture solved for its own body
    (:func:`~warp_percussion.gestures.ik.solve_ik`, from those angles) that puts each tip where the
    reference's first frame has it, in both control modes alike. The first tips of the whole batch
    are one forward-kinematics launch on its ``model``.

    Raises:
        UserError: A variant whose solved posture still touches the drum, naming the variant, the
            stick and the depth.
    """
    q0 = np.stack([references[k].q[0] for k in reference_index]).astype(np.float64)
    if drums is None:
        return q0
    tips = model_forward_kinematics(model, q0).tip
    radii = {id(c): np.array([s.tip_radius for s in c.sticks]) for c in characters}  # per distinct body
    solved: dict[tuple[int, int, int], np.ndarray] = {}
    for v, (character, drum, tip) in enumerate(zip(characters, drums, tips)):
        radius = radii[id(character)]
        gap, _ = drum.gap(tip, radius)
        if gap.min() >= 0.0:
            continue
        key = (id(character), int(reference_index[v]), id(drum))
        if key not in solved:
            solved[key] = _clear_start(character, references[reference_index[v]], drum, v, gap, radius)
        q0[v] = solved[key]
    return q0


def _clear_start(character: Character, reference: Reference, drum: Drum, variant: int, gap: np.ndarray,
                 radius: np.ndarray) -> np.ndarray:
    """The posture of :func:`start_postures` for a variant whose first angles leave its sticks ``gap``
    [m] from the drum, shape (hand_count,), some negative; ``radius``: the tips' radii [m]."""
    hand = int(np.argmin(gap))
    log.info("variant %d: the reference's first posture puts stick %d %.1f mm inside the drum; starting from the "
             "posture solved for this body", variant, hand, -1e3 * gap[hand])
    q = np.asarray(reference.q[0], dtype=np.float64)
    q = solve_ik(character, reference.tip[:1], posture=q).q[0]
    gap, on_rim = drum.gap(forward_kinematics(character, q).tip, radius)
    if gap.min() < 0.0:
        hand = int(np.argmin(gap))
        raise UserError(f"variant {variant}: stick {hand} starts {-1e3 * gap[hand]:.1f} mm inside the drum's "
                        f"{'rim' if on_rim[hand] else 'head'} and no contact-free start posture was found for its "
                        "body; raise the reference's first tip position or move the drum")
    return q


def variant_scenarios(scenario: Scenario) -> list[Scenario]:
    """The ``variants`` copies of a scenario; copy ``i`` has seed ``seed + i`` (its own jitter)."""
    return [replace(scenario, data={**scenario.data, "seed": scenario.seed + i, "variants": 1})
            for i in range(scenario.variants)]


def run_scenario(name_or_path, *, overrides=None, device=None, progress=None) -> RunResult:
    """Run a bundled scenario (by name) or a scenario file, all its variants in one batch.

    Args:
        name_or_path: Scenario name, TOML path, or an already loaded :class:`Scenario`.
        overrides: ``{"key.path": value}`` or ``["key.path=value", ...]``.
        device: Warp device; default: the scenario's ``sim.device``.
        progress: ``True`` for a progress bar, or a callback ``progress(variant_steps)`` (see
            :mod:`warp_percussion.core.progress`).

    Example::

        result = run_scenario("french-legato", overrides={"variants": 2}, progress=True)
        result.metrics["tip_rms_error"]    # [m], one row per variant
    """
    scenario = name_or_path if isinstance(name_or_path, Scenario) else load_scenario(name_or_path, overrides=overrides)
    result = run_scenarios(variant_scenarios(scenario), device=device, progress=progress)
    result.scenario = scenario
    return result
