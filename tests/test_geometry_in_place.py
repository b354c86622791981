"""A new geometry made in place (``mlg_pin.model.variant``) is the gear built from the edited file.

The oracle is ``_build_variant``: the URDF text with the geometric parameters applied
(``geometry.apply``), parsed and built by Pinocchio, as an engineer editing the file would get it.
"""
import math
import pickle

import numpy as np
import pinocchio as pin
import pytest

from mlg_pin import Gear
from mlg_pin.errors import GearFileError, PlanarityError
from mlg_pin.model import description, exact, geometry
from mlg_pin.model.variant import VariantDescription


@pytest.fixture(scope="module")
def gear():
    return Gear.load()


def random_geometry(gear, rng, scale=1.0):
    """Every geometric parameter moved at once, within its range in the tolerance studies and beyond."""
    p = gear.defaults.copy()
    for n in gear.geometric_parameters:
        i = gear.param_index(n)
        if n.startswith("delta_"):
            p[i] = scale * 3e-4 * rng.uniform(-1, 1)
        elif n == "side_stay_plane_angle":
            p[i] = scale * math.radians(0.5) * rng.uniform(-1, 1)
        elif n in ("l4", "l5"):
            p[i] *= 1 + scale * 0.03 * rng.uniform(-1, 1)
        else:
            p[i] *= 1 + scale * 0.2 * rng.uniform(-1, 1)
    return p


def values(gear, p):
    return {n: float(p[gear.param_index(n)]) for n in gear.geometric_parameters}


def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b), initial=0.0)) / max(float(np.max(np.abs(b), initial=0.0)), 1e-300)


@pytest.mark.parametrize("seed", range(6))
def test_in_place_equals_the_rebuilt_gear(gear, seed):
    rng = np.random.default_rng(seed)
    p = random_geometry(gear, rng)
    a, b = gear.at(p), gear._build_variant(values(gear, p))
    assert a is not gear and isinstance(a.description, VariantDescription)
    for theta in (-0.15, 0.3, 1.2):
        qa, qb = a.assemble(theta), b.assemble(theta)
        assert rel(qa, qb) < 1e-12
        assert abs(a.overcentre_angle(qb) - theta) < 1e-12
        x = np.concatenate([qb, 1e3 * rng.standard_normal(b.nc)])
        q = p.copy()
        q[gear.param_index("F_u")] = 3500.0
        Fa, Jxa, Jpa = a.residual_and_jacobian(x, q)
        Fb, Jxb, Jpb = b.residual_and_jacobian(x, q)
        assert rel(Fa, Fb) < 1e-12 and rel(Jxa, Jxb) < 1e-12
        other = [i for i in range(len(q)) if gear.param_names[i] not in gear.geometric_parameters]
        assert rel(Jpa[:, other], Jpb[:, other]) < 1e-12
        assert np.isnan(Jpa[:, gear._geo_idx]).all() and np.isnan(Jpb[:, gear._geo_idx]).all()
        ga = pin.computeGeneralizedGravity(a.model, a.data, qb).copy()
        gb = pin.computeGeneralizedGravity(b.model, b.data, qb).copy()
        assert rel(ga, gb) < 1e-12
        assert abs(a.potential_energy(qb, q) - b.potential_energy(qb, q)) <= 1e-12 * abs(b.potential_energy(qb, q))
        for (pa1, pa2), (pb1, pb2) in zip(a.element_points(qb, q).values(), b.element_points(qb, q).values()):
            assert rel(pa1, pb1) < 1e-12 and rel(pa2, pb2) < 1e-12
        for (_, da, ga_), (_, db, gb_) in zip(a.closure_gaps(qb), b.closure_gaps(qb)):
            assert abs(da - db) < 1e-15 and (ga_ is None) == (gb_ is None)
            assert ga_ is None or abs(ga_ - gb_) < 1e-15
    assert abs(a.theta_ov_ref - b.theta_ov_ref) < 1e-13
    assert rel(a.state_scale(), b.state_scale()) < 1e-12
    for j in range(b.model.njoints):
        assert rel(a.model.jointPlacements[j].homogeneous, b.model.jointPlacements[j].homogeneous) < 1e-14
        assert rel(a.model.inertias[j].toDynamicParameters(), b.model.inertias[j].toDynamicParameters()) < 1e-13
    # its own model: the file's is untouched
    assert not np.allclose(a.model.jointPlacements[1].homogeneous, gear.model.jointPlacements[1].homogeneous)
    assert np.array_equal(gear.model.jointPlacements[1].homogeneous, Gear.load().model.jointPlacements[1].homogeneous)


