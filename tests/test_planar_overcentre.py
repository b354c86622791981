"""A second mechanism, ``urdf/planar_overcentre.urdf``: a planar over-centre lock with its own
link, joint, element and parameter names.  Everything mlg-pin computes on it (configuration,
equilibrium moment, stiffness, stop reaction, fold, the ``mlg`` command's output) is checked
against a closed form derived here, independently of the package:

* configuration by circle intersection: the knee angle gives the stay's end-to-end length (law
  of cosines), the leg angle follows from the intersection of the circle of the pin B about the
  leg pivot O with the circle of radius that length about the stay pivot A, and the knee E from
  the intersection of the circles of the two stay links about A and B;
* equilibrium by virtual work: the mechanism has one degree of freedom, theta_ov, so the moment
  that holds a configuration is M = V'(theta_ov) / phi'(theta_ov), V the potential of spring,
  gravity and release actuator, phi the leg angle; V' by fourth-order central differences of
  the closed-form V, phi' analytically;
* the fold: the root of dM/dtheta_ov (brentq).

The design numbers below are the spec; ``test_the_urdf_is_the_design`` reads the file with
ElementTree (not with mlg-pin) to check that it holds exactly these numbers.

Frame (see the URDF): X from the leg pivot O towards the stay pivot A, Y up, Z out of the plane,
gravity -Y; everything in the XY plane.
"""
import functools
import math
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from scipy.optimize import brentq

import continuation as cont
from continuation import Branch
from mlg_pin import Gear

try:                                   # the package is being split into subpackages
    from mlg_pin.analysis.problems import equilibrium_problem
except ImportError:                    # pragma: no cover - layout before the split
    from mlg_pin.analysis.problems import equilibrium_problem

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
URDF = os.path.join(ROOT, "urdf", "planar_overcentre.urdf")
MLG = [sys.executable, "-m", "mlg_pin.cli"]
DEG = math.pi / 180.0

# ----------------------------------------------------------------------------- the design (SI)
G = 9.81
A = np.array([0.8, 0.0])               # stay pivot on the base (leg pivot O at the origin)
B_LEG = 0.6                            # pin B on the leg, |OB|; the leg hangs along -Y at phi = 0
LA, LB = 0.45, 0.55                    # stay links: A -> knee E, E -> B (LA + LB = |A - B| at phi = 0)
LUG_S, LUG_H = 0.12, 0.06              # spring pins: LUG_S from the knee along each link, LUG_H off its axis
ACT_D = 0.04                           # release actuator ends: ACT_D beyond each spring pin, away from the knee
LEG_MASS, LEG_CG = 12.0, 0.5           # leg CG 0.5 below O
MASS_A, MASS_B = 2.0, 2.5              # stay links, CG at their centres
SPRING_RATE, SPRING_FREE_LENGTH = 2000.0, 0.15
STOP = -6.0 * DEG
MOMENT = "hinge_moment"                # the file's name for the moment on the leg pivot
RELEASE = "release_force"

U = (np.array([0.0, -B_LEG]) - A) / np.linalg.norm(np.array([0.0, -B_LEG]) - A)   # A -> B, straight stay
N = np.array([U[1], -U[0]])            # normal to the stay, up towards O: where the knee goes for theta_ov > 0
# link-frame points (each link frame is the world frame moved to the link's joint in the zero pose)
KNEE_IN_A = LA * U                                 # E on brace_a (origin A)
PIN_IN_B = LB * U                                  # B on brace_b (origin E)
LUG_IN_A = (LA - LUG_S) * U + LUG_H * N            # spring pin on brace_a
LUG_IN_B = LUG_S * U + LUG_H * N                   # spring pin on brace_b
ACT_IN_A = LUG_IN_A + ACT_D * (-LUG_IN_A) / np.linalg.norm(LUG_IN_A)                  # towards A
ACT_IN_B = LUG_IN_B + ACT_D * (PIN_IN_B - LUG_IN_B) / np.linalg.norm(PIN_IN_B - LUG_IN_B)  # towards B
CG_IN_A, CG_IN_B = KNEE_IN_A / 2, PIN_IN_B / 2
CG_IN_LEG = np.array([0.0, -LEG_CG])
B0 = np.array([0.0, -B_LEG])                       # B on the leg (origin O)
E0 = A + KNEE_IN_A                                 # the knee in the zero pose


