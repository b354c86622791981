"""Locked states in the gear file (issue 22 item 2): ``<mlg:locked_state>`` elements, the implicit
ones of a file without them (the main gear: its down-lock on the one stop, its up-lock catch), the
default one the analyses take, gravity's load factor, and a one-line GearFileError for each way
the elements can be wrong."""
import math

import numpy as np

import pytest

from mlg_pin import GearFileError, bundled_urdf
from mlg_pin.model.description import parse_description


def _xml():
    with open(bundled_urdf()) as f:
        return f.read()


#: the main gear with two explicit locked states on its one stop, the second near a retracted angle
TWO = ('<mlg:parameter name="theta1_up" value="100" unit="deg"/>\n'
       '<mlg:parameter name="n" value="1" unit="1"/>\n'
       '<mlg:locked_state name="down" stop="lock_link_stop" near="0" unlocks_toward="retraction"/>\n'
       '<mlg:locked_state name="up" stop="lock_link_stop" near="theta1_up" unlocks_toward="extension"/>\n')


def _with(extra, xml=None):
    return parse_description((xml or _xml()).replace("</robot>", extra + "</robot>"), "<edited>")


def test_the_main_gear_has_its_down_lock_and_its_catch_implicitly():
    d = parse_description(_xml(), "<main>")
    assert list(d.locked_states) == ["down_lock", "up_lock"]
    down, up = d.locked_states["down_lock"], d.locked_states["up_lock"]
    assert (down.kind, down.stop.name, down.near.resolve({}), down.unlocks_toward, down.implicit) == \
        ("lock_links", "lock_link_stop", 0.0, "retraction", True)
    assert down.moment_sign == 1.0
    assert (up.kind, up.stop, up.near, up.angle.parameter, up.unlocks_toward, up.implicit) == \
        ("catch", None, None, "theta1_retracted", "extension", True)
    assert d.default_locked_state is down and d.locked_state() is down and d.locked_state("up_lock") is up
    assert d.gravity_load_factor is None
    assert d.roles.stop_angle.parameter == "stop_angle"


def test_without_an_uplock_the_main_gear_has_only_its_down_lock():
    xml = _xml()
    start = xml.index("<mlg:uplock")
    d = parse_description(xml[:start] + xml[xml.index("/>", start) + 2:], "<no uplock>")
    assert list(d.locked_states) == ["down_lock"]


def test_explicit_locked_states_replace_the_implicit_ones_in_file_order():
    d = _with(TWO)
    assert list(d.locked_states) == ["down", "up"]
    up = d.locked_states["up"]
    assert (up.kind, up.stop.name, up.near.parameter, up.unlocks_toward, up.implicit, up.moment_sign) == \
        ("lock_links", "lock_link_stop", "theta1_up", "extension", False, -1.0)
    assert up.near.resolve(d.parameter_values()) == pytest.approx(100 * math.pi / 180, rel=1e-15)
    assert d.default_locked_state.name == "down"


def test_the_default_is_the_first_lock_link_state_and_its_stop_is_the_stop_role():
    xml = _xml().replace('<mlg:stop name="lock_link_stop" coordinate="overcentre_angle" lower="stop_angle"/>',
                         '<mlg:stop name="lock_link_stop" coordinate="overcentre_angle" lower="stop_angle"/>'
                         '<mlg:parameter name="stop_up" value="-5" unit="deg"/>'
                         '<mlg:stop name="up_stop" coordinate="overcentre_angle" lower="stop_up"/>')
    with pytest.raises(GearFileError, match="2 <mlg:stop> elements and no <mlg:locked_state>"):
        parse_description(xml, "<two stops>")
    d = _with(TWO.replace('name="down" stop="lock_link_stop"', 'name="down" stop="up_stop"'), xml)
    assert d.locked_state().stop.name == "up_stop"
    assert d.roles.stop_angle.parameter == "stop_up"


def test_the_load_factor_is_a_number_or_a_dimensionless_parameter():
    xml = _xml().replace('<mlg:gravity xyz="0 0 9.81"/>', '<mlg:gravity xyz="0 0 9.81" load_factor="n"/>')
    d = _with(TWO, xml)
    assert d.gravity_load_factor.parameter == "n"
    d = parse_description(xml.replace('load_factor="n"', 'load_factor="1.5"'), "<const>")
    assert d.gravity_load_factor.resolve({}) == 1.5
    with pytest.raises(GearFileError, match="load_factor names 'stop_angle', a parameter in deg; a load "
                                            "factor is dimensionless"):
        parse_description(xml.replace('load_factor="n"', 'load_factor="stop_angle"'), "<angle>")
    with pytest.raises(GearFileError, match="names parameter 'nn' that the URDF does not define"):
        parse_description(xml.replace('load_factor="n"', 'load_factor="nn"'), "<unknown>")


@pytest.mark.parametrize("edit, message", [
    (('stop="lock_link_stop" near="theta1_up"', 'stop="top_stop" near="theta1_up"'),
     r"<mlg:locked_state up>: stop 'top_stop' is not an <mlg:stop> of the gear \(it has: lock_link_stop\)"),
    (('unlocks_toward="extension"', 'unlocks_toward="up"'),
     r"<mlg:locked_state up>: unlocks_toward must be 'retraction' or 'extension', not 'up'"),
    (('name="up"', 'name="down"'), r"<mlg:locked_state down>: defined twice"),
    (('near="theta1_up"', 'near="s_l"'),
     r"<mlg:locked_state up>: near names 's_l', a parameter in m, not an angle of the retraction joint"),
    (('near="theta1_up"', 'near="theta9"'),
     r"<mlg:locked_state up>: 'near' names parameter 'theta9' that the URDF does not define"),
    (('near="theta1_up" ', ''), r"<mlg:locked_state up>.*near"),
    (('stop="lock_link_stop" near="0"', 'near="0"'), r"<mlg:locked_state down>.*stop"),
])
def test_a_wrong_locked_state_is_one_line_naming_it(edit, message):
    with pytest.raises(GearFileError, match=message) as err:
        _with(TWO.replace(*edit))
    assert "\n" not in str(err.value)