def test_the_variant_description_is_the_parsed_one_and_its_text_is_written_only_when_read(gear, monkeypatch):
    rng = np.random.default_rng(7)
    p = random_geometry(gear, rng)
    written = []
    real = geometry.write
    monkeypatch.setattr(geometry, "write", lambda w: written.append(1) or real(w))
    a = gear.at(p)
    assert not written and a.description.__dict__["_xml"] is None
    b = gear._build_variant(values(gear, p))
    da, db = a.description, b.description
    assert da.path == db.path
    for n in db.joints:
        assert rel(da.joints[n].xyz, db.joints[n].xyz) < 1e-15 and rel(da.joints[n].rpy, db.joints[n].rpy) < 1e-15
    for n in db.links:
        assert abs(da.links[n].mass - db.links[n].mass) <= 1e-15 * db.links[n].mass
        assert rel(da.links[n].com, db.links[n].com) < 1e-15
    for la, lb in zip(da.loops, db.loops):
        assert rel(la.placement1[0], lb.placement1[0]) < 1e-15 and rel(la.placement2[0], lb.placement2[0]) < 1e-15
    # the springs' and actuators' attachment lines move with the points they are drawn between
    # (the unlock actuator's lower end starts at the lock knee, which l4 moves)
    for ea, eb in zip(da.springs + da.actuators, db.springs + db.actuators):
        for aa, ab in zip(ea.ends, eb.ends):
            assert rel(aa.origin, ab.origin) < 1e-14 and rel(aa.direction, ab.direction) < 1e-14
    written.clear()
    text = da.xml
    assert written == [1]
    assert da.xml is text and written == [1]          # written once
    assert text == geometry.apply(gear.root_description, gear.root_description.geometry, values(gear, p))


def test_at_neither_writes_nor_parses_urdf_text(gear, monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("URDF text written or parsed on the in-place route")
    for module, name in ((geometry, "apply"), (geometry, "write"), (description, "parse_description")):
        monkeypatch.setattr(module, name, refuse)
    monkeypatch.setattr(exact.pin, "buildModelFromXML", refuse)
    a = gear.at(random_geometry(gear, np.random.default_rng(8)))
    a.assemble(0.2)


def test_a_geometry_the_rebuilt_gear_refuses_is_refused_with_the_same_line(gear):
    rng = np.random.default_rng(3)
    cases = []
    p = random_geometry(gear, rng)
    p[gear.param_index("delta_B_x")] = 3e-3           # B leaves the side-stay plane: so does H
    cases.append(p)
    p = gear.defaults.copy()
    p[gear.param_index("m4")] = 0.0
    cases.append(p)
    p = gear.defaults.copy()
    p[gear.param_index("l5")] = 0.0
    cases.append(p)
    for p in cases:
        with pytest.raises(GearFileError) as built:
            gear._build_variant(values(gear, p))
        with pytest.raises(GearFileError) as in_place:
            gear.at(p)
        assert type(in_place.value) is type(built.value)
        assert str(in_place.value) == str(built.value)
        assert "\n" not in str(in_place.value)
    assert isinstance(built.value, GearFileError)
    with pytest.raises(PlanarityError):
        gear.at(cases[0])


def test_a_pickled_variant_evaluates_the_same_and_carries_neither_data_nor_family(gear):
    rng = np.random.default_rng(4)
    for _ in range(3):
        gear.at(random_geometry(gear, rng))           # a family with some variants in it
    p = random_geometry(gear, rng)
    a = gear.at(p)
    q = a.assemble(0.4)
    x = np.concatenate([q, np.ones(a.nc)])
    blob = pickle.dumps(a)
    assert len(blob) < 1.2 * len(pickle.dumps(Gear.load()))
    b = pickle.loads(blob)
    assert b._family is None and b.data is not a.data
    Fa, Jxa, Jpa = a.residual_and_jacobian(x, p)
    Fb, Jxb, Jpb = b.residual_and_jacobian(x, p)
    assert np.array_equal(Fa, Fb) and np.array_equal(Jxa, Jxb) and np.array_equal(Jpa, Jpb, equal_nan=True)
    # its own variants are the root's
    p2 = random_geometry(gear, rng)
    assert np.array_equal(b.at(p2).residual(x, p2), gear.at(p2).residual(x, p2))
    assert b.description.xml == a.description.xml


def test_differentiating_copies_of_variants_and_per_geometry_caches(gear, monkeypatch):
    rng = np.random.default_rng(5)
    p = random_geometry(gear, rng)
    d = gear.differentiating(["l4", "delta_B_y"])
    a = d.at(p)
    q = a.assemble(0.3)
    x = np.concatenate([q, 100 * np.ones(a.nc)])
    _, _, Jp = a.residual_and_jacobian(x, p)
    for n in ("l4", "delta_B_y"):
        k = gear.param_index(n)
        h = 1e-6
        pp, pm = p.copy(), p.copy()
        pp[k] += h
        pm[k] -= h
        fd = (gear._build_variant(values(gear, pp)).residual(x, pp)
              - gear._build_variant(values(gear, pm)).residual(x, pm)) / (2 * h)
        assert np.allclose(Jp[:, k], fd, rtol=1e-4, atol=1e-6 * np.abs(fd).max())
    # a constant cached lazily per geometry (``Gear._GEOMETRY_CACHES``) is not carried to a variant
    monkeypatch.setattr(Gear, "_GEOMETRY_CACHES", ("_per_geometry_constant",))
    gear._per_geometry_constant = "the file's"
    try:
        v = gear.at(random_geometry(gear, rng))
        assert "_per_geometry_constant" not in v.__dict__
    finally:
        del gear._per_geometry_constant


def test_a_variant_shares_the_family_cache(gear):
    rng = np.random.default_rng(6)
    p = random_geometry(gear, rng)
    a = gear.at(p)
    assert gear.at(p) is a and a.at(p) is a
    assert a.at(gear.defaults) is not a
    x = np.concatenate([gear.assemble(0.3), np.ones(gear.nc)])
    assert rel(a.at(gear.defaults).residual(x, gear.defaults), gear.residual(x, gear.defaults)) < 1e-13
