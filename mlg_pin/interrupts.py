"""Signals of the ``mlg`` command: a Ctrl-C ends it within 2 s, in one line, whatever it is doing.

Standard library only: ``mlg_pin.entry`` (the console script) and ``python -m mlg_pin.cli``
install ``quiet_interrupts`` before Pinocchio, scipy and matplotlib load (about a second, in which
a Ctrl-C would otherwise print a KeyboardInterrupt traceback from deep inside an import);
``hand_over`` then gives the command its SIGINT handler, and ``finished`` covers the interpreter's
teardown after the command returned.  ``stop_signals`` is what a command that serves or writes
runs inside; ``watching`` what a study runs inside.

The command's handler raises KeyboardInterrupt as usual (the ``finally`` blocks end the workers and
remove the staging, ``cli.main`` says the one line), but where a signal lands is chance: inside a
``__del__`` or a weakref callback (Dask's objects, importlib's module locks) Python prints it as an
"Exception ignored" traceback and carries on, and the command went on to write its outputs.  So
the handler also records it: ``check`` (called by every atomic write and commit in
``mlg_pin.files``) refuses to write anything after it, such tracebacks stay off the terminal, and
in the command line's own process a watchdog is armed: if the process is still alive ``GRACE`` s
later (the interrupt was swallowed, or a teardown hangs) it runs the registered cleanups (the
output folders' stagings removed, the study's workers killed: ``on_interrupt``) and exits 130 with
the one line.  Inside someone else's process (the Python API, a notebook) nothing ever calls
``os._exit``: the KeyboardInterrupt is all there is, and the record is cleared when the outermost
``watching`` block is left.
"""
import contextlib
import os
import signal
import sys
import threading

GRACE = 1.2                          # s from the Ctrl-C to the watchdog (the tests allow 2 s in all)
PROG = "mlg"


class _State:
    command_line = False             # this process is the `mlg` command (hand_over ran): the watchdog may end it
    hit = False                      # a Ctrl-C arrived (whatever became of its KeyboardInterrupt)
    watchdog = None                  # its threading.Timer
    cleanups: list = []              # what the watchdog runs before it ends the process
    depth = 0                        # nested ``watching`` blocks
    previous_hook = None             # sys.unraisablehook before ours
    ended = threading.Lock()


_state = _State()


def _interrupted(signum, frame):
    # The imports' second: nothing to clean up yet (no output, no child process), say it and leave.
    try:
        sys.stderr.write(f"{PROG}: interrupted\n")
        sys.stderr.flush()
    finally:
        os._exit(130)


def _on_interrupt(signum, frame):
    """The command's SIGINT handler (the module docstring)."""
    if not _state.hit:
        _state.hit = True
        if _state.command_line:
            _state.watchdog = threading.Timer(GRACE, _watchdog)
            _state.watchdog.daemon = True
            _state.watchdog.start()
    raise KeyboardInterrupt


def _watchdog() -> None:
    # A main thread that swallowed the interrupt may be spinning (an exception caught at every
    # turn of a loop): at the default 5 ms switch interval each of the cleanups' system calls
    # waited that long for the GIL back, and killing a study's children (psutil reads /proc)
    # took 3.3 s.  The process is ending: the watchdog gets the GIL back at once.
    sys.setswitchinterval(1e-5)
    for cleanup in reversed(list(_state.cleanups)):
        with contextlib.suppress(Exception):
            cleanup()
    end(130)


def _unraisable(u) -> None:
    # A KeyboardInterrupt that landed in a __del__ or a callback after a Ctrl-C: recorded
    # already, not news for the user.
    if _state.hit and isinstance(u.exc_value, KeyboardInterrupt):
        return
    (_state.previous_hook or sys.__unraisablehook__)(u)


def _install_hook() -> None:
    if sys.unraisablehook is not _unraisable:
        _state.previous_hook = sys.unraisablehook
        sys.unraisablehook = _unraisable


def interrupted() -> bool:
    """Whether a Ctrl-C arrived (even one whose KeyboardInterrupt something swallowed)."""
    return _state.hit


