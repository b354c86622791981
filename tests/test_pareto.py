"""The Pareto-front machinery (``design.pareto``) on problems whose answer is known in closed form.

f_i(x) = |x - a_i|^2 in the plane: the Pareto set is the convex hull of the a_i (the segment for
two objectives, the triangle for three).  Two objectives, d = |a_1 - a_0|: the front is
sqrt(f_0) + sqrt(f_1) = d, and min f_0 s.t. f_1 <= eps has f_0* = (d - sqrt(eps))^2 with the
multiplier lambda = -d f_0*/d eps = (d - sqrt(eps)) / sqrt(eps).  Three objectives: stationarity
2 (x - a_0) + 2 lambda_1 (x - a_1) + 2 lambda_2 (x - a_2) = 0 gives x in closed form from the
multipliers, x = (a_0 + lambda_1 a_1 + lambda_2 a_2) / (1 + lambda_1 + lambda_2), and the
multipliers are the front's slopes, checked by finite differences of re-solved fronts.  The
hypervolume against the area under the closed-form front and against a staircase sum by hand."""
import math

import numpy as np
import pytest

from mlg_pin.design.pareto import (Problem, Values, dominates, epsilon_grid, hypervolume, knee_index, non_dominated,
                                   pareto_front)
from mlg_pin.errors import InputError

A = np.array([[0.0, 0.0], [1.0, 0.5], [0.2, 1.0]])
#: SLSQP's tolerance here: the closed forms are checked to 1e-8, so the solves converge well below
TIGHT = 1e-15


def quadratics(m, a=A, start=(0.9, -1.0)):
    a = a[:m]
    calls = [0]

    def evaluate(x):
        calls[0] += 1
        return Values(np.sum((x - a) ** 2, axis=1), 2 * (x - a), np.zeros(0), np.zeros((0, 2)))
    return Problem(("x", "y"), [[-2.0, 2.0], [-2.0, 2.0]], tuple(f"f{i}" for i in range(m)), (), evaluate,
                   lambda: calls[0], start=np.array(start))


@pytest.fixture(scope="module")
def front2():
    return pareto_front(quadratics(2), n_points=10, ftol=TIGHT)


@pytest.fixture(scope="module")
def front3():
    return pareto_front(quadratics(3), n_points=6, ftol=TIGHT)


def test_two_objective_front_points_satisfy_the_closed_form(front2):
    d = float(np.linalg.norm(A[1] - A[0]))
    assert len(front2.points) == 12          # 10 grid nodes + the two extreme points
    for p in front2.points:
        assert math.sqrt(p.f[0]) + math.sqrt(p.f[1]) == pytest.approx(d, rel=1e-8)
        if p.kind == "epsilon":
            eps = p.eps[0]
            assert p.f[0] == pytest.approx((d - math.sqrt(eps)) ** 2, rel=1e-8)
            assert p.multipliers[0] == pytest.approx((d - math.sqrt(eps)) / math.sqrt(eps), rel=1e-8)


def test_extreme_points_ideal_and_nadir_are_the_closed_form_ones(front2):
    d2 = float(np.sum((A[1] - A[0]) ** 2))
    np.testing.assert_allclose(front2.ideal, [0.0, 0.0], atol=1e-10)
    np.testing.assert_allclose(front2.nadir, [d2, d2], rtol=1e-8)
    np.testing.assert_allclose(front2.single_objective.design, A[0], atol=1e-8)


def test_knee_of_the_symmetric_two_objective_front_is_its_middle():
    # normalized, the front is sqrt(u) + sqrt(v) = 1: farthest from u + v = 1 at u = v = 1/4; of
    # the grid nodes eps = 3/4, 1/2, 1/4 (normalized) the last is exactly there
    fr = pareto_front(quadratics(2), n_points=3, ftol=TIGHT)
    knee = fr.points[fr.knee]
    np.testing.assert_allclose(fr.normalized(knee.f), [0.25, 0.25], rtol=1e-8)


