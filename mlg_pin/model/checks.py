"""Checks of what a caller hands the models, at their public entry points.

Each one refuses a bad argument with one ``InputError`` line that names it (``"assemble:
theta_ov = nan is not a finite number"``), before any work: a NaN angle would otherwise surface
as numpy's "cannot convert float NaN to integer" from deep inside the assembly walk, a short
parameter vector as a broadcast error or an IndexError.  They are cheap (a dot product decides
that a float vector is finite), but the equations themselves (``residual``, ``jacobian``: the
Newton iterations of the continuation) only check lengths: they run thousands of times on
vectors their own solvers made.
"""
from __future__ import annotations

import math
import numbers

import numpy as np

from ..errors import InputError, ParameterError


def number(value, what: str) -> float:
    """``value`` as a finite float."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} = {str(value)[:40]!r} is not a number") from None
    if not math.isfinite(v):
        raise InputError(f"{what} = {v} is not a finite number")
    return v


def optional_number(value, what: str) -> float | None:
    return None if value is None else number(value, what)


def positive(value, what: str) -> float:
    """``value`` as a finite float > 0 (a tolerance)."""
    v = number(value, what)
    if not v > 0.0:
        raise InputError(f"{what} = {v:g} must be > 0")
    return v


def count(value, what: str, minimum: int = 1) -> int:
    """``value`` as an int >= ``minimum`` (an iteration or grid count)."""
    if type(value) is not int and (isinstance(value, bool) or not isinstance(value, numbers.Integral)):
        raise InputError(f"{what} = {str(value)[:40]!r} is not an integer")
    if value < minimum:
        raise InputError(f"{what} = {value} must be at least {minimum}")
    return int(value)


def vector(value, n: int, what: str, at_least: bool = False) -> np.ndarray:
    """``value`` as a finite float vector of length ``n`` (with ``at_least``, of length >= n: its
    first n entries, e.g. a configuration taken from a state), a new array."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what} is not a vector of numbers") from None
    if a.ndim != 1 or (a.size < n if at_least else a.size != n):
        raise InputError(f"{what} has shape {a.shape}, expected ({n}{' or more' if at_least else ''},)")
    a = a[:n]
    # x @ x is finite iff every entry is (or it overflowed: then look entry by entry)
    if not math.isfinite(a @ a) and not np.all(np.isfinite(a)):
        i = int(np.flatnonzero(~np.isfinite(a))[0])
        raise InputError(f"{what}[{i}] = {a[i]} is not finite")
    return a


def state(model, x, what: str) -> np.ndarray:
    """A state (``model.nx``)."""
    return vector(x, model.nx, what)


def configuration(model, q, what: str) -> np.ndarray:
    """A configuration: the first ``model.nq`` entries of a configuration or a state."""
    return vector(q, model.nq, what, at_least=True)


def seed(model, s, what: str) -> np.ndarray | None:
    return None if s is None else configuration(model, s, what)


def parameters(model, p, what: str) -> np.ndarray:
    """A parameter vector (``model.param_names`` order), finite, as a new array: a
    ``ParameterError`` naming the parameter otherwise.  Its minima are not enforced here
    (``check_parameters`` does, where a user sets values)."""
    names = model.param_names
    try:
        a = np.array(p, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{what} is not a vector of numbers") from None
    if a.shape != (len(names),):
        raise ParameterError(f"{what} has shape {a.shape}, expected ({len(names)},): {', '.join(names)}")
    with np.errstate(over="ignore"):        # a huge finite value overflows the square: not an error
        quick = math.isfinite(a @ a)
    if not quick and not np.all(np.isfinite(a)):
        i = int(np.flatnonzero(~np.isfinite(a))[0])
        raise ParameterError(f"{what}: parameter '{names[i]}' = {a[i]} is not finite")
    return a


def lengths(model, x, p, what: str) -> None:
    """The hot path's check (``residual``, ``jacobian``): the lengths of x and p only, so that a
    short vector is named instead of broadcast (a 1-vector p would fill every parameter)."""
    try:
        nx, np_ = len(x), len(p)
    except TypeError:
        raise InputError(f"{what}: x and p must be vectors") from None
    if nx != model.nx:
        raise InputError(f"{what}: x has length {nx}, expected {model.nx}")
    if np_ != len(model.param_names):
        raise InputError(f"{what}: p has length {np_}, expected {len(model.param_names)} "
                         f"({', '.join(model.param_names)})")


def not_finite(x, p, names) -> str:
    """Which input made the equations non-finite (for the message after the fact), or ''."""
    x, p = np.asarray(x), np.asarray(p)
    with np.errstate(invalid="ignore"):
        bad_x = np.flatnonzero(~np.isfinite(x)) if x.dtype.kind in "fc" else []
        bad_p = np.flatnonzero(~np.isfinite(p)) if p.dtype.kind in "fc" else []
    if len(bad_x):
        return f"x[{int(bad_x[0])}] = {x[bad_x[0]]}"
    if len(bad_p):
        return f"p[{int(bad_p[0])}] ('{names[int(bad_p[0])]}') = {p[bad_p[0]]}"
    return ""
