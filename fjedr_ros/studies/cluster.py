"""Where a command's chunks run: here, on a local Dask cluster (--workers N), or on an existing
dask.distributed cluster (--scheduler ADDRESS). fjedr-sweep and fjedr-tune share these options."""

import argparse
import logging
from contextlib import contextmanager
from typing import Any, Iterator, Optional

from ..core.errors import ParameterError

DEFAULT_CONNECT_TIMEOUT = 10.0  # s


def add_cluster_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group(
        'where the runs are computed (default: here, in one process)'
    )
    group.add_argument(
        '--workers',
        type=int,
        metavar='N',
        help='start a local Dask cluster of N worker processes (one thread each)',
    )
    group.add_argument(
        '--scheduler',
        metavar='ADDRESS',
        help='use the dask.distributed cluster at ADDRESS (tcp://host:8786); its workers need '
        'this version of fjedr_ros installed',
    )
    group.add_argument(
        '--connect-timeout',
        type=float,
        default=DEFAULT_CONNECT_TIMEOUT,
        metavar='S',
        help=f'give up on the scheduler and its first worker after S seconds '
        f'(default {DEFAULT_CONNECT_TIMEOUT:g})',
    )


def installed_version() -> str:
    """fjedr_ros's version where this runs (on a worker: the worker's)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version('fjedr_ros')
    except PackageNotFoundError:
        return 'source'


def _check_workers(client: Any, where: str) -> None:
    mine = installed_version()
    try:
        versions = client.run(installed_version)
    except Exception as exc:  # a worker without fjedr_ros cannot even unpickle the function
        raise ParameterError(
            where, f'its workers cannot run fjedr_ros ({exc}): install fjedr_ros {mine} there'
        ) from None
    wrong = {w: v for w, v in versions.items() if v != mine}
    if wrong:
        raise ParameterError(
            where,
            f'workers run another fjedr_ros than this one ({mine}): '
            + ', '.join(f'{w}: {v}' for w, v in sorted(wrong.items())),
        )


@contextmanager
def dask_client(
    workers: Optional[int] = None,
    scheduler: Optional[str] = None,
    timeout: float = DEFAULT_CONNECT_TIMEOUT,
) -> Iterator[Optional[Any]]:
    """A distributed.Client for the options, closed (with its local cluster) on leaving; None
    when neither is given (compute here)."""
    if workers is not None and scheduler is not None:
        raise ParameterError('--workers', 'and --scheduler exclude each other: give one')
    if workers is None and scheduler is None:
        yield None
        return
    if not timeout > 0:
        raise ParameterError(
            '--connect-timeout', f'must be a positive number of seconds, not {timeout:g}'
        )
    from distributed import Client, LocalCluster

    if workers is not None:
        if workers < 1:
            raise ParameterError('--workers', f'must be at least 1, not {workers}')
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
            cluster.close()
        return
    try:
        client = Client(scheduler, timeout=f'{timeout}s')
    except (OSError, TimeoutError, ValueError) as exc:
        raise ParameterError(
            '--scheduler', f'{scheduler} could not be reached within {timeout:g} s ({exc})'
        ) from None
    try:
        try:
            client.wait_for_workers(1, timeout=timeout)
        except TimeoutError:
            raise ParameterError(
                '--scheduler', f'{scheduler} has no worker (none joined within {timeout:g} s)'
            ) from None
        _check_workers(client, '--scheduler')
        yield client
    finally:
        client.close()
