"""The effect of the unlock force (paper Sec. IV, Figs. 7-9): cases, regions, fold loci, cusp.

Regions (Fig. 8), decided by playing the schedule on the model, no stops: from the lock
(F_u = 0, M_act = 0) raise F_u to the case's value at M_act = 0, then raise M_act following the
stable equilibrium (snapping at folds) until the strut reaches the retracted angle:

- ``above_unlocked``: at M_act = 0 the lock links are above over-centre (theta_ov > theta_s) and the
  retraction meets no fold;
- ``above_incomplete``: above, and the retraction snaps at a fold (FP_u^1) onto the upper part of
  the above branch (two folds, hysteresis);
- ``locked``: the links sit in the band |theta_ov| < theta_s where the side-stay is straight and the
  moment needed to move the strut grows without bound: the retraction cannot start;
- ``below_incomplete`` / ``below_unlocked``: the same as the first two, lock links below.

The boundaries over F_u: the cusp of the above branch (critical unlock force), the edge of the
locked region on each side (where the fold moment goes to infinity: the equilibrium at the
straight side-stay theta_ov = +/-theta_s needs that F_u whatever the moment), and the cusp of the
below branch.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

import continuation as cont

from .branches import DEG, MOMENT_BOUNDS, join, piece_of, settings, structural_angle, trace_moment_branch
from .cycle import _follow, initial_equilibrium
from .errors import ConvergenceError
from .problems import equilibrium_problem

REGIONS = ("above_unlocked", "above_incomplete", "locked", "below_incomplete", "below_unlocked")
PAPER_CASES_N = (6000.0, 5000.0, 3500.0, 2500.0, 1500.0, 0.0)


@dataclass
class Fold:
    retraction_moment: float   # N*m
    theta_ov: float            # rad
    theta1: float              # rad
    piece: str                 # above / locked / below

    def as_dict(self):
        return dict(retraction_moment_Nm=self.retraction_moment, overcentre_angle_deg=math.degrees(self.theta_ov),
                    theta1_deg=math.degrees(self.theta1), piece=self.piece)


@dataclass
class UnlockCase:
    unlock_force: float
    region: str
    folds: list                     # Fold, on the above and below pieces
    branches: dict                  # piece -> continuation Branch (theta_ov vs M_act)
    start_theta_ov: float           # where the unlock stage leaves the links at M_act = 0
    snaps: list = field(default_factory=list)   # (M_act, theta_ov from, theta_ov to) during retraction

    def as_dict(self):
        return dict(unlock_force_N=self.unlock_force, region=self.region,
                    folds=[f.as_dict() for f in self.folds],
                    unlocked_overcentre_angle_deg=math.degrees(self.start_theta_ov),
                    snaps=[dict(retraction_moment_Nm=m, from_deg=math.degrees(a), to_deg=math.degrees(b))
                           for m, a, b in self.snaps])


def _theta1_max(model, p):
    try:
        return float(p[model.param_index("theta1_retracted")])
    except Exception:
        return 60 * DEG


def unlock_case(model, unlock_force: float, p: np.ndarray | None = None, theta_s: float | None = None,
                lock=None) -> UnlockCase:
    """One of Fig. 7's panels: branches at this F_u with their folds, and the region."""
    p = model.parameter_vector(base=p, F_u=0.0, M_act=0.0)
    theta_s = structural_angle(model) if theta_s is None else theta_s
    t1max = _theta1_max(model, p)
    if lock is None:
        lock = initial_equilibrium(model, p, theta_s)
    x, pu, _, _, _ = _follow(model, lock[0], lock[1], "F_u", unlock_force, theta_s, t1max)
    start = model.overcentre_angle(x)
    # retraction: M_act up until retracted (or until the moment bound: locked)
    x2, pr, brs, jumps, _ = _follow(model, x, pu, "M_act", MOMENT_BOUNDS[1], theta_s, t1max)
    retracted = model.retraction_angle(x2) > 0.9 * t1max
    side = piece_of(start, theta_s)
    if side == "locked" or not retracted:
        region = "locked"
    else:
        region = f"{side}_{'incomplete' if jumps else 'unlocked'}"
    snaps = [(a.retraction_moment, a.theta_ov, b.theta_ov) for a, b in jumps]

    branches, folds = {}, []
    for piece, th0 in (("above", 45 * DEG), ("below", -45 * DEG)):
        pb = pu.copy()
        br = trace_moment_branch(model, pb, th0, theta_s, t1max + 5 * DEG)
        branches[piece] = br
        for lp in br.points("LP"):
            folds.append(Fold(lp.p["M_act"], lp.observables["theta_ov"], lp.observables["theta1"], piece))
    if side == "locked":
        branches["locked"] = trace_moment_branch(model, pu, start, theta_s, t1max + 5 * DEG)
    folds.sort(key=lambda f: f.theta_ov)
    return UnlockCase(float(unlock_force), region, folds, branches, start, snaps)


