"""Forward dynamics of the closed-loop gear (mlg_pin.dynamics): the reduced equation against
independent truths (Pinocchio's constrained dynamics, energy conservation, the Lagrangian
identity for the velocity term) and the time-domain snaps against the continuation's folds."""
import math

import numpy as np
import pytest

from mlg_pin.analysis.branches import structural_angle
from mlg_pin.analysis.dynamics import GearDynamics, LinearRamp, moment_ramp
from mlg_pin.analysis.folds import fold_search
from mlg_pin.model.statics import stable_equilibrium

DEG = math.pi / 180.0
STATES = [(40 * DEG, 0.7), (60 * DEG, -1.3), (5 * DEG, 2.0), (-8 * DEG, 0.5), (100 * DEG, 0.3)]


@pytest.fixture(scope="module")
def theta_s(gear):
    return structural_angle(gear)


@pytest.fixture(scope="module")
def undamped(gear):
    return GearDynamics(gear, damping=0.0, stop=False)


@pytest.mark.parametrize("theta,theta_dot", STATES)
def test_reduced_acceleration_equals_pinocchio_constraint_dynamics(gear, undamped, theta, theta_dot):
    # constraintDynamics on the tree with both loops as 3-D point constraints (proximal mu copes
    # with the redundant row of the planar loop): its knee acceleration is -theta_ov_ddot
    p = gear.parameter_vector(F_u=3500.0, M_act=2000.0)
    acc = undamped.acceleration(theta, theta_dot, p)
    qdd = undamped.constrained_acceleration(theta, theta_dot, p)
    ref = float(gear.overcentre_gradient() @ qdd)
    assert acc == pytest.approx(ref, rel=2e-5, abs=1e-6)


@pytest.mark.parametrize("theta,theta_dot", STATES[:3])
def test_velocity_term_is_half_mass_derivative_times_rate_squared(gear, undamped, theta, theta_dot):
    # Lagrange for one coordinate: z^T (C v + M z' theta_dot^2) = 1/2 dm/dtheta theta_dot^2
    p = gear.parameter_vector(F_u=3500.0, M_act=2000.0)
    h = undamped.terms(theta, theta_dot, p)["velocity_term"]
    e = 1e-5
    dm = (undamped.terms(theta + e, 0.0, p)["mass"] - undamped.terms(theta - e, 0.0, p)["mass"]) / (2 * e)
    assert h == pytest.approx(0.5 * dm * theta_dot ** 2, rel=1e-6)


def test_generalized_force_is_minus_potential_slope(gear, undamped):
    p = gear.parameter_vector(F_u=3500.0, M_act=2000.0)
    th, e = 50 * DEG, 1e-4          # (smaller steps meet the 1e-12 m closure tolerance)
    V = lambda t: gear.potential_energy(undamped.configuration(t)[0], p)  # noqa: E731
    assert undamped.terms(th, 0.0, p)["force"] == pytest.approx(-(V(th + e) - V(th - e)) / (2 * e), rel=1e-6)


def test_energy_is_conserved_without_damping_over_a_swing(gear, undamped):
    # free swing at F_u = 0, M_act = 0 from rest at -25 deg (no stop): theta_ov swings through
    # the lock at about -50 deg to about -71 deg and back, the kinetic energy peaks at about 23 J;
    # kinetic + potential must stay constant
    p = gear.parameter_vector(F_u=0.0, M_act=0.0)
    sim = undamped.simulate(-25 * DEG, [], 1.0, p=p, rtol=1e-10, atol=1e-12, stop_at_retracted=False)
    assert sim.theta.max() - sim.theta.min() > 40 * DEG
    E = np.array([undamped.energy(a, b, p) for a, b in zip(sim.theta[::5], sim.theta_dot[::5])])
    ke = max(0.5 * undamped.terms(a, 0.0, p)["mass"] * b ** 2 for a, b in zip(sim.theta, sim.theta_dot))
    assert ke > 10.0
    assert np.ptp(E) < 1e-6 * ke


def test_damping_dissipates_energy(gear):
    dyn = GearDynamics(gear, damping=5.0, stop=False)
    p = gear.parameter_vector(F_u=3500.0, M_act=1500.0)
    sim = dyn.simulate(30 * DEG, [], 3.0, p=p, rtol=1e-9, atol=1e-11, stop_at_retracted=False)
    E = np.array([dyn.energy(a, b, p) for a, b in zip(sim.theta, sim.theta_dot)])
    assert np.all(np.diff(E) < 1e-8) and E[0] - E[-1] > 0.1


