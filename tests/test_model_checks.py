"""The models refuse what they cannot honestly solve: a planar loop that is no longer planar, a
URDF whose numbers Pinocchio would silently drop, and API arguments that are not finite or of
the wrong shape.  Each refusal is one GearError line that names the problem; the facts behind
it (gaps, masses) are checked against independent computations."""
import math
import re
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from mlg_pin import Gear, GearError, GearFileError, PaperModel, ParameterError, bundled_urdf
from mlg_pin.errors import AssemblyError, InputError, PlanarityError
from mlg_pin.model import statics
from mlg_pin.model.description import parse_description
from mlg_pin.model.points import PLANAR_GAP_TOL
from mlg_pin.report.info import model_summary

DEG = math.pi / 180
XML = open(bundled_urdf(), encoding="utf-8").read()
PLANAR = bundled_urdf().replace("mlg.urdf", "planar_overcentre.urdf")
H_ON_STRUT = '<link2 link="strut" xyz="-0.1132 0.0222 0.2739"'
KNEE_XYZ = re.search(r'<joint name="side_stay_knee".*?<origin xyz="([^"]+)"', XML, re.S).group(1)
KNEE_ORIGIN = f'<origin xyz="{KNEE_XYZ}"'
STRUT_IXX = re.search(r'<link name="strut">.*?ixx="([^"]+)"', XML, re.S).group(1)
LOCK_NORMAL = np.array([0.8979357, -0.2080113, 0.3878694])   # the lock knee's axis, zero pose


def _one_line(exc) -> str:
    msg = str(exc.value)
    assert "\n" not in msg and len(msg) < 400, msg
    assert isinstance(exc.value, GearError)
    return msg


def _assert_refused(path, words) -> None:
    """Loading ``path`` fails with one line that names the file first, then every one of ``words``."""
    with pytest.raises(GearFileError) as e:
        Gear.load(path)
    msg = _one_line(e)
    assert msg.startswith(path + ": ")
    for w in words:
        assert w in msg, (w, msg)


def _write(tmp_path, xml, name="edited.urdf"):
    path = tmp_path / name
    path.write_text(xml, encoding="utf-8")
    return str(path)


def _loop_distances(gear, q):
    """Each loop's 3-D distance between its two points, by Pinocchio's frame placements and the
    loop's xyz as written in the file (not through the model's batched point maps)."""
    m = gear.model
    d = m.createData()
    pin.forwardKinematics(m, d, q)
    pin.updateFramePlacements(m, d)
    out = {}
    for lj in ET.fromstring(gear.description.xml).findall("loop_joint"):
        ends = []
        for tag in ("link1", "link2"):
            e = lj.find(tag)
            f = m.getFrameId(e.get("link"), pin.FrameType.BODY)
            ends.append(d.oMf[f].act(np.array(e.get("xyz").split(), float)))
        out[lj.get("name")] = float(np.linalg.norm(ends[0] - ends[1]))
    return out


def _reported_gap(msg: str) -> float:
    return float(re.search(r"component is ([0-9.e+-]+) m", msg).group(1))


def _h_moved(offset) -> str:
    """The bundled gear with H's point on the strut moved by ``offset`` (m, world = strut frame at
    theta1 = 0)."""
    h = np.array(H_ON_STRUT.split('xyz="')[1].rstrip('"').split(), float) + offset
    assert H_ON_STRUT in XML
    return XML.replace(H_ON_STRUT, '<link2 link="strut" xyz="{}"'.format(" ".join(f"{v:.7f}" for v in h)))


# ------------------------------------------------------------------ 1. planar closures
@pytest.mark.parametrize("path", [bundled_urdf(), PLANAR], ids=["mlg", "planar_overcentre"])
def test_bundled_gears_stay_planar_within_the_tolerance_over_their_reachable_range(path):
    gear = Gear.load(path)
    planar = [cl.name for cl in gear.closures if cl.basis is not None]
    worst = 0.0
    q = None
    for t in np.linspace(-150, 150, 31) * DEG:
        try:
            q = gear.assemble(theta_ov=float(t), seed=q)
        except AssemblyError:
            q = None
            continue
        dist = _loop_distances(gear, q)
        worst = max(worst, *(dist[n] for n in planar))
        # the model's own account of the gaps is the independent 3-D distance
        for cl, d3, dropped in gear.closure_gaps(q):
            assert d3 == pytest.approx(dist[cl.name], abs=1e-12)
            if dropped is not None:
                assert abs(dropped) == pytest.approx(d3, rel=1e-6, abs=1e-12)
    assert 0.0 < worst < PLANAR_GAP_TOL


