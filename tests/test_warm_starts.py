"""A guess only seeds (issue 23, item 1): every function that takes a guess, a seed, a start state
or a warm start answers at the parameters it is asked about.  Each is driven with a guess from
another design (another spring stiffness k, the airframe point A deflected 5 mm along Y, the upper
lock link 10 mm longer) and its answer checked against a cold solve of the asked design (no
guess), to ~1e-9 relative; the cusp's parameters must equal the asked ones but for the two loads
it solves for."""
import math

import numpy as np
import pytest

from mlg_pin.analysis import geometry_study
from mlg_pin.analysis.branches import lock as find_lock, structural_angle
from mlg_pin.analysis.folds import moment_line
from mlg_pin.analysis.nearby import SAME_STATE, Known, Status, nearby_cusp, nearby_lock
from mlg_pin.analysis.spring_study import table2_cases
from mlg_pin.analysis.sweep import curve_point
from mlg_pin.analysis.unlock import critical_unlock, unlock_case
from mlg_pin.design.evaluator import DesignEvaluator
from mlg_pin.model import statics
from mlg_pin.studies.evaluate import COLUMNS, SampleEvaluator, make_job

DEG = math.pi / 180
REL = 1e-9
#: the asked designs, each other than the file's (where the guesses come from)
DESIGNS = {"k+100 N/m": dict(k=6100.0), "delta_A_y=5mm": dict(delta_A_y=0.005), "l4+10mm": dict(l4=0.3284)}


@pytest.fixture(scope="module")
def nominal_cusp(gear):
    return critical_unlock(gear)


@pytest.fixture(scope="module")
def cold_cusps(gear):
    return {name: critical_unlock(gear, gear.parameter_vector(**kw)) for name, kw in DESIGNS.items()}


def _loads(gear):
    return [gear.param_index(gear.roles.unlock_force.name), gear.param_index(gear.roles.retraction_moment.name)]


@pytest.mark.parametrize("name", list(DESIGNS))
@pytest.mark.parametrize("as_cusp", [False, True], ids=["guess=(x, p)", "guess=Cusp"])
def test_critical_unlock_with_another_designs_cusp_as_guess_answers_for_the_asked_design(
        gear, nominal_cusp, cold_cusps, name, as_cusp):
    p = gear.parameter_vector(**DESIGNS[name])
    cold = cold_cusps[name]
    # the asked design's answer differs from the guess's: the check below is not vacuous
    assert abs(cold.critical_unlock_force - nominal_cusp.critical_unlock_force) > 30.0
    guess = nominal_cusp if as_cusp else (nominal_cusp.x, nominal_cusp.p)
    warm = critical_unlock(gear, p, guess=guess)
    assert warm.critical_unlock_force == pytest.approx(cold.critical_unlock_force, rel=REL)
    assert warm.critical_unlock_angle == pytest.approx(cold.critical_unlock_angle, rel=REL)
    assert warm.retraction_moment == pytest.approx(cold.retraction_moment, rel=1e-7)
    keep = np.ones(len(p), bool)
    keep[_loads(gear)] = False
    np.testing.assert_array_equal(warm.p[keep], p[keep])
    # its state is an equilibrium of the asked design (its own geometry, gear.at(p))
    r = gear.residual(warm.x, warm.p)
    assert np.linalg.norm(r[gear.geometry_rows]) < 1e-9
    assert np.linalg.norm(r[gear.force_rows]) < 1e-6 * np.abs(warm.x[gear.nq:]).max()


def test_critical_unlock_warm_is_cheaper_than_cold(gear, nominal_cusp, cold_cusps):
    """A warm start is worth having: fewer model evaluations than the scan-started solve."""
    p = gear.parameter_vector(**DESIGNS["k+100 N/m"])
    warm = critical_unlock(gear, p, guess=nominal_cusp)
    assert warm.evaluations < cold_cusps["k+100 N/m"].evaluations


