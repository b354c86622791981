"""Valid designs other than the bundled one: the analyses take their brackets and ranges from the
model, so a perturbed copy of the bundled URDF (a stiffer spring, a spring parameter outside the
paper's bounds, a joint moved 1 mm in the side-stay plane, a longer lock link) either gives
results that satisfy the equations or stops with one GearError line; never scipy's "f(a) and
f(b) must have different signs", a ZeroDivisionError, or a silent answer to a NaN.

Truth checks: the residual of every returned state, the side-stay knee angle (geometry alone) at
the structural angle, theta1 of the assembled configuration at the up-lock, the equilibria found
independently by ``statics.equilibria`` at the fold moment.
"""
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from mlg_pin import Gear
from mlg_pin.analysis import branches, cycle, spring_study, study, sweep, unlock
from mlg_pin.analysis.folds import REGIONS, fold_search, piece_of
from mlg_pin.design.evaluator import DesignEvaluator
from mlg_pin.design.optimization import optimize
from mlg_pin.errors import GearError
from mlg_pin.model import statics
from mlg_pin.model.exact import bundled_urdf
from mlg_pin.model.reactions import side_stay_knee_angle

DEG = math.pi / 180
NS = "urn:mlg-pin"


def perturbed(path, params=None, move=None, scale=None) -> str:
    """A copy of the bundled URDF with <mlg:parameter> values replaced (``params``), a joint's
    origin moved by a vector (``move`` = (joint, dxyz) m) or scaled (``scale`` = (joint, factor))."""
    ET.register_namespace("mlg", NS)
    tree = ET.parse(bundled_urdf())
    root = tree.getroot()
    for el in root.iter(f"{{{NS}}}parameter"):
        if params and el.get("name") in params:
            el.set("value", repr(float(params[el.get("name")])))
    for spec, op in ((move, lambda a, d: a + d), (scale, lambda a, f: a * f)):
        if spec:
            joint, arg = spec
            o = next(j for j in root.iter("joint") if j.get("name") == joint).find("origin")
            xyz = np.array([float(v) for v in o.get("xyz").split()])
            o.set("xyz", " ".join(repr(float(v)) for v in op(xyz, np.asarray(arg, float))))
    tree.write(str(path))
    return str(path)


def assert_balanced(model, x, p, what=""):
    """F(x; p) = 0: the force rows relative to the largest internal force, the closures in m."""
    F = model.residual(x, p)
    force = np.linalg.norm(F[model.force_rows]) / max(1.0, np.abs(x[model.nq:]).max())
    closure = np.linalg.norm(F[model.geometry_rows])
    assert force < 1e-6 and closure < 1e-9, (what, force, closure)


def assert_one_line(exc):
    assert isinstance(exc, GearError) and "\n" not in str(exc), repr(exc)
    assert "must have different signs" not in str(exc)


def assert_hold_curve(model, curve, value):
    """Every point holds theta_ov at the held angle with the unlock force of the curve, and the
    curve runs through the gear's own value of the parameter."""
    br = curve.branch
    iF = model.roles.unlock_force.index
    assert curve.values.min() <= value <= curve.values.max()
    assert len(br) >= 3
    for y, q in zip(br.x, br.p):
        x, p = y[:-1], np.array(q[:-1])
        p[iF] = y[-1]
        assert_balanced(model, x, p, curve.parameter)
        assert model.overcentre_angle(x) == pytest.approx(q[-1], abs=1e-9)
    if curve.linear_fit is not None:
        assert math.isfinite(curve.linear_fit[2])


# ----------------------------------------------------------------------------- 1. hold-force ranges
@pytest.mark.parametrize("name, value", [("k", 9000.0), ("l_u", 0.55), ("s_l", 0.45)])
def test_hold_force_curve_runs_through_a_spring_outside_the_paper_bounds(tmp_path, name, value):
    g = Gear.load(perturbed(tmp_path / "g.urdf", {name: value}))
    curve = spring_study.hold_force_curve(g, name)
    assert_hold_curve(g, curve, value)
    lo, hi = spring_study.hold_force_range(g, name, g.parameter_vector())
    assert lo < value < hi                      # a window around the file's value


def test_hold_force_curve_keeps_the_paper_range_inside_it_and_refuses_an_empty_one(gear):
    assert spring_study.hold_force_range(gear, "k", gear.parameter_vector()) == (2000.0, 8000.0)
    with pytest.raises(GearError) as e:
        spring_study.hold_force_curve(gear, "k", value_range=(5000.0, 5000.0))
    assert_one_line(e.value)
    assert "value_range" in str(e.value)
    # a range that does not hold the file's value: the curve starts at its nearer end
    curve = spring_study.hold_force_curve(gear, "k", value_range=(7000.0, 7500.0))
    assert curve.values.min() == pytest.approx(7000.0) and curve.values.max() == pytest.approx(7500.0)