@pytest.mark.parametrize("case", ["knee_1mm", "H_10mm_off_plane"])
def test_geometry_broken_out_of_plane_is_refused_naming_loop_H_and_its_gap(case, tmp_path):
    if case == "knee_1mm":        # side-stay knee origin 1 mm along x: 0.15 mm out of the plane
        assert KNEE_ORIGIN in XML
        x, y, z = (float(v) for v in KNEE_XYZ.split())
        xml = XML.replace(KNEE_ORIGIN, f'<origin xyz="{x + 1e-3!r} {y!r} {z!r}"')
    else:
        xml = _h_moved(0.010 * LOCK_NORMAL)
    path = _write(tmp_path, xml)
    with pytest.raises(PlanarityError) as e:
        Gear.load(path)
    msg = _one_line(e)
    assert path in msg and "loop 'H'" in msg and "no longer planar" in msg
    # the reported gap is the 3-D distance of H's two points at the state it names, here the
    # zero pose closed with the knee at 0 (theta_ov = theta_ov_ref)
    theta = float(re.search(r"theta_ov = ([-0-9.]+) deg", msg).group(1)) * DEG
    gear = _unchecked(xml, path)
    q = gear._assemble(gear.theta_ov_ref, None, None, None, 1e-12, 50)
    assert gear.overcentre_angle(q) == pytest.approx(theta, abs=0.01 * DEG)
    assert _reported_gap(msg) == pytest.approx(_loop_distances(gear, q)["H"], rel=0.01)
    assert _reported_gap(msg) > (1e-4 if case == "knee_1mm" else 8e-3)


def _unchecked(xml, path="edited.urdf"):
    """A Gear built without the load-time planarity check, to measure what the check refuses."""
    class Unchecked(Gear):
        def _check_planar_at_load(self):
            pass
    return Unchecked(parse_description(xml, path))


def test_a_gap_that_opens_with_the_strut_angle_is_refused_where_it_exceeds_the_tolerance():
    # H moved 1 mm within the lock links' plane but off the line OB: planar with the gear down,
    # 3.8e-4 m out of plane at theta1 = 36 deg.  Loads, assembles down-locked, then refuses.
    normal = LOCK_NORMAL / np.linalg.norm(LOCK_NORMAL)
    ob = np.array([-0.6717, 0.1318, 1.6257])
    xml = _h_moved(1e-3 * np.cross(normal, ob / np.linalg.norm(ob)))
    gear = Gear(parse_description(xml, "edited.urdf"))
    p = gear.defaults
    q = gear.assemble(theta_ov=-10 * DEG)
    assert _loop_distances(gear, q)["H"] < PLANAR_GAP_TOL
    x_stop = statics.stop_state(gear, p).x
    assert _loop_distances(gear, x_stop[: gear.nq])["H"] < PLANAR_GAP_TOL

    far = -140 * DEG
    with pytest.raises(PlanarityError) as e:
        gear.assemble(theta_ov=far)
    msg = _one_line(e)
    assert "loop 'H'" in msg and "theta_ov = -140.00 deg" in msg
    q_far = gear._assemble(far, None, None, None, 1e-12, 50)
    assert np.linalg.norm(gear.closure_error(q_far)) < 1e-10      # the kept equations do close
    assert _reported_gap(msg) == pytest.approx(_loop_distances(gear, q_far)["H"], rel=0.01)
    assert _reported_gap(msg) > 3e-4

    # every solver that hands out a state refuses it, and a search does not skip it
    with pytest.raises(PlanarityError):
        gear.static_state(far, p)
    with pytest.raises(PlanarityError):
        statics.holding_moment(gear, far, p)
    with pytest.raises(PlanarityError):
        statics.stop_state(gear, p, far)
    with pytest.raises(PlanarityError):
        statics.equilibria(gear, p, -150 * DEG, -130 * DEG, n=5)
    # Newton on the full equations from the static state there (forces and the retraction
    # moment that holds it, solved at the unchecked configuration) converges, then refuses
    iM = gear.roles.retraction_moment.index
    p0 = p.copy()
    p0[iM] = 0.0
    sol = statics._force_balance(gear, q_far, p0, iM, "M_act")
    pM = p0.copy()
    pM[iM] = sol[-1]
    x0 = np.concatenate([q_far, sol[:-1]])
    assert np.linalg.norm(gear.residual(x0, pM)[gear.force_rows]) < 1e-6 * np.abs(sol).max()
    with pytest.raises(PlanarityError) as e:
        gear.solve_equilibrium(x0, pM)
    assert "solve_equilibrium" in _one_line(e)


