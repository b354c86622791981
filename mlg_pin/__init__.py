"""mlg-pin: quasi-static bifurcation analysis of closed-loop mechanisms on Pinocchio.

First of all the main landing gear of Yin et al. (J. Aircraft 2017): its down-lock, held by two
lock links that a spring pulls over centre, released by an unlock actuator.

    >>> import mlg_pin
    >>> gear = mlg_pin.Gear.load()                 # the bundled URDF
    >>> q = gear.assemble(theta_ov=-0.2)           # close the loops (rad)

Layout: ``model`` (the URDF, the two models, the statics), ``analysis`` (branches, unlock cases,
folds and cusps, the cycle, spring studies, dynamics), ``design`` (optimization), ``report``
(outputs of ``mlg analyze`` / ``mlg optimize``), ``viewer`` (meshcat), ``cli`` (the ``mlg`` command),
``paper`` (the paper's numbers), ``units``.
"""
from importlib import metadata as _metadata

from .errors import AssemblyError, ConvergenceError, GearError, GearFileError, NoEquilibriumError, ParameterError
from .model import Gear, PaperModel, bundled_file, bundled_urdf, load_description

try:
    # one version, the installed distribution's (pyproject.toml's), never a second copy here
    __version__ = _metadata.version("mlg-pin")
except _metadata.PackageNotFoundError:  # imported from a source tree that was never installed
    __version__ = "0+unknown"

__all__ = ["__version__", "Gear", "PaperModel", "bundled_file", "bundled_urdf", "load_description", "GearError",
           "GearFileError", "ParameterError", "AssemblyError", "ConvergenceError", "NoEquilibriumError"]