def test_unlock_case_with_another_designs_lock_answers_for_the_asked_design(gear):
    F = 3500.0
    p = gear.parameter_vector(delta_A_y=0.005)
    other = gear.parameter_vector(F_u=0.0, M_act=0.0)
    lock_other = find_lock(gear, other, structural_angle(gear))
    warm = unlock_case(gear, F, p, lock=lock_other)
    cold = unlock_case(gear, F, p)
    assert warm.region == cold.region
    assert warm.start_theta_ov == pytest.approx(cold.start_theta_ov, rel=1e-8)
    assert len(warm.folds) == len(cold.folds) > 0
    for a, b in zip(warm.folds, cold.folds):
        assert a.retraction_moment == pytest.approx(b.retraction_moment, rel=1e-7)
        assert a.theta_ov == pytest.approx(b.theta_ov, rel=1e-7)
    # and the start is not the other design's (the asked geometry moves it)
    g5 = gear.at(p)
    x5, _ = find_lock(g5, gear.parameter_vector(base=p, F_u=0.0, M_act=0.0), structural_angle(g5))
    assert abs(g5.overcentre_angle(x5) - gear.overcentre_angle(lock_other[0])) > 1e-5


@pytest.mark.parametrize("name", ["k+100 N/m", "l4+5mm"])
def test_design_evaluator_warm_from_another_design_matches_a_fresh_evaluator(gear, name):
    variables = ("k", "l_u", "s_l") if name.startswith("k") else ("k", "l_u", "s_l", "l4")
    ev = DesignEvaluator(gear, variables=variables, bounds=None if name.startswith("k") else
                         [(2000.0, 14000.0), (0.2, 0.5), (0.05, 0.4), (0.312, 0.33)])
    d0 = ev.default_design
    ev.evaluate(d0).raise_if_failed()
    d1 = d0.copy()
    if name.startswith("k"):
        d1[0] += 100.0
    else:
        d1[3] += 0.005
    warm = ev.evaluate(d1).raise_if_failed()
    assert ev.counts.cold_starts == 2           # the first design's lock and cusp only: d1 was warm
    fresh = DesignEvaluator(gear, variables=variables, bounds=ev.bounds)
    cold = fresh.evaluate(d1).raise_if_failed()
    assert abs(cold.critical_unlock_force - ev.evaluate(d0).critical_unlock_force) > 5.0
    assert warm.critical_unlock_force == pytest.approx(cold.critical_unlock_force, rel=REL)
    assert warm.critical_unlock_angle == pytest.approx(cold.critical_unlock_angle, rel=REL)
    assert warm.initial_overcentre_angle == pytest.approx(cold.initial_overcentre_angle, rel=REL)
    # (a geometric column of dF/dp is by central differences: agreement to their rounding)
    np.testing.assert_allclose(warm.grad_force, cold.grad_force, rtol=1e-4)


def test_tolerance_sample_evaluator_answers_for_each_sample_not_the_nominal(gear):
    job = make_job(gear, ["k", "delta_A_y"], ["critical_unlock_force"])
    ev = SampleEvaluator(job)
    values = np.array([6100.0, 0.005])
    row, why = ev.evaluate(values)
    assert why == ""
    p = gear.parameter_vector(k=6100.0, delta_A_y=0.005)
    cold = critical_unlock(gear, p)
    g = gear.at(p)
    lock_x, _ = find_lock(g, gear.parameter_vector(base=p, F_u=0.0, M_act=0.0), structural_angle(g))
    assert row[COLUMNS.index("critical_unlock_force")] == pytest.approx(cold.critical_unlock_force, rel=REL)
    assert row[COLUMNS.index("critical_unlock_angle")] == pytest.approx(cold.critical_unlock_angle, rel=REL)
    assert row[COLUMNS.index("initial_overcentre_angle")] == pytest.approx(g.overcentre_angle(lock_x), rel=1e-8)
    # the previous sample (this one) as the seed of the next: still the asked gear's answer
    row2, why2 = ev.evaluate(np.array([6000.0, 0.0]))
    assert why2 == ""
    assert row2[0] == pytest.approx(critical_unlock(gear).critical_unlock_force, rel=REL)


def test_geometry_study_point_seeded_by_its_neighbour_matches_a_cold_cusp(gear, nominal_cusp, cold_cusps):
    p = gear.parameter_vector(F_u=0.0, M_act=0.0)
    nominal = geometry_study._point(gear, "delta_A_y", 0.0, p, None)
    pt = geometry_study._point(gear, "delta_A_y", 0.005, p, nominal)
    assert pt.critical_unlock_force == pytest.approx(cold_cusps["delta_A_y=5mm"].critical_unlock_force, rel=REL)
    assert pt.critical_unlock_angle == pytest.approx(cold_cusps["delta_A_y=5mm"].critical_unlock_angle, rel=REL)