def _rot(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s], [s, c]])


def _angle(v):
    return math.atan2(v[1], v[0])


# ----------------------------------------------------------------------------- closed form
def stay_length(theta):
    """|A - B| for the over-centre angle theta: the interior angle at the knee is pi - |theta|, so
    by the law of cosines d^2 = LA^2 + LB^2 + 2 LA LB cos(theta); d = LA + LB straight."""
    return math.sqrt(LA * LA + LB * LB + 2.0 * LA * LB * math.cos(theta))


def leg_angle(theta):
    """phi: B = B_LEG (sin phi, -cos phi) on the circle about O, at distance d from A = (a, 0):
    |B - A|^2 = a^2 + b^2 - 2 a b sin(phi) = d^2.  The branch through phi = 0 (|phi| < 90 deg)."""
    a, b = A[0], B_LEG
    return math.asin((a * a + b * b - stay_length(theta) ** 2) / (2.0 * a * b))


def dleg_angle(theta):
    """dphi/dtheta, analytic: d(d^2)/dtheta = -2 LA LB sin(theta), d(d^2)/dphi = -2 a b cos(phi)."""
    return LA * LB * math.sin(theta) / (A[0] * B_LEG * math.cos(leg_angle(theta)))


def configuration(theta):
    """Points and link rotations at theta (rad).  The knee E: circle (A, LA) meets circle (B, LB);
    the angle at A between AB and AE is alpha (law of cosines), and theta > 0 puts E on the side
    of N (the knee axis is -Z, see the URDF): E = A + LA R(-sign(theta) alpha) (B - A)/d."""
    d = stay_length(theta)
    phi = leg_angle(theta)
    B = _rot(phi) @ B0
    alpha = math.acos(min(1.0, (LA * LA + d * d - LB * LB) / (2.0 * LA * d)))
    E = A + LA * _rot(-math.copysign(alpha, theta)) @ ((B - A) / d)
    psi_a = _angle(E - A) - _angle(E0 - A)          # rotation of brace_a from the zero pose
    psi_b = _angle(B - E) - _angle(PIN_IN_B)        # rotation of brace_b from the zero pose
    on_a = lambda r: A + _rot(psi_a) @ r            # noqa: E731  link point -> world
    on_b = lambda r: E + _rot(psi_b) @ r            # noqa: E731
    return dict(phi=phi, B=B, E=E, psi_a=psi_a, psi_b=psi_b, on_a=on_a, on_b=on_b)


def overcentre_by_definition(c):
    """The package's convention, applied to closed-form points: the signed angle, about the knee
    axis (-Z), from the upper link (B -> E) to the lower link (E -> A)."""
    v5, v4 = c["E"] - c["B"], A - c["E"]
    return math.atan2(-(v5[0] * v4[1] - v5[1] * v4[0]), float(v5 @ v4))


def spring_length(theta):
    c = configuration(theta)
    return float(np.linalg.norm(c["on_a"](LUG_IN_A) - c["on_b"](LUG_IN_B)))


def actuator_length(theta):
    c = configuration(theta)
    return float(np.linalg.norm(c["on_a"](ACT_IN_A) - c["on_b"](ACT_IN_B)))


def potential(theta, k=SPRING_RATE, l0=SPRING_FREE_LENGTH, release=0.0):
    """V = spring + gravity - release actuator work (the hinge moment's work -M phi is separate)."""
    c = configuration(theta)
    height = (LEG_MASS * (_rot(c["phi"]) @ CG_IN_LEG)[1] + MASS_A * c["on_a"](CG_IN_A)[1]
              + MASS_B * c["on_b"](CG_IN_B)[1])
    return 0.5 * k * (spring_length(theta) - l0) ** 2 + G * height - release * actuator_length(theta)


