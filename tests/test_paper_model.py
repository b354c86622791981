"""The paper's own formulation (mlg_pin.paper_model): its projection geometry reproduces the probe
numbers of MODEL-NOTES ("paper's projection" column), its Jacobian is the derivative of its
residual, its static states solve its equations, and its stiffness is the virtual-work identity."""
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from scipy.optimize import brentq

from mlg_pin import GearFileError, ParameterError
from mlg_pin.model.description import NS, parse_description
from mlg_pin.model.paper_model import PaperModel
from paper_values import TABLE1

DEG = math.pi / 180

# MODEL-NOTES, "paper's projection (eqs. 1-5)" column of the probe table, with the precision given
PROJECTION_PROBE = dict(
    ab_at_theta1_zero=(1.90033, 0.5e-5),              # m
    straight_theta1_deg=(-0.032, 0.0005),
    overcentre_at_straight_deg=(20.3, 0.05),
    overcentre_at_theta1_zero_deg=(33.8, 0.05),
)


@pytest.fixture(scope="module")
def pm():
    return PaperModel.load()


def _ab(pm, theta1):
    Al, Bl, _, _ = pm.local_points(theta1)
    return float(np.hypot(*(Al - Bl)[1:]))


def _lock_angles_for_side_stay(pm, theta1):
    """|theta_ov| of the lock-link triangle P-E-H for both knee positions of the side-stay at
    theta1, by the law of cosines in the local (y, z) plane: independent of the model's Newton."""
    Al, Bl, Hl, _ = pm.local_points(theta1)
    A, B, H = Al[1:], Bl[1:], Hl[1:]
    d = float(np.hypot(*(B - A)))
    base = math.atan2(*(B - A)[::-1])
    cosd = (pm.l2 ** 2 + d ** 2 - pm.l3 ** 2) / (2 * pm.l2 * d)
    delta = math.acos(min(1.0, cosd))
    out = []
    for t2 in (base + delta, base - delta):
        c2 = A + pm.l2 / 2 * np.array([math.cos(t2), math.sin(t2)])
        b = pm.beta24 + t2
        P = c2 + pm.l24 * np.array([math.cos(b), math.sin(b)])
        ph = float(np.hypot(*(H - P)))
        c = (pm.l4 ** 2 + pm.l5 ** 2 - ph ** 2) / (2 * pm.l4 * pm.l5)
        if abs(c) <= 1.0:              # the other knee side may put H out of the lock links' reach
            out.append(math.pi - math.acos(c))
    return out


# ----------------------------------------------------------------------------- inputs from the URDF
def test_lengths_and_lock_joint_offset_are_table1(pm):
    for name in ("l2", "l3", "l4", "l5", "l24", "C", "l1"):
        assert getattr(pm, name) == pytest.approx(TABLE1[name], abs=5e-6), name
    assert pm.beta24 == pytest.approx(TABLE1["beta24"], abs=1e-6)
    for i, m in ((1, "m1"), (2, "m2"), (3, "m3"), (4, "m4"), (5, "m5")):
        assert pm.masses[i] == pytest.approx(TABLE1[m], rel=1e-12)


def test_transformation_is_eq1_and_maps_A_B_H_off_the_local_plane_as_noted(pm):
    # MODEL-NOTES: the Euler angles leave A, B, H at local x = 0.114, 0.068, 0.011 m
    Al, Bl, Hl, T = pm.local_points(0.0)
    assert (Al[0], Bl[0], Hl[0]) == pytest.approx((0.114, 0.068, 0.011), abs=5e-4)
    assert T @ T.T == pytest.approx(np.eye(3), abs=1e-14)
    assert pm.eta(0.0) == 0.0


def test_eta_is_unsigned(pm):
    # eq. 3 takes arccos: the same angle for theta1 and -theta1 to first order, never negative
    for t in (1e-4, 1e-3, 1e-2):
        assert pm.eta(t) > 0 and pm.eta(-t) > 0
        assert pm.eta(-t) == pytest.approx(pm.eta(t), rel=0.02)
    # and equal to the arccos of the normalised normals, evaluated where arccos is accurate
    B, _ = pm.strut_points(0.3)
    n0, n = np.cross(pm.A, pm.B0), np.cross(pm.A, B)
    assert pm.eta(0.3) == pytest.approx(math.acos(n0 @ n / np.linalg.norm(n0) / np.linalg.norm(n)), rel=1e-10)