def test_info_shows_each_loops_gap_as_the_3d_distance_of_its_points():
    gear = Gear.load()
    p = gear.defaults
    text = model_summary(gear, p)
    lines = {m.group(1): m.group(2) for m in re.finditer(r"^\s+(\w+): \w+ <-> \w+.*\n\s+gap \(3-D[^:]*: (.*)$",
                                                         text, re.M)}
    assert set(lines) == {"B", "H"}
    stop = gear.assemble(theta_ov=gear.roles.stop_angle.value(p))
    uplock = gear.assemble(theta1=gear.roles.retracted_angle.value(p), mode="above")
    want = [_loop_distances(gear, stop), _loop_distances(gear, uplock)]
    for name, line in lines.items():
        got = [float(v) for v in re.findall(r"([0-9.e+-]+) m at", line)]
        assert len(got) == 2
        for g, w in zip(got, want):
            assert g == pytest.approx(w[name], rel=0.06, abs=1e-15)
    assert "-10 deg (the stop)" in lines["H"] and "60 deg (the up-lock)" in lines["H"]
    assert f"tolerance on this dropped component {PLANAR_GAP_TOL:.0e} m" in lines["H"]
    assert "EXCEEDED" not in text


def test_info_flags_a_gear_that_leaves_its_plane_at_the_up_lock():
    normal = LOCK_NORMAL / np.linalg.norm(LOCK_NORMAL)
    ob = np.array([-0.6717, 0.1318, 1.6257])
    gear = Gear(parse_description(_h_moved(1e-3 * np.cross(normal, ob / np.linalg.norm(ob))), "edited.urdf"))
    text = model_summary(gear, gear.defaults)
    assert re.search(r"^\s+gap .* m at theta1 = 60 deg \(the up-lock\).*EXCEEDED", text, re.M)


# ------------------------------------------------------------------ 2. what Pinocchio would drop
STRUT_INERTIAL = ('<mass value="1300.278"/>\n      '
                  f'<inertia ixx="{STRUT_IXX}" ixy="0" ixz="0" iyy="{STRUT_IXX}" iyz="0" izz="0"/>')


@pytest.mark.parametrize("edit, words", [
    (('value="1300.278"', 'value="inf"'), ["link 'strut' <mass>", "'inf'", "finite"]),
    (('value="1300.278"', 'value="nan"'), ["link 'strut' <mass>", "'nan'", "finite"]),
    (('value="1300.278"', 'value="1e400"'), ["link 'strut' <mass>", "finite"]),
    (('value="1300.278"', 'value="1_300.278"'), ["link 'strut' <mass>", "'1_300.278'"]),
    (('value="1300.278"', 'value="-1300.278"'), ["link 'strut' <mass>", "> 0"]),
    (('value="1300.278"', 'value="0"'), ["link 'strut' <mass>", "> 0"]),
    ((f'ixx="{STRUT_IXX}"', 'ixx="nan"'), ["link 'strut' <inertia>", "ixx 'nan'"]),
    ((f'ixx="{STRUT_IXX}"', 'ixx="-5"'), ["link 'strut' <inertia>", "ixx = -5 is negative"]),
    (('ixy="0"', 'ixy="2000"'), ["link 'strut' <inertia>", "not positive semi-definite"]),
    (('izz="0"', 'izz="4000"'), ["link 'strut' <inertia>", "triangle inequality"]),
    ((f'ixx="{STRUT_IXX}" ', ''), ["link 'strut' <inertia>", "'ixx'"]),
    ((STRUT_INERTIAL, '<mass value="1300.278"/>'), ["link 'strut' <inertial>", "<inertia"]),
    ((STRUT_INERTIAL, f'<inertia ixx="{STRUT_IXX}" ixy="0" ixz="0" iyy="{STRUT_IXX}" iyz="0" izz="0"/>'),
     ["link 'strut' <inertial>", "<mass"]),
])
def test_inertials_pinocchio_would_drop_or_accept_wrongly_are_refused(edit, words, tmp_path):
    strut = XML[XML.index('<link name="strut">'): XML.index("</link>", XML.index('<link name="strut">'))]
    assert edit[0] in strut
    path = _write(tmp_path, XML.replace(strut, strut.replace(edit[0], edit[1])))
    _assert_refused(path, words)


