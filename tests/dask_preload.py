"""Dask worker preload for the tests: signal every task start with a file.

``dask worker --preload tests/dask_preload.py`` with ``GRCFBS_TEST_SIGNAL_DIR`` set
writes ``<dir>/<worker pid>`` (holding the task key) when a task starts executing,
so a test can kill a worker while it runs a task.
"""

from __future__ import annotations

import os
from pathlib import Path

from distributed import WorkerPlugin


class SignalTaskStart(WorkerPlugin):
    """Write ``<GRCFBS_TEST_SIGNAL_DIR>/<pid>`` when a task starts executing."""

    def transition(self, key, start, finish, **kwargs):
        if finish == "executing":
            (Path(os.environ["GRCFBS_TEST_SIGNAL_DIR"]) / str(os.getpid())).write_text(str(key))


async def dask_setup(worker):
    """Register the plugin on the worker being started."""
    await worker.plugin_add(SignalTaskStart(), name="grcfbs-signal-task-start")
