"""1-D Bratu problem u'' + lam e^u = 0, u(0) = u(1) = 0: fold at lam* = 3.513830719125161."""
import numpy as np
import pytest

import continuation as cont

LAM_STAR = 3.513830719125161  # exact fold of the continuous problem


def bratu(N, analytic=True):
    h = 1.0 / (N + 1)

    def F(u, p):
        r = -2.0 * u
        r[1:] += u[:-1]
        r[:-1] += u[1:]
        return r / h**2 + p[0] * np.exp(u)

    def J(u, p):
        return (np.diag(-2.0 / h**2 + p[0] * np.exp(u)) + np.diag(np.full(N - 1, 1 / h**2), 1)
                + np.diag(np.full(N - 1, 1 / h**2), -1))

    kw = dict(jac_x=J, jac_p=lambda u, p: np.exp(u)[:, None]) if analytic else {}
    return cont.Problem(F, np.zeros(N), {"lam": 0.0}, observables={"umax": lambda u, p: u.max()}, **kw)


def fold_of(N, analytic=True):
    prob = bratu(N, analytic)
    opts = cont.ContinuationSettings(ds=0.1, ds_max=0.5, bounds={"lam": (-1, 4)}, stop_at=("LP",))
    br = cont.continuation(prob, "lam", opts)
    assert "first LP" in br.stop_reason and br.status is cont.StopStatus.SPECIAL_POINT
    (lp,) = br.points("LP")
    assert lp.located
    return lp, br


def test_bratu_fold_N100():
    lp, br = fold_of(100)
    assert abs(lp.p["lam"] - LAM_STAR) < 1e-3
    # the fold solution has max u ~ 1.1868 (continuous value 1.18684...)
    assert lp.observables["umax"] == pytest.approx(1.18684, abs=2e-3)
    assert br.n_steps < 30
    # the defining system: F_x singular at the located fold
    J = bratu(100).jac_x(lp.x, np.array([lp.p["lam"]]))
    smin = np.linalg.svd(J, compute_uv=False)[-1]
    assert smin < 1e-8


def test_bratu_fold_converges_second_order():
    errs = []
    Ns = (25, 50, 100)
    for N in Ns:
        lp, _ = fold_of(N)
        errs.append(abs(lp.p["lam"] - LAM_STAR))
    errs = np.array(errs)
    assert np.all(np.diff(errs) < 0)
    hs = 1.0 / (np.array(Ns) + 1)
    orders = np.log(errs[:-1] / errs[1:]) / np.log(hs[:-1] / hs[1:])
    assert np.all(np.abs(orders - 2.0) < 0.15)  # O(h^2)


def test_bratu_fd_jacobians_give_same_fold():
    lp_a, _ = fold_of(40, analytic=True)
    lp_fd, _ = fold_of(40, analytic=False)
    assert abs(lp_a.p["lam"] - lp_fd.p["lam"]) < 1e-8