def check() -> None:
    """Before an output is written or committed: after a Ctrl-C, nothing more is."""
    if _state.hit:
        raise KeyboardInterrupt


def accepted() -> None:
    """The Ctrl-C just caught is the command's documented way to stop (a server's): not an
    interruption of its work, so no watchdog and the command's own exit code."""
    _state.hit = False
    if _state.watchdog is not None:
        _state.watchdog.cancel()
        _state.watchdog = None


def end(code: int = 130) -> None:
    """After a Ctrl-C whose cleanup has run: in the command line's process, say the one line and
    leave at once (the interpreter's teardown of a Dask cluster's objects takes 1-12 s more, and
    nothing is left to do); elsewhere, the KeyboardInterrupt goes on up."""
    if not _state.command_line:
        raise KeyboardInterrupt
    if _state.ended.acquire(blocking=False):       # once, whichever thread asks
        with contextlib.suppress(Exception):
            print(f"{PROG}: interrupted", file=sys.stderr)
            sys.stderr.flush()
            sys.stdout.flush()
        os._exit(code)


def add_cleanup(cleanup) -> None:
    """``cleanup()`` is run by the watchdog, from its thread, if the process outlives a Ctrl-C
    by ``GRACE`` s (it must be safe to call while the main thread still works)."""
    _state.cleanups.append(cleanup)


def remove_cleanup(cleanup) -> None:
    with contextlib.suppress(ValueError):
        _state.cleanups.remove(cleanup)


@contextlib.contextmanager
def on_interrupt(cleanup):
    """``add_cleanup`` for the block."""
    add_cleanup(cleanup)
    try:
        yield
    finally:
        remove_cleanup(cleanup)


def _set_sigint(handler):
    try:
        return signal.signal(signal.SIGINT, handler)
    except ValueError:                      # not the main thread: leave the handlers alone
        return None


@contextlib.contextmanager
def watching():
    """SIGINT handled as the module docstring says, for the block (a study's work)."""
    old = _set_sigint(_on_interrupt)
    hook = sys.unraisablehook
    _install_hook()
    _state.depth += 1
    try:
        yield
    finally:
        _state.depth -= 1
        if old is not None:
            _set_sigint(old)
        sys.unraisablehook = hook
        if _state.depth == 0 and not _state.command_line:
            _state.hit = False              # the API's caller goes on; the record was for this block


def quiet_interrupts() -> None:
    """Until the command line's own handling takes over, Ctrl-C ends the process in one line.
    A SIGINT inherited as ignored (``mlg ... &``) stays ignored here."""
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _interrupted)


def hand_over() -> None:
    """The imports are done: this process is the command line's, and its SIGINT handler the
    command's (the module docstring), unless SIGINT was inherited as ignored."""
    _state.command_line = True
    _install_hook()
    if signal.getsignal(signal.SIGINT) in (_interrupted, signal.default_int_handler):
        signal.signal(signal.SIGINT, _on_interrupt)


def finished(code: int) -> int:
    """The command returned ``code``.  A Ctrl-C it swallowed still makes it an interrupted run
    (it wrote nothing after it: ``check``); a Ctrl-C during the interpreter's teardown that
    follows (its work done and written) ends the process at once with ``code``, quietly, instead
    of killing it by SIGINT without a word."""
    if _state.hit and code != 130:
        end(130)

    def leave(signum, frame):
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(code)
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
        _set_sigint(leave)
    return code


@contextlib.contextmanager
def stop_signals():
    """``watching``, and Ctrl-C works even if SIGINT was inherited as ignored (``cmd &``), and
    SIGTERM/SIGHUP unwind the stack (so ``finally`` blocks kill servers and workers, remove
    staging) instead of killing the process on the spot."""
    def terminate(signum, frame):
        raise SystemExit(128 + signum)
    wanted = {signal.SIGTERM: terminate}
    if hasattr(signal, "SIGHUP"):
        wanted[signal.SIGHUP] = terminate
    old = {}
    try:
        for sig, handler in wanted.items():
            old[sig] = signal.signal(sig, handler)
    except ValueError:                      # not the main thread: leave the handlers alone
        pass
    try:
        with watching():
            yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
