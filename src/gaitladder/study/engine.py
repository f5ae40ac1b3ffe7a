"""Where a cohort runs: a Dask ``LocalCluster`` of single-threaded worker processes, or an existing Dask scheduler.

Both are handed to :func:`gaitladder.study.cohort.run_cohort` as a
``concurrent.futures``-style executor (``Client.get_executor``), so the
cohort code never depends on Dask.

One thread per worker process, for safety and reproducibility rather than
speed: CasADi objects are not safe to share between threads (two threads
calling one IPOPT solver object crash the process: ``benchmarks/cohort.py
--threads``), the per-process caches of derived equations and compiled code
are unguarded dictionaries, and :func:`gaitladder.study.subject.run_subject`
makes a fit bit-for-bit reproducible with process-wide settings (one BLAS
thread, fresh numeric caches) that a second thread would change under it.
Speed does not decide it: on the shared 2-core machine one process with two
threads took 72 s and two processes 88 s for 8 subjects x Models 1-5, at
background loads (3.6 and 4.0) that differ by more than that gap.
"""
from __future__ import annotations

import contextlib
import logging
import os
from pathlib import Path

from gaitladder.errors import UserError

CONNECT_TIMEOUT_S = 5.0
"""How long to try to reach an existing scheduler before giving up, s (the CLI must fail within 10 s)."""


def default_workers() -> int:
    """The machine's cores available to this process (the default of ``--workers``)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def dask_executor(*, workers: int | None = None, scheduler: str | None = None,
                  connect_timeout_s: float = CONNECT_TIMEOUT_S, threads_per_worker: int = 1):
    """Yield a ``concurrent.futures``-style executor on Dask; close what it opened on exit (also on Ctrl-C).

    Parameters
    ----------
    workers : int, optional
        Worker processes of a new LocalCluster (one thread each); default :func:`default_workers`.
    scheduler : str, optional
        ``tcp://HOST:PORT`` (or any Dask address) or the path of a scheduler file of a
        running cluster, instead of a new LocalCluster.
    connect_timeout_s : float
    threads_per_worker : int
        Threads of each local worker; 1 (see the module docstring). Other values
        exist for ``benchmarks/cohort.py`` to measure why.

    Raises
    ------
    UserError
        The scheduler cannot be reached, or both ``workers`` and ``scheduler`` were given.
    """
    from distributed import Client, LocalCluster

    if workers is not None and scheduler is not None:
        raise UserError("--workers and --scheduler exclude each other; give the worker count of a new local "
                        "cluster or the address of an existing one")
    cluster = None
    if scheduler is None:
        n = default_workers() if workers is None else int(workers)
        if n < 1:
            raise UserError(f"worker count must be >= 1, got {n}; e.g. --workers 2")
        # ":0": the scheduler's HTTP server on a free port (with None it still takes 8787 and warns when busy).
        cluster = LocalCluster(n_workers=n, threads_per_worker=threads_per_worker, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR)
        client = Client(cluster)
    else:
        client = _connect(scheduler, connect_timeout_s)
    try:
        executor = client.get_executor(pure=False)
        executor.client = client  # for callers that want worker information (benchmarks)
        yield executor
    finally:
        with contextlib.suppress(Exception):
            client.close(timeout=10)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=10)


def _connect(scheduler: str, timeout_s: float):
    from distributed import Client

    looks_like_address = "://" in scheduler or (":" in scheduler and not Path(scheduler).exists())
    try:
        if looks_like_address:
            _probe(scheduler, timeout_s)
            return Client(scheduler, timeout=f"{timeout_s}s")
        path = Path(scheduler)
        if not path.is_file():
            raise UserError(f"scheduler file {path} does not exist; give tcp://HOST:PORT or the file written by "
                            "'dask scheduler --scheduler-file'")
        return Client(scheduler_file=str(path), timeout=f"{timeout_s}s")
    except UserError:
        raise
    except (OSError, TimeoutError, ValueError) as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise UserError(f"cannot reach the Dask scheduler {scheduler} ({reason[:160]}); start it or check the "
                        "address, or leave out --scheduler for a local cluster") from None


def _probe(address: str, timeout_s: float) -> None:
    """Fail at once when nothing listens at a ``tcp://HOST:PORT`` address (Dask itself retries until its timeout)."""
    import socket
    from urllib.parse import urlsplit
    if not address.startswith("tcp://"):
        return
    try:
        parts = urlsplit(address)
        host, port = parts.hostname, parts.port
    except ValueError:
        raise UserError(f"scheduler address {address} is not tcp://HOST:PORT; e.g. tcp://127.0.0.1:8786") from None
    if not host or not port:
        raise UserError(f"scheduler address {address} lacks a host or port; e.g. tcp://127.0.0.1:8786")
    with socket.create_connection((host, port), timeout=timeout_s):
        pass


__all__ = ["dask_executor", "default_workers", "CONNECT_TIMEOUT_S"]
