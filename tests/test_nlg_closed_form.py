"""The nose gear (urdf/nlg.urdf.xacro) against a closed form that owes nothing to mlg-pin.

The gear is planar, so its kinematics is a chain of triangles, written here from the file's
xacro args alone (read from the XML, the derived points computed here again): for an over-centre
angle theta_ov of the lock links, |PH| by the cosine law in the lock links' triangle P-E-H; the
drag stay's knee angle psi from |PH| (P and H on the two arms: the cosine law in K-P-H); |DC| from
psi (the stay's triangle D-K-C); theta1 from |DC| (the triangle O-D-C, on the half of the stroke
asked: C passes the line O-D at mid-stroke); then every point.  The statics is virtual work on
the closed-form potential V(theta_ov) = gravity * n + spring - F_u * (actuator length) - M_act *
theta1: the stop reaction is dV/dtheta_ov on the stop, the equilibrium retraction moment
M_act(theta_ov; F_u) = (dV0/dtheta_ov - F_u dL_act/dtheta_ov) / (dtheta1/dtheta_ov), its folds
dM/dtheta = 0 and the cusp d2M/dtheta2 = 0 too.  The derivatives are exact (truncated Taylor
series pushed through the same formulas: implicit differentiation, not finite differences), so
the model must agree to 1e-8 relative.

Helpers meant for the other engineers' checks at merge: ``stop_reaction``, ``holding_margin``
(the load factor n at which the stop reaction at a lock reaches zero) and ``cusp`` (the critical
unlock force and angle of either lock, by a brute-force scan).
"""
import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from mlg_pin import Gear, bundled_file
from mlg_pin.analysis import locks
from mlg_pin.analysis.cusp import critical_unlock
from mlg_pin.model import statics

XACRO = bundled_file("nlg.urdf.xacro")
XACRO_NS = "{http://www.ros.org/wiki/xacro}"
#: the args written in degrees in the file (every other one is SI)
DEGREE_ARGS = ("stroke", "stop_angle", "theta1_down", "theta1_up")
ORDER = 3          # the highest derivative carried: the cusp needs d3V/dtheta3
REL = 1e-8


# ----------------------------------------------------------------------------- exact derivatives
class Jet:
    """A truncated Taylor series c0 + c1 t + c2 t^2 + c3 t^3 in the increment t of theta_ov:
    arithmetic on it carries the exact derivatives through every formula below."""
    __slots__ = ("c",)

    def __init__(self, c):
        self.c = list(c) + [0.0] * (ORDER + 1 - len(c))

    def __add__(self, o):
        o = _jet(o)
        return Jet([a + b for a, b in zip(self.c, o.c)])

    __radd__ = __add__

    def __neg__(self):
        return Jet([-a for a in self.c])

    def __sub__(self, o):
        return self + (-_jet(o))

    def __rsub__(self, o):
        return _jet(o) - self

    def __mul__(self, o):
        o = _jet(o)
        return Jet([sum(self.c[i] * o.c[k - i] for i in range(k + 1)) for k in range(ORDER + 1)])

    __rmul__ = __mul__

    def __truediv__(self, o):
        o = _jet(o)
        q = []
        for k in range(ORDER + 1):
            q.append((self.c[k] - sum(q[i] * o.c[k - i] for i in range(k))) / o.c[0])
        return Jet(q)

    def __rtruediv__(self, o):
        return _jet(o) / self

    @property
    def value(self):
        return self.c[0]

    def derivative(self, k):
        return self.c[k] * math.factorial(k)


def _jet(x):
    return x if isinstance(x, Jet) else Jet([float(x)])


def _compose(u, f):
    """f(u) for a jet u, from f = [f, f', f'', f'''] at u's value (Taylor's formula)."""
    d = u - u.value
    out, power = Jet([f[0]]), Jet([1.0])
    for k in range(1, ORDER + 1):
        power = power * d
        out = out + power * (f[k] / math.factorial(k))
    return out


def sqrt(u):
    u = _jet(u)
    s = math.sqrt(u.value)
    return _compose(u, [s, 0.5 / s, -0.25 / s ** 3, 0.375 / s ** 5])


