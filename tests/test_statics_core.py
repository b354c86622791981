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


# ----------------------------------------------------------------------------- the one walk
def test_the_walk_brackets_and_refines_the_roots_of_a_known_function():
    # sin(t) - 0.5 on [0, 3]: zeros at pi/6 (rising) and 5 pi/6 (falling), each to brentq's tolerance
    def f(t, seed):
        return math.sin(t) - 0.5, None
    grid = np.linspace(0.0, 3.0, 31)
    every = statics.walk(f, grid, "sin = 1/2", every=True)
    assert [t for t, _ in every.roots] == pytest.approx([math.pi / 6, 5 * math.pi / 6], abs=1e-11)
    assert [t for t, _ in statics.walk(f, grid, "sin = 1/2").roots] == pytest.approx([math.pi / 6], abs=1e-11)
    # from - to + only: walking down from 3 the first rising crossing is the falling one's mirror
    down = statics.walk(f, grid[::-1], "sin = 1/2", rising=True)
    assert [t for t, _ in down.roots] == pytest.approx([5 * math.pi / 6], abs=1e-11)
    assert not down.broken and down.end == pytest.approx(5 * math.pi / 6, abs=0.1)


def test_the_walk_stops_at_a_point_that_does_not_assemble_unless_told_to_skip_it():
    from mlg_pin.errors import AssemblyError

    def f(t, seed):
        if 1.0 < t < 1.5:
            raise AssemblyError("no closure here")
        return t - 2.0, (seed or 0) + 1      # the seed counts the points since the last failure
    grid = np.linspace(0.0, 3.0, 31)
    stopped = statics.walk(f, grid, "t = 2")
    assert stopped.broken and not stopped.roots and stopped.end == pytest.approx(1.0)
    skipped = statics.walk(f, grid, "t = 2", skip=True)
    assert [t for t, _ in skipped.roots] == pytest.approx([2.0], abs=1e-11)
    # past the failure the walk starts unseeded: the bracket's seed counts from there
    assert skipped.roots[0][1] == 5


def test_the_walk_names_a_bracket_that_does_not_hold_on_re_evaluation():
    from mlg_pin.errors import NoEquilibriumError
    calls = []

    def f(t, seed):                      # changes sign on the grid, not when re-evaluated
        calls.append(t)
        return (1.0 if len(calls) > 2 else (-1.0 if t < 0.5 else 1.0)), None
    with pytest.raises(NoEquilibriumError, match="a flaky root: no sign change to refine"):
        statics.walk(f, [0.0, 1.0], "a flaky root")
