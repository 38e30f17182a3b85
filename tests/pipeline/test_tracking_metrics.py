"""tracking_metrics works one variant at a time: the same bits as the whole-batch float64 formula,
with a small fraction of its temporary memory."""

import tracemalloc

import numpy as np

from warp_percussion.pipeline.run import tracking_metrics

VARIANTS, FRAMES = 64, 326


def _whole_batch(trajectories: dict, actuated: np.ndarray) -> dict:
    """The formula over the whole batch at once (float64 copies of every trajectory it reads)."""
    def wide(key):
        return np.asarray(trajectories[key], dtype=np.float64)

    tip_error = np.linalg.norm(wide("tip") - wide("tip_ref"), axis=-1)
    joint_error = (wide("q") - wide("q_ref"))[..., actuated]
    return {"tip_rms_error": np.array([np.sqrt(np.mean(e**2)) for e in tip_error]),
            "tip_max_error": tip_error.max(axis=(1, 2)),
            "joint_rms_error": np.array([np.sqrt(np.mean(e**2)) for e in joint_error])}


def _peak_bytes(f) -> int:
    tracemalloc.start()
    try:
        f()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_per_variant_metrics_equal_the_whole_batch_formula_in_a_fraction_of_its_memory():
    """Two-handed random trajectories of 64 variants x 326 frames: every metric bit for bit as the
    whole-batch formula; the peak of what it allocates is under a tenth of that formula's (which
    holds float64 copies of the batch's tips and angles and their differences)."""
    rng = np.random.default_rng(3)
    actuated = np.array([True] * 7 + [False] + [True] * 7 + [False])
    shape = (VARIANTS, FRAMES)
    trajectories = {"q": rng.normal(size=shape + (16,)).astype(np.float32),
                    "q_ref": rng.normal(size=shape + (16,)).astype(np.float32),
                    "tip": rng.normal(size=shape + (2, 3)).astype(np.float32),
                    "tip_ref": rng.normal(size=shape + (2, 3)).astype(np.float32)}
    diverged = rng.random(VARIANTS) < 0.1
    ours = tracking_metrics(trajectories, actuated, diverged)
    reference = _whole_batch(trajectories, actuated)
    for name, values in reference.items():
        np.testing.assert_array_equal(ours[name], values, err_msg=name)
    np.testing.assert_array_equal(ours["diverged"], diverged)
    whole = _peak_bytes(lambda: _whole_batch(trajectories, actuated))
    per_variant = _peak_bytes(lambda: tracking_metrics(trajectories, actuated, diverged))
    recorded = sum(x.nbytes for x in trajectories.values())
    assert whole > recorded  # the whole-batch temporaries outgrow the float32 arrays they come from
    assert per_variant < 0.1 * whole, (per_variant, whole)
