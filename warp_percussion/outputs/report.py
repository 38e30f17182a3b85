"""The paper's comparison: joint-space (ID) against hybrid (IK + ID) tracking with the same springs.

:func:`compare_modes` runs one scenario in both modes, and again with the simulated character
smaller and larger than the performer (the case the hybrid mode exists for: the joint angles of
another body miss the intended impact points, the tip path does not). :func:`write_report` writes
the figures (the paper's Fig. 2, elbow flexion of the hybrid IK against the reference; Fig. 3, the
stick-tip paths of the reference and both runs; tip error over time; strike distributions) and the
table of tip RMS error, strike timing error and strike position error per mode, with the strikes
matched, missed and extra and the diverged variants. Every run starts out of contact, both modes
from the same posture (:func:`~warp_percussion.pipeline.run.start_postures`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.enums import Mode
from ..core.errors import UserError
from ..core.files import write_text
from ..core.progress import progress_reporter
from ..pipeline.run import RunResult, run_scenarios, variant_scenarios
from ..pipeline.scenario import Scenario, load_scenario
from . import plots
from .rundir import load_run

__all__ = [
    "Comparison",
    "SIZED_REFERENCES",
    "SIZE_FACTORS",
    "compare_modes",
    "comparison_table",
    "format_table",
    "report_target",
    "verdict",
    "write_report",
]

SIZE_FACTORS = (0.85, 1.15)
"""Statures of the simulated character in the size case, relative to the performer's."""
SIZED_REFERENCES = ("performer", "mocap", "file")
"""Reference kinds whose gesture does not follow the simulated character's size."""


@dataclass
class Comparison:
    """Both modes on one scenario.

    Attributes:
        runs: ``{"joint": RunResult, "hybrid": RunResult}`` on the scenario as given.
        sized: The same for the size case (one variant per entry of ``size_factors``), or empty.
        size_factors: Stature of the simulated character over the performer's, per sized variant.
        table: One row per (case, mode): tip RMS error, strike timing and position errors, strikes
            matched, intended, missed and extra (events matching no intended strike), and the
            number of diverged variants.
    """

    runs: dict[str, RunResult]
    sized: dict[str, RunResult]
    size_factors: tuple[float, ...]
    table: object

    def __repr__(self) -> str:
        base = next(iter(self.runs.values()))
        sizes = ", ".join(f"{f:.2f}" for f in self.size_factors) or "none"
        return (f"<Comparison {base.scenario.name!r}: modes {', '.join(self.runs)}, size cases {sizes}>\n"
                + format_table(self.table) + "\n" + verdict(self.table))


def _sized_scenarios(scenario: Scenario, mode: str, factors) -> list[Scenario]:
    """Copies whose simulated character is ``factor`` × the performer's stature (the performer kept)."""
    performer_stature = scenario.character.stature
    changes = {"control.mode": mode, "variants": 1}
    if "performer" in scenario.data and scenario.data["performer"].get("stature") is None:
        changes["performer.stature"] = performer_stature  # pin the performer before scaling the character
    base = scenario.with_overrides(changes)
    return [base.with_overrides({"character.stature": performer_stature * f}) for f in factors]


def compare_modes(scenario: Scenario, *, size_factors=SIZE_FACTORS, given: RunResult | None = None,
                  device=None, progress=None) -> Comparison:
    """Run ``scenario`` in both modes with its springs (and the size case, when its reference is a
    performer's or a capture's).

    Args:
        scenario: The validated scenario; its ``control.mode`` is overridden per run.
        size_factors: Simulated statures relative to the performer's; empty to skip the size case.
        given: An existing run of the scenario in one mode, reused instead of run again.
        device: Warp device.
        progress: ``True`` for one progress bar over all the runs, or a callback
            ``progress(variant_steps)`` (see :mod:`warp_percussion.core.progress`).
    """
    factors = tuple(size_factors) if scenario.reference.kind in SIZED_REFERENCES else ()
    reused = scenario.variants if given is not None else 0
    total = int(round(scenario.sim.duration / scenario.sim.dt)) * (
        len(Mode.values()) * (scenario.variants + len(factors)) - reused)
    with progress_reporter(progress, total, "variant-step", description=f"{scenario.name}: both modes") as progress:
        runs = {}
        for mode in Mode.values():
            if given is not None and given.info.get("mode") == mode:
                runs[mode] = given
                continue
            runs[mode] = run_scenarios(variant_scenarios(scenario.with_overrides({"control.mode": mode})),
                                       device=device, progress=progress)
        sized = {}
        if factors:
            for mode in Mode.values():
                sized[mode] = run_scenarios(_sized_scenarios(scenario, mode, factors), device=device,
                                            progress=progress)
    return Comparison(runs=runs, sized=sized, size_factors=factors, table=comparison_table(runs, sized, factors))


