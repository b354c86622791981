"""Solve a nearby gear warm: its lock and its cusp, started from a gear solved already.

A design step of the optimizer, a tolerance or map sample, a point of the deflection study: each
is a gear near one whose lock and cusp are known (the previous or nearest design, the nominal
gear, the neighbouring geometry).  Its own lock and cusp are solved by Newton from, in turn:

1. the first-order prediction: the known state moved along its implicit-function tangent in the
   parameters that changed (the lock: dx/dp = -F_x^{-1} F_p, ``statics.parameter_tangent``; the
   cusp: the tangent of its defining system, which the caller holds), or the known state itself
   where there is no tangent (a geometric parameter not differentiated);
2. the previous solution (e.g. the last sample of a chunk);
3. a cold search: the lock by ``branches.lock``, the cusp by ``cusp.critical_unlock``'s
   fold-locus scan.

A warm answer is kept only if it is the same state as the known one (``same_state``): Newton from
a start can converge to another equilibrium of the piece.  A cold answer is the search's, kept
as it is, unless the caller says the answer must be the known state's (``anchored``: a tolerance
sample is a spread of the nominal's state, not whatever the search finds).

The outcome is a ``NearbySolve``: the state, which start gave it, and where there is no answer a
status code and a message (scipy's ``OptimizeResult`` pattern): control flow reads the code, a
person reads the message.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from ..errors import GearError, one_line
from ..units import DEG
from .branches import lock as find_lock
from .cusp import critical_unlock
from .folds import Cusp

#: a warm answer within this over-centre angle (rad) of the known state's is the same state.
#: Wide enough for the largest move of a state between the gears the callers chain: a step of
#: the design optimizer across the paper's bounds moves the lock up to 29 deg from the nearest
#: design solved before it (measured in ``mlg optimize``; a tolerance sample moves it < 2 deg,
#: the cusp moves < 4 deg in both), narrow enough that a Newton that jumped to another
#: equilibrium of the piece (tens of degrees along it) is caught.
SAME_STATE = 30 * DEG


class Status(enum.IntEnum):
    """How a nearby solve ended (``NearbySolve.status``)."""
    SOLVED = 0
    NO_LOCK = 1         # no stable lock below over-centre: the spring does not lock this gear
    NO_CUSP = 2         # no cusp of the fold locus on the above branch
    OTHER_STATE = 3     # the cold search found a state, but not the known one's (``anchored``)


@dataclass(frozen=True)
class Known:
    """A state solved already that a nearby gear's solve starts from: its state ``x``, its
    over-centre angle (rad, the reference of ``same_state``) and, if known, its parameters ``p``
    and its tangent dx/dp (nx x len(idx)) in the parameters at the indices ``idx``."""
    x: np.ndarray
    angle: float
    p: np.ndarray | None = None
    tangent: np.ndarray | None = None
    idx: np.ndarray | tuple = ()

    def prediction(self, p: np.ndarray) -> np.ndarray:
        """The state at the parameters p to first order: x + dx/dp (p - p_known) in ``idx``; the
        known state itself without a tangent."""
        if self.tangent is None:
            return self.x
        return self.x + self.tangent @ (p[list(self.idx)] - self.p[list(self.idx)])


@dataclass
class NearbySolve:
    """A nearby gear's lock or cusp.  ``status`` (``Status``) 0 with ``x`` (and for a cusp ``cusp``,
    its ``p`` the parameters with the freed loads solved) when solved; else a code and ``message``
    says why.  ``start``: "prediction", "previous" or "cold", the start that gave the answer (or
    the last one tried); ``warm``: the warm Newton solves tried; ``cold``: whether the cold search
    ran."""
    status: Status
    message: str = ""
    x: np.ndarray | None = None
    p: np.ndarray | None = None
    angle: float = math.nan          # rad: theta_ov of x
    cusp: Cusp | None = None
    start: str = ""
    warm: int = 0
    cold: bool = False

    @property
    def success(self) -> bool:
        return self.status == Status.SOLVED


def same_state(angle: float, reference: float | None, tolerance: float | None = SAME_STATE) -> bool:
    """The one "same state" rule: ``angle`` (rad) lies within ``tolerance`` (rad; None: any) of
    the known state's ``reference`` (None: nothing known, any state)."""
    return reference is None or tolerance is None or abs(angle - reference) < tolerance


