"""Where a command's chunks run: here, on a local Dask cluster (--workers N), or on an existing
dask.distributed cluster (--scheduler ADDRESS). fjedr-sweep and fjedr-tune share these options."""

import argparse
import logging
import socket
import struct
import time
from contextlib import contextmanager
from typing import Any, Iterator, Optional, Tuple

from ..core.errors import ParameterError

DEFAULT_CONNECT_TIMEOUT = 10.0  # s
# a Dask scheduler's first message, its handshake, is a few hundred bytes: the 8 bytes that open it
# (its length) are read before the Client, which would take any server's first bytes as that
# length (an SSH server's as 3 EiB, and try to allocate them) or wait on a silent one for ever
HANDSHAKE_LIMIT = 64 * 1024 * 1024  # bytes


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


def scheduler_host_port(address: str) -> Tuple[str, int]:
    """(host, port) of a tcp:// scheduler address (tcp:// may be left out).

    Raises:
        ParameterError: another transport, or not HOST:PORT with a port in 1..65535.
    """
    from distributed.comm.addressing import parse_address, parse_host_port

    scheme, location = parse_address(address, strict=False)
    if scheme == 'tls':
        raise ParameterError(
            '--scheduler',
            f'{address}: tls:// needs certificates (a Security configuration), which this '
            'command does not take; reach the scheduler by tcp:// (through an SSH tunnel where '
            'the network is not trusted)',
        )
    if scheme != 'tcp':
        raise ParameterError(
            '--scheduler', f'{address}: {scheme}:// is not a transport this command uses (tcp://)'
        )
    try:
        host, port = parse_host_port(location)
    except ValueError:
        raise ParameterError(
            '--scheduler', f'{address} is not tcp://HOST:PORT (a port of 1..65535)'
        ) from None
    if not 1 <= int(port) <= 65535:
        raise ParameterError('--scheduler', f'{address}: the port {port} is not in 1..65535')
    return str(host), int(port)


def probe_scheduler(address: str, timeout: float) -> None:
    """Within `timeout` s: the address is reached and answers as a Dask scheduler does, with the
    length of its handshake first.

    Raises:
        ParameterError: not reached, silent, or speaking another protocol.
    """
    host, port = scheduler_host_port(address)
    deadline = time.monotonic() + timeout
    try:
        with socket.create_connection((host, port), timeout=timeout) as s:
            opening = b''
            while len(opening) < 8:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                s.settimeout(left)
                chunk = s.recv(8 - len(opening))
                if not chunk:
                    break
                opening += chunk
    except socket.timeout:
        opening = b''
    except OSError as exc:
        raise ParameterError(
            '--scheduler', f'{address} could not be reached within {timeout:g} s ({exc})'
        ) from None
    if len(opening) < 8:
        raise ParameterError(
            '--scheduler',
            f'{address} accepted the connection but did not answer as a Dask scheduler within '
            f'{timeout:g} s',
        )
    (length,) = struct.unpack('Q', opening)  # as distributed's TCP comm reads it
    if not 0 < length <= HANDSHAKE_LIMIT:
        raise ParameterError(
            '--scheduler',
            f'{address} is not a Dask scheduler: it speaks another protocol (its first bytes: '
            f'{opening!r})',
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
    assert scheduler is not None  # neither was given: returned above
    probe_scheduler(scheduler, timeout)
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
