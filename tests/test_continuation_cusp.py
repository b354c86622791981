"""The cusp system's derivatives, checked term by term against brute-force finite differences,
and the direct cusp solver's answers and cost on problems whose cusp is known exactly."""
import numpy as np
import pytest

import continuation as cont
from continuation.cusp import cusp_system
from normal_forms import complex_step_jacobians, cusp_problem, warped_cusp_exact, warped_cusp_problem

# ----------------------------------------------------------------------------- brute force
# References built only from exact Jacobians (analytic or complex step) and dense solves, with
# Richardson-extrapolated central differences (error O(h^4)), independent of the package's code.


def _rich1(f, h):
    """f'(0) from central differences at h and 2h, extrapolated."""
    d1 = (f(h) - f(-h)) / (2 * h)
    d2 = (f(2 * h) - f(-2 * h)) / (4 * h)
    return (4 * d1 - d2) / 3


def _rich2(f, h):
    """f''(0) likewise."""
    f0 = f(0.0)
    d1 = (f(h) - 2 * f0 + f(-h)) / h**2
    d2 = (f(2 * h) - 2 * f0 + f(-2 * h)) / (4 * h**2)
    return (4 * d1 - d2) / 3


class Brute:
    """v, w, g, Q = w.F_xx(v, v) of the fold/cusp system at z = (x, p) with borders b, c."""

    def __init__(self, jac_x, jac_p, n, b, c):
        self.jx, self.jp, self.n, self.b, self.c = jac_x, jac_p, n, b, c

    def split(self, z):
        return z[: self.n], z[self.n:]

    def bordered(self, z):
        x, p = self.split(z)
        n = self.n
        M = np.zeros((n + 1, n + 1))
        M[:n, :n], M[:n, n], M[n, :n] = self.jx(x, p), self.b, self.c
        e = np.zeros(n + 1)
        e[n] = 1.0
        vg, wh = np.linalg.solve(M, e), np.linalg.solve(M.T, e)
        return vg[:n], wh[:n], vg[n]

    def fxx(self, z, d, u):
        """F_xx(d, u) = d/de J(x + e d) u."""
        x, p = self.split(z)
        return _rich1(lambda e: self.jx(x + e * d, p) @ u, 1e-3 / np.linalg.norm(d))

    def Q(self, z):
        v, w, _ = self.bordered(z)
        return w @ self.fxx(z, v, v)

    def grad(self, fun, z, h=1e-3):
        """Gradient of a scalar or vector function of z by Richardson differences, (len(z), ...)."""
        out = []
        for j in range(z.size):
            e = np.zeros(z.size)
            e[j] = 1.0
            out.append(_rich1(lambda s: fun(z + s * e), h))
        return np.array(out)


def _setup(kind):
    """(problem, exact Jacobians, point z = (x, p) off the cusp, borders) for one test problem."""
    if kind == "normal form":
        prob = cusp_problem(c=0.6)
        jx, jp = prob.jac_x_fn, prob.jac_p_fn
        z = np.array([0.3, 0.4, -0.1, 0.6])            # x, a, b, c
        b, c = np.array([1.0]), np.array([0.8])
    else:
        prob = warped_cusp_problem(c=0.6, s=1.0)
        jx, jp = prob.jac_x_fn, prob.jac_p_fn
        z = np.array([-0.1, 0.25, -0.02, 0.05, 0.01, 0.6, 1.0])   # x (3), a, b, c, s
        rng = np.random.default_rng(3)
        b, c = rng.standard_normal(3), rng.standard_normal(3)
        b, c = b / np.linalg.norm(b), c / np.linalg.norm(c)
    return prob, Brute(jx, jp, prob.n, b, c), z, b, c


