"""The sweep's local process pool: workers that exit when the sweep process dies, and stopping them.

Without care an orphaned worker of a ``ProcessPoolExecutor`` waits on its task queue forever
(its siblings keep the pool's pipes open), and a graceful shutdown after an interrupt was seen
to hang: :func:`local_pool` gives every worker an initializer that makes it exit with the sweep
process (:func:`exit_with_parent`), and :func:`stop_workers` terminates the workers of an
interrupted sweep.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor

__all__ = ["exit_with_parent", "local_pool", "stop_workers"]


def _set_parent_death_signal() -> None:
    """Linux: the kernel sends SIGKILL to this process when the thread that forked it dies."""
    if not sys.platform.startswith("linux"):  # pragma: no cover - other systems rely on the watchdog
        return
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):  # pragma: no cover - no prctl in this libc
        pass


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - the pid now belongs to another user's process
        return True
    return True


def _watch_parent(parent: int, creator: int, period: float) -> None:
    while os.getppid() == parent and _running(creator):
        time.sleep(period)
    os._exit(1)  # pragma: no cover - runs in an orphaned worker, which then is gone


def exit_with_parent(creator: int, period: float = 0.5) -> None:
    """Initializer of the local pool's workers: exit when the sweep process ``creator`` dies, even by SIGKILL.

    Without it an orphaned worker waits on the task queue forever (its siblings keep the
    pool's pipes open). Two mechanisms: on Linux ``prctl(PR_SET_PDEATHSIG)``, which fires
    when the thread that forked the worker ends (the pool forks from the thread calling
    :func:`~symplatoon.simulation.sweep.run_sweep`, which outlives the pool); and on any
    POSIX system a daemon thread that polls whether the parent changed or ``creator`` is
    gone. The second matters with
    the ``forkserver`` start method (Python 3.14's default): there the parent is the fork
    server, which outlives the sweep while any of its children holds its liveness pipe.
    """
    _set_parent_death_signal()
    if not _running(creator):
        os._exit(1)  # pragma: no cover - the sweep died while this worker started
    threading.Thread(target=_watch_parent, args=(os.getppid(), creator, period), name="symplatoon-parent-watch",
                     daemon=True).start()


def local_pool(workers: int | None) -> ProcessPoolExecutor:
    """A process pool (of the default start method) whose workers exit when this process dies."""
    return ProcessPoolExecutor(max_workers=workers or os.cpu_count(), initializer=exit_with_parent,
                               initargs=(os.getpid(),))


def stop_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate the worker processes of ``pool``.

    A graceful ``shutdown`` after a KeyboardInterrupt in the main process was seen to hang on
    Python 3.11 (workers waiting on the call queue for a sentinel that never arrived, the
    main process joining them at exit), so an interrupted sweep terminates its own workers.
    ``terminate_workers`` exists from Python 3.14; before, the pool's process table.
    """
    terminate = getattr(pool, "terminate_workers", None)
    if terminate is not None:  # pragma: no cover - Python >= 3.14
        terminate()
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(timeout=10)
