"""The paper's analyses on the exact model, checked against independent numbers: the paper's
regions, a brute-force fold count, the linear fit's prediction, the divergence at the edge."""
import math

import pytest

from mlg_pin import Gear, bundled_urdf
from mlg_pin.analysis.branches import structural_angle, trace_moment_branch
from mlg_pin import paper
from mlg_pin.analysis.branches import lock as initial_equilibrium
from mlg_pin.analysis.cycle import retraction_cycle
from mlg_pin.model.description import parse_description
from mlg_pin.analysis.spring_study import hold_force_curve
from mlg_pin.analysis.unlock import critical_unlock, locked_region_edges, unlock_case

DEG = math.pi / 180
PAPER_REGIONS = {6000.0: "above_unlocked", 5000.0: "above_unlocked", 3500.0: "above_incomplete",
                 2500.0: "locked", 1500.0: "below_incomplete", 0.0: "below_unlocked"}


@pytest.fixture(scope="module")
def setup(gear):
    p = gear.parameter_vector(F_u=0.0, M_act=0.0)
    theta_s = structural_angle(gear)
    lock = initial_equilibrium(gear, p, theta_s)
    return gear, p, theta_s, lock


@pytest.mark.parametrize("F_u", paper.CASE_FORCES)
def test_each_unlock_force_case_falls_in_the_papers_region(setup, F_u):
    gear, p, theta_s, lock = setup
    case = unlock_case(gear, F_u, p, theta_s, lock=lock)
    assert case.region == PAPER_REGIONS[F_u]
    above_folds = [f for f in case.folds if f.piece == "above"]
    if case.region == "above_incomplete":
        assert len(above_folds) == 2 and len(case.snaps) == 1
    if case.region == "above_unlocked":
        assert not above_folds


def _above_fold_count(gear, p, F_u, theta_s):
    # small steps: near the cusp the two folds are close together and one long step would
    # carry the branch over both without a sign change of dM_act/ds
    br = trace_moment_branch(gear, gear.parameter_vector(base=p, F_u=F_u), 45 * DEG, theta_s, 65 * DEG,
                             ds_max=0.01, max_steps=3000, moment_bounds=(-2e4, 2e4))
    return len(br.points("LP"))


def test_direct_cusp_equals_where_the_two_folds_merge_in_a_one_parameter_scan(setup):
    gear, p, theta_s, _ = setup
    cusp = critical_unlock(gear, p, theta_s=theta_s)
    # independent of the cusp's defining system: count the folds of traced branches and bisect
    edge = locked_region_edges(gear, p, theta_s)["above"]
    lo, hi = edge + 100.0, edge + 3000.0       # between the locked edge and well past the cusp
    assert _above_fold_count(gear, p, lo, theta_s) == 2 and _above_fold_count(gear, p, hi, theta_s) == 0
    while hi - lo > 2.0:
        mid = 0.5 * (lo + hi)
        if _above_fold_count(gear, p, mid, theta_s) == 2:
            lo = mid
        else:
            hi = mid
    assert cusp.critical_unlock_force == pytest.approx(0.5 * (lo + hi), rel=5e-3)
    assert cusp.critical_unlock_angle > theta_s


def test_cusp_sensitivity_matches_resolved_cusps(setup):
    gear, p, theta_s, _ = setup
    c0 = critical_unlock(gear, p, theta_s=theta_s)
    for name, h in (("k", 20.0), ("s_l", 1e-4)):
        up = critical_unlock(gear, gear.parameter_vector(base=p, **{name: p[gear.param_index(name)] + h}),
                             guess=(c0.x, gear.parameter_vector(base=c0.p, **{name: p[gear.param_index(name)] + h})))
        dn = critical_unlock(gear, gear.parameter_vector(base=p, **{name: p[gear.param_index(name)] - h}),
                             guess=(c0.x, gear.parameter_vector(base=c0.p, **{name: p[gear.param_index(name)] - h})))
        fd = (up.critical_unlock_force - dn.critical_unlock_force) / (2 * h)
        assert c0.sensitivity[name] == pytest.approx(fd, rel=1e-4)


