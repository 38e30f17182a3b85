"""Sweep expansion: grid, zip, random and Latin hypercube give the right variants, lazily and
deterministically, whatever the batching."""

import itertools
import math
import tracemalloc

import numpy as np
import pytest

from warp_percussion.pipeline.sweep import expand, load_sweep, variant_seed


def _sweep(tmp_path, body, head=""):
    path = tmp_path / "sw.toml"
    path.write_text(f'[sweep]\nscenario = "basic-stroke"\n{head}\n{body}')
    return load_sweep(path)


def test_grid_is_the_product_of_the_axes_last_axis_fastest(tmp_path):
    """A grid has prod(len) variants in itertools.product order; count/log ranges become geomspace values."""
    s = _sweep(tmp_path, '[axes]\n"control.ik_gain" = [0.5, 1.0]\n"control.mode" = ["joint", "hybrid"]\n'
               '"drum.params.head_stiffness" = { low = 1e4, high = 1e6, count = 3, log = true }\n',
               'method = "grid"')
    assert s.variant_count == 12
    got = [(o["control.ik_gain"], o["control.mode"], o["drum.params.head_stiffness"]) for _, o in expand(s)]
    want = list(itertools.product([0.5, 1.0], ["joint", "hybrid"], [1e4, 1e5, 1e6]))
    assert [g[:2] for g in got] == [w[:2] for w in want]
    assert np.allclose([g[2] for g in got], [w[2] for w in want], rtol=1e-12)
    assert s.scenario(5)["control.mode"] == "hybrid" and s.scenario(5)["drum.params"]["head_stiffness"] == 1e6


def test_zip_walks_lists_side_by_side_and_nested_tables_work(tmp_path):
    """zip pairs the i-th values; `[axes.control] ks = [...]` means the same as `"control.ks" = [...]`."""
    s = _sweep(tmp_path, '[axes.control]\nks = [10.0, 20.0, 30.0]\nkd = [1.0, 2.0, 3.0]\n', 'method = "zip"')
    assert [(o["control.ks"], o["control.kd"]) for _, o in expand(s)] == [(10.0, 1.0), (20.0, 2.0), (30.0, 3.0)]


def test_random_is_seeded_in_range_and_log_uniform(tmp_path):
    """Random draws repeat for one seed, change with another, stay in range, and a log range is uniform in log."""
    body = ('[axes]\n"control.ik_gain" = { low = 0.5, high = 1.5 }\n'
            '"drum.params.head_stiffness" = { low = 1e4, high = 1e6, log = true }\n'
            '"character.params.grip" = { choices = ["german", "french"] }\n')
    s = _sweep(tmp_path, body, 'method = "random"\nsamples = 4000\nseed = 5')
    rows = [o for _, o in expand(s)]
    assert rows == [o for _, o in expand(load_sweep(s.source))]
    assert rows != [o for _, o in expand(s.with_seed(6))]
    gain = np.array([o["control.ik_gain"] for o in rows])
    stiffness = np.log10([o["drum.params.head_stiffness"] for o in rows])
    assert gain.min() >= 0.5 and gain.max() < 1.5
    assert abs(np.mean(stiffness) - 5.0) < 0.05 and abs(np.mean(stiffness < 5.0) - 0.5) < 0.03  # median at 1e5
    assert abs(np.mean([o["character.params.grip"] == "french" for o in rows]) - 0.5) < 0.03


def test_latin_hypercube_uses_each_stratum_once_per_axis(tmp_path):
    """In a Latin hypercube of N variants each axis's N equal strata hold exactly one variant each."""
    s = _sweep(tmp_path, '[axes]\n"control.ik_gain" = { low = 0.5, high = 1.5 }\n'
               '"control.ks" = { low = 10.0, high = 1000.0, log = true }\n', 'method = "latin"\nsamples = 500')
    rows = [o for _, o in expand(s)]
    gain_strata = np.floor((np.array([o["control.ik_gain"] for o in rows]) - 0.5) * 500).astype(int)
    ks_strata = np.floor(np.log10([o["control.ks"] for o in rows]) / 2 * 500 - 500 / 2).astype(int)
    assert sorted(gain_strata) == list(range(500))
    assert sorted(ks_strata) == list(range(500))


def test_variants_do_not_depend_on_the_batching(tmp_path):
    """Variant i's values and seed are the same alone, in any slice, or in the full expansion."""
    s = _sweep(tmp_path, '[axes]\n"control.ik_gain" = { low = 0.5, high = 1.5 }\n', 'method = "latin"\nsamples = 50')
    full = dict(expand(s))
    assert dict(expand(s, 17, 33)) == {i: full[i] for i in range(17, 33)}
    assert s.variant(42) == full[42]
    seeds = [full[i]["seed"] for i in range(50)]
    assert seeds == [variant_seed(s.seed, i) for i in range(50)] and len(set(seeds)) == 50


def test_a_hundred_thousand_variants_expand_lazily(tmp_path):
    """Loading and walking a 100,000-variant Latin hypercube never holds more than a few MB."""
    tracemalloc.start()
    s = _sweep(tmp_path, '[axes]\n"control.ik_gain" = { low = 0.5, high = 1.5 }\n"control.ks" = { low = 10.0, '
               'high = 100.0 }\n"character.params.grip" = { choices = ["german", "french"] }\n',
               'method = "latin"\nsamples = 100000')
    first = next(expand(s))[1]
    last = s.variant(99_999)
    count = sum(1 for start in range(0, 100_000, 97) for _ in expand(s, start, start + 1))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert s.variant_count == 100_000 and count == math.ceil(100_000 / 97)
    assert set(first) == set(last) == {"control.ik_gain", "control.ks", "character.params.grip", "seed"}
    assert peak < 8 * 2**20, f"expansion held {peak / 2**20:.1f} MiB"


@pytest.mark.parametrize("bundled, base, method", [("gains", "french-legato", "latin"),
                                                   ("strikes", "french-legato", "random")])
def test_bundled_sweep_loads_by_name(bundled, base, method):
    """Each bundled sweep loads by name (package data), on its base scenario, with its [set] applied."""
    s = load_sweep(bundled)
    assert (s.base.name, s.method, s.variant_count) == (base, method, 256)
    assert s.base["outputs.trajectories"] is False and s.base["sim.duration"] == s.fixed["sim.duration"]
    assert set(s.variant(255)) == set(s.parameter_names) == {a.path for a in s.axes} | {"seed"}