def nearby_lock(model, p: np.ndarray, theta_s: float, known: Known | None = None,
                previous: np.ndarray | None = None, tolerance: float | None = SAME_STATE,
                tol: float = 1e-11) -> NearbySolve:
    """The lock (stable, below over-centre: theta_ov < -theta_s) of the gear ``model`` at the
    parameters p (zero unlock force and retraction moment), by Newton to ``tol`` from the known
    state's prediction, then from ``previous``, each kept if it is the known state
    (``same_state`` within ``tolerance``), else the search of ``branches.lock``."""
    reference = known.angle if known is not None else None
    starts = [] if known is None else [("prediction" if known.tangent is not None else "known", known.prediction(p))]
    if previous is not None:
        starts.append(("previous", previous))
    for i, (label, x0) in enumerate(starts):
        try:
            x = model.solve_equilibrium(x0, p, tol=tol)
            th = model.overcentre_angle(x)
            if th < -theta_s and model.reduced_stiffness(x, p) > 0 and same_state(th, reference, tolerance):
                return NearbySolve(Status.SOLVED, x=x, p=p, angle=th, start=label, warm=i + 1)
        except (GearError, np.linalg.LinAlgError):
            continue
    try:
        x, _ = find_lock(model, p, theta_s)
        x = model.solve_equilibrium(x, p, tol=tol)
    except (GearError, np.linalg.LinAlgError) as exc:
        return NearbySolve(Status.NO_LOCK, f"the spring no longer locks the gear ({one_line(exc)})",
                           start="cold", warm=len(starts), cold=True)
    return NearbySolve(Status.SOLVED, x=x, p=p, angle=model.overcentre_angle(x), start="cold",
                       warm=len(starts), cold=True)


def _above_cusp(cu: Cusp, theta_s: float, sensitive_to) -> bool:
    """A cusp on the above branch with a positive force (the question asked), with the
    sensitivities the caller needs."""
    return bool(np.isfinite(cu.critical_unlock_force) and cu.critical_unlock_force > 0
                and cu.critical_unlock_angle > theta_s and all(n in cu.sensitivity for n in sensitive_to))


def nearby_cusp(model, p: np.ndarray, theta_s: float, starts=(), reference: float | None = None,
                tolerance: float | None = SAME_STATE, anchored: bool = False, warm_options: dict | None = None,
                sensitive_to=()) -> NearbySolve:
    """The cusp (the critical unlock force and angle) of the gear ``model`` at the parameters p,
    by ``critical_unlock`` from each of ``starts`` in turn ((label, (x, p_guess)): the
    prediction, the previous solution), kept if it is a cusp on the above branch within
    ``tolerance`` of the known cusp's angle ``reference`` (``same_state``), else cold (the
    fold-locus scan), which with ``anchored`` must be the known cusp too.  ``warm_options``:
    ``critical_unlock``'s Newton options for the warm solves (the cold one uses its defaults);
    ``sensitive_to``: parameter names the cusp must have a sensitivity in."""
    starts = list(starts)
    for i, (label, guess) in enumerate(starts):
        try:
            cu = critical_unlock(model, p, guess=guess, theta_s=theta_s, **(warm_options or {}))
        except (GearError, np.linalg.LinAlgError):
            continue
        if _above_cusp(cu, theta_s, sensitive_to) and same_state(cu.critical_unlock_angle, reference, tolerance):
            return NearbySolve(Status.SOLVED, x=cu.x, p=cu.p, angle=cu.critical_unlock_angle, cusp=cu, start=label,
                               warm=i + 1)
    fail = dict(start="cold", warm=len(starts), cold=True)
    try:
        cu = critical_unlock(model, p, theta_s=theta_s)
    except (GearError, np.linalg.LinAlgError) as exc:
        return NearbySolve(Status.NO_CUSP, f"no cusp on the above branch ({one_line(exc)})", **fail)
    if not _above_cusp(cu, theta_s, sensitive_to):
        return NearbySolve(Status.NO_CUSP, f"the cusp solve ended at F_u = {cu.critical_unlock_force:.6g} N, theta_ov = "
                                           f"{math.degrees(cu.critical_unlock_angle):.4g} deg: not a cusp on the above "
                                           f"branch", **fail)
    if anchored and not same_state(cu.critical_unlock_angle, reference, tolerance):
        return NearbySolve(Status.OTHER_STATE, f"the cusp moved to theta_ov = {math.degrees(cu.critical_unlock_angle):.2f} "
                                               f"deg, not the known one's ({math.degrees(reference):.2f} deg)", **fail)
    return NearbySolve(Status.SOLVED, x=cu.x, p=cu.p, angle=cu.critical_unlock_angle, cusp=cu, **fail)
