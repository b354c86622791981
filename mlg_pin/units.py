"""The one table of units: what the URDF reader and the command line accept, and what reports show.

Inside mlg-pin everything is SI (m, N, N/m, N*m, rad).  A value written with a unit is converted
once, at the edge (the URDF's ``unit="deg"``, the command line's ``--set stop_angle=-8deg``), with
``to_si``; reports convert back with ``DISPLAY`` (kN, kN*m, deg, mm).

One convention at the edge (``parse_in_unit``): every value a user writes (``--set``, ``--arg``,
bounds, grid axes, xacro args) takes a unit the same way, and a bare number means the unit the
file declares for that quantity (a ``<mlg:parameter unit>``, a xacro ``<xacro:arg_unit>``): an
angle declared in degrees takes degrees.
"""
from __future__ import annotations

import math
import re

from .errors import MlgError

#: unit -> (factor to SI, the SI unit it belongs to)
UNITS = {
    "m": (1.0, "m"), "mm": (1e-3, "m"),
    "N": (1.0, "N"), "kN": (1e3, "N"),
    "N/m": (1.0, "N/m"), "kN/m": (1e3, "N/m"),
    "N*m": (1.0, "N*m"), "Nm": (1.0, "N*m"), "N.m": (1.0, "N*m"),
    "kN*m": (1e3, "N*m"), "kNm": (1e3, "N*m"), "kN.m": (1e3, "N*m"),
    "rad": (1.0, "rad"), "deg": (math.pi / 180.0, "rad"),     # = DEG
    "kg": (1.0, "kg"),
    "m/s^2": (1.0, "m/s^2"),
    "1": (1.0, "1"),
}

#: how reports show a quantity of each SI unit: (unit shown, factor from SI)
DISPLAY = {"N": ("kN", 1e-3), "N*m": ("kN*m", 1e-3), "rad": ("deg", 180.0 / math.pi),
           "m": ("m", 1.0), "N/m": ("kN/m", 1e-3), "1": ("", 1.0), "kg": ("kg", 1.0)}

#: the units a user may write, for messages
WRITTEN = ", ".join(u for u in UNITS if u not in ("1", "Nm", "N.m", "kNm", "kN.m"))

#: one degree in radians
DEG = math.pi / 180.0

# ASCII digits only (float() also reads "١٢"), and a unit starts with a letter: "0_3" or "1,5" is
# not a number followed by a unit "_3"
_NUMBER = re.compile(r"^\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*((?:[A-Za-z]\S*)?)\s*$", re.ASCII)


class UnitError(MlgError):
    """A value or a unit that cannot be read; the message names it."""


def si_unit(unit: str) -> str:
    """The SI unit a written unit belongs to ('deg' -> 'rad', 'kN' -> 'N')."""
    try:
        return UNITS[unit][1]
    except KeyError:
        raise UnitError(f"unknown unit '{unit}' (known: {WRITTEN})") from None


def to_si(value: float, unit: str) -> float:
    """``value`` written in ``unit``, in SI."""
    si_unit(unit)
    return value * UNITS[unit][0]


def from_si(value: float, unit: str) -> float:
    """An SI value expressed in ``unit`` (for display in the unit a file was written in)."""
    si_unit(unit)
    return value / UNITS[unit][0]


def split_number(text: str) -> tuple[float, str]:
    """'6kN/m' -> (6.0, 'kN/m'); plain finite decimal numbers only (no nan/inf)."""
    m = _NUMBER.match(text)
    if m is None:
        raise UnitError(f"'{text.strip()}' is not a number")
    value = float(m.group(1))
    if not math.isfinite(value):                    # e.g. 1e400: beyond double precision
        raise UnitError(f"'{text.strip()}' is out of the floating-point range")
    return value, m.group(2)


def parse_quantity(text: str, expected_si: str) -> float:
    """A number with an optional unit, as SI for a quantity whose SI unit is ``expected_si``.

    A plain number is SI; for an angle a plain number beyond 2 pi is refused (it is almost
    certainly degrees written without the unit)."""
    value, unit = split_number(text)
    if unit:
        if si_unit(unit) != expected_si:
            raise UnitError(f"'{text.strip()}' is in {si_unit(unit)}, not {expected_si}")
        return to_si(value, unit)
    if expected_si == "rad" and abs(value) > 2 * math.pi:
        raise UnitError(f"'{text.strip()}': plain numbers are SI (rad); write {text.strip()}deg for degrees")
    return value


