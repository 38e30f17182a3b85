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
    """A tqdm bar driven by the progress convention above. It opens at the first call (so compile
    time neither skews the rate nor shows an idle 0 % bar), which also sets the units already done,
    and never counts past its total (a sweep's fractions of a variant may sum a rounding error above it)."""

    def __init__(self, total: int, unit: str, *, description: str | None = None):
        self.total, self.unit, self.description = total, unit, description
        self.bar = None
        self._lock = threading.Lock()

    def __call__(self, count: int) -> None:
        with self._lock:
            if self.bar is None:
                from tqdm.auto import tqdm  # a widget in a notebook, text elsewhere

                large = self.total >= 10_000  # 1.2M variant-steps, but 3/4 variants (counted in fractions of one)
                self.bar = tqdm(total=self.total, initial=min(count, self.total), unit=self.unit, unit_scale=large,
                                desc=self.description, file=sys.stderr, leave=False, smoothing=0.1,
                                bar_format=None if large else
                                "{l_bar}{bar}| {n:.0f}/{total} [{elapsed}<{remaining}, {rate_fmt}]")
            else:
                self.bar.update(min(count, self.total - self.bar.n))

    def close(self) -> None:
        if self.bar is not None:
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
