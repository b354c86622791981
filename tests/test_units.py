"""One geometry whichever route, one unit convention, strict xacro args (issue 19 findings 3-5,
issue 23 item 6).

The routes: a xacro arg (``--arg l4=0.31``, ``Gear.load(XACRO, xacro_args=...)``), a ``--set`` of
the same parameter (routed to the same source), and the API's ``gear.at(p)`` (the file's joint
frames moved by ``mlg_pin.model.geometry``).  They must build one mechanism and be checked the
same way; the independent number is a closure of the loops by hand (Table 1's points, the
strut turned by theta1, circle intersections in the side-stay plane), not Pinocchio.
"""
from __future__ import annotations

import contextlib
import io
import math
import os

import numpy as np
import pinocchio as pin
import pytest

from mlg_pin import cli
from mlg_pin.errors import GearFileError
from mlg_pin.model import Gear, bundled_urdf
from mlg_pin.model.xacro_source import declared_args, expand

URDF = bundled_urdf()
XACRO = URDF + ".xacro"
PLAIN = os.path.join(os.path.dirname(URDF), "planar_overcentre.urdf")


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.main(argv)
        except SystemExit as exc:
            rc = exc.code
    return rc, out.getvalue(), err.getvalue()


def one_line_error(rc, out, err):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("mlg: error: "), (rc, err)
    return lines[0]


# ----------------------------------------------------------------------------- the hand closure
def _table1():
    d = declared_args(open(XACRO, encoding="utf-8").read())
    f = {k: float(v) for k, v in d.items() if k != "H_on_OB"}
    return (np.array([f["A_x"], f["A_y"], f["A_z"]]), np.array([f["B_x"], f["B_y"], f["B_z"]]),
            np.array([f["F_x"], f["F_y"], f["F_z"]]), f)


def hand_overcentre(gear, x, l4):
    """|theta_ov| of the state x closed by hand: the strut (B, H = Table 1's F) turned by x's theta1
    about -X; the side-stay knee where |K - A| = l2 and |K - B| = l3 in the plane OAB (Pinocchio's
    knee only picks which of the two); P on link 2 as the xacro places it; then the lock-link
    triangle (l4, l5, |PH|).  Also returns the triangle's slack (0 when the loop can close)."""
    A, B0, F0, t = _table1()
    th1 = gear.retraction_angle(x)
    c, s = math.cos(-th1), math.sin(-th1)
    R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    B, H = R @ B0, R @ F0
    n = np.cross(A, B)
    n /= np.linalg.norm(n)
    d = np.linalg.norm(B - A)
    e = (B - A) / d
    a = (t["l2"] ** 2 - t["l3"] ** 2 + d * d) / (2 * d)
    h = math.sqrt(max(t["l2"] ** 2 - a * a, 0.0))
    q = np.asarray(x)[:gear.nq]
    pin.forwardKinematics(gear.model, gear.data, q)
    knee_pin = gear.data.oMi[gear.joint_id("side_stay_knee")].translation.copy()
    side = 1.0 if (knee_pin - A) @ np.cross(n, e) >= 0 else -1.0
    K = A + a * e + side * h * np.cross(n, e)
    u = (K - A) / np.linalg.norm(K - A)
    beta = math.radians(t["beta24"])
    P = A + t["l2"] / 2 * u + t["l24"] * (math.cos(beta) * u + math.sin(beta) * np.cross(n, u))
    lph = float(np.linalg.norm(H - P))
    l5 = t["l5"]
    cos_e = (l4 ** 2 + l5 ** 2 - lph ** 2) / (2 * l4 * l5)
    return math.pi - math.acos(min(1.0, max(-1.0, cos_e))), lph


def test_hand_closure_reproduces_the_bundled_gear():
    """The hand closure is right where nothing is in question: the bundled gear at 30 deg."""
    gear = Gear.load()
    x, _ = gear.static_state(math.radians(30.0), gear.parameter_vector())
    got, _ = hand_overcentre(gear, x, 0.3184)
    assert got == pytest.approx(abs(gear.overcentre_angle(x)), abs=2e-5)


