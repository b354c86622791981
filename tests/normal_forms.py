"""Test problems shared by the continuation tests (analytic answers known)."""
import numpy as np

import continuation as cont


def cusp_problem(c=None):
    """x^3 - a x - b (+ c x^2): folds on 27 b^2 = 4 a^3, cusp at a = b = 0 (c = 0); x observed."""
    if c is None:
        p0 = {"a": 1.0, "b": -2.0}
        F = lambda x, p: np.array([x[0] ** 3 - p[0] * x[0] - p[1]])
        Jx = lambda x, p: np.array([[3 * x[0] ** 2 - p[0]]])
        Jp = lambda x, p: np.array([[-x[0], -1.0]])
    else:
        p0 = {"a": 1.0, "b": -2.0, "c": c}
        F = lambda x, p: np.array([x[0] ** 3 + p[2] * x[0] ** 2 - p[0] * x[0] - p[1]])
        Jx = lambda x, p: np.array([[3 * x[0] ** 2 + 2 * p[2] * x[0] - p[0]]])
        Jp = lambda x, p: np.array([[-x[0], -1.0, x[0] ** 2]])
    return cont.Problem(F, np.array([-1.5]), p0, jac_x=Jx, jac_p=Jp,
                        observables={"x": lambda x, p: x[0]})
