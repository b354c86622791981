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
from typing import NamedTuple

import numpy as np

import continuation as cont

from ..errors import AssemblyError, ConvergenceError, GearError, InputError, NoEquilibriumError
from ..model import checks, statics
from .branches import (DEG, MOMENT_BOUNDS, closing_range, lock as find_lock, retracted_angle, settings,
                       structural_angle, trace_both_ways, trace_moment_branch)
from .cycle import follow
from .folds import Cusp, Sensitivities, fold_from_branch, moment_line, piece_of
from .problems import OVERCENTRE, RETRACTION, equilibrium_problem


class UnlockSnap(NamedTuple):
    """A snap of the lock links during the retraction: at the fold where the retraction moment
    reaches ``retraction_moment`` (N*m), theta_ov jumps from ``theta_ov_from`` to ``theta_ov_to``
    (rad).  A tuple, so ``moment, a, b = snap`` still reads it."""
    retraction_moment: float        # N*m
    theta_ov_from: float            # rad
    theta_ov_to: float              # rad

    def __repr__(self) -> str:
        return (f"UnlockSnap(retraction_moment={self.retraction_moment:.6g} N*m, theta_ov_from="
                f"{self.theta_ov_from:.6g} rad ({math.degrees(self.theta_ov_from):.4g} deg), theta_ov_to="
                f"{self.theta_ov_to:.6g} rad ({math.degrees(self.theta_ov_to):.4g} deg))")

    def __str__(self) -> str:
        return (f"snap at M_act = {self.retraction_moment / 1e3:.4f} kN*m: theta_ov "
                f"{math.degrees(self.theta_ov_from):.3f} deg -> {math.degrees(self.theta_ov_to):.3f} deg")


@dataclass
class UnlockCase:
    """One unlock case (a panel of Fig. 7) at the unlock force ``unlock_force`` (N): its region
    (``folds.REGIONS``), the folds on the above and below pieces (``Fold``, SI), the branches
    traced in the retraction moment, ``start_theta_ov`` (rad: where the unlock stage leaves the
    links at zero moment) and the ``snaps`` of the retraction (``UnlockSnap``: N*m, rad).  SI
    throughout, angles in rad; ``str()``/``repr()`` label every number."""
    unlock_force: float             # N
    region: str
    folds: list                     # Fold, on the above and below pieces
    branches: dict                  # piece -> continuation Branch (theta_ov vs the retraction moment)
    start_theta_ov: float           # rad: where the unlock stage leaves the links at zero moment
    snaps: list = field(default_factory=list)   # UnlockSnap: (moment N*m, theta_ov from, to: rad)

    def __repr__(self) -> str:
        return (f"UnlockCase(unlock_force={self.unlock_force:.6g} N, region={self.region!r}, "
                f"start_theta_ov={self.start_theta_ov:.6g} rad ({math.degrees(self.start_theta_ov):.4g} deg), "
                f"folds={self.folds!r}, snaps={self.snaps!r}, branches={sorted(self.branches)})")

    def __str__(self) -> str:
        lines = [f"unlock case F_u = {self.unlock_force / 1e3:.4g} kN: region {self.region}, links at "
                 f"theta_ov = {math.degrees(self.start_theta_ov):.3f} deg at zero moment"]
        lines += [f"  {f}" for f in self.folds] + [f"  {s}" for s in self.snaps]
        return "\n".join(lines)

    def as_dict(self):
        return dict(unlock_force_N=self.unlock_force, region=self.region,
                    folds=[f.as_dict() for f in self.folds],
                    unlocked_overcentre_angle_deg=math.degrees(self.start_theta_ov),
                    snaps=[dict(retraction_moment_Nm=m, from_deg=math.degrees(a), to_deg=math.degrees(b))
                           for m, a, b in self.snaps])


def _zero_loads(model, p):
    r = model.roles
    return model.parameter_vector(base=p, **{r.unlock_force.name: 0.0, r.retraction_moment.name: 0.0})


#: where the branches of an unlock case are started (rad): Fig. 7's +/-45 deg, or the middle of
#: the piece where a gear's piece does not hold it
CASE_START = 45 * DEG


def _piece_start(model, piece: str, theta_s: float) -> float:
    lo, hi = closing_range(model)
    a, b = (theta_s, hi) if piece == "above" else (lo, -theta_s)
    th = CASE_START if piece == "above" else -CASE_START
    return th if a + 1 * DEG < th < b - 1 * DEG else 0.5 * (a + b)


