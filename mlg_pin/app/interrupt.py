"""Ctrl-C during a study (``mlg tolerance``, ``mlg map``) ends it within 2 s, in one line.

``running_study`` is the study driver's context (``StudyInterrupt`` and the output folder):
inside it the first SIGINT raises KeyboardInterrupt as usual (the ``finally`` blocks kill the
cluster and remove the staging), but where it lands is chance: inside a Dask object's ``__del__``
Python prints it as an "Exception ignored" traceback and carries on, and the study went on to
write its outputs.  So the handler also records it (``check`` refuses the commit afterwards),
keeps such tracebacks off the terminal, and arms a watchdog: if the process is still alive
``GRACE`` s later (the interrupt was swallowed and the study went on writing its figures, or the
teardown hangs), it kills its children, removes the run's staging folder and exits 130, so the
folder holds the previous outputs and nothing else (a staging a SIGKILL leaves behind is removed
by the next run of the folder).

Once the driver's ``finally`` blocks have run (cluster killed, staging removed, lock released)
nothing is left to do, and the exit handlers and the interpreter's teardown of a Dask cluster's
objects took 1-12 s more (multiprocessing joins the nannies' queues): ``end`` says the one line
and exits 130 at once.  (The resource tracker, a process of its own, still unlinks the semaphores
of those queues.)
"""
from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading

from .executor import kill_children


class StudyInterrupt:
    """The SIGINT handler of a running study (the module docstring)."""
    GRACE = 1.2

    def __init__(self, abandon=None):
        self.hit = False
        self._once = threading.Lock()
        self._hook = self._old = None
        self._abandon = abandon             # the watchdog's cleanup of the output folder

    def end(self, code: int = 130) -> None:
        """Say "mlg: interrupted" and leave the process at once (once, whichever thread asks)."""
        if self._once.acquire(blocking=False):
            print("mlg: interrupted", file=sys.stderr)
            sys.stderr.flush()
            sys.stdout.flush()
            os._exit(code)

    def _watchdog(self) -> None:
        kill_children()
        if self._abandon is not None:
            with contextlib.suppress(Exception):
                self._abandon()
        self.end(130)

    def _handler(self, signum, frame):
        if not self.hit:
            self.hit = True
            t = threading.Timer(self.GRACE, self._watchdog)
            t.daemon = True
            t.start()
        raise KeyboardInterrupt

    def _unraisable(self, u):
        if not (self.hit and isinstance(u.exc_value, KeyboardInterrupt)):
            self._hook(u)

    def check(self) -> None:
        """Before the commit: a Ctrl-C that something swallowed still stops the study."""
        if self.hit:
            raise KeyboardInterrupt

    def __enter__(self) -> "StudyInterrupt":
        self._hook = sys.unraisablehook
        sys.unraisablehook = self._unraisable
        try:
            self._old = signal.signal(signal.SIGINT, self._handler)
        except ValueError:                  # not the main thread: no handler of ours
            self._old = None
        return self

    def __exit__(self, *exc) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        sys.unraisablehook = self._hook


@contextlib.contextmanager
def running_study(output, producer: str):
    """The context of a study's work: its SIGINT handling (``StudyInterrupt``) and its output
    folder (``files.OutputDir``, entered here).  Left normally, the staging is committed as
    ``producer`` (unless a Ctrl-C was swallowed on the way); left by Ctrl-C, once the folder's and
    the cluster's cleanup has run, the process ends at once (the module docstring)."""
    guard = StudyInterrupt(abandon=output.abandon)
    try:
        with guard, output:
            yield output
            guard.check()
            output.commit(producer)
    except KeyboardInterrupt:             # the finally blocks have run: nothing is left to do
        guard.end(130)
