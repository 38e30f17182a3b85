"""From scenarios to the simulator's inputs: each variant's character, drum, membrane and reference,
built once per distinct value, and the batches of variants that can share one simulation."""

from __future__ import annotations

import json
from dataclasses import fields

import numpy as np

from ..bodies.character import Character, load_character, player_arm
from ..bodies.drum import Drum, load_drum
from ..bodies.membrane import TUNING_KEYS, Membrane, drum_membrane
from ..bodies.reference import Reference, load_reference
from ..core.errors import UserError
from ..gestures.editing import Edit, EditedGesture, design_edit, solve_edits
from ..gestures.performer import Design, PerformerParams, design_many, perform_designs
from ..gestures.stroke import smooth_stroke
from ..mocap.importer import import_mocap
from .scenario import Scenario

__all__ = [
    "SHARED_KEYS",
    "batch_groups",
    "build_variants",
    "scenario_character",
    "scenario_drum",
    "scenario_edited_gesture",
    "scenario_membrane",
    "scenario_mocap_reference",
    "scenario_performer",
    "scenario_performance",
    "scenario_reference",
    "scenario_references",
    "reference_is_seeded",
]


def scenario_character(scenario: Scenario) -> Character:
    """The character a scenario describes, with the springs of its ``control.player``."""
    c = scenario["character"]
    params = dict(c["params"])
    for key in ("ks", "kd"):
        value = scenario[f"control.{key}"]
        if value is not None:
            params[key] = value
    try:
        character = load_character(c["preset"], stature=c["stature"], body_mass=c["body_mass"], **params)
    except UserError as exc:
        raise UserError(f"{scenario.source}: [character]: {exc}") from None
    return player_arm(character, scenario.control.player, keep=tuple(k for k in ("ks", "kd") if k in params))


def scenario_drum(scenario: Scenario) -> Drum:
    """The drum a scenario describes."""
    d = scenario["drum"]
    try:
        return load_drum(d["preset"], center=d["center"], tilt=d["tilt"], **d["params"])
    except UserError as exc:
        raise UserError(f"{scenario.source}: [drum]: {exc}") from None


def scenario_membrane(scenario: Scenario, drum: Drum, **overrides) -> Membrane:
    """The membrane (sound and two-way coupling) of the scenario's drum: the drum's membrane preset
    at its radius, tuned by ``[drum]`` ``fundamental`` | ``tension``, ``decay_time``, ``modes``;
    ``overrides`` (same names, None = keep) take precedence."""
    d = scenario["drum"]
    keys = {k: d[k] for k in TUNING_KEYS}
    for key, value in overrides.items():
        if value is not None:
            if key in ("fundamental", "tension"):
                keys["fundamental"] = keys["tension"] = None
            keys[key] = value
    if keys["fundamental"] is not None and keys["tension"] is not None:
        raise UserError(f"{scenario.source}: give 'drum.fundamental' or 'drum.tension', not both")
    return drum_membrane(drum.membrane, drum.radius, **keys)


def scenario_reference(scenario: Scenario, character: Character, drum: Drum | None = None) -> Reference:
    """The reference a scenario describes, checked against the character and the run's length.

    ``drum``: the scenario's drum, when the caller has built it already."""
    drum = drum or scenario_drum(scenario)
    return scenario_references([scenario], [character], [drum])[0]