# ----------------------------------------------------------------------------- item 2: two routes
def test_the_xacro_builds_l4_031_which_closes_and_both_routes_give_one_answer():
    """At l4 = 0.31 m the xacro used to refuse the gear ("the lock links cannot be assembled": it
    places the lock knee with the side-stay exactly straight at theta1 = 0, where |PH| = 0.821627 m
    > l4 + l5 = 0.8215 m), while gear.at(p) (mlg trace --param l4) solved it.  The hand closure says
    which is right: the state both routes find at theta_ov = 40 deg closes the lock-link triangle
    (and so does theta_ov = 0: the side-stay is 2e-5 m short of straight at theta1 = 0 and folds a
    little).  The gear exists; both routes now build it and agree."""
    base = Gear.load()
    p_set = base.parameter_vector(l4=0.31)
    via_set = base.at(p_set)
    via_arg = Gear.load(XACRO, xacro_args={"l4": "0.31"})   # raised GearFileError before
    p_arg = via_arg.parameter_vector()
    assert p_arg[via_arg.param_index("l4")] == pytest.approx(0.31, abs=0)
    answers = []
    for gear, p in ((via_set, p_set), (via_arg, p_arg)):
        for deg in (40.0, 0.0):
            if deg:
                x, ps = gear.static_state(math.radians(deg), p)
            else:         # the straight lock links: only the closure (M_act drops out of the balance there)
                x, ps = np.concatenate([gear.assemble(theta_ov=0.0), np.zeros(gear.nc)]), p
            got, lph = hand_overcentre(gear, x, 0.31)
            assert got == pytest.approx(abs(gear.overcentre_angle(x)), abs=2e-5), (deg, got)
            assert lph <= 0.31 + 0.5115 + 1e-9                      # the triangle closes
            answers.append((gear.retraction_angle(x), ps[gear.param_index("M_act")]))
    (t40s, m40s), (t0s, _), (t40a, m40a), (t0a, _) = answers
    assert t40s == pytest.approx(t40a, abs=1e-9) and m40s == pytest.approx(m40a, rel=1e-7)
    assert t0s == pytest.approx(t0a, abs=1e-9)


def test_set_and_arg_of_l4_build_the_same_mechanism():
    """--set l4 (through gear.at) and --arg l4 (through the xacro) at the README's 0.3284 m: the
    same equilibrium (theta1, M_act) at three angles, though their zero poses differ."""
    base = Gear.load()
    p = base.parameter_vector(l4=0.3284)
    g1, g2 = base.at(p), Gear.load(XACRO, xacro_args={"l4": "328.4mm"})
    for deg in (-10.0, 20.0, 60.0):
        x1, p1 = g1.static_state(math.radians(deg), p)
        x2, p2 = g2.static_state(math.radians(deg), g2.parameter_vector())
        assert g1.retraction_angle(x1) == pytest.approx(g2.retraction_angle(x2), abs=1e-9)
        i = g1.param_index("M_act")
        assert p1[i] == pytest.approx(p2[i], rel=1e-7, abs=1e-6)


def _check_lines(argv):
    rc, out, err = run(["check", *argv])
    lines = [ln for ln in out.splitlines() if ln[:4] in ("PASS", "FAIL", "WARN", "SKIP")]
    return rc, lines, out, err


def test_check_set_l4_checks_the_gear_it_builds_as_the_arg_route_does():
    """mlg check --set l4=0.3284 printed the file's l4 = 0.3184 m and theta_s = 16.66 deg (it checked
    the file); now --set and --arg print the same lines, l4 = 0.3284 m among them."""
    rc1, l1, out1, _ = _check_lines(["--set", "l4=0.3284"])
    rc2, l2, out2, _ = _check_lines(["--arg", "l4=0.3284"])
    assert rc1 == rc2 == 0 and l1 == l2
    for out in (out1, out2):
        assert "lock_link_lower: lock_joint -> lock_knee = 0.3284 m" in out
        assert "theta_s = 16.66 deg" not in out


