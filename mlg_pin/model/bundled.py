"""The gears shipped inside the package, found from any folder.

They live in ``mlg_pin/data/`` (``urdf/`` of a clone is a symlink to it) and are found through
``importlib.resources``, so a wheel, an sdist and an editable install all name the same file.
This module is at the bottom of ``mlg_pin.model``: the description reader, the xacro expander and
both models ask it where the bundled gear is, and it imports none of them.
"""
from __future__ import annotations

import os
from importlib import resources

from ..errors import GearFileError

#: the gears shipped inside the package (mlg_pin/data/; ``urdf/`` of a clone is a symlink to it)
BUNDLED_FILES = ("mlg.urdf", "mlg.urdf.xacro", "nlg.urdf", "nlg.urdf.xacro", "planar_overcentre.urdf")


def bundled_file(name: str = "mlg.urdf") -> str:
    """Path of one of the gears shipped with the package (``BUNDLED_FILES``), from any folder.

    Found through ``importlib.resources``, so it is the same file for a wheel, an sdist and an
    editable install: the package's own ``data/`` folder, never a path relative to the caller.
    An unknown name is a ``GearFileError`` naming the files the package ships."""
    if name not in BUNDLED_FILES:
        raise GearFileError(f"no bundled file {name!r} (the package ships {', '.join(BUNDLED_FILES)})")
    return os.fspath(resources.files("mlg_pin") / "data" / name)


def bundled_urdf() -> str:
    """Path of the bundled gear, ``mlg_pin/data/mlg.urdf`` (``urdf/mlg.urdf`` of a clone)."""
    return bundled_file("mlg.urdf")


def is_bundled(path: str | os.PathLike, name: str = "mlg.urdf") -> bool:
    """Whether ``path`` is the bundled file ``name``, by whatever route (``urdf/mlg.urdf`` of a
    clone is a symlink to the package's copy); False for a name the package does not ship."""
    if name not in BUNDLED_FILES:
        return False
    try:
        return os.path.samefile(path, bundled_file(name))
    except (OSError, TypeError, ValueError):      # no such file; not a path; a NUL in the path
        return False
