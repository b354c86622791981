"""The plain URDF of a gear file, read and checked as urdfdom (Pinocchio's parser) reads it.

Pinocchio builds the kinematic tree from the same text; what it would drop or accept silently
(an <inertial> it cannot parse, an inertia tensor no body can have, a shape without a size, a
colour outside [0, 1], two links of one name) is refused here, naming the file, the element and
the attribute.  The ``mlg:`` extension elements are ``description``'s.
"""
from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from ..errors import GearFileError


@dataclass(frozen=True)
class JointInfo:
    name: str
    type: str
    parent: str
    child: str
    xyz: np.ndarray
    rpy: np.ndarray
    axis: np.ndarray


@dataclass(frozen=True)
class LinkInfo:
    name: str
    mass: float
    com: np.ndarray


def vector(text: str | None, n: int, what: str, default: str | None = None) -> np.ndarray:
    """An attribute's ``n`` finite numbers (``default`` if it is absent); GearFileError naming
    ``what`` otherwise."""
    if text is None:
        if default is None:
            raise GearFileError(f"{what}: missing attribute")
        text = default
    try:
        v = np.array([float(t) for t in text.split()], float)
    except ValueError:
        raise GearFileError(f"{what}: '{text}' is not a list of {n} numbers") from None
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise GearFileError(f"{what}: '{text}' is not a list of {n} finite numbers")
    return v


#: relative tolerance (to the trace) of the inertia tensor checks: files write 6 significant
#: digits, and a slender rod's tensor rounded so is off positive-definite by ~2e-7 of its trace
INERTIA_TOL = 1e-5

# a number as urdfdom reads one: Python's float() also takes "1_000", "inf" or "nan", which
# urdfdom refuses, and then drops the whole <inertial> (the cross-check in ``Gear`` is the net)
_URDF_NUMBER = re.compile(r"\s*[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?\s*$")


def _urdf_number(text: str, what: str) -> float:
    v = float(text) if _URDF_NUMBER.match(text) else math.nan
    if not math.isfinite(v):
        raise GearFileError(f"{what} '{text}' is not a finite number")
    return v


def _inertial_mass(inertial: ET.Element, what: str) -> float:
    """Check a link's <inertial> as Pinocchio's parser would read it, and return its mass (kg).

    Pinocchio (urdfdom) drops an <inertial> it cannot parse, a mass "inf" or "nan" or a missing
    <inertia>, and builds the model anyway, and it accepts a negative mass or an inertia tensor
    no body can have: each is refused here, with the file, link and attribute."""
    me = inertial.find("mass")
    if me is None:
        raise GearFileError(f"{what} <inertial>: needs a <mass value=...>")
    text = required(me, "value", f"{what} <mass>")
    mass = _urdf_number(text, f"{what} <mass>: value")
    if not mass > 0.0:
        raise GearFileError(f"{what} <mass>: value '{text}' must be > 0 kg (leave out the <inertial> of a "
                            f"massless link)")
    ie = inertial.find("inertia")
    if ie is None:
        raise GearFileError(f"{what} <inertial>: needs an <inertia ixx ixy ixz iyy iyz izz>")
    c = {}
    for attr in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
        c[attr] = _urdf_number(required(ie, attr, f"{what} <inertia>"), f"{what} <inertia>: {attr}")
    I = np.array([[c["ixx"], c["ixy"], c["ixz"]], [c["ixy"], c["iyy"], c["iyz"]], [c["ixz"], c["iyz"], c["izz"]]])
    tol = INERTIA_TOL * max(float(np.trace(I)), 1e-300)
    for attr in ("ixx", "iyy", "izz"):
        if c[attr] < -tol:
            raise GearFileError(f"{what} <inertia>: {attr} = {c[attr]:g} is negative")
    e = np.linalg.eigvalsh(I)            # principal moments, ascending
    if e[0] < -tol:
        raise GearFileError(f"{what} <inertia>: the tensor is not positive semi-definite (principal moment "
                            f"{e[0]:.3g} kg*m^2)")
    if e[0] + e[1] < e[2] - tol:
        raise GearFileError(f"{what} <inertia>: the principal moments {e[0]:.4g}, {e[1]:.4g}, {e[2]:.4g} kg*m^2 "
                            f"break the triangle inequality (no mass distribution has them)")
    return mass


#: the attributes each URDF shape needs (and how many numbers each holds), as urdfdom reads them
_SHAPES = {"box": (("size", 3),), "cylinder": (("radius", 1), ("length", 1)), "sphere": (("radius", 1),)}


