"""The documented geometric optimizations reach an optimum (issue 19, finding 3).

``mlg optimize --vars k,l_u,s_l,l4`` (README) and ``... --bound l4=0.31:0.33`` (docs/model.md)
ended with "no start reached a feasible optimum: left the region: the side-stay of this design
never straightens" (SLSQP stepped to an l4 where it does not, and a start outside the region was
lost).  Their API equivalents (fewer starts, to stay fast) are checked here against independent
numbers: the lock ability re-solved from scratch on the optimum's gear, F_uc by a cold cusp solve,
the first-order optimality (KKT) with the gradients by central differences of re-solved designs,
and the region's edge by the structural-angle check on either side of it.  A bound set where no
start is feasible ends in one line with the closest start's reason, once."""
import math
import subprocess
import sys

import numpy as np
import pytest

from mlg_pin.analysis.branches import lock as find_lock, structural_angle
from mlg_pin.analysis.unlock import critical_unlock
from mlg_pin.design.evaluator import DesignEvaluator, design_space, side_stay_straightens
from mlg_pin.design.optimization import optimize
from mlg_pin.errors import GearError

DEG = math.pi / 180
VARS = ("k", "l_u", "s_l", "l4")
#: the default design's lock ability (deg): the optimization's target
TOL_DEG = 0.1


@pytest.fixture(scope="module")
def target_deg(gear):
    return math.degrees(DesignEvaluator(gear).evaluate([6000.0, 0.34, 0.225]).raise_if_failed()
                        .initial_overcentre_angle)


def _run(gear, bounds, n_starts, target_deg):
    names, box, how = design_space(gear, VARS, bounds)
    ev = DesignEvaluator(gear, bounds=box, variables=names)
    return ev, box, how, optimize(ev, target_deg, TOL_DEG, n_starts=n_starts)


@pytest.fixture(scope="module")
def bounded(gear, target_deg):
    """docs/model.md: --bound l4=0.31:0.33, one start (the default design)."""
    return _run(gear, {"l4": (0.31, 0.33)}, 1, target_deg)


@pytest.fixture(scope="module")
def default_bounds(gear, target_deg):
    """The README's --vars k,l_u,s_l,l4 (l4's default bound, file value +- 50 %), two starts: the
    second, a Sobol point at l4 = 0.43 m, does not lock the gear and is moved into the region."""
    return _run(gear, None, 2, target_deg)


def test_the_l4_bound_is_clipped_to_where_the_side_stay_straightens(gear, bounded):
    _, box, how, _ = bounded
    lo = box[3, 0]
    assert 0.31 < lo < 0.3105 and box[3, 1] == 0.33
    assert "straightens" in how[3]
    # the edge, independently: the straight side-stay exists just inside it, not at the asked 0.31
    structural_angle(gear.at(gear.parameter_vector(l4=lo)))
    with pytest.raises(GearError, match="never straightens"):
        structural_angle(gear.at(gear.parameter_vector(l4=0.31)))
    assert not side_stay_straightens(gear, gear.parameter_vector(l4=lo - 2e-5 * 2))


def _check_optimum(gear, ev, result, target_deg):
    best = result.best
    assert best.ok and all(r.success for r in result.runs)
    p = gear.parameter_vector(**dict(zip(VARS, best.design)))
    # the constraint, re-solved from scratch on the optimum's own gear
    g = gear.at(p)
    x, _ = find_lock(g, gear.parameter_vector(base=p, F_u=0.0, M_act=0.0), structural_angle(g))
    assert abs(math.degrees(g.overcentre_angle(x)) - target_deg) <= TOL_DEG + 1e-9
    # F_uc by a cold cusp solve
    assert best.critical_unlock_force == pytest.approx(critical_unlock(gear, p).critical_unlock_force, rel=1e-8)
    # KKT with central-difference gradients (one-sided, second order, at the region's edge)
    fd_ev = DesignEvaluator(gear, bounds=ev.bounds, variables=VARS)
    span = ev.bounds[:, 1] - ev.bounds[:, 0]
    z = ev.scale(best.design)
    gF, gT = np.zeros(4), np.zeros(4)
    for i in range(4):
        h = 1e-4 * span[i]
        pts = [best.design.copy() for _ in range(3)]
        if z[i] <= 1e-6:                  # forward: (-3 f0 + 4 f1 - f2) / 2h
            for j, s in enumerate((0, 1, 2)):
                pts[j][i] += s * h
            ev3 = [fd_ev.evaluate(d).raise_if_failed() for d in pts]
            gF[i] = (-3 * ev3[0].critical_unlock_force + 4 * ev3[1].critical_unlock_force
                     - ev3[2].critical_unlock_force) / (2 * h)
            gT[i] = (-3 * ev3[0].initial_overcentre_angle + 4 * ev3[1].initial_overcentre_angle
                     - ev3[2].initial_overcentre_angle) / (2 * h)
        else:
            up, dn = best.design.copy(), best.design.copy()
            up[i] += h
            dn[i] -= h
            eu, ed = fd_ev.evaluate(up).raise_if_failed(), fd_ev.evaluate(dn).raise_if_failed()
            gF[i] = (eu.critical_unlock_force - ed.critical_unlock_force) / (2 * h)
            gT[i] = (eu.initial_overcentre_angle - ed.initial_overcentre_angle) / (2 * h)
    np.testing.assert_allclose(best.grad_force, gF, rtol=2e-3, atol=1e-3 * np.abs(gF).max())
    lower, upper = z <= 1e-6, z >= 1 - 1e-6
    free = ~(lower | upper)
    assert free.any()
    gFs, gTs = gF * span, gT * span
    mu = float(gFs[free] @ gTs[free] / (gTs[free] @ gTs[free]))
    r = gFs - mu * gTs
    assert np.linalg.norm(r[free]) <= 1e-3 * np.linalg.norm(gFs)
    # at an active bound F_uc can only fall by leaving the box (on the constraint surface)
    assert np.all(r[lower] > 0) and np.all(r[upper] < 0)
    return best


