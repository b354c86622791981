"""Equilibrium branches of a gear model, traced by continuation.

The gear has one degree of freedom, so at fixed parameters its equilibria lie on one curve
parametrized by theta_ov.  In M_act that curve splits into pieces: the moment needed for
equilibrium is M_act = G(theta_ov) / (dtheta1/dtheta_ov), which diverges where the side-stay is
straight (|theta_ov| = theta_s, the structural angle) and at theta_ov = 0 (a tiny maximum of theta1).
The pieces are ``below`` (theta_ov < -theta_s), ``locked`` (|theta_ov| < theta_s, the gear held
down: the paper's light-grey curve) and ``above`` (theta_ov > theta_s).  ``trace_moment_branch``
follows one of them in M_act, both ways from a start, until the moment or angle bounds.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.optimize import brentq

import continuation as cont

from .problems import equilibrium_problem

DEG = math.pi / 180.0

#: default retraction-moment window of a traced branch (N*m): wider than any fold of the gear,
#: narrow enough to stop soon after the divergence at the straight side-stay
MOMENT_BOUNDS = (-6.0e4, 6.0e4)


def settings(**kw) -> cont.ContinuationSettings:
    """Continuation settings tuned for the gear's equilibrium branches (scaled arclength)."""
    base = dict(ds=0.05, ds_min=1e-7, ds_max=0.25, max_steps=600, newton_tol=1e-8)
    base.update(kw)
    return cont.ContinuationSettings(**base)


def structural_angle(model, side: str = "above", bracket_deg=(5.0, 30.0)) -> float:
    """theta_ov (rad) where the side-stay is straight: dtheta1/dtheta_ov = 0, theta1 at its minimum.

    Found as the root of dtheta1/dtheta_ov (central differences of the assembled theta1)."""
    sign = 1.0 if side == "above" else -1.0
    h = 1e-5

    def slope(t):
        th = sign * t
        return (model.retraction_angle(model.assemble(theta_ov=th + h))
                - model.retraction_angle(model.assemble(theta_ov=th - h))) / (2 * h) * sign

    return sign * brentq(slope, bracket_deg[0] * DEG, bracket_deg[1] * DEG, xtol=1e-12)


def overcentre_at_theta1(model, theta1: float, bracket: tuple[float, float]) -> float:
    """theta_ov (rad) in ``bracket`` where the strut angle is ``theta1`` (e.g. 0: the gear exactly down)."""
    return brentq(lambda t: model.retraction_angle(model.assemble(theta_ov=t)) - theta1, *bracket, xtol=1e-12)


def piece_of(theta_ov: float, theta_s: float) -> str:
    if theta_ov > theta_s:
        return "above"
    if theta_ov < -theta_s:
        return "below"
    return "locked"


def join(back: cont.Branch, fwd: cont.Branch) -> cont.Branch:
    """One branch from two traces started at the same point in opposite directions."""
    def cat(a, b):
        return np.concatenate([a[::-1], b[1:]]) if a is not None else None
    n_back = len(back)
    sps = []
    for sp in back.special_points:
        if sp.index == 0:
            continue                  # the shared start point is not an end of the joined branch
        sps.append(replace(sp, index=n_back - 1 - sp.index))
    for sp in fwd.special_points:
        if sp.index == 0:
            continue
        sps.append(replace(sp, index=n_back - 1 + sp.index))
    sps.sort(key=lambda s: s.index)
    return cont.Branch(
        param=str(fwd.param), param_names=list(fwd.param_names),
        x=cat(back.x, fwd.x), p=cat(back.p, fwd.p),
        arclength=np.concatenate([-back.arclength[::-1], fwd.arclength[1:]]),
        tangent=np.concatenate([-back.tangent[::-1], fwd.tangent[1:]]),
        observables={k: cat(back.observables[k], fwd.observables[k]) for k in fwd.observables},
        stability=cat(back.stability, fwd.stability),
        special_points=sps,
        stop_reason=f"backward: {back.stop_reason}; forward: {fwd.stop_reason}",
        success=back.success and fwd.success,
        n_residual_evals=back.n_residual_evals + fwd.n_residual_evals,
        n_jacobian_evals=back.n_jacobian_evals + fwd.n_jacobian_evals,
        n_steps=back.n_steps + fwd.n_steps, n_failed_steps=back.n_failed_steps + fwd.n_failed_steps,
        params=fwd.params, kind=fwd.kind)


def piece_bounds(piece: str, theta_s: float, theta1_max: float) -> dict:
    """Observable bounds that keep a trace on one piece of the configuration curve."""
    margin = 0.01 * DEG         # the moment bound stops a trace at the divergence first
    if piece == "above":
        th = (theta_s + margin, 175 * DEG)
    elif piece == "below":
        th = (-175 * DEG, -theta_s - margin)
    else:
        th = (-theta_s + margin, theta_s - margin)
    return {"theta_ov": th, "theta1": (-1.0 * DEG, theta1_max)}


def trace_moment_branch(model, p: np.ndarray, theta_start: float, theta_s: float, theta1_max: float,
                        moment_bounds=MOMENT_BOUNDS, **opts) -> cont.Branch:
    """Equilibria theta_ov vs M_act at the parameters p (M_act free), through theta_start (rad),
    traced both ways on the piece of the curve that holds theta_start."""
    x0, p0 = model.static_state(theta_start, p, free="M_act")
    prob = equilibrium_problem(model, x0, p0)
    piece = piece_of(theta_start, theta_s)
    kw = dict(bounds={"M_act": moment_bounds}, observable_bounds=piece_bounds(piece, theta_s, theta1_max))
    kw.update(opts)
    fwd = cont.continuation(prob, "M_act", settings(direction=+1, **kw))
    back = cont.continuation(prob, "M_act", settings(direction=-1, **kw))
    return join(back, fwd)


def equilibria_at(model, p: np.ndarray, theta_s: float, theta1_max: float, n: int = 240) -> list[dict]:
    """Every equilibrium at the parameters p (M_act given), by sweeping theta_ov over the whole
    configuration curve: the roots of M_act(theta_ov) - M_act.  Each: x, theta_ov, stiffness."""
    iM = model.param_index("M_act")
    target = p[iM]
    out = []
    for lo, hi in ((-175 * DEG, -theta_s - 1e-6), (-theta_s + 1e-6, -1e-6), (1e-6, theta_s - 1e-6),
                   (theta_s + 1e-6, 175 * DEG)):
        grid = np.linspace(lo, hi, n // 4)
        vals, seed = [], None
        for th in grid:
            try:
                x, pe = model.static_state(th, p, free="M_act", seed=seed)
            except Exception:
                vals.append(np.nan)
                seed = None
                continue
            if model.retraction_angle(x) > theta1_max:
                vals.append(np.nan)
                continue
            seed = x
            vals.append(pe[iM] - target)
        vals = np.array(vals)
        for i in range(len(grid) - 1):
            f0, f1 = vals[i], vals[i + 1]
            if not (np.isfinite(f0) and np.isfinite(f1)) or np.sign(f0) == np.sign(f1):
                continue
            # a sign change through a divergence is not a root
            if max(abs(f0), abs(f1)) > 1e3 * (abs(target) + 1e4):
                continue
            f = lambda t: model.static_state(t, p, free="M_act")[1][iM] - target  # noqa: E731
            th = brentq(f, grid[i], grid[i + 1], xtol=1e-12)
            x, pe = model.static_state(th, p, free="M_act")
            out.append(dict(x=x, theta_ov=th, stiffness=model.reduced_stiffness(x, pe)))
    return out
