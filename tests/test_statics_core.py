"""The statics core (mlg_pin.model.statics) on both models: every algorithm written once must
satisfy the equations it claims to, and agree with an independent route (virtual work, finite
differences of static states, the Hessian of the Lagrangian)."""
import math

import numpy as np
import pytest

from mlg_pin import Gear, PaperModel
from mlg_pin.model import statics

DEG = math.pi / 180


@pytest.fixture(scope="module", params=["exact", "paper"])
def model(request):
    return Gear.load() if request.param == "exact" else PaperModel.load()


def _theta1_slope(model, theta, h=1e-5):
    """dtheta1/dtheta_ov by central differences of assembled configurations (no Jacobian)."""
    return (model.retraction_angle(model.assemble(theta + h)) - model.retraction_angle(model.assemble(theta - h))) / (2 * h)


@pytest.mark.parametrize("theta_deg", [-40.0, 30.0, 60.0])
def test_static_state_solves_every_row_with_the_free_parameter(model, theta_deg):
    p = model.parameter_vector(F_u=2000.0)
    for free in model.affine_parameters:
        x, pe = statics.static_state(model, theta_deg * DEG, p, free=free)
        assert model.overcentre_angle(x) == pytest.approx(theta_deg * DEG, abs=1e-12)
        F = model.residual(x, pe)
        assert np.linalg.norm(F[model.geometry_rows]) < 1e-10
        assert np.linalg.norm(F[model.force_rows]) < 1e-8 * (1 + np.abs(x[model.nq:]).max())
        # only the free parameter moved
        changed = np.flatnonzero(pe != p)
        assert set(changed) <= {model.param_index(free)}


def test_static_state_refuses_a_parameter_the_balances_are_not_linear_in(model):
    from mlg_pin import ParameterError
    with pytest.raises(ParameterError, match="linearly"):
        statics.static_state(model, 30 * DEG, model.defaults, free="s_l")


@pytest.mark.parametrize("theta_deg", [-30.0, 45.0])
def test_tangent_is_the_derivative_of_the_static_states(model, theta_deg):
    p = model.parameter_vector(F_u=3000.0)
    s, h = theta_deg * DEG, 1e-5
    iM = model.roles.retraction_moment.index
    x, pe = statics.static_state(model, s, p)
    dx, dM = statics.tangent(model, x, pe)
    (xm, pm), (xp, pp) = statics.static_state(model, s - h, p), statics.static_state(model, s + h, p)
    assert dM == pytest.approx((pp[iM] - pm[iM]) / (2 * h), rel=1e-6)
    assert np.allclose(dx[: model.nq], (xp[: model.nq] - xm[: model.nq]) / (2 * h), atol=1e-7)
    assert model.overcentre_gradient() @ dx[: model.nq] == pytest.approx(1.0, abs=1e-12)


def test_reduced_stiffness_is_virtual_work_M_eq_prime_times_theta1_prime(model):
    p = model.parameter_vector(F_u=2500.0)
    iM = model.roles.retraction_moment.index
    for s in (-45 * DEG, 35 * DEG, 55 * DEG):
        h = 1e-5
        dM = (statics.static_state(model, s + h, p)[1][iM] - statics.static_state(model, s - h, p)[1][iM]) / (2 * h)
        x, pe = statics.static_state(model, s, p)
        assert statics.reduced_stiffness(model, x, pe) == pytest.approx(dM * _theta1_slope(model, s), rel=1e-5)


def test_exact_stiffness_is_the_hessian_of_the_lagrangian_on_the_manifold():
    g = Gear.load()
    p = g.parameter_vector(F_u=1500.0)
    for s in (-60 * DEG, 40 * DEG, 80 * DEG):
        x, pe = statics.static_state(g, s, p)
        Jx, _ = g.jacobian(x, pe)
        z = statics.configuration_tangent(g, x[: g.nq], jac=(Jx, None))
        # z^T K z with K the q-block of dF/dx = d2(V - lam.c)/dq2 (Pinocchio's second derivatives)
        assert statics.reduced_stiffness(g, x, pe) == pytest.approx(float(z @ Jx[: g.nq, : g.nq] @ z), rel=1e-8)


def test_stop_state_satisfies_the_equations_with_its_reaction(model):
    p = model.parameter_vector(M_act=500.0)
    st = statics.stop_state(model, p)
    assert model.overcentre_angle(st.x) == pytest.approx(model.roles.stop_angle.value(p), abs=1e-12)
    assert st.residual_norm < 1e-9
    F = model.residual(st.x, p) + st.stop_reaction * model.stop_column(st.x)
    assert np.linalg.norm(F) == pytest.approx(st.residual_norm, abs=1e-12)
    assert st.in_contact == (st.stop_reaction >= 0)


def test_exact_stop_reaction_is_virtual_work():
    # for the conservative exact model: r = -(M_act - M_eq) theta1' at the stop angle, with M_eq the
    # moment that holds the stop angle alone (an independent static solve) and theta1' by finite
    # differences of assembled configurations
    g = Gear.load()
    iM = g.roles.retraction_moment.index
    for M in (0.0, 800.0, -300.0):
        p = g.parameter_vector(F_u=500.0, M_act=M)
        stop = g.roles.stop_angle.value(p)
        _, pe = statics.static_state(g, stop, p)
        r_vw = -(M - pe[iM]) * _theta1_slope(g, stop)
        assert statics.stop_state(g, p).stop_reaction == pytest.approx(r_vw, rel=1e-6)


def test_holding_moment_vanishes_at_the_static_states_and_its_slope_is_the_stiffness(model):
    p = model.parameter_vector(F_u=2000.0)
    for s in (-50 * DEG, 40 * DEG):
        x, pe = statics.static_state(model, s, p)
        r, xr = statics.holding_moment(model, s, pe)
        assert abs(r) < 1e-8 * (1 + np.abs(x[model.nq:]).max())
        assert np.allclose(xr, x, rtol=1e-8, atol=1e-8)
    g = model
    if isinstance(g, Gear):                # conservative: dr/dtheta is exactly the reduced stiffness
        s, h = 40 * DEG, 1e-5
        x, pe = statics.static_state(g, s, p)
        dr = (statics.holding_moment(g, s + h, pe)[0] - statics.holding_moment(g, s - h, pe)[0]) / (2 * h)
        assert dr == pytest.approx(statics.reduced_stiffness(g, x, pe), rel=1e-5)


def test_equilibria_are_the_static_states_at_the_given_moment(model):
    p = model.parameter_vector(F_u=3500.0, M_act=4000.0)
    iM = model.roles.retraction_moment.index
    eqs = statics.equilibria(model, p, 20 * DEG, 150 * DEG, n=60)
    assert len(eqs) >= 2                          # two folds at 3.5 kN: stable, unstable, stable
    for e in eqs:
        assert np.linalg.norm(model.residual(e.x, p)) < 1e-6
        _, pe = statics.static_state(model, e.theta_ov, p)
        assert pe[iM] == pytest.approx(4000.0, rel=1e-6)
    stab = [e.stable for e in eqs]
    assert all(a != b for a, b in zip(stab, stab[1:]))     # stability alternates along the curve
    first = statics.stable_equilibrium(model, p, 20 * DEG, 150 * DEG, n=60)
    assert first.theta_ov == next(e.theta_ov for e in eqs if e.stable)


def test_the_two_models_share_one_implementation():
    # the convenience methods are the free functions: no second implementation to drift apart
    for cls in (Gear, PaperModel):
        for name in ("static_state", "solve_equilibrium", "reduced_stiffness", "stop_state"):
            assert getattr(cls, name) is getattr(Gear, name)