def test_a_locked_state_needs_a_stop_and_a_retraction_joint():
    xml = _xml().replace('<mlg:stop name="lock_link_stop" coordinate="overcentre_angle" lower="stop_angle"/>', "")
    with pytest.raises(GearFileError, match=r"<mlg:locked_state down>: the gear has no <mlg:stop>"):
        _with(TWO, xml)
    xml = _xml().replace('<mlg:joint_moment name="retraction_actuator" joint="strut_hinge" moment="M_act"/>', "")
    xml = xml.replace('<mlg:uplock joint="strut_hinge" angle="theta1_retracted"/>', "")
    with pytest.raises(GearFileError, match=r"<mlg:locked_state down>: 'near' is an angle of the retraction "
                                            r"joint, and the gear has no retraction moment"):
        _with(TWO, xml)


def test_a_locked_state_is_asked_for_by_name_in_one_line():
    d = _with(TWO)
    with pytest.raises(GearFileError, match=r"no locked state 'down_lock' \(the gear has: down, up\)"):
        d.locked_state("down_lock")
    xml = _xml().replace('<mlg:stop name="lock_link_stop" coordinate="overcentre_angle" lower="stop_angle"/>', "")
    d = parse_description(xml, "<no stop>")
    assert list(d.locked_states) == ["up_lock"] and d.default_locked_state is None
    with pytest.raises(GearFileError, match=r"no locked state of its lock links .*its locked states: up_lock"):
        d.locked_state()


# --- the load factor in the exact model -----------------------------------------------------------
def _loaded_gear():
    from mlg_pin import Gear
    xml = _xml().replace('<mlg:gravity xyz="0 0 9.81"/>', '<mlg:gravity xyz="0 0 9.81" load_factor="n"/>')
    return Gear(_with('<mlg:parameter name="n" value="1" unit="1"/>\n', xml))


def _state(gear, deg=40.0):
    x, _ = gear.static_state(math.radians(deg), gear.defaults)
    return x


def test_at_load_factor_one_the_equations_are_the_file_without_one_bit_for_bit():
    from mlg_pin import Gear
    g, ref = _loaded_gear(), Gear.load()
    x = _state(ref)
    p = g.defaults
    F, Jx, Jp = g.residual_and_jacobian(x, p)
    Fr, Jxr, Jpr = ref.residual_and_jacobian(x, ref.defaults)
    assert np.array_equal(F, Fr) and np.array_equal(Jx, Jxr)
    i = g.param_index("n")
    assert np.array_equal(np.delete(Jp, i, axis=1), Jpr, equal_nan=True)     # (NaN: geometric columns)
    assert g.potential_energy(x[: g.nq], p) == ref.potential_energy(x[: ref.nq], ref.defaults)


def test_gravity_is_linear_in_the_load_factor_and_its_column_is_exact():
    g = _loaded_gear()
    x = _state(g)
    i = g.param_index("n")
    F = {n: g.residual(x, g.parameter_vector(n=n)) for n in (0.0, 1.0, 2.5)}
    np.testing.assert_allclose(F[2.5] - F[0.0], 2.5 * (F[1.0] - F[0.0]), rtol=0, atol=1e-9)
    for n in (0.0, 2.5):                      # (at n = 0 the column is computed apart)
        p = g.parameter_vector(n=n)
        _, Jx, Jp = g.residual_and_jacobian(x, p)
        h = 1e-4
        fd = (g.residual(x, g.parameter_vector(n=n + h)) - g.residual(x, g.parameter_vector(n=n - h))) / (2 * h)
        np.testing.assert_allclose(Jp[:, i], fd, rtol=1e-7, atol=1e-7)
        np.testing.assert_allclose(Jp[:, i], F[1.0] - F[0.0], rtol=1e-12, atol=1e-9)
        # dF/dx at n: central differences in each state component
        for k in range(g.nx):
            e = np.zeros(g.nx)
            e[k] = 1e-6 * (1.0 if k < g.nq else max(1.0, abs(x[k])))
            col = (g.residual(x + e, p) - g.residual(x - e, p)) / (2 * e[k])
            np.testing.assert_allclose(Jx[:, k], col, rtol=1e-5, atol=1e-4)


def test_the_potential_energy_scales_its_gravity_with_the_load_factor():
    g = _loaded_gear()
    q = _state(g)[: g.nq]
    V = [g.potential_energy(q, g.parameter_vector(n=n)) for n in (0.0, 1.0, 3.0)]
    assert V[2] - V[0] == pytest.approx(3.0 * (V[1] - V[0]), rel=1e-12)


def test_the_paper_formulation_refuses_a_load_factor():
    from mlg_pin import PaperModel
    with pytest.raises(GearFileError, match="the paper's formulation has no gravity load factor"):
        PaperModel(_loaded_gear().description)


def test_a_geometric_column_sees_the_load_factor():
    g = _loaded_gear().differentiating(["l4"])
    x = _state(g)
    p = g.parameter_vector(n=2.0)
    _, _, Jp = g.residual_and_jacobian(x, p)
    i, h = g.param_index("l4"), 1e-6
    up, down = p.copy(), p.copy()
    up[i] += h
    down[i] -= h
    fd = (g.residual(x, up) - g.residual(x, down)) / (2 * h)
    np.testing.assert_allclose(Jp[: g.nq, i], fd[: g.nq], rtol=1e-5, atol=1e-3)