def sin(u):
    u = _jet(u)
    s, c = math.sin(u.value), math.cos(u.value)
    return _compose(u, [s, c, -s, -c])


def cos(u):
    u = _jet(u)
    s, c = math.sin(u.value), math.cos(u.value)
    return _compose(u, [c, -s, -c, s])


def acos(u):
    u = _jet(u)
    x = u.value
    w = 1.0 - x * x
    return _compose(u, [math.acos(x), -w ** -0.5, -x * w ** -1.5, -(1 + 2 * x * x) * w ** -2.5])


def atan(u):
    u = _jet(u)
    t = u.value
    w = 1.0 + t * t
    return _compose(u, [math.atan(t), 1 / w, -2 * t / w ** 2, (6 * t * t - 2) / w ** 3])


def atan2(y, x):
    """2 atan(y / (r + x)): smooth everywhere but on the negative x axis."""
    return 2 * atan(_jet(y) / (sqrt(x * x + y * y) + x))


# ----------------------------------------------------------------------------- planar vectors [x, z]
def turn(v, a):
    """v turned by a about +Y (Z towards X), as the file's hinges turn."""
    c, s = cos(a), sin(a)
    return (v[0] * c + v[1] * s, -v[0] * s + v[1] * c)


def plus(*vs):
    return (sum(v[0] for v in vs), sum(v[1] for v in vs))


def minus(a, b):
    return (a[0] - b[0], a[1] - b[1])


def times(k, v):
    return (k * v[0], k * v[1])


def length(v):
    return sqrt(v[0] * v[0] + v[1] * v[1])


def value(v):
    return np.array([_jet(c).value for c in v])


# ----------------------------------------------------------------------------- the gear from its args
def read_args(path=XACRO) -> dict:
    """The xacro args' defaults, SI (degrees to radians), from the file's XML."""
    out = {}
    for e in ET.parse(path).getroot().iter(XACRO_NS + "arg"):
        v = float(e.get("default"))
        out[e.get("name")] = math.radians(v) if e.get("name") in DEGREE_ARGS else v
    return out


def hard_points(a: dict) -> dict:
    """The derived points at theta1 = 0: D on the bisector of C's two end positions, lb so that
    the stay is straight there."""
    O, C0 = (a["O_x"], a["O_z"]), (a["C_x"], a["C_z"])
    rC = math.hypot(C0[0] - O[0], C0[1] - O[1])
    d = value(turn(times(a["d_OD"] / rC, minus(C0, O)), a["stroke"] / 2))
    D = (O[0] + d[0], O[1] + d[1])
    return {"O": O, "C0": C0, "rC": rC, "D": D, "lb": math.hypot(C0[0] - D[0], C0[1] - D[1]) - a["la"]}


