"""Shared fixtures: Warp devices (CPU always, CUDA when present) and quiet Warp output."""

import pytest
import warp as wp

wp.config.quiet = True
wp.config.log_level = wp.LOG_WARNING
wp.init()

DEVICES = ["cpu"] + (["cuda:0"] if wp.is_cuda_available() else [])


@pytest.fixture(params=DEVICES)
def device(request):
    """Each device the tests can run on: the CPU, and cuda:0 where a GPU exists."""
    with wp.ScopedDevice(request.param):
        yield request.param


@pytest.fixture(scope="session")
def snare():
    """The default snare drum (a frozen ``Drum``, safe to share)."""
    from warp_percussion.bodies.drum import load_drum

    return load_drum("snare")


@pytest.fixture(scope="session")
def struck_run():
    """A short real run that strikes the drum, shared by the output tests: ``french-legato``
    (hybrid mode, a snare), 1 s, 3 strokes, 2 variants, on the CPU. Each variant strikes the head
    once for each of its three intended strikes (checked here)."""
    from warp_percussion.pipeline.run import run_scenario

    result = run_scenario("french-legato", overrides={"variants": 2, "sim.duration": 1.0, "performer.strokes": 3},
                          device="cpu")
    struck = sorted(zip(result.strikes["variant"], result.strikes["intended"], result.strikes["surface"]))
    assert struck == [(v, i, "head") for v in range(2) for i in range(3)], result.strikes
    return result