def test_table2_chain_of_warm_starts_matches_cold_cusps(gear, nominal_cusp, cold_cusps):
    springs = [(6000.0, 0.34, 0.225), (6100.0, 0.34, 0.225)]
    (_, first), (_, second) = table2_cases(gear, cases=springs)
    assert first.critical_unlock_force == pytest.approx(nominal_cusp.critical_unlock_force, rel=REL)
    assert second.critical_unlock_force == pytest.approx(cold_cusps["k+100 N/m"].critical_unlock_force, rel=REL)


# ------------------------------------------------------------------ seeds of the statics
@pytest.fixture(scope="module")
def other_state(gear):
    """A state of another design (A deflected 5 mm) at theta_ov = -30 deg, for seeds."""
    p5 = gear.parameter_vector(delta_A_y=0.005, F_u=1000.0)
    return gear.static_state(-30 * DEG, p5)[0]


def test_static_state_seeded_from_another_geometry_matches_unseeded(gear, other_state):
    p = gear.parameter_vector(F_u=1000.0)
    cold_x, cold_p = gear.static_state(-30 * DEG, p)
    assert np.abs(other_state[: gear.nq] - cold_x[: gear.nq]).max() > 1e-4     # another configuration
    x, pe = gear.static_state(-30 * DEG, p, seed=other_state[: gear.nq])
    np.testing.assert_allclose(x, cold_x, rtol=REL, atol=1e-12)
    np.testing.assert_allclose(pe, cold_p, rtol=REL)


def test_stop_state_and_holding_moment_seeded_from_another_geometry_match_unseeded(gear, other_state):
    p = gear.parameter_vector()
    cold = statics.stop_state(gear, p)
    warm = statics.stop_state(gear, p, seed=other_state)
    assert warm.stop_reaction == pytest.approx(cold.stop_reaction, rel=REL)
    np.testing.assert_allclose(warm.x, cold.x, rtol=REL, atol=1e-12)
    r0, x0 = statics.holding_moment(gear, -30 * DEG, p)
    r1, x1 = statics.holding_moment(gear, -30 * DEG, p, seed=other_state)
    assert r1 == pytest.approx(r0, rel=REL)
    np.testing.assert_allclose(x1, x0, rtol=REL, atol=1e-12)
    np.testing.assert_allclose(gear.assemble(theta_ov=-30 * DEG, seed=other_state[: gear.nq]),
                               gear.assemble(theta_ov=-30 * DEG), atol=1e-12)


def test_solve_equilibrium_from_another_designs_lock_finds_the_asked_designs_lock(gear):
    theta_s = structural_angle(gear)
    p_other = gear.parameter_vector(k=7000.0, F_u=0.0, M_act=0.0)
    x_other, _ = find_lock(gear, p_other, theta_s)
    p = gear.parameter_vector(F_u=0.0, M_act=0.0)
    cold, _ = find_lock(gear, p, theta_s)
    assert abs(gear.overcentre_angle(x_other) - gear.overcentre_angle(cold)) > 1e-3
    x = gear.solve_equilibrium(x_other, p, tol=1e-12)
    assert gear.overcentre_angle(x) == pytest.approx(gear.overcentre_angle(cold), rel=REL)


def test_moment_line_and_curve_point_seeded_from_another_geometry_match_unseeded(gear, other_state):
    p = gear.parameter_vector()
    a, b = moment_line(gear, -30 * DEG, p), moment_line(gear, -30 * DEG, p, seed=other_state[: gear.nq])
    for f in ("a", "b", "da", "db", "dtheta1"):
        assert getattr(b, f) == pytest.approx(getattr(a, f), rel=1e-8, abs=1e-9)
    c, d = curve_point(gear, -30 * DEG, p), curve_point(gear, -30 * DEG, p, seed=other_state[: gear.nq])
    assert d.F_unlock == pytest.approx(c.F_unlock, rel=REL)
    assert d.a == pytest.approx(c.a, rel=1e-8)