def pose(a: dict, theta_ov, half: str) -> dict:
    """Every point (and theta1, psi) at the over-centre angle theta_ov (a float or a Jet) on the
    half of the stroke "down" (theta1 below mid-stroke) or "up"."""
    h = hard_points(a)
    la, lb, l4, l5 = a["la"], h["lb"], a["l4"], a["l5"]
    th = _jet(theta_ov)
    # lock links P-E-H: theta_ov is the turn from H->E to E->P about the lock knee's axis, -Y
    lPH2 = l4 * l4 + l5 * l5 + 2 * l4 * l5 * cos(th)
    # the knee K-P-H: P = K - P_along u1 + P_offset n1 (upper arm), H = K + H_along u2 +
    # H_offset n2 (lower arm), n = u turned +90 deg, u2 = u1 turned by psi
    w1, w2 = (a["P_along"], -a["P_offset"]), (a["H_along"], a["H_offset"])
    r1, r2 = math.hypot(*w1), math.hypot(*w2)
    # |PH|^2 = r1^2 + r2^2 + 2 r1 r2 cos(psi + ang(w2) - ang(w1)): psi on the branch that holds
    # psi = 0 (the straight stay) with |PH| below its largest
    gap = math.atan2(w1[1], w1[0]) - math.atan2(w2[1], w2[0])
    psi = gap - acos((lPH2 - r1 * r1 - r2 * r2) / (2 * r1 * r2))
    # the stay D-K-C and the triangle O-D-C
    lDC = sqrt(la * la + lb * lb + 2 * la * lb * cos(psi))
    d, rC = a["d_OD"], h["rC"]
    phi = acos((d * d + rC * rC - lDC * lDC) / (2 * d * rC))
    theta1 = a["stroke"] / 2 + (phi if half == "up" else -phi)
    O, D = h["O"], h["D"]
    C = plus(O, turn(minus(h["C0"], O), theta1))
    e = times(1 / lDC, minus(C, D))
    u1 = turn(e, -atan2(lb * sin(psi), la + lb * cos(psi)))
    K = plus(D, times(la, u1))
    u2 = turn(u1, psi)
    n1, n2 = turn(u1, math.pi / 2), turn(u2, math.pi / 2)
    P = plus(K, times(-a["P_along"], u1), times(a["P_offset"], n1))
    H = plus(K, times(a["H_along"], u2), times(a["H_offset"], n2))
    # E: H + l5 along H->P turned back by the lock links' angle at H (their triangle)
    eHP = times(1 / sqrt(lPH2), minus(P, H))
    at_H = atan2(l4 * sin(-th), l5 + l4 * cos(-th))
    E = plus(H, times(l5, turn(eHP, -at_H)))
    S = plus(O, turn((0.0, a["l_cg"]), theta1))          # the strut's CG, on its axis
    return {"theta1": theta1, "psi": psi, "O": O, "D": D, "C": C, "K": K, "P": P, "H": H, "E": E,
            "S": S, "u1": u1}


def potential(a: dict, pts: dict, n=None, F_u=None, M_act=None):
    """V = -n g sum(m z_CG) (Z down) + k/2 (L_spring - l_u)^2 - F_u L_actuator - M_act theta1."""
    n = a["n"] if n is None else n
    F_u = a["F_u"] if F_u is None else F_u
    M_act = a["M_act"] if M_act is None else M_act
    D, K, C, P, E, H, u1 = (pts[k] for k in ("D", "K", "C", "P", "E", "H", "u1"))
    mid = lambda p, q: times(0.5, plus(p, q))     # noqa: E731 - each link's CG: its middle
    V = 0.0
    for m, r in ((a["m1"], pts["S"]), (a["m2"], mid(D, K)), (a["m3"], mid(K, C)), (a["m4"], mid(P, E)),
                 (a["m5"], mid(E, H))):
        V = V - n * m * a["g"] * r[1]
    ePE = times(1 / a["l4"], minus(E, P))
    # spring: upper arm from its CG towards D by s_u; lower lock link from P towards E by s_l
    spring = length(minus(plus(P, times(a["s_l"], ePE)), plus(mid(D, K), times(-a["s_u"], u1))))
    V = V + 0.5 * a["k"] * (spring - a["l_u"]) * (spring - a["l_u"])
    # unlock actuator (push): upper arm from its CG towards K by u_u; lower link from E towards P by u_l
    actuator = length(minus(plus(E, times(-a["u_l"], ePE)), plus(mid(D, K), times(a["u_u"], u1))))
    return V - F_u * actuator - M_act * pts["theta1"]


def _var(theta_ov):
    return Jet([theta_ov, 1.0])


def stop_reaction(a: dict, half: str, **loads) -> float:
    """The stop's reaction moment (N*m) at the lock of ``half``: dV/dtheta_ov on the stop."""
    return potential(a, pose(a, _var(a["stop_angle"]), half), **loads).derivative(1)


def holding_margin(a: dict, half: str = "up", F_u: float = 0.0) -> float:
    """The load factor n at which the stop reaction of the lock of ``half`` reaches zero (V is
    linear in n): the largest n the lock holds, if gravity pulls it off its stop."""
    r0, r1 = stop_reaction(a, half, n=0.0, F_u=F_u), stop_reaction(a, half, n=1.0, F_u=F_u)
    return -r0 / (r1 - r0)


