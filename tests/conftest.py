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
def short_run():
    """A short real run shared by the output tests: ``basic-stroke``, 0.5 s, 2 variants, on the CPU."""
    from warp_percussion.run import run_scenario

    return run_scenario("basic-stroke", overrides={"sim.duration": 0.5, "variants": 2}, device="cpu")
