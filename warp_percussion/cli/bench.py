"""``warp-percussion bench``: variant-steps per second of the fused step, optionally against MuJoCo,
or a whole sweep end to end.

:func:`bench`: both sides run the same exported model, variants, steps, time step and reference in
one process: our simulator sharded across all cores, and ``mujoco.rollout`` multithreaded on all
cores with the reference angles as position-actuator controls (MuJoCo's joint mode).

:func:`bench_sweep`: a sweep into a temporary dataset, stage by stage, against the fused step alone
for the same variant-steps (their ratio is the pipeline's efficiency).

:func:`command_startup`: the whole ``warp-percussion run`` command of one variant, in a fresh process.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import warp as wp

from ..bodies.character import load_character
from ..core.errors import UserError
from ..core.memory import Estimate, simulation_estimate
from ..gestures.stroke import smooth_stroke
from ..outputs.dataset import run_sweep
from ..outputs.mjcf import character_to_mjcf
from ..pipeline.build import forget_characters
from ..pipeline.sweep import Sweep, load_sweep
from ..sim.io import build_model, build_reference_bank
from ..sim.simulator import SimOptions, Simulator

__all__ = ["RECORDED", "RECORD_RATE", "STARTUP_COMMAND", "STRIKE_CAPACITY", "bench", "bench_memory_estimate", "bench_sweep",
           "command_startup", "mujoco_rollout", "resized"]


def _peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _model_bytes_per_variant(model, state) -> float:
    arrays = [getattr(model, f) for f in model.__dataclass_fields__ if isinstance(getattr(model, f), wp.array)]
    arrays += [state.q, state.qd, state.diverged]
    return sum(a.capacity for a in arrays) / model.variant_count


def mujoco_rollout(character, reference, variants: int, steps: int, dt: float):
    """A function that runs ``mujoco.rollout`` once for ``variants`` × ``steps`` on all cores, on the
    character's exported MJCF tracking ``reference``, and returns its seconds."""
    try:
        import mujoco
        from mujoco import rollout
    except ImportError as exc:
        raise UserError(f"--against mujoco needs the mujoco package ({exc}); install it with "
                        "'pip install mujoco' or the test extra: pip install -e \".[test]\"") from None

    m = mujoco.MjModel.from_xml_string(character_to_mjcf(character, timestep=dt))
    threads = os.cpu_count() or 1
    datas = [mujoco.MjData(m) for _ in range(threads)]
    d = mujoco.MjData(m)
    d.qpos[:] = reference.q[0]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    ctrl = reference.q_at(np.arange(steps) * dt)[:, character.actuated]
    initial = np.tile(state0, (variants, 1))
    control = np.broadcast_to(ctrl, (variants, steps, ctrl.shape[1])).copy()
    rollout.rollout(m, datas, initial[:1], control[:1, :10])  # warm the pool

    def run() -> float:
        start = time.perf_counter()
        rollout.rollout(m, datas, initial, control)
        return time.perf_counter() - start

    return run


RECORD_RATE = 100.0
"""Recording rate of the benchmark's runs [Hz]."""


RECORDED = ("q", "qd", "tau", "q_ref", "tip", "tip_ref", "butt", "contact_force")
"""Recording fields the benchmark keeps: all but the body poses (``body_pos``, ``body_rot``: the
forward kinematics of ``q``, 56 % of a frame, which only USD and render outputs read; the kernel
writes them all the same, docs/performance.md "Memory")."""


STRIKE_CAPACITY = 1
"""Strike events kept per variant: the benchmark's stroke has no drum within reach, so none happen
(the default capacity's force windows alone would be 50 kB a variant)."""


def _options(mode: str, dt: float, steps: int, threads: int | None = None) -> SimOptions:
    """The benchmark's simulation options."""
    return SimOptions(mode=mode, dt=dt, duration=steps * dt, record_rate=RECORD_RATE, thread_count=threads,
                      strike_capacity=STRIKE_CAPACITY, recorded=RECORDED)