def test_fold_moment_rises_to_a_finite_limit_at_the_locked_region_edge(setup):
    """Approaching the edge F_e of the locked region from above, FP_u^1 moves onto the straight
    side-stay (theta_s) and its moment rises.  In this smooth model it tends to the finite limit
    M(theta_s) = G'(theta_s) / theta1''(theta_s) at F_e (the paper reports infinity), with
    M_lim - M_fold ~ sqrt(F_u - F_e): the normal form of a fold next to a removable 0/0."""
    gear, p, theta_s, _ = setup
    edge = locked_region_edges(gear, p, theta_s)["above"]
    iM = gear.param_index("M_act")
    pe = gear.parameter_vector(base=p, F_u=edge)
    u = 1e-4
    M_lim = 0.5 * sum(gear.static_state(theta_s + s * u, pe)[1][iM] for s in (1, -1))
    gaps, angles = [], []
    for dF in (3.0, 0.3, 0.03):
        br = trace_moment_branch(gear, gear.parameter_vector(base=p, F_u=edge + dF), 25 * DEG, theta_s, 65 * DEG,
                                 moment_bounds=(-1e6, 1e6), ds_max=0.02, max_steps=3000)
        lps = sorted(br.points("LP"), key=lambda s: s.observables["theta_ov"])
        angles.append(lps[0].observables["theta_ov"] - theta_s)
        gaps.append(M_lim - lps[0].p["M_act"])
    assert all(g > 0 for g in gaps)
    assert angles == sorted(angles, reverse=True) and 0 < angles[-1] < 0.5 * DEG
    for a, b in zip(gaps, gaps[1:]):
        assert a / b == pytest.approx(math.sqrt(10), rel=0.15)


def test_raising_k_in_the_urdf_raises_the_hold_force_as_the_linear_fit_predicts(setup):
    gear, p, _, _ = setup
    curve = hold_force_curve(gear, "k", p)
    slope, intercept, r2 = curve.linear_fit
    assert r2 > 0.999 and slope > 0
    xml = open(bundled_urdf()).read()
    k0 = p[gear.param_index("k")]
    new_k = 7300.0
    edited = Gear(parse_description(xml.replace(f'name="k" value="{k0:g}"', f'name="k" value="{new_k:g}"')))
    _, pe = edited.static_state(0.0, edited.parameter_vector(M_act=0.0), free="F_u")
    assert pe[edited.param_index("F_u")] == pytest.approx(slope * new_k + intercept, rel=1e-6)


def test_hold_force_falls_with_free_length(setup):
    gear, p, _, _ = setup
    curve = hold_force_curve(gear, "l_u", p)
    assert curve.linear_fit[2] > 0.999 and curve.linear_fit[0] < 0


def test_retraction_cycle_snaps_at_the_extension_fold_onto_the_stops(setup):
    gear, p, theta_s, lock = setup
    cyc = retraction_cycle(gear, 6000.0, p)
    pos = cyc.positions
    assert pos["D1"].theta_ov == pytest.approx(gear.overcentre_angle(lock[0]))
    assert pos["U1"].theta_ov > theta_s and pos["U1"].unlock_force == 6000.0
    assert pos["U4"].theta1 == pytest.approx(p[gear.param_index("theta1_retracted")], abs=1e-9)
    # the snap starts at a fold of the F_u = 0 above branch: zero stiffness there
    fu = cyc.fold_up
    assert abs(gear.reduced_stiffness(fu.x, gear.parameter_vector(base=p, M_act=fu.retraction_moment))) < 1e-3
    assert cyc.stop.theta_ov == pytest.approx(p[gear.param_index("stop_angle")])
    assert cyc.stop.stop_reaction > 0
    # the moment only increases on the way up: U1 < U2 < U3 < U4
    M = [pos[k].retraction_moment for k in ("U1", "U2", "U3", "U4")]
    assert M == sorted(M)
