"""Direct fold and cusp solvers and their implicit-function-theorem sensitivities."""
import numpy as np
import pytest

import continuation as cont
from normal_forms import cusp_problem


def bratu_mu(N=30):
    """u'' + lam e^u + mu = 0 (Dirichlet), second parameter mu shifts the fold."""
    h = 1.0 / (N + 1)

    def F(u, p):
        r = -2.0 * u
        r[1:] += u[:-1]
        r[:-1] += u[1:]
        return r / h**2 + p[0] * np.exp(u) + p[1]

    def J(u, p):
        return (np.diag(-2.0 / h**2 + p[0] * np.exp(u)) + np.diag(np.full(N - 1, 1 / h**2), 1)
                + np.diag(np.full(N - 1, 1 / h**2), -1))

    Jp = lambda u, p: np.column_stack([np.exp(u), np.ones(N)])
    return cont.Problem(F, np.zeros(N), {"lam": 0.0, "mu": 0.0}, jac_x=J, jac_p=Jp)


def test_locate_fold_cusp_normal_form_analytic_sensitivity():
    prob = cusp_problem()
    a = 1.3
    fp = cont.locate_fold(prob, np.array([0.8]), {"a": a, "b": 0.0}, param="b", tol=1e-12)
    assert fp.converged and fp.iterations < 10
    xs = np.sqrt(a / 3)
    assert fp.x[0] == pytest.approx(xs, abs=1e-13)
    assert fp.p["b"] == pytest.approx(-2 * (a / 3) ** 1.5, abs=1e-13)
    assert fp.quadratic_coefficient == pytest.approx(-6 * xs, rel=1e-8)
    db, dx = fp.sensitivity("a")["b"], fp.dx("a")
    assert db == pytest.approx(-np.sqrt(a / 3), rel=1e-7)
    assert dx[0] == pytest.approx(1 / (2 * np.sqrt(3 * a)), rel=1e-7)
    assert fp.sensitivities == {"a": {"b": db}}
    with pytest.warns(DeprecationWarning):
        assert fp.dparam == {"a": db}               # the old name, kept for a while


def test_locate_fold_sensitivity_matches_relocated_folds():
    prob = bratu_mu(30)
    # start from a point on the lower branch near the fold, not on the fold
    br = cont.continuation(prob, "lam", cont.ContinuationSettings(ds=0.1, ds_max=0.5, stop_at=("LP",)))
    lp = br.points("LP")[0]
    guess_i = lp.index - 1
    fp = cont.locate_fold(prob, br.x[guess_i], {"lam": br.param("lam")[guess_i], "mu": 0.0}, param="lam")
    fp.raise_if_failed()
    assert fp.p["lam"] == pytest.approx(lp.p["lam"], abs=1e-11)
    dlam, dx = fp.sensitivity("mu")["lam"], fp.dx("mu")
    d = 1e-4
    fps = [cont.locate_fold(prob, fp.x, {"lam": fp.p["lam"], "mu": s * d}, param="lam", tol=1e-13)
           for s in (+1, -1)]
    assert all(f.converged for f in fps)
    fd_lam = (fps[0].p["lam"] - fps[1].p["lam"]) / (2 * d)
    fd_x = (fps[0].x - fps[1].x) / (2 * d)
    assert dlam == pytest.approx(fd_lam, rel=1e-6)
    assert np.max(np.abs(dx - fd_x)) < 1e-5 * np.max(np.abs(fd_x))
    assert dlam < 0  # a positive source term lowers the fold


def test_locate_fold_evaluates_each_point_once():
    # per Newton iteration: the residual, F_x and F_p at the point and at x +- h v; the guess's
    # Jacobian serves both the null-vector guess and the first iteration; one more round at the end
    prob = bratu_mu(30)
    c0 = (prob.n_residual_evals, prob.n_jacobian_evals, prob.n_param_jacobian_evals)
    fp = cont.locate_fold(prob, 1.1 * np.sin(np.pi * np.linspace(0, 1, 32)[1:-1]), {"lam": 3.5, "mu": 0.0},
                          param="lam").raise_if_failed()
    it = fp.iterations
    counts = (prob.n_residual_evals - c0[0], prob.n_jacobian_evals - c0[1], prob.n_param_jacobian_evals - c0[2])
    assert counts == (it + 1, 3 * it + 3, 3 * it + 3)