def retraction_moment(a: dict, theta_ov: float, half: str, F_u: float) -> Jet:
    """M_act(theta_ov; F_u) at equilibrium (dV/dtheta_ov = 0), with its derivatives."""
    pts = pose(a, _var(theta_ov), half)
    dV = potential(a, pts, F_u=F_u, M_act=0.0)
    dV = Jet([dV.c[k + 1] * (k + 1) for k in range(ORDER)])          # d/dtheta of the series
    dtheta1 = Jet([pts["theta1"].c[k + 1] * (k + 1) for k in range(ORDER)])
    return dV / dtheta1


def _fold_force(a, theta_ov, half):
    """The fold locus F_u(theta) = -a'/b' (M = a + F_u b, dM/dtheta = 0) and its slope's sign
    function a'' b' - a' b'' (zero at the cusp: d2M/dtheta2 = 0 too)."""
    m0, m1 = retraction_moment(a, theta_ov, half, 0.0), retraction_moment(a, theta_ov, half, 1.0)
    a1, a2 = m0.derivative(1), m0.derivative(2)
    b1, b2 = m1.derivative(1) - a1, m1.derivative(2) - a2
    return -a1 / b1, a2 * b1 - a1 * b2


def cusp(a: dict, half: str = "down", lo: float = None, hi: float = None, steps: int = 500):
    """The critical unlock force and angle (F_uc N, theta_ov rad) of the lock of ``half``:
    scan the fold locus on a fine theta_ov grid above the straight stay, take its largest value,
    and bisect its slope's zero there."""
    lo = math.radians(25.0) if lo is None else lo
    hi = math.radians(120.0) if hi is None else hi
    grid = np.linspace(lo, hi, steps)
    forces = [_fold_force(a, t, half)[0] for t in grid]
    i = int(np.nanargmax(forces))
    assert 0 < i < steps - 1, "the fold locus' largest value is at the end of the scan"
    left, right = grid[i - 1], grid[i + 1]
    g_left = _fold_force(a, left, half)[1]
    for _ in range(200):
        mid = 0.5 * (left + right)
        g = _fold_force(a, mid, half)[1]
        if (g > 0) == (g_left > 0):
            left, g_left = mid, g
        else:
            right = mid
        if right - left < 1e-15:
            break
    theta = 0.5 * (left + right)
    return _fold_force(a, theta, half)[0], theta


# ----------------------------------------------------------------------------- the model's side
ARGS = read_args()


@pytest.fixture(scope="module")
def gear():
    return Gear.load(XACRO)


def _points(gear, q):
    """The model's hard points (world [x, z]) at q: Pinocchio's joint frames and loop ends."""
    pin.forwardKinematics(gear.model, gear.data, q)
    at = lambda j: gear.data.oMi[gear.joint_id(j)].translation[[0, 2]]      # noqa: E731
    loops = {cl.name: cl for cl in gear.closures}
    return {"D": at("drag_stay_pivot"), "K": at("drag_stay_knee"), "P": at("lock_joint"), "E": at("lock_knee"),
            "C": gear.position(loops["C"].end2)[[0, 2]], "H": gear.position(loops["H"].end2)[[0, 2]]}


def _up_seed(gear):
    """The stowed gear's lock-link side: the model assembled near theta1_up."""
    return gear.assemble(theta1=ARGS["theta1_up"], mode="below")


def _close(x, y, scale, rel=REL):
    assert abs(x - y) <= rel * scale, (x, y, abs(x - y) / scale)


