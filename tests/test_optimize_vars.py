"""``mlg optimize --vars/--bound``: the optimization over any named parameters (issue 11, part 6).

Checked against independent facts: central differences of re-solved F_uc and theta_ov0 (the
exact gradient in the spring's upper attachment s_u, which is not one of the paper's three), the
default study's optimum (same variables and bounds written out), a brute-force 1-D scan along the
constraint (k solved from theta_ov0 = target at each s_u by the model itself, F_uc by a fresh
evaluator), and the exit code / stderr / folder of bad command lines (no work started)."""
import math

import numpy as np
import pytest

from mlg_pin import cli
from mlg_pin.design.evaluator import DEFAULT_BOUND_FRACTION, DesignEvaluator, default_bound, design_space
from mlg_pin.design.optimization import optimize
from mlg_pin.errors import GearError
from mlg_pin.paper import SPRING_BOUNDS
from design_differences import central_differences

DEG = math.pi / 180
#: the upper side-stay is 0.7575 m long with its CG at mid-length (urdf/mlg.urdf): s_u in +- half
HALF = 0.37875


def test_exact_gradient_in_the_upper_attachment_matches_central_differences(gear):
    ev = DesignEvaluator(gear, variables=("k", "l_u", "s_l", "s_u"), bounds=list(SPRING_BOUNDS) + [(-HALF, HALF)])
    e = ev.evaluate(ev.default_design).raise_if_failed()
    assert ev.default_design[3] == gear.parameter_vector()[gear.param_index("s_u")]
    fd = DesignEvaluator(gear, variables=("k", "l_u", "s_l", "s_u"), bounds=list(SPRING_BOUNDS) + [(-HALF, HALF)])
    dF, dth = central_differences(fd, ev.default_design, 3, 1e-5)
    assert abs(dF) > 1.0 and abs(dth) > 1e-3            # s_u does move both: not a vacuous check
    assert e.grad_force[3] == pytest.approx(dF, rel=1e-4)
    assert e.grad_angle[3] == pytest.approx(dth, rel=1e-4)
    # and the paper's three keep their gradients (same as the three-variable evaluator's)
    e3 = DesignEvaluator(gear).evaluate(ev.default_design[:3]).raise_if_failed()
    np.testing.assert_allclose(e.grad_force[:3], e3.grad_force, rtol=1e-9)
    np.testing.assert_allclose(e.grad_angle[:3], e3.grad_angle, rtol=1e-9)


def test_the_paper_variables_and_bounds_written_out_reproduce_the_default_optimum(gear):
    bounds = cli._bounds(["k=2kN/m:8kN/m", "l_u=0.2m:0.5m", "s_l=50mm:0.4"], gear)
    names, box, how = design_space(gear, ["k", "l_u", "s_l"], bounds)
    assert names == tuple(r.name for r in gear.roles.spring)
    np.testing.assert_array_equal(box, np.array(SPRING_BOUNDS))
    np.testing.assert_array_equal(design_space(gear)[1], np.array(SPRING_BOUNDS))   # the default
    a = optimize(DesignEvaluator(gear), n_starts=1).best
    b = optimize(DesignEvaluator(gear, bounds=box, variables=names), n_starts=1).best
    np.testing.assert_array_equal(a.design, b.design)
    assert a.critical_unlock_force == b.critical_unlock_force


def test_default_bound_of_another_variable_is_its_value_plus_minus_the_fraction(gear):
    v = gear.parameter_vector()[gear.param_index("s_u")]
    lo, hi, how = default_bound(gear, "s_u")
    assert (lo, hi) == pytest.approx((v * (1 - DEFAULT_BOUND_FRACTION), v * (1 + DEFAULT_BOUND_FRACTION)))
    assert default_bound(gear, "k")[:2] == SPRING_BOUNDS[0]


def test_a_two_variable_optimum_is_on_the_constraint_and_not_beaten_by_a_1d_scan(gear):
    """(k, s_u): the constraint theta_ov0 = target leaves a curve, k(s_u); the optimum's F_uc must
    be no higher than any point of a brute-force scan of that curve."""
    box = [SPRING_BOUNDS[0], (0.1, 0.3)]
    ev = DesignEvaluator(gear, variables=("k", "s_u"), bounds=box)
    res = optimize(ev, n_starts=2)
    best = res.best
    assert abs(best.initial_overcentre_angle - res.target) <= res.tol
    # the scan: at each s_u the model solves k from the lock at theta_ov0 = target (k free), then
    # a fresh evaluator gives F_uc there
    sc = DesignEvaluator(gear, variables=("k", "s_u"), bounds=box)
    iF, iM = gear.roles.unlock_force.name, gear.roles.retraction_moment.name
    forces = []
    for su in np.linspace(0.1, 0.3, 13):
        x, pk = gear.static_state(res.target, gear.parameter_vector(**{"s_u": su, iF: 0.0, iM: 0.0}), free="k")
        k = float(pk[gear.param_index("k")])
        if not (box[0][0] <= k <= box[0][1]) or gear.reduced_stiffness(x, pk) <= 0:
            continue
        e = sc.evaluate([k, su])
        if e.ok and abs(e.initial_overcentre_angle - res.target) <= res.tol:
            forces.append(e.critical_unlock_force)
    assert len(forces) >= 5
    assert best.critical_unlock_force <= min(forces) * (1 + 1e-6)


@pytest.mark.parametrize("argv, word", [
    (["--vars", "k,F_u"], "unlock force"),
    (["--vars", "k,M_act"], "retraction moment"),
    (["--vars", "k,nope"], "nope"),
    (["--vars", "k,,s_l"], "--vars"),
    (["--vars", "k,k"], "twice"),
    (["--vars", "k,stop_angle"], "stop_angle"),
    (["--bound", "k=8kN/m:2kN/m"], "below"),
    (["--bound", "k=2kN/m"], "NAME=LO:HI"),
    (["--bound", "k=2m:8m"], "N/m"),
    (["--bound", "k=2000:inf"], "inf"),
    (["--bound", "s_u=0:0.3"], "not a design variable"),
    (["--bound", "k=2000:8000", "--bound", "k=3000:8000"], "twice"),
    (["--vars", "s_u", "--bound", "zz=0:1"], "zz"),
])
def test_bad_vars_or_bounds_are_one_line_exit_2_and_no_work(tmp_path, capsys, monkeypatch, argv, word):
    import mlg_pin.app.optimize as ro

    def no_work(*a, **k):
        raise AssertionError("the study started")
    monkeypatch.setattr(ro, "run_optimize", no_work)
    out = tmp_path / "out"
    rc = cli.main(["optimize", "--quiet", "--out", str(out), *argv])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith("mlg: error:")
    assert word in err
    assert not out.exists()


def test_the_evaluator_refuses_bad_variables_in_one_line(gear):
    for variables, word in ((("k", "F_u"), "unlock force"), (("theta1_retracted",), "does not enter"),
                            ((), "none")):
        with pytest.raises(GearError) as e:
            DesignEvaluator(gear, variables=variables)
        assert word in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(GearError, match="bounds"):
        DesignEvaluator(gear, variables=("s_u",), bounds=[(0.3, 0.1)])
