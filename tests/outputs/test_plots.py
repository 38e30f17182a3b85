"""Figures a person reads at a glance: every panel of the bundled report draws data, bins follow the
data's spread with a readable minimum width, and tick labels never overlap."""

import numpy as np
import pytest

from warp_percussion.outputs import plots
from warp_percussion.outputs.report import compare_modes, write_report

matplotlib = pytest.importorskip("matplotlib")

LINE_FRACTION = 0.01
"""Least share of a line plot's inner area that its data (coloured pixels) must cover."""
BAR_FRACTION = 0.05
"""The same for a histogram: bars, not hairlines (an empty panel's legend alone covers ~0.3 %)."""


def panel_boxes(image: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Axes boxes ``(top, bottom, left, right)`` [px] found in a rendered figure: pairs of long dark
    horizontal spine runs over the same columns (give or take a tick mark on the spine's line),
    joined by dark vertical spines at both ends."""
    dark = image[..., :3].max(-1) < 0.35
    runs = []
    for y in range(dark.shape[0]):
        row = np.flatnonzero(np.diff(np.concatenate([[0], dark[y].astype(np.int8), [0]])))
        runs += [(y, a, b - 1) for a, b in zip(row[::2], row[1::2]) if b - a > 150]
    boxes = set()
    for i, (y0, a0, b0) in enumerate(runs):
        for y1, a1, b1 in runs[i + 1:]:
            left, right = max(a0, a1), min(b0, b1)
            if y1 - y0 > 50 and abs(a1 - a0) <= 8 and abs(b1 - b0) <= 8 \
                    and dark[y0:y1, left].mean() > 0.9 and dark[y0:y1, right].mean() > 0.9:
                boxes.add((y0, y1, left, right))
    # one box per panel: drop boxes that hold another (a spine drawn two pixels thick)
    return sorted(b for b in boxes if not any(o != b and b[0] <= o[0] and o[1] <= b[1] and b[2] <= o[2] and
                                              o[3] <= b[3] for o in boxes))


def data_fraction(image: np.ndarray, box) -> float:
    """Share of the box's inner pixels (inside the spines) that are coloured, i.e. neither the white
    background nor the grey grid, spines, text or dashed black reference lines."""
    top, bottom, left, right = box
    inner = image[top + 3:bottom - 2, left + 3:right - 2, :3]
    return float(((inner.max(-1) - inner.min(-1)) > 0.15).mean())


@pytest.fixture(scope="module")
def report_figures(struck_run, tmp_path_factory):
    """The bundled report (french-legato, shortened as the shared run is) written to PNGs."""
    comparison = compare_modes(struck_run.scenario, given=struck_run, device="cpu")
    paths = write_report(comparison, tmp_path_factory.mktemp("report"))
    return [p for p in paths if p.suffix == ".png"]


def test_every_report_panel_draws_data(report_figures):
    """Each figure of the report has the panels it should, and in each panel data (lines, bands,
    bars) cover at least 1 % of the area inside the spines, 5 % for histograms: no empty panel, no
    hairline bars."""
    import matplotlib.image

    expected = {"fig2_elbow_flexion": (1, LINE_FRACTION), "fig3_tip_trajectories": (2, LINE_FRACTION),
                "tip_error": (1, LINE_FRACTION), "strikes": (3, BAR_FRACTION),
                "size_0.85_tip_trajectories": (2, LINE_FRACTION), "size_1.15_tip_trajectories": (2, LINE_FRACTION)}
    assert sorted(p.stem for p in report_figures) == sorted(expected)
    for path in report_figures:
        image = matplotlib.image.imread(path)
        boxes = panel_boxes(image)
        panels, least = expected[path.stem]
        assert len(boxes) == panels, (path.name, boxes)
        for box in boxes:
            assert data_fraction(image, box) > least, (path.name, box, data_fraction(image, box))


def test_bins_follow_the_spread_with_a_minimum_width():
    """Near-identical values (a spread of 1e-5 ms) get one bin of the minimum width, not bins 1e-6
    wide; two clusters 5 ms apart get at least ten bins; every value falls in a bin."""
    rng = np.random.default_rng(1)
    tight = 2.0 + 1e-5 * rng.random(40)
    edges = plots.histogram_bins(tight, min_width=0.2)
    assert len(edges) == 2 and np.diff(edges)[0] == pytest.approx(0.2)
    clusters = np.concatenate([1.7 + 0.1 * rng.random(6), 6.8 + 0.1 * rng.random(6)])
    edges = plots.histogram_bins(clusters, min_width=0.2)
    assert 10 <= len(edges) - 1 <= 30 and np.diff(edges).min() >= 0.2
    assert np.histogram(clusters, edges)[0].sum() == clusters.size
    wide = rng.normal(0.0, 1.0, 1000)
    assert np.histogram(wide, plots.histogram_bins(wide, min_width=0.01))[0].sum() == wide.size


def test_saved_figures_have_no_overlapping_tick_labels(tmp_path):
    """The front view of a tip path (metres, equal aspect, a panel taller than the path is wide)
    has crowded tick labels as matplotlib draws it; the saved figure has none."""
    fig, axes = plots._figure("crowded", 1, 2, size=(5.0, 4.5))
    for ax in axes[0]:
        ax.plot([-0.2, -0.1, 0.0], [0.98, 1.06, 1.14])
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("y [m]")
        ax.set_ylabel("z [m]")
    fig.tight_layout()
    assert plots.crowded_axes(fig)
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    plots._save(fig, tmp_path / "crowded.png")
    FigureCanvasAgg(fig)  # saving closed the figure: give it a canvas to draw on again
    assert plots.crowded_axes(fig) == []
    assert (tmp_path / "crowded.png").stat().st_size > 5_000