@pytest.mark.parametrize("kind", ["normal form", "warped"])
def test_cusp_system_derivatives_match_brute_force(kind):
    prob, bf, z, b, c = _setup(kind)
    n, m = prob.n, prob.m
    x, p = z[:n], z[n:]
    ks, others = (0, 1), list(range(2, m))
    cs = cusp_system(prob, x, p, ks, b, c, others)
    v, w, g = bf.bordered(z)
    # the bordered solves
    assert np.allclose(cs.fold.v, v, rtol=1e-12, atol=1e-13) and np.allclose(cs.fold.w, w, rtol=1e-12, atol=1e-13)
    assert cs.fold.g == pytest.approx(g, rel=1e-12, abs=1e-14)
    r = bf.fxx(z, v, v)
    assert np.allclose(cs.fold.Fxx_vv, r, rtol=1e-8, atol=1e-10)
    # order of the derivative columns in cs: x, then p[ks], then p[others] (= z's order here)
    # fold row: dg/dz = -w . F_xz(v)
    dg = bf.grad(lambda zz: bf.bordered(zz)[2], z)
    assert np.allclose(np.concatenate([cs.D[n], cs.Hq[n]]), dg, rtol=1e-7, atol=1e-9)
    # the three parts of dQ, each against its own brute-force definition
    dw = bf.grad(lambda zz: bf.bordered(zz)[1], z)                  # (len z, n): d w / d z_j
    dv = bf.grad(lambda zz: bf.bordered(zz)[0], z)
    part_dw = dw @ r                                                # dw_j . F_xx(v, v)
    part_dv = np.array([2 * w @ bf.fxx(z, v, dv[j]) for j in range(z.size)])   # 2 w.F_xx(v, dv_j)
    part_fxxx = bf.grad(lambda zz: w @ bf.fxx(zz, v, v), z)       # w.F_xxx(v, v, e_j), v and w frozen
    scale = np.max(np.abs(cs.dQ))
    for got, ref in ((cs.dQ_dw, part_dw), (cs.dQ_dv, part_dv), (cs.dQ_fxxx, part_fxxx)):
        assert np.max(np.abs(got - ref)) < 2e-8 * scale
    # and their sum is the gradient of Q itself
    dQ = bf.grad(bf.Q, z)
    assert np.max(np.abs(cs.dQ - dQ)) < 2e-8 * scale
    # the kappa row is dQ / N: exact where Q = 0 (at the cusp), which is all Newton and the IFT need
    assert np.allclose(np.concatenate([cs.D[n + 1], cs.Hq[n + 1]]), cs.dQ / cs.N, rtol=0, atol=0)


def test_cusp_normal_form_kappa_gradient_is_analytic():
    # 1-D: v = 1/c and w = 1/b do not move, so dQ = F_xxx v^2 w = 6/(b c^2) in x, 2/(b c^2) in the
    # parameter c of x^3 + c x^2 - a x - b, 0 in a and b.
    prob, _, z, b, c = _setup("normal form")
    cs = cusp_system(prob, z[:1], z[1:], (0, 1), b, c, [2])
    bc2 = b[0] * c[0] ** 2
    assert cs.dQ == pytest.approx([6 / bc2, 0.0, 0.0, 2 / bc2], abs=1e-7)
    assert np.all(cs.dQ_dv == 0) and np.all(cs.dQ_dw == 0)


@pytest.mark.parametrize("c, s", [(0.6, 1.0), (-0.45, 0.7)])
def test_locate_cusp_warped_problem_exact_answer_and_sensitivities(c, s):
    prob = warped_cusp_problem(c, s)
    ex = warped_cusp_exact(c, s)
    cp = cont.locate_cusp(prob, ex["x"] + np.array([0.03, -0.02, 0.01]),
                          {"a": ex["a"] + 0.02, "b": ex["b"] - 0.01}, params=("a", "b"))
    cp.raise_if_failed()
    assert cp.iterations <= 6
    assert np.max(np.abs(cp.x - ex["x"])) < 1e-10
    assert cp.p["a"] == pytest.approx(ex["a"], abs=1e-12) and cp.p["b"] == pytest.approx(ex["b"], abs=1e-12)
    for q in ("c", "s"):
        d = ex[f"d_d{q}"]
        assert cp.sensitivity(q) == pytest.approx({"a": d["a"], "b": d["b"]}, abs=1e-10)
        assert np.max(np.abs(cp.dx(q) - d["x"])) < 1e-8
    # the cusp's null vectors: right = image of e1 under the inverse change of state
    assert abs(abs(cp.v @ np.array([1.0, 0, 0])) - 1) < 1e-10


