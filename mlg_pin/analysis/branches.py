"""Equilibrium branches of a model, traced by continuation, and the angles that bound them.

The gear has one degree of freedom, so at fixed parameters its equilibria lie on one curve
parametrized by theta_ov; in the retraction moment that curve splits into the pieces of
``folds.piece_of``.  ``trace_moment_branch`` follows one piece in the moment, both ways from a
start, until the moment or angle bounds.  ``lock`` finds the lock (the stable equilibrium below
over-centre), ``equilibria_at`` every equilibrium at given parameters: both through the one search
of ``mlg_pin.model.statics.equilibria``.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

import continuation as cont

from ..errors import NoEquilibriumError
from ..model import statics
from ..units import DEG
from .folds import piece_of
from .problems import equilibrium_problem


#: default retraction-moment window of a traced branch (N*m): wider than any fold of the gear,
#: narrow enough to stop soon after the divergence at the straight side-stay
MOMENT_BOUNDS = (-6.0e4, 6.0e4)
#: the widest |theta_ov| a trace or a search goes to (rad): past it the links fold back
THETA_OV_LIMIT = 175 * DEG


def settings(**kw) -> cont.ContinuationSettings:
    """Continuation settings tuned for the gear's equilibrium branches (scaled arclength)."""
    base = dict(ds=0.05, ds_min=1e-7, ds_max=0.25, max_steps=600, newton_tol=1e-8)
    base.update(kw)
    return cont.ContinuationSettings(**base)


def retracted_angle(model, p: np.ndarray) -> float:
    """theta1 (rad) at the up-lock: the end of the retraction stage (``<mlg:uplock>``)."""
    return model.roles.retracted_angle.value(p)


def structural_angle(model, side: str = "above", bracket_deg=(5.0, 30.0)) -> float:
    """theta_ov (rad) where the side-stay is straight: dtheta1/dtheta_ov = 0, theta1 at its minimum.

    Found as the root of dtheta1/dtheta_ov (``statics.retraction_slope``: the exact tangent of the
    closed-loop configurations), bracketed in ``bracket_deg``."""
    sign = 1.0 if side == "above" else -1.0
    seed = [None]

    def slope(t):
        q = model.assemble(theta_ov=sign * t, seed=seed[0])
        seed[0] = q
        return statics.retraction_slope(model, q) * sign

    return sign * brentq(slope, bracket_deg[0] * DEG, bracket_deg[1] * DEG, xtol=1e-12)


def overcentre_at_theta1(model, theta1: float, bracket: tuple[float, float]) -> float:
    """theta_ov (rad) in ``bracket`` where the strut angle is ``theta1`` (e.g. 0: the gear exactly down)."""
    return brentq(lambda t: model.retraction_angle(model.assemble(theta_ov=t)) - theta1, *bracket, xtol=1e-12)


def lock(model, p: np.ndarray, theta_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The lock without stops at the parameters p (usually F_u = 0, M_act = 0): the stable
    equilibrium on the below piece nearest its far end (theta_ov0 is its theta_ov).  Returns
    (x, p); raises NoEquilibriumError if the spring does not lock the gear."""
    try:
        eq = statics.stable_equilibrium(model, p, -100 * DEG, -theta_s - 0.5 * DEG, n=60)
    except NoEquilibriumError:
        raise NoEquilibriumError("no stable below-over-centre equilibrium: the spring does not lock "
                                 "this gear") from None
    return eq.x, np.asarray(p, float).copy()


def equilibria_at(model, p: np.ndarray, theta_s: float, theta1_max: float, n: int = 240) -> list:
    """Every equilibrium at the parameters p over the whole configuration curve, piece by piece
    (``statics.Equilibrium``: theta_ov, x, stiffness), leaving out states past theta1_max."""
    out = []
    for lo, hi in ((-THETA_OV_LIMIT, -theta_s - 1e-6), (-theta_s + 1e-6, -1e-6), (1e-6, theta_s - 1e-6),
                   (theta_s + 1e-6, THETA_OV_LIMIT)):
        out += statics.equilibria(model, p, lo, hi, n // 4, xtol=1e-12, theta1_max=theta1_max)
    return out


def piece_bounds(piece: str, theta_s: float, theta1_max: float) -> dict:
    """Observable bounds that keep a trace on one piece of the configuration curve."""
    margin = 0.01 * DEG         # the moment bound stops a trace at the divergence first
    if piece == "above":
        th = (theta_s + margin, THETA_OV_LIMIT)
    elif piece == "below":
        th = (-THETA_OV_LIMIT, -theta_s - margin)
    else:
        th = (-theta_s + margin, theta_s - margin)
    return {"theta_ov": th, "theta1": (-1.0 * DEG, theta1_max)}


def trace_both_ways(prob: cont.Problem, param: str, **opts) -> cont.Branch:
    """One branch through the problem's start, traced both ways in ``param`` and joined."""
    fwd = cont.continuation(prob, param, settings(direction=+1, **opts))
    back = cont.continuation(prob, param, settings(direction=-1, **opts))
    return cont.Branch.join(back, fwd)


def trace_moment_branch(model, p: np.ndarray, theta_start: float, theta_s: float, theta1_max: float,
                        moment_bounds=MOMENT_BOUNDS, **opts) -> cont.Branch:
    """Equilibria theta_ov vs the retraction moment at the parameters p (moment free), through
    theta_start (rad), traced both ways on the piece of the curve that holds theta_start."""
    moment = model.roles.retraction_moment.name
    x0, p0 = model.static_state(theta_start, p, free=moment)
    prob = equilibrium_problem(model, x0, p0)
    piece = piece_of(theta_start, theta_s)
    kw = dict(bounds={moment: moment_bounds}, observable_bounds=piece_bounds(piece, theta_s, theta1_max))
    kw.update(opts)
    return trace_both_ways(prob, moment, **kw)
