"""Ray for the commands that spread work over a cluster (sweeps' shards, play's groups of takes)."""

from __future__ import annotations

import contextlib
import logging

from ..core.errors import UserError

__all__ = ["ray_session"]

log = logging.getLogger("warp_percussion")


@contextlib.contextmanager
def ray_session(address: str | None):
    """Yield the ``ray`` module connected to ``address`` (default: ``RAY_ADDRESS``, else a new local
    instance), started for the block and shut down after it unless Ray was already running; Ray's
    own log lines only where ours show (not under ``--quiet``)."""
    try:
        import ray
    except ModuleNotFoundError:
        raise UserError("--executor ray needs Ray: pip install 'warp-percussion[ray]'") from None
    started = not ray.is_initialized()
    if started:
        ray.init(address=address, include_dashboard=False, log_to_driver=False,
                 logging_level=logging.INFO if log.isEnabledFor(logging.INFO) else logging.ERROR)
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()
