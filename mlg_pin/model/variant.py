"""A gear at other values of its geometric parameters, made in place (no XML, no re-parse).

``geometry.solve`` gives the new geometry as numbers (joint origins, loop ends, masses, length
edits); ``GeometryVariants._variant`` (a mixin of ``Gear``) copies the gear and writes those
numbers straight into its own copy of the Pinocchio model (``jointPlacements``, ``inertias``)
and into every constant derived from them (the closures' and elements' body points, the batch's
point offsets, the planarity map, theta_ov_ref).  It equals the gear built from the edited file
(``NamedParameters._build_variant``, kept as the tests' oracle) bit for bit on the bundled gear:
the rotations and the inertia sums are rounded as Pinocchio's parser rounds them
(``urdf_rotation``, ``GeometryVariants._variant``).

What the built gear checks at construction, and what is left here:

- one degree of freedom: no geometric element changes the tree or the loops, so nq and nc are
  the file's, already checked;
- the masses Pinocchio read: written here from the numbers, nothing dropped; a mass or length
  not > 0 is refused by ``geometry.solve`` with the built gear's message;
- the file's numbers against its parameters (``geometry.check``): true by construction;
- an attachment whose 'from' and 'toward' points meet: the same message, from the same
  function (``description.attachment_line``);
- planar at load: the same decision, from the file's closed zero pose moved by its first-order
  change (``_zero_pose_slope``; ``Gear._check_planar_at_load`` says why one Newton step decides
  it); every state the statics return is checked in 3-D anyway (``check_solution``: the planar
  loops' dropped components).
"""
from __future__ import annotations

import dataclasses
import math
import numpy as np
import pinocchio as pin

from . import geometry
from .description import GearDescription, attachment_line
from .protocol import variant_path


class _MadeWhenRead:
    """A field of a variant's description made when first read (``make(description)``), kept
    in ``_<name>``; setting it gives the value."""

    def __init__(self, make):
        self.make = make

    def __set_name__(self, owner, name):
        self.slot = "_" + name

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        value = obj.__dict__[self.slot]
        if value is None:
            value = obj.__dict__[self.slot] = self.make(obj)
        return value

    def __set__(self, obj, value) -> None:
        obj.__dict__[self.slot] = value


def _parameters_at(d: "VariantDescription") -> dict:
    parameters = dict(d._geometry.desc.parameters)
    for n, v in d._asked.items():
        if v != parameters[n].value:
            parameters[n] = _with(parameters[n], value=v)
    return parameters


class VariantDescription(GearDescription):
    """The description of a gear at other geometric values: the joints, links, loops and elements
    the model is built from as numbers; what only messages and reports read (``path``, the
    ``parameters`` at their new values, the URDF text ``xml``) made when first read (the viewer,
    ``mlg info``, an error message), not for every variant a tolerance study makes."""

    xml = _MadeWhenRead(lambda d: geometry.write(d._geometry))
    path = _MadeWhenRead(lambda d: variant_path(d._geometry.desc, d._asked))
    parameters = _MadeWhenRead(_parameters_at)


@dataclasses.dataclass(frozen=True)
class _Plan:
    """What one file's variants write, found once per file: the joints and links its geometric
    elements can touch, Pinocchio's ids for them, where each loop end sits on its body, the
    file's inertials and its closed zero pose."""
    joints: tuple                  # (name, joint id, joint frame id, parent link's body frame placement,
                                   #  the file's rpy and its rotation)
    bodies: tuple                  # (joint id, ((link, body frame placement, the inertial's rotation or
                                   #  None), ...)): inertias to rewrite
    loop_frames: tuple             # per closure, per end: its link's body frame (R, t) on its joint
    upper_far: tuple               # (closure, end) of the far end of the upper lock link
    inertials: dict                # link -> geometry.Inertial of the file
    zero_pose: np.ndarray | None   # the zero pose of the plan's gear, loops closed (None: it does not close)
    zero_pose_slope: np.ndarray | None  # its derivative in the geometric parameters (nq x n)
    geometry: np.ndarray           # the plan's gear's geometric parameters
    solver: geometry.Solver        # geometry.solve for this file, its constants found once