# ----------------------------------------------------------------------------- projection probe numbers
def test_AB_at_theta1_zero_in_the_local_plane(pm):
    want, tol = PROJECTION_PROBE["ab_at_theta1_zero"]
    assert _ab(pm, 0.0) == pytest.approx(want, abs=tol)
    assert _ab(pm, 0.0) < pm.l2 + pm.l3


def test_theta1_of_the_straight_side_stay(pm):
    t = brentq(lambda th: _ab(pm, th) - (pm.l2 + pm.l3), -0.01, 0.0, xtol=1e-14)
    want, tol = PROJECTION_PROBE["straight_theta1_deg"]
    assert t / DEG == pytest.approx(want, abs=tol)


def test_overcentre_angle_with_the_side_stay_straight(pm):
    t = brentq(lambda th: _ab(pm, th) - (pm.l2 + pm.l3), -0.01, 0.0, xtol=1e-14)
    ang = _lock_angles_for_side_stay(pm, t)
    want, tol = PROJECTION_PROBE["overcentre_at_straight_deg"]
    assert len(ang) == 2 and ang[0] == pytest.approx(ang[1], abs=1e-6)   # straight: both knees coincide
    assert ang[0] / DEG == pytest.approx(want, abs=tol)
    # the model's own assembly there has theta1 = that straight theta1
    g = pm.assemble(theta_ov=ang[0])
    assert g[3] == pytest.approx(t, abs=1e-10)


def test_overcentre_angle_at_theta1_zero(pm):
    ang = _lock_angles_for_side_stay(pm, 0.0)
    want, tol = PROJECTION_PROBE["overcentre_at_theta1_zero_deg"]
    above = max(ang)
    assert above / DEG == pytest.approx(want, abs=tol)
    assert abs(pm.assemble(theta_ov=above)[3]) < 1e-12


# ----------------------------------------------------------------------------- equations
@pytest.mark.parametrize("theta_ov_deg", [-60, -40, -20, -5, 5, 20, 33.8, 45, 60])
def test_geometry_closes_along_the_branch(pm, theta_ov_deg):
    g = pm.assemble(theta_ov=theta_ov_deg * DEG)
    assert np.abs(pm.geometric_residual(g)).max() < 1e-12
    assert pm.overcentre_angle(g) == pytest.approx(theta_ov_deg * DEG, abs=1e-13)
    # every link has local x = 0 and the link lengths hold (eq. 5 written as distances)
    x = np.concatenate([g, np.zeros(13)])
    assert g[[4, 8, 12, 16]] == pytest.approx(0.0, abs=0)
    assert pm.retraction_angle(x) == g[3]


def test_overcentre_sign_follows_the_urdf_knee_axis(pm):
    # the URDF points the lock knee along -(A x B), opposite to the paper's local +x
    assert pm.ov_sign == -1.0
    g = pm.assemble(theta_ov=30 * DEG)
    assert pm.overcentre_angle(g) == pytest.approx(-(g[15] - g[19]), abs=1e-13)


