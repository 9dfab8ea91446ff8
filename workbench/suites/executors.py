"""Where the runs execute: behind one small interface, a ``concurrent.futures`` executor.

- :class:`InProcess`: every run in the calling process, one after another (the ``timing``
  suite, so that every stack is timed under the same conditions);
- :class:`LocalProcesses`: a ``ProcessPoolExecutor`` (default: one process per core);
- :class:`DaskCluster`: a Dask distributed cluster at a scheduler address, through
  ``Client.get_executor``, whose futures are ``concurrent.futures`` futures too.

The runner only calls :meth:`Backend.submit`, reads :attr:`Backend.capacity` (how many runs
to keep in flight) and, after a broken local pool, :meth:`Backend.restart`.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

from workbench.errors import ConfigError, RunError


class Backend(ABC):
    """An executor of runs, with the number of runs worth keeping in flight."""

    capacity: int = 1
    description: str = ""

    @abstractmethod
    def submit(self, fn: Callable[[Any], Any], arg: Any) -> cf.Future:
        """Start ``fn(arg)``; its future."""

    def restart(self) -> None:  # noqa: B027 - optional hook
        """Replace a broken executor (a worker process died)."""

    @abstractmethod
    def close(self, cancel: bool = False) -> None:
        """Release the workers; ``cancel`` drops the runs not started yet."""


class InProcess(Backend):
    """Runs each submitted call at once, in this process."""

    capacity = 1
    description = "in-process (one run after another)"

    def submit(self, fn: Callable[[Any], Any], arg: Any) -> cf.Future:
        future: cf.Future = cf.Future()
        try:
            future.set_result(fn(arg))
        except Exception as exc:  # the runner turns it into a failure row
            future.set_exception(exc)
        return future

    def close(self, cancel: bool = False) -> None:
        pass


def _exit_with_parent(parent_pid: int) -> None:
    """Worker initializer: leave when the bench process is gone (e.g. killed with SIGKILL)."""

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="exit-with-parent").start()


class LocalProcesses(Backend):
    """A pool of local worker processes."""

    def __init__(self, workers: int | None = None) -> None:
        count = workers if workers is not None else (os.cpu_count() or 1)
        if count < 1:
            raise ConfigError(f"--workers {count}: expected at least 1")
        self.capacity = count
        self.description = f"{count} local worker process{'es' if count != 1 else ''}"
        self._pool = self._new_pool()

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(
            max_workers=self.capacity, initializer=_exit_with_parent, initargs=(os.getpid(),)
        )

    def submit(self, fn: Callable[[Any], Any], arg: Any) -> cf.Future:
        return self._pool.submit(fn, arg)

    def restart(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = self._new_pool()

    def close(self, cancel: bool = False) -> None:
        self._pool.shutdown(wait=not cancel, cancel_futures=cancel)


class DaskCluster(Backend):
    """A Dask distributed cluster, reached through its scheduler's address."""

    def __init__(self, address: str, timeout: float = 10.0) -> None:
        try:
            from distributed import Client
        except ModuleNotFoundError:
            raise ConfigError(
                "--scheduler needs Dask distributed (pip install 'dask[distributed]')"
            ) from None
        try:
            self._client = Client(address, timeout=timeout)
        except (OSError, TimeoutError) as exc:
            raise RunError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
        workers = self._client.scheduler_info().get("workers", {})
        threads = sum(int(w.get("nthreads", 1)) for w in workers.values())
        self.capacity = max(2 * threads, 1)
        self.description = f"Dask cluster at {address} ({len(workers)} workers, {threads} threads)"
        self._executor = self._client.get_executor(pure=False)

    def submit(self, fn: Callable[[Any], Any], arg: Any) -> cf.Future:
        return self._executor.submit(fn, arg)

    def close(self, cancel: bool = False) -> None:
        self._executor.shutdown(wait=not cancel)
        self._client.close()


def open_backend(workers: int | None, scheduler: str | None, in_process: bool = False) -> Backend:
    """The backend that ``workbench bench`` options ask for."""
    if in_process:
        return InProcess()
    if scheduler:
        return DaskCluster(scheduler)
    return LocalProcesses(workers)
