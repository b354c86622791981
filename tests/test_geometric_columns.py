"""The exact geometric columns of dF/dp (``mlg_pin.model.parameter_derivatives``) against an
independent oracle: central differences of the residual between gears rebuilt either side
(``gear.at``: the file with the parameter applied, parsed afresh), extrapolated (Richardson,
steps h, h/2, h/4); and the cusp's geometric sensitivities against the same extrapolation of
cusp solves."""
from __future__ import annotations

import numpy as np
import pytest

from mlg_pin.analysis import critical_unlock

#: the oracle's step (SI): lengths and deflections, angles; a mass by 1e-2 of itself
STEP = {"m": 1e-4, "rad": 1e-4}


def step(gear, name, p) -> float:
    return STEP.get(gear.description.parameters[name].si_unit, 1e-2 * abs(float(p[gear.param_index(name)])))


def richardson(f, h):
    d = [(f(s) - f(-s)) / (2 * s) for s in (h, h / 2, h / 4)]
    d1 = [(4 * d[1] - d[0]) / 3, (4 * d[2] - d[1]) / 3]
    return (16 * d1[1] - d1[0]) / 15


def rebuilt_column(gear, x, p, name):
    """dF/dp_name by central differences between rebuilt gears, extrapolated: the oracle."""
    k = gear.param_index(name)

    def residual(s):
        q = p.copy()
        q[k] += s
        return gear.at(q).residual(x, q)

    return richardson(residual, step(gear, name, p))


def off_equilibrium_state(model, p, theta_ov=-2.5):
    """A state (at theta_ov = -143 deg the strut is retracted by 40 deg: every link's weight works)
    with the internal forces 30 % off equilibrium (every term of F counts)."""
    x, p = model.static_state(theta_ov, p)
    x = x.copy()
    x[model.nq:] *= 1.3
    return x, p


MOVED = dict(delta_A_x=0.004, delta_A_y=-0.006, delta_A_z=0.003, delta_B_x=-0.002, delta_B_y=0.003,
             delta_B_z=0.005, l4=0.3224, l5=0.5085, side_stay_plane_angle=0.02, m4=11.0, m2=70.0)


@pytest.mark.parametrize("where", ["file geometry", "every element moved"])
def test_every_geometric_column_equals_differences_between_rebuilt_gears(gear, where):
    p = gear.parameter_vector(F_u=2000.0, **(MOVED if where != "file geometry" else {}))
    model = gear.at(p)
    # (B moved out of the side-stay plane opens the planar loop as the strut retracts: less far)
    x, p = off_equilibrium_state(model, p, -2.5 if where == "file geometry" else -1.2)
    names = gear.geometric_parameters
    assert len(names) == 14
    _, Jp = model.differentiating(names).jacobian(x, p)
    for n in names:
        ref = rebuilt_column(gear, x, p, n)
        col = Jp[:, gear.param_index(n)]
        assert np.abs(ref).max() > 1e-3, n                  # a column that says something
        assert np.abs(col - ref).max() <= 1e-8 * np.abs(ref).max(), n


def test_the_columns_are_bit_identical_call_after_call_and_the_others_unchanged(gear):
    p = gear.parameter_vector(F_u=2000.0, l4=0.3224)
    model = gear.at(p)
    x, p = off_equilibrium_state(model, p)
    every = model.differentiating(gear.geometric_parameters)
    F1, Jx1, Jp1 = every.residual_and_jacobian(x, p)
    model.residual_and_jacobian(x + 0.01, p)            # another evaluation in between
    F2, Jx2, Jp2 = every.residual_and_jacobian(x, p)
    assert np.array_equal(Jp1, Jp2) and np.array_equal(F1, F2) and np.array_equal(Jx1, Jx2)
    assert np.all(np.isfinite(Jp1))
    # the analytic columns and dF/dx are those of the plain model
    F0, Jx0, Jp0 = model.residual_and_jacobian(x, p)
    geo = [gear.param_index(n) for n in gear.geometric_parameters]
    others = [i for i in range(len(p)) if i not in geo]
    assert np.array_equal(F0, F1) and np.array_equal(Jx0, Jx1) and np.array_equal(Jp0[:, others], Jp1[:, others])
    assert np.all(np.isnan(Jp0[:, geo]))
    # one column asked alone: the same numbers (to rounding) as among all
    _, Jl4 = model.differentiating(["l4"]).jacobian(x, p)
    k = gear.param_index("l4")
    assert np.abs(Jl4[:, k] - Jp1[:, k]).max() <= 1e-13 * np.abs(Jp1[:, k]).max()


def cusp_differences(gear, cu, name):
    """(dF_uc/dp, d theta_ov,c/dp) by Richardson differences of cusp solves at p +- s, each
    seeded by the cusp ``cu`` (its state, its parameters moved by s)."""
    k = gear.param_index(name)
    h = step(gear, name, cu.p)
    solved = {}
    for s in (h, -h, h / 2, -h / 2, h / 4, -h / 4):
        at, seed = gear.defaults.copy(), cu.p.copy()
        at[k] += s
        seed[k] += s
        c = critical_unlock(gear, at, guess=(cu.x, seed), tol=1e-11, sensitivities=False)
        solved[s] = np.array([c.critical_unlock_force, c.critical_unlock_angle])
    return richardson(solved.__getitem__, h)


@pytest.mark.parametrize("name", ["delta_A_y", "delta_A_z", "m4", "l4", "side_stay_plane_angle"])
def test_the_cusps_geometric_sensitivities_agree_with_differences_of_cusp_solves(gear, name):
    """The issue's figures: with central-difference columns, off by up to 1.4e-4 (m4, delta_A_z)."""
    p = gear.defaults.copy()
    cu = critical_unlock(gear.differentiating([name]), p, tol=1e-11)
    dF, dth = cusp_differences(gear, cu, name)
    assert cu.sensitivity[name] == pytest.approx(dF, rel=1e-7)
    # the cusp's angle is ill-conditioned (F_uc is an extremum in it): its differences scatter
    # by ~1e-6 relative, for the spring's analytic k too (benchmarks/geometric_sensitivities.py)
    assert cu.angle_sensitivity[name] == pytest.approx(dth, rel=3e-5)
    again = critical_unlock(gear.differentiating([name]), p, tol=1e-11)
    assert again.sensitivity[name] == cu.sensitivity[name]
    assert again.angle_sensitivity[name] == cu.angle_sensitivity[name]
