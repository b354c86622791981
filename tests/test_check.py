"""``mlg check``: a gear edit checked in seconds, each known bad edit named in one line.

The bundled gear passes every check with the numbers of Table 1 and of the analysis; each bad
edit (a modified copy in tmp_path, or a xacro arg) fails with its own cause as the final
``mlg: error:`` line, where the analyses would fail late or with another cause."""
import math
import re
import time

import numpy as np
import pytest

from mlg_pin import Gear, GearFileError
from mlg_pin.cli import main
from mlg_pin.model import bundled_urdf
from mlg_pin.app.check import run_checks

from paper_values import TABLE1

URDF = bundled_urdf()
XACRO = URDF + ".xacro"


def run(capsys, *argv):
    rc = main(["check", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


def status(out: str) -> dict[str, str]:
    """check name -> status, from the printed list."""
    return {m.group(2): m.group(1) for m in re.finditer(r"^(PASS|FAIL|WARN|INFO|SKIP)  ([^:\n]+)", out, re.M)}


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mlg: error: "), err
    return lines[0]


def number(pattern: str, out: str) -> float:
    m = re.search(pattern, out)
    assert m, (pattern, out)
    return float(m.group(1))


def test_bundled_gear_passes_every_check_with_its_numbers(capsys):
    t0 = time.perf_counter()
    rc, out, err = run(capsys)
    elapsed = time.perf_counter() - t0
    assert rc == 0 and err == ""
    st = status(out)
    assert set(st.values()) <= {"PASS", "INFO"} and list(st.values()).count("PASS") == 8, out
    # the lock links as Pinocchio holds them: Table 1's l4, l5 (and the side-stay's l2, l3)
    assert number(r"lock_joint -> lock_knee = ([\d.]+) m", out) == pytest.approx(TABLE1["l4"], abs=5e-5)
    assert number(r"lock_knee -> loop H = ([\d.]+) m", out) == pytest.approx(TABLE1["l5"], abs=5e-5)
    assert number(r"side_stay_swing -> side_stay_knee = ([\d.]+) m", out) == pytest.approx(TABLE1["l2"], abs=5e-5)
    assert number(r"side_stay_knee -> loop B = ([\d.]+) m", out) == pytest.approx(TABLE1["l3"], abs=5e-5)
    # the analysis's angles (docs/model.md): the lock and the straight side-stay
    assert number(r"theta_ov0 = (-?[\d.]+) deg", out) == pytest.approx(-49.54, abs=0.01)
    assert number(r"theta_s = (-?[\d.]+) deg", out) == pytest.approx(16.66, abs=0.01)
    assert elapsed < 5.0


def test_zero_pose_gaps_are_the_files_points():
    """The zero-pose gap is the distance of the two loop points computed from the URDF's own
    numbers: every frame is parallel to the world at q = 0, so a point is the sum of the joint
    origins down the tree plus its loop xyz."""
    gear = Gear.load()
    desc = gear.description
    parent = {j.child: j for j in desc.joints.values()}

    def world(link, xyz):
        p = np.asarray(xyz, float)
        while link in parent:
            j = parent[link]
            p = p + np.asarray(j.xyz, float)
            link = j.parent
        return p

    want = {lp.name: float(np.linalg.norm(world(lp.link1, lp.placement1[0]) - world(lp.link2, lp.placement2[0])))
            for lp in desc.loops}
    checks = {c.name: c for c in run_checks(gear, gear.parameter_vector())}
    text = checks["loops close in the file's zero pose (q = 0)"].value
    for name, gap in want.items():
        assert float(re.search(rf"{name} ([\d.e+-]+) m", text).group(1)) == pytest.approx(gap, rel=1e-2, abs=1e-16)


def _copy(tmp_path, name, edit):
    text = open(URDF).read()
    new = edit(text)
    assert new != text
    path = tmp_path / name
    path.write_text(new)
    return str(path)


def _flip_lock_knee(text):
    i = text.index('<joint name="lock_knee"')
    j = text.index("</joint>", i)
    block = text[i:j]
    m = re.search(r'<axis xyz="([^"]+)"', block)
    flipped = " ".join(repr(-float(v)) for v in m.group(1).split())
    return text[:i] + block.replace(m.group(0), f'<axis xyz="{flipped}"') + text[j:]


def test_bundled_lock_knee_axis_is_antiparallel_to_the_lock_joint():
    """The convention as the file writes it (docs/model.md, 'Sign of theta_ov'): the knee axis
    along -(A x B), the lock joint's along +(A x B)."""
    j = Gear.load().description.joints
    assert np.dot(j["lock_knee"].axis, j["lock_joint"].axis) == pytest.approx(-1.0)


def test_flipped_lock_knee_axis_is_named(tmp_path, capsys):
    path = _copy(tmp_path, "flip.urdf", _flip_lock_knee)
    j = Gear.load(path).description.joints
    assert np.dot(j["lock_knee"].axis, j["lock_joint"].axis) == pytest.approx(1.0)   # the edit is the flip
    rc, out, err = run(capsys, "--urdf", path)
    assert rc == 2
    assert "the lock-knee axis is flipped against the over-centre convention" in one_error_line(err)
    assert status(out)["lock-knee axis vs the over-centre convention"] == "FAIL"


def test_missing_redundant_axis_attribute_is_named(tmp_path, capsys):
    """Without mlg:redundant_axis_of, H is closed with all three components: 6 closure equations
    for 6 joints leave no degree of freedom (the independent fact: the counts in the file), and
    the file is refused at load, naming the loop and the attribute it lacks."""
    path = _copy(tmp_path, "nored.urdf", lambda t: re.sub(r'\s*mlg:redundant_axis_of="[^"]*"', "", t))
    text = open(path).read()
    assert text.count("<loop_joint ") == 2 and text.count('type="revolute"') == 6     # 2 x 3 = 6 = joints
    with pytest.raises(GearFileError) as e:
        Gear.load(path)
    assert "the loops leave 0 degrees of freedom" in str(e.value)
    rc, out, err = run(capsys, "--urdf", path)
    assert rc == 2
    assert "loop 'H' lies in the plane of the lock links, add mlg:redundant_axis_of=\"lock_knee\"" in one_error_line(err)


def test_lock_links_60_mm_short_are_named(capsys):
    """l4 - 60 mm: the lock links no longer reach from P to H (|PH| > l4 + l5) with the side-stay
    straight.  The xacro refused it as it expanded ("the lock links cannot be assembled"); it now
    writes them open at H (as --set l4=0.2584 builds them; issue 19 finding 4, tests/test_units.py)
    and the check that fails names the lock links and where they are straight."""
    rc, out, err = run(capsys, "--urdf", XACRO, "--arg", "l4=0.2584")
    assert rc == 2
    line = one_error_line(err)
    assert "the lock links cannot let the side-stay straighten" in line and "lock links straight" in line
    st = status(out)
    assert st["the side-stay straightens (structural angle)"] == "FAIL"
    assert st["loops close over the analysed range"] == "PASS"


def test_side_stay_too_short_to_reach_b_cannot_close(capsys):
    rc, out, err = run(capsys, "--urdf", XACRO, "--arg", "l3=0.5")
    assert rc == 2
    # l2 + l3 = 1.2575 m < |AB| = 1.90 m: the side-stay cannot reach B in any pose
    assert TABLE1["l2"] + 0.5 < math.dist(TABLE1["A"], TABLE1["B0"])
    line = one_error_line(err)
    assert "loop 'B' cannot close" in line


def test_a_side_stay_that_never_straightens_is_named(capsys):
    """l3 = 0.9 m: l2 + l3 = 1.6575 m < |AB| = 1.90 m, so the side-stay closes but can never be
    straight: the structural angle does not exist."""
    assert TABLE1["l2"] + 0.9 < math.dist(TABLE1["A"], TABLE1["B0"])
    rc, out, err = run(capsys, "--urdf", XACRO, "--arg", "l3=0.9")
    assert rc == 2
    assert "the lock links cannot let the side-stay straighten" in one_error_line(err)
    st = status(out)
    assert st["loops close in the file's zero pose (q = 0)"] == "WARN"
    assert st["loops close over the analysed range"] == "PASS"


def test_paper_model_assumption_is_a_warning(tmp_path, capsys):
    """A CG off the link centre breaks the paper model's assumption, not the exact model."""
    def move_cg(text):
        i = text.index('<link name="lock_link_lower"')
        m = re.search(r'<origin xyz="([^"]+)"', text[i:])
        xyz = [float(v) for v in m.group(1).split()]
        moved = " ".join(repr(v * 0.8) for v in xyz)
        text = text[:i] + text[i:].replace(m.group(0), f'<origin xyz="{moved}"', 1)
        # the link is no longer a slender rod: its length parameter keeps its mass properties
        return text.replace('<mlg:length link="lock_link_lower" to="lock_knee" length="l4"/>',
                            '<mlg:length link="lock_link_lower" to="lock_knee" length="l4" inertia="fixed"/>')
    path = _copy(tmp_path, "cg.urdf", move_cg)
    rc, out, err = run(capsys, "--urdf", path)
    assert status(out)["the paper model can be built"] == "WARN", out
    assert rc == 0 and err == ""
