"""Geometric parameters (``mlg_pin.model.geometry``): hard-point deflections, lock-link lengths and
the side-stay plane angle, changed at run time through Pinocchio's joint placements and the loop
points, checked against the same change made in the xacro source (which re-derives every number
from the hard points: another construction of the same mechanism), against a file edited by
hand, and against central differences."""
from __future__ import annotations

import math
import os
import re

import numpy as np
import pytest

from mlg_pin import Gear, GearFileError, ParameterError, bundled_urdf
from mlg_pin.analysis.branches import lock, structural_angle
from mlg_pin.analysis.geometry_study import geometry_study
from mlg_pin.analysis.unlock import critical_unlock, locked_region_edges
from mlg_pin.model import PaperModel
from mlg_pin.model.description import parse_description

XACRO = os.path.join(os.path.dirname(bundled_urdf()), "mlg.urdf.xacro")
TABLE1 = dict(A_x=0.1531, A_y=1.2078, A_z=0.2933, B_x=-0.6717, B_y=0.1318, B_z=1.6257)


@pytest.fixture(scope="module")
def gear():
    return Gear.load()


def lock_numbers(m, p):
    """What sizes the lock, solved on the gear m at p: theta_s, F_uc and its angle, theta_ov0 and
    the locked band's edges (SI)."""
    m = m.at(p)
    ts = structural_angle(m)
    cu = critical_unlock(m, p, theta_s=ts)
    x, _ = lock(m, m.parameter_vector(base=p, F_u=0.0, M_act=0.0), ts)
    edges = locked_region_edges(m, p, theta_s=ts)
    return dict(theta_s=ts, F_uc=cu.critical_unlock_force, cusp_angle=cu.critical_unlock_angle,
                theta_ov0=m.overcentre_angle(x), below=edges["below"], above=edges["above"])


def assert_same(a, b, rel=1e-8):
    for k in a:
        assert a[k] == pytest.approx(b[k], rel=rel, abs=1e-12), (k, a[k], b[k])


def _ob_unit():
    b = np.array([TABLE1["B_x"], TABLE1["B_y"], TABLE1["B_z"]])
    return b / np.linalg.norm(b)