def test_three_objective_front_lies_on_the_closed_form_pareto_set(front3):
    assert len(front3.points) >= 20
    for p in front3.points:
        if p.kind != "epsilon":
            continue
        lam = np.r_[1.0, p.multipliers]
        x = lam @ A / lam.sum()
        np.testing.assert_allclose(p.design, x, atol=1e-8)
        w = np.linalg.solve(np.c_[A[1] - A[0], A[2] - A[0]], p.design - A[0])    # barycentric: inside the triangle
        assert w.min() >= -1e-8 and w.sum() <= 1 + 1e-8


def test_multipliers_are_the_slopes_of_the_front_by_finite_differences(front3):
    """d f_0* / d eps_j = -lambda_j: re-solve min f_0 s.t. f_j <= eps_j +- h (central differences)."""
    from mlg_pin.design.pareto import _solve
    problem = quadratics(3)
    scale = front3.nadir - front3.ideal
    checked = 0
    for p in front3.points:
        if p.kind != "epsilon" or np.any(p.multipliers < 1e-3):     # both bounds active
            continue
        for j in range(2):
            h = 1e-4 * scale[j + 1]
            fs = []
            for s in (+1, -1):
                eps = p.eps.copy()
                eps[j] += s * h
                q = _solve(problem, 0, [1, 2], eps, problem.scale(p.design), scale, np.zeros(0), ftol=TIGHT)
                fs.append(q.f[0])
            assert -(fs[0] - fs[1]) / (2 * h) == pytest.approx(p.multipliers[j], rel=2e-5)
            checked += 1
    assert checked >= 4


def test_front_is_non_dominated_and_every_point_was_kkt_checked(front3):
    F = front3.objectives
    assert len(non_dominated(F)) == len(F)
    assert all(p.kkt_residual <= 1e-4 for p in front3.points)


def test_grid_nodes_no_design_meets_are_dropped_with_their_reason(front3):
    # eps_1 + eps_2 small: sqrt(eps_1) + sqrt(eps_2) < |a_1 - a_2| cannot be met
    d12 = float(np.linalg.norm(A[1] - A[2]))
    impossible = [r for r in front3.rejected if math.sqrt(r["eps"][0]) + math.sqrt(r["eps"][1]) < d12]
    assert impossible and all("infeasible" in r["reason"] for r in impossible)


def test_hypervolume_of_the_closed_form_front():
    """sqrt(f_0) + sqrt(f_1) = 1 in [0, 1]^2 (ideal 0, nadir 1), reference 1.1: the dominated area is
    1.21 - int_0^1 (1 - sqrt t)^2 dt = 1.21 - 1/6; a staircase of N points on the front is below it
    by at most the sum of its steps' rectangles, and equals the staircase sum by hand."""
    t = np.linspace(0.0, 1.0, 401)
    F = np.c_[t ** 2, (1 - t) ** 2]
    hv = hypervolume(F, [0.0, 0.0], [1.0, 1.0])
    by_hand = sum((1.1 - F[i, 0]) * ((1.1 if i == 0 else F[i - 1, 1]) - F[i, 1]) for i in range(len(F)))
    assert hv == pytest.approx(by_hand, rel=1e-12)
    steps = float(np.sum(np.diff(F[:, 0]) * -np.diff(F[:, 1])))
    assert 1.21 - 1 / 6 - steps <= hv <= 1.21 - 1 / 6


def test_hypervolume_of_one_point_is_its_box_in_normalized_objectives():
    assert hypervolume([[2.0, 30.0, 5.0]], [0.0, 10.0, 0.0], [4.0, 50.0, 10.0]) == pytest.approx(0.6 * 0.6 * 0.6)


def test_dominance_and_knee_on_small_sets():
    assert dominates([1, 2], [1, 3]) and not dominates([1, 3], [1, 3]) and not dominates([0, 4], [1, 3])
    assert list(non_dominated([[1, 3], [2, 2], [2, 3], [1, 3]])) == [0, 1]
    assert knee_index(np.array([[0, 1], [0.2, 0.2], [0.5, 0.4], [1, 0]]), np.array([[0, 1], [1, 0]])) == 1


