"""Dask clusters for the training search (the optional ``spectrogui[cluster]`` extra).

:func:`open_client` turns ``TrainingConfig.cluster`` into a ``distributed.Client``: a
scheduler address (``tcp://host:8786``, ``host:8786``) connects to a running cluster,
``"local"`` starts a ``distributed.LocalCluster`` of worker processes on this machine,
a ``Client`` is used as it is, None means no cluster (the search runs on threads here).
:func:`connect` is the same for callers that keep the client open across trainings (the
CLI connects before reading any data, so a wrong address fails in a second).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

__all__ = ["ClusterError", "connect", "open_client"]

#: Seconds to wait for a scheduler before saying it is unreachable.
CONNECT_TIMEOUT_S = 5.0


class ClusterError(ValueError):
    """A cluster cannot be used (not installed, unreachable); the message says why."""


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise ClusterError(
            "--cluster needs Dask: pip install 'spectrogui[cluster]' (dask[distributed])."
        ) from None
    return distributed


def connect(cluster: Any, n_workers: int = 2) -> tuple[Any, Any]:
    """``(client, cluster it started or None)`` for ``cluster`` (module docstring);
    :class:`ClusterError` when the scheduler cannot be reached. Close both when done."""
    if cluster is None:
        return None, None
    if not isinstance(cluster, str):  # a distributed.Client already
        return cluster, None
    distributed = _import_distributed()
    address = cluster.strip()
    if address == "local":
        import dask

        # workers as processes: the estimators' Python parts do not share one GIL
        with dask.config.set({"distributed.worker.daemon": False}):
            local = distributed.LocalCluster(
                n_workers=max(1, int(n_workers)),
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            )
        return distributed.Client(local), local
    if "://" not in address:
        address = f"tcp://{address}"
    try:
        client = distributed.Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as err:
        reason = " ".join(str(err).split())[:120] or type(err).__name__
        raise ClusterError(
            f"cannot reach the Dask scheduler at {address} ({reason}); start one with "
            "`dask scheduler` (and `dask worker ADDRESS` on each machine) or use "
            "--cluster local."
        ) from None
    return client, None


@contextlib.contextmanager
def open_client(cluster: Any, n_workers: int = 2) -> Iterator[Any]:
    """Context manager: the client for ``cluster`` (None without one). A client passed
    in stays open; one made here is closed, with the LocalCluster it started."""
    client, local = connect(cluster, n_workers)
    owned = isinstance(cluster, str)
    try:
        yield client
    finally:
        if owned and client is not None:
            client.close()
        if local is not None:
            local.close()