def unlock_curve(model, p: np.ndarray | None = None, theta_start: float = 25 * DEG,
                 force_bounds=(0.0, 8000.0)) -> cont.Branch:
    """The unlock curve (Fig. 10's thin lines): equilibria at M_act = 0 as F_u varies, traced both
    ways from theta_ov = theta_start (the paper starts at 25 deg)."""
    p = model.parameter_vector(base=p, M_act=0.0)
    x0, p0 = model.static_state(theta_start, p, free="F_u")
    prob = equilibrium_problem(model, x0, p0)
    kw = dict(bounds={"F_u": force_bounds},
              observable_bounds={"theta_ov": (-100 * DEG, 120 * DEG), "theta1": (-1 * DEG, 60 * DEG)})
    fwd = cont.continuation(prob, "F_u", settings(direction=1, **kw))
    back = cont.continuation(prob, "F_u", settings(direction=-1, **kw))
    return join(back, fwd)


def operating_angle(model, p: np.ndarray, unlock_force: float, theta_s: float, theta_max: float) -> float | None:
    """theta_ov (rad) where an unlock force alone (M_act = 0) holds the lock links above
    over-centre, between the straight side-stay and theta_max: on the unlock curve F_u(theta_ov).
    At the critical unlock force this is the other reading of the paper's "critical unlock angle"
    (the position of the gear, rather than of the cusp)."""
    from scipy.optimize import brentq

    p = model.parameter_vector(base=p, M_act=0.0)
    iF = model.param_index("F_u")
    f = lambda t: model.static_state(t, p, free="F_u")[1][iF] - unlock_force  # noqa: E731
    grid = np.linspace(theta_s + 1e-4, theta_max, 40)
    vals = [f(t) for t in grid]
    for i in range(len(grid) - 1):
        if np.sign(vals[i]) != np.sign(vals[i + 1]):
            return float(brentq(f, grid[i], grid[i + 1], xtol=1e-12))
    return None


def locked_region_edges(model, p: np.ndarray | None = None, theta_s: float | None = None) -> dict:
    """F_u at the two edges of the locked region: at theta_ov = +/-theta_s (side-stay straight,
    dtheta1/dtheta_ov = 0) the strut moment drops out of the balance along the mechanism, so
    equilibrium there fixes F_u alone; approaching it, the fold moment goes to infinity."""
    p = model.parameter_vector(base=p, M_act=0.0)
    theta_s = structural_angle(model) if theta_s is None else theta_s
    iF = model.param_index("F_u")
    out = {}
    for side, th in (("above", theta_s), ("below", -theta_s)):
        _, pe = model.static_state(th, p, free="F_u")
        out[side] = float(pe[iF])
    return out


def fold_locus(model, start: cont.SpecialPoint, p_bounds=(0.0, 8000.0), **kw) -> cont.Branch:
    """The fold curve in (M_act, F_u) through a located fold, traced both ways (Figs. 8b, 9)."""
    prob = equilibrium_problem(model, start.x, np.array([start.p[n] for n in model.param_names]))
    opts = dict(bounds={"M_act": MOMENT_BOUNDS, "F_u": p_bounds}, ds=0.03, ds_max=0.15, max_steps=400)
    opts.update(kw)
    fwd = cont.fold_continuation(prob, start, params=("M_act", "F_u"), opts=settings(direction=1, **opts))
    back = cont.fold_continuation(prob, start, params=("M_act", "F_u"), opts=settings(direction=-1, **opts))
    return join(back, fwd)