def _check_shapes(le: ET.Element, what: str) -> None:
    """Every <visual>/<collision> shape complete, finite and of positive size.

    urdfdom prints an error for a shape it cannot parse and then drops that visual, so the
    viewer would silently show a link without its body: refused here instead."""
    for kind in ("visual", "collision"):
        for ve in le.findall(kind):
            oe = ve.find("origin")
            if oe is not None:
                vector(oe.get("xyz"), 3, f"{what} <{kind}> origin xyz", "0 0 0")
                vector(oe.get("rpy"), 3, f"{what} <{kind}> origin rpy", "0 0 0")
            ge = ve.find("geometry")
            shapes = [] if ge is None else list(ge)
            if len(shapes) != 1:
                raise GearFileError(f"{what} <{kind}>: needs a <geometry> with one shape (box, cylinder, sphere "
                                    f"or mesh)")
            shape = shapes[0]
            if shape.tag == "mesh":
                required(shape, "filename", f"{what} <{kind}> <mesh>")
                continue
            if shape.tag not in _SHAPES:
                raise GearFileError(f"{what} <{kind}>: unknown shape <{shape.tag}> (box, cylinder, sphere or mesh)")
            for attr, n in _SHAPES[shape.tag]:
                text = required(shape, attr, f"{what} <{kind}> <{shape.tag}>")
                parts = text.split()
                if len(parts) != n:
                    raise GearFileError(f"{what} <{kind}> <{shape.tag}>: {attr} '{text}' needs {n} number(s)")
                for part in parts:
                    if not _urdf_number(part, f"{what} <{kind}> <{shape.tag}>: {attr}") > 0.0:
                        raise GearFileError(f"{what} <{kind}> <{shape.tag}>: {attr} '{text}' must be > 0 m")


def check_materials(root: ET.Element, path: str) -> None:
    """Every <material><color rgba>: four numbers in [0, 1] (the viewer draws with them; a bad
    one would be clamped or dropped without a word)."""
    for me in root.iter("material"):
        ce = me.find("color")
        if ce is None:
            continue
        what = f"{path}: material '{me.get('name', '')}' <color>"
        text = required(ce, "rgba", what)
        parts = text.split()
        if len(parts) != 4:
            raise GearFileError(f"{what}: rgba '{text}' needs 4 numbers")
        for part in parts:
            if not 0.0 <= _urdf_number(part, f"{what}: rgba") <= 1.0:
                raise GearFileError(f"{what}: rgba '{text}' must lie in [0, 1]")


def required(e: ET.Element, attr: str, what: str) -> str:
    """The attribute ``attr`` of ``e``, stripped; GearFileError naming ``what`` if it is missing or
    blank."""
    v = e.get(attr)
    if v is None or not v.strip():
        raise GearFileError(f"{what}: missing attribute '{attr}'")
    return v.strip()


def read_links(root: ET.Element, path: str) -> dict[str, LinkInfo]:
    """Every <link>: its mass (kg) and centre of mass (link frame), its <inertial> and shapes
    checked; at least one, names unique."""
    links: dict[str, LinkInfo] = {}
    for le in root.findall("link"):
        name = required(le, "name", f"{path}: <link>")
        _check_shapes(le, f"{path}: link '{name}'")
        mass, com = 0.0, np.zeros(3)
        inertial = le.find("inertial")
        if inertial is not None:
            mass = _inertial_mass(inertial, f"{path}: link '{name}'")
            oe = inertial.find("origin")
            if oe is not None:
                com = vector(oe.get("xyz"), 3, f"{path}: link '{name}' inertial origin", "0 0 0")
                vector(oe.get("rpy"), 3, f"{path}: link '{name}' inertial origin rpy", "0 0 0")
        if name in links:        # urdfdom would print its own two lines on stderr before refusing it
            raise GearFileError(f"{path}: two <link>s are named '{name}' (link names must be unique)")
        links[name] = LinkInfo(name, mass, com)
    if not links:
        raise GearFileError(f"{path}: the URDF has no <link>")
    return links


def read_joints(root: ET.Element, path: str,
                links: dict[str, LinkInfo]) -> tuple[dict[str, JointInfo], dict[str, str], str]:
    """Every <joint> (unit axis for a revolute or prismatic one), the parent joint of each link,
    and the root link: the joints must form one tree over ``links``."""
    joints: dict[str, JointInfo] = {}
    parent_joint_of: dict[str, str] = {}
    for je in root.findall("joint"):
        name = required(je, "name", f"{path}: <joint>")
        what = f"{path}: joint '{name}'"
        jtype = required(je, "type", what)
        pe, ce = je.find("parent"), je.find("child")
        if pe is None or ce is None:
            raise GearFileError(f"{what}: needs <parent> and <child>")
        parent, child = required(pe, "link", what + " <parent>"), required(ce, "link", what + " <child>")
        for ln in (parent, child):
            if ln not in links:
                raise GearFileError(f"{what}: names link '{ln}' that the URDF does not have")
        if child in parent_joint_of:
            raise GearFileError(f"{what}: link '{child}' already has parent joint "
                                f"'{parent_joint_of[child]}' (write a loop as <loop_joint>)")
        oe = je.find("origin")
        xyz = vector(None if oe is None else oe.get("xyz"), 3, what + " origin xyz", "0 0 0")
        rpy = vector(None if oe is None else oe.get("rpy"), 3, what + " origin rpy", "0 0 0")
        ae = je.find("axis")
        axis = vector(None if ae is None else ae.get("xyz"), 3, what + " axis", "1 0 0")
        if jtype in ("revolute", "continuous", "prismatic"):
            na = np.linalg.norm(axis)
            if na < 1e-12:
                raise GearFileError(f"{what}: zero axis")
            axis = axis / na
        if name in joints:
            raise GearFileError(f"{path}: two <joint>s are named '{name}' (joint names must be unique)")
        joints[name] = JointInfo(name, jtype, parent, child, xyz, rpy, axis)
        parent_joint_of[child] = name
    roots = [ln for ln in links if ln not in parent_joint_of]
    if len(roots) != 1:
        raise GearFileError(f"{path}: the joints must form one tree (roots found: {roots})")
    return joints, parent_joint_of, roots[0]