def test_locate_cusp_with_finite_difference_jacobians():
    c, s = 0.6, 1.0
    ex = warped_cusp_exact(c, s)
    cp = cont.locate_cusp(warped_cusp_problem(c, s, analytic=False), ex["x"] + np.array([0.03, -0.02, 0.01]),
                          {"a": ex["a"] + 0.02, "b": ex["b"] - 0.01}, params=("a", "b")).raise_if_failed()
    assert np.max(np.abs(cp.x - ex["x"])) < 1e-8 and cp.p["a"] == pytest.approx(ex["a"], abs=1e-9)
    for q in ("c", "s"):
        d = ex[f"d_d{q}"]
        assert cp.sensitivity(q) == pytest.approx({"a": d["a"], "b": d["b"]}, abs=1e-8)
        assert np.max(np.abs(cp.dx(q) - d["x"])) < 2e-6


def test_warm_cusp_solve_cost():
    """From the cusp itself: one evaluation of the system, 7 Jacobian points (F_x and F_p
    together) and one residual whatever the number of parameters, whose update is within tol:
    the point, its residual and its sensitivities are that evaluation's (no second one to
    confirm it)."""
    prob = warped_cusp_problem(0.6, 1.0)
    ex = warped_cusp_exact(0.6, 1.0)
    cold = cont.locate_cusp(prob, ex["x"] + 0.01, {"a": ex["a"], "b": ex["b"]}, params=("a", "b"))
    r0, j0, jp0 = prob.n_residual_evals, prob.n_jacobian_evals, prob.n_param_jacobian_evals
    warm = cont.locate_cusp(prob, cold.x, cold.p, params=("a", "b"))
    assert warm.converged and warm.iterations == 1
    assert (prob.n_residual_evals - r0, prob.n_jacobian_evals - j0, prob.n_param_jacobian_evals - jp0) == (1, 7, 7)
    assert warm.sensitivity("s") == pytest.approx(cold.sensitivity("s"), abs=1e-12)


def test_complex_step_jacobians_are_exact():
    # the reference Jacobians of these tests, against plain central differences
    prob = warped_cusp_problem()
    x, p = np.array([0.1, -0.2, 0.3]), np.array([0.2, 0.1, 0.6, 1.0])
    jx, jp = complex_step_jacobians(prob.residual_fn, 3, 4)
    fd = np.column_stack([(prob.residual_fn(x + h, p) - prob.residual_fn(x - h, p)) / 2e-6
                          for h in 1e-6 * np.eye(3)])
    assert np.allclose(jx(x, p), fd, atol=1e-8)
    fdp = np.column_stack([(prob.residual_fn(x, p + h) - prob.residual_fn(x, p - h)) / 2e-6
                           for h in 1e-6 * np.eye(4)])
    assert np.allclose(jp(x, p), fdp, atol=1e-8)


def test_point_summaries_are_short_and_readable():
    cp = cont.locate_cusp(cusp_problem(c=0.6), np.array([0.05]), {"a": 0.02, "b": 0.01, "c": 0.6},
                          params=("a", "b"))
    assert repr(cp).startswith("CuspPoint(CP at a = -0.12, b = -0.008; converged in ")
    s = str(cp)
    assert s.splitlines()[0].startswith("CP (cusp) in a, b: converged in ")
    assert "c: a = -0.4, b = -0.04" in s and "array" not in s
    fp = cont.locate_fold(cusp_problem(), np.array([0.8]), {"a": 1.3, "b": 0.0}, param="b")
    assert repr(fp).startswith("FoldPoint(LP at b = -0.") and "|F| = " in repr(fp)
    assert "quadratic coefficient" in str(fp) and "a: b = " in str(fp)
    failed = cont.locate_fold(cont.Problem(lambda x, p: x - p, np.zeros(1), {"p": 0.0},
                                           jac_x=lambda x, p: np.eye(1)), np.zeros(1), param="p", max_iter=3)
    assert "NOT converged" in repr(failed)
