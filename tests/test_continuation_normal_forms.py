"""Normal forms with known bifurcation structure: cusp, transcritical, pitchfork, circle."""
import numpy as np
import pytest

import continuation as cont
from normal_forms import cusp_problem


def test_cusp_folds_fold_curve_and_cusp():
    prob = cusp_problem()
    br = cont.continuation(prob, "b", cont.ContinuationSettings(ds=0.01, ds_max=0.2, bounds={"b": (-2, 2)}))
    assert br.success and "upper bound" in br.stop_reason
    assert br.param("b")[-1] == pytest.approx(2.0, abs=1e-12)
    lps = br.points("LP")
    assert len(lps) == 2
    b_fold = 2 / (3 * np.sqrt(3))  # b at the folds of x^3 - x - b, a = 1
    assert sorted(sp.p["b"] for sp in lps) == pytest.approx([-b_fold, b_fold], abs=1e-12)
    for sp in lps:
        assert sp.located and abs(abs(sp.x[0]) - 1 / np.sqrt(3)) < 1e-10
        # a = w F_xx(v,v) / w F_b = 6 x / (-1)
        assert sp.quadratic_coefficient == pytest.approx(-6 * sp.x[0], rel=1e-7)
        assert br.x[sp.index][0] == sp.x[0]
    # Two-parameter continuation from an LP straight off the branch
    lp = lps[0]
    fb = cont.fold_continuation(prob, lp, params=("b", "a"),
                                opts=cont.ContinuationSettings(ds=0.01, ds_max=0.1, direction=-1,
                                                               bounds={"a": (-1, 2)}))
    a, b = fb.param("a"), fb.param("b")
    assert fb.kind == "folds" and fb.x.shape == (len(fb), 1)
    assert np.max(np.abs(27 * b**2 - 4 * a**3)) < 1e-8       # traced to 1e-8
    assert np.all(np.abs(3 * fb.x[:, 0] ** 2 - a) < 1e-8)    # F_x = 0 on the curve
    cps = fb.points("CP")
    assert len(cps) == 1 and cps[0].located
    assert abs(cps[0].p["a"]) < 1e-6 and abs(cps[0].p["b"]) < 1e-6
    assert abs(cps[0].x[0]) < 1e-6
    # it went through the cusp and came back up on the other fold (a = 3 s^2)
    assert a[-1] == pytest.approx(2.0, abs=1e-12) and np.sign(fb.x[-1, 0]) != np.sign(fb.x[0, 0])


def test_transcritical_branch_point():
    # x (p - x): branches x = 0 and x = p cross at p = 0
    prob = cont.Problem(lambda x, p: np.array([x[0] * (p[0] - x[0])]), np.array([0.0]), {"p": -1.0},
                        stability=lambda x, p: -(p[0] - 2 * x[0]))
    br = cont.continuation(prob, "p", cont.ContinuationSettings(ds=0.05, ds_max=0.2, bounds={"p": (-1, 1)}))
    bps = br.points("BP")
    assert len(bps) == 1 and bps[0].located
    assert abs(bps[0].p["p"]) < 1e-9 and abs(bps[0].x[0]) < 1e-12
    # x = 0 is stable for p < 0, unstable for p > 0; the change is at the BP so no separate SC
    assert br.stable[0] and not br.stable[-1] and not br.points("SC")
    assert np.all(br.x == 0.0)


def test_pitchfork_branch_point():
    prob = cont.Problem(lambda x, p: np.array([x[0] * (p[0] - x[0] ** 2)]), np.array([0.0]), {"p": -0.7},
                        jac_x=lambda x, p: np.array([[p[0] - 3 * x[0] ** 2]]),
                        jac_p=lambda x, p: np.array([[x[0]]]))
    br = cont.continuation(prob, "p", cont.ContinuationSettings(ds=0.05, ds_max=0.3, bounds={"p": (-1, 1)}))
    bps = br.points("BP")
    assert len(bps) == 1 and bps[0].located and abs(bps[0].p["p"]) < 1e-9
    assert not br.points("LP")


def test_closed_branch_circle():
    prob = cont.Problem(lambda x, p: np.array([x[0] ** 2 + p[0] ** 2 - 1]), np.array([1.0]), {"p": 0.0})
    br = cont.continuation(prob, "p", cont.ContinuationSettings(ds=0.05, ds_max=0.2, max_steps=500))
    assert br.success and "closed loop" in br.stop_reason and br.status is cont.StopStatus.CLOSED_LOOP
    # once around: weighted arclength (theta = 1/2: |dz|^2 = dx^2/2 + dp^2/2) ~ 2 pi / sqrt(2)
    assert br.arclength[-1] == pytest.approx(2 * np.pi / np.sqrt(2), abs=0.1)
    assert np.max(np.abs(br.x[:, 0] ** 2 + br.p[:, 0] ** 2 - 1)) < 1e-9
    lps = sorted(sp.p["p"] for sp in br.points("LP"))
    assert lps == pytest.approx([-1.0, 1.0], abs=1e-10)
    assert br.n_steps < 100
