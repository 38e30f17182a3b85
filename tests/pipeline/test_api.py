"""The package as a notebook uses it: short reprs, metrics as a table, the output functions at the
top level, and one progress convention for the long calls."""

import inspect
from dataclasses import replace

import numpy as np
import pandas as pd

import warp_percussion
from warp_percussion.core.progress import ProgressBar
from warp_percussion.outputs.rundir import load_run
from warp_percussion.pipeline.run import run_scenario, tracking_metrics


def test_run_result_repr_is_one_short_line(struck_run, tmp_path):
    """The repr names the scenario, variants, mode, duration, strikes and where the files are."""
    fresh = replace(struck_run, folder=None)  # the shared run, as run_scenario returns it
    text = repr(fresh)
    assert len(text) < 200 and "\n" not in text
    for part in ("'french-legato'", "2 variant(s)", "mode hybrid", "1.000 s", "6 strike(s)", "not saved"):
        assert part in text, text
    folder = fresh.save(tmp_path / "run")
    assert str(folder) in repr(load_run(folder)) and str(folder) in repr(fresh)


def test_metrics_are_a_table_one_row_per_variant(struck_run, tmp_path):
    """``metrics`` is a DataFrame indexed by variant; a column is what the dict of arrays gave, and
    a saved run reads back the same table."""
    metrics = struck_run.metrics
    assert isinstance(metrics, pd.DataFrame)
    assert list(metrics.index) == [0, 1] and metrics.index.name == "variant"
    assert {"tip_rms_error", "diverged", "strike_count", "strike_time_rms"} <= set(metrics.columns)
    assert metrics["strike_count"].tolist() == [3, 3]
    assert metrics["diverged"].dtype == bool
    rms = np.sqrt(np.mean(np.sum((struck_run.trajectories["tip"] - struck_run.trajectories["tip_ref"]) ** 2, -1),
                          axis=(1, 2)))
    np.testing.assert_allclose(metrics["tip_rms_error"].to_numpy(), rms, rtol=1e-5)
    back = load_run(struck_run.save(tmp_path / "run")).metrics
    pd.testing.assert_frame_equal(back, metrics, check_dtype=False)


def test_output_functions_are_exported_with_docstrings():
    """export_usd, render, write_audio, run_sweep and load_run are importable from the package,
    each with a docstring that documents its arguments."""
    for name in ("export_usd", "render", "write_audio", "run_sweep", "load_run", "run_scenario"):
        function = getattr(warp_percussion, name)
        assert name in warp_percussion.__all__
        doc = inspect.getdoc(function)
        assert doc and "Args:" in doc, name


def test_progress_callback_counts_every_variant_step():
    """The callback gets 0 when stepping starts, then increments that add up to variants × steps."""
    calls = []
    run_scenario("basic-stroke", overrides={"variants": 2, "sim.duration": 0.1, "sim.threads": 1}, device="cpu",
                 progress=calls.append)
    assert calls[0] == 0 and len(calls) > 2
    assert sum(calls) == 2 * 100


def test_progress_bar_starts_its_clock_at_the_first_call():
    """A bar counts the first call's units as already done (a resumed sweep's) and the rest as
    progress made now."""
    bar = ProgressBar(10, "variant")
    bar(4)
    bar(3)
    bar(3)
    assert (bar.bar.initial, bar.bar.n) == (4, 10)
    bar.close()


def test_tracking_metrics_of_a_variant_do_not_depend_on_its_batch():
    """A variant's RMS errors are the same bits in a batch of six as alone (numpy sums a reduction over a whole
    batch in an order set by the batch's size, which moved the last bit of a dataset's metrics)."""
    rng = np.random.default_rng(0)
    actuated = np.array([True] * 7 + [False])
    for frames in (101, 326, 2251):
        shape = (6, frames)
        trajectories = {"q": rng.normal(size=shape + (8,)).astype(np.float32),
                        "q_ref": rng.normal(size=shape + (8,)).astype(np.float32),
                        "tip": rng.normal(size=shape + (1, 3)).astype(np.float32),
                        "tip_ref": rng.normal(size=shape + (1, 3)).astype(np.float32)}
        batch = tracking_metrics(trajectories, actuated, np.zeros(6, bool))
        for v in range(6):
            alone = tracking_metrics({k: x[v:v + 1] for k, x in trajectories.items()}, actuated, np.zeros(1, bool))
            for name in ("tip_rms_error", "tip_max_error", "joint_rms_error"):
                assert batch[name][v] == alone[name][0], (frames, v, name)