def _row(case: str, mode: str, result: RunResult, variants) -> dict:
    m = result.metrics
    variants = list(variants)
    matched = result.strikes[(result.strikes["intended"] >= 0) & result.strikes["variant"].isin(variants)]

    def rms(column: str) -> float:
        return float(np.sqrt(np.mean(matched[column] ** 2))) if len(matched) else np.nan

    return {
        "case": case,
        "mode": mode,
        "tip_rms_mm": 1e3 * float(np.sqrt(np.mean(m["tip_rms_error"][variants] ** 2))),
        "strike_time_rms_ms": 1e3 * rms("time_error"),
        "strike_position_rms_mm": 1e3 * rms("position_error"),
        "strikes_matched": int(len(matched)),
        "strikes_intended": int(len(matched) + m["missed_strikes"][variants].sum()),  # missed = intended − matched
        "strikes_missed": int(m["missed_strikes"][variants].sum()),
        "strikes_extra": int(m["extra_strikes"][variants].sum()),
        "diverged": int(np.asarray(m["diverged"])[variants].sum()),
    }


def comparison_table(runs: dict, sized: dict, factors):
    """The comparison as a DataFrame, one row per (case, mode)."""
    import pandas as pd

    rows = [_row("as given", mode, r, range(r.variant_count)) for mode, r in runs.items()]
    for mode, r in sized.items():
        for v, f in enumerate(factors):
            rows.append(_row(f"character {f:.2f} x performer", mode, r, [v]))
    return pd.DataFrame(rows)


def format_table(table) -> str:
    """The comparison table as aligned text."""
    lines = [f"{'case':28s}{'mode':>8s}{'tip RMS':>10s}{'timing RMS':>12s}{'position RMS':>14s}{'matched':>10s}"
             f"{'missed':>8s}{'extra':>7s}{'diverged':>10s}",
             f"{'':28s}{'':>8s}{'[mm]':>10s}{'[ms]':>12s}{'[mm]':>14s}"]
    def number(value: float, width: int) -> str:
        return f"{'-':>{width}s}" if np.isnan(value) else f"{value:{width}.2f}"  # '-': no strike to measure

    for row in table.itertuples():
        lines.append(f"{row.case:28s}{row.mode:>8s}{number(row.tip_rms_mm, 10)}{number(row.strike_time_rms_ms, 12)}"
                     f"{number(row.strike_position_rms_mm, 14)}{f'{row.strikes_matched}/{row.strikes_intended}':>10s}"
                     f"{row.strikes_missed:>8d}{row.strikes_extra:>7d}{row.diverged:>10d}")
    return "\n".join(lines)


def verdict(table) -> str:
    """One line: does the hybrid mode track the tip better than the joint mode, as the paper says?"""
    given = table[table["case"] == "as given"].set_index("mode")
    joint, hybrid = given.loc["joint", "tip_rms_mm"], given.loc["hybrid", "tip_rms_mm"]
    word = "lower" if hybrid < joint else "NOT lower"
    text = f"hybrid tip RMS error {hybrid:.2f} mm is {word} than joint mode's {joint:.2f} mm (same ks, kd)"
    diverged = {mode: int(given.loc[mode, "diverged"]) for mode in ("joint", "hybrid") if given.loc[mode, "diverged"]}
    if diverged:
        text += ("; CAUTION: drawn from diverged runs (" + ", ".join(f"{n} {mode} variant(s)" for mode, n in
                 diverged.items()) + " frozen where they diverged, so their errors are not comparable)")
    return text


def write_report(comparison: Comparison, out_dir) -> list[Path]:
    """Write the figures, ``comparison.csv`` and ``comparison.json`` into ``out_dir``; returns the paths."""

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs = comparison.runs
    paths = [
        plots.joint_angle({"hybrid": runs["hybrid"]}, out / "fig2_elbow_flexion.png", joint="elbow_flexion"),
        plots.tip_trajectories(runs, out / "fig3_tip_trajectories.png", title="stick-tip paths (Fig. 3)"),
        plots.tip_error_over_time(runs, out / "tip_error.png"),
        plots.strike_distributions(runs, out / "strikes.png"),
    ]
    if comparison.sized:
        for v, f in enumerate(comparison.size_factors):
            paths.append(plots.tip_trajectories(comparison.sized, out / f"size_{f:.2f}_tip_trajectories.png",
                                                variants=(v,), title=f"stick-tip paths, character {f:.2f} × "
                                                                     "the performer's stature"))
    csv = write_text(out / "comparison.csv", comparison.table.to_csv(index=False))
    text = json.dumps({"verdict": verdict(comparison.table), "rows": comparison.table.to_dict(orient="records")},
                      indent=2, default=float)
    write_text(out / "comparison.json", text + "\n")
    return paths + [csv, out / "comparison.json"]


def report_target(target: str, *, overrides=None):
    """What ``warp-percussion report TARGET`` compares: a run folder's scenario (its run reused) or a
    scenario name/path. Returns ``(scenario, given_run_or_None)``."""

    path = Path(target)
    if path.is_dir():

        if overrides:
            raise UserError("report: -o overrides apply to scenarios, not to a run folder")
        given = load_run(path)
        return given.scenario, given
    return load_scenario(target, overrides=overrides), None