def scenario_references(scenarios: list[Scenario], characters: list[Character], drums: list[Drum], *,
                        strict_reach: bool = True) -> list[Reference]:
    """The reference of each scenario (with its character and drum), checked against the character and
    the run's length; the synthetic performers' joint angles are solved together, one batched IK
    per joint tree. Without ``strict_reach`` a performance or edit out of reach is not an error: its
    reference records the miss (``meta["ik_tip_error_max"]``, see
    :func:`~warp_percussion.gestures.performer.perform_designs`)."""
    references: list[Reference | None] = [None] * len(scenarios)
    performances: dict[int, tuple[Character, Drum, PerformerParams]] = {}
    for k, (scenario, character, drum) in enumerate(zip(scenarios, characters, drums)):
        r = scenario.reference
        if r.kind == "file":
            if not r.file:
                raise UserError(f"{scenario.source}: 'reference.file' is required when reference.kind = \"file\"")
            references[k] = load_reference(scenario.base_dir / r.file)
        elif r.kind == "mocap":
            references[k] = scenario_mocap_reference(scenario, character, drum)
        elif r.kind == "performer":
            performances[k] = scenario_performance(scenario, character, drum)
        else:
            references[k] = smooth_stroke(character, rate=r.rate, duration=r.duration or scenario.sim.duration,
                                          period=r.period)
    designs: dict[tuple, list[tuple[int, Design]]] = {}
    designed = design_many(list(performances.values()),
                           labels=[f"{scenarios[k].source}: [performer]" for k in performances])
    for k, d in zip(performances, designed):
        designs.setdefault(d.character.topology, []).append((k, d))
    for group in designs.values():
        solved = perform_designs([d for _, d in group], strict=strict_reach,
                                 labels=[f"{scenarios[k].source}: [performer]: performer" for k, _ in group])
        for (k, _), reference in zip(group, solved):
            references[k] = reference
    edited = [(k, scenario_edited_gesture(s, references[k], c, d))
              for k, (s, c, d) in enumerate(zip(scenarios, characters, drums))]
    edited = [(k, gesture) for k, gesture in edited if gesture is not None]
    solved = solve_edits([g for _, g in edited], labels=[f"{scenarios[k].source}: [edit]: edit" for k, _ in edited],
                         strict=strict_reach)
    for (k, _), reference in zip(edited, solved):
        references[k] = reference
    for scenario, character, reference in zip(scenarios, characters, references):
        reference.validate(dof_count=character.dof_count, duration=scenario.sim.duration,
                           source=f"{scenario.source}: reference")
    return references


def scenario_performer(scenario: Scenario, character: Character) -> Character:
    """The ``[performer]``'s character: the simulated one, unless its stature, mass or grip differ."""
    p = scenario["performer"]
    if p["stature"] is None and p["body_mass"] is None and p["grip"] is None:
        return character
    c = scenario["character"]
    params = {**c["params"], **({"grip": p["grip"]} if p["grip"] else {})}
    return load_character(c["preset"], stature=p["stature"] or c["stature"], body_mass=p["body_mass"] or c["body_mass"],
                          **params)


def scenario_performance(scenario: Scenario, character: Character,
                         drum: Drum) -> tuple[Character, Drum, PerformerParams]:
    """What the scenario's ``[performer]`` section plays, for
    :func:`~warp_percussion.gestures.performer.design_many`: its performer, the drum and its
    parameters, as long as the reference (``reference.duration``, default ``sim.duration``); jitter
    seeded by ``seed``."""
    p = scenario["performer"]
    values = {k: p[k] for k in ("articulation", "dynamics", "tempo", "subdivision", "strokes", "lead_in",
                                "location", "x", "y", "accents", "jitter", "scatter", "pattern", "grip")}
    try:
        params = PerformerParams(**values, seed=scenario.seed + p["seed_offset"], rate=scenario.reference.rate,
                                 duration=scenario.reference.duration or scenario.sim.duration)
    except UserError as exc:
        raise UserError(f"{scenario.source}: [performer]: {exc}") from None
    return scenario_performer(scenario, character), drum, params


_EDIT_FIELDS = fields(Edit)
"""The :class:`~warp_percussion.gestures.editing.Edit` fields (``[edit]`` keys but ``retarget``)."""


def scenario_edited_gesture(scenario: Scenario, reference: Reference, character: Character,
                            drum: Drum) -> EditedGesture | None:
    """``reference`` with the scenario's ``[edit]`` applied, joint angles not yet solved
    (:func:`~warp_percussion.gestures.editing.solve_edits`); None when the edit is the identity.

    The edited joint angles are to be solved for the performer (``reference.kind = "performer"``
    without ``edit.retarget``) or else for the simulated ``character``.
    """
    e = scenario["edit"]
    if not e["retarget"] and all(e[f.name] == f.default and not isinstance(e[f.name], bool) for f in _EDIT_FIELDS):
        return None  # the identity (Edit() == Edit(**e)), without building and checking an Edit per variant
    try:
        edit = Edit(**{f.name: e[f.name] for f in _EDIT_FIELDS})
        player = character
        if scenario.reference.kind == "performer" and not e["retarget"]:
            player = scenario_performer(scenario, character)
        return design_edit(reference, drum, player, edit)
    except UserError as exc:
        raise UserError(f"{scenario.source}: [edit]: {exc}") from None