def d1(f, x, h=1e-3):
    """Fourth-order central difference: truncation ~ h^4 f^(5) / 30 ~ 1e-13 relative here."""
    return (f(x - 2 * h) - 8 * f(x - h) + 8 * f(x + h) - f(x + 2 * h)) / (12 * h)


def d2(f, x, h=1e-3):
    return (-f(x - 2 * h) + 16 * f(x - h) - 30 * f(x) + 16 * f(x + h) - f(x + 2 * h)) / (12 * h * h)


def generalized_force(theta, **kw):
    """dV/dtheta (N*m): > 0 pushes the knee down (theta falls)."""
    return d1(lambda t: potential(t, **kw), theta)


def moment(theta, **kw):
    """Virtual work: the hinge moment M that holds theta solves V'(theta) - M phi'(theta) = 0."""
    return generalized_force(theta, **kw) / dleg_angle(theta)


def release_force(theta):
    """The release force that holds theta at zero hinge moment: V_0'(theta) - F l_act'(theta) = 0."""
    return generalized_force(theta) / d1(actuator_length, theta)


def stiffness(theta):
    """d^2/dtheta^2 of V - M phi at the equilibrium moment M(theta): > 0 stable."""
    return d2(potential, theta) - moment(theta) * d1(dleg_angle, theta)


@functools.lru_cache(maxsize=None)
def closed_form_fold():
    """(theta*, M*): the minimum of M(theta) above over-centre, dM/dtheta = 0."""
    t = brentq(lambda t: d1(moment, t), 40 * DEG, 90 * DEG, xtol=1e-13)
    return t, moment(t)


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def lock():
    return Gear.load(URDF)


@pytest.fixture(scope="module")
def p0(lock):
    return lock.parameter_vector()


def _field(obj, name):
    return obj[name] if isinstance(obj, dict) else getattr(obj, name)


def run(*args, cwd=ROOT):
    return subprocess.run(MLG + list(args), capture_output=True, text=True, timeout=120, cwd=cwd)


BOTH_SIDES = [-60, -30, -6, -2, 3, 20, 65, 100, 140]      # deg


# ----------------------------------------------------------------------------- the design itself
def test_closed_form_is_consistent():
    # independent of the package: the closed-form points satisfy every constraint and the
    # over-centre convention, and the stay is straight with the leg hanging down at theta = 0
    assert LA + LB == pytest.approx(np.linalg.norm(B0 - A), abs=1e-15)
    assert leg_angle(0.0) == pytest.approx(0.0, abs=1e-15)
    for deg in BOTH_SIDES:
        th = deg * DEG
        c = configuration(th)
        assert np.linalg.norm(c["E"] - A) == pytest.approx(LA, abs=1e-14)
        assert np.linalg.norm(c["B"] - c["E"]) == pytest.approx(LB, abs=1e-14)
        assert np.linalg.norm(c["on_b"](PIN_IN_B) - c["B"]) < 1e-14
        assert overcentre_by_definition(c) == pytest.approx(th, abs=1e-12)
        # above over-centre the knee is on O's side of the line AB, below it on the other side
        side = lambda pt: np.sign(float(np.cross(np.append(c["B"] - A, 0), np.append(pt - A, 0))[2]))  # noqa: E731
        assert side(c["E"]) == np.sign(th) * side(np.zeros(2))
    # the fold lies where the test says, inside the range that assembles
    t_fold, m_fold = closed_form_fold()
    assert 50 * DEG < t_fold < 80 * DEG and 15.0 < m_fold < 30.0


