"""What makes a geometry sample of a tolerance study cheap, checked against the slow ways.

- a variant's planarity check at load starts from the first-order zero pose and closes it to
  1e-9 m only (``Gear._check_planar_at_load``): it must refuse exactly the geometries the gear
  rebuilt from the edited file refuses, with the same line, also next to the tolerance;
- ``Gear.assemble_with_jacobian`` hands back the closures' Jacobian of the assembly's own last
  Newton evaluation: it must be the configuration's dc/dq (``jacobian``'s closure rows).
"""
import math

import numpy as np
import pytest

from mlg_pin import Gear
from mlg_pin.errors import GearFileError
from mlg_pin.model import statics
from mlg_pin.model.points import PLANAR_GAP_TOL


@pytest.fixture(scope="module")
def gear():
    return Gear.load()


def values(gear, p):
    return {n: float(p[gear.param_index(n)]) for n in gear.geometric_parameters}


def refusal(make):
    try:
        make()
    except GearFileError as exc:
        return type(exc), str(exc)
    return None


def test_the_planarity_check_from_the_first_order_pose_refuses_what_the_rebuilt_gear_refuses(gear):
    # B moved out of the side-stay plane: the gap grows with delta_B_x through the tolerance;
    # the values bracket the threshold finely (bisected on the rebuilt gear) so that gaps just
    # below and just above it are both met
    i = gear.param_index("delta_B_x")

    def p_at(dx):
        p = gear.defaults.copy()
        p[i] = dx
        p[gear.param_index("l4")] *= 1.01          # and the geometry moved otherwise too
        p[gear.param_index("delta_A_y")] = 3e-4
        return p

    lo, hi = 0.0, 1e-2
    assert refusal(lambda: gear._build_variant(values(gear, p_at(lo)))) is None
    assert refusal(lambda: gear._build_variant(values(gear, p_at(hi)))) is not None
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if refusal(lambda: gear._build_variant(values(gear, p_at(mid)))) is None:
            lo = mid
        else:
            hi = mid
    near = [lo + f * (hi - lo) for f in (-1e3, -10.0, 0.0, 1.0, 11.0, 1e3)]
    near += list(np.linspace(0.0, 2 * hi, 9))
    decided = set()
    for dx in near:
        p = p_at(dx)
        built = refusal(lambda: gear._build_variant(values(gear, p)))
        in_place = refusal(lambda: gear.at(p))
        assert in_place == built, dx
        decided.add(built is None)
    assert decided == {True, False}
    # a gap within 1 % of the tolerance takes the full check: accepted geometries there too
    m = gear.at(p_at(lo))
    m._check_planarity(m._closed_zero_pose(np.zeros(m.nq)), "the zero pose")
    assert 0.99 * PLANAR_GAP_TOL < max(abs(g) for g in m._planar_gaps()) <= PLANAR_GAP_TOL


@pytest.mark.parametrize("theta_deg", [-20.0, 5.0, 40.0])
def test_assemble_with_jacobian_is_assemble_and_the_closures_jacobian(gear, theta_deg):
    rng = np.random.default_rng(int(theta_deg) + 50)
    p = gear.defaults.copy()
    for n in gear.geometric_parameters:
        k = gear.param_index(n)
        p[k] = 2e-4 * rng.uniform(-1, 1) if n.startswith("delta_") else p[k] * (1 + 0.005 * rng.uniform(-1, 1))
    m = gear.at(p)
    t = math.radians(theta_deg)
    seed = m.assemble(t + 0.01)
    q, Jc = m.assemble_with_jacobian(t, seed=seed)
    assert np.array_equal(q, m.assemble(t, seed=seed))
    Jx, _ = m.jacobian(np.concatenate([q, np.zeros(m.nc)]), p)
    ref = Jx[m.geometry_rows, : m.nq]
    assert np.abs(Jc - ref).max() <= 1e-12 * np.abs(ref).max()
    jx = np.zeros((m.nx, m.nx))
    jx[m.geometry_rows, : m.nq] = Jc
    assert abs(statics.retraction_slope(m, q, jac=(jx, None)) - statics.retraction_slope(m, q)) < 1e-12
