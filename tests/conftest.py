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


@pytest.fixture(scope="session")
def struck_run(short_run):
    """``short_run`` with strikes: its own if it has any, else three per variant at the lowest tip
    point of each third of the run (the tip projected on the head, 6 ms contact, 40, 100, 160 N),
    built from the run's real trajectories in the run-output contract's columns."""
    import dataclasses

    import numpy as np
    import pandas as pd

    if len(short_run.strikes):
        return short_run
    traj, rows = short_run.trajectories, []
    for v, drum in enumerate(short_run.drums):
        z = traj["tip"][v, :, 0, 2]
        thirds = np.array_split(np.arange(len(z)), 3)
        for j, k in enumerate(int(part[np.argmin(z[part])]) for part in thirds):
            x, y, _ = drum.head_coordinates(traj["tip"][v, k, 0])
            point = drum.head_point(x, y)
            rows.append({"variant": v, "hand": 0, "surface": "head", "time": float(traj["time"][k]), "x": x, "y": y,
                         "r": float(np.hypot(x, y)), "theta": float(np.arctan2(y, x)), "world_x": point[0],
                         "world_y": point[1], "world_z": point[2], "velocity": 2.0, "peak_force": 40.0 + 60.0 * j,
                         "impulse": 0.1, "duration": 0.006, "bounces": 0, "intended": -1, "intended_time": np.nan,
                         "time_error": np.nan, "position_error": np.nan})
    table = pd.DataFrame(rows, columns=list(short_run.strikes.columns))
    return dataclasses.replace(short_run, strikes=table, strike_forces=np.zeros((len(table), 8), np.float32))
