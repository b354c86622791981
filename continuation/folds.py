"""Folds (limit points): the minimally augmented defining system, its direct
solver and implicit-function-theorem sensitivities.

Defining system (Govaerts' minimally augmented form): unknowns ``(x, p_k)``,

    F(x, p) = 0,     g(x, p) = 0,   where   [[J, b], [c^T, 0]] [v; g] = [0; 1].

``g`` vanishes exactly where ``J = F_x`` is singular.  With the adjoint
``[[J^T, c], [b^T, 0]] [w; h] = [0; 1]`` its gradient is ``dg/dz = -w^T J_z v``,
computed by central differences of the Jacobian along ``v`` (one extra pair of
Jacobian evaluations, see `derivatives`).  The borders b, c are reset to the
latest null vectors each iteration, which keeps the bordered matrix well
conditioned without changing the zero set of g.

This module is the bottom of the fold/cusp stack: `cusp`, `fold_curve` and
`special_points` import it, it imports none of them.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from .derivatives import derivative_along, jacobians
from .errors import ConvergenceError, InputError
from .newton import BorderedSystem
from .problem import Problem, fmt

__all__ = ["FoldPoint", "FoldSystem", "locate_fold", "fold_system"]


def null_guess(J):
    """Right and left singular vectors of the smallest singular value of J."""
    U, s, Vt = np.linalg.svd(J)
    return Vt[-1].copy(), U[:, -1].copy()


@dataclass
class FoldSystem:
    """The fold system and its derivatives at one point (borders b, c fixed).

    ``Jp``, ``gp`` and ``dJp`` hold the parameter columns asked for, in that order.
    """

    F: np.ndarray                 # residual (n,)
    J: np.ndarray                 # F_x (n, n)
    Jp: np.ndarray                # F_p columns (n, len(cols))
    v: np.ndarray                 # right null vector estimate, c.v = 1
    w: np.ndarray                 # left null vector estimate, b.w = 1
    g: float                      # fold test function
    gx: np.ndarray                # dg/dx = -w.F_xx(v, .)
    gp: np.ndarray                # dg/dp for the columns
    Fxx_vv: np.ndarray            # F_xx(v, v)
    dJ: np.ndarray                # F_xx(v, .) as a matrix
    dJp: np.ndarray               # F_xp(v, .) for the columns
    bordered: BorderedSystem      # LU of [[J, b], [c^T, 0]], reused by the cusp system
    d2J: np.ndarray | None = None     # F_xxx(v, v, .) from dJ's pair, if asked (``coarse_second``)
    d2Jp: np.ndarray | None = None    # F_xxp(v, v, .) for the columns, likewise

    def finite(self) -> bool:
        return bool(np.all(np.isfinite(self.F)) and np.isfinite(self.g) and np.all(np.isfinite(self.gx)))


def fold_system(prob: Problem, x, p, b, c, cols, J=None, coarse_second: bool = False) -> FoldSystem:
    """Evaluate the fold system and its first derivatives at (x, p).

    ``cols`` are the parameter indices whose derivatives are wanted; ``J`` may
    pass F_x at (x, p) when the caller already has it (it is then not re-evaluated).
    ``coarse_second`` also keeps the second difference along v from the same pair
    (``derivatives.derivative_along``: for a Newton row, not for sensitivities).
    """
    if J is None:
        J, Jp = jacobians(prob, x, p, cols)
    else:
        Jp = prob.jac_p(x, p, cols) if len(cols) else np.zeros((prob.n, 0))
    F = prob.residual(x, p)               # after the Jacobians: a model evaluating both at once has F
    bs = BorderedSystem(J, b, c)
    v, g, w, _ = bs.null_vectors()        # inf/NaN if M is singular: callers check finite()
    d2J = d2Jp = None
    if coarse_second:
        dJ, dJp, d2J, d2Jp = derivative_along(prob, x, p, v, cols, J, Jp)
    else:
        dJ, dJp = derivative_along(prob, x, p, v, cols)
    gx = dJ.T @ w
    Fxx_vv = dJ @ v
    gp = w @ dJp if len(cols) else np.zeros(0)
    return FoldSystem(F=F, J=J, Jp=Jp, v=v, w=w, g=float(g), gx=-gx, gp=-gp, Fxx_vv=Fxx_vv,
                      dJ=dJ, dJp=dJp, bordered=bs, d2J=d2J, d2Jp=d2Jp)


class SolvedPoint:
    """What `FoldPoint` and `CuspPoint` share: a summary, sensitivities, failure handling.

    ``sensitivities[q]`` is ``{param: d param / d q}`` for each of the point's
    own parameters (``params``) and every other parameter q; ``dx(q)`` is the
    matching derivative of the state.  Both come from the implicit function
    theorem applied to the defining system at the solution.
    """

    label = ""
    solver = ""

    def sensitivity(self, other: str) -> dict:
        """``{param: d param / d other}`` for the point's own parameters."""
        if other not in self.sensitivities:
            if other in self.params:
                raise InputError(f"{other!r} is one of the {self.label}'s own parameters {self.params}")
            raise InputError(f"no sensitivity for {other!r}; available: {list(self.sensitivities)}")
        return dict(self.sensitivities[other])

    def dx(self, other: str) -> np.ndarray:
        """d x / d other: how the state at the point moves with parameter ``other``."""
        self.sensitivity(other)            # same errors for an unknown name
        return self._dx[other]

    def raise_if_failed(self):
        if not self.converged:
            raise ConvergenceError(f"{self.solver}: {self.message}")
        return self

    def _status(self) -> str:
        if self.converged:
            return f"converged in {self.iterations} iterations, |F| = {self.residual_norm:.3g}"
        return f"NOT converged ({self.message})"

    def __repr__(self) -> str:
        at = ", ".join(f"{k} = {fmt(self.p[k])}" for k in self.params)
        return f"{type(self).__name__}({self.label} at {at}; {self._status()})"

    def __str__(self) -> str:
        own = ", ".join(self.params)
        lines = [f"{self.label} ({self.kind}) in {own}: {self._status()}",
                 " at " + ", ".join(f"{k} = {fmt(self.p[k])}" for k in self.params)]
        others = [k for k in self.p if k not in self.params]
        if others:
            lines.append(" other parameters: " + ", ".join(f"{k} = {fmt(self.p[k])}" for k in others))
        lines += self._extra_lines()
        if self.sensitivities:
            lines.append(f" sensitivities d({own})/dq:")
            for q, d in self.sensitivities.items():
                lines.append(f"  {q}: " + ", ".join(f"{k} = {fmt(v)}" for k, v in d.items()))
        return "\n".join(lines)

    def _extra_lines(self) -> list:
        return []


