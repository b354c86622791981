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