#: a seeded lock is the seed's lock if it lies this close to it (rad); else the search decides
SAME_LOCK = 10 * DEG


def _lock_at(model, p: np.ndarray, lock, theta_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The lock at p (zero loads) from a given lock (x, p') that may be another design's: a seed
    only.  Newton at p from its state; kept if it is a stable state below over-centre near the
    seed's, else the search of ``branches.lock``."""
    try:
        lx, lp = lock
    except (TypeError, ValueError):
        raise InputError("unlock_case: lock must be (x, p), the state at the lock and its parameters") from None
    lx = checks.state(model, lx, "unlock_case: lock x")
    if np.array_equal(checks.parameters(model, lp, "unlock_case: lock p"), p):
        return lx, p.copy()             # this design's lock already (as the analysis passes it)
    try:
        x = model.solve_equilibrium(lx, p, tol=1e-11)
        th = model.overcentre_angle(x)
        if (th < -theta_s and abs(th - model.overcentre_angle(lx)) < SAME_LOCK
                and model.reduced_stiffness(x, p) > 0):
            return x, p.copy()
    except (GearError, np.linalg.LinAlgError):
        pass
    return find_lock(model, p, theta_s)


def unlock_case(model, unlock_force: float, p: np.ndarray | None = None, theta_s: float | None = None,
                lock=None) -> UnlockCase:
    """One of Fig. 7's panels: branches at this unlock force with their folds, and the region.
    ``lock`` = (x, p) of the lock found already (or a nearby design's): a seed only, re-solved at p."""
    unlock_force = checks.number(unlock_force, "unlock_case: unlock_force (N)")
    if unlock_force < 0:            # positive unlocks (the role's sign): a negative one locks harder
        raise InputError(f"unlock_case: unlock_force = {unlock_force:g} N must be >= 0 (a positive unlock force "
                         f"drives the lock links towards unlocked)")
    theta_s = checks.optional_number(theta_s, "unlock_case: theta_s (rad)")
    roles = model.roles
    F, M = roles.unlock_force.name, roles.retraction_moment.name
    p = _zero_loads(model, p)
    model = model.at(p)                    # one geometry per analysis (geometric parameters)
    theta_s = structural_angle(model) if theta_s is None else theta_s
    t1max = retracted_angle(model, p)
    lock = find_lock(model, p, theta_s) if lock is None else _lock_at(model, p, lock, theta_s)
    x, pu, _, _, _ = follow(model, lock[0], lock[1], F, unlock_force, theta_s, t1max)
    start = model.overcentre_angle(x)
    side = piece_of(start, theta_s)
    jumps = []
    if side == "locked":
        # the moment that moves the strut grows without bound at both edges of the band
        region = "locked"
    else:
        # retraction: the moment up, with no bound, until the strut is retracted (the up-lock):
        # on the above or below piece the stable state moves away from the straight side-stay as
        # the moment rises, and a fold can need any moment (it grows without bound as the start
        # nears theta_s), so a fixed moment bound would call an unlocked gear locked
        x2, pr, brs, jumps, _ = follow(model, x, pu, M, math.inf, theta_s, t1max)
        retracted = model.retraction_angle(x2) > 0.9 * t1max
        region = f"{side}_{'incomplete' if jumps else 'unlocked'}" if retracted else "locked"
    snaps = [UnlockSnap(a.retraction_moment, a.theta_ov, b.theta_ov) for a, b in jumps]
    # the traced branches show every fold the retraction met
    window = max([MOMENT_BOUNDS[1]] + [1.5 * abs(m) for m, _, _ in snaps])

    branches, folds = {}, []
    for piece in ("above", "below"):
        br = trace_moment_branch(model, pu.copy(), _piece_start(model, piece, theta_s), theta_s, t1max + 5 * DEG,
                                 moment_bounds=(-window, window))
        branches[piece] = br
        folds += [fold_from_branch(model, br, lp, piece) for lp in br.points("LP")]
    if side == "locked":
        branches["locked"] = trace_moment_branch(model, pu, start, theta_s, t1max + 5 * DEG,
                                                 moment_bounds=(-window, window))
    folds.sort(key=lambda f: f.theta_ov)
    return UnlockCase(float(unlock_force), region, folds, branches, start, snaps)


def unlock_curve(model, p: np.ndarray | None = None, theta_start: float = 25 * DEG,
                 force_bounds=(0.0, 8000.0)) -> cont.Branch:
    """The unlock curve (Fig. 10's thin lines): equilibria at zero moment as the unlock force
    varies, traced both ways from theta_ov = theta_start (the paper starts at 25 deg)."""
    theta_start = checks.number(theta_start, "unlock_curve: theta_start (rad)")
    force_bounds = tuple(checks.number(v, "unlock_curve: force_bounds (N)") for v in force_bounds)
    F = model.roles.unlock_force.name
    p = model.parameter_vector(base=p, **{model.roles.retraction_moment.name: 0.0})
    x0, p0 = model.static_state(theta_start, p, free=F)
    prob = equilibrium_problem(model, x0, p0)
    # the curve's window of the configuration: where the loops close, the strut short of the up-lock
    return trace_both_ways(prob, F, bounds={F: force_bounds},
                           observable_bounds={OVERCENTRE: closing_range(model),
                                              RETRACTION: (-1 * DEG, retracted_angle(model, p0))})


def operating_angle(model, p: np.ndarray, unlock_force: float, theta_s: float, theta_max: float) -> float | None:
    """theta_ov (rad) where an unlock force alone (zero moment) holds the lock links above
    over-centre, between the straight side-stay and theta_max: on the unlock curve F_u(theta_ov).
    At the critical unlock force this is the other reading of the paper's "critical unlock angle"
    (the position of the gear, rather than of the cusp)."""
    unlock_force = checks.number(unlock_force, "operating_angle: unlock_force (N)")
    theta_s = checks.number(theta_s, "operating_angle: theta_s (rad)")
    theta_max = checks.number(theta_max, "operating_angle: theta_max (rad)")
    role = model.roles.unlock_force
    p = model.parameter_vector(base=p, **{model.roles.retraction_moment.name: 0.0})

    def excess(t, seed):            # unseeded: the unlock curve's states are far apart on this grid
        return role.value(model.static_state(t, p, free=role.name)[1]) - unlock_force, None

    found = statics.walk(excess, np.linspace(theta_s + 1e-4, theta_max, 40),
                         f"the operating angle at F_u = {unlock_force:g} N", skip=True)
    return float(found.roots[0][0]) if found.roots else None


def locked_region_edges(model, p: np.ndarray | None = None, theta_s: float | None = None) -> dict:
    """The unlock force at the two edges of the locked region: at theta_ov = +/-theta_s
    (side-stay straight, dtheta1/dtheta_ov = 0) the retraction moment drops out of the balance
    along the mechanism, so equilibrium there fixes the unlock force alone; approaching it, the
    fold moment goes to infinity."""
    role = model.roles.unlock_force
    p = model.parameter_vector(base=p, **{model.roles.retraction_moment.name: 0.0})
    model = model.at(p)
    theta_s = checks.optional_number(theta_s, "locked_region_edges: theta_s (rad)")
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
    try:
        x, pe = model.static_state(cusp.critical_unlock_angle - 4 * DEG, p, free=roles.retraction_moment.name)
    except GearError:           # e.g. 4 deg below the cusp is the straight side-stay: no start there
        return None
    prob = equilibrium_problem(model, x, pe)
    fp = cont.locate_fold(prob, x, pe, param=roles.retraction_moment.name)
    if not fp.converged:
        return None
    return fold_locus(model, fp)


#: the fold-locus scan of the cusp's start: from this far past the straight side-stay (rad; the
#: moment lines are singular at it), in steps of FOLD_LOCUS_STEP along the piece
FOLD_LOCUS_OFFSET = 4 * DEG
FOLD_LOCUS_STEP = 3 * DEG


def _fold_locus_guess(model, p, theta_s, side="above"):
    """A start for the cusp solve: the fold locus F_u(theta) = -a'/b' (``folds.moment_line``) on a
    coarse theta_ov grid walked out from the straight side-stay along the piece, over its stretch
    of one sign next to the locked band (past it the locus has poles where b' = 0), and its
    extremum there (a maximum above over-centre, a minimum below, as ``sweep.cusp``)."""
    sign = 1.0 if side == "above" else -1.0
    end = sign * closing_range(model)[0 if sign < 0 else 1] - 1 * DEG
    n = int(math.floor((end - theta_s - FOLD_LOCUS_OFFSET) / FOLD_LOCUS_STEP)) + 1
    if n < 1:
        raise NoEquilibriumError(f"no fold locus to start the cusp solve from: the {side} piece ends at theta_ov = "
                                 f"{math.degrees(sign * (end + 1 * DEG)):.2f} deg, within "
                                 f"{math.degrees(FOLD_LOCUS_OFFSET):g} deg of the straight side-stay")
    grid = sign * (theta_s + FOLD_LOCUS_OFFSET + FOLD_LOCUS_STEP * np.arange(n))
    best, seed, first = None, None, None
    for th in grid:
        try:
            line = moment_line(model, float(th), p, seed=seed)
        except (AssemblyError, np.linalg.LinAlgError):
            if best is not None:
                break
            seed = None
            continue
        seed = line.x[: model.nq]
        fu = line.fold_force()
        if not np.isfinite(fu) or (first is not None and np.sign(fu) != first):
            if best is not None:
                break
            continue
        first = np.sign(fu) if first is None else first
        if best is None or sign * fu > sign * best[1]:
            best = (th, fu)
    if best is None:
        raise NoEquilibriumError(f"no fold locus on the {side} piece to start the cusp solve from (theta_ov from "
                                 f"{math.degrees(grid[0]):.2f} to {math.degrees(grid[-1]):.2f} deg)")
    th, fu = best
    roles = model.roles
    return model.static_state(th, model.parameter_vector(base=p, **{roles.unlock_force.name: fu}),
                              free=roles.retraction_moment.name)


def _guess_at(model, p: np.ndarray, guess) -> tuple[np.ndarray, np.ndarray]:
    """A cusp guess moved to the design p: a guess only seeds.  It supplies the state and the two
    loads the cusp solve frees (retraction moment, unlock force); every other parameter is p's.
    A guess from another design (other parameters or geometry) has its state moved onto p's static
    states at its theta_ov (``statics.seed_state``), and a ``Cusp`` with sensitivities first has
    its force and angle predicted to first order in the parameters that changed."""
    roles = model.roles
    iF, iM = roles.unlock_force.index, roles.retraction_moment.index
    if isinstance(guess, Cusp):
        gx, gp = guess.x, guess.p
    else:
        try:
            gx, gp = guess
        except (TypeError, ValueError):
            raise InputError("critical_unlock: guess must be (x, p) or a Cusp") from None
    gx = checks.state(model, gx, "critical_unlock: guess x")
    gp = checks.parameters(model, gp, "critical_unlock: guess p")
    p0 = p.copy()
    p0[[iF, iM]] = gp[[iF, iM]]
    dp = p - gp
    dp[[iF, iM]] = 0.0
    if not np.any(dp):
        return gx, p0                   # the guess is of this design already
    theta = model.overcentre_angle(gx)
    if isinstance(guess, Cusp) and guess.sensitivity:
        # first order: F_uc and theta_ov,c of the guess's design moved along their sensitivities
        changed = [model.param_names[j] for j in np.flatnonzero(dp)]
        if all(n in guess.sensitivity and n in guess.angle_sensitivity for n in changed):
            fu = gp[iF] + sum(guess.sensitivity[n] * dp[model.param_index(n)] for n in changed)
            th = theta + sum(guess.angle_sensitivity[n] * dp[model.param_index(n)] for n in changed)
            if math.isfinite(fu) and math.isfinite(th) and fu > 0:
                p0[iF], theta = fu, th
    try:
        x, pm = model.static_state(theta, p0, free=roles.retraction_moment.name, seed=gx[: model.nq])
    except (GearError, np.linalg.LinAlgError):
        try:                            # the prediction does not assemble: the guess's own angle
            p0[iF] = gp[iF]
            x, pm = statics.seed_state(model, gx, p0, free=roles.retraction_moment.name)
        except (GearError, np.linalg.LinAlgError):
            return gx, p0               # Newton at p from the raw state
    return x, pm


def _check_asked(model, x: np.ndarray, p_solved: np.ndarray, p: np.ndarray, free, residual_norm: float,
                 what: str) -> None:
    """A solve seeded by a guess answers the question asked: the solved parameters equal the asked
    ones except the ``free`` ones, and x satisfies the equations there (``residual_norm``: the
    largest |F(x; p_solved)|, which the solver evaluated at its last point)."""
    keep = np.ones(len(p), bool)
    keep[[model.param_index(n) for n in free]] = False
    if not np.array_equal(p_solved[keep], p[keep]):
        j = int(np.flatnonzero(keep & (p_solved != p))[0])
        raise ConvergenceError(f"{what} was solved at {model.param_names[j]} = {p_solved[j]:.9g}, not at the "
                               f"asked {p[j]:.9g}")
    scale = max(1.0, float(np.abs(x[model.nq:]).max()))
    if not residual_norm <= 1e-6 * scale:
        raise ConvergenceError(f"{what} does not satisfy the equilibrium at the asked parameters (largest "
                               f"residual {residual_norm:.3g} for internal forces up to {scale:.3g} N)")
    model.check_solution(x, what)


def critical_unlock(model, p: np.ndarray | None = None, guess=None, theta_s: float | None = None,
                    side: str = "above", tol: float = 1e-10, max_iter: int = 30, null_vectors=None,
                    sensitivities: bool = True) -> Cusp:
    """The cusp of the fold locus on the above branch, by a direct Newton solve of the cusp's
    defining system (no tracing): the critical unlock force and angle, with the derivatives of
    both with respect to every other parameter (implicit function theorem).

    ``guess`` = (x, p) of a nearby state, or a ``Cusp`` (e.g. the previous design's cusp), only
    seeds the solve: the cusp is solved at ``p``, the guess's state moved to p's design
    (``_guess_at``); if None a coarse fold-locus scan supplies one.  ``max_iter``, ``null_vectors``
    = (v, w) of a nearby cusp and ``sensitivities=False`` (no derivatives: the Cusp's
    sensitivities are empty) are ``continuation.locate_cusp``'s, for many solves of nearby gears."""
    roles = model.roles
    M, F = roles.retraction_moment.name, roles.unlock_force.name
    p = model.parameter_vector(base=p)
    model = model.at(p)
    if side not in ("above", "below"):
        raise GearError(f"critical_unlock: side = {str(side)[:20]!r} must be 'above' or 'below'")
    tol = checks.positive(tol, "critical_unlock: tol")
    if guess is not None:
        guess = _guess_at(model, p, guess)
    if guess is None:
        theta_s = checks.optional_number(theta_s, "critical_unlock: theta_s (rad)")
        theta_s = structural_angle(model) if theta_s is None else theta_s
        guess = _fold_locus_guess(model, p, theta_s, side)
    x0, p0 = guess
    prob = equilibrium_problem(model, x0, p0)
    n0 = sum(prob.counts())
    v, w = (None, None) if null_vectors is None else null_vectors
    cp = cont.locate_cusp(prob, x0, p0, params=(M, F), tol=tol, max_iter=max_iter, v_guess=v,
                          w_guess=w, sensitivities=sensitivities)
    if not cp.converged:
        raise ConvergenceError(f"the cusp solve did not converge ({cp.message}): no cusp near the guess "
                               f"at {F} = {p0[roles.unlock_force.index]:.1f} N")
    pv = prob.p_vector(cp.p)
    _check_asked(model, cp.x, pv, p, (M, F), cp.residual_norm, "the cusp")
    if not sensitivities:
        return Cusp(float(cp.p[F]), float(model.overcentre_angle(cp.x)), float(cp.p[M]), side, cp.x, pv,
                    iterations=cp.iterations, evaluations=sum(prob.counts()) - n0 + 1)
    # the equilibrium's dependence on each parameter, from one Jacobian: those it does not
    # depend on have no sensitivity
    _, Jp = model.jacobian(cp.x, pv)
    grad = model.overcentre_gradient()
    sens, asens = {}, {}
    for name in model.param_names:
        col = Jp[:, model.param_index(name)]
        # no dependence: no sensitivity; a NaN column is a geometric parameter not differentiated
        if name in (M, F) or name not in cp.sensitivities or not np.any(col) or not np.all(np.isfinite(col)):
            continue
        sens[name] = float(cp.sensitivity(name)[F])
        asens[name] = float(grad @ cp.dx(name)[: model.nq])
    # a geometric parameter left out (its dF/dp column NaN: not differentiated) says so when asked for
    missing = [n for n in getattr(model, "geometric_parameters", ()) if n not in sens]
    sens = Sensitivities(sens, missing, "sensitivity of F_uc")
    asens = Sensitivities(asens, missing, "angle sensitivity")
    return Cusp(float(cp.p[F]), float(model.overcentre_angle(cp.x)), float(cp.p[M]), side, cp.x, pv,
                sens, asens, cp.iterations, sum(prob.counts()) - n0 + 1)
