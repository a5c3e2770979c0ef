"""Dask for ``fdtools ingest`` and ``fdtools features`` (``--executor dask``): the cluster's client,
ordered task maps and task results that name their item.

The only module of fdtools that imports dask.distributed (the optional extra ``fdtools[dask]``); the
ingest driver built on it is :func:`fdtools.ingest._dask_ingest`.
"""

from __future__ import annotations

import logging
from collections import deque
from contextlib import contextmanager
from typing import Any, Callable, Iterator

from fdtools.errors import ConfigError, FormatError

try:
    from distributed import Client, LocalCluster, wait
except ImportError as err:  # pragma: no cover - exercised only without the extra
    raise ConfigError("--executor dask needs dask.distributed: pip install 'fdtools[dask]'") from err

CONNECT_TIMEOUT_S = 30


@contextmanager
def dask_client(scheduler: str | None, workers: int) -> Iterator[Client]:
    """A client of the cluster at ``scheduler``, or of a ``LocalCluster`` of ``workers`` single-threaded processes."""
    if scheduler:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as err:
            raise ConfigError(f"--scheduler {scheduler}: cannot reach the Dask scheduler ({err})") from None
        try:
            yield client
        finally:
            client.close()
        return
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=logging.ERROR)
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def slots(client: Client) -> int:
    """Tasks the cluster runs at once (its worker threads)."""
    return max(1, sum(client.nthreads().values()))


def task_result(future: Any, reader: Any, item: Any, item_path: Callable[[Any, Any], str]) -> Any:
    """A task's result; an error that is not fdtools' own (a worker lost too often, a crash) names the item."""
    from distributed.client import FutureCancelledError

    try:
        return future.result()
    except (FormatError, ConfigError):
        raise
    except FutureCancelledError as err:
        raise FormatError(item_path(reader, item), f"the Dask task loading this item was cancelled ({err})") from None
    except Exception as err:
        from fdtools.errors import FdtoolsError

        if isinstance(err, FdtoolsError):
            raise
        raise FormatError(item_path(reader, item), f"a Dask worker failed on this item ({type(err).__name__}: {err})") from None


def dask_map_ordered(function: Callable[..., Any], argument_lists: list[tuple], *, workers: int, scheduler: str | None) -> Iterator[Any]:
    """``function(*args)`` for each tuple, on Dask workers, yielded in order (bounded in flight)."""
    with dask_client(scheduler, workers) as client:
        in_flight = 2 * slots(client)
        queue = iter(argument_lists)
        pending: deque = deque()
        try:
            for args in queue:
                pending.append(client.submit(function, *args, pure=False))
                if len(pending) >= in_flight:
                    break
            while pending:
                result = pending.popleft().result()
                nxt = next(queue, None)
                if nxt is not None:
                    pending.append(client.submit(function, *nxt, pure=False))
                yield result
        finally:
            for future in pending:
                future.cancel()


def wait_quietly(futures: list, timeout: float) -> None:
    """Wait for ``futures`` to end, up to ``timeout`` s; a lost scheduler or a timeout is not raised (an
    error being handled must not be masked)."""
    try:
        wait(futures, timeout=timeout)
    except Exception:
        pass
