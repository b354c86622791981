"""The bundled gear's xacro source (urdf/mlg.urdf.xacro): Table 1's numbers as args, the URDF
generated from them, and a design change as one arg.  Checks against independent facts: the file
on disk, Table 1 (tests/paper_values.py), Pinocchio's model of the generated text, the loops."""
import hashlib
import math
import os

import numpy as np
import pinocchio as pin
import pytest

from mlg_pin import Gear, GearFileError, bundled_urdf
from mlg_pin.model import PaperModel, load_description, parse_description
from mlg_pin.model.xacro_source import declared_args, expand
from paper_values import TABLE1

URDF = bundled_urdf()
XACRO = URDF + ".xacro"


def _gear(args=None) -> Gear:
    return Gear(parse_description(expand(XACRO, args or {}), "generated"))


def test_committed_urdf_is_a_fresh_generation():
    # `make urdf` writes expand(XACRO); anything else in the committed file is a hand edit
    with open(URDF, encoding="utf-8") as f:
        assert f.read() == expand(XACRO), "urdf/mlg.urdf is stale: run `make urdf`"


def test_table1_numbers_are_the_args_defaults():
    d = declared_args(open(XACRO, encoding="utf-8").read())
    for name in ("l1", "l2", "l3", "l4", "l5", "l24", "C", "m1", "m2", "m3", "m4", "m5",
                 "k", "l_u", "s_u", "s_l", "u_u", "u_l"):
        assert float(d[name]) == TABLE1[name], name
    assert math.radians(float(d["beta24"])) == pytest.approx(TABLE1["beta24"], abs=1e-15)
    for pt, key in (("A", "A"), ("B", "B0"), ("F", "H0")):
        assert tuple(float(d[f"{pt}_{c}"]) for c in "xyz") == TABLE1[key]


def _lock_link(gear: Gear):
    m = gear.model
    j4, jk = m.getJointId("lock_joint"), m.getJointId("lock_knee")
    return m.jointPlacements[jk].translation.copy(), m.inertias[j4]


def test_longer_lock_link_is_one_arg_and_everything_follows():
    l4 = TABLE1["l4"] + 0.01
    gear = _gear({"l4": repr(l4)})
    knee, inertia = _lock_link(gear)
    assert np.linalg.norm(knee) == pytest.approx(l4, abs=1e-14)          # lock joint P -> lock knee E
    assert np.allclose(inertia.lever, knee / 2, atol=1e-15)               # CG at the link centre
    assert inertia.mass == TABLE1["m4"]
    # slender rod of the new length: I = m l^2/12 about every axis across the link, 0 along it
    d = knee / np.linalg.norm(knee)
    I = inertia.inertia
    j = TABLE1["m4"] * l4 ** 2 / 12
    assert d @ I @ d == pytest.approx(0.0, abs=1e-15)
    assert np.allclose(I @ d, 0.0, atol=1e-15)
    e1 = np.cross(d, [1.0, 0.0, 0.0]); e1 /= np.linalg.norm(e1)
    for e in (e1, np.cross(d, e1)):
        assert e @ I @ e == pytest.approx(j, rel=1e-13)
    # the lock knee moved with it: the zero pose still closes the H loop (E re-solved for l4)
    gaps = {cl.name: dist for cl, dist, _ in gear.closure_gaps(np.zeros(gear.nq))}
    assert gaps["H"] < 1e-12 and gaps["B"] < 2e-4      # B: Table 1's |AB| = l2 + l3 to 1e-4 m
    q = gear.assemble(theta1=math.radians(30.0), mode="above")
    assert np.abs(gear.closure_error(q)).max() < 1e-10
    # and it is a different gear from the bundled one
    knee0, _ = _lock_link(Gear.load(URDF))
    assert np.linalg.norm(knee0) == pytest.approx(TABLE1["l4"], abs=1e-14)


def test_h_on_ob_makes_the_lock_link_loop_exactly_planar():
    # H_on_OB:=true: H is Table 1's F projected onto OB, and the dropped component of the H loop
    # is round-off at every strut angle; the bundled reading (F as printed) leaves 2.1e-5 m at
    # theta1 = 60 deg (docs/model.md)
    def dropped_H(gear, th1):
        q = gear.assemble(theta1=math.radians(th1), mode="above")
        return {cl.name: dr for cl, _, dr in gear.closure_gaps(q)}["H"]

    on_ob = _gear({"H_on_OB": "true"})
    h = {cl.name: cl for cl in on_ob.description.loops}["H"].placement2[0]
    ob = np.array(TABLE1["B0"])
    assert np.linalg.norm(np.cross(h, ob)) < 1e-16                     # on the line OB
    assert np.linalg.norm(h - np.array(TABLE1["H0"])) < 3.1e-5         # next to Table 1's F
    for th1 in (0.0, 60.0, 143.0):
        assert abs(dropped_H(on_ob, th1)) < 1e-13, th1
    assert 1e-5 < abs(dropped_H(Gear.load(URDF), 60.0)) < 1e-4