def test_epsilon_grid_is_a_snake_between_nadir_and_ideal():
    nodes = epsilon_grid([0, 0, 0], [1, 1, 1], 3, 3)
    assert len(nodes) == 9
    steps = [np.abs(b - a).sum() for a, b in zip(nodes, nodes[1:])]
    assert np.allclose(steps, 0.25)              # consecutive nodes are neighbours
    assert all(0 < v < 1 for n in nodes for v in n)


def test_bad_problems_are_one_line_errors_before_any_solve():
    ev = quadratics(2).evaluate
    with pytest.raises(InputError, match="at least two objectives"):
        Problem(("x", "y"), [[0, 1], [0, 1]], ("f",), (), ev)
    with pytest.raises(InputError, match="low end below"):
        Problem(("x", "y"), [[0, 1], [1, 0]], ("f", "g"), (), ev)
    with pytest.raises(InputError, match="2 variables but 1 bounds"):
        Problem(("x", "y"), [[0, 1]], ("f", "g"), (), ev)
    with pytest.raises(InputError, match="n_points"):
        pareto_front(quadratics(2), n_points=0)


def test_nsga2_on_the_analytic_problem_approaches_the_closed_form_and_stays_below_our_hypervolume(front2):
    """pymoo's NSGA-II through ``design.nsga`` (scaled variables, objectives as F): its feasible
    front lies near sqrt(f_0) + sqrt(f_1) = d, and its hypervolume (same ideal, nadir and
    reference) is at most the exact front's, 1.21 - 1/6 in normalized objectives."""
    from mlg_pin.design.nsga import nsga2
    d = float(np.linalg.norm(A[1] - A[0]))
    r = nsga2(quadratics(2), population=20, generations=40, seed=1)
    assert len(r.front) >= 10 and r.evaluations == 20 * 40
    gap = np.sqrt(r.front[:, 0]) + np.sqrt(r.front[:, 1]) - d
    assert np.all(gap >= -1e-12) and np.median(gap) < 0.05
    assert r.hypervolume(front2.ideal, front2.nadir) <= 1.21 - 1 / 6


def test_nsga2_treats_a_broken_constraint_as_infeasible():
    """min |x - a_0|^2, |x - a_1|^2 s.t. x <= 0.5 (g = x - 0.5): no front point beyond it."""
    from mlg_pin.design.nsga import nsga2
    base = quadratics(2)

    def evaluate(x):
        v = base.evaluate(x)
        return Values(v.f, v.df, np.array([x[0] - 0.5]), np.array([[1.0, 0.0]]))
    p = Problem(("x", "y"), base.bounds, base.objectives, ("x <= 0.5",), evaluate, base.evaluations,
                screen=lambda x: np.array([x[0] - 0.5]))
    r = nsga2(p, population=20, generations=20, seed=0)
    assert len(r.front) and np.all(r.designs[:, 0] <= 0.5)


def test_an_objective_that_does_not_conflict_is_shifted_not_divided_by_zero():
    """f_2 = 3 everywhere conflicts with nothing: ideal = nadir = 3, and the hypervolume is the
    two others' times 1.1 (the reference point's extent beyond it in f_2)."""
    base = quadratics(2)

    def evaluate(x):
        v = base.evaluate(x)
        return Values(np.r_[v.f, 3.0], np.vstack([v.df, np.zeros(2)]), v.g, v.dg)
    p = Problem(("x", "y"), base.bounds, base.objectives + ("three",), (), evaluate, base.evaluations,
                start=base.start)
    fr = pareto_front(p, n_points=4, ftol=TIGHT)
    assert fr.ideal[2] == fr.nadir[2] == 3.0
    two = hypervolume(fr.objectives[:, :2], fr.ideal[:2], fr.nadir[:2])
    assert fr.hypervolume() == pytest.approx(1.1 * two, rel=1e-12)