# runtime parameter value (SI) <-> the xacro args of the same gear
CASES = {
    "delta_A_x": (0.003, {"A_x": TABLE1["A_x"] + 0.003}),
    "delta_A_z": (-0.004, {"A_z": TABLE1["A_z"] - 0.004}),
    "l4": (0.3284, {"l4": 0.3284}),
    "l5": (0.5165, {"l5": 0.5165}),
    "side_stay_plane_angle": (math.radians(1.5), {"side_stay_plane_angle": 1.5}),
    "m1": (1300.278 * 1.02, {"m1": 1300.278 * 1.02}),          # a mass: its inertia scales with it
    "m4": (10.492 * 0.9, {"m4": 10.492 * 0.9}),                # on a rod whose length is a parameter too
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_geometric_parameter_at_run_time_equals_the_xacro_edit(gear, name):
    value, args = CASES[name]
    runtime = lock_numbers(gear, gear.parameter_vector(**{name: value}))
    edited = Gear.load(XACRO, xacro_args={k: repr(v) for k, v in args.items()})
    assert_same(runtime, lock_numbers(edited, edited.defaults))
    # and it is another gear: the numbers moved
    assert abs(runtime["F_uc"] / lock_numbers(gear, gear.defaults)["F_uc"] - 1) > 1e-4


def test_a_deflection_of_B_in_the_side_stay_plane_equals_the_xacro_edit(gear):
    d = 0.003 * _ob_unit()          # along OB: B stays in the plane OAB, so H stays on its lock links' plane
    runtime = lock_numbers(gear, gear.parameter_vector(delta_B_x=d[0], delta_B_y=d[1], delta_B_z=d[2]))
    args = {f"B_{c}": repr(float(TABLE1[f"B_{c}"] + d[i])) for i, c in enumerate("xyz")}
    edited = Gear.load(XACRO, xacro_args=args)
    assert_same(runtime, lock_numbers(edited, edited.defaults))


def _hand_edit_l4(xml: str, l4: float) -> str:
    """The lower lock link made l4 long by hand, as an engineer edits the URDF: the lock knee's
    joint origin, the link's CG, slender-rod inertia and cylinder, and the parameter's value."""
    def nums(t):
        return np.array([float(v) for v in t.split()])

    def fmt(v):
        return " ".join(repr(float(c)) for c in v)
    j = re.search(r'(<joint name="lock_knee".*?<origin xyz=")([^"]+)(")', xml, re.S)
    e_old = nums(j.group(2))
    L0 = np.linalg.norm(e_old)
    d = e_old / L0
    xml = xml[:j.start(2)] + fmt(l4 * d) + xml[j.end(2):]
    i = xml.index('<link name="lock_link_lower">')
    k = xml.index("</link>", i)
    link = xml[i:k]
    m = float(re.search(r'<mass value="([^"]+)"', link).group(1))
    link = link.replace(f'xyz="{fmt(L0 / 2 * d)}"', f'xyz="{fmt(l4 / 2 * d)}"')      # CG and cylinder centre
    I = m * l4 ** 2 / 12 * (np.eye(3) - np.outer(d, d))
    link = re.sub(r"<inertia [^>]*/>", '<inertia ixx="%r" ixy="%r" ixz="%r" iyy="%r" iyz="%r" izz="%r"/>'
                  % tuple(float(I[a, b]) for a, b in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))), link)
    link = re.sub(r'length="[^"]+"', f'length="{l4!r}"', link)
    xml = xml[:i] + link + xml[k:]
    return xml.replace('<mlg:parameter name="l4" value="0.3184"', f'<mlg:parameter name="l4" value="{l4!r}"')


def test_a_file_edited_by_hand_equals_the_parameter_and_the_xacro(gear):
    """The issue's 'l4 + 10 mm': by hand in the URDF (16 numbers), by the xacro arg, and by the
    parameter at run time: one gear."""
    with open(bundled_urdf()) as f:
        xml = f.read()
    hand = Gear(parse_description(_hand_edit_l4(xml, 0.3284), "hand-edited.urdf"))
    by_hand = lock_numbers(hand, hand.defaults)
    assert_same(by_hand, lock_numbers(gear, gear.parameter_vector(l4=0.3284)))
    xa = Gear.load(XACRO, xacro_args={"l4": "0.3284"})
    assert_same(by_hand, lock_numbers(xa, xa.defaults))
    assert by_hand["F_uc"] == pytest.approx(4356.879, abs=0.01)    # docs/model.md's worked edit: 4.357 kN


def test_the_critical_forces_derivative_in_a_deflection_matches_central_differences(gear):
    """dF_uc/d(delta_A_y) by the cusp's implicit-function sensitivity, with the deflection's
    exact column of dF/dp (``model.parameter_derivatives``), against central differences of F_uc
    itself (two cusp solves at +-0.5 mm)."""
    m = gear.differentiating(["delta_A_y"])
    p = gear.defaults
    cu = critical_unlock(m, p)
    s = cu.sensitivity["delta_A_y"]
    h = 5e-4
    fp = critical_unlock(gear, gear.parameter_vector(delta_A_y=h)).critical_unlock_force
    fm = critical_unlock(gear, gear.parameter_vector(delta_A_y=-h)).critical_unlock_force
    assert s == pytest.approx((fp - fm) / (2 * h), rel=2e-4)
    assert abs(s) > 1e3                     # N/m: 5 mm of A_y moves F_uc by ~35 N


