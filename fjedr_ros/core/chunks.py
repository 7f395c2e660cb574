"""Computing chunks here, one after the other, or on a Dask cluster, as they finish.

Sweeps (a chunk of runs per task) and the tuner (a chunk of a population per task) both go
through `completed`. With a dask.distributed Client, the shared part (a sweep's plan) is one task
the others depend on, so the scheduler sends it once to each worker and can compute it again if
a worker that held it dies; a chunk lost with its worker is run again by Dask. Nothing here keeps
the results: the caller writes or folds each as it comes.
"""

from typing import Any, Callable, Iterable, Iterator, Optional, Tuple, TypeVar

__all__ = [
    'Item',
    'Shared',
    'Result',
    'completed',
]

Item = TypeVar('Item')
Shared = TypeVar('Shared')
Result = TypeVar('Result')


def _identity(value: Any) -> Any:
    return value


def completed(
    function: Callable[[Shared, Item], Result],
    shared: Shared,
    items: Iterable[Item],
    client: Optional[Any] = None,
) -> Iterator[Tuple[Item, Result]]:
    """(item, function(shared, item)) for every item, in the order they finish.

    client: a distributed.Client, or None to compute here. Stopping the iteration (an exception,
    Ctrl-C) cancels what the cluster has not finished."""
    if client is None:
        for item in items:
            yield item, function(shared, item)
        return
    from distributed import as_completed

    held = client.submit(_identity, shared, pure=False)
    futures = {client.submit(function, held, item, pure=False): item for item in items}
    try:
        for future in as_completed(futures):
            yield futures[future], future.result()
            future.release()
    finally:
        client.cancel(list(futures) + [held])
