"""Cusp points: direct Newton on the cusp defining system and IFT sensitivities.

Unknowns ``y = (x, p1, p2)``; equations

    F(x, p) = 0,   g(x, p) = 0  (fold, see `folds`),   kappa(x, p) = 0,

with ``kappa = w.F_xx(v, v) / (|v|^2 |w|)`` the normalised quadratic
coefficient of the fold, which vanishes at a cusp.  The F and g rows of the
Jacobian are analytic-or-directional (as for folds); the kappa row would need
third derivatives, so it is a central difference of kappa with the borders
frozen.  That only slows Newton's convergence slightly: the defining system
itself is exact, so the converged point is as accurate as the tolerance.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import lu_factor, lu_solve

from .folds import _null_guess, fold_system
from .problem import ConvergenceError, Problem

__all__ = ["CuspPoint", "locate_cusp"]


@dataclass
class CuspPoint:
    """Result of `locate_cusp`.  ``sensitivity(q)`` -> {p1: dp1/dq, p2: dp2/dq}."""

    x: np.ndarray
    p: dict
    params: tuple
    v: np.ndarray
    w: np.ndarray
    converged: bool
    message: str
    iterations: int
    residual_norm: float
    dparams: dict = field(default_factory=dict)
    _dx: dict = field(default_factory=dict, repr=False)

    label = "CP"

    def sensitivity(self, other: str) -> dict:
        """d(p1, p2 at the cusp)/d other as a dict; ``dx(other)`` gives the state's."""
        if other not in self.dparams:
            raise ValueError(f"no sensitivity for {other!r}; available: {list(self.dparams)}")
        return dict(self.dparams[other])

    def dx(self, other: str) -> np.ndarray:
        return self._dx[other]

    def raise_if_failed(self):
        if not self.converged:
            raise ConvergenceError(f"locate_cusp: {self.message}")
        return self


def _kappa(prob, x, p, b, c):
    n = prob.n
    J = prob.jac_x(x, p)
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n], M[n, :n] = J, b, c
    lu = lu_factor(M, check_finite=False)
    e = np.zeros(n + 1)
    e[n] = 1.0
    v = lu_solve(lu, e, check_finite=False)[:n]
    w = lu_solve(lu, e, trans=1, check_finite=False)[:n]
    _, _, Fxx_vv = prob.second_derivatives(x, p, v, w, [])
    return float(w @ Fxx_vv) / (float(v @ v) * np.linalg.norm(w))


def _system(prob, y, p, ks, b, c, fd_rel, others=()):
    """H(y) and dH/dy (and dH/dq for parameters ``others``) at y = (x, p1, p2)."""
    n = prob.n
    x = y[:n]
    pp = p.copy()
    pp[ks[0]], pp[ks[1]] = y[n], y[n + 1]
    cols = list(ks) + list(others)
    d = fold_system(prob, x, pp, ks[0], b, c, cols)
    H = np.empty(n + 2)
    H[:n], H[n] = d["F"], d["g"]
    v, w = d["v"], d["w"]
    H[n + 1] = float(w @ d["Fxx_vv"]) / (float(v @ v) * np.linalg.norm(w))
    D = np.empty((n + 2, n + 2))
    D[:n, :n], D[:n, n:] = d["J"], d["Jp"][:, :2]
    D[n, :n], D[n, n:] = d["gx"], d["gp"][:2]
    S = np.concatenate([prob.x_scale, prob.p_scale[list(ks)]])

    def kap(yy, q=None, dq=0.0):
        xx = yy[:n]
        p2 = p.copy()
        p2[ks[0]], p2[ks[1]] = yy[n], yy[n + 1]
        if q is not None:
            p2[q] += dq
        return _kappa(prob, xx, p2, b, c)

    for j in range(n + 2):
        h = fd_rel * max(abs(y[j]), S[j])
        yp, ym = y.copy(), y.copy()
        yp[j] += h
        ym[j] -= h
        D[n + 1, j] = (kap(yp) - kap(ym)) / (2 * h)
    Hq = None
    if others:
        Hq = np.empty((n + 2, len(others)))
        Hq[:n] = d["Jp"][:, 2:]
        Hq[n] = d["gp"][2:]
        for col, q in enumerate(others):
            h = fd_rel * max(abs(pp[q]), prob.p_scale[q])
            Hq[n + 1, col] = (kap(y, q, h) - kap(y, q, -h)) / (2 * h)
    return H, D, d, Hq