@pytest.mark.parametrize("args, words", [
    ({"l44": "0.3"}, "unknown xacro arg l44"),
    ({"l4": "abc"}, "l4:='abc' is not a number"),
    ({"H_on_OB": "maybe"}, "is not true or false"),
    # (l4 = 2.0, whose lock links cannot reach in the xacro's zero pose, is built with loop H open
    # and refused by mlg check on both routes: tests/test_units.py)
    ({"l4": "-2.0"}, "l4:='-2.0' is out of its range (> 0 m"),
])
def test_bad_args_are_one_line_naming_the_file(args, words):
    for load in (lambda: expand(XACRO, args), lambda: Gear.load(XACRO, xacro_args=args)):
        with pytest.raises(GearFileError) as exc:
            load()
        msg = str(exc.value)
        assert "\n" not in msg and msg.startswith(XACRO) and words in msg, msg


def test_xacro_args_on_a_plain_urdf_are_refused():
    # (the bundled URDF is no longer "a plain URDF": its args apply to its xacro source, which
    # tests/test_units.py checks; a URDF without a known source is still refused, saying what to do)
    plain = os.path.join(os.path.dirname(URDF), "planar_overcentre.urdf")
    with pytest.raises(GearFileError, match="not a .xacro: give its xacro source instead"):
        load_description(plain, {"l4": "0.33"})


def test_loading_the_xacro_equals_loading_the_urdf():
    gx, gu = Gear.load(XACRO), Gear.load(URDF)
    p = gu.parameter_vector()
    rng = np.random.default_rng(0)
    for th1, mode in ((0.0, "below"), (20.0, "above"), (60.0, "above")):
        q = gu.assemble(theta1=math.radians(th1), mode=mode)
        x = np.concatenate([q, rng.normal(scale=100.0, size=gu.nc)])
        assert np.abs(gx.residual(x, p) - gu.residual(x, p)).max() < 1e-12
        assert np.abs(gx.closure_error(q) - gu.closure_error(q)).max() < 1e-12
    assert PaperModel.load(XACRO).description.xml == PaperModel.load(URDF).description.xml


def test_description_records_its_source():
    d = load_description(XACRO, {"l4": "0.3284"})
    raw = open(XACRO, "rb").read()
    assert d.source_path == XACRO and d.path == XACRO
    assert d.xacro_args == {"l4": "0.3284"}
    assert d.sha256 == hashlib.sha256(raw).hexdigest()
    u = load_description(URDF)
    assert u.xacro_args == {} and u.sha256 == hashlib.sha256(open(URDF, "rb").read()).hexdigest()
    assert "l4:=0.3284" in d.xml.splitlines()[1]      # the banner says which args made the text
    assert os.path.dirname(XACRO) not in d.xml        # and no machine-specific path


def test_mlg_takes_the_xacro_source_and_its_args_from_the_command_line(capsys):
    """``--urdf X.xacro --arg l4=...`` reaches the model: the lock knee sits l4 from the lock joint
    (Pinocchio's placement), and bad --arg values are one line before any work."""
    from mlg_pin import cli
    src = bundled_urdf() + ".xacro"
    assert cli.main(["info", "--urdf", src, "--arg", "l4=0.3284"]) == 0
    assert "with l4:=0.3284" in capsys.readouterr().out
    gear = Gear.load(src, xacro_args={"l4": "0.3284"})
    placement = gear.model.jointPlacements[gear.joint_id("lock_knee")]
    assert np.linalg.norm(placement.translation) == pytest.approx(0.3284, abs=1e-12)
    assert isinstance(placement, pin.SE3)
    for argv in (["info", "--urdf", src, "--arg", "l4"], ["info", "--urdf", src, "--arg", "l4=1", "--arg", "l4=2"],
                 ["info", "--urdf", src, "--arg", "nope=1"], ["info", "--urdf", os.path.join(os.path.dirname(URDF), "planar_overcentre.urdf"),
                  "--arg", "l4=0.3"]):
        assert cli.main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("mlg: error: "), (argv, err)


def test_every_output_names_the_model_file_its_hash_and_args(tmp_path):
    """Provenance: a traced branch, the viewer page and the summary's gear block record the model
    file, the sha256 of its bytes (checked against the file) and the xacro args / overrides."""
    import json

    import continuation
    from mlg_pin import cli
    from mlg_pin.report.analyze import gear_identity
    from mlg_pin.viewer.frames import theta_sweep_frames
    from mlg_pin.viewer.page import build_static_html
    src = bundled_urdf() + ".xacro"
    digest = hashlib.sha256(open(src, "rb").read()).hexdigest()
    stem = str(tmp_path / "b")
    assert cli.main(["trace", "--urdf", src, "--arg", "l4=0.3284", "--param", "M_act", "--set", "k=5kN/m",
                     "--max-steps", "3", "--out", stem]) == 0
    meta = continuation.Branch.load(stem).metadata
    assert meta["sha256"] == digest and meta["xacro_args"] == {"l4": "0.3284"}
    assert meta["parameter_overrides_SI"] == {"k": 5000.0} and meta["model_file"].endswith("mlg.urdf.xacro")
    gear = Gear.load(src, xacro_args={"l4": "0.3284"})
    ident = gear_identity(gear)
    assert ident["sha256"] == digest and ident["xacro_args"] == {"l4": "0.3284"}
    page = build_static_html(gear, theta_sweep_frames(gear, n=2))
    payload = json.loads(page.split("id='mlg-frames'>", 1)[1].split("</script>", 1)[0])
    assert payload["provenance"]["sha256"] == digest
    assert "mlg.urdf.xacro l4:=0.3284" in page