def bench_memory_estimate(variants: int, steps: int, dt: float) -> Estimate:
    """What :func:`bench` allocates: the adult preset's batch with the benchmark's options."""
    character, options = load_character(), _options("joint", dt, steps)
    return simulation_estimate(variants, steps * dt, dt, RECORD_RATE, character.dof_count, character.hand_count,
                               options.strike_capacity, options.force_window, options.contact_substeps,
                               drivers="--variants, --steps")


def bench(
    *, mode: str = "joint", variants: int = 512, steps: int = 2000, dt: float = 1.0e-3, device=None,
    against: str | None = None, threads: int | None = None, repeat: int = 3,
) -> dict:
    """Measure the fused step: the best of ``repeat`` runs (each from the same start), and with
    ``against="mujoco"`` the best of as many ``mujoco.rollout`` runs, the two taking turns (so that
    the machine's drift over the minutes reaches both alike). Returns a JSON-ready dict (see
    ``warp-percussion bench --help``)."""
    t0 = time.perf_counter()
    character = load_character()
    duration = steps * dt
    ref = smooth_stroke(character, duration=duration + 0.01)
    device = wp.get_device(device)
    with wp.ScopedDevice(device):
        model = build_model([character] * variants)
        bank = build_reference_bank([ref], np.zeros(variants, np.int32))
        options = _options(mode, dt, steps, threads)
        q0 = np.tile(ref.q[0], (variants, 1))
        sim = Simulator(model, bank, options, q0)  # compiles or loads the kernel
        t_loaded = time.perf_counter()
        mujoco = mujoco_rollout(character, ref, variants, steps, dt) if against == "mujoco" else None
        seconds, cpu_seconds, diverged, mujoco_seconds = np.inf, np.inf, 0, np.inf
        for k in range(repeat):  # on two shared cores one run in a few is slowed by the host
            if k:
                sim.reset(q0)  # the same start again, in the same recording (memory stays flat)
            cpu = time.process_time()
            out = sim.run()
            if out.wall_time < seconds:
                seconds, cpu_seconds, diverged = out.wall_time, time.process_time() - cpu, int(out.diverged.sum())
            del out
            if mujoco is not None:
                mujoco_seconds = min(mujoco_seconds, mujoco())
    result = {
        "mode": mode,
        "variants": variants,
        "steps": steps,
        "dt": dt,
        "device": str(device),
        "threads": threads or (os.cpu_count() if device.is_cpu else 1),
        "repeat": repeat,
        "seconds": seconds,
        "cpu_seconds": cpu_seconds,
        "variant_steps_per_s": variants * steps / seconds,
        "us_per_variant_step": 1e6 * seconds / (variants * steps),
        "startup_to_first_step_s": t_loaded - t0,
        "state_and_parameters_bytes_per_variant": _model_bytes_per_variant(model, sim.state),
        "recording_bytes": sum(getattr(sim.recording, f).capacity for f in sim.recording.__dataclass_fields__),
        "peak_rss_mib": _peak_rss_mib(),
        "diverged": diverged,
    }
    if mujoco is not None:
        result["mujoco_seconds"] = mujoco_seconds
        result["mujoco_variant_steps_per_s"] = variants * steps / mujoco_seconds
        result["ratio"] = result["variant_steps_per_s"] / result["mujoco_variant_steps_per_s"]
    return result


STARTUP_COMMAND = ("run", "french-legato", "-o", "variants=1", "--quiet")
"""The command :func:`command_startup` times: the smallest run that plays (one variant, 2.6 s, 8 strikes)."""


def command_startup(device=None, repeat: int = 2) -> float:
    """Seconds of the whole ``warp-percussion run french-legato -o variants=1`` command in a fresh
    process (the interpreter, imports, Warp's start, the kernels from its cache, the run and its
    summary): the best of ``repeat`` runs after one that warms the kernel cache (docs/performance.md,
    "Start-up")."""
    command = [sys.executable, "-m", "warp_percussion.cli", *STARTUP_COMMAND, *(["--device", device] if device else [])]
    best = np.inf
    for k in range(repeat + 1):
        start = time.perf_counter()
        done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        seconds = time.perf_counter() - start
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(command[2:])} failed (exit {done.returncode}): {done.stderr.strip()}")
        if k:
            best = min(best, seconds)
    return best