def test_check_set_l4_30mm_is_refused_as_the_arg_route_refuses_it():
    """--set l4=30mm passed every check with exit 0 (critical_unlock then failed on it)."""
    rc1, l1, _, e1 = _check_lines(["--set", "l4=30mm"])
    rc2, l2, _, e2 = _check_lines(["--arg", "l4=30mm"])
    assert rc1 == rc2 == 2 and l1 == l2
    assert one_line_error(rc1, "", e1) == one_line_error(rc2, "", e2)
    assert "the side-stay straightens" in "\n".join(ln for ln in l1 if ln.startswith("FAIL"))


def test_the_api_route_gear_at_runs_the_same_checks():
    """run_checks on the file gear with p(l4 = 0.31) checks gear.at(p) (it checked the file, and
    everything passed): the same statuses and numbers as the xacro gear, but for the zero-pose
    gap (each route writes its own zero pose) and the paper model (built from a file only)."""
    from mlg_pin.app.check import run_checks
    base = Gear.load()
    c_set = run_checks(base, base.parameter_vector(l4=0.31))
    arg = Gear.load(XACRO, xacro_args={"l4": "0.31"})
    c_arg = run_checks(arg, arg.parameter_vector())
    pick = lambda cs: [(c.name, c.status, c.value) for c in cs
                       if not c.name.startswith(("loops close in the file's zero pose", "the paper model",
                                                 "hard points"))]
    assert pick(c_set) == pick(c_arg)
    assert ("the side-stay straightens (structural angle)", "FAIL", "-") in pick(c_set)


def test_l4_2m_is_built_open_and_refused_by_the_check_on_both_routes():
    """l4 = 2.0 m (|l4 - l5| > |PH|): the xacro refused it at expansion; now it writes the links
    folded along PH, loop H open, and mlg check refuses it, as for --set l4=2."""
    rc1, l1, _, e1 = _check_lines(["--arg", "l4=2.0"])
    rc2, l2, _, e2 = _check_lines(["--set", "l4=2"])
    assert rc1 == rc2 == 2 and l1 == l2
    assert one_line_error(rc1, "", e1) == one_line_error(rc2, "", e2)


# ----------------------------------------------------------------------------- item 1: --arg
def test_arg_without_urdf_applies_to_the_bundled_source():
    """mlg check --arg l4=0.3284 (the README's short form) said "the file is not a .xacro"."""
    rc, out, err = run(["check", "--arg", "l4=0.3284"])
    assert rc == 0, err
    assert "xacro args: l4 = 0.3284 m" in out
    assert "lock_link_lower: lock_joint -> lock_knee = 0.3284 m" in out
    g = Gear.load(xacro_args={"l4": "0.3284"})                 # the API: the same
    assert g.description.source_path == XACRO and g.description.xacro_args == {"l4": "0.3284"}


def test_arg_on_a_plain_urdf_says_what_to_do():
    line = one_line_error(*run(["check", "--urdf", PLAIN, "--arg", "l4=0.3"]))
    assert "give its xacro source instead (--urdf SRC.xacro" in line and "--set NAME=VALUE" in line


def test_info_lists_the_xacro_args_with_units_and_defaults():
    rc, out, _ = run(["info", "--arg", "l4=328.4mm"])
    assert rc == 0
    section = out.split("\nxacro args of ", 1)[1]
    rows = {ln.split()[0]: ln for ln in section.splitlines()[1:] if ln.strip()}
    assert set(rows) == set(declared_args(open(XACRO, encoding="utf-8").read()))
    assert "0.3284 m" in rows["l4"] and "(default 0.3184)" in rows["l4"] and "[set]" in rows["l4"]
    assert "0 deg" in rows["side_stay_plane_angle"] and "-180 deg to 180 deg" in rows["side_stay_plane_angle"]
    assert "18.37 deg" in rows["beta24"] and "6000 N/m" in rows["k"] and "true/false" in rows["H_on_OB"]