def test_slow_retraction_ramp_at_3p5_kN_snaps_at_the_continuation_fold(gear, theta_s):
    # the incompletely unlocked case: M_act rising snaps up at the first fold of the above branch
    fold = [f for f in fold_search(gear, gear.parameter_vector(F_u=3500.0), theta_s + 0.5 * DEG, 150 * DEG)
            if f.kind == "max"][0]
    r = moment_ramp(gear, 3500.0, 0.9 * fold.retraction_moment, 2 * fold.retraction_moment, 10.0,
                    (theta_s + 0.5 * DEG, fold.theta_ov))
    assert r.snap_moment is not None and r.simulation.snaps[0].direction == 1
    assert abs(r.snap_moment / fold.retraction_moment - 1) < 0.02


def test_extension_ramp_snaps_down_at_the_fold_and_lands_on_the_stop(gear, theta_s):
    # F_u = 0 after release: M_act falling on the above branch snaps down at FP_u onto the stops
    fold = [f for f in fold_search(gear, gear.parameter_vector(F_u=0.0), theta_s + 0.5 * DEG, 150 * DEG)
            if f.kind == "min"][0]
    dyn = GearDynamics(gear)
    p = gear.parameter_vector(F_u=0.0, M_act=1.1 * fold.retraction_moment)
    th0 = stable_equilibrium(gear, p, fold.theta_ov, 150 * DEG, n=40).theta_ov
    ramp = LinearRamp.at_rate("M_act", p[gear.param_index("M_act")], 0.0, 10.0)
    sim = dyn.simulate(th0, ramp, 0.1 * ramp.duration + 20.0, p=p, max_step=1.0)
    assert len(sim.snaps) == 1 and sim.snaps[0].direction == -1
    assert abs(sim.snaps[0].params_start["M_act"] / fold.retraction_moment - 1) < 0.02
    stop = p[gear.param_index("stop_angle")]
    assert sim.stop_contacts and sim.theta[-1] == pytest.approx(stop)
    assert sim.theta.min() >= stop - 1e-9


def test_at_2p5_kN_the_gear_does_not_unlock(gear, theta_s):
    # completely locked: M_act ramped to 20 kN*m (about 7x any fold moment of the gear) leaves
    # theta_ov in the band where the side-stay is straight
    dyn = GearDynamics(gear)
    p = gear.parameter_vector(F_u=2500.0, M_act=0.0)
    th0 = stable_equilibrium(gear, p, -theta_s + 0.01 * DEG, theta_s - 0.01 * DEG, n=40).theta_ov
    sim = dyn.simulate(th0, LinearRamp.at_rate("M_act", 0.0, 2.0e4, 2000.0), 10.0, p=p)
    assert sim.status == "end of schedule"
    assert np.all(np.abs(sim.theta) < theta_s)
    assert not sim.snaps
    q = dyn.configuration(sim.theta[-1])[0]
    assert abs(gear.retraction_angle(q)) < 0.01 * DEG


def test_release_from_the_stop_happens_where_the_static_stop_reaction_vanishes(gear):
    # resting on the lock-link stop at M_act = 0, F_u ramped up: the links leave the stop at the
    # force where Gear.stop_state's reaction moment (an independent static solve) reaches zero
    from scipy.optimize import brentq
    dyn = GearDynamics(gear)
    p = gear.parameter_vector(F_u=0.0, M_act=0.0)
    stop = p[gear.param_index("stop_angle")]
    ramp = LinearRamp.at_rate("F_u", 0.0, 3000.0, 1000.0)
    sim = dyn.simulate(stop, ramp, ramp.duration + 0.2, p=p, max_step=0.05)
    assert sim.on_stop_intervals and sim.stop_releases
    f_release = ramp(sim.stop_releases[0])
    reaction = lambda f: gear.stop_state(gear.parameter_vector(F_u=f, M_act=0.0)).stop_reaction  # noqa: E731
    f_static = brentq(reaction, 0.0, 3000.0, xtol=1e-6)
    assert f_release == pytest.approx(f_static, rel=1e-6)
    assert sim.theta[-1] > stop + 1 * DEG          # and the links then move up, off the stop
