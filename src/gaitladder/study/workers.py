"""Forked worker processes: run one function in a child of this process, collect its pickled result, and kill every live child on an interrupt.

``reproduce`` uses two processes on a machine with two or more CPUs: a
forked child starts with everything the parent has loaded (the imports, the
derivations, the compiled simulators), so it costs no start-up, and a fit
computed in it is bit-identical to the same fit in the parent
(``tests/test_workers.py``). The child's result comes back through a pipe
(pickle); an exception raised in the child is raised again in the parent.

Interrupts: the command line's SIGINT/SIGTERM handler calls
:func:`kill_live_workers` before it removes the temporaries, so no child goes
on writing into a removed directory or outlives the command; a child also
dies with SIGKILL when its parent dies (Linux ``PR_SET_PDEATHSIG``), and it
takes the default action on SIGINT/SIGTERM itself (a Ctrl-C at a terminal
reaches the whole process group).
"""
from __future__ import annotations

import os
import pickle
import signal
import sys
import threading
import traceback
from typing import Callable

WORKERS_ENV = "GAITLADDER_WORKERS"
"""Environment variable: ``1`` runs everything in one process (serial); unset or ``2``: a forked worker when
the machine has two or more CPUs."""

class WorkerDied(RuntimeError):
    """The worker process ended without a result (killed by a signal, e.g. a crash in C code, or exited).

    Attributes
    ----------
    signal : int or None
        The signal that ended it.
    exit_status : int or None
        Its exit status, when no signal ended it.
    """

    def __init__(self, message: str, *, signal: int | None = None, exit_status: int | None = None):
        super().__init__(message)
        self.signal = signal
        self.exit_status = exit_status


_LIVE: dict[int, "Worker"] = {}  # pid -> worker, while the child may run
_LOCK = threading.RLock()


def parallel_available() -> bool:
    """Whether a forked worker may be used: ``os.fork`` exists, two or more CPUs, and ``GAITLADDER_WORKERS``
    is not ``1``."""
    if not hasattr(os, "fork") or os.environ.get(WORKERS_ENV, "").strip() == "1":
        return False
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    return cpus >= 2


def _die_with_parent() -> None:
    """Ask Linux to SIGKILL this (child) process when its parent ends; a no-op elsewhere."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class Worker:
    """``fn(*args, **kwargs)`` running in a forked child; :meth:`result` waits for its return value.

    Parameters
    ----------
    fn : callable
        Called in the child; its return value must pickle.
    *args, **kwargs
        Its arguments (inherited by the fork, never pickled).
    """

    def __init__(self, fn: Callable, /, *args, **kwargs):
        read, write = os.pipe()
        for stream in (sys.stdout, sys.stderr):  # nothing buffered is written twice
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        with _LOCK:
            try:
                pid = os.fork()
            except OSError:
                os.close(read)
                os.close(write)
                raise
            if pid == 0:  # the child: never returns
                os.close(read)
                self._child(write, fn, args, kwargs)
            self.pid = pid
            _LIVE[pid] = self
        os.close(write)
        self._read = read
        self._done = False

    @staticmethod
    def _child(fd: int, fn, args, kwargs) -> None:
        code = 0
        try:
            try:
                signal.set_wakeup_fd(-1)  # the parent's interrupt watcher is not ours
                for sig in (signal.SIGINT, signal.SIGTERM):
                    signal.signal(sig, signal.SIG_DFL)
            except (ValueError, OSError):  # not the main thread: the handlers are the parent's concern
                pass
            _die_with_parent()
            _LIVE.clear()
            try:
                payload = (True, fn(*args, **kwargs))
            except BaseException as exc:  # noqa: BLE001 -- raised again in the parent
                payload = (False, (exc, traceback.format_exc()))
            try:
                data = pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL)
            except Exception as exc:  # noqa: BLE001 -- e.g. an exception that does not pickle
                data = pickle.dumps((False, (RuntimeError(f"worker result does not pickle: {exc}"),
                                             traceback.format_exc())))
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
        except BaseException:  # noqa: BLE001 -- the parent sees a short read
            code = 1
        finally:
            try:
                sys.stdout.flush()
                sys.stderr.flush()
            except Exception:  # noqa: BLE001
                pass
            os._exit(code)  # no atexit handlers, no clean-up of the parent's temporaries

    def result(self):
        """Wait for the child and return ``fn``'s value; raises what ``fn`` raised (or :class:`WorkerDied`, a
        RuntimeError, if the child died). An exception here (e.g. KeyboardInterrupt) kills the child first."""
        try:
            chunks = []
            while True:
                chunk = os.read(self._read, 1 << 20)
                if not chunk:
                    break
                chunks.append(chunk)
            try:
                _, status = os.waitpid(self.pid, 0)
            except ChildProcessError:  # reaped by kill_live_workers (an interrupt is ending this process)
                status = None
        except BaseException:
            self.kill()
            raise
        finally:
            self._close()
        with _LOCK:
            _LIVE.pop(self.pid, None)
        data = b"".join(chunks)
        if not data:
            died = status is not None and os.WIFSIGNALED(status)
            raise WorkerDied(f"worker process {self.pid} ended without a result (wait status {status})",
                             signal=os.WTERMSIG(status) if died else None,
                             exit_status=os.WEXITSTATUS(status) if status is not None and not died else None)
        ok, value = pickle.loads(data)
        if ok:
            return value
        exc, text = value
        if isinstance(exc, BaseException):
            raise exc from RuntimeError(f"in worker process {self.pid}:\n{text}")
        raise RuntimeError(text)

    def _close(self) -> None:
        if not self._done:
            self._done = True
            try:
                os.close(self._read)
            except OSError:
                pass

    def kill(self) -> None:
        """SIGKILL the child (if it still runs) and reap it; never raises."""
        with _LOCK:
            if _LIVE.pop(self.pid, None) is None:
                return
        try:
            os.kill(self.pid, signal.SIGKILL)
        except OSError:
            pass
        try:
            os.waitpid(self.pid, 0)
        except OSError:
            pass
        self._close()


def kill_live_workers() -> None:
    """Kill and reap every child started here that has not been collected (the interrupt handler's step)."""
    with _LOCK:
        workers = list(_LIVE.values())
    for w in workers:
        w.kill()


def run_both(first: Callable, second: Callable, *, parallel: bool):
    """``(first(), second())``: ``first`` in a forked worker while this process runs ``second`` when
    ``parallel``, else one after the other (``second`` first, as the parallel run finishes it first)."""
    if not parallel:
        b = second()
        return first(), b
    worker = Worker(first)
    try:
        b = second()
    except BaseException:
        worker.kill()
        raise
    return worker.result(), b
