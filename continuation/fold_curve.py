"""Two-parameter continuation of folds: the fold system traced by the ordinary stepper.

`FoldCurveProblem` presents the fold system (`folds.fold_system`) with state
``y = (x, p1)`` and continuation parameter p2 through the part of `Problem`'s
interface that the stepper uses, so `pseudo_arclength` traces the fold curve
unchanged.  Its test function w.F_xx(v,v)/(|v|^2 |w|) changes sign at a cusp,
which is then refined by `cusp.locate_cusp`.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .cusp import locate_cusp
from .errors import InputError
from .folds import fold_system, null_guess
from .newton import BorderedSystem
from .problem import Problem
from .pseudo_arclength import ContinuationSettings, continuation

__all__ = ["FoldCurveProblem", "fold_continuation"]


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
        """``(F, g, fold)``; ``fold`` is the whole `FoldSystem` if ``full``, else None
        (the residual needs one Jacobian, not its derivatives)."""
        key = (y.tobytes(), p.tobytes(), self.b.tobytes(), self.c.tobytes())
        if self._key == key and (self._d[2] is not None or not full):
            return self._d
        x, pp = self._split(y, p)
        base = self.base
        if full:
            fs = fold_system(base, x, pp, self.b, self.c, [self.k1, self.k2])
            d = (fs.F, fs.g, fs)
        else:
            F = base.residual(x, pp)
            bs = BorderedSystem(base.jac_x(x, pp), self.b, self.c)
            g = np.nan if bs.singular else float(bs.solve(np.zeros(base.n), 1.0)[1])
            d = (F, g, None)
        self._key, self._d = key, d
        return d

    def _fold(self, y, p):
        return self._eval(y, p, True)[2]

    def residual(self, y, p):
        F, g, _ = self._eval(y, p, False)
        return np.append(F, g)

    def jac_x(self, y, p):
        d = self._fold(y, p)
        n = self.base.n
        DG = np.empty((n + 1, n + 1))
        DG[:n, :n], DG[:n, n] = d.J, d.Jp[:, 0]
        DG[n, :n], DG[n, n] = d.gx, d.gp[0]
        return DG

    def jac_p_col(self, y, p, k):
        if k == self.k2:
            d = self._fold(y, p)
            return np.append(d.Jp[:, 1], d.gp[1])
        x, pp = self._split(y, p)
        d = fold_system(self.base, x, pp, self.b, self.c, [k])
        return np.append(d.Jp[:, 0], d.gp[0])

    def observe(self, y, p):
        return {nm: float(f(y, p)) for nm, f in self.observables.items()}

    def stability(self, y, p):
        return None

    def cusp_test(self, y, p):
        """Normalised quadratic coefficient w.F_xx(v,v) / (|v|^2 |w|): zero at a cusp."""
        d = self._fold(y, p)
        return float(d.w @ d.Fxx_vv) / (float(d.v @ d.v) * np.linalg.norm(d.w))

    def accept_point(self, y, p):
        # Re-centre the borders on the current null vectors (keeps M well conditioned).
        d = self._fold(y, p)
        self.b = d.w / np.linalg.norm(d.w)
        self.c = d.v / np.linalg.norm(d.v)

    def refine_special(self, sp, z):
        if sp.label != "CP":
            return None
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
    if params is None or len(params) != 2:
        raise InputError("fold_continuation needs params=(p1, p2)")
    p1, p2 = params
    k1, k2 = prob.param_index(p1), prob.param_index(p2)
    if k1 == k2:
        raise InputError("params must be two different parameters")
    if getattr(start, "label", None) != "LP":
        raise InputError("start must be an LP SpecialPoint or a FoldPoint")
    v = start.v if start.v is not None else None
    w = start.w if start.w is not None else None
    pv = prob.p_vector(start.p)
    x = np.asarray(start.x, dtype=float)[: prob.n]
    if v is None or w is None or not np.all(np.isfinite(v)):
        v, w = null_guess(prob.jac_x(x, pv))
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
    # a fold curve has no folds of its own to detect (its cusps are the special tests' job)
    o2 = replace(opts, bounds=bounds, observable_bounds=obounds, detect_stability_changes=False,
                 detect_folds=False)
    br = continuation(fprob, p2, o2, np.append(x, pv[k1]), pv)
    # Unpack y = (x, p1) into the original state and parameter arrays.
    n = prob.n
    br.p[:, k1] = br.x[:, n]
    br.x = br.x[:, :n].copy()
    br.observables.pop(f"__{p1}", None)
    br.stop_reason = br.stop_reason.replace(f"__{p1}", p1)
    br.kind, br.params = "folds", (p1, p2)
    for sp in br.special_points:
        sp.message = sp.message.replace(f"__{p1}", p1)      # an end point's stop reason
        sp.p[p1] = float(sp.x[n])
        sp.x = sp.x[:n].copy()
        sp.observables.pop(f"__{p1}", None)
        sp.params = (p1, p2)
        sp.param = p2
    return br
