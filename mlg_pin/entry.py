"""The ``mlg`` console script: Ctrl-C is quiet from the first instant.

Importing the command line takes about a second (Pinocchio, scipy, matplotlib).  A Ctrl-C in
that second would print a KeyboardInterrupt traceback from deep inside an import; here a handler
that says one line and exits 130 is installed first, with nothing but the standard library
loaded (``mlg_pin.interrupts``), the command's own handling replaces it once the imports are
done, and ``finished`` covers the interpreter's teardown after the command returned.
``python -m mlg_pin.cli`` does the same with the same helpers: one program.
"""
import sys

from .interrupts import finished, hand_over, quiet_interrupts


def main() -> int:
    quiet_interrupts()
    from .cli import main as cli_main
    hand_over()
    return finished(cli_main())


if __name__ == "__main__":
    sys.exit(main())