#: the body frame's inertia the parser adds after each link (read only)
_ZERO_INERTIA = pin.Inertia.Zero()


def urdf_rotation(rpy) -> np.ndarray:
    """The rotation of a URDF rpy as Pinocchio's parser makes it, to the last bit: urdfdom's
    quaternion (``Rotation::setFromRPY``, normalized), then Eigen's ``Quaternion::matrix``.  (Not
    ``pin.rpy.rpyToMatrix``: the same rotation, rounded otherwise.)"""
    phi, the, psi = rpy[0] / 2.0, rpy[1] / 2.0, rpy[2] / 2.0
    sp, cp, st, ct, ss, cs = math.sin(phi), math.cos(phi), math.sin(the), math.cos(the), math.sin(psi), math.cos(psi)
    x = sp * ct * cs - cp * st * ss
    y = cp * st * cs + sp * ct * ss
    z = cp * ct * ss - sp * st * cs
    w = cp * ct * cs + sp * st * ss
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if n == 0.0:
        x, y, z, w = 0.0, 0.0, 0.0, 1.0
    else:
        x, y, z, w = x / n, y / n, z / n, w / n
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    return np.array([[1.0 - (tyy + tzz), txy - twz, txz + twy],
                     [txy + twz, 1.0 - (txx + tzz), tyz - twx],
                     [txz - twy, tyz + twx, 1.0 - (txx + tyy)]])


def _with(obj, **changes):
    """A copy of the (frozen) dataclass ``obj`` with ``changes``: ``dataclasses.replace`` without
    its field-by-field introspection (a variant makes some thirty)."""
    new = object.__new__(type(obj))
    new.__dict__.update(obj.__dict__)
    new.__dict__.update(changes)
    return new


