"""`warp-percussion report` on a run folder, and run folders of mixed batches read back per variant."""

import json

import numpy as np
import pandas as pd
import pytest

from warp_percussion.cli.main import main
from warp_percussion.outputs.report import verdict
from warp_percussion.outputs.rundir import load_run
from warp_percussion.pipeline.run import run_scenarios
from warp_percussion.pipeline.scenario import load_scenario


def test_report_on_a_run_folder_reuses_the_run_and_simulates_the_other_mode(tmp_path, capsys):
    """The saved hybrid run is the report's hybrid row (same tip RMS), the joint mode is simulated,
    and the table, verdict and files come out."""
    run_dir, report_dir = tmp_path / "run", tmp_path / "report"
    assert main(["run", "french-legato", "-o", "variants=1", "--out", str(run_dir), "--quiet"]) == 0
    saved = json.loads((run_dir / "summary.json").read_text())["metrics"]["tip_rms_error"][0]
    capsys.readouterr()
    assert main(["report", str(run_dir), "--out", str(report_dir), "--no-sizes", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "joint" in printed and "hybrid" in printed and "is lower than" in printed
    table = pd.read_csv(report_dir / "comparison.csv").set_index("mode")
    assert table.loc["hybrid", "tip_rms_mm"] == pytest.approx(1e3 * saved, rel=1e-9)
    assert table.loc["joint", "tip_rms_mm"] > table.loc["hybrid", "tip_rms_mm"]
    assert (report_dir / "fig3_tip_trajectories.png").stat().st_size > 10_000


def test_report_refuses_overrides_on_a_run_folder(tmp_path, capsys):
    """-o applies to scenarios; given a run folder it is a user error (exit 2), not ignored."""
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    assert main(["report", str(run_dir), "-o", "control.ks=100", "--quiet"]) == 2
    assert "overrides apply to scenarios" in capsys.readouterr().err


def test_a_mixed_batch_reads_back_with_each_variants_character_and_drum(tmp_path):
    """run_scenarios with different statures and drums saves each variant's settings; load_run
    rebuilds them (not copies of the first variant)."""
    short = {"variants": 1, "sim.duration": 0.2}
    scenarios = [load_scenario("basic-stroke", overrides=short),
                 load_scenario("basic-stroke", overrides={**short, "character.stature": 1.6, "drum.preset": "tom"})]
    run_scenarios(scenarios).save(tmp_path)
    back = load_run(tmp_path)
    assert [c.params["stature"] for c in back.characters] == [1.74, 1.6]
    assert [d.name for d in back.drums] == ["snare", "tom"]
    np.testing.assert_allclose(back.drums[1].radius, 0.1524)


def test_the_verdict_says_when_it_is_drawn_from_diverged_runs():
    """A comparison whose runs diverged says so in its verdict, naming how many variants of which mode."""
    rows = [{"case": "as given", "mode": "joint", "tip_rms_mm": 9.0, "diverged": 0},
            {"case": "as given", "mode": "hybrid", "tip_rms_mm": 3.0, "diverged": 2}]
    text = verdict(pd.DataFrame(rows))
    assert text.startswith("hybrid tip RMS error 3.00 mm is lower than joint mode's 9.00 mm")
    assert "CAUTION: drawn from diverged runs (2 hybrid variant(s) frozen where they diverged" in text
    assert "CAUTION" not in verdict(pd.DataFrame([dict(r, diverged=0) for r in rows]))
