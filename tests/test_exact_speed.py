"""The batched evaluation of the exact model (issue 10, part 6) against independent numbers.

``Gear`` evaluates all its points from one Pinocchio pass, with the second derivatives in closed
form.  Checked here against (1) the per-point implementation it replaced
(``test_exact_speed_reference.Gear``, built on Pinocchio's getFrameJacobian,
getFrameKinematicHessian and getJointKinematicHessian), (2) Pinocchio's own point Jacobians and
kinematic Hessians, and (3) central differences of the residual; on both bundled mechanisms, at
random states (loops open or closed, arbitrary closure forces) and at the states of the gear
tests.

"Same numbers" is relative to the size of each quantity: a column of dF/dx or dF/dp is compared
to its largest entry over all the sampled states, a row of F to the largest size of the terms it
sums, because single entries that are zero in exact arithmetic, or small through cancellation at
one state (F at an equilibrium, a spring force k (l - l0) near l = l0), carry only the rounding
noise of the terms they came from.
"""
import copy
import math
import os
import pickle

import numpy as np
import pinocchio as pin
import pytest
from test_exact_speed_reference import Gear as ReferenceGear

from mlg_pin import AssemblyError, Gear, bundled_urdf
from mlg_pin.model.description import load_description, parse_description
from mlg_pin.model.points import kinematic_hessian

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
DEG = math.pi / 180
PLANAR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "urdf", "planar_overcentre.urdf")
SAME = 1e-12           # relative, see the module docstring


@pytest.fixture(scope="module", params=[bundled_urdf(), PLANAR], ids=["mlg", "planar_overcentre"])
def gears(request):
    return Gear.load(request.param), ReferenceGear(load_description(request.param))


def _random_states(gear, n, seed):
    """(x, p): half with the loops closed at a random theta_ov, half at random angles; closure
    forces of the size of the weight; every parameter scattered around its default, the unlock
    force (default 0) up to 6 kN."""
    rng = np.random.default_rng(seed)
    weight = gear.state_scale()[gear.nq:].max() if gear.nc else 1.0
    out = []
    for i in range(n):
        if i % 2:
            q = rng.uniform(-1.2, 1.2, gear.nq)
        else:
            q = gear.assemble(theta_ov=rng.uniform(-60, 60) * DEG)
        lam = rng.normal(0.0, weight, gear.nc)
        p = gear.defaults * rng.uniform(0.5, 1.5, gear.defaults.size) + rng.normal(0.0, 0.02, gear.defaults.size)
        p[gear.roles.unlock_force.index] = rng.uniform(500.0, 6000.0)
        # geometric parameters change the mechanism itself (tests/test_geometry_parameters.py): the
        # evaluation compared here is the file's
        geo = _geometric(gear)
        p[geo] = gear.defaults[geo]
        out.append((np.concatenate([q, lam]), p))
    return out


def _geometric(gear) -> list[int]:
    return [gear.param_index(n) for n in gear.geometric_parameters]


def _force_columns(gear, Jp):
    """dF/dp without the geometric parameters' columns (NaN unless asked for: ``differentiating``)."""
    keep = [i for i in range(Jp.shape[-1]) if i not in _geometric(gear)]
    return Jp[..., keep]


def _worst(new, old):
    """max |new - old| / (largest |old| of the same column over all samples), arrays (samples, rows, cols)."""
    scale = np.abs(old).max(axis=(0, 1), keepdims=True)
    scale[scale == 0] = 1.0
    return float((np.abs(new - old) / scale).max())


def _compare(gear, ref, states):
    got = [gear.residual_and_jacobian(x, p) for x, p in states]
    want = [ref.residual_and_jacobian(x, p) for x, p in states]
    F1, F0 = (np.array([r[0] for r in rs]) for rs in (got, want))
    # a row of F against the size of the terms it sums, |dF/dx| |x| + |dF/dp| |p| (at an
    # equilibrium F itself is rounding noise), largest over the states
    terms = np.array([np.abs(Jx) @ np.abs(x) + np.abs(Jp) @ np.abs(p) for (x, p), (_, Jx, Jp) in zip(states, want)])
    worst = dict(
        F=float((np.abs(F1 - F0) / np.maximum(np.abs(F0), terms).max(axis=0)).max()),
        Jx=_worst(np.array([r[1] for r in got]), np.array([r[1] for r in want])),
        Jp=_worst(_force_columns(gear, np.array([r[2] for r in got])),
                  _force_columns(gear, np.array([r[2] for r in want]))))
    # the residual alone is the residual of the full evaluation, to the bit
    assert all(np.array_equal(gear.residual(x, p), r[0]) for (x, p), r in zip(states, got))
    return worst


def test_same_numbers_as_the_per_point_implementation_at_random_states(gears):
    gear, ref = gears
    worst = _compare(gear, ref, _random_states(gear, 200, seed=11))
    assert max(worst.values()) < SAME, worst


