"""What an equilibrium of the exact model means in the hardware: the force every joint carries,
and where every joint, closure and attachment point is (for reports, the viewer and checks).

Free functions of a ``mlg_pin.model.exact.Gear``; SI (N, N*m, m, rad), world frame.
"""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..errors import GearFileError
from .frames import cross


def spring_tension(spring, length: float, values) -> float:
    """Hooke's law of a ``<mlg:spring>`` (a ``description.TwoPointElement``): its tension (N,
    positive pulling its ends together) at ``length`` (m) between its ends, k (L - L0) with the
    stiffness and free length from ``values`` (parameter name -> SI value)."""
    return spring.stiffness.resolve(values) * (length - spring.free_length.resolve(values))


def spring_tensions(gear, q: np.ndarray, p: np.ndarray) -> dict[str, float]:
    """The tension (N) of every spring of the gear at configuration q and parameters p, by
    element name (``spring_tension`` at the distance between its ends, ``element_points``)."""
    values = dict(zip(gear.param_names, p))
    ends = gear.element_points(q, p)
    return {e.name: float(spring_tension(e, np.linalg.norm(np.subtract(*ends[e.name])), values))
            for e in gear.description.springs}


def joint_reactions(gear, x: np.ndarray, p: np.ndarray) -> dict[str, dict]:
    """Force transmitted by every joint (N, world frame) and its moment about the joint centre.

    Tree joints: the force the parent link exerts on the child link (``force``), the moment
    about the joint centre (``moment``) and its component about the joint axis
    (``axial_moment``, which equals the applied joint moment at equilibrium).
    Loop joints: the force on the closure's first link (the second gets the opposite)."""
    x = np.asarray(x, float)
    q, lam = x[: gear.nq], x[gear.nq:]
    m, d = gear.model, gear.data
    vals = gear._values(p)
    pin.computeJointJacobians(m, d, q)
    fext = [pin.Force.Zero() for _ in range(m.njoints)]

    def add(spec, r, f_world):
        pw = gear.position(spec, r)
        fext[spec.joint] += d.oMi[spec.joint].actInv(pin.Force(f_world, cross(pw, f_world)))

    out = {}
    for cl in gear.closures:
        lm = lam[cl.rows]
        W = gear.closure_basis(cl)
        f = lm if W is None else W @ lm
        add(cl.end1, None, f)
        add(cl.end2, None, -f)
        out[cl.name] = dict(force=f.copy(), magnitude=float(np.linalg.norm(f)), on=cl.link1, by=cl.link2)
    for tp in gear._springs + gear._actuators:
        geo = gear._element_geometry(tp, vals, False)
        if tp.elem.kind == "spring":
            t = spring_tension(tp.elem, geo["l"], vals)
            fa = -t * geo["u"]                # tension pulls end a towards b
        else:
            fa = tp.sign * tp.elem.force.resolve(vals) * geo["u"]
        add(tp.ends[0], geo["ra"], fa)
        add(tp.ends[1], geo["rb"], -fa)
    gear.apply_gravity(p)                     # the load factor's gravity (a file with one)
    pin.rnea(m, d, q, np.zeros(m.nv), np.zeros(m.nv), fext)
    for name in gear.joint_names:
        jid = gear.joint_id(name)
        fw = d.oMi[jid].act(d.f[jid])          # spatial force about the world origin
        centre = d.oMi[jid].translation.copy()
        force = fw.linear.copy()
        moment = fw.angular - cross(centre, force)
        axis = d.oMi[jid].rotation @ gear.description.joints[name].axis
        out[name] = dict(force=force, magnitude=float(np.linalg.norm(force)), moment=moment,
                         axial_moment=float(moment @ axis))
    return out


def configuration_report(gear, q: np.ndarray, p: np.ndarray | None = None) -> dict:
    """Angles (rad) and every joint, closure and attachment point in world coordinates (m)."""
    q = np.asarray(q, float)[: gear.nq]
    p = gear.defaults if p is None else p
    pin.forwardKinematics(gear.model, gear.data, q)
    pts = {name: gear.data.oMi[gear.joint_id(name)].translation.copy() for name in gear.joint_names}
    for cl in gear.closures:
        pts[cl.name + "@" + cl.link1] = gear.position(cl.end1)
        pts[cl.name + "@" + cl.link2] = gear.position(cl.end2)
    for name, (a, b) in gear.element_points(q, p).items():
        pts[name + ".upper"], pts[name + ".lower"] = a, b
    out = dict(theta1=gear.retraction_angle(q), theta_ov=gear.overcentre_angle(q), points=pts)
    try:
        out["side_stay_knee_angle"] = side_stay_knee_angle(gear, q)
    except GearFileError:
        pass                      # a mechanism without a side-stay knee
    return out


def side_stay_knee_angle(gear, q: np.ndarray) -> float:
    """Bend of the side-stay at its knee (rad): 0 straight, signed about the knee axis."""
    pin.forwardKinematics(gear.model, gear.data, q)
    desc = gear.description
    knee = _side_stay_knee_joint(desc)
    j = desc.joints[knee]
    A = gear.data.oMi[gear.joint_id(desc.parent_joint_of[j.parent])].translation.copy()
    K = gear.data.oMi[gear.joint_id(knee)].translation.copy()
    Bp = gear.position(gear.body_point(j.child, *_loop_end_on(desc, j.child)))
    axis = gear.data.oMi[gear.joint_id(knee)].rotation @ j.axis
    v2, v3 = K - A, Bp - K
    return math.atan2(float(np.dot(cross(v2, v3), axis)), float(np.dot(v2, v3)))


def _side_stay_knee_joint(desc) -> str:
    # the knee is the joint whose child link carries a loop end and is not a lock link
    oc = desc.overcentre
    for lp in desc.loops:
        for ln in (lp.link1, lp.link2):
            if ln in desc.parent_joint_of and ln not in (oc.lower_link, oc.upper_link):
                j = desc.parent_joint_of[ln]
                parent = desc.joints[j].parent
                if parent in desc.parent_joint_of:
                    return j
    raise GearFileError(f"{desc.path}: cannot identify the side-stay knee")


def _loop_end_on(desc, link: str):
    for lp in desc.loops:
        if lp.link1 == link:
            return lp.placement1
        if lp.link2 == link:
            return lp.placement2
    raise GearFileError(f"{desc.path}: no loop end on link '{link}'")