def fold_locus_near_cusp(model, cusp: "Cusp", below: float = 0.97):
    """The fold locus through a cusp: start from the fold found just below the critical force
    (the two folds are then a few degrees either side of the cusp angle); None if none is found."""
    F = below * cusp.critical_unlock_force
    p = model.parameter_vector(base=cusp.p, F_u=F)
    x, pe = model.static_state(cusp.critical_unlock_angle - 4 * DEG, p, free="M_act")
    prob = equilibrium_problem(model, x, pe)
    fp = cont.locate_fold(prob, x, prob.p_dict(pe), param="M_act")
    if not fp.converged:
        return None
    return fold_locus(model, fp)


@dataclass
class Cusp:
    critical_unlock_force: float     # N
    critical_unlock_angle: float     # rad (theta_ov at the cusp)
    retraction_moment: float         # N*m
    x: np.ndarray
    p: np.ndarray
    sensitivity: dict                # other parameter -> d F_uc / d other
    angle_sensitivity: dict          # other parameter -> d theta_ov,c / d other (rad per unit)
    iterations: int


def _fold_locus_guess(model, p, theta_s, side="above"):
    """A start for the cusp solve: the fold locus F_u(theta) = -a'/b' on a coarse theta_ov grid
    (M_act = a + F_u b along the piece; folds are where dM/dtheta = 0), and its maximum."""
    iM = model.param_index("M_act")
    sign = 1.0 if side == "above" else -1.0
    grid = sign * np.linspace(theta_s + 4 * DEG, theta_s + 70 * DEG, 23)
    h = 1e-4
    best = None
    seed = None
    for th in grid:
        def ab(t):
            x0, p0 = model.static_state(t, model.parameter_vector(base=p, F_u=0.0), free="M_act", seed=seed)
            x1, p1 = model.static_state(t, model.parameter_vector(base=p, F_u=1000.0), free="M_act", seed=x0)
            return p0[iM], (p1[iM] - p0[iM]) / 1000.0, x0
        a_p, b_p, seed = ab(th + h)
        a_m, b_m, _ = ab(th - h)
        fu = -(a_p - a_m) / (b_p - b_m)
        if np.isfinite(fu) and (best is None or fu > best[1]):
            best = (th, fu)
    th, fu = best
    x, pe = model.static_state(th, model.parameter_vector(base=p, F_u=fu), free="M_act")
    return x, pe


def critical_unlock(model, p: np.ndarray | None = None, guess=None, theta_s: float | None = None,
                    side: str = "above", tol: float = 1e-10) -> Cusp:
    """The cusp of the fold locus on the above branch, by a direct Newton solve of the cusp's
    defining system (no tracing): the critical unlock force and angle, with the derivatives of
    F_uc and theta_ov,c with respect to every other parameter (implicit function theorem).

    ``guess`` = (x, p) of a nearby state (e.g. the previous design's cusp); if None a coarse
    fold-locus scan supplies one."""
    p = model.parameter_vector(base=p)
    if guess is None:
        theta_s = structural_angle(model) if theta_s is None else theta_s
        guess = _fold_locus_guess(model, p, theta_s, side)
    x0, p0 = guess
    prob = equilibrium_problem(model, x0, p0)
    cp = cont.locate_cusp(prob, x0, prob.p_dict(p0), params=("M_act", "F_u"), tol=tol)
    if not cp.converged:
        raise ConvergenceError(f"the cusp solve did not converge ({cp.message}): no cusp near the guess "
                               f"at F_u = {p0[model.param_index('F_u')]:.1f} N")
    pv = prob.p_vector(cp.p)
    th = model.overcentre_angle(cp.x)
    sens, asens = {}, {}
    for name in model.param_names:
        if name in ("M_act", "F_u") or name not in cp.dparams:
            continue
        if not np.any(prob.jac_p(cp.x, pv)[:, prob.param_index(name)]):
            continue                     # a parameter the equilibrium does not depend on
        sens[name] = float(cp.sensitivity(name)["F_u"])
        asens[name] = float(_theta_sensitivity(model, cp, name))
    return Cusp(float(cp.p["F_u"]), float(th), float(cp.p["M_act"]), cp.x, pv, sens, asens,
                getattr(cp, "iterations", -1))


def _theta_sensitivity(model, cp, name):
    dx = cp.dx(name)
    h = 1e-3
    return (model.overcentre_angle(cp.x + h * dx) - model.overcentre_angle(cp.x - h * dx)) / (2 * h)
