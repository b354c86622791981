"""Signals of the ``mlg`` command: Ctrl-C quiet from the first instant, then the work's own handling.

Standard library only: ``mlg_pin.entry`` (the console script) and ``python -m mlg_pin.cli``
install ``quiet_interrupts`` before Pinocchio, scipy and matplotlib load (about a second, in which
a Ctrl-C would otherwise print a KeyboardInterrupt traceback from deep inside an import), and
``hand_over`` gives Ctrl-C back to Python once the imports are done.  ``stop_signals`` is what a
command that serves or writes runs inside.
"""
import contextlib
import os
import signal
import sys


def _interrupted(signum, frame):
    # Nothing to clean up yet (no output, no child process): say it and leave at once.
    try:
        sys.stderr.write("mlg: interrupted\n")
        sys.stderr.flush()
    finally:
        os._exit(130)


def quiet_interrupts() -> None:
    """Until the command line's own handling takes over, Ctrl-C ends the process in one line.
    A SIGINT inherited as ignored (``mlg ... &``) stays ignored here."""
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _interrupted)


def hand_over() -> None:
    """The command runs with Python's usual KeyboardInterrupt (``cli.main`` turns it into one
    line after the work's own cleanup): restore it once the imports are done."""
    if signal.getsignal(signal.SIGINT) is _interrupted:
        signal.signal(signal.SIGINT, signal.default_int_handler)


@contextlib.contextmanager
def stop_signals():
    """Ctrl-C works even if SIGINT was inherited as ignored (``cmd &``), and SIGTERM/SIGHUP
    unwind the stack (so ``finally`` blocks kill servers and workers, remove staging) instead of
    killing the process on the spot."""
    def terminate(signum, frame):
        raise SystemExit(128 + signum)
    wanted = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: terminate}
    if hasattr(signal, "SIGHUP"):
        wanted[signal.SIGHUP] = terminate
    old = {}
    try:
        for sig, handler in wanted.items():
            old[sig] = signal.signal(sig, handler)
    except ValueError:                      # not the main thread: leave the handlers alone
        pass
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