def parse_in_unit(text: str, unit: str) -> float:
    """A value as a user writes one for a quantity the file declares in ``unit`` (``'deg'`` for an
    angle written in degrees, ``'m'``, ``'N/m'``...), as SI: the one convention of the command
    line and of xacro args.  A bare number is in ``unit`` (``side_stay_plane_angle=1`` is 1 deg
    where the file declares degrees); a number with a unit is converted, and must be of the
    same dimension.  ``UnitError`` naming the value otherwise."""
    value, written = split_number(text)
    want = si_unit(unit)
    if written:
        if si_unit(written) != want:
            raise UnitError(f"'{text.strip()}' is in {si_unit(written)}, not {want}")
        return to_si(value, written)
    return to_si(value, unit)


def show_in_unit(value_si: float, unit: str) -> str:
    """An SI value in the unit the file declares, labelled: ``'1 deg'``, ``'6000 N/m'``."""
    v = from_si(value_si, unit)
    return f"{v:.6g}" if unit == "1" else f"{v:.6g} {unit}"


def show_si(value: float, si: str) -> str:
    """A value of SI unit ``si`` as text with its unit, for the command line's output: angles in
    degrees (labelled), every other quantity in SI ('3101.9 N*m'); six significant digits."""
    if si == "rad":
        return f"{math.degrees(value):.6g} deg"
    return f"{value:.6g}" if si in ("1", "") else f"{value:.6g} {si}"


#: the SI unit of the observables a gear's branches carry
OBSERVABLE_UNITS = {"theta_ov": "rad", "theta1": "rad"}


def branch_units(model, branch) -> dict[str, str]:
    """The SI unit of every parameter and observable of a branch traced on ``model`` (a gear's
    ``<mlg:parameter>`` units; theta_ov and theta1 in rad), for ``Branch.units``: a branch file
    says what its numbers are in, whichever command wrote it.  Names the model does not know
    keep the branch's own unit, or none."""
    params = getattr(model, "description", None)
    params = getattr(params, "parameters", {}) or {}
    out = dict(getattr(branch, "units", {}) or {})
    for name in list(branch.param_names) + list(branch.observables):
        if name in out:
            continue
        if name in params:
            out[name] = UNITS[params[name].unit][1]
        elif name in OBSERVABLE_UNITS:
            out[name] = OBSERVABLE_UNITS[name]
    return out


def echo_values(gear, overrides: dict[str, float], xacro_given: bool) -> str:
    """What each --set / --arg value was read as, in the unit a bare number means there
    (``set: side_stay_plane_angle = 1 deg``; ``xacro args: l4 = 0.3284 m``), for the commands
    that echo it (``mlg check``); '' if none was given.  The xacro args' declared units are the
    gear description's to read (``GearDescription.xacro_args_text``): this table sits below the
    model and imports none of it."""
    lines = []
    parts = [f"{n} = {show_in_unit(v, gear.description.parameters[n].unit)}" for n, v in overrides.items()]
    if parts:
        lines.append("set: " + ", ".join(parts))
    line = gear.description.xacro_args_text() if xacro_given else ""
    if line:
        lines.append("xacro args: " + line)
    return "\n".join(lines)


# The one convention of the JSON outputs (summary.json, optimization.json, tolerance.json,
# map.json): a number's key ends with its unit, angles are in degrees, every other quantity is SI.
# Degrees because an engineer reads the file; SI elsewhere so that no factor is ever guessed.

def key_suffix(si: str) -> str:
    """The key suffix of a quantity of SI unit ``si`` in the JSON outputs: 'N/m' -> 'N_per_m',
    'N*m' -> 'Nm', 'rad' -> 'deg' (angles are written in degrees), '1' or '' -> ''."""
    if si == "rad":
        return "deg"
    return {"N*m": "Nm", "1": "", "": ""}.get(si, si.replace("/", "_per_").replace("*", ""))


def json_key(name: str, si: str) -> str:
    """``name`` with its unit, as a JSON key: ``json_key('k', 'N/m') == 'k_N_per_m'``,
    ``json_key('stop_angle', 'rad') == 'stop_angle_deg'``, ``json_key('n', '1') == 'n'``."""
    suffix = key_suffix(si)
    return f"{name}_{suffix}" if suffix else name


def json_number(value: float, si: str) -> float:
    """An SI value as the JSON outputs write it: radians as degrees, everything else unchanged."""
    return math.degrees(value) if si == "rad" else value
