"""Plots of runs (matplotlib, Agg backend, imported lazily): tracking comparisons and the strike
table. Each function takes one or more runs and an output path (``.png``, ``.pdf``, ``.svg``) and
returns the path; ``runs`` may be one :class:`~warp_percussion.pipeline.run.RunResult` or a dict
``{label: RunResult}`` (e.g. ``{"joint": ..., "hybrid": ...}``) to compare modes or sweeps.

Every figure has a title and axes labelled with units; histogram bins follow the data's spread
(never narrower than a readable width in the unit shown) and tick labels that would overlap are
thinned before saving.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from ..core.errors import UserError
from ..core.files import atomic_write_path

__all__ = [
    "PLOT_SUFFIXES",
    "TICK_LABEL_GAP",
    "crowded_axes",
    "histogram_bins",
    "joint_angle",
    "strike_distributions",
    "tip_error_over_time",
    "tip_trajectories",
]

PLOT_SUFFIXES = (".png", ".pdf", ".svg")
TICK_LABEL_GAP = 6.0
"""Least space [display pixels] between neighbouring tick labels."""


def _runs(runs) -> dict:
    if isinstance(runs, dict):
        if not runs:
            raise UserError("no runs to plot")
        return runs
    return {runs.info.get("mode", "run"): runs}


def _figure(title: str, rows: int = 1, columns: int = 1, size=(7.0, 4.0)):
    """A titled figure of ``rows`` × ``columns`` panels, each ``size`` inches; returns (fig, axes 2-D)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(rows, columns, figsize=(size[0] * columns, size[1] * rows), squeeze=False)
    fig.suptitle(title)
    return fig, axes


def histogram_bins(values: np.ndarray, min_width: float, *, min_bins: int = 10, max_bins: int = 30) -> np.ndarray:
    """Bin edges for ``values`` (any shape, NaNs ignored) spanning their range: the Freedman–Diaconis
    count of bins, within ``min_bins`` … ``max_bins``, but no bin narrower than ``min_width`` (in the
    values' unit; near-identical values get one bin that wide, centred on them); shape (bins + 1,)."""
    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    low, high = float(values.min()), float(values.max())
    quartiles = np.percentile(values, [25, 75])
    fd_width = 2.0 * (quartiles[1] - quartiles[0]) / np.cbrt(values.size)
    count = int(np.clip(np.ceil((high - low) / fd_width) if fd_width > 0 else min_bins, min_bins, max_bins))
    width = max((high - low) / count, min_width)
    count = max(1, int(np.ceil((high - low) / width - 1e-9)))
    edges = 0.5 * (low + high) + (np.arange(count + 1) - 0.5 * count) * width
    edges[[0, -1]] = min(edges[0], low), max(edges[-1], high)  # rounding must not drop the extremes
    return edges


def crowded_axes(fig) -> list:
    """The axes of ``fig`` whose drawn tick labels overlap or come closer than :data:`TICK_LABEL_GAP`:
    ``(axes, "x" | "y", axis)`` each."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    crowded = []
    for ax in fig.axes:
        for name, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            boxes = [label.get_window_extent(renderer).padded(TICK_LABEL_GAP / 2) for label in axis.get_ticklabels()
                     if label.get_visible() and label.get_text()]
            if any(a.overlaps(b) for a, b in itertools.pairwise(boxes)):
                crowded.append((ax, name, axis))
    return crowded


def _thin_crowded_ticks(fig) -> None:
    """Halve the number of ticks on every axis whose labels overlap, until none do."""
    from matplotlib.ticker import MaxNLocator

    for _ in range(4):
        crowded = crowded_axes(fig)
        if not crowded:
            return
        for _, _, axis in crowded:
            shown = sum(1 for label in axis.get_ticklabels() if label.get_text())
            axis.set_major_locator(MaxNLocator(nbins=max(2, shown // 2)))


def _save(fig, path) -> Path:
    import matplotlib.pyplot as plt

    path = Path(path)
    if path.suffix.lower() not in PLOT_SUFFIXES:
        plt.close(fig)
        raise UserError(f"{path}: expected a plot file ending in {', '.join(PLOT_SUFFIXES)}")
    fig.tight_layout()
    _thin_crowded_ticks(fig)
    try:
        atomic_write_path(path, lambda tmp: fig.savefig(tmp, dpi=120))
    finally:
        plt.close(fig)
    return path


def tip_error_over_time(runs, path, *, hand: int = 0) -> Path:
    """Stick-tip tracking error |tip − tip_ref| [mm] over time [s] per run: the median over the
    variants as a line, the 10–90 % band shaded."""
    fig, axes = _figure("stick-tip tracking error")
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
    ax.set_title("median over variants, 10–90 % shaded", fontsize=10)
    ax.legend()
    ax.grid(alpha=0.3)
    return _save(fig, path)


def tip_trajectories(runs, path, *, variants=(0,), hand: int = 0, title: str = "stick-tip paths") -> Path:
    """Stick-tip paths of the reference and of each run, in the sagittal (x–z) and frontal (y–z)
    planes [m], for the given variants, under ``title``."""
    fig, axes = _figure(title, 1, 2, size=(5.0, 4.5))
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
    fig, axes = _figure(f"{joint.replace('_', ' ')}: reference and simulated")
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
    ax.set_title(f"variant {variant}", fontsize=10)
    ax.legend()
    ax.grid(alpha=0.3)
    return _save(fig, path)


def strike_distributions(runs, path) -> Path:
    """Histograms across all variants' strikes: peak force [N], timing error [ms] (onset −
    intended) and position error [mm] in the head plane; one colour per run, the same bins for all
    runs (see :func:`histogram_bins`; at least 1 N, 0.2 ms, 0.2 mm wide)."""
    fig, axes = _figure("strikes of all variants", 1, 3, size=(4.2, 3.6))
    columns = (("peak_force", 1.0, 1.0, "peak force [N]", "peak force"),
               ("time_error", 1e3, 0.2, "timing error [ms]", "onset − intended onset"),
               ("position_error", 1e3, 0.2, "position error [mm]", "distance to intended point"))
    runs = _runs(runs)
    any_strikes = False
    for ax, (column, scale, min_width, _, _) in zip(axes[0], columns):
        values = {label: scale * result.strikes[column].to_numpy(dtype=float) for label, result in runs.items()}
        values = {label: v[np.isfinite(v)] for label, v in values.items()}
        if not any(v.size for v in values.values()):
            continue
        any_strikes = True
        bins = histogram_bins(np.concatenate(list(values.values())), min_width)
        for label, v in values.items():
            if v.size:
                ax.hist(v, bins=bins, alpha=0.6, label=f"{label} ({v.size})")
    for ax, (_, _, _, name, title) in zip(axes[0], columns):
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(name)
        ax.set_ylabel("strikes [count]")
        ax.yaxis.get_major_locator().set_params(integer=True)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "no strikes" if not any_strikes else "no matched strikes", ha="center",
                    va="center", transform=ax.transAxes)
    return _save(fig, path)