def locate_cusp(prob: Problem, x_guess, p_guess=None, params=None, tol: float = 1e-10,
                max_iter: int = 30, v_guess=None, w_guess=None) -> CuspPoint:
    """Newton on the cusp defining system from a nearby guess (no tracing).

    ``params = (p1, p2)`` are the two parameters that move; ``tol`` bounds the
    last scaled Newton update.  Returns a `CuspPoint` (never raises on failure).
    """
    if params is None or len(params) != 2:
        raise ValueError("locate_cusp needs params=(p1, p2)")
    ks = (prob.param_index(params[0]), prob.param_index(params[1]))
    if ks[0] == ks[1]:
        raise ValueError("params must be two different parameters")
    n, m = prob.n, prob.m
    p = prob.p_vector(p_guess).copy()
    x = np.array(x_guess, dtype=float)
    if x.shape != (n,) or not np.all(np.isfinite(x)):
        raise ValueError(f"x_guess must be a finite array of shape ({n},)")
    v0, w0 = _null_guess(prob.jac_x(x, p))
    if v_guess is not None:
        v0 = np.asarray(v_guess, dtype=float)
    if w_guess is not None:
        w0 = np.asarray(w_guess, dtype=float)
    b, c = w0 / np.linalg.norm(w0), v0 / np.linalg.norm(v0)
    y = np.concatenate([x, p[list(ks)]])
    S = np.concatenate([prob.x_scale, prob.p_scale[list(ks)]])
    # Nested differences (kappa already holds a Jacobian difference): a larger
    # outer step balances truncation against the inner rounding error.
    fd_rel = np.finfo(float).eps ** 0.25
    converged, msg, it = False, f"no convergence in {max_iter} iterations", 0
    for it in range(1, max_iter + 1):
        H, D, d, _ = _system(prob, y, p, ks, b, c, fd_rel)
        if not (np.all(np.isfinite(H)) and np.all(np.isfinite(D))):
            msg = "non-finite values in the cusp system"
            break
        try:
            dyh = np.linalg.solve(D * S, -H)
        except np.linalg.LinAlgError:
            msg = "singular cusp-system Jacobian"
            break
        y = y + S * dyh
        b = d["w"] / np.linalg.norm(d["w"])
        c = d["v"] / np.linalg.norm(d["v"])
        if float(np.max(np.abs(dyh))) <= tol:
            converged, msg = True, f"converged in {it} iterations"
            break
    pp = p.copy()
    pp[ks[0]], pp[ks[1]] = y[n], y[n + 1]
    others = [j for j in range(m) if j not in ks]
    H, D, d, Hq = _system(prob, y, p, ks, b, c, fd_rel, others)
    rn = float(np.max(np.abs(H[:n]))) if np.all(np.isfinite(H)) else float("inf")
    cp = CuspPoint(x=y[:n].copy(), p=prob.p_dict(pp), params=tuple(params),
                   v=d["v"] / np.linalg.norm(d["v"]), w=d["w"] / np.linalg.norm(d["w"]),
                   converged=converged and np.isfinite(rn), message=msg, iterations=it, residual_norm=rn)
    if cp.converged and others:
        try:
            dy = -np.linalg.solve(D, Hq)
            for col, j in enumerate(others):
                name = prob.param_names[j]
                cp.dparams[name] = {params[0]: float(dy[n, col]), params[1]: float(dy[n + 1, col])}
                cp._dx[name] = dy[:n, col].copy()
        except np.linalg.LinAlgError:
            cp.message += "; cusp system singular at the solution (no sensitivities)"
    return cp