class GeometryVariants:
    """Mixin of ``Gear``: ``_variant``, the model at other geometric values that
    ``NamedParameters.at`` asks for (see the module's docstring)."""

    def _variant_plan(self) -> _Plan | None:
        """The plan of this gear's file (built once, shared by its variants); None if an element
        moves a fixed joint, which Pinocchio merges away (such a file's variants are built from
        their text)."""
        plan = self.__dict__.get("_plan")
        if plan is not None or "_plan" in self.__dict__:
            return plan
        d, m = self.root_description, self.model
        edits = d.geometry
        joints = {ed.joint for ed in edits if ed.kind == "move" and ed.joint is not None}
        joints |= {ed.to for ed in edits if ed.kind == "length" and ed.to in d.joints}
        links = {ed.link for ed in edits if ed.kind in ("mass", "length")}
        if any(d.joints[j].type == "fixed" for j in joints):
            self._plan = None
            return None
        inertials = geometry.inertials(d)
        frame = {f.name: i for i, f in enumerate(m.frames) if f.type == pin.FrameType.BODY}
        jrows = tuple((j, m.getJointId(j), m.getFrameId(j, pin.FrameType.JOINT),
                       pin.SE3(m.frames[frame[d.joints[j].parent]].placement), d.joints[j].rpy,
                       urdf_rotation(d.joints[j].rpy)) for j in sorted(joints))
        on_joint = {}
        for ln, it in inertials.items():
            if ln in frame:
                on_joint.setdefault(m.frames[frame[ln]].parentJoint, []).append(
                    (ln, pin.SE3(m.frames[frame[ln]].placement), urdf_rotation(it.rpy) if it.rpy.any() else None))
        touched = sorted({m.frames[frame[ln]].parentJoint for ln in links if ln in frame and ln in inertials})
        bodies = tuple((j, tuple(on_joint[j])) for j in touched)
        placement = {ln: (m.frames[f].placement.rotation.copy(), m.frames[f].placement.translation.copy())
                     for ln, f in frame.items()}
        loop_frames = tuple((placement[cl.link1], placement[cl.link2]) for cl in self.closures)
        upper = d.overcentre.upper_link
        far = next(i for i, lp in enumerate(d.loops) if upper in (lp.link1, lp.link2))
        q0 = self._closed_zero_pose()
        self._plan = _Plan(jrows, bodies, loop_frames, (far, 0 if d.loops[far].link1 == upper else 1),
                           inertials, q0, None if q0 is None else self._zero_pose_slope(q0), self._geo_values.copy(),
                           geometry.Solver(d, edits))
        return self._plan

    def _zero_pose_slope(self, q0: np.ndarray) -> np.ndarray:
        """d q0 / d g: how the closed zero pose q0 (knee held at 0) moves with the geometric
        parameters, from the exact geometric columns of the closures' rows (dc/dg) and their
        Jacobian: [dc/dq; e_knee] dq0/dg = -[dc/dg; 0].  A variant's planarity check starts from
        q0 + (dq0/dg) dg: its loops' closure error there is second order in dg (1e-6 to 2e-5 m
        for benchmarks/geometry.py's geometries, against 2e-3 to 5e-3 m at q0).  A singular
        [dc/dq; e_knee] (a file whose zero pose is a singular assembly): no slope, q0 itself."""
        x0 = np.concatenate([q0, np.zeros(self.nc)])
        _, Jx, Jp = self.differentiating(self.geometric_parameters).residual_and_jacobian(x0, self.defaults)
        rows = self.geometry_rows
        A = np.vstack([Jx[rows, : self.nq], np.eye(self.nq)[self._knee_q]])
        B = np.vstack([Jp[rows][:, self._geo_idx], np.zeros(self._geo_idx.size)])
        try:
            return -np.linalg.solve(A, B)
        except np.linalg.LinAlgError:
            return np.zeros((self.nq, self._geo_idx.size))

    def _variant(self, values: dict[str, float]):
        """This file's gear with the geometric parameters at ``values`` (SI), made in place: a
        copy of this gear (itself at the file's or at any other geometry) with its own Pinocchio
        model and data, every constant that depends on the geometry recomputed."""
        plan = self._variant_plan()
        if plan is None:
            return self._build_variant(values)
        d = self.root_description
        w = plan.solver.solve(values)
        m = object.__new__(type(self))
        drop = self._VIEWS + self._GEOMETRY_CACHES
        m.__dict__.update(self.__dict__)
        for k in drop:
            m.__dict__.pop(k, None)
        m.model = model = pin.Model(self.model)
        for name, jid, fid, parent, rpy, R in plan.joints:
            rpy_now = w.joint_rpy[name]
            M = parent * pin.SE3(R if rpy_now is rpy else urdf_rotation(rpy_now), w.joint_xyz[name])
            model.jointPlacements[jid] = M
            model.frames[fid].placement = M
        edited = {}
        for jid, links in plan.bodies:
            # summed as Pinocchio's parser sums them, to the last bit: from zero, in place, each
            # link moved to its joint (the identity for a link on its own joint: the rotation
            # rounds the tensor) and followed by its body frame's (zero) inertia (the sum rounds
            # the CG: c m (1/m))
            Y = pin.Inertia.Zero()
            for ln, placement, R in links:
                edited[ln] = it = geometry.edited_inertial(w, ln, plan.inertials[ln])
                # (R: the tensor is written in the inertial's frame, turned by its rpy)
                tensor = it.tensor if R is None else R @ it.tensor @ R.T
                Y += placement.act(pin.Inertia(it.mass, it.xyz, tensor))
                Y += _ZERO_INERTIA
            model.inertias[jid] = Y
        m.data = pin.Data(model)             # (createData returns a copy: twice the cost)
        m.description = desc = _description(d, w, values, edited)
        m.defaults = self.defaults.copy()
        m.defaults[[self._pidx[n] for n in values]] = list(values.values())      # the values exactly as asked
        m._geo_values = m.defaults[self._geo_idx].copy()
        m._fd_idx = ()
        m._pext = self._pext.copy()
        # the loop ends: a body point's rotation is its link frame's times the end's (unchanged),
        # its origin the end's xyz through the link frame
        # (an end at the same xyz as this gear's keeps its body point)
        closures = []
        for cl, lp, was, ((R1, t1), (R2, t2)) in zip(self.closures, desc.loops, self.description.loops,
                                                      plan.loop_frames):
            e1, e2 = cl.end1, cl.end2
            if lp.placement1[0] is not was.placement1[0]:
                o1 = R1 @ lp.placement1[0] + t1
                e1 = type(e1)(e1.joint, pin.SE3(e1.rotation, o1), e1.rotation, o1)
            if lp.placement2[0] is not was.placement2[0]:
                o2 = R2 @ lp.placement2[0] + t2
                e2 = type(e2)(e2.joint, pin.SE3(e2.rotation, o2), e2.rotation, o2)
            closures.append(cl if e1 is cl.end1 and e2 is cl.end2 else _with(cl, end1=e1, end2=e2))
        m.closures = tuple(closures)
        m._planar = tuple(cl for cl in m.closures if cl.basis is not None)
        far, end = plan.upper_far
        m._upper_far = (closures[far].end1, closures[far].end2)[end]
        m._springs = [_with(tp, elem=e) for tp, e in zip(self._springs, desc.springs)]
        m._actuators = [_with(tp, elem=e) for tp, e in zip(self._actuators, desc.actuators)]
        m._M_points = self._M_points.copy()
        m._set_point_offsets(m._batch_points())
        m._bind_views(layout_checked=self._X_view is not None)
        m._set_planar_ends()
        m.theta_ov_ref = m._overcentre_from_points(np.zeros(m.nq))
        if plan.zero_pose is not None:
            m._check_planar_at_load(plan.zero_pose + plan.zero_pose_slope @ (m._geo_values - plan.geometry))
        return m


