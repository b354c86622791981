"""Folds (limit points): minimally augmented defining system, direct solver,
IFT sensitivities and two-parameter fold continuation.

Defining system (Govaerts' minimally augmented form): unknowns ``(x, p_k)``,

    F(x, p) = 0,     g(x, p) = 0,   where   [[J, b], [c^T, 0]] [v; g] = [0; 1].

``g`` vanishes exactly where ``J = F_x`` is singular.  With the adjoint
``[[J^T, c], [b^T, 0]] [w; h] = [0; 1]`` its gradient is ``dg/dz = -w^T J_z v``,
computed by central differences of the Jacobian along ``v`` (one extra pair of
Jacobian evaluations), see `Problem.second_derivatives`.  The borders b, c are
reset to the latest null vectors each iteration, which keeps the bordered
matrix well conditioned without changing the zero set of g.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import lu_factor, lu_solve

from .problem import ConvergenceError, Problem

__all__ = ["FoldPoint", "locate_fold", "fold_continuation", "fold_system"]


def _null_guess(J):
    """Right and left singular vectors of the smallest singular value of J."""
    U, s, Vt = np.linalg.svd(J)
    return Vt[-1].copy(), U[:, -1].copy()


def fold_system(prob: Problem, x, p, k, b, c, cols):
    """Evaluate the fold system and its derivatives at (x, p).

    Returns a dict with F, J, Jp (columns ``cols``), v, w (bordered null
    vectors), g, gx (dg/dx), gp (dg/dp for ``cols``), Fxx_vv.
    """
    n = prob.n
    F = prob.residual(x, p)
    J = prob.jac_x(x, p)
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = J
    M[:n, n] = b
    M[n, :n] = c
    lu = lu_factor(M, check_finite=False)
    e = np.zeros(n + 1)
    e[n] = 1.0
    vg = lu_solve(lu, e, check_finite=False)
    wh = lu_solve(lu, e, trans=1, check_finite=False)
    v, g = vg[:n], vg[n]
    w = wh[:n]
    gx, gp, Fxx_vv = prob.second_derivatives(x, p, v, w, cols)
    Jp = prob.jac_p(x, p, cols)
    return {"F": F, "J": J, "Jp": Jp, "v": v, "w": w, "g": g, "gx": -gx, "gp": -gp, "Fxx_vv": Fxx_vv}


@dataclass
class FoldPoint:
    """Result of `locate_fold`.

    ``v`` (|v| = 1) / ``w`` are the right / left null vectors of F_x, and
    ``quadratic_coefficient = w.F_xx(v,v) / w.F_p``.  ``sensitivity(q)`` gives
    ``(d p_fold / d q, d x_fold / d q)`` by the implicit function theorem
    applied to the fold system; ``dparam`` holds d p_fold/dq for every other q.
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
    dparam: dict = field(default_factory=dict)
    _dx: dict = field(default_factory=dict, repr=False)

    label = "LP"

    @property
    def a(self):
        return self.quadratic_coefficient

    def sensitivity(self, other: str):
        """``(d param_at_fold / d other, d x_fold / d other)``."""
        if other not in self.dparam:
            if other == self.param:
                raise ValueError(f"{other!r} is the fold's own parameter")
            raise ValueError(f"unknown parameter {other!r}; known: {list(self.dparam)}")
        return self.dparam[other], self._dx[other]

    def raise_if_failed(self):
        if not self.converged:
            raise ConvergenceError(f"locate_fold: {self.message}")
        return self