def test_same_numbers_at_the_states_of_the_gear_tests(gear):
    ref = ReferenceGear(load_description(bundled_urdf()))
    rng = np.random.default_rng(1)                 # as tests/test_gear_model.py's _states_on_branch
    states = []
    for _ in range(20):
        th = rng.choice([-1, 1]) * rng.uniform(22, 65) * DEG
        p = gear.parameter_vector(F_u=rng.uniform(0, 6000), k=rng.uniform(2000, 8000),
                                  l_u=rng.uniform(0.2, 0.5), s_l=rng.uniform(0.05, 0.3))
        states.append(gear.static_state(th, p, free="M_act"))
    states.append(gear.static_state(30 * DEG, gear.parameter_vector(F_u=3500.0)))    # the benchmark's
    worst = _compare(gear, ref, states)
    assert max(worst.values()) < SAME, worst


def test_assembly_and_static_states_are_the_per_point_implementations(gears):
    gear, ref = gears
    rng = np.random.default_rng(4)
    for i in range(20):
        th = rng.uniform(-60, 60) * DEG
        seed = None if i % 2 else gear.assemble(theta_ov=th + rng.normal(0, 3 * DEG))
        assert np.abs(gear.assemble(theta_ov=th, seed=seed) - ref.assemble(theta_ov=th, seed=seed)).max() < 1e-12
        mode = ("above", "below")[i % 2]
        t1 = rng.uniform(2, 50) * DEG
        try:
            want = ref.assemble(theta1=t1, mode=mode)
        except AssemblyError:
            with pytest.raises(AssemblyError):
                gear.assemble(theta1=t1, mode=mode)
            continue
        assert np.abs(gear.assemble(theta1=t1, mode=mode) - want).max() < 1e-12
    x0, p0 = ref.static_state(30 * DEG, ref.defaults)
    x1, p1 = gear.static_state(30 * DEG, gear.defaults)
    assert np.abs(x1 - x0).max() <= 1e-10 * np.abs(x0).max() and np.abs(p1 - p0).max() <= 1e-10 * np.abs(p0).max()


def test_closure_equations_and_their_info_are_the_per_point_implementations(gears):
    gear, ref = gears
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = rng.uniform(-1.2, 1.2, gear.nq)
        c1, J1, info1 = gear.closure_equations(q)
        c0, J0, info0 = ref.closure_equations(q)
        assert np.abs(c1 - c0).max() < 1e-14 and np.abs(J1 - J0).max() < 1e-14
        assert np.abs(gear.closure_error(q) - c0).max() < 1e-14
        for a, b in zip(info1, info0):
            assert a[0].name == b[0].name
            for u, v in zip(a[1:], b[1:]):
                assert (u is None) == (v is None)
                if u is not None:
                    assert np.abs(u - v).max() < 1e-14


def _point_placements(gear, p):
    """Every evaluation point as (joint, placement w.r.t. the joint) for Pinocchio's frame
    calls; the virtual ones (a closure end moved by the basis joint) are placed at the kinematics
    current in gear.data, on the basis joint."""
    vals = dict(zip(gear.param_names, p))
    pts = []
    for cl in gear.closures:
        pts += [(cl.end1.joint, cl.end1.body), (cl.end2.joint, cl.end2.body)]
    for cl in gear.closures:
        if cl.basis is not None:
            for end in (cl.end2, cl.end1):
                world = gear.position(end)
                pts.append((cl.basis_joint, pin.SE3(np.eye(3), gear.data.oMi[cl.basis_joint].actInv(world))))
    for tp in gear._springs + gear._actuators:
        for att, end in zip(tp.elem.ends, tp.ends):
            pts.append((end.joint, end.body * pin.SE3(np.eye(3), att.local_point(vals))))
    return pts


def test_batched_points_are_pinocchios_frame_jacobians_and_hessians(gears):
    """Positions and Jacobians of every point against getFrameJacobian, and the closed-form
    second derivatives d/dq_j (dp/dq_i) = w_min(i,j) x dp/dq_max(i,j) against
    getFrameKinematicHessian."""
    gear, _ = gears
    m, d = gear.model, gear.data
    rng = np.random.default_rng(3)
    for x, p in _random_states(gear, 6, seed=5):
        q = x[: gear.nq]
        pin.computeJointJacobians(m, d, q)
        pin.computeJointKinematicHessians(m, d)
        pext = gear._pext
        pext[: len(p)] = p
        Y = gear._M_points @ gear._placements()
        P1 = (Y[gear._y_points] + pext[gear._pt_src4] * Y[gear._y_dirs]).reshape(-1, 4)
        Jp = gear._points_jacobian(P1)
        W = d.J[3:]
        pts = _point_placements(gear, p)
        assert len(pts) == len(P1)
        for k, (j, M) in enumerate(pts):
            S = gear._pt_support_rows[3 * k]          # 1 where q_i moves the point
            assert np.abs(P1[k, :3] - (d.oMi[j] * M).translation).max() < 1e-14
            assert P1[k, 3] == 1.0
            assert np.abs(Jp[k] - pin.getFrameJacobian(m, d, j, M, LWA)[:3]).max() < 1e-14
            H = kinematic_hessian(pin.getFrameKinematicHessian(m, d, j, M, LWA))[:3]
            closed = np.zeros_like(H)
            for a in range(gear.nq):
                for b in range(gear.nq):
                    lo, hi = min(a, b), max(a, b)
                    closed[:, a, b] = np.cross(W[:, lo], Jp[k][:, hi]) * S[a] * S[b]
            assert np.abs(closed - H).max() < 1e-13, k
            # and the contraction the evaluation uses: f.(w_a x dp/dq_b) = -w_a.(f x dp/dq_b)
            f = rng.normal(size=3)
            Y_ab = (W * S).T @ np.cross(f, Jp[k].T).T
            K = -(np.triu(Y_ab) + np.triu(Y_ab, 1).T)
            assert np.abs(K - np.einsum("a,aik->ik", f, H)).max() < 1e-13, k


