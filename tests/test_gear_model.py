"""The gear model: the URDF holds Table 1, the loops close as the paper's geometry says,
and the equilibrium equations are the derivative of an independently evaluated energy."""
import math

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from mlg_pin import bundled_urdf
from mlg_pin.model.reactions import configuration_report, joint_reactions, side_stay_knee_angle
from mlg_pin.model.statics import configuration_tangent
from paper_values import EXACT_PROBE, TABLE1

DEG = math.pi / 180


def _joint_offset(gear, name):
    return np.array(gear.model.jointPlacements[gear.model.getJointId(name)].translation)


def _loop(gear, name):
    return next(lp for lp in gear.description.loops if lp.name == name)


# ----------------------------------------------------------------------------- Table 1
def test_link_lengths_between_joint_frames_are_table1(gear):
    l2 = np.linalg.norm(_joint_offset(gear, "side_stay_knee"))
    l3 = np.linalg.norm(_loop(gear, "B").placement1[0])
    l4 = np.linalg.norm(_joint_offset(gear, "lock_knee"))
    l5 = np.linalg.norm(_loop(gear, "H").placement1[0])
    for got, want in ((l2, "l2"), (l3, "l3"), (l4, "l4"), (l5, "l5")):
        assert got == pytest.approx(TABLE1[want], abs=2e-6), want


def test_masses_and_centres_of_gravity_are_table1(gear):
    m = gear.model
    masses = {n: m.inertias[m.getJointId(j)].mass for n, j in
              (("m1", "strut_hinge"), ("m2", "side_stay_swing"), ("m3", "side_stay_knee"),
               ("m4", "lock_joint"), ("m5", "lock_knee"))}
    for name, value in masses.items():
        assert value == pytest.approx(TABLE1[name], rel=1e-9), name
    # strut CG at (-C, l1 sin theta1, l1 cos theta1): at theta1 = 0, (-C, 0, l1)
    c1 = m.inertias[m.getJointId("strut_hinge")].lever
    assert c1 == pytest.approx([-TABLE1["C"], 0.0, TABLE1["l1"]], abs=1e-9)
    # the other CGs are at the link centres
    assert np.array(m.inertias[m.getJointId("side_stay_swing")].lever) == pytest.approx(
        _joint_offset(gear, "side_stay_knee") / 2, abs=1e-6)
    assert np.array(m.inertias[m.getJointId("lock_joint")].lever) == pytest.approx(
        _joint_offset(gear, "lock_knee") / 2, abs=1e-6)


def test_points_A_B_H_are_table1(gear):
    assert _joint_offset(gear, "side_stay_fold") == pytest.approx(TABLE1["A"], abs=1e-9)
    assert _loop(gear, "B").placement2[0] == pytest.approx(TABLE1["B0"], abs=1e-9)
    assert _loop(gear, "H").placement2[0] == pytest.approx(TABLE1["H0"], abs=1e-9)


def test_lock_joint_P_is_l24_at_beta24_from_the_centre_of_the_upper_side_stay(gear):
    d = gear.description
    centre = d.links["side_stay_upper"].com
    P = _joint_offset(gear, "lock_joint")
    axis = d.joints["side_stay_knee"].xyz / np.linalg.norm(d.joints["side_stay_knee"].xyz)
    v = P - centre
    assert np.linalg.norm(v) == pytest.approx(TABLE1["l24"], abs=2e-6)
    assert math.acos(v @ axis / np.linalg.norm(v)) == pytest.approx(TABLE1["beta24"], abs=1e-6)


def test_force_element_parameters_are_table1(gear):
    for name in ("k", "l_u", "s_u", "s_l", "u_u", "u_l"):
        assert gear.defaults[gear.param_index(name)] == pytest.approx(TABLE1[name]), name


# ----------------------------------------------------------------------------- geometry
def test_side_stay_is_straight_at_theta1_zero(gear):
    A = np.array(TABLE1["A"])
    B0 = np.array(TABLE1["B0"])
    assert np.linalg.norm(B0 - A) == pytest.approx(TABLE1["l2"] + TABLE1["l3"], abs=1e-4)
    # and the assembled model agrees: at theta_ov where theta1 is smallest the knee is straight
    q = gear.assemble(theta_ov=EXACT_PROBE["overcentre_at_straight_deg"] * DEG)
    assert abs(side_stay_knee_angle(gear, q)) < 0.05 * DEG
    assert gear.retraction_angle(q) / DEG == pytest.approx(EXACT_PROBE["straight_theta1_deg"], abs=2e-4)


def test_overcentre_angle_at_theta1_zero_matches_the_exact_geometry_probe(gear):
    q = gear.assemble(theta1=0.0, mode="above")
    assert gear.overcentre_angle(q) / DEG == pytest.approx(EXACT_PROBE["overcentre_at_theta1_zero_deg"], abs=0.1)


