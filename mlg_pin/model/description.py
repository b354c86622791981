"""Read a gear URDF and its ``mlg:`` extension elements into a plain description.

This module knows XML, not mechanics: it checks that every name an extension element uses
exists, converts units to SI and resolves attachment points to link-frame coordinates.  The
kinematic tree itself is read by Pinocchio (``mlg_pin.gear``) from the very same file; nothing
here repeats a number of the file.

Extension elements (namespace ``urn:mlg-pin``), see ``urdf/mlg.urdf`` for the bundled gear:

``<loop_joint name type="spherical"><link1 link xyz rpy/><link2 link xyz rpy/></loop_joint>``
    Isaac-Sim importer convention: a point closure between two links.  Optional attribute
    ``mlg:redundant_axis_of="JOINT"``: the closure's component along that revolute joint's
    axis is implied by the other equations (planar loop) and is dropped.
``<mlg:parameter name value unit [min] [description]/>``
    A named parameter; any attribute of the elements below may name one instead of a number.
``<mlg:spring name stiffness free_length>`` with two ``<mlg:end link from toward distance/>``
    A linear spring; end point = from + distance * unit(toward - from) in the link's frame,
    ``from``/``toward`` naming ``com``, a joint of that link (its own or a child) or a loop end.
``<mlg:actuator name force action="push|pull">`` with two ends: a force along the line of its ends.
``<mlg:joint_moment name joint moment/>``: a moment on a revolute joint, conjugate to its angle.
``<mlg:overcentre_angle lower_link upper_link knee/>``, ``<mlg:stop name coordinate lower/>``,
``<mlg:uplock joint angle/>`` (the strut angle at which the up-lock ends the retraction),
``<mlg:gravity xyz/>``, ``<mlg:paper_frame euler unit/>``.

Roles: the analyses never use a parameter's name; they ask for the unlock force, the retraction
moment, the stop or the retracted angle, and ``GearDescription.roles`` says which attribute of
which element that is.  A file with one actuator, one joint moment and one spring needs nothing
more; with several, ``role="unlock"`` (actuator), ``role="retraction"`` (joint moment) and
``role="lock"`` (spring) pick the one meant.
"""
from __future__ import annotations

import hashlib
import math
import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from ..errors import GearFileError
from ..units import UNITS, WRITTEN
from . import geometry
from .bundled import is_bundled
from .frames import rpy_matrix
from .xacro_source import bundled_xacro, echo_args, expand, is_xacro, normalize_args

NS = "urn:mlg-pin"
_Q = "{%s}" % NS


@dataclass(frozen=True)
class Parameter:
    name: str
    value: float            # SI
    unit: str               # unit as written in the file (deg stays "deg" for display)
    minimum: float | None
    description: str

    @property
    def si_unit(self) -> str:
        return UNITS[self.unit][1]

    def display_value(self) -> float:
        """Value in the file's unit (degrees for an angle written in degrees)."""
        return self.value / UNITS[self.unit][0]


@dataclass(frozen=True)
class ValueRef:
    """An attribute that is either a number or the name of a parameter."""
    parameter: str | None
    constant: float = 0.0

    def resolve(self, values: dict[str, float]) -> float:
        return values[self.parameter] if self.parameter is not None else self.constant


@dataclass(frozen=True)
class Attachment:
    """A point on a link: from + distance * unit(toward - from), link-frame coordinates."""
    link: str
    origin: np.ndarray      # the 'from' point, link frame
    direction: np.ndarray   # unit vector, link frame
    distance: ValueRef
    from_name: str
    toward_name: str

    def local_point(self, values: dict[str, float]) -> np.ndarray:
        return self.origin + self.distance.resolve(values) * self.direction


@dataclass(frozen=True)
class LoopClosure:
    name: str
    link1: str
    placement1: tuple[np.ndarray, np.ndarray]   # (xyz, rpy) w.r.t. link1's frame
    link2: str
    placement2: tuple[np.ndarray, np.ndarray]
    redundant_axis_of: str | None


@dataclass(frozen=True)
class TwoPointElement:
    name: str
    kind: str                       # "spring" | "actuator"
    ends: tuple[Attachment, Attachment]
    stiffness: ValueRef | None = None
    free_length: ValueRef | None = None
    force: ValueRef | None = None
    action: str = "push"            # actuators: "push" drives the ends apart
    role: str = ""                  # "unlock" (actuator), "lock" (spring), or "" (see Roles)


