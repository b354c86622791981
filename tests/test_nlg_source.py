"""The nose gear's source (urdf/nlg.urdf.xacro) and its generated URDF: the committed URDF is a
fresh generation, the package ships both, and the two routes (the .xacro, the URDF) are one gear.
Its mechanics are checked against a closed form in tests/test_nlg_closed_form.py."""
import math

import numpy as np

from mlg_pin import Gear, bundled_file
from mlg_pin.model.xacro_source import expand

URDF = bundled_file("nlg.urdf")
XACRO = bundled_file("nlg.urdf.xacro")


def test_committed_urdf_is_a_fresh_generation():
    # `make urdf` writes expand(XACRO); anything else in the committed file is a hand edit
    with open(URDF, encoding="utf-8") as f:
        assert f.read() == expand(XACRO), "urdf/nlg.urdf is stale: run `make urdf`"


def test_loading_the_xacro_equals_loading_the_urdf():
    gx, gu = Gear.load(XACRO), Gear.load(URDF)
    p = gu.parameter_vector()
    rng = np.random.default_rng(0)
    q = None
    for theta_ov in (-10.0, 0.0, 40.0, 100.0):
        q = gu.assemble(theta_ov=math.radians(theta_ov), seed=q)
        x = np.concatenate([q, rng.normal(scale=100.0, size=gu.nc)])
        assert np.abs(gx.residual(x, p) - gu.residual(x, p)).max() < 1e-12
        assert np.abs(gx.closure_error(q) - gu.closure_error(q)).max() < 1e-12


def test_zero_pose_closes_both_loops_exactly():
    # the xacro writes the zero pose by circle intersections: the loops close there to round-off,
    # and both are planar (the dropped out-of-plane components are zero)
    gear = Gear.load(XACRO)
    for cl, gap, dropped in gear.closure_gaps(np.zeros(gear.nq)):
        assert gap < 1e-14 and abs(dropped or 0.0) < 1e-15, cl.name


def test_mlg_check_passes_with_one_check_per_locked_state(capsys):
    # each declared locked state is assembled on its stop from its `near` angle and holds; the
    # stop reactions printed are the closed form's (tests/test_nlg_closed_form.py)
    from mlg_pin.cli import main
    from test_nlg_closed_form import ARGS, stop_reaction
    rc = main(["check", "--urdf", XACRO])
    out, err = capsys.readouterr()
    assert rc == 0 and err == "", (out, err)
    for name, half in (("down_lock", "down"), ("up_lock", "up")):
        line = next(ln for ln in out.splitlines() if f"locked state {name} holds" in ln)
        assert line.startswith("PASS") and f"stop reaction {stop_reaction(ARGS, half):.4g} N*m" in line, line
    assert "SKIP  the paper model can be built" in out            # no <mlg:paper_frame>: said, not failed
    assert "FAIL" not in out and "WARN" not in out


def test_mlg_check_refuses_a_locked_state_that_does_not_hold(capsys):
    # a load factor of 4 pulls the up-lock off its stop (its margin is 2.38): the check names it
    from mlg_pin.cli import main
    rc = main(["check", "--urdf", XACRO, "--set", "n=4"])
    out, err = capsys.readouterr()
    assert rc != 0
    line = next(ln for ln in out.splitlines() if "locked state up_lock holds" in ln)
    assert line.startswith("FAIL") and "do not press on their stop" in out + err
    assert next(ln for ln in out.splitlines() if "locked state down_lock holds" in ln).startswith("PASS")


def test_lock_links_too_short_to_span_the_knee_are_refused_in_one_line():
    # l4 + l5 below |PH| with the stay straight: the xacro's zero pose has no lock knee E
    import pytest
    from mlg_pin import GearFileError
    with pytest.raises(GearFileError) as exc:
        expand(XACRO, {"l5": "0.20"})
    msg = str(exc.value)
    assert "\n" not in msg and "the lock links cannot span P-H" in msg and "l4 + l5 = 0.3900 m" in msg, msg
