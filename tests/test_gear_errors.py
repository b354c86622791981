"""Bad input gets one clear line that names the problem, never a deep traceback or a NaN."""
import math
import re

import numpy as np
import pytest

from mlg_pin import AssemblyError, Gear, GearFileError, ParameterError, bundled_urdf
from mlg_pin.model.description import parse_description

DEG = math.pi / 180
XML = open(bundled_urdf()).read()


def _gear(xml):
    return Gear(parse_description(xml, "edited.urdf"))


def _one_line(exc):
    msg = str(exc.value)
    assert "\n" not in msg and len(msg) < 300
    return msg


def test_malformed_xml_is_reported_with_the_file_name():
    with pytest.raises(GearFileError) as e:
        _gear(XML.replace("</robot>", ""))
    assert "edited.urdf: malformed XML" in _one_line(e)


def test_missing_file_is_reported():
    with pytest.raises(GearFileError) as e:
        Gear.load("/nonexistent/gear.urdf")
    assert "cannot read URDF '/nonexistent/gear.urdf'" in _one_line(e)


def test_extension_naming_a_missing_link_is_reported():
    xml = XML.replace('<mlg:end link="lock_link_lower" from="lock_joint"', '<mlg:end link="lock_link_lowr" from="lock_joint"')
    with pytest.raises(GearFileError) as e:
        _gear(xml)
    assert "'lock_link_lowr'" in _one_line(e) and "does not have" in str(e.value)


def test_extension_naming_a_missing_joint_is_reported():
    xml = XML.replace('joint="strut_hinge" moment="M_act"', 'joint="strut_hing" moment="M_act"')
    with pytest.raises(GearFileError) as e:
        _gear(xml)
    assert "'strut_hing'" in _one_line(e)


def test_attachment_reference_that_is_not_on_the_link_is_reported():
    xml = XML.replace('from="lock_joint" toward="lock_knee" distance="s_l"', 'from="side_stay_knee" toward="lock_knee" distance="s_l"')
    with pytest.raises(GearFileError) as e:
        _gear(xml)
    assert "'side_stay_knee' is not 'com', a joint of link 'lock_link_lower'" in _one_line(e)


def test_unknown_parameter_in_an_element_is_reported():
    xml = XML.replace('stiffness="k" free_length="l_u"', 'stiffness="kk" free_length="l_u"')
    with pytest.raises(GearFileError) as e:
        _gear(xml)
    assert "parameter 'kk'" in _one_line(e)


def test_loop_written_as_a_second_parent_joint_is_refused():
    # Pinocchio would silently build a broken model from this (PINOCCHIO-NOTES 1)
    extra = ('<joint name="bad_loop" type="revolute"><parent link="strut"/><child link="side_stay_lower"/>'
             '<axis xyz="1 0 0"/></joint></robot>')
    with pytest.raises(GearFileError) as e:
        _gear(XML.replace("</robot>", extra))
    assert "already has parent joint" in _one_line(e)


def test_negative_stiffness_or_free_length_is_refused():
    with pytest.raises(GearFileError) as e:
        _gear(XML.replace('name="k" value="6000"', 'name="k" value="-6000"'))
    assert "below its minimum" in _one_line(e)
    gear = Gear.load()
    with pytest.raises(ParameterError) as e:
        gear.parameter_vector(k=-1.0)
    assert "'k'" in _one_line(e)
    with pytest.raises(ParameterError) as e:
        gear.parameter_vector(l_u=-0.1)
    assert "'l_u'" in _one_line(e)


def test_unknown_parameter_name_is_refused():
    gear = Gear.load()
    with pytest.raises(ParameterError) as e:
        gear.parameter_vector(stiffness=5000.0)
    msg = _one_line(e)
    assert "unknown parameter 'stiffness'" in msg and "k, l_u" in msg


def test_non_finite_parameter_is_refused():
    gear = Gear.load()
    with pytest.raises(ParameterError):
        gear.parameter_vector(F_u=float("nan"))


def test_geometry_that_cannot_close_is_reported():
    # l3 shortened by 20 %: the side-stay can no longer reach B with the gear down
    old = re.search(r'<link1 link="side_stay_lower" xyz="([^"]+)"', XML).group(1)
    new = " ".join(repr(0.8 * float(v)) for v in old.split())
    gear = _gear(XML.replace(f'link="side_stay_lower" xyz="{old}"', f'link="side_stay_lower" xyz="{new}"'))
    with pytest.raises(AssemblyError) as e:
        gear.assemble(theta1=0.0, mode="below")
    assert "do not close" in _one_line(e)


def test_lock_links_too_short_to_reach_H_is_reported():
    # the lower lock link at 60 % of its length, through its length parameter l4 (the lock
    # knee's joint origin, CG and inertia follow)
    root = Gear.load()
    gear = root.at(root.parameter_vector(l4=0.6 * root.defaults[root.param_index("l4")]))
    with pytest.raises(AssemblyError) as e:
        gear.assemble(theta1=0.0, mode="below")      # |PH| > l4 + l5 with the gear down
    assert "closure error" in _one_line(e)


def test_a_length_changed_in_one_number_only_is_refused_at_load_naming_its_parameter():
    # the lock knee's joint origin alone at 60 %: the file no longer agrees with its l4, and the
    # CG, inertia and visual still say the old length (the 'only the joint origin changed')
    old = re.search(r'<joint name="lock_knee".*?<origin xyz="([^"]+)"', XML, re.S).group(1)
    new = " ".join(repr(0.6 * float(v)) for v in old.split())
    with pytest.raises(GearFileError) as e:
        _gear(XML.replace(f'<origin xyz="{old}"', f'<origin xyz="{new}"'))
    msg = _one_line(e)
    assert "l4 = 0.3184 m" in msg and "0.19104 m" in msg and "lock_link_lower" in msg


def test_residual_never_returns_nan_silently():
    gear = Gear.load()
    x = np.zeros(gear.nx)
    x[0] = float("nan")
    with pytest.raises(AssemblyError):
        gear.residual(x, gear.parameter_vector())
