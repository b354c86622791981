"""The gear a command runs on: loaded once, from what the command line names.

``GearSource`` is the command line's ``--urdf``, ``--arg`` and ``--set`` as a typed value;
``load_gear`` turns it into the gear and its parameter vector (SI), the one way every driver
loads its gear.  The ``--set`` values stay as written until the gear is read: a bare number is in
the unit the file declares for that parameter, which only the file knows.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import units
from ..errors import ParameterError


@dataclass(frozen=True)
class GearSource:
    """Which gear, and at which parameters.

    urdf: a URDF or its xacro source (``.xacro``); None = the bundled gear.
    xacro_args: the source's args as written (``{"l4": "328.4mm"}``); checked by the xacro reader.
    overrides: ``--set`` items as written, ``("k=6kN/m", "stop_angle=-8")``."""
    urdf: str | None = None
    xacro_args: dict[str, str] = field(default_factory=dict)
    overrides: tuple[str, ...] = ()


@dataclass
class LoadedGear:
    """The gear of a ``GearSource``, its parameter vector (SI) and the values as read, in their
    units, one per line (what ``mlg check`` and ``mlg info`` echo first; "" if none was given)."""
    gear: object
    p: np.ndarray
    values_read: str


def parse_overrides(items, gear) -> dict[str, float]:
    """``["name=value", ...]`` -> ``{name: SI value}`` for ``gear.parameter_vector(**d)``.

    A bare number is in the unit the file declares for the parameter (``stop_angle=-8`` is -8 deg
    where the file writes it in degrees), or a number with a unit of ``mlg_pin.units`` of its
    dimension (``units.parse_in_unit``).  Raises ``ParameterError`` with one line naming the problem."""
    out: dict[str, float] = {}
    for item in items or ():
        if "=" not in item:
            raise ParameterError(f"--set expects NAME=VALUE, got '{item}'")
        name, _, text = item.partition("=")
        name = name.strip()
        if not name:
            raise ParameterError(f"--set '{item}': missing parameter name")
        gear.param_index(name)                           # unknown name -> one clear line
        if name in out:
            raise ParameterError(f"parameter '{name}' is set twice")
        if not text.strip():
            raise ParameterError(f"--set {name}=: missing value")
        unit = gear.description.parameters[name].unit
        si = units.UNITS[unit][1]
        try:
            written = units.split_number(text)[1]
            if written and units.si_unit(written) != si:
                raise ParameterError(f"--set {name}={text}: '{name}' is in {si}, not {units.si_unit(written)}")
            out[name] = units.parse_in_unit(text, unit)
        except units.UnitError as exc:
            raise ParameterError(f"--set {name}={text}: {exc} (a bare number is in {unit}, the file's unit; "
                                 f"or add a unit: {units.WRITTEN})") from None
    return out


def load_gear(source: GearSource) -> LoadedGear:
    """The gear of ``source`` with its ``--set`` values applied; each value given is echoed in its
    unit.  A ``--set`` of a geometric parameter that is an arg of the gear's xacro source builds
    the gear from that source (the gear ``--arg`` builds), so the two ways of writing the same
    edit give the same gear."""
    from ..model import Gear
    from ..model.xacro_source import overrides_as_args
    gear = Gear.load(source.urdf, xacro_args=source.xacro_args or None)
    over = parse_overrides(source.overrides, gear)
    routed = overrides_as_args(gear.description, over)
    if routed is not None:
        path, xargs, rest = routed
        gear = Gear.load(path, xacro_args=xargs)
        over = {n: v for n, v in over.items() if n in rest}
        echo = parse_overrides(source.overrides, gear)
    else:
        echo = over
    p = gear.parameter_vector(**over)
    return LoadedGear(gear, p, units.echo_values(gear, echo, bool(source.xacro_args)))
