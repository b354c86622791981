"""Read a gear URDF and its ``mlg:`` extension elements into a plain description.

This module knows XML, not mechanics: it checks that every name an extension element uses
exists, converts units to SI and resolves attachment points to link-frame coordinates.  The
kinematic tree itself is read by Pinocchio (``mlg_pin.model.exact``) from the very same file, and
checked as Pinocchio's parser reads it by ``urdf_tree``; nothing here repeats a number of the file.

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
``<mlg:gravity xyz [load_factor]/>``: gravity, times the load factor (a number or a
dimensionless parameter, default 1: the up-lock's holding margin is the largest one it holds at);
``<mlg:paper_frame euler unit/>``.
``<mlg:locked_state name stop near unlocks_toward/>``
    One locked state of the lock links: they rest on the named stop, in the assembly reached
    from the retraction joint's angle ``near`` (a number in rad, or an angle parameter: it picks
    which end of the stroke), and the retraction moment loads the stay away from the lock when it
    is positive (``unlocks_toward="retraction"``, as the main gear's down-lock) or negative
    (``"extension"``, as a nose gear's up-lock).  A file without one has implicit locked states:
    ``down_lock`` on its one stop (near = 0, unlocks toward retraction) and, with an
    ``<mlg:uplock>``, ``up_lock``, the strut catch (no lock links, so no critical unlock force).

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
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from ..errors import GearFileError
from ..units import UNITS, WRITTEN
from . import geometry
from .bundled import is_bundled
from .description_parts import (UNLOCKS_TOWARD, Attachment, JointMoment, LockedState, LoopClosure, OvercentreAngle,
                                Parameter, Roles, Stop, TwoPointElement, Uplock, ValueRef)
from .frames import rpy_matrix
from .urdf_tree import JointInfo, LinkInfo, check_materials, read_joints, read_links, required, vector
from .xacro_source import bundled_xacro, echo_args, expand, is_xacro, normalize_args

NS = "urn:mlg-pin"
_Q = "{%s}" % NS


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
    # the locked states, in file order (the implicit ones of a file without <mlg:locked_state>),
    # and gravity's load factor (None: 1)
    locked_states: dict[str, LockedState] = field(default_factory=dict)
    gravity_load_factor: ValueRef | None = None

    @property
    def default_locked_state(self) -> LockedState | None:
        """The locked state the analyses take unless told: the first of the lock links (None
        without a stop)."""
        return next((s for s in self.locked_states.values() if s.kind == "lock_links"), None)

    def locked_state(self, name: str | None = None) -> LockedState:
        """The locked state ``name`` (None: the default one); GearFileError, one line, naming the
        gear's locked states, if it has none of that name (or no lock-link one for None)."""
        known = ", ".join(self.locked_states) or "none"
        if name is None:
            state = self.default_locked_state
            if state is None:
                raise GearFileError(f"{self.path}: the gear has no locked state of its lock links (it needs "
                                    f"an <mlg:stop>; its locked states: {known})")
            return state
        if not isinstance(name, str) or name not in self.locked_states:
            raise GearFileError(f"{self.path}: no locked state '{str(name)[:40]}' (the gear has: {known})")
        return self.locked_states[name]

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
    """The description of the gear URDF text ``xml`` (``path`` names it in messages): its tree
    (``urdf_tree``), then each kind of ``mlg:`` element in turn (``_Elements``), its roles and
    its geometric parameters (``geometry``); GearFileError, one line, on any problem."""
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise GearFileError(f"{path}: malformed XML ({exc})") from None
    if root.tag != "robot":
        raise GearFileError(f"{path}: the root element is <{root.tag}>, not <robot>")

    check_materials(root, path)
    links = read_links(root, path)
    joints, parent_joint_of, root_link = read_joints(root, path, links)
    el = _Elements(root, path, links, joints)
    springs = el.two_points("spring")
    actuators = el.two_points("actuator")
    joint_moments = el.joint_moments()
    overcentre = el.overcentre()
    stops = el.stops()
    uplock = el.uplock()
    ge = root.find(_Q + "gravity")
    gravity = vector(None if ge is None else ge.get("xyz"), 3, f"{path}: <mlg:gravity>", "0 0 -9.81")
    load_factor = el.load_factor(ge)
    paper_euler = el.paper_frame()

    locked = el.locked_states(stops, uplock, joint_moments)
    roles = _roles(path, springs, actuators, joint_moments, stops, uplock, locked)
    edits = geometry.parse(root, path, lambda e, a, w: el.ref(e, a, w, geometric=True), joints, links, el.loops)
    geo_names = tuple(n for n in el.parameters if any(n in ed.parameters for ed in edits))
    for n in geo_names:
        if n in el.used_by_forces:
            raise GearFileError(f"{el.used_by_forces[n]}: uses parameter '{n}', which is geometric (an "
                                f"<mlg:{next(ed.kind for ed in edits if n in ed.parameters)}> changes the "
                                f"mechanism with it): give the element its own parameter")
    desc = GearDescription(path, xml, links, joints, el.parameters, el.loops, springs, actuators,
                           joint_moments, overcentre, stops, gravity, paper_euler, root_link, parent_joint_of,
                           uplock, roles, geometry=edits, geometric_parameters=geo_names,
                           locked_states=locked, gravity_load_factor=load_factor)
    geometry.check(desc, edits)
    return desc


