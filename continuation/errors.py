"""The package's exceptions: one base, so an application catches ``ContinuationError`` once.

* `InputError` - bad input (unknown parameter, wrong shape, non-finite start, a
  damaged branch file).  It is also a ``ValueError``, which is what it was
  before the hierarchy existed, so ``except ValueError`` keeps working.
* `ConvergenceError` - a Newton solve that had to succeed did not (the start
  of a continuation, ``raise_if_failed()`` of a direct solver).  Also a
  ``RuntimeError``, as before.

An application may subclass these (e.g. its own ConvergenceError deriving from
``continuation.ConvergenceError``) so one ``except`` covers both packages.
"""
from __future__ import annotations

__all__ = ["ContinuationError", "InputError", "ConvergenceError"]


class ContinuationError(Exception):
    """Base of every exception raised on purpose by `continuation`."""


class InputError(ContinuationError, ValueError):
    """Invalid input: the message says which argument and why."""


class ConvergenceError(ContinuationError, RuntimeError):
    """A Newton solve that must converge did not (the message says where and why)."""
