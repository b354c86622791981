"""mlg_pin.scan on both models: its angles against MODEL-NOTES' probe numbers, its folds against
the models' own reduced stiffness, its cusp against the analytic cusp condition, its derivatives
against finite differences of static states."""
import math

import numpy as np

import pytest

from mlg_pin import Gear
from mlg_pin.analysis import sweep as scan
from mlg_pin.model.reactions import side_stay_knee_angle
from mlg_pin.model.paper_model import PaperModel
from paper_values import EXACT_PROBE

DEG = math.pi / 180


@pytest.fixture(scope="module")
def exact_sweep():
    return scan.sweep(Gear.load())


@pytest.fixture(scope="module")
def paper_sweep():
    return scan.sweep(PaperModel.load())


def _hessian_stiffness(g, x, p):
    """z^T K z: the Hessian of the Lagrangian (Pinocchio's second derivatives, the q-block of
    the exact model's Jacobian) along the configuration tangent z = dq/dtheta_ov (Jc z = 0)."""
    Jx, _ = g.jacobian(x, p)
    nq = g.nq
    A = np.vstack([Jx[nq:, :nq], g.overcentre_gradient()])
    z = np.linalg.solve(A, np.eye(A.shape[0])[-1])
    return float(z @ Jx[:nq, :nq] @ z)


def _M(model, s, p):
    return model.static_state(s, p)[1][model.param_index("M_act")]


# ----------------------------------------------------------------------------- angles
def test_exact_structural_angle_and_theta1_zero_match_the_probe(exact_sweep):
    lo, hi = scan.locked_edges(exact_sweep)
    assert hi / DEG == pytest.approx(EXACT_PROBE["overcentre_at_straight_deg"], abs=0.05)
    assert lo == pytest.approx(-hi, abs=1e-8)             # the geometry is symmetric in theta_ov
    z = [t for t in scan.theta1_zero_crossings(exact_sweep) if t > hi]
    assert z[0] / DEG == pytest.approx(EXACT_PROBE["overcentre_at_theta1_zero_deg"], abs=0.05)
    # independent: the side-stay knee angle of the exact model vanishes there, and theta1 is the
    # probe's straight theta1
    g = exact_sweep.model
    q = g.assemble(theta_ov=hi)
    assert abs(side_stay_knee_angle(g, q)) < 1e-6
    assert g.retraction_angle(q) / DEG == pytest.approx(EXACT_PROBE["straight_theta1_deg"], abs=5e-5)


def test_paper_structural_angle_and_theta1_zero_match_the_probe(paper_sweep):
    # MODEL-NOTES, paper's projection: 20.3 deg (side-stay straight), 33.8 deg (theta1 = 0)
    assert scan.locked_edges(paper_sweep)[1] / DEG == pytest.approx(20.3, abs=0.05)
    z = [t for t in scan.theta1_zero_crossings(paper_sweep) if t > 0]
    assert z[0] / DEG == pytest.approx(33.8, abs=0.05)
    theta1 = paper_sweep.at(scan.locked_edges(paper_sweep)[1]).theta1
    assert theta1 / DEG == pytest.approx(-0.032, abs=5e-4)


def test_dtheta1_from_the_tangent_is_the_finite_difference(exact_sweep, paper_sweep):
    for sw in (exact_sweep, paper_sweep):
        m = sw.model
        for s in (-40 * DEG, 25 * DEG, 50 * DEG):
            h = 1e-5
            fd = (m.retraction_angle(m.assemble(theta_ov=s + h)) - m.retraction_angle(m.assemble(theta_ov=s - h))) / (2 * h)
            assert sw.at(s).dtheta1 == pytest.approx(fd, rel=1e-6)


def test_a_b_and_their_derivatives_against_static_states(exact_sweep, paper_sweep):
    # M_act = a + F_u b exactly (linearity), and a', b' from the IFT equal central differences
    for sw in (exact_sweep, paper_sweep):
        m = sw.model
        s, h = 45 * DEG, 1e-5
        c = sw.at(s)
        p7 = m.parameter_vector(F_u=7000.0)
        assert _M(m, s, p7) == pytest.approx(c.a + 7000.0 * c.b, rel=1e-9)
        p0 = m.parameter_vector(F_u=0.0)
        da = (_M(m, s + h, p0) - _M(m, s - h, p0)) / (2 * h)
        d7 = (_M(m, s + h, p7) - _M(m, s - h, p7)) / (2 * h)
        assert c.da == pytest.approx(da, rel=1e-6)
        assert c.db == pytest.approx((d7 - da) / 7000.0, rel=1e-5)


# ----------------------------------------------------------------------------- theta_ov0 and folds
def test_initial_overcentre_angle_is_a_stable_zero_of_the_moment(exact_sweep):
    g = exact_sweep.model
    s0 = scan.initial_overcentre_angle(exact_sweep)
    p = g.parameter_vector(F_u=0.0)
    x, p0 = g.static_state(s0, p)
    assert abs(p0[g.param_index("M_act")]) < 1e-6
    assert g.reduced_stiffness(x, p0) > 0                 # the Hessian-based stiffness of gear.py
    assert s0 / DEG == pytest.approx(-50.0, abs=1.0)      # MODEL-NOTES: |theta_ov| ~ 50 deg