def test_jacobian_matches_central_differences_away_from_equilibrium(gears):
    """At open loops and arbitrary closure forces every term of dF/dx counts (the planar
    closures' turning basis with its gap d != 0 included)."""
    gear, _ = gears
    worst_x = worst_p = 0.0
    every = gear.differentiating(gear.geometric_parameters)      # the geometric columns too
    for x, p in _random_states(gear, 12, seed=21):
        _, Jx, Jp = every.residual_and_jacobian(x, p)
        hx = 1e-6 * gear.state_scale()
        Jfd = np.column_stack([(gear.residual(x + h * e, p) - gear.residual(x - h * e, p)) / (2 * h)
                               for h, e in zip(hx, np.eye(x.size))])
        # steps of at least 1e-5 (m, N, N*m, rad): F is of the size of the weight here, so a
        # step of 1e-8 on a moment near 0 would leave only its rounding noise
        hp = 1e-5 * np.maximum(np.abs(p), 1.0)
        Jpfd = np.column_stack([(gear.residual(x, p + h * e) - gear.residual(x, p - h * e)) / (2 * h)
                                for h, e in zip(hp, np.eye(p.size))])
        cx = np.abs(Jx).max(axis=0)
        worst_x = max(worst_x, np.max(np.abs(Jx - Jfd).max(axis=0) / np.where(cx > 0, cx, 1.0)))
        nz = np.abs(Jp).max(axis=0) > 0
        worst_p = max(worst_p, np.max(np.abs(Jp - Jpfd).max(axis=0)[nz] / np.abs(Jp).max(axis=0)[nz]))
        assert np.all(np.abs(Jpfd[:, ~nz]) < 1e-6)
    assert worst_x < 1e-6 and worst_p < 1e-6, (worst_x, worst_p)


def test_copied_placements_and_a_new_data_give_the_same_numbers(gears):
    """The fallback without the view over data.oMi, and a Gear given a new Data, evaluate the same."""
    gear, _ = gears
    x, p = _random_states(gear, 2, seed=9)[1]
    want = gear.residual_and_jacobian(x, p)
    fresh = Gear(gear.description)
    fresh._X_view = None                        # as if Pinocchio laid data.oMi out otherwise
    for a, b in zip(fresh.residual_and_jacobian(x, p), want):
        assert np.array_equal(a, b, equal_nan=True)      # NaN: geometric columns not asked for
    fresh.data = fresh.model.createData()
    for a, b in zip(fresh.residual_and_jacobian(x, p), want):
        assert np.array_equal(a, b, equal_nan=True)
    assert fresh._views_of is fresh.data
    # copies bind their views to their own Data: no stale placements after the original moves on
    x2 = x.copy()
    x2[0] += 0.1
    for other in (copy.copy(gear), copy.deepcopy(gear), pickle.loads(pickle.dumps(gear))):
        for a, b in zip(other.residual_and_jacobian(x, p), want):
            assert np.array_equal(a, b, equal_nan=True)
        gear.residual(x, p)
        assert np.array_equal(other.residual(x2, p), Gear(gear.description).residual(x2, p))


def test_coinciding_element_ends_and_non_finite_states_fail_as_before():
    with open(PLANAR) as f:
        xml = f.read()
    a = '<mlg:end link="brace_a" from="brace_a_lug_mount" toward="brace_pivot" distance="0.04"/>'
    b = '<mlg:end link="brace_b" from="brace_b_lug_mount" toward="brace_pin" distance="0.04"/>'
    assert a in xml and b in xml
    desc = parse_description(xml.replace(b, a), PLANAR)
    gear, ref = Gear(desc), ReferenceGear(desc)
    x = np.zeros(gear.nx)
    for g in (gear, ref):
        with pytest.raises(AssemblyError, match="the two ends of 'knee_release' coincide"):
            g.residual(x, g.defaults)
    gear = Gear.load(PLANAR)
    x = np.full(gear.nx, np.nan)
    with pytest.raises(AssemblyError, match="not finite"):
        gear.residual(x, gear.defaults)
