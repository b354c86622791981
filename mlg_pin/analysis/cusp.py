"""The critical unlock force: the cusp of the fold locus on the above branch, solved directly.

``critical_unlock`` is a Newton solve of the cusp's defining system (no tracing), started from a
guess (a nearby state, another design's cusp) or from a coarse fold-locus scan, with the
implicit-function derivatives of the critical force and angle in every other parameter.  Its
own module so that the nearby-gear solver (``nearby``) and the unlock cases (``unlock``, which
seed their lock through ``nearby``) both build on it without an import circle.
"""
from __future__ import annotations

import math

import numpy as np

import continuation as cont

from ..errors import AssemblyError, ConvergenceError, GearError, InputError, NoEquilibriumError
from ..model import checks
from ..units import DEG
from .branches import closing_range, structural_angle
from .folds import Cusp, Sensitivities, moment_line
from .problems import equilibrium_problem


#: the fold-locus scan of the cusp's start: from this far past the straight side-stay (rad; the
#: moment lines are singular at it), in steps of FOLD_LOCUS_STEP along the piece
FOLD_LOCUS_OFFSET = 4 * DEG
FOLD_LOCUS_STEP = 3 * DEG


def _fold_locus_guess(model, p, theta_s, side="above", seed=None):
    """A start for the cusp solve: the fold locus F_u(theta) = -a'/b' (``folds.moment_line``) on a
    coarse theta_ov grid walked out from the straight side-stay along the piece, over its stretch
    of one sign next to the locked band (past it the locus has poles where b' = 0), and its
    extremum there (a maximum above over-centre, a minimum below, as ``sweep.cusp``).  ``seed``: the
    configuration the walk starts from (a locked state's: the piece of its end of the stroke)."""
    sign = 1.0 if side == "above" else -1.0
    end = sign * closing_range(model)[0 if sign < 0 else 1] - 1 * DEG
    n = int(math.floor((end - theta_s - FOLD_LOCUS_OFFSET) / FOLD_LOCUS_STEP)) + 1
    if n < 1:
        raise NoEquilibriumError(f"no fold locus to start the cusp solve from: the {side} piece ends at theta_ov = "
                                 f"{math.degrees(sign * (end + 1 * DEG)):.2f} deg, within "
                                 f"{math.degrees(FOLD_LOCUS_OFFSET):g} deg of the straight side-stay")
    grid = sign * (theta_s + FOLD_LOCUS_OFFSET + FOLD_LOCUS_STEP * np.arange(n))
    best, first, start = None, None, seed
    for th in grid:
        try:
            line = moment_line(model, float(th), p, seed=seed)
        except (AssemblyError, np.linalg.LinAlgError):
            if best is not None:
                break
            seed = start            # (the walk's start: its end of the stroke)
            continue
        seed = line.x[: model.nq]
        fu = line.fold_force()
        if not np.isfinite(fu) or (first is not None and np.sign(fu) != first):
            if best is not None:
                break
            continue
        first = np.sign(fu) if first is None else first
        if best is None or sign * fu > sign * best[1]:
            best = (th, fu, seed)
    if best is None:
        raise NoEquilibriumError(f"no fold locus on the {side} piece to start the cusp solve from (theta_ov from "
                                 f"{math.degrees(grid[0]):.2f} to {math.degrees(grid[-1]):.2f} deg)")
    th, fu, at = best
    roles = model.roles
    # a seeded walk's guess on its own end of the stroke (the zero pose's assembly may be the other)
    return model.static_state(th, model.parameter_vector(base=p, **{roles.unlock_force.name: fu}),
                              free=roles.retraction_moment.name, seed=None if start is None else at)


