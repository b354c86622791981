"""Step-size control, branch-jump guards, stopping rules, events and input validation."""
import numpy as np
import pytest

import continuation as cont


def test_thin_hyperbola_no_branch_jump():
    # x^2 - p^2 = eps: the two sheets are 2 sqrt(eps) = 0.02 apart at p = 0 and the
    # followed sheet turns by 90 degrees there; large steps would jump along x = -p.
    eps = 1e-4
    prob = cont.Problem(lambda x, p: np.array([x[0] ** 2 - p[0] ** 2 - eps]), np.array([2.0]), {"p": -2.0},
                        jac_x=lambda x, p: np.array([[2 * x[0]]]), jac_p=lambda x, p: np.array([[-2 * p[0]]]))
    br = cont.continuation(prob, "p", cont.ContinuationSettings(ds=0.1, ds_max=0.5, bounds={"p": (-2, 2)}))
    assert br.success and "upper bound" in br.stop_reason and br.status is cont.StopStatus.BOUND
    assert np.all(br.x[:, 0] > 0)
    assert np.max(np.abs(br.x[:, 0] ** 2 - br.p[:, 0] ** 2 - eps)) <= 1e-10
    assert br.x[:, 0].min() == pytest.approx(np.sqrt(eps), rel=0.05)  # went round the tip
    assert not br.points("BP") and not br.points("LP")


def test_two_nearby_parallel_branches():
    d = 1e-3  # x = p^2 and x = p^2 + d
    prob = cont.Problem(lambda x, p: np.array([(x[0] - p[0] ** 2) * (x[0] - p[0] ** 2 - d)]),
                        np.array([1.0]), {"p": -1.0})
    br = cont.continuation(prob, "p", cont.ContinuationSettings(ds=0.1, ds_max=0.5, bounds={"p": (-1, 1)}))
    assert br.success and br.p[-1, 0] == pytest.approx(1.0, abs=1e-12)
    assert np.max(np.abs(br.x[:, 0] - br.p[:, 0] ** 2)) < 1e-6


def test_failing_corrector_shrinks_to_ds_min_and_says_why():
    def F(x, p):  # model undefined for p >= 0.5
        return np.array([np.nan]) if p[0] >= 0.5 else np.array([x[0] - p[0]])

    prob = cont.Problem(F, np.array([0.0]), {"p": 0.0}, jac_x=lambda x, p: np.eye(1),
                        jac_p=lambda x, p: -np.ones((1, 1)))
    opts = cont.ContinuationSettings(ds=0.1, ds_max=0.2, ds_min=1e-6, max_steps=500)
    br = cont.continuation(prob, "p", opts)
    assert not br.success
    assert "corrector failed to converge" in br.stop_reason and "ds_min" in br.stop_reason
    assert "non-finite residual" in br.stop_reason and "near p = 0.49999" in br.stop_reason
    assert br.status is cont.StopStatus.CORRECTOR_FAILED
    assert 0.5 - 1e-5 < br.p[-1, 0] < 0.5
    assert br.n_failed_steps > 5
    assert "stopped: corrector failed" in str(br)


def test_step_grows_on_easy_problem_and_respects_ds_max():
    prob = cont.Problem(lambda x, p: np.array([x[0] - 2 * p[0]]), np.array([0.0]), {"p": 0.0})
    opts = cont.ContinuationSettings(ds=1e-3, ds_max=0.1, bounds={"p": (-10, 1)})
    br = cont.continuation(prob, "p", opts)
    steps = np.diff(br.arclength)
    assert steps.max() <= 0.1 + 1e-12 and steps[0] == pytest.approx(1e-3)
    assert np.all(steps[1:12] / steps[:11] > 1.4)  # geometric growth by 1.5
    assert br.p[-1, 0] == 1.0 and br.x[-1, 0] == pytest.approx(2.0, abs=1e-9)


def test_direction_and_max_steps():
    prob = cont.Problem(lambda x, p: np.array([x[0] - p[0]]), np.array([0.0]), {"p": 0.0})
    br = cont.continuation(prob, "p", cont.ContinuationSettings(ds=0.01, ds_max=0.01, direction=-1, max_steps=7))
    assert len(br) == 8 and br.stop_reason.startswith("reached max_steps = 7")
    assert br.status is cont.StopStatus.MAX_STEPS and br.status == "max_steps"
    assert np.all(np.diff(br.p[:, 0]) < 0)
    # weighted arclength: |dz|^2 = dx^2/2 + dp^2/2 with dx = dp -> dp = ds
    assert br.p[-1, 0] == pytest.approx(-0.07, abs=1e-12)


