"""The ``mlg`` console script: Ctrl-C is quiet from the first instant.

Importing the command line takes about a second (Pinocchio, scipy, matplotlib).  A Ctrl-C in
that second would print a KeyboardInterrupt traceback from deep inside an import; here a handler
that says one line and exits 130 is installed first, with nothing but the standard library
loaded, and the command line replaces it with its own handling once it runs.
"""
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


def main() -> int:
    quiet_interrupts()
    from .cli import main as cli_main
    hand_over()
    return cli_main()


if __name__ == "__main__":
    sys.exit(main())
