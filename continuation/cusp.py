"""Cusp points: direct Newton on the cusp defining system and IFT sensitivities.

Unknowns ``y = (x, p1, p2)``; equations

    F(x, p) = 0,   g(x, p) = 0  (fold, see `folds`),   kappa(x, p) = 0,

with ``kappa = Q / N``, ``Q = w.F_xx(v, v)`` the fold's quadratic coefficient
and ``N = |v|^2 |w|`` a normalisation (v, w from the bordered solves of
`folds`); kappa vanishes at a cusp.  The F and g rows of the Jacobian are those
of the fold system.  The kappa row is ``dQ / N`` (the ``Q dN`` term vanishes at
the solution, so Newton stays quadratic and the IFT sensitivities are exact),
with, for every unknown or parameter y_j (unit vector e_j) at once,

    dQ_j = w.F_xxx(v, v, e_j) + 2 w.F_xx(v, dv_j) + dw_j.F_xx(v, v).

The last two terms need no third derivatives and no dv_j, dw_j one by one.
With M = [[J, b], [c^T, 0]] (frozen borders), differentiating
``M [v; g] = [0; 1]`` and ``M^T [w; h] = [0; 1]`` gives
``[dv_j; .] = -M^{-1} [F_xx(v, e_j); 0]`` and
``[dw_j; .] = -M^{-T} [F_xx(e_j, .)^T w; 0]``, so

    dw_j.F_xx(v, v)   = -w.F_xx(u, e_j),   M   [u; mu]    = [F_xx(v, v); 0],
    w.F_xx(v, dv_j)   = -a.F_xx(v, e_j),   M^T [a; alpha] = [F_xx(v, .)^T w; 0],

i.e. one directional derivative of the Jacobians along u, and one matrix-vector
product with the derivative along v the fold rows already have.  The third
derivative term for all j is a second difference of the Jacobians along v
(`derivatives.second_derivative_along`).  A full evaluation of the system takes
7 Jacobian points (the centre, a pair along v for the first difference, a pair
along v for the second, a pair along u) and one residual, whatever the number of
parameters; the sensitivities' right-hand sides share the Newton update's
factorisation.

`locate_cusp` evaluates the system in full only where it must: at the start, and
at the point it returns (the sensitivities).  In between, a cheap iteration (the
centre and the pair along v: 3 Jacobian points) keeps the two curvature parts of
the kappa row from the last full evaluation, corrected along each step by a
Broyden update of that row alone (the F and g rows and H are exact, so the
iteration converges to the same point; the rate is superlinear).  A point whose
update is within tol is the answer itself: its residual, null vectors and
sensitivities are those of the point returned, with no further iteration to
confirm it; the full evaluation there is scheduled when the last contraction
predicts the update within tol, and a prediction that fails only iterates on.
Without sensitivities no full evaluation follows the first: the update within
tol is taken and the residual evaluated at the point returned.

A far start (``far_start``: another design's cusp at the new design's parameters,
whose first step is the whole design change) would leave the kept curvature off
by that step, and the cheap iterations would contract by only about as much each
(1/40 per iteration for a spring 50 N/m stiffer on the bundled gear: five of them).
There every iteration before the answer reads the curvature at its own point,
coarsely: the second difference along v from the first difference's pair (its
rounding, ~eps / step^2, ~6e-6 of the row, slows Newton's quadratic rate only near
the answer) and the pair along u, 5 Jacobian points; the answer is evaluated in full.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from .derivatives import derivative_along, second_derivative_along
from .errors import InputError
from .folds import FoldSystem, SolvedPoint, fold_system, null_guess
from .problem import Problem

__all__ = ["CuspPoint", "CuspSystem", "locate_cusp", "cusp_system"]

#: the slowest contraction per step a coarse curvature (`cusp_system`'s ``coarse``) allows near the
#: answer, for predicting the step within tol: its second difference's rounding, ~1e-5 of the
#: kappa row, slows Newton's quadratic rate to about this (measured: 5e-5 on the bundled gear)
COARSE_RATE = 1e-4


@dataclass(repr=False)
class CuspPoint(SolvedPoint):
    """Result of `locate_cusp`.

    ``sensitivity(q)`` -> ``{p1: dp1/dq, p2: dp2/dq}`` and ``dx(q)`` the state's
    derivative for every other parameter q (see `SolvedPoint`).
    """

    x: np.ndarray
    p: dict
    params: tuple
    v: np.ndarray
    w: np.ndarray
    converged: bool
    message: str
    iterations: int
    residual_norm: float
    sensitivities: dict = field(default_factory=dict)
    _dx: dict = field(default_factory=dict)

    label = "CP"
    kind = "cusp"
    solver = "locate_cusp"

    @property
    def dparams(self) -> dict:
        """Deprecated alias of ``sensitivities`` (same content: q -> {p1: , p2: })."""
        warnings.warn("CuspPoint.dparams is deprecated; use sensitivities", DeprecationWarning, stacklevel=2)
        return self.sensitivities


@dataclass
class CuspSystem:
    """The cusp system at one point: residual ``H`` (n+2), Jacobian ``D`` (n+2, n+2)
    with respect to (x, p1, p2), and ``Hq`` (n+2, len(others)) with respect to the
    other parameters asked for.  ``fold`` is the fold system it was built on.
    ``dQ`` is the gradient of Q = w.F_xx(v,v) over (x, p1, p2, others), the sum
    of its three parts (module docstring): ``dQ_fxxx`` = w.F_xxx(v, v, .),
    ``dQ_dv`` = 2 w.F_xx(v, dv) and ``dQ_dw`` = dw.F_xx(v, v)."""

    H: np.ndarray
    D: np.ndarray
    Hq: np.ndarray
    fold: FoldSystem
    dQ: np.ndarray
    dQ_fxxx: np.ndarray
    dQ_dv: np.ndarray
    dQ_dw: np.ndarray
    N: float


def _unit(a: np.ndarray) -> np.ndarray:
    """a / |a|, |a| as np.linalg.norm computes it (the root of a.a), without its checks: the cusp
    iteration normalises its borders and null vectors at every step."""
    return a / math.sqrt(a @ a)


def cusp_system(prob: Problem, x, p, ks, b, c, others=(), J=None, curvature=None,
                coarse: bool = False) -> CuspSystem:
    """Evaluate the cusp system and its derivatives at (x, p) (see the module docstring).

    ``ks = (k1, k2)`` are the indices of the cusp's two parameters, ``others``
    those of parameters whose IFT columns are wanted; ``J`` may pass F_x at (x, p).
    ``curvature = (dQ_fxxx, dQ_dw)`` of an earlier evaluation nearby (over x, p1, p2:
    no ``others``) stands in for those two parts of the kappa row: the second
    difference along v and the difference along u (4 of the 7 Jacobian points) are
    then skipped.  H is still exact; only the kappa row of D is approximate, by
    O(distance to that evaluation), which a Newton iteration far from the answer
    can afford and the final one (the sensitivities) cannot.
    ``coarse`` reads the curvature at this point from 5 Jacobian points instead of 7:
    the second difference along v from the first difference's pair (rounding ~6e-6
    relative with an analytic Jacobian: a Newton row's accuracy, not the
    sensitivities', so no ``others`` either).
    """
    n = prob.n
    if (coarse or curvature is not None) and len(others):
        raise InputError("cusp_system: a curvature kept or read coarsely has no columns for other parameters")
    cols = np.array(list(ks) + list(others), dtype=np.intp)
    d = fold_system(prob, x, p, b, c, cols, J=J, coarse_second=coarse)
    v, w = d.v, d.w
    N = float(v @ v) * math.sqrt(w @ w)
    a, _ = d.bordered.solve(-d.gx, transposed=True)          # -gx = F_xx(v, .)^T w
    from_dv = -2.0 * np.concatenate([a @ d.dJ, a @ d.dJp])
    if curvature is None:
        if coarse:
            d2J, d2Jp = d.d2J, d.d2Jp
        else:
            d2J, d2Jp = second_derivative_along(prob, x, p, v, cols, d.J, d.Jp)
        third = np.concatenate([w @ d2J, w @ d2Jp])
        u, _ = d.bordered.solve(d.Fxx_vv)
        duJ, duJp = derivative_along(prob, x, p, u, cols)
        from_dw = -np.concatenate([w @ duJ, w @ duJp])
    else:
        third, from_dw = (np.asarray(t, dtype=float)[: n + 2] for t in curvature)
    dQ = third + from_dv + from_dw
    H = np.empty(n + 2)
    H[:n], H[n], H[n + 1] = d.F, d.g, float(w @ d.Fxx_vv) / N
    D = np.empty((n + 2, n + 2))
    D[:n, :n], D[:n, n:] = d.J, d.Jp[:, :2]
    D[n, :n], D[n, n:] = d.gx, d.gp[:2]
    D[n + 1] = dQ[: n + 2] / N
    Hq = np.empty((n + 2, len(others)))
    Hq[:n] = d.Jp[:, 2:]
    Hq[n] = d.gp[2:]
    Hq[n + 1] = dQ[n + 2:] / N
    return CuspSystem(H=H, D=D, Hq=Hq, fold=d, dQ=dQ, dQ_fxxx=third, dQ_dv=from_dv, dQ_dw=from_dw, N=N)


def locate_cusp(prob: Problem, x_guess, p_guess=None, params=None, tol: float = 1e-10,
                max_iter: int = 30, v_guess=None, w_guess=None, sensitivities: bool = True,
                far_start: bool = False) -> CuspPoint:
    """Newton on the cusp defining system from a nearby guess (no tracing).

    ``params = (p1, p2)`` are the two parameters that move; ``tol`` bounds the
    scaled Newton update at the point returned.  ``sensitivities=False`` skips the
    implicit-function derivatives in the other parameters (no full evaluation of the
    system at the answer: for many solves that need only the point).  ``far_start``
    (e.g. the cusp of another design at the new design's parameters: the first step is
    the design change) reads the curvature afresh at every point, coarsely
    (`cusp_system`'s ``coarse``: 5 Jacobian points), until Newton's quadratic rate
    predicts the answer, which is evaluated in full: a curvature kept from the start
    would be off by the whole first step, and the cheap iterations would contract by only
    about that much each.  Returns a `CuspPoint` (never raises on failure)."""
    if params is None or len(params) != 2:
        raise InputError("locate_cusp needs params=(p1, p2)")
    ks = (prob.param_index(params[0]), prob.param_index(params[1]))
    if ks[0] == ks[1]:
        raise InputError("params must be two different parameters")
    n, m = prob.n, prob.m
    p = prob.p_vector(p_guess).copy()
    x = np.array(x_guess, dtype=float)
    if x.shape != (n,) or not np.all(np.isfinite(x)):
        raise InputError(f"x_guess must be a finite array of shape ({n},)")
    J0 = None
    if v_guess is None or w_guess is None:
        J0 = prob.jac_x(x, p)
        v0, w0 = null_guess(J0)
    if v_guess is not None:
        v0 = np.asarray(v_guess, dtype=float)
    if w_guess is not None:
        w0 = np.asarray(w_guess, dtype=float)
    b, c = _unit(w0), _unit(v0)
    S = np.concatenate([prob.x_scale, prob.p_scale[list(ks)]])
    others = [j for j in range(m) if j not in ks] if sensitivities else []
    converged, msg, it = False, f"no convergence in {max_iter} iterations", 0
    # each iteration's curvature: "full" (7 Jacobian points, with the sensitivities' columns),
    # "kept" (the last full one's, 3 points) or "coarse" (this point's, 5 points)
    curvature, mode, last = None, "coarse" if far_start else "full", None
    for it in range(1, max_iter + 1):
        full = mode == "full"
        cs = cusp_system(prob, x, p, ks, b, c, others if full else (), J=J0 if it == 1 else None,
                         curvature=curvature if mode == "kept" else None, coarse=mode == "coarse")
        if not (np.isfinite(cs.H).all() and np.isfinite(cs.D).all()):
            msg = "non-finite values in the cusp system"
            break
        if mode == "kept":
            # the stale curvature corrected along the last step (a Broyden update of the kappa row
            # alone; the other rows are exact): the trapezoid secant kappa_new - kappa_old =
            # (row_old + row_new) . step / 2 holds exactly after it
            r = 2.0 * (cs.H[n + 1] - kappa) - (row + cs.D[n + 1]) @ step
            corr = r / float(step_hat @ step_hat) * step_hat / S
            cs.D[n + 1] += corr
            curvature = (curvature[0], curvature[1] + corr * cs.N)
        try:
            # one factorisation for the Newton update and every sensitivity column
            sol = np.linalg.solve(cs.D * S, -np.column_stack([cs.H, cs.Hq]))
        except np.linalg.LinAlgError:
            msg = "singular cusp-system Jacobian"
            break
        dyh = sol[:, 0]
        size = float(np.abs(dyh).max())
        converged = size <= tol and (full or not sensitivities)
        if converged and sensitivities:
            # this point is the answer (its update is within tol): its residual, null vectors and
            # sensitivities are of the point returned
            msg = f"converged in {it} iterations"
            break
        step_hat, step = dyh, S * dyh
        kappa, row = cs.H[n + 1], cs.D[n + 1].copy()
        x = x + step[:n]
        p[ks[0]] += step[n]
        p[ks[1]] += step[n + 1]
        if converged:
            # the point only: the last update (at most tol) taken, and the equilibrium residual there
            # (one evaluation); the null vectors are the last iterate's
            msg = f"converged in {it} iterations"
            break
        b, c = _unit(cs.fold.w), _unit(cs.fold.v)
        if full:
            curvature = (cs.dQ_fxxx[: n + 2], cs.dQ_dw[: n + 2])
        # the next update, predicted from the last two (the last contraction again: Broyden's
        # superlinear and Newton's quadratic rates beat it): within tol, the next point is the
        # answer, evaluated in full when sensitivities are wanted; a cheap iteration that contracted
        # less than tenfold (the kept curvature too far off) refreshes it
        if mode == "coarse":
            # this point's curvature at every step: Newton's quadratic rate, e_next = (e / e_last^2) e^2,
            # but no faster than COARSE_RATE (the coarse row's own error)
            predicted = size if last is None else max(size ** 3 / last ** 2, COARSE_RATE * size)
            mode = "full" if sensitivities and predicted <= tol else "coarse"
        else:
            predicted = size if last is None else size * size / last
            full = (sensitivities and predicted <= tol) or (not full and last is not None and size > 0.1 * last)
            mode = "full" if full else "kept"
        last = size
    d = cs.fold
    F = prob.residual(x, p) if converged and not sensitivities else cs.H[:n]
    rn = float(np.max(np.abs(F))) if np.all(np.isfinite(F)) else float("inf")
    cp = CuspPoint(x=x.copy(), p=prob.p_dict(p), params=tuple(params),
                   v=_unit(d.v), w=_unit(d.w),
                   converged=converged and np.isfinite(rn), message=msg, iterations=it, residual_norm=rn)
    if cp.converged and others:
        dy = S[:, None] * sol[:, 1:]
        for col, j in enumerate(others):
            name = prob.param_names[j]
            cp.sensitivities[name] = {params[0]: float(dy[n, col]), params[1]: float(dy[n + 1, col])}
            cp._dx[name] = dy[:n, col].copy()
    return cp
