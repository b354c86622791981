"""Errors that reach the user as one clear line.

One hierarchy: every error mlg-pin raises on purpose is a ``GearError``; the ``mlg`` command
catches it (and continuation's ``ContinuationError``) in one place and prints one line.  A failed
solve inside mlg-pin is a ``ConvergenceError``, which is also continuation's, so a caller can catch
either package's convergence failures with one ``except continuation.ConvergenceError``.
"""
import continuation


class GearError(ValueError):
    """Base class: a problem with the gear, its file or its inputs, stated in one line."""


class GearFileError(GearError):
    """The URDF (or one of its mlg extension elements) is malformed or inconsistent."""


class ParameterError(GearError):
    """An unknown parameter name, or a value the model cannot accept (negative stiffness, ...)."""


class AssemblyError(GearError):
    """The loop closures cannot be satisfied: the geometry does not close at the requested state."""


class ConvergenceError(GearError, continuation.ConvergenceError):
    """A Newton solve did not converge; the message says which and how far it got."""


class NoEquilibriumError(GearError):
    """A search found no equilibrium of the kind asked for (e.g. no stable lock: the spring does
    not lock this gear)."""
