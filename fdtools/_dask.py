"""The Dask executor of ``fdtools ingest`` and ``fdtools features`` (``--executor dask``).

The only module of fdtools that imports dask.distributed (the optional extra ``fdtools[dask]``).

Ingest runs three small tasks per source item: *load* (parse, check, align, summarise; the result
stays in the worker's memory), *counts* (its frame and sample counts, sent to this process), and
*write* (on the worker holding the loaded item). Between counts and write this process plans, in item
order, where the item's rows go in each flat array; the worker then writes the whole chunks inside
that range itself and sends back only the rows of the (at most two) chunks it shares with its
neighbours, with the checksums of the chunks it wrote. This process writes those shared chunks, the
sequence table, the merged statistics, checksums and metadata, and commits as the serial path does.
So no two writers ever touch one chunk, and the bytes are the serial path's.

A worker that dies is replaced by the cluster and its tasks rerun from their inputs (loading is
deterministic and a whole-chunk write is idempotent), so nothing is lost and nothing written twice
differs. At most ``2 x (threads + 1)`` items are in flight, so memory is bounded by the item size.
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
WRITE_DRAIN_TIMEOUT_S = 300  # how long a failed or interrupted ingest waits for the writes already running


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


def _slots(client: Client) -> int:
    return max(1, sum(client.nthreads().values()))


def dask_ingest(reader: Any, todo: list, max_mismatch: float, checks: Any, writer: Any, handle: Callable[[Any, Any], None], *,
                workers: int, scheduler: str | None) -> None:
    """Load and write ``todo`` on Dask workers, handing each result to ``handle`` in item order."""
    from fdtools.ingest import WrittenSequence, _item_path, _load, _loaded_counts, _write_loaded

    if not todo:
        return
    with dask_client(scheduler, workers) as client:
        in_flight = _slots(client) + 1  # per stage: loading, and loaded but not yet written
        queue = iter(todo)
        loading: deque = deque()  # (item, load future, counts future), in item order
        writing: deque = deque()  # (item, plans, write future), in item order

        def submit_next() -> None:
            item = next(queue, None)
            if item is not None:
                loaded = client.submit(_load, reader, item, max_mismatch, checks, pure=False)
                loading.append((item, loaded, client.submit(_loaded_counts, loaded, pure=False)))

        def finish_oldest_write() -> None:
            item, plans, future = writing.popleft()
            written: WrittenSequence = _result(future, reader, item, _item_path)
            written.plans = plans
            handle(item, written)

        try:
            for _ in range(in_flight):
                submit_next()
            while loading or writing:
                if loading:
                    item, loaded, counts_future = loading.popleft()
                    counts = _result(counts_future, reader, item, _item_path)
                    if isinstance(counts, FormatError):
                        while writing:  # results reach the writer in item order
                            finish_oldest_write()
                        handle(item, counts)
                    else:
                        plans = writer.plan_regions(*counts)
                        writing.append((item, plans, client.submit(_write_loaded, loaded, plans, writer.n_channels, pure=False)))
                    del loaded, counts_future  # the worker frees the loaded item once its write is done
                    submit_next()
                if writing and (len(writing) >= in_flight or not loading):
                    finish_oldest_write()
        finally:  # on an error or an interrupt: nothing may still be writing when this returns
            for _, loaded, counts_future in loading:
                loaded.cancel()
                counts_future.cancel()
            # a running task cannot be stopped, and a write finishing after a resumed run truncated the
            # partial dataset would leave debris: let the planned writes end (they are few) first
            try:
                wait([future for _, _, future in writing], timeout=WRITE_DRAIN_TIMEOUT_S)
            except Exception:  # a lost scheduler or a timeout must not mask the error being raised
                pass
            for _, _, future in writing:
                future.cancel()
            loading.clear()
            writing.clear()


def _result(future: Any, reader: Any, item: Any, item_path: Callable[[Any, Any], str]) -> Any:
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
        in_flight = 2 * _slots(client)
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