def test_a_geometric_column_is_computed_when_asked_for_and_nan_otherwise(gear):
    p = gear.parameter_vector(F_u=1000.0)
    x, p = gear.static_state(-0.5, p)
    k = gear.param_index("l4")
    _, Jp = gear.jacobian(x, p)
    assert np.all(np.isnan(Jp[:, k]))       # not computed: never a silent zero
    _, Jd = gear.differentiating(["l4"]).jacobian(x, p)
    h = 1e-5
    fd = (gear.residual(x, gear.parameter_vector(base=p, l4=p[k] + h))
          - gear.residual(x, gear.parameter_vector(base=p, l4=p[k] - h))) / (2 * h)
    assert Jd[:, k] == pytest.approx(fd, rel=1e-6, abs=1e-6 * np.abs(fd).max())
    assert np.abs(Jd[:, k]).max() > 1.0
    # the other columns are the analytic ones, unchanged
    others = [i for i in range(len(p)) if i not in gear._geo_idx]
    assert np.array_equal(Jd[:, others], Jp[:, others])


def test_the_gear_at_a_geometry_is_the_file_with_it_applied(gear):
    p = gear.parameter_vector(delta_A_y=0.002)
    m = gear.at(p)
    assert m is gear.at(p)                  # built once and kept
    assert gear.at(gear.defaults) is gear
    # the universal joint at A moved by 2 mm, its fold axis still on the line O-A
    import pinocchio as pin
    jid = m.model.getJointId("side_stay_fold")
    M = m.model.jointPlacements[jid]
    M0 = gear.model.jointPlacements[jid]
    assert M.translation - M0.translation == pytest.approx([0.0, 0.002, 0.0], abs=1e-15)
    axis = M.rotation @ m.description.joints["side_stay_fold"].axis
    assert np.linalg.norm(np.cross(axis, M.translation)) < 1e-12       # passes through O = origin
    assert isinstance(M, pin.SE3)
    # the residual dispatches on p's geometry: the root gear at p is the variant
    x, pp = m.static_state(-0.3, p)
    assert np.array_equal(gear.residual(x, pp), m.residual(x, pp))
    assert np.abs(m.residual(x, pp)).max() < 1e-8


def test_the_paper_model_refuses_another_geometry_in_one_line():
    pm = PaperModel.load()
    with pytest.raises(ParameterError) as e:
        pm.residual(np.zeros(pm.nx), pm.parameter_vector(delta_A_x=0.001))
    assert "'delta_A_x'" in str(e.value) and "exact model" in str(e.value) and "\n" not in str(e.value)


def test_a_geometric_parameter_cannot_also_drive_a_force_element():
    with open(bundled_urdf()) as f:
        xml = f.read()
    bad = xml.replace('distance="s_l"', 'distance="l4"')
    with pytest.raises(GearFileError) as e:
        parse_description(bad, "bad.urdf")
    assert "'l4'" in str(e.value) and "geometric" in str(e.value)


def test_an_axis_that_misses_its_axis_through_point_is_refused():
    with open(bundled_urdf()) as f:
        xml = f.read()
    m = re.search(r'(<joint name="side_stay_fold".*?<origin xyz=")([^"]+)(")', xml, re.S)
    xyz = [float(v) for v in m.group(2).split()]
    xyz[0] += 0.002                         # the joint moved by hand, its axis not re-aimed
    bad = xml[:m.start(2)] + " ".join(map(repr, xyz)) + xml[m.end(2):]
    with pytest.raises(GearFileError) as e:
        parse_description(bad, "bad.urdf")
    assert "axis_through" in str(e.value) and "strut_hinge" in str(e.value)