def test_the_urdf_is_the_design():
    """Read with ElementTree, not with mlg-pin: the file holds the design numbers above."""
    ns = {"mlg": "urn:mlg-pin"}
    root = ET.parse(URDF).getroot()
    vec = lambda s: np.array([float(v) for v in s.split()])               # noqa: E731
    joints = {j.get("name"): j for j in root.findall("joint")}
    origin = lambda n: vec(joints[n].find("origin").get("xyz"))           # noqa: E731
    axis = lambda n: vec(joints[n].find("axis").get("xyz"))               # noqa: E731
    z = lambda v: np.append(v, 0.0)                                       # noqa: E731
    assert origin("leg_pivot") == pytest.approx(z([0, 0]), abs=1e-12)
    assert origin("brace_pivot") == pytest.approx(z(A), abs=1e-12)
    assert origin("brace_knee") == pytest.approx(z(KNEE_IN_A), abs=1e-12)
    assert origin("brace_a_lug_mount") == pytest.approx(z(LUG_IN_A), abs=1e-12)
    assert origin("brace_b_lug_mount") == pytest.approx(z(LUG_IN_B), abs=1e-12)
    assert axis("leg_pivot") == pytest.approx([0, 0, 1]) and axis("brace_pivot") == pytest.approx([0, 0, 1])
    assert axis("brace_knee") == pytest.approx([0, 0, -1])
    (loop,) = root.findall("loop_joint")
    assert loop.find("link1").get("link") == "brace_b" and loop.find("link2").get("link") == "leg"
    assert vec(loop.find("link1").get("xyz")) == pytest.approx(z(PIN_IN_B), abs=1e-12)
    assert vec(loop.find("link2").get("xyz")) == pytest.approx(z(B0), abs=1e-12)
    assert loop.get("{urn:mlg-pin}redundant_axis_of") == "brace_knee"
    links = {li.get("name"): li for li in root.findall("link")}
    for name, mass, cg in (("leg", LEG_MASS, CG_IN_LEG), ("brace_a", MASS_A, CG_IN_A), ("brace_b", MASS_B, CG_IN_B)):
        inertial = links[name].find("inertial")
        assert float(inertial.find("mass").get("value")) == mass, name
        assert vec(inertial.find("origin").get("xyz")) == pytest.approx(z(cg), abs=1e-12), name
    for name in ("base", "brace_a_lug", "brace_b_lug"):
        assert links[name].find("inertial") is None, name
    assert vec(root.find("mlg:gravity", ns).get("xyz")) == pytest.approx([0, -G, 0])
    params = {e.get("name"): (float(e.get("value")), e.get("unit")) for e in root.findall("mlg:parameter", ns)}
    assert params == {"spring_rate": (SPRING_RATE, "N/m"), "spring_free_length": (SPRING_FREE_LENGTH, "m"),
                      "release_force": (0.0, "N"), MOMENT: (0.0, "N*m"), "stop_knee_angle": (-6.0, "deg")}
    assert not {"k", "l_u", "s_l", "s_u", "u_u", "u_l", "F_u", "M_act", "stop_angle"} & set(params)
    (spring,) = root.findall("mlg:spring", ns)
    ends = spring.findall("mlg:end", ns)
    assert [(e.get("link"), e.get("from"), float(e.get("distance"))) for e in ends] == [
        ("brace_a", "brace_a_lug_mount", 0.0), ("brace_b", "brace_b_lug_mount", 0.0)]
    (act,) = root.findall("mlg:actuator", ns)
    assert act.get("force") == RELEASE and act.get("action") == "push"
    assert [(e.get("link"), e.get("from"), e.get("toward"), float(e.get("distance")))
            for e in act.findall("mlg:end", ns)] == [("brace_a", "brace_a_lug_mount", "brace_pivot", ACT_D),
                                                     ("brace_b", "brace_b_lug_mount", "brace_pin", ACT_D)]
    (jm,) = root.findall("mlg:joint_moment", ns)
    assert (jm.get("joint"), jm.get("moment")) == ("leg_pivot", MOMENT)
    oc = root.find("mlg:overcentre_angle", ns)
    assert (oc.get("lower_link"), oc.get("upper_link"), oc.get("knee")) == ("brace_a", "brace_b", "brace_knee")
    (stop,) = root.findall("mlg:stop", ns)
    assert (stop.get("coordinate"), stop.get("lower")) == ("overcentre_angle", "stop_knee_angle")


