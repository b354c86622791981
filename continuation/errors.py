"""The package's exceptions: one base, so an application catches ``ContinuationError`` once.

* `InputError` - bad input (unknown parameter, wrong shape, non-finite start, a
  damaged branch file).  It is also a ``ValueError``, which is what it was
  before the hierarchy existed, so ``except ValueError`` keeps working.
* `BranchFileError` - an `InputError` for a branch file pair (``Branch.load``/
  ``save``) that is unreadable, damaged, inconsistent or of an unknown format;
  one line ``"<path>: <problem>"``, the path also in ``.path``.
* `DomainError` - raised by a problem's residual or Jacobian at a point outside
  the model's domain (a length below zero, say).  The stepper and the Newton
  solvers treat it like a non-finite residual: the step is rejected and shrunk,
  so a branch that runs into the edge of the domain ends there with a stop
  status instead of an exception.  Also a ``ValueError``.
* `ConvergenceError` - a Newton solve that had to succeed did not (the start
  of a continuation, ``raise_if_failed()`` of a direct solver).  Also a
  ``RuntimeError``, as before.

An application may subclass these (e.g. its own ConvergenceError deriving from
``continuation.ConvergenceError``) so one ``except`` covers both packages.
"""
from __future__ import annotations

import os

__all__ = ["ContinuationError", "InputError", "ConvergenceError", "BranchFileError", "DomainError"]


class ContinuationError(Exception):
    """Base of every exception raised on purpose by `continuation`."""


class InputError(ContinuationError, ValueError):
    """Invalid input: the message says which argument and why."""


class BranchFileError(InputError):
    """A branch file that cannot be used: ``str(e) == f"{e.path}: {e.problem}"``, one line."""

    def __init__(self, path, problem: str):
        self.path = os.fspath(path)
        # one line whatever the cause's text (numpy/zipfile messages may span lines)
        self.problem = " ".join(str(problem).split())
        super().__init__(f"{self.path}: {self.problem}")

    def __reduce__(self):               # picklable although __init__ takes two arguments
        return (type(self), (self.path, self.problem))


class DomainError(ContinuationError, ValueError):
    """The point asked about lies outside the problem's domain (raised by the problem's callbacks)."""


class ConvergenceError(ContinuationError, RuntimeError):
    """A Newton solve that must converge did not (the message says where and why)."""
