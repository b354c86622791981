"""Derivatives of the Jacobians along one direction, by central differences of F_x and F_p.

Fold and cusp systems need second and third derivatives of F only contracted
with a direction d (a null vector, or the vector u of `cusp`), so they never
form a Hessian: with ``J = F_x``, ``Jp = F_p`` evaluated at ``x +- e d``,

    dJ  = (J(x+ed) - J(x-ed)) / 2e             column j: F_xx(d, e_j)
    dJp = (Jp(x+ed) - Jp(x-ed)) / 2e           column k: F_xp(d, e_k)
    d2J = (J(x+Ed) - 2 J(x) + J(x-Ed)) / E^2   column j: F_xxx(d, d, e_j)

(F_xx is symmetric, so ``dJ v = F_xx(d, v)`` and ``dJ^T w`` is the gradient of
``w.F_xx(d, .)``).  Each differenced point evaluates J and Jp back to back, so a
model that computes both in one pass (and caches it) is evaluated once per point.
Steps are taken in scaled units (``d / x_scale`` has norm 1 after dividing by
its norm) and chosen per difference:

* first difference with an analytic Jacobian: ``prob.fd_step`` (eps^(1/3),
  truncation h^2 against rounding eps/h);
* with a finite-difference Jacobian it is a nested difference whose inner
  rounding error ~eps^(2/3) is divided by the outer step: eps^(1/4);
* second difference: truncation h^2 against rounding delta/h^2, delta the
  Jacobian's relative error (eps analytic, eps^(2/3) finite differences), so
  eps^(1/4) or eps^(1/6).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["first_step", "second_step", "jacobians", "derivative_along", "second_derivative_along"]

_EPS = np.finfo(float).eps


def first_step(prob) -> float:
    """Scaled step of the first difference of the Jacobian."""
    return prob.fd_step if prob.jac_x_fn is not None else _EPS ** 0.25


def second_step(prob) -> float:
    """Scaled step of the second difference of the Jacobian."""
    return _EPS ** 0.25 if prob.jac_x_fn is not None else _EPS ** (1 / 6)


def jacobians(prob, x, p, cols):
    """``(F_x, F_p[:, cols])`` at one point, evaluated back to back (no F_p call for no columns)."""
    J = prob.jac_x(x, p)
    Jp = prob.jac_p(x, p, cols) if len(cols) else np.zeros((prob.n, 0))
    return J, Jp


def _step(prob, d, h):
    r = d / prob.x_scale
    dn = math.sqrt(r @ r)                     # (np.linalg.norm's sum of squares, without its checks)
    return h / max(dn, 1e-300)


def derivative_along(prob, x, p, d, cols, J0=None, Jp0=None):
    """``(dJ, dJp)``: F_xx(d, .) as an (n, n) matrix and F_xp(d, .) for the parameter columns ``cols``.

    With ``J0``, ``Jp0`` (the Jacobians at x) also ``(d2J, d2Jp)`` from the same pair: the second
    difference at the first difference's step, whose rounding (~eps / step^2, ~6e-6 relative with an
    analytic Jacobian) a Newton iteration's row can afford and sensitivities cannot
    (``second_derivative_along`` is the accurate one)."""
    e = _step(prob, d, first_step(prob))
    Jpl, Jppl = jacobians(prob, x + e * d, p, cols)
    Jmi, Jpmi = jacobians(prob, x - e * d, p, cols)
    first = (Jpl - Jmi) / (2 * e), (Jppl - Jpmi) / (2 * e)
    if J0 is None:
        return first
    return first + ((Jpl - 2.0 * J0 + Jmi) / (e * e), (Jppl - 2.0 * Jp0 + Jpmi) / (e * e))


def second_derivative_along(prob, x, p, d, cols, J0, Jp0):
    """``(d2J, d2Jp)``: F_xxx(d, d, .) and F_xxp(d, d, .); ``J0``, ``Jp0`` are the Jacobians at x."""
    E = _step(prob, d, second_step(prob))
    Jpl, Jppl = jacobians(prob, x + E * d, p, cols)
    Jmi, Jpmi = jacobians(prob, x - E * d, p, cols)
    return (Jpl - 2.0 * J0 + Jmi) / (E * E), (Jppl - 2.0 * Jp0 + Jpmi) / (E * E)