class _Elements:
    """The ``mlg:`` elements of one file, read against its tree (``links``, ``joints``): one method
    per element kind.  The parameters and the loops are read first, since the other elements name
    them; ``used_by_forces`` records which element uses each parameter as a force, a stiffness or
    a length of its own (a geometric parameter may not be one of them)."""

    def __init__(self, root: ET.Element, path: str, links: dict[str, LinkInfo], joints: dict[str, JointInfo]):
        self.root, self.path, self.links, self.joints = root, path, links, joints
        self.used_by_forces: dict[str, str] = {}      # parameter -> the element using it (not geometry)
        self.parameters = self._parameters()
        self.loops = self._loops()
        self.loop_points = {}
        for lp in self.loops:
            self.loop_points[(lp.link1, lp.name)] = lp.placement1[0]
            self.loop_points[(lp.link2, lp.name)] = lp.placement2[0]

    def _named(self, kind: str):
        """Each ``<mlg:KIND name=...>`` of the file, in file order: (element, its name, how
        messages name it)."""
        for e in self.root.findall(_Q + kind):
            name = required(e, "name", f"{self.path}: <mlg:{kind}>")
            yield e, name, f"{self.path}: <mlg:{kind} {name}>"

    def _parameters(self) -> dict[str, Parameter]:
        parameters: dict[str, Parameter] = {}
        for pe, name, what in self._named("parameter"):
            unit = pe.get("unit", "1")
            if unit not in UNITS:
                raise GearFileError(f"{what}: unknown unit '{unit}' (known: {WRITTEN})")
            text = required(pe, "value", what)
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
        return parameters

    def ref(self, e: ET.Element, attr: str, what: str, geometric: bool = False) -> ValueRef:
        """The attribute ``attr`` of ``e``: a finite number, or the name of a parameter."""
        text = required(e, attr, what)
        try:
            value = float(text)
        except ValueError:
            value = None
        if value is not None:
            if not math.isfinite(value):
                raise GearFileError(f"{what}: '{attr}' = '{text}' is not a finite number")
            return ValueRef(None, value)
        if text not in self.parameters:
            raise GearFileError(f"{what}: '{attr}' names parameter '{text}' that the URDF does not define")
        if not geometric:
            self.used_by_forces.setdefault(text, what)
        return ValueRef(text)

    def _loops(self) -> list[LoopClosure]:
        path, links, joints = self.path, self.links, self.joints
        loops: list[LoopClosure] = []
        for lj in self.root.findall("loop_joint"):
            name = required(lj, "name", f"{path}: <loop_joint>")
            what = f"{path}: loop_joint '{name}'"
            if lj.get("type", "spherical") != "spherical":
                raise GearFileError(f"{what}: only type=\"spherical\" (point) closures are supported")
            ends = []
            for tag in ("link1", "link2"):
                e = lj.find(tag)
                if e is None:
                    raise GearFileError(f"{what}: needs <{tag}>")
                ln = required(e, "link", f"{what} <{tag}>")
                if ln not in links:
                    raise GearFileError(f"{what}: names link '{ln}' that the URDF does not have")
                ends.append((ln, (vector(e.get("xyz"), 3, f"{what} <{tag}> xyz", "0 0 0"),
                                  vector(e.get("rpy"), 3, f"{what} <{tag}> rpy", "0 0 0"))))
            red = lj.get(_Q + "redundant_axis_of")
            if red is not None and (red not in joints or joints[red].type not in ("revolute", "continuous")):
                raise GearFileError(f"{what}: mlg:redundant_axis_of names '{red}', not a revolute joint of the URDF")
            loops.append(LoopClosure(name, ends[0][0], ends[0][1], ends[1][0], ends[1][1], red))
        return loops

    def _attachment(self, e: ET.Element, what: str) -> Attachment:
        ln = required(e, "link", what)
        if ln not in self.links:
            raise GearFileError(f"{what}: names link '{ln}' that the URDF does not have")
        fr, to = required(e, "from", what), required(e, "toward", what)
        o, d = attachment_line(ln, fr, to, self.links, self.joints, self.loop_points, what)
        return Attachment(ln, o, d, self.ref(e, "distance", what), fr, to)

    def two_points(self, kind: str) -> list[TwoPointElement]:
        """Every ``<mlg:spring>`` or ``<mlg:actuator>`` (``kind``), with its two ends."""
        return [self._two_point(e, name, what, kind) for e, name, what in self._named(kind)]

    def _two_point(self, e: ET.Element, name: str, what: str, kind: str) -> TwoPointElement:
        ends = e.findall(_Q + "end")
        if len(ends) != 2:
            raise GearFileError(f"{what}: needs exactly two <mlg:end>")
        a = (self._attachment(ends[0], what + " end 1"), self._attachment(ends[1], what + " end 2"))
        role = e.get("role", "")
        if kind == "spring":
            if role not in ("", "lock"):
                raise GearFileError(f"{what}: role must be 'lock' (or absent), not '{role}'")
            return TwoPointElement(name, kind, a, stiffness=self.ref(e, "stiffness", what),
                                   free_length=self.ref(e, "free_length", what), role=role)
        if role not in ("", "unlock"):
            raise GearFileError(f"{what}: role must be 'unlock' (or absent), not '{role}'")
        action = e.get("action", "push")
        if action not in ("push", "pull"):
            raise GearFileError(f"{what}: action must be 'push' or 'pull', not '{action}'")
        return TwoPointElement(name, kind, a, force=self.ref(e, "force", what), action=action, role=role)

    def _revolute(self, e: ET.Element, what: str) -> str:
        """The ``joint`` attribute of ``e``: a revolute joint of the tree."""
        jn = required(e, "joint", what)
        if jn not in self.joints or self.joints[jn].type not in ("revolute", "continuous"):
            raise GearFileError(f"{what}: names '{jn}', not a revolute joint of the URDF")
        return jn

    def joint_moments(self) -> list[JointMoment]:
        out = []
        for e, name, what in self._named("joint_moment"):
            jn = self._revolute(e, what)
            role = e.get("role", "")
            if role not in ("", "retraction"):
                raise GearFileError(f"{what}: role must be 'retraction' (or absent), not '{role}'")
            out.append(JointMoment(name, jn, self.ref(e, "moment", what), role))
        return out

    def overcentre(self) -> OvercentreAngle:
        oc = self.root.find(_Q + "overcentre_angle")
        if oc is None:
            raise GearFileError(f"{self.path}: needs an <mlg:overcentre_angle> element")
        what = f"{self.path}: <mlg:overcentre_angle>"
        overcentre = OvercentreAngle(required(oc, "lower_link", what), required(oc, "upper_link", what),
                                     required(oc, "knee", what))
        for ln in (overcentre.lower_link, overcentre.upper_link):
            if ln not in self.links:
                raise GearFileError(f"{what}: names link '{ln}' that the URDF does not have")
        kj = self.joints.get(overcentre.knee)
        if kj is None or kj.parent != overcentre.lower_link or kj.child != overcentre.upper_link:
            raise GearFileError(f"{what}: knee '{overcentre.knee}' must be the joint from "
                                f"'{overcentre.lower_link}' to '{overcentre.upper_link}'")
        return overcentre

    def stops(self) -> list[Stop]:
        out = []
        for e, name, what in self._named("stop"):
            if e.get("coordinate") != "overcentre_angle":
                raise GearFileError(f"{what}: coordinate must be 'overcentre_angle'")
            out.append(Stop(name, "overcentre_angle", self.ref(e, "lower", what)))
        return out

    def uplock(self) -> Uplock | None:
        ue = self.root.find(_Q + "uplock")
        if ue is None:
            return None
        what = f"{self.path}: <mlg:uplock>"
        jn = self._revolute(ue, what)
        return Uplock(jn, self.ref(ue, "angle", what))

    def load_factor(self, ge: ET.Element | None) -> ValueRef | None:
        """``<mlg:gravity load_factor>``: a number or a dimensionless parameter (None: absent)."""
        if ge is None or ge.get("load_factor") is None:
            return None
        what = f"{self.path}: <mlg:gravity>"
        ref = self.ref(ge, "load_factor", what)
        if ref.parameter is not None and self.parameters[ref.parameter].si_unit != "1":
            raise GearFileError(f"{what}: load_factor names '{ref.parameter}', a parameter in "
                                f"{self.parameters[ref.parameter].unit}; a load factor is dimensionless (unit=\"1\")")
        return ref

    def locked_states(self, stops: list[Stop], uplock: Uplock | None,
                      joint_moments: list[JointMoment]) -> dict[str, LockedState]:
        """The ``<mlg:locked_state>`` elements, in file order, each checked against the stops and
        the retraction joint; without any, the implicit ones (module docstring)."""
        elements = list(self._named("locked_state"))
        if not elements:
            out = {}
            if stops:
                out["down_lock"] = LockedState("down_lock", "lock_links", stops[0], ValueRef(None, 0.0), None,
                                               "retraction", implicit=True)
            if uplock is not None:
                out["up_lock"] = LockedState("up_lock", "catch", None, None, uplock.angle, "extension", implicit=True)
            return out
        if not stops:
            raise GearFileError(f"{elements[0][2]}: the gear has no <mlg:stop> for its lock links to rest on")
        if _the_one(joint_moments, "retraction", "<mlg:joint_moment>", self.path) is None:
            raise GearFileError(f"{elements[0][2]}: 'near' is an angle of the retraction joint, and the gear "
                                f"has no retraction moment (a <mlg:joint_moment role=\"retraction\">)")
        by_name = {s.name: s for s in stops}
        out = {}
        for e, name, what in elements:
            if name in out:
                raise GearFileError(f"{what}: defined twice")
            stop = required(e, "stop", what)
            if stop not in by_name:
                raise GearFileError(f"{what}: stop '{stop}' is not an <mlg:stop> of the gear "
                                    f"(it has: {', '.join(by_name)})")
            toward = required(e, "unlocks_toward", what)
            if toward not in UNLOCKS_TOWARD:
                raise GearFileError(f"{what}: unlocks_toward must be 'retraction' or 'extension', not '{toward}'")
            near = self.ref(e, "near", what, geometric=True)     # (an angle, not a force: not recorded)
            if near.parameter is not None and self.parameters[near.parameter].si_unit != "rad":
                raise GearFileError(f"{what}: near names '{near.parameter}', a parameter in "
                                    f"{self.parameters[near.parameter].unit}, not an angle of the retraction joint")
            out[name] = LockedState(name, "lock_links", by_name[stop], near, None, toward, implicit=False)
        return out

    def paper_frame(self) -> np.ndarray | None:
        """The ``<mlg:paper_frame euler>`` angles (rad), None without one."""
        pf = self.root.find(_Q + "paper_frame")
        if pf is None:
            return None
        unit = pf.get("unit", "rad")
        if unit not in ("rad", "deg"):
            raise GearFileError(f"{self.path}: <mlg:paper_frame>: unit must be rad or deg")
        return vector(pf.get("euler"), 3, f"{self.path}: <mlg:paper_frame> euler") * UNITS[unit][0]


