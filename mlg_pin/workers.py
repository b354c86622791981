"""Worker processes that die with their parent and stop at once when the run is interrupted.

``run_jobs`` forks one process per job (the model is built once in the parent's imports and
shared copy-on-write) and talks to each through its own pipe: progress ticks, then the result or
the error.  No ``multiprocessing.Manager`` (an extra server process that outlived a killed run)
and no ``ProcessPoolExecutor`` (whose shutdown waits for the running jobs: an interrupt took
30 s).  A worker

* asks the kernel to SIGKILL it when its parent dies (``prctl(PR_SET_PDEATHSIG)``, Linux), and
  watches its parent's pid as a fallback (other systems, or a parent dead before the prctl);
* ignores SIGINT (the parent, which gets Ctrl-C too, ends it) and dies on SIGTERM.

On any exit of the parent's wait (an error of one job, KeyboardInterrupt, SystemExit from a
SIGTERM handler) the remaining workers are terminated, then killed if they linger.
"""
from __future__ import annotations

import os
import signal
import sys
import threading
import time
import traceback

PR_SET_PDEATHSIG = 1


class RemoteTraceback(Exception):
    """The traceback of an error in a worker, attached as the ``__cause__`` of the re-raised error."""

    def __str__(self):
        return self.args[0] if self.args else ""


def _die_with_parent(parent: int) -> None:
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:              # the parent died before the prctl took effect
        os._exit(1)

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)
    threading.Thread(target=watch, name="mlg-parent-watch", daemon=True).start()


def _worker(conn, parent: int, close_fds, fn, args) -> None:
    _die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if hasattr(signal, "SIGHUP"):
        signal.signal(signal.SIGHUP, signal.SIG_DFL)
    for fd in close_fds:                    # e.g. the output lock: only the parent may hold it
        try:
            os.close(fd)
        except OSError:
            pass
    try:
        msg = ("result", fn(*args, tick=lambda step: conn.send(("tick", step))))
    except BaseException as exc:            # noqa: BLE001 - everything goes back to the parent
        msg = ("error", exc, traceback.format_exc())
    try:
        conn.send(msg)
    except Exception:                       # an unpicklable result or error
        conn.send(("error", RuntimeError(f"{msg[0]} of the worker could not be sent back: {msg[1]!r}"),
                   msg[2] if len(msg) > 2 else ""))
    conn.close()


def run_jobs(jobs: dict, on_tick=None, close_fds=()) -> dict:
    """Run ``fn(*args, tick=...)`` for each ``name: (fn, args)`` of ``jobs`` in its own forked
    process; ``tick(step)`` there calls ``on_tick(name, step)`` here.  Returns ``{name: result}``;
    the first error of a job is raised here (its traceback as the cause) and ends the others."""
    import multiprocessing as mp
    from multiprocessing.connection import wait

    ctx = mp.get_context("fork")
    procs = {}
    try:
        for name, (fn, args) in jobs.items():
            r, w = ctx.Pipe(duplex=False)
            p = ctx.Process(target=_worker, args=(w, os.getpid(), tuple(close_fds), fn, args),
                            name=f"mlg-{name}", daemon=True)
            procs[name] = (p, r)
            p.start()
            w.close()                       # only the worker writes: its death is EOF here
        pending = {r: name for name, (p, r) in procs.items()}
        results = {}
        while pending:
            for r in wait(list(pending)):
                name = pending[r]
                try:
                    msg = r.recv()
                except EOFError:
                    p = procs[name][0]
                    p.join(1.0)
                    raise RuntimeError(f"the {name} worker ended without a result "
                                       f"(exit code {p.exitcode})") from None
                except Exception as exc:    # an error whose class cannot be rebuilt here
                    raise RuntimeError(f"the {name} worker's message could not be read: {exc!r}") from None
                if msg[0] == "tick":
                    if on_tick is not None:
                        on_tick(name, msg[1])
                elif msg[0] == "result":
                    results[name] = msg[1]
                    del pending[r]
                else:
                    raise msg[1] from RemoteTraceback(msg[2])
        for p, _ in procs.values():
            p.join()
        return results
    finally:
        for p, _ in procs.values():
            if p.pid is not None and p.exitcode is None:
                p.terminate()
        for p, r in procs.values():
            if p.pid is not None:
                p.join(1.0)
                if p.exitcode is None:
                    p.kill()
                    p.join(1.0)
            r.close()
