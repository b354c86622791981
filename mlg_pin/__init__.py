"""mlg-pin: quasi-static bifurcation analysis of closed-loop mechanisms on Pinocchio.

First of all the main landing gear of Yin et al. (J. Aircraft 2017): its down-lock, held by two
lock links that a spring pulls over centre, released by an unlock actuator.

    >>> import mlg_pin
    >>> gear = mlg_pin.Gear.load()                 # the bundled URDF
    >>> q = gear.assemble(theta_ov=-0.2)           # close the loops (rad)

Layout: ``model`` (the URDF, the two models, the statics), ``analysis`` (branches, unlock cases,
folds and cusps, the cycle, spring studies, dynamics), ``design`` (optimization), ``studies``
(tolerance and map sampling), ``report`` (renderers: JSON, Markdown, figures), ``viewer``
(meshcat), ``app`` (one driver per ``mlg`` command), ``cli`` (the ``mlg`` command's parsing),
``paper`` (the paper's numbers), ``units``, ``errors`` (``MlgError``, the base of every error
raised on purpose).
"""
from importlib import import_module as _import_module


def _version() -> str:
    # one version, the installed distribution's (pyproject.toml's), never a second copy here;
    # read on first use: importlib.metadata takes a tenth of a second to import, in which the
    # console script could not yet take Ctrl-C quietly
    from importlib import metadata
    try:
        return metadata.version("mlg-pin")
    except metadata.PackageNotFoundError:   # imported from a source tree that was never installed
        return "0+unknown"


# The public names (and ``__version__``) are imported on first use (PEP 562): ``import mlg_pin.entry``
# must not pull in Pinocchio and scipy, so that the ``mlg`` command can take Ctrl-C quietly while
# they load.
_PUBLIC = {
    "Gear": ".model", "PaperModel": ".model", "bundled_file": ".model", "bundled_urdf": ".model",
    "load_description": ".model",
    "MlgError": ".errors", "GearError": ".errors", "GearFileError": ".errors", "ParameterError": ".errors",
    "AssemblyError": ".errors", "ConvergenceError": ".errors", "NoEquilibriumError": ".errors",
}

__all__ = ["__version__", *_PUBLIC]


def __getattr__(name):
    if name == "__version__":
        value = _version()
    elif name in _PUBLIC:
        value = getattr(_import_module(_PUBLIC[name], __name__), name)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