def test_bound_l4_031_033_reaches_an_optimum_that_satisfies_kkt(gear, bounded, target_deg):
    ev, box, _, result = bounded
    best = _check_optimum(gear, ev, result, target_deg)
    # less force than the paper's three variables at the same lock ability (l4 is a fourth freedom)
    assert best.critical_unlock_force < 3522.9
    assert best.design[3] == pytest.approx(box[3, 0])          # on the region's edge


def test_vars_with_l4_default_bound_reaches_an_optimum_from_every_start(gear, default_bounds, target_deg):
    ev, box, _, result = default_bounds
    assert box[3, 1] == pytest.approx(1.5 * 0.3184)         # the upper end straightens: kept
    assert len(result.runs) == 2
    _check_optimum(gear, ev, result, target_deg)


def test_no_feasible_start_is_one_line_with_the_closest_starts_reason(gear, target_deg):
    # k alone in 2-3 kN/m cannot hold the default lock ability (the file's k, 6 kN/m, does)
    ev = DesignEvaluator(gear, bounds=[(2000.0, 3000.0)], variables=("k",))
    with pytest.raises(GearError) as err:
        optimize(ev, target_deg, TOL_DEG, n_starts=2)
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith("no start reached a feasible optimum (2 starts); the closest")
    assert msg.count("no start reached") == 1
    # the reason is given once, with where the closest start ended against the target
    assert "ended at theta_ov0 = " in msg and f"{target_deg:.3f}" in msg


def test_cli_bound_range_without_a_straight_side_stay_is_one_line_before_any_work(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "mlg_pin.cli", "optimize", "--vars", "k,l_u,s_l,l4",
                           "--bound", "l4=0.25:0.3", "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mlg: error: design variable 'l4': the side-stay never straightens")
    assert not out.exists()


def test_lock_angle_of_a_design_outside_the_region_agrees_with_its_evaluation(gear):
    """The GA's constraint (``lock_angle``) and its objective (``evaluate``) judge a design by its
    own straight side-stay, not by the last design's: outside the region both say no_lock."""
    from mlg_pin.design.evaluator import DesignError
    ev = DesignEvaluator(gear, bounds=[(2000.0, 8000.0), (0.2, 0.5), (0.05, 0.4), (0.29, 0.33)], variables=VARS)
    ev.evaluate(ev.default_design).raise_if_failed()
    outside = [6000.0, 0.34, 0.225, 0.305]
    with pytest.raises(DesignError) as err:
        ev.lock_angle(outside)
    assert err.value.reason == "no_lock" and "never straightens" in str(err.value)
    e = ev.evaluate(outside)
    assert not e.ok and e.reason == "no_lock"


def test_cli_no_feasible_start_is_one_line_of_its_own_printed_once(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "mlg_pin.cli", "optimize", "--vars", "k", "--bound", "k=2000:3000",
                           "--quick", "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2
    # the progress bar's line is closed first: the error is a line of its own, at the end
    last = proc.stderr.replace("\r", "\n").strip().splitlines()[-1]
    assert last.startswith("mlg: error: no start reached a feasible optimum (2 starts); the closest, from ")
    assert proc.stderr.count("no start reached") == 1 and proc.stderr.count("Positive directional") == 1
    assert not out.exists()
