"""The paper's formulation and the exact rigid-body model agree once the paper's local frame is
the true side-stay frame: their differences are the projection of Table 1's Euler angles."""

import numpy as np
import pytest

from mlg_pin.analysis import sweep as scan
from mlg_pin.analysis.branches import structural_angle
from mlg_pin.app.comparison import exact_frame_euler, paper_formulation_exact_frame
from mlg_pin.analysis.branches import lock as initial_equilibrium
from mlg_pin.model.paper_model import euler_xyz
from mlg_pin.analysis.unlock import critical_unlock


def test_exact_frame_puts_A_B_H_in_its_local_x_zero_plane(gear):
    T = euler_xyz(*exact_frame_euler())
    d = gear.description
    A = d.joints["side_stay_fold"].xyz
    B = next(lp for lp in d.loops if lp.name == "B").placement2[0]
    H = next(lp for lp in d.loops if lp.name == "H").placement2[0]
    assert abs((T @ A)[0]) < 1e-12 and abs((T @ B)[0]) < 1e-12
    assert abs((T @ H)[0]) < 1e-4          # H is on OB to Table 1's 0.1 mm
    # while Table 1's angles leave them off it (MODEL-NOTES: x = 0.114, 0.068, 0.011 m)
    T1 = euler_xyz(*np.radians([-10.35, 25.01, 7.75]))
    assert (T1 @ A)[0] == pytest.approx(0.114, abs=1e-3)


@pytest.fixture(scope="module")
def both(gear):
    model, _ = paper_formulation_exact_frame()
    return gear, model, scan.observables(model)


def test_paper_formulation_with_the_exact_frame_has_the_exact_geometry(both):
    gear, _, o = both
    assert o["structural_angle"] == pytest.approx(structural_angle(gear), abs=1e-6)


def test_paper_formulation_with_the_exact_frame_has_the_exact_lock_and_cusp(both):
    gear, _, o = both
    p = gear.parameter_vector()
    th_s = structural_angle(gear)
    lock = initial_equilibrium(gear, p, th_s)
    assert o["theta_ov0"] == pytest.approx(gear.overcentre_angle(lock[0]), abs=1e-5)
    cu = critical_unlock(gear, p, theta_s=th_s)
    assert o["critical_unlock_force"] == pytest.approx(cu.critical_unlock_force, rel=1e-5)
    assert o["critical_unlock_angle"] == pytest.approx(cu.critical_unlock_angle, abs=1e-4)