def test_the_package_reads_the_model(lock):
    assert lock.nq == 3 and lock.nc == 2 and lock.nx == 5                 # 1 degree of freedom
    assert set(lock.joint_names) == {"leg_pivot", "brace_pivot", "brace_knee"}
    assert lock.param_names == ("spring_rate", "spring_free_length", RELEASE, MOMENT, "stop_knee_angle")
    assert lock.defaults[lock.param_index("stop_knee_angle")] == pytest.approx(STOP, rel=1e-15)
    assert lock.overcentre_angle(np.zeros(lock.nx)) == pytest.approx(0.0, abs=1e-15)   # zero pose: straight


# ----------------------------------------------------------------------------- (a) configuration
@pytest.mark.parametrize("deg", BOTH_SIDES)
def test_assembled_leg_angle_is_the_circle_intersection(lock, deg):
    th = deg * DEG
    q = lock.assemble(theta_ov=th)
    c = configuration(th)
    # Newton closes the loop to 1e-12 m on links of ~0.5 m: angles to ~1e-12 rad; the closed form
    # is exact to rounding (asin and acos lose digits only near +-1: phi -> 90 deg, not sampled,
    # and theta -> 0, where the knee's acos still keeps ~1e-14 at 2 deg).  1e-10 rad.
    assert lock.overcentre_angle(q) == pytest.approx(th, abs=1e-12)
    assert lock.retraction_angle(q) == pytest.approx(c["phi"], abs=1e-10)
    assert q[lock.q_index("leg_pivot")] == pytest.approx(c["phi"], abs=1e-10)
    wrap = lambda t: math.remainder(t, 2 * math.pi)                       # noqa: E731
    assert wrap(q[lock.q_index("brace_pivot")] - c["psi_a"]) == pytest.approx(0.0, abs=1e-10)
    # brace_knee turns about -Z: its angle is psi_a - psi_b = -theta_ov
    assert q[lock.q_index("brace_knee")] == pytest.approx(-th, abs=1e-12)
    assert np.linalg.norm(lock.closure_error(q)) < 1e-11


# ----------------------------------------------------------------------------- (b) equilibrium
@pytest.mark.parametrize("deg", BOTH_SIDES)
def test_equilibrium_moment_is_virtual_work(lock, p0, deg):
    th = deg * DEG
    x, p = lock.static_state(th, p0, free=MOMENT)
    want = moment(th)
    # closed form: V' to ~1e-12 relative (fourth-order differences), phi' exact; the package
    # solves a linear balance at a configuration closed to 1e-12.  Near theta = 0 both divide by
    # a small phi' (3 deg: phi' = 0.03), which multiplies their rounding: 1e-8 relative.
    assert p[lock.param_index(MOMENT)] == pytest.approx(want, rel=1e-8)
    assert np.array_equal(np.delete(p, lock.param_index(MOMENT)), np.delete(p0, lock.param_index(MOMENT)))
    assert lock.overcentre_angle(x) == pytest.approx(th, abs=1e-12)
    assert np.linalg.norm(lock.residual(x, p)) < 1e-9


def test_static_state_frees_the_hinge_moment_by_default(lock, p0):
    """The retraction moment by role: the file's only joint moment, whatever its name."""
    th = 100 * DEG
    x, p = lock.static_state(th, p0)
    assert p[lock.param_index(MOMENT)] == pytest.approx(moment(th), rel=1e-8)


@pytest.mark.parametrize("deg", [-30, -6, -3, 10])
def test_release_force_holding_the_knee_is_virtual_work(lock, p0, deg):
    th = deg * DEG
    x, p = lock.static_state(th, p0, free=RELEASE)
    # same budget as the moment; l_act' is far from zero at these angles: 1e-8 relative
    assert p[lock.param_index(RELEASE)] == pytest.approx(release_force(th), rel=1e-8)
    assert p[lock.param_index(MOMENT)] == 0.0
    # at zero hinge moment the release actuator must push to lift the knee off the stop
    if deg >= -6:
        assert p[lock.param_index(RELEASE)] > 0.0


