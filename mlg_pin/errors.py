"""Errors that reach the user as one clear line."""


class GearError(ValueError):
    """Base class: a problem with the gear, its file or its inputs, stated in one line."""


class GearFileError(GearError):
    """The URDF (or one of its mlg extension elements) is malformed or inconsistent."""


class ParameterError(GearError):
    """An unknown parameter name, or a value the model cannot accept (negative stiffness, ...)."""


class AssemblyError(GearError):
    """The loop closures cannot be satisfied: the geometry does not close at the requested state."""


class ConvergenceError(GearError):
    """A Newton solve did not converge; the message says which and how far it got."""