@pytest.mark.parametrize("theta_ov_deg,F_u", [(-50, 0.0), (-25, 1500.0), (25, 3000.0), (45, 4000.0), (60, 6000.0)])
def test_jacobian_matches_central_differences(pm, theta_ov_deg, F_u):
    p = pm.parameter_vector(F_u=F_u)
    x, p = pm.static_state(theta_ov_deg * DEG, p)
    Jx, Jp = pm.jacobian(x, p)
    h = 1e-6
    for j in range(pm.nx):
        e = np.zeros(pm.nx)
        e[j] = h * max(1.0, abs(x[j]) * 1e-3)
        col = (pm.residual(x + e, p) - pm.residual(x - e, p)) / (2 * e[j])
        assert Jx[:, j] == pytest.approx(col, rel=1e-6, abs=1e-6 * (1 + np.abs(Jx).max()) * 1e-3)
    for j in range(len(p)):
        if pm.param_names[j] in pm.geometric_parameters:
            continue                # the paper model is written for the file's geometry: refused
        e = np.zeros(len(p))
        e[j] = 1e-6 * max(1.0, abs(p[j]))
        col = (pm.residual(x, p + e) - pm.residual(x, p - e)) / (2 * e[j])
        assert Jp[:, j] == pytest.approx(col, rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("free", ["M_act", "F_u", "k", "l_u"])
def test_static_state_solves_the_equations_and_round_trips(pm, free):
    p = pm.parameter_vector(F_u=3000.0, M_act=2500.0)
    x, p2 = pm.static_state(40 * DEG, p, free=free)
    r = pm.residual(x, p2)
    assert np.abs(r[:19]).max() < 1e-12
    assert np.abs(r[19:]).max() < 1e-8 * (1 + np.abs(x[20:]).max())
    # solving for another affine parameter at the parameters just found gives back its start value
    other = "F_u" if free == "M_act" else "M_act"
    _, p3 = pm.static_state(40 * DEG, p2, free=other)
    assert p3[pm.param_index(other)] == pytest.approx(p[pm.param_index(other)], rel=1e-9)


def test_solve_equilibrium_returns_to_the_static_state(pm):
    p = pm.parameter_vector(F_u=4000.0)
    x, p = pm.static_state(50 * DEG, p)
    x0 = x.copy()
    x0[[3, 7, 11, 15, 19]] += 1e-3
    x0[20:] *= 1.01
    xs = pm.solve_equilibrium(x0, p)
    assert xs == pytest.approx(x, rel=1e-7, abs=1e-9)


@pytest.mark.parametrize("theta_ov_deg", [-50, -35, 30, 45, 60])
def test_reduced_stiffness_is_dM_dtheta_ov_times_dtheta1_dtheta_ov(pm, theta_ov_deg):
    # the identity by finite differences of static states (no Jacobian involved)
    p = pm.parameter_vector(F_u=2000.0)
    s, h = theta_ov_deg * DEG, 1e-5
    (xm, pm_), (xp, pp_) = pm.static_state(s - h, p), pm.static_state(s + h, p)
    iM = pm.param_index("M_act")
    K_fd = (pp_[iM] - pm_[iM]) / (2 * h) * (xp[3] - xm[3]) / (2 * h)
    x, p0 = pm.static_state(s, p)
    assert pm.reduced_stiffness(x, p0) == pytest.approx(K_fd, rel=1e-5)


def test_spring_alone_holds_the_links_below_near_the_notes_angle(pm):
    # MODEL-NOTES: with s_u towards A and s_l from P, one stable equilibrium at |theta_ov| ~ 50 deg
    # (both geometries within 1 deg); find a(theta_ov) = 0 on the below side
    p = pm.parameter_vector(F_u=0.0)
    iM = pm.param_index("M_act")
    f = lambda s: pm.static_state(s, p)[1][iM]
    s0 = brentq(f, -60 * DEG, -40 * DEG, xtol=1e-10)
    assert s0 / DEG == pytest.approx(-50.0, abs=1.5)
    x, p0 = pm.static_state(s0, p)
    assert pm.reduced_stiffness(x, p0) > 0


# ----------------------------------------------------------------------------- interface and errors
def test_interface_matches_gear(pm, gear):
    assert pm.param_names == gear.param_names
    assert pm.defaults == pytest.approx(gear.defaults)
    assert pm.parameter_vector(k=4000.0)[pm.param_index("k")] == 4000.0
    assert pm.nx == 33 and pm.state_scale().shape == (33,)


def test_unknown_parameter_and_bad_free_raise_parameter_error(pm):
    with pytest.raises(ParameterError):
        pm.parameter_vector(stiffness=1.0)
    with pytest.raises(ParameterError):
        pm.param_index("nope")
    with pytest.raises(ParameterError):
        pm.static_state(0.5, pm.defaults, free="s_l")
    with pytest.raises(ParameterError):
        pm.parameter_vector(k=-1.0)


def test_description_without_paper_frame_is_a_file_error(pm):
    root = ET.fromstring(pm.description.xml)
    for e in root.findall("{%s}paper_frame" % NS):
        root.remove(e)
    with pytest.raises(GearFileError):
        PaperModel(parse_description(ET.tostring(root, encoding="unicode")))
