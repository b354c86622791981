"""The effect of the unlock force (paper Sec. IV, Figs. 7-9): cases, regions, fold loci, cusp.

Regions (Fig. 8, ``folds.REGIONS``), decided by playing the schedule on the model, no stops: from
the lock (unlock force 0, retraction moment 0) raise the unlock force to the case's value at zero
moment, then raise the moment following the stable equilibrium (snapping at folds) until the
strut reaches the retracted angle:

- ``above_unlocked``: at zero moment the lock links are above over-centre (theta_ov > theta_s) and
  the retraction meets no fold;
- ``above_incomplete``: above, and the retraction snaps at a fold (FP_u^1) onto the upper part of
  the above branch (two folds, hysteresis);
- ``locked``: the links sit in the band |theta_ov| < theta_s where the side-stay is straight and the
  moment needed to move the strut grows without bound: the retraction cannot start;
- ``below_incomplete`` / ``below_unlocked``: the same as the first two, lock links below.

The boundaries over the unlock force: the cusp of the above branch (the critical unlock force),
the edge of the locked region on each side (where the fold moment goes to infinity: the
equilibrium at the straight side-stay theta_ov = +/-theta_s needs that force whatever the moment),
and the cusp of the below branch.  Every parameter is found by its role (``model.roles``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

import continuation as cont

from ..errors import ConvergenceError
from .branches import (DEG, MOMENT_BOUNDS, lock as find_lock, retracted_angle, settings, structural_angle,
                       trace_both_ways, trace_moment_branch)
from .cycle import follow
from .folds import Cusp, fold_from_branch, moment_line, piece_of
from .problems import equilibrium_problem


@dataclass
class UnlockCase:
    unlock_force: float
    region: str
    folds: list                     # Fold, on the above and below pieces
    branches: dict                  # piece -> continuation Branch (theta_ov vs the retraction moment)
    start_theta_ov: float           # where the unlock stage leaves the links at zero moment
    snaps: list = field(default_factory=list)   # (moment, theta_ov from, theta_ov to) during retraction

    def as_dict(self):
        return dict(unlock_force_N=self.unlock_force, region=self.region,
                    folds=[f.as_dict() for f in self.folds],
                    unlocked_overcentre_angle_deg=math.degrees(self.start_theta_ov),
                    snaps=[dict(retraction_moment_Nm=m, from_deg=math.degrees(a), to_deg=math.degrees(b))
                           for m, a, b in self.snaps])


def _zero_loads(model, p):
    r = model.roles
    return model.parameter_vector(base=p, **{r.unlock_force.name: 0.0, r.retraction_moment.name: 0.0})


def unlock_case(model, unlock_force: float, p: np.ndarray | None = None, theta_s: float | None = None,
                lock=None) -> UnlockCase:
    """One of Fig. 7's panels: branches at this unlock force with their folds, and the region."""
    roles = model.roles
    F, M = roles.unlock_force.name, roles.retraction_moment.name
    p = _zero_loads(model, p)
    theta_s = structural_angle(model) if theta_s is None else theta_s
    t1max = retracted_angle(model, p)
    if lock is None:
        lock = find_lock(model, p, theta_s)
    x, pu, _, _, _ = follow(model, lock[0], lock[1], F, unlock_force, theta_s, t1max)
    start = model.overcentre_angle(x)
    # retraction: the moment up until retracted (or until the moment bound: locked)
    x2, pr, brs, jumps, _ = follow(model, x, pu, M, MOMENT_BOUNDS[1], theta_s, t1max)
    retracted = model.retraction_angle(x2) > 0.9 * t1max
    side = piece_of(start, theta_s)
    if side == "locked" or not retracted:
        region = "locked"
    else:
        region = f"{side}_{'incomplete' if jumps else 'unlocked'}"
    snaps = [(a.retraction_moment, a.theta_ov, b.theta_ov) for a, b in jumps]

    branches, folds = {}, []
    for piece, th0 in (("above", 45 * DEG), ("below", -45 * DEG)):
        br = trace_moment_branch(model, pu.copy(), th0, theta_s, t1max + 5 * DEG)
        branches[piece] = br
        folds += [fold_from_branch(model, br, lp, piece) for lp in br.points("LP")]
    if side == "locked":
        branches["locked"] = trace_moment_branch(model, pu, start, theta_s, t1max + 5 * DEG)
    folds.sort(key=lambda f: f.theta_ov)
    return UnlockCase(float(unlock_force), region, folds, branches, start, snaps)


def unlock_curve(model, p: np.ndarray | None = None, theta_start: float = 25 * DEG,
                 force_bounds=(0.0, 8000.0)) -> cont.Branch:
    """The unlock curve (Fig. 10's thin lines): equilibria at zero moment as the unlock force
    varies, traced both ways from theta_ov = theta_start (the paper starts at 25 deg)."""
    F = model.roles.unlock_force.name
    p = model.parameter_vector(base=p, **{model.roles.retraction_moment.name: 0.0})
    x0, p0 = model.static_state(theta_start, p, free=F)
    prob = equilibrium_problem(model, x0, p0)
    return trace_both_ways(prob, F, bounds={F: force_bounds},
                           observable_bounds={"theta_ov": (-100 * DEG, 120 * DEG), "theta1": (-1 * DEG, 60 * DEG)})