def test_the_bundled_inertias_pass_the_tensor_checks_and_match_pinocchios_masses():
    for path in (bundled_urdf(), PLANAR):
        gear = Gear.load(path)
        total = sum(li.mass for li in gear.description.links.values())
        assert sum(i.mass for i in gear.model.inertias) == pytest.approx(total, rel=1e-12)


def test_a_mass_pinocchio_dropped_is_caught_by_the_cross_check():
    # what urdfdom refuses and drops, whatever the reason, must not become a 0 kg strut: give
    # Pinocchio a file whose strut inertial it cannot parse, behind a description that reads it
    desc = parse_description(XML, "edited.urdf")
    desc.xml = XML.replace('<mass value="1300.278"/>', '<mass value="1300.278kg"/>')
    with pytest.raises(GearFileError) as e:
        Gear(desc)
    msg = _one_line(e)
    assert "strut" in msg and "1300.28 kg" in msg and "dropped an <inertial>" in msg
    model = pin.buildModelFromXML(desc.xml)          # the fact behind it: Pinocchio's 0 kg
    assert model.inertias[model.frames[model.getFrameId("strut")].parentJoint].mass == 0.0


@pytest.mark.parametrize("edit, words", [
    (('name="k" value="6000" unit="N/m" min="0"', 'name="k" value="6000" unit="N/m" min="nan"'),
     ["<mlg:parameter k>", "min 'nan'"]),
    (('name="k" value="6000" unit="N/m" min="0"', 'name="k" value="6000" unit="N/m" min="-inf"'),
     ["<mlg:parameter k>", "min '-inf'"]),
    (('stiffness="k" free_length="l_u"', 'stiffness="nan" free_length="l_u"'),
     ["<mlg:spring lock_spring>", "'stiffness' = 'nan'"]),
    (('toward="lock_knee" distance="s_l"', 'toward="lock_knee" distance="inf"'),
     ["<mlg:spring lock_spring> end 2", "'distance' = 'inf'"]),
    (('joint="strut_hinge" moment="M_act"', 'joint="strut_hinge" moment="-inf"'),
     ["<mlg:joint_moment retraction_actuator>", "'moment'"]),
    (('lower="stop_angle"', 'lower="NaN"'), ["<mlg:stop lock_link_stop>", "'lower' = 'NaN'"]),
])
def test_non_finite_numbers_in_mlg_elements_are_refused(edit, words, tmp_path):
    assert edit[0] in XML
    path = _write(tmp_path, XML.replace(edit[0], edit[1]))
    _assert_refused(path, words)


def test_a_non_utf8_urdf_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "latin1.urdf"
    path.write_bytes(XML.replace("<robot ", "<!-- Entwurf für den Fahrwerk -->\n<robot ", 1).encode("latin-1"))
    with pytest.raises(GearFileError) as e:
        Gear.load(path)
    msg = _one_line(e)
    assert str(path) in msg and "UTF-8" in msg and "0xfc" in msg


# ------------------------------------------------------------------ 3. API arguments
NAN, INF = float("nan"), float("inf")


@pytest.fixture(scope="module", params=["exact", "paper"])
def model(request):
    m = Gear.load() if request.param == "exact" else PaperModel.load()
    x, p = m.static_state(-17 * DEG, m.defaults)
    return m, x, p


