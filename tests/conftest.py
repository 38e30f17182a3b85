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
