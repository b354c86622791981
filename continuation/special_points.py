"""Detection and location of special points between two accepted branch points.

Detection compares test functions at the two ends of a step:

* LP  - sign change of the parameter component of the (consistently oriented)
  tangent; located by Newton on the minimally augmented fold system
  (`folds.locate_fold`), falling back to a secant search on the tangent.
* BP  - sign change of det [[F_x, F_p], [t^T]] while the tangent keeps its
  orientation (at a fold this determinant keeps its sign, at a simple branch
  point it changes sign); located by a bracketing secant search along the
  branch.
* SC  - sign change of the user's stability function not explained by an LP or
  BP in the same step.
* UZ  - zero crossing of a user event function; also used, with other labels,
  for problem-supplied test functions (the cusp test on fold curves).

Searches along the branch use the arclength sigma from the step's start point:
each trial sigma is corrected by the same bordered Newton with the start
point's tangent, so the test function is a smooth function of sigma.
"""
from __future__ import annotations

import math

import numpy as np

from .folds import locate_fold

__all__ = ["illinois", "detect_and_locate"]


def illinois(f, s, t, fs, ft, tol, max_iter=60):
    """Bracketing regula falsi with the Illinois modification.

    ``f(s)``, ``f(t)`` must have opposite signs.  Returns ``(root, converged)``;
    ``f`` may return None (corrector failure), which stops the search with the
    best bracket midpoint and converged=False.
    """
    side = 0
    r_prev = None
    r = 0.5 * (s + t)
    for _ in range(max_iter):
        r = (fs * t - ft * s) / (fs - ft) if fs != ft else 0.5 * (s + t)
        fr = f(r)
        if fr is None:
            return 0.5 * (s + t), False
        if fr == 0.0 or abs(t - s) <= tol or (r_prev is not None and abs(r - r_prev) <= tol):
            return r, True
        r_prev = r
        if fr * ft > 0:
            t, ft = r, fr
            if side == -1:
                fs *= 0.5
            side = -1
        else:
            s, fs = r, fr
            if side == +1:
                ft *= 0.5
            side = +1
    return r, False


def _sign(v: float) -> float:
    return 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)


def detect_and_locate(st, a, b, ds):
    """Special points strictly inside the step a -> b (length ds).

    ``st`` is the running stepper (see `pseudo_arclength._Stepper`): it supplies
    ``point_at(sigma)``, ``tangent_at``, ``det_at``, the problem and settings.
    Returns a list of ``(sigma, SpecialPoint-without-index, z, t)`` sorted by sigma.
    """
    opts, n = st.opts, st.n
    found = []
    fold_here = bp_here = False
    # ---- folds
    if st.detect_folds and a.t[n] * b.t[n] < 0:
        fold_here = True
        found.append(_locate_lp(st, a, b, ds))
    # ---- branch points
    if opts.detect_branch_points and a.sg * b.sg < 0:
        bp_here = True
        found.append(_locate_by_test(st, a, b, ds, "BP", "", lambda z: st.det_at(z, a)))
    # ---- stability changes not explained by LP/BP
    if (opts.detect_stability_changes and a.stab is not None and b.stab is not None
            and _sign(a.stab) * _sign(b.stab) < 0 and not (fold_here or bp_here)):
        found.append(_locate_by_test(st, a, b, ds, "SC", "", lambda z: st.eval_stability(z)))
    # ---- user events and problem-provided tests
    for j, (label, name, g) in enumerate(st.tests):
        if a.ev[j] * b.ev[j] < 0:
            found.append(_locate_by_test(st, a, b, ds, label, name,
                                         lambda z, g=g: st.eval_fn(g, z)))
    found = [f for f in found if f is not None]
    found.sort(key=lambda item: item[0])
    return found


def _locate_by_test(st, a, b, ds, label, name, test):
    """Bracketed secant on a scalar test function along the branch."""
    f0 = test(a.z)
    f1 = test(b.z)
    located = False
    sigma = ds * abs(f0) / (abs(f0) + abs(f1)) if (f0 is not None and f1 is not None) else 0.5 * ds
    cache = {}

    def f(s):
        z = st.point_at(s, a)
        if z is None:
            return None
        cache[s] = z
        return test(z)

    if st.opts.locate_special_points and f0 is not None and f1 is not None and f0 * f1 < 0:
        sigma, located = illinois(f, 0.0, ds, f0, f1, st.opts.locate_tol)
    z = cache.get(sigma)
    if z is None:
        z = st.point_at(sigma, a)
        if z is None:  # corrector failed: report at the nearer end point, unlocated
            z, located = (a.z if sigma < 0.5 * ds else b.z).copy(), False
    t = st.tangent_at(z, a)
    sp = st.make_special(label, z, t, located, name=name)
    refine = getattr(st.prob, "refine_special", None)
    if refine is not None and located:
        sp = refine(sp, z) or sp
    return sigma, sp, z, t


def _locate_lp(st, a, b, ds):
    """Fold between a and b: Newton on the fold system from the interpolated guess."""
    n, k = st.n, st.k
    ta, tb = a.t[n], b.t[n]
    lam = ta / (ta - tb)
    zg = a.z + lam * (b.z - a.z)
    tg = a.t + lam * (b.t - a.t)
    fp = None
    if st.opts.locate_special_points:
        pg = st.p_work.copy()
        pg[k] = zg[n]
        fp = locate_fold(st.prob, zg[:n], pg, param=st.param, tol=st.opts.fold_tol,
                         max_iter=st.opts.fold_max_iter, v_guess=tg[:n])
        if fp.converged:
            zf = np.concatenate([fp.x, [fp.p[st.param]]])
            sigma = float(st.W @ (a.t * (zf - a.z)))
            # The fold must lie on this step (otherwise Newton went elsewhere).
            if -0.1 * ds <= sigma <= 1.1 * ds and st.wnorm(zf - zg) <= 2.0 * ds:
                t = st.tangent_at(zf, a)
                sp = st.make_special("LP", zf, t, True, residual_norm=fp.residual_norm)
                sp.v, sp.w = fp.v, fp.w
                sp.quadratic_coefficient = fp.quadratic_coefficient
                sp.message = fp.message
                return sigma, sp, zf, t
    # Fallback: secant search on the tangent's parameter component.
    item = _locate_by_test(st, a, b, ds, "LP", "", lambda z: st.tangent_at(z, a)[n])
    if item is not None and fp is not None:
        item[1].message = f"fold Newton failed ({fp.message}); located on the tangent"
    return item


def wdot(W, u, v):
    return float(W @ (u * v))


def cos_angle(W, u, v):
    den = math.sqrt(wdot(W, u, u) * wdot(W, v, v))
    return wdot(W, u, v) / den if den > 0 else 1.0