def _calls(m, x, p):
    q = x[: m.nq]
    nanx = x.copy()
    nanx[2] = NAN
    pnan = p.copy()
    pnan[m.param_index("F_u")] = NAN
    calls = [
        ("assemble(theta_ov=nan)", lambda: m.assemble(theta_ov=NAN), "theta_ov"),
        ("assemble(theta_ov=inf)", lambda: m.assemble(theta_ov=INF), "theta_ov"),
        ("assemble(max_iter=0)", lambda: m.assemble(theta_ov=-0.2, max_iter=0), "max_iter"),
        ("assemble(tol=0)", lambda: m.assemble(theta_ov=-0.2, tol=0.0), "tol"),
        ("assemble(seed short)", lambda: m.assemble(theta_ov=-0.2, seed=q[:2]), "seed"),
        ("static_state(nan)", lambda: m.static_state(NAN, p), "theta_ov"),
        ("static_state(-inf)", lambda: m.static_state(-INF, p), "theta_ov"),
        ("static_state(p short)", lambda: m.static_state(-0.2, p[:3]), "p has shape (3,)"),
        ("static_state(p nan)", lambda: m.static_state(-0.2, pnan), "'F_u'"),
        ("static_state(seed nan)", lambda: m.static_state(-0.2, p, seed=nanx), "seed[2]"),
        ("static_state(free=3)", lambda: m.static_state(-0.2, p, free=3), "unknown parameter"),
        ("solve_equilibrium(max_iter=0)", lambda: m.solve_equilibrium(x, p, max_iter=0), "max_iter"),
        ("solve_equilibrium(max_iter=2.5)", lambda: m.solve_equilibrium(x, p, max_iter=2.5), "max_iter"),
        ("solve_equilibrium(tol=nan)", lambda: m.solve_equilibrium(x, p, tol=NAN), "tol"),
        ("solve_equilibrium(x0 nan)", lambda: m.solve_equilibrium(nanx, p), "x0[2]"),
        ("solve_equilibrium(x0 short)", lambda: m.solve_equilibrium(x[:3], p), "x0"),
        ("residual(p[:3])", lambda: m.residual(x, p[:3]), "p has length 3"),
        ("residual(p=[1.0])", lambda: m.residual(x, [1.0]), "p has length 1"),
        ("residual(x[:3])", lambda: m.residual(x[:3], p), "x has length 3"),
        ("jacobian(p[:3])", lambda: m.jacobian(x, p[:3]), "p has length 3"),
        ("residual_and_jacobian(x long)", lambda: m.residual_and_jacobian(np.append(x, 0.0), p), "x has length"),
        ("residual(x nan)", lambda: m.residual(nanx, p), "x[2]"),
        ("parameter_vector(k=nan)", lambda: m.parameter_vector(k=NAN), "'k'"),
        ("parameter_vector(k=inf)", lambda: m.parameter_vector(k=INF), "'k'"),
        ("parameter_vector(k='six')", lambda: m.parameter_vector(k="six"), "'k'"),
        ("parameter_vector(base short)", lambda: m.parameter_vector(base=p[:3], k=1.0), "base"),
        ("check_parameters(list)", lambda: m.check_parameters([1.0, 2.0]), "shape (2,)"),
        ("stop_state(angle nan)", lambda: m.stop_state(p, NAN), "angle"),
        ("stop_state(p short)", lambda: m.stop_state(p[:3]), "p has shape"),
        ("reduced_stiffness(p short)", lambda: m.reduced_stiffness(x, p[:3]), "p has shape"),
        ("holding_moment(inf)", lambda: statics.holding_moment(m, INF, p), "theta_ov"),
        ("equilibria(lo nan)", lambda: statics.equilibria(m, p, NAN, 0.0), "lo"),
        ("equilibria(lo > hi)", lambda: statics.equilibria(m, p, 0.5, -0.5), "lo < hi"),
        ("equilibria(n=0)", lambda: statics.equilibria(m, p, -0.5, 0.5, n=0), "n (grid points)"),
        ("equilibria(theta1_max nan)", lambda: statics.equilibria(m, p, -0.5, 0.5, theta1_max=NAN), "theta1_max"),
        ("stable_equilibrium(pick)", lambda: statics.stable_equilibrium(m, p, -0.5, 0.5, pick="best"), "pick"),
        ("tangent(x nan)", lambda: statics.tangent(m, nanx, p), "x[2]"),
        ("configuration_tangent(q short)", lambda: statics.configuration_tangent(m, q[:2]), "q"),
        ("retraction_slope(q nan)", lambda: statics.retraction_slope(m, nanx), "q[2]"),
        ("stop_angle(p short)", lambda: statics.stop_angle(m, p[:3]), "p has shape"),
        ("overcentre_angle(short)", lambda: m.overcentre_angle(x[:2]), "overcentre_angle"),
        ("retraction_angle(nan)", lambda: m.retraction_angle(np.full(m.nx, NAN)), "retraction_angle"),
    ]
    if isinstance(m, Gear):
        calls += [
            ("assemble(theta1=nan)", lambda: m.assemble(theta1=NAN, mode="above"), "theta1"),
            ("assemble(both)", lambda: m.assemble(theta_ov=0.1, theta1=0.1), "exactly one"),
            ("closure_error(short)", lambda: m.closure_error(q[:2]), "closure_error: q"),
            ("closure_equations(nan)", lambda: m.closure_equations(nanx), "q[2]"),
            ("closure_gaps(nan)", lambda: m.closure_gaps(nanx), "q[2]"),
            ("potential_energy(nan)", lambda: m.potential_energy(nanx, p), "q[2]"),
            ("element_points(p short)", lambda: m.element_points(q, p[:3]), "p has shape"),
            ("with_overcentre_angle(nan)", lambda: m.with_overcentre_angle(q, NAN), "theta_ov"),
            ("q_index(unknown)", lambda: m.q_index("strut_hing"), "'strut_hing'"),
            ("check_planarity(short)", lambda: m.check_planarity(q[:1], "x"), "q"),
        ]
    return calls