@pytest.mark.parametrize("theta1_deg", [0.5, 10, 25, 40, 55, 70])
def test_H_stays_on_line_OB_and_in_the_side_stay_plane(gear, theta1_deg):
    q = gear.assemble(theta1=theta1_deg * DEG, mode="above")
    rep = configuration_report(gear, q)
    pts = rep["points"]
    B, H = pts["B@strut"], pts["H@strut"]
    # Table 1 gives the points to 0.1 mm, so H lies on OB (H = 0.1685 B) to that precision
    assert np.linalg.norm(np.cross(B, H)) / np.linalg.norm(B) < 1e-4          # on the line OB
    pin.forwardKinematics(gear.model, gear.data, q)
    n = gear.data.oMi[gear.model.getJointId("lock_knee")].rotation @ gear.description.joints["lock_knee"].axis
    A = pts["side_stay_fold"]
    assert abs(n @ (H - A)) < 1e-4                                            # in the side-stay plane
    assert abs(n @ (pts["B@side_stay_lower"] - A)) < 1e-6                     # B: to the file's 7 digits
    assert np.linalg.norm(gear.closure_error(q)) < 1e-10
    # theta1 of the report is the requested angle
    assert rep["theta1"] == pytest.approx(theta1_deg * DEG, abs=1e-10)


def test_unlock_actuator_drives_the_lock_links_above_over_centre(gear):
    # sign convention: positive theta_ov is the side the unlock actuator pushes to
    p0 = gear.parameter_vector()
    for th in (-30 * DEG, -5 * DEG, 25 * DEG):
        x, _ = gear.static_state(th, p0, free="M_act")
        _, Jp = gear.jacobian(x, p0)
        z = configuration_tangent(gear, x[: gear.nq])
        # generalized force of F_u along d theta_ov: -dF/dF_u . z  (F = dV/dq - forces)
        assert -(Jp[: gear.nq, gear.param_index("F_u")] @ z) > 0


# ----------------------------------------------------------------------------- energy
def _independent_energy(urdf, gear, q, p):
    """Gravity + spring - unlock work, from yourdfpy's forward kinematics (not Pinocchio)."""
    cfg = {name: q[gear.q_index(name)] for name in gear.joint_names}
    urdf.update_cfg(cfg)
    d = gear.description
    vals = dict(zip(gear.param_names, p))

    def world(link, local):
        T = urdf.get_transform(link, urdf.base_link)
        return T[:3, :3] @ local + T[:3, 3]

    V = sum(-li.mass * d.gravity @ world(li.name, li.com) for li in d.links.values() if li.mass > 0)
    for e in d.springs:
        a, b = (world(att.link, att.local_point(vals)) for att in e.ends)
        V += 0.5 * e.stiffness.resolve(vals) * (np.linalg.norm(a - b) - e.free_length.resolve(vals)) ** 2
    for e in d.actuators:
        a, b = (world(att.link, att.local_point(vals)) for att in e.ends)
        V -= (1 if e.action == "push" else -1) * e.force.resolve(vals) * np.linalg.norm(a - b)
    return V


@pytest.mark.parametrize("theta_ov_deg,F_u", [(-55, 0.0), (-30, 1500.0), (28, 3500.0), (50, 6000.0), (-40, 6000.0)])
def test_virtual_work_retraction_moment_is_the_energy_gradient(gear, theta_ov_deg, F_u):
    """M_act * dtheta1 = dV along the configuration curve (V: gravity + spring + unlock force)."""
    urdf = yourdfpy.URDF.load(bundled_urdf(), load_meshes=False)
    p = gear.parameter_vector(F_u=F_u)
    th = theta_ov_deg * DEG
    x, p_eq = gear.static_state(th, p, free="M_act")
    M = p_eq[gear.param_index("M_act")]
    h = 1e-4
    qp, qm = gear.assemble(theta_ov=th + h, seed=x), gear.assemble(theta_ov=th - h, seed=x)
    dV = (_independent_energy(urdf, gear, qp, p) - _independent_energy(urdf, gear, qm, p)) / (2 * h)
    dtheta1 = (gear.retraction_angle(qp) - gear.retraction_angle(qm)) / (2 * h)
    assert M * dtheta1 == pytest.approx(dV, rel=1e-6)


def test_pinocchio_potential_equals_the_independent_energy(gear):
    urdf = yourdfpy.URDF.load(bundled_urdf(), load_meshes=False)
    p = gear.parameter_vector(F_u=2500.0)
    q = gear.assemble(theta_ov=35 * DEG)
    # gear.potential_energy also subtracts M_act * theta1, zero here
    assert gear.potential_energy(q, p) == pytest.approx(_independent_energy(urdf, gear, q, p), rel=1e-12, abs=1e-9)


