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


def complex_step_jacobians(F, n, m):
    """Exact (to rounding) F_x and F_p of a residual written with complex-safe numpy, by the
    complex step J e_j = Im F(x + i h e_j) / h, which has no subtractive cancellation."""
    h = 1e-30

    def jac_x(x, p):
        J = np.empty((n, n))
        for j in range(n):
            xc = x.astype(complex)
            xc[j] += 1j * h
            J[:, j] = F(xc, p).imag / h
        return J

    def jac_p(x, p):
        Jp = np.empty((n, m))
        for k in range(m):
            pc = p.astype(complex)
            pc[k] += 1j * h
            Jp[:, k] = F(x, pc).imag / h
        return Jp

    return jac_x, jac_p


def warped_cusp_residual(x, p):
    """F(x, p) = T(x, p) G(phi(x, s), p): the cusp normal form seen through a nonlinear change of
    state (phi, triangular so its inverse is explicit) and a state- and parameter-dependent
    invertible left factor T.  Neither changes the solution set or the fold/cusp structure."""
    a, b, c, s = p
    y1 = x[0] + 0.3 * np.sin(x[1]) + 0.2 * s * x[2]
    y2 = x[1] + 0.5 * s * x[2] ** 2
    y3 = x[2]
    # G2 = G3 = 0 force y2 = 0.2, y3 = -0.04; G1 is then y1^3 + c y1^2 - a y1 - b exactly.
    G = np.array([y1 ** 3 + c * y1 ** 2 - a * y1 - b + y1 * (y2 - 0.2) + (y3 + 0.04),
                  (y2 - 0.2) + 0.3 * y1 * (y3 + 0.04),
                  (y3 + 0.04) * (1.0 + 0.5 * y1 ** 2)])
    T = np.array([[1.0 + 0.25 * s * x[0] + 0.1 * a, 0.25 * x[1], 0.125],
                  [0.05 * s, 1.0 + 0.25 * x[2] * x[0], 0.025],
                  [0.25 * x[1] ** 2, -0.1, 1.0 + 0.25 * s * x[2]]])
    return T @ G


def warped_cusp_problem(c=0.6, s=1.0, analytic=True):
    """`warped_cusp_residual` with exact Jacobians (complex step) or none (finite differences)."""
    kw = {}
    if analytic:
        jx, jp = complex_step_jacobians(warped_cusp_residual, 3, 4)
        kw = dict(jac_x=jx, jac_p=jp)
    return cont.Problem(warped_cusp_residual, np.array([-0.25, 0.2, -0.04]),
                        {"a": 0.0, "b": 0.0, "c": c, "s": s}, **kw)


def warped_cusp_exact(c, s):
    """The cusp of `warped_cusp_residual`: (x, a, b) and their derivatives in c and s."""
    x3 = -0.04
    x2 = 0.2 - 0.5 * s * x3 ** 2
    x1 = -c / 3 - 0.3 * np.sin(x2) - 0.2 * s * x3
    dx2_ds = -0.5 * x3 ** 2
    dx1_ds = -0.3 * np.cos(x2) * dx2_ds - 0.2 * x3
    return dict(x=np.array([x1, x2, x3]), a=-c ** 2 / 3, b=-c ** 3 / 27,
                d_dc={"a": -2 * c / 3, "b": -c ** 2 / 9, "x": np.array([-1 / 3, 0.0, 0.0])},
                d_ds={"a": 0.0, "b": 0.0, "x": np.array([dx1_ds, dx2_ds, 0.0])})
