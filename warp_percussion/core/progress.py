"""Progress of long calls: one callback convention, and tqdm bars for people.

The long library calls (:func:`~warp_percussion.pipeline.run.run_scenario`, ``run_scenarios``,
:func:`~warp_percussion.outputs.dataset.run_sweep`, :func:`~warp_percussion.outputs.report.compare_modes`) take
``progress``:

- ``None`` or ``False``: silent;
- ``True``: a tqdm bar (``tqdm.auto``: a widget in a notebook, text in a terminal);
- a callable ``progress(count)``: ``count`` more units of work are done (a sweep's may be fractions). The first call comes
  when the work itself starts (after the kernels compile) and carries the units already done before
  it (0, or the variants an interrupted sweep had finished); each later call carries the units
  finished since the one before. Calls may come from worker threads.

Units: variant-steps for runs (variants × time steps), variants for sweeps.
"""

from __future__ import annotations

import sys
import threading
from contextlib import contextmanager

__all__ = ["ProgressBar", "progress_reporter"]


class ProgressBar:
    """A tqdm bar driven by the progress convention above: its clock starts at the first call (so
    compile time does not skew the rate), which also sets the units already done."""

    def __init__(self, total: int, unit: str, *, description: str | None = None):
        from tqdm.auto import tqdm  # a widget in a notebook, text elsewhere
        large = total >= 10_000  # 1.2M variant-steps, but 3/4 variants (counted in fractions of one)
        self.bar = tqdm(total=total, unit=unit, unit_scale=large, desc=description, file=sys.stderr, leave=False,
                        smoothing=0.1, bar_format=None if large else
                        "{l_bar}{bar}| {n:.0f}/{total} [{elapsed}<{remaining}, {rate_fmt}]")
        self._started = False
        self._lock = threading.Lock()

    def __call__(self, count: int) -> None:
        with self._lock:
            if not self._started:
                self._started = True
                self.bar.reset(self.bar.total)
                self.bar.initial = self.bar.n = count
                self.bar.refresh()
            else:
                self.bar.update(count)

    def close(self) -> None:
        self.bar.close()


@contextmanager
def progress_reporter(progress, total: int, unit: str, *, description: str | None = None):
    """The callback for a ``progress`` argument (see the module docstring), or None: ``True`` opens a
    notebook-friendly bar of ``total`` ``unit`` that is closed when the block ends."""
    if progress is True:
        bar = ProgressBar(total, unit, description=description)
        try:
            yield bar
        finally:
            bar.close()
    else:
        yield progress or None