@dataclass(frozen=True)
class JointMoment:
    name: str
    joint: str
    moment: ValueRef
    role: str = ""                  # "retraction", or "" (see Roles)


@dataclass(frozen=True)
class Uplock:
    """The up-lock: it engages the strut when ``joint`` reaches ``angle`` (rad), the end of the
    retraction stage."""
    joint: str
    angle: ValueRef


@dataclass(frozen=True)
class OvercentreAngle:
    lower_link: str
    upper_link: str
    knee: str


@dataclass(frozen=True)
class Stop:
    name: str
    coordinate: str
    lower: ValueRef


@dataclass(frozen=True)
class Roles:
    """What the analyses need, by what it does rather than by name: which attribute of which
    element is the unlock force, the retraction moment (and the strut joint it turns: theta1 is
    that joint's angle), the lowest over-centre angle the stop allows, the strut angle at the
    up-lock, and the lock spring.  ``None`` where the file has no such element."""
    unlock_force: ValueRef | None
    retraction_moment: ValueRef | None
    retraction_joint: str | None
    stop_angle: ValueRef | None
    retracted_angle: ValueRef | None
    lock_spring: TwoPointElement | None
    unlock_actuator: TwoPointElement | None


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


@dataclass
class GearDescription:
    path: str
    xml: str
    links: dict[str, LinkInfo]
    joints: dict[str, JointInfo]
    parameters: dict[str, Parameter]
    loops: list[LoopClosure]
    springs: list[TwoPointElement]
    actuators: list[TwoPointElement]
    joint_moments: list[JointMoment]
    overcentre: OvercentreAngle
    stops: list[Stop]
    gravity: np.ndarray
    paper_frame_euler: np.ndarray | None = None
    root_link: str = ""
    parent_joint_of: dict[str, str] = field(default_factory=dict)
    uplock: Uplock | None = None
    roles: Roles | None = None
    # provenance: the file read (a .xacro is expanded in memory), the xacro args set, and the
    # SHA-256 of the source file's bytes (empty for a description parsed from a string)
    source_path: str = ""
    xacro_args: dict[str, str] = field(default_factory=dict)
    sha256: str = ""
    # geometric parameters (``mlg_pin.model.geometry``): the elements that move hard points or
    # change lengths, in file order, and the parameters they use
    geometry: tuple = ()
    geometric_parameters: tuple[str, ...] = ()

    def parameter_values(self) -> dict[str, float]:
        return {n: p.value for n, p in self.parameters.items()}

    def xacro_args_text(self) -> str:
        """The xacro args the gear was built with, each in its declared unit (``l4 = 0.3284 m,
        H_on_OB = false``), for the command line's echo; '' if none."""
        return echo_args(self)

    # --- zero-pose geometry, for reports and for the paper's formulation -------------------
    def link_placement_zero(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """(R, p) of a link frame in the world with every joint at 0."""
        chain = []
        while link != self.root_link:
            j = self.joints[self.parent_joint_of[link]]
            chain.append(j)
            link = j.parent
        R, p = np.eye(3), np.zeros(3)
        for j in reversed(chain):
            Rj = rpy_matrix(j.rpy)
            p = p + R @ j.xyz
            R = R @ Rj
        return R, p

    def point_zero(self, link: str, local: np.ndarray) -> np.ndarray:
        R, p = self.link_placement_zero(link)
        return p + R @ np.asarray(local, float)


def _vec(text: str | None, n: int, what: str, default: str | None = None) -> np.ndarray:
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
    text = _req(me, "value", f"{what} <mass>")
    mass = _urdf_number(text, f"{what} <mass>: value")
    if not mass > 0.0:
        raise GearFileError(f"{what} <mass>: value '{text}' must be > 0 kg (leave out the <inertial> of a "
                            f"massless link)")
    ie = inertial.find("inertia")
    if ie is None:
        raise GearFileError(f"{what} <inertial>: needs an <inertia ixx ixy ixz iyy iyz izz>")
    c = {}
    for attr in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
        c[attr] = _urdf_number(_req(ie, attr, f"{what} <inertia>"), f"{what} <inertia>: {attr}")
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
                _vec(oe.get("xyz"), 3, f"{what} <{kind}> origin xyz", "0 0 0")
                _vec(oe.get("rpy"), 3, f"{what} <{kind}> origin rpy", "0 0 0")
            ge = ve.find("geometry")
            shapes = [] if ge is None else list(ge)
            if len(shapes) != 1:
                raise GearFileError(f"{what} <{kind}>: needs a <geometry> with one shape (box, cylinder, sphere "
                                    f"or mesh)")
            shape = shapes[0]
            if shape.tag == "mesh":
                _req(shape, "filename", f"{what} <{kind}> <mesh>")
                continue
            if shape.tag not in _SHAPES:
                raise GearFileError(f"{what} <{kind}>: unknown shape <{shape.tag}> (box, cylinder, sphere or mesh)")
            for attr, n in _SHAPES[shape.tag]:
                text = _req(shape, attr, f"{what} <{kind}> <{shape.tag}>")
                parts = text.split()
                if len(parts) != n:
                    raise GearFileError(f"{what} <{kind}> <{shape.tag}>: {attr} '{text}' needs {n} number(s)")
                for part in parts:
                    if not _urdf_number(part, f"{what} <{kind}> <{shape.tag}>: {attr}") > 0.0:
                        raise GearFileError(f"{what} <{kind}> <{shape.tag}>: {attr} '{text}' must be > 0 m")


def _check_materials(root: ET.Element, path: str) -> None:
    """Every <material><color rgba>: four numbers in [0, 1] (the viewer draws with them; a bad
    one would be clamped or dropped without a word)."""
    for me in root.iter("material"):
        ce = me.find("color")
        if ce is None:
            continue
        what = f"{path}: material '{me.get('name', '')}' <color>"
        text = _req(ce, "rgba", what)
        parts = text.split()
        if len(parts) != 4:
            raise GearFileError(f"{what}: rgba '{text}' needs 4 numbers")
        for part in parts:
            if not 0.0 <= _urdf_number(part, f"{what}: rgba") <= 1.0:
                raise GearFileError(f"{what}: rgba '{text}' must lie in [0, 1]")


def _req(e: ET.Element, attr: str, what: str) -> str:
    v = e.get(attr)
    if v is None or not v.strip():
        raise GearFileError(f"{what}: missing attribute '{attr}'")
    return v.strip()


def load_description(path: str | os.PathLike, xacro_args: dict[str, str] | None = None) -> GearDescription:
    """Parse ``path`` (a gear URDF, or its ``.xacro`` source expanded with ``xacro_args``) with its
    extension elements; raise GearFileError on any problem."""
    if not isinstance(path, (str, os.PathLike)):
        raise GearFileError(f"a gear file must be a path (str or os.PathLike; None for the bundled gear), "
                            f"not {type(path).__name__} {str(path)[:40]!r}")
    path = os.fspath(path)
    if isinstance(path, bytes):
        path = os.fsdecode(path)
    if xacro_args is not None and not isinstance(xacro_args, dict):
        raise GearFileError(f"{path}: xacro_args must be a dict of name -> value (e.g. {{'l4': '0.3284'}}), "
                            f"not a {type(xacro_args).__name__}")
    if xacro_args and not is_xacro(path):
        # the bundled URDF is generated from the bundled xacro: its args apply to that source
        if is_bundled(path) and os.path.exists(bundled_xacro()):
            path = bundled_xacro()
        else:
            raise GearFileError(
                f"{path}: xacro args given ({', '.join(sorted(map(str, xacro_args)))}) but the file is not a "
                f".xacro: give its xacro source instead (--urdf SRC.xacro; the bundled gear's is "
                f"{bundled_xacro()}), or set the URDF's parameters with --set NAME=VALUE "
                f"(gear.parameter_vector(NAME=...))")
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as exc:
        raise GearFileError(f"cannot read URDF '{path}': {exc.strerror}") from None
    if is_xacro(path):
        args = normalize_args(path, xacro_args)          # what xacro gets is what provenance records
        xml = expand(path, args)
    else:
        args = {}
        try:
            xml = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise GearFileError(f"{path}: not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset "
                                f"{exc.start}); save the URDF as UTF-8") from None
    desc = parse_description(xml, path)
    desc.source_path, desc.xacro_args, desc.sha256 = path, args, hashlib.sha256(raw).hexdigest()
    return desc


def parse_description(xml: str, path: str = "<string>") -> GearDescription:
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise GearFileError(f"{path}: malformed XML ({exc})") from None
    if root.tag != "robot":
        raise GearFileError(f"{path}: the root element is <{root.tag}>, not <robot>")

    _check_materials(root, path)
    links: dict[str, LinkInfo] = {}
    for le in root.findall("link"):
        name = _req(le, "name", f"{path}: <link>")
        _check_shapes(le, f"{path}: link '{name}'")
        mass, com = 0.0, np.zeros(3)
        inertial = le.find("inertial")
        if inertial is not None:
            mass = _inertial_mass(inertial, f"{path}: link '{name}'")
            oe = inertial.find("origin")
            if oe is not None:
                com = _vec(oe.get("xyz"), 3, f"{path}: link '{name}' inertial origin", "0 0 0")
                _vec(oe.get("rpy"), 3, f"{path}: link '{name}' inertial origin rpy", "0 0 0")
        if name in links:        # urdfdom would print its own two lines on stderr before refusing it
            raise GearFileError(f"{path}: two <link>s are named '{name}' (link names must be unique)")
        links[name] = LinkInfo(name, mass, com)
    if not links:
        raise GearFileError(f"{path}: the URDF has no <link>")

    joints: dict[str, JointInfo] = {}
    parent_joint_of: dict[str, str] = {}
    for je in root.findall("joint"):
        name = _req(je, "name", f"{path}: <joint>")
        what = f"{path}: joint '{name}'"
        jtype = _req(je, "type", what)
        pe, ce = je.find("parent"), je.find("child")
        if pe is None or ce is None:
            raise GearFileError(f"{what}: needs <parent> and <child>")
        parent, child = _req(pe, "link", what + " <parent>"), _req(ce, "link", what + " <child>")
        for ln in (parent, child):
            if ln not in links:
                raise GearFileError(f"{what}: names link '{ln}' that the URDF does not have")
        if child in parent_joint_of:
            raise GearFileError(f"{what}: link '{child}' already has parent joint "
                                f"'{parent_joint_of[child]}' (write a loop as <loop_joint>)")
        oe = je.find("origin")
        xyz = _vec(None if oe is None else oe.get("xyz"), 3, what + " origin xyz", "0 0 0")
        rpy = _vec(None if oe is None else oe.get("rpy"), 3, what + " origin rpy", "0 0 0")
        ae = je.find("axis")
        axis = _vec(None if ae is None else ae.get("xyz"), 3, what + " axis", "1 0 0")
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

    # --- parameters -----------------------------------------------------------------------
    parameters: dict[str, Parameter] = {}
    for pe in root.findall(_Q + "parameter"):
        name = _req(pe, "name", f"{path}: <mlg:parameter>")
        what = f"{path}: <mlg:parameter {name}>"
        unit = pe.get("unit", "1")
        if unit not in UNITS:
            raise GearFileError(f"{what}: unknown unit '{unit}' (known: {WRITTEN})")
        text = _req(pe, "value", what)
        try:
            value = float(text) * UNITS[unit][0]
        except ValueError:
            raise GearFileError(f"{what}: value '{pe.get('value')}' is not a number") from None
        minimum = pe.get("min")
        try:
            minimum = None if minimum is None else float(minimum) * UNITS[unit][0]
        except ValueError:
            raise GearFileError(f"{what}: min '{pe.get('min')}' is not a number") from None
        if not math.isfinite(value):
            raise GearFileError(f"{what}: value is not finite")
        if minimum is not None and not math.isfinite(minimum):
            raise GearFileError(f"{what}: min '{pe.get('min')}' is not a finite number")
        if minimum is not None and value < minimum:
            raise GearFileError(f"{what}: value {pe.get('value')} {unit} is below its minimum {pe.get('min')}")
        if name in parameters:
            raise GearFileError(f"{what}: defined twice")
        parameters[name] = Parameter(name, value, unit, minimum, pe.get("description", ""))

    used_by_forces: dict[str, str] = {}      # parameter -> the element using it (not geometry)

    def ref(e: ET.Element, attr: str, what: str, geometric: bool = False) -> ValueRef:
        text = _req(e, attr, what)
        try:
            value = float(text)
        except ValueError:
            value = None
        if value is not None:
            if not math.isfinite(value):
                raise GearFileError(f"{what}: '{attr}' = '{text}' is not a finite number")
            return ValueRef(None, value)
        if text not in parameters:
            raise GearFileError(f"{what}: '{attr}' names parameter '{text}' that the URDF does not define")
        if not geometric:
            used_by_forces.setdefault(text, what)
        return ValueRef(text)

    # --- loops ------------------------------------------------------------------------------
    loops: list[LoopClosure] = []
    for lj in root.findall("loop_joint"):
        name = _req(lj, "name", f"{path}: <loop_joint>")
        what = f"{path}: loop_joint '{name}'"
        if lj.get("type", "spherical") != "spherical":
            raise GearFileError(f"{what}: only type=\"spherical\" (point) closures are supported")
        ends = []
        for tag in ("link1", "link2"):
            e = lj.find(tag)
            if e is None:
                raise GearFileError(f"{what}: needs <{tag}>")
            ln = _req(e, "link", f"{what} <{tag}>")
            if ln not in links:
                raise GearFileError(f"{what}: names link '{ln}' that the URDF does not have")
            ends.append((ln, (_vec(e.get("xyz"), 3, f"{what} <{tag}> xyz", "0 0 0"),
                              _vec(e.get("rpy"), 3, f"{what} <{tag}> rpy", "0 0 0"))))
        red = lj.get(_Q + "redundant_axis_of")
        if red is not None and (red not in joints or joints[red].type not in ("revolute", "continuous")):
            raise GearFileError(f"{what}: mlg:redundant_axis_of names '{red}', not a revolute joint of the URDF")
        loops.append(LoopClosure(name, ends[0][0], ends[0][1], ends[1][0], ends[1][1], red))

    loop_points = {}
    for lp in loops:
        loop_points[(lp.link1, lp.name)] = lp.placement1[0]
        loop_points[(lp.link2, lp.name)] = lp.placement2[0]

    def link_point(link: str, ref_name: str, what: str) -> np.ndarray:
        if ref_name == "com":
            return links[link].com
        j = joints.get(ref_name)
        if j is not None:
            if j.child == link:
                return np.zeros(3)
            if j.parent == link:
                return j.xyz
        if (link, ref_name) in loop_points:
            return loop_points[(link, ref_name)]
        raise GearFileError(f"{what}: '{ref_name}' is not 'com', a joint of link '{link}' or a loop end on it")

    def attachment(e: ET.Element, what: str) -> Attachment:
        ln = _req(e, "link", what)
        if ln not in links:
            raise GearFileError(f"{what}: names link '{ln}' that the URDF does not have")
        fr, to = _req(e, "from", what), _req(e, "toward", what)
        o = link_point(ln, fr, what)
        t = link_point(ln, to, what)
        d = t - o
        nd = np.linalg.norm(d)
        if nd < 1e-9:
            raise GearFileError(f"{what}: 'from' and 'toward' are the same point")
        return Attachment(ln, o, d / nd, ref(e, "distance", what), fr, to)

    def two_point(e: ET.Element, kind: str) -> TwoPointElement:
        name = _req(e, "name", f"{path}: <mlg:{kind}>")
        what = f"{path}: <mlg:{kind} {name}>"
        ends = e.findall(_Q + "end")
        if len(ends) != 2:
            raise GearFileError(f"{what}: needs exactly two <mlg:end>")
        a = (attachment(ends[0], what + " end 1"), attachment(ends[1], what + " end 2"))
        role = e.get("role", "")
        if kind == "spring":
            if role not in ("", "lock"):
                raise GearFileError(f"{what}: role must be 'lock' (or absent), not '{role}'")
            return TwoPointElement(name, kind, a, stiffness=ref(e, "stiffness", what),
                                   free_length=ref(e, "free_length", what), role=role)
        if role not in ("", "unlock"):
            raise GearFileError(f"{what}: role must be 'unlock' (or absent), not '{role}'")
        action = e.get("action", "push")
        if action not in ("push", "pull"):
            raise GearFileError(f"{what}: action must be 'push' or 'pull', not '{action}'")
        return TwoPointElement(name, kind, a, force=ref(e, "force", what), action=action, role=role)

    springs = [two_point(e, "spring") for e in root.findall(_Q + "spring")]
    actuators = [two_point(e, "actuator") for e in root.findall(_Q + "actuator")]

    joint_moments = []
    for e in root.findall(_Q + "joint_moment"):
        name = _req(e, "name", f"{path}: <mlg:joint_moment>")
        what = f"{path}: <mlg:joint_moment {name}>"
        jn = _req(e, "joint", what)
        if jn not in joints or joints[jn].type not in ("revolute", "continuous"):
            raise GearFileError(f"{what}: names '{jn}', not a revolute joint of the URDF")
        role = e.get("role", "")
        if role not in ("", "retraction"):
            raise GearFileError(f"{what}: role must be 'retraction' (or absent), not '{role}'")
        joint_moments.append(JointMoment(name, jn, ref(e, "moment", what), role))

    oc = root.find(_Q + "overcentre_angle")
    if oc is None:
        raise GearFileError(f"{path}: needs an <mlg:overcentre_angle> element")
    what = f"{path}: <mlg:overcentre_angle>"
    overcentre = OvercentreAngle(_req(oc, "lower_link", what), _req(oc, "upper_link", what), _req(oc, "knee", what))
    for ln in (overcentre.lower_link, overcentre.upper_link):
        if ln not in links:
            raise GearFileError(f"{what}: names link '{ln}' that the URDF does not have")
    kj = joints.get(overcentre.knee)
    if kj is None or kj.parent != overcentre.lower_link or kj.child != overcentre.upper_link:
        raise GearFileError(f"{what}: knee '{overcentre.knee}' must be the joint from "
                            f"'{overcentre.lower_link}' to '{overcentre.upper_link}'")

    stops = []
    for e in root.findall(_Q + "stop"):
        name = _req(e, "name", f"{path}: <mlg:stop>")
        what = f"{path}: <mlg:stop {name}>"
        if e.get("coordinate") != "overcentre_angle":
            raise GearFileError(f"{what}: coordinate must be 'overcentre_angle'")
        stops.append(Stop(name, "overcentre_angle", ref(e, "lower", what)))

    uplock = None
    ue = root.find(_Q + "uplock")
    if ue is not None:
        what = f"{path}: <mlg:uplock>"
        jn = _req(ue, "joint", what)
        if jn not in joints or joints[jn].type not in ("revolute", "continuous"):
            raise GearFileError(f"{what}: names '{jn}', not a revolute joint of the URDF")
        uplock = Uplock(jn, ref(ue, "angle", what))

    ge = root.find(_Q + "gravity")
    gravity = _vec(None if ge is None else ge.get("xyz"), 3, f"{path}: <mlg:gravity>", "0 0 -9.81")

    pf = root.find(_Q + "paper_frame")
    paper_euler = None
    if pf is not None:
        unit = pf.get("unit", "rad")
        if unit not in ("rad", "deg"):
            raise GearFileError(f"{path}: <mlg:paper_frame>: unit must be rad or deg")
        paper_euler = _vec(pf.get("euler"), 3, f"{path}: <mlg:paper_frame> euler") * UNITS[unit][0]

    roles = _roles(path, springs, actuators, joint_moments, stops, uplock)
    edits = geometry.parse(root, path, lambda e, a, w: ref(e, a, w, geometric=True), joints, links, loops)
    geo_names = tuple(n for n in parameters if any(n in ed.parameters for ed in edits))
    for n in geo_names:
        if n in used_by_forces:
            raise GearFileError(f"{used_by_forces[n]}: uses parameter '{n}', which is geometric (an "
                                f"<mlg:{next(ed.kind for ed in edits if n in ed.parameters)}> changes the "
                                f"mechanism with it): give the element its own parameter")
    desc = GearDescription(path, xml, links, joints, parameters, loops, springs, actuators,
                           joint_moments, overcentre, stops, gravity, paper_euler, roots[0], parent_joint_of,
                           uplock, roles, geometry=edits, geometric_parameters=geo_names)
    geometry.check(desc, edits)
    return desc


def _the_one(items, role: str, what: str, path: str):
    """The element playing ``role``: the one marked with it, or the only one of its kind."""
    marked = [e for e in items if e.role == role]
    if len(marked) > 1:
        raise GearFileError(f"{path}: {len(marked)} {what}s have role=\"{role}\"; only one may")
    if marked:
        return marked[0]
    return items[0] if len(items) == 1 else None


def _roles(path, springs, actuators, joint_moments, stops, uplock) -> Roles:
    spring = _the_one(springs, "lock", "<mlg:spring>", path)
    actuator = _the_one(actuators, "unlock", "<mlg:actuator>", path)
    moment = _the_one(joint_moments, "retraction", "<mlg:joint_moment>", path)
    if uplock is not None and (moment is None or uplock.joint != moment.joint):
        raise GearFileError(f"{path}: <mlg:uplock> must name the joint of the retraction moment "
                            f"('{moment.joint if moment else '(none)'}'), not '{uplock.joint}'")
    if len(stops) > 1:
        raise GearFileError(f"{path}: only one <mlg:stop> on the over-centre angle is supported")
    return Roles(unlock_force=actuator.force if actuator else None,
                 retraction_moment=moment.moment if moment else None,
                 retraction_joint=moment.joint if moment else None,
                 stop_angle=stops[0].lower if stops else None,
                 retracted_angle=uplock.angle if uplock else None,
                 lock_spring=spring, unlock_actuator=actuator)
