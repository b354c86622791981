"""Ctrl-C during a study (``mlg tolerance``, ``mlg map``) ends it within 2 s, in one line.

``running_study`` is the study driver's context: its SIGINT handling (``mlg_pin.interrupts``:
recorded, refused at every write, a watchdog armed) and its output folder.  Where the
KeyboardInterrupt lands is chance: inside a Dask object's ``__del__`` Python prints it as an
"Exception ignored" traceback and carries on, and the study went on to write its figures.  The
folder then refuses every write and the commit, and ``GRACE`` s after the Ctrl-C the watchdog
kills the cluster's processes, removes the run's staging and exits 130, so the folder holds the
previous outputs and nothing else (a staging a SIGKILL leaves behind is removed by the next run
of the folder).

Once the driver's ``finally`` blocks have run (cluster killed, staging removed, lock released)
nothing is left to do, and the exit handlers and the interpreter's teardown of a Dask cluster's
objects took 1-12 s more (multiprocessing joins the nannies' queues): ``interrupts.end`` says the
one line and exits 130 at once.  (The resource tracker, a process of its own, still unlinks the
semaphores of those queues.)
"""
from __future__ import annotations

import contextlib

from .. import interrupts
from .executor import kill_children


@contextlib.contextmanager
def running_study(output, producer: str):
    """The context of a study's work (the module docstring) with ``output`` (a
    ``files.OutputDir``, entered here).  Left normally, the staging is committed as ``producer``
    (unless a Ctrl-C came on the way, swallowed or not); left by Ctrl-C, once the folder's and
    the cluster's cleanup has run, the process ends at once."""
    try:
        # the watchdog's cleanups run last-registered first: the workers killed, then the staging
        with interrupts.watching(), output, interrupts.on_interrupt(kill_children):
            yield output
            output.commit(producer)
    except KeyboardInterrupt:             # the finally blocks have run: nothing is left to do
        interrupts.end(130)