def _guess_at(model, p: np.ndarray, guess) -> tuple[np.ndarray, np.ndarray, bool]:
    """A cusp guess moved to the design p: a guess only seeds.  It supplies the state and the two
    loads the cusp solve frees (retraction moment, unlock force); every other parameter is p's.
    A state (x, p_guess) of another design (other parameters or geometry) seeds the solve as it is,
    at p: the cusp solve's first Newton step is its move to p's design (to first order, the
    implicit-function prediction), restoring the loop closures of a new geometry with the rest;
    the third value, True, says so (a far start for ``continuation.locate_cusp``: the curvature
    is read afresh along the way).  A ``Cusp`` with sensitivities has its force and angle
    predicted to first order in the parameters that changed, and its state moved onto p's static
    state at that angle (``model.static_state``: the predicted force, the moment freed)."""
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
        return gx, p0, False            # the guess is of this design already
    if not (isinstance(guess, Cusp) and guess.sensitivity):
        return gx, p0, True             # a state of another design
    # first order: F_uc and theta_ov,c of the guess's design moved along their sensitivities
    changed = [model.param_names[j] for j in np.flatnonzero(dp)]
    if not all(n in guess.sensitivity and n in guess.angle_sensitivity for n in changed):
        return gx, p0, True
    fu = gp[iF] + sum(guess.sensitivity[n] * dp[model.param_index(n)] for n in changed)
    th = model.overcentre_angle(gx) + sum(guess.angle_sensitivity[n] * dp[model.param_index(n)] for n in changed)
    if not (math.isfinite(fu) and math.isfinite(th) and fu > 0):
        return gx, p0, True
    p0[iF] = fu
    try:
        return (*model.static_state(th, p0, free=roles.retraction_moment.name, seed=gx[: model.nq]), False)
    except (GearError, np.linalg.LinAlgError):
        p0[iF] = gp[iF]                 # the prediction does not assemble: Newton at p from the state
        return gx, p0, True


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
                    sensitivities: bool = True, seed: np.ndarray | None = None) -> Cusp:
    """The cusp of the fold locus on the above branch, by a direct Newton solve of the cusp's
    defining system (no tracing): the critical unlock force and angle, with the derivatives of
    both with respect to every other parameter (implicit function theorem).

    ``guess`` = (x, p) of a nearby state, or a ``Cusp`` (e.g. the previous design's cusp), only
    seeds the solve: the cusp is solved at ``p``, the guess's state moved to p's design
    (``_guess_at``); if None a coarse fold-locus scan supplies one.  ``max_iter``, ``null_vectors``
    = (v, w) of a nearby cusp and ``sensitivities=False`` (no derivatives: the Cusp's
    sensitivities are empty) are ``continuation.locate_cusp``'s, for many solves of nearby gears.
    ``seed``: without a guess, the configuration the fold-locus scan starts from (a locked state's,
    ``analysis.locks``), else the zero pose."""
    roles = model.roles
    M, F = roles.retraction_moment.name, roles.unlock_force.name
    p = model.parameter_vector(base=p)
    model = model.at(p)
    if side not in ("above", "below"):
        raise InputError(f"critical_unlock: side = {str(side)[:20]!r} must be 'above' or 'below'")
    tol = checks.positive(tol, "critical_unlock: tol")
    far = False
    if guess is not None:
        *guess, far = _guess_at(model, p, guess)
    if guess is None:
        theta_s = checks.optional_number(theta_s, "critical_unlock: theta_s (rad)")
        theta_s = structural_angle(model) if theta_s is None else theta_s
        guess = _fold_locus_guess(model, p, theta_s, side, seed=seed)
    x0, p0 = guess
    prob = equilibrium_problem(model, x0, p0)
    n0 = sum(prob.counts())
    v, w = (None, None) if null_vectors is None else null_vectors
    cp = cont.locate_cusp(prob, x0, p0, params=(M, F), tol=tol, max_iter=max_iter, v_guess=v,
                          w_guess=w, sensitivities=sensitivities, far_start=far)
    if not cp.converged:
        raise ConvergenceError(f"the cusp solve did not converge ({cp.message}): no cusp near the guess "
                               f"at {F} = {p0[roles.unlock_force.index]:.1f} N")
    pv = prob.p_vector(cp.p)
    _check_asked(model, cp.x, pv, p, (M, F), cp.residual_norm, "the cusp")
    if not sensitivities:
        return Cusp(float(cp.p[F]), float(model.overcentre_angle(cp.x)), float(cp.p[M]), side, cp.x, pv,
                    iterations=cp.iterations, evaluations=sum(prob.counts()) - n0 + 1)
    # a parameter the equilibrium does not depend on has an exactly zero right-hand side in the
    # implicit-function solve, so exactly zero derivatives: no sensitivity; a NaN one is a geometric
    # parameter not differentiated (its dF/dp column NaN)
    grad = model.overcentre_gradient()
    sens, asens = {}, {}
    for name in model.param_names:
        if name in (M, F) or name not in cp.sensitivities:
            continue
        dx, d = cp.dx(name), cp.sensitivities[name]
        if not (np.isfinite(dx).all() and math.isfinite(d[F]) and math.isfinite(d[M])):
            continue
        if not (dx.any() or d[F] or d[M]):
            continue
        sens[name] = float(d[F])
        asens[name] = float(grad @ dx[: model.nq])
    # a geometric parameter left out (its dF/dp column NaN: not differentiated) says so when asked for
    missing = [n for n in getattr(model, "geometric_parameters", ()) if n not in sens]
    sens = Sensitivities(sens, missing, "sensitivity of F_uc")
    asens = Sensitivities(asens, missing, "angle sensitivity")
    return Cusp(float(cp.p[F]), float(model.overcentre_angle(cp.x)), float(cp.p[M]), side, cp.x, pv,
                sens, asens, cp.iterations, sum(prob.counts()) - n0 + 1)