@pytest.mark.parametrize("deg", [-30, -6, 20, 50, 80, 120])
def test_reduced_stiffness_is_the_second_derivative_of_the_potential(lock, p0, deg):
    th = deg * DEG
    x, p = lock.static_state(th, p0, free=MOMENT)
    want = stiffness(th)
    # second differences of V (h = 1e-3) lose ~1e-8 N*m/rad to rounding, and M phi'' carries
    # M's 1e-12; stiffnesses here are ~1..1e3 N*m/rad: 1e-6 relative + 1e-6 absolute
    assert lock.reduced_stiffness(x, p) == pytest.approx(want, rel=1e-6, abs=1e-6)


# ----------------------------------------------------------------------------- (c) the fold
def test_fold_located_by_the_package_is_the_closed_form_fold(lock, p0):
    t_fold, m_fold = closed_form_fold()
    x, p = lock.static_state(70 * DEG, p0, free=MOMENT)
    prob = equilibrium_problem(lock, x, p)
    fp = cont.locate_fold(prob, x, prob.p_dict(p), param=MOMENT)
    assert fp.converged, fp.message
    # M is stationary at the fold, so M* is insensitive to where the root lands: 1e-9 relative.
    # theta*: the closed-form root of dM/dtheta from nested differences (~1e-11 in dM, M'' ~ 60
    # N*m/rad^2) and the fold solver's 1e-10 tolerance: 1e-8 rad.
    assert fp.p[MOMENT] == pytest.approx(m_fold, rel=1e-9)
    assert lock.overcentre_angle(fp.x) == pytest.approx(t_fold, abs=1e-8)
    assert lock.retraction_angle(fp.x) == pytest.approx(leg_angle(t_fold), abs=1e-8)
    # and the reduced stiffness vanishes there (it is +-10..100 N*m/rad a few degrees away)
    assert abs(lock.reduced_stiffness(fp.x, prob.p_vector(fp.p))) < 1e-6


def test_tracing_the_hinge_moment_finds_the_closed_form_fold(lock, p0):
    t_fold, m_fold = closed_form_fold()
    x, p = lock.static_state(100 * DEG, p0, free=MOMENT)
    prob = equilibrium_problem(lock, x, p)
    opts = cont.ContinuationSettings(ds=0.05, ds_max=0.25, max_steps=600, direction=-1,
                                     bounds={MOMENT: (0.0, 60.0)},
                                     observable_bounds={"theta_ov": (0.5 * DEG, 175 * DEG)})
    br = cont.continuation(prob, MOMENT, opts)
    lps = br.points("LP")
    assert len(lps) == 1, br
    lp = lps[0]
    assert lp.located
    assert lp.p[MOMENT] == pytest.approx(m_fold, rel=1e-9)                  # as for locate_fold
    assert lp.observables["theta_ov"] == pytest.approx(t_fold, abs=1e-8)
    # the whole traced curve is the closed form M(theta), stable beyond the fold only
    th = br.observables["theta_ov"]
    # every point is corrected by Newton to 1e-10 on forces of 10..100 N*m: 1e-9 relative
    for i in range(len(br)):
        assert br.param_values(MOMENT)[i] == pytest.approx(moment(th[i]), rel=1e-9), i
    far = np.abs(th - t_fold) > 1 * DEG
    assert np.array_equal(br.stable[far], th[far] > t_fold)
    # from the start at 100 deg through the fold up the unstable side to the moment bound
    assert th[0] == pytest.approx(100 * DEG, abs=1e-12) and th.min() < 30 * DEG
    assert br.param_values(MOMENT)[-1] == pytest.approx(60.0, abs=1e-9), br.stop_reason


