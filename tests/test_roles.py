"""Roles from the URDF: the analyses find the unlock force, the retraction moment, the stop, the
retracted angle and the lock spring by what the file's elements do, never by name; a file that
renames every parameter, or marks one of several actuators, runs the same code.  Units: one
table for the URDF reader and the command line."""
import math
import re

import pytest

from mlg_pin import Gear, GearFileError, bundled_urdf
from mlg_pin.cli import parse_overrides
from mlg_pin.model.description import parse_description


def _xml():
    with open(bundled_urdf()) as f:
        return f.read()


def _gear(xml):
    return Gear(parse_description(xml, "<edited>"))


def test_the_bundled_gear_declares_every_role():
    g = Gear.load()
    r = g.roles
    assert (r.unlock_force.name, r.retraction_moment.name, r.stop_angle.name, r.retracted_angle.name) == \
        ("F_u", "M_act", "stop_angle", "theta1_retracted")
    assert tuple(x.name for x in r.spring) == ("k", "l_u", "s_l")
    assert r.spring_upper_attachment.name == "s_u"
    assert set(g.affine_parameters) == {"k", "l_u", "F_u", "M_act"}
    assert r.retracted_angle.value(g.defaults) == pytest.approx(60 * math.pi / 180)


def test_renamed_parameters_follow_their_elements():
    xml = _xml()
    for old, new in (("F_u", "unlock_thrust"), ("M_act", "drive_torque"), ("stop_angle", "stop_min")):
        xml = re.sub(rf'"{old}"', f'"{new}"', xml)
    g = _gear(xml)
    assert g.roles.unlock_force.name == "unlock_thrust"
    assert g.roles.retraction_moment.name == "drive_torque"
    assert g.roles.stop_angle.name == "stop_min"
    # the statics use the roles: the default free parameter is the file's retraction moment
    x, p = g.static_state(30 * math.pi / 180, g.parameter_vector(unlock_thrust=2000.0))
    ref = Gear.load()
    _, pr = ref.static_state(30 * math.pi / 180, ref.parameter_vector(F_u=2000.0))
    assert p[g.param_index("drive_torque")] == pytest.approx(pr[ref.param_index("M_act")], rel=1e-12)


def test_one_of_two_actuators_is_marked_as_the_unlock_actuator():
    xml = _xml()
    extra = ('<mlg:parameter name="F_aux" value="0" unit="N"/>\n'
             '<mlg:actuator name="aux" force="F_aux" action="push">'
             '<mlg:end link="side_stay_upper" from="com" toward="side_stay_knee" distance="u_u"/>'
             '<mlg:end link="lock_link_lower" from="lock_knee" toward="lock_joint" distance="u_l"/>'
             '</mlg:actuator>\n</robot>')
    two = xml.replace("</robot>", extra)
    assert not _gear(two).roles.unlock_force.present            # two actuators, none marked
    marked = two.replace('<mlg:actuator name="unlock_actuator"', '<mlg:actuator name="unlock_actuator" role="unlock"')
    assert _gear(marked).roles.unlock_force.name == "F_u"
    both = marked.replace('<mlg:actuator name="aux"', '<mlg:actuator name="aux" role="unlock"')
    with pytest.raises(GearFileError, match="role=\"unlock\""):
        _gear(both)


def test_a_constant_role_cannot_be_varied_and_says_so():
    xml = _xml().replace('force="F_u"', 'force="250"')
    g = _gear(xml)
    assert g.roles.unlock_force.value(g.defaults) == 250.0
    with pytest.raises(GearFileError, match="the unlock force is the constant 250"):
        g.roles.unlock_force.name


def test_the_uplock_must_be_on_the_retraction_joint():
    xml = _xml().replace('<mlg:uplock joint="strut_hinge"', '<mlg:uplock joint="lock_knee"')
    with pytest.raises(GearFileError, match="uplock"):
        _gear(xml)


def test_without_an_uplock_the_retracted_angle_is_missing_in_one_line():
    xml = re.sub(r"<mlg:uplock[^>]*/>", "", _xml())
    g = _gear(xml)
    with pytest.raises(GearFileError, match="retracted strut angle"):
        g.roles.retracted_angle.value(g.defaults)


def test_one_units_table_for_the_file_and_the_command_line():
    # a parameter written in kN in the file is the same SI number as --set with kN
    xml = _xml().replace('<mlg:parameter name="F_u" value="0" unit="N"', '<mlg:parameter name="F_u" value="3.5" unit="kN"')
    g = _gear(xml)
    assert g.defaults[g.param_index("F_u")] == pytest.approx(3500.0)
    assert parse_overrides(["F_u=3.5kN"], g)["F_u"] == pytest.approx(3500.0)
    assert parse_overrides(["stop_angle=-8deg"], g)["stop_angle"] == pytest.approx(-8 * math.pi / 180)


def test_no_analysis_module_spells_a_parameter_name_of_the_bundled_gear():
    # analyses, design, viewer and the statics ask the model for roles: a quoted parameter name of
    # the bundled gear in their code would tie them to it (docstrings may use the paper's symbols)
    import ast
    import pathlib

    import mlg_pin
    names = set(Gear.load().param_names)
    root = pathlib.Path(mlg_pin.__file__).parent
    files = [*root.glob("analysis/*.py"), *root.glob("design/*.py"), *root.glob("viewer/*.py"),
             root / "model" / "statics.py", root / "model" / "protocol.py"]
    found = []
    for f in files:
        tree = ast.parse(f.read_text())
        docstrings = {id(n.body[0].value) for n in ast.walk(tree)
                      if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef)) and n.body
                      and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and node.value in names and id(node) not in docstrings:
                found.append(f"{f.relative_to(root)}:{node.lineno}: {node.value!r}")
    assert not found, found


def test_the_branch_observables_are_named_in_one_place():
    # a branch's over-centre and strut angles are read by the names the equilibrium problem gives
    # them (``analysis.problems.OVERCENTRE`` / ``RETRACTION``), never by a string literal elsewhere
    # in the analyses or the design
    import ast
    import pathlib

    import mlg_pin
    from mlg_pin.analysis.problems import OVERCENTRE, RETRACTION
    root = pathlib.Path(mlg_pin.__file__).parent
    found = []
    for f in [*root.glob("analysis/*.py"), *root.glob("design/*.py")]:
        if f.name == "problems.py":
            continue
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Constant) and node.value in (OVERCENTRE, RETRACTION):
                found.append(f"{f.relative_to(root)}:{node.lineno}: {node.value!r}")
    assert not found, found
