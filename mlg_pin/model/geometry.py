"""Geometric parameters: ``<mlg:parameter>``s that move hard points and change link lengths.

A force parameter (a spring constant, a load) enters the equations as a number; a geometric one
changes the mechanism itself: Pinocchio's joint placements, the loop points, a link's mass
properties.  Each is declared by an element that says what it does, applied in file order
(namespace ``urn:mlg-pin``; every number attribute may name a parameter instead):

``<mlg:move joint="J" by="X Y Z" [axis_through="J0"]/>``
    Translate joint J's origin by (X, Y, Z) (J's parent frame): everything J carries moves with
    it.  ``axis_through``: J's axis stays on the line through joint J0's origin (same parent):
    J's placement turns by the smallest rotation that re-aims the axis there.  The bundled gear's
    deflection of the airframe point A moves the side-stay's universal joint, and its fold axis
    stays on the airframe line O-A.
``<mlg:move loop="L" link="LINK" by="X Y Z"/>``
    Translate loop L's end on LINK (LINK's frame): the deflection of a strut point such as B.
``<mlg:length link="LINK" to="JOINT|LOOP" length="L" [inertia="rod|fixed"]/>``
    The distance from LINK's frame origin to its child joint (or its end of a loop) becomes L,
    along the same direction.  ``inertia="rod"`` (default): the link is a slender rod between the
    two, its CG at the middle and I = m L^2/12 (1 - d d^T), as Table 1's links; the cylinder drawn
    along it follows.  ``"fixed"`` keeps its mass properties as written.
``<mlg:mass link="LINK" mass="M"/>``
    The link's mass becomes M, its CG where it is and its inertia tensor scaled with it (a part
    of the same shape, heavier or lighter: a mass tolerance).
``<mlg:turn link="LINK" loops="L1 L2" about="J" angle="A"/>``
    Turn the named loop ends on LINK about joint J's axis line (the zero pose; right-handed about
    the axis as the file orients it): the side-stay plane angle turns the strut points B and H
    about OA, so that the side-stay plane OAB turns about OA.

A parameter's value in the file is the one its geometry is written at: a length is checked
against the file's own distance at load (a hand edit of one number is refused, naming it), a
deflection or angle is normally 0.  ``apply`` writes the gear at other values as URDF text: the
same change an engineer would make by hand, so a model at those values is a model of that file
(``NamedParameters.at``).
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..errors import GearFileError
from ..units import UNITS
from .frames import cross, rpy_matrix

NS = "urn:mlg-pin"
_Q = "{%s}" % NS
#: how far (m) a file's geometry may be from what its geometric parameters say (the file is
#: written at full precision from its xacro source; 7-digit hand-written files leave ~1e-7)
GEOMETRY_TOL = 1e-6

KINDS = ("move", "length", "mass", "turn")
_I3 = np.eye(3)


@dataclass(frozen=True)
class Edit:
    """One geometric element: ``kind`` and its attributes; ``refs`` are the ValueRefs of its
    numbers (``by``: three, ``length``/``angle``: one)."""
    kind: str
    what: str                 # the element, for messages
    refs: tuple
    joint: str | None = None        # move joint / turn about
    loop: str | None = None         # move loop
    loops: tuple = ()               # turn
    link: str | None = None         # move loop / length / turn
    to: str | None = None           # length
    axis_through: str | None = None
    inertia: str = "rod"

    @property
    def parameters(self) -> tuple[str, ...]:
        return tuple(r.parameter for r in self.refs if r.parameter is not None)


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about the unit vector ``axis`` (Rodrigues)."""
    x, y, z = np.asarray(axis, float).tolist()
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return _I3 + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _norm(v: np.ndarray) -> float:
    """|v| of a 3-vector, rounded as ``np.linalg.norm`` rounds it (sqrt of v.v) without its
    dispatch (``solve`` runs for every new geometry)."""
    return math.sqrt(v.dot(v))