# ----------------------------------------------------------------------------- item 4: strict args
def _h_point(gear):
    cl = next(c for c in gear.closures if c.name == "H")
    return gear.position(cl.end2 if cl.link2 == "strut" else cl.end1)


def test_boolean_args_in_any_case_mean_what_they_say():
    """H_on_OB=FALSE passed the check and xacro kept the text (truthy): the true gear was built
    while the provenance said "FALSE".  H must be Table 1's F (false) or F projected on OB (true)."""
    A, B0, F0, _ = _table1()
    on_ob = B0 * (F0 @ B0) / (B0 @ B0)
    for text, want in (("FALSE", F0), ("False", F0), ("false", F0), ("TRUE", on_ob), ("True", on_ob)):
        g = Gear.load(XACRO, xacro_args={"H_on_OB": text})
        pin.forwardKinematics(g.model, g.data, np.zeros(g.nq))
        assert np.linalg.norm(_h_point(g) - want) < 1e-9, text
        assert g.description.xacro_args == {"H_on_OB": text.lower()}
        assert g.provenance()["xacro_args"] == {"H_on_OB": text.lower()}
    assert "H_on_OB:=false" in expand(XACRO, {"H_on_OB": "FALSE"}).splitlines()[1]


@pytest.mark.parametrize("args, words", [
    ({"l4": "0_3"}, "l4:='0_3' is not a number"),
    ({"k": "6_000"}, "k:='6_000' is not a number"),
    ({"side_stay_plane_angle": "1e308"}, "is out of its range (-180 deg to 180 deg"),
    ({"l4": "0"}, "is out of its range (> 0 m"),
    ({"m1": "-5"}, "is out of its range (> 0 kg"),
    ({"l4": "nan"}, "is not a number"),
    ({"l4": "inf"}, "is not a number"),
    ({"l4": "1e400"}, "out of the floating-point range"),
    ({"l4": "3deg"}, "l4 is in m, not rad"),
    ({"H_on_OB": "0"}, "is not true or false"),
    ({"H_on_OB": "yes"}, "is not true or false"),
])
def test_xacro_args_are_read_strictly_before_xacro(args, words):
    for load in (lambda: expand(XACRO, args), lambda: Gear.load(XACRO, xacro_args=args)):
        with pytest.raises(GearFileError) as exc:
            load()
        msg = str(exc.value)
        assert "\n" not in msg and msg.startswith(XACRO) and words in msg, msg
    name, value = next(iter(args.items()))
    line = one_line_error(*run(["check", "--arg", f"{name}={value}"]))
    assert words in line


# ----------------------------------------------------------------------------- item 3: one convention
def test_arg_values_take_units_like_set():
    """--arg took no unit ('328.4mm' is not a number): now a bare number is in the unit the xacro
    declares (l4 in m, angles in deg) and a number with a unit is converted to it."""
    assert expand(XACRO, {"l4": "328.4mm"}).replace("l4:=0.3284", "") == \
        expand(XACRO, {"l4": "0.3284"}).replace("l4:=0.3284", "")
    # a number from the API is the same value, recorded as text at full precision
    assert Gear.load(XACRO, xacro_args={"l4": np.float64(0.3284)}).description.xacro_args == {"l4": "0.3284"}
    a = expand(XACRO, {"side_stay_plane_angle": f"{math.radians(1.0)!r}rad"})
    b = expand(XACRO, {"side_stay_plane_angle": "1"})
    assert a.split("\n", 2)[2] == b.split("\n", 2)[2]


def _b_point(gear):
    cl = next(c for c in gear.closures if c.name == "B")
    pin.forwardKinematics(gear.model, gear.data, np.zeros(gear.nq))
    return gear.position(cl.end2 if cl.link2 == "strut" else cl.end1)