def operating_angle(model, p: np.ndarray, unlock_force: float, theta_s: float, theta_max: float) -> float | None:
    """theta_ov (rad) where an unlock force alone (zero moment) holds the lock links above
    over-centre, between the straight side-stay and theta_max: on the unlock curve F_u(theta_ov).
    At the critical unlock force this is the other reading of the paper's "critical unlock angle"
    (the position of the gear, rather than of the cusp)."""
    role = model.roles.unlock_force
    p = model.parameter_vector(base=p, **{model.roles.retraction_moment.name: 0.0})
    f = lambda t: role.value(model.static_state(t, p, free=role.name)[1]) - unlock_force  # noqa: E731
    grid = np.linspace(theta_s + 1e-4, theta_max, 40)
    vals = [f(t) for t in grid]
    for i in range(len(grid) - 1):
        if np.sign(vals[i]) != np.sign(vals[i + 1]):
            return float(brentq(f, grid[i], grid[i + 1], xtol=1e-12))
    return None


def locked_region_edges(model, p: np.ndarray | None = None, theta_s: float | None = None) -> dict:
    """The unlock force at the two edges of the locked region: at theta_ov = +/-theta_s
    (side-stay straight, dtheta1/dtheta_ov = 0) the retraction moment drops out of the balance
    along the mechanism, so equilibrium there fixes the unlock force alone; approaching it, the
    fold moment goes to infinity."""
    role = model.roles.unlock_force
    p = model.parameter_vector(base=p, **{model.roles.retraction_moment.name: 0.0})
    theta_s = structural_angle(model) if theta_s is None else theta_s
    return {side: role.value(model.static_state(th, p, free=role.name)[1])
            for side, th in (("above", theta_s), ("below", -theta_s))}


def fold_locus(model, start, p_bounds=(0.0, 8000.0), **kw) -> cont.Branch:
    """The fold curve in (retraction moment, unlock force) through a located fold, traced both
    ways (Figs. 8b, 9)."""
    roles = model.roles
    M, F = roles.retraction_moment.name, roles.unlock_force.name
    prob = equilibrium_problem(model, start.x, np.array([start.p[n] for n in model.param_names]))
    opts = dict(bounds={M: MOMENT_BOUNDS, F: p_bounds}, ds=0.03, ds_max=0.15, max_steps=400)
    opts.update(kw)
    fwd = cont.fold_continuation(prob, start, params=(M, F), opts=settings(direction=1, **opts))
    back = cont.fold_continuation(prob, start, params=(M, F), opts=settings(direction=-1, **opts))
    return cont.Branch.join(back, fwd)


def fold_locus_near_cusp(model, cusp: Cusp, below: float = 0.97):
    """The fold locus through a cusp: start from the fold found just below the critical force
    (the two folds are then a few degrees either side of the cusp angle); None if none is found."""
    roles = model.roles
    p = model.parameter_vector(base=cusp.p, **{roles.unlock_force.name: below * cusp.critical_unlock_force})
    x, pe = model.static_state(cusp.critical_unlock_angle - 4 * DEG, p, free=roles.retraction_moment.name)
    prob = equilibrium_problem(model, x, pe)
    fp = cont.locate_fold(prob, x, prob.p_dict(pe), param=roles.retraction_moment.name)
    if not fp.converged:
        return None
    return fold_locus(model, fp)


def _fold_locus_guess(model, p, theta_s, side="above"):
    """A start for the cusp solve: the fold locus F_u(theta) = -a'/b' on a coarse theta_ov grid
    (``folds.moment_line``), and its maximum."""
    sign = 1.0 if side == "above" else -1.0
    grid = sign * np.linspace(theta_s + 4 * DEG, theta_s + 70 * DEG, 23)
    best, seed = None, None
    for th in grid:
        line = moment_line(model, float(th), p, seed=seed)
        seed = line.x[: model.nq]
        fu = line.fold_force()
        if np.isfinite(fu) and (best is None or fu > best[1]):
            best = (th, fu)
    th, fu = best
    roles = model.roles
    return model.static_state(th, model.parameter_vector(base=p, **{roles.unlock_force.name: fu}),
                              free=roles.retraction_moment.name)


def critical_unlock(model, p: np.ndarray | None = None, guess=None, theta_s: float | None = None,
                    side: str = "above", tol: float = 1e-10) -> Cusp:
    """The cusp of the fold locus on the above branch, by a direct Newton solve of the cusp's
    defining system (no tracing): the critical unlock force and angle, with the derivatives of
    both with respect to every other parameter (implicit function theorem).

    ``guess`` = (x, p) of a nearby state (e.g. the previous design's cusp); if None a coarse
    fold-locus scan supplies one."""
    roles = model.roles
    M, F = roles.retraction_moment.name, roles.unlock_force.name
    p = model.parameter_vector(base=p)
    if guess is None:
        theta_s = structural_angle(model) if theta_s is None else theta_s
        guess = _fold_locus_guess(model, p, theta_s, side)
    x0, p0 = guess
    prob = equilibrium_problem(model, x0, p0)
    n0 = sum(prob.counts())
    cp = cont.locate_cusp(prob, x0, prob.p_dict(p0), params=(M, F), tol=tol)
    if not cp.converged:
        raise ConvergenceError(f"the cusp solve did not converge ({cp.message}): no cusp near the guess "
                               f"at {F} = {p0[roles.unlock_force.index]:.1f} N")
    pv = prob.p_vector(cp.p)
    # the equilibrium's dependence on each parameter, from one Jacobian: those it does not
    # depend on have no sensitivity
    _, Jp = model.jacobian(cp.x, pv)
    grad = model.overcentre_gradient()
    sens, asens = {}, {}
    for name in model.param_names:
        if name in (M, F) or name not in cp.sensitivities or not np.any(Jp[:, model.param_index(name)]):
            continue
        sens[name] = float(cp.sensitivity(name)[F])
        asens[name] = float(grad @ cp.dx(name)[: model.nq])
    return Cusp(float(cp.p[F]), float(model.overcentre_angle(cp.x)), float(cp.p[M]), side, cp.x, pv,
                sens, asens, cp.iterations, sum(prob.counts()) - n0 + 1)