def test_user_event_observable_bound_and_stability_change():
    # unit circle from (1, 0): event p = 0.5, stop when observable y = x drops below 0.2
    prob = cont.Problem(lambda x, p: np.array([x[0] ** 2 + p[0] ** 2 - 1]), np.array([1.0]), {"p": 0.0},
                        observables={"y": lambda x, p: x[0]}, events={"half": lambda x, p: p[0] - 0.5},
                        stability=lambda x, p: x[0] - 0.6)
    opts = cont.ContinuationSettings(ds=0.05, ds_max=0.2, observable_bounds={"y": (0.2, 2.0)})
    br = cont.continuation(prob, "p", opts)
    assert br.success and br.stop_reason == "reached y = 0.2 (lower bound)"
    assert br.status is cont.StopStatus.BOUND
    assert br.observables["y"][-1] == pytest.approx(0.2, abs=1e-9)
    assert br.p[-1, 0] == pytest.approx(np.sqrt(1 - 0.04), abs=1e-9)
    (uz,) = br.points("UZ")
    assert uz.name == "half" and uz.p["p"] == pytest.approx(0.5, abs=1e-9)
    assert uz.x[0] == pytest.approx(np.sqrt(0.75), abs=1e-9)
    (sc,) = br.points("SC")
    assert sc.x[0] == pytest.approx(0.6, abs=1e-9) and sc.p["p"] == pytest.approx(0.8, abs=1e-9)
    assert br.stable[0] and not br.stable[-1]
    # special points sit in the branch arrays, ordered along the branch
    idx = [sp.index for sp in br.special_points]
    assert idx == sorted(idx) and br.x[uz.index][0] == uz.x[0]


def test_parameter_scaling_large_parameter():
    # x = 1e-5 M with M ~ 1e5: p_scale makes one step cover the range sensibly
    prob = cont.Problem(lambda x, p: np.array([x[0] - 1e-5 * p[0]]), np.array([0.0]), {"M": 0.0, "F": 3.0},
                        p_scale={"M": 1e5}, x_scale=np.array([1.0]))
    br = cont.continuation(prob, "M", cont.ContinuationSettings(ds=0.1, ds_max=0.2, bounds={"M": (0, 1e5)}))
    assert br.stop_reason == "reached M = 100000 (upper bound)"
    assert br.param("M")[-1] == 1e5 and br.x[-1, 0] == pytest.approx(1.0, abs=1e-9)
    assert np.all(br.param("F") == 3.0) and 5 <= br.n_steps <= 12


def test_bad_input_raises_clear_value_errors():
    # one hierarchy: every deliberate error is a ContinuationError; input errors are also ValueErrors
    assert issubclass(cont.InputError, cont.ContinuationError) and issubclass(cont.InputError, ValueError)
    assert issubclass(cont.ConvergenceError, cont.ContinuationError)
    assert issubclass(cont.ConvergenceError, RuntimeError)
    with pytest.raises(cont.InputError, match="unknown parameter"):
        cont.Problem(lambda x, p: x, np.zeros(1), {"p": 0.0}).param_index("q")
    F = lambda x, p: np.array([x[0] - p[0]])
    with pytest.raises(ValueError, match="unknown parameter 'q'"):
        cont.continuation(cont.Problem(F, np.array([0.0]), {"p": 0.0}), "q")
    with pytest.raises(ValueError, match="shape"):
        cont.Problem(lambda x, p: np.array([1.0, 2.0]), np.array([0.0]), {"p": 0.0})
    with pytest.raises(ValueError, match="not finite"):
        cont.Problem(lambda x, p: np.array([np.inf]), np.array([0.0]), {"p": 0.0})
    with pytest.raises(ValueError, match="non-finite"):
        cont.Problem(F, np.array([np.nan]), {"p": 0.0})
    with pytest.raises(ValueError, match="jac_x must return shape"):
        cont.continuation(cont.Problem(F, np.array([0.0]), {"p": 0.0}, jac_x=lambda x, p: np.eye(2)), "p")
    prob = cont.Problem(F, np.array([0.0]), {"p": 0.0})
    assert list(prob.p_vector({"p": 2.0})) == [2.0]
    with pytest.raises(cont.ConvergenceError):
        cont.continuation(cont.Problem(lambda x, p: np.array([x[0] ** 2 + 1.0]), np.array([0.5]), {"p": 0.0}), "p")


