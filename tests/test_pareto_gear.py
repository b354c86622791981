"""The Pareto front of the bundled main gear as a real two-objective problem: min F_uc and min k
subject to the lock-ability band of design/optimization.py (theta_ov0 within 0.1 deg of the
default design's), over the paper's (k, l_u, s_l) and bounds.

Nothing is taken from the front's own solves: every point is re-solved cold (a fresh evaluator,
its lock and cusp found from a scan), the band re-checked there, and no design of a brute-force
sample (a grid in (l_u, s_l) with k solved from theta_ov0 = target, ``constraint_scan``) dominates
a front point.  The front's slope, the multiplier of the bound on k, against finite differences of
re-solved front points."""
import math

import numpy as np
import pytest

from mlg_pin.design.evaluator import DesignEvaluator
from mlg_pin.design.optimization import constraint_scan
from mlg_pin.design.pareto import _solve, dominates, pareto_front
from mlg_pin.design.spring_objectives import spring_problem
from mlg_pin.errors import InputError

DEG = math.pi / 180
TOL = 0.1 * DEG


@pytest.fixture(scope="module")
def target(gear):
    ev = DesignEvaluator(gear)
    return ev.evaluate(ev.default_design).raise_if_failed().initial_overcentre_angle


@pytest.fixture(scope="module")
def front(gear, target):
    ev = DesignEvaluator(gear)
    return ev, pareto_front(spring_problem(ev, ["F_uc", "k"], target, TOL), n_points=5)


def test_every_front_point_is_reproduced_by_a_cold_solve_and_meets_the_band(gear, front, target):
    _, fr = front
    assert len(fr.points) >= 5
    for p in fr.points:
        e = DesignEvaluator(gear).evaluate(p.design).raise_if_failed()      # a fresh evaluator: cold starts
        assert e.critical_unlock_force == pytest.approx(p.f[0], rel=1e-8)
        assert p.f[1] == pytest.approx(p.design[0], rel=1e-15)            # k is the stiffness itself
        assert abs(e.initial_overcentre_angle - target) <= TOL * (1 + 1e-6)
        assert p.kkt_residual <= 1e-4


def test_front_trades_stiffness_for_unlock_force(front):
    _, fr = front
    F = fr.objectives
    assert np.all(np.diff(F[:, 0]) > 0) and np.all(np.diff(F[:, 1]) < 0)   # sorted by F_uc: k falls
    assert fr.single_objective.f[0] == pytest.approx(F[0, 0], rel=1e-12)


def test_no_brute_force_design_dominates_a_front_point(gear, front, target):
    ev, fr = front
    scan = constraint_scan(DesignEvaluator(gear), target, 10, 10, TOL)
    ok = np.isfinite(scan.force)
    sample = np.c_[scan.force[ok], scan.stiffness[ok]]
    assert len(sample) >= 30
    for p in fr.points:
        assert not any(dominates(s, p.f, tol=1e-6 * np.abs(p.f)) for s in sample)


def test_the_front_slope_is_the_multiplier_by_finite_differences(gear, front):
    """d F_uc* / d k_max = -multiplier, from two re-solves of min F_uc s.t. k <= k_max +- h."""
    ev, fr = front
    p = next(q for q in fr.points if q.kind == "epsilon" and q.multipliers[0] > 0)
    problem = spring_problem(ev, ["F_uc", "k"], ev.evaluate(ev.default_design).initial_overcentre_angle, TOL)
    scale = fr.nadir - fr.ideal
    h = 1e-3 * scale[1]
    fs = [_solve(problem, 0, [1], p.eps + s * h, problem.scale(p.design), scale, np.ones(2)).f[0] for s in (+1, -1)]
    assert -(fs[0] - fs[1]) / (2 * h) == pytest.approx(p.multipliers[0], rel=1e-3)


def test_objectives_are_checked_in_one_line(gear):
    ev = DesignEvaluator(gear)
    for bad, words in (("F_uc", "at least two"), ("F_uc,F_uc", "named twice"), ("F_uc,m", "neither F_uc"),
                       ("k,l_u", "must be F_uc"), ("F_uc:up_lock,k", "locked state")):
        with pytest.raises(InputError, match=words):
            spring_problem(ev, bad.split(","), -0.8)


def test_mlg_optimize_objectives_writes_the_front_the_comparison_and_the_figure(tmp_path, capsys):
    import json
    from mlg_pin.cli import main
    out = tmp_path / "front"
    assert main(["optimize", "--objectives", "F_uc,k", "--quick", "--quiet", "--out", str(out)]) == 0
    r = json.loads((out / "pareto.json").read_text())
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["pareto.json", "pareto.md",
                                                                                     "pareto.png"]
    front = [p["objectives"] for p in r["front"]]
    assert len(front) >= 5 and r["chosen_design"] == r["front"][r["knee_index"]]
    F = np.array([[p["F_uc_N"], p["k_N_per_m"]] for p in front])
    assert not any(dominates(a, b) for a in F for b in F)
    assert r["single_objective_optimum"]["objectives"]["F_uc_N"] == pytest.approx(F[:, 0].min(), rel=1e-12)
    assert r["nsga2"]["runs"] and r["comparison"]["model_evaluations_ours"] > 0
    assert "Chosen design (the knee)" in (out / "pareto.md").read_text()
    assert "chosen design (knee)" in capsys.readouterr().out


def test_mlg_optimize_objectives_refuses_a_bad_name_before_any_work(tmp_path, capsys):
    from mlg_pin.cli import main
    assert main(["optimize", "--objectives", "F_uc,zz", "--out", str(tmp_path / "x")]) == 2
    assert "'zz' is neither F_uc nor a design variable" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