# ----------------------------------------------------------------------------- 2. the snap onto the up-lock
def test_stiff_spring_retraction_snaps_onto_the_uplock(tmp_path):
    # k = 7 kN/m, F_u = 3.5 kN: the retraction's fold (near the straight side-stay) needs more
    # moment than any state above it resists short of the up-lock: the strut snaps to the up-lock
    g = Gear.load(perturbed(tmp_path / "k7.urdf", {"k": 7000.0}))
    p0 = g.parameter_vector(F_u=0.0, M_act=0.0)
    theta_s = branches.structural_angle(g)
    t1max = branches.retracted_angle(g, p0)
    lock = branches.lock(g, p0, theta_s)
    x, pu, _, _, _ = cycle.follow(g, lock[0], lock[1], "F_u", 3500.0, theta_s, t1max)
    assert piece_of(g.overcentre_angle(x), theta_s) == "above"
    x2, p2, _, jumps, _ = cycle.follow(g, x, pu, "M_act", math.inf, theta_s, t1max)
    fold, landing = jumps[-1]
    assert landing.name == "uplock"
    assert g.retraction_angle(x2) == pytest.approx(t1max, abs=1e-9)
    # held there by the up-lock: the balance closes with its reaction about the strut hinge
    iM = g.param_index("M_act")
    ph = p2.copy()
    ph[iM] += landing.stop_reaction
    assert landing.stop_reaction < 0
    assert_balanced(g, x2, ph, "on the up-lock")
    # independently: at the fold moment no stable equilibrium lies above the fold short of the up-lock
    eqs = statics.equilibria(g, p2, fold.theta_ov + 0.05 * DEG, branches.closing_range(g)[1], 200,
                             theta1_max=t1max)
    assert not [e for e in eqs if e.stable]
    case = unlock.unlock_case(g, 3500.0, p0, theta_s, lock=lock)
    assert case.region == "above_incomplete"
    assert case.snaps[0][2] == pytest.approx(landing.theta_ov, abs=1e-9)


def test_the_quasi_static_path_never_stops_short_of_its_target(gear):
    # 1 MN of unlock force: the continuation runs out of steps at ~0.2 MN; the path must say so,
    # not hand back that state as the one at 1 MN
    p0 = gear.parameter_vector(F_u=0.0, M_act=0.0)
    theta_s = branches.structural_angle(gear)
    lock = branches.lock(gear, p0, theta_s)
    with pytest.raises(GearError) as e:
        cycle.follow(gear, lock[0], lock[1], "F_u", 1.0e6, theta_s, branches.retracted_angle(gear, p0))
    assert_one_line(e.value)
    assert "F_u" in str(e.value) and "before" in str(e.value)


# ----------------------------------------------------------------------------- 3. brackets from the model
def _longer_l4(factor):
    """The bundled gear with the lower lock link ``factor`` times as long (parameter l4)."""
    root = Gear.load()
    return root.at(root.parameter_vector(l4=factor * root.defaults[root.param_index("l4")]))


def test_structural_angle_past_the_old_bracket_is_the_straight_side_stay(tmp_path):
    # the lower lock link 8 % longer (its length parameter: the knee moved along it, its CG and
    # inertia following): the side-stay straightens at 33 deg
    g = _longer_l4(1.08)
    for side, sign in (("above", 1.0), ("below", -1.0)):
        th = branches.structural_angle(g, side)
        assert 30 * DEG < sign * th < 40 * DEG
        q = g.assemble(theta_ov=th)
        assert abs(side_stay_knee_angle(g, q)) < 1e-6                    # geometry alone
        assert abs(statics.retraction_slope(g, q)) < 1e-9
        t1 = [g.retraction_angle(g.assemble(theta_ov=th + d)) for d in (-0.5 * DEG, 0.5 * DEG)]
        assert min(t1) > g.retraction_angle(q)                           # theta1 at its minimum
    p = g.parameter_vector(F_u=0.0, M_act=0.0)
    x, pl = branches.lock(g, p, branches.structural_angle(g))
    assert_balanced(g, x, pl, "lock")
    assert g.reduced_stiffness(x, pl) > 0


def test_side_stay_that_never_straightens_is_one_line(tmp_path):
    # the lower lock link 4 % shorter: the lock links hold the side-stay bent at every theta_ov
    g = _longer_l4(0.96)
    with pytest.raises(GearError) as e:
        branches.structural_angle(g)
    assert_one_line(e.value)
    assert "never straightens" in str(e.value) and "theta_ov" in str(e.value)