def test_every_entry_point_refuses_non_finite_or_wrong_shape_input_naming_it(model):
    m, x, p = model
    for what, call, named in _calls(m, x, p):
        with pytest.raises(GearError) as e:
            call()
        msg = _one_line(e)
        assert isinstance(e.value, (InputError, ParameterError, AssemblyError)), (what, type(e.value), msg)
        assert named in msg, (what, msg)
    # nothing was left half-done: the same model still solves
    x2, _ = m.static_state(-17 * DEG, m.defaults)
    assert np.allclose(x2, x, rtol=0, atol=1e-9 * max(1.0, np.abs(x).max()))


def test_the_equations_check_lengths_up_front_and_name_a_non_finite_input_after(model):
    m, x, p = model
    with pytest.raises(InputError):          # a 1-vector p used to fill every parameter
        m.residual(x, p[:1])
    bad = p.copy()
    bad[m.param_index("k")] = INF
    with pytest.raises(AssemblyError) as e:  # (as before: the equations are not finite) and now which input
        m.residual(x, bad)
    assert "'k'" in _one_line(e)


# --------------------------------------------------------------------------- visuals and materials
# urdfdom prints an error for a shape or colour it cannot read and builds the model without it;
# the viewer would then draw a link without its body, or in a clamped colour.
@pytest.mark.parametrize("edit, words", [
    (('radius="0.03" length="0.5115"', 'length="0.5115"'), "<cylinder>: missing attribute 'radius'"),
    (('radius="0.03"', 'radius="nan"'), "radius 'nan' is not a finite number"),
    (('radius="0.03"', 'radius="-0.03"'), "must be > 0 m"),
    (('<geometry><cylinder radius="0.03"', '<geometry><cone radius="0.03"'), "unknown shape <cone>"),
    (('rgba="', 'rgba="2 '), "rgba"),
])
def test_visuals_and_colours_urdfdom_would_drop_are_refused(edit, words):
    old, new = edit
    assert old in XML
    with pytest.raises(GearFileError) as e:
        parse_description(XML.replace(old, new, 1), "edited.urdf")
    msg = _one_line(e)
    assert msg.startswith("edited.urdf: ") and words in msg


def test_a_parameter_without_a_value_says_so():
    xml = re.sub(r'(<mlg:parameter name="l_u") value="[^"]*"', r"\1", XML)
    with pytest.raises(GearFileError) as e:
        parse_description(xml, "edited.urdf")
    assert "<mlg:parameter l_u>: missing attribute 'value'" in _one_line(e)