def resized(sweep: Sweep, variants: int) -> Sweep:
    """``sweep`` with ``variants`` variants: more or fewer samples of a random or Latin sweep, the
    first ``variants`` of a grid or zip."""
    if sweep.method in ("grid", "zip") and variants > sweep.variant_count:
        raise UserError(f"--variants: a {sweep.method} sweep has {sweep.variant_count} variants, found {variants}")
    return replace(sweep, variant_count=variants)


def bench_sweep(name_or_path, *, variants: int | None = None, device=None, repeat: int = 3) -> dict:
    """Run a sweep end to end into a temporary dataset (after a two-variant warm-up that compiles or
    loads the kernels) and the fused step alone for the same variants and steps, each the best of
    ``repeat`` runs, the two taking turns (the machine's drift reaches both alike). Every run builds
    its characters anew (none kept from the warm-up or an earlier run), as a fresh command does.

    Returns a JSON-ready dict: ``variants_per_s``, ``pipeline_seconds`` (end to end),
    ``kernel_seconds`` (:func:`bench` of the sweep's mode, variants, steps and time step),
    ``pipeline_efficiency`` (their ratio), ``stage_seconds`` (references, model, simulation,
    results, writing; of the best run), ``stage_cpu_seconds``, ``pipeline_cpu_seconds`` and
    ``kernel_cpu_seconds`` (this process's CPU time, every thread's: on shared cores it tells the
    one-thread host work from the kernels' two threads, which the wall times do not),
    ``peak_rss_mib`` and ``load_average`` (the machine's over the last minute, at the end).
    """
    sweep = load_sweep(name_or_path)
    sweep = resized(sweep, variants) if variants is not None else sweep
    base = sweep.base
    steps = SimOptions(dt=base.sim.dt, duration=base.sim.duration).step_count
    pipeline, stage_seconds, stage_cpu, pipeline_cpu, kernel = np.inf, {}, {}, np.inf, {"seconds": np.inf}
    with tempfile.TemporaryDirectory() as folder:
        run_sweep(resized(sweep, min(2, sweep.variant_count)), Path(folder) / "warm-up", device=device)
        for k in range(repeat):
            forget_characters()  # each repeat builds its characters, as a fresh command does
            split: dict[str, float] = {}
            cpu_split: dict[str, float] = {}
            last_cpu = [time.process_time()]

            def stages(name: str, seconds: float, split=split, cpu_split=cpu_split, last_cpu=last_cpu) -> None:
                split[name] = split.get(name, 0.0) + seconds
                now = time.process_time()  # since the last stage ended (the first: since the sweep began)
                cpu_split[name] = cpu_split.get(name, 0.0) + now - last_cpu[0]
                last_cpu[0] = now

            start, start_cpu = time.perf_counter(), last_cpu[0]
            summary = run_sweep(sweep, Path(folder) / f"dataset-{k}", device=device, stages=stages)
            seconds = time.perf_counter() - start
            if seconds < pipeline:
                pipeline, stage_seconds, stage_cpu = seconds, split, cpu_split
                pipeline_cpu = time.process_time() - start_cpu
            alone = bench(mode=base.control.mode, variants=sweep.variant_count, steps=steps, dt=base.sim.dt,
                          device=device or base.sim.device, repeat=1)
            kernel = min(kernel, alone, key=lambda result: result["seconds"])
    return {
        "sweep": Path(sweep.source).stem,
        "variants": sweep.variant_count,
        "steps": steps,
        "shards": summary["shard_count"],
        "repeat": repeat,
        "device": kernel["device"],
        "variants_per_s": sweep.variant_count / pipeline,
        "pipeline_seconds": pipeline,
        "kernel_seconds": kernel["seconds"],
        "pipeline_efficiency": kernel["seconds"] / pipeline,
        "stage_seconds": stage_seconds,
        "stage_cpu_seconds": stage_cpu,
        "pipeline_cpu_seconds": pipeline_cpu,
        "kernel_cpu_seconds": kernel["cpu_seconds"],
        "peak_rss_mib": _peak_rss_mib(),
        "load_average": os.getloadavg()[0],
    }