def test_analyze_after_a_1mm_in_plane_move_of_the_side_stay_swing(tmp_path):
    # A moved 1 mm along the universal joint's first axis (in the side-stay plane): the side-stay
    # now straightens with the strut a hair past theta1 = 0, so theta1 = 0 is never reached above
    axis = np.array([0.1222554, 0.9644684, 0.2342098])
    g = Gear.load(perturbed(tmp_path / "a.urdf", move=("side_stay_swing", 1e-3 * axis)))
    a = study.analyze(g)
    q = g.assemble(theta_ov=a.structural_angle)
    assert abs(side_stay_knee_angle(g, q)) < 1e-6
    lo, hi = branches.closing_range(g)
    t1 = [g.retraction_angle(g.assemble(theta_ov=t)) for t in np.linspace(a.structural_angle, hi, 40)]
    if math.isnan(a.overcentre_at_theta1_zero):
        assert min(t1) > 0.0
    else:
        assert g.retraction_angle(g.assemble(theta_ov=a.overcentre_at_theta1_zero)) == pytest.approx(0.0, abs=1e-10)
    assert_balanced(g, a.lock_x, a.lock_p, "lock")
    assert a.lock_stiffness > 0 and a.initial_overcentre_angle < -a.structural_angle
    cu = a.cusps["above"]
    assert_balanced(g, cu.x, cu.p, "cusp")
    assert abs(g.reduced_stiffness(cu.x, cu.p)) < 1e-3 * a.lock_stiffness       # a fold: K = 0
    for name, pos in a.cycle.positions.items():
        if pos.stop_reaction is None:
            p = g.parameter_vector(F_u=pos.unlock_force, M_act=pos.retraction_moment)
            assert_balanced(g, pos.x, p, name)
    assert all(c.region in REGIONS for c in a.cases)
    for curve in a.hold_curves:
        assert_hold_curve(g, curve, float(g.defaults[g.param_index(curve.parameter)]))


# ----------------------------------------------------------------------------- 4. non-finite inputs
NAN, INF = float("nan"), float("inf")


CALLS = {
    "unlock_case F_u nan": (lambda g, p: unlock.unlock_case(g, NAN), "unlock_force"),
    "unlock_case F_u inf": (lambda g, p: unlock.unlock_case(g, INF), "unlock_force"),
    "unlock_case F_u < 0": (lambda g, p: unlock.unlock_case(g, -1.0), "unlock_force"),
    "unlock_case theta_s": (lambda g, p: unlock.unlock_case(g, 3500.0, theta_s=NAN), "theta_s"),
    "critical_unlock": (lambda g, p: unlock.critical_unlock(g, p, theta_s=NAN), "theta_s"),
    "operating_angle": (lambda g, p: unlock.operating_angle(g, p, NAN, 0.3, 1.0), "unlock_force"),
    "locked_region_edges": (lambda g, p: unlock.locked_region_edges(g, p, theta_s=NAN), "theta_s"),
    "retraction_cycle": (lambda g, p: cycle.retraction_cycle(g, NAN, p), "unlock_force"),
    "lock": (lambda g, p: branches.lock(g, p, NAN), "theta_s"),
    "equilibria_at": (lambda g, p: branches.equilibria_at(g, p, 0.3, NAN), "theta1_max"),
    "overcentre_at_theta1": (lambda g, p: branches.overcentre_at_theta1(g, NAN), "theta1"),
    "trace_moment_branch": (lambda g, p: branches.trace_moment_branch(g, p, NAN, 0.3, 1.0), "theta_start"),
    "hold_force_curve theta_ov": (lambda g, p: spring_study.hold_force_curve(g, "k", p, theta_ov=NAN), "theta_ov"),
    "hold_force_curve range": (lambda g, p: spring_study.hold_force_curve(g, "k", p, value_range=(NAN, 8e3)),
                               "value_range"),
    "fold_search": (lambda g, p: fold_search(g, p, NAN, 1.0), "lo"),
    "sweep": (lambda g, p: sweep.sweep(g, p, lo=NAN), "lo"),
    "sweep.region": (lambda g, p: sweep.region(None, NAN), "F_u"),
    "DesignEvaluator": (lambda g, p: DesignEvaluator(g, bounds=((2e3, 8e3), (0.2, NAN), (0.05, 0.4))), "bounds"),
    "optimize": (lambda g, p: optimize(None, target_deg=NAN), "target_deg"),
}


@pytest.mark.parametrize("call, word", list(CALLS.values()), ids=list(CALLS))
def test_non_finite_inputs_are_refused_in_one_line_naming_the_argument(gear, call, word):
    p = gear.parameter_vector(F_u=0.0, M_act=0.0)
    with pytest.raises(GearError) as e:
        call(gear, p)
    assert_one_line(e.value)
    assert word in str(e.value)