def test_set_angle_bare_number_is_the_files_degrees_and_is_echoed():
    """--set side_stay_plane_angle=1 was 1 rad (57.3 deg), silently.  The file declares the angle in
    deg: it is 1 deg, echoed so, and it is the gear the xacro builds with the arg 1 (deg): B turned
    by 1 deg about OA (Rodrigues, by hand)."""
    rc, out, err = run(["check", "--set", "side_stay_plane_angle=1"])
    assert "set: side_stay_plane_angle = 1 deg" in out, (out, err)
    ns = cli.build_parser().parse_args(["check", "--set", "side_stay_plane_angle=1"])
    gear, p = cli.load_gear(ns)
    A, B0, _, _ = _table1()
    k = A / np.linalg.norm(A)
    phi = math.radians(1.0)
    want = B0 * math.cos(phi) + np.cross(k, B0) * math.sin(phi) + k * (k @ B0) * (1 - math.cos(phi))
    assert np.linalg.norm(_b_point(gear) - want) < 1e-9
    assert p[gear.param_index("side_stay_plane_angle")] == pytest.approx(phi, abs=1e-15)
    assert cli.parse_overrides(["stop_angle=-8"], gear)["stop_angle"] == pytest.approx(math.radians(-8))
    assert cli.parse_overrides(["stop_angle=-0.1rad"], gear)["stop_angle"] == pytest.approx(-0.1)


def test_result_types_print_with_units_and_snaps_are_named(gear):
    """UnlockCase, Fold, Cusp printed bare floats (radians without a word) and UnlockCase.snaps was
    an unlabelled tuple.  The numbers printed are the fields' (checked against them)."""
    from mlg_pin.analysis.folds import Cusp, Fold
    from mlg_pin.analysis.unlock import UnlockCase, UnlockSnap
    f = Fold(3101.9, 3500.0, math.radians(77.22), math.radians(2.128), "above", "min", False)
    r = repr(f)
    assert "retraction_moment=3101.9 N*m" in r and "unlock_force=3500 N" in r
    assert f"theta_ov={math.radians(77.22):.6g} rad (77.22 deg)" in r and "theta1=" in r and "(2.128 deg)" in r
    c = Cusp(4318.142, math.radians(64.29), 3078.57)
    assert "critical_unlock_force=4318.14 N" in repr(c) and "(64.29 deg)" in repr(c)
    assert "retraction_moment=3078.57 N*m" in repr(c)
    s = UnlockSnap(5494.49, math.radians(36.61), math.radians(108.7))
    m, a, b = s                                           # still a tuple
    assert (m, a, b) == (s.retraction_moment, s.theta_ov_from, s.theta_ov_to)
    assert "retraction_moment=5494.49 N*m" in repr(s) and "(36.61 deg)" in repr(s) and "(108.7 deg)" in repr(s)
    case = UnlockCase(3500.0, "above_incomplete", [f], {}, math.radians(26.05), [s])
    text, rr = str(case), repr(case)
    assert "F_u = 3.5 kN" in text and "26.050 deg" in text and "snap at M_act = 5.4945 kN*m" in text
    assert "unlock_force=3500 N" in rr and "start_theta_ov=" in rr and "(26.05 deg)" in rr
    for cls in (UnlockCase, Fold, Cusp, UnlockSnap):
        assert "rad" in cls.__doc__, cls


@pytest.fixture(scope="module")
def case_3500(gear):
    """Fig. 7c's case (F_u = 3.5 kN: one snap), shared by the tests below."""
    from mlg_pin.analysis.unlock import unlock_case
    return unlock_case(gear, 3500.0)


def test_unlock_case_snaps_are_unlock_snaps(case_3500):
    from mlg_pin.analysis.unlock import UnlockSnap
    case = case_3500
    assert case.snaps and all(isinstance(s, UnlockSnap) for s in case.snaps)
    above = [f for f in case.folds if f.piece == "above" and f.kind == "max"]
    assert case.snaps[0].retraction_moment == pytest.approx(above[0].retraction_moment, rel=1e-9)
    assert case.snaps[0].theta_ov_from == pytest.approx(above[0].theta_ov, abs=1e-9)