def test_locate_fold_reports_failure():
    prob = cont.Problem(lambda x, p: np.array([x[0] - p[0]]), np.array([0.0]), {"p": 0.0},
                        jac_x=lambda x, p: np.eye(1))
    fp = cont.locate_fold(prob, np.array([0.0]), {"p": 0.0}, param="p", max_iter=8)
    assert not fp.converged and fp.message
    with pytest.raises(cont.ConvergenceError, match="locate_fold"):
        fp.raise_if_failed()
    with pytest.raises(ValueError, match="unknown parameter"):
        cont.locate_fold(prob, np.array([0.0]), {"p": 0.0}, param="nope")


@pytest.mark.parametrize("c", [0.0, 0.6, -0.45])
def test_locate_cusp_moves_with_c(c):
    # x^3 + c x^2 - a x - b: cusp at x = -c/3, a = -c^2/3, b = -c^3/27
    prob = cusp_problem(c=c)
    cp = cont.locate_cusp(prob, np.array([0.05]), {"a": 0.02, "b": 0.01, "c": c}, params=("a", "b"))
    cp.raise_if_failed()
    assert cp.x[0] == pytest.approx(-c / 3, abs=1e-9)
    assert cp.p["a"] == pytest.approx(-c**2 / 3, abs=1e-9)
    assert cp.p["b"] == pytest.approx(-c**3 / 27, abs=1e-9)
    s = cp.sensitivity("c")
    # exact third-derivative contraction in the cusp row: far below the old FD-of-kappa 1e-6
    assert s["a"] == pytest.approx(-2 * c / 3, abs=1e-10)
    assert s["b"] == pytest.approx(-c**2 / 9, abs=1e-10)
    assert cp.dx("c")[0] == pytest.approx(-1 / 3, abs=1e-9)
    with pytest.warns(DeprecationWarning):
        assert cp.dparams == cp.sensitivities        # the old name, kept for a while


def test_cusp_from_fold_continuation_matches_direct_solver():
    prob = cusp_problem(c=0.6)
    br = cont.continuation(prob, "b", cont.ContinuationSettings(ds=0.05, ds_max=0.2, stop_at=("LP",)),
                           x0=np.array([-1.5]), p0={"b": -3.0})
    fb = cont.fold_continuation(prob, br.points("LP")[0], params=("b", "a"),
                                opts=cont.ContinuationSettings(ds=0.02, ds_max=0.1, direction=-1,
                                                               bounds={"a": (-1.0, 1.0)}))
    (cp,) = fb.points("CP")
    assert cp.located
    assert cp.p["a"] == pytest.approx(-0.12, abs=1e-9) and cp.p["b"] == pytest.approx(-0.008, abs=1e-9)
    assert cp.x[0] == pytest.approx(-0.2, abs=1e-9)


def test_fold_continuation_from_foldpoint_matches_direct_solves():
    prob = bratu_mu(20)
    fp = cont.locate_fold(prob, 1.1 * np.sin(np.pi * np.linspace(0, 1, 22)[1:-1]), {"lam": 3.5, "mu": 0.0},
                          param="lam").raise_if_failed()
    opts = cont.ContinuationSettings(ds=0.05, ds_max=0.2, bounds={"mu": (-0.5, 0.5)}, max_steps=40)
    fb = cont.fold_continuation(prob, fp, params=("lam", "mu"), opts=opts)
    assert fb.success and fb.stop_reason == "reached mu = 0.5 (upper bound)"
    mu, lam = fb.param("mu"), fb.param("lam")
    assert np.all(np.diff(mu) > 0)
    # every traced point is a fold: compare with direct solves at the same mu
    for i in range(0, len(fb), max(1, len(fb) // 5)):
        f = cont.locate_fold(prob, fb.x[i], {"lam": lam[i], "mu": mu[i]}, param="lam", tol=1e-12)
        assert f.converged and abs(f.p["lam"] - lam[i]) < 1e-9
    # slope of the traced curve at the start equals the IFT sensitivity
    dlam_dmu = fb.tangent[0, -2] / fb.tangent[0, -1]
    assert dlam_dmu == pytest.approx(fp.sensitivity("mu")["lam"], rel=1e-6)
    # along the fold curve: fold_test (normalised w.F_xx(v,v)) keeps its sign -> no cusp
    assert not fb.points("CP") and np.all(fb.observables["fold_test"] < 0)