@pytest.mark.parametrize("F_u", [3500.0, 1500.0])
def test_folds_are_zeros_of_the_models_reduced_stiffness(exact_sweep, F_u):
    g = exact_sweep.model
    p = g.parameter_vector(F_u=F_u)
    found = [f for f in scan.folds(exact_sweep, F_u) if abs(f.retraction_moment) < 1e5]
    assert found
    for f in found:
        x, p1 = g.static_state(f.theta_ov, p)
        assert p1[g.param_index("M_act")] == pytest.approx(f.retraction_moment, rel=1e-8)
        # K from Pinocchio's Hessians (not from the scan's IFT) vanishes at the fold; compare it
        # with its size 1 deg away
        K = _hessian_stiffness(g, x, p1)
        x2, p2 = g.static_state(f.theta_ov + 1 * DEG, p)
        assert abs(K) < 1e-5 * abs(_hessian_stiffness(g, x2, p2))
        # and the stability does change across it, for the package's stiffness too
        xa, pa = g.static_state(f.theta_ov - 0.2 * DEG, p)
        xb, pb = g.static_state(f.theta_ov + 0.2 * DEG, p)
        assert _hessian_stiffness(g, xa, pa) * _hessian_stiffness(g, xb, pb) < 0
        assert g.reduced_stiffness(xa, pa) * g.reduced_stiffness(xb, pb) < 0


def test_paper_reduced_stiffness_equals_the_hessian_stiffness_for_the_exact_model(exact_sweep):
    # the virtual-work identity K = M' theta1' (the sweep's, and statics.reduced_stiffness) on the
    # conservative exact model, against z^T K z from second derivatives: they must agree
    g = exact_sweep.model
    for s in (-45 * DEG, 30 * DEG, 55 * DEG):
        c = exact_sweep.at(s)
        x, p = g.static_state(s, g.parameter_vector(F_u=2500.0))
        assert c.stiffness(2500.0) == pytest.approx(_hessian_stiffness(g, x, p), rel=1e-6)
        assert g.reduced_stiffness(x, p) == pytest.approx(_hessian_stiffness(g, x, p), rel=1e-8)


# ----------------------------------------------------------------------------- cusp
@pytest.mark.parametrize("which", ["exact", "paper"])
def test_cusp_satisfies_the_cusp_condition_and_merges_two_folds(which, exact_sweep, paper_sweep):
    sw = exact_sweep if which == "exact" else paper_sweep
    c = scan.cusp(sw)
    assert c.shape == "smooth"
    assert abs(c.diagnostics["a2_plus_Fb2"]) < 1e-5 * c.diagnostics["scale"]      # a'' + F_u b'' = 0
    # just below the critical force two folds on the above branch, just above none, near the cusp
    near = lambda F: [f for f in scan.folds(sw, F) if abs(f.theta_ov - c.critical_unlock_angle) < 10 * DEG]
    assert len(near(c.critical_unlock_force * 0.995)) == 2
    assert len(near(c.critical_unlock_force * 1.005)) == 0
    # the fold locus F = -a'/b' from finite differences of a and b (static states only)
    m, h = sw.model, 1e-5
    p0, p1 = m.parameter_vector(F_u=0.0), m.parameter_vector(F_u=1000.0)
    th = c.critical_unlock_angle
    da = (_M(m, th + h, p0) - _M(m, th - h, p0)) / (2 * h)
    d1 = (_M(m, th + h, p1) - _M(m, th - h, p1)) / (2 * h)
    assert -da / ((d1 - da) / 1000.0) == pytest.approx(c.critical_unlock_force, rel=1e-6)


def test_the_two_models_agree_on_the_cusp_within_the_projection_effect(exact_sweep, paper_sweep):
    # same attachments, same parameters: the paper's projection moves F_c by well under 5 %
    ce, cp = scan.cusp(exact_sweep), scan.cusp(paper_sweep)
    assert cp.critical_unlock_force == pytest.approx(ce.critical_unlock_force, rel=0.05)
    assert cp.critical_unlock_angle == pytest.approx(ce.critical_unlock_angle, abs=2 * DEG)


# ----------------------------------------------------------------------------- regions
def test_regions_of_the_exact_model_are_the_papers_six_cases(exact_sweep):
    want = {6000.0: "above_unlocked", 5000.0: "above_unlocked", 3500.0: "above_incomplete",
            2500.0: "locked", 1500.0: "below_incomplete", 0.0: "below_unlocked"}
    for F, r in want.items():
        assert scan.region(exact_sweep, F) == r, F


def test_region_boundaries_are_the_edge_forces_and_the_cusp(exact_sweep):
    # the locked band in F_u is bounded by the unlock curve at the two straight-side-stay angles,
    # the above incomplete band by the cusp: check the classification just inside/outside each
    lo_F, hi_F = scan.edge_forces(exact_sweep)
    Fc = scan.cusp(exact_sweep).critical_unlock_force
    assert scan.region(exact_sweep, hi_F * 0.99) == "locked"
    assert scan.region(exact_sweep, hi_F * 1.01) == "above_incomplete"
    assert scan.region(exact_sweep, lo_F * 1.01) == "locked"
    assert scan.region(exact_sweep, Fc * 0.99) == "above_incomplete"
    assert scan.region(exact_sweep, Fc * 1.01) == "above_unlocked"
    # at the edge force the M_act = 0 state sits on the straight side-stay
    lo, hi = scan.locked_edges(exact_sweep)
    assert scan.operating_state(exact_sweep, hi_F) == pytest.approx(hi, abs=1e-6)