def test_fold_in_large_units_with_scales():
    # theta-like state ~ 1, moment-like parameter ~ 1e4, residual in N.m:
    # F = 1e4 (x^3 - x) - M has folds at M = -+ 1e4 * 2 / (3 sqrt 3) = -+ 3849.0018
    prob = cont.Problem(lambda x, p: np.array([1e4 * (x[0] ** 3 - x[0]) - p[0]]), np.array([-1.2]),
                        {"M": 1e4 * (-1.728 + 1.2)}, jac_x=lambda x, p: np.array([[1e4 * (3 * x[0] ** 2 - 1)]]),
                        jac_p=lambda x, p: -np.ones((1, 1)), p_scale={"M": 1e4},
                        observables={"theta": lambda x, p: x[0]}, stability=lambda x, p: 3 * x[0] ** 2 - 1)
    opts = cont.ContinuationSettings(ds=0.05, ds_max=0.3, bounds={"M": (-2e4, 2e4)})
    br = cont.continuation(prob, "M", opts)
    assert br.success and br.stop_reason == "reached M = 20000 (upper bound)"
    lps = br.points("LP")
    m_fold = 1e4 * 2 / (3 * np.sqrt(3))
    assert [sp.p["M"] for sp in lps] == pytest.approx([m_fold, -m_fold], rel=1e-12)
    assert [sp.observables["theta"] for sp in lps] == pytest.approx([-1 / np.sqrt(3), 1 / np.sqrt(3)], abs=1e-10)
    # stable - unstable - stable, the changes being at the folds (no separate SC)
    assert br.stable[0] and br.stable[-1] and not br.points("SC")
    assert np.count_nonzero(np.diff(br.stable.astype(int))) == 2
    assert br.n_steps < 40


def test_a_start_on_a_bound_moving_out_of_it_stops_at_once():
    """Starting exactly on a parameter bound with the tangent pointing out of the box must not
    run away past it (a crossing test sees no sign change from a start on the bound)."""
    prob = cont.Problem(lambda x, p: np.array([x[0] - p[0]]), np.array([0.0]), {"p": 0.0})
    br = cont.continuation(prob, "p", cont.ContinuationSettings(direction=-1, bounds={"p": (0.0, 1.0)}))
    assert len(br) == 1 and "lower bound" in br.stop_reason
    assert br.status is cont.StopStatus.STARTED_OUT_OF_BOUNDS
    br = cont.continuation(prob, "p", cont.ContinuationSettings(direction=1, bounds={"p": (0.0, 1.0)}, ds_max=0.5))
    assert br.param_values("p")[-1] == pytest.approx(1.0) and "upper bound" in br.stop_reason
    assert br.status is cont.StopStatus.BOUND


def test_a_callback_that_raises_domain_error_ends_the_branch_at_the_domain_edge():
    # x = sqrt(p) is defined for p >= 0 only; the callbacks raise DomainError below (as a model
    # refusing a negative length does) and the Jacobian in p is a central difference that
    # reaches past the edge: the branch must end near p = 0, not abort with the exception.
    def check(p):
        if p[0] < 0:
            raise cont.DomainError(f"p = {p[0]:g} < 0")

    def F(x, p):
        check(p)
        return np.array([x[0] - np.sqrt(p[0])])

    def Jp(x, p):
        h = 1e-6
        check(p - h)
        return np.array([[-(np.sqrt(p[0] + h) - np.sqrt(p[0] - h)) / (2 * h)]])

    prob = cont.Problem(F, np.array([1.0]), {"p": 1.0}, jac_x=lambda x, p: np.eye(1), jac_p=Jp)
    opts = cont.ContinuationSettings(ds=0.1, ds_max=0.2, ds_min=1e-8, max_steps=500, bounds={"p": (-1.0, 2.0)},
                                     direction=-1)
    br = cont.continuation(prob, "p", opts)
    assert br.p[:, 0].min() < 1e-3 and br.p[:, 0].min() >= 0.0       # it reached the edge
    assert br.status is cont.StopStatus.CORRECTOR_FAILED and "outside the domain" in br.stop_reason
    assert np.max(np.abs(br.x[:, 0] - np.sqrt(br.p[:, 0]))) <= 1e-8   # every point solves F = 0
    assert issubclass(cont.DomainError, cont.ContinuationError) and issubclass(cont.DomainError, ValueError)