@dataclass(repr=False)
class FoldPoint(SolvedPoint):
    """Result of `locate_fold`.

    ``v`` (|v| = 1) / ``w`` are the right / left null vectors of F_x, and
    ``quadratic_coefficient = w.F_xx(v,v) / w.F_p``.  ``sensitivity(q)`` is
    ``{param: d p_fold / d q}`` and ``dx(q)`` the fold state's derivative, for
    every other parameter q (see `SolvedPoint`).
    """

    x: np.ndarray
    p: dict
    param: str
    v: np.ndarray
    w: np.ndarray
    quadratic_coefficient: float
    converged: bool
    message: str
    iterations: int
    residual_norm: float
    g: float = float("nan")
    sensitivities: dict = field(default_factory=dict)
    _dx: dict = field(default_factory=dict)

    label = "LP"
    kind = "fold"
    solver = "locate_fold"

    @property
    def params(self) -> tuple:
        return (self.param,)

    @property
    def a(self):
        return self.quadratic_coefficient

    @property
    def dparam(self) -> dict:
        """Deprecated: ``{q: d p_fold / d q}``; use ``sensitivity(q)[param]``."""
        warnings.warn("FoldPoint.dparam is deprecated; use sensitivities[q][param]",
                      DeprecationWarning, stacklevel=2)
        return {q: d[self.param] for q, d in self.sensitivities.items()}

    def _extra_lines(self):
        return [f" quadratic coefficient w.F_xx(v,v)/w.F_p = {fmt(self.quadratic_coefficient)}"]