def locate_fold(prob: Problem, x_guess, p_guess=None, param: str = None, tol: float = 1e-10,
                max_iter: int = 25, v_guess=None, w_guess=None) -> FoldPoint:
    """Newton on the minimally augmented fold system from a nearby guess.

    ``tol`` bounds the last Newton update in scaled units (x / x_scale,
    p / p_scale); with quadratic convergence the fold is then far more accurate.
    Never raises on non-convergence: check ``converged`` or ``raise_if_failed()``.
    """
    if param is None:
        raise ValueError("locate_fold needs param= (the fold's parameter name)")
    k = prob.param_index(param)
    n = prob.n
    p = prob.p_vector(p_guess).copy()
    x = np.array(x_guess, dtype=float)
    if x.shape != (n,) or not np.all(np.isfinite(x)):
        raise ValueError(f"x_guess must be a finite array of shape ({n},)")
    S = np.concatenate([prob.x_scale, [prob.p_scale[k]]])
    try:
        J0 = prob.jac_x(x, p)
        v0, w0 = _null_guess(J0)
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
        d = fold_system(prob, x, p, k, b, c, [k])
        if not (np.all(np.isfinite(d["F"])) and np.isfinite(d["g"]) and np.all(np.isfinite(d["gx"]))):
            msg = "non-finite values in the fold system"
            break
        G[:n], G[n] = d["F"], d["g"]
        DG = np.empty((n + 1, n + 1))
        DG[:n, :n], DG[:n, n] = d["J"], d["Jp"][:, 0]
        DG[n, :n], DG[n, n] = d["gx"], d["gp"][0]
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
        b = d["w"] / np.linalg.norm(d["w"])
        c = d["v"] / np.linalg.norm(d["v"])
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
    d = fold_system(prob, x, p, k, b, c, [k] + others)
    F, g, v, w = d["F"], d["g"], d["v"], d["w"]
    rn = float(np.max(np.abs(F))) if np.all(np.isfinite(F)) else float("inf")
    if converged and not (np.isfinite(rn) and np.isfinite(g)):
        converged, msg = False, "non-finite residual at the solution"
    nv = np.linalg.norm(v)
    wFp = float(w @ d["Jp"][:, 0])
    a = float(w @ d["Fxx_vv"]) / (nv * nv) / wFp if wFp != 0 else float("inf")
    fp = FoldPoint(x=x, p=prob.p_dict(p), param=param, v=v / nv, w=w / np.linalg.norm(w),
                   quadratic_coefficient=a, converged=converged, message=msg, iterations=it,
                   residual_norm=rn, g=float(g))
    if converged and others:
        DG = np.empty((n + 1, n + 1))
        DG[:n, :n], DG[:n, n] = d["J"], d["Jp"][:, 0]
        DG[n, :n], DG[n, n] = d["gx"], d["gp"][0]
        Gq = np.vstack([d["Jp"][:, 1:], d["gp"][1:][None, :]])
        try:
            dy = -np.linalg.solve(DG, Gq)
            for col, j in enumerate(others):
                name = prob.param_names[j]
                fp.dparam[name] = float(dy[n, col])
                fp._dx[name] = dy[:n, col].copy()
        except np.linalg.LinAlgError:
            fp.message += "; fold system singular at the solution (no sensitivities)"
    return fp


# --------------------------------------------------------------------------
# Two-parameter continuation of folds
# --------------------------------------------------------------------------
class FoldCurveProblem:
    """The fold system as a one-parameter problem: state y = (x, p1), parameter p2.

    It offers the subset of `Problem`'s interface that the stepper uses, so the
    ordinary pseudo-arclength engine traces the fold curve.  Jacobian pieces
    computed together are cached per point because the stepper asks for the
    residual, the Jacobian and the parameter column at the same point in turn.
    """

    def __init__(self, prob: Problem, k1: int, k2: int, v, w):
        self.base = prob
        self.k1, self.k2 = k1, k2
        self.n = prob.n + 1
        self.m = prob.m
        self.param_names = prob.param_names
        self.x_scale = np.concatenate([prob.x_scale, [prob.p_scale[k1]]])
        self.p_scale = prob.p_scale
        self.p0 = prob.p0
        self.b = np.asarray(w, dtype=float) / np.linalg.norm(w)
        self.c = np.asarray(v, dtype=float) / np.linalg.norm(v)
        # Callbacks of the base problem take (x, p); wrap them to take (y, p).
        self.observables = {nm: self._wrap(f) for nm, f in prob.observables.items()}
        self.events = {nm: self._wrap(f) for nm, f in prob.events.items()}
        self.stability_fn = None
        self.special_tests = [("CP", "cusp", self.cusp_test)]
        self._key = None
        self._d = None
        self._full = None

    def _wrap(self, f):
        return lambda y, p: f(*self._split(y, p))

    # interface used by the stepper
    def param_index(self, name):
        return self.base.param_index(name)

    def p_vector(self, values=None):
        return self.base.p_vector(values)

    def p_dict(self, p):
        return self.base.p_dict(p)

    def counts(self):
        return self.base.counts()

    def _split(self, y, p):
        pp = p.copy()
        pp[self.k1] = y[-1]
        return y[:-1], pp

    def _eval(self, y, p, full):
        key = (y.tobytes(), p.tobytes(), self.b.tobytes(), self.c.tobytes())
        if self._key == key and (self._full or not full):
            return self._d
        x, pp = self._split(y, p)
        base = self.base
        if not full:
            # Residual only: F and g need one Jacobian, not its derivatives.
            F = base.residual(x, pp)
            J = base.jac_x(x, pp)
            n = base.n
            M = np.zeros((n + 1, n + 1))
            M[:n, :n], M[:n, n], M[n, :n] = J, self.b, self.c
            try:
                vg = np.linalg.solve(M, np.eye(n + 1)[n])
                g = vg[n]
            except np.linalg.LinAlgError:
                g = np.nan
            d = {"F": F, "g": g}
        else:
            d = fold_system(base, x, pp, self.k1, self.b, self.c, [self.k1, self.k2])
        self._key, self._d, self._full = key, d, full
        return d

    def residual(self, y, p):
        d = self._eval(y, p, False)
        return np.append(d["F"], d["g"])

    def jac_x(self, y, p):
        d = self._eval(y, p, True)
        n = self.base.n
        DG = np.empty((n + 1, n + 1))
        DG[:n, :n], DG[:n, n] = d["J"], d["Jp"][:, 0]
        DG[n, :n], DG[n, n] = d["gx"], d["gp"][0]
        return DG

    def jac_p_col(self, y, p, k):
        if k == self.k2:
            d = self._eval(y, p, True)
            return np.append(d["Jp"][:, 1], d["gp"][1])
        x, pp = self._split(y, p)
        d = fold_system(self.base, x, pp, self.k1, self.b, self.c, [k])
        return np.append(d["Jp"][:, 0], d["gp"][0])

    def observe(self, y, p):
        return {nm: float(f(y, p)) for nm, f in self.observables.items()}

    def stability(self, y, p):
        return None

    def cusp_test(self, y, p):
        """Normalised quadratic coefficient w.F_xx(v,v) / (|v|^2 |w|): zero at a cusp."""
        d = self._eval(y, p, True)
        v, w = d["v"], d["w"]
        return float(w @ d["Fxx_vv"]) / (float(v @ v) * np.linalg.norm(w))

    def accept_point(self, y, p):
        # Re-centre the borders on the current null vectors (keeps M well conditioned).
        d = self._eval(y, p, True)
        self.b = d["w"] / np.linalg.norm(d["w"])
        self.c = d["v"] / np.linalg.norm(d["v"])

    def refine_special(self, sp, z):
        if sp.label != "CP":
            return None
        from .cusp import locate_cusp

        x, pp = self._split(z[:-1], self.base.p_vector(sp.p))
        p1, p2 = self.param_names[self.k1], self.param_names[self.k2]
        cp = locate_cusp(self.base, x, pp, params=(p1, p2), v_guess=self.c, w_guess=self.b)
        if cp.converged:
            pd = dict(sp.p)
            pd.update(cp.p)
            sp.p = pd
            sp.x = np.append(cp.x, cp.p[p1])
            sp.message = "located by Newton on the cusp system"
            sp.residual_norm = cp.residual_norm
        else:
            sp.message = f"cusp Newton failed ({cp.message}); located on the test function"
        return sp