def _aim(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking the unit vector a to the unit vector b."""
    k = cross(a, b)
    s, c = _norm(k), float(a @ b)
    if s < 1e-15:
        return _I3.copy()
    return _rot(k / s, math.atan2(s, c))


def _matrix_rpy(R: np.ndarray) -> np.ndarray:
    import pinocchio as pin
    return np.asarray(pin.rpy.matrixToRpy(np.asarray(R, float)), float)


def parse(root: ET.Element, path: str, ref, joints, links, loops) -> tuple[Edit, ...]:
    """The file's geometric elements, checked against the tree (names exist, frames agree)."""
    loop_by_name = {lp.name: lp for lp in loops}
    edits = []
    for kind in KINDS:
        for e in root.findall(_Q + kind):
            edits.append((kind, e))
    # file order: the order elements appear in the document
    order = {id(e): i for i, e in enumerate(root.iter())}
    edits.sort(key=lambda ke: order[id(ke[1])])
    out = []
    for kind, e in edits:
        what = f"{path}: <mlg:{kind}{' ' + e.get('joint', e.get('loop', e.get('link', '')))}>"

        def refs(attr, n):
            text = e.get(attr)
            if text is None:
                raise GearFileError(f"{what}: missing attribute '{attr}'")
            parts = text.split()
            if len(parts) != n:
                raise GearFileError(f"{what}: '{attr}' = '{text}' needs {n} number(s) or parameter name(s)")
            tmp = ET.Element("x")
            got = []
            for part in parts:
                tmp.set(attr, part)
                got.append(ref(tmp, attr, what))
            return tuple(got)

        def need(name, role, kind, known):
            """The attribute ``role`` naming a ``kind`` (link or joint) of the URDF."""
            if name is None:
                raise GearFileError(f"{what}: missing attribute '{role}'")
            if name not in known:
                raise GearFileError(f"{what}: names {kind} '{name}' that the URDF does not have")
            return name

        def need_link(name, role="link"):
            return need(name, role, "link", links)

        def need_joint(name, role="joint"):
            return need(name, role, "joint", joints)

        def need_loop_end(name, link):
            lp = loop_by_name.get(name)
            if lp is None:
                raise GearFileError(f"{what}: names loop '{name}' that the URDF does not have")
            if link not in (lp.link1, lp.link2):
                raise GearFileError(f"{what}: loop '{name}' has no end on link '{link}'")
            return name

        if kind == "move":
            if (e.get("joint") is None) == (e.get("loop") is None):
                raise GearFileError(f"{what}: give joint=\"...\" or loop=\"...\" link=\"...\"")
            if e.get("joint") is not None:
                j = need_joint(e.get("joint"))
                through = e.get("axis_through")
                if through is not None:
                    need_joint(through, "axis_through")
                    if joints[through].parent != joints[j].parent:
                        raise GearFileError(f"{what}: axis_through joint '{through}' must have the same parent "
                                            f"link as '{j}' ('{joints[j].parent}')")
                    if joints[j].type not in ("revolute", "continuous", "prismatic"):
                        raise GearFileError(f"{what}: axis_through needs a joint with an axis")
                out.append(Edit(kind, what, refs("by", 3), joint=j, axis_through=through))
            else:
                link = need_link(e.get("link"))
                out.append(Edit(kind, what, refs("by", 3), loop=need_loop_end(e.get("loop"), link), link=link))
        elif kind == "length":
            link = need_link(e.get("link"))
            to = e.get("to")
            if to is None:
                raise GearFileError(f"{what}: missing attribute 'to'")
            if not ((to in joints and joints[to].parent == link) or
                    (to in loop_by_name and link in (loop_by_name[to].link1, loop_by_name[to].link2))):
                raise GearFileError(f"{what}: to='{to}' is neither a child joint of '{link}' nor a loop end on it")
            inertia = e.get("inertia", "rod")
            if inertia not in ("rod", "fixed"):
                raise GearFileError(f"{what}: inertia must be 'rod' or 'fixed', not '{inertia}'")
            out.append(Edit(kind, what, refs("length", 1), link=link, to=to, inertia=inertia))
        elif kind == "mass":
            link = need_link(e.get("link"))
            out.append(Edit(kind, what, refs("mass", 1), link=link))
        else:
            link = need_link(e.get("link"))
            names = tuple((e.get("loops") or "").split())
            if not names:
                raise GearFileError(f"{what}: missing attribute 'loops'")
            for n in names:
                need_loop_end(n, link)
            about = need_joint(e.get("about"), "about")
            if joints[about].type not in ("revolute", "continuous"):
                raise GearFileError(f"{what}: about='{about}' is not a revolute joint")
            out.append(Edit(kind, what, refs("angle", 1), loops=names, link=link, joint=about))
    return tuple(out)


# ------------------------------------------------------------------------ the working geometry
class Working:
    """The file's geometry as numbers that ``solve`` edits: joint origins, loop ends, inertials
    (``values``: every parameter's value, SI, the geometric ones as asked).  ``start``: the
    file's own ``Working`` (a ``Solver``'s), whose dicts are copied and whose rotations and
    zero-pose placements are shared (the file's numbers, found once)."""

    def __init__(self, desc, values: dict[str, float] | None = None, start: "Working | None" = None):
        self.desc = desc
        self.values = desc.parameter_values() if values is None else values
        # the file's arrays, replaced (never written into) by an edit
        if start is None:
            self.joint_xyz = {n: j.xyz for n, j in desc.joints.items()}
            self.joint_rpy = {n: j.rpy for n, j in desc.joints.items()}
            self.loop_xyz = {}
            for lp in desc.loops:
                self.loop_xyz[(lp.name, lp.link1)] = lp.placement1[0]
                self.loop_xyz[(lp.name, lp.link2)] = lp.placement2[0]
            self._file = {}               # the file's rotations and zero-pose placements, as found
        else:
            self.joint_xyz, self.joint_rpy = dict(start.joint_xyz), dict(start.joint_rpy)
            self.loop_xyz, self._file = dict(start.loop_xyz), start._file
        self.moved_joints = set()         # joints whose origin (or rpy) an element changed
        self.length_edits = {}            # link -> (new vector to 'to', old vector, inertia mode)
        self.masses = {}                  # link -> new mass (kg)

    def rotation(self, joint: str) -> np.ndarray:
        """The rotation of the joint's rpy as edited so far (the file's found once; not to be
        written into)."""
        rpy = self.joint_rpy[joint]
        known = self._file.get(joint)
        if known is not None and known[0] is rpy:
            return known[1]
        R = rpy_matrix(rpy)
        if rpy is self.desc.joints[joint].rpy:
            self._file[joint] = (rpy, R)
        return R

    def placement_zero(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """(R, p) of a link's frame in the world with every joint at 0, as edited so far (the
        file's found once: a chain no element moved; not to be written into)."""
        d = self.desc
        chain = self._file.get(("chain", link))
        if chain is None:
            chain, at = [], link
            while at != d.root_link:
                jn = d.parent_joint_of[at]
                chain.append(jn)
                at = d.joints[jn].parent
            chain = self._file[("chain", link)] = tuple(reversed(chain))
        unmoved = all(self.joint_xyz[jn] is d.joints[jn].xyz and self.joint_rpy[jn] is d.joints[jn].rpy
                      for jn in chain)
        known = self._file.get(("zero", link)) if unmoved else None
        if known is not None:
            return known
        R, p = np.eye(3), np.zeros(3)
        for jn in chain:
            p = p + R @ self.joint_xyz[jn]
            R = R @ self.rotation(jn)
        if unmoved:
            self._file[("zero", link)] = (R, p)
        return R, p

    def vector_to(self, link: str, to: str) -> np.ndarray:
        j = self.desc.joints.get(to)
        if j is not None and j.parent == link:
            return self.joint_xyz[to]
        return self.loop_xyz[(to, link)]

    def set_vector_to(self, link: str, to: str, v: np.ndarray) -> None:
        j = self.desc.joints.get(to)
        if j is not None and j.parent == link:
            self.joint_xyz[to] = v
            self.moved_joints.add(to)
        else:
            self.loop_xyz[(to, link)] = v


def _axis_in_parent(w: Working, joint: str) -> np.ndarray:
    return w.rotation(joint) @ w.desc.joints[joint].axis


def check(desc, edits: tuple[Edit, ...]) -> None:
    """The file's geometry agrees with its geometric parameters' values: a length element's
    distance is its parameter's value, an ``axis_through`` axis passes through that point.
    One GearFileError naming the element otherwise (a hand edit of one of the numbers)."""
    w = Working(desc)
    values = desc.parameter_values()
    for ed in edits:
        if ed.kind == "length":
            want = ed.refs[0].resolve(values)
            v = w.vector_to(ed.link, ed.to)
            have = float(np.linalg.norm(v))
            if not want > 0.0:
                raise GearFileError(f"{ed.what}: the length must be > 0 m, not {want:g}")
            if abs(have - want) > GEOMETRY_TOL:
                name = ed.refs[0].parameter or "length"
                raise GearFileError(f"{ed.what}: '{ed.link}' reaches '{ed.to}' at {have:.7g} m but {name} = "
                                    f"{want:.7g} m: the file's numbers disagree (edit the length through "
                                    f"its parameter or the xacro source, not one number)")
            if ed.inertia == "rod":
                _check_rod(desc, ed, v)
        elif ed.kind == "mass":
            want, have = ed.refs[0].resolve(values), desc.links[ed.link].mass
            if not want > 0.0:
                raise GearFileError(f"{ed.what}: the mass must be > 0 kg, not {want:g}")
            if abs(have - want) > 1e-9 * max(1.0, want):
                name = ed.refs[0].parameter or "mass"
                raise GearFileError(f"{ed.what}: link '{ed.link}' weighs {have:.7g} kg in the file but {name} = "
                                    f"{want:.7g} kg: the file's numbers disagree")
        elif ed.kind == "move" and ed.axis_through is not None:
            a = _axis_in_parent(w, ed.joint)
            r = w.joint_xyz[ed.joint] - w.joint_xyz[ed.axis_through]
            off = float(np.linalg.norm(np.cross(a, r)))
            if off > GEOMETRY_TOL:
                raise GearFileError(f"{ed.what}: the axis of '{ed.joint}' passes {off:.3g} m from the origin of "
                                    f"'{ed.axis_through}' (axis_through): the file's numbers disagree")


def _inertial(desc, link: str):
    root = ET.fromstring(desc.xml)
    for le in root.findall("link"):
        if le.get("name") == link:
            return le, le.find("inertial")
    return None, None


def _rod_tensor(m: float, L: float, d: np.ndarray) -> np.ndarray:
    return m * L * L / 12.0 * (_I3 - d[:, None] * d)     # (d d^T as np.outer makes it)


def _check_rod(desc, ed: Edit, v: np.ndarray) -> None:
    _, ie = _inertial(desc, ed.link)
    if ie is None:
        return                     # massless: nothing to keep
    li = desc.links[ed.link]
    L = float(np.linalg.norm(v))
    d = v / L
    oe = ie.find("origin")
    rpy = np.zeros(3) if oe is None else np.array([float(t) for t in (oe.get("rpy") or "0 0 0").split()])
    c = ie.find("inertia")
    I = np.array([[float(c.get("ixx")), float(c.get("ixy")), float(c.get("ixz"))],
                  [float(c.get("ixy")), float(c.get("iyy")), float(c.get("iyz"))],
                  [float(c.get("ixz")), float(c.get("iyz")), float(c.get("izz"))]])
    want = _rod_tensor(li.mass, L, d)
    if (np.linalg.norm(li.com - L / 2 * d) > GEOMETRY_TOL or np.any(np.abs(rpy) > 1e-12)
            or np.linalg.norm(I - want) > 1e-5 * max(np.trace(want), 1e-300)):
        raise GearFileError(f"{ed.what}: link '{ed.link}' is not a slender rod with its CG at its centre, so "
                            f"inertia=\"rod\" cannot keep it one (write inertia=\"fixed\" to keep its mass "
                            f"properties as they are)")


# ------------------------------------------------------------------------ apply
def _fmt(v: float) -> str:
    return repr(float(v) + 0.0)          # full precision; -0.0 written as 0.0


def _xyz(v) -> str:
    return " ".join(_fmt(c) for c in v)


def apply(desc, edits: tuple[Edit, ...], values: dict[str, float]) -> str:
    """URDF text of the gear ``desc`` with its geometric parameters at ``values`` (SI, name ->
    value; the others keep the file's): ``write`` of ``solve``."""
    return write(solve(desc, edits, values))


def solve(desc, edits: tuple[Edit, ...], values: dict[str, float]) -> Working:
    """The geometry of the gear ``desc`` with its geometric parameters at ``values`` (SI), as
    numbers: each element applied, in file order, for the change from the file's value (a move,
    a turn) or to the new value (a length).  A geometry no element can make (a length or mass
    not > 0, an axis through its own point): GearFileError naming the element."""
    return Solver(desc, edits).solve(values)


class Solver:
    """``solve`` for one file, its variants one after another: the file's values, numbers,
    rotations and zero-pose placements found once (a tolerance study solves a new geometry per
    sample), the same numbers as ``solve`` to the last bit."""

    def __init__(self, desc, edits: tuple[Edit, ...]):
        self.desc, self.edits = desc, edits
        self.file = Working(desc)
        # each element's numbers at the file's values
        self.file_refs = tuple(tuple(r.resolve(self.file.values) for r in ed.refs) for ed in edits)

    def solve(self, values: dict[str, float]) -> Working:
        """``solve(desc, edits, values)``."""
        new_values = {**self.file.values, **values}
        w = Working(self.desc, new_values, self.file)
        for ed, at_file in zip(self.edits, self.file_refs):
            if ed.kind == "move":
                delta = np.array([r.resolve(new_values) - v for r, v in zip(ed.refs, at_file)])
                if ed.joint is not None:
                    t_old = w.joint_xyz[ed.joint]
                    t_new = t_old + delta
                    if ed.axis_through is not None:
                        a = _axis_in_parent(w, ed.joint)
                        r = t_new - w.joint_xyz[ed.axis_through]
                        nr = _norm(r)
                        if nr < 1e-9:
                            raise GearFileError(f"{ed.what}: the move puts '{ed.joint}' on '{ed.axis_through}': "
                                                f"no axis through both")
                        b = r / nr if a @ r >= 0 else -r / nr
                        R0 = _aim(a, b)
                        w.joint_rpy[ed.joint] = _matrix_rpy(R0 @ w.rotation(ed.joint))
                    w.joint_xyz[ed.joint] = t_new
                    w.moved_joints.add(ed.joint)
                else:
                    w.loop_xyz[(ed.loop, ed.link)] = w.loop_xyz[(ed.loop, ed.link)] + delta
            elif ed.kind == "length":
                L = ed.refs[0].resolve(new_values)
                if not (math.isfinite(L) and L > 0.0):
                    raise GearFileError(f"{ed.what}: the length must be > 0 m, not {L:g}")
                v = w.vector_to(ed.link, ed.to)
                v_new = v / _norm(v) * L
                w.length_edits[ed.link] = (v_new, v, ed.inertia)      # (arrays are replaced, never written into)
                w.set_vector_to(ed.link, ed.to, v_new)
            elif ed.kind == "mass":
                mass = ed.refs[0].resolve(new_values)
                if not (math.isfinite(mass) and mass > 0.0):
                    raise GearFileError(f"{ed.what}: the mass must be > 0 kg, not {mass:g}")
                w.masses[ed.link] = mass
            else:
                dphi = ed.refs[0].resolve(new_values) - at_file[0]
                Rp, pp = w.placement_zero(w.desc.joints[ed.joint].parent)
                origin_w = pp + Rp @ w.joint_xyz[ed.joint]
                axis_w = Rp @ _axis_in_parent(w, ed.joint)
                Rl, pl = w.placement_zero(ed.link)
                c = Rl.T @ (origin_w - pl)
                R = _rot(Rl.T @ axis_w, dphi)
                for lname in ed.loops:
                    w.loop_xyz[(lname, ed.link)] = c + R @ (w.loop_xyz[(lname, ed.link)] - c)
        return w


class Inertial(NamedTuple):
    """A link's ``<inertial>`` as numbers: mass (kg), CG and frame (xyz, rpy in the link's
    frame), and the tensor (kg*m^2, 3 x 3, about the CG in that frame).  (A named tuple: a
    variant makes one per edited link.)"""
    mass: float
    xyz: np.ndarray
    rpy: np.ndarray
    tensor: np.ndarray


def inertials(desc) -> dict[str, Inertial]:
    """Every link's ``<inertial>`` of the file, as written (a link without one is absent)."""
    out = {}
    for le in ET.fromstring(desc.xml).findall("link"):
        ie = le.find("inertial")
        if ie is None:
            continue
        oe = ie.find("origin")
        xyz, rpy = [np.array([float(t) for t in ((None if oe is None else oe.get(a)) or "0 0 0").split()])
                    for a in ("xyz", "rpy")]
        c = {a: float(ie.find("inertia").get(a)) for a, _ in _INERTIA_ATTRS}
        I = np.array([[c["ixx"], c["ixy"], c["ixz"]], [c["ixy"], c["iyy"], c["iyz"]], [c["ixz"], c["iyz"], c["izz"]]])
        out[le.get("name")] = Inertial(float(ie.find("mass").get("value")), xyz, rpy, I)
    return out


def edited_inertial(w: Working, link: str, file_inertial: Inertial) -> Inertial:
    """A link's inertial in the geometry ``w``: a new mass scales the tensor with it (the same
    shape, heavier or lighter); a length edit with inertia="rod" makes it the slender rod of the
    new length and mass (its CG at the middle, I = m L^2/12 (1 - d d^T))."""
    it = file_inertial
    mass = w.masses.get(link)
    edit = w.length_edits.get(link)
    if edit is not None and edit[2] == "rod":
        mass = it.mass if mass is None else mass
        L = _norm(edit[0])
        d = edit[0] / L
        return Inertial(mass, L / 2 * d, it.rpy, _rod_tensor(mass, L, d))
    if mass is not None:
        return Inertial(mass, it.xyz, it.rpy, it.tensor * mass / it.mass)
    return it


_INERTIA_ATTRS = (("ixx", (0, 0)), ("ixy", (0, 1)), ("ixz", (0, 2)), ("iyy", (1, 1)), ("iyz", (1, 2)),
                  ("izz", (2, 2)))


def write(w: Working) -> str:
    """The URDF text of the geometry ``w``: the file's text with the numbers ``solve`` changed
    (joint origins, loop ends, inertials, the cylinder drawn along a link of a new length, the
    geometric parameters' values)."""
    desc, values = w.desc, w.values
    ET.register_namespace("mlg", NS)
    root = ET.fromstring(desc.xml)
    for je in root.findall("joint"):
        n = je.get("name")
        if not (np.array_equal(w.joint_xyz[n], desc.joints[n].xyz) and np.array_equal(w.joint_rpy[n], desc.joints[n].rpy)):
            oe = je.find("origin")
            if oe is None:
                oe = ET.SubElement(je, "origin")
            oe.set("xyz", _xyz(w.joint_xyz[n]))
            oe.set("rpy", _xyz(w.joint_rpy[n]))
    for lj in root.findall("loop_joint"):
        for tag in ("link1", "link2"):
            e = lj.find(tag)
            key = (lj.get("name"), e.get("link"))
            e.set("xyz", _xyz(w.loop_xyz[key]))
    file_inertials = inertials(desc)
    for le in root.findall("link"):
        name = le.get("name")
        ie = le.find("inertial")
        edit = w.length_edits.get(name)
        if ie is not None and (name in w.masses or (edit is not None and edit[2] == "rod")):
            it = edited_inertial(w, name, file_inertials[name])
            ie.find("mass").set("value", _fmt(it.mass))
            if edit is not None and edit[2] == "rod":
                ie.find("origin").set("xyz", _xyz(it.xyz))
            ce = ie.find("inertia")
            for attr, (i, j) in _INERTIA_ATTRS:
                ce.set(attr, _fmt(it.tensor[i, j]))
        if edit is None:
            continue
        v_new, v_old, inertia = edit
        L, L0 = float(np.linalg.norm(v_new)), float(np.linalg.norm(v_old))
        d = v_new / L
        # the cylinder drawn from the frame along the link follows its length
        for ve in le.findall("visual"):
            oe, cyl = ve.find("origin"), ve.find("geometry/cylinder")
            if oe is None or cyl is None:
                continue
            o = np.array([float(t) for t in (oe.get("xyz") or "0 0 0").split()])
            if np.linalg.norm(o - v_old / 2) < 1e-9 and abs(float(cyl.get("length")) - L0) < 1e-9:
                oe.set("xyz", _xyz(L / 2 * d))
                cyl.set("length", _fmt(L))
    for pe in root.findall(_Q + "parameter"):
        n = pe.get("name")
        if n in values and values[n] != desc.parameters[n].value:
            pe.set("value", _fmt(values[n] / UNITS[desc.parameters[n].unit][0]))
    return ET.tostring(root, encoding="unicode")