def test_trace_in_a_deflection_stays_on_the_gear_at_each_point(gear, tmp_path, capsys):
    """`mlg trace --param delta_A_y`: each point's M_act and theta1 are those of the gear built
    from the xacro with A moved by that point's deflection (an independent construction)."""
    from continuation import Branch
    from mlg_pin.cli import main
    out = str(tmp_path / "tr")
    rc = main(["trace", "--param", "delta_A_y", "--min", "-0.004", "--max", "0.004", "--theta-ov", "-30",
               "--out", out])
    assert rc in (0, None)
    br = Branch.load(out)
    ia = br.param_names.index("delta_A_y")
    im = br.param_names.index("M_act")
    ks = sorted({0, len(br) - 1, len(br) // 2})
    assert len(br) >= 3 and br.p[:, ia].min() < -0.0039 and br.p[:, ia].max() > 0.0039
    for k in ks:
        d = float(br.p[k, ia])
        edited = Gear.load(XACRO, xacro_args={"A_y": repr(TABLE1["A_y"] + d)})
        theta_ov = float(br.observables["theta_ov"][k])
        x, pe = edited.static_state(theta_ov, edited.defaults)
        assert pe[edited.param_index("M_act")] == pytest.approx(br.p[k, im], rel=1e-7, abs=1e-6)
        assert edited.retraction_angle(x) == pytest.approx(br.observables["theta1"][k], abs=1e-9)


def test_the_deflection_study_is_the_edited_gears_solved_cold(gear):
    """Two points of the warm-started study against the edited gears solved from scratch."""
    res = geometry_study(gear, {"delta_A_y": (-0.005, 0.005)}, n=3)
    pts = {round(pt.value, 6): pt for pt in res["delta_A_y"]}
    assert sorted(pts) == [-0.005, 0.0, 0.005]
    base = lock_numbers(gear, gear.defaults)
    assert pts[0.0].critical_unlock_force == pytest.approx(base["F_uc"], rel=1e-9)
    edited = Gear.load(XACRO, xacro_args={"A_y": repr(TABLE1["A_y"] + 0.005)})
    cold = lock_numbers(edited, edited.defaults)
    pt = pts[0.005]
    got = dict(theta_s=pt.structural_angle, F_uc=pt.critical_unlock_force, cusp_angle=pt.critical_unlock_angle,
               theta_ov0=pt.initial_overcentre_angle, below=pt.locked_band[0], above=pt.locked_band[1])
    assert_same(got, cold)


def test_a_geometric_design_variable_has_its_exact_gradient():
    """`mlg optimize --vars k,l_u,s_l,l4`: the evaluator's gradients in l4 (implicit function
    theorem through the geometric column) against central differences of its own solves."""
    from mlg_pin.design.evaluator import DesignEvaluator
    ev = DesignEvaluator(variables="k,l_u,s_l,l4")
    d = np.array([6000.0, 0.34, 0.225, 0.3284])
    e = ev.evaluate(d)
    assert e.ok and e.critical_unlock_force == pytest.approx(4356.879, abs=0.01)
    h = np.array([0, 0, 0, 1e-4])
    ep, em = ev.evaluate(d + h), ev.evaluate(d - h)
    assert e.grad_force[3] == pytest.approx((ep.critical_unlock_force - em.critical_unlock_force) / 2e-4, rel=1e-4)
    assert e.grad_angle[3] == pytest.approx((ep.initial_overcentre_angle - em.initial_overcentre_angle) / 2e-4,
                                            rel=1e-4)


def test_a_deflection_that_loses_the_lock_is_a_result_of_the_study_not_an_error():
    """With a weak spring (l_u = 0.55 m) A's 5 mm inboard deflection leaves no lock: the study
    records why (NaN numbers and the reason), and the gear edited in the xacro agrees."""
    from mlg_pin.errors import NoEquilibriumError
    weak = Gear.load(XACRO, xacro_args={"l_u": "0.55"})
    res = geometry_study(weak, {"delta_A_y": (-0.005, 0.005)}, n=5)
    pts = {round(pt.value, 6): pt for pt in res["delta_A_y"]}
    assert "does not lock" in pts[-0.005].failure and math.isnan(pts[-0.005].critical_unlock_force)
    assert not pts[-0.0025].failure and pts[-0.0025].critical_unlock_force > 0
    edited = Gear.load(XACRO, xacro_args={"l_u": "0.55", "A_y": repr(TABLE1["A_y"] - 0.005)})
    with pytest.raises(NoEquilibriumError):
        lock(edited, edited.parameter_vector(F_u=0.0, M_act=0.0), structural_angle(edited))