def test_args_are_read_from_the_file_and_the_design_is_what_the_file_says():
    # the design promises of the file's header, in closed form
    h = hard_points(ARGS)
    assert math.isclose(ARGS["stroke"], math.radians(100.0)) and ARGS["l_axle"] == 1.6 and ARGS["m1"] == 150.0
    lDC = lambda th1: float(np.hypot(*(value(turn(h["C0"], th1)) - np.array(h["D"]))))   # noqa: E731
    ends, mid = lDC(0.0), lDC(ARGS["stroke"] / 2)
    assert abs(lDC(ARGS["stroke"]) - ends) < 1e-12 and mid < ends - 0.3       # longest at both ends
    assert abs(ends - ARGS["la"] - h["lb"]) < 1e-15                            # the stay straight there
    for half in ("down", "up"):
        assert stop_reaction(ARGS, half) > 0.0                                 # both locks hold
    assert 1.5 < holding_margin(ARGS, "up") < 4.0                              # the up-lock's margin
    assert holding_margin(ARGS, "down") < 0.0                                  # gravity presses the down-lock
    # unlocks_toward: a retraction moment unloads the down-lock's stop, an extension moment the up-lock's
    for half, unloading in (("down", 100.0), ("up", -100.0)):
        assert stop_reaction(ARGS, half, M_act=unloading) < stop_reaction(ARGS, half) < stop_reaction(
            ARGS, half, M_act=-unloading)


def test_configurations_along_the_whole_stroke(gear):
    scale = ARGS["d_OD"]
    for half, seed in (("down", np.zeros(gear.nq)), ("up", _up_seed(gear))):
        q = seed
        for deg in (-22.0, -10.0, -5.0, 0.0, 5.0, 20.0, 40.0, 60.0, 80.0, 100.0, 115.0, 122.0):
            t = math.radians(deg)
            q = gear.assemble(theta_ov=t, seed=q)
            cf = pose(ARGS, t, half)
            _close(gear.retraction_angle(q), cf["theta1"].value, 1.0)
            _close(gear.overcentre_angle(q), t, 1.0)
            model = _points(gear, q)
            for name, r in model.items():
                assert np.abs(r - value(cf[name])).max() <= REL * scale, (half, deg, name, r, value(cf[name]))


def test_both_locked_states_on_their_stop(gear):
    p = gear.parameter_vector()
    for half, seed in (("down", np.zeros(gear.nq)), ("up", _up_seed(gear))):
        st = statics.stop_state(gear, p, seed=seed)
        cf = pose(ARGS, ARGS["stop_angle"], half)
        _close(gear.overcentre_angle(st.x), ARGS["stop_angle"], 1.0)
        _close(gear.retraction_angle(st.x), cf["theta1"].value, 1.0)
        r = stop_reaction(ARGS, half)
        _close(st.stop_reaction, r, abs(r))
        assert st.in_contact


def test_holding_moment_and_equilibrium_retraction_moment_along_both_halves(gear):
    for half, seed in (("down", np.zeros(gear.nq)), ("up", _up_seed(gear))):
        q = seed
        for deg in (30.0, 50.0, 70.0, 90.0, 110.0):
            t = math.radians(deg)
            q = gear.assemble(theta_ov=t, seed=q)
            for F_u in (0.0, 2500.0):
                # the moment the stop would have to exert there, with a retraction moment applied
                p = gear.parameter_vector(F_u=F_u, M_act=300.0)
                r, _ = statics.holding_moment(gear, t, p, seed=q)
                want = potential(ARGS, pose(ARGS, _var(t), half), F_u=F_u, M_act=300.0).derivative(1)
                _close(r, want, max(abs(want), 1.0))
                # the equilibrium's retraction moment, and Newton from next to it lands on theta_ov
                M = retraction_moment(ARGS, t, half, F_u).value
                x, pM = statics.static_state(gear, t, gear.parameter_vector(F_u=F_u), seed=q)
                _close(pM[gear.param_index("M_act")], M, max(abs(M), 1.0))
                x0 = x.copy()
                x0[: gear.nq] = gear.assemble(theta_ov=t + math.radians(0.5), seed=q)
                xs = gear.solve_equilibrium(x0, gear.parameter_vector(F_u=F_u, M_act=M), tol=1e-12)
                _close(gear.overcentre_angle(xs), t, 1.0, rel=1e-7)


