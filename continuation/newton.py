"""Newton solvers: fixed-parameter Newton and the bordered pseudo-arclength corrector.

The corrector works with *scaled* unknowns ``z_hat = z / S`` (S = state and
parameter scales) so that the bordered matrix is well conditioned even when a
parameter is ~1e5 while angles are ~1; the residual rows are left as the user
wrote them.  Buffers are preallocated once per continuation run because the
target residuals cost only ~50 us and Python allocation would dominate.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg.lapack import dgetrf, dgetrs

from .errors import DomainError

__all__ = ["newton_fixed", "BorderedCorrector", "BorderedSystem", "lu_sign_logdet", "lu_factor", "lu_solve"]


# Thin LAPACK calls: scipy.linalg.lu_factor/lu_solve add ~20 us of argument
# checking per call, which matters when a residual costs ~50 us.
def lu_factor(A, check_finite=False):
    lu, piv, _info = dgetrf(A)
    return lu, piv


def lu_solve(lu_piv, b, trans=0, check_finite=False):
    x, _info = dgetrs(lu_piv[0], lu_piv[1], b, trans=trans)
    return x


class BorderedSystem:
    """LU of the bordered matrix ``M = [[J, b], [c^T, 0]]``; solves with M and with M^T.

    This is the one place the fold and cusp systems factorise it.  With b and c
    close to the left and right null vectors of a (nearly) singular J, M is
    regular and well conditioned, and

        M [v; g] = [0; 1],     M^T [w; h] = [0; 1]

    give the right and left null vectors v, w of J and the fold test function
    g (= h), which is zero exactly where J is singular.  Other right-hand sides
    give the derivatives of v and w (see `cusp`).
    """

    def __init__(self, J: np.ndarray, b: np.ndarray, c: np.ndarray):
        n = J.shape[0]
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = J
        M[:n, n] = b
        M[n, :n] = c
        self.n = n
        self.lu_piv = lu_factor(M)
        # getrf's info > 0: an exactly zero pivot; the solves then give inf/NaN,
        # which callers treat as failure (a singular bordered matrix).
        self.singular = bool(np.any(np.diagonal(self.lu_piv[0]) == 0.0))

    def solve(self, r, s=0.0, transposed: bool = False):
        """``(y, eta)`` with ``M [y; eta] = [r; s]`` (``M^T`` if transposed); r may be (n,) or (n, k)."""
        r = np.asarray(r, dtype=float)
        rhs = np.empty((self.n + 1,) + r.shape[1:])
        rhs[: self.n] = r
        rhs[self.n] = s
        sol = lu_solve(self.lu_piv, rhs, trans=1 if transposed else 0)
        return sol[: self.n], sol[self.n]

    def null_vectors(self):
        """``(v, g, w, h)``: right / left null-vector estimates and the test functions g = h."""
        e = np.zeros(self.n + 1)
        e[self.n] = 1.0
        vg = lu_solve(self.lu_piv, e)
        wh = lu_solve(self.lu_piv, e, trans=1)
        return vg[: self.n], vg[self.n], wh[: self.n], wh[self.n]


def lu_sign_logdet(lu_piv) -> tuple[float, float]:
    """Sign and log|det| of a matrix from its LU factorisation (getrf, 0-based pivots).

    log-det avoids overflow: Bratu's Jacobian with N = 100 has det ~ 1e400.
    """
    lu, piv = lu_piv
    d = np.diagonal(lu)
    with np.errstate(divide="ignore"):
        logdet = float(np.log(np.abs(d)).sum())
    flips = np.count_nonzero(d < 0) + np.count_nonzero(piv != np.arange(piv.size))
    sign = 0.0 if logdet == -math.inf else (-1.0 if flips % 2 else 1.0)
    return sign, logdet


def finite(a) -> bool:
    """All entries finite (NaN/inf propagate into the sum; one reduction is cheap)."""
    return math.isfinite(float(np.sum(a)))


def newton_fixed(prob, x, p, tol=1e-10, max_iter=20, step_tol=1e-12):
    """Newton on F(x, p) = 0 at fixed p.

    Returns ``(x, converged, iterations, residual_norm, message)``; never raises
    on non-convergence (callers decide), non-finite values count as failure.
    """
    x = np.array(x, dtype=float)
    xs = prob.x_scale
    rnorm = math.inf
    for it in range(max_iter + 1):
        try:
            f = prob.residual(x, p)
        except DomainError as e:            # outside the model's domain: a failed solve, not a crash
            return x, False, it, math.inf, f"outside the domain ({e})"
        if not np.all(np.isfinite(f)):
            return x, False, it, math.inf, "non-finite residual"
        rnorm = float(np.max(np.abs(f))) if f.size else 0.0
        if rnorm <= tol:
            return x, True, it, rnorm, "converged"
        if it == max_iter:
            break
        try:
            J = prob.jac_x(x, p)
        except DomainError as e:
            return x, False, it, rnorm, f"outside the domain ({e})"
        if not np.all(np.isfinite(J)):
            return x, False, it, rnorm, "non-finite Jacobian"
        try:
            dx = np.linalg.solve(J, -f)
        except np.linalg.LinAlgError:
            dx = np.linalg.lstsq(J, -f, rcond=None)[0]
        x = x + dx
        if np.max(np.abs(dx / xs)) <= step_tol:
            # Quadratic convergence: the residual after this update is O(|dx|^2).
            return x, True, it + 1, rnorm, "converged (step)"
    return x, False, max_iter, rnorm, f"no convergence in {max_iter} iterations (|F| = {rnorm:.3g})"


class BorderedCorrector:
    """Pseudo-arclength Newton corrector for z = (x, p_k).

    Solves ``F(x, p) = 0`` and ``<t, z - z_base>_W = ds`` where ``W`` holds the
    arclength weights.  The unknown update is computed in scaled coordinates.
    The LU of the last Newton matrix is kept: its last row is the previous
    tangent, so the new tangent and the sign of the bordered determinant
    (branch-point test) come for one extra back-substitution.
    """

    def __init__(self, prob, k, omega, S, tol, max_iter, step_tol, max_dist):
        self.prob = prob
        self.k = k
        self.n = prob.n
        self.omega = omega            # weights for scaled components
        self.S = S                    # scales (n+1)
        self.W = omega / S**2         # weights for physical components
        self.tol = tol
        self.max_iter = max_iter
        self.step_tol = step_tol
        self.max_dist = max_dist
        self.A = np.empty((self.n + 1, self.n + 1))
        self.rhs = np.empty(self.n + 1)
        self.e_last = np.zeros(self.n + 1)
        self.e_last[-1] = 1.0
        self.lu = None
        self.iterations = 0
        self.message = ""
        self.assemble_failure = ""

    def assemble(self, x, p, t):
        """Fill the bordered matrix at (x, p) with last row from tangent t; LU it.  False (no
        matrix) where the Jacobian is not finite or (x, p) is outside the problem's domain."""
        n = self.n
        try:
            J = self.prob.jac_x(x, p)
            Jp = self.prob.jac_p_col(x, p, self.k)
        except DomainError as e:            # e.g. a difference quotient reaching past the domain
            self.assemble_failure = f"outside the domain ({e})"
            return False
        if not (finite(J) and finite(Jp)):
            self.assemble_failure = "non-finite Jacobian"
            return False
        A = self.A
        A[:n, :n] = J
        A[:n, :n] *= self.S[:n]
        A[:n, n] = Jp * self.S[n]
        A[n, :] = self.omega * (t / self.S)
        self.lu = lu_factor(A, check_finite=False)
        return True

    def correct(self, z_pred, z_base, t, ds, p):
        """Newton from the predictor.  ``p`` is a work parameter vector (modified).

        Returns ``(z, converged)``; ``self.iterations``/``self.message`` explain.  A point
        outside the problem's domain (its callbacks raise `DomainError`) fails the step, so the
        stepper shrinks it, as for a non-finite residual.
        """
        try:
            return self._correct(z_pred, z_base, t, ds, p)
        except DomainError as e:
            self.lu = None
            self.iterations, self.message = 0, f"outside the domain ({e})"
            return z_pred, False

    def _correct(self, z_pred, z_base, t, ds, p):
        n, k = self.n, self.k
        z = z_pred.copy()
        Wt = self.W * t
        self.lu = None
        prev = math.inf
        for it in range(self.max_iter + 1):
            x = z[:n]
            p[k] = z[n]
            f = self.prob.residual(x, p)
            if not finite(f):
                self.iterations, self.message = it, "non-finite residual"
                return z, False
            rnorm = float(np.max(np.abs(f)))
            if rnorm <= self.tol:
                self.iterations, self.message = it, "converged"
                return z, True
            if it == self.max_iter:
                break
            # A residual that grows after the first correction means Newton is
            # leaving the basin: give up early and let the step be shrunk.
            if it >= 2 and rnorm > prev:
                self.iterations, self.message = it, f"diverging (|F| {prev:.3g} -> {rnorm:.3g})"
                return z, False
            prev = rnorm
            if not self.assemble(x, p, t):
                self.iterations, self.message = it, self.assemble_failure
                return z, False
            self.rhs[:n] = -f
            self.rhs[n] = ds - Wt @ (z - z_base)
            dzh = lu_solve(self.lu, self.rhs, check_finite=False)
            if not finite(dzh):
                self.iterations, self.message = it, "singular bordered matrix"
                return z, False
            z += self.S * dzh
            # Guard against branch jumping: the corrector may only move a
            # fraction of the step away from the predictor.
            dist = math.sqrt(float(self.W @ (z - z_pred) ** 2))
            if dist > self.max_dist * abs(ds):
                self.iterations, self.message = it + 1, "corrector moved too far from the predictor"
                return z, False
            if float(np.max(np.abs(dzh))) <= self.step_tol:
                self.iterations, self.message = it + 1, "converged (step)"
                return z, True
        self.iterations, self.message = self.max_iter, f"no convergence in {self.max_iter} iterations"
        return z, False

    def tangent(self, x, p, t_prev, reuse=True):
        """Unit tangent (W-norm) oriented like t_prev, plus (sign, logdet) of the bordered matrix."""
        if self.lu is None or not reuse:
            if not self.assemble(x, p, t_prev):
                return None, (0.0, -math.inf)
        th = lu_solve(self.lu, self.e_last, check_finite=False)
        nrm = math.sqrt(float(self.omega @ th**2))
        t = self.S * th / nrm
        return t, lu_sign_logdet(self.lu)