def fold_continuation(prob: Problem, start, params=None, opts=None):
    """Continue a fold in two parameters ``params = (p1, p2)``.

    ``start`` is an LP `SpecialPoint` or a `FoldPoint`.  The state of the
    continuation is (x, p1) and p2 is the continuation parameter, so
    ``opts.direction`` is the initial sign of d p2/ds and ``opts.bounds`` may
    bound either parameter (p1's bound is checked on the state).  Returns a
    `Branch` with ``kind="folds"``, ``x`` the original states, ``p`` both
    parameters varying, observable ``"fold_test"`` = normalised w.F_xx(v,v)
    and special points "CP" (cusp, refined by `locate_cusp`), "BP", "UZ", "EP".
    """
    from dataclasses import replace

    from .pseudo_arclength import ContinuationSettings, _Stepper

    if params is None or len(params) != 2:
        raise ValueError("fold_continuation needs params=(p1, p2)")
    p1, p2 = params
    k1, k2 = prob.param_index(p1), prob.param_index(p2)
    if k1 == k2:
        raise ValueError("params must be two different parameters")
    if getattr(start, "label", None) != "LP":
        raise ValueError("start must be an LP SpecialPoint or a FoldPoint")
    v = start.v if start.v is not None else None
    w = start.w if start.w is not None else None
    pv = prob.p_vector(start.p)
    x = np.asarray(start.x, dtype=float)[: prob.n]
    if v is None or w is None or not np.all(np.isfinite(v)):
        v, w = _null_guess(prob.jac_x(x, pv))
    opts = ContinuationSettings() if opts is None else opts
    fprob = FoldCurveProblem(prob, k1, k2, v, w)
    fprob.observables["fold_test"] = fprob.cusp_test
    bounds = dict(opts.bounds)
    b1 = bounds.pop(p1, None)
    obounds = dict(opts.observable_bounds)
    if b1 is not None:
        # p1 is part of the state here: expose it as an observable so its bound applies.
        fprob.observables[f"__{p1}"] = lambda y, p: float(y[-1])
        obounds[f"__{p1}"] = tuple(b1)
    o2 = replace(opts, bounds=bounds, observable_bounds=obounds, detect_stability_changes=False)
    st = _Stepper(fprob, p2, o2, np.append(x, pv[k1]), pv, detect_folds=False)
    br = st.run()
    # Unpack y = (x, p1) into the original state and parameter arrays.
    n = prob.n
    br.p[:, k1] = br.x[:, n]
    br.x = br.x[:, :n].copy()
    br.observables.pop(f"__{p1}", None)
    br.stop_reason = br.stop_reason.replace(f"__{p1}", p1)
    br.kind, br.params = "folds", (p1, p2)
    for sp in br.special_points:
        sp.p[p1] = float(sp.x[n])
        sp.x = sp.x[:n].copy()
        sp.observables.pop(f"__{p1}", None)
        sp.params = (p1, p2)
        sp.param = p2
    return br
