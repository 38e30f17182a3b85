"""Plots of runs (matplotlib, Agg backend, imported lazily): tracking comparisons and the strike
table. Each function takes one or more runs and an output path (``.png``, ``.pdf``, ``.svg``) and
returns the path; ``runs`` may be one :class:`~warp_percussion.pipeline.run.RunResult` or a dict
``{label: RunResult}`` (e.g. ``{"joint": ..., "hybrid": ...}``) to compare modes or sweeps.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.errors import UserError
from ..core.files import atomic_write_path

PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def _runs(runs) -> dict:
    if isinstance(runs, dict):
        if not runs:
            raise UserError("no runs to plot")
        return runs
    return {runs.info.get("mode", "run"): runs}


def _figure(rows: int = 1, columns: int = 1, size=(7.0, 4.0)):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(rows, columns, figsize=(size[0] * columns, size[1] * rows), squeeze=False)
    return fig, axes


def _save(fig, path) -> Path:
    import matplotlib.pyplot as plt

    path = Path(path)
    if path.suffix.lower() not in PLOT_SUFFIXES:
        plt.close(fig)
        raise UserError(f"{path}: expected a plot file ending in {', '.join(PLOT_SUFFIXES)}")
    fig.tight_layout()
    try:
        atomic_write_path(path, lambda tmp: fig.savefig(tmp, dpi=120))
    finally:
        plt.close(fig)
    return path


def tip_error_over_time(runs, path, *, hand: int = 0) -> Path:
    """Stick-tip tracking error |tip − tip_ref| [mm] over time [s] per run: the median over the
    variants as a line, the 10–90 % band shaded."""
    fig, axes = _figure()
    ax = axes[0, 0]
    for label, result in _runs(runs).items():
        t = result.trajectories["time"]
        error = 1e3 * np.linalg.norm(result.trajectories["tip"][:, :, hand] - result.trajectories["tip_ref"][:, :, hand],
                                     axis=-1)  # (V, F)
        line, = ax.plot(t, np.median(error, axis=0), label=f"{label} (RMS {1e3 * np.mean(result.metrics['tip_rms_error']):.1f} mm)")
        if error.shape[0] > 1:
            ax.fill_between(t, *np.percentile(error, [10, 90], axis=0), color=line.get_color(), alpha=0.2)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tip error [mm]")
    ax.set_title("stick-tip tracking error (median over variants, 10–90 %)")
    ax.legend()
    ax.grid(alpha=0.3)
    return _save(fig, path)


def tip_trajectories(runs, path, *, variants=(0,), hand: int = 0) -> Path:
    """Stick-tip paths of the reference and of each run, in the sagittal (x–z) and frontal (y–z)
    planes [m], for the given variants."""
    fig, axes = _figure(1, 2, size=(5.0, 4.5))
    runs = _runs(runs)
    first = next(iter(runs.values()))
    for v in variants:
        ref = first.trajectories["tip_ref"][v, :, hand]
        for ax, (i, j) in zip(axes[0], ((0, 2), (1, 2))):
            ax.plot(ref[:, i], ref[:, j], "k--", lw=1.5, label="reference" if v == variants[0] else None)
    for label, result in runs.items():
        for v in variants:
            tip = result.trajectories["tip"][v, :, hand]
            for ax, (i, j) in zip(axes[0], ((0, 2), (1, 2))):
                ax.plot(tip[:, i], tip[:, j], lw=1.2, label=f"{label} v{v}")
    for ax, (a, b) in zip(axes[0], (("x", "z"), ("y", "z"))):
        ax.set_xlabel(f"{a} [m]")
        ax.set_ylabel(f"{b} [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0, 0].set_title("stick tip, side view")
    axes[0, 1].set_title("stick tip, front view")
    axes[0, 1].legend(fontsize=8)
    return _save(fig, path)


def joint_angle(runs, path, *, joint: str = "elbow_flexion", variant: int = 0) -> Path:
    """One joint's angle [deg] over time [s]: the reference and each run's simulated angle (the
    elbow flexion by default: is the IK's elbow consistent with the captured one?)."""
    fig, axes = _figure()
    ax = axes[0, 0]
    runs = _runs(runs)
    first = next(iter(runs.values()))
    names = first.characters[variant].joint_names
    if joint not in names:
        raise UserError(f"joint {joint!r}: expected one of {', '.join(names)}")
    j = names.index(joint)
    if first.references:  # the captured (reference) angle, not the hybrid mode's IK target
        reference = first.references[first.reference_index[variant]]
        ax.plot(np.arange(reference.frame_count) / reference.rate, np.degrees(reference.q[:, j]), "k--",
                label="reference")
    else:  # a run read back from disk keeps only the tracked targets
        ax.plot(first.trajectories["time"], np.degrees(first.trajectories["q_ref"][variant, :, j]), "k--",
                label=f"target ({first.info.get('mode', 'run')})")
    for label, result in runs.items():
        ax.plot(result.trajectories["time"], np.degrees(result.trajectories["q"][variant, :, j]), label=label)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{joint.replace('_', ' ')} [deg]")
    ax.set_title(f"{joint.replace('_', ' ')}, variant {variant}")
    ax.legend()
    ax.grid(alpha=0.3)
    return _save(fig, path)


def strike_distributions(runs, path) -> Path:
    """Histograms across all variants' strikes: peak force [N], timing error [ms] (onset −
    intended) and position error [mm] in the head plane; one colour per run."""
    fig, axes = _figure(1, 3, size=(4.2, 3.6))
    columns = (("peak_force", 1.0, "peak force [N]"), ("time_error", 1e3, "timing error [ms]"),
               ("position_error", 1e3, "position error [mm]"))
    any_strikes = False
    for label, result in _runs(runs).items():
        table = result.strikes
        for ax, (column, scale, _) in zip(axes[0], columns):
            values = scale * table[column].to_numpy(dtype=float)
            values = values[np.isfinite(values)]
            if values.size:
                any_strikes = True
                ax.hist(values, bins=min(30, max(5, values.size // 3)), alpha=0.6,
                        label=f"{label} ({values.size})")
    for ax, (_, _, name) in zip(axes[0], columns):
        ax.set_xlabel(name)
        ax.set_ylabel("strikes")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "no strikes" if not any_strikes else "no matched strikes", ha="center",
                    va="center", transform=ax.transAxes)
    return _save(fig, path)