def test_up_lock_stop_reaction_over_the_load_factor_and_its_holding_margin(gear):
    seed = _up_seed(gear)
    n_hold = holding_margin(ARGS, "up")
    for n in (0.0, 1.0, 2.0, n_hold - 0.01, n_hold + 0.01, 3.5):
        st = statics.stop_state(gear, gear.parameter_vector(n=n), seed=seed)
        r = stop_reaction(ARGS, "up", n=n)
        _close(st.stop_reaction, r, max(abs(stop_reaction(ARGS, "up", n=1.0)), abs(r)))
        assert st.in_contact == (n <= n_hold)
    # the reaction is zero at the margin (the model at n = n_hold, from the closed form)
    st = statics.stop_state(gear, gear.parameter_vector(n=n_hold), seed=seed)
    assert abs(st.stop_reaction) < 1e-8 * stop_reaction(ARGS, "up", n=1.0)


def test_down_lock_cusp_against_a_brute_force_scan(gear):
    F_uc, theta_c = cusp(ARGS, "down")
    c = critical_unlock(gear, gear.parameter_vector())
    _close(c.critical_unlock_force, F_uc, F_uc, rel=1e-6)
    _close(c.critical_unlock_angle, theta_c, theta_c, rel=1e-6)
    # at the cusp the two folds merge: dM/dtheta = d2M/dtheta2 = 0 (the closed form's own check)
    M = retraction_moment(ARGS, theta_c, "down", F_uc)
    assert abs(M.derivative(1)) < 1e-6 * abs(M.value) and abs(M.derivative(2)) < 1e-4 * abs(M.value)


def test_up_lock_cusp_against_a_brute_force_scan(gear):
    # the model's cusp solve started next to the up-lock's (a state on the up half of the stroke):
    # the locks engineer's up-lock API is checked against the same closed form at merge
    F_uc, theta_c = cusp(ARGS, "up")
    q = gear.assemble(theta_ov=theta_c, seed=gear.assemble(theta_ov=math.radians(40.0), seed=_up_seed(gear)))
    x, p = statics.static_state(gear, theta_c, gear.parameter_vector(F_u=F_uc), seed=q)
    c = critical_unlock(gear, gear.parameter_vector(), guess=(x, p))
    assert gear.retraction_angle(c.x) > ARGS["stroke"] / 2                  # on the up half
    _close(c.critical_unlock_force, F_uc, F_uc, rel=1e-6)
    _close(c.critical_unlock_angle, theta_c, theta_c, rel=1e-6)


# ------------------------------------------------- the locked-state analyses (analysis.locks)
@pytest.mark.parametrize("name, half", [("down_lock", "down"), ("up_lock", "up")])
def test_each_locked_state_by_name_rests_where_the_closed_form_puts_its_lock(gear, name, half):
    # found by name alone (no seed): the analyses' own walk to the right end of the stroke
    st = locks.locked_stop_state(gear, gear.parameter_vector(), name)
    pts = pose(ARGS, _var(ARGS["stop_angle"]), half)
    _close(st.theta1, pts["theta1"].value, math.pi)
    r = stop_reaction(ARGS, half)
    _close(st.stop.stop_reaction, r, abs(r))


def test_up_lock_holding_margin_by_name_is_the_closed_forms(gear):
    m = locks.holding_margin(gear, locked_state="up_lock")
    assert (m.locked_state, m.limit) == ("up_lock", locks.STOP_REACTION_ZERO)
    _close(m.load_factor, holding_margin(ARGS, "up"), holding_margin(ARGS, "up"))


@pytest.mark.parametrize("name, half", [("down_lock", "down"), ("up_lock", "up")])
def test_each_locked_states_cusp_by_name_is_the_brute_force_scans(gear, name, half):
    F_uc, theta_c = cusp(ARGS, half)
    c = locks.unlock_cusp(gear, locked_state=name)
    assert c.locked_state == name
    _close(c.critical_unlock_force, F_uc, F_uc, rel=1e-6)
    _close(c.critical_unlock_angle, theta_c, theta_c, rel=1e-6)
    on_up_half = gear.retraction_angle(c.x) > ARGS["stroke"] / 2
    assert on_up_half == (half == "up")