def test_a_geometric_sensitivity_not_computed_names_gear_differentiating(gear):
    """critical_unlock(gear).sensitivity["l4"] was a bare KeyError('l4')."""
    from mlg_pin.analysis.unlock import critical_unlock
    from mlg_pin.errors import GearError
    c = critical_unlock(gear)
    with pytest.raises(KeyError) as exc:
        c.sensitivity["l4"]
    assert isinstance(exc.value, GearError) and "gear.differentiating(['l4'])" in str(exc.value)
    with pytest.raises(KeyError, match="gear.differentiating"):
        c.angle_sensitivity["side_stay_plane_angle"]
    # with it, the number is there, and it is d F_uc / d l4: central differences of two cold solves
    p = gear.parameter_vector()
    d = critical_unlock(gear.differentiating(["l4"]), p).sensitivity["l4"]
    h = 1e-4
    fd = (critical_unlock(gear, gear.parameter_vector(l4=0.3184 + h)).critical_unlock_force
          - critical_unlock(gear, gear.parameter_vector(l4=0.3184 - h)).critical_unlock_force) / (2 * h)
    assert d == pytest.approx(fd, rel=2e-3)


def test_branch_units_label_every_number_of_an_analysis_branch(gear, case_3500, tmp_path):
    """Branch files written by mlg analyze carried units: {} (those of mlg trace had them): the
    analysis' save_branches now labels them as trace does."""
    import types

    import continuation
    from mlg_pin.files import Staging
    from mlg_pin.report.branches import save_branches
    case = case_3500
    empty = types.SimpleNamespace(above_branch=None, below_branch=None, extension_branch=None)
    a = types.SimpleNamespace(cycle=empty, cases=[case], loci={}, hold_curves=[])
    st = Staging(str(tmp_path))
    names = save_branches(st, a, "", gear)
    assert names
    for n in names:
        br = continuation.Branch.load(st.path(n))
        assert br.units["M_act"] == "N*m" and br.units["F_u"] == "N" and br.units["k"] == "N/m"
        assert br.units["theta_ov"] == "rad" and br.units["theta1"] == "rad" and br.units["stop_angle"] == "rad"
        assert set(br.units) == set(br.param_names) | set(br.observables)


# ----------------------------------------------------------------------------- item 5: small API errors
def test_small_api_misuses_are_one_line_errors_of_the_package(gear):
    from mlg_pin.errors import GearError
    from mlg_pin.studies.spec import load_spec
    cases = [(lambda: Gear.load(123), "a gear file must be a path"),
             (lambda: Gear.load(xacro_args=["l4=0.3"]), "xacro_args must be a dict"),
             (lambda: Gear.load(XACRO, xacro_args="l4=0.3"), "xacro_args must be a dict"),
             (lambda: Gear.load(XACRO, xacro_args={"l4": [0.3]}), "is not a value"),
             (lambda: gear.differentiating(None), "is not a list of parameter names"),
             (lambda: gear.differentiating("l4"), "is not a list of parameter names"),
             (lambda: gear.differentiating(["l44"]), "unknown parameter 'l44'"),
             (lambda: load_spec(None, gear), "a spec must be the path of a TOML file")]
    for call, words in cases:
        with pytest.raises(GearError) as exc:
            call()
        assert words in str(exc.value) and "\n" not in str(exc.value), (words, exc.value)


def test_duplicate_link_names_are_one_line_without_urdfdom_noise(tmp_path):
    """urdfdom printed two C++ lines on stderr before the mlg: error: line."""
    import subprocess
    import sys
    text = open(URDF, encoding="utf-8").read()
    bad = tmp_path / "dup.urdf"
    bad.write_text(text.replace('<link name="side_stay_plane"/>',
                                '<link name="side_stay_plane"/>\n  <link name="side_stay_plane"/>', 1))
    r = subprocess.run([os.path.join(os.path.dirname(sys.executable), "mlg"), "info", "--urdf", str(bad)],
                       capture_output=True, text=True, timeout=120)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert "two <link>s are named 'side_stay_plane'" in lines[0]