def scenario_mocap_reference(scenario: Scenario, character: Character, drum: Drum) -> Reference:
    """The reference imported from the scenario's ``[mocap]`` capture, aligned to its character and drum."""

    m = dict(scenario["mocap"])
    if not m["file"] or not m["tip"]:
        raise UserError(f"{scenario.source}: 'mocap.file' and 'mocap.tip' are required when reference.kind = \"mocap\"")
    options = {k: v for k, v in m.items() if k not in ("file", "options") and v is not None}
    return import_mocap(scenario.base_dir / m["file"], **options, **m["options"], character=character,
                        drum=drum)


SHARED_KEYS = ("control.mode", "sim.dt", "sim.duration", "sim.record_rate", "sim.threads",
               "sim.contact_substeps", "sim.merge_gap", "sim.force_window", "drum.membrane_coupling")
"""Scenario keys that every variant of one batch must agree on (they shape the kernel or the schedule)."""


_NOT_IN_REFERENCE = ("name", "description", "variants", "control", "sim", "outputs", "audio")
"""Scenario sections a reference never depends on."""


def reference_is_seeded(scenario: Scenario) -> bool:
    """Whether the reference draws random numbers from the scenario's seed (the performer's timing
    jitter and spatial scatter)."""
    p = scenario["performer"]
    return scenario.reference.kind == "performer" and (p["jitter"] > 0 or p["scatter"] > 0)


def _reference_key(scenario: Scenario) -> str:
    """Equal for scenarios that describe the same reference (so it is built once per batch)."""
    exclude = _NOT_IN_REFERENCE + (() if reference_is_seeded(scenario) else ("seed",))
    return json.dumps({k: v for k, v in scenario.data.items() if k not in exclude}, sort_keys=True, default=str)


_CHARACTERS: dict[str, Character] = {}
_CHARACTERS_KEPT = 4096
"""Characters kept between calls (a sweep's batches are grouped, then built, from the same scenarios)."""


def forget_characters() -> None:
    """Empty the characters kept between calls, so that the next sweep builds each again (as a fresh
    process does; ``bench --sweep`` before each repeat)."""
    _CHARACTERS.clear()


def _character(scenario: Scenario) -> Character:
    """:func:`scenario_character`, built once per distinct description in this process."""
    key = json.dumps([scenario["character"], scenario.control.ks, scenario.control.kd, scenario.control.player],
                     sort_keys=True, default=str)
    character = _CHARACTERS.get(key)
    if character is None:
        if len(_CHARACTERS) >= _CHARACTERS_KEPT:
            _CHARACTERS.pop(next(iter(_CHARACTERS)))
        character = _CHARACTERS[key] = scenario_character(scenario)
    return character


def build_variants(scenarios: list[Scenario], *, with_references: bool = True, with_drums: bool = True,
                   strict_reach: bool = True):
    """Each scenario's character, drum and reference, each distinct one built once (``strict_reach``:
    see :func:`scenario_references`).

    Returns ``(characters, drums, references, reference_index)``: one character and drum per
    scenario (drums empty without ``with_drums``), the distinct references (empty without
    ``with_references``, which needs the drums) and the reference of each scenario, shape (variants,).
    """
    built: dict[str, object] = {}

    def once(key, make):
        key = json.dumps(key, sort_keys=True, default=str)
        if key not in built:
            built[key] = make()
        return built[key]

    characters = [_character(s) for s in scenarios]
    drums = [once(["drum", s["drum"]], lambda s=s: scenario_drum(s)) for s in scenarios] if with_drums else []
    references: list[Reference] = []
    reference_index = np.zeros(len(scenarios), dtype=np.int32)
    if with_references:
        index: dict[str, int] = {}  # reference key -> reference
        firsts: list[int] = []  # the first variant of each reference
        for v, s in enumerate(scenarios):
            key = _reference_key(s)
            if key not in index:
                index[key] = len(firsts)
                firsts.append(v)
            reference_index[v] = index[key]
        references = scenario_references([scenarios[v] for v in firsts], [characters[v] for v in firsts],
                                         [drums[v] for v in firsts], strict_reach=strict_reach)
    return characters, drums, references, reference_index


def batch_groups(scenarios: list[Scenario]) -> list[list[int]]:
    """Split scenarios into the batches :func:`run_scenarios` can run: indices of the scenarios
    that agree on :data:`SHARED_KEYS` and whose characters have the same joint tree, in order."""
    characters, _, _, _ = build_variants(scenarios, with_references=False, with_drums=False)
    groups: dict[tuple, list[int]] = {}
    for i, (s, character) in enumerate(zip(scenarios, characters)):
        key = (json.dumps([s[k] for k in SHARED_KEYS], default=str), character.topology)
        groups.setdefault(key, []).append(i)
    return list(groups.values())