def _description(d: GearDescription, w: geometry.Working, values: dict[str, float],
                 edited: dict) -> VariantDescription:
    """The description of the file ``d`` at the geometry ``w`` (its numbers as the edited text
    would give them; the path, parameters and text lazy); ``edited``: the links' edited inertials."""
    joints = dict(d.joints)
    for n in w.moved_joints:
        joints[n] = _with(joints[n], xyz=w.joint_xyz[n], rpy=w.joint_rpy[n])
    links = dict(d.links)
    for ln, it in edited.items():
        links[ln] = _with(links[ln], mass=it.mass, com=it.xyz)
    loops = [_with(lp, placement1=(w.loop_xyz[(lp.name, lp.link1)], lp.placement1[1]),
                   placement2=(w.loop_xyz[(lp.name, lp.link2)], lp.placement2[1])) for lp in d.loops]
    loop_points = {}
    for lp in loops:
        loop_points[(lp.link1, lp.name)] = lp.placement1[0]
        loop_points[(lp.link2, lp.name)] = lp.placement2[0]

    # the links whose points moved: a joint on them, a loop end, the CG of a rod of a new length
    # (an attachment on any other link keeps the file's line, the same numbers)
    moved = {d.joints[j].parent for j in w.moved_joints}
    moved.update(ln for ln, edit in w.length_edits.items() if edit[2] == "rod")
    moved.update(link for lp in d.loops for link, (xyz, _) in ((lp.link1, lp.placement1), (lp.link2, lp.placement2))
                 if w.loop_xyz[(lp.name, link)] is not xyz)

    def element(e):
        if not any(a.link in moved for a in e.ends):
            return e
        ends = []
        for i, a in enumerate(e.ends):
            if a.link in moved:
                # (the message names the variant: its path made only for it)
                o, u = attachment_line(a.link, a.from_name, a.toward_name, links, joints, loop_points,
                                       _Lazy(lambda i=i: f"{variant_path(d, values)}: <mlg:{e.kind} {e.name}> end {i + 1}"))
                a = _with(a, origin=o, direction=u)
            ends.append(a)
        return _with(e, ends=tuple(ends))

    out = object.__new__(VariantDescription)
    out.__dict__.update(d.__dict__)
    for name in ("xml", "path", "parameters"):
        del out.__dict__[name]
    out.__dict__.update(_xml=None, _path=None, _parameters=None, _asked=values, _geometry=w, joints=joints,
                        links=links, loops=loops, springs=[element(e) for e in d.springs],
                        actuators=[element(e) for e in d.actuators])
    return out


class _Lazy:
    """Text made only if it is formatted (a message's prefix, for the error that is rarely raised)."""

    def __init__(self, make):
        self._make = make

    def __format__(self, spec) -> str:
        return format(self._make(), spec)

    def __str__(self) -> str:
        return self._make()
