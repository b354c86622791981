"""Errors that reach the user as one clear line.

One hierarchy: every error mlg-pin raises on purpose is an ``MlgError``; the ``mlg`` command
catches it (and continuation's ``ContinuationError``, the other package's base) in one place and
prints one line with exit code 2.  It is not a ``ValueError``: a ``ValueError`` (or any other
exception) that escapes is a bug, and the command line shows its traceback and exits 1.  A failed
solve inside mlg-pin is a ``ConvergenceError``, which is also continuation's, so a caller can catch
either package's convergence failures with one ``except continuation.ConvergenceError``.
"""
import continuation


class MlgError(Exception):
    """Base class of every error mlg-pin raises on purpose: a user's mistake, stated in one line."""


class CliError(MlgError):
    """A problem with the command line itself (an option's form, a combination of options that
    does not go together), reported as one line."""


class GearError(MlgError):
    """A problem with the gear, its file or its inputs, stated in one line."""


class GearFileError(GearError):
    """The URDF (or one of its mlg extension elements) is malformed or inconsistent."""


class ParameterError(GearError):
    """An unknown parameter name, or a value the model cannot accept (negative stiffness, ...)."""


class ParameterRangeError(ParameterError, continuation.DomainError):
    """A parameter value outside its declared range (a length below zero, ...).  Also
    continuation's ``DomainError``, so a branch that runs into the edge of the range ends there
    (the step is rejected and shrunk) instead of aborting the trace."""


class AssemblyError(GearError):
    """The loop closures cannot be satisfied: the geometry does not close at the requested state."""


class ConvergenceError(GearError, continuation.ConvergenceError):
    """A Newton solve did not converge; the message says which and how far it got."""


class NoEquilibriumError(GearError):
    """A search found no equilibrium of the kind asked for (e.g. no stable lock: the spring does
    not lock this gear)."""


class OutputError(GearError):
    """An output location (``--out``) that cannot take the outputs: a file, a path under a file, a
    system folder, an unwritable folder, or a folder another mlg run is writing to; checked before
    any work."""


class InputError(GearError):
    """An argument of an API call that cannot be computed with: not a finite number, a vector of
    the wrong length, a count below 1 (``max_iter=0``); refused before any work, naming it."""


class PlanarityError(GearFileError):
    """A planar loop (``mlg:redundant_axis_of``) whose geometry is no longer planar: the closure
    component its equations drop exceeds the tolerance at a returned solution.  Not an
    ``AssemblyError``: a search that skips states that do not assemble must not skip this."""


def one_line(exc: BaseException) -> str:
    """An exception's message as one line (its whitespace folded), or its class name if it has
    none: how every error and every recorded failure is shown to the user."""
    return " ".join(str(exc).split()) or type(exc).__name__