def _the_one(items, role: str, what: str, path: str):
    """The element playing ``role``: the one marked with it, or the only one of its kind."""
    marked = [e for e in items if e.role == role]
    if len(marked) > 1:
        raise GearFileError(f"{path}: {len(marked)} {what}s have role=\"{role}\"; only one may")
    if marked:
        return marked[0]
    return items[0] if len(items) == 1 else None


def _roles(path, springs, actuators, joint_moments, stops, uplock, locked) -> Roles:
    spring = _the_one(springs, "lock", "<mlg:spring>", path)
    actuator = _the_one(actuators, "unlock", "<mlg:actuator>", path)
    moment = _the_one(joint_moments, "retraction", "<mlg:joint_moment>", path)
    if uplock is not None and (moment is None or uplock.joint != moment.joint):
        raise GearFileError(f"{path}: <mlg:uplock> must name the joint of the retraction moment "
                            f"('{moment.joint if moment else '(none)'}'), not '{uplock.joint}'")
    if len(stops) > 1 and not any(not s.implicit for s in locked.values()):
        raise GearFileError(f"{path}: {len(stops)} <mlg:stop> elements and no <mlg:locked_state> saying which "
                            f"one each lock rests on")
    # the stop of the default locked state (the first of the lock links)
    default = next((s for s in locked.values() if s.kind == "lock_links"), None)
    return Roles(unlock_force=actuator.force if actuator else None,
                 retraction_moment=moment.moment if moment else None,
                 retraction_joint=moment.joint if moment else None,
                 stop_angle=default.stop.lower if default else None,
                 retracted_angle=uplock.angle if uplock else None,
                 lock_spring=spring, unlock_actuator=actuator)


def link_point(link: str, ref_name: str, links, joints, loop_points, what: str) -> np.ndarray:
    """A named point of ``link`` in its frame: ``com``, one of its joints, or a loop end on it
    (``loop_points``: (link, loop) -> its end's xyz)."""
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


def attachment_line(link: str, from_name: str, toward_name: str, links, joints, loop_points,
                    what: str) -> tuple[np.ndarray, np.ndarray]:
    """An attachment's 'from' point and unit direction toward its 'toward' point (link frame),
    from the file's points; a geometric variant calls it with its own (``mlg_pin.model.variant``)."""
    o = link_point(link, from_name, links, joints, loop_points, what)
    d = link_point(link, toward_name, links, joints, loop_points, what) - o
    nd = np.linalg.norm(d)
    if nd < 1e-9:
        raise GearFileError(f"{what}: 'from' and 'toward' are the same point")
    return o, d / nd