# ----------------------------------------------------------------------------- derivatives
def _states_on_branch(gear, n, seed=1):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        th = rng.choice([-1, 1]) * rng.uniform(22, 65) * DEG
        p = gear.parameter_vector(F_u=rng.uniform(0, 6000), k=rng.uniform(2000, 8000),
                                  l_u=rng.uniform(0.2, 0.5), s_l=rng.uniform(0.05, 0.3))
        out.append(gear.static_state(th, p, free="M_act"))
    return out


def test_analytic_jacobian_matches_central_differences_at_20_states(gear):
    worst_x = worst_p = 0.0
    for x, p in _states_on_branch(gear, 20):
        Jx, Jp = gear.jacobian(x, p)
        hx = 1e-6 * gear.state_scale()
        Jfd = np.column_stack([(gear.residual(x + h * e, p) - gear.residual(x - h * e, p)) / (2 * h)
                               for h, e in zip(hx, np.eye(x.size))])
        hp = 1e-6 * np.maximum(np.abs(p), 1e-2)
        Jpfd = np.column_stack([(gear.residual(x, p + h * e) - gear.residual(x, p - h * e)) / (2 * h)
                                for h, e in zip(hp, np.eye(p.size))])
        # relative to each column's size (columns mix N*m/rad, m/rad, N*m/N ...)
        worst_x = max(worst_x, np.max(np.abs(Jx - Jfd).max(axis=0) / (np.abs(Jx).max(axis=0) + 1e-300)))
        nz = np.abs(Jp).max(axis=0) > 0
        worst_p = max(worst_p, np.max(np.abs(Jp - Jpfd).max(axis=0)[nz] / np.abs(Jp).max(axis=0)[nz]))
    assert worst_x < 1e-6
    assert worst_p < 1e-6


def test_formulation_is_square_and_full_rank_along_the_branch(gear):
    for x, p in _states_on_branch(gear, 8, seed=3):
        Jx, Jp = gear.jacobian(x, p)
        assert Jx.shape == (gear.nx, gear.nx)
        # the branch is a curve: [Jx, dF/dM_act] has full row rank
        A = np.hstack([Jx, Jp[:, [gear.param_index("M_act")]]])
        # scale to consistent units: states by their typical size, force rows by the weight
        col = np.concatenate([gear.state_scale(), [gear.state_scale().max()]])
        row = np.concatenate([1 / gear.state_scale()[gear.nq:].max() * np.ones(gear.nq), np.ones(gear.nc)])
        s = np.linalg.svd(row[:, None] * A * col[None, :], compute_uv=False)
        assert s[-1] / s[0] > 1e-6


@pytest.mark.parametrize("theta_ov_deg,F_u", [(-50, 0.0), (30, 3500.0), (45, 6000.0), (-25, 1500.0)])
def test_reduced_stiffness_is_the_second_derivative_of_the_energy_along_the_curve(gear, theta_ov_deg, F_u):
    p = gear.parameter_vector(F_u=F_u)
    th = theta_ov_deg * DEG
    x, p_eq = gear.static_state(th, p, free="M_act")
    M = p_eq[gear.param_index("M_act")]

    def W(t):  # total potential along the curve, with the equilibrium's M_act held fixed
        q = gear.assemble(theta_ov=t, seed=x)
        return gear.potential_energy(q, p) - M * gear.retraction_angle(q)

    h = 2e-3
    d2W = (W(th + h) - 2 * W(th) + W(th - h)) / h**2
    K = gear.reduced_stiffness(x, p_eq)
    assert np.sign(K) == np.sign(d2W)
    assert K == pytest.approx(d2W, rel=2e-3)


def test_reactions_balance_the_applied_joint_moments(gear):
    p = gear.parameter_vector(F_u=3000.0)
    x, p_eq = gear.static_state(40 * DEG, p, free="M_act")
    R = joint_reactions(gear, x, p_eq)
    M = p_eq[gear.param_index("M_act")]
    # the strut hinge carries the retraction moment about its axis; free joints carry none
    assert R["strut_hinge"]["axial_moment"] == pytest.approx(-M, rel=1e-8) or \
        R["strut_hinge"]["axial_moment"] == pytest.approx(M, rel=1e-8)
    for j in ("side_stay_fold", "side_stay_swing", "side_stay_knee", "lock_joint", "lock_knee"):
        assert abs(R[j]["axial_moment"]) < 1e-6 * abs(M)
    # loop forces: lam is the force on the closure's first link
    assert R["B"]["magnitude"] > 0 and R["H"]["magnitude"] > 0