def test_parameter_tangent_is_the_derivative_of_the_re_solved_lock(gear):
    """dx/dp = -F_x^-1 F_p (the first-order prediction the warm starts use) against central
    differences of locks re-solved at k +- h."""
    p = gear.parameter_vector(F_u=0.0, M_act=0.0)
    x, _ = find_lock(gear, p, structural_angle(gear))
    x = gear.solve_equilibrium(x, p, tol=1e-12)
    dx = statics.parameter_tangent(gear, x, p, ["k"])[:, 0]
    h = 1.0
    xs = [gear.solve_equilibrium(x, gear.parameter_vector(base=p, k=p[0] + s * h), tol=1e-12) for s in (1, -1)]
    fd = (xs[0] - xs[1]) / (2 * h)
    g = gear.overcentre_gradient()
    assert g @ dx[: gear.nq] == pytest.approx(g @ fd[: gear.nq], rel=1e-5)
    with pytest.raises(Exception, match="differentiating"):
        statics.parameter_tangent(gear, x, p, ["l4"])


# ------------------------------------------------------------------------ the one nearby-gear solver
@pytest.fixture(scope="module")
def nominal_lock(gear):
    theta_s = structural_angle(gear)
    p0 = gear.parameter_vector(F_u=0.0, M_act=0.0)
    x0, _ = find_lock(gear, p0, theta_s)
    names = ["k", "s_l"]
    dx = statics.parameter_tangent(gear, x0, p0, names)
    return theta_s, p0, Known(x0, gear.overcentre_angle(x0), p0, dx, [gear.param_index(n) for n in names])


def test_nearby_lock_from_the_first_order_prediction_is_the_asked_designs_lock(gear, nominal_lock):
    theta_s, p0, known = nominal_lock
    p = gear.parameter_vector(base=p0, k=6300.0, s_l=0.23)
    r = nearby_lock(gear, p, theta_s, known)
    cold, _ = find_lock(gear, p, theta_s)
    assert r.success and r.status == Status.SOLVED and r.start == "prediction" and not r.cold
    assert r.angle == pytest.approx(gear.overcentre_angle(cold), rel=REL)
    assert np.linalg.norm(gear.residual(r.x, p)) < 1e-8


def test_a_warm_lock_that_is_not_the_known_state_is_dropped_for_the_search(gear, nominal_lock):
    # the known state said to lie 2 x SAME_STATE away: the Newton answer is then another state by
    # the rule, and the cold search answers instead (the same lock, found by the search)
    theta_s, p0, known = nominal_lock
    far = Known(known.x, known.angle + 2 * SAME_STATE, known.p, known.tangent, known.idx)
    p = gear.parameter_vector(base=p0, k=6300.0)
    r = nearby_lock(gear, p, theta_s, far)
    assert r.success and r.start == "cold" and r.cold and r.warm == 1
    assert r.angle == pytest.approx(nearby_lock(gear, p, theta_s, known).angle, rel=REL)


def test_a_gear_that_does_not_lock_is_a_status_with_its_reason_not_an_exception(gear, nominal_lock):
    theta_s, p0, known = nominal_lock
    p = gear.parameter_vector(base=p0, F_u=15000.0)          # the unlock force holds the links above
    r = nearby_lock(gear, p, theta_s, known)
    assert not r.success and r.status == Status.NO_LOCK and r.x is None
    assert "no longer locks" in r.message and "\n" not in r.message


def test_an_anchored_cusp_that_is_not_the_known_one_is_another_state(gear, nominal_cusp):
    theta_s = structural_angle(gear)
    p = gear.parameter_vector(k=6100.0)
    free = nearby_cusp(gear, p, theta_s, reference=nominal_cusp.critical_unlock_angle + 2 * SAME_STATE)
    assert free.success and free.start == "cold"          # not anchored: the search's cusp stands
    anchored = nearby_cusp(gear, p, theta_s, reference=nominal_cusp.critical_unlock_angle + 2 * SAME_STATE,
                           anchored=True)
    assert anchored.status == Status.OTHER_STATE and "moved to" in anchored.message
    near = nearby_cusp(gear, p, theta_s, [("prediction", (nominal_cusp.x, nominal_cusp.p))],
                       reference=nominal_cusp.critical_unlock_angle, anchored=True)
    assert near.success and near.start == "prediction" and not near.cold
    assert near.cusp.critical_unlock_force == pytest.approx(free.cusp.critical_unlock_force, rel=REL)
