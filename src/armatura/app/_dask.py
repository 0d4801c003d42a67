"""The one import of ``dask.distributed`` (the ``batch`` extra): tasks of a batch on a cluster.

:func:`run` connects to a running scheduler (``tcp://host:8786``, or a ``LocalCluster``'s
``scheduler_address``), maps one task per file and hands each result over as it finishes. The
workers must see the same file system as this process (paths in the tasks are absolute) and
have armatura installed. Give them one thread each (``dask worker --nthreads 1``, or
``LocalCluster(threads_per_worker=1)``): a task collects its job's warnings into its manifest
line with :func:`warnings.catch_warnings`, which is per process, not per thread (the outputs
are right either way; the notes of two threads' tasks could mix).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from typing import Any

from armatura.errors import ArmaturaError

__all__ = ["run"]

# Closing a client logs CommClosedError noise from these loggers; nothing is lost.
_QUIET = ("distributed.client", "distributed.comm", "distributed.batched", "distributed.core")


def run(
    address: str,
    function: Callable[[Any], dict[str, Any]],
    tasks: Sequence[Any],
    finished: Callable[[dict[str, Any]], None],
) -> None:
    """``finished(function(task))`` for each task, run on the cluster at ``address``, in the
    order they finish."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ArmaturaError(
            "scheduler: Dask is not installed; pip install 'armatura[batch]'"
        ) from None
    levels = {name: logging.getLogger(name).level for name in _QUIET}
    try:
        client = Client(address, timeout=30, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise ArmaturaError(f"scheduler {address}: cannot connect ({exc})") from None
    try:
        futures = client.map(function, list(tasks), pure=False)
        try:
            for future in as_completed(futures, loop=client.loop):
                finished(future.result())
        except BaseException:
            client.cancel(futures)
            raise
    finally:
        for name in _QUIET:
            logging.getLogger(name).setLevel(logging.CRITICAL)
        client.close()
        for name, level in levels.items():
            logging.getLogger(name).setLevel(level)