def locate_fold(prob: Problem, x_guess, p_guess=None, param: str = None, tol: float = 1e-10,
                max_iter: int = 25, v_guess=None, w_guess=None) -> FoldPoint:
    """Newton on the minimally augmented fold system from a nearby guess.

    ``tol`` bounds the last Newton update in scaled units (x / x_scale,
    p / p_scale); with quadratic convergence the fold is then far more accurate.
    Never raises on non-convergence: check ``converged`` or ``raise_if_failed()``.
    """
    if param is None:
        raise InputError("locate_fold needs param= (the fold's parameter name)")
    k = prob.param_index(param)
    n = prob.n
    p = prob.p_vector(p_guess).copy()
    x = np.array(x_guess, dtype=float)
    if x.shape != (n,) or not np.all(np.isfinite(x)):
        raise InputError(f"x_guess must be a finite array of shape ({n},)")
    S = np.concatenate([prob.x_scale, [prob.p_scale[k]]])
    try:
        J0 = prob.jac_x(x, p)
        v0, w0 = null_guess(J0)
    except (np.linalg.LinAlgError, ValueError) as exc:
        return _failed(prob, x, p, param, f"bad start: {exc}", 0)
    if v_guess is not None and np.linalg.norm(v_guess) > 0:
        v0 = np.asarray(v_guess, dtype=float)
    if w_guess is not None and np.linalg.norm(w_guess) > 0:
        w0 = np.asarray(w_guess, dtype=float)
    b, c = w0 / np.linalg.norm(w0), v0 / np.linalg.norm(v0)
    msg, it, converged = "", 0, False
    G = np.empty(n + 1)
    for it in range(1, max_iter + 1):
        # The first iteration is at the guess, whose Jacobian the null guess used.
        d = fold_system(prob, x, p, b, c, [k], J=J0 if it == 1 else None)
        if not d.finite():
            msg = "non-finite values in the fold system"
            break
        G[:n], G[n] = d.F, d.g
        DG = np.empty((n + 1, n + 1))
        DG[:n, :n], DG[:n, n] = d.J, d.Jp[:, 0]
        DG[n, :n], DG[n, n] = d.gx, d.gp[0]
        try:
            dyh = np.linalg.solve(DG * S, -G)
        except np.linalg.LinAlgError:
            msg = "singular fold-system Jacobian"
            break
        if not np.all(np.isfinite(dyh)):
            msg = "singular fold-system Jacobian"
            break
        x = x + S[:n] * dyh[:n]
        p[k] += S[n] * dyh[n]
        b = d.w / np.linalg.norm(d.w)
        c = d.v / np.linalg.norm(d.v)
        if float(np.max(np.abs(dyh))) <= tol:
            converged, msg = True, f"converged in {it} iterations"
            break
    else:
        msg = f"no convergence in {max_iter} iterations"
    return _finish(prob, x, p, param, k, b, c, converged, msg, it)


def _failed(prob, x, p, param, msg, it):
    n = prob.n
    return FoldPoint(x=x, p=prob.p_dict(p), param=param, v=np.full(n, np.nan), w=np.full(n, np.nan),
                     quadratic_coefficient=float("nan"), converged=False, message=msg, iterations=it,
                     residual_norm=float("nan"))


def _finish(prob, x, p, param, k, b, c, converged, msg, it) -> FoldPoint:
    """Evaluate everything once more at the solution: null vectors, a, IFT data."""
    n, m = prob.n, prob.m
    others = [j for j in range(m) if j != k]
    d = fold_system(prob, x, p, b, c, [k] + others)
    F, g, v, w = d.F, d.g, d.v, d.w
    rn = float(np.max(np.abs(F))) if np.all(np.isfinite(F)) else float("inf")
    if converged and not (np.isfinite(rn) and np.isfinite(g)):
        converged, msg = False, "non-finite residual at the solution"
    nv = np.linalg.norm(v)
    wFp = float(w @ d.Jp[:, 0])
    a = float(w @ d.Fxx_vv) / (nv * nv) / wFp if wFp != 0 else float("inf")
    fp = FoldPoint(x=x, p=prob.p_dict(p), param=param, v=v / nv, w=w / np.linalg.norm(w),
                   quadratic_coefficient=a, converged=converged, message=msg, iterations=it,
                   residual_norm=rn, g=float(g))
    if converged and others:
        DG = np.empty((n + 1, n + 1))
        DG[:n, :n], DG[:n, n] = d.J, d.Jp[:, 0]
        DG[n, :n], DG[n, n] = d.gx, d.gp[0]
        Gq = np.vstack([d.Jp[:, 1:], d.gp[1:][None, :]])
        try:
            dy = -np.linalg.solve(DG, Gq)
            for col, j in enumerate(others):
                name = prob.param_names[j]
                fp.sensitivities[name] = {param: float(dy[n, col])}
                fp._dx[name] = dy[:n, col].copy()
        except np.linalg.LinAlgError:
            fp.message += "; fold system singular at the solution (no sensitivities)"
    return fp