# ----------------------------------------------------------------------------- (d) the lock
def test_the_spring_locks_the_knee_onto_the_stop_at_zero_moment(lock, p0):
    # closed form: between the stop and centre the generalized force pushes the knee down
    # (dV/dtheta > 0), so at zero moment the knee rests on the stop ...
    for deg in np.linspace(-6.0, -0.5, 12):
        assert generalized_force(deg * DEG) > 1.0, deg
    # ... and above centre no configuration is in equilibrium at zero moment: the moment that
    # holds one is positive everywhere (its minimum is the fold), so released the knee snaps back
    for deg in np.arange(1.0, 151.0, 2.0):
        assert moment(deg * DEG) > 0.5 * closed_form_fold()[1], deg
    # the package: resting on the stop with a positive (pushing-up) reaction = V'(stop)
    st = lock.stop_state(p0)
    r = _field(st, "stop_reaction")
    # a linear balance at a configuration closed to 1e-12; V' to ~1e-12: 1e-9 relative
    assert r == pytest.approx(generalized_force(STOP), rel=1e-9)
    assert r > 10.0 and _field(st, "in_contact")
    assert _field(st, "residual_norm") < 1e-9
    assert lock.overcentre_angle(_field(st, "x")) == pytest.approx(STOP, abs=1e-12)
    assert lock.retraction_angle(_field(st, "x")) == pytest.approx(leg_angle(STOP), abs=1e-10)


# ----------------------------------------------------------------------------- (e) the command line
def test_mlg_info_lists_the_lock_and_its_parameters():
    r = run("info", "--urdf", URDF)
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "gear 'planar_overcentre_lock'" in out
    assert "nq = 3, closure equations = 2, state size = 5" in out
    assert re.search(r"^\s+brace_pin: brace_b <-> leg, 2 equations .*'brace_knee'", out, re.M)
    assert "spring knee_spring: stiffness spring_rate (= 2000 N/m), free length spring_free_length (= 0.15 m)" in out
    assert "actuator knee_release (push): force release_force (= 0 N)" in out
    assert "joint moment leg_drive on leg_pivot: hinge_moment (= 0 N*m)" in out
    assert "stop knee_stop: overcentre_angle >= stop_knee_angle (= -6 deg)" in out
    section = out.split("\nparameters (")[1]
    assert re.match(r"5[);]", section)              # "parameters (5; --set ... units):"
    rows = dict(re.findall(r"^\s+(\w+)\s+(\S+ \S+)", section.split("\n\n")[0].split(":", 1)[1], re.M))
    assert rows == {"spring_rate": "2000 N/m", "spring_free_length": "0.15 m", RELEASE: "0 N",
                    MOMENT: "0 N*m", "stop_knee_angle": "-6 deg"}
    assert re.search(r"^\s+stop_knee_angle\s+-6 deg \(-0\.10472 rad\)", out, re.M)


@pytest.mark.parametrize("extra", [[], ["--free", MOMENT]], ids=["default-free", "free-hinge_moment"])
def test_mlg_trace_reports_the_closed_form_fold(tmp_path, extra):
    t_fold, m_fold = closed_form_fold()
    stem = str(tmp_path / "trace")
    r = run("trace", "--urdf", URDF, "--param", MOMENT, "--theta-ov", "100", "--min", "0", "--max", "60",
            "--out", stem, *extra)
    assert r.returncode == 0, r.stderr
    lps = re.findall(r"LP at hinge_moment = (\S+) N\*m\s+theta_ov = (\S+) deg", r.stdout)
    assert len(lps) == 1, r.stdout
    m, t = float(lps[0][0]), math.radians(float(lps[0][1]))      # printed in N*m and deg
    # the summary prints 6 significant digits: half a unit of the last one
    assert m == pytest.approx(m_fold, rel=5e-6)
    assert t == pytest.approx(t_fold, rel=5e-6)
    # the written branch keeps full precision: as for the in-process trace
    (lp,) = Branch.load(stem).points("LP")
    assert lp.p[MOMENT] == pytest.approx(m_fold, rel=1e-9)
    assert lp.observables["theta_ov"] == pytest.approx(t_fold, abs=1e-8)
